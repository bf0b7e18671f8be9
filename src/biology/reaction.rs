//! Step 5 of a time step, particle by particle: c_s from the exchange rates of the pair pass
//! (Eq. 19), clamped at 0, then on biofilm particles the Monod sink (Eq. 19) and growth or decay
//! of the biomass (Eq. 20). It runs on each piece of particles in the phase that finishes the
//! step, while the piece is in cache; spreading (Sec. II.B), which needs the neighbourhood,
//! comes after that phase and only when some particle has biomass to give.
//!
//! Determinism: the budget terms are summed in the fine fixed point of [`crate::engine::fixed`], so a
//! step's totals are the same bits whatever the pieces, their order, the thread count and the
//! storage order.

use crate::biology::kinetics;
use crate::biology::kinetics::monod_uptake;
use crate::biology::spreading;
use crate::config::{Biofilm, KineticsRule};
use crate::engine::fixed::to_fine;
use crate::particles::ParticleKind;

/// Relative margin on the growth bound of [`Reaction::cannot_give`], far above the rounding of
/// the few operations of [`kinetics::grow`] (each exact to 2^-53 relative).
const GROWTH_MARGIN: f64 = 1e-12;

/// The kinetics of step 5: the paper's dimensionless k2, k3, k4 and the time step.
#[derive(Clone, Copy, Debug)]
pub struct Reaction {
    /// Monod half-saturation k2, decay k3 and uptake k4 (dimensionless, Eqs. 19-20).
    k2: f64,
    k3: f64,
    k4: f64,
    /// Whether the biomass grows and decays (Eq. 20); otherwise only the sink acts.
    grow_biomass: bool,
    /// How the sink and growth are integrated over the step.
    kinetics: KineticsRule,
    /// The biomass above which a particle gives (1, or 1 + the quantum of the `quantum` rule).
    threshold: f64,
    /// The time step [time].
    dt: f64,
    /// Whether wall particles exchange substrate (so take their rates like fluid).
    walls_exchange: bool,
}

/// What step 5 did on some particles: its budget terms in fine fixed point (exact sums) and
/// the largest biomass left on a biofilm particle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reacted {
    /// Substrate taken up by biofilm (Monod sink), added by clamping c_s at 0, biomass grown
    /// (net of decay) and the decay in it [fine units of c_s and c_b].
    pub consumed: i128,
    pub clamped: i128,
    pub grown: i128,
    pub decayed: i128,
    /// The largest c_b of a biofilm particle after the update (0 without biofilm).
    pub max_biomass: f64,
}

impl Reacted {
    /// Both together: integer sums and a maximum, so exact in any order.
    pub fn and(self, other: Reacted) -> Reacted {
        Reacted {
            consumed: self.consumed + other.consumed,
            clamped: self.clamped + other.clamped,
            grown: self.grown + other.grown,
            decayed: self.decayed + other.decayed,
            max_biomass: self.max_biomass.max(other.max_biomass),
        }
    }

    /// Whether some biofilm particle has biomass to give: holds more than `threshold`
    /// ([`spreading::threshold`], Sec. II.B).
    pub fn gives(&self, threshold: f64) -> bool {
        self.max_biomass > threshold
    }
}

impl Reaction {
    /// The kinetics of `biofilm` over steps of `dt` [time].
    pub fn new(biofilm: &Biofilm, dt: f64) -> Reaction {
        Reaction {
            k2: biofilm.k2,
            k3: biofilm.k3,
            k4: biofilm.k4,
            grow_biomass: biofilm.grow_biomass,
            kinetics: biofilm.kinetics,
            threshold: spreading::threshold(biofilm),
            dt,
            walls_exchange: false,
        }
    }

    /// The same with wall particles taking their exchange rates (`substrate.wall_exchange`).
    pub fn with_wall_exchange(self, walls_exchange: bool) -> Reaction {
        Reaction { walls_exchange, ..self }
    }

