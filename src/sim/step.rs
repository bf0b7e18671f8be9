//! One time step as a list of named rules ([`STEP`]), each in one of four phases: per piece of
//! particles before the pair pass, in the pass, per piece after it, and between steps. The step
//! runs the rules of each phase in the list's order; two steps fuse (the next step's first phase
//! runs on each piece right after this step's last, while the piece is in cache) only when every
//! rule between steps is idle, as each rule says of itself, so a rule added to the list cannot be
//! skipped by a fused step.

use super::Simulation;
use super::health::{HealthLimits, step_failure};
use crate::biology::reaction::{Reacted, Reaction};
use crate::biology::{inoculation, spreading};
use crate::engine::domain::Domain;
use crate::engine::fixed::from_fine;
use crate::engine::integrate;
use crate::engine::neighbours::{Drift, PairList};
use crate::engine::state::{PIECE, chunk_len, claim_for_writing};
use crate::engine::team;
use crate::model::dpd::Mobility;
use crate::model::walls::{Inlet, Walls, apply_boundaries};
use crate::particles::{Chunk, ParticleKind};

/// Where a rule of the step runs (in this order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// On each piece of particles, in parallel, before the pair pass.
    BeforePass,
    /// In the pair pass.
    Pass,
    /// On each piece of particles, in the phase of the pass, once its forces are summed.
    AfterPass,
    /// After the pass's phase, on the whole state.
    BetweenSteps,
}

/// A rule of the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// The integrator's first half (Groot-Warren): r += dt v + dt^2/2 f, v~ = v + lambda dt f,
    /// v += dt/2 f, on the kinds that move.
    Predict,
    /// Periodic wrap, the inlet (fluid re-entering gets c_in) and the wall reflection.
    Boundaries,
    /// The displacements since the pair list was built, for its staleness test.
    Displacements,
    /// The pair list (rebuilt, and storage re-sorted in large systems, when stale), and the pair
    /// model's forces and exchange rates at the new positions with v~.
    PairForces,
    /// The body force g on fluid (and the shear force on moving biofilm, 0 in runs), added by
    /// the pass to each particle's sum.
    BodyForce,
    /// The integrator's second half: v += dt/2 f.
    Correct,
    /// The blow-up test: positions and velocities after the step, c_s and c_b as the step found
    /// them.
    Health,
    /// Step 5: c_s from the exchange rates (clamped at 0), the Monod sink and Eq. (20) on
    /// biofilm, the budget terms in exact fixed point.
    Reactions,
    /// Spreading of the biomass above c_b = 1 (Sec. II.B), in id order.
    Spreading,
    /// Inoculation at the end of equilibration.
    Inoculation,
    /// The re-sort of storage by cell every `run.resort_interval` steps (locality only).
    Resort,
}

/// The rules of one time step, in order.
pub const STEP: [Rule; 11] = [
    Rule::Predict,
    Rule::Boundaries,
    Rule::Displacements,
    Rule::PairForces,
    Rule::BodyForce,
    Rule::Correct,
    Rule::Health,
    Rule::Reactions,
    Rule::Spreading,
    Rule::Inoculation,
    Rule::Resort,
];

impl Rule {
    /// Where the rule runs.
    pub fn phase(self) -> Phase {
        match self {
            Rule::Predict | Rule::Boundaries | Rule::Displacements => Phase::BeforePass,
            Rule::PairForces | Rule::BodyForce => Phase::Pass,
            Rule::Correct | Rule::Health | Rule::Reactions => Phase::AfterPass,
            Rule::Spreading | Rule::Inoculation | Rule::Resort => Phase::BetweenSteps,
        }
    }

    /// The rules of `phase`, in the order of [`STEP`].
    pub(super) fn of(phase: Phase) -> impl Iterator<Item = Rule> {
        STEP.into_iter().filter(move |r| r.phase() == phase)
    }
}

