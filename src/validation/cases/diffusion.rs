//! The `diffusion` case: the substrate diffusivity of the exchange against its pair-sum and homogenised values.

use super::*;

/// (lambda / 2N) sum over carrier pairs of W(r) r^2: the frozen-particle diffusivity
/// (lambda rho / 4) Int g(r) W(r) r^2 d^2r with the configuration's own g(r) [r_c^2 / time].
pub(super) fn pair_sum_diffusivity(sim: &Simulation, lambda: f64) -> f64 {
    use crate::particles::ParticleKind;
    let p = &sim.particles;
    let mut sum = 0.0;
    let cells = sim.cells();
    cells.for_each_pair_in_rows(0..cells.rows(), &p.x, &p.y, &p.id, &sim.domain, |q| {
        if p.kind[q.a] != ParticleKind::Wall && p.kind[q.b] != ParticleKind::Wall {
            sum += (1.0 - q.r2.sqrt()) * q.r2;
        }
    });
    let carriers = p.kind.iter().filter(|&&k| k != ParticleKind::Wall).count() as f64;
    lambda * sum / (2.0 * carriers)
}

/// The homogenised (effective-medium) diffusivity of the frozen exchange network: for each
/// direction e the corrector phi solves L phi = -b with the network Laplacian L (weights
/// w_ij = lambda W(r_ij)) and b_i = sum_j w_ij (d_ij . e), and D_ee = (1/N) sum over pairs of
/// w_ij (d_ij . e + phi_i - phi_j)^2; the mean of D_xx and D_yy is returned [r_c^2 / time]. With
/// phi = 0 this is the pair-sum (affine, g(r)) value, an upper bound (Dirichlet principle).
fn homogenised_diffusivity(sim: &Simulation, lambda: f64) -> f64 {
    use faer::linalg::solvers::Solve;
    use faer::sparse::{SparseColMat, Triplet};
    let p = &sim.particles;
    let n = p.len();
    let mut pairs = Vec::new();
    let cells = sim.cells();
    cells.for_each_pair_in_rows(0..cells.rows(), &p.x, &p.y, &p.id, &sim.domain, |q| {
        pairs.push((q.a, q.b, q.dx, q.dy, lambda * (1.0 - q.r2.sqrt())));
    });
    // Node 0 is pinned (phi_0 = 0): unknowns are nodes 1..n, index k - 1.
    let mut triplets = Vec::with_capacity(4 * pairs.len());
    for &(a, b, _, _, w) in &pairs {
        triplets.push((a, a, w));
        triplets.push((b, b, w));
        triplets.push((a, b, -w));
        triplets.push((b, a, -w));
    }
    let triplets: Vec<Triplet<usize, usize, f64>> = triplets
        .into_iter()
        .filter(|&(i, j, _)| i > 0 && j > 0)
        .map(|(i, j, w)| Triplet::new(i - 1, j - 1, w))
        .collect();
    let laplacian = SparseColMat::<usize, f64>::try_new_from_triplets(n - 1, n - 1, &triplets).expect("valid triplets");
    let lu = laplacian.sp_lu().expect("connected network");
    let mut total = 0.0;
    for component in 0..2 {
        let d = |q: &(usize, usize, f64, f64, f64)| if component == 0 { q.2 } else { q.3 };
        let mut rhs = faer::Mat::<f64>::zeros(n - 1, 1);
        for q in &pairs {
            let (a, b, w) = (q.0, q.1, q.4);
            if a > 0 {
                rhs[(a - 1, 0)] -= w * d(q);
            }
            if b > 0 {
                rhs[(b - 1, 0)] += w * d(q);
            }
        }
        let phi = lu.solve(&rhs);
        let at = |k: usize| if k == 0 { 0.0 } else { phi[(k - 1, 0)] };
        total += pairs.iter().map(|q| q.4 * (d(q) + at(q.0) - at(q.1)).powi(2)).sum::<f64>() / n as f64;
    }
    total / 2.0
}

/// Projection amplitude (2/N) sum (c_i - mean c) sin(k x_i) of the substrate mode along x; the
/// conserved uniform part is removed so that it does not leak into the projection.
fn mode_amplitude(sim: &Simulation, k: f64) -> f64 {
    let p = &sim.particles;
    let n = p.len() as f64;
    let mean = p.c_s.iter().sum::<f64>() / n;
    2.0 * (0..p.len()).map(|i| (p.c_s[i] - mean) * (k * p.x[i]).sin()).sum::<f64>() / n
}

