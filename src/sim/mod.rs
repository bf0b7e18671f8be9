//! The simulation: state, set-up and the order of operations in one time step.

use multiversion::multiversion;
use std::borrow::Cow;

use crate::biology::biomass;
use crate::biology::reaction::{Reacted, Reaction};
use crate::config::{BoxKind, Config, ConfigError, Dpd, InitialFlow};
use crate::engine::cells::{CellList, Domain, brute_force_pairs};
use crate::engine::fixed::from_fine;
use crate::engine::integrate;
use crate::engine::neighbours::{Drift, PairList, listed_pairs_within_cutoff};
use crate::engine::pass::PairModel;
use crate::engine::pass::{PassSettings, Workspace, pair_pass};
use crate::engine::rng::{Stream, setup_rng};
use crate::engine::simd::Instructions;
use crate::engine::state::{PIECE, apply_permutation, chunk_len, claim_for_writing};
use crate::engine::team;
use crate::model::dpd::{Mobility, PairTable};
use crate::model::exchange::ExchangeParams;
use crate::model::paper::{EXCHANGED, PaperModel, paper_reference};
use crate::model::walls::{Inlet, Walls, apply_boundaries};
use crate::particles::{Chunk, ParticleKind, Particles, PermuteScratch, SharedParticles};
use rand::RngExt;
use rand_distr::{Distribution, Normal};

/// Running totals of the substrate and biomass budgets (dimensionless amounts: sums of c_s or c_b
/// over particles). Each step's terms are summed exactly (fine fixed point, see `fixed.rs`)
/// before they are added, so the totals do not depend on the thread count or storage order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Budget {
    /// Substrate brought in by fluid re-entering through the inlet.
    pub substrate_inflow: f64,
    /// Substrate taken up by biofilm (Monod sink).
    pub substrate_consumed: f64,
    /// Substrate added by clamping c_s at 0 after a fluctuating exchange.
    pub substrate_clamped: f64,
    /// Biomass discarded by spreading with no fluid particle in range.
    pub biomass_discarded: f64,
    /// Net biomass grown (Eq. 20 over all biofilm particles, decay included).
    pub biomass_grown: f64,
}

/// Particles from which storage is re-sorted at pair-list rebuilds ([`REBUILDS_PER_RESORT`];
/// besides every `run.resort_interval` steps). Below it the hot state (~100 bytes per particle) fits in the L2
/// cache and the permutation costs more than it saves (measured: 3% slower at 4,400 particles;
/// at 10^6 particles the step is 2.3x faster with it).
const RESORT_AT_REBUILD: usize = 16_384;

/// In those systems, storage is re-sorted before every this many-th rebuild: particles move
/// about half the skin between rebuilds, so the order stays nearly sorted for a few of them
/// (measured at 10^6 particles, one thread: 146-154 ns per particle-step against 159-161 with a
/// re-sort at every rebuild; the machine's noise hides any difference between 4 and 8).
const REBUILDS_PER_RESORT: u64 = 4;

/// The pair pass against the brute-force all-pairs reference ([`Simulation::reference_check`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceCheck {
    /// Largest difference of a pair force component, bonds included [energy / r_c].
    pub force_difference: f64,
    /// Largest difference of a substrate exchange rate [1 / time].
    pub rate_difference: f64,
    /// Largest difference of a bond force component (the pass's: its forces less those without
    /// bonds) [energy / r_c].
    pub bond_difference: f64,
    /// Largest bond force component of the reference (0 without bonds) [energy / r_c].
    pub bond_scale: f64,
    /// Pairs within r_c (other than wall-wall pairs, which the list leaves out) found by the list
    /// and not by the all-pairs search, or the other way round.
    pub missing_pairs: usize,
}

