//! The paper's pair model as the pass evaluates it: the DPD force of Eqs. (16)-(18) (plus the
//! bonds of Eq. 22 between moving biofilm particles and to walls) and the substrate exchange of
//! Eq. (19), with one carried scalar, c_s. Per pair of kinds, the coefficients and rules come from
//! the [`PairTable`] and the exchange settings; per pair, the kernels of `dpd.rs`, `bonds.rs` and
//! `exchange.rs`.

use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::engine::pass::{KindPairs, LaneResults, Lanes, MAX_KINDS, Pair, PairModel, PairResult};
use crate::engine::rng::{LANES, pair_words, unit_variance};
use crate::engine::state::KindSet;
use crate::model::bonds::{Bond, bond_force};
use crate::model::dpd::{PairCoefficients, PairTable, dpd_pair};
use crate::model::exchange::{ExchangeParams, exchange_pair};
use crate::particles::{ParticleKind, Particles};

/// Noise word of the pair used for the random force of Eq. (18).
const WORD_FORCE: usize = 0;
/// Noise word of the pair used for the fluctuating exchange of Eq. (19).
const WORD_SUBSTRATE: usize = 1;

/// The carried scalars the paper's model exchanges: c_s (index 0 of
/// [`crate::particles::SCALARS`]).
pub const EXCHANGED: [usize; 1] = [crate::particles::scalar::c_s];

/// The bond of pairs without one: strength 0 and r_0 = 0, whose force is exactly 0.
const NO_BOND: Bond = Bond { strength: 0.0, r_e: 1.0, r_0: 0.0 };

/// Whether particles of `kind` carry substrate under `exchange`: fluid and biofilm, and walls
/// only where they exchange (otherwise the substratum is a no-flux boundary).
#[inline]
pub fn carries_substrate(kind: ParticleKind, exchange: &ExchangeParams) -> bool {
    kind != ParticleKind::Wall || exchange.walls
}

/// The paper's pair model for one simulation: per pair of kinds (index
/// [`crate::engine::pass::kind_pair`]) the conservative strength, the bond and whether the pair
/// exerts a force and exchanges substrate; gamma, sigma, the exchange parameters and 1 / sqrt(dt).
#[derive(Clone, Copy, Debug)]
pub struct PaperModel {
    /// Conservative strength S_ab [energy / r_c].
    strength: KindPairs<f64>,
    /// gamma [m / time] and sigma [energy^(1/2) m^(1/2) time^(-1/2)], the same for every pair of
    /// kinds (as `PairTable::new` builds them).
    gamma: f64,
    sigma: f64,
    /// The bond of Eq. (22); pairs without one get [`NO_BOND`].
    bond: KindPairs<Bond>,
    /// Whether any pair of kinds has a bond (only when the biofilm moves).
    bonds: bool,
    /// Bits of the pairs of kinds that exert a force, and that exchange substrate.
    force_rule: u32,
    exchange_rule: u32,
    /// Substrate exchange, if particles carry substrate, and whether it crosses the periodic x
    /// boundary: in the channel it does not, since that boundary is the inlet/outlet plane
    /// (fresh fluid enters with the inlet concentration, and the outlet has no diffusive flux back
    /// into the inlet).
    exchange: Option<ExchangeParams>,
    exchange_across_x: bool,
    /// 1 / sqrt(dt) [time^(-1/2)].
    inv_sqrt_dt: f64,
}

/// The particle kinds, by kind index.
const KINDS: [ParticleKind; ParticleKind::COUNT] = ParticleKind::ALL;

impl PaperModel {
    /// The model of `table`, with substrate `exchange` (if any; across the periodic x boundary
    /// when `exchange_across_x`), for steps of `dt` [time].
    pub fn new(table: &PairTable, exchange: Option<ExchangeParams>, exchange_across_x: bool, dt: f64) -> PaperModel {
        const { assert!(KINDS.len() <= MAX_KINDS) };
        let uniform = table.coefficients(ParticleKind::Fluid, ParticleKind::Fluid);
        let of = |a: u8, b: u8| ParticleKind::from_index(a).zip(ParticleKind::from_index(b));
        for (p, q) in KINDS.iter().flat_map(|&p| KINDS.iter().map(move |&q| (p, q))) {
            let c = table.coefficients(p, q);
            assert!(c.gamma == uniform.gamma && c.sigma == uniform.sigma, "the model needs one gamma and sigma");
        }
        let force = KindPairs::from_fn(|a, b| of(a, b).is_some_and(|(p, q)| table.active(p, q)));
        let exchanges = KindPairs::from_fn(|a, b| {
            exchange
                .is_some_and(|e| of(a, b).is_some_and(|(p, q)| carries_substrate(p, &e) && carries_substrate(q, &e)))
        });
        PaperModel {
            strength: KindPairs::from_fn(|a, b| of(a, b).map_or(0.0, |(p, q)| table.coefficients(p, q).a)),
            gamma: uniform.gamma,
            sigma: uniform.sigma,
            bond: KindPairs::from_fn(|a, b| of(a, b).and_then(|(p, q)| table.bond(p, q).copied()).unwrap_or(NO_BOND)),
            bonds: KINDS.iter().any(|&p| KINDS.iter().any(|&q| table.bond(p, q).is_some())),
            force_rule: force.bits(),
            exchange_rule: exchanges.bits(),
            exchange,
            exchange_across_x,
            inv_sqrt_dt: 1.0 / dt.sqrt(),
        }
    }

