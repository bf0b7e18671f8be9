//! The implementations of the validation cases; each reads its sizes from its spec.

use super::stats::{block_means, fit_parabola, mean_and_error};
use super::{Measurement, measured, param, param_list};
use crate::analysis::fields::FieldAccumulator;
use crate::analysis::observables::Observables;
use crate::config::presets::preset;
use crate::config::{Config, WallRule};
use crate::sim::Simulation;

/// Runs case `name` with the size table `size`.
pub fn run(name: &str, size: &toml::Table) -> Result<Vec<Measurement>, String> {
    match name {
        "temperature" => temperature(size),
        "momentum" => momentum(size),
        "poiseuille" => poiseuille(size),
        "determinism" => determinism(size),
        "neighbours" => neighbours(size),
        "diffusion" => diffusion(size),
        "monod" => monod(size),
        "penetration" => penetration(size),
        "budgets" => budgets(size),
        "elasticity" => elasticity(size),
        "detachment" => detachment(size),
        "trends" => trends(size),
        "continuum" => super::continuum_cases::continuum(size),
        "crossval" => super::continuum_cases::crossval(size),
        _ => Err(format!("no implementation for case {name:?}")),
    }
}

fn new_sim(config: &Config) -> Result<Simulation, String> {
    Simulation::new(config).map_err(|e| e.to_string())
}

/// Advances `sim` by `time` [time].
fn advance_for(sim: &mut Simulation, time: f64) {
    let steps = (time / sim.config.dpd.dt).round() as u64;
    for _ in 0..steps {
        sim.advance();
    }
}

/// Samples `f` every `every` steps over `time` [time].
fn series(sim: &mut Simulation, time: f64, every: u64, mut f: impl FnMut(&Simulation) -> f64) -> Vec<f64> {
    let steps = (time / sim.config.dpd.dt).round() as u64;
    let mut out = Vec::with_capacity((steps / every) as usize);
    for _ in 0..steps {
        sim.advance();
        if sim.step.is_multiple_of(every) {
            out.push(f(sim));
        }
    }
    out
}

fn equilibrium_box(size: &toml::Table) -> Result<Config, String> {
    let mut c = preset("equilibrium").expect("preset exists");
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    Ok(c)
}

/// Kinetic temperature at dt = 0.01 and its dependence on dt.
fn temperature(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let base = equilibrium_box(size)?;
    let blocks = param(size, "blocks")? as usize;
    let discard = param(size, "discard")?;
    let mut out = Vec::new();
    let mut measure_at = |dt: f64, duration: f64, id: String| -> Result<(), String> {
        let mut c = base.clone();
        c.dpd.dt = dt;
        let mut sim = new_sim(&c)?;
        advance_for(&mut sim, discard);
        let every = ((0.1 / dt).round() as u64).max(1);
        let t = series(&mut sim, duration, every, |s| Observables::measure(s).temperature);
        let (m, e) = mean_and_error(&block_means(&t, blocks));
        out.push(measured(&id, m, e));
        Ok(())
    };
    measure_at(0.01, param(size, "duration")?, "temperature".into())?;
    for dt in param_list(size, "table_dt")? {
        measure_at(dt, param(size, "table_duration")?, format!("temperature_dt_{dt}"))?;
    }
    Ok(out)
}

