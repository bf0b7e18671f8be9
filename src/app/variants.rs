//! `biofilm-dpd paper --variants`: the model variants declared in `validation/trends.toml`, each
//! run over the claims' presets and judged like the default, in one table of variant x claim.

use crate::app::claims::{Judging, Series, claim_presets, claims, markdown, outcomes, variants};
use crate::app::paper::run_all;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// A variant's row: name, what it changes, a cell per claim, core seconds.
type VariantRow = (String, String, Vec<String>, f64);

/// The first word of a verdict and its fraction of steps that hold, for a table cell.
fn cell(verdict: &(String, f64)) -> String {
    let word = verdict.0.split(' ').next().unwrap_or("");
    if verdict.1.is_finite() { format!("{word} ({:.2})", verdict.1) } else { word.to_string() }
}

/// Runs the default (reusing `out/<preset>/seed<k>` where finished) and every variant (under
/// `out/variants/<name>`) for `seeds` seeds, writes each variant's claims to
/// `out/variants/<name>/claims.md` and the table to `out/variants.md`; returns its path.
pub fn run_variants(out: &Path, seeds: u64) -> Result<PathBuf, String> {
    let presets = claim_presets();
    let names: Vec<&str> = presets.iter().map(String::as_str).collect();
    let judging = Judging::full();
    let mut all: Vec<(String, String, PathBuf, Vec<String>)> =
        vec![("default".into(), "the defaults (the paper's choices)".into(), out.to_path_buf(), Vec::new())];
    for v in variants() {
        // Without particle snapshots (and so without panels): the claims need morphology.csv only.
        let set = v.set.iter().cloned().chain(["output.particles=false".to_string()]).collect();
        all.push((v.name.clone(), v.reason.clone(), out.join("variants").join(&v.name), set));
    }
    let judged: Vec<Result<VariantRow, String>> = all
        .par_iter()
        .map(|(name, reason, dir, set)| {
            let results = run_all(dir, &names, seeds, 1.0, 600, set)?;
            let wall: f64 = results.iter().map(|r| r.wall_seconds).sum();
            let series: Vec<Series> = results.into_iter().map(|r| r.series).collect();
            let outcomes = outcomes(&series, &judging);
            let text =
                format!("# Variant {name}: {reason}\n\nOverrides: {set:?}; {seeds} seeds.\n\n{}", markdown(&outcomes));
            crate::io::output::write_atomic(&dir.join(format!("claims-{name}.md")), text.as_bytes())
                .map_err(|e| e.to_string())?;
            let cells = outcomes.iter().map(|o| cell(&o.verdict())).collect();
            Ok((name.clone(), reason.clone(), cells, wall))
        })
        .collect();
    let ids: Vec<String> = claims().iter().map(|c| format!("({})", c.id)).collect();
    let mut s = format!(
        "# Variants x claims ({seeds} seeds; verdicts at matched biovolume, fraction of judged steps that hold)\n\n| variant | what it changes | {} | core s |\n|---|---|{}---|\n",
        ids.join(" | "),
        "---|".repeat(ids.len())
    );
    for j in judged {
        let (name, reason, cells, wall) = j?;
        s.push_str(&format!("| {name} | {reason} | {} | {wall:.0} |\n", cells.join(" | ")));
    }
    let path = out.join("variants.md");
    crate::io::output::write_atomic(&path, s.as_bytes()).map_err(|e| e.to_string())?;
    Ok(path)
}
