//! The `crossval` case: the DPD model against the continuum solver for a fixed biofilm mound.

use crate::analysis::fields::{Bin, FieldAccumulator};
use crate::analysis::stats::mean_and_error;
use crate::config::presets::preset;
use crate::continuum::{
    BinGrid, BinRow, CellKind, ContinuumParams, D_MEASURED, FlowField, Grid, Mask, NU_MEASURED, bin_fields,
    semicircle_mound, solve_flow, solve_substrate_steady, substrate_budget,
};
use crate::particles::ParticleKind;
use crate::sim::Simulation;
use crate::validation::{Measurement, measured, param};

/// Geometry of the cross-validation mound.
struct Mound {
    radius: f64,
    centre: f64,
}

impl Mound {
    /// Whether the bin centre `(x, y)` lies more than `margin` from the walls
    /// y = 0, `width` and from the mound surface.
    fn away(&self, x: f64, y: f64, width: f64, margin: f64) -> bool {
        let r = (x - self.centre).hypot(y);
        y > margin && y < width - margin && (r - self.radius).abs() > margin
    }
}

/// sqrt(sum (a - b)^2 / sum b^2) over the pairs.
fn relative_l2(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (a, b) in pairs {
        num += (a - b) * (a - b);
        den += b * b;
    }
    (num / den).sqrt()
}

/// Sets the fluid velocities to the thermal part plus the continuum flow and
/// every carrier's substrate to the continuum field (an initial guess only:
/// it shortens the viscous spin-up, the steady state does not depend on it).
fn start_from(sim: &mut Simulation, flow: &FlowField, c: &[f64], g_parabolic: (f64, f64)) {
    let grid = flow.grid;
    let (g, nu0) = g_parabolic;
    let w = grid.width;
    let p = &mut sim.particles;
    for k in 0..p.len() {
        if p.kind[k] == ParticleKind::Wall {
            continue;
        }
        let i = ((p.x[k] / grid.dx) as usize).min(grid.nx - 1);
        let j = ((p.y[k].max(0.0) / grid.dy) as usize).min(grid.ny - 1);
        p.c_s[k] = c[grid.cell(i, j)];
        if p.kind[k] == ParticleKind::Fluid {
            let (u, v) = flow.cell_velocity(i, j);
            p.vx[k] += u - g * p.y[k] * (w - p.y[k]) / (2.0 * nu0);
            p.vy[k] += v;
        }
    }
}

