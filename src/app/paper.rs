//! `biofilm-dpd paper`: every figure preset for several seeds, the panels at the paper's times,
//! a summary table of the morphology, and the paper's claims judged on the metrics declared in
//! `validation/trends.toml` (`claims.rs`).

use crate::analysis::stats::mean_and_error;
use crate::app::claims::{Judging, Series, markdown, outcomes};
use crate::app::run::{Progress, panel_steps, render_run, run};
use crate::config::Config;
use crate::config::presets::preset;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// The figure presets run by `paper`, in figure order.
/// `fig6` is not run: it is `fig3`'s configuration (Fig. 6b is fig3's panel at t = 300).
pub const PRESETS: &[&str] = &["fig2", "fig3", "fig4", "fig6-slow", "fig6-fast", "fig7"];

/// One run: its morphology over time and what the summary reports.
#[derive(Clone, Debug, Default)]
pub struct RunResult {
    /// Preset name.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// morphology.csv, every row.
    pub series: Series,
    /// Detachment events (deformable runs).
    pub detachments: usize,
    /// Wall-clock time of the run [s] (0 when an earlier finished run was reused).
    pub wall_seconds: f64,
}

impl RunResult {
    /// The last value of a morphology column (or `growth_rate`).
    pub fn value(&self, name: &str) -> f64 {
        self.series.last(name)
    }
}

/// The configuration of `name` with `seed`, its duration, output interval and panel times
/// shortened by `scale` (1 = the paper's run; the reduced trend test uses less).
pub fn figure_config(name: &str, seed: u64, scale: f64) -> Config {
    let mut c = preset(name).expect("figure preset exists");
    c.seed = seed;
    if scale < 1.0 {
        c.run.duration *= scale;
        c.output.interval = (c.output.interval * scale).max(c.dpd.dt);
        c.output.morphology_interval = (c.output.morphology_interval * scale).clamp(0.0, c.output.interval);
        if c.output.morphology_interval > 0.0 {
            c.output.morphology_interval = c.output.morphology_interval.max(c.dpd.dt);
        }
        c.output.panel_times.iter_mut().for_each(|t| *t *= scale);
    }
    c
}

/// Whether `dir` holds a finished run of `config`: its config.toml reads as the same
/// configuration and morphology.csv reaches the end of the run.
fn finished(dir: &Path, config: &Config) -> bool {
    let same = std::fs::read_to_string(dir.join("config.toml"))
        .ok()
        .and_then(|t| Config::from_toml(&t, "config.toml").ok())
        .is_some_and(|c| &c == config);
    same && std::fs::read_to_string(dir.join("morphology.csv"))
        .ok()
        .and_then(|t| Series::parse("", 0, &t).ok())
        .is_some_and(|s| s.last("time") >= config.run.duration - 1e-6)
}

/// Runs every (preset, seed) job under `out/<preset>/seed<k>` in parallel, at `scale` of the
/// paper's durations with the config `overrides` (`key=value`, as `--set`), renders the panels of
/// seed 1 at `width_px` (when it writes particle snapshots), and returns the results. A job whose directory already holds the same
/// finished run is read, not run again.
pub fn run_all(
    out: &Path,
    presets: &[&str],
    seeds: u64,
    scale: f64,
    width_px: u32,
    overrides: &[String],
) -> Result<Vec<RunResult>, String> {
    let jobs: Vec<(String, u64)> = presets.iter().flat_map(|p| (1..=seeds).map(move |s| (p.to_string(), s))).collect();
    let results: Vec<Result<RunResult, String>> = jobs
        .par_iter()
        .map(|(name, seed)| {
            let config =
                figure_config(name, *seed, scale).with_overrides(overrides).map_err(|e| format!("{name}: {e}"))?;
            let dir = out.join(name).join(format!("seed{seed}"));
            let mut wall_seconds = 0.0;
            if !finished(&dir, &config) {
                let summary = run(&config, &dir, Progress::Quiet, 1).map_err(|e| format!("{name} seed {seed}: {e}"))?;
                wall_seconds = summary.wall_seconds;
                if *seed == 1 && config.output.particles {
                    render_run(&dir, &panel_steps(&config), width_px)?;
                }
            }
            let path = dir.join("morphology.csv");
            let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let series = Series::parse(name, *seed, &text)?;
            let detachments = std::fs::read_to_string(dir.join("events.csv"))
                .map(|t| t.lines().filter(|l| l.contains(",detachment,")).count())
                .unwrap_or(0);
            Ok(RunResult { preset: name.clone(), seed: *seed, series, detachments, wall_seconds })
        })
        .collect();
    results.into_iter().collect()
}

