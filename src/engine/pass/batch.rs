//! One block of listed pairs through the pass: the filter's pairs within r_c gathered into lane
//! arrays ([`Batch`]), evaluated [`LANES`] at a time by the model into fixed point, and scattered
//! into one worker's per-slot sums ([`WorkerSums`]).

use std::ops::Range;

use super::PassSettings;
use super::loops::{PairFields, SlotLoops, SlotReads};
use super::model::{LaneResults, Lanes, PairModel};
use crate::engine::domain::R_C;
use crate::engine::domain::{Domain, min_image};
use crate::engine::fixed::to_fixed_lanes;
use crate::engine::neighbours::BLOCK;
use crate::engine::rng::{LANES, pair_words_lanes};
use crate::engine::state::{Kind, SharedSlice};

/// Entries of each lane array of a [`Batch`]: a whole block plus one partial group of lanes.
pub(super) const ROOM: usize = BLOCK + LANES;

/// The pairs within r_c of one block of the list, in canonical orientation, as lane-ready
/// arrays, with what the model needs of each pair and the fixed-point results. Entries `..len`
/// are valid; the entries up to the next multiple of `LANES` are finite placeholders whose
/// results are never summed (beyond them, stale values are never read).
///
/// The block is worked in three passes (gather, kernels, scatter) rather than `LANES` pairs at a
/// time through all three: each loop keeps only a few arrays live, and the kernels' vector loads
/// read values stored well before (a vector load from scalar stores still in flight stalls).
#[derive(Clone, Debug)]
pub(super) struct Batch {
    /// Slots of the smaller-id and the larger-id particle.
    pub a: Vec<u32>,
    pub b: Vec<u32>,
    /// x_a - x_b and y_a - y_b, minimum image [r_c].
    pub dx: Vec<f64>,
    pub dy: Vec<f64>,
    pub len: usize,
    /// Ids of the smaller-id and the larger-id particle (distinct placeholders in padding).
    pub lo: Vec<u32>,
    pub hi: Vec<u32>,
    /// v_a - v_b [r_c / time].
    pub dvx: Vec<f64>,
    pub dvy: Vec<f64>,
    /// The pair of kinds ([`super::model::kind_pair`]).
    pub kinds: Vec<u8>,
    /// 1 where the minimum image in x moved the pair, else 0: written by the filter only where
    /// the model asks for it.
    pub wrapped_x: Vec<u32>,
    /// Carried scalars of a and of b, scalar s at entries `s ROOM..(s + 1) ROOM` (written only
    /// where the model exchanges).
    pub scalars_a: Vec<f64>,
    pub scalars_b: Vec<f64>,
    /// Force on a along x and y, and the exchange rates into a (as the scalars), in fixed point.
    pub qx: Vec<i64>,
    pub qy: Vec<i64>,
    pub qc: Vec<i64>,
}

impl Default for Batch {
    fn default() -> Batch {
        let n = ROOM;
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
            kinds: vec![0; n],
            wrapped_x: vec![0; n],
            scalars_a: Vec::new(),
            scalars_b: Vec::new(),
            qx: vec![0; n],
            qy: vec![0; n],
            qc: Vec::new(),
        }
    }
}

impl Batch {
    /// Room for `scalars` carried scalars.
    pub fn hold_scalars(&mut self, scalars: usize) {
        for v in [&mut self.scalars_a, &mut self.scalars_b] {
            v.resize(scalars * ROOM, 0.0);
        }
        self.qc.resize(scalars * ROOM, 0);
    }
}

/// `LANES` consecutive elements of `v` from `first`.
#[inline(always)]
fn lanes<T: Copy>(v: &[T], first: usize) -> &[T; LANES] {
    v[first..first + LANES].try_into().expect("LANES elements")
}

/// Writes the listed pairs `entries` (slots as [`crate::engine::neighbours::Segment::entries`]
/// gives them, at most [`BLOCK`]) that lie within r_c at positions (`x`, `y`) into `batch` and
/// returns their count. Every entry is written and the count advanced only for pairs within r_c,
/// so the loop has no data-dependent branch (about 60% of the entries are kept). The arithmetic
/// is that of the cell-list traversal: difference, then minimum image. `PERIODIC_Y` must be
/// `domain.periodic_y`; with `MARK_WRAPPED`, the pairs that the image in x moved are marked in
/// `batch.wrapped_x`.
#[inline(always)]
pub(super) fn gather_within_cutoff<const PERIODIC_Y: bool, const MARK_WRAPPED: bool>(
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
    let (bdx, bdy, wrapped) = (&mut batch.dx[..BLOCK], &mut batch.dy[..BLOCK], &mut batch.wrapped_x[..BLOCK]);
    let (lx, half_x) = (domain.length[0], 0.5 * domain.length[0]);
    let (ly, half_y) = (domain.length[1], 0.5 * domain.length[1]);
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
        if MARK_WRAPPED {
            wrapped[slot] = u32::from(dx != raw_dx);
        }
        n += (r2 < R_C * R_C) as usize;
    }
    n
}

