//! Set-up: the relaxed fluid, the walls cut from it, Maxwell-Boltzmann velocities (and the
//! parabolic profile), the initial forces; and the state restored from a checkpoint.

use rand::RngExt;
use rand_distr::{Distribution, Normal};

use super::{Budget, Simulation, domain_of, exchange_across_x};
use crate::config::{BoxKind, Config, ConfigError, InitialFlow};
use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::engine::neighbours::PairList;
use crate::engine::pass::Workspace;
use crate::engine::rng::{Stream, setup_rng};
use crate::model::dpd::{Mobility, PairTable};
use crate::model::exchange::ExchangeParams;
use crate::model::paper::PaperModel;
use crate::model::walls::{Inlet, Walls};
use crate::particles::{ParticleKind, Particles, PermuteScratch};

impl Simulation {
    /// Validates `config` and builds the initial state: random positions relaxed in a periodic box,
    /// walls cut from it (channel), Maxwell-Boltzmann velocities, and the initial forces.
    pub fn new(config: &Config) -> Result<Simulation, ConfigError> {
        config.validate()?;
        let g = &config.geometry;
        let channel = g.kind == BoxKind::Channel;
        let wall = if channel { g.wall_thickness } else { 0.0 };
        let (lx, ly) = (g.length, g.width + 2.0 * wall);
        let particles = relaxed_fluid(config, lx, ly);
        let domain = if channel {
            Domain::new([0.0, -wall], [lx, ly], [true, false])
        } else {
            Domain::new([0.0, 0.0], [lx, ly], [true, true])
        };
        let mut sim = Simulation::from_particles(config, particles, domain, Stream::PairNoise);
        if channel {
            let p = &mut sim.particles;
            for k in 0..p.len() {
                p.y[k] -= wall;
                if p.y[k] < 0.0 || p.y[k] >= g.width {
                    p.kind[k] = ParticleKind::Wall;
                }
            }
        }
        sim.thermalise();
        if config.substrate.enabled {
            let c0 = config.substrate.inlet_concentration;
            for k in 0..sim.particles.len() {
                if sim.particles.kind[k] != ParticleKind::Wall || config.substrate.wall_exchange {
                    sim.particles.c_s[k] = c0;
                }
            }
        }
        sim.initial_forces();
        Ok(sim)
    }

    /// A simulation continuing from a checkpointed state (see `checkpoint.rs`).
    pub(crate) fn resume(
        config: &Config,
        particles: Particles,
        step: u64,
        budget: Budget,
        inoculated: bool,
    ) -> Simulation {
        let mut sim = Simulation::from_particles(config, particles, domain_of(config), Stream::PairNoise);
        sim.step = step;
        sim.budget = budget;
        sim.inoculated = inoculated;
        sim
    }

    /// A simulation over given particles in `domain`, drawing pair noise from `noise_stream`.
    pub(super) fn from_particles(
        config: &Config,
        particles: Particles,
        domain: Domain,
        noise_stream: Stream,
    ) -> Simulation {
        let mobility = Mobility { biofilm_moves: config.biofilm.deformable };
        let n = particles.len();
        let channel = config.geometry.kind == BoxKind::Channel;
        let table = PairTable::new(&config.dpd, &config.biofilm, mobility);
        let exchange = config.substrate.enabled.then(|| ExchangeParams {
            walls: config.substrate.wall_exchange,
            ..ExchangeParams::new(config.substrate.lambda_ff, config.substrate.alpha)
        });
        Simulation {
            config: config.clone(),
            particles,
            domain,
            step: 0,
            budget: Budget::default(),
            inoculated: false,
            biofilm_force: 0.0,
            cells: CellList::new(&domain),
            cells_current: false,
            pairs: PairList::new(&domain, config.run.neighbour_skin),
            table,
            model: PaperModel::new(&table, exchange, exchange_across_x(config), config.dpd.dt),
            mobility,
            walls: channel.then_some(Walls { width: config.geometry.width, rule: config.geometry.wall_rule }),
            inlet: (channel && config.substrate.enabled)
                .then_some(Inlet { concentration: config.substrate.inlet_concentration, rule: config.substrate.inlet }),
            exchange,
            noise_stream,
            work: Workspace::default(),
            pred_vx: vec![0.0; n],
            pred_vy: vec![0.0; n],
            rate: vec![0.0; n],
            spread_scratch: Vec::new(),
            step_failure: None,
            sort_scratch: PermuteScratch::default(),
        }
    }

