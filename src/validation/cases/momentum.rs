//! The `momentum` case: total momentum conserved by the pair forces.

use super::*;

/// Total momentum drift over 1000 steps without body force.
pub(super) fn momentum(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let mut sim = new_sim(&equilibrium_box(size)?)?;
    let start = Observables::measure(&sim);
    let n = sim.particles.len() as f64;
    let mut worst: f64 = 0.0;
    for _ in 0..param(size, "steps")? as u64 {
        sim.advance();
        let o = Observables::measure(&sim);
        worst = worst.max((o.momentum_x - start.momentum_x).hypot(o.momentum_y - start.momentum_y) / n);
    }
    // The same with half the box bonded deformable biofilm (Eq. 22 bonds, no body force).
    let mut c = equilibrium_box(size)?;
    c.biofilm.deformable = true;
    let half = c.geometry.length / 2.0;
    let mut sim = new_sim(&c)?;
    sim.place_biofilm(|x, _| x < half, 0.5);
    let start = Observables::measure(&sim);
    let mut bonded: f64 = 0.0;
    for _ in 0..param(size, "steps")? as u64 {
        sim.advance();
        let o = Observables::measure(&sim);
        bonded = bonded.max((o.momentum_x - start.momentum_x).hypot(o.momentum_y - start.momentum_y) / n);
    }
    Ok(vec![measured("momentum_drift", worst, 0.0), measured("momentum_drift_bonds", bonded, 0.0)])
}
