//! The `trends` case: the paper's claims over seeds.

use super::*;

/// The paper's claims (a)-(e) over seeds (see `paper.rs`): for each claim, the number of claimed
/// steps (of two) that hold by more than 2 combined standard errors.
pub(super) fn trends(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-trends-{}", std::process::id()));
    let presets = ["fig2", "fig3", "fig4", "fig6-slow", "fig6", "fig6-fast"];
    let results = crate::app::paper::run_all(&dir, &presets, param(size, "seeds")? as u64, param(size, "scale")?, 600);
    let _ = std::fs::remove_dir_all(&dir);
    let results = results?;
    Ok(crate::app::paper::trends(&results)
        .into_iter()
        .zip(["a", "b", "c", "d", "e"])
        .map(|(t, id)| measured(&format!("claim_{id}"), t.steps.iter().filter(|&&s| s).count() as f64, 0.0))
        .collect())
}
