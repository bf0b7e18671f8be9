//! The paper's claims, declared in `validation/trends.toml` before any run (each with the metric
//! that tests it, the direction, and why), judged on morphology time series over seeds: at the
//! paper's panel times and at matched biovolume, before the biofilm blocks the channel.
//!
//! A step between two conditions is a one-directional Welch t test at the two-sided 95% level;
//! the verdicts are defined in the spec's `method`.

use crate::analysis::stats::mean_and_error;
use serde::Deserialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// The claims' spec, compiled in.
pub const SPEC: &str = include_str!("../../validation/trends.toml");

/// Which way a metric must move along a claim's conditions.
#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Larger at each later condition.
    Rising,
    /// Smaller at each later condition.
    Falling,
}

/// A metric reported beside a claim's primary one.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct Secondary {
    /// morphology.csv column (or `growth_rate`).
    pub metric: String,
    /// Claimed direction.
    pub direction: Direction,
    /// What it is.
    pub note: String,
}

/// One claim of the paper.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    /// Letter.
    pub id: String,
    /// The claim in words.
    pub claim: String,
    /// Where the paper makes it.
    pub source: String,
    /// Preset names, in the order along which the metric must move.
    pub conditions: Vec<String>,
    /// The paper's panel times compared, one time per condition [time from inoculation].
    pub times: Vec<Vec<f64>>,
    /// The primary metric.
    pub metric: String,
    /// Its claimed direction.
    pub direction: Direction,
    /// Why this metric.
    pub reason: String,
    /// Metrics reported beside it.
    #[serde(default)]
    pub secondary: Vec<Secondary>,
}

/// The spec's claims and variants (its other tables are the harness's).
#[derive(Deserialize)]
struct Declared {
    claim: Vec<Claim>,
    variant: Vec<Variant>,
}

fn declared() -> Declared {
    toml::from_str(SPEC).expect("validation/trends.toml declares its claims and variants")
}

/// The declared claims.
pub fn claims() -> Vec<Claim> {
    declared().claim
}

/// The distinct presets the claims compare, in the order they first appear.
pub fn claim_presets() -> Vec<String> {
    let mut presets: Vec<String> = Vec::new();
    for p in claims().into_iter().flat_map(|c| c.conditions) {
        if !presets.contains(&p) {
            presets.push(p);
        }
    }
    presets
}

/// The morphology time series of one run.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Preset name.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// Column names of morphology.csv, plus `growth_rate`.
    pub header: Vec<String>,
    /// One row per output, in time order.
    pub rows: Vec<Vec<f64>>,
}

impl Series {
    /// Reads morphology.csv text; adds `growth_rate` = biovolume / time (NaN at time 0).
    pub fn parse(preset: &str, seed: u64, text: &str) -> Result<Series, String> {
        let mut lines = text.lines();
        let mut header: Vec<String> =
            lines.next().ok_or("empty morphology.csv")?.split(',').map(str::to_string).collect();
        header.push("growth_rate".into());
        let mut s = Series { preset: preset.into(), seed, header, rows: Vec::new() };
        let (t, b) = (s.column("time"), s.column("biovolume"));
        for line in lines {
            let mut row: Vec<f64> = line.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
            let rate = match (t, b) {
                (Some(t), Some(b)) if row[t] > 0.0 => row[b] / row[t],
                _ => f64::NAN,
            };
            row.push(rate);
            s.rows.push(row);
        }
        Ok(s)
    }

    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The last value of a column.
    pub fn last(&self, name: &str) -> f64 {
        self.column(name).and_then(|c| self.rows.last().map(|r| r[c])).unwrap_or(f64::NAN)
    }

    /// The first time at which the biofilm spans the channel; NaN when it never does.
    pub fn blocked_at(&self) -> f64 {
        match (self.column("time"), self.column("blocked")) {
            (Some(t), Some(b)) => self.rows.iter().find(|r| r[b] > 0.5).map_or(f64::NAN, |r| r[t]),
            _ => f64::NAN,
        }
    }

    fn blocked(&self, row: usize) -> bool {
        self.column("blocked").is_some_and(|c| self.rows[..=row].iter().any(|r| r[c] > 0.5))
    }

