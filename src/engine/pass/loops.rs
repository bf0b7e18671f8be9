//! The pass's loops that read the particles at the slots of its pairs, in one instruction set:
//! [`ScalarLoops`] here, `Avx512Loops` in `avx512.rs`; both give the same bits.

use std::ops::Range;

use super::batch::{Batch, ROOM, gather_within_cutoff};
use super::model::kind_pair;
use crate::engine::domain::Domain;
use crate::engine::state::{Kind, SharedSlice};

/// What [`SlotLoops::pair_fields`] writes per pair (a, b) of a batch.
pub(super) struct PairFields<'b> {
    /// The ids id[a] and id[b].
    pub lo: &'b mut [u32],
    pub hi: &'b mut [u32],
    /// The pair of kinds, [`kind_pair`]`(kind[a], kind[b])`.
    pub kinds: &'b mut [u8],
    /// The carried scalars of a and of b, scalar c at entries `c ROOM..` (written only when the
    /// model exchanges).
    pub scalars: (&'b mut [f64], &'b mut [f64]),
}

/// The loops of the pass that read the particles at the slots of its pairs (gathers), in one
/// instruction set.
pub(super) trait SlotLoops {
    /// Whether the loops read the particles' [`Record`]s and [`Traits`] (which the worker then
    /// writes for the slots of its blocks) rather than their arrays.
    const READS_RECORDS: bool;

    /// The listed pairs `entries` within r_c into `batch`, with their separations and velocity
    /// differences and, with `mark_wrapped`, whether the image in x moved them; returns their
    /// count ([`gather_within_cutoff`]).
    fn within_cutoff<K: Kind, const S: usize>(
        batch: &mut Batch,
        entries: [&[u32]; 2],
        particles: SlotReads<K, S>,
        domain: &Domain,
        mark_wrapped: bool,
    ) -> usize;

    /// For the pairs of slots (`a`, `b`), the [`PairFields`]: ids, the pair of kinds and, when
    /// the model `exchanges`, the carried scalars of both particles. The fields may be written
    /// past `a.len()` up to the next multiple of 8 (padding: set afterwards).
    fn pair_fields<K: Kind, const S: usize>(
        pairs: (&[u32], &[u32]),
        particles: SlotReads<K, S>,
        exchanges: bool,
        out: PairFields,
    );
}

/// What the slot loops read of the particles: ids, kinds, positions (`x`, `y`) [r_c], the
/// velocities of the pass [r_c / time] and the carried scalars, and the same side by side per
/// slot, as [`Record`]s and [`Traits`] (written by the worker for the slots of its blocks, only
/// where [`SlotLoops::READS_RECORDS`]).
#[derive(Clone, Copy)]
pub(super) struct SlotReads<'r, K, const S: usize> {
    pub id: &'r [u32],
    pub kind: &'r [K],
    pub x: SharedSlice<'r, f64>,
    pub y: SharedSlice<'r, f64>,
    pub vel: (SharedSlice<'r, f64>, SharedSlice<'r, f64>),
    pub scalars: [SharedSlice<'r, f64>; S],
    pub records: &'r [Record],
    pub traits: &'r [Traits],
}

/// A particle's position and velocity side by side, (x, y, vx, vy) [r_c, r_c / time], aligned
/// so that one 256-bit load reads all four: the AVX-512 filter reads a pair's two records by two
/// loads where the arrays would take eight, and computes the separation and the velocity
/// difference by one subtraction.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(super) struct Record(pub [f64; 4]);

/// A particle's first carried scalar (0 without scalars) and its id and kind side by side:
/// (scalar, id + 2^32 kind), so that one 128-bit load reads what [`SlotLoops::pair_fields`] needs
/// of the particle besides its record (further scalars are read from their arrays).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(16))]
pub(super) struct Traits {
    pub scalar: f64,
    pub id_and_kind: u64,
}

/// Writes the [`Record`]s and [`Traits`] of the slots that widening the worker's window from
/// `before` to `widened` (its hull with a block's window) added, so that each slot of the
/// window is written once per pass (the windows of a worker's blocks overlap and move one way
/// through the slots, so the hull holds few slots that no block touches).
pub(super) fn record_window<K: Kind, const S: usize>(
    (records, traits): (&mut [Record], &mut [Traits]),
    (before, widened): (Range<usize>, Range<usize>),
    p: SlotReads<K, S>,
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
                let id_and_kind = u64::from(p.id[s]) | (p.kind[s].index() as u64) << 32;
                let scalar = if S > 0 { p.scalars[0].read(s) } else { 0.0 };
                traits[s] = Traits { scalar, id_and_kind };
            }
        }
    }
}

/// The carried scalars `from..S` of the pairs (`a`, `b`) into `scalars` (scalar c at entries
/// `c ROOM..`), from their arrays.
#[inline(always)]
pub(super) fn gather_scalars<const S: usize>(
    (a, b): (&[u32], &[u32]),
    arrays: &[SharedSlice<f64>; S],
    from: usize,
    (scalars_a, scalars_b): (&mut [f64], &mut [f64]),
) {
    let m = a.len();
    assert!(b.len() == m && m <= ROOM && scalars_a.len() >= S * ROOM && scalars_b.len() >= S * ROOM);
    for c in from..S {
        let (to_a, to_b) = (&mut scalars_a[c * ROOM..c * ROOM + m], &mut scalars_b[c * ROOM..c * ROOM + m]);
        for k in 0..m {
            // SAFETY: the slots come from a list built for these particles (`pair_pass` checks
            // the count), in the worker's window, which no thread writes during the pass.
            unsafe {
                to_a[k] = arrays[c].read(a[k] as usize);
                to_b[k] = arrays[c].read(b[k] as usize);
            }
        }
    }
}

/// The slot loops one pair at a time (the compiler vectorises what it can): those of the
/// portable and the AVX2 pass.
pub(super) struct ScalarLoops;

impl SlotLoops for ScalarLoops {
    const READS_RECORDS: bool = false;

    #[inline(always)]
    fn within_cutoff<K: Kind, const S: usize>(
        batch: &mut Batch,
        entries: [&[u32]; 2],
        p: SlotReads<K, S>,
        domain: &Domain,
        mark: bool,
    ) -> usize {
        let positions = (p.x, p.y);
        let m = match (domain.periodic[1], mark) {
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
    fn pair_fields<K: Kind, const S: usize>(
        (a, b): (&[u32], &[u32]),
        p: SlotReads<K, S>,
        exchanges: bool,
        PairFields { lo, hi, kinds, scalars }: PairFields,
    ) {
        let (id, kind) = (p.id, p.kind);
        let m = a.len();
        assert!(b.len() == m && lo.len() >= m && hi.len() >= m && kinds.len() >= m && kind.len() == id.len());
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
            let q = unsafe { kind_pair(kind.get_unchecked(a).index(), kind.get_unchecked(b).index()) };
            kinds[k] = q as u8;
        }
        if exchanges {
            gather_scalars((a, b), &p.scalars, 0, scalars);
        }
    }
}