/// A running simulation.
#[derive(Clone)]
pub struct Simulation {
    /// The resolved configuration.
    pub config: Config,
    /// Particle state.
    pub particles: Particles,
    /// The box.
    pub domain: Domain,
    /// Steps taken since the start.
    pub step: u64,
    /// Budgets since the start.
    pub budget: Budget,
    /// Whether the biofilm has been inoculated.
    pub inoculated: bool,
    /// Force along x on each moving biofilm particle [energy / r_c]; 0 in every run (the paper
    /// drives only the fluid), set by the elasticity validation to shear a bonded slab.
    pub biofilm_force: f64,
    /// Cells of width r_c for spreading, built on demand.
    cells: CellList,
    /// Whether `cells` holds the current positions and storage order.
    cells_current: bool,
    pairs: PairList,
    table: PairTable,
    /// The pair model of the pass, from `table` and `exchange`.
    model: PaperModel,
    mobility: Mobility,
    walls: Option<Walls>,
    inlet: Option<Inlet>,
    exchange: Option<ExchangeParams>,
    noise_stream: Stream,
    work: Workspace,
    pred_vx: Vec<f64>,
    pred_vy: Vec<f64>,
    rate: Vec<f64>,
    /// The particles that spread this step, (id, slot) in order of id (scratch).
    spread_scratch: Vec<(u32, usize)>,
    /// What the health test made during the last step found wrong (see [`Self::step_health`]).
    step_failure: Option<String>,
    sort_scratch: PermuteScratch,
}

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
            Domain { lx, y0: -wall, ly, periodic_y: false }
        } else {
            Domain { lx, y0: 0.0, ly, periodic_y: true }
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
                if sim.particles.kind[k] != ParticleKind::Wall {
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
    fn from_particles(config: &Config, particles: Particles, domain: Domain, noise_stream: Stream) -> Simulation {
        let mobility = Mobility { biofilm_moves: config.biofilm.deformable };
        let n = particles.len();
        let channel = config.geometry.kind == BoxKind::Channel;
        let table = PairTable::new(&config.dpd, &config.biofilm, mobility);
        let exchange =
            config.substrate.enabled.then(|| ExchangeParams::new(config.substrate.lambda_ff, config.substrate.alpha));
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
                .then_some(Inlet { concentration: config.substrate.inlet_concentration }),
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
    fn thermalise(&mut self) {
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

    /// Time since the start [time].
    pub fn elapsed(&self) -> f64 {
        self.step as f64 * self.config.dpd.dt
    }

    /// Time measured from inoculation (negative during equilibration) [time].
    pub fn time(&self) -> f64 {
        self.elapsed() - self.config.run.equilibration
    }

    /// Which particles are integrated.
    pub fn mobility(&self) -> Mobility {
        self.mobility
    }

    /// The pair model of the pair pass.
    pub fn pair_model(&self) -> &PaperModel {
        &self.model
    }

    /// The Verlet pair list of the pair pass.
    pub fn pair_list(&self) -> &PairList {
        &self.pairs
    }

    /// The pair-pass settings of the current step: its noise, no constant force, forces stored.
    fn pass_settings(&self) -> PassSettings {
        PassSettings::new(self.config.seed, self.noise_stream, self.step)
    }

    /// A cell list (width r_c) of the current positions: the one spreading last built, if it
    /// is still current, else built here.
    pub fn cells(&self) -> Cow<'_, CellList> {
        if self.cells_current {
            Cow::Borrowed(&self.cells)
        } else {
            let mut cells = CellList::new(&self.domain);
            cells.build(&self.particles.x, &self.particles.y);
            Cow::Owned(cells)
        }
    }

    /// Forces at the start, with the current velocities standing in for the predicted ones.
    fn initial_forces(&mut self) {
        self.pred_vx.copy_from_slice(&self.particles.vx);
        self.pred_vy.copy_from_slice(&self.particles.vy);
        self.forces_only(self.drift());
    }

    /// The displacements since the last pair-list build, all particles in one chunk (the step
    /// itself gathers them in parallel chunks while it moves the particles).
    fn drift(&self) -> Drift {
        self.pairs.drift(&self.particles.x, &self.particles.y, 0, &self.domain)
    }

    /// Re-sorts storage and rebuilds the Verlet pair list when it is stale (`drift`: the
    /// bounding box of the displacements since its build, see [`PairList::stale_after`]), and
    /// evaluates the pair pass and body force at the current positions with the predicted
    /// velocities; the noise is that of step `self.step`; then `finish` on each piece of
    /// particles with its predicted velocities and the [`Mover`] of the next step, its results
    /// combined by `combine` (see [`pair_pass`]). The forces are stored in the particles' arrays
    /// unless `store_forces` is false ([`PassSettings::store_forces`]). The width-r_c cell list
    /// is left to be built when spreading needs it.
    fn compute_forces<R: Send + Default>(
        &mut self,
        drift: Drift,
        store_forces: bool,
        finish: impl Fn(&mut Chunk, (&mut [f64], &mut [f64]), &[f64], &Mover) -> R + Sync,
        combine: impl Fn(R, R) -> R + Sync,
    ) -> R {
        // The positions have changed since the cell list was built.
        self.cells_current = false;
        let stale = self.pairs.stale_after(drift, &self.particles.x, &self.particles.y, &self.domain);
        if stale
            && self.particles.len() >= RESORT_AT_REBUILD
            && self.pairs.generation().is_multiple_of(REBUILDS_PER_RESORT)
        {
            // In large systems storage is re-sorted by the pair list's cells before every few
            // rebuilds, so that the build and the pair pass walk memory nearly in order (results
            // do not depend on it); the rebuild then reuses that sort.
            // The forces and exchange rates are about to be computed anew and are not permuted.
            let order = self.pairs.sorting_order(&self.particles.x, &self.particles.y);
            self.particles.permute_all_but_forces(order, &mut self.sort_scratch);
            for v in [&mut self.pred_vx, &mut self.pred_vy] {
                apply_permutation(v, order, &mut self.sort_scratch.values);
            }
            self.pairs.storage_sorted();
        }
        let p = &self.particles;
        if stale {
            self.pairs.rebuild(&p.x, &p.y, &p.id, (&p.kind, self.model.silent()), &self.domain);
        }
        let mut settings = self.pass_settings();
        // The body force drives the fluid; moving biofilm gets `biofilm_force` (0 in runs).
        settings.kind_force[ParticleKind::Fluid as usize][0] = self.config.dpd.body_force;
        settings.store_forces = store_forces;
        if self.mobility.biofilm_moves {
            settings.kind_force[ParticleKind::Biofilm as usize][0] = self.biofilm_force;
        }
        let (walls, inlet) = (self.walls.as_ref(), self.inlet.as_ref());
        let mover = Mover::new(&self.pairs, &self.domain, walls, inlet, self.mobility, &self.config.dpd);
        let vel = (&mut self.pred_vx[..], &mut self.pred_vy[..]);
        let (p, rate, work) = (&mut self.particles, &mut self.rate, &mut self.work);
        let finish = |c: &mut Chunk, predicted: (&mut [f64], &mut [f64]), [rate]: [&[f64]; 1]| {
            finish(c, predicted, rate, &mover)
        };
        let model = (&self.model, &settings);
        pair_pass(
            &self.pairs,
            &self.domain,
            (SharedParticles::new(p), EXCHANGED),
            vel,
            model,
            [rate],
            work,
            finish,
            combine,
        )
    }

    /// [`Self::compute_forces`] with nothing after the sums.
    fn forces_only(&mut self, drift: Drift) {
        self.compute_forces(drift, true, |_, _, _, _| {}, |(), ()| ());
    }

    /// The pair pass (with the simulation's list as it stands, built up to `skin` / 2 of motion
    /// ago) in the instruction set `instructions` against the brute-force all-pairs reference at
    /// the current state ([`ReferenceCheck`]).
    pub fn reference_check(&self, instructions: Instructions) -> ReferenceCheck {
        let settings = PassSettings { instructions, ..self.pass_settings() };
        let pass = |model: &PaperModel| {
            let mut p = self.particles.clone();
            let mut rate = vec![0.0; p.len()];
            let (mut vx, mut vy) = (self.pred_vx.clone(), self.pred_vy.clone());
            let (vel, work) = ((&mut vx[..], &mut vy[..]), &mut Workspace::default());
            let (pairs, domain, model) = (&self.pairs, &self.domain, (model, &settings));
            let shared = (SharedParticles::new(&mut p), EXCHANGED);
            pair_pass(pairs, domain, shared, vel, model, [&mut rate], work, |_, _, _| {}, |(), ()| ());
            (p.fx, p.fy, rate)
        };
        let (fx, fy, rate) = pass(&self.model);
        let p = &self.particles;
        let c = &self.config;
        let (vel, noise) = ((&self.pred_vx[..], &self.pred_vy[..]), (c.seed, self.noise_stream, self.step));
        let across = exchange_across_x(c);
        let brute = paper_reference(&self.domain, p, vel, &self.table, self.exchange, across, noise, c.dpd.dt);
        let largest = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let force_difference = largest(&fx, &brute.fx).max(largest(&fy, &brute.fy));
        let rate_difference = largest(&rate, &brute.rate);
        let bond_scale = brute.bond_fx.iter().chain(&brute.bond_fy).fold(0.0, |m: f64, f| m.max(f.abs()));
        // The pass's bond forces: its forces less those of the same pass without bonds.
        let without = PaperModel::new(&self.table.without_bonds(), self.exchange, across, c.dpd.dt);
        let (free_x, free_y, _) = pass(&without);
        let bonds = |f: &[f64], free: &[f64]| f.iter().zip(free).map(|(f, g)| f - g).collect::<Vec<_>>();
        let bond_difference =
            largest(&bonds(&fx, &free_x), &brute.bond_fx).max(largest(&bonds(&fy, &free_y), &brute.bond_fy));
        let listed = listed_pairs_within_cutoff(&self.pairs, &p.x, &p.y, &p.id, &self.domain);
        // The list leaves out wall-wall pairs (no force, no substrate).
        let slot = p.slots_by_id();
        let wall = |id: u32| p.kind[slot[id as usize]] == ParticleKind::Wall;
        let mut brute_pairs = brute_force_pairs(&p.x, &p.y, &p.id, &self.domain);
        brute_pairs.retain(|&(a, b)| !(wall(a) && wall(b)));
        let missing_pairs = listed.iter().filter(|q| brute_pairs.binary_search(q).is_err()).count()
            + brute_pairs.iter().filter(|q| listed.binary_search(q).is_err()).count();
        ReferenceCheck { force_difference, rate_difference, bond_difference, bond_scale, missing_pairs }
    }

    /// Checks the state after a step: every position, velocity, c_s and c_b finite; no speed
    /// above 50 sqrt(k_B T) + 100 g W (far beyond thermal and flow speeds: a runaway); every mobile
    /// particle inside the box, and fluid between the wall surfaces. The error names the step,
    /// the particle id and the quantity (of the first failing slot). The particles are scanned
    /// in parallel chunks by a branch-free test; only a chunk that fails is searched for the
    /// message. A run uses [`Self::step_health`], the same test made during the step.
    pub fn check_health(&self) -> Result<(), String> {
        let n = self.particles.len();
        let len = chunk_len(n);
        let failing_chunk = team::map_reduce(
            0..n.div_ceil(len),
            |c| {
                let slots = c * len..((c + 1) * len).min(n);
                (!self.all_healthy(slots.clone())).then_some(slots.start)
            },
            || None,
            |a: Option<usize>, b| a.or(b),
        );
        let Some(start) = failing_chunk else { return Ok(()) };
        let (p, s) = (&self.particles, start..self.particles.len());
        let (v, c) = ((&p.vx[s.clone()], &p.vy[s.clone()]), (&p.c_s[s.clone()], &p.c_b[s.clone()]));
        let limits = self.health_limits();
        let (q, what) =
            first_problem(&p.x[s.clone()], &p.y[s.clone()], v, c, &p.kind[s], &limits).expect("a failing chunk");
        Err(blow_up(self.step, p.id[start + q], &what))
    }

    /// The runaway speed of [`Self::check_health`] [r_c / time].
    fn runaway_speed(&self) -> f64 {
        let c = &self.config;
        50.0 * c.dpd.kbt.sqrt() + 100.0 * c.dpd.body_force * c.geometry.width
    }

    /// The y range allowed to a moving particle of `kind` [r_c]: fluid stays between the wall
    /// surfaces, everything else in the box.
    #[inline]
    fn allowed_y(&self, kind: ParticleKind) -> (f64, f64) {
        match self.walls {
            Some(w) if kind == ParticleKind::Fluid => (0.0, w.width),
            _ => (self.domain.y0, self.domain.y0 + self.domain.ly),
        }
    }

    /// Whether every slot in `slots` passes the tests of [`Self::check_health`] (the same tests
    /// as [`Self::problem`]).
    fn all_healthy(&self, slots: std::ops::Range<usize>) -> bool {
        let p = &self.particles;
        let s = slots;
        let (x, y, vx, vy) = (&p.x[s.clone()], &p.y[s.clone()], &p.vx[s.clone()], &p.vy[s.clone()]);
        all_healthy(x, y, (vx, vy), (&p.c_s[s.clone()], &p.c_b[s.clone()]), &p.kind[s], &self.health_limits())
    }

    /// The limits of the health test.
    fn health_limits(&self) -> HealthLimits {
        use ParticleKind::*;
        debug_assert_eq!(self.allowed_y(Wall), self.allowed_y(Biofilm));
        let runaway = self.runaway_speed();
        HealthLimits {
            lx: self.domain.lx,
            fluid_y: self.allowed_y(Fluid),
            other_y: self.allowed_y(Biofilm),
            mobility: self.mobility,
            runaway,
            runaway2: runaway * runaway,
            exchange: self.exchange.is_some(),
        }
    }

    /// The health test made while the last step ran ([`Self::advance`]), which costs no pass
    /// of its own: the tests of [`Self::check_health`] on the positions and velocities after the
    /// step and, when substrate is exchanged (otherwise no step changes them), on c_s and c_b as
    /// the step found them (so a failure of the substrate or biomass update shows one step
    /// later). Ok before the first step. After a failure inside
    /// [`Self::advance_by`] the particles may already have moved on by half a step.
    pub fn step_health(&self) -> Result<(), String> {
        self.step_failure.clone().map_or(Ok(()), Err)
    }

    /// One time step (see ARCHITECTURE.md for the order of operations).
    pub fn advance(&mut self) {
        self.advance_by(1);
    }

    /// `steps` time steps, or fewer when one fails its health test ([`Self::step_health`]).
    /// Where nothing happens between two steps of the call (no spreading, inoculation or
    /// re-sort), steps 1-2 of the next step run in the phase that ends this one, on each piece
    /// of particles while it is in cache: the same operations on the same values, so the results
    /// are bit-identical to single steps.
    pub fn advance_by(&mut self, steps: u64) {
        let mut moved = None;
        // The largest biomass of a biofilm particle, while known (see `nothing_after_step`).
        let mut max_biomass = self.exchange.is_some().then(|| self.max_biomass());
        for left in (0..steps).rev() {
            // 1-2. Positions and predicted velocities, boundaries, displacements (unless the last
            // step did them).
            let Moved { inflow, drift } = moved.take().unwrap_or_else(|| self.move_particles());
            self.budget.substrate_inflow += from_fine(inflow);
            self.step += 1;
            // 3-5. Forces, velocities, the health test and the reactions (and maybe 1-2 of the
            // next step).
            let fuse = left > 0 && self.nothing_after_step(max_biomass);
            let reacted;
            (moved, reacted) = self.finish_step(drift, fuse);
            // 5. Spreading, when some biofilm particle has biomass to give.
            if self.exchange.is_some() {
                let spread = self.settle(reacted);
                assert!(!(fuse && spread), "a step whose next step began in its last phase spread biomass");
                max_biomass = (!spread).then_some(reacted.max_biomass);
            }
            // 6. Inoculation at the end of equilibration.
            if self.inoculation_due() {
                let b = &self.config.biofilm;
                biomass::inoculate(
                    &mut self.particles,
                    b.inoculum,
                    b.initial_biomass,
                    &self.domain,
                    self.config.seed,
                    !self.mobility.biofilm_moves,
                );
                self.inoculated = true;
                max_biomass = None;
            }
            // 7. Occasional re-sort of storage by cell, for memory locality only.
            if self.step.is_multiple_of(self.config.run.resort_interval) {
                self.resort();
            }
            if self.step_failure.is_some() {
                return;
            }
        }
    }

    /// Steps 1-2 of a time step for every particle, per chunk in parallel and piece by piece
    /// ([`Mover::move_piece`]).
    fn move_particles(&mut self) -> Moved {
        let (walls, inlet) = (self.walls.as_ref(), self.inlet.as_ref());
        let mover = Mover::new(&self.pairs, &self.domain, walls, inlet, self.mobility, &self.config.dpd);
        let len = chunk_len(self.particles.len());
        let split = len < self.particles.len();
        let chunks = self.particles.chunks(len).zip(self.pred_vx.chunks_mut(len)).zip(self.pred_vy.chunks_mut(len));
        team::map_reduce(
            chunks,
            |((c, px), py)| {
                if split {
                    // Other threads may have read this chunk since its thread last wrote it (the
                    // run driver's field sample, the windows of the last pass): its lines are
                    // claimed at once rather than store by store.
                    for values in [&*c.x, &*c.y, &*c.vx, &*c.vy, &*px, &*py] {
                        claim_for_writing(values);
                    }
                }
                let pieces = c.pieces(PIECE).zip(px.chunks_mut(PIECE)).zip(py.chunks_mut(PIECE));
                pieces.fold(Moved::default(), |m, ((mut c, px), py)| m.and(mover.move_piece(&mut c, (px, py))))
            },
            Moved::default,
            Moved::and,
        )
    }

    /// Steps 3-5 of a time step but spreading: pair list (rebuilt when stale), pair forces and
    /// substrate exchange rates at the new positions, then, in the phase that sums the forces
    /// and per piece, the velocities, the health test (the first failure is kept), with
    /// substrate the reactions ([`Reaction::react`]), and with `fuse` steps 1-2 of the next step.
    /// Returns what the next step's 1-2 gave (with `fuse`) and what the reactions did.
    fn finish_step(&mut self, drift: Drift, fuse: bool) -> (Option<Moved>, Reacted) {
        let (limits, step) = (self.health_limits(), self.step);
        let reaction = self.exchange.is_some().then(|| Reaction::new(&self.config.biofilm, self.config.dpd.dt));
        // A fused step's forces are used up by correct and predict on the piece: the next
        // step computes them anew before anything reads them.
        let (failure, moved, reacted) = self.compute_forces(
            drift,
            !fuse,
            |c, predicted, rate, mover| {
                integrate::correct(c.core(), mover.mobility.kinds(), mover.dt);
                // The health test sees c_s and c_b as the step found them.
                let failure = step_failure(c, &limits, step);
                let reacted = reaction.map_or_else(Reacted::default, |r| r.react(c.kind, rate, c.c_s, c.c_b));
                (failure, if fuse { mover.move_piece(c, predicted) } else { Moved::default() }, reacted)
            },
            |a, b| (a.0.or(b.0), a.1.and(b.1), a.2.and(b.2)),
        );
        self.step_failure = failure;
        (fuse.then_some(moved), reacted)
    }

    /// Whether nothing happens between the end of this step and the start of the next: no
    /// inoculation and no re-sort due and, with substrate, no spreading: before inoculation
    /// there is none, and after it none while no biofilm particle can pass c_b = 1 in this step
    /// from `max_biomass`, the largest biomass before it ([`Reaction::cannot_give`]; `None`:
    /// not known).
    fn nothing_after_step(&self, max_biomass: Option<f64>) -> bool {
        let reaction = Reaction::new(&self.config.biofilm, self.config.dpd.dt);
        let no_spreading =
            self.exchange.is_none() || !self.inoculated || max_biomass.is_some_and(|m| reaction.cannot_give(m));
        no_spreading && !self.inoculation_due() && !self.step.is_multiple_of(self.config.run.resort_interval)
    }

    /// The largest c_b of a biofilm particle (0 without biofilm).
    fn max_biomass(&self) -> f64 {
        let p = &self.particles;
        p.kind.iter().zip(&p.c_b).filter(|(k, _)| **k == ParticleKind::Biofilm).fold(0.0, |m, (_, &c)| m.max(c))
    }

    /// Whether the biofilm is inoculated at the end of this step: the end of equilibration.
    fn inoculation_due(&self) -> bool {
        self.config.biofilm.enabled && !self.inoculated && self.time() >= -1e-9
    }

    /// One step with every particle held in place: only substrate exchange, uptake and biomass
    /// change (Eqs. 19-20) act. Used by validation cases on frozen configurations.
    pub fn advance_frozen(&mut self) {
        self.step += 1;
        self.forces_only(self.drift());
        self.transport_and_react(self.config.dpd.dt);
    }

    /// Substrate update (Eq. 19: the exchange rates of the last pair pass, then the Monod sink)
    /// and biomass update with spreading (Eq. 20) over one step of `dt` [time], on all particles
    /// at once: step 5 on its own (a step does it inside its last phase), public for the
    /// benchmarks.
    pub fn transport_and_react(&mut self, dt: f64) {
        let p = &mut self.particles;
        let reacted = Reaction::new(&self.config.biofilm, dt).react(&p.kind, &self.rate, &mut p.c_s, &mut p.c_b);
        self.settle(reacted);
    }

    /// Adds what the reactions of a step did to the budgets, and spreads (Sec. II.B) when the
    /// biofilm is inoculated and some particle has biomass to give; returns whether it spread.
    fn settle(&mut self, reacted: Reacted) -> bool {
        let b = &mut self.budget;
        b.substrate_consumed += from_fine(reacted.consumed);
        b.substrate_clamped += from_fine(reacted.clamped);
        b.biomass_grown += from_fine(reacted.grown);
        if !(self.inoculated && reacted.gives()) {
            return false;
        }
        // Spreading needs the cell list of the current positions.
        let p = &mut self.particles;
        biomass::givers(p, &mut self.spread_scratch);
        if !self.cells_current {
            self.cells.build(&p.x, &p.y);
            self.cells_current = true;
        }
        let fixed = !self.mobility.biofilm_moves;
        let s = biomass::spread(p, &self.cells, &self.domain, &self.spread_scratch, fixed);
        self.budget.biomass_discarded += s.discarded;
        true
    }

    /// Turns every fluid particle for which `inside(x, y)` holds into a biofilm particle with
    /// biomass `c_b` (a prescribed biofilm shape, for validation and cross-validation); returns how
    /// many were turned. Forces are re-evaluated so that the next step starts consistently.
    pub fn place_biofilm(&mut self, inside: impl Fn(f64, f64) -> bool, c_b: f64) -> usize {
        let fixed = !self.mobility.biofilm_moves;
        let mut count = 0;
        for k in 0..self.particles.len() {
            let p = &mut self.particles;
            if p.kind[k] == ParticleKind::Fluid && inside(p.x[k], p.y[k]) {
                biomass::convert_to_biofilm(p, k, c_b, fixed);
                if fixed {
                    self.pred_vx[k] = 0.0;
                    self.pred_vy[k] = 0.0;
                }
                count += 1;
            }
        }
        self.forces_only(self.drift());
        count
    }

    /// Re-sorts particle storage in cell order. Results do not depend on storage order.
    pub fn resort(&mut self) {
        self.cells.build(&self.particles.x, &self.particles.y);
        let mut order = std::mem::take(&mut self.sort_scratch.order);
        order.clear();
        order.extend_from_slice(self.cells.cell_order());
        self.permute_storage(&order);
        self.sort_scratch.order = order;
    }

    /// Permutes storage by `order` (new slot k holds old slot order[k]); used by `resort` and by
    /// the tests of storage-order independence.
    pub fn permute_storage(&mut self, order: &[u32]) {
        self.particles.permute(order, &mut self.sort_scratch);
        self.pairs.invalidate();
        for v in [&mut self.pred_vx, &mut self.pred_vy, &mut self.rate] {
            apply_permutation(v, order, &mut self.sort_scratch.values);
        }
        self.cells_current = false;
    }
}

/// The box of a configuration: a channel spans the wall layers below y = 0 and above y = width.
fn domain_of(config: &Config) -> Domain {
    let g = &config.geometry;
    match g.kind {
        BoxKind::Channel => {
            Domain { lx: g.length, y0: -g.wall_thickness, ly: g.width + 2.0 * g.wall_thickness, periodic_y: false }
        }
        BoxKind::Periodic => Domain { lx: g.length, y0: 0.0, ly: g.width, periodic_y: true },
    }
}

/// Whether substrate crosses the periodic x boundary: only in a periodic box; in a channel that
/// boundary is the inlet/outlet plane.
fn exchange_across_x(config: &Config) -> bool {
    config.geometry.kind == BoxKind::Periodic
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
    let domain = Domain { lx, y0: 0.0, ly, periodic_y: true };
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

/// What steps 1-2 of a time step need: the integrator's first half, the boundaries and the
/// pair list whose displacements are tracked.
struct Mover<'a> {
    pairs: &'a PairList,
    domain: &'a Domain,
    walls: Option<&'a Walls>,
    inlet: Option<&'a Inlet>,
    mobility: Mobility,
    /// Time step [time].
    dt: f64,
    /// Groot-Warren lambda of the predicted velocity (dimensionless).
    lambda: f64,
}

impl<'a> Mover<'a> {
    /// The mover of a simulation's pair list, box, boundaries and kinds that move, with the time
    /// step and lambda of `dpd`.
    fn new(
        pairs: &'a PairList,
        domain: &'a Domain,
        walls: Option<&'a Walls>,
        inlet: Option<&'a Inlet>,
        mobility: Mobility,
        dpd: &Dpd,
    ) -> Mover<'a> {
        Mover { pairs, domain, walls, inlet, mobility, dt: dpd.dt, lambda: dpd.verlet_lambda }
    }

    /// Steps 1-2 of a time step on one piece of particles with its predicted velocities:
    /// positions and predicted velocities (Groot-Warren); periodic wrap, inlet and wall
    /// reflection; the displacements since the pair-list build.
    fn move_piece(&self, c: &mut Chunk, (px, py): (&mut [f64], &mut [f64])) -> Moved {
        integrate::predict(c.core(), (&mut *px, &mut *py), self.mobility.kinds(), self.dt, self.lambda);
        let (lx, ly) = (self.domain.lx, self.domain.ly);
        let inflow = apply_boundaries(c, (px, py), self.mobility, lx, ly, self.walls, self.inlet);
        Moved { inflow, drift: self.pairs.drift(c.x, c.y, c.offset, self.domain) }
    }
}

/// What moving particles gives: the substrate brought in through the inlet [fine units of
/// c_s] and the bounding box of the displacements since the pair-list build.
#[derive(Clone, Copy, Debug, Default)]
struct Moved {
    inflow: i128,
    drift: Drift,
}

impl Moved {
    /// Both together (exact: an integer sum and a union of boxes).
    fn and(self, other: Moved) -> Moved {
        Moved { inflow: self.inflow + other.inflow, drift: self.drift.union(other.drift) }
    }
}

/// The error of the health test of step `step` for the first failing particle of `c`, if any.
fn step_failure(c: &Chunk, limits: &HealthLimits, step: u64) -> Option<String> {
    let (v, conc) = ((&*c.vx, &*c.vy), (&*c.c_s, &*c.c_b));
    // Without substrate exchange no step changes c_s or c_b, and their test is left out.
    let concentrations_ok = !limits.exchange || all_finite(conc.0, conc.1);
    if all_moving_healthy(c.x, c.y, v, c.kind, limits) && concentrations_ok {
        return None;
    }
    let (q, what) = first_problem(c.x, c.y, v, conc, c.kind, limits)?;
    Some(blow_up(step, c.id[q], &what))
}

/// The message of a failed health test.
fn blow_up(step: u64, id: u32, what: &str) -> String {
    format!("blow-up at step {step}: particle id {id}: {what}")
}

/// The first index of the slices failing a test of [`all_healthy`], and what is wrong there.
fn first_problem(
    x: &[f64],
    y: &[f64],
    (vx, vy): (&[f64], &[f64]),
    (c_s, c_b): (&[f64], &[f64]),
    kind: &[ParticleKind],
    limits: &HealthLimits,
) -> Option<(usize, String)> {
    let problem = |k: usize| {
        for (name, v) in [("x", x[k]), ("y", y[k]), ("vx", vx[k]), ("vy", vy[k]), ("c_s", c_s[k]), ("c_b", c_b[k])] {
            if !v.is_finite() {
                return Some(format!("{name} = {v} is not finite"));
            }
        }
        let speed2 = vx[k] * vx[k] + vy[k] * vy[k];
        if speed2 > limits.runaway2 {
            return Some(format!("speed {:.3} exceeds the runaway limit {:.1}", speed2.sqrt(), limits.runaway));
        }
        if !limits.mobility.moves(kind[k]) {
            return None;
        }
        if x[k] < 0.0 || x[k] >= limits.lx {
            return Some(format!("x = {} left the box [0, {})", x[k], limits.lx));
        }
        let (lo, hi) = if kind[k] == ParticleKind::Fluid { limits.fluid_y } else { limits.other_y };
        if y[k] < lo || y[k] > hi {
            return Some(format!("y = {} escaped [{lo}, {hi}]", y[k]));
        }
        None
    };
    (0..x.len()).find_map(|k| problem(k).map(|what| (k, what)))
}

/// What [`Simulation::check_health`] allows: x in [0, `lx`), y in `fluid_y` for fluid and in
/// `other_y` for moving biofilm (walls never move), squared speeds up to `runaway2`.
struct HealthLimits {
    /// Box length [r_c].
    lx: f64,
    /// Allowed y range of fluid, and of the other kinds [r_c].
    fluid_y: (f64, f64),
    other_y: (f64, f64),
    /// Which kinds move (and so must stay inside).
    mobility: Mobility,
    /// Runaway speed [r_c / time] and its square.
    runaway: f64,
    runaway2: f64,
    /// Whether substrate is exchanged, the only way a step changes c_s and c_b (so that the
    /// test during a step looks at them).
    exchange: bool,
}

/// Whether every particle of the slices passes the health tests: positions and velocities
/// ([`all_moving_healthy`]) and concentrations ([`all_finite`]).
fn all_healthy(
    x: &[f64],
    y: &[f64],
    v: (&[f64], &[f64]),
    (c_s, c_b): (&[f64], &[f64]),
    kind: &[ParticleKind],
    limits: &HealthLimits,
) -> bool {
    all_moving_healthy(x, y, v, kind, limits) & all_finite(c_s, c_b)
}

/// Whether every value of both slices is finite (a loop the compiler vectorises).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn all_finite(a: &[f64], b: &[f64]) -> bool {
    let b = &b[..a.len()];
    let mut ok = true;
    for k in 0..a.len() {
        ok &= a[k].is_finite() & b[k].is_finite();
    }
    ok
}

