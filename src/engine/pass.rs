//! The pair pass: one traversal of the Verlet-list pairs that evaluates the DPD force kernel
//! (Eqs. 15-18) and the substrate exchange kernel (Eq. 19) for each pair.
//!
//! Determinism: pair random numbers are keyed by (seed, stream, step, min id, max id); each pair
//! is evaluated in canonical orientation (smaller id first); and per-particle sums are kept in
//! 64-bit fixed point (2^-40 resolution), whose addition is exact and so independent of the order
//! in which pairs arrive. Threads each fill their own buffers over a contiguous share of the
//! pair list (over the window of slots that share touches; two threads share out the blocks of
//! two segments as they go, so the shares vary from pass to pass) and the buffers are added; the result
//! is bit-identical for any thread count and storage order, and the pair forces and exchanges
//! cancel exactly (total momentum and substrate are conserved by the
//! pair terms to the last bit of the fixed-point sum).

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

use arrayvec::ArrayVec;
use crossbeam_utils::CachePadded;

use crate::engine::cells::{Domain, min_image};
use crate::engine::fixed::{FIXED_SCALE, to_fixed_lanes};
use crate::engine::neighbours::{BLOCK, PairList, Segment};
use crate::engine::rng::{LANES, Stream, pair_words, pair_words_lanes, unit_variance};
use crate::engine::simd::Instructions;
use crate::engine::state::{
    Chunk, PIECE, ParticleKind, Particles, SharedParticles, SharedSlice, chunk_len, claim_for_writing,
};
use crate::engine::team::{FromBothEnds, Handoff, MAX_THREADS, runs_together};
use crate::model::bonds::{Bond, bond_force};
use crate::model::dpd::{PairCoefficients, PairTable, dpd_pair};
use crate::model::exchange::{ExchangeParams, exchange_pair};

/// Word of the pair's Philox block used for the random force of Eq. (18).
const WORD_FORCE: usize = 0;
/// Word of the pair's Philox block used for the fluctuating exchange of Eq. (19).
const WORD_SUBSTRATE: usize = 1;

/// Slots per unit of the claims in which the two threads of a duo share out the finishing of
/// their chunks (a multiple of 8, a cache line of f64; a claim is at least two units).
const FINISH_UNIT: usize = 64;

/// The pairs within r_c of one block of the list, in canonical orientation, as lane-ready
/// arrays, with what the kernels need of each pair and their fixed-point results. Entries `..len`
/// are valid; the entries up to the next multiple of `LANES` are padding that the kernels mask
/// out (beyond them, stale values are never read).
///
/// The block is worked in three passes (gather, kernels, scatter) rather than `LANES` pairs at a
/// time through all three: each loop keeps only a few arrays live, and the kernels' vector loads
/// read values stored well before (a vector load from scalar stores still in flight stalls).
#[derive(Clone, Debug)]
struct Batch {
    /// Slots of the smaller-id and the larger-id particle.
    a: Vec<u32>,
    b: Vec<u32>,
    /// x_a - x_b and y_a - y_b, minimum image [r_c].
    dx: Vec<f64>,
    dy: Vec<f64>,
    len: usize,
    /// Ids of the smaller-id and the larger-id particle (distinct placeholders in padding).
    lo: Vec<u32>,
    hi: Vec<u32>,
    /// v_a - v_b [r_c / time].
    dvx: Vec<f64>,
    dvy: Vec<f64>,
    /// The pair's kinds, as the index 3 kind_a + kind_b of the [`LaneTable`].
    pair_kinds: Vec<u8>,
    /// Whether the pair exerts a force, and whether it exchanges substrate.
    force: Vec<bool>,
    exchange: Vec<bool>,
    /// Conservative strength S_ab [energy / r_c], and the bond (only filled when some pair of
    /// kinds has one).
    strength: Vec<f64>,
    bond: Vec<Bond>,
    /// 1 where the minimum image in x moved the pair (it interacts across the periodic x
    /// boundary), else 0: written by the filter only when the exchange needs it.
    across_x: Vec<u32>,
    /// c_s of both particles where the pair exchanges substrate, else 0.
    c_a: Vec<f64>,
    c_b: Vec<f64>,
    /// Force on a along x and y and exchange rate into a, in fixed point.
    qx: Vec<i64>,
    qy: Vec<i64>,
    qc: Vec<i64>,
}

impl Default for Batch {
    fn default() -> Batch {
        // Room for a whole block plus one partial group of lanes past it.
        let n = BLOCK + LANES;
        Batch {
            a: vec![0; n],
            b: vec![0; n],
            dx: vec![0.0; n],
            dy: vec![0.0; n],
            len: 0,
            lo: vec![0; n],
            hi: vec![1; n],
            dvx: vec![0.0; n],
            dvy: vec![0.0; n],
            pair_kinds: vec![0; n],
            force: vec![false; n],
            exchange: vec![false; n],
            strength: vec![0.0; n],
            bond: vec![NO_BOND; n],
            across_x: vec![0; n],
            c_a: vec![0.0; n],
            c_b: vec![0.0; n],
            qx: vec![0; n],
            qy: vec![0; n],
            qc: vec![0; n],
        }
    }
}

/// `LANES` consecutive elements of `v` from `first`.
#[inline(always)]
fn lanes<T: Copy>(v: &[T], first: usize) -> &[T; LANES] {
    v[first..first + LANES].try_into().expect("LANES elements")
}

/// Fixed-point sums of one worker: one entry per slot, of which only the window is written.
/// Outside `dirty` (and `dirty_dc` for the exchange) every entry is 0, so that a pass clears only
/// what the last one left.
#[derive(Clone, Debug, Default)]
struct WorkerSums {
    /// Slots its blocks touch in this pass.
    window: Range<usize>,
    /// The force sums, x and y of slot s at 2 s and 2 s + 1 (so that a pair adds to both in one
    /// 128-bit read-modify-write per particle, [`scatter_sums`]).
    force: Vec<i64>,
    dc: Vec<i64>,
    /// The slots that may hold sums of forces, and of exchange rates: the window of the last
    /// pass (that exchanged substrate) less the slots the adding-up set back to 0.
    dirty: [Range<usize>; 2],
    dirty_dc: [Range<usize>; 2],
}

/// What one worker keeps from pass to pass: its sums and its scratch. Aligned to two cache
/// lines, so that the workers of two threads share no line (each writes its batch length once
/// per block), as [`Segment`].
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
struct Worker {
    sums: WorkerSums,
    batch: Batch,
    /// The particles' records and traits at the slots of the worker's blocks, where its slot
    /// loops read them ([`SlotLoops::READS_RECORDS`]; else empty).
    records: Vec<Record>,
    traits: Vec<Traits>,
}

impl WorkerSums {
    /// Makes every sum 0 for a pass over `n` particles: only what the last pass left is
    /// cleared. The window is empty until blocks widen it ([`Self::widen`]).
    fn reset(&mut self, n: usize, substrate: bool) {
        if self.force.len() != 2 * n {
            self.force = vec![0; 2 * n];
        } else {
            for part in self.dirty.clone() {
                self.force[2 * part.start..2 * part.end].fill(0);
            }
        }
        self.dirty = [0..0, 0..0];
        if substrate {
            if self.dc.len() != n {
                self.dc = vec![0; n];
            } else {
                for part in self.dirty_dc.clone() {
                    self.dc[part].fill(0);
                }
            }
            self.dirty_dc = [0..0, 0..0];
        }
        self.window = 0..0;
    }

    /// Widens the window to hold `slots` too, before a block that touches them is scattered.
    fn widen(&mut self, slots: Range<usize>, substrate: bool) {
        self.window = hull(&self.window, &slots);
        self.dirty = [self.window.clone(), 0..0];
        if substrate {
            self.dirty_dc = self.dirty.clone();
        }
    }

    /// The adding-up has set the sums of `cleared` back to 0 (and the exchange sums too, with
    /// `substrate`).
    fn cleared(&mut self, cleared: Range<usize>, substrate: bool) {
        let (w, own) = (&self.window, overlap(&self.window, &cleared));
        self.dirty = if own.is_empty() { [w.clone(), 0..0] } else { [w.start..own.start, own.end..w.end] };
        if substrate {
            self.dirty_dc = self.dirty.clone();
        }
    }
}

/// One worker's sums as the phase that adds them up shares them: every chunk reads them over
/// its slots, and the chunk of the worker's own index then sets them back to 0 there (see
/// [`pair_pass`]).
#[derive(Clone, Copy)]
struct SharedSums<'a> {
    /// The worker's window (first and last slot + 1).
    window: (usize, usize),
    /// x and y interleaved, as [`WorkerSums::force`].
    force: SharedSlice<'a, i64>,
    dc: SharedSlice<'a, i64>,
}

impl<'a> SharedSums<'a> {
    /// The sums of a worker whose pass is done.
    fn of(sums: &'a mut WorkerSums) -> SharedSums<'a> {
        let WorkerSums { window, force, dc, .. } = sums;
        let (force, dc) = (SharedSlice::new(force), SharedSlice::new(dc));
        SharedSums { window: (window.start, window.end), force, dc }
    }

    /// The slots of the window within `slots`.
    fn within(&self, slots: &Range<usize>) -> Range<usize> {
        overlap(&(self.window.0..self.window.1), slots)
    }
}

/// The smallest range that holds both (either may be empty).
fn hull(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    match (a.is_empty(), b.is_empty()) {
        (true, _) => b.clone(),
        (_, true) => a.clone(),
        _ => a.start.min(b.start)..a.end.max(b.end),
    }
}

/// The slots in both ranges (empty, 0..0, when there are none).
fn overlap(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    let (lo, hi) = (a.start.max(b.start), a.end.min(b.end));
    if lo < hi { lo..hi } else { 0..0 }
}

/// Buffers reused from step to step (no allocation per step once sized).
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    workers: Vec<Worker>,
    /// Per chunk, the workers' fixed-point sums added for one piece of its slots (scratch of
    /// the final sum; room for the forces, x and y interleaved).
    total: Vec<i64>,
    /// Per chunk, the forces of one piece when they are not stored (x, then y; see
    /// [`PassSettings::store_forces`]).
    forces: Vec<f64>,
}