/// What the per-piece rules of a step need besides the pair list: the integrator, the
/// boundaries, the health limits and the reactions.
#[derive(Clone, Copy)]
pub(super) struct RuleContext {
    domain: Domain,
    walls: Option<Walls>,
    inlet: Option<Inlet>,
    mobility: Mobility,
    /// Time step [time] and the Groot-Warren lambda of the predicted velocity (dimensionless).
    dt: f64,
    lambda: f64,
    /// The step the rules after the pass finish, and its health limits.
    step: u64,
    limits: HealthLimits,
    /// The reactions, when substrate is exchanged.
    reaction: Option<Reaction>,
}

/// The per-piece rules of a step: their context and the pair list whose displacements are
/// tracked.
pub(super) struct PieceRules<'a> {
    pub pairs: &'a PairList,
    pub c: RuleContext,
}

/// What the per-piece rules give: the substrate brought in through the inlet [fine units of c_s]
/// and the bounding box of the displacements since the pair-list build (before the pass); the
/// first health failure and what the reactions did (after it).
#[derive(Clone, Debug, Default)]
struct PieceOutcome {
    inflow: i128,
    drift: Drift,
    failure: Option<String>,
    reacted: Reacted,
}

impl PieceOutcome {
    /// Both together, `self` first in slot order (exact: integer sums, a union of boxes, the
    /// first failure, exact sums and a maximum).
    fn and(self, other: PieceOutcome) -> PieceOutcome {
        PieceOutcome {
            inflow: self.inflow + other.inflow,
            drift: self.drift.union(other.drift),
            failure: self.failure.or(other.failure),
            reacted: self.reacted.and(other.reacted),
        }
    }
}

impl PieceRules<'_> {
    /// The rules of `phase` on one piece of particles with its predicted velocities and
    /// exchange rates, into `out`.
    fn apply(
        &self,
        phase: Phase,
        c: &mut Chunk,
        (px, py): (&mut [f64], &mut [f64]),
        rate: &[f64],
        out: &mut PieceOutcome,
    ) {
        let x = &self.c;
        for rule in Rule::of(phase) {
            match rule {
                Rule::Predict => integrate::predict(c.core(), (&mut *px, &mut *py), x.mobility.kinds(), x.dt, x.lambda),
                Rule::Boundaries => {
                    let (lx, ly, walls, inlet) =
                        (x.domain.length[0], x.domain.length[1], x.walls.as_ref(), x.inlet.as_ref());
                    out.inflow += apply_boundaries(c, (&mut *px, &mut *py), x.mobility, lx, ly, walls, inlet);
                }
                Rule::Displacements => out.drift = out.drift.union(self.pairs.drift(c.x, c.y, c.offset, &x.domain)),
                Rule::Correct => integrate::correct(c.core(), x.mobility.kinds(), x.dt),
                Rule::Health => {
                    if out.failure.is_none() {
                        out.failure = step_failure(c, &x.limits, x.step);
                    }
                }
                Rule::Reactions => {
                    if let Some(r) = &x.reaction {
                        out.reacted = out.reacted.and(r.react(c.kind, rate, c.c_s, c.c_b));
                    }
                }
                Rule::PairForces | Rule::BodyForce | Rule::Spreading | Rule::Inoculation | Rule::Resort => {
                    unreachable!("{rule:?} is not a rule of a piece")
                }
            }
        }
    }
}

impl Simulation {
    /// One time step (see [`STEP`] and ARCHITECTURE.md for the order of operations).
    pub fn advance(&mut self) {
        self.advance_by(1);
    }

