//! The interface between the pair pass and the physics, in the spirit of HOOMD-blue's pair
//! evaluators: a [`PairModel`] says, per pair of kinds, which pairs need the list, and per pair
//! (given the geometry, the two particles' carried scalars and the pair's noise words) the force
//! along the unit vector and the exchange rate of each carried scalar. The pass gathers the
//! inputs, evaluates [`LANES`] pairs at a time through [`PairModel::lanes`], and sums the results
//! exactly; it names no physical quantity.
//!
//! Conventions: a pair (a, b) is handed over in canonical orientation, a the particle of the
//! smaller id; e = (r_a - r_b) / r points from b to a; a positive force pushes a away from b (the
//! force on a is `force` e, on b its negative); `exchange[s]` is the rate of scalar s flowing into
//! a (b receives its negative). Noise words are a pure function of (seed, stream, step, ids).

pub use crate::engine::domain::DIM;
pub use crate::engine::rng::LANES;
use crate::engine::state::KindSet;
pub use crate::engine::state::MAX_KINDS;

/// Pairs of kinds: the pair of kinds (a, b) has index [`kind_pair`]`(a, b)` below this.
pub const KIND_PAIRS: usize = MAX_KINDS * MAX_KINDS;

/// The index of the pair of kinds (`a`, `b`) (kind indices below [`MAX_KINDS`]) in a
/// [`KindPairs`] table: `MAX_KINDS a + b`.
#[inline(always)]
pub fn kind_pair(a: u8, b: u8) -> usize {
    debug_assert!((a as usize) < MAX_KINDS && (b as usize) < MAX_KINDS);
    (a as usize) * MAX_KINDS + b as usize
}

/// A value per pair of kinds, indexed by [`kind_pair`]: the per-kind-pair coefficients of a
/// model, read per pair by index without a bounds check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KindPairs<T>([T; KIND_PAIRS]);

impl<T: Copy> KindPairs<T> {
    /// `f(a, b)` for every pair of kind indices.
    pub fn from_fn(f: impl Fn(u8, u8) -> T) -> KindPairs<T> {
        KindPairs(std::array::from_fn(|q| f((q / MAX_KINDS) as u8, (q % MAX_KINDS) as u8)))
    }

    /// The value of the pair of kinds `q` (an index from [`kind_pair`]).
    #[inline(always)]
    pub fn get(&self, q: usize) -> T {
        self.0[q % KIND_PAIRS]
    }
}

impl KindPairs<bool> {
    /// Whether the rule holds for the pair of kinds `q`, read from the rule's bits (a shift that
    /// vectorises where a table of bools would be gathered).
    #[inline(always)]
    pub fn holds(bits: u32, q: usize) -> bool {
        (bits >> (q % KIND_PAIRS)) & 1 != 0
    }

    /// The rule as bits: bit q is whether it holds for the pair of kinds q (for [`Self::holds`]).
    pub fn bits(&self) -> u32 {
        const { assert!(KIND_PAIRS <= 32) };
        self.0.iter().enumerate().fold(0, |bits, (q, &h)| bits | (u32::from(h) << q))
    }
}

/// One pair as the pass hands it to a model, in canonical orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair<const S: usize> {
    /// Distance |r_a - r_b| < r_c [r_c].
    pub r: f64,
    /// Unit vector (r_a - r_b) / r, minimum image.
    pub e: [f64; DIM],
    /// e . (v_a - v_b), with the velocities the pass was given [r_c / time].
    pub e_dot_dv: f64,
    /// The pair of kinds, [`kind_pair`]`(kind_a, kind_b)`.
    pub kinds: usize,
    /// Whether the minimum image moved the pair along x (it interacts across the periodic
    /// boundary of the first axis); only set where the model asks ([`PairModel::needs_wrapped_x`]).
    pub wrapped_x: bool,
    /// The carried scalars of a and of b (0 unless the model exchanges, [`PairModel::exchanges`]).
    pub scalars: [[f64; S]; 2],
    /// Two independent uniform 32-bit words for this pair and step.
    pub noise: [u32; 2],
}

