//! The `neighbours` case: the pair list and the pass against all-pairs references.

use super::*;

/// Cell-list pairs, forces, bond forces and exchange rates against the all-pairs reference, in
/// every instruction set the CPU offers: a channel without substrate (poiseuille), a periodic box
/// with fluctuating exchange across its boundaries, a channel with a fixed biofilm slab (fig2) and
/// one with a bonded, moving slab (fig7); c_s varies in space so that pairs exchange substrate.
pub(super) fn neighbours(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::engine::simd::Instructions;
    use crate::particles::ParticleKind;
    let (mut worst_force, mut worst_rate, mut worst_bond, mut bond_scale, mut missing) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0);
    for k in 0..param(size, "configurations")? as u64 {
        for name in ["poiseuille", "equilibrium", "fig2", "fig7"] {
            let mut c = preset(name).expect("preset exists");
            c.seed = 100 + k;
            c.geometry.length = param(size, "length")?;
            c.geometry.width = param(size, "width")?;
            c.geometry.wall_relaxation = 0.0;
            if name == "equilibrium" {
                (c.substrate.enabled, c.substrate.alpha) = (true, 1.0);
            }
            let mut sim = new_sim(&c)?;
            if c.biofilm.enabled {
                sim.place_biofilm(|x, y| y < 2.0 && (2.0..6.0).contains(&x), 1.0);
            }
            let p = &mut sim.particles;
            for q in 0..p.len() {
                if p.kind[q] != ParticleKind::Wall && c.substrate.enabled {
                    p.c_s[q] = (0.7 * p.x[q] + 0.3 * p.y[q]).sin().abs();
                }
            }
            for _ in 0..param(size, "steps")? as u64 {
                sim.advance();
            }
            for &instructions in Instructions::available() {
                let r = sim.reference_check(instructions);
                worst_force = worst_force.max(r.force_difference);
                worst_rate = worst_rate.max(r.rate_difference);
                worst_bond = worst_bond.max(r.bond_difference);
                bond_scale = bond_scale.max(r.bond_scale);
                missing += r.missing_pairs;
            }
        }
    }
    Ok(vec![
        measured("pair_mismatch", missing as f64, 0.0),
        measured("force_difference", worst_force, 0.0),
        measured("rate_difference", worst_rate, 0.0),
        measured("bond_difference", worst_bond, 0.0),
        measured("bond_scale", bond_scale, 0.0),
    ])
}