    /// `steps` time steps, or fewer when one fails its health test ([`Self::step_health`]).
    /// Where every rule between two steps of the call is idle ([`Self::idle`]), the rules before
    /// the pass of the next step run in the phase that ends this one, on each piece of particles
    /// while it is in cache: the same operations on the same values, so the results are
    /// bit-identical to single steps.
    pub fn advance_by(&mut self, steps: u64) {
        let mut moved = None;
        // The largest biomass of a biofilm particle, while known (see `idle`).
        let mut max_biomass = self.exchange.is_some().then(|| self.max_biomass());
        for left in (0..steps).rev() {
            let PieceOutcome { inflow, drift, .. } = moved.take().unwrap_or_else(|| self.before_pass());
            self.budget.substrate_inflow += from_fine(inflow);
            self.step += 1;
            let fuse = left > 0 && Rule::of(Phase::BetweenSteps).all(|r| self.idle(r, max_biomass));
            let after = self.pass_and_after(drift, fuse);
            self.step_failure = after.failure.clone();
            let reacted = after.reacted;
            if self.exchange.is_some() {
                self.budget.add_reactions(&reacted);
                max_biomass = Some(reacted.max_biomass);
            }
            for rule in Rule::of(Phase::BetweenSteps) {
                let acted = self.between_steps(rule, reacted);
                assert!(!(fuse && acted), "{rule:?} acted after a step whose next step began in its last phase");
                if acted && rule != Rule::Resort {
                    // The biomass has changed hands, or a colony has appeared.
                    max_biomass = None;
                }
            }
            moved = fuse.then_some(after);
            if self.step_failure.is_some() {
                return;
            }
        }
    }

    /// Whether `rule` (between steps) surely does nothing after this step, known before the
    /// step: spreading before inoculation, or while no biofilm particle can pass c_b = 1 in this
    /// step from `max_biomass`, the largest biomass before it ([`Reaction::cannot_give`]; `None`:
    /// not known); inoculation and re-sort when not due.
    fn idle(&self, rule: Rule, max_biomass: Option<f64>) -> bool {
        match rule {
            Rule::Spreading => {
                let reaction = Reaction::new(&self.config.biofilm, self.config.dpd.dt);
                self.exchange.is_none() || !self.inoculated || max_biomass.is_some_and(|m| reaction.cannot_give(m))
            }
            Rule::Inoculation => !self.inoculation_due(),
            Rule::Resort => !self.step.is_multiple_of(self.config.run.resort_interval),
            Rule::Predict
            | Rule::Boundaries
            | Rule::Displacements
            | Rule::PairForces
            | Rule::BodyForce
            | Rule::Correct
            | Rule::Health
            | Rule::Reactions => unreachable!("{rule:?} is not a rule between steps"),
        }
    }

    /// Applies `rule` (between steps) after the step whose reactions did `reacted`; returns
    /// whether it acted.
    fn between_steps(&mut self, rule: Rule, reacted: Reacted) -> bool {
        match rule {
            Rule::Spreading => self.exchange.is_some() && self.spread(reacted),
            Rule::Inoculation => {
                let due = self.inoculation_due();
                if due {
                    let b = &self.config.biofilm;
                    let fixed = !self.mobility.biofilm_moves;
                    let seed = self.config.seed;
                    let sites = inoculation::Sites { rule: b.inoculation, buffer: b.inoculation_buffer };
                    inoculation::inoculate(
                        &mut self.particles,
                        b.inoculum,
                        b.initial_biomass,
                        &self.domain,
                        seed,
                        fixed,
                        sites,
                    );
                    self.inoculated = true;
                }
                due
            }
            Rule::Resort => {
                let due = self.step.is_multiple_of(self.config.run.resort_interval);
                if due {
                    self.resort();
                }
                due
            }
            Rule::Predict
            | Rule::Boundaries
            | Rule::Displacements
            | Rule::PairForces
            | Rule::BodyForce
            | Rule::Correct
            | Rule::Health
            | Rule::Reactions => unreachable!("{rule:?} is not a rule between steps"),
        }
    }

    /// The context of the per-piece rules of the current step.
    pub(super) fn rule_context(&self) -> RuleContext {
        let dpd = &self.config.dpd;
        RuleContext {
            domain: self.domain,
            walls: self.walls,
            inlet: self.inlet,
            mobility: self.mobility,
            dt: dpd.dt,
            lambda: dpd.verlet_lambda,
            step: self.step,
            limits: self.health_limits(),
            reaction: self.exchange.is_some().then(|| {
                Reaction::new(&self.config.biofilm, dpd.dt).with_wall_exchange(self.config.substrate.wall_exchange)
            }),
        }
    }