    /// Fresh Maxwell-Boltzmann velocities at k_B T for mobile particles, zero total momentum, plus
    /// the parabolic profile when configured; immobile particles at rest.
    pub(super) fn thermalise(&mut self) {
        let cfg = &self.config;
        let mut rng = setup_rng(cfg.seed, Stream::InitVelocities);
        let normal = Normal::new(0.0, cfg.dpd.kbt.sqrt()).expect("kbt > 0");
        let p = &mut self.particles;
        let mut order: Vec<usize> = (0..p.len()).collect();
        order.sort_unstable_by_key(|&k| p.id[k]);
        let (mut sx, mut sy, mut count) = (0.0, 0.0, 0usize);
        for &k in &order {
            if self.mobility.moves(p.kind[k]) {
                p.vx[k] = normal.sample(&mut rng);
                p.vy[k] = normal.sample(&mut rng);
                sx += p.vx[k];
                sy += p.vy[k];
                count += 1;
            } else {
                p.vx[k] = 0.0;
                p.vy[k] = 0.0;
            }
        }
        let (mx, my) = (sx / count.max(1) as f64, sy / count.max(1) as f64);
        let parabolic = cfg.run.initial_flow == InitialFlow::Parabolic && self.walls.is_some();
        let (g, w, nu) = (cfg.dpd.body_force, cfg.geometry.width, cfg.run.nu_initial);
        for k in 0..p.len() {
            if self.mobility.moves(p.kind[k]) {
                p.vx[k] -= mx;
                p.vy[k] -= my;
                if parabolic {
                    p.vx[k] += g * p.y[k] * (w - p.y[k]) / (2.0 * nu);
                }
            }
        }
    }

    /// Forces at the start, with the current velocities standing in for the predicted ones.
    pub(super) fn initial_forces(&mut self) {
        self.pred_vx.copy_from_slice(&self.particles.vx);
        self.pred_vy.copy_from_slice(&self.particles.vy);
        self.forces_only(self.drift());
    }
}

/// Fluid at density rho in an lx x ly periodic box: positions uniform at random, then relaxed
/// with the fluid-fluid DPD interaction for `geometry.wall_relaxation`, so that walls cut from it
/// have the fluid's structure.
fn relaxed_fluid(config: &Config, lx: f64, ly: f64) -> Particles {
    let n = (config.dpd.density * lx * ly).round() as usize;
    let mut rng = setup_rng(config.seed, Stream::InitPositions);
    let mut particles = Particles::default();
    for _ in 0..n {
        let x = rng.random::<f64>() * lx;
        let y = rng.random::<f64>() * ly;
        particles.push(ParticleKind::Fluid, x, y);
    }
    let steps = (config.geometry.wall_relaxation / config.dpd.dt).round() as u64;
    if steps == 0 {
        return particles;
    }
    let mut relax = config.clone();
    relax.geometry.kind = BoxKind::Periodic;
    relax.dpd.body_force = 0.0;
    relax.substrate.enabled = false;
    relax.biofilm.enabled = false;
    let domain = Domain::new([0.0, 0.0], [lx, ly], [true, true]);
    let mut sim = Simulation::from_particles(&relax, particles, domain, Stream::WallPreparation);
    sim.thermalise();
    sim.initial_forces();
    for _ in 0..steps {
        sim.advance();
    }
    let mut p = sim.particles;
    // Hand back in id order so the caller's set-up does not depend on the relaxation's re-sorts.
    let mut order: Vec<u32> = (0..p.len() as u32).collect();
    let slot = p.slots_by_id();
    for (id, o) in order.iter_mut().enumerate() {
        *o = slot[id] as u32;
    }
    p.permute(&order, &mut PermuteScratch::default());
    p
}
