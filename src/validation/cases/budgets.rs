//! The `budgets` case: the substrate and biomass budgets of a growth run.

use super::*;

/// Substrate and biomass budgets close to round-off at every step; the growth before decay is the
/// substrate consumed over k4 (Eqs. 19-20).
pub(super) fn budgets(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::particles::ParticleKind;
    let steps = param(size, "steps")? as u64;
    // (a) No reaction, fluctuating exchange on: total substrate constant.
    let mut c = equilibrium_box(size)?;
    c.substrate.enabled = true;
    c.substrate.alpha = 100.0;
    let mut sim = new_sim(&c)?;
    let total = |sim: &Simulation| Observables::measure(sim).substrate_total;
    let s0 = total(&sim);
    let mut closed: f64 = 0.0;
    for _ in 0..steps {
        sim.advance();
        closed = closed.max((total(&sim) - s0 - sim.budget.substrate_clamped).abs());
    }
    // (b) Growth channel: accumulation = inflow - consumption (+ clamping); biomass = grown - discarded.
    let mut g = preset("fig2").expect("preset exists");
    g.geometry.length = param(size, "length")?;
    g.geometry.width = param(size, "width")?;
    g.run.equilibration = 0.0;
    g.biofilm.initial_biomass = 0.9;
    let mut sim = new_sim(&g)?;
    sim.advance();
    let first = Observables::measure(&sim);
    let (mut substrate_gap, mut biomass_gap): (f64, f64) = (0.0, 0.0);
    for _ in 0..steps {
        sim.advance();
        let o = Observables::measure(&sim);
        let accumulation = o.substrate_total - first.substrate_total;
        let net = (o.substrate_inflow - first.substrate_inflow) - (o.substrate_consumed - first.substrate_consumed)
            + (o.substrate_clamped - first.substrate_clamped);
        substrate_gap = substrate_gap.max((accumulation - net).abs());
        let grown = (o.biomass_grown - first.biomass_grown) - (o.biomass_discarded - first.biomass_discarded);
        biomass_gap = biomass_gap.max((o.biomass_total - first.biomass_total - grown).abs());
    }
    let last = Observables::measure(&sim);
    let before_decay = (last.biomass_grown - first.biomass_grown) + (last.biomass_decayed - first.biomass_decayed);
    let from_uptake = (last.substrate_consumed - first.substrate_consumed) / g.biofilm.k4;
    let carriers = sim.particles.kind.iter().filter(|&&k| k != ParticleKind::Wall).count() as f64;
    Ok(vec![
        measured("closed", closed / carriers, 0.0),
        measured("open", substrate_gap / carriers, 0.0),
        measured("biomass", biomass_gap / carriers, 0.0),
        measured("spread", (last.biofilm_count - first.biofilm_count) as f64, 0.0),
        measured("consumed", last.substrate_consumed - first.substrate_consumed, 0.0),
        measured("growth_uptake", (before_decay - from_uptake) / from_uptake, 0.0),
    ])
}
