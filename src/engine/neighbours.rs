//! The Verlet pair list: every pair of particles closer than r_c + skin, found through a cell
//! list of that width and kept until two particles near one another may have moved by the skin
//! relative to each other since the build ([`PairList::stale_after`]).
//!
//! Between rebuilds every pair within r_c is in the list: a pair left out was at least r_c + skin
//! apart at the build, and its separation has changed by less than the skin. The pair pass tests
//! the distance of every listed pair at the current positions, so it sees exactly the pairs
//! within r_c that a cell list of width r_c would give, in the same canonical orientation
//! (smaller id first) and with the same minimum-image arithmetic; and its fixed-point sums do
//! not depend on the order of the pairs.
//! Results are therefore bit-identical for any skin (skin 0 rebuilds every step), which the
//! `determinism` validation case checks. The skin only trades the cost of rebuilds against the
//! cost of testing more candidate pairs.

use arrayvec::ArrayVec;
use crossbeam_utils::CachePadded;
use multiversion::multiversion;
use std::ops::Range;
use std::sync::atomic::AtomicUsize;

use crate::engine::cells::{CellList, Domain, min_image};
use crate::engine::state::{Kind, KindSet, chunk_len};
use crate::engine::team::{FromBothEnds, MAX_THREADS};

/// Relative margin on the half-skin displacement limit that absorbs rounding in the displacement
/// and distance arithmetic (both are exact to ~1e-16 relative; the margin is far larger).
const LIMIT_MARGIN: f64 = 1e-9;

/// Particle data in cell order, for the candidate loops of a build.
#[derive(Clone, Debug, Default)]
struct Sorted {
    x: Vec<f64>,
    y: Vec<f64>,
    id: Vec<u32>,
    /// 1 for a wall particle, else 0.
    wall: Vec<u32>,
}

/// Entries per block of a segment: the pair pass reads a segment in blocks of this many entries
/// (the block is its unit of work, which the two workers of a pair of segments share out, see
/// `interactions::pair_pass`), and the build records the slots each block touches.
pub const BLOCK: usize = 512;

/// Home cells in the smallest claim of a build that two threads share out (about 25 particles).
const CLAIM_CELLS: usize = 4;

/// Entries written past the count by one step of a candidate loop (the SIMD loop stores whole
/// vectors of 8).
const CANDIDATE_SLACK: usize = 8;

/// What a candidate loop reads: the particles in cell order, their storage slots
/// ([`CellList::cell_order`]) and the box.
#[derive(Clone, Copy, Debug)]
struct Scan<'a> {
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
            lx: domain.lx,
            half_x: 0.5 * domain.lx,
            ly: domain.ly,
            half_y: 0.5 * domain.ly,
            periodic_y: domain.periodic_y,
            cutoff2,
        }
    }
}

