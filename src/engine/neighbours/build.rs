//! The build of the pair list: the particles in cell order, and the candidate loops that list
//! the pairs of each home cell with its half-stencil neighbours into the segments.

use std::ops::Range;

use super::{BLOCK, Segment};
use crate::engine::cells::CellList;
use crate::engine::domain::{Domain, min_image};
use crate::engine::team::FromBothEnds;

/// Particle data in cell order, for the candidate loops of a build.
#[derive(Clone, Debug, Default)]
pub(super) struct Sorted {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub id: Vec<u32>,
    /// 1 for a particle of a silent kind (whose pairs with other such particles are left out),
    /// else 0.
    pub silent: Vec<u32>,
}

/// Home cells in the smallest claim of a build that two threads share out (about 25 particles).
pub(super) const CLAIM_CELLS: usize = 4;

/// Entries written past the count by one step of a candidate loop (the SIMD loop stores whole
/// vectors of 8).
const CANDIDATE_SLACK: usize = 8;

/// What a candidate loop reads: the particles in cell order, their storage slots
/// ([`CellList::cell_order`]) and the box.
#[derive(Clone, Copy, Debug)]
pub(super) struct Scan<'a> {
    sorted: &'a Sorted,
    order: &'a [u32],
    reach: Reach,
}

/// The box and the squared cut-off of a candidate loop.
#[derive(Clone, Copy, Debug)]
struct Reach {
    lx: f64,
    half_x: f64,
    ly: f64,
    half_y: f64,
    periodic_y: bool,
    cutoff2: f64,
}

impl Reach {
    fn new(domain: &Domain, cutoff2: f64) -> Reach {
        Reach {
            lx: domain.length[0],
            half_x: 0.5 * domain.length[0],
            ly: domain.length[1],
            half_y: 0.5 * domain.length[1],
            periodic_y: domain.periodic[1],
            cutoff2,
        }
    }
}

/// Appends to `first`/`second` from index `n` the pairs (i, j), j in `js` (positions in cell
/// order), closer than the cut-off and not both of silent kinds, as slots oriented smaller id first;
/// returns the new count. Every candidate is written and the count advanced only for the pairs
/// kept, so that the loop has no data-dependent branch (about a third of the candidates are
/// kept, which a branch would mispredict often). `first` and `second` must have room for
/// `n + js.len() + CANDIDATE_SLACK` entries.
#[inline(always)]
pub(super) fn candidates_scalar(
    scan: &Scan,
    i: usize,
    js: Range<usize>,
    first: &mut [u32],
    second: &mut [u32],
    mut n: usize,
) -> usize {
    let Scan { sorted: s, order, reach } = *scan;
    let (xi, yi, id_i, silent_i, slot_i) = (s.x[i], s.y[i], s.id[i], s.silent[i], order[i]);
    let (sx, sy, sid, ssilent, sorder) =
        (&s.x[js.clone()], &s.y[js.clone()], &s.id[js.clone()], &s.silent[js.clone()], &order[js]);
    for q in 0..sx.len() {
        let dx = min_image(xi - sx[q], reach.lx, reach.half_x);
        let dy = if reach.periodic_y { min_image(yi - sy[q], reach.ly, reach.half_y) } else { yi - sy[q] };
        // Bitwise, not short-circuit, so that no branch is taken on the data.
        let keep = (dx * dx + dy * dy < reach.cutoff2) & (silent_i & ssilent[q] == 0);
        let j_first = sid[q] < id_i;
        first[n] = if j_first { sorder[q] } else { slot_i };
        second[n] = if j_first { slot_i } else { sorder[q] };
        n += keep as usize;
    }
    n
}

