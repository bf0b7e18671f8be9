//! The `highflow` case: temperature, density and Mach number of the channel flows of Fig. 6, with
//! the slab estimator of the temperature separated from the fluid's own heating and the time step.

use super::*;
use crate::particles::ParticleKind;
use rayon::prelude::*;

/// Peculiar kinetic energy and degrees of freedom of the fluid against the mean velocity of
/// slabs of thickness `slab` [r_c] across the channel (the slab mean removes the flow; what is left
/// of the shear inside a slab adds g'^2 slab^2 / 24 per particle to the temperature).
fn peculiar(sim: &Simulation, slab: f64) -> (f64, f64) {
    let p = &sim.particles;
    let w = sim.config.geometry.width;
    let slabs = (w / slab).round().max(1.0) as usize;
    let mut sum = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); slabs];
    for k in (0..p.len()).filter(|&k| p.kind[k] == ParticleKind::Fluid) {
        let s = ((p.y[k].clamp(0.0, w) / w * slabs as f64) as usize).min(slabs - 1);
        let e = &mut sum[s];
        (e.0, e.1, e.2, e.3) = (e.0 + p.vx[k], e.1 + p.vy[k], e.2 + p.vx[k] * p.vx[k] + p.vy[k] * p.vy[k], e.3 + 1);
    }
    sum.iter().filter(|s| s.3 > 1).fold((0.0, 0.0), |(energy, dof), &(sx, sy, s2, n)| {
        (energy + s2 - (sx * sx + sy * sy) / n as f64, dof + 2.0 * (n - 1) as f64)
    })
}

/// What one run measured: temperature with 1 r_c slabs (as `observables.csv`), with thin slabs,
/// extrapolated to zero slab thickness, the bulk density / rho and u_max / c_T.
/// Temperatures as (mean, standard error over blocks).
struct Flow {
    coarse: (f64, f64),
    fine: (f64, f64),
    limit: (f64, f64),
    density: f64,
    mach: f64,
}

fn run_flow(size: &toml::Table, g: f64, dt: f64) -> Result<Flow, String> {
    let mut c = driven_channel(size, g)?;
    c.dpd.dt = dt;
    let w = c.geometry.width;
    let mut sim = new_sim(&c)?;
    advance_for(&mut sim, param(size, "equilibrate")?);
    let fine_slab = param(size, "fine_slab")?;
    let every = ((0.1 / dt).round() as u64).max(1);
    let (mut coarse, mut fine, mut limit) = (Vec::new(), Vec::new(), Vec::new());
    // The slab bias grows as the slab thickness squared: extrapolate from 1 and fine_slab to 0.
    let h2 = fine_slab * fine_slab;
    let mut profile = FieldAccumulator::new(&sim.domain, 1, (sim.domain.length[1] / 0.5).round() as usize);
    for _ in 0..(param(size, "measure")? / dt).round() as u64 {
        sim.advance();
        if sim.step.is_multiple_of(every) {
            let (e, d) = peculiar(&sim, 1.0);
            let (ef, df) = peculiar(&sim, fine_slab);
            let (t1, th) = (e / d, ef / df);
            coarse.push(t1);
            fine.push(th);
            limit.push(th - (t1 - th) * h2 / (1.0 - h2));
            profile.sample(&sim.particles);
        }
    }
    let blocks = param(size, "blocks")? as usize;
    let stats = |t: &[f64]| mean_and_error(&block_means(t, blocks));
    let (coarse, fine, limit) = (stats(&coarse), stats(&fine), stats(&limit));
    let bins = profile.mean();
    let bulk: Vec<f64> = bins.iter().filter(|b| b.y > 1.0 && b.y < w - 1.0).map(|b| b.density).collect();
    let u_max = bins.iter().filter(|b| b.y > 0.0 && b.y < w).map(|b| b.vx).fold(0.0, f64::max);
    let sound = (c.dpd.kbt + 2.0 * std::f64::consts::PI / 24.0 * c.dpd.a_ff * c.dpd.density).sqrt();
    Ok(Flow {
        coarse,
        fine,
        limit,
        density: bulk.iter().sum::<f64>() / bulk.len() as f64 / c.dpd.density,
        mach: u_max / sound,
    })
}

/// The three flows of Fig. 6 at each dt of the size table, in parallel.
pub(super) fn highflow(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let flows = [("slow", 0.005), ("mid", 0.02), ("fast", 0.05)];
    let dts = param_list(size, "dts")?;
    let jobs: Vec<(usize, usize)> = (0..flows.len()).flat_map(|f| (0..dts.len()).map(move |d| (f, d))).collect();
    let runs: Vec<Result<Flow, String>> = jobs.par_iter().map(|&(f, d)| run_flow(size, flows[f].1, dts[d])).collect();
    let mut out = Vec::new();
    let mut limits = vec![vec![(0.0, 0.0); dts.len()]; flows.len()];
    for (&(f, d), run) in jobs.iter().zip(runs) {
        let run = run?;
        let label = format!("{}_dt{d}", flows[f].0);
        limits[f][d] = run.limit;
        if d == 0 {
            out.push(measured(&format!("t_coarse_{}", flows[f].0), run.coarse.0, run.coarse.1));
            out.push(measured(&format!("t_fine_{}", flows[f].0), run.fine.0, run.fine.1));
            out.push(measured(&format!("density_{}", flows[f].0), run.density, 0.0));
            out.push(measured(&format!("mach_{}", flows[f].0), run.mach, 0.0));
        }
        out.push(measured(&format!("t_limit_{label}"), run.limit.0, run.limit.1));
    }
    for (f, (name, _)) in flows.iter().enumerate() {
        let (a, b) = (limits[f][0], limits[f][dts.len() - 1]);
        out.push(measured(&format!("t_dt_effect_{name}"), a.0 - b.0, a.1.hypot(b.1)));
    }
    Ok(out)
}