/// What the pair pass needs besides positions and velocities.
#[derive(Clone, Copy, Debug)]
pub struct PassSettings<'a> {
    /// Force coefficients per kind pair.
    pub table: &'a PairTable,
    /// Run seed.
    pub seed: u64,
    /// Noise stream (pair noise in a run; a separate one while preparing walls).
    pub stream: Stream,
    /// Step whose noise is drawn.
    pub step: u64,
    /// 1 / sqrt(dt) [time^(-1/2)].
    pub inv_sqrt_dt: f64,
    /// Substrate exchange, if particles carry substrate.
    pub exchange: Option<ExchangeParams>,
    /// Force along x added to the pair force of each particle, per kind (index
    /// `ParticleKind as usize`) [energy / r_c]: the body force that drives the flow.
    pub body_force: [f64; ParticleKind::COUNT],
    /// Whether the forces are stored in the particles' arrays. When not, they are handed to
    /// `finish` in a buffer of the piece only: for a step whose next step starts in `finish`
    /// and computes them anew before anything reads them.
    pub store_forces: bool,
    /// Whether substrate is exchanged across the periodic x boundary. In the channel it is not:
    /// the boundary is the inlet/outlet plane, where fresh fluid enters with the inlet
    /// concentration and the outlet has no diffusive flux back into the inlet.
    pub exchange_across_x: bool,
    /// The instruction set the pass runs in: in a run, [`Instructions::widest`]; any other the
    /// CPU offers gives the same bits.
    pub instructions: Instructions,
}

#[inline]
fn carries_substrate(kind: ParticleKind) -> bool {
    kind != ParticleKind::Wall
}

/// Per pair of kinds (index 3 kind_a + kind_b), what the lane kernel needs from the
/// [`PairTable`] and the exchange settings, flattened into plain arrays.
#[derive(Clone, Copy, Debug)]
struct LaneTable {
    /// Whether the pair exerts a force.
    force: [bool; PAIRS_OF_KINDS],
    /// Whether the pair exchanges substrate (both carry it).
    exchange: [bool; PAIRS_OF_KINDS],
    /// Conservative strength S_ij [energy / r_c].
    a: [f64; PAIRS_OF_KINDS],
    /// gamma and sigma, the same for every pair of kinds (as `PairTable::new` builds them).
    gamma: f64,
    sigma: f64,
    /// The bond of Eq. (22); pairs without one get strength 0 and r_0 = 0, whose force is 0.
    bond: [Bond; PAIRS_OF_KINDS],
    /// Whether any pair of kinds has a bond (only when the biofilm moves).
    bonds: bool,
}

const PAIRS_OF_KINDS: usize = ParticleKind::COUNT * ParticleKind::COUNT;

/// A rule per pair of kinds as a bit mask: bit q is whether it holds for the pair of kinds q (for
/// the AVX-512 loops, which shift it by each lane's q).
#[cfg(target_arch = "x86_64")]
fn bit_mask(rule: &[bool; PAIRS_OF_KINDS]) -> u32 {
    const { assert!(PAIRS_OF_KINDS <= 32) };
    rule.iter().enumerate().fold(0, |bits, (q, &holds)| bits | (u32::from(holds) << q))
}

/// The bond of pairs without one: strength 0 and r_0 = 0, whose force is exactly 0.
const NO_BOND: Bond = Bond { strength: 0.0, r_e: 1.0, r_0: 0.0 };

impl LaneTable {
    fn new(s: &PassSettings) -> LaneTable {
        use ParticleKind::*;
        let kinds = [Fluid, Biofilm, Wall];
        let uniform = s.table.coefficients(Fluid, Fluid);
        let mut t = LaneTable {
            force: [false; PAIRS_OF_KINDS],
            exchange: [false; PAIRS_OF_KINDS],
            a: [0.0; PAIRS_OF_KINDS],
            gamma: uniform.gamma,
            sigma: uniform.sigma,
            bond: [NO_BOND; PAIRS_OF_KINDS],
            bonds: false,
        };
        for p in kinds {
            for q in kinds {
                let k = p as usize * ParticleKind::COUNT + q as usize;
                let c = s.table.coefficients(p, q);
                assert!(c.gamma == t.gamma && c.sigma == t.sigma, "the lane kernel needs one gamma and sigma");
                t.force[k] = s.table.active(p, q);
                t.exchange[k] = s.exchange.is_some() && carries_substrate(p) && carries_substrate(q);
                t.a[k] = c.a;
                t.bond[k] = s.table.bond(p, q).copied().unwrap_or(NO_BOND);
                t.bonds |= s.table.bond(p, q).is_some();
            }
        }
        t
    }
}

/// The scalar DPD force (plus the bond of Eq. 22 when `BONDS`) times e_ij, per lane [energy / r_c];
/// 0 in lanes without force. Without bonds nothing is added where the bonded version would add
/// an exact 0, so both give the same bits.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn force_lanes<const BONDS: bool>(
    r: &[f64; LANES],
    dx: &[f64; LANES],
    dy: &[f64; LANES],
    dv: (&[f64; LANES], &[f64; LANES]),
    strength: &[f64; LANES],
    bond: &[Bond; LANES],
    force: &[bool; LANES],
    words: &[u32; LANES],
    t: &LaneTable,
    inv_sqrt_dt: f64,
) -> ([f64; LANES], [f64; LANES]) {
    let (mut fx, mut fy) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let r = r[l];
        let (ex, ey) = (dx[l] / r, dy[l] / r);
        let e_dot_v = ex * dv.0[l] + ey * dv.1[l];
        let c = PairCoefficients { a: strength[l], gamma: t.gamma, sigma: t.sigma };
        let mut parts = dpd_pair(r, e_dot_v, &c, unit_variance(words[l]), inv_sqrt_dt);
        if BONDS {
            parts.conservative += bond_force(r, &bond[l]);
        }
        let f = parts.total();
        fx[l] = if force[l] { f * ex } else { 0.0 };
        fy[l] = if force[l] { f * ey } else { 0.0 };
    }
    (fx, fy)
}

/// The substrate exchange rate of Eq. (19) into the smaller-id particle, per lane [1 / time]; 0 in
/// lanes without exchange.
#[inline(always)]
fn exchange_lanes(
    r: &[f64; LANES],
    c: (&[f64; LANES], &[f64; LANES]),
    e: &ExchangeParams,
    exchange: &[bool; LANES],
    words: &[u32; LANES],
    inv_sqrt_dt: f64,
) -> [f64; LANES] {
    let mut rate = [0.0; LANES];
    for l in 0..LANES {
        let q = exchange_pair(r[l], c.0[l], c.1[l], e, unit_variance(words[l]), inv_sqrt_dt);
        rate[l] = if exchange[l] { q } else { 0.0 };
    }
    rate
}

/// First pass over a block's pairs within r_c, after the filter ([`SlotLoops::within_cutoff`]):
/// gathers what else the kernels need of each pair (ids, kinds' coefficients, concentrations)
/// into `batch`, and pads the last group of lanes with pairs that exert no force and exchange
/// nothing.
#[inline(always)]
fn gather_pairs<L: SlotLoops>(batch: &mut Batch, p: SlotReads, s: &PassSettings, t: &LaneTable) {
    let m = batch.len;
    let padded = m.next_multiple_of(LANES);
    let Batch {
        a, b, dx, dy, lo, hi, dvx, dvy, pair_kinds, force, exchange, strength, bond, across_x, c_a, c_b, ..
    } = batch;
    let (a, b, across_x) = (&a[..m], &b[..m], &across_x[..m]);
    let (lo, hi, dvx, dvy) = (&mut lo[..padded], &mut hi[..padded], &mut dvx[..padded], &mut dvy[..padded]);
    let (force, exchange, strength) = (&mut force[..padded], &mut exchange[..padded], &mut strength[..padded]);
    let (bond, c_a, c_b) = (&mut bond[..padded], &mut c_a[..padded], &mut c_b[..padded]);
    let pair_kinds = &mut pair_kinds[..padded];
    let fields = PairFields { lo, hi, pair_kinds, force, strength, exchange, c_a, c_b };
    let rule = s.exchange.is_some().then_some((&t.exchange, s.exchange_across_x));
    L::pair_fields(((a, b), across_x), p, (t, rule), fields);
    if t.bonds {
        for k in 0..m {
            bond[k] = t.bond[pair_kinds[k] as usize];
        }
    }
    for k in m..padded {
        (dx[k], dy[k]) = (0.5, 0.0);
        (lo[k], hi[k]) = (0, 1);
        (dvx[k], dvy[k]) = (0.0, 0.0);
        (force[k], exchange[k]) = (false, false);
        (strength[k], c_a[k], c_b[k]) = (0.0, 0.0, 0.0);
        bond[k] = NO_BOND;
    }
}