    /// The scalar DPD force (plus the bond of Eq. 22 when `BONDS`) along e of a pair of kinds
    /// `q` at distance `r` [r_c] with e . v_ab `e_dot_v` [r_c / time] and noise word `word`
    /// [energy / r_c]; 0 where the pair exerts none. Without bonds nothing is added where the
    /// bonded version would add an exact 0, so both give the same bits.
    #[inline(always)]
    fn force<const BONDS: bool>(&self, r: f64, e_dot_v: f64, q: usize, word: u32) -> f64 {
        let c = PairCoefficients { a: self.strength.get(q), gamma: self.gamma, sigma: self.sigma };
        let mut parts = dpd_pair(r, e_dot_v, &c, unit_variance(word), self.inv_sqrt_dt);
        if BONDS {
            parts.conservative += bond_force(r, &self.bond.get(q));
        }
        let f = parts.total();
        if KindPairs::holds(self.force_rule, q) { f } else { 0.0 }
    }

    /// The substrate exchange rate of Eq. (19) into a (parameters `e`) for a pair of kinds `q` at
    /// distance `r` with concentrations `c` and noise word `word` [1 / time]; 0 where the pair
    /// exchanges none (or lies across the periodic x boundary, `wrapped`, where that is closed).
    #[inline(always)]
    fn exchange(&self, e: &ExchangeParams, r: f64, c: (f64, f64), (q, wrapped): (usize, bool), word: u32) -> f64 {
        let rate = exchange_pair(r, c.0, c.1, e, unit_variance(word), self.inv_sqrt_dt);
        let exchanges = KindPairs::holds(self.exchange_rule, q) & (self.exchange_across_x | !wrapped);
        if exchanges { rate } else { 0.0 }
    }

    /// The force lanes of [`PairModel::lanes`].
    #[inline(always)]
    fn force_lanes<const BONDS: bool>(&self, p: &Lanes<1>, force: &mut [f64; LANES]) {
        let words = p.noise[WORD_FORCE];
        for l in 0..LANES {
            force[l] = self.force::<BONDS>(p.r[l], p.e_dot_dv[l], p.kinds[l] as usize, words[l]);
        }
    }

    /// The exchange lanes of [`PairModel::lanes`].
    #[inline(always)]
    fn exchange_lanes(&self, e: &ExchangeParams, p: &Lanes<1>, rate: &mut [f64; LANES]) {
        let (words, [c_a], [c_b]) = (p.noise[WORD_SUBSTRATE], p.scalars[0], p.scalars[1]);
        for l in 0..LANES {
            let kinds = (p.kinds[l] as usize, p.wrapped_x[l] != 0);
            rate[l] = self.exchange(e, p.r[l], (c_a[l], c_b[l]), kinds, words[l]);
        }
    }
}

impl PairModel<1> for PaperModel {
    fn exchanges(&self) -> bool {
        self.exchange.is_some()
    }

    fn needs_wrapped_x(&self) -> bool {
        self.exchange.is_some() && !self.exchange_across_x
    }

    /// Walls: wall-wall pairs carry neither force (walls never move) nor substrate.
    fn silent(&self) -> KindSet {
        // Walls exert no force on each other; they exchange with each other only as a porous
        // substratum.
        let walls_exchange = self.exchange.is_some_and(|e| e.walls);
        KindSet::of(|k| ParticleKind::from_index(k) == Some(ParticleKind::Wall) && !walls_exchange)
    }

