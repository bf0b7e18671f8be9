//! The `trends` case: the paper's claims over seeds, on their declared metrics.

use super::*;
use crate::app::claims::{Judging, Series, claim_presets, markdown, outcomes};

/// The claims (a)-(f) (`app/claims.rs`): for each, the fraction of judged steps at matched
/// biovolume that hold; the table of every value and verdict is printed beside the rows.
pub(super) fn trends(size: &toml::Table) -> Result<(Vec<Measurement>, Option<String>), String> {
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-trends-{}", std::process::id()));
    let presets = claim_presets();
    let names: Vec<&str> = presets.iter().map(String::as_str).collect();
    let results =
        crate::app::paper::run_all(&dir, &names, param(size, "seeds")? as u64, param(size, "scale")?, 600, &[]);
    let _ = std::fs::remove_dir_all(&dir);
    let series: Vec<Series> = results?.into_iter().map(|r| r.series).collect();
    let all = outcomes(&series, &Judging::of(size));
    let rows = all.iter().map(|o| measured(&format!("claim_{}", o.claim.id), o.verdict().1, 0.0)).collect();
    Ok((rows, Some(format!("trends: the claims on their declared metrics\n\n{}", markdown(&all)))))
}
