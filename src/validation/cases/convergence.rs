//! The `convergence` case: growth results against the time step, for the default model and the
//! variants of the spreading rule and the kinetics, with the observed order and the Richardson
//! extrapolation; the table is printed with the report.

use super::*;
use crate::analysis::morphology::column_heights;
use crate::analysis::stats::mean_and_error;
use rayon::prelude::*;

/// The model variants, by name, as overrides of the preset (`default`: none).
const VARIANTS: &[(&str, &[&str])] = &[
    ("default", &[]),
    ("paper", &["biofilm.spreading=\"paper\"", "biofilm.kinetics=\"split\""]),
    ("paper-coupled", &["biofilm.spreading=\"paper\"", "biofilm.kinetics=\"coupled\""]),
    ("quantum", &["biofilm.spreading=\"quantum\"", "biofilm.kinetics=\"coupled\""]),
    ("divide", &["biofilm.spreading=\"divide\"", "biofilm.kinetics=\"coupled\""]),
    ("divide-split", &["biofilm.spreading=\"divide\"", "biofilm.kinetics=\"split\""]),
    // No growth: a fixed inoculum of full biomass takes up substrate; what remains is the fluid,
    // the exchange and the sink.
    ("fixed", &["biofilm.grow_biomass=false", "biofilm.initial_biomass=1.0"]),
];

/// The quantities measured at the end of each run, by name.
const METRICS: [&str; 4] = ["count", "biomass", "consumed", "height"];

/// One run's end state: biofilm particles, live biomass, substrate consumed since inoculation and
/// mean column height [r_c].
fn measure(sim: &Simulation) -> [f64; 4] {
    let o = Observables::measure(sim);
    let heights = column_heights(&sim.particles, &sim.domain, sim.config.dpd.density);
    let mean_height = heights.iter().sum::<f64>() / heights.len() as f64;
    [o.biofilm_count as f64, o.biomass_total, o.substrate_consumed, mean_height]
}

/// The names of a string-list parameter of a size table.
fn names(size: &toml::Table, key: &str) -> Result<Vec<String>, String> {
    match size.get(key) {
        Some(toml::Value::Array(a)) => {
            a.iter().map(|v| v.as_str().map(String::from).ok_or_else(|| format!("{key:?} must hold strings"))).collect()
        }
        _ => Err(format!("validation size table lacks list {key:?}")),
    }
}

/// Mean and standard error over seeds of each metric, for one preset, variant and dt.
type Cell = [(f64, f64); 4];

/// Observed order p = log2((Q1 - Q2) / (Q2 - Q3)) from the three finest of steps halving, and the
/// Richardson value Q3 + (Q3 - Q2) / (2^p - 1); with p undefined or outside [0.5, 4] (noise
/// dominates the differences) p is reported as NaN and first order is assumed for the value.
fn richardson(q: &[f64]) -> (f64, f64) {
    let n = q.len();
    if n < 3 {
        return (f64::NAN, f64::NAN);
    }
    let (q1, q2, q3) = (q[n - 3], q[n - 2], q[n - 1]);
    let p = ((q1 - q2) / (q2 - q3)).log2();
    let usable = p.is_finite() && (0.5..=4.0).contains(&p);
    let order = if usable { p } else { 1.0 };
    (if usable { p } else { f64::NAN }, q3 + (q3 - q2) / (2f64.powf(order) - 1.0))
}

/// The relative difference (a - b) / b of two means with standard errors, and its error.
fn relative(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let r = (a.0 - b.0) / b.0;
    (r, ((a.1 / b.0).powi(2) + (a.0 * b.1 / (b.0 * b.0)).powi(2)).sqrt())
}

