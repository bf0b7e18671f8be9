//! The `detachment` case: detachment events of the deformable biofilm.

use super::*;

/// Detachment events of a `fig7` run (g = 0.005, deformable biofilm) with bond and adhesion
/// strengths `s_bb`, `s_bw` [energy / r_c], recorded as the run driver does (fragments at every
/// output interval, `FragmentTracker`): (all events, events of fragments of two or more particles).
fn detachment_events(size: &toml::Table, s_bb: f64, s_bw: f64, seed: u64) -> Result<(usize, usize), String> {
    use crate::analysis::fragments::{FragmentTracker, find_fragments};
    let mut c = preset("fig7").expect("preset exists");
    c.seed = seed;
    c.geometry.length = param(size, "length")?;
    c.run.equilibration = param(size, "equilibration")?;
    c.run.duration = param(size, "duration")?;
    c.output.panel_times.clear();
    c.biofilm.s_bb = s_bb;
    c.biofilm.s_bw = s_bw;
    let mut sim = new_sim(&c)?;
    let every = (c.output.interval / c.dpd.dt).round() as u64;
    let total = ((c.run.equilibration + c.run.duration) / c.dpd.dt).round() as u64;
    let mut tracker = FragmentTracker::default();
    for _ in 0..total {
        sim.advance();
        sim.step_health()?;
        if sim.step % every == 0 || sim.step == total {
            let b = &c.biofilm;
            let found = find_fragments(&sim.particles, &sim.cells(), &sim.domain, b.r_0, b.r_0_bw);
            tracker.record(sim.time(), &found, sim.particles.len());
        }
    }
    let size_of = |e: &String| e.rsplit(',').next().and_then(|s| s.parse::<usize>().ok()).unwrap_or(0);
    let events: Vec<&String> = tracker.events.iter().filter(|e| e.contains(",detachment,")).collect();
    Ok((events.len(), events.iter().filter(|e| size_of(e) >= 2).count()))
}

/// The Fig. 7 run at the default bond strength (S_bb = 2 S_ff) and in a stiff limit (S_bb = S_bw
/// = `stiff_s_bb`): detachment events summed over seeds.
pub(super) fn detachment(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let default = crate::config::Biofilm::default();
    let fig7 = preset("fig7").expect("preset exists");
    let stiff = param(size, "stiff_s_bb")?;
    let (mut soft_all, mut stiff_all, mut stiff_fragments) = (0, 0, 0);
    for seed in 1..=param(size, "seeds_default")? as u64 {
        soft_all += detachment_events(size, fig7.biofilm.s_bb, default.s_bw, seed)?.0;
    }
    for seed in 1..=param(size, "seeds_stiff")? as u64 {
        let (all, fragments) = detachment_events(size, stiff, stiff, seed)?;
        stiff_all += all;
        stiff_fragments += fragments;
    }
    Ok(vec![
        measured("default_events", soft_all as f64, 0.0),
        measured("stiff_fragments", stiff_fragments as f64, 0.0),
        measured("stiff_single", (stiff_all - stiff_fragments) as f64, 0.0),
    ])
}
