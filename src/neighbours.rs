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

use multiversion::multiversion;
use std::ops::Range;

use crate::cells::{CellList, Domain, min_image};
use crate::state::{ParticleKind, chunk_len};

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
    use crate::simd::image_avx512;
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
        let lanes: __mmask8 = if left >= 8 { 0xff } else { (1u8 << left) - 1 };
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
    /// The home cells (indices, row by row), a block of [`CellList::balanced_blocks`].
    homes: Range<usize>,
    /// Pairs listed per home cell at this build: the weights of the cells when the next rebuild
    /// splits them between threads (particles move little between builds).
    listed: Vec<u32>,
    /// Slots of the smaller-id and of the larger-id particle of each pair.
    first: Vec<u32>,
    second: Vec<u32>,
    /// Entries of the two vectors above that are valid (they only grow).
    len: usize,
    /// The smallest range of slots the pairs touch; every slot when this is the only segment.
    window: Range<usize>,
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

    /// Slots (smaller-id particle, larger-id particle) of pair `k`.
    #[inline]
    pub fn entry(&self, k: usize) -> (usize, usize) {
        (self.first[k] as usize, self.second[k] as usize)
    }

    /// Slots of the smaller-id and of the larger-id particle of pairs `range` (two slices of
    /// equal length).
    #[inline]
    pub fn entries(&self, range: Range<usize>) -> [&[u32]; 2] {
        [&self.first[range.clone()], &self.second[range]]
    }

    /// Lists the candidate pairs of this segment's home cells within the cells' cut-off, leaving out
    /// wall-wall pairs, with the AVX-512 candidate loop where the CPU has it (same list).
    fn build(&mut self, cells: &CellList, sorted: &Sorted, domain: &Domain) {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::avx512_available() {
            // SAFETY: AVX-512F and VL were detected.
            unsafe { self.build_avx512(cells, sorted, domain) };
            return;
        }
        self.build_with(cells, sorted, domain, candidates_scalar);
    }

    /// [`Self::build`] with the AVX-512 candidate loop.
    ///
    /// # Safety
    /// The CPU must support AVX-512F and AVX-512VL.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl")]
    unsafe fn build_avx512(&mut self, cells: &CellList, sorted: &Sorted, domain: &Domain) {
        // SAFETY: the features are enabled here; the room is provided by `build_with`.
        self.build_with(cells, sorted, domain, |scan, i, js, f, g, n| unsafe {
            candidates_avx512(scan, i, js, f, g, n)
        });
    }

    /// The build with candidate loop `candidates` ([`candidates_scalar`] or its SIMD twin). For
    /// each home cell, the neighbour ranges that are adjacent in cell order are merged, so that
    /// each particle scans a few long runs: the rest of its cell followed by the right neighbour,
    /// and the three cells above.
    #[inline(always)]
    fn build_with(
        &mut self,
        cells: &CellList,
        sorted: &Sorted,
        domain: &Domain,
        candidates: impl Fn(&Scan, usize, Range<usize>, &mut [u32], &mut [u32], usize) -> usize,
    ) {
        let scan = Scan { sorted, order: cells.cell_order(), reach: Reach::new(domain, cells.cutoff2()) };
        let mut count = 0;
        self.listed.clear();
        cells.for_each_home_cell(self.homes.clone(), |home, others| {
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
            if self.first.len() < most {
                let grown = most.max(2 * self.first.len());
                self.first.resize(grown, 0);
                self.second.resize(grown, 0);
            }
            for i in home {
                count = candidates(&scan, i, i + 1..tail_end, &mut self.first, &mut self.second, count);
                for r in runs {
                    count = candidates(&scan, i, r.clone(), &mut self.first, &mut self.second, count);
                }
            }
            self.listed.push((count - before) as u32);
        });
        self.len = count;
        if self.homes == (0..cells.cell_count()) {
            // The only segment: its window is every slot, without reading the entries back.
            self.window = if count == 0 { 0..0 } else { 0..cells.cell_order().len() };
            return;
        }
        let (mut lo, mut hi) = (u32::MAX, 0u32);
        for k in 0..count {
            lo = lo.min(self.first[k].min(self.second[k]));
            hi = hi.max(self.first[k].max(self.second[k]));
        }
        self.window = if lo > hi { 0..0 } else { lo as usize..hi as usize + 1 };
    }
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
    /// Scratch of the local test of [`Self::stale_after`]: the box of the displacements in each
    /// cell, and the union of those boxes over each cell's row window of 5 cells [r_c].
    cell_drift: Vec<Drift>,
    row_drift: Vec<Drift>,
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
            cell_drift: Vec::new(),
            row_drift: Vec::new(),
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
    /// parallel, one per rayon thread. Wall-wall pairs are left out: walls carry neither force
    /// nor substrate.
    pub fn update(&mut self, x: &[f64], y: &[f64], id: &[u32], kind: &[ParticleKind], domain: &Domain) -> bool {
        let stale = self.stale(x, y, domain);
        if stale {
            self.rebuild(x, y, id, kind, domain);
        }
        stale
    }

    /// Rebuilds the list at positions (`x`, `y`) unconditionally (see [`Self::update`]).
    pub fn rebuild(&mut self, x: &[f64], y: &[f64], id: &[u32], kind: &[ParticleKind], domain: &Domain) {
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
        crate::team::for_each(targets.zip(references), |(((((sx, sy), sid), swall), order), (((xr, yr), xc), yc))| {
            for (q, &k) in order.iter().enumerate() {
                let k = k as usize;
                sx[q] = x[k];
                sy[q] = y[k];
                sid[q] = id[k];
                swall[q] = (kind[k] == ParticleKind::Wall) as u32;
            }
            xr.copy_from_slice(xc);
            yr.copy_from_slice(yc);
        });
        // The cells are split between threads by the pairs they listed at the last build, or,
        // at the first build, by their candidate pairs.
        let parts = crate::team::threads();
        if parts > 1 {
            let history = self.segments.iter().map(|s| s.listed.len()).sum::<usize>() == self.cells.cell_count();
            if history {
                self.weights.clear();
                self.weights.extend(self.segments.iter().flat_map(|s| s.listed.iter().map(|&n| n as u64)));
            } else {
                self.cells.candidate_weights(&self.sorted.wall, &mut self.weights);
            }
        }
        let blocks = self.cells.balanced_blocks(parts, &self.weights);
        self.segments.resize_with(blocks.len(), Segment::default);
        for (segment, homes) in self.segments.iter_mut().zip(blocks) {
            segment.homes = homes;
        }
        let (cells, sorted) = (&self.cells, &self.sorted);
        crate::team::for_each(self.segments.iter_mut(), |segment| segment.build(cells, sorted, domain));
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
    /// A pair left out of the list was at least r_c + skin apart at the build, and its
    /// separation has changed by d_i - d_j since; the list is complete while no such change
    /// reaches skin. Three tests, each run only when the one before cannot rule a rebuild out:
    /// 1. |d_i - d_j| <= |d_i - u| + |d_j - u| for any common vector u, so no pair can have come
    ///    within r_c while every displacement lies within skin / 2 (less a rounding margin) of
    ///    u, the centre of the box: a uniform drift (the mean flow) costs no rebuilds. When half
    ///    the box's diagonal is below skin / 2 no displacement can reach it, and the particles
    ///    are not visited;
    /// 2. otherwise each displacement is tested against skin / 2 from u (in parallel chunks);
    /// 3. otherwise the local test ([`Self::moved_apart_locally`]), which compares only the
    ///    displacements of particles near one another, so that a flow that is uniform over a few
    ///    cells but not over the box (the shear of a channel) costs no rebuilds either.
    pub fn stale_after(&mut self, drift: Drift, x: &[f64], y: &[f64], domain: &Domain) -> bool {
        if !self.valid || x.len() != self.x_ref.len() {
            return true;
        }
        let centre = (0.5 * (drift.lo.0 + drift.hi.0), 0.5 * (drift.lo.1 + drift.hi.1));
        let limit = 0.5 * self.skin * (1.0 - LIMIT_MARGIN);
        let limit2 = limit * limit;
        let half = (0.5 * (drift.hi.0 - drift.lo.0), 0.5 * (drift.hi.1 - drift.lo.1));
        // The margin covers the rounding of the centre and of the half diagonal.
        if half.0 * half.0 + half.1 * half.1 < limit2 * (1.0 - LIMIT_MARGIN) {
            return false;
        }
        let len = chunk_len(x.len());
        let chunks = x.chunks(len).zip(y.chunks(len)).zip(self.x_ref.chunks(len)).zip(self.y_ref.chunks(len));
        let beyond_half_skin = crate::team::map_reduce(
            chunks,
            |(((x, y), x_ref), y_ref)| {
                // Block by block, so that the test stops soon after the first displacement that
                // reaches the limit.
                let blocks = x.chunks(STALE_BLOCK).zip(y.chunks(STALE_BLOCK));
                let mut blocks = blocks.zip(x_ref.chunks(STALE_BLOCK)).zip(y_ref.chunks(STALE_BLOCK));
                blocks.any(|(((x, y), x_ref), y_ref)| largest_offset2(x, y, x_ref, y_ref, centre, domain) >= limit2)
            },
            || false,
            |a, b| a | b,
        );
        beyond_half_skin && self.moved_apart_locally(drift, x, y, domain)
    }

    /// The local test of [`Self::stale_after`]: whether two particles in cells of the build at
    /// most two apart (cyclically along a periodic direction) may have moved by skin or more
    /// relative to each other, or any two particles by r_c + 2 skin or more.
    ///
    /// The cells are at least r_c + skin wide, so two particles in cells three or more apart
    /// along x or y were at least 2 (r_c + skin) apart at the build, and cannot have come within
    /// r_c while the box of all displacements has a diagonal below r_c + 2 skin. For the nearer
    /// pairs, each cell's box of displacements is compared with the union of the boxes of the
    /// 5 x 5 cells around it (itself included): along each axis, the largest difference of a
    /// displacement in the cell and one in the union bounds that of every such pair. The union
    /// is taken along the rows first, then along the columns. Exact (minima, maxima and
    /// comparisons), so the answer does not depend on the thread count; run in parallel blocks
    /// of rows.
    fn moved_apart_locally(&mut self, drift: Drift, x: &[f64], y: &[f64], domain: &Domain) -> bool {
        let (skin, margin) = (self.skin, 1.0 - LIMIT_MARGIN);
        let far = 1.0 + 2.0 * skin;
        let spread = (drift.hi.0 - drift.lo.0, drift.hi.1 - drift.lo.1);
        if spread.0 * spread.0 + spread.1 * spread.1 >= far * far * margin {
            return true;
        }
        let (cells, sorted) = (&self.cells, &self.sorted);
        let (columns, rows) = (cells.columns(), cells.rows());
        let count = cells.cell_count();
        // Whole rows per block, as many blocks as [`chunk_len`] makes of the cells.
        let block = chunk_len(count).div_ceil(columns) * columns;
        self.cell_drift.resize(count, Drift::EMPTY);
        self.row_drift.resize(count, Drift::EMPTY);
        let order = cells.cell_order();
        let blocks = self.cell_drift.chunks_mut(block).zip(self.row_drift.chunks_mut(block)).enumerate();
        crate::team::for_each(blocks, |(b, (own, along_row))| {
            for (q, own) in own.iter_mut().enumerate() {
                // The build's positions in cell order are its sorted copy.
                *own = cells.cell_range(b * block + q).fold(Drift::EMPTY, |box_, place| {
                    let slot = order[place] as usize;
                    let d = offset((x[slot], y[slot]), (sorted.x[place], sorted.y[place]), domain);
                    box_.union(Drift::point(d))
                });
            }
            for (own, along_row) in own.chunks(columns).zip(along_row.chunks_mut(columns)) {
                for (cx, window) in along_row.iter_mut().enumerate() {
                    *window = (cx + columns - 2..=cx + columns + 2)
                        .fold(Drift::EMPTY, |box_, c| box_.union(own[c % columns]));
                }
            }
        });
        let (own, along_row) = (&self.cell_drift, &self.row_drift);
        let periodic = cells.periodic_rows();
        let limit2 = skin * skin * margin;
        let rows_per_block = block / columns;
        let row_blocks = (0..rows).step_by(rows_per_block).map(|first| first..(first + rows_per_block).min(rows));
        crate::team::map_reduce(
            row_blocks,
            |rows_here| {
                rows_here.into_iter().any(|cy| {
                    // The first cell of each row within two of row cy (offset by 2 rows, so that
                    // row cy - 2 is never below 0), wrapping where the rows are periodic.
                    let near = (cy + 2 * rows - 2..=cy + 2 * rows + 2)
                        .filter(move |&r| periodic || (2 * rows..3 * rows).contains(&r))
                        .map(move |r| (r % rows) * columns);
                    (0..columns).any(|cx| {
                        let cell = own[cy * columns + cx];
                        !cell.is_empty() && {
                            let around = near.clone().fold(Drift::EMPTY, |box_, row| box_.union(along_row[row + cx]));
                            cell.largest_difference2(around) >= limit2
                        }
                    })
                })
            },
            || false,
            |a, b| a | b,
        )
    }
}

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
#[multiversion(targets("x86_64+avx2"))]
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
        d = d.union(Drift::point((dx, dy)));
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
/// [`displacement_box`] and [`largest_offset2`].
#[inline(always)]
fn offset(position: (f64, f64), reference: (f64, f64), domain: &Domain) -> (f64, f64) {
    (domain.image_x(position.0 - reference.0), domain.image_y(position.1 - reference.1))
}

