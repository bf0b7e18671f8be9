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

mod build;
mod drift;

use build::{CLAIM_CELLS, HomeShare, Sorted};
pub use drift::Drift;
#[cfg(test)]
mod tests;

use arrayvec::ArrayVec;
use crossbeam_utils::CachePadded;
use std::ops::Range;
use std::sync::atomic::AtomicUsize;

use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::engine::state::{Kind, KindSet, chunk_len};
use crate::engine::team::{FromBothEnds, MAX_THREADS};

/// Entries per block of a segment: the pair pass reads a segment in blocks of this many entries
/// (the block is its unit of work, which the two workers of a pair of segments share out, see
/// `engine::pass::pair_pass`), and the build records the slots each block touches.
pub const BLOCK: usize = 512;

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
        let mut limit = domain.length[0] / 3.0;
        if domain.periodic[1] {
            limit = limit.min(domain.length[1] / 3.0);
        }
        limit *= 1.0 - 1e-12;
        let mut cutoff = (R_C + skin).min(limit);
        let fits = |c: f64| {
            (domain.length[0] / c).floor() >= 3.0 && (!domain.periodic[1] || (domain.length[1] / c).floor() >= 3.0)
        };
        if cutoff < R_C || !fits(cutoff) {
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
        sorted.silent.resize(n, 0);
        let len = chunk_len(n);
        let targets = sorted.x.chunks_mut(len).zip(sorted.y.chunks_mut(len)).zip(sorted.id.chunks_mut(len));
        let targets = targets.zip(sorted.silent.chunks_mut(len)).zip(order.chunks(len));
        let references =
            self.x_ref.chunks_mut(len).zip(self.y_ref.chunks_mut(len)).zip(x.chunks(len)).zip(y.chunks(len));
        crate::engine::team::for_each(
            targets.zip(references),
            |(((((sx, sy), sid), ssilent), order), (((xr, yr), xc), yc))| {
                for (q, &k) in order.iter().enumerate() {
                    let k = k as usize;
                    sx[q] = x[k];
                    sy[q] = y[k];
                    sid[q] = id[k];
                    ssilent[q] = silent.contains(kind[k]) as u32;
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
                self.cells.candidate_weights(&self.sorted.silent, &mut self.weights);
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
            dx * dx + dy * dy < R_C * R_C
        })
        .map(|(a, b)| (id[a], id[b]))
        .collect();
    pairs.sort_unstable();
    pairs
}