    /// The rules before the pass for every particle, per chunk in parallel and piece by piece.
    fn before_pass(&mut self) -> PieceOutcome {
        let rules = PieceRules { c: self.rule_context(), pairs: &self.pairs };
        let len = chunk_len(self.particles.len());
        let split = len < self.particles.len();
        let (p, vx, vy) = (&mut self.particles, &mut self.pred_vx, &mut self.pred_vy);
        let chunks = p.chunks(len).zip(vx.chunks_mut(len)).zip(vy.chunks_mut(len));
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
                pieces.fold(PieceOutcome::default(), |out, ((mut c, px), py)| {
                    let mut piece = PieceOutcome::default();
                    rules.apply(Phase::BeforePass, &mut c, (px, py), &[], &mut piece);
                    out.and(piece)
                })
            },
            PieceOutcome::default,
            PieceOutcome::and,
        )
    }

    /// The pass's rules and, in its phase and per piece, the rules after it (and with `fuse`
    /// those before the next step's pass, whose inflow and displacements are then returned with
    /// the failure and the reactions).
    fn pass_and_after(&mut self, drift: Drift, fuse: bool) -> PieceOutcome {
        // A fused step's forces are used up by the rules on the piece: the next step computes
        // them anew before anything reads them.
        self.forces(
            drift,
            !fuse,
            |rules, c, (px, py), rate| {
                let mut out = PieceOutcome::default();
                rules.apply(Phase::AfterPass, c, (&mut *px, &mut *py), rate, &mut out);
                if fuse {
                    rules.apply(Phase::BeforePass, c, (px, py), rate, &mut out);
                }
                out
            },
            PieceOutcome::and,
        )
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
    /// at once: the reactions and spreading on their own (a step does the reactions inside its
    /// last phase), public for the benchmarks.
    pub fn transport_and_react(&mut self, dt: f64) {
        let p = &mut self.particles;
        let reacted = Reaction::new(&self.config.biofilm, dt)
            .with_wall_exchange(self.config.substrate.wall_exchange)
            .react(&p.kind, &self.rate, &mut p.c_s, &mut p.c_b);
        self.budget.add_reactions(&reacted);
        self.spread(reacted);
    }

    /// Spreading (Sec. II.B) when the biofilm is inoculated and some particle has biomass to
    /// give (as the reactions found, `reacted`); returns whether it spread.
    fn spread(&mut self, reacted: Reacted) -> bool {
        let threshold = spreading::threshold(&self.config.biofilm);
        if !(self.inoculated && reacted.gives(threshold)) {
            return false;
        }
        // Spreading needs the cell list of the current positions.
        let p = &mut self.particles;
        spreading::givers(p, threshold, &mut self.spread_scratch);
        if !self.cells_current {
            self.cells.build(&p.x, &p.y);
            self.cells_current = true;
        }
        let fixed = !self.mobility.biofilm_moves;
        let (rule, across) = (self.config.biofilm.spreading, self.config.biofilm.spread_across_inlet);
        let s = spreading::spread(p, &self.cells, &self.domain, &self.spread_scratch, rule, fixed, across);
        self.budget.biomass_discarded += s.discarded;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::pass::Workspace;
    use crate::sim::testing::{long_channel, small_channel};

    /// The list names each rule once, its phases in their order (so that the rules of a phase,
    /// taken in the list's order, are the list's own order).
    #[test]
    fn the_step_lists_each_rule_once_in_the_order_of_its_phases() {
        assert!(STEP.windows(2).all(|w| w[0].phase() <= w[1].phase()), "{STEP:?}");
        for rule in STEP {
            assert_eq!(STEP.iter().filter(|&&r| r == rule).count(), 1, "{rule:?}");
        }
        let phases = [Phase::BeforePass, Phase::Pass, Phase::AfterPass, Phase::BetweenSteps];
        assert_eq!(phases.iter().map(|&p| Rule::of(p).count()).sum::<usize>(), STEP.len());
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
}