/// Mean and standard error over seeds of `f` for `preset`.
pub fn stat(results: &[RunResult], preset: &str, f: impl Fn(&RunResult) -> f64) -> (f64, f64) {
    let v: Vec<f64> = results.iter().filter(|r| r.preset == preset).map(f).collect();
    mean_and_error(&v)
}

/// The summary as Markdown: a table per preset, then the claims judged on their declared metrics
/// (`claims.rs`).
pub fn summary_markdown(results: &[RunResult], seeds: u64, judging: &Judging) -> String {
    let mut s = format!(
        "# biofilm-dpd paper: summary over {seeds} seed(s)\n\nMean +- standard error over seeds at the end of each run.\n\n"
    );
    let columns = [
        "biofilm_count",
        "biomass",
        "biovolume",
        "mean_thickness",
        "surface_to_biovolume",
        "roughness_ra",
        "fractal_dimension",
        "compactness",
        "live_depth_90",
        "boundary_layer",
        "growth_rate",
    ];
    s.push_str("| preset | ");
    s.push_str(&columns.join(" | "));
    s.push_str(" | blocked | detachments | wall s |\n|");
    s.push_str(&"---|".repeat(columns.len() + 4));
    s.push('\n');
    let presets: Vec<&str> =
        results.iter().map(|r| r.preset.as_str()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    for p in PRESETS
        .iter()
        .copied()
        .filter(|p| presets.contains(p))
        .chain(presets.iter().copied().filter(|p| !PRESETS.contains(p)))
    {
        s.push_str(&format!("| {p} |"));
        for c in columns {
            let (m, e) = stat(results, p, |r| r.value(c));
            s.push_str(&format!(" {m:.3} +- {e:.3} |"));
        }
        let blocked: Vec<f64> =
            results.iter().filter(|r| r.preset == p).map(|r| r.series.blocked_at()).filter(|t| t.is_finite()).collect();
        let runs = results.iter().filter(|r| r.preset == p).count();
        let (d, _) = stat(results, p, |r| r.detachments as f64);
        let (w, _) = stat(results, p, |r| r.wall_seconds);
        let first = blocked.iter().cloned().fold(f64::NAN, f64::min);
        s.push_str(&format!(" {} of {runs} (first t = {first:.0}) | {d:.1} | {w:.0} |\n", blocked.len()));
    }
    let series: Vec<Series> = results.iter().map(|r| r.series.clone()).collect();
    s.push_str(&format!(
        "\n## Claims on their declared metrics (validation/trends.toml; matched biovolumes {:?} r_c, at least {} seeds)\n\n",
        judging.biovolumes, judging.min_seeds
    ));
    s.push_str(&markdown(&outcomes(&series, judging)));
    s
}

/// `biofilm-dpd paper`: runs everything into `out` (reusing finished runs) and writes
/// `out/summary.md` and the trend plots `out/trends-k4.png`, `out/trends-flow.png`; returns the
/// summary's path.
pub fn reproduce(out: &Path, seeds: u64) -> Result<PathBuf, String> {
    let results = run_all(out, PRESETS, seeds, 1.0, 1200, &[])?;
    let text = summary_markdown(&results, seeds, &Judging::full());
    let series: Vec<Series> = results.iter().map(|r| r.series.clone()).collect();
    crate::app::trend_plots::plot_trends(&series, out)?;
    let path = out.join("summary.md");
    crate::io::output::write_atomic(&path, text.as_bytes()).map_err(|e| e.to_string())?;
    Ok(path)
}
