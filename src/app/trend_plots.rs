//! Plots of the claims' metrics: for each sweep (k4 and flow), every metric against time and
//! against biovolume, the seed mean of each condition with a band of +- one standard error,
//! drawn only where at least two seeds are unblocked.

use crate::analysis::stats::mean_and_error;
use crate::app::claims::Series;
use plotters::prelude::*;
use std::path::Path;

/// The metrics plotted, with their axis labels.
pub const METRICS: &[(&str, &str)] = &[
    ("biovolume", "biovolume [r_c]"),
    ("surface_to_biovolume", "surface / biovolume [1/r_c]"),
    ("roughness_ra", "roughness R_a*"),
    ("fractal_dimension", "fractal dimension"),
    ("live_depth_90", "live depth 90% [r_c]"),
    ("boundary_layer", "delta [r_c]"),
];

/// (x, mean, s.e.) of `metric` over the seeds of `preset`, at each output time (`by_biovolume`:
/// at a grid of biovolumes, where the biovolume itself is replaced by the time taken to reach
/// it), where at least two seeds have a value before blocking.
fn curve(series: &[Series], preset: &str, metric: &str, by_biovolume: bool) -> Vec<(f64, f64, f64)> {
    let runs: Vec<&Series> = series.iter().filter(|s| s.preset == preset).collect();
    let xs: Vec<f64> = if by_biovolume {
        (1..=60).map(|k| 0.1 * k as f64).collect()
    } else {
        runs.first()
            .and_then(|s| s.column("time").map(|c| s.rows.iter().map(|r| r[c]).filter(|t| *t > 0.0).collect()))
            .unwrap_or_default()
    };
    xs.into_iter()
        .filter_map(|x| {
            let v: Vec<f64> = runs
                .iter()
                .filter_map(|s| match (by_biovolume, metric) {
                    (true, "biovolume") => s.at_biovolume(metric, x).ok().map(|v| v.0),
                    (true, _) => s.at_biovolume(metric, x).ok().map(|v| v.1),
                    (false, _) => s.at_time(metric, x).ok(),
                })
                .filter(|v| v.is_finite())
                .collect();
            (v.len() >= 2).then(|| {
                let (m, e) = mean_and_error(&v);
                (x, m, e)
            })
        })
        .collect()
}

/// One PNG at `path`: a row per metric, time on the left and biovolume on the right, one colour
/// per condition of `conditions` (with its legend label).
pub fn plot_sweep(series: &[Series], conditions: &[(&str, &str)], title: &str, path: &Path) -> Result<(), String> {
    let colours = [RGBColor(31, 119, 180), RGBColor(255, 127, 14), RGBColor(44, 160, 44)];
    let tmp = path.with_file_name(format!(".{}.tmp.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, (1100, 260 * METRICS.len() as u32 + 40)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(|e| e.to_string())?;
        let panels = root.split_evenly((METRICS.len(), 2));
        for (k, panel) in panels.iter().enumerate() {
            let (metric, label) = METRICS[k / 2];
            let by_biovolume = k % 2 == 1;
            let curves: Vec<Vec<(f64, f64, f64)>> =
                conditions.iter().map(|(p, _)| curve(series, p, metric, by_biovolume)).collect();
            let all = curves.iter().flatten();
            let (x0, x1) = all.clone().fold((f64::MAX, f64::MIN), |a, c| (a.0.min(c.0), a.1.max(c.0)));
            let (y0, y1) = all.fold((f64::MAX, f64::MIN), |a, c| (a.0.min(c.1 - c.2), a.1.max(c.1 + c.2)));
            if x0 > x1 {
                continue;
            }
            let pad = 0.05 * (y1 - y0).max(1e-6);
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(55)
                .build_cartesian_2d(x0..x1.max(x0 + 1e-6), (y0 - pad)..(y1 + pad))
                .map_err(|e| e.to_string())?;
            let x_desc = if by_biovolume { "biovolume [r_c]" } else { "time from inoculation" };
            let y_desc = if by_biovolume && metric == "biovolume" { "time to reach it" } else { label };
            chart.configure_mesh().x_desc(x_desc).y_desc(y_desc).draw().map_err(|e| e.to_string())?;
            for ((c, (_, name)), colour) in curves.iter().zip(conditions).zip(colours) {
                let band: Vec<(f64, f64)> =
                    c.iter().map(|p| (p.0, p.1 + p.2)).chain(c.iter().rev().map(|p| (p.0, p.1 - p.2))).collect();
                chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.2)))).map_err(|e| e.to_string())?;
                let line = chart
                    .draw_series(LineSeries::new(c.iter().map(|p| (p.0, p.1)), colour.stroke_width(2)))
                    .map_err(|e| e.to_string())?;
                if k == 0 {
                    line.label(*name)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
                }
            }
            if k == 0 {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("writing {}: {e}", path.display()))
}

/// The two sweeps' plots, `out/trends-k4.png` and `out/trends-flow.png`.
pub fn plot_trends(series: &[Series], out: &Path) -> Result<(), String> {
    plot_sweep(
        series,
        &[("fig2", "k4 = 2"), ("fig3", "k4 = 5"), ("fig4", "k4 = 10")],
        "k4 sweep (g = 0.02): seed mean +- s.e., before blocking",
        &out.join("trends-k4.png"),
    )?;
    plot_sweep(
        series,
        &[("fig6-slow", "g = 0.005"), ("fig3", "g = 0.02"), ("fig6-fast", "g = 0.05")],
        "flow sweep (k4 = 5): seed mean +- s.e., before blocking",
        &out.join("trends-flow.png"),
    )
}
