//! The `determinism` case: bit-identical trajectories for repeats, thread counts, storage orders, skins and teams.

use super::*;

/// Bits of the whole state in id order, then of the five budgets.
fn fingerprint(sim: &Simulation) -> Vec<u64> {
    let p = &sim.particles;
    let mut out = Vec::with_capacity(p.len() * 7 + 5);
    for &k in &p.slots_by_id() {
        out.extend([p.x[k], p.y[k], p.vx[k], p.vy[k], p.c_s[k], p.c_b[k]].map(f64::to_bits));
        out.push(p.kind[k] as u64);
    }
    let b = &sim.budget;
    let budgets = [b.substrate_inflow, b.substrate_consumed, b.substrate_clamped, b.biomass_discarded, b.biomass_grown];
    out.extend(budgets.map(f64::to_bits));
    out
}

/// Bit-identical trajectories for repeats, thread counts and storage orders; other seeds differ.
pub(super) fn determinism(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let mut c = preset("fig2").expect("preset exists");
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    let steps = param(size, "steps")? as u64;
    c.run.equilibration = steps as f64 * c.dpd.dt / 2.0;
    c.run.duration = steps as f64 * c.dpd.dt / 2.0;
    c.output.panel_times.clear();
    let trajectory = |c: &Config, threads: usize, reverse: bool| -> Result<Vec<u64>, String> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| e.to_string())?;
        pool.install(|| {
            let mut sim = new_sim(c)?;
            let order: Vec<u32> = (0..sim.particles.len() as u32).rev().collect();
            for step in 0..steps {
                // Reversed at the start and again just after inoculation (until the next
                // re-sort), so that the biofilm's terms of the budgets come in another order.
                if reverse && (step == 0 || step == steps / 2 + 2) {
                    sim.permute_storage(&order);
                }
                sim.advance();
            }
            Ok(fingerprint(&sim))
        })
    };
    let differ = |a: &[u64], b: &[u64]| a.iter().zip(b).filter(|(x, y)| x != y).count() as f64;
    let reference = trajectory(&c, 1, false)?;
    let repeat = trajectory(&c, 1, false)?;
    let threads = trajectory(&c, 2, false)?;
    let mut resorted = c.clone();
    resorted.run.resort_interval = 7;
    let storage = trajectory(&resorted, 2, true)?;
    let mut other = c.clone();
    other.seed += 1;
    let other = trajectory(&other, 1, false)?;
    let same_positions = (0..reference.len() / 7).filter(|&k| reference[7 * k] == other[7 * k]).count();
    // The deformable biofilm (moving biofilm particles with the bond forces of Eq. 22).
    let mut deformable = c.clone();
    deformable.biofilm.deformable = true;
    let soft_reference = trajectory(&deformable, 1, false)?;
    deformable.run.resort_interval = 7;
    let soft_other = trajectory(&deformable, 2, true)?;
    // The Verlet list: rebuilt every step (skin 0) and rarely (skin 1) against the default.
    let mut no_skin = c.clone();
    no_skin.run.neighbour_skin = 0.0;
    let mut wide_skin = c.clone();
    wide_skin.run.neighbour_skin = 1.0;
    let skin_differ =
        differ(&reference, &trajectory(&no_skin, 1, false)?) + differ(&reference, &trajectory(&wide_skin, 2, false)?);
    // A run's team of two threads (each thread goes on from its share of the pairs to its chunk
    // in the same phase; steps are fused where nothing happens between them, in poiseuille), in
    // a channel long enough for one chunk per thread, against single steps on one thread.
    let mut team_differ = 0.0;
    for name in ["fig2", "poiseuille"] {
        let mut long = preset(name).expect("preset exists");
        long.geometry.length = param(size, "team_length")?;
        (long.run.equilibration, long.run.duration) = (c.run.equilibration, c.run.duration);
        long.output.panel_times.clear();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().map_err(|e| e.to_string())?;
        let team = pool.install(|| -> Result<Vec<u64>, String> {
            let mut sim = new_sim(&long)?;
            if crate::engine::state::chunk_len(sim.particles.len()) == sim.particles.len() {
                return Err(format!("team_length {} gives one chunk: at least 2,048 particles", long.geometry.length));
            }
            crate::engine::team::with_team(2, || sim.advance_by(steps));
            Ok(fingerprint(&sim))
        })?;
        team_differ += differ(&trajectory(&long, 1, false)?, &team);
    }
    Ok(vec![
        measured("repeat", differ(&reference, &repeat), 0.0),
        measured("threads", differ(&reference, &threads), 0.0),
        measured("storage", differ(&reference, &storage), 0.0),
        measured("other_seed", same_positions as f64, 0.0),
        measured("deformable", differ(&soft_reference, &soft_other), 0.0),
        measured("skin", skin_differ, 0.0),
        measured("team", team_differ, 0.0),
    ])
}
