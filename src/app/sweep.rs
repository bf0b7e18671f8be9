//! `biofilm-dpd sweep`: a grid of parameter values (and seeds) run in parallel, the final
//! morphology of each run in one CSV, and a phase diagram of compactness and growth rate.

use crate::app::run::{Progress, run};
use crate::config::Config;
use crate::io::output::write_atomic;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One swept parameter: a config key and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Dotted config key (`k4` and `body_force` are accepted for `biofilm.k4`, `dpd.body_force`).
    pub key: String,
    /// Values, as written.
    pub values: Vec<String>,
}

/// Parses `key=v1,v2,...`.
pub fn parse_axis(spec: &str) -> Result<Axis, String> {
    let (key, values) = spec
        .split_once('=')
        .ok_or_else(|| format!("invalid --grid {spec:?}: expected key=v1,v2,... e.g. k4=2,5,10"))?;
    let key = match key.trim() {
        "k4" => "biofilm.k4".to_string(),
        "body_force" | "g" => "dpd.body_force".to_string(),
        other => other.to_string(),
    };
    let values: Vec<String> = values.split(',').map(|v| v.trim().to_string()).filter(|v| !v.is_empty()).collect();
    if values.is_empty() {
        return Err(format!("invalid --grid {spec:?}: no values"));
    }
    Ok(Axis { key, values })
}

/// One finished point of the sweep.
#[derive(Clone, Debug)]
pub struct Point {
    /// The overrides of this point.
    pub overrides: Vec<(String, String)>,
    /// Seed.
    pub seed: u64,
    /// The run's configuration.
    pub config: Config,
    /// Final row of morphology.csv (header, values).
    pub morphology: Vec<(String, String)>,
    /// Final biofilm area over the growth time [r_c^2 / time].
    pub growth_rate: f64,
}

/// The growth number GR = k4 Pe_b / k2 of Eq. (14), with Pe_b = 1 / D and D the measured
/// substrate diffusivity of the DPD model.
pub fn growth_number(c: &Config) -> f64 {
    c.biofilm.k4 / (c.biofilm.k2 * crate::continuum::D_MEASURED)
}

