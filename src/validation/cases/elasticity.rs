//! The `elasticity` case: a sheared slab of bonded biofilm.

use super::*;

/// Time between samples of the slab displacement in the elasticity case [time].
const SHEAR_SAMPLE: f64 = 0.5;

/// One shear cycle of a bonded slab filling the channel (see `validation/elasticity.toml`): the
/// mean x-displacement [r_c] of all biofilm particles from their positions after `relax`, sampled
/// every [`SHEAR_SAMPLE`] over `pre` (no load), `load` (force `force` [energy / r_c] along x on
/// every biofilm particle) and `release` (no load); and the biofilm number density [1 / r_c^2].
fn shear_cycle(size: &toml::Table, s_bb: f64, force: f64, seed: u64) -> Result<(Vec<f64>, f64), String> {
    use crate::particles::ParticleKind;
    let mut c = preset("poiseuille").expect("preset exists");
    c.seed = seed;
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    c.dpd.body_force = 0.0;
    c.biofilm.deformable = true;
    c.biofilm.s_bb = s_bb;
    c.biofilm.s_bw = s_bb;
    let mut sim = new_sim(&c)?;
    sim.place_biofilm(|_, _| true, 0.5);
    advance_for(&mut sim, param(size, "relax")?);
    // Unwrapped displacements: summed minimum-image increments between samples (a flowing slab
    // moves farther than half the length).
    let n = sim.particles.len();
    let (mut last, mut moved) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..n {
        last[sim.particles.id[k] as usize] = sim.particles.x[k];
    }
    let every = (SHEAR_SAMPLE / c.dpd.dt).round() as u64;
    let mut mean_displacement = |sim: &Simulation| {
        let p = &sim.particles;
        let (mut sum, mut count) = (0.0, 0usize);
        for k in 0..p.len() {
            let id = p.id[k] as usize;
            moved[id] += sim.domain.image_x(p.x[k] - last[id]);
            last[id] = p.x[k];
            if p.kind[k] == ParticleKind::Biofilm {
                sum += moved[id];
                count += 1;
            }
        }
        sum / count as f64
    };
    let mut trace = series(&mut sim, param(size, "pre")?, every, &mut mean_displacement);
    sim.biofilm_force = force;
    trace.extend(series(&mut sim, param(size, "load")?, every, &mut mean_displacement));
    sim.biofilm_force = 0.0;
    trace.extend(series(&mut sim, param(size, "release")?, every, &mut mean_displacement));
    let biofilm = sim.particles.kind.iter().filter(|&&k| k == ParticleKind::Biofilm).count() as f64;
    Ok((trace, biofilm / (c.geometry.length * c.geometry.width)))
}

/// What one shear cycle shows, per seed [r_c, r_c / time]. Window means are over `window` just
/// before a switch and over `window` after `settle` past it; the creep under load (slope of the line
/// fitted to the loaded trace after `settle`) is taken out of the jumps, and is assumed to stop at
/// release (a Maxwell material).
struct ShearResponse {
    /// Elastic jump at loading: after minus before the switch-on, less the creep since the switch.
    jump: f64,
    /// Elastic recoil at release: before (plus the creep to the switch) minus after the switch-off.
    recoil: f64,
    /// Creep rate under load.
    creep: f64,
    /// Mean over the last `window` of the release minus the mean before the switch-on.
    residual: f64,
    /// Displacement at the switch-off (window before it plus the creep to the switch) minus the mean
    /// before the switch-on.
    loaded: f64,
}

/// Reads a [`ShearResponse`] off a trace of [`shear_cycle`].
fn shear_response(size: &toml::Table, trace: &[f64]) -> Result<ShearResponse, String> {
    let samples = |key: &str| -> Result<usize, String> { Ok((param(size, key)? / SHEAR_SAMPLE).round() as usize) };
    let (on, off) = (samples("pre")?, samples("pre")? + samples("load")?);
    let (settle, window) = (samples("settle")?, samples("window")?);
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    // Least-squares slope through the loaded trace after `settle` [r_c per sample].
    let (t, u): (Vec<f64>, Vec<f64>) = (on + settle..off).map(|k| (k as f64, trace[k])).unzip();
    let (tm, um) = (mean(&t), mean(&u));
    let b = t.iter().zip(&u).map(|(t, u)| (t - tm) * (u - um)).sum::<f64>()
        / t.iter().map(|t| (t - tm).powi(2)).sum::<f64>();
    // Sample k - 1 is the last one before a switch at sample k; window means sit (window + 1) / 2
    // samples before it and settle + (window - 1) / 2 after the next one.
    let (lag_before, lag_after) = ((window as f64 - 1.0) / 2.0, settle as f64 + (window as f64 + 1.0) / 2.0);
    let before_on = mean(&trace[on - window..on]);
    let after_on = mean(&trace[on + settle..on + settle + window]);
    let before_off = mean(&trace[off - window..off]) + b * lag_before;
    let after_off = mean(&trace[off + settle..off + settle + window]);
    Ok(ShearResponse {
        jump: after_on - before_on - b * lag_after,
        recoil: before_off - after_off,
        creep: b / SHEAR_SAMPLE,
        residual: mean(&trace[trace.len() - window..]) - before_on,
        loaded: before_off - before_on,
    })
}