/// The exchange part of [`gather_pairs`] for pairs (`a`, `b`) of kinds `pair_kinds`: whether
/// each pair exchanges substrate (`exchange_of` its kinds, and, unless `ACROSS_X`, it does not
/// interact across the periodic x boundary, as the filter marked in `across_x`), and the
/// concentrations `c_s` of both particles where it does (else 0).
#[inline(always)]
fn gather_concentrations<const ACROSS_X: bool>(
    ((a, b), across_x): ((&[u32], &[u32]), &[u32]),
    pair_kinds: &[u8],
    c_s: SharedSlice<f64>,
    exchange_of: impl Fn(u8) -> bool,
    (exchange, c_a, c_b): (&mut [bool], &mut [f64], &mut [f64]),
) {
    let m = a.len();
    assert!(b.len() == m && pair_kinds.len() == m && across_x.len() == m);
    let (exchange, c_a, c_b) = (&mut exchange[..m], &mut c_a[..m], &mut c_b[..m]);
    for k in 0..m {
        let (a, b) = (a[k] as usize, b[k] as usize);
        // SAFETY: the slots come from a list built for these particles (`pair_pass` checks the
        // count), in the worker's window, which no thread writes during the pass.
        let (c_sa, c_sb) = unsafe { (c_s.read(a), c_s.read(b)) };
        let exchanges = exchange_of(pair_kinds[k]) & (ACROSS_X || across_x[k] == 0);
        exchange[k] = exchanges;
        c_a[k] = if exchanges { c_sa } else { 0.0 };
        c_b[k] = if exchanges { c_sb } else { 0.0 };
    }
}

/// Second pass: evaluates both kernels for the `LANES` pairs of `batch` from `first` and stores
/// their fixed-point results: draws the noise, evaluates the kernels lane by lane in
/// straight-line arithmetic (which the compiler turns into SIMD), and converts. Padding lanes and
/// lanes whose kinds exert no force or exchange no substrate give exactly 0.
#[inline(always)]
fn evaluate_lanes(batch: &mut Batch, first: usize, s: &PassSettings, t: &LaneTable) {
    let (dx, dy) = (lanes(&batch.dx, first), lanes(&batch.dy, first));
    let (dvx, dvy) = (lanes(&batch.dvx, first), lanes(&batch.dvy, first));
    let (force, exchange) = (lanes(&batch.force, first), lanes(&batch.exchange, first));
    let (strength, bond) = (lanes(&batch.strength, first), lanes(&batch.bond, first));
    let (c_a, c_b) = (lanes(&batch.c_a, first), lanes(&batch.c_b, first));
    let words = pair_words_lanes(s.seed, s.stream, s.step, lanes(&batch.lo, first), lanes(&batch.hi, first));
    // Pair distances [r_c], shared by both kernels.
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = (dx[l] * dx[l] + dy[l] * dy[l]).sqrt();
    }
    let noise = &words[WORD_FORCE];
    let (fx, fy) = if t.bonds {
        force_lanes::<true>(&r, dx, dy, (dvx, dvy), strength, bond, force, noise, t, s.inv_sqrt_dt)
    } else {
        force_lanes::<false>(&r, dx, dy, (dvx, dvy), strength, bond, force, noise, t, s.inv_sqrt_dt)
    };
    batch.qx[first..first + LANES].copy_from_slice(&to_fixed_lanes(&fx));
    batch.qy[first..first + LANES].copy_from_slice(&to_fixed_lanes(&fy));
    if let Some(e) = &s.exchange {
        let noise = &words[WORD_SUBSTRATE];
        // Two copies of the loop, so that the one without fluctuations (the default) is compiled
        // without their square root.
        let rate = if e.noise_factor == 0.0 {
            exchange_lanes(&r, (c_a, c_b), &ExchangeParams { noise_factor: 0.0, ..*e }, exchange, noise, s.inv_sqrt_dt)
        } else {
            exchange_lanes(&r, (c_a, c_b), e, exchange, noise, s.inv_sqrt_dt)
        };
        batch.qc[first..first + LANES].copy_from_slice(&to_fixed_lanes(&rate));
    }
}

/// Third pass: adds each pair's fixed-point force and exchange to the smaller-id particle and
/// subtracts them from the other.
#[inline(always)]
fn scatter_sums(sums: &mut WorkerSums, batch: &Batch, substrate: bool) {
    let m = batch.len;
    let n = sums.force.len() / 2;
    let (a, b) = (&batch.a[..m], &batch.b[..m]);
    let (qx, qy) = (&batch.qx[..m], &batch.qy[..m]);
    let force = &mut sums.force[..2 * n];
    for k in 0..m {
        let (sa, sb) = (a[k] as usize, b[k] as usize);
        debug_assert!(sums.window.contains(&sa) && sums.window.contains(&sb) && sa < n && sb < n);
        // SAFETY: the slots come from a list built for these particles (`pair_pass` checks the
        // count), and the sums hold two entries per particle (`WorkerSums::reset`).
        unsafe { add_and_subtract(force.as_mut_ptr(), (sa, sb), (qx[k], qy[k])) };
    }
    if substrate {
        let (qc, sum_c) = (&batch.qc[..m], &mut sums.dc[..n]);
        for k in 0..m {
            let (sa, sb) = (a[k] as usize, b[k] as usize);
            // SAFETY: as above.
            unsafe {
                *sum_c.get_unchecked_mut(sa) += qc[k];
                *sum_c.get_unchecked_mut(sb) -= qc[k];
            }
        }
    }
}

/// Adds the force `q` = (x, y) to the interleaved sums `force` of slot `a` and subtracts it from
/// those of slot `b`: on x86-64 one 128-bit read-modify-write per slot (SSE2, which every x86-64
/// CPU has), which halves the stores of the scatter.
///
/// # Safety
/// `force` must point at 2 n sums with `a`, `b` < n, which no other thread reads or writes.
#[inline(always)]
unsafe fn add_and_subtract(force: *mut i64, (a, b): (usize, usize), q: (i64, i64)) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: entries 2 a, 2 a + 1, 2 b and 2 b + 1 lie inside `force` (the caller's promise).
    unsafe {
        use std::arch::x86_64::*;
        let q = _mm_set_epi64x(q.1, q.0);
        let (at_a, at_b) = (force.add(2 * a) as *mut __m128i, force.add(2 * b) as *mut __m128i);
        _mm_storeu_si128(at_a, _mm_add_epi64(_mm_loadu_si128(at_a), q));
        _mm_storeu_si128(at_b, _mm_sub_epi64(_mm_loadu_si128(at_b), q));
    }
    #[cfg(not(target_arch = "x86_64"))]
    // SAFETY: as above.
    unsafe {
        *force.add(2 * a) += q.0;
        *force.add(2 * a + 1) += q.1;
        *force.add(2 * b) -= q.0;
        *force.add(2 * b + 1) -= q.1;
    }
}

/// Writes the listed pairs `entries` (slots as [`Segment::entries`] gives them, at most
/// [`BLOCK`]) that lie within r_c at positions (`x`, `y`) into `batch` and returns their count.
/// Every entry is written and the count advanced only for pairs within r_c, so the loop has no
/// data-dependent branch (about 60% of the entries are kept). The arithmetic is that of the
/// cell-list traversal: difference, then minimum image. `PERIODIC_Y` must be
/// `domain.periodic_y`; with `MARK_ACROSS_X`, the pairs that the image in x moved are marked in
/// `batch.across_x`.
#[inline(always)]
fn gather_within_cutoff<const PERIODIC_Y: bool, const MARK_ACROSS_X: bool>(
    batch: &mut Batch,
    entries: [&[u32]; 2],
    (x, y): (SharedSlice<f64>, SharedSlice<f64>),
    domain: &Domain,
) -> usize {
    let [first, second] = entries;
    let len = first.len();
    assert!(len <= BLOCK && second.len() == len);
    // Batch slices of exactly BLOCK entries: the index `n & (BLOCK - 1)` below equals `n` (n <= k
    // < BLOCK, a power of two) and needs no bounds check.
    const { assert!(BLOCK.is_power_of_two()) };
    let mask = BLOCK - 1;
    let (ba, bb) = (&mut batch.a[..BLOCK], &mut batch.b[..BLOCK]);
    let (bdx, bdy, across_x) = (&mut batch.dx[..BLOCK], &mut batch.dy[..BLOCK], &mut batch.across_x[..BLOCK]);
    let (lx, half_x) = (domain.lx, 0.5 * domain.lx);
    let (ly, half_y) = (domain.ly, 0.5 * domain.ly);
    // A local count keeps the loop-carried dependency in a register.
    let mut n = 0;
    for k in 0..len {
        let (a, b) = (first[k] as usize, second[k] as usize);
        // SAFETY: the slots come from a list built for these particles (`pair_pass` checks the
        // count), in the worker's window, which no thread writes during the pass.
        let (x_a, x_b, y_a, y_b) = unsafe { (x.read(a), x.read(b), y.read(a), y.read(b)) };
        let raw_dx = x_a - x_b;
        let dx = min_image(raw_dx, lx, half_x);
        let raw_dy = y_a - y_b;
        let dy = if PERIODIC_Y { min_image(raw_dy, ly, half_y) } else { raw_dy };
        let r2 = dx * dx + dy * dy;
        let slot = n & mask;
        ba[slot] = a as u32;
        bb[slot] = b as u32;
        bdx[slot] = dx;
        bdy[slot] = dy;
        if MARK_ACROSS_X {
            across_x[slot] = u32::from(dx != raw_dx);
        }
        n += (r2 < 1.0) as usize;
    }
    n
}

