//! The `poiseuille` case: the viscosity from the velocity profile, slip, density and Mach number.

use super::*;

/// The 2D mean-field isothermal sound speed sqrt(kT + 2 alpha a rho), alpha = pi / 24
/// (PHYSICS.md, equation of state) [r_c / time].
fn sound_speed(c: &Config) -> f64 {
    (c.dpd.kbt + 2.0 * std::f64::consts::PI / 24.0 * c.dpd.a_ff * c.dpd.density).sqrt()
}

/// Plane Poiseuille flow in the paper channel.
pub(super) fn poiseuille(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let strong = param(size, "body_force_strong")?;
    let mut out = poiseuille_at(size, strong, "strong", WallRule::BounceBack)?;
    out.extend(poiseuille_at(size, param(size, "body_force_weak")?, "weak", WallRule::BounceBack)?);
    let specular = poiseuille_at(size, strong, "specular", WallRule::Specular)?;
    let slip = specular.into_iter().find(|m| m.id == "slip_low_specular").expect("measured");
    out.push(Measurement { id: "slip_specular".into(), ..slip });
    Ok(out)
}

fn poiseuille_at(size: &toml::Table, g: f64, label: &str, rule: WallRule) -> Result<Vec<Measurement>, String> {
    let mut c = driven_channel(size, g)?;
    c.geometry.wall_rule = rule;
    let w = c.geometry.width;
    let blocks = param(size, "blocks")? as usize;
    let block_time = param(size, "measure")? / blocks as f64;
    let slab = param(size, "slab")?;
    let mut sim = new_sim(&c)?;
    advance_for(&mut sim, param(size, "equilibrate")?);
    let ly = sim.domain.length[1];
    let mut profile = FieldAccumulator::new(&sim.domain, 1, (ly / slab).round() as usize);
    let mut density = FieldAccumulator::new(&sim.domain, 1, (ly / (slab / 2.0)).round() as usize);
    let (mut nus, mut lows, mut highs, mut profiles) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut densities: Vec<Vec<(f64, f64)>> = Vec::new();
    let steps = (block_time / c.dpd.dt).round() as u64;
    for _ in 0..blocks {
        profile.clear();
        density.clear();
        for _ in 0..steps {
            sim.advance();
            if sim.step % 10 == 0 {
                profile.sample(&sim.particles);
                density.sample(&sim.particles);
            }
        }
        densities.push(density.mean().into_iter().filter(|b| b.y > 0.0 && b.y < w).map(|b| (b.y, b.density)).collect());
        let bins: Vec<_> = profile.mean().into_iter().filter(|b| b.y > 1.0 && b.y < w - 1.0).collect();
        let ys: Vec<f64> = bins.iter().map(|b| b.y).collect();
        let us: Vec<f64> = bins.iter().map(|b| b.vx).collect();
        let [c0, c1, c2] = fit_parabola(&ys, &us);
        nus.push(-g / (2.0 * c2));
        let disc = (c1 * c1 - 4.0 * c2 * c0).max(0.0).sqrt();
        let (r1, r2) = ((-c1 + disc) / (2.0 * c2), (-c1 - disc) / (2.0 * c2));
        lows.push(r1.min(r2));
        highs.push(r1.max(r2) - w);
        profiles.push((ys, us));
    }
    let (nu, nu_err) = mean_and_error(&nus);
    let half = blocks / 2;
    let (nu1, e1) = mean_and_error(&nus[..half]);
    let (nu2, e2) = mean_and_error(&nus[half..]);
    let (low, low_err) = mean_and_error(&lows);
    let (high, high_err) = mean_and_error(&highs);
    // Reduced chi-square of the fit of the block-mean profile, with per-slab errors from blocks.
    let ys = profiles[0].0.clone();
    let per_slab: Vec<(f64, f64)> =
        (0..ys.len()).map(|k| mean_and_error(&profiles.iter().map(|p| p.1[k]).collect::<Vec<_>>())).collect();
    let [c0, c1, c2] = fit_parabola(&ys, &per_slab.iter().map(|p| p.0).collect::<Vec<_>>());
    let chi2 = ys.iter().zip(&per_slab).map(|(y, (u, e))| ((u - (c0 + c1 * y + c2 * y * y)) / e).powi(2)).sum::<f64>()
        / (ys.len() - 3) as f64;
    let u_max = per_slab.iter().map(|p| p.0).fold(f64::MIN, f64::max);
    let rho = c.dpd.density;
    // Density per slab over the whole fluid, walls' first slabs included: block mean and error.
    let dens: Vec<(f64, f64, f64)> = (0..densities[0].len())
        .map(|k| {
            let (m, e) = mean_and_error(&densities.iter().map(|d| d[k].1).collect::<Vec<_>>());
            (densities[0][k].0, m, e)
        })
        .collect();
    // The bulk, more than 1 r_c from the walls: each slab against the bulk mean in units of the
    // pooled block error (many degrees of freedom, so the largest |z| of N slabs is Gaussian).
    let bulk: Vec<(f64, f64, f64)> = dens.iter().cloned().filter(|b| b.0 > 1.0 && b.0 < w - 1.0).collect();
    let bulk_mean = bulk.iter().map(|b| b.1).sum::<f64>() / bulk.len() as f64;
    let pooled = (bulk.iter().map(|b| b.2 * b.2).sum::<f64>() / bulk.len() as f64).sqrt();
    let worst_z = bulk.iter().map(|b| (b.1 - bulk_mean).abs() / pooled).fold(0.0, f64::max);
    let layer = dens.iter().filter(|b| b.0 < 1.0 || b.0 > w - 1.0).map(|b| b.1 / rho);
    let (layer_min, layer_max) = layer.fold((f64::MAX, f64::MIN), |(lo, hi), d| (lo.min(d), hi.max(d)));
    let centre: Vec<f64> = dens.iter().filter(|b| b.0 > 2.0 && b.0 < w - 2.0).map(|b| b.1).collect();
    let spread =
        (centre.iter().cloned().fold(f64::MIN, f64::max) - centre.iter().cloned().fold(f64::MAX, f64::min)) / rho;
    let ids = |name: &str| format!("{name}_{label}");
    Ok(vec![
        measured(&ids("nu"), nu, nu_err),
        measured(&ids("nu_drift"), (nu1 - nu2).abs() / e1.hypot(e2), 0.0),
        measured(&ids("slip_low"), low, low_err),
        measured(&ids("slip_high"), high, high_err),
        measured(&ids("chi2"), chi2, 0.0),
        measured(&ids("density_bulk_z"), worst_z, 0.0),
        measured(&ids("density_bulk"), bulk_mean / rho, pooled / rho),
        measured(&ids("density_layer_min"), layer_min, 0.0),
        measured(&ids("density_layer_max"), layer_max, 0.0),
        measured(&ids("density_spread"), spread, 0.0),
        measured(&ids("mach"), u_max / sound_speed(&c), 0.0),
    ])
}
