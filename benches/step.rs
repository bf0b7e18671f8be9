//! Time-step benchmarks: each phase of a step and the whole step, for the paper channel
//! (preset `poiseuille`, 50 x 20 with walls, 4,400 particles) and a channel 25 times longer and
//! about 10 times wider (1250 x 198, 1,000,000 particles; its wall layers are relaxed for 0.2
//! instead of 2 time units, which changes the set-up time, not the step).
//!
//! Run with `cargo bench --bench step` (add `-- --quick` for a fast check, or a filter such as
//! `-- pair_forces`).
//!
//! Group `step` (one rayon thread, a pool built once and entered with `pool.install`):
//! - `neighbour_build`: a full rebuild of the Verlet pair list (`PairList::update` after
//!   `invalidate`; the cell list of width r_c + skin and the pair search). A run rebuilds every
//!   few steps (the run summary prints how often), so this is not paid every step;
//! - `pair_forces`: `engine::pass::pair_pass` without substrate (`poiseuille` state; the
//!   reduction of the per-thread sums included, no body force), in the widest instruction set
//!   the CPU offers (printed with the system's size);
//! - `pair_forces_exchange`: `pair_pass` with the `fig2` simulation's own model (exchange lambda 3.3, no fluctuations; `fig2` state,
//!   substrate on); the substrate exchange costs the difference;
//! - `integrate`: `integrate::predict` followed by `integrate::correct` on all particles as
//!   one chunk (with the forces held fixed, so velocities drift; the arithmetic is the same
//!   whatever the values);
//! - `biology`: `Simulation::transport_and_react` (substrate update, Monod uptake, growth and
//!   spreading) on the inoculated `fig2` state, all particles at once on one thread (a step does
//!   the same per piece in its last parallel phase, `reaction::Reaction::react`);
//! - `step_poiseuille`: `Simulation::advance_by(10)` on `poiseuille`, ten steps per iteration
//!   as a run takes them between two field samples (the first half of each next step runs in
//!   the phase that ends the last; throughput counts particle-steps);
//! - `step_fig2`: the same on `fig2` after inoculation (equilibration set to 0 so the biofilm
//!   is inoculated on the first step, taken before measuring).
//!
//! Group `step_threads2`: the two whole-step benchmarks with a rayon pool of 2 threads. Whole
//! steps run on a `team::Team` of the pool's size, as the `run` command does.
//!
//! Every benchmark reports `Throughput::Elements(particles times steps per iteration)`, so
//! criterion prints particle-steps per second ("thrpt: ... Kelem/s" or "Melem/s"). The cost per
//! particle per step in nanoseconds is `1e9 / throughput` with the throughput in elements per
//! second: for example 2.0 Melem/s is 1e9 / 2.0e6 = 500 ns per particle-step. Equivalently, it
//! is the reported time per iteration divided by the particles (printed at the start of the
//! run) and by the steps of an iteration (1, or 10 for the whole steps).

mod common;

use common::{CHANNELS, config, pool};
use std::hint::black_box;
use std::sync::{Mutex, OnceLock};
use std::time::Duration;

use biofilm_dpd::engine::integrate::{correct, predict};
use biofilm_dpd::engine::neighbours::PairList;
use biofilm_dpd::engine::pass::PairModel;
use biofilm_dpd::engine::pass::{PassSettings, Workspace, pair_pass};
use biofilm_dpd::engine::rng::Stream;
use biofilm_dpd::engine::simd::Instructions;
use biofilm_dpd::engine::team::with_team;
use biofilm_dpd::model::paper::EXCHANGED;
use biofilm_dpd::particles::SharedParticles;
use biofilm_dpd::sim::Simulation;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rayon::ThreadPool;

/// The states of one system size.
struct System {
    /// "50x20" or "1250x198".
    label: &'static str,
    /// `poiseuille` (no substrate).
    flow: Simulation,
    /// `fig2` after inoculation (substrate and biofilm on).
    growth: Simulation,
}

/// The two system sizes, built once and shared by both groups.
fn systems() -> &'static Mutex<Vec<System>> {
    static SYSTEMS: OnceLock<Mutex<Vec<System>>> = OnceLock::new();
    SYSTEMS.get_or_init(|| {
        let systems = CHANNELS
            .into_iter()
            .map(|(label, length)| {
                let flow = Simulation::new(&config("poiseuille", length)).expect("poiseuille");
                let mut growth_cfg = config("fig2", length);
                growth_cfg.run.equilibration = 0.0;
                let mut growth = Simulation::new(&growth_cfg).expect("fig2");
                growth.advance();
                assert!(growth.inoculated, "fig2 not inoculated on the first step");
                eprintln!(
                    "system {label}: poiseuille {} particles, fig2 {} particles, pair pass in {:?}",
                    flow.particles.len(),
                    growth.particles.len(),
                    Instructions::widest()
                );
                System { label, flow, growth }
            })
            .collect();
        Mutex::new(systems)
    })
}