/// The tests of [`all_healthy`] on positions and velocities, without branches on the values
/// (per-kind limits chosen by selects, all tests combined with `&`): a loop the compiler
/// vectorises.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn all_moving_healthy(
    x: &[f64],
    y: &[f64],
    (vx, vy): (&[f64], &[f64]),
    kind: &[ParticleKind],
    limits: &HealthLimits,
) -> bool {
    use ParticleKind::*;
    let n = x.len();
    let (y, vx, vy, kind) = (&y[..n], &vx[..n], &vy[..n], &kind[..n]);
    let mut ok = true;
    for k in 0..n {
        let finite = x[k].is_finite() & y[k].is_finite() & vx[k].is_finite() & vy[k].is_finite();
        let slow = vx[k] * vx[k] + vy[k] * vy[k] <= limits.runaway2;
        let fluid = kind[k] == Fluid;
        let moves = limits.mobility.moves(kind[k]);
        let (lo, hi) = if fluid { limits.fluid_y } else { limits.other_y };
        let inside = (x[k] >= 0.0) & (x[k] < limits.lx) & (y[k] >= lo) & (y[k] <= hi);
        ok &= finite & slow & (inside | !moves);
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::presets::preset;

    /// The poiseuille channel shrunk to 12 x 6 (walls relaxed for 0.1).
    fn small_channel() -> Simulation {
        let mut config = preset("poiseuille").expect("preset");
        config.geometry.length = 12.0;
        config.geometry.width = 6.0;
        config.geometry.wall_relaxation = 0.1;
        Simulation::new(&config).expect("simulation")
    }

    /// Each test of the health check fails on its own, the message names the first failing
    /// particle (lowest slot) and the quantity, and an immobile wall particle outside the
    /// fluid's range is not a failure.
    #[test]
    fn health_check_finds_the_first_bad_particle_of_each_kind_of_failure() {
        let sim = small_channel();
        assert_eq!(sim.check_health(), Ok(()));
        let fluid: Vec<usize> =
            (0..sim.particles.len()).filter(|&k| sim.particles.kind[k] == ParticleKind::Fluid).collect();
        let (first, later) = (fluid[3], fluid[fluid.len() - 2]);
        type Spoil = fn(&mut Particles, usize);
        let cases: [(Spoil, &str); 5] = [
            (|p, k| p.vx[k] = f64::NAN, "vx = NaN is not finite"),
            (|p, k| p.c_s[k] = f64::INFINITY, "c_s = inf is not finite"),
            (|p, k| p.vy[k] = 1e6, "exceeds the runaway limit"),
            (|p, k| p.x[k] = -0.5, "left the box"),
            (|p, k| p.y[k] = -0.25, "escaped [0, 6]"),
        ];
        for (spoil, what) in cases {
            let mut bad = sim.clone();
            spoil(&mut bad.particles, later);
            spoil(&mut bad.particles, first);
            let err = bad.check_health().expect_err(what);
            assert!(err.contains(what) && err.contains(&format!("particle id {}:", bad.particles.id[first])), "{err}");
        }
        let wall = (0..sim.particles.len()).find(|&k| sim.particles.kind[k] == ParticleKind::Wall).expect("walls");
        let mut moved = sim.clone();
        moved.particles.y[wall] = -0.5;
        assert_eq!(moved.check_health(), Ok(()));
    }

    /// Steps taken together, with the first half of each next step in the phase that ends the
    /// last, give the state of single steps bit for bit, across re-sorts and pair-list rebuilds.
    #[test]
    fn steps_taken_together_are_single_steps() {
        let mut single = small_channel();
        single.config.run.resort_interval = 7;
        let mut together = single.clone();
        for _ in 0..40 {
            single.advance();
        }
        together.advance_by(25);
        together.advance_by(15);
        assert!(single.pair_list().generation() > 3, "the list was rebuilt");
        assert_eq!((together.step, &together.particles), (single.step, &single.particles));
        assert_eq!(together.budget, single.budget);
    }

    /// Preset `name` in a channel 30 long (one chunk per thread on two threads), re-sorted every
    /// 7 steps.
    fn long_channel(name: &str) -> Config {
        let mut config = preset(name).expect("preset");
        (config.geometry.length, config.geometry.wall_relaxation) = (30.0, 0.1);
        config.run.resort_interval = 7;
        config
    }

    /// Steps on a team of two threads, where each thread goes on from its share of the pairs to
    /// its chunk in the same phase (fused steps in poiseuille, steps with substrate in fig2), give
    /// the state of single steps on one thread bit for bit, across rebuilds and re-sorts.
    #[test]
    fn steps_on_a_team_of_two_are_single_steps_on_one_thread() {
        for name in ["poiseuille", "fig2"] {
            let config = long_channel(name);
            let mut single = Simulation::new(&config).expect("simulation");
            let mut team = single.clone();
            let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
            one.install(|| (0..40).for_each(|_| single.advance()));
            crate::engine::team::with_team(2, || {
                assert!(
                    crate::engine::team::runs_together(2) && chunk_len(team.particles.len()) < team.particles.len()
                );
                team.advance_by(25);
                team.advance_by(15);
            });
            assert!(single.pair_list().generation() > 3, "the list was rebuilt");
            assert_eq!((team.step, &team.particles), (single.step, &single.particles), "{name}");
            assert_eq!(team.budget, single.budget, "{name}");
        }
    }

    /// With a growing biofilm, steps taken together on a team of two give the state and budgets
    /// of single steps on one thread bit for bit: steps that react inside their last phase and
    /// begin the next there (while no particle can pass c_b = 1), then steps that spread. The
    /// colony is inoculated at the first step with biomass 0.9, which passes 1 after about a
    /// dozen steps.
    #[test]
    fn growing_steps_taken_together_are_single_steps() {
        let mut config = long_channel("fig2");
        (config.run.equilibration, config.biofilm.initial_biomass) = (0.0, 0.9);
        let reaction = Reaction::new(&config.biofilm, config.dpd.dt);
        assert!(reaction.cannot_give(0.9) && !reaction.cannot_give(1.0));
        let mut single = Simulation::new(&config).expect("simulation");
        let mut together = single.clone();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
        one.install(|| (0..40).for_each(|_| single.advance()));
        crate::engine::team::with_team(2, || {
            together.advance_by(25);
            together.advance_by(15);
        });
        let biofilm = single.particles.kind.iter().filter(|&&k| k == ParticleKind::Biofilm).count();
        assert!(biofilm > config.biofilm.inoculum, "the colony spread ({biofilm} particles)");
        assert_eq!((together.step, &together.particles), (single.step, &single.particles));
        assert_eq!(together.budget, single.budget);
    }

    /// The pass's per-thread sums are set back to 0 as they are added up and kept from pass to
    /// pass: after steps on one and on two threads, on rayon and on a team of two (windows that
    /// change at rebuilds and re-sorts, and on the team with the blocks and chunks that the two
    /// threads share out differently in every pass), the forces and exchange rates with the kept
    /// buffers are those of fresh ones, bit for bit, with substrate (fig2) and without
    /// (poiseuille).
    #[test]
    fn kept_pass_buffers_give_the_forces_of_fresh_ones() {
        for name in ["poiseuille", "fig2"] {
            let config = long_channel(name);
            for (threads, team) in [(1, false), (2, false), (2, true)] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
                let on_team = |body: &mut dyn FnMut()| {
                    if team { crate::engine::team::with_team(threads, body) } else { body() }
                };
                pool.install(|| {
                    on_team(&mut || {
                        assert_eq!(
                            crate::engine::team::runs_together(2),
                            team,
                            "the pass and the chunks run together on the team"
                        );
                        let mut sim = Simulation::new(&config).expect("simulation");
                        assert!(sim.particles.len() >= 2_048, "one chunk per thread on two threads");
                        assert_eq!(sim.exchange.is_some(), name == "fig2", "substrate exchanged in fig2 only");
                        for step in 1..=24 {
                            sim.advance();
                            if step % 6 == 0 {
                                let (mut kept, mut fresh) = (sim.clone(), sim.clone());
                                fresh.work = Workspace::default();
                                kept.forces_only(kept.drift());
                                fresh.forces_only(fresh.drift());
                                let forces =
                                    |s: &Simulation| (s.particles.fx.clone(), s.particles.fy.clone(), s.rate.clone());
                                assert!(
                                    forces(&kept) == forces(&fresh),
                                    "{name}, {threads} threads, team {team}, step {step}"
                                );
                            }
                        }
                        assert!(sim.pair_list().generation() > 3, "the list was rebuilt");
                    })
                });
            }
        }
    }

    /// The pass gives the same forces and exchange rates, bit for bit, in every instruction set
    /// the CPU offers: in a periodic box (equilibrium) with and without substrate (exchanged
    /// across the periodic x boundary), in the channel (poiseuille), with substrate (fig2) and
    /// with the bonds of a deformable biofilm (fig7, biofilm placed on the lower wall); the
    /// substrate varies along x, so that pairs exchange it.
    #[test]
    fn the_pass_gives_the_same_bits_in_every_instruction_set() {
        let mut box_with_substrate = long_channel("equilibrium");
        box_with_substrate.substrate.enabled = true;
        // (case, config, periodic across, substrate exchanged, bonds)
        let cases = [
            ("equilibrium", long_channel("equilibrium"), true, false, false),
            ("box with substrate", box_with_substrate, true, true, false),
            ("poiseuille", long_channel("poiseuille"), false, false, false),
            ("fig2", long_channel("fig2"), false, true, false),
            ("fig7", long_channel("fig7"), false, true, true),
        ];
        for (name, config, periodic, substrate, bonds) in cases {
            let mut sim = Simulation::new(&config).expect("simulation");
            if bonds {
                assert!(sim.place_biofilm(|x, y| y < 4.0 && (10.0..20.0).contains(&x), 1.0) > 100);
            }
            for _ in 0..5 {
                sim.advance();
            }
            let p = &mut sim.particles;
            for k in 0..p.len() {
                p.c_s[k] = (0.3 * p.x[k]).sin().abs();
            }
            let pass = |instructions| {
                let settings = PassSettings { instructions, ..sim.pass_settings() };
                let (mut p, mut rate) = (sim.particles.clone(), vec![0.0; sim.particles.len()]);
                let (mut vx, mut vy) = (sim.pred_vx.clone(), sim.pred_vy.clone());
                let (vel, work) = ((&mut vx[..], &mut vy[..]), &mut Workspace::default());
                let (pairs, domain, model) = (&sim.pairs, &sim.domain, (&sim.model, &settings));
                let shared = (SharedParticles::new(&mut p), EXCHANGED);
                pair_pass(pairs, domain, shared, vel, model, [&mut rate], work, |_, _, _| {}, |(), ()| ());
                let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<u64>>();
                (bits(&p.fx), bits(&p.fy), bits(&rate))
            };
            let portable = pass(Instructions::Portable);
            assert!(portable.0.iter().any(|&f| f != 0), "{name}: forces were computed");
            assert_eq!(portable.2.iter().any(|&c| c != 0), substrate, "{name}: substrate exchanged");
            assert_eq!(sim.domain.periodic_y, periodic, "{name}: periodic across");
            assert_eq!(sim.mobility.biofilm_moves, bonds, "{name}: bonds between biofilm particles");
            for &instructions in Instructions::available() {
                assert!(pass(instructions) == portable, "{name}: {instructions:?} differs from the portable pass");
            }
        }
    }

    /// The test made during a step finds what the scan after it finds: nothing in a healthy
    /// step, and the runaway particle when a velocity is spoilt before the step.
    #[test]
    fn step_health_reports_a_blow_up_of_the_step() {
        let mut sim = small_channel();
        sim.advance();
        assert_eq!((sim.step_health(), sim.check_health()), (Ok(()), Ok(())));
        let k = (0..sim.particles.len()).find(|&k| sim.particles.kind[k] == ParticleKind::Fluid).expect("fluid");
        let id = sim.particles.id[k];
        sim.particles.vy[k] = 1e6;
        sim.advance();
        let err = sim.step_health().expect_err("runaway");
        assert!(err.contains(&format!("particle id {id}:")) && err.contains(&format!("step {}", sim.step)), "{err}");
        assert_eq!(Err(err), sim.check_health());
    }
}