/// [`candidates_scalar`] in AVX-512 vectors of 8 candidates, with the same arithmetic (so the
/// same pairs, in the same order): the kept lanes are compressed to the front of a vector that
/// is stored whole.
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512VL; `first` and `second` must have room as for
/// [`candidates_scalar`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl")]
#[inline]
unsafe fn candidates_avx512(
    scan: &Scan,
    i: usize,
    js: Range<usize>,
    first: &mut [u32],
    second: &mut [u32],
    mut n: usize,
) -> usize {
    use crate::engine::simd::image_avx512;
    use std::arch::x86_64::*;
    let Scan { sorted: s, order, reach } = *scan;
    assert!(
        js.end <= s.x.len() && js.end <= order.len() && n + js.len() + CANDIDATE_SLACK <= first.len().min(second.len())
    );
    let (xi, yi) = (_mm512_set1_pd(s.x[i]), _mm512_set1_pd(s.y[i]));
    let id_i = _mm256_set1_epi32(s.id[i] as i32);
    let slot_i = _mm256_set1_epi32(order[i] as i32);
    let silent_i = s.silent[i] != 0;
    let (lx, half_x, neg_half_x) =
        (_mm512_set1_pd(reach.lx), _mm512_set1_pd(reach.half_x), _mm512_set1_pd(-reach.half_x));
    let (ly, half_y, neg_half_y) =
        (_mm512_set1_pd(reach.ly), _mm512_set1_pd(reach.half_y), _mm512_set1_pd(-reach.half_y));
    let cutoff2 = _mm512_set1_pd(reach.cutoff2);
    let mut j = js.start;
    while j < js.end {
        let left = js.end - j;
        let lanes: __mmask8 = crate::engine::simd::lanes_left(left);
        // SAFETY (this block): masked loads read only lanes j..js.end, inside the slices; the
        // stores write 8 entries from n, inside `first`/`second` by the assertion above.
        unsafe {
            let xj = _mm512_maskz_loadu_pd(lanes, s.x.as_ptr().add(j));
            let yj = _mm512_maskz_loadu_pd(lanes, s.y.as_ptr().add(j));
            let dx = image_avx512(_mm512_sub_pd(xi, xj), lx, half_x, neg_half_x);
            let dy0 = _mm512_sub_pd(yi, yj);
            let dy = if reach.periodic_y { image_avx512(dy0, ly, half_y, neg_half_y) } else { dy0 };
            let r2 = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
            let mut keep = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(lanes, r2, cutoff2);
            if silent_i {
                let silent_j = _mm256_maskz_loadu_epi32(lanes, s.silent.as_ptr().add(j) as *const i32);
                keep &= !_mm256_test_epi32_mask(silent_j, silent_j);
            }
            let id_j = _mm256_maskz_loadu_epi32(lanes, s.id.as_ptr().add(j) as *const i32);
            let slot_j = _mm256_maskz_loadu_epi32(lanes, order.as_ptr().add(j) as *const i32);
            let j_first = _mm256_cmplt_epu32_mask(id_j, id_i);
            let f = _mm256_mask_blend_epi32(j_first, slot_i, slot_j);
            let g = _mm256_mask_blend_epi32(j_first, slot_j, slot_i);
            _mm256_storeu_si256(first.as_mut_ptr().add(n) as *mut __m256i, _mm256_maskz_compress_epi32(keep, f));
            _mm256_storeu_si256(second.as_mut_ptr().add(n) as *mut __m256i, _mm256_maskz_compress_epi32(keep, g));
            n += keep.count_ones() as usize;
        }
        j += 8;
    }
    n
}

impl Segment {
    /// Lists the candidate pairs within the cells' cut-off of the home cells this worker claims
    /// of its duo's ([`HomeShare`]), leaving out the pairs of silent kinds, with the AVX-512 candidate
    /// loop where the CPU has it (same list). The segment's home cells are then those it
    /// claimed: the first worker of the duo's from the start of the duo's cells to the meeting
    /// point, the second's from there to their end. Its entries are in cell order either way:
    /// the second worker lists each claim into scratch and copies it in front of the entries of
    /// its earlier claims.
    pub(super) fn build(&mut self, share: HomeShare, cells: &CellList, sorted: &Sorted, domain: &Domain) {
        #[cfg(target_arch = "x86_64")]
        if crate::engine::simd::avx512_available() {
            // SAFETY: AVX-512F and VL were detected.
            unsafe { self.build_avx512(share, cells, sorted, domain) };
            return;
        }
        self.build_with(share, cells, sorted, domain, candidates_scalar);
    }

    /// [`Self::build`] with the AVX-512 candidate loop.
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512VL.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl")]
    unsafe fn build_avx512(&mut self, share: HomeShare, cells: &CellList, sorted: &Sorted, domain: &Domain) {
        // SAFETY: the features are enabled here; the room is provided by `list_cells`.
        self.build_with(share, cells, sorted, domain, |scan, i, js, f, g, n| unsafe {
            candidates_avx512(scan, i, js, f, g, n)
        });
    }