/// What [`SlotLoops::pair_fields`] writes per pair (a, b) of a batch.
struct PairFields<'b> {
    /// The ids id[a] and id[b].
    lo: &'b mut [u32],
    hi: &'b mut [u32],
    /// The index 3 kind[a] + kind[b] of the [`LaneTable`].
    pair_kinds: &'b mut [u8],
    /// Whether the pair exerts a force, and its conservative strength S_ab [energy / r_c].
    force: &'b mut [bool],
    strength: &'b mut [f64],
    /// Whether the pair exchanges substrate, and c_s of both particles where it does, else 0
    /// (written only when substrate is exchanged).
    exchange: &'b mut [bool],
    c_a: &'b mut [f64],
    c_b: &'b mut [f64],
}

/// What [`SlotLoops::pair_fields`] needs besides the pairs and the particles: the table of the
/// pairs of kinds and, when substrate is exchanged, which pairs of kinds exchange and whether
/// pairs across the periodic x boundary do.
type FieldRules<'t> = (&'t LaneTable, Option<(&'t [bool; PAIRS_OF_KINDS], bool)>);

/// The pass's loops that read the particles at the slots of its pairs (gathers), in one
/// instruction set: [`ScalarLoops`] or [`Avx512Loops`], which give the same bits.
trait SlotLoops {
    /// Whether the loops read the particles' [`Record`]s and [`Traits`] (which the worker then
    /// writes for the slots of its blocks) rather than their arrays.
    const READS_RECORDS: bool;

    /// The listed pairs `entries` within r_c into `batch`, with their separations and velocity
    /// differences and, with `mark_across_x`, whether the image in x moved them; returns their
    /// count ([`gather_within_cutoff`]).
    fn within_cutoff(
        batch: &mut Batch,
        entries: [&[u32]; 2],
        particles: SlotReads,
        domain: &Domain,
        mark_across_x: bool,
    ) -> usize;

    /// For the pairs of slots (`a`, `b`), the [`PairFields`]: ids, what the table gives for the
    /// pair's kinds and, when substrate is exchanged, whether the pair exchanges (the rule of its
    /// kinds and, unless pairs across x do, not across the periodic x boundary, as the filter
    /// marked in `across_x`) and the concentrations ([`gather_concentrations`]). The fields may
    /// be written past `a.len()` up to the next multiple of 8 (padding: set afterwards, or, for
    /// the kinds' index, never read).
    fn pair_fields(pairs: ((&[u32], &[u32]), &[u32]), particles: SlotReads, rules: FieldRules, out: PairFields);
}

/// What the slot loops read of the particles: ids, kinds, positions (`x`, `y`) [r_c], predicted
/// velocities [r_c / time] and concentrations c_s, and the same side by side per slot, as
/// [`Record`]s and [`Traits`] (written by the worker for the slots of its blocks, only where
/// [`SlotLoops::READS_RECORDS`]).
#[derive(Clone, Copy)]
struct SlotReads<'r> {
    id: &'r [u32],
    kind: &'r [ParticleKind],
    x: SharedSlice<'r, f64>,
    y: SharedSlice<'r, f64>,
    vel: Velocities<'r>,
    c_s: SharedSlice<'r, f64>,
    records: &'r [Record],
    traits: &'r [Traits],
}

/// A particle's position and predicted velocity side by side, (x, y, v~x, v~y) [r_c, r_c /
/// time], aligned so that one 256-bit load reads all four: the AVX-512 filter reads a pair's two
/// records by two loads where the arrays would take eight, and computes the separation and the
/// velocity difference by one subtraction.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct Record([f64; 4]);

/// A particle's concentration c_s and its id and kind side by side: (c_s, id + 2^32 kind), so that
/// one 128-bit load reads what [`SlotLoops::pair_fields`] needs of the particle besides its
/// record.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
struct Traits {
    c_s: f64,
    id_and_kind: u64,
}

/// Writes the [`Record`]s and [`Traits`] of the slots that widening the worker's window from
/// `before` to `widened` (its hull with a block's window) added, so that each slot of the
/// window is written once per pass (the windows of a worker's blocks overlap and move one way
/// through the slots, so the hull holds few slots that no block touches).
fn record_window(
    (records, traits): (&mut [Record], &mut [Traits]),
    (before, widened): (Range<usize>, Range<usize>),
    p: SlotReads,
) {
    let fresh = if before.is_empty() {
        [widened.clone(), 0..0]
    } else {
        [widened.start..before.start, before.end..widened.end]
    };
    let (vx, vy) = p.vel;
    for part in fresh {
        for s in part {
            // SAFETY: the window holds slots of the particles, which no thread writes during
            // the pass.
            unsafe {
                records[s] = Record([p.x.read(s), p.y.read(s), vx.read(s), vy.read(s)]);
                let id_and_kind = u64::from(p.id[s]) | (p.kind[s] as u64) << 32;
                traits[s] = Traits { c_s: p.c_s.read(s), id_and_kind };
            }
        }
    }
}

/// The slot loops one pair at a time (the compiler vectorises what it can): those of the
/// portable and the AVX2 pass.
struct ScalarLoops;

impl SlotLoops for ScalarLoops {
    const READS_RECORDS: bool = false;

    #[inline(always)]
    fn within_cutoff(batch: &mut Batch, entries: [&[u32]; 2], p: SlotReads, domain: &Domain, mark: bool) -> usize {
        let positions = (p.x, p.y);
        let m = match (domain.periodic_y, mark) {
            (true, true) => gather_within_cutoff::<true, true>(batch, entries, positions, domain),
            (true, false) => gather_within_cutoff::<true, false>(batch, entries, positions, domain),
            (false, true) => gather_within_cutoff::<false, true>(batch, entries, positions, domain),
            (false, false) => gather_within_cutoff::<false, false>(batch, entries, positions, domain),
        };
        let (vx, vy) = p.vel;
        let (a, b, dvx, dvy) = (&batch.a[..m], &batch.b[..m], &mut batch.dvx[..m], &mut batch.dvy[..m]);
        for k in 0..m {
            let (a, b) = (a[k] as usize, b[k] as usize);
            // SAFETY: the slots come from a list built for these particles (`pair_pass` checks
            // the count), in the worker's window, which no thread writes during the pass.
            unsafe {
                dvx[k] = vx.read(a) - vx.read(b);
                dvy[k] = vy.read(a) - vy.read(b);
            }
        }
        m
    }

    #[inline(always)]
    fn pair_fields(
        ((a, b), across_x): ((&[u32], &[u32]), &[u32]),
        p: SlotReads,
        (t, rule): FieldRules,
        PairFields { lo, hi, pair_kinds, force, strength, exchange, c_a, c_b }: PairFields,
    ) {
        let (id, kind) = (p.id, p.kind);
        let m = a.len();
        assert!(b.len() == m && lo.len() >= m && hi.len() >= m);
        assert!(pair_kinds.len() >= m && force.len() >= m && strength.len() >= m && kind.len() == id.len());
        // Several short loops rather than one: each keeps its few arrays in registers.
        for k in 0..m {
            let (a, b) = (a[k] as usize, b[k] as usize);
            debug_assert!(a < id.len() && b < id.len());
            // SAFETY: every slot of the batch comes from a list built for these particles
            // (`pair_pass` checks the count).
            unsafe {
                lo[k] = *id.get_unchecked(a);
                hi[k] = *id.get_unchecked(b);
            }
        }
        for k in 0..m {
            let (a, b) = (a[k] as usize, b[k] as usize);
            // SAFETY: as above.
            let q = unsafe { *kind.get_unchecked(a) as usize * ParticleKind::COUNT + *kind.get_unchecked(b) as usize };
            pair_kinds[k] = q as u8;
            force[k] = t.force[q];
            strength[k] = t.a[q];
        }
        if let Some((exchange_of, pairs_across_x)) = rule {
            let exchange_of = |q: u8| exchange_of[q as usize];
            let (pairs, pair_kinds, out) = (((a, b), across_x), &pair_kinds[..m], (exchange, c_a, c_b));
            if pairs_across_x {
                gather_concentrations::<true>(pairs, pair_kinds, p.c_s, exchange_of, out);
            } else {
                gather_concentrations::<false>(pairs, pair_kinds, p.c_s, exchange_of, out);
            }
        }
    }
}

/// The slot loops in AVX-512 vectors of 8 pairs, with compress for the filter; they read the
/// particles' [`Record`]s and [`Traits`], one load each per particle of a pair. Only
/// [`run_worker_avx512`] uses them, once the CPU's support is checked.
#[cfg(target_arch = "x86_64")]
struct Avx512Loops;

#[cfg(target_arch = "x86_64")]
impl SlotLoops for Avx512Loops {
    const READS_RECORDS: bool = true;

    #[inline(always)]
    fn within_cutoff(batch: &mut Batch, entries: [&[u32]; 2], p: SlotReads, domain: &Domain, mark: bool) -> usize {
        // SAFETY: used only in `run_worker_avx512`, on a CPU with AVX-512; every entry is a slot
        // of the particles (`pair_pass` checks the list's count) whose record the worker wrote
        // for this pass (`record_window`).
        unsafe { within_cutoff_avx512(batch, entries, p.records, domain, mark) }
    }

    #[inline(always)]
    fn pair_fields(pairs: ((&[u32], &[u32]), &[u32]), p: SlotReads, rules: FieldRules, out: PairFields) {
        // SAFETY: used only in `run_worker_avx512`, on a CPU with AVX-512; the slots come from a
        // list built for these particles (`pair_pass` checks the count), whose traits the worker
        // wrote for this pass (`record_window`).
        unsafe { pair_fields_avx512(pairs, p.traits, rules, out) }
    }
}