    /// Step 5 on the particles of `kind` with concentrations `c_s`, `c_b` and the exchange rates
    /// `rate` of the pass [1 / time]: c_s += dt rate (clamped at 0) on every particle that
    /// carries substrate, then on biofilm particles the Monod sink and, where the biomass grows,
    /// Eq. (20) with the new c_s.
    pub fn react(&self, kind: &[ParticleKind], rate: &[f64], c_s: &mut [f64], c_b: &mut [f64]) -> Reacted {
        let n = kind.len();
        let (rate, c_s, c_b) = (&rate[..n], &mut c_s[..n], &mut c_b[..n]);
        let Reaction { k2, k3, k4, grow_biomass, kinetics, dt, .. } = *self;
        let mut out = Reacted::default();
        for k in 0..n {
            if kind[k] == ParticleKind::Wall && !self.walls_exchange {
                continue;
            }
            let mut c = c_s[k] + dt * rate[k];
            if c < 0.0 {
                out.clamped += to_fine(-c);
                c = 0.0;
            }
            if kind[k] == ParticleKind::Biofilm {
                if grow_biomass && kinetics == KineticsRule::Coupled {
                    let u = kinetics::uptake_and_grow(c, c_b[k], k2, k3, k4, dt);
                    out.consumed += to_fine(u.consumed);
                    out.grown += to_fine(u.c_b - c_b[k]);
                    out.decayed += to_fine(u.decayed);
                    (c, c_b[k]) = (u.c_s, u.c_b);
                } else if kinetics == KineticsRule::Coupled {
                    let c_new = kinetics::uptake_fixed(c, c_b[k], k2, k4, dt);
                    out.consumed += to_fine(c - c_new);
                    c = c_new;
                } else {
                    let (c_new, consumed) = monod_uptake(c, c_b[k], k2, k4, dt);
                    out.consumed += to_fine(consumed);
                    c = c_new;
                    if grow_biomass {
                        let grown = kinetics::grow(c_b[k], c, k2, k3, dt);
                        out.grown += to_fine(grown - c_b[k]);
                        out.decayed += to_fine(kinetics::decay_of_grow(c_b[k], c, k2, k3, dt));
                        c_b[k] = grown;
                    }
                }
                out.max_biomass = out.max_biomass.max(c_b[k]);
            }
            c_s[k] = c;
        }
        out
    }

