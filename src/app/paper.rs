//! `biofilm-dpd paper`: every figure preset for several seeds, the panels at the paper's times,
//! a summary table of the morphology, and the paper's qualitative claims as trend tests.
//!
//! A trend between two conditions counts when their seed means differ by more than 2 combined
//! standard errors; a claim over three conditions holds when both consecutive steps go the
//! claimed way and count.

use crate::analysis::stats::mean_and_error;
use crate::app::run::{Progress, panel_steps, render_run, run};
use crate::config::Config;
use crate::config::presets::preset;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// The figure presets run by `paper`, in figure order.
pub const PRESETS: &[&str] = &["fig2", "fig3", "fig4", "fig6-slow", "fig6", "fig6-fast", "fig7"];

/// Final morphology of one run, and its growth rate.
#[derive(Clone, Debug, Default)]
pub struct RunResult {
    /// Preset name.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// Final morphology.csv row, by column name.
    pub values: Vec<(String, f64)>,
    /// Biofilm area at the end over the time since inoculation [r_c^2 / time].
    pub growth_rate: f64,
    /// Detachment events (deformable runs).
    pub detachments: usize,
    /// Wall-clock time of the run [s].
    pub wall_seconds: f64,
}

impl RunResult {
    /// The value of a morphology column.
    pub fn value(&self, name: &str) -> f64 {
        self.values.iter().find(|(n, _)| n == name).map(|v| v.1).unwrap_or(f64::NAN)
    }
}

/// The configuration of `name` with `seed`, shortened by `scale` (1 = the paper's run; the
/// reduced trend test uses less), never below one output.
pub fn figure_config(name: &str, seed: u64, scale: f64) -> Config {
    let mut c = preset(name).expect("figure preset exists");
    c.seed = seed;
    if scale < 1.0 {
        c.run.duration *= scale;
        c.output.interval = c.output.interval.min(c.run.duration);
        c.output.panel_times.retain(|t| *t <= c.run.duration);
    }
    c
}

fn read_last_row(path: &Path) -> Result<Vec<(String, f64)>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty morphology.csv")?.split(',').collect();
    let last = lines.last().ok_or("morphology.csv has no rows")?;
    Ok(header.iter().zip(last.split(',')).map(|(h, v)| (h.to_string(), v.parse().unwrap_or(f64::NAN))).collect())
}

/// Runs every (preset, seed) job under `out/<preset>/seed<k>` in parallel, at `scale` of the
/// paper's durations, renders the panels of seed 1 at `width_px`, and returns the results.
pub fn run_all(out: &Path, presets: &[&str], seeds: u64, scale: f64, width_px: u32) -> Result<Vec<RunResult>, String> {
    let jobs: Vec<(String, u64)> = presets.iter().flat_map(|p| (1..=seeds).map(move |s| (p.to_string(), s))).collect();
    let results: Vec<Result<RunResult, String>> = jobs
        .par_iter()
        .map(|(name, seed)| {
            let config = figure_config(name, *seed, scale);
            let dir = out.join(name).join(format!("seed{seed}"));
            let summary = run(&config, &dir, Progress::Quiet, 1).map_err(|e| format!("{name} seed {seed}: {e}"))?;
            if *seed == 1 {
                render_run(&dir, &panel_steps(&config), width_px)?;
            }
            let values = read_last_row(&dir.join("morphology.csv"))?;
            let area = values.iter().find(|(n, _)| n == "area").map(|v| v.1).unwrap_or(0.0);
            let detachments = std::fs::read_to_string(dir.join("events.csv"))
                .map(|t| t.lines().filter(|l| l.contains(",detachment,")).count())
                .unwrap_or(0);
            Ok(RunResult {
                preset: name.clone(),
                seed: *seed,
                values,
                growth_rate: area / config.run.duration,
                detachments,
                wall_seconds: summary.wall_seconds,
            })
        })
        .collect();
    results.into_iter().collect()
}

/// Mean and standard error over seeds of `f` for `preset`.
pub fn stat(results: &[RunResult], preset: &str, f: impl Fn(&RunResult) -> f64) -> (f64, f64) {
    let v: Vec<f64> = results.iter().filter(|r| r.preset == preset).map(f).collect();
    mean_and_error(&v)
}

/// One claim of the paper as a trend over conditions.
#[derive(Clone, Debug)]
pub struct Trend {
    /// Label, e.g. "(a)".
    pub label: &'static str,
    /// The claim in words.
    pub claim: &'static str,
    /// (preset, mean, s.e.) per condition, in the claimed order.
    pub values: Vec<(String, f64, f64)>,
    /// Whether each consecutive step goes the claimed way by more than 2 combined s.e.
    pub steps: Vec<bool>,
}

