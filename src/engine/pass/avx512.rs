//! The slot loops in AVX-512 vectors of 8 pairs, with compress for the filter; they read the
//! particles' [`Record`]s and [`Traits`], one load each per particle of a pair. Only the AVX-512
//! build of the worker uses them, once the CPU's support is checked.

use super::batch::{Batch, ROOM};
use super::loops::{PairFields, Record, SlotLoops, SlotReads, Traits, gather_scalars};
use super::model::MAX_KINDS;
use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::engine::neighbours::BLOCK;
use crate::engine::state::Kind;

pub(super) struct Avx512Loops;

impl SlotLoops for Avx512Loops {
    const READS_RECORDS: bool = true;

    #[inline(always)]
    fn within_cutoff<K: Kind, const S: usize>(
        batch: &mut Batch,
        entries: [&[u32]; 2],
        p: SlotReads<K, S>,
        domain: &Domain,
        mark: bool,
    ) -> usize {
        // SAFETY: used only in the AVX-512 worker, on a CPU with AVX-512; every entry is a slot
        // of the particles (`pair_pass` checks the list's count) whose record the worker wrote
        // for this pass (`record_window`).
        unsafe { within_cutoff_avx512(batch, entries, p.records, domain, mark) }
    }

    #[inline(always)]
    fn pair_fields<K: Kind, const S: usize>(
        pairs: (&[u32], &[u32]),
        p: SlotReads<K, S>,
        exchanges: bool,
        mut out: PairFields,
    ) {
        // SAFETY: used only in the AVX-512 worker, on a CPU with AVX-512; the slots come from a
        // list built for these particles (`pair_pass` checks the count), whose traits the worker
        // wrote for this pass (`record_window`).
        unsafe { pair_fields_avx512(pairs, p.traits, exchanges && S > 0, &mut out) };
        if exchanges && S > 1 {
            gather_scalars(pairs, &p.scalars, 1, out.scalars);
        }
    }
}

/// [`SlotLoops::pair_fields`] in AVX-512 vectors of 8 pairs, for the ids, the pair of kinds and,
/// with `first_scalar`, the first carried scalar: the [`Traits`] of both particles read by one
/// 128-bit load each and transposed into vectors of scalars, ids and kinds.
///
/// # Safety
/// The CPU must support AVX-512F, DQ, VL and BW; every slot is below `traits.len()`, and no thread
/// writes the traits during the call.
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw")]
#[inline]
unsafe fn pair_fields_avx512((a, b): (&[u32], &[u32]), traits: &[Traits], first_scalar: bool, out: &mut PairFields) {
    use crate::engine::simd::for_each_slot_vector;
    use std::arch::x86_64::*;
    let PairFields { lo, hi, kinds, scalars: (c_a, c_b) } = out;
    let m = a.len();
    let whole = m.next_multiple_of(8);
    assert!(b.len() == m && lo.len() >= whole && hi.len() >= whole && kinds.len() >= whole && !traits.is_empty());
    assert!(!first_scalar || (c_a.len() >= whole && c_b.len() >= whole && whole <= ROOM));
    // Of two vectors of (scalar, id and kind) pairs, the lanes of the scalars and those of id
    // and kind.
    let (evens, odds) = (_mm512_set_epi64(14, 12, 10, 8, 6, 4, 2, 0), _mm512_set_epi64(15, 13, 11, 9, 7, 5, 3, 1));
    let base = traits.as_ptr() as *const f64;
    for_each_slot_vector(a, b, |k, _, sa, sb| {
        // SAFETY (this block): the loads read the traits of slots loaded, below `traits.len()`
        // (the caller's promise), or of slot 0 past the end, aligned to 16 bytes; the stores
        // write entries k..k + 8 <= `whole`, inside the outputs by the assertions.
        unsafe {
            // The scalar and the id and kind of the 8 particles at `slots`.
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
            // MAX_KINDS kind_a + kind_b, below 256.
            const { assert!(MAX_KINDS == 4) };
            let q = _mm256_add_epi32(_mm256_slli_epi32::<2>(kind_a), kind_b);
            _mm_storel_epi64(kinds.as_mut_ptr().add(k) as *mut __m128i, _mm256_cvtepi32_epi8(q));
            if first_scalar {
                _mm512_storeu_pd(c_a.as_mut_ptr().add(k), c_sa);
                _mm512_storeu_pd(c_b.as_mut_ptr().add(k), c_sb);
            }
        }
    });
}