/// Runs the grid (all combinations of the axes, times `seeds`) from `base` into `out/<point>/`,
/// writes `out/sweep.csv` and `out/phase.png`, and returns the CSV path.
pub fn sweep(base: &Config, axes: &[Axis], seeds: u64, out: &Path) -> Result<PathBuf, String> {
    let mut combos: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for axis in axes {
        combos = combos
            .into_iter()
            .flat_map(|c| {
                axis.values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((axis.key.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    // Validate every point before running any, so a bad value writes nothing.
    let mut jobs = Vec::new();
    for combo in &combos {
        let sets: Vec<String> = combo.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let config = base.with_overrides(&sets).map_err(|e| e.to_string())?;
        for seed in 1..=seeds {
            let mut c = config.clone();
            c.seed = seed;
            let name: Vec<String> =
                combo.iter().map(|(k, v)| format!("{}-{v}", k.rsplit('.').next().unwrap_or(k))).collect();
            jobs.push((combo.clone(), c, out.join(format!("{}_seed{seed}", name.join("_")))));
        }
    }
    let points: Vec<Result<Point, String>> = jobs
        .par_iter()
        .map(|(combo, config, dir)| {
            run(config, dir, Progress::Quiet, 1).map_err(|e| format!("{}: {e}", dir.display()))?;
            let text = std::fs::read_to_string(dir.join("morphology.csv"))
                .map_err(|e| format!("{}: no morphology.csv ({e}); sweeps need biofilm.enabled", dir.display()))?;
            let mut lines = text.lines();
            let header: Vec<String> = lines.next().unwrap_or("").split(',').map(String::from).collect();
            let last: Vec<String> = lines.last().unwrap_or("").split(',').map(String::from).collect();
            let morphology: Vec<(String, String)> = header.into_iter().zip(last).collect();
            let area =
                morphology.iter().find(|(h, _)| h == "area").and_then(|(_, v)| v.parse::<f64>().ok()).unwrap_or(0.0);
            Ok(Point {
                overrides: combo.clone(),
                seed: config.seed,
                config: config.clone(),
                growth_rate: area / config.run.duration,
                morphology,
            })
        })
        .collect();
    let points: Vec<Point> = points.into_iter().collect::<Result<_, _>>()?;
    let mut csv = String::new();
    let keys: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
    csv.push_str(&format!("{},seed,GR,growth_rate,", keys.join(",")));
    csv.push_str(&points[0].morphology.iter().map(|(h, _)| h.as_str()).collect::<Vec<_>>().join(","));
    csv.push('\n');
    for p in &points {
        let vals: Vec<&str> = p.overrides.iter().map(|(_, v)| v.as_str()).collect();
        let morph: Vec<&str> = p.morphology.iter().map(|(_, v)| v.as_str()).collect();
        csv.push_str(&format!(
            "{},{},{:.4},{:.5},{}\n",
            vals.join(","),
            p.seed,
            growth_number(&p.config),
            p.growth_rate,
            morph.join(",")
        ));
    }
    let path = out.join("sweep.csv");
    write_atomic(&path, csv.as_bytes()).map_err(|e| e.to_string())?;
    phase_diagram(&points, &out.join("phase.png"))?;
    Ok(path)
}

/// Two panels, compactness and growth rate, each point at (GR, g) coloured by its value (seed
/// means), drawn to `path` atomically.
fn phase_diagram(points: &[Point], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let mut cells: Vec<(f64, f64, f64, f64)> = Vec::new();
    for p in points {
        let (gr, g) = (growth_number(&p.config), p.config.dpd.body_force);
        if cells.iter().any(|c| c.0 == gr && c.1 == g) {
            continue;
        }
        let same: Vec<&Point> =
            points.iter().filter(|q| growth_number(&q.config) == gr && q.config.dpd.body_force == g).collect();
        let compact = same
            .iter()
            .map(|q| {
                q.morphology
                    .iter()
                    .find(|(h, _)| h == "compactness")
                    .and_then(|(_, v)| v.parse::<f64>().ok())
                    .unwrap_or(0.0)
            })
            .sum::<f64>()
            / same.len() as f64;
        let rate = same.iter().map(|q| q.growth_rate).sum::<f64>() / same.len() as f64;
        cells.push((gr, g, compact, rate));
    }
    let tmp = path.with_file_name(format!(".{}.tmp.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, (1000, 450)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, 2));
        let (gr_lo, gr_hi) = cells.iter().fold((f64::MAX, f64::MIN), |a, c| (a.0.min(c.0), a.1.max(c.0)));
        let (g_lo, g_hi) = cells.iter().fold((f64::MAX, f64::MIN), |a, c| (a.0.min(c.1), a.1.max(c.1)));
        for (k, (panel, title)) in panels.iter().zip(["compactness", "growth rate [r_c^2/time]"]).enumerate() {
            let value = |c: &(f64, f64, f64, f64)| if k == 0 { c.2 } else { c.3 };
            let (v_lo, v_hi) = cells.iter().fold((f64::MAX, f64::MIN), |a, c| (a.0.min(value(c)), a.1.max(value(c))));
            let pad = |lo: f64, hi: f64| {
                if hi > lo { (lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)) } else { (lo - 1.0, hi + 1.0) }
            };
            let (x0, x1) = pad(gr_lo, gr_hi);
            let (y0, y1) = pad(g_lo, g_hi);
            let mut chart = ChartBuilder::on(panel)
                .caption(title, ("sans-serif", 20))
                .margin(15)
                .x_label_area_size(35)
                .y_label_area_size(50)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| e.to_string())?;
            chart.configure_mesh().x_desc("GR = k4 Pe_b / k2").y_desc("g").draw().map_err(|e| e.to_string())?;
            chart
                .draw_series(cells.iter().map(|c| {
                    let t = if v_hi > v_lo { (value(c) - v_lo) / (v_hi - v_lo) } else { 0.5 };
                    Circle::new((c.0, c.1), 14, crate::render::biomass_color(t).filled())
                }))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(cells.iter().map(|c| {
                    Text::new(format!("{:.2}", value(c)), (c.0, c.1), ("sans-serif", 13).into_font().color(&BLACK))
                }))
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("writing {}: {e}", path.display()))
}
