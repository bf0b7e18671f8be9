//! The rules of the pass phase of a step ([`Phase::Pass`]): the pair list made current, the
//! pair model and the body force evaluated by the pass, and the per-piece rules after it run in
//! the pass's phase.

use super::Simulation;
use super::step::{Phase, PieceRules, Rule};
use crate::engine::neighbours::Drift;
use crate::engine::pass::{PairModel, pair_pass};
use crate::engine::state::apply_permutation;
use crate::model::paper::EXCHANGED;
use crate::particles::{Chunk, ParticleKind, SharedParticles};

/// Particles from which storage is re-sorted at pair-list rebuilds ([`REBUILDS_PER_RESORT`];
/// besides every `run.resort_interval` steps). Below it the hot state (~100 bytes per particle)
/// fits in the L2 cache and the permutation costs more than it saves (measured: 3% slower at
/// 4,400 particles; at 10^6 particles the step is 2.3x faster with it).
const RESORT_AT_REBUILD: usize = 16_384;

/// In those systems, storage is re-sorted before every this many-th rebuild: particles move
/// about half the skin between rebuilds, so the order stays nearly sorted for a few of them
/// (measured at 10^6 particles, one thread: 146-154 ns per particle-step against 159-161 with a
/// re-sort at every rebuild; the machine's noise hides any difference between 4 and 8).
const REBUILDS_PER_RESORT: u64 = 4;

impl Simulation {
    /// The rules of the pass: re-sorts storage and rebuilds the Verlet pair list when it is
    /// stale (`drift`: the bounding box of the displacements since its build, see
    /// [`crate::engine::neighbours::PairList::stale_after`]), and evaluates the pair model and the body force at the
    /// current positions with the predicted velocities, the noise of step `self.step`; then
    /// `finish` on each piece of particles with its predicted velocities and exchange rates and
    /// the per-piece rules, its results combined by `combine` (see [`pair_pass`]). The forces are
    /// stored in the particles' arrays unless `store_forces` is false
    /// ([`crate::engine::pass::PassSettings::store_forces`]). The width-r_c cell list is left to
    /// be built when spreading needs it.
    pub(super) fn forces<R: Send + Default>(
        &mut self,
        drift: Drift,
        store_forces: bool,
        finish: impl Fn(&PieceRules, &mut Chunk, (&mut [f64], &mut [f64]), &[f64]) -> R + Sync,
        combine: impl Fn(R, R) -> R + Sync,
    ) -> R {
        let mut settings = self.pass_settings();
        settings.store_forces = store_forces;
        for rule in Rule::of(Phase::Pass) {
            match rule {
                Rule::PairForces => self.update_pair_list(drift),
                Rule::BodyForce => {
                    // The body force drives the fluid; moving biofilm gets `biofilm_force` (0 in
                    // runs).
                    settings.kind_force[ParticleKind::Fluid as usize][0] = self.config.dpd.body_force;
                    if self.mobility.biofilm_moves {
                        settings.kind_force[ParticleKind::Biofilm as usize][0] = self.biofilm_force;
                    }
                }
                Rule::Predict
                | Rule::Boundaries
                | Rule::Displacements
                | Rule::Correct
                | Rule::Health
                | Rule::Reactions
                | Rule::Spreading
                | Rule::Inoculation
                | Rule::Resort => unreachable!("{rule:?} is not a rule of the pass"),
            }
        }
        let rules = PieceRules { c: self.rule_context(), pairs: &self.pairs };
        let vel = (&mut self.pred_vx[..], &mut self.pred_vy[..]);
        let (p, rate, work) = (&mut self.particles, &mut self.rate, &mut self.work);
        let finish = |c: &mut Chunk, predicted: (&mut [f64], &mut [f64]), [rate]: [&[f64]; 1]| {
            finish(&rules, c, predicted, rate)
        };
        let (particles, model) = ((SharedParticles::new(p), EXCHANGED), (&self.model, &settings));
        pair_pass(&self.pairs, &self.domain, particles, vel, model, [rate], work, finish, combine)
    }

    /// The pair list made current for the positions (`drift`: the bounding box of the
    /// displacements since its build): rebuilt when stale, after a re-sort of storage by its
    /// cells in large systems.
    fn update_pair_list(&mut self, drift: Drift) {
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
        if stale {
            let p = &self.particles;
            self.pairs.rebuild(&p.x, &p.y, &p.id, (&p.kind, self.model.silent()), &self.domain);
        }
    }

    /// [`Self::forces`] with nothing after the sums.
    pub(super) fn forces_only(&mut self, drift: Drift) {
        self.forces(drift, true, |_, _, _, _| {}, |(), ()| ());
    }

    /// The displacements since the last pair-list build, all particles in one chunk (the step
    /// itself gathers them in parallel chunks while it moves the particles).
    pub(super) fn drift(&self) -> Drift {
        self.pairs.drift(&self.particles.x, &self.particles.y, 0, &self.domain)
    }
}
