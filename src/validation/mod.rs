//! The validation harness. Each case is specified in `validation/<case>.toml` (what is measured,
//! the expected value, the tolerance and its reason, the source, and the full and quick sizes);
//! the Rust here runs the simulation the spec describes and compares.
//!
//! A check with an `expected` value and a `tolerance` passes when |measured - expected| <=
//! tolerance; a check with `at_most` (a bound) passes when measured <= at_most, one with `at_least`
//! when measured >= at_least, and both are reported with expected = the bound and tolerance = 0. A check without them is reported (`info`) and never judged: the quantity is shown
//! beside the values it is compared with in its `quantity` text. A check marked `full_only` is
//! skipped at the reduced size.

mod cases;

use serde::{Deserialize, Serialize};

/// A case name with its spec file `validation/<name>.toml`, compiled in.
macro_rules! spec {
    ($name:literal) => {
        ($name, include_str!(concat!("../../validation/", $name, ".toml")))
    };
}

/// The case specifications, compiled in from `validation/`.
pub const SPECS: &[(&str, &str)] = &[
    spec!("temperature"),
    spec!("momentum"),
    spec!("poiseuille"),
    spec!("determinism"),
    spec!("neighbours"),
    spec!("diffusion"),
    spec!("monod"),
    spec!("penetration"),
    spec!("budgets"),
    spec!("elasticity"),
    spec!("detachment"),
    spec!("trends"),
    spec!("morphology"),
    spec!("continuum"),
    spec!("crossval"),
    spec!("convergence"),
    spec!("highflow"),
];

/// One check of a case spec.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct CheckSpec {
    /// Key the case implementation reports the measurement under.
    pub id: String,
    /// What is measured, in words, with units.
    pub quantity: String,
    /// Expected value; absent for reported-only quantities.
    pub expected: Option<f64>,
    /// Allowed |measured - expected|; absent for reported-only quantities.
    pub tolerance: Option<f64>,
    /// An upper bound instead of an expected value: passes when measured <= at_most.
    pub at_most: Option<f64>,
    /// A lower bound instead of an expected value: passes when measured >= at_least.
    pub at_least: Option<f64>,
    /// Why the tolerance is what it is.
    #[serde(default)]
    pub reason: String,
    /// Where the expected value comes from.
    pub source: String,
    /// Checked at full size only: at the reduced size the case does not measure it (its noise
    /// there exceeds the tolerance).
    #[serde(default)]
    pub full_only: bool,
}

/// A case spec as read from `validation/<case>.toml`.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Case name.
    pub case: String,
    /// What the case shows.
    pub summary: String,
    /// How it is measured.
    pub method: String,
    /// Parameters at full size (`biofilm-dpd validate`).
    pub full: toml::Table,
    /// Parameters at reduced size (`--quick`, `cargo test --release`).
    pub quick: toml::Table,
    /// The checks.
    pub check: Vec<CheckSpec>,
    /// Claims declared by the `trends` case, read by `app::claims`.
    #[serde(default)]
    pub claim: Vec<toml::Table>,
    /// Model variants declared by the `trends` case, read by `app::claims`.
    #[serde(default)]
    pub variant: Vec<toml::Table>,
}

/// A measured value with its standard error (0 when exact).
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// Check id.
    pub id: String,
    /// Measured value.
    pub value: f64,
    /// Standard error.
    pub error: f64,
}

/// Shorthand for a measurement.
pub fn measured(id: &str, value: f64, error: f64) -> Measurement {
    Measurement { id: id.to_string(), value, error }
}

/// One row of the validation report.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct Row {
    /// Case name.
    pub case: String,
    /// Quantity.
    pub quantity: String,
    /// Measured value.
    pub measured: f64,
    /// Standard error of the measured value.
    pub error: f64,
    /// Expected value (NaN, written as null, for reported-only rows).
    pub expected: Option<f64>,
    /// Tolerance (null for reported-only rows).
    pub tolerance: Option<f64>,
    /// Whether the check passed (true for reported-only rows).
    pub passed: bool,
    /// Source of the expected value.
    pub source: String,
}

/// The rows of a validation run.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// All rows, in case order.
    pub rows: Vec<Row>,
    /// Tables some cases print beside their rows, in case order.
    pub tables: Vec<String>,
}

impl Report {
    /// Number of failed checks.
    pub fn failed(&self) -> usize {
        self.rows.iter().filter(|r| !r.passed).count()
    }

    /// Number of passed checks (reported-only rows not counted).
    pub fn passed(&self) -> usize {
        self.rows.iter().filter(|r| r.passed && r.expected.is_some()).count()
    }