/// Particles per block of the test of each displacement in [`PairList::stale_after`].
const STALE_BLOCK: usize = 256;

/// The largest squared distance [r_c^2] of a displacement (minimum image) from (`x_ref`,
/// `y_ref`) to (`x`, `y`) from `centre`, compiled for the widest vectors the CPU offers (a
/// maximum is exact, so every version gives the same value; NaN is passed over, as by a test of
/// each distance).
#[multiversion(targets("x86_64+avx2"))]
fn largest_offset2(x: &[f64], y: &[f64], x_ref: &[f64], y_ref: &[f64], centre: (f64, f64), domain: &Domain) -> f64 {
    let n = x.len();
    let (y, x_ref, y_ref) = (&y[..n], &x_ref[..n], &y_ref[..n]);
    let offset2 = |k: usize| {
        let (dx, dy) = displacement(k, (x, y), (x_ref, y_ref), domain);
        let (ux, uy) = (dx - centre.0, dy - centre.1);
        ux * ux + uy * uy
    };
    // Maxima in lanes, so that the loop vectorises; the order of the maxima does not matter.
    const LANES: usize = 8;
    let mut lanes = [f64::NEG_INFINITY; LANES];
    let whole = n - n % LANES;
    for first in (0..whole).step_by(LANES) {
        for (l, lane) in lanes.iter_mut().enumerate() {
            *lane = lane.max(offset2(first + l));
        }
    }
    (whole..n).map(offset2).chain(lanes).fold(f64::NEG_INFINITY, f64::max)
}