impl Trend {
    /// Whether the claim holds.
    pub fn holds(&self) -> bool {
        self.steps.iter().all(|&s| s)
    }
}

fn trend(
    results: &[RunResult],
    label: &'static str,
    claim: &'static str,
    presets: &[&str],
    increasing: bool,
    f: impl Fn(&RunResult) -> f64 + Copy,
) -> Trend {
    let values: Vec<(String, f64, f64)> = presets
        .iter()
        .filter(|p| results.iter().any(|r| r.preset == **p))
        .map(|p| {
            let (m, e) = stat(results, p, f);
            (p.to_string(), m, e)
        })
        .collect();
    let steps = values
        .windows(2)
        .map(|w| {
            let d = if increasing { w[1].1 - w[0].1 } else { w[0].1 - w[1].1 };
            d > 2.0 * w[0].2.hypot(w[1].2)
        })
        .collect();
    Trend { label, claim, values, steps }
}

/// The paper's claims (a)-(e) evaluated on `results`.
pub fn trends(results: &[RunResult]) -> Vec<Trend> {
    let k4 = ["fig2", "fig3", "fig4"];
    let flow = ["fig6-slow", "fig6", "fig6-fast"];
    vec![
        trend(results, "(a)", "compactness falls from k4 = 2 to 5 to 10", &k4, false, |r| r.value("compactness")),
        trend(results, "(b)", "the concentration boundary layer thickens with k4", &k4, true, |r| {
            r.value("boundary_layer")
        }),
        trend(results, "(c)", "the live-layer thickness shrinks with k4", &k4, false, |r| r.value("live_layer")),
        trend(results, "(d)", "overall growth rate rises with flow (g = 0.005, 0.02, 0.05)", &flow, true, |r| {
            r.growth_rate
        }),
        trend(results, "(e)", "the structure is more compact at higher flow", &flow, true, |r| r.value("compactness")),
    ]
}

/// The summary as Markdown: a table per preset and the trend verdicts.
pub fn summary_markdown(results: &[RunResult], seeds: u64) -> String {
    let mut s = format!(
        "# biofilm-dpd paper: summary over {seeds} seed(s)\n\nMean +- standard error over seeds at the end of each run.\n\n"
    );
    let columns =
        ["biofilm_count", "biomass", "area", "max_height", "compactness", "roughness", "live_layer", "boundary_layer"];
    s.push_str("| preset | ");
    s.push_str(&columns.join(" | "));
    s.push_str(" | growth rate | detachments | wall s |\n|");
    s.push_str(&"---|".repeat(columns.len() + 4));
    s.push('\n');
    for p in PRESETS {
        if !results.iter().any(|r| r.preset == *p) {
            continue;
        }
        s.push_str(&format!("| {p} |"));
        for c in columns {
            let (m, e) = stat(results, p, |r| r.value(c));
            s.push_str(&format!(" {m:.3} +- {e:.3} |"));
        }
        let (g, ge) = stat(results, p, |r| r.growth_rate);
        let (d, _) = stat(results, p, |r| r.detachments as f64);
        let (w, _) = stat(results, p, |r| r.wall_seconds);
        s.push_str(&format!(" {g:.3} +- {ge:.3} | {d:.1} | {w:.0} |\n"));
    }
    s.push_str("\n## Claims as trends (a step counts when the means differ by > 2 s.e.)\n\n| claim | values | verdict |\n|---|---|---|\n");
    for t in trends(results) {
        let values: Vec<String> = t.values.iter().map(|(p, m, e)| format!("{p}: {m:.3} +- {e:.3}")).collect();
        let verdict = if t.holds() { "reproduced" } else { "not reproduced" };
        s.push_str(&format!("| {} {} | {} | {verdict} |\n", t.label, t.claim, values.join("; ")));
    }
    s
}

/// `biofilm-dpd paper`: runs everything into `out` and writes `out/summary.md`; returns its path.
pub fn reproduce(out: &Path, seeds: u64) -> Result<PathBuf, String> {
    let results = run_all(out, PRESETS, seeds, 1.0, 1200)?;
    let text = summary_markdown(&results, seeds);
    let path = out.join("summary.md");
    crate::io::output::write_atomic(&path, text.as_bytes()).map_err(|e| e.to_string())?;
    Ok(path)
}