/// [`SlotLoops::pair_fields`] in AVX-512 vectors of 8 pairs: the [`Traits`] of both particles
/// read by one 128-bit load each and transposed into vectors of c_s, ids and kinds; the force and
/// exchange rules of the pair's kinds read from bit masks and the strength from the table in two
/// vectors, and the filter's marks of the pairs across x, as [`gather_concentrations`] reads them.
///
/// # Safety
/// The CPU must support AVX-512F, DQ, VL and BW; every slot is below `traits.len()`, and no thread
/// writes the traits during the call.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw")]
#[inline]
unsafe fn pair_fields_avx512(
    ((a, b), across_x): ((&[u32], &[u32]), &[u32]),
    traits: &[Traits],
    (t, rule): FieldRules,
    PairFields { lo, hi, pair_kinds, force, strength, exchange, c_a, c_b }: PairFields,
) {
    use crate::engine::simd::for_each_slot_vector;
    use std::arch::x86_64::*;
    let m = a.len();
    let whole = m.next_multiple_of(8);
    assert!(b.len() == m && across_x.len() == m && lo.len() >= whole && hi.len() >= whole);
    assert!(pair_kinds.len() >= whole && force.len() >= whole && strength.len() >= whole);
    assert!(exchange.len() >= whole && c_a.len() >= whole && c_b.len() >= whole && !traits.is_empty());
    // Bit q: whether a pair of kinds q exerts a force, and whether it exchanges; the strengths of
    // the 9 pairs of kinds in the first of 16 lanes of two vectors.
    let one = _mm256_set1_epi32(1);
    let force_rule = _mm256_set1_epi32(bit_mask(&t.force) as i32);
    let exchange_rule = _mm256_set1_epi32(rule.map_or(0, |(exchange_of, _)| bit_mask(exchange_of)) as i32);
    const { assert!(PAIRS_OF_KINDS <= 16) };
    let mut strengths = [0.0; 16];
    strengths[..PAIRS_OF_KINDS].copy_from_slice(&t.a);
    // SAFETY: the loads read the 16 entries of `strengths`.
    let (strengths_low, strengths_high) =
        unsafe { (_mm512_loadu_pd(strengths.as_ptr()), _mm512_loadu_pd(strengths.as_ptr().add(8))) };
    // Of two vectors of (c_s, id and kind) pairs, the lanes of c_s and those of id and kind.
    let (evens, odds) = (_mm512_set_epi64(14, 12, 10, 8, 6, 4, 2, 0), _mm512_set_epi64(15, 13, 11, 9, 7, 5, 3, 1));
    let base = traits.as_ptr() as *const f64;
    for_each_slot_vector(a, b, |k, lanes, sa, sb| {
        // SAFETY (this block): the loads read the traits of slots loaded, below `traits.len()`
        // (the caller's promise), or of slot 0 past the end, aligned to 16 bytes, and the marks
        // of entries k..m; the stores write entries k..k + 8 <= `whole`, inside the outputs by
        // the assertions.
        unsafe {
            // The c_s and the id and kind of the 8 particles at `slots`.
            let read = |slots: __m256i| {
                let s = slots_of(slots);
                let at = |l: usize| _mm_load_pd(base.add(2 * s[l] as usize));
                let quad = |l: usize| _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(at(l)), at(l + 1));
                let low = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(quad(0)), quad(2));
                let high = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(quad(4)), quad(6));
                let c = _mm512_permutex2var_pd(low, evens, high);
                let tagged = _mm512_permutex2var_epi64(_mm512_castpd_si512(low), odds, _mm512_castpd_si512(high));
                (c, _mm512_cvtepi64_epi32(tagged), _mm512_cvtepi64_epi32(_mm512_srli_epi64::<32>(tagged)))
            };
            let ((c_sa, id_a, kind_a), (c_sb, id_b, kind_b)) = (read(sa), read(sb));
            _mm256_storeu_si256(lo.as_mut_ptr().add(k) as *mut __m256i, id_a);
            _mm256_storeu_si256(hi.as_mut_ptr().add(k) as *mut __m256i, id_b);
            // 3 kind_a + kind_b (ParticleKind::COUNT = 3), below 16.
            const { assert!(ParticleKind::COUNT == 3) };
            let q = _mm256_add_epi32(_mm256_add_epi32(kind_a, _mm256_add_epi32(kind_a, kind_a)), kind_b);
            _mm_storel_epi64(pair_kinds.as_mut_ptr().add(k) as *mut __m128i, _mm256_cvtepi32_epi8(q));
            // 0 or 1 per lane, the bytes of `bool`.
            let forces = _mm256_and_si256(_mm256_srlv_epi32(force_rule, q), one);
            _mm_storel_epi64(force.as_mut_ptr().add(k) as *mut __m128i, _mm256_cvtepi32_epi8(forces));
            let s = _mm512_permutex2var_pd(strengths_low, _mm512_cvtepu32_epi64(q), strengths_high);
            _mm512_storeu_pd(strength.as_mut_ptr().add(k), s);
            let Some((_, pairs_across_x)) = rule else { return };
            let allowed = _mm256_and_si256(_mm256_srlv_epi32(exchange_rule, q), one);
            let mut exchanges = _mm256_mask_test_epi32_mask(lanes, allowed, allowed);
            if !pairs_across_x {
                let moved = _mm256_maskz_loadu_epi32(lanes, across_x.as_ptr().add(k) as *const i32);
                exchanges = _mm256_mask_testn_epi32_mask(exchanges, moved, moved);
            }
            _mm512_storeu_pd(c_a.as_mut_ptr().add(k), _mm512_maskz_mov_pd(exchanges, c_sa));
            _mm512_storeu_pd(c_b.as_mut_ptr().add(k), _mm512_maskz_mov_pd(exchanges, c_sb));
            let flags = _mm256_cvtepi32_epi8(_mm256_maskz_mov_epi32(exchanges, one));
            _mm_storel_epi64(exchange.as_mut_ptr().add(k) as *mut __m128i, flags);
        }
    });
}

/// [`gather_within_cutoff`] in AVX-512 vectors of 8 listed pairs, with the same arithmetic (so
/// the same pairs, in the same order, with the same separations), and the velocity differences
/// of [`ScalarLoops::within_cutoff`]: the two [`Record`]s of each pair are read by one 256-bit
/// load each and subtracted (the 8 pairs' records two to a vector), the differences transposed
/// into vectors of x, y, v~x and v~y, and the pairs within r_c compressed to the front of vectors
/// that are stored whole at the count.
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512VL; every entry must be a slot of `records`, which no
/// thread writes during the call.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
#[inline]
unsafe fn within_cutoff_avx512(
    batch: &mut Batch,
    entries: [&[u32]; 2],
    records: &[Record],
    domain: &Domain,
    mark_across_x: bool,
) -> usize {
    use crate::engine::simd::{for_each_slot_vector, image_avx512};
    use std::arch::x86_64::*;
    let [first, second] = entries;
    let len = first.len();
    // Whole vectors stored at the count n <= k stay inside the block (k < len <= BLOCK, both
    // multiples of 8).
    const { assert!(BLOCK.is_multiple_of(8)) };
    assert!(len <= BLOCK && second.len() == len && batch.a.len() >= BLOCK && batch.b.len() >= BLOCK);
    assert!(batch.dx.len() >= BLOCK && batch.dy.len() >= BLOCK);
    assert!(
        batch.dvx.len() >= BLOCK && batch.dvy.len() >= BLOCK && batch.across_x.len() >= BLOCK && !records.is_empty()
    );
    let (lx, half_x, neg_half_x) =
        (_mm512_set1_pd(domain.lx), _mm512_set1_pd(0.5 * domain.lx), _mm512_set1_pd(-0.5 * domain.lx));
    let (ly, half_y, neg_half_y) =
        (_mm512_set1_pd(domain.ly), _mm512_set1_pd(0.5 * domain.ly), _mm512_set1_pd(-0.5 * domain.ly));
    let one = _mm512_set1_pd(1.0);
    // Of two vectors [x0 x1 v0 v1 | x4 x5 v4 v5] and [x2 x3 v2 v3 | x6 x7 v6 v7], the lanes
    // x0..x7 and v0..v7.
    let (firsts, seconds) = (_mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0), _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2));
    let base = records.as_ptr() as *const f64;
    let mut n = 0;
    for_each_slot_vector(first, second, |_, lanes, a, b| {
        // SAFETY (this block): the loads read the records of slots of `records` (the caller's
        // promise; 0 past the end), aligned to 32 bytes; the stores write 8 entries from n <= k,
        // inside the batch by the assertions above.
        unsafe {
            let (sa, sb) = (slots_of(a), slots_of(b));
            let record = |s: &[u32; 8], l: usize| _mm256_load_pd(base.add(4 * s[l] as usize));
            let both = |s: &[u32; 8], l: usize| {
                _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(record(s, l)), record(s, l + 4))
            };
            // Row l: record a minus record b of lanes l and l + 4, (x, y, v~x, v~y) each.
            let row = |l: usize| _mm512_sub_pd(both(&sa, l), both(&sb, l));
            let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
            let (xs_01, ys_01) = (_mm512_unpacklo_pd(r0, r1), _mm512_unpackhi_pd(r0, r1));
            let (xs_23, ys_23) = (_mm512_unpacklo_pd(r2, r3), _mm512_unpackhi_pd(r2, r3));
            let raw_dx = _mm512_permutex2var_pd(xs_01, firsts, xs_23);
            let dx = image_avx512(raw_dx, lx, half_x, neg_half_x);
            let raw_dy = _mm512_permutex2var_pd(ys_01, firsts, ys_23);
            let dy = if domain.periodic_y { image_avx512(raw_dy, ly, half_y, neg_half_y) } else { raw_dy };
            let dvx = _mm512_permutex2var_pd(xs_01, seconds, xs_23);
            let dvy = _mm512_permutex2var_pd(ys_01, seconds, ys_23);
            let r2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let keep = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, r2, one);
            _mm256_storeu_si256(batch.a.as_mut_ptr().add(n) as *mut __m256i, _mm256_maskz_compress_epi32(keep, a));
            _mm256_storeu_si256(batch.b.as_mut_ptr().add(n) as *mut __m256i, _mm256_maskz_compress_epi32(keep, b));
            _mm512_storeu_pd(batch.dx.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dx));
            _mm512_storeu_pd(batch.dy.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dy));
            _mm512_storeu_pd(batch.dvx.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dvx));
            _mm512_storeu_pd(batch.dvy.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dvy));
            if mark_across_x {
                let moved = _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(dx, raw_dx);
                let marks = _mm256_maskz_compress_epi32(keep, _mm256_maskz_mov_epi32(moved, _mm256_set1_epi32(1)));
                _mm256_storeu_si256(batch.across_x.as_mut_ptr().add(n) as *mut __m256i, marks);
            }
            n += keep.count_ones() as usize;
        }
    });
    n
}