    /// `metric` at time `t` (an output time), unless the channel is blocked by then.
    pub fn at_time(&self, metric: &str, t: f64) -> Result<f64, &'static str> {
        let (tc, mc) = (self.column("time").ok_or("no time")?, self.column(metric).ok_or("no such metric")?);
        let row = self.rows.iter().position(|r| (r[tc] - t).abs() < 1e-6).ok_or("lack that time")?;
        if self.blocked(row) {
            return Err("blocked");
        }
        Ok(self.rows[row][mc])
    }

    /// The time at which the biovolume first reaches `b`, and `metric` there, both interpolated
    /// linearly between rows, unless the channel is blocked by then.
    pub fn at_biovolume(&self, metric: &str, b: f64) -> Result<(f64, f64), &'static str> {
        let (tc, bc) = (self.column("time").ok_or("no time")?, self.column("biovolume").ok_or("no biovolume")?);
        let mc = self.column(metric).ok_or("no such metric")?;
        let i = self.rows.iter().position(|r| r[bc] >= b).ok_or("never reached it")?;
        if self.blocked(i) {
            return Err("blocked");
        }
        if i == 0 {
            return Ok((self.rows[0][tc], self.rows[0][mc]));
        }
        let (r0, r1) = (&self.rows[i - 1], &self.rows[i]);
        let f = (b - r0[bc]) / (r1[bc] - r0[bc]);
        let t = r0[tc] + f * (r1[tc] - r0[tc]);
        if metric == "growth_rate" {
            return Ok((t, b / t));
        }
        Ok((t, r0[mc] + f * (r1[mc] - r0[mc])))
    }
}

/// How one step between consecutive conditions came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// In the claimed direction, significantly.
    Holds,
    /// Against it, significantly.
    Opposite,
    /// Neither.
    Unresolved,
    /// Too few values in a condition.
    Undetermined,
}

/// Mean, standard error and count of the values of one condition at one point.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Preset.
    pub condition: String,
    /// Values over seeds that exist there.
    pub values: Vec<f64>,
    /// Why the other seeds gave none (e.g. "blocked").
    pub missing: Vec<&'static str>,
}

impl Cell {
    /// Mean and standard error of the values.
    pub fn stats(&self) -> (f64, f64) {
        mean_and_error(&self.values)
    }
}

/// One point at which a claim is judged: a panel (times) or a matched biovolume.
#[derive(Clone, Debug)]
pub struct Point {
    /// "t = 40, 120, 200" or "B = 1".
    pub label: String,
    /// One cell per condition.
    pub cells: Vec<Cell>,
    /// The steps between consecutive conditions.
    pub steps: Vec<Step>,
}

/// The test of one step from `a` to `b` in `direction`, with at least `min_seeds` values each.
pub fn step(a: &[f64], b: &[f64], direction: Direction, min_seeds: usize) -> Step {
    if a.len() < min_seeds.max(2) || b.len() < min_seeds.max(2) {
        return Step::Undetermined;
    }
    let ((ma, ea), (mb, eb)) = (mean_and_error(a), mean_and_error(b));
    let d = if direction == Direction::Rising { mb - ma } else { ma - mb };
    let se = ea.hypot(eb);
    if !d.is_finite() || !se.is_finite() {
        return Step::Undetermined;
    }
    if se == 0.0 {
        return if d > 0.0 {
            Step::Holds
        } else if d < 0.0 {
            Step::Opposite
        } else {
            Step::Unresolved
        };
    }
    // Welch-Satterthwaite degrees of freedom.
    let nu = se.powi(4) / (ea.powi(4) / (a.len() - 1) as f64 + eb.powi(4) / (b.len() - 1) as f64);
    let t = StudentsT::new(0.0, 1.0, nu.max(1.0)).map(|s| s.inverse_cdf(0.975)).unwrap_or(f64::INFINITY);
    if d > t * se {
        Step::Holds
    } else if -d > t * se {
        Step::Opposite
    } else {
        Step::Unresolved
    }
}

fn point(
    label: String,
    series: &[Series],
    conditions: &[String],
    direction: Direction,
    min_seeds: usize,
    value: impl Fn(&Series, usize) -> Result<f64, &'static str>,
) -> Point {
    let cells: Vec<Cell> = conditions
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut cell = Cell { condition: c.clone(), values: Vec::new(), missing: Vec::new() };
            for s in series.iter().filter(|s| &s.preset == c) {
                match value(s, i) {
                    Ok(v) if v.is_finite() => cell.values.push(v),
                    Ok(_) => cell.missing.push("had it undefined"),
                    Err(why) => cell.missing.push(why),
                }
            }
            cell
        })
        .collect();
    let steps = cells.windows(2).map(|w| step(&w[0].values, &w[1].values, direction, min_seeds)).collect();
    Point { label, cells, steps }
}