    fn pair(&self, p: &Pair<1>) -> PairResult<1> {
        let word = p.noise[WORD_FORCE];
        let force = if self.bonds {
            self.force::<true>(p.r, p.e_dot_dv, p.kinds, word)
        } else {
            self.force::<false>(p.r, p.e_dot_dv, p.kinds, word)
        };
        let c = (p.scalars[0][0], p.scalars[1][0]);
        let exchange =
            self.exchange.map_or(0.0, |e| self.exchange(&e, p.r, c, (p.kinds, p.wrapped_x), p.noise[WORD_SUBSTRATE]));
        PairResult { force, exchange: [exchange] }
    }

    /// Two loops, forces then exchange rates, each specialised once for all lanes: forces with or
    /// without bonds, exchange with or without fluctuations (so that the default, without, is
    /// compiled without their square root).
    #[inline(always)]
    fn lanes(&self, p: &Lanes<1>, out: &mut LaneResults<1>) {
        if self.bonds {
            self.force_lanes::<true>(p, &mut out.force);
        } else {
            self.force_lanes::<false>(p, &mut out.force);
        }
        if let Some(e) = &self.exchange {
            if e.noise_factor == 0.0 {
                self.exchange_lanes(&ExchangeParams { noise_factor: 0.0, ..*e }, p, &mut out.exchange[0]);
            } else {
                self.exchange_lanes(e, p, &mut out.exchange[0]);
            }
        }
    }
}

/// What the independent all-pairs reference gives per particle (slot order): the pair forces
/// (DPD plus bonds) [energy / r_c], the bond forces alone, and the substrate exchange rates
/// [1 / time].
#[derive(Clone, Debug, PartialEq)]
pub struct PaperReference {
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    pub bond_fx: Vec<f64>,
    pub bond_fy: Vec<f64>,
    pub rate: Vec<f64>,
}

/// Pair forces, bond forces and exchange rates of the paper's model by brute force over all
/// ordered pairs, straight from the [`PairTable`] and the kernels (not through [`PaperModel`]),
/// in plain floating point with the noise of the pass (`seed`, `stream`, `step`): the reference
/// that the `neighbours` validation case compares the pass against. O(N^2).
#[allow(clippy::too_many_arguments)]
pub fn paper_reference(
    domain: &Domain,
    p: &Particles,
    vel: (&[f64], &[f64]),
    table: &PairTable,
    exchange: Option<ExchangeParams>,
    exchange_across_x: bool,
    (seed, stream, step): (u64, crate::engine::rng::Stream, u64),
    dt: f64,
) -> PaperReference {
    let n = p.len();
    let zeros = || vec![0.0; n];
    let mut out = PaperReference { fx: zeros(), fy: zeros(), bond_fx: zeros(), bond_fy: zeros(), rate: zeros() };
    let inv_sqrt_dt = 1.0 / dt.sqrt();
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let raw_dx = p.x[i] - p.x[j];
            let dx = domain.image_x(raw_dx);
            let dy = domain.image_y(p.y[i] - p.y[j]);
            let r = (dx * dx + dy * dy).sqrt();
            if r >= R_C {
                continue;
            }
            let words = pair_words(seed, stream, step, p.id[i], p.id[j]);
            let (ki, kj) = (p.kind[i], p.kind[j]);
            if table.active(ki, kj) {
                let (ex, ey) = (dx / r, dy / r);
                let e_dot_v = ex * (vel.0[i] - vel.0[j]) + ey * (vel.1[i] - vel.1[j]);
                let xi = unit_variance(words[WORD_FORCE]);
                let mut f = dpd_pair(r, e_dot_v, table.coefficients(ki, kj), xi, inv_sqrt_dt);
                if let Some(bond) = table.bond(ki, kj) {
                    let b = bond_force(r, bond);
                    f.conservative += b;
                    out.bond_fx[i] += b * ex;
                    out.bond_fy[i] += b * ey;
                }
                out.fx[i] += f.total() * ex;
                out.fy[i] += f.total() * ey;
            }
            let across_x = dx != raw_dx;
            let exchanges = exchange.is_some_and(|e| carries_substrate(ki, &e) && carries_substrate(kj, &e))
                && (exchange_across_x || !across_x);
            if let (Some(e), true) = (&exchange, exchanges) {
                // The kernel gives the rate into the particle of the smaller id.
                let xi = unit_variance(words[WORD_SUBSTRATE]);
                let (lo, hi) = if p.id[i] < p.id[j] { (i, j) } else { (j, i) };
                let into_lo = exchange_pair(r, p.c_s[lo], p.c_s[hi], e, xi, inv_sqrt_dt);
                out.rate[i] += if i == lo { into_lo } else { -into_lo };
            }
        }
    }
    out
}