/// The 8 slots of a vector, to index with one by one.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
#[inline]
fn slots_of(slots: std::arch::x86_64::__m256i) -> [u32; 8] {
    use std::arch::x86_64::*;
    let mut s = [0u32; 8];
    // SAFETY: the store writes the 8 entries of `s`.
    unsafe { _mm256_storeu_si256(s.as_mut_ptr() as *mut __m256i, slots) };
    s
}

/// The blocks of the list that two workers share out: those of two adjacent segments (one, for
/// a worker without a partner), in cell order. The first worker takes blocks from the front,
/// the second from the back, in claims that shrink as the blocks left do ([`FromBothEnds`]),
/// until they meet. So a thread whose core runs faster takes more of the pairs, and each
/// worker's blocks stay contiguous in cell order, which keeps its window of slots narrow. Which
/// worker evaluates a pair does not change a bit: the sums are exact.
#[derive(Clone, Copy)]
struct Duo<'a> {
    /// The first worker's segment, then the second's (if any).
    segments: &'a [Segment],
    /// Claims made so far by either worker (may run past the last).
    taken: &'a AtomicUsize,
}

impl<'a> Duo<'a> {
    /// The duo of worker `k` among the workers of `segments` (one per segment): workers 2m
    /// and 2m + 1 share the blocks of segments 2m and 2m + 1.
    fn of(k: usize, segments: &'a [Segment], counts: &'a [CachePadded<DuoCounts>]) -> Duo<'a> {
        let first = k / 2 * 2;
        Duo { segments: &segments[first..(first + 2).min(segments.len())], taken: &counts[k / 2].blocks }
    }

    fn block_count(&self) -> usize {
        self.segments.iter().map(Segment::block_count).sum()
    }

    /// Block `b` of the duo: its segment and the block's index there.
    fn block(&self, b: usize) -> (&'a Segment, usize) {
        let in_first = self.segments[0].block_count();
        if b < in_first { (&self.segments[0], b) } else { (&self.segments[1], b - in_first) }
    }

    /// The smallest range of slots that the pairs of `blocks` touch.
    fn window(&self, blocks: Range<usize>) -> Range<usize> {
        blocks.map(|b| self.block(b)).fold(0..0, |w, (segment, b)| hull(&w, &segment.block_window(b)))
    }

    /// The slots that any block of the duo may touch: what a worker of the duo may write,
    /// before the blocks are shared out.
    fn reach(&self) -> Range<usize> {
        self.segments.iter().fold(0..0, |w, segment| hull(&w, &segment.window()))
    }
}

/// What a worker's thread knows once its pass is done, when every block of its duo is taken.
#[derive(Clone, Debug, Default)]
struct Meet {
    /// The other worker of the duo, if any, and its window (that worker may still be at work).
    partner: Option<(usize, Range<usize>)>,
}

/// What the two workers of a duo count in one pass, in one cache line: their claims of blocks
/// ([`Duo`]) and of slots to finish, and where the latter met (in units of [`FINISH_UNIT`]
/// slots, stored by both threads, read once the phase is over).
#[derive(Default)]
struct DuoCounts {
    blocks: AtomicUsize,
    slots: AtomicUsize,
    met: AtomicUsize,
}

/// A worker's side of its duo.
#[derive(Clone, Copy)]
struct Share<'a> {
    duo: Duo<'a>,
    /// Whether the worker takes the blocks from the back (the second of the duo).
    from_back: bool,
}

impl<'a> Share<'a> {
    /// The worker's claims of its duo's blocks ([`FromBothEnds`], down to one block, so that
    /// the workers meet within a block of each other); each claim's blocks are read forward (a
    /// worker that stepped back block by block through memory would defeat the prefetchers).
    fn claims(&self) -> FromBothEnds<'a> {
        FromBothEnds::new(self.duo.taken, self.duo.block_count(), 1, self.from_back)
    }

    /// The other worker's blocks, once every block is taken and the first worker took `front`.
    fn partners_blocks(&self, front: usize) -> Range<usize> {
        if self.from_back { 0..front } else { front..self.duo.block_count() }
    }
}

/// What one worker evaluates: its share of the blocks of its duo's segments of the pair list
/// over the particles.
#[derive(Clone, Copy)]
struct Job<'a> {
    share: Share<'a>,
    domain: &'a Domain,
    p: SharedParticles<'a>,
    /// Velocities for the dissipative force (the integrator's predicted ones) [r_c / time].
    vel: Velocities<'a>,
    s: &'a PassSettings<'a>,
}

/// The predicted velocities (x, y) as the threads of the pass share them [r_c / time].
type Velocities<'a> = (SharedSlice<'a, f64>, SharedSlice<'a, f64>);

/// One worker's share of the pair pass: the blocks it claims of its duo's segments, one by one;
/// the pairs of a block within r_c are gathered first, then evaluated `LANES` at a time.
/// Returns where the two workers of the duo met: the blocks the first one took.
#[inline(always)]
fn run_worker<L: SlotLoops>(worker: &mut Worker, job: Job) -> usize {
    let Job { share, domain, p, vel, s } = job;
    let Worker { sums, batch, records, traits } = worker;
    let substrate = s.exchange.is_some();
    sums.reset(p.len(), substrate);
    if L::READS_RECORDS {
        records.resize(p.len(), Record::default());
        traits.resize(p.len(), Traits::default());
    }
    let (id, kind) = (&p.id[..p.len()], &p.kind[..p.len()]);
    let arrays = SlotReads { id, kind, x: p.x, y: p.y, vel, c_s: p.c_s, records: &[], traits: &[] };
    let table = LaneTable::new(s);
    let mark_across_x = substrate && !s.exchange_across_x;
    let mut claims = share.claims();
    for blocks in claims.by_ref() {
        for b in blocks {
            let (segment, b) = share.duo.block(b);
            // The records of the slots the window gains (the window starts empty each pass).
            let before = sums.window.clone();
            sums.widen(segment.block_window(b), substrate);
            if L::READS_RECORDS {
                record_window((records, traits), (before, sums.window.clone()), arrays);
            }
            let reads = SlotReads { records, traits, ..arrays };
            batch.len = L::within_cutoff(batch, segment.entries(segment.block(b)), reads, domain, mark_across_x);
            gather_pairs::<L>(batch, reads, s, &table);
            for first in (0..batch.len).step_by(LANES) {
                evaluate_lanes(batch, first, s, &table);
            }
            scatter_sums(sums, batch, substrate);
        }
    }
    claims.meeting_point()
}

/// [`run_worker`] compiled for AVX2, so that the lanes of the noise evaluate in 256-bit
/// registers. The arithmetic is the same IEEE arithmetic (Rust never fuses multiply-adds), so
/// the results are bit-identical to the portable build.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_worker_avx2(worker: &mut Worker, job: Job) -> usize {
    run_worker::<ScalarLoops>(worker, job)
}

/// [`run_worker`] compiled for AVX-512: the lanes of the noise and the kernels in 512-bit
/// registers (the noise's u32 -> f64 conversion one instruction, where AVX2 emulates it), and
/// the loops that read the particles at the pairs' slots in vectors ([`Avx512Loops`]). The same
/// bits as the portable build.
///
/// # Safety
/// The CPU must support AVX-512 F, DQ, VL and BW ([`Instructions::Avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
unsafe fn run_worker_avx512(worker: &mut Worker, job: Job) -> usize {
    run_worker::<Avx512Loops>(worker, job)
}