    /// The report as a text table, ending with the line `N passed, N failed`.
    pub fn table(&self) -> String {
        let mut out: String = self.tables.iter().map(|t| format!("{t}\n")).collect();
        out += &format!(
            "{:<12} {:<62} {:>24} {:>12} {:>10} {:<7} {}\n",
            "case", "quantity", "measured +- error", "expected", "tolerance", "verdict", "source"
        );
        let num = |v: Option<f64>| v.map(|x| format!("{x:.4e}")).unwrap_or_else(|| "-".into());
        for r in &self.rows {
            let verdict = match (r.expected.is_some(), r.passed) {
                (false, _) => "info",
                (true, true) => "pass",
                (true, false) => "FAIL",
            };
            out.push_str(&format!(
                "{:<12} {:<62} {:>24} {:>12} {:>10} {:<7} {}\n",
                r.case,
                r.quantity,
                if r.measured == 0.0 || r.measured.abs() >= 1e-3 || !r.measured.is_finite() {
                    format!("{:.5} +- {:.2e}", r.measured, r.error)
                } else {
                    format!("{:.4e} +- {:.2e}", r.measured, r.error)
                },
                num(r.expected),
                num(r.tolerance),
                verdict,
                r.source
            ));
        }
        out.push_str(&format!("{} passed, {} failed\n", self.passed(), self.failed()));
        out
    }

    /// The rows as a JSON array of objects with keys
    /// `case, quantity, measured, error, expected, tolerance, passed, source`.
    pub fn json(&self) -> String {
        serde_json::to_string_pretty(&self.rows).expect("rows serialise")
    }
}

/// The spec of `case`, parsed.
pub fn spec(case: &str) -> Result<CaseSpec, String> {
    let text = SPECS.iter().find(|(name, _)| *name == case).map(|(_, text)| *text).ok_or_else(|| {
        let names: Vec<&str> = SPECS.iter().map(|s| s.0).collect();
        format!("unknown validation case {case:?}; cases: {}", names.join(", "))
    })?;
    toml::from_str(text).map_err(|e| format!("validation/{case}.toml: {}", e.message()))
}

/// Runs the named cases (all when empty) at full or quick size.
pub fn run_cases(cases: &[String], quick: bool) -> Result<Report, String> {
    let names: Vec<String> =
        if cases.is_empty() { SPECS.iter().map(|s| s.0.to_string()).collect() } else { cases.to_vec() };
    let mut report = Report::default();
    for name in &names {
        let spec = spec(name)?;
        let size = if quick { &spec.quick } else { &spec.full };
        let (measurements, table) = cases::run(name, size)?;
        report.tables.extend(table);
        for check in spec.check.iter().filter(|c| !(quick && c.full_only)) {
            let m = measurements
                .iter()
                .find(|m| m.id == check.id)
                .ok_or_else(|| format!("case {name} did not measure {}", check.id))?;
            let passed = match (check.expected, check.tolerance, check.at_most, check.at_least) {
                (Some(e), Some(t), _, _) => (m.value - e).abs() <= t,
                (_, _, Some(bound), _) => m.value <= bound,
                (_, _, _, Some(bound)) => m.value >= bound,
                _ => true,
            };
            report.rows.push(Row {
                case: name.clone(),
                quantity: check.quantity.clone(),
                measured: m.value,
                error: m.error,
                expected: check.expected.or(check.at_most).or(check.at_least),
                tolerance: check.tolerance.or(check.at_most.or(check.at_least).map(|_| 0.0)),
                passed,
                source: check.source.clone(),
            });
        }
    }
    Ok(report)
}

/// A number parameter of a size table.
pub(crate) fn param(size: &toml::Table, key: &str) -> Result<f64, String> {
    match size.get(key) {
        Some(toml::Value::Float(v)) => Ok(*v),
        Some(toml::Value::Integer(v)) => Ok(*v as f64),
        _ => Err(format!("validation size table lacks number {key:?}")),
    }
}

/// A list-of-numbers parameter of a size table.
pub(crate) fn param_list(size: &toml::Table, key: &str) -> Result<Vec<f64>, String> {
    match size.get(key) {
        Some(toml::Value::Array(a)) => a
            .iter()
            .map(|v| match v {
                toml::Value::Float(x) => Ok(*x),
                toml::Value::Integer(x) => Ok(*x as f64),
                _ => Err(format!("{key:?} must hold numbers")),
            })
            .collect(),
        _ => Err(format!("validation size table lacks list {key:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_spec_parses_and_names_its_checks_once() {
        for (name, _) in SPECS {
            let s = spec(name).unwrap();
            assert_eq!(&s.case, name);
            let mut ids: Vec<&str> = s.check.iter().map(|c| c.id.as_str()).collect();
            ids.sort_unstable();
            ids.dedup();
            assert_eq!(ids.len(), s.check.len(), "{name}: duplicate check ids");
            for c in &s.check {
                assert_eq!(c.expected.is_some(), c.tolerance.is_some(), "{name}/{}: expected without tolerance", c.id);
                let judged = [c.expected.is_some(), c.at_most.is_some(), c.at_least.is_some()];
                assert!(judged.iter().filter(|&&j| j).count() <= 1, "{name}/{}: more than one criterion", c.id);
            }
        }
    }
}