    /// The build with candidate loop `candidates` ([`candidates_scalar`] or its SIMD twin).
    #[inline(always)]
    pub(super) fn build_with(
        &mut self,
        HomeShare { duo, mut claims, only }: HomeShare,
        cells: &CellList,
        sorted: &Sorted,
        domain: &Domain,
        candidates: impl Fn(&Scan, usize, Range<usize>, &mut [u32], &mut [u32], usize) -> usize,
    ) {
        let scan = Scan { sorted, order: cells.cell_order(), reach: Reach::new(domain, cells.cutoff2()) };
        let from_back = claims.from_back();
        self.listed.clear();
        self.listed.resize(duo.len(), 0);
        let (mut offset, mut count) = (if from_back { self.first.len() } else { 0 }, 0);
        for units in claims.by_ref() {
            let homes = duo.start + units.start..duo.start + units.end;
            let listed = &mut self.listed[units];
            if !from_back {
                count =
                    list_cells(cells, &scan, homes, (&mut self.first, &mut self.second), count, listed, &candidates);
                continue;
            }
            let claimed = list_cells(
                cells,
                &scan,
                homes,
                (&mut self.claim_first, &mut self.claim_second),
                0,
                listed,
                &candidates,
            );
            if offset < claimed {
                // Room in front of the entries so far: the vectors grow at the end, and the
                // entries move there.
                let old = self.first.len();
                let grown = old + old.max(claimed);
                for v in [&mut self.first, &mut self.second] {
                    v.resize(grown, 0);
                    v.copy_within(offset..old, offset + grown - old);
                }
                offset += grown - old;
            }
            offset -= claimed;
            self.first[offset..offset + claimed].copy_from_slice(&self.claim_first[..claimed]);
            self.second[offset..offset + claimed].copy_from_slice(&self.claim_second[..claimed]);
            count += claimed;
        }
        let meet = claims.meeting_point();
        if from_back {
            self.homes = duo.start + meet..duo.end;
            self.listed.drain(..meet);
        } else {
            self.homes = duo.start..duo.start + meet;
            self.listed.truncate(meet);
        }
        (self.offset, self.len) = (if from_back { offset } else { 0 }, count);
        self.block_windows.clear();
        if only {
            // The only segment: its window is every slot, without reading the entries back.
            self.window = if count == 0 { 0..0 } else { 0..cells.cell_order().len() };
            return;
        }
        let entries = self.offset..self.offset + count;
        let (first, second) = (&self.first[entries.clone()], &self.second[entries]);
        for (f, s) in first.chunks(BLOCK).zip(second.chunks(BLOCK)) {
            let lo = f.iter().zip(s).fold(u32::MAX, |lo, (&a, &b)| lo.min(a.min(b)));
            let hi = f.iter().zip(s).fold(0, |hi, (&a, &b)| hi.max(a.max(b)));
            self.block_windows.push((lo, hi + 1));
        }
        let lo = self.block_windows.iter().map(|w| w.0).min();
        let end = self.block_windows.iter().map(|w| w.1).max();
        self.window = match (lo, end) {
            (Some(lo), Some(end)) => lo as usize..end as usize,
            _ => 0..0,
        };
    }
}

/// The home cells of a build that a worker shares out with the other worker of its duo.
pub(super) struct HomeShare<'a> {
    /// The duo's home cells.
    pub duo: Range<usize>,
    /// This worker's claims of them (of `0..duo.len()`).
    pub claims: FromBothEnds<'a>,
    /// Whether the segment is the list's only one (whose window is every slot).
    pub only: bool,
}

/// Lists the candidate pairs of home cells `homes` into `first` and `second` from entry `count`
/// on with candidate loop `candidates`, growing them as needed, and the pairs of each home cell
/// into `listed` (one per cell); returns the new count. For each home cell, the neighbour
/// ranges that are adjacent in cell order are merged, so that each particle scans a few long
/// runs: the rest of its cell followed by the right neighbour, and the three cells above.
#[inline(always)]
fn list_cells(
    cells: &CellList,
    scan: &Scan,
    homes: Range<usize>,
    (first, second): (&mut Vec<u32>, &mut Vec<u32>),
    mut count: usize,
    listed: &mut [u32],
    candidates: &impl Fn(&Scan, usize, Range<usize>, &mut [u32], &mut [u32], usize) -> usize,
) -> usize {
    let mut listed = listed.iter_mut();
    cells.for_each_home_cell(homes, |home, others| {
        let before = count;
        // The run after each particle of the home cell, extended by the right neighbour
        // when it follows in cell order; then the other neighbours, adjacent ones merged.
        let mut rest = others;
        let mut tail_end = home.end;
        if let Some(right) = others.first()
            && right.start == home.end
        {
            tail_end = right.end;
            rest = &others[1..];
        }
        let mut runs: [Range<usize>; 4] = Default::default();
        let mut n_runs = 0;
        for r in rest {
            if n_runs > 0 && runs[n_runs - 1].end == r.start {
                runs[n_runs - 1].end = r.end;
            } else {
                runs[n_runs] = r.clone();
                n_runs += 1;
            }
        }
        let runs = &runs[..n_runs];
        let per_particle = tail_end - home.start + runs.iter().map(|r| r.len()).sum::<usize>();
        let most = count + home.len() * per_particle + CANDIDATE_SLACK;
        if first.len() < most {
            let grown = most.max(2 * first.len());
            first.resize(grown, 0);
            second.resize(grown, 0);
        }
        for i in home {
            count = candidates(scan, i, i + 1..tail_end, first, second, count);
            for r in runs {
                count = candidates(scan, i, r.clone(), first, second, count);
            }
        }
        *listed.next().expect("one count per home cell") = (count - before) as u32;
    });
    count
}