/// [`run_worker`] in the instruction set `settings.instructions`.
fn run_worker_dispatch(worker: &mut Worker, job: Job) -> usize {
    match job.s.instructions {
        Instructions::Portable => run_worker::<ScalarLoops>(worker, job),
        #[cfg(target_arch = "x86_64")]
        Instructions::Avx2 => {
            assert!(Instructions::available().contains(&Instructions::Avx2), "the CPU lacks AVX2");
            // SAFETY: AVX2 support was just checked.
            unsafe { run_worker_avx2(worker, job) }
        }
        #[cfg(target_arch = "x86_64")]
        Instructions::Avx512 => {
            assert!(Instructions::available().contains(&Instructions::Avx512), "the CPU lacks AVX-512");
            // SAFETY: AVX-512 support was just checked.
            unsafe { run_worker_avx512(worker, job) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        _ => run_worker::<ScalarLoops>(worker, job),
    }
}

/// Runs the pair pass over the pairs of `list` (which must be up to date for the current
/// positions, see [`PairList::update`]): writes the pair force plus the body force of
/// `settings` into `p.fx`, `p.fy` [energy / r_c] (or, without [`PassSettings::store_forces`],
/// into a buffer of each piece that `finish` sees as the piece's forces) (velocities for the
/// dissipative force are `vel`, the predicted velocities of the integrator [r_c / time]) and,
/// when substrate is exchanged, the exchange rate into `rate` [1 / time]. One worker per segment
/// of the list, in parallel; workers 2m and 2m + 1 share out the blocks of their two segments as
/// they go ([`Duo`]). Then, per chunk of particles in parallel and piece by piece, the
/// sums and `finish` on the piece, its predicted velocities and its exchange rates (the
/// integrator's second half in a time step, with substrate the step's reactions, possibly the
/// first half of the next step; nothing otherwise), whose results are combined
/// with `combine` in slot order from `R::default()`: exact combinations give results independent
/// of the thread count.
///
/// When the workers and chunks run together on a team ([`runs_together`]), each thread goes on
/// from its worker to its chunk in the same phase, and the two threads of a duo share out the
/// slots of their two chunks as they go ([`FromBothEnds`], claims of at least 2 [`FINISH_UNIT`]
/// from either end of the duo's span): first slots that no other worker's window holds (no
/// other thread reads them or adds to them), then, once those workers have handed over their
/// sums ([`Handoff`]), the rest. So a faster thread takes more pairs and more particles, and a
/// step has one parallel phase fewer. Otherwise the workers run in one phase and the chunks
/// (`len` slots each) in the next.
#[allow(clippy::too_many_arguments)]
pub fn pair_pass<R: Send + Default>(
    list: &PairList,
    domain: &Domain,
    p: &mut Particles,
    vel: (&mut [f64], &mut [f64]),
    settings: &PassSettings,
    rate: &mut [f64],
    work: &mut Workspace,
    finish: impl Fn(&mut Chunk, (&mut [f64], &mut [f64]), &[f64]) -> R + Sync,
    combine: impl Fn(R, R) -> R + Sync,
) -> R {
    let n = p.len();
    assert_eq!(list.particle_count(), n, "the pair list was built for other particles");
    assert_eq!(rate.len(), n, "one exchange rate per particle");
    assert!(vel.0.len() == n && vel.1.len() == n, "one predicted velocity per particle");
    let substrate = settings.exchange.is_some();
    let segments = list.segments();
    let Workspace { workers, total, forces } = work;
    workers.resize_with(segments.len(), Worker::default);
    assert!(workers.len() <= MAX_THREADS, "at most one worker per thread of a team");
    let len = chunk_len(n);
    let chunks = n.div_ceil(len);
    // What the two workers (threads) of each duo count ([`DuoCounts`]).
    let counts: ArrayVec<CachePadded<DuoCounts>, { MAX_THREADS.div_ceil(2) }> =
        (0..segments.len().max(chunks).div_ceil(2)).map(|_| CachePadded::default()).collect();
    // On a team where the workers and chunks are one per thread, the two threads of each duo
    // share out the slots of its two chunks as they finish them: claims of `FINISH_UNIT` slots
    // (at least two) from either end of the duo's span ([`FromBothEnds`]).
    let split = runs_together(segments.len().max(chunks)) && chunks == segments.len();
    // The slots that chunk k finishes, from the start of the duo's span to the meeting point or
    // from there to its end (or its own `len` slots without a split), and whether it claims
    // them from the back.
    let span_of = |k: usize| {
        let fixed = |k: usize| (k * len).min(n)..((k + 1) * len).min(n);
        if !split {
            return (fixed(k), false);
        }
        let first = k / 2 * 2;
        let partner = (first + 1 < chunks).then_some(first + 1);
        (fixed(first).start..fixed(partner.unwrap_or(first)).end, partner == Some(k))
    };
    // Once the chunks are done: the slots chunk k finished.
    let finished = |k: usize| {
        let (span, from_back) = span_of(k);
        if !split {
            return span;
        }
        let at = (span.start + counts[k / 2].met.load(Ordering::Relaxed) * FINISH_UNIT).min(span.end);
        if from_back { at..span.end } else { span.start..at }
    };
    total.resize(chunks * 2 * PIECE, 0);
    forces.resize(chunks * 2 * PIECE, 0.0);
    let p = SharedParticles::new(p);
    let vel = (SharedSlice::new(vel.0), SharedSlice::new(vel.1));
    let rate = SharedSlice::new(rate);
    // Worker k hands its sums over to the chunks once its pass is done.
    // (Each in its own cache line: the worker writes it once, the others poll it.)
    let handed: ArrayVec<CachePadded<Handoff<SharedSums>>, MAX_THREADS> =
        (0..workers.len()).map(|_| CachePadded::default()).collect();
    let handoffs = &handed[..];
    let share = |k: usize| Share { duo: Duo::of(k, segments, &counts), from_back: k % 2 == 1 };
    // Worker k's pass; then, since every block of its duo is taken, how they were shared out.
    let pass = |k: usize, worker| -> Meet {
        // Not `worker: &mut Worker` above, which would make the closure accept references of any
        // lifetime, too short to hand over.
        let worker: &mut Worker = worker;
        let promise = handoffs[k].promise();
        let share = share(k);
        let front = run_worker_dispatch(worker, Job { share, domain, p, vel, s: settings });
        promise.keep(SharedSums::of(&mut worker.sums));
        let partner = k ^ 1;
        Meet { partner: (partner < handoffs.len()).then(|| (partner, share.duo.window(share.partners_blocks(front)))) }
    };
    // The sums of chunk k's slots added up, plus the body force, then `finish` on each piece
    // while its forces are in this core's cache, the results combined in slot order (with
    // `split`, the slots of a duo's span are shared out as the two threads go). Thread k sets
    // the sums of worker k (its own, in its cache) back to 0 over the slots it finishes, so that
    // the next pass need not clear them again.
    // `meet`: what this thread knows of the pass: `None` once every pass is done, else what its
    // own worker's pass found (see `pass`; nothing for a thread without a worker).
    let add_up = |k: usize, (total, forces): (&mut [i64], &mut [f64]), meet: Option<Meet>| -> R {
        // The slots worker j may have written: its window where known, else every slot its duo
        // may touch.
        let reach = |j: usize| match &meet {
            None => {
                let window = handoffs[j].wait().window;
                window.0..window.1
            }
            Some(Meet { partner: Some((partner, window)) }) if *partner == j => window.clone(),
            Some(_) => share(j).duo.reach(),
        };
        let mut sums = [None; MAX_THREADS];
        let own = handoffs.get(k).map(|h| h.wait());
        sums[k] = own;
        let mut part = |slots: Range<usize>, sums: &[Option<SharedSums>]| {
            let mut result = R::default();
            for start in slots.clone().step_by(PIECE) {
                let piece = start..(start + PIECE).min(slots.end);
                // SAFETY: the slots of this claim are updated by this thread alone, and those of
                // other workers' windows only once those workers are done (below).
                let (mut c, rate, vx, vy) = unsafe {
                    (
                        p.chunk(piece.clone()),
                        rate.slots_mut(piece.clone()),
                        vel.0.slots_mut(piece.clone()),
                        vel.1.slots_mut(piece.clone()),
                    )
                };
                if !settings.store_forces {
                    let (buffer_x, buffer_y) = forces.split_at_mut(PIECE);
                    (c.fx, c.fy) = (&mut buffer_x[..piece.len()], &mut buffer_y[..piece.len()]);
                }
                let force_sums = &mut total[..2 * piece.len()];
                total_of(force_sums, &piece, sums, own, (|w| w.force, 2));
                for ((f, t), kind) in c.fx.iter_mut().zip(force_sums.chunks_exact(2)).zip(c.kind) {
                    *f = t[0] as f64 / FIXED_SCALE + settings.body_force[*kind as usize];
                }
                for (f, t) in c.fy.iter_mut().zip(force_sums.chunks_exact(2)) {
                    *f = t[1] as f64 / FIXED_SCALE;
                }
                if substrate {
                    let total = &mut total[..piece.len()];
                    total_of(total, &piece, sums, own, (|w| w.dc, 1));
                    for (r, t) in rate.iter_mut().zip(&*total) {
                        *r = *t as f64 / FIXED_SCALE;
                    }
                }
                result = combine(result, finish(&mut c, (vx, vy), rate));
            }
            result
        };
        // The claims start at the ends of the span, which no other worker's window reaches,
        // and meet where the two workers' windows overlap, by when both passes are usually done.
        let (span, from_back) = span_of(k);
        let lone = AtomicUsize::new(0);
        let counter = if split { &counts[k / 2].slots } else { &lone };
        let mut claims = FromBothEnds::new(counter, span.len().div_ceil(FINISH_UNIT), 2, from_back);
        let mut result = R::default();
        for units in claims.by_ref() {
            let slots = span.start + units.start * FINISH_UNIT..(span.start + units.end * FINISH_UNIT).min(span.end);
            // The slots of the claim in other workers' windows (one range, which may hold some
            // slots that no window holds), once those workers have handed their sums over.
            let mut shared = slots.end..slots.end;
            for j in (0..handoffs.len()).filter(|&j| j != k) {
                let within = overlap(&reach(j), &slots);
                if !within.is_empty() {
                    sums[j] = Some(handoffs[j].wait());
                    shared = if shared.is_empty() { within } else { hull(&shared, &within) };
                }
            }
            if !settings.store_forces && !shared.is_empty() {
                // A step whose next step begins in `finish` writes the positions and predicted
                // velocities there, and the other workers have just read some of them.
                // SAFETY: those workers are done, and no other thread reads these slots now.
                for values in unsafe { [p.x, p.y, vel.0, vel.1].map(|v| v.slots(shared.clone())) } {
                    claim_for_writing(values);
                }
            }
            let claimed = part(slots, &sums);
            result = if from_back { combine(claimed, result) } else { combine(result, claimed) };
        }
        if split {
            counts[k / 2].met.store(claims.meeting_point(), Ordering::Relaxed);
        }
        result
    };
    let items = handoffs.len().max(chunks);
    let buffers = total.chunks_mut(2 * PIECE).zip(forces.chunks_mut(2 * PIECE));
    let result = if runs_together(items) {
        let workers = workers.iter_mut().map(Some).chain(std::iter::repeat_with(|| None));
        let buffers = buffers.map(Some).chain(std::iter::repeat_with(|| None));
        let items = (0..items).zip(workers).zip(buffers);
        let both = |((k, worker), buffers): ((usize, Option<_>), Option<_>)| {
            let meet = worker.map(|worker| pass(k, worker)).unwrap_or_default();
            buffers.map_or_else(R::default, |b| add_up(k, b, Some(meet)))
        };
        crate::engine::team::map_reduce(items, both, R::default, &combine)
    } else {
        crate::engine::team::for_each(workers.iter_mut().enumerate(), |(k, worker)| {
            pass(k, worker);
        });
        crate::engine::team::map_reduce(buffers.enumerate(), |(k, b)| add_up(k, b, None), R::default, &combine)
    };
    drop(handed);
    // What the chunks set back to 0: worker k's sums over the slots chunk k finished.
    for (k, w) in workers.iter_mut().enumerate().take(chunks) {
        w.sums.cleared(finished(k), substrate);
    }
    result
}

/// The sum over the workers' `sums` of their fixed-point sums `pick` for `slots` into `total`
/// (`width` entries per slot, as `pick` holds them): each worker's window is added where it
/// overlaps (plain loops over slices, which the compiler vectorises). Then the sums of `own` over
/// `slots` are set to 0.
fn total_of<'a>(
    total: &mut [i64],
    slots: &Range<usize>,
    sums: &[Option<SharedSums<'a>>],
    own: Option<SharedSums<'a>>,
    (pick, width): (fn(&SharedSums<'a>) -> SharedSlice<'a, i64>, usize),
) {
    assert_eq!(total.len(), width * slots.len(), "room for the sums of the slots");
    let entries = |r: Range<usize>| width * r.start..width * r.end;
    total.fill(0);
    for w in sums.iter().flatten() {
        let within = w.within(slots);
        if within.is_empty() {
            continue;
        }
        let at = width * (within.start - slots.start);
        // SAFETY: the workers are done, and only the thread of `own` writes these sums, over
        // the slots it finishes, after reading them (below); threads finish disjoint slots.
        let part = unsafe { pick(w).slots(entries(within)) };
        for (t, s) in total[at..at + part.len()].iter_mut().zip(part) {
            *t += s;
        }
    }
    if let Some(w) = own {
        // SAFETY: this thread alone finishes these slots, and the sums of `own` are written by
        // this thread only.
        unsafe { pick(&w).slots_mut(entries(w.within(slots))) }.fill(0);
    }
}

/// What the all-pairs reference gives per particle (slot order): the pair forces (DPD plus bonds)
/// [energy / r_c], the bond forces alone, and the substrate exchange rates [1 / time].
#[derive(Clone, Debug, PartialEq)]
pub struct BruteForce {
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    pub bond_fx: Vec<f64>,
    pub bond_fy: Vec<f64>,
    pub rate: Vec<f64>,
}

/// Pair forces, bond forces and exchange rates by brute force over all pairs, in plain floating
/// point, with the same kernels and random numbers as [`pair_pass`] (no body force): the reference
/// that the `neighbours` validation case and the tests compare the cell-list pass against. O(N^2).
pub fn brute_force_pair_terms(
    domain: &Domain,
    p: &Particles,
    vel: (&[f64], &[f64]),
    settings: &PassSettings,
) -> BruteForce {
    let n = p.len();
    let zeros = || vec![0.0; n];
    let mut out = BruteForce { fx: zeros(), fy: zeros(), bond_fx: zeros(), bond_fy: zeros(), rate: zeros() };
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let raw_dx = p.x[i] - p.x[j];
            let dx = domain.image_x(raw_dx);
            let dy = domain.image_y(p.y[i] - p.y[j]);
            let r = (dx * dx + dy * dy).sqrt();
            if r >= 1.0 {
                continue;
            }
            let words = pair_words(settings.seed, settings.stream, settings.step, p.id[i], p.id[j]);
            let (ki, kj) = (p.kind[i], p.kind[j]);
            if settings.table.active(ki, kj) {
                let (ex, ey) = (dx / r, dy / r);
                let e_dot_v = ex * (vel.0[i] - vel.0[j]) + ey * (vel.1[i] - vel.1[j]);
                let xi = unit_variance(words[WORD_FORCE]);
                let mut f = dpd_pair(r, e_dot_v, settings.table.coefficients(ki, kj), xi, settings.inv_sqrt_dt);
                if let Some(bond) = settings.table.bond(ki, kj) {
                    let b = bond_force(r, bond);
                    f.conservative += b;
                    out.bond_fx[i] += b * ex;
                    out.bond_fy[i] += b * ey;
                }
                out.fx[i] += f.total() * ex;
                out.fy[i] += f.total() * ey;
            }
            let across_x = dx != raw_dx;
            let exchanges = carries_substrate(ki) && carries_substrate(kj) && (settings.exchange_across_x || !across_x);
            if let (Some(e), true) = (&settings.exchange, exchanges) {
                // The kernel gives the rate into the particle of the smaller id.
                let xi = unit_variance(words[WORD_SUBSTRATE]);
                let (lo, hi) = if p.id[i] < p.id[j] { (i, j) } else { (j, i) };
                let into_lo = exchange_pair(r, p.c_s[lo], p.c_s[hi], e, xi, settings.inv_sqrt_dt);
                out.rate[i] += if i == lo { into_lo } else { -into_lo };
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use std::time::Duration;

    /// The pair list of random points at density 4 in a periodic box `lx` x `ly`, built on two
    /// threads (two segments).
    fn list_of_two_segments(lx: f64, ly: f64) -> PairList {
        let domain = Domain { lx, y0: 0.0, ly, periodic_y: true };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = (4.0 * lx * ly) as usize;
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * ly).collect();
        let id: Vec<u32> = (0..n as u32).collect();
        let kind = vec![ParticleKind::Fluid; n];
        let mut list = PairList::new(&domain, 0.3);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
        pool.install(|| list.update(&x, &y, &id, &kind, &domain));
        assert_eq!(list.segments().len(), 2, "one segment per thread");
        list
    }

    /// The two workers of a duo claim every block of both segments once: the first worker the
    /// blocks before the meeting point, the second those after it, each side computes the same
    /// meeting point and the other's blocks, and a worker slowed down takes fewer blocks. Each
    /// block's window holds the slots of its pairs, and the smallest and largest of them. In a
    /// short list and a long one.
    #[test]
    fn the_workers_of_a_duo_take_every_block_once_and_meet() {
        for (lx, ly) in [(40.0, 20.0), (160.0, 80.0)] {
            let list = list_of_two_segments(lx, ly);
            let segments = list.segments();
            for slow in [None, Some(false), Some(true)] {
                let counts: [CachePadded<DuoCounts>; 1] = Default::default();
                let duo = Duo::of(0, segments, &counts);
                assert_eq!(duo.segments.len(), 2);
                let count = duo.block_count();
                let claims = |from_back: bool| {
                    let share = Share { duo, from_back };
                    let (mut claims, mut blocks) = (share.claims(), Vec::new());
                    for group in claims.by_ref() {
                        blocks.extend(group);
                        if slow == Some(from_back) {
                            std::thread::sleep(Duration::from_millis(2));
                        }
                    }
                    (share, claims.meeting_point(), blocks)
                };
                let ((front, front_meet, front_blocks), (back, meet, mut back_blocks)) = std::thread::scope(|scope| {
                    let first = scope.spawn(|| claims(false));
                    let second = scope.spawn(|| claims(true));
                    (first.join().expect("front"), second.join().expect("back"))
                });
                back_blocks.sort_unstable();
                assert_eq!(front_meet, meet, "both sides see one meeting point");
                assert_eq!(front_blocks, (0..meet).collect::<Vec<_>>());
                assert_eq!(back_blocks, (meet..count).collect::<Vec<_>>());
                assert_eq!(front.partners_blocks(meet), meet..count);
                assert_eq!(back.partners_blocks(meet), 0..meet);
                match slow {
                    Some(false) => assert!(meet < count / 2, "the slow first worker took {meet} of {count}"),
                    Some(true) => assert!(meet > count / 2, "the slow second worker took {} of {count}", count - meet),
                    None => {}
                }
            }
            // Block windows: tight around the slots of the block's pairs.
            let counts: [CachePadded<DuoCounts>; 1] = Default::default();
            let duo = Duo::of(1, segments, &counts);
            for b in 0..duo.block_count() {
                let (segment, k) = duo.block(b);
                let [first, second] = segment.entries(segment.block(k));
                let lo = first.iter().chain(second).min().copied().expect("a full block") as usize;
                let hi = first.iter().chain(second).max().copied().expect("a full block") as usize;
                assert_eq!(duo.window(b..b + 1), lo..hi + 1, "block {b}");
            }
            assert_eq!(duo.window(0..duo.block_count()), duo.reach());
        }
    }
}