/// The DPD model and the continuum solver around the same fixed mound.
pub(super) fn crossval(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let (length, width) = (param(size, "length")?, param(size, "width")?);
    let mound = Mound { radius: param(size, "radius")?, centre: param(size, "centre")? };
    let margin = param(size, "margin")?;
    let mut c = preset("fig2").expect("preset exists");
    c.geometry.length = length;
    c.geometry.width = width;
    c.dpd.body_force = param(size, "body_force")?;
    c.biofilm.enabled = false;
    c.biofilm.grow_biomass = false;
    c.substrate.enabled = true;
    c.run.equilibration = 0.0;
    c.output.panel_times.clear();
    c.seed = param(size, "seed")? as u64;
    let (bx, by) = (param(size, "bins_x")? as usize, param(size, "bins_y")? as usize);

    // Continuum: steady flow and substrate with cells inside the mound biofilm.
    let params = ContinuumParams {
        length,
        width,
        nx: param(size, "continuum_nx")? as usize,
        ny: param(size, "continuum_ny")? as usize,
        nu: NU_MEASURED,
        diffusivity: D_MEASURED,
        body_force: c.dpd.body_force,
        k2: c.biofilm.k2,
        k3: c.biofilm.k3,
        k4: c.biofilm.k4,
        inlet_concentration: c.substrate.inlet_concentration,
        ..ContinuumParams::default()
    };
    let grid = Grid::from_params(&params);
    let mask: Mask = semicircle_mound(grid, mound.radius, mound.centre);
    let cb: Vec<f64> = mask.kinds.iter().map(|&k| if k == CellKind::Biofilm { 1.0 } else { 0.0 }).collect();
    let (flow, flow_report) = solve_flow(&params, &mask, None)?;
    let (conc, sub_report) = solve_substrate_steady(&params, &mask, &flow, &cb, None)?;
    let wall = c.geometry.wall_thickness;
    let bins = BinGrid { nx: bx, ny: by, x_lo: 0.0, x_hi: length, y_lo: -wall, y_hi: width + wall };
    let cont: Vec<BinRow> = bin_fields(&bins, &mask, &flow, &conc, &cb)?;

    // DPD: the same mound of fixed biofilm particles with c_b = 1.
    let mut sim = Simulation::new(&c).map_err(|e| e.to_string())?;
    let (r, xc) = (mound.radius, mound.centre);
    let placed = sim.place_biofilm(|x, y| (x - xc).powi(2) + y * y < r * r && y >= 0.0, 1.0);
    start_from(&mut sim, &flow, &conc, (c.dpd.body_force, c.run.nu_initial));
    let dt = c.dpd.dt;
    for _ in 0..(param(size, "equilibrate")? / dt).round() as u64 {
        sim.advance();
    }
    let every = param(size, "sample_every")? as u64;
    let half_steps = (0.5 * param(size, "average")? / dt).round() as u64;
    let mut halves: Vec<Vec<Bin>> = Vec::new();
    let mut uptake = Vec::new();
    let mut all = FieldAccumulator::new(&sim.domain, bx, by);
    for _ in 0..2 {
        let mut acc = FieldAccumulator::new(&sim.domain, bx, by);
        let consumed = sim.budget.substrate_consumed;
        for _ in 0..half_steps {
            sim.advance();
            if sim.step % every == 0 {
                acc.sample(&sim.particles);
                all.sample(&sim.particles);
            }
        }
        halves.push(acc.mean());
        uptake.push((sim.budget.substrate_consumed - consumed) / (half_steps as f64 * dt));
    }
    // The continuum's steady uptake (per unit depth, concentration x area / time) in particle
    // units: times the number density.
    let cont_uptake = substrate_budget(&params, &mask, &flow, &cb, &conc).consumption * c.dpd.density;
    let (uptake_ratio, uptake_err) = mean_and_error(&[uptake[0] / cont_uptake, uptake[1] / cont_uptake]);
    let dpd = all.mean();
    if dpd.len() != cont.len() {
        return Err("DPD and continuum bins differ".into());
    }
    let sel: Vec<usize> = (0..cont.len()).filter(|&k| mound.away(cont[k].x, cont[k].y, width, margin)).collect();
    let l2 = |f: &dyn Fn(&Bin) -> f64, g: &dyn Fn(&BinRow) -> f64, d: &[Bin]| {
        relative_l2(sel.iter().map(|&k| (f(&d[k]), g(&cont[k]))))
    };
    // Noise estimate of the full-window mean: half the L2 difference of the
    // two half-window means, relative to the continuum norm.
    let noise = |f: &dyn Fn(&Bin) -> f64, g: &dyn Fn(&BinRow) -> f64| {
        let den: f64 = sel.iter().map(|&k| g(&cont[k]).powi(2)).sum();
        let num: f64 = sel.iter().map(|&k| (f(&halves[0][k]) - f(&halves[1][k])).powi(2)).sum();
        0.5 * (num / den).sqrt()
    };
    let (dvx, cvx) = (|b: &Bin| b.vx, |b: &BinRow| b.vx);
    let (dcs, ccs) = (|b: &Bin| b.c_s, |b: &BinRow| b.c_s);
    let (ddep, cdep) = (|b: &Bin| 1.0 - b.c_s, |b: &BinRow| 1.0 - b.c_s);
    // Mean vx over the selected bins (flow-rate proxy) in each half and in the continuum.
    let mean_vx = |d: &[Bin]| sel.iter().map(|&k| d[k].vx).sum::<f64>() / sel.len() as f64;
    let cont_mean_vx = sel.iter().map(|&k| cont[k].vx).sum::<f64>() / sel.len() as f64;
    let (m0, m1) = (mean_vx(&halves[0]), mean_vx(&halves[1]));
    let (ratio, ratio_err) = mean_and_error(&[m0 / cont_mean_vx, m1 / cont_mean_vx]);
    let u_max = dpd.iter().filter(|b| b.y > 0.0 && b.y < width).map(|b| b.vx).fold(0.0, f64::max);
    let sound = (c.dpd.kbt + 2.0 * std::f64::consts::PI / 24.0 * c.dpd.a_ff * c.dpd.density).sqrt();
    Ok(vec![
        measured("vx_l2", l2(&dvx, &cvx, &dpd), noise(&dvx, &cvx)),
        measured("cs_l2", l2(&dcs, &ccs, &dpd), noise(&dcs, &ccs)),
        measured("depletion_l2", l2(&ddep, &cdep, &dpd), noise(&ddep, &cdep)),
        measured("mean_vx_ratio", ratio, ratio_err),
        measured("uptake_ratio", uptake_ratio, uptake_err),
        measured("uptake_continuum", cont_uptake, 0.0),
        measured("half_drift", (m1 - m0) / cont_mean_vx, 0.0),
        measured("bins_compared", sel.len() as f64, 0.0),
        measured("biofilm_particles", placed as f64, 0.0),
        measured("mach", u_max / sound, 0.0),
        measured("continuum_flow_seconds", flow_report.seconds, 0.0),
        measured("continuum_substrate_seconds", sub_report.seconds, 0.0),
    ])
}
