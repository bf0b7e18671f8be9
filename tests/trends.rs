//! The paper's claims at reduced size (the growth presets at 10% of the paper's time, 3 seeds),
//! judged on their declared metrics (`validation/trends.toml`). Asserted: what holds there, as a
//! guard against regressions of the model or the metrics:
//! - (a) surface / biovolume rises with k4 at every scaled panel time;
//! - (c) the live layer (90% depth) thins with k4 at every matched biovolume;
//! - (d) the growth rate rises with flow at the scaled t = 200 and 300 (at t = 100 the inoculum's
//!   first surge, while every particle holds c_s ~ 1, does not depend on the flow).
//!
//! The table of every claim is printed (see paper/REPRODUCTION.md for full size).

use biofilm_dpd::app::claims::{Judging, Series, Step, markdown, outcomes, verdict};
use biofilm_dpd::app::paper::run_all;
use biofilm_dpd::validation::spec;

#[test]
fn claims_that_hold_at_reduced_size() {
    let spec = spec("trends").unwrap();
    let seeds = spec.quick["seeds"].as_integer().unwrap() as u64;
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-trend-test-{}", std::process::id()));
    let results = run_all(&dir, &["fig2", "fig3", "fig4", "fig6-slow", "fig6-fast"], seeds, 0.1, 300, &[]).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let series: Vec<Series> = results.into_iter().map(|r| r.series).collect();
    let all = outcomes(&series, &Judging::of(&spec.quick));
    println!("{}", markdown(&all));
    let claim = |id: &str| all.iter().find(|o| o.claim.id == id).unwrap();
    let a = verdict(&claim("a").primary.panels).0;
    assert!(a.starts_with("reproduced"), "(a) at the panel times: {a}");
    let c = claim("c").verdict().0;
    assert!(c.starts_with("reproduced"), "(c) at matched biovolume: {c}");
    let d = &claim("d").primary.panels;
    for p in &d[1..] {
        assert!(p.steps.iter().all(|s| *s == Step::Holds), "(d) at {}: {:?}", p.label, p.steps);
    }
}