/// Total momentum drift over 1000 steps without body force.
fn momentum(size: &toml::Table) -> Result<Vec<Measurement>, String> {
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

/// The 2D mean-field isothermal sound speed sqrt(kT + 2 alpha a rho), alpha = pi / 24
/// (PHYSICS.md, equation of state) [r_c / time].
fn sound_speed(c: &Config) -> f64 {
    (c.dpd.kbt + 2.0 * std::f64::consts::PI / 24.0 * c.dpd.a_ff * c.dpd.density).sqrt()
}

/// Plane Poiseuille flow in the paper channel.
fn poiseuille(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let strong = param(size, "body_force_strong")?;
    let mut out = poiseuille_at(size, strong, "strong", WallRule::BounceBack)?;
    out.extend(poiseuille_at(size, param(size, "body_force_weak")?, "weak", WallRule::BounceBack)?);
    let specular = poiseuille_at(size, strong, "specular", WallRule::Specular)?;
    let slip = specular.into_iter().find(|m| m.id == "slip_low_specular").expect("measured");
    out.push(Measurement { id: "slip_specular".into(), ..slip });
    Ok(out)
}

fn poiseuille_at(size: &toml::Table, g: f64, label: &str, rule: WallRule) -> Result<Vec<Measurement>, String> {
    let mut c = preset("poiseuille").expect("preset exists");
    c.geometry.length = param(size, "length")?;
    c.geometry.width = param(size, "width")?;
    c.geometry.wall_rule = rule;
    c.dpd.body_force = g;
    let w = c.geometry.width;
    let blocks = param(size, "blocks")? as usize;
    let block_time = param(size, "measure")? / blocks as f64;
    let slab = param(size, "slab")?;
    let mut sim = new_sim(&c)?;
    advance_for(&mut sim, param(size, "equilibrate")?);
    let ly = sim.domain.ly;
    let mut profile = FieldAccumulator::new(&sim.domain, 1, (ly / slab).round() as usize);
    let mut density = FieldAccumulator::new(&sim.domain, 1, (ly / (slab / 2.0)).round() as usize);
    let (mut nus, mut lows, mut highs, mut profiles) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let steps = (block_time / c.dpd.dt).round() as u64;
    for _ in 0..blocks {
        profile.clear();
        for _ in 0..steps {
            sim.advance();
            if sim.step % 10 == 0 {
                profile.sample(&sim.particles);
                density.sample(&sim.particles);
            }
        }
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
    let dens: Vec<_> = density.mean().into_iter().filter(|b| b.y > 0.5 && b.y < w - 0.5).collect();
    let worst = dens.iter().map(|b| (b.density / rho - 1.0).abs()).fold(0.0, f64::max);
    let centre: Vec<f64> = dens.iter().filter(|b| b.y > 2.0 && b.y < w - 2.0).map(|b| b.density).collect();
    let spread =
        (centre.iter().cloned().fold(f64::MIN, f64::max) - centre.iter().cloned().fold(f64::MAX, f64::min)) / rho;
    let ids = |name: &str| format!("{name}_{label}");
    Ok(vec![
        measured(&ids("nu"), nu, nu_err),
        measured(&ids("nu_drift"), (nu1 - nu2).abs() / e1.hypot(e2), 0.0),
        measured(&ids("slip_low"), low, low_err),
        measured(&ids("slip_high"), high, high_err),
        measured(&ids("chi2"), chi2, 0.0),
        measured(&ids("density_wall"), worst, 0.0),
        measured(&ids("density_spread"), spread, 0.0),
        measured(&ids("mach"), u_max / sound_speed(&c), 0.0),
    ])
}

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
fn determinism(size: &toml::Table) -> Result<Vec<Measurement>, String> {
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

/// Cell-list pairs, forces, bond forces and exchange rates against the all-pairs reference, in
/// every instruction set the CPU offers: a channel without substrate (poiseuille), a periodic box
/// with fluctuating exchange across its boundaries, a channel with a fixed biofilm slab (fig2) and
/// one with a bonded, moving slab (fig7); c_s varies in space so that pairs exchange substrate.
fn neighbours(size: &toml::Table) -> Result<Vec<Measurement>, String> {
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

/// (lambda / 2N) sum over carrier pairs of W(r) r^2: the frozen-particle diffusivity
/// (lambda rho / 4) Int g(r) W(r) r^2 d^2r with the configuration's own g(r) [r_c^2 / time].
fn pair_sum_diffusivity(sim: &Simulation, lambda: f64) -> f64 {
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
fn decay_rate(samples: &[(f64, f64)]) -> f64 {
    let n = samples.len() as f64;
    let (st, sl) = samples.iter().fold((0.0, 0.0), |a, (t, v)| (a.0 + t, a.1 + v.ln()));
    let (mt, ml) = (st / n, sl / n);
    let (num, den) =
        samples.iter().fold((0.0, 0.0), |a, (t, v)| (a.0 + (t - mt) * (v.ln() - ml), a.1 + (t - mt).powi(2)));
    -num / den
}

/// Effective substrate diffusivity from the decay of a sinusoidal c_s mode.
fn diffusion(size: &toml::Table) -> Result<Vec<Measurement>, String> {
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

/// Eq. (20) on biofilm particles at fixed c_s: exponential growth, zero at c_s^c.
fn monod(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::biology::biomass::critical_concentration;
    let mut c = preset("fig2").expect("preset exists");
    c.geometry.length = 6.0;
    c.geometry.width = 4.0;
    c.biofilm.enabled = false;
    c.substrate.lambda_ff = 0.0;
    c.biofilm.k4 = 0.0;
    let (k2, k3) = (c.biofilm.k2, c.biofilm.k3);
    let critical = critical_concentration(k2, k3);
    let time = param(size, "time")?;
    let c_b0 = 1e-3;
    let mut out = Vec::new();
    for (id, c_s) in [
        ("rate_critical", critical),
        ("rate_below", 0.5 * critical),
        ("rate_above", 2.0 * critical),
        ("rate_saturated", 1.0),
    ] {
        c.substrate.inlet_concentration = c_s;
        let mut sim = new_sim(&c)?;
        sim.place_biofilm(|_, y| y < 1.0, c_b0);
        let rate = c_s / (k2 + c_s) - k3;
        let steps = (time / c.dpd.dt).round() as u64;
        let mut worst: f64 = 0.0;
        for s in 1..=steps {
            sim.advance();
            let t = s as f64 * c.dpd.dt;
            let exact = c_b0 * (rate * t).exp();
            let p = &sim.particles;
            for i in 0..p.len() {
                if p.kind[i] == crate::particles::ParticleKind::Biofilm {
                    worst = worst.max((p.c_b[i] / exact - 1.0).abs());
                }
            }
        }
        let p = &sim.particles;
        let i = p.kind.iter().position(|&k| k == crate::particles::ParticleKind::Biofilm).ok_or("no biofilm placed")?;
        out.push(measured(id, (p.c_b[i] / c_b0).ln() / time - rate, 0.0));
        if id == "rate_saturated" {
            out.push(measured("trajectory_error", worst, 0.0));
        }
    }
    out.push(measured("critical", critical, 0.0));
    Ok(out)
}

/// Steady substrate in a flat biofilm slab fed at its surface with c_s = 1.
fn penetration(size: &toml::Table) -> Result<Vec<Measurement>, String> {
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
    let mut profile = FieldAccumulator::new(&sim.domain, 1, (sim.domain.ly / 0.5).round() as usize);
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

/// Substrate and biomass budgets close to round-off at every step.
fn budgets(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::particles::ParticleKind;
    let steps = param(size, "steps")? as u64;
    // (a) No reaction, fluctuating exchange on: total substrate constant.
    let mut c = equilibrium_box(size)?;
    c.substrate.enabled = true;
    c.substrate.alpha = 100.0;
    let mut sim = new_sim(&c)?;
    let total = |sim: &Simulation| Observables::measure(sim).substrate_total;
    let s0 = total(&sim);
    let mut closed: f64 = 0.0;
    for _ in 0..steps {
        sim.advance();
        closed = closed.max((total(&sim) - s0 - sim.budget.substrate_clamped).abs());
    }
    // (b) Growth channel: accumulation = inflow - consumption (+ clamping); biomass = grown - discarded.
    let mut g = preset("fig2").expect("preset exists");
    g.geometry.length = param(size, "length")?;
    g.geometry.width = param(size, "width")?;
    g.run.equilibration = 0.0;
    g.biofilm.initial_biomass = 0.9;
    let mut sim = new_sim(&g)?;
    sim.advance();
    let first = Observables::measure(&sim);
    let (mut substrate_gap, mut biomass_gap): (f64, f64) = (0.0, 0.0);
    for _ in 0..steps {
        sim.advance();
        let o = Observables::measure(&sim);
        let accumulation = o.substrate_total - first.substrate_total;
        let net = (o.substrate_inflow - first.substrate_inflow) - (o.substrate_consumed - first.substrate_consumed)
            + (o.substrate_clamped - first.substrate_clamped);
        substrate_gap = substrate_gap.max((accumulation - net).abs());
        let grown = (o.biomass_grown - first.biomass_grown) - (o.biomass_discarded - first.biomass_discarded);
        biomass_gap = biomass_gap.max((o.biomass_total - first.biomass_total - grown).abs());
    }
    let last = Observables::measure(&sim);
    let carriers = sim.particles.kind.iter().filter(|&&k| k != ParticleKind::Wall).count() as f64;
    Ok(vec![
        measured("closed", closed / carriers, 0.0),
        measured("open", substrate_gap / carriers, 0.0),
        measured("biomass", biomass_gap / carriers, 0.0),
        measured("spread", (last.biofilm_count - first.biofilm_count) as f64, 0.0),
        measured("consumed", last.substrate_consumed - first.substrate_consumed, 0.0),
    ])
}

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
fn elasticity(size: &toml::Table) -> Result<Vec<Measurement>, String> {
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

/// Detachment events of a `fig7` run (g = 0.005, deformable biofilm) with bond and adhesion
/// strengths `s_bb`, `s_bw` [energy / r_c], recorded as the run driver does (fragments at every
/// output interval, `FragmentTracker`): (all events, events of fragments of two or more particles).
fn detachment_events(size: &toml::Table, s_bb: f64, s_bw: f64, seed: u64) -> Result<(usize, usize), String> {
    use crate::analysis::fragments::{FragmentTracker, find_fragments};
    let mut c = preset("fig7").expect("preset exists");
    c.seed = seed;
    c.geometry.length = param(size, "length")?;
    c.run.equilibration = param(size, "equilibration")?;
    c.run.duration = param(size, "duration")?;
    c.output.panel_times.clear();
    c.biofilm.s_bb = s_bb;
    c.biofilm.s_bw = s_bw;
    let mut sim = new_sim(&c)?;
    let every = (c.output.interval / c.dpd.dt).round() as u64;
    let total = ((c.run.equilibration + c.run.duration) / c.dpd.dt).round() as u64;
    let mut tracker = FragmentTracker::default();
    for _ in 0..total {
        sim.advance();
        sim.step_health()?;
        if sim.step % every == 0 || sim.step == total {
            let b = &c.biofilm;
            let found = find_fragments(&sim.particles, &sim.cells(), &sim.domain, b.r_0, b.r_0_bw);
            tracker.record(sim.time(), &found, sim.particles.len());
        }
    }
    let size_of = |e: &String| e.rsplit(',').next().and_then(|s| s.parse::<usize>().ok()).unwrap_or(0);
    let events: Vec<&String> = tracker.events.iter().filter(|e| e.contains(",detachment,")).collect();
    Ok((events.len(), events.iter().filter(|e| size_of(e) >= 2).count()))
}

/// The Fig. 7 run at the default bond strength (S_bb = 2 S_ff) and in a stiff limit (S_bb = S_bw
/// = `stiff_s_bb`): detachment events summed over seeds.
fn detachment(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let default = crate::config::Biofilm::default();
    let fig7 = preset("fig7").expect("preset exists");
    let stiff = param(size, "stiff_s_bb")?;
    let (mut soft_all, mut stiff_all, mut stiff_fragments) = (0, 0, 0);
    for seed in 1..=param(size, "seeds_default")? as u64 {
        soft_all += detachment_events(size, fig7.biofilm.s_bb, default.s_bw, seed)?.0;
    }
    for seed in 1..=param(size, "seeds_stiff")? as u64 {
        let (all, fragments) = detachment_events(size, stiff, stiff, seed)?;
        stiff_all += all;
        stiff_fragments += fragments;
    }
    Ok(vec![
        measured("default_events", soft_all as f64, 0.0),
        measured("stiff_fragments", stiff_fragments as f64, 0.0),
        measured("stiff_single", (stiff_all - stiff_fragments) as f64, 0.0),
    ])
}

/// The paper's claims (a)-(e) over seeds (see `paper.rs`): for each claim, the number of claimed
/// steps (of two) that hold by more than 2 combined standard errors.
fn trends(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-trends-{}", std::process::id()));
    let presets = ["fig2", "fig3", "fig4", "fig6-slow", "fig6", "fig6-fast"];
    let results = crate::app::paper::run_all(&dir, &presets, param(size, "seeds")? as u64, param(size, "scale")?, 600);
    let _ = std::fs::remove_dir_all(&dir);
    let results = results?;
    Ok(crate::app::paper::trends(&results)
        .into_iter()
        .zip(["a", "b", "c", "d", "e"])
        .map(|(t, id)| measured(&format!("claim_{id}"), t.steps.iter().filter(|&&s| s).count() as f64, 0.0))
        .collect())
}
