//! The paper's claim (d), growth rate rising with flow, at reduced size: the three Fig. 6 presets at
//! 10% of the paper's time (2 seeds). Claim (a) is printed for reference: it is not reproduced even
//! at full size (see paper/REPRODUCTION.md), so it is not asserted.

use biofilm_dpd::app::paper::{run_all, trends};

#[test]
fn growth_rate_rises_with_flow_at_reduced_size() {
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-trend-test-{}", std::process::id()));
    let results = run_all(&dir, &["fig2", "fig3", "fig6-slow", "fig6", "fig6-fast"], 2, 0.1, 300).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let all = trends(&results);
    for t in &all {
        println!("{} {}: {:?} steps {:?}", t.label, t.claim, t.values, t.steps);
    }
    let d = all.iter().find(|t| t.label == "(d)").unwrap();
    assert_eq!(d.values.len(), 3);
    assert!(d.holds(), "growth rate does not rise with flow: {:?}", d.values);
}