/// Decay rate of ln A(t) by least squares over the samples (t, A).
pub(super) fn decay_rate(samples: &[(f64, f64)]) -> f64 {
    let n = samples.len() as f64;
    let (st, sl) = samples.iter().fold((0.0, 0.0), |a, (t, v)| (a.0 + t, a.1 + v.ln()));
    let (mt, ml) = (st / n, sl / n);
    let (num, den) =
        samples.iter().fold((0.0, 0.0), |a, (t, v)| (a.0 + (t - mt) * (v.ln() - ml), a.1 + (t - mt).powi(2)));
    -num / den
}

/// Effective substrate diffusivity from the decay of a sinusoidal c_s mode.
pub(super) fn diffusion(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let seeds = param(size, "seeds")? as u64;
    let decay_time = param(size, "decay_time")?;
    let mut homogenised = Vec::new();
    let (mut frozen, mut predicted, mut moving, mut self_diff) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut c = equilibrium_box(size)?;
    c.substrate.enabled = true;
    let lambda = c.substrate.lambda_ff;
    let k = 2.0 * std::f64::consts::PI / c.geometry.length;
    for seed in 0..seeds {
        c.seed = 1000 + seed;
        for moves in [false, true] {
            let mut sim = new_sim(&c)?;
            advance_for(&mut sim, param(size, "equilibrate")?);
            for i in 0..sim.particles.len() {
                sim.particles.c_s[i] = 0.5 + 0.4 * (k * sim.particles.x[i]).sin();
            }
            if !moves {
                predicted.push(pair_sum_diffusivity(&sim, lambda));
                homogenised.push(homogenised_diffusivity(&sim, lambda));
            }
            let n = sim.particles.len();
            let mut unwrapped = vec![(0.0, 0.0); n];
            let mut previous = vec![(0.0, 0.0); n];
            for k in 0..n {
                previous[sim.particles.id[k] as usize] = (sim.particles.x[k], sim.particles.y[k]);
            }
            let every = 10;
            let steps = (decay_time / c.dpd.dt).round() as u64;
            let mut samples = vec![(0.0, mode_amplitude(&sim, k))];
            for s in 1..=steps {
                if moves {
                    sim.advance();
                    let p = &sim.particles;
                    for i in 0..n {
                        let id = p.id[i] as usize;
                        let (px, py) = previous[id];
                        unwrapped[id].0 += sim.domain.image_x(p.x[i] - px);
                        unwrapped[id].1 += sim.domain.image_y(p.y[i] - py);
                        previous[id] = (p.x[i], p.y[i]);
                    }
                } else {
                    sim.advance_frozen();
                }
                if s % every == 0 {
                    samples.push((s as f64 * c.dpd.dt, mode_amplitude(&sim, k)));
                }
            }
            samples.retain(|(t, _)| *t >= 1.0);
            let d = decay_rate(&samples) / (k * k);
            if moves {
                moving.push(d);
                let msd = unwrapped.iter().map(|(x, y)| x * x + y * y).sum::<f64>() / n as f64;
                self_diff.push(msd / (4.0 * decay_time));
            } else {
                frozen.push(d);
            }
        }
    }
    let (df, ef) = mean_and_error(&frozen);
    let (dp, ep) = mean_and_error(&predicted);
    let (dm, em) = mean_and_error(&moving);
    let (ds, es) = mean_and_error(&self_diff);
    let rho = c.dpd.density;
    let mean_field = std::f64::consts::PI * rho * lambda / 40.0;
    Ok(vec![
        measured("frozen_over_gr", df / dp, (ef / df).hypot(ep / dp) * df / dp),
        measured("frozen_bound", df / dp - 2.0 * (ef / df).hypot(ep / dp) * df / dp, 0.0),
        {
            let ratios: Vec<f64> = frozen.iter().zip(&homogenised).map(|(f, h)| f / h).collect();
            let (r, e) = mean_and_error(&ratios);
            measured("frozen_over_homogenised", r, e)
        },
        {
            let (h, e) = mean_and_error(&homogenised);
            measured("homogenised", h, e)
        },
        measured("frozen", df, ef),
        measured("gr_integral", dp, ep),
        measured("mean_field_ratio", dp / mean_field, ep / mean_field),
        measured("moving", dm, em),
        measured("self_diffusion", ds, es),
    ])
}