/// Shear cycles over `seeds` seeds at bond strength `s_bb` and force `force`; the per-seed responses and
/// the biofilm density [1 / r_c^2].
fn shear_seeds(size: &toml::Table, s_bb: f64, force: f64) -> Result<(Vec<ShearResponse>, f64), String> {
    let mut out = Vec::new();
    let mut rho = 0.0;
    for seed in 1..=param(size, "seeds")? as u64 {
        let (trace, density) = shear_cycle(size, s_bb, force, seed)?;
        out.push(shear_response(size, &trace)?);
        rho = density;
    }
    Ok((out, rho))
}

/// A bonded biofilm slab between the walls, sheared by a uniform force on its particles and then
/// released, over seeds: the elastic jump and recoil, the creep, the shear modulus and viscosity they
/// give, linear response between two forces, and the displacement left after release.
pub(super) fn elasticity(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let w = param(size, "width")?;
    let stat = |r: &[ShearResponse], f: fn(&ShearResponse) -> f64| mean_and_error(&r.iter().map(f).collect::<Vec<_>>());
    let mut out = Vec::new();
    // Clamped slab, no slip: u(y) = f rho y (W - y) / (2 G), whose mean is f rho W^2 / (12 G); the
    // same profile of velocities for a viscous creep at viscosity eta.
    let geometric = |force: f64, rho: f64| force * rho * w * w / 12.0;
    let labels = ["stiff", "stiffer"];
    for (label, (s_bb, force)) in
        labels.iter().zip(param_list(size, "stiff_s_bb")?.into_iter().zip(param_list(size, "stiff_force")?))
    {
        let (small, rho) = shear_seeds(size, s_bb, force)?;
        let (large, _) = shear_seeds(size, s_bb, 2.0 * force)?;
        let (j1, e1) = stat(&small, |r| r.jump);
        let (j2, e2) = stat(&large, |r| r.jump);
        let ratio = j2 / (2.0 * j1);
        let ratio_err = ratio * (e1 / j1).hypot(e2 / j2);
        let (gap, gap_err) = stat(&large, |r| r.recoil - r.jump);
        let (creep, creep_err) = stat(&large, |r| r.creep);
        let (residual, residual_err) = stat(&large, |r| r.residual);
        let (loaded, _) = stat(&large, |r| r.loaded);
        let g = geometric(2.0 * force, rho);
        out.extend([
            measured(&format!("modulus_{label}"), g / j2, g / j2 * e2 / j2),
            measured(&format!("jump_{label}"), j2, e2),
            measured(&format!("resolved_{label}"), e2 / j2, 0.0),
            measured(&format!("linear_{label}"), ((ratio - 1.0) / ratio_err).abs(), 0.0),
            measured(&format!("linear_ratio_{label}"), ratio, ratio_err),
            measured(&format!("recoil_{label}"), (gap / gap_err).abs(), 0.0),
            measured(&format!("viscosity_{label}"), g / creep, g / creep * creep_err / creep),
            measured(&format!("residual_{label}"), residual / loaded, residual_err / loaded),
            measured(&format!("residual_z_{label}"), residual / residual_err, 0.0),
        ]);
    }
    let force = param(size, "force_default")?;
    let (default, rho) = shear_seeds(size, crate::config::Biofilm::default().s_bb, force)?;
    let (creep, creep_err) = stat(&default, |r| r.creep);
    let (residual, residual_err) = stat(&default, |r| r.residual);
    let (loaded, _) = stat(&default, |r| r.loaded);
    let g = geometric(force, rho);
    out.extend([
        measured("viscosity_default", g / creep, g / creep * creep_err / creep),
        measured("residual_default", residual / loaded, residual_err / loaded),
    ]);
    Ok(out)
}