/// What a model gives for one pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairResult<const S: usize> {
    /// Force along e on a (the negative on b) [energy / r_c]; 0 where the pair exerts none.
    pub force: f64,
    /// Rate of each carried scalar into a (the negative into b) [1 / time]; 0 where none flows.
    pub exchange: [f64; S],
}

/// [`LANES`] pairs at once, lane l holding the fields of [`Pair`] for one pair. Lanes past the
/// pairs of a batch hold finite placeholders whose results are never summed.
#[derive(Clone, Copy)]
pub struct Lanes<'a, const S: usize> {
    pub r: &'a [f64; LANES],
    pub e: [&'a [f64; LANES]; DIM],
    pub e_dot_dv: &'a [f64; LANES],
    pub kinds: &'a [u8; LANES],
    /// 1 where the image moved the pair along x, else 0 (see [`Pair::wrapped_x`]).
    pub wrapped_x: &'a [u32; LANES],
    /// Per scalar, the lanes of a's values and of b's.
    pub scalars: [[&'a [f64; LANES]; S]; 2],
    pub noise: [&'a [u32; LANES]; 2],
}

impl<const S: usize> Lanes<'_, S> {
    /// The pair of lane `l`.
    #[inline(always)]
    pub fn pair(&self, l: usize) -> Pair<S> {
        Pair {
            r: self.r[l],
            e: std::array::from_fn(|d| self.e[d][l]),
            e_dot_dv: self.e_dot_dv[l],
            kinds: self.kinds[l] as usize,
            wrapped_x: self.wrapped_x[l] != 0,
            scalars: std::array::from_fn(|side| std::array::from_fn(|s| self.scalars[side][s][l])),
            noise: [self.noise[0][l], self.noise[1][l]],
        }
    }
}

/// The results of [`LANES`] pairs, lane by lane as [`PairResult`].
#[derive(Clone, Copy, Debug)]
pub struct LaneResults<const S: usize> {
    pub force: [f64; LANES],
    pub exchange: [[f64; LANES]; S],
}

impl<const S: usize> Default for LaneResults<S> {
    fn default() -> Self {
        LaneResults { force: [0.0; LANES], exchange: [[0.0; LANES]; S] }
    }
}

/// A pair interaction with `S` carried scalars, evaluated by the pair pass. Implementations are
/// small pure kernels; the pass gives the same bits in every instruction set as long as
/// [`Self::lanes`] does the same IEEE arithmetic in every lane (write it branch-free, with selects,
/// so that it vectorises).
pub trait PairModel<const S: usize>: Sync {
    /// Whether any pair exchanges a carried scalar; if not, the pass neither gathers the scalars
    /// nor sums rates (and leaves the rates untouched).
    fn exchanges(&self) -> bool;

    /// Whether the kernel reads [`Pair::wrapped_x`] (else it is 0).
    fn needs_wrapped_x(&self) -> bool {
        false
    }

    /// The silent kinds: a pair of two particles of silent kinds never interacts (no force, no
    /// exchange), so that the pair list leaves such pairs out.
    fn silent(&self) -> KindSet;

    /// The force and exchange rates of one pair.
    fn pair(&self, pair: &Pair<S>) -> PairResult<S>;

    /// [`Self::pair`] of each lane into `out` (a model may specialise it, for example on
    /// settings that hold for every pair, as long as each lane gets the bits of `pair`).
    #[inline(always)]
    fn lanes(&self, pairs: &Lanes<S>, out: &mut LaneResults<S>) {
        for l in 0..LANES {
            let result = self.pair(&pairs.pair(l));
            out.force[l] = result.force;
            for s in 0..S {
                out.exchange[s][l] = result.exchange[s];
            }
        }
    }
}