/// A claim's metric judged at every point.
#[derive(Clone, Debug)]
pub struct Judged {
    /// The metric.
    pub metric: String,
    /// The direction tested.
    pub direction: Direction,
    /// At the paper's panel times.
    pub panels: Vec<Point>,
    /// At matched biovolume.
    pub matched: Vec<Point>,
}

/// `metric` along `claim`'s conditions in `direction`, at its panel times (scaled) and at the
/// matched biovolumes of `judging`.
pub fn judge(claim: &Claim, metric: &str, direction: Direction, series: &[Series], judging: &Judging) -> Judged {
    let (biovolumes, min_seeds) = (&judging.biovolumes, judging.min_seeds);
    let conditions = &claim.conditions;
    let panels = claim
        .times
        .iter()
        .map(|times| {
            let times: Vec<f64> = times.iter().map(|t| t * judging.scale).collect();
            let label = format!("t = {}", times.iter().map(|t| format!("{t}")).collect::<Vec<_>>().join(", "));
            point(label, series, conditions, direction, min_seeds, |s, i| s.at_time(metric, times[i]))
        })
        .collect();
    let matched = biovolumes
        .iter()
        .map(|&b| {
            point(format!("B = {b}"), series, conditions, direction, min_seeds, |s, _| {
                s.at_biovolume(metric, b).map(|v| v.1)
            })
        })
        .collect();
    Judged { metric: metric.into(), direction, panels, matched }
}

/// The verdict over the judged steps of `points` (see the spec's method), and the fraction of
/// judged steps that hold (NaN when none is judged).
pub fn verdict(points: &[Point]) -> (String, f64) {
    let steps: Vec<Step> =
        points.iter().flat_map(|p| p.steps.iter().copied()).filter(|s| *s != Step::Undetermined).collect();
    let holds = steps.iter().filter(|s| **s == Step::Holds).count();
    let opposite = steps.iter().filter(|s| **s == Step::Opposite).count();
    if steps.is_empty() {
        let cells = || points.iter().flat_map(|p| p.cells.iter());
        let most = cells().map(|c| c.values.len()).max().unwrap_or(0);
        let mut why = vec![if most < 2 {
            "at most one seed per condition, so no standard error".to_string()
        } else {
            "too few seeds with a value in some condition".to_string()
        }];
        let missing: std::collections::BTreeSet<&str> = cells().flat_map(|c| c.missing.iter().copied()).collect();
        why.extend(missing.into_iter().map(|m| format!("some seeds {m}")));
        return (format!("undetermined ({})", why.join("; ")), f64::NAN);
    }
    let word = match (holds, opposite) {
        (h, 0) if h == steps.len() => "reproduced",
        (0, 0) => "unresolved",
        (_, 0) => "partly",
        (0, _) => "contradicted",
        _ => "mixed",
    };
    (format!("{word} ({holds} of {} steps hold, {opposite} opposite)", steps.len()), holds as f64 / steps.len() as f64)
}

/// A model variant declared in the spec: a name, the config overrides that make it, and why.
#[derive(Deserialize, Clone, Debug)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Short name (a directory name).
    pub name: String,
    /// `key=value` overrides, as `--set`.
    pub set: Vec<String>,
    /// What it tests.
    pub reason: String,
}

/// The declared variants.
pub fn variants() -> Vec<Variant> {
    declared().variant
}

/// The judging parameters of one size of the spec (`[full]` or `[quick]`).
#[derive(Clone, Debug)]
pub struct Judging {
    /// Matched biovolumes [r_c].
    pub biovolumes: Vec<f64>,
    /// Values a condition needs for a step to be judged.
    pub min_seeds: usize,
    /// The runs' fraction of the paper's durations; the panel times are scaled by it.
    pub scale: f64,
}