/// First pass over a block's pairs within r_c, after the filter ([`SlotLoops::within_cutoff`]):
/// gathers what else the model needs of each pair (ids, kinds, carried scalars) into `batch`,
/// and pads the last group of lanes with finite placeholders.
#[inline(always)]
pub(super) fn gather_pairs<L: SlotLoops, K: Kind, const S: usize>(
    batch: &mut Batch,
    p: SlotReads<K, S>,
    exchanges: bool,
) {
    let m = batch.len;
    let padded = m.next_multiple_of(LANES);
    let Batch { a, b, dx, dy, lo, hi, dvx, dvy, kinds, wrapped_x, scalars_a, scalars_b, .. } = batch;
    let (a, b) = (&a[..m], &b[..m]);
    let (lo, hi, kinds) = (&mut lo[..padded], &mut hi[..padded], &mut kinds[..padded]);
    let fields = PairFields { lo, hi, kinds, scalars: (&mut scalars_a[..], &mut scalars_b[..]) };
    L::pair_fields((a, b), p, exchanges, fields);
    for k in m..padded {
        (dx[k], dy[k]) = (0.5, 0.0);
        (lo[k], hi[k]) = (0, 1);
        (dvx[k], dvy[k]) = (0.0, 0.0);
        (kinds[k], wrapped_x[k]) = (0, 0);
    }
    if exchanges {
        for s in 0..S {
            scalars_a[s * ROOM + m..s * ROOM + padded].fill(0.0);
            scalars_b[s * ROOM + m..s * ROOM + padded].fill(0.0);
        }
    }
}

/// Second pass: the model's results for the `LANES` pairs of `batch` from `first`, in fixed
/// point: draws the noise, computes the distances, unit vectors and e . dv, lets the model
/// evaluate the lanes (straight-line arithmetic, which the compiler turns into SIMD), and
/// converts the force along e into components.
#[inline(always)]
pub(super) fn evaluate_lanes<const S: usize, M: PairModel<S>>(
    batch: &mut Batch,
    first: usize,
    s: &PassSettings,
    model: &M,
    exchanges: bool,
) {
    let (dx, dy) = (lanes(&batch.dx, first), lanes(&batch.dy, first));
    let (dvx, dvy) = (lanes(&batch.dvx, first), lanes(&batch.dvy, first));
    let words = pair_words_lanes(s.seed, s.stream, s.step, lanes(&batch.lo, first), lanes(&batch.hi, first));
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = (dx[l] * dx[l] + dy[l] * dy[l]).sqrt();
    }
    let (mut ex, mut ey, mut e_dot_dv) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        (ex[l], ey[l]) = (dx[l] / r[l], dy[l] / r[l]);
        e_dot_dv[l] = ex[l] * dvx[l] + ey[l] * dvy[l];
    }
    let pairs = Lanes {
        r: &r,
        e: [&ex, &ey],
        e_dot_dv: &e_dot_dv,
        kinds: lanes(&batch.kinds, first),
        wrapped_x: lanes(&batch.wrapped_x, first),
        scalars: [
            std::array::from_fn(|c| lanes(&batch.scalars_a, c * ROOM + first)),
            std::array::from_fn(|c| lanes(&batch.scalars_b, c * ROOM + first)),
        ],
        noise: [&words[0], &words[1]],
    };
    let mut out = LaneResults::<S>::default();
    model.lanes(&pairs, &mut out);
    let (mut fx, mut fy) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        fx[l] = out.force[l] * ex[l];
        fy[l] = out.force[l] * ey[l];
    }
    batch.qx[first..first + LANES].copy_from_slice(&to_fixed_lanes(&fx));
    batch.qy[first..first + LANES].copy_from_slice(&to_fixed_lanes(&fy));
    if exchanges {
        for (c, rate) in out.exchange.iter().enumerate() {
            let at = c * ROOM + first;
            batch.qc[at..at + LANES].copy_from_slice(&to_fixed_lanes(rate));
        }
    }
}

