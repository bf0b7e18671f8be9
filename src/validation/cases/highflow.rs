//! The `highflow` case: temperature, density and Mach number of the channel flows of Fig. 6, with
//! the slab estimator of the temperature separated from the fluid's own heating and the time step.

use super::*;
use crate::analysis::observables::slab_temperature;
use rayon::prelude::*;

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
            // The slab mean removes the flow; the shear left inside a slab of thickness h adds
            // (du/dy)^2 h^2 / 24 per degree of freedom.
            let (t1, th) =
                (slab_temperature(&sim, w.round() as usize), slab_temperature(&sim, (w / fine_slab).round() as usize));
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