impl Judging {
    /// From a size table of the spec.
    pub fn of(size: &toml::Table) -> Judging {
        let biovolumes = size
            .get("biovolumes")
            .and_then(|v| v.as_array())
            .map(|a| a.iter().filter_map(|x| x.as_float().or(x.as_integer().map(|i| i as f64))).collect())
            .unwrap_or_default();
        let min_seeds = size.get("min_seeds").and_then(|v| v.as_integer()).unwrap_or(3) as usize;
        let scale = size.get("scale").and_then(|v| v.as_float()).unwrap_or(1.0);
        Judging { biovolumes, min_seeds, scale }
    }

    /// The full size of the spec.
    pub fn full() -> Judging {
        let table: toml::Table = toml::from_str(SPEC).expect("validation/trends.toml parses");
        Judging::of(table.get("full").and_then(|v| v.as_table()).expect("[full]"))
    }
}

/// One claim's outcome: the primary metric and the secondary ones.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The claim.
    pub claim: Claim,
    /// The primary metric.
    pub primary: Judged,
    /// The secondary metrics, in the spec's order.
    pub secondary: Vec<(Secondary, Judged)>,
}

impl Outcome {
    /// The verdict at matched biovolume and the fraction of judged steps that hold there.
    pub fn verdict(&self) -> (String, f64) {
        verdict(&self.primary.matched)
    }
}

/// Every declared claim judged on `series`.
pub fn outcomes(series: &[Series], judging: &Judging) -> Vec<Outcome> {
    claims()
        .into_iter()
        .map(|c| {
            let primary = judge(&c, &c.metric, c.direction, series, judging);
            let secondary =
                c.secondary.iter().map(|s| (s.clone(), judge(&c, &s.metric, s.direction, series, judging))).collect();
            Outcome { claim: c, primary, secondary }
        })
        .collect()
}

fn step_word(s: &Step) -> &'static str {
    match s {
        Step::Holds => "holds",
        Step::Opposite => "opposite",
        Step::Unresolved => "unresolved",
        Step::Undetermined => "undetermined",
    }
}

fn points_table(claim: &Claim, points: &[Point]) -> String {
    let mut s = format!(
        "| point | {} | steps |\n|---|{}---|\n",
        claim.conditions.join(" | "),
        "---|".repeat(claim.conditions.len())
    );
    for p in points {
        s.push_str(&format!("| {} |", p.label));
        for c in &p.cells {
            let (m, e) = c.stats();
            let missing =
                if c.missing.is_empty() { String::new() } else { format!("; {} {}", c.missing.len(), c.missing[0]) };
            s.push_str(&format!(" {m:.3} +- {e:.3} (n = {}{missing}) |", c.values.len()));
        }
        s.push_str(&format!(" {} |\n", p.steps.iter().map(step_word).collect::<Vec<_>>().join(", ")));
    }
    s
}