/// Third pass: adds each pair's fixed-point force and exchange rates to the smaller-id particle
/// and subtracts them from the other.
#[inline(always)]
pub(super) fn scatter_sums<const S: usize>(sums: &mut WorkerSums, batch: &Batch, exchanges: bool) {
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
    if exchanges {
        let sum = &mut sums.exchange[..S * n];
        for c in 0..S {
            let qc = &batch.qc[c * ROOM..c * ROOM + m];
            for k in 0..m {
                let (sa, sb) = (S * a[k] as usize + c, S * b[k] as usize + c);
                // SAFETY: as above, with S entries per particle.
                unsafe {
                    *sum.get_unchecked_mut(sa) += qc[k];
                    *sum.get_unchecked_mut(sb) -= qc[k];
                }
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

/// Fixed-point sums of one worker: one entry per slot (per scalar), of which only the window is
/// written. Outside `dirty` (and `dirty_exchange` for the exchange) every entry is 0, so that a
/// pass clears only what the last one left.
#[derive(Clone, Debug, Default)]
pub(super) struct WorkerSums {
    /// Slots its blocks touch in this pass.
    pub window: Range<usize>,
    /// The force sums, x and y of slot s at 2 s and 2 s + 1 (so that a pair adds to both in one
    /// 128-bit read-modify-write per particle, [`scatter_sums`]).
    pub force: Vec<i64>,
    /// The exchange sums, scalar c of slot s at S s + c.
    pub exchange: Vec<i64>,
    /// The slots that may hold sums of forces, and of exchange rates: the window of the last
    /// pass (that exchanged) less the slots the adding-up set back to 0.
    dirty: [Range<usize>; 2],
    dirty_exchange: [Range<usize>; 2],
}

impl WorkerSums {
    /// Makes every sum 0 for a pass over `n` particles, with `scalars` exchanged (0: none): only
    /// what the last pass left is cleared. The window is empty until blocks widen it
    /// ([`Self::widen`]).
    pub fn reset(&mut self, n: usize, scalars: usize) {
        if self.force.len() != 2 * n {
            self.force = vec![0; 2 * n];
        } else {
            for part in self.dirty.clone() {
                self.force[2 * part.start..2 * part.end].fill(0);
            }
        }
        self.dirty = [0..0, 0..0];
        if scalars > 0 {
            if self.exchange.len() != scalars * n {
                self.exchange = vec![0; scalars * n];
            } else {
                for part in self.dirty_exchange.clone() {
                    self.exchange[scalars * part.start..scalars * part.end].fill(0);
                }
            }
            self.dirty_exchange = [0..0, 0..0];
        }
        self.window = 0..0;
    }

    /// Widens the window to hold `slots` too, before a block that touches them is scattered.
    pub fn widen(&mut self, slots: Range<usize>, exchanges: bool) {
        self.window = hull(&self.window, &slots);
        self.dirty = [self.window.clone(), 0..0];
        if exchanges {
            self.dirty_exchange = self.dirty.clone();
        }
    }

    /// The adding-up has set the sums of `cleared` back to 0 (and the exchange sums too, when
    /// `exchanges`).
    pub fn cleared(&mut self, cleared: Range<usize>, exchanges: bool) {
        let (w, own) = (&self.window, overlap(&self.window, &cleared));
        self.dirty = if own.is_empty() { [w.clone(), 0..0] } else { [w.start..own.start, own.end..w.end] };
        if exchanges {
            self.dirty_exchange = self.dirty.clone();
        }
    }
}

/// One worker's sums as the phase that adds them up shares them: every chunk reads them over
/// its slots, and the chunk of the worker's own index then sets them back to 0 there (see
/// [`super::pair_pass`]).
#[derive(Clone, Copy)]
pub(super) struct SharedSums<'a> {
    /// The worker's window (first and last slot + 1).
    pub window: (usize, usize),
    /// x and y interleaved, as [`WorkerSums::force`].
    pub force: SharedSlice<'a, i64>,
    /// As [`WorkerSums::exchange`].
    pub exchange: SharedSlice<'a, i64>,
}

impl<'a> SharedSums<'a> {
    /// The sums of a worker whose pass is done.
    pub fn of(sums: &'a mut WorkerSums) -> SharedSums<'a> {
        let WorkerSums { window, force, exchange, .. } = sums;
        let (force, exchange) = (SharedSlice::new(force), SharedSlice::new(exchange));
        SharedSums { window: (window.start, window.end), force, exchange }
    }

    /// The slots of the window within `slots`.
    pub fn within(&self, slots: &Range<usize>) -> Range<usize> {
        overlap(&(self.window.0..self.window.1), slots)
    }
}

/// The smallest range that holds both (either may be empty).
pub(super) fn hull(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    match (a.is_empty(), b.is_empty()) {
        (true, _) => b.clone(),
        (_, true) => a.clone(),
        _ => a.start.min(b.start)..a.end.max(b.end),
    }
}

/// The slots in both ranges (empty, 0..0, when there are none).
pub(super) fn overlap(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    let (lo, hi) = (a.start.max(b.start), a.end.min(b.end));
    if lo < hi { lo..hi } else { 0..0 }
}
