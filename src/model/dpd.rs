//! DPD pair forces, Eqs. (15)-(18): the pure pair kernel and the per-kind-pair coefficients.
//!
//! Conventions: r_c = 1; for the pair (i, j), e_ij = (r_i - r_j) / r_ij points from j to i and
//! v_ij = v_i - v_j. A positive scalar force pushes i away from j. Weights:
//! W^R(r) = 1 - r, W^D(r) = (W^R)^2 = (1 - r)^2 for r < 1 (the paper's standard choice).

use crate::config::{Biofilm, Dpd};
use crate::engine::state::KindSet;
use crate::model::bonds::Bond;
use crate::particles::ParticleKind;

/// Scalar parts of one pair force along e_ij [energy / r_c]; the force on i is
/// (conservative + dissipative + random) e_ij and the force on j its negative (Newton's third law).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairForce {
    /// S_ij (1 - r), Eq. (16).
    pub conservative: f64,
    /// -gamma W^D(r) (e_ij . v_ij), Eq. (17).
    pub dissipative: f64,
    /// sigma W^R(r) xi / sqrt(dt), Eq. (18).
    pub random: f64,
}

impl PairForce {
    /// Sum of the three parts [energy / r_c].
    #[inline]
    pub fn total(&self) -> f64 {
        self.conservative + self.dissipative + self.random
    }
}

/// Coefficients of one pair kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairCoefficients {
    /// Conservative strength S_ij [energy / r_c].
    pub a: f64,
    /// Dissipative coefficient gamma [m / time].
    pub gamma: f64,
    /// Random coefficient sigma [energy^(1/2) m^(1/2) time^(-1/2)].
    pub sigma: f64,
}

/// The DPD pair force, Eqs. (16)-(18), at distance `r` < 1 [r_c] with `e_dot_v` = e_ij . v_ij
/// [r_c / time], a unit-variance random number `xi` for this pair and step, and 1/sqrt(dt)
/// `inv_sqrt_dt` [time^(-1/2)].
#[inline]
pub fn dpd_pair(r: f64, e_dot_v: f64, c: &PairCoefficients, xi: f64, inv_sqrt_dt: f64) -> PairForce {
    let w_r = 1.0 - r;
    PairForce {
        conservative: c.a * w_r,
        dissipative: -c.gamma * w_r * w_r * e_dot_v,
        random: c.sigma * w_r * xi * inv_sqrt_dt,
    }
}

/// Which particles move: walls never; biofilm only in the deformable model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mobility {
    /// Whether biofilm particles are integrated.
    pub biofilm_moves: bool,
}

impl Mobility {
    /// Whether a particle of `kind` is integrated: fluid always, biofilm when it moves, walls
    /// never. Written without branches, for the vectorised per-particle loops.
    #[inline(always)]
    pub fn moves(&self, kind: ParticleKind) -> bool {
        (kind == ParticleKind::Fluid) | (self.biofilm_moves & (kind == ParticleKind::Biofilm))
    }

    /// The kinds that move, as the integrator takes them.
    pub fn kinds(&self) -> KindSet {
        KindSet::of(|k| ParticleKind::from_index(k).is_some_and(|kind| self.moves(kind)))
    }
}

/// Per-kind-pair force coefficients, and whether the pair exerts any force (a pair of two
/// particles that never move needs none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTable {
    coefficients: [[PairCoefficients; ParticleKind::COUNT]; ParticleKind::COUNT],
    active: [[bool; ParticleKind::COUNT]; ParticleKind::COUNT],
    bonds: [[Option<Bond>; ParticleKind::COUNT]; ParticleKind::COUNT],
}

impl PairTable {
    /// The table for the DPD parameters and mobility. Wall-wall pairs carry no force. When
    /// biofilm moves, biofilm-biofilm and biofilm-wall pairs add the bond of Eq. (22)
    /// (`biofilm.s_bb`, `r_e`, `r_0`; adhesion `s_bw`, `r_e`, `r_0_bw`) to the DPD forces. The DPD
    /// repulsion S (1 - r) is kept under the bond: the truncated harmonic well alone is
    /// catastrophic (its integral is negative), and a biofilm held by it alone collapses into
    /// clumps (measured: 107 neighbours within r_0 per particle at S_bb = 37.5).
    pub fn new(dpd: &Dpd, biofilm: &Biofilm, mobility: Mobility) -> PairTable {
        use ParticleKind::*;
        let kinds = [Fluid, Biofilm, Wall];
        let strength = |p: ParticleKind, q: ParticleKind| match (p.min(q), p.max(q)) {
            (Fluid, Fluid) => dpd.a_ff,
            (Fluid, Biofilm) => dpd.a_fb,
            (Fluid, Wall) => dpd.a_fw,
            (Biofilm, Biofilm) => dpd.a_bb,
            (Biofilm, Wall) => dpd.a_bw,
            _ => 0.0,
        };
        let mut coefficients = [[PairCoefficients { a: 0.0, gamma: 0.0, sigma: 0.0 }; 3]; 3];
        let mut active = [[false; 3]; 3];
        for p in kinds {
            for q in kinds {
                coefficients[p as usize][q as usize] =
                    PairCoefficients { a: strength(p, q), gamma: dpd.gamma, sigma: dpd.sigma };
                active[p as usize][q as usize] = mobility.moves(p) || mobility.moves(q);
            }
        }
        let mut bonds = [[None; 3]; 3];
        if mobility.biofilm_moves {
            let bb = Bond { strength: biofilm.s_bb, r_e: biofilm.r_e, r_0: biofilm.r_0 };
            let bw = Bond { strength: biofilm.s_bw, r_e: biofilm.r_e, r_0: biofilm.r_0_bw };
            bonds[Biofilm as usize][Biofilm as usize] = Some(bb);
            bonds[Biofilm as usize][Wall as usize] = Some(bw);
            bonds[Wall as usize][Biofilm as usize] = Some(bw);
        }
        PairTable { coefficients, active, bonds }
    }