/// The claims as Markdown: a summary table, then per claim its metric, reason, values over seeds at
/// every point, verdicts, and the secondary metrics' verdicts.
pub fn markdown(outcomes: &[Outcome]) -> String {
    let dir = |d: Direction| if d == Direction::Rising { "rises" } else { "falls" };
    let mut s =
        String::from("| claim | declared metric | at matched biovolume | at the panel times |\n|---|---|---|---|\n");
    for o in outcomes {
        s.push_str(&format!(
            "| ({}) {} | {} {} | {} | {} |\n",
            o.claim.id,
            o.claim.claim,
            o.primary.metric,
            dir(o.primary.direction),
            o.verdict().0,
            verdict(&o.primary.panels).0
        ));
    }
    for o in outcomes {
        let c = &o.claim;
        s.push_str(&format!(
            "\n### ({}) {}\n\nMetric: `{}` {} along {} ({}). Why: {}\n\n",
            c.id,
            c.claim,
            c.metric,
            dir(c.direction),
            c.conditions.join(", "),
            c.source,
            c.reason
        ));
        s.push_str(&points_table(c, &o.primary.matched));
        s.push_str(&points_table(c, &o.primary.panels).lines().skip(2).map(|l| format!("{l}\n")).collect::<String>());
        s.push_str(&format!(
            "\nVerdict at matched biovolume: {}; at the panel times: {}.\n\n| secondary metric | at matched biovolume | at the panel times |\n|---|---|---|\n",
            o.verdict().0,
            verdict(&o.primary.panels).0
        ));
        for (sec, j) in &o.secondary {
            s.push_str(&format!(
                "| `{}` {} ({}) | {} | {} |\n",
                sec.metric,
                dir(sec.direction),
                sec.note,
                verdict(&j.matched).0,
                verdict(&j.panels).0
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_declares_every_claim_with_a_metric_and_a_reason() {
        let all = claims();
        assert_eq!(all.iter().map(|c| c.id.as_str()).collect::<Vec<_>>(), ["a", "b", "c", "d", "e", "f"]);
        for c in &all {
            assert!(c.reason.len() > 20 && c.times.iter().all(|t| t.len() == c.conditions.len()), "{c:?}");
        }
    }

    #[test]
    fn every_variant_is_a_valid_config_of_every_claim_preset() {
        for v in variants() {
            for p in claim_presets() {
                let c = crate::config::presets::preset(&p).expect("preset").with_overrides(&v.set);
                assert!(c.is_ok_and(|c| c != crate::config::presets::preset(&p).unwrap()), "{} on {p}", v.name);
            }
        }
    }

    #[test]
    fn steps_need_their_statistics() {
        let up = Direction::Rising;
        assert_eq!(step(&[1.0, 1.1, 0.9], &[2.0, 2.1, 1.9], up, 3), Step::Holds);
        assert_eq!(step(&[2.0, 2.1, 1.9], &[1.0, 1.1, 0.9], up, 3), Step::Opposite);
        assert_eq!(step(&[1.0, 2.0, 0.0], &[1.5, 2.5, 0.5], up, 3), Step::Unresolved);
        assert_eq!(step(&[1.0, 1.1], &[2.0, 2.1], up, 3), Step::Undetermined, "two seeds");
        assert_eq!(step(&[1.0], &[2.0], up, 1), Step::Undetermined, "no standard error from one seed");
        // Equal spreads of three: Welch's nu = 4 and t(0.975, 4) = 2.776, so a difference of
        // 2.7 combined standard errors does not hold and 2.9 does.
        let a = [1.1, 1.0, 0.9];
        let se = mean_and_error(&a).1 * 2f64.sqrt();
        let b = |k: f64| a.map(|v| v + k * se);
        assert_eq!(step(&a, &b(2.7), up, 3), Step::Unresolved);
        assert_eq!(step(&a, &b(2.9), up, 3), Step::Holds);
    }

    #[test]
    fn series_are_read_at_times_and_at_matched_biovolume_until_blocked() {
        let text = "time,biovolume,surface_to_biovolume,blocked\n10,0.5,4,0\n20,1.5,2,0\n30,3,1,1\n";
        let s = Series::parse("fig2", 1, text).unwrap();
        assert_eq!(s.at_time("surface_to_biovolume", 20.0), Ok(2.0));
        assert_eq!(s.at_time("growth_rate", 20.0), Ok(1.5 / 20.0));
        assert_eq!(s.at_time("surface_to_biovolume", 30.0), Err("blocked"));
        assert_eq!(s.at_biovolume("surface_to_biovolume", 1.0), Ok((15.0, 3.0)));
        assert_eq!(s.at_biovolume("growth_rate", 1.0), Ok((15.0, 1.0 / 15.0)));
        assert_eq!(s.at_biovolume("surface_to_biovolume", 2.0), Err("blocked"));
        assert_eq!(s.at_biovolume("surface_to_biovolume", 9.0), Err("never reached it"));
    }

    #[test]
    fn verdicts_count_judged_steps() {
        let p = |steps: Vec<Step>| Point { label: String::new(), cells: Vec::new(), steps };
        assert!(verdict(&[p(vec![Step::Holds, Step::Holds])]).0.starts_with("reproduced"));
        assert!(verdict(&[p(vec![Step::Holds, Step::Unresolved])]).0.starts_with("partly"));
        assert!(verdict(&[p(vec![Step::Opposite, Step::Unresolved])]).0.starts_with("contradicted"));
        assert!(verdict(&[p(vec![Step::Undetermined, Step::Undetermined])]).0.starts_with("undetermined"));
        let one_seed = Point {
            label: String::new(),
            cells: vec![Cell { condition: "fig2".into(), values: vec![1.0], missing: vec!["blocked"] }],
            steps: vec![Step::Undetermined],
        };
        let (word, fraction) = verdict(&[one_seed]);
        assert_eq!(word, "undetermined (at most one seed per condition, so no standard error; some seeds blocked)");
        assert!(fraction.is_nan());
        assert_eq!(verdict(&[p(vec![Step::Holds, Step::Opposite])]).1, 0.5);
    }
}
