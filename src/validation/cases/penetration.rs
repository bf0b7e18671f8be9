//! The `penetration` case: the depth of the substrate into a consuming slab, sqrt(2/GR).

use super::diffusion::{decay_rate, pair_sum_diffusivity};
use super::*;

/// Steady substrate in a flat biofilm slab fed at its surface with c_s = 1.
pub(super) fn penetration(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::particles::ParticleKind;
    let mut c = preset("fig2").expect("preset exists");
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    c.biofilm.enabled = false;
    c.biofilm.grow_biomass = false;
    c.biofilm.k4 = param(size, "k4")?;
    c.dpd.body_force = 0.0;
    let slab = param(size, "slab")?;
    let mut sim = new_sim(&c)?;
    sim.place_biofilm(|_, y| y < slab, 1.0);
    let d = pair_sum_diffusivity(&sim, c.substrate.lambda_ff);
    let steps = (param(size, "time")? / c.dpd.dt).round() as u64;
    let reservoir = |sim: &mut Simulation| {
        let p = &mut sim.particles;
        for i in 0..p.len() {
            if p.kind[i] == ParticleKind::Fluid {
                p.c_s[i] = 1.0;
            }
        }
    };
    for _ in 0..steps {
        sim.advance_frozen();
        reservoir(&mut sim);
    }
    let mut profile = FieldAccumulator::new(&sim.domain, 1, (sim.domain.length[1] / 0.5).round() as usize);
    profile.sample(&sim.particles);
    let bins: Vec<_> =
        profile.mean().into_iter().filter(|b| b.y > 0.0 && b.y < slab && b.frac_biofilm > 0.99).collect();
    // Exact steady 1D solution of D c'' = k4 c / (k2 + c) on [0, h], c'(0) = 0, c(h) = 1, with the
    // effective surface h = slab + offset fitted (least squares over a scan), since the surface
    // of a particle slab is only defined to about a particle spacing.
    let profile_at = |h: f64| {
        let exact = slab_solution(d, c.biofilm.k2, c.biofilm.k4, h, 1000);
        move |y: f64| {
            let dy = h / (exact.len() - 1) as f64;
            let k = ((y / dy) as usize).min(exact.len() - 2);
            let f = y / dy - k as f64;
            exact[k] * (1.0 - f) + exact[k + 1] * f
        }
    };
    let misfit = |h: f64| {
        let at = profile_at(h);
        bins.iter().map(|b| (b.c_s - at(b.y)).powi(2)).sum::<f64>()
    };
    let offset = (-100..=100)
        .map(|k| k as f64 * 0.01)
        .min_by(|a, b| misfit(slab + a).total_cmp(&misfit(slab + b)))
        .expect("non-empty scan");
    let at = profile_at(slab + offset);
    let worst = bins.iter().map(|b| (b.c_s - at(b.y)).abs()).fold(0.0, f64::max);
    // Tail decay length: fit ln c_s over the bins with c_s < k2 / 4, away from the bottom wall.
    let ell_exact = (c.biofilm.k2 * d / c.biofilm.k4).sqrt();
    let tail: Vec<(f64, f64)> = bins
        .iter()
        .filter(|b| b.c_s < c.biofilm.k2 / 4.0 && b.c_s > 0.0 && b.y > ell_exact)
        .map(|b| (b.y, b.c_s))
        .collect();
    if tail.len() < 3 {
        return Err("penetration: too few bins in the tail; deepen the slab".into());
    }
    let length = 1.0 / decay_rate(&tail.iter().map(|(y, c)| (slab - y, *c)).collect::<Vec<_>>()).abs();
    let exact_tail: Vec<(f64, f64)> = tail.iter().map(|(y, _)| (slab - y, at(*y))).collect();
    let length_exact_profile = 1.0 / decay_rate(&exact_tail).abs();
    let gr = c.biofilm.k4 / (c.biofilm.k2 * d);
    Ok(vec![
        measured("profile", worst, 0.0),
        measured("surface_offset", offset, 0.0),
        measured("tail_length", length / length_exact_profile, 0.0),
        measured("tail_length_value", length, 0.0),
        measured("inverse_sqrt_gr", 1.0 / gr.sqrt(), 0.0),
        measured("paper_h", (2.0 / gr).sqrt(), 0.0),
        measured("diffusivity", d, 0.0),
    ])
}

/// c(y) on a uniform grid of `n` points over [0, h] for D c'' = k4 c / (k2 + c), c'(0) = 0,
/// c(h) = 1: Newton iterations on the second-order finite-difference system (faer sparse LU).
fn slab_solution(d: f64, k2: f64, k4: f64, h: f64, n: usize) -> Vec<f64> {
    use faer::linalg::solvers::Solve;
    use faer::sparse::{SparseColMat, Triplet};
    let dy = h / (n - 1) as f64;
    let mut c = vec![1.0; n];
    for _ in 0..50 {
        let mut triplets = Vec::with_capacity(3 * n);
        let mut residual = vec![0.0; n];
        for i in 0..n {
            if i == n - 1 {
                triplets.push(Triplet::new(i, i, 1.0));
                residual[i] = c[i] - 1.0;
                continue;
            }
            let left = if i == 0 { c[1] } else { c[i - 1] };
            let lap = d * (left - 2.0 * c[i] + c[i + 1]) / (dy * dy);
            let sink = k4 * c[i] / (k2 + c[i]);
            residual[i] = lap - sink;
            let dsink = k4 * k2 / (k2 + c[i]).powi(2);
            triplets.push(Triplet::new(i, i, -2.0 * d / (dy * dy) - dsink));
            if i == 0 {
                triplets.push(Triplet::new(0, 1, 2.0 * d / (dy * dy)));
            } else {
                triplets.push(Triplet::new(i, i - 1, d / (dy * dy)));
                triplets.push(Triplet::new(i, i + 1, d / (dy * dy)));
            }
        }
        let jac = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).expect("valid triplets");
        let lu = jac.sp_lu().expect("non-singular Jacobian");
        let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| -residual[i]);
        let step = lu.solve(&rhs);
        let mut change: f64 = 0.0;
        for i in 0..n {
            c[i] = (c[i] + step[(i, 0)]).max(0.0);
            change = change.max(step[(i, 0)].abs());
        }
        if change < 1e-13 {
            break;
        }
    }
    c
}