    /// The same table without bonds (for the reference that checks the pass's bond forces).
    pub fn without_bonds(&self) -> PairTable {
        PairTable { bonds: [[None; 3]; 3], ..*self }
    }

    /// The bond law replacing the conservative force for a pair of kinds, if any.
    #[inline]
    pub fn bond(&self, p: ParticleKind, q: ParticleKind) -> Option<&Bond> {
        self.bonds[p as usize][q as usize].as_ref()
    }

    /// Coefficients for a pair of kinds.
    #[inline]
    pub fn coefficients(&self, p: ParticleKind, q: ParticleKind) -> &PairCoefficients {
        &self.coefficients[p as usize][q as usize]
    }

    /// Whether a pair of kinds exerts a force on anything that moves.
    #[inline]
    pub fn active(&self, p: ParticleKind, q: ParticleKind) -> bool {
        self.active[p as usize][q as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const C: PairCoefficients = PairCoefficients { a: 18.75, gamma: 4.5, sigma: 3.0 };

    #[test]
    fn conservative_part_is_linear_in_distance() {
        let f = dpd_pair(0.25, 0.0, &C, 0.0, 10.0);
        assert_relative_eq!(f.conservative, 18.75 * 0.75, max_relative = 1e-15);
        assert_eq!(f.dissipative, 0.0);
        assert_eq!(f.random, 0.0);
    }

    #[test]
    fn dissipative_part_opposes_approach_with_weight_squared() {
        // Approaching pair: e . v < 0, so the dissipative force pushes them apart.
        let f = dpd_pair(0.5, -2.0, &PairCoefficients { a: 0.0, ..C }, 0.0, 10.0);
        assert_relative_eq!(f.dissipative, 4.5 * 0.25 * 2.0, max_relative = 1e-15);
        assert_eq!(f.conservative, 0.0);
    }

    #[test]
    fn random_part_scales_with_weight_and_inverse_sqrt_dt() {
        let no_drag = PairCoefficients { gamma: 0.0, ..C };
        let f = dpd_pair(0.2, 3.0, &no_drag, 1.5, 10.0);
        assert_eq!(f.dissipative, 0.0);
        assert_relative_eq!(f.random, 3.0 * 0.8 * 1.5 * 10.0, max_relative = 1e-15);
    }

    /// The fluctuation-dissipation theorem, sigma^2 = 2 gamma kT, in the kernel's own terms: the
    /// random weight squared equals the dissipative weight, and the defaults satisfy it exactly.
    #[test]
    fn weights_satisfy_fluctuation_dissipation() {
        let dpd = Dpd::default();
        assert_eq!(dpd.sigma * dpd.sigma, 2.0 * dpd.gamma * dpd.kbt);
        for r in [0.0, 0.3, 0.7, 0.99] {
            let unit = PairCoefficients { a: 0.0, gamma: 1.0, sigma: 1.0 };
            let wd = dpd_pair(r, -1.0, &unit, 0.0, 1.0).dissipative;
            let wr = dpd_pair(r, 0.0, &unit, 1.0, 1.0).random;
            assert_relative_eq!(wd, wr * wr, max_relative = 1e-14);
        }
    }

    #[test]
    fn table_is_symmetric_and_skips_immobile_pairs() {
        let t = PairTable::new(&Dpd::default(), &crate::config::Biofilm::default(), Mobility { biofilm_moves: false });
        use ParticleKind::*;
        for p in [Fluid, Biofilm, Wall] {
            for q in [Fluid, Biofilm, Wall] {
                assert_eq!(t.coefficients(p, q), t.coefficients(q, p));
            }
        }
        assert!(t.active(Fluid, Wall) && t.active(Fluid, Biofilm));
        assert!(!t.active(Wall, Wall) && !t.active(Biofilm, Wall) && !t.active(Biofilm, Biofilm));
        assert!(t.bond(Biofilm, Biofilm).is_none());
        let moving =
            PairTable::new(&Dpd::default(), &crate::config::Biofilm::default(), Mobility { biofilm_moves: true });
        assert!(moving.active(Biofilm, Biofilm) && moving.active(Biofilm, Wall));
        assert_eq!(moving.bond(Biofilm, Wall), moving.bond(Wall, Biofilm));
        assert!(moving.bond(Fluid, Biofilm).is_none(), "fluid-biofilm stays purely repulsive DPD");
    }
}