/// Appends to `first`/`second` from index `n` the pairs (i, j), j in `js` (positions in cell
/// order), closer than the cut-off and not both walls, as slots oriented smaller id first;
/// returns the new count. Every candidate is written and the count advanced only for the pairs
/// kept, so that the loop has no data-dependent branch (about a third of the candidates are
/// kept, which a branch would mispredict often). `first` and `second` must have room for
/// `n + js.len() + CANDIDATE_SLACK` entries.
#[inline(always)]
fn candidates_scalar(
    scan: &Scan,
    i: usize,
    js: Range<usize>,
    first: &mut [u32],
    second: &mut [u32],
    mut n: usize,
) -> usize {
    let Scan { sorted: s, order, reach } = *scan;
    let (xi, yi, id_i, wall_i, slot_i) = (s.x[i], s.y[i], s.id[i], s.wall[i], order[i]);
    let (sx, sy, sid, swall, sorder) =
        (&s.x[js.clone()], &s.y[js.clone()], &s.id[js.clone()], &s.wall[js.clone()], &order[js]);
    for q in 0..sx.len() {
        let dx = min_image(xi - sx[q], reach.lx, reach.half_x);
        let dy = if reach.periodic_y { min_image(yi - sy[q], reach.ly, reach.half_y) } else { yi - sy[q] };
        // Bitwise, not short-circuit, so that no branch is taken on the data.
        let keep = (dx * dx + dy * dy < reach.cutoff2) & (wall_i & swall[q] == 0);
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
    let wall_i = s.wall[i] != 0;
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
            if wall_i {
                let wall_j = _mm256_maskz_loadu_epi32(lanes, s.wall.as_ptr().add(j) as *const i32);
                keep &= !_mm256_test_epi32_mask(wall_j, wall_j);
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

/// The pairs whose half-stencil home cell lies in one block of cells: one thread builds it
/// and one thread evaluates it. Aligned to two cache lines (the pair of lines Intel cores fetch
/// together), so that the segments of two threads share no line: a build writes its segment's
/// fields once per home cell (measured on two threads at 4,400 particles: the segment build took
/// 8-30% longer on the helper thread while the two segments shared a line, and equal times
/// without).
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
pub struct Segment {
    /// The home cells (indices, row by row) its worker claimed at the build (see [`Self::build`]).
    homes: Range<usize>,
    /// Pairs listed per home cell at this build: the weights of the cells when the next rebuild
    /// splits them between threads (particles move little between builds).
    listed: Vec<u32>,
    /// Slots of the smaller-id and of the larger-id particle of each pair: entries
    /// `offset..offset + len` (the vectors only grow; the second worker of a duo fills them
    /// from the end, see [`Self::build`]).
    first: Vec<u32>,
    second: Vec<u32>,
    offset: usize,
    len: usize,
    /// Scratch of the second worker of a duo: the entries of its latest claim of cells.
    claim_first: Vec<u32>,
    claim_second: Vec<u32>,
    /// The smallest range of slots the pairs touch; every slot when this is the only segment.
    window: Range<usize>,
    /// Per block of [`BLOCK`] entries, the smallest range of slots its pairs touch (first, last
    /// + 1); none when this is the only segment, whose blocks have its window.
    block_windows: Vec<(u32, u32)>,
}

impl Segment {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the segment holds no pairs.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The smallest range of slots that the pairs touch, or every slot when this segment holds
    /// every home cell (empty when there are no pairs).
    pub fn window(&self) -> Range<usize> {
        self.window.clone()
    }

    /// Number of blocks of [`BLOCK`] entries (the last one may be shorter).
    pub fn block_count(&self) -> usize {
        self.len.div_ceil(BLOCK)
    }

    /// The entries of block `b` (indices for [`Self::entries`]).
    pub fn block(&self, b: usize) -> Range<usize> {
        b * BLOCK..((b + 1) * BLOCK).min(self.len)
    }

    /// The smallest range of slots that the pairs of block `b` touch (the segment's window when
    /// this segment holds every home cell).
    pub fn block_window(&self, b: usize) -> Range<usize> {
        match self.block_windows.get(b) {
            Some(&(lo, end)) => lo as usize..end as usize,
            None => self.window(),
        }
    }

    /// Slots (smaller-id particle, larger-id particle) of pair `k`.
    #[inline]
    pub fn entry(&self, k: usize) -> (usize, usize) {
        (self.first[self.offset + k] as usize, self.second[self.offset + k] as usize)
    }

    /// Slots of the smaller-id and of the larger-id particle of pairs `range` (two slices of
    /// equal length).
    #[inline]
    pub fn entries(&self, range: Range<usize>) -> [&[u32]; 2] {
        let range = self.offset + range.start..self.offset + range.end;
        [&self.first[range.clone()], &self.second[range]]
    }

    /// Lists the candidate pairs within the cells' cut-off of the home cells this worker claims
    /// of its duo's ([`HomeShare`]), leaving out wall-wall pairs, with the AVX-512 candidate
    /// loop where the CPU has it (same list). The segment's home cells are then those it
    /// claimed: the first worker of the duo's from the start of the duo's cells to the meeting
    /// point, the second's from there to their end. Its entries are in cell order either way:
    /// the second worker lists each claim into scratch and copies it in front of the entries of
    /// its earlier claims.
    fn build(&mut self, share: HomeShare, cells: &CellList, sorted: &Sorted, domain: &Domain) {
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
    fn build_with(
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
struct HomeShare<'a> {
    /// The duo's home cells.
    duo: Range<usize>,
    /// This worker's claims of them (of `0..duo.len()`).
    claims: FromBothEnds<'a>,
    /// Whether the segment is the list's only one (whose window is every slot).
    only: bool,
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

/// A Verlet pair list over storage slots, in segments of cells; see the module
/// documentation.
#[derive(Clone, Debug)]
pub struct PairList {
    /// Skin actually used [r_c]: the requested one, reduced where the box is too small for three
    /// cells of width r_c + skin along a periodic direction.
    skin: f64,
    /// Cells of width >= r_c + skin, traversed with that cut-off at a rebuild.
    cells: CellList,
    /// The pairs, one segment per block of cells of about equal work.
    segments: Vec<Segment>,
    /// Scratch: the particles in cell order at the last build.
    sorted: Sorted,
    /// Scratch: the weight of each cell when the cells are split between threads.
    weights: Vec<u64>,
    /// Positions at the last build [r_c].
    x_ref: Vec<f64>,
    y_ref: Vec<f64>,
    /// Scratch of [`Self::stale_after`]: how many displacements lie beyond skin / 2 of u, per
    /// block of slots.
    hot_per_block: Vec<u32>,
    /// Whether the list belongs to the current storage order.
    valid: bool,
    /// Whether `cells` already holds the current positions in the current storage order (after
    /// [`Self::storage_sorted`]), so that the next rebuild need not sort them again.
    cells_current: bool,
    /// Rebuilds so far.
    generation: u64,
}

impl PairList {
    /// An empty (invalid) list for `domain` with skin `skin` [r_c] (>= 0).
    pub fn new(domain: &Domain, skin: f64) -> PairList {
        // Three cells of width r_c + skin must fit along each periodic direction (slightly less
        // than a third, so that the division cannot round below 3).
        let mut limit = domain.lx / 3.0;
        if domain.periodic_y {
            limit = limit.min(domain.ly / 3.0);
        }
        limit *= 1.0 - 1e-12;
        let mut cutoff = (1.0 + skin).min(limit);
        let fits = |c: f64| (domain.lx / c).floor() >= 3.0 && (!domain.periodic_y || (domain.ly / c).floor() >= 3.0);
        if cutoff < 1.0 || !fits(cutoff) {
            cutoff = 1.0;
        }
        PairList {
            skin: cutoff - 1.0,
            cells: CellList::with_cutoff(domain, cutoff),
            segments: Vec::new(),
            sorted: Sorted::default(),
            weights: Vec::new(),
            x_ref: Vec::new(),
            y_ref: Vec::new(),
            hot_per_block: Vec::new(),
            valid: false,
            cells_current: false,
            generation: 0,
        }
    }

    /// The skin in use [r_c].
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// The segments (one per thread at the last build).
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Number of particles at the last build (their slots are what the list holds).
    pub fn particle_count(&self) -> usize {
        self.x_ref.len()
    }

    /// Number of listed pairs.
    pub fn len(&self) -> usize {
        self.segments.iter().map(Segment::len).sum()
    }

    /// Whether the list holds no pairs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Rebuilds so far.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Marks the list stale (storage was permuted or replaced): the next `update` rebuilds.
    pub fn invalidate(&mut self) {
        self.valid = false;
        self.cells_current = false;
    }

    /// The permutation that sorts storage by this list's cells at positions (`x`, `y`): new slot
    /// k takes old slot `order[k]`. After permuting storage by it, call [`Self::storage_sorted`]
    /// before the positions change, and the next rebuild reuses this sort.
    pub fn sorting_order(&mut self, x: &[f64], y: &[f64]) -> &[u32] {
        self.cells.build(x, y);
        self.cells.cell_order()
    }

    /// Storage has just been permuted by [`Self::sorting_order`] (and nothing has moved): the
    /// list is stale, and its cells, relabelled, already sort the new storage for the rebuild.
    pub fn storage_sorted(&mut self) {
        self.invalidate();
        self.cells.relabel_as_sorted();
        self.cells_current = true;
    }

    /// Makes the list hold every pair within r_c at positions (`x`, `y`), rebuilding it if it is
    /// stale or the particles have moved too far since the last build (see
    /// [`Self::stale_after`]); returns whether it was rebuilt. The segments are built in
    /// parallel, one per rayon thread. Pairs of two particles of `silent` kinds (of `kind`) are
    /// left out: the model says they never interact.
    pub fn update<K: Kind>(
        &mut self,
        x: &[f64],
        y: &[f64],
        id: &[u32],
        kinds: (&[K], KindSet),
        domain: &Domain,
    ) -> bool {
        let stale = self.stale(x, y, domain);
        if stale {
            self.rebuild(x, y, id, kinds, domain);
        }
        stale
    }

    /// Rebuilds the list at positions (`x`, `y`) unconditionally (see [`Self::update`]).
    pub fn rebuild<K: Kind>(
        &mut self,
        x: &[f64],
        y: &[f64],
        id: &[u32],
        (kind, silent): (&[K], KindSet),
        domain: &Domain,
    ) {
        if !std::mem::take(&mut self.cells_current) {
            self.cells.build(x, y);
        }
        // Positions, ids and wall flags in cell order, so that the candidate loops read
        // contiguous memory.
        // The copies run in parallel chunks, with the positions kept for the displacement test.
        let order = self.cells.cell_order();
        let n = x.len();
        let sorted = &mut self.sorted;
        for v in [&mut sorted.x, &mut sorted.y, &mut self.x_ref, &mut self.y_ref] {
            v.resize(n, 0.0);
        }
        sorted.id.resize(n, 0);
        sorted.wall.resize(n, 0);
        let len = chunk_len(n);
        let targets = sorted.x.chunks_mut(len).zip(sorted.y.chunks_mut(len)).zip(sorted.id.chunks_mut(len));
        let targets = targets.zip(sorted.wall.chunks_mut(len)).zip(order.chunks(len));
        let references =
            self.x_ref.chunks_mut(len).zip(self.y_ref.chunks_mut(len)).zip(x.chunks(len)).zip(y.chunks(len));
        crate::engine::team::for_each(
            targets.zip(references),
            |(((((sx, sy), sid), swall), order), (((xr, yr), xc), yc))| {
                for (q, &k) in order.iter().enumerate() {
                    let k = k as usize;
                    sx[q] = x[k];
                    sy[q] = y[k];
                    sid[q] = id[k];
                    swall[q] = silent.contains(kind[k]) as u32;
                }
                xr.copy_from_slice(xc);
                yr.copy_from_slice(yc);
            },
        );
        // The cells are split between threads by the pairs they listed at the last build, or,
        // at the first build, by their candidate pairs.
        let parts = crate::engine::team::threads();
        if parts > 1 {
            let history = self.segments.iter().map(|s| s.listed.len()).sum::<usize>() == self.cells.cell_count();
            if history {
                self.weights.clear();
                self.weights.extend(self.segments.iter().flat_map(|s| s.listed.iter().map(|&n| n as u64)));
            } else {
                self.cells.candidate_weights(&self.sorted.wall, &mut self.weights);
            }
        }
        // Threads 2m and 2m + 1 share out the home cells of blocks 2m and 2m + 1 as they go.
        let blocks = self.cells.balanced_blocks(parts, &self.weights);
        self.segments.resize_with(blocks.len(), Segment::default);
        let duo_cells = |k: usize| blocks[k / 2 * 2].start..blocks[(k / 2 * 2 + 1).min(blocks.len() - 1)].end;
        let taken: ArrayVec<CachePadded<AtomicUsize>, { MAX_THREADS.div_ceil(2) }> =
            (0..blocks.len().div_ceil(2)).map(|_| Default::default()).collect();
        let (cells, sorted) = (&self.cells, &self.sorted);
        crate::engine::team::for_each(self.segments.iter_mut().enumerate(), |(k, segment)| {
            let duo = duo_cells(k);
            let claims = FromBothEnds::new(&taken[k / 2], duo.len(), CLAIM_CELLS, k % 2 == 1);
            segment.build(HomeShare { duo, claims, only: blocks.len() == 1 }, cells, sorted, domain);
        });
        self.valid = true;
        self.generation += 1;
    }

    /// Whether the next `update` at positions (`x`, `y`) will rebuild the list.
    pub fn stale(&mut self, x: &[f64], y: &[f64], domain: &Domain) -> bool {
        self.stale_after(self.drift(x, y, 0, domain), x, y, domain)
    }

    /// The bounding box of the displacements since the build of the particles in slots
    /// `offset..offset + x.len()`, at positions (`x`, `y`) (one chunk of all positions); empty
    /// when the list is stale for another reason. Chunks' boxes combine with [`Drift::union`].
    pub fn drift(&self, x: &[f64], y: &[f64], offset: usize, domain: &Domain) -> Drift {
        if !self.valid || offset + x.len() > self.x_ref.len() || y.len() != x.len() {
            return Drift::EMPTY;
        }
        let (x_ref, y_ref) = (&self.x_ref[offset..offset + x.len()], &self.y_ref[offset..offset + x.len()]);
        displacement_box(x, y, x_ref, y_ref, domain)
    }

    /// Whether the list must be rebuilt at positions (`x`, `y`), given `drift`, the bounding box
    /// of all displacements since the build (the union of [`Self::drift`] over chunks that
    /// cover every slot). Always true for skin 0.
    ///
    /// A pair left out of the list was at least r_c + skin apart at the build, and has come
    /// within r_c only if its separation has changed, by d_i - d_j, by more than the skin. As
    /// |d_i - d_j| <= |d_i - u| + |d_j - u| for any common vector u, no such pair can have both
    /// displacements within skin / 2 (less a rounding margin) of u, the centre of the box: a
    /// uniform drift (the mean flow) costs no rebuilds. Two tests, the second only when the
    /// first cannot decide:
    /// 1. when half the box's diagonal is below skin / 2, no displacement can reach it: the list
    ///    is kept;
    /// 2. each displacement is tested against skin / 2 from u, in parallel chunks, vectorised
    ///    block by block ([`count_beyond`]). Each particle beyond is tested against the
    ///    particles that can now be within r_c of it ([`LeftOut::within_cutoff`]): the list is
    ///    stale when one of them was left out, or when more than one particle in
    ///    [`HOT_PER_PARTICLE`] (and more than [`HOT_AT_LEAST`]) would have to be tested.
    ///
    /// Exact (minima, maxima and comparisons, with rounding margins on the side of a rebuild),
    /// so the answer does not depend on the thread count.
    pub fn stale_after(&mut self, drift: Drift, x: &[f64], y: &[f64], domain: &Domain) -> bool {
        if !self.valid || x.len() != self.x_ref.len() {
            return true;
        }
        let centre = drift.centre();
        let limit = 0.5 * self.skin * (1.0 - LIMIT_MARGIN);
        let limit2 = limit * limit;
        let half = (0.5 * (drift.hi.0 - drift.lo.0), 0.5 * (drift.hi.1 - drift.lo.1));
        // The margin covers the rounding of the centre and of the half diagonal.
        if half.0 * half.0 + half.1 * half.1 < limit2 * (1.0 - LIMIT_MARGIN) {
            return false;
        }
        let (x_ref, y_ref) = (&self.x_ref[..], &self.y_ref[..]);
        let pairs = LeftOut {
            cells: &self.cells,
            built: (x_ref, y_ref),
            now: (x, y),
            domain,
            cutoff2: self.cells.cutoff2(),
            centre,
            // No displacement lies further from u than the box's half diagonal.
            reach: 1.0 + (half.0 * half.0 + half.1 * half.1).sqrt(),
        };
        let (n, len) = (x.len(), chunk_len(x.len()));
        let blocks_per_chunk = len.div_ceil(STALE_BLOCK);
        self.hot_per_block.resize(n.div_ceil(len) * blocks_per_chunk, 0);
        let chunks = (0..n).step_by(len).map(|first| first..(first + len).min(n));
        let blocks = |slots: Range<usize>| {
            let end = slots.end;
            slots.step_by(STALE_BLOCK).map(move |first| first..(first + STALE_BLOCK).min(end))
        };
        // First how many lie beyond, block by block, so that no particle is tested when there
        // are too many (a chunk stops counting once it alone has too many).
        let most = n.div_ceil(HOT_PER_PARTICLE).max(HOT_AT_LEAST);
        let hot = crate::engine::team::map_reduce(
            chunks.clone().zip(self.hot_per_block.chunks_mut(blocks_per_chunk)),
            |(slots, hot_per_block)| {
                let mut hot = 0;
                for (b, count) in blocks(slots).zip(hot_per_block.iter_mut()) {
                    let (xb, yb, xr, yr) = (&x[b.clone()], &y[b.clone()], &x_ref[b.clone()], &y_ref[b]);
                    *count = count_beyond(xb, yb, xr, yr, centre, limit2, domain) as u32;
                    hot += *count as usize;
                    if hot > most {
                        break;
                    }
                }
                hot
            },
            || 0,
            |a, b| a + b,
        );
        if hot > most {
            return true;
        }
        let hot_per_block = &self.hot_per_block;
        crate::engine::team::map_reduce(
            chunks.zip(hot_per_block.chunks(blocks_per_chunk)),
            |(slots, hot_per_block)| {
                blocks(slots).zip(hot_per_block).any(|(b, &count)| {
                    count > 0
                        && b.into_iter().any(|i| {
                            distance2_from(centre, i, (x, y), (x_ref, y_ref), domain) >= limit2
                                && pairs.within_cutoff(i)
                        })
                })
            },
            || false,
            |a, b| a | b,
        )
    }
}

/// At most one particle in this many (but at least [`HOT_AT_LEAST`]) is tested against the
/// particles around it in [`PairList::stale_after`]; beyond, the list is rebuilt. Each
/// test visits 4 to 9 cells of the build, 2 to 3 times the candidates that a rebuild scans per
/// particle (in scalar arithmetic, where the rebuild's is vectorised): the tests cost at most a
/// few per cent of a rebuild.
const HOT_PER_PARTICLE: usize = 256;

/// See [`HOT_PER_PARTICLE`].
const HOT_AT_LEAST: usize = 16;

/// What [`PairList::stale_after`] reads to find a pair left out of the list and now within r_c.
struct LeftOut<'a> {
    /// The cells of the build.
    cells: &'a CellList,
    /// Positions at the build and now, by storage slot [r_c].
    built: (&'a [f64], &'a [f64]),
    now: (&'a [f64], &'a [f64]),
    domain: &'a Domain,
    /// The cells' squared cut-off: pairs closer at the build were listed (or are two walls,
    /// which carry nothing) [r_c^2].
    cutoff2: f64,
    /// u, the centre of the box of displacements [r_c].
    centre: (f64, f64),
    /// r_c plus the largest distance of a displacement from u [r_c].
    reach: f64,
}

impl LeftOut<'_> {
    /// Whether slot `i` and a particle left out of its pairs at the build (at least the cells'
    /// cut-off apart then) are now within r_c. A particle j now within r_c of i lay at the build
    /// within r_c + |d_j - u| <= `reach` of i's position now less u (as x_j(build) = x_j - d_j),
    /// so only the cells of the build that meet that square are searched: 2 x 2 to 3 x 3 cells
    /// while `reach` is below the cells' width. Both distance tests, and the square, leave a
    /// rounding margin on the side of a rebuild.
    fn within_cutoff(&self, i: usize) -> bool {
        let Self { cells, built: (x_ref, y_ref), now: (x, y), domain, cutoff2, centre, reach } = *self;
        let (listed2, within2) = (cutoff2 * (1.0 - LIMIT_MARGIN), 1.0 + LIMIT_MARGIN);
        let order = cells.cell_order();
        let around = (x[i] - centre.0, y[i] - centre.1);
        cells.any_cell_near(around, reach * (1.0 + LIMIT_MARGIN) + ROUNDING_REACH, |c| {
            cells.cell_range(c).any(|q| {
                let j = order[q] as usize;
                let (dx, dy) = offset((x[j], y[j]), (x[i], y[i]), domain);
                dx * dx + dy * dy < within2 && j != i && {
                    let (bx, by) = offset((x_ref[j], y_ref[j]), (x_ref[i], y_ref[i]), domain);
                    bx * bx + by * by >= listed2
                }
            })
        })
    }
}

/// Absolute margin on the square that [`LeftOut::within_cutoff`] searches [r_c]: far more than
/// the rounding of positions near a cell's edge (~1e-15) and far less than a cell.
const ROUNDING_REACH: f64 = 1e-6;

/// The bounding box of particle displacements since a pair-list build [r_c]; see
/// [`PairList::drift`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drift {
    /// Smallest displacement along x and along y.
    lo: (f64, f64),
    /// Largest displacement along x and along y.
    hi: (f64, f64),
}

/// The bounding box of the displacements (minimum image) from (`x_ref`, `y_ref`) to (`x`, `y`)
/// [r_c], compiled for the widest vectors the CPU offers (min and max are exact, so every
/// version and every grouping gives the same box; NaN is passed over).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn displacement_box(x: &[f64], y: &[f64], x_ref: &[f64], y_ref: &[f64], domain: &Domain) -> Drift {
    let n = x.len();
    let (y, x_ref, y_ref) = (&y[..n], &x_ref[..n], &y_ref[..n]);
    // Minima and maxima in lanes, so that the loop vectorises instead of waiting on one running
    // minimum per particle; as selects (x86's MINPD and MAXPD), which pass over NaN as `f64::min`
    // does (a displacement that is NaN is never smaller or larger).
    let (mut lo_x, mut lo_y) = ([f64::INFINITY; BOX_LANES], [f64::INFINITY; BOX_LANES]);
    let (mut hi_x, mut hi_y) = ([f64::NEG_INFINITY; BOX_LANES], [f64::NEG_INFINITY; BOX_LANES]);
    let whole = n - n % BOX_LANES;
    let blocks = x[..whole].as_chunks::<BOX_LANES>().0.iter().zip(y[..whole].as_chunks::<BOX_LANES>().0);
    let references = x_ref[..whole].as_chunks::<BOX_LANES>().0.iter().zip(y_ref[..whole].as_chunks::<BOX_LANES>().0);
    for ((x, y), (x_ref, y_ref)) in blocks.zip(references) {
        for l in 0..BOX_LANES {
            let (dx, dy) = offset((x[l], y[l]), (x_ref[l], y_ref[l]), domain);
            lo_x[l] = if dx < lo_x[l] { dx } else { lo_x[l] };
            hi_x[l] = if dx > hi_x[l] { dx } else { hi_x[l] };
            lo_y[l] = if dy < lo_y[l] { dy } else { lo_y[l] };
            hi_y[l] = if dy > hi_y[l] { dy } else { hi_y[l] };
        }
    }
    let mut d = Drift::EMPTY;
    for l in 0..BOX_LANES {
        d = d.union(Drift { lo: (lo_x[l], lo_y[l]), hi: (hi_x[l], hi_y[l]) });
    }
    for k in whole..n {
        let (dx, dy) = displacement(k, (x, y), (x_ref, y_ref), domain);
        d = d.union(Drift { lo: (dx, dy), hi: (dx, dy) });
    }
    d
}

/// Lanes of the minima and maxima of [`displacement_box`].
const BOX_LANES: usize = 4;

/// The displacement (minimum image) of slot `k` from (`x_ref`, `y_ref`) to (`x`, `y`) [r_c].
#[inline(always)]
fn displacement(k: usize, (x, y): (&[f64], &[f64]), (x_ref, y_ref): (&[f64], &[f64]), domain: &Domain) -> (f64, f64) {
    offset((x[k], y[k]), (x_ref[k], y_ref[k]), domain)
}

/// The displacement (minimum image) from `reference` to `position` [r_c]: the one arithmetic of
/// [`displacement_box`] and [`count_beyond`].
#[inline(always)]
fn offset(position: (f64, f64), reference: (f64, f64), domain: &Domain) -> (f64, f64) {
    (domain.image_x(position.0 - reference.0), domain.image_y(position.1 - reference.1))
}

/// Particles per block of the test of each displacement in [`PairList::stale_after`].
const STALE_BLOCK: usize = 256;

/// The squared distance [r_c^2] of the displacement of slot `k` ([`displacement`]) from `centre`.
#[inline(always)]
fn distance2_from(
    centre: (f64, f64),
    k: usize,
    (x, y): (&[f64], &[f64]),
    (x_ref, y_ref): (&[f64], &[f64]),
    domain: &Domain,
) -> f64 {
    let (dx, dy) = displacement(k, (x, y), (x_ref, y_ref), domain);
    let (ux, uy) = (dx - centre.0, dy - centre.1);
    ux * ux + uy * uy
}

/// How many displacements (minimum image) from (`x_ref`, `y_ref`) to (`x`, `y`) lie at a squared
/// distance of `limit2` [r_c^2] or more from `centre` [r_c], compiled for the widest vectors the
/// CPU offers (counts in lanes).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn count_beyond(
    x: &[f64],
    y: &[f64],
    x_ref: &[f64],
    y_ref: &[f64],
    centre: (f64, f64),
    limit2: f64,
    domain: &Domain,
) -> usize {
    let n = x.len();
    let (y, x_ref, y_ref) = (&y[..n], &x_ref[..n], &y_ref[..n]);
    let beyond = |k: usize| (distance2_from(centre, k, (x, y), (x_ref, y_ref), domain) >= limit2) as u64;
    const LANES: usize = 8;
    let mut lanes = [0u64; LANES];
    let whole = n - n % LANES;
    for first in (0..whole).step_by(LANES) {
        for (l, lane) in lanes.iter_mut().enumerate() {
            *lane += beyond(first + l);
        }
    }
    ((whole..n).map(beyond).sum::<u64>() + lanes.iter().sum::<u64>()) as usize
}

impl Drift {
    /// The box of no displacements.
    pub const EMPTY: Drift = Drift { lo: (f64::INFINITY, f64::INFINITY), hi: (f64::NEG_INFINITY, f64::NEG_INFINITY) };

    /// The centre of the box [r_c].
    fn centre(self) -> (f64, f64) {
        (0.5 * (self.lo.0 + self.hi.0), 0.5 * (self.lo.1 + self.hi.1))
    }

    /// The box of the displacements of both (exact: minima and maxima).
    pub fn union(self, other: Drift) -> Drift {
        Drift {
            lo: (self.lo.0.min(other.lo.0), self.lo.1.min(other.lo.1)),
            hi: (self.hi.0.max(other.hi.0), self.hi.1.max(other.hi.1)),
        }
    }
}

impl Default for Drift {
    /// [`Drift::EMPTY`].
    fn default() -> Drift {
        Drift::EMPTY
    }
}

/// The listed pairs within r_c at positions (`x`, `y`), as sorted (smaller id, larger id): what
/// the tests and the `neighbours` validation case compare with the brute-force pairs.
pub fn listed_pairs_within_cutoff(list: &PairList, x: &[f64], y: &[f64], id: &[u32], d: &Domain) -> Vec<(u32, u32)> {
    let mut pairs: Vec<(u32, u32)> = list
        .segments()
        .iter()
        .flat_map(|s| (0..s.len()).map(|k| s.entry(k)))
        .filter(|&(a, b)| {
            let dx = d.image_x(x[a] - x[b]);
            let dy = d.image_y(y[a] - y[b]);
            dx * dx + dy * dy < 1.0
        })
        .map(|(a, b)| (id[a], id[b]))
        .collect();
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::cells::{brute_force_pairs, cell_list_pairs};

    /// Kinds in these tests: fluid, and walls, whose pairs with each other are left out.
    const FLUID: u8 = 0;
    const WALL: u8 = 2;
    fn walls() -> KindSet {
        KindSet::of(|k| k == WALL)
    }
    use rand::{RngExt, SeedableRng};

    fn within_cutoff(list: &PairList, x: &[f64], y: &[f64], id: &[u32], d: &Domain) -> Vec<(u32, u32)> {
        listed_pairs_within_cutoff(list, x, y, id, d)
    }

    /// Random walk of every point by steps of up to `step` until the list rebuilds: at every
    /// stage the listed pairs within r_c are the brute-force pairs, and entries are oriented
    /// smaller id first.
    #[test]
    fn list_holds_every_pair_within_the_cutoff_until_it_rebuilds() {
        for d in [
            Domain { lx: 12.3, y0: -1.0, ly: 7.5, periodic_y: false },
            Domain { lx: 9.0, y0: 0.0, ly: 6.2, periodic_y: true },
            Domain { lx: 3.5, y0: 0.0, ly: 3.2, periodic_y: true },
        ] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let n = (4.0 * d.lx * d.ly) as usize;
            let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
            let mut y: Vec<f64> = (0..n).map(|_| d.y0 + rng.random::<f64>() * d.ly).collect();
            let id: Vec<u32> = (0..n as u32).rev().collect();
            let kind = vec![FLUID; n];
            let mut list = PairList::new(&d, 0.3);
            let mut rebuilds = 0;
            for _ in 0..40 {
                if list.update(&x, &y, &id, (&kind, walls()), &d) {
                    rebuilds += 1;
                }
                for s in list.segments() {
                    assert!((0..s.len()).all(|k| id[s.entry(k).0] < id[s.entry(k).1]));
                    // The pairs per home cell (the next split's weights) add up to the segment.
                    assert_eq!(s.listed.len(), s.homes.len());
                    assert_eq!(s.listed.iter().map(|&n| n as usize).sum::<usize>(), s.len());
                }
                assert_eq!(within_cutoff(&list, &x, &y, &id, &d), brute_force_pairs(&x, &y, &id, &d));
                for k in 0..n {
                    x[k] = (x[k] + 0.04 * (rng.random::<f64>() - 0.5)).rem_euclid(d.lx);
                    let yk = y[k] + 0.04 * (rng.random::<f64>() - 0.5);
                    y[k] = if d.periodic_y { d.y0 + (yk - d.y0).rem_euclid(d.ly) } else { yk.clamp(d.y0, d.y0 + d.ly) };
                }
            }
            assert!(rebuilds > 1 && rebuilds < 40, "{rebuilds} rebuilds in 40 updates");
        }
    }

    /// Random points at density 4 in `d` (seeded by `seed`), with ids scrambled from storage
    /// order, and the layer of width 1 above `d.y0` made of walls.
    fn points_with_walls(d: &Domain, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<u32>, Vec<u8>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = (4.0 * d.lx * d.ly) as usize;
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let y: Vec<f64> = (0..n).map(|_| d.y0 + rng.random::<f64>() * d.ly).collect();
        let id: Vec<u32> = (0..n as u32).map(|k| (k * 7919) % n as u32).collect();
        let kind = y.iter().map(|&y| if y < d.y0 + 1.0 { WALL } else { FLUID }).collect();
        (x, y, id, kind)
    }

    /// The AVX-512 candidate loop lists exactly the pairs of the scalar loop, in the same order,
    /// with walls (left out in pairs) and without, in a periodic box and a bounded one.
    #[test]
    fn simd_candidate_loop_lists_the_scalar_pairs() {
        if !crate::engine::simd::avx512_available() {
            eprintln!("no AVX-512 on this CPU: the scalar candidate loop is the only one");
            return;
        }
        for d in [
            Domain { lx: 12.3, y0: -1.0, ly: 7.5, periodic_y: false },
            Domain { lx: 9.0, y0: 0.0, ly: 6.2, periodic_y: true },
        ] {
            let (x, y, id, kind) = points_with_walls(&d, 5);
            let mut list = PairList::new(&d, 0.3);
            list.rebuild(&x, &y, &id, (&kind, walls()), &d);
            assert!(!list.is_empty());
            for segment in &list.segments {
                // The segment's home cells listed by the scalar loop, by a worker alone (on
                // rayon one worker of the duo may have taken every cell).
                let (mut scalar, taken) = (Segment::default(), AtomicUsize::new(0));
                let homes = segment.homes.clone();
                let claims = FromBothEnds::new(&taken, homes.len(), CLAIM_CELLS, false);
                let share = HomeShare { duo: homes, claims, only: list.segments.len() == 1 };
                scalar.build_with(share, &list.cells, &list.sorted, &d, candidates_scalar);
                assert_eq!(scalar.len, segment.len);
                assert_eq!(scalar.entries(0..scalar.len), segment.entries(0..segment.len));
                assert_eq!(scalar.window, segment.window);
                assert_eq!(scalar.listed, segment.listed);
            }
        }
    }

    /// The two workers of a duo share out a build's home cells: whoever takes which claims (one
    /// worker every one, from the front or from the back, or both at once), their segments hold
    /// the entries and per-cell counts of one worker alone listing every cell, split at the
    /// meeting point, in cell order, with block windows around their blocks' slots. The
    /// second worker's entries, filled from the end, grow past its vectors' first size.
    #[test]
    fn a_duo_shares_out_the_cells_of_a_build_and_lists_them_in_cell_order() {
        let d = Domain { lx: 30.3, y0: -1.0, ly: 12.5, periodic_y: false };
        let (x, y, id, kind) = points_with_walls(&d, 13);
        let mut list = PairList::new(&d, 0.3);
        list.rebuild(&x, &y, &id, (&kind, walls()), &d);
        let (cells, sorted) = (&list.cells, &list.sorted);
        let all = 0..cells.cell_count();
        let build = |segment: &mut Segment, taken: &AtomicUsize, from_back: bool| {
            let claims = FromBothEnds::new(taken, all.len(), CLAIM_CELLS, from_back);
            segment.build(HomeShare { duo: all.clone(), claims, only: false }, cells, sorted, &d)
        };
        let mut alone = Segment::default();
        build(&mut alone, &AtomicUsize::new(0), false);
        assert!(alone.len > 10 * BLOCK);
        for order in ["front first", "back first", "together"] {
            let (mut front, mut back, taken) = (Segment::default(), Segment::default(), AtomicUsize::new(0));
            match order {
                "front first" => {
                    build(&mut front, &taken, false);
                    build(&mut back, &taken, true);
                }
                "back first" => {
                    build(&mut back, &taken, true);
                    build(&mut front, &taken, false);
                }
                _ => std::thread::scope(|scope| {
                    scope.spawn(|| build(&mut front, &taken, false));
                    build(&mut back, &taken, true);
                }),
            }
            assert_eq!(front.homes.start, 0, "{order}");
            assert_eq!((front.homes.end, back.homes.end), (back.homes.start, all.end), "{order}");
            assert_eq!(front.len + back.len, alone.len, "{order}");
            let [a, b] = alone.entries(0..alone.len);
            let [ff, fs] = front.entries(0..front.len);
            let [bf, bs] = back.entries(0..back.len);
            assert_eq!([ff, bf].concat(), a, "{order}");
            assert_eq!([fs, bs].concat(), b, "{order}");
            assert_eq!([&front.listed[..], &back.listed[..]].concat(), alone.listed, "{order}");
            for segment in [&front, &back] {
                assert_eq!(segment.block_windows.len(), segment.block_count(), "{order}");
                for k in 0..segment.block_count() {
                    let [f, s] = segment.entries(segment.block(k));
                    let lo = f.iter().chain(s).min().copied().expect("a block holds pairs") as usize;
                    let hi = f.iter().chain(s).max().copied().expect("a block holds pairs") as usize;
                    assert_eq!(segment.block_window(k), lo..hi + 1, "{order}, block {k}");
                }
            }
            if order == "back first" {
                assert_eq!((back.homes.clone(), back.offset + back.len), (all.clone(), back.first.len()));
            }
        }
    }

    /// Storage permuted by the list's own sorting order: the rebuild that reuses that sort
    /// lists the brute-force pairs, with the slots of the new storage, and the storage is in
    /// cell order (the build's sorted copy is the storage itself).
    #[test]
    fn rebuild_after_sorting_storage_by_the_list_cells_lists_the_brute_force_pairs() {
        let d = Domain { lx: 12.3, y0: -1.0, ly: 7.5, periodic_y: false };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let n = (4.0 * d.lx * d.ly) as usize;
        let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let mut y: Vec<f64> = (0..n).map(|_| d.y0 + rng.random::<f64>() * d.ly).collect();
        let mut id: Vec<u32> = (0..n as u32).map(|k| (k * 7919) % n as u32).collect();
        let kind = vec![FLUID; n];
        let mut list = PairList::new(&d, 0.3);
        list.rebuild(&x, &y, &id, (&kind, walls()), &d);
        let order = list.sorting_order(&x, &y).to_vec();
        assert_ne!(order, (0..n as u32).collect::<Vec<_>>(), "random points start unsorted");
        let permute = |v: &[f64]| order.iter().map(|&k| v[k as usize]).collect::<Vec<f64>>();
        (x, y) = (permute(&x), permute(&y));
        id = order.iter().map(|&k| id[k as usize]).collect();
        list.storage_sorted();
        assert!(list.stale(&x, &y, &d), "the permuted storage needs a new list");
        list.rebuild(&x, &y, &id, (&kind, walls()), &d);
        assert_eq!(list.sorted.x, x);
        assert_eq!(within_cutoff(&list, &x, &y, &id, &d), brute_force_pairs(&x, &y, &id, &d));
    }

    #[test]
    fn small_box_falls_back_to_a_smaller_skin() {
        let d = Domain { lx: 3.0, y0: 0.0, ly: 3.0, periodic_y: true };
        assert_eq!(PairList::new(&d, 0.3).skin(), 0.0);
        let d = Domain { lx: 3.6, y0: 0.0, ly: 30.0, periodic_y: true };
        assert!((PairList::new(&d, 0.3).skin() - 0.2).abs() < 1e-9);
    }

    #[test]
    fn skin_zero_rebuilds_every_update_and_matches_the_cell_list() {
        let d = Domain { lx: 8.0, y0: 0.0, ly: 5.0, periodic_y: true };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let x: Vec<f64> = (0..160).map(|_| rng.random::<f64>() * d.lx).collect();
        let y: Vec<f64> = (0..160).map(|_| rng.random::<f64>() * d.ly).collect();
        let id: Vec<u32> = (0..160).collect();
        let kind = vec![FLUID; 160];
        let mut list = PairList::new(&d, 0.0);
        assert!(list.update(&x, &y, &id, (&kind, walls()), &d));
        assert!(list.update(&x, &y, &id, (&kind, walls()), &d));
        let mut cells = CellList::new(&d);
        cells.build(&x, &y);
        assert_eq!(within_cutoff(&list, &x, &y, &id, &d), cell_list_pairs(&cells, &x, &y, &id, &d));
    }

    /// The lanes of `displacement_box` give the box of a plain fold of `f64::min` and `f64::max`
    /// over the wrapped displacements, a NaN passed over, for lengths that are and are not a
    /// multiple of the lanes.
    #[test]
    fn the_box_of_displacements_in_lanes_is_the_box_of_a_plain_fold() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for (d, n) in [
            (Domain { lx: 12.0, y0: -1.0, ly: 8.0, periodic_y: false }, 4 * 37 + 3),
            (Domain { lx: 9.0, y0: 0.0, ly: 9.0, periodic_y: true }, 5),
        ] {
            let x_ref: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
            let y_ref: Vec<f64> = (0..n).map(|_| d.y0 + rng.random::<f64>() * d.ly).collect();
            // Moves of up to 0.2, wrapped into the box, and one NaN, which the box passes over.
            let wrap = |v: f64, l: f64| v.rem_euclid(l);
            let mut x: Vec<f64> = x_ref.iter().map(|&v| wrap(v + 0.4 * rng.random::<f64>() - 0.2, d.lx)).collect();
            let y: Vec<f64> = y_ref
                .iter()
                .map(|&v| {
                    if d.periodic_y {
                        d.y0 + wrap(v - d.y0 + 0.4 * rng.random::<f64>() - 0.2, d.ly)
                    } else {
                        v + 0.4 * rng.random::<f64>() - 0.2
                    }
                })
                .collect();
            x[n / 2] = f64::NAN;
            let mut plain = Drift::EMPTY;
            for k in 0..n {
                let (dx, dy) = displacement(k, (&x, &y), (&x_ref, &y_ref), &d);
                plain = Drift {
                    lo: (plain.lo.0.min(dx), plain.lo.1.min(dy)),
                    hi: (plain.hi.0.max(dx), plain.hi.1.max(dy)),
                };
            }
            // The minimum image undoes the wrap: every displacement is within the moves.
            assert!(plain.lo.0 >= -0.2 && plain.hi.0 <= 0.2 && plain.lo.0 < plain.hi.0, "{plain:?}");
            assert_eq!(displacement_box(&x, &y, &x_ref, &y_ref, &d), plain);
        }
    }

    /// Four displacements of 0.4 skin along +x, -x, +y and -y (in different blocks of the test
    /// of each displacement, the last in the short last block) span a box whose half diagonal,
    /// 0.57 skin, passes skin / 2: then each displacement is tested against skin / 2 from the
    /// box's centre (here 0), and the list stays valid. Each of the four has a partner 1.35
    /// ahead (not listed). When one of them moves 0.8 skin instead, wherever it is, it is tested
    /// against the particles around it, and the list is kept and still holds every pair within
    /// r_c; when it moves 1.25 skin, 0.03 past r_c + skin - r_c = skin towards its partner, the
    /// list is stale.
    #[test]
    fn a_displacement_is_tested_against_half_the_skin_then_against_its_neighbours() {
        let d = Domain { lx: 40.0, y0: 0.0, ly: 40.0, periodic_y: true };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 3 * STALE_BLOCK + 100;
        let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let mut y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.ly).collect();
        let moved =
            [(3, (1.0, 0.0)), (STALE_BLOCK + 7, (-1.0, 0.0)), (2 * STALE_BLOCK, (0.0, 1.0)), (n - 1, (0.0, -1.0))];
        for &(k, (ux, uy)) in &moved {
            x.push((x[k] + 1.35 * ux).rem_euclid(d.lx));
            y.push((y[k] + 1.35 * uy).rem_euclid(d.ly));
        }
        let id: Vec<u32> = (0..x.len() as u32).collect();
        let mut list = PairList::new(&d, 0.3);
        assert!(list.update(&x, &y, &id, (&vec![FLUID; x.len()], walls()), &d));
        let skin = list.skin();
        let displaced = |far: Option<(usize, f64)>| {
            let (mut x, mut y) = (x.clone(), y.clone());
            for &(k, (ux, uy)) in &moved {
                let step = match far {
                    Some((j, length)) if j == k => length * skin,
                    _ => 0.4 * skin,
                };
                x[k] = (x[k] + step * ux).rem_euclid(d.lx);
                y[k] = (y[k] + step * uy).rem_euclid(d.ly);
            }
            (x, y)
        };
        let complete = |x: &[f64], y: &[f64], list: &PairList| {
            assert_eq!(within_cutoff(list, x, y, &id, &d), brute_force_pairs(x, y, &id, &d));
        };
        let (x0, y0) = displaced(None);
        assert!(!list.stale(&x0, &y0, &d));
        for &(k, _) in &moved {
            let (xk, yk) = displaced(Some((k, 0.8)));
            assert!(!list.stale(&xk, &yk, &d), "slot {k} 0.8 skin from its neighbours");
            complete(&xk, &yk, &list);
            let (xk, yk) = displaced(Some((k, 1.25)));
            assert!(list.stale(&xk, &yk, &d), "slot {k} within r_c of its partner");
        }
    }

    /// 20 displacements beyond skin / 2, all in the first half of the slots (one chunk's worth
    /// on two threads), with no pair left out now within r_c: below the cap on the particles
    /// tested one by one (32 for these 8,192 particles), so the list is kept on one thread and on
    /// two alike, although 20 is more than a sixteenth of each half. With 40 more in the second
    /// half the cap is passed and the list is stale, again on both.
    #[test]
    fn the_decision_does_not_depend_on_the_thread_count() {
        let d = Domain { lx: 64.0, y0: 0.0, ly: 32.0, periodic_y: true };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let n = 8192;
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.ly).collect();
        let id: Vec<u32> = (0..n as u32).collect();
        let kind = vec![FLUID; n];
        let decide = |threads: usize, moved: &[usize]| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            pool.install(|| {
                let mut list = PairList::new(&d, 0.3);
                assert!(list.update(&x, &y, &id, (&kind, walls()), &d));
                let (mut x, y) = (x.clone(), y.clone());
                // Opposite displacements of 0.18, so that the box's centre stays at 0 and the
                // particles that have not moved stay within skin / 2 of it.
                for (k, &slot) in moved.iter().enumerate() {
                    let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                    x[slot] = (x[slot] + sign * 0.18).rem_euclid(d.lx);
                }
                let stale = list.stale(&x, &y, &d);
                if !stale {
                    assert_eq!(within_cutoff(&list, &x, &y, &id, &d), brute_force_pairs(&x, &y, &id, &d));
                }
                stale
            })
        };
        let few: Vec<usize> = (0..20).map(|k| 97 * k).collect();
        assert!(few.iter().all(|&k| k < n / 2));
        assert!(!decide(1, &few) && !decide(2, &few));
        let many: Vec<usize> = few.iter().copied().chain((0..40).map(|k| n / 2 + 97 * k)).collect();
        assert!(decide(1, &many) && decide(2, &many));
    }

    /// Two particles in cells of the build two apart (along x, then along y), 1.35 apart and so
    /// not listed, each moved 0.19 towards the other: they are now within r_c, and the list is
    /// stale.
    #[test]
    fn a_pair_two_cells_apart_that_closes_in_makes_the_list_stale() {
        let d = Domain { lx: 20.0, y0: 0.0, ly: 20.0, periodic_y: false };
        let mut list = PairList::new(&d, 0.3);
        let width = d.lx / (list.cells.cell_count() / list.cells.rows()) as f64;
        assert!(width >= 1.3 && (d.ly / list.cells.rows() as f64 - width).abs() < 1e-12);
        let id = [0, 1];
        for along_x in [true, false] {
            // Near the far edge of cell 3 and the near edge of cell 5, in the middle of a row.
            let (a, b, middle) = (4.0 * width - 0.01, 5.0 * width + 0.01, 5.5 * width);
            let (mut x, mut y) = if along_x { ([a, b], [middle; 2]) } else { ([middle; 2], [a, b]) };
            list.invalidate();
            assert!(list.update(&x, &y, &id, (&[FLUID; 2], walls()), &d));
            assert!(list.is_empty(), "not within r_c + skin");
            let closing = if along_x { &mut x } else { &mut y };
            (closing[0], closing[1]) = (closing[0] + 0.19, closing[1] - 0.19);
            assert_eq!(brute_force_pairs(&x, &y, &id, &d), vec![(0, 1)]);
            assert!(list.stale(&x, &y, &d), "closing in along {}", if along_x { "x" } else { "y" });
        }
    }

    /// A particle moved 3.2 towards one 4.1 away, three cells of the build further along x: the
    /// pair is now within r_c, and the list is stale (the search reaches r_c + 1.6 from the
    /// particle's position less the box's centre, 1.6 along x).
    #[test]
    fn a_particle_that_moves_several_cells_makes_the_list_stale() {
        let d = Domain { lx: 20.0, y0: 0.0, ly: 20.0, periodic_y: false };
        let mut list = PairList::new(&d, 0.3);
        let width = d.lx / (list.cells.cell_count() / list.cells.rows()) as f64;
        let (mut x, y) = ([2.5 * width, 2.5 * width + 4.1], [10.0; 2]);
        assert_eq!(list.cells.cell_index(x[1], y[1]) - list.cells.cell_index(x[0], y[0]), 3);
        let id = [0, 1];
        assert!(list.update(&x, &y, &id, (&[FLUID; 2], walls()), &d));
        x[0] += 3.2;
        assert_eq!(brute_force_pairs(&x, &y, &id, &d), vec![(0, 1)]);
        assert!(list.stale(&x, &y, &d));
    }

    /// A shear d_x = 0.01 y / W per update across a bounded box W = 40 high, with random jitter:
    /// after each of 60 updates the list holds every pair within r_c, and it is rebuilt less
    /// often than a test of each displacement against skin / 2 alone would rebuild it.
    #[test]
    fn a_list_kept_beyond_half_the_skin_holds_every_pair_within_the_cutoff() {
        let d = Domain { lx: 40.0, y0: 0.0, ly: 40.0, periodic_y: false };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = (2.0 * d.lx * d.ly) as usize;
        let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let mut y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.ly).collect();
        let id: Vec<u32> = (0..n as u32).collect();
        let kind = vec![FLUID; n];
        let mut list = PairList::new(&d, 0.3);
        let (mut rebuilds, mut beyond_half_skin) = (0, 0);
        for _ in 0..60 {
            let half_skin_alone = list.valid && {
                let centre = list.drift(&x, &y, 0, &d).centre();
                count_beyond(&x, &y, &list.x_ref, &list.y_ref, centre, 0.25 * list.skin() * list.skin(), &d) > 0
            };
            beyond_half_skin += half_skin_alone as usize;
            if list.update(&x, &y, &id, (&kind, walls()), &d) {
                rebuilds += 1;
            }
            assert_eq!(within_cutoff(&list, &x, &y, &id, &d), brute_force_pairs(&x, &y, &id, &d));
            for k in 0..n {
                x[k] = (x[k] + 0.01 * y[k] / d.ly + 0.03 * (rng.random::<f64>() - 0.5)).rem_euclid(d.lx);
                y[k] = (y[k] + 0.03 * (rng.random::<f64>() - 0.5)).clamp(d.y0, d.y0 + d.ly);
            }
        }
        // The first update builds the list.
        assert!(
            rebuilds > 2 && rebuilds - 1 < beyond_half_skin,
            "{rebuilds} rebuilds, {beyond_half_skin} updates beyond skin / 2"
        );
    }
}