/// One thread: every phase separately and the whole step.
fn phases(c: &mut Criterion) {
    let pool = pool(1);
    let mut systems = systems().lock().unwrap();
    let mut group = c.benchmark_group("step");
    for sys in systems.iter_mut() {
        let n = sys.flow.particles.len() as u64;
        group.throughput(Throughput::Elements(n));

        // Neighbour build: a full rebuild of the pair list.
        let skin = sys.flow.config.run.neighbour_skin;
        let mut list = PairList::new(&sys.flow.domain, skin);
        let (p, domain) = (&sys.flow.particles, &sys.flow.domain);
        let silent = sys.flow.pair_model().silent();
        group.bench_function(BenchmarkId::new("neighbour_build", sys.label), |b| {
            pool.install(|| {
                b.iter(|| {
                    list.invalidate();
                    list.update(black_box(&p.x), black_box(&p.y), &p.id, (&p.kind, silent), domain)
                })
            })
        });

        // Pair forces, without and with substrate exchange (the simulations' own pair models).
        for (name, sim) in [("pair_forces", &sys.flow), ("pair_forces_exchange", &sys.growth)] {
            let (model, s) = (sim.pair_model(), PassSettings::new(sim.config.seed, Stream::PairNoise, sim.step));
            let mut p = sim.particles.clone();
            let (mut vx, mut vy) = (p.vx.clone(), p.vy.clone());
            let mut list = PairList::new(&sim.domain, sim.config.run.neighbour_skin);
            pool.install(|| list.update(&p.x, &p.y, &p.id, (&p.kind, model.silent()), &sim.domain));
            let mut rate = vec![0.0; p.len()];
            let mut work = Workspace::default();
            group.throughput(Throughput::Elements(p.len() as u64));
            group.bench_function(BenchmarkId::new(name, sys.label), |b| {
                pool.install(|| {
                    b.iter(|| {
                        let vel = (&mut vx[..], &mut vy[..]);
                        let (particles, rates, model) =
                            ((SharedParticles::new(&mut p), EXCHANGED), [&mut rate[..]], (model, &s));
                        pair_pass(
                            &list,
                            &sim.domain,
                            particles,
                            vel,
                            model,
                            rates,
                            &mut work,
                            |_, _, _| {},
                            |(), ()| (),
                        )
                    })
                })
            });
        }

        // Integration (predict + correct) on a copy, so the simulations stay physical.
        let mut p = sys.flow.particles.clone();
        let (mut px, mut py) = (vec![0.0; p.len()], vec![0.0; p.len()]);
        let (dt, lambda) = (sys.flow.config.dpd.dt, sys.flow.config.dpd.verlet_lambda);
        let mobility = sys.flow.mobility();
        group.throughput(Throughput::Elements(n));
        group.bench_function(BenchmarkId::new("integrate", sys.label), |b| {
            pool.install(|| {
                b.iter(|| {
                    predict(p.whole().core(), (&mut px, &mut py), mobility.kinds(), dt, lambda);
                    correct(p.whole().core(), mobility.kinds(), dt);
                })
            })
        });

        // Biology: substrate update, uptake, growth and spreading, on a copy of the fig2 state.
        let mut growth = sys.growth.clone();
        let dt = growth.config.dpd.dt;
        group.throughput(Throughput::Elements(growth.particles.len() as u64));
        group.bench_function(BenchmarkId::new("biology", sys.label), |b| {
            pool.install(|| b.iter(|| growth.transport_and_react(dt)))
        });

        // The whole step.
        whole_steps(&mut group, &pool, sys);
    }
    group.finish();
}

/// `Simulation::advance_by(STEPS_PER_ITERATION)` for `poiseuille` and inoculated `fig2` of one
/// system, on a team of the pool's size as in a run.
fn whole_steps(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    pool: &ThreadPool,
    sys: &mut System,
) {
    for (name, sim) in [("step_poiseuille", &mut sys.flow), ("step_fig2", &mut sys.growth)] {
        group.throughput(Throughput::Elements(sim.particles.len() as u64 * STEPS_PER_ITERATION));
        group.bench_function(BenchmarkId::new(name, sys.label), |b| {
            pool.install(|| with_team(pool.current_num_threads(), || b.iter(|| sim.advance_by(STEPS_PER_ITERATION))))
        });
    }
}

/// Steps per iteration of the whole-step benchmarks: those between two field samples of a run
/// (`output.sample_every` = 10).
const STEPS_PER_ITERATION: u64 = 10;

/// Two threads: the whole step.
fn threads2(c: &mut Criterion) {
    let pool = pool(2);
    let mut systems = systems().lock().unwrap();
    let mut group = c.benchmark_group("step_threads2");
    for sys in systems.iter_mut() {
        whole_steps(&mut group, &pool, sys);
    }
    group.finish();
}

fn short() -> Criterion {
    Criterion::default().measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1)).sample_size(10)
}

criterion_group! {
    name = step;
    config = short();
    targets = phases
}
criterion_group! {
    name = step_threads2;
    config = short();
    targets = threads2
}
criterion_main!(step, step_threads2);