    /// Whether no biofilm particle can pass the threshold (and so give biomass) in one step of
    /// [`Self::react`] when none holds more than `max_biomass`: Eq. (20) multiplies c_b by
    /// exp(dt [c_s / (k2 + c_s) - k3]) < exp(dt (1 - k3)) for any c_s >= 0, in the split step; the
    /// coupled step grows c_b by less, since the c_s it grows with only falls over the step.
    pub fn cannot_give(&self, max_biomass: f64) -> bool {
        let factor = if self.grow_biomass { (self.dt * (1.0 - self.k3)).exp().max(1.0) } else { 1.0 };
        max_biomass * factor * (1.0 + GROWTH_MARGIN) <= self.threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::engine::fixed::from_fine;

    /// A fluid particle driven below 0 is clamped and counted; a biofilm particle takes up
    /// substrate and grows as Eq. (20) says; walls are left alone.
    #[test]
    fn one_step_by_kind() {
        let mut c = Config::default();
        c.biofilm.kinetics = KineticsRule::Split;
        let r = Reaction::new(&c.biofilm, 0.01);
        let kind = [ParticleKind::Fluid, ParticleKind::Fluid, ParticleKind::Biofilm, ParticleKind::Wall];
        let rate = [2.0, -50.0, 1.0, 7.0];
        let (mut c_s, mut c_b) = ([0.5, 0.2, 0.4, 0.0], [0.0, 0.0, 0.3, 0.0]);
        let out = r.react(&kind, &rate, &mut c_s, &mut c_b);
        assert_eq!(c_s[0], 0.5 + 0.01 * 2.0);
        assert_eq!(c_s[1], 0.0);
        assert_eq!(from_fine(out.clamped), -(0.2 + 0.01 * -50.0));
        let (c_new, consumed) = monod_uptake(0.4 + 0.01, 0.3, c.biofilm.k2, c.biofilm.k4, 0.01);
        assert_eq!(c_s[2], c_new);
        assert_eq!(from_fine(out.consumed), consumed);
        let grown = kinetics::grow(0.3, c_new, c.biofilm.k2, c.biofilm.k3, 0.01);
        assert_eq!(c_b[2], grown);
        assert!((from_fine(out.grown) - (grown - 0.3)).abs() < 1e-20);
        assert_eq!(out.max_biomass, grown);
        assert_eq!((c_s[3], c_b[3]), (0.0, 0.0));
    }

    /// The coupled step: the biofilm particle's uptake and growth are those of
    /// [`kinetics::uptake_and_grow`], its decay is counted, and without growth the sink is
    /// [`kinetics::uptake_fixed`].
    #[test]
    fn one_coupled_step() {
        let mut c = Config::default();
        c.biofilm.kinetics = KineticsRule::Coupled;
        let b = &c.biofilm;
        let kind = [ParticleKind::Fluid, ParticleKind::Biofilm];
        let rate = [2.0, 1.0];
        let (mut c_s, mut c_b) = ([0.5, 0.4], [0.0, 0.3]);
        let out = Reaction::new(b, 0.01).react(&kind, &rate, &mut c_s, &mut c_b);
        let u = kinetics::uptake_and_grow(0.4 + 0.01, 0.3, b.k2, b.k3, b.k4, 0.01);
        assert_eq!((c_s[1], c_b[1]), (u.c_s, u.c_b));
        assert_eq!(from_fine(out.consumed), u.consumed);
        assert_eq!(from_fine(out.decayed), u.decayed);
        let mut fixed = c.biofilm.clone();
        fixed.grow_biomass = false;
        let (mut c_s, mut c_b) = ([0.5, 0.4], [0.0, 0.3]);
        Reaction::new(&fixed, 0.01).react(&kind, &rate, &mut c_s, &mut c_b);
        assert_eq!((c_s[1], c_b[1]), (kinetics::uptake_fixed(0.4 + 0.01 * 1.0, 0.3, b.k2, b.k4, 0.01), 0.3));
    }

    /// The budget of the particles reacted in pieces, in either order, is that of all at once.
    #[test]
    fn pieces_add_up_exactly() {
        let c = Config::default();
        let r = Reaction::new(&c.biofilm, 0.01);
        let n = 300;
        let kind: Vec<_> =
            (0..n).map(|k| if k % 3 == 0 { ParticleKind::Biofilm } else { ParticleKind::Fluid }).collect();
        let rate: Vec<f64> = (0..n).map(|k| ((k * 37) % 101) as f64 - 60.0).collect();
        let c_s0: Vec<f64> = (0..n).map(|k| 0.01 * (k % 97) as f64).collect();
        let c_b0: Vec<f64> = (0..n).map(|k| 0.003 * (k % 89) as f64).collect();
        let (mut c_s, mut c_b) = (c_s0.clone(), c_b0.clone());
        let whole = r.react(&kind, &rate, &mut c_s, &mut c_b);
        let (mut c_s2, mut c_b2) = (c_s0, c_b0);
        let (head, tail) = (0..117, 117..n);
        let a = r.react(&kind[head.clone()], &rate[head.clone()], &mut c_s2[head.clone()], &mut c_b2[head]);
        let b = r.react(&kind[tail.clone()], &rate[tail.clone()], &mut c_s2[tail.clone()], &mut c_b2[tail]);
        assert!(whole.clamped > 0 && whole.consumed > 0);
        assert_eq!(a.and(b), whole);
        assert_eq!(b.and(a), whole);
        assert_eq!((c_s, c_b), (c_s2, c_b2));
    }

    /// The bound holds at its edge: biomass just inside it, grown at the largest rate (c_s far
    /// above k2), stays at or below 1; a little more may pass 1 and is not promised.
    #[test]
    fn the_growth_bound_is_safe() {
        let c = Config::default();
        let r = Reaction::new(&c.biofilm, 0.01);
        let factor = (0.01 * (1.0 - c.biofilm.k3)).exp();
        let edge = 1.0 / (factor * (1.0 + 2.0 * GROWTH_MARGIN));
        assert!(r.cannot_give(edge));
        assert!(kinetics::grow(edge, 1e12, c.biofilm.k2, c.biofilm.k3, 0.01) <= 1.0);
        assert!(!r.cannot_give(1.0 / factor * (1.0 + 1e-9)));
        assert!(!r.cannot_give(1.0));
    }
}