/// The filter of [`super::batch::gather_within_cutoff`] in AVX-512 vectors of 8 listed pairs,
/// with the same arithmetic (so the same pairs, in the same order, with the same separations),
/// and the velocity differences of [`super::loops::ScalarLoops::within_cutoff`]: the two
/// [`Record`]s of each pair are read by one 256-bit load each and subtracted (the 8 pairs'
/// records two to a vector), the differences transposed into vectors of x, y, vx and vy, and the
/// pairs within r_c compressed to the front of vectors that are stored whole at the count.
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512VL; every entry must be a slot of `records`, which no
/// thread writes during the call.
#[target_feature(enable = "avx512f,avx512vl")]
#[inline]
unsafe fn within_cutoff_avx512(
    batch: &mut Batch,
    entries: [&[u32]; 2],
    records: &[Record],
    domain: &Domain,
    mark_wrapped: bool,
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
        batch.dvx.len() >= BLOCK && batch.dvy.len() >= BLOCK && batch.wrapped_x.len() >= BLOCK && !records.is_empty()
    );
    let (lx, half_x, neg_half_x) = (
        _mm512_set1_pd(domain.length[0]),
        _mm512_set1_pd(0.5 * domain.length[0]),
        _mm512_set1_pd(-0.5 * domain.length[0]),
    );
    let (ly, half_y, neg_half_y) = (
        _mm512_set1_pd(domain.length[1]),
        _mm512_set1_pd(0.5 * domain.length[1]),
        _mm512_set1_pd(-0.5 * domain.length[1]),
    );
    let cutoff2 = _mm512_set1_pd(R_C * R_C);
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
            // Row l: record a minus record b of lanes l and l + 4, (x, y, vx, vy) each.
            let row = |l: usize| _mm512_sub_pd(both(&sa, l), both(&sb, l));
            let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
            let (xs_01, ys_01) = (_mm512_unpacklo_pd(r0, r1), _mm512_unpackhi_pd(r0, r1));
            let (xs_23, ys_23) = (_mm512_unpacklo_pd(r2, r3), _mm512_unpackhi_pd(r2, r3));
            let raw_dx = _mm512_permutex2var_pd(xs_01, firsts, xs_23);
            let dx = image_avx512(raw_dx, lx, half_x, neg_half_x);
            let raw_dy = _mm512_permutex2var_pd(ys_01, firsts, ys_23);
            let dy = if domain.periodic[1] { image_avx512(raw_dy, ly, half_y, neg_half_y) } else { raw_dy };
            let dvx = _mm512_permutex2var_pd(xs_01, seconds, xs_23);
            let dvy = _mm512_permutex2var_pd(ys_01, seconds, ys_23);
            let r2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let keep = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, r2, cutoff2);
            _mm256_storeu_si256(batch.a.as_mut_ptr().add(n) as *mut __m256i, _mm256_maskz_compress_epi32(keep, a));
            _mm256_storeu_si256(batch.b.as_mut_ptr().add(n) as *mut __m256i, _mm256_maskz_compress_epi32(keep, b));
            _mm512_storeu_pd(batch.dx.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dx));
            _mm512_storeu_pd(batch.dy.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dy));
            _mm512_storeu_pd(batch.dvx.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dvx));
            _mm512_storeu_pd(batch.dvy.as_mut_ptr().add(n), _mm512_maskz_compress_pd(keep, dvy));
            if mark_wrapped {
                let moved = _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(dx, raw_dx);
                let marks = _mm256_maskz_compress_epi32(keep, _mm256_maskz_mov_epi32(moved, _mm256_set1_epi32(1)));
                _mm256_storeu_si256(batch.wrapped_x.as_mut_ptr().add(n) as *mut __m256i, marks);
            }
            n += keep.count_ones() as usize;
        }
    });
    n
}

/// The 8 slots of a vector, to index with one by one.
#[target_feature(enable = "avx512f,avx512vl")]
#[inline]
fn slots_of(slots: std::arch::x86_64::__m256i) -> [u32; 8] {
    use std::arch::x86_64::*;
    let mut s = [0u32; 8];
    // SAFETY: the store writes the 8 entries of `s`.
    unsafe { _mm256_storeu_si256(s.as_mut_ptr() as *mut __m256i, slots) };
    s
}