impl Drift {
    /// The box of no displacements.
    pub const EMPTY: Drift = Drift { lo: (f64::INFINITY, f64::INFINITY), hi: (f64::NEG_INFINITY, f64::NEG_INFINITY) };

    /// The box of one displacement [r_c].
    fn point(d: (f64, f64)) -> Drift {
        Drift { lo: d, hi: d }
    }

    /// Whether the box holds no displacement.
    fn is_empty(self) -> bool {
        self.lo.0 > self.hi.0
    }

    /// The square of the largest difference, along each axis, of a displacement in this box and
    /// one in `other` [r_c^2]: a bound on |d_i - d_j|^2 for d_i in one box and d_j in the other.
    fn largest_difference2(self, other: Drift) -> f64 {
        let dx = (self.hi.0 - other.lo.0).max(other.hi.0 - self.lo.0);
        let dy = (self.hi.1 - other.lo.1).max(other.hi.1 - self.lo.1);
        dx * dx + dy * dy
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
    use crate::cells::{brute_force_pairs, cell_list_pairs};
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
            let kind = vec![ParticleKind::Fluid; n];
            let mut list = PairList::new(&d, 0.3);
            let mut rebuilds = 0;
            for _ in 0..40 {
                if list.update(&x, &y, &id, &kind, &d) {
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

    /// The AVX-512 candidate loop lists exactly the pairs of the scalar loop, in the same order,
    /// with walls (left out in pairs) and without, in a periodic box and a bounded one.
    #[test]
    fn simd_candidate_loop_lists_the_scalar_pairs() {
        if !crate::simd::avx512_available() {
            eprintln!("no AVX-512 on this CPU: the scalar candidate loop is the only one");
            return;
        }
        for d in [
            Domain { lx: 12.3, y0: -1.0, ly: 7.5, periodic_y: false },
            Domain { lx: 9.0, y0: 0.0, ly: 6.2, periodic_y: true },
        ] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            let n = (4.0 * d.lx * d.ly) as usize;
            let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
            let y: Vec<f64> = (0..n).map(|_| d.y0 + rng.random::<f64>() * d.ly).collect();
            let id: Vec<u32> = (0..n as u32).map(|k| (k * 7919) % n as u32).collect();
            let kind: Vec<ParticleKind> =
                (0..n).map(|k| if y[k] < d.y0 + 1.0 { ParticleKind::Wall } else { ParticleKind::Fluid }).collect();
            let mut list = PairList::new(&d, 0.3);
            list.rebuild(&x, &y, &id, &kind, &d);
            for segment in &list.segments {
                let mut scalar = segment.clone();
                scalar.build_with(&list.cells, &list.sorted, &d, candidates_scalar);
                assert!(segment.len > 0);
                assert_eq!(scalar.len, segment.len);
                assert_eq!(scalar.first[..scalar.len], segment.first[..segment.len]);
                assert_eq!(scalar.second[..scalar.len], segment.second[..segment.len]);
                assert_eq!(scalar.window, segment.window);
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
        let kind = vec![ParticleKind::Fluid; n];
        let mut list = PairList::new(&d, 0.3);
        list.rebuild(&x, &y, &id, &kind, &d);
        let order = list.sorting_order(&x, &y).to_vec();
        assert_ne!(order, (0..n as u32).collect::<Vec<_>>(), "random points start unsorted");
        let permute = |v: &[f64]| order.iter().map(|&k| v[k as usize]).collect::<Vec<f64>>();
        (x, y) = (permute(&x), permute(&y));
        id = order.iter().map(|&k| id[k as usize]).collect();
        list.storage_sorted();
        assert!(list.stale(&x, &y, &d), "the permuted storage needs a new list");
        list.rebuild(&x, &y, &id, &kind, &d);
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
        let kind = vec![ParticleKind::Fluid; 160];
        let mut list = PairList::new(&d, 0.0);
        assert!(list.update(&x, &y, &id, &kind, &d));
        assert!(list.update(&x, &y, &id, &kind, &d));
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
    /// box's centre (here 0), and the list stays valid. When one of them moves 0.8 skin instead,
    /// wherever it is, the local test keeps the list (it is 0.8 skin from its neighbours, which
    /// have not moved) and the list still holds every pair within r_c; at 1.05 skin the list is
    /// stale.
    #[test]
    fn a_displacement_is_tested_against_half_the_skin_then_against_its_neighbours() {
        let d = Domain { lx: 40.0, y0: 0.0, ly: 40.0, periodic_y: true };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 3 * STALE_BLOCK + 100;
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.ly).collect();
        let id: Vec<u32> = (0..n as u32).collect();
        let mut list = PairList::new(&d, 0.3);
        assert!(list.update(&x, &y, &id, &vec![ParticleKind::Fluid; n], &d));
        let moved =
            [(3, (1.0, 0.0)), (STALE_BLOCK + 7, (-1.0, 0.0)), (2 * STALE_BLOCK, (0.0, 1.0)), (n - 1, (0.0, -1.0))];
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
        let (x0, y0) = displaced(None);
        assert!(!list.stale(&x0, &y0, &d));
        for &(k, _) in &moved {
            let (xk, yk) = displaced(Some((k, 0.8)));
            assert!(!list.stale(&xk, &yk, &d), "slot {k} 0.8 skin from its neighbours");
            assert_eq!(within_cutoff(&list, &xk, &yk, &id, &d), brute_force_pairs(&xk, &yk, &id, &d));
            let (xk, yk) = displaced(Some((k, 1.05)));
            assert!(list.stale(&xk, &yk, &d), "slot {k} 1.05 skin from its neighbours");
        }
    }

    /// Two particles in cells of the build two apart (along x, then along y), 1.35 apart and so
    /// not listed, each moved 0.19 towards the other: they are now within r_c, and the list is
    /// stale.
    #[test]
    fn a_pair_two_cells_apart_that_closes_in_makes_the_list_stale() {
        let d = Domain { lx: 20.0, y0: 0.0, ly: 20.0, periodic_y: false };
        let mut list = PairList::new(&d, 0.3);
        let width = d.lx / list.cells.columns() as f64;
        assert!(width >= 1.3 && (d.ly / list.cells.rows() as f64 - width).abs() < 1e-12);
        let id = [0, 1];
        for along_x in [true, false] {
            // Near the far edge of cell 3 and the near edge of cell 5, in the middle of a row.
            let (a, b, middle) = (4.0 * width - 0.01, 5.0 * width + 0.01, 5.5 * width);
            let (mut x, mut y) = if along_x { ([a, b], [middle; 2]) } else { ([middle; 2], [a, b]) };
            assert!(list.update(&x, &y, &id, &[ParticleKind::Fluid; 2], &d));
            assert!(list.is_empty(), "not within r_c + skin");
            let closing = if along_x { &mut x } else { &mut y };
            (closing[0], closing[1]) = (closing[0] + 0.19, closing[1] - 0.19);
            assert_eq!(brute_force_pairs(&x, &y, &id, &d), vec![(0, 1)]);
            assert!(list.stale(&x, &y, &d), "closing in along {}", if along_x { "x" } else { "y" });
        }
    }

    /// A shear d_x = s y across a bounded box 40 high (2 particles per unit area): for s = 0.03 the displacements spread over
    /// 1.2 in the box (far more than skin / 2 from any centre) but by less than 3 cell heights x
    /// s = 0.16 within any 5 x 5 cells, and the list stays valid and complete; for s = 0.044 the
    /// spread over the box, 1.76, passes r_c + 2 skin and the list is stale, although no pair
    /// within two cells has moved by the skin. Then, over 60 updates of a shear and random
    /// jitter, the list holds every pair within r_c after each, and is rebuilt less often than
    /// a test of each displacement against skin / 2 alone would rebuild it.
    #[test]
    fn a_shear_that_is_slow_across_a_few_cells_keeps_the_list() {
        let d = Domain { lx: 40.0, y0: 0.0, ly: 40.0, periodic_y: false };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = (2.0 * d.lx * d.ly) as usize;
        let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.lx).collect();
        let mut y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.ly).collect();
        let id: Vec<u32> = (0..n as u32).collect();
        let kind = vec![ParticleKind::Fluid; n];
        let mut list = PairList::new(&d, 0.3);
        assert!(list.update(&x, &y, &id, &kind, &d));
        let sheared = |s: f64| x.iter().zip(&y).map(|(&x, &y)| (x + s * y).rem_euclid(d.lx)).collect::<Vec<f64>>();
        let slow = sheared(0.03);
        assert!(!list.stale(&slow, &y, &d));
        assert_eq!(within_cutoff(&list, &slow, &y, &id, &d), brute_force_pairs(&slow, &y, &id, &d));
        assert!(list.stale(&sheared(0.044), &y, &d));
        let (mut rebuilds, mut beyond_half_skin) = (0, 0);
        for _ in 0..60 {
            let half_skin_alone = {
                let drift = list.drift(&x, &y, 0, &d);
                let centre = (0.5 * (drift.lo.0 + drift.hi.0), 0.5 * (drift.lo.1 + drift.hi.1));
                let (x_ref, y_ref) = (&list.x_ref, &list.y_ref);
                largest_offset2(&x, &y, x_ref, y_ref, centre, &d) >= 0.25 * list.skin() * list.skin()
            };
            let rebuilt = list.update(&x, &y, &id, &kind, &d);
            rebuilds += rebuilt as usize;
            beyond_half_skin += half_skin_alone as usize;
            assert_eq!(within_cutoff(&list, &x, &y, &id, &d), brute_force_pairs(&x, &y, &id, &d));
            for k in 0..n {
                x[k] = (x[k] + 0.01 * y[k] / d.ly + 0.03 * (rng.random::<f64>() - 0.5)).rem_euclid(d.lx);
                y[k] = (y[k] + 0.03 * (rng.random::<f64>() - 0.5)).clamp(d.y0, d.y0 + d.ly);
            }
        }
        assert!(
            rebuilds > 1 && rebuilds < beyond_half_skin,
            "{rebuilds} rebuilds, {beyond_half_skin} updates beyond skin / 2"
        );
    }
}