/// Runs every preset and variant of the size table at every dt and seed, to the preset's duration
/// after inoculation; reports, per preset and metric, the relative difference between the largest
/// and the smallest dt for the default model (judged) and the paper's literal rule (reported),
/// and the fixed-biofilm uptake (reported); returns the full table as text.
pub(super) fn convergence(size: &toml::Table) -> Result<(Vec<Measurement>, String), String> {
    let presets = names(size, "presets")?;
    let variants = names(size, "variants")?;
    let dts = param_list(size, "dts")?;
    let seeds = param_list(size, "seeds")?;
    let mut jobs = Vec::new();
    for preset_name in &presets {
        let mut base = preset(preset_name).ok_or_else(|| format!("no preset {preset_name:?}"))?;
        base.geometry.length = param(size, "length")?;
        base.geometry.width = param(size, "width")?;
        base.run.equilibration = param(size, "equilibration")?;
        base.run.duration = param(size, &format!("{preset_name}_duration"))?;
        base.output.panel_times.clear();
        for variant in &variants {
            let sets = VARIANTS
                .iter()
                .find(|(name, _)| name == variant)
                .ok_or_else(|| format!("no variant {variant:?}"))?
                .1
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>();
            let config = base.with_overrides(&sets).map_err(|e| e.to_string())?;
            for &dt in &dts {
                for &seed in &seeds {
                    let mut c = config.clone();
                    (c.dpd.dt, c.seed) = (dt, seed as u64);
                    c.validate().map_err(|e| e.to_string())?;
                    jobs.push(c);
                }
            }
        }
    }
    // Each distinct configuration once (the default is one of the variants).
    let mut distinct: Vec<&Config> = Vec::new();
    let index: Vec<usize> = jobs
        .iter()
        .map(|c| {
            distinct.iter().position(|d| *d == c).unwrap_or_else(|| {
                distinct.push(c);
                distinct.len() - 1
            })
        })
        .collect();
    let results: Vec<Result<[f64; 4], String>> = distinct
        .par_iter()
        .map(|c| {
            let mut sim = new_sim(c)?;
            advance_for(&mut sim, c.run.equilibration + c.run.duration);
            Ok(measure(&sim))
        })
        .collect();
    let results: Vec<[f64; 4]> = results.into_iter().collect::<Result<_, _>>()?;
    let ends: Vec<[f64; 4]> = index.iter().map(|&k| results[k]).collect();
    // cells[preset][variant][dt]
    let mut runs = ends.chunks(seeds.len());
    let mut cells: Vec<Vec<Vec<Cell>>> = Vec::new();
    for _ in &presets {
        let mut by_variant = Vec::new();
        for _ in &variants {
            let by_dt: Vec<Cell> = (0..dts.len())
                .map(|_| {
                    let seeds = runs.next().expect("one chunk per cell");
                    std::array::from_fn(|m| mean_and_error(&seeds.iter().map(|r| r[m]).collect::<Vec<_>>()))
                })
                .collect();
            by_variant.push(by_dt);
        }
        cells.push(by_variant);
    }
    let mut table = format!(
        "dt convergence: means over seeds {seeds:?} (+- standard error), to the preset's duration after inoculation\n{:<6} {:<14} {:<9}",
        "preset", "variant", "metric"
    );
    for dt in &dts {
        table.push_str(&format!(" {:>20}", format!("dt = {dt}")));
    }
    table.push_str(&format!(" {:>7} {:>12} {:>18}\n", "order", "Richardson", "(Q(dt_0)-Q_min)/Q_min"));
    let mut out = Vec::new();
    for (p, preset_name) in presets.iter().enumerate() {
        for (v, variant) in variants.iter().enumerate() {
            for (m, metric) in METRICS.iter().enumerate() {
                let column: Vec<(f64, f64)> = cells[p][v].iter().map(|cell| cell[m]).collect();
                let means: Vec<f64> = column.iter().map(|c| c.0).collect();
                let (order, extrapolated) = richardson(&means);
                let (bias, error) = relative(column[0], column[column.len() - 1]);
                table.push_str(&format!("{preset_name:<6} {variant:<14} {metric:<9}"));
                for (mean, se) in &column {
                    table.push_str(&format!(" {:>20}", format!("{mean:.2} +- {se:.2}")));
                }
                table.push_str(&format!(
                    " {order:>7.2} {extrapolated:>12.2} {:>18}\n",
                    format!("{bias:+.3} +- {error:.3}")
                ));
                match variant.as_str() {
                    "default" => out.push(measured(&format!("{preset_name}_{metric}"), bias, error)),
                    "paper" => out.push(measured(&format!("{preset_name}_{metric}_paper"), bias, error)),
                    "fixed" if *metric == "consumed" => {
                        out.push(measured(&format!("{preset_name}_uptake_fixed"), bias, error))
                    }
                    _ => {}
                }
            }
        }
    }
    Ok((out, table))
}
