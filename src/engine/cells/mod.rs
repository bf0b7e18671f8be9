//! Cell lists and the one pair traversal that every pair interaction uses.
//!
//! The box is periodic along x; along y it is periodic for the equilibrium box and bounded by the
//! frozen walls for the channel. Cells are at least r_c = 1 wide, so every pair within the
//! cut-off lies in the same or an adjacent cell. Each unordered pair is visited exactly once
//! (half stencil) and is handed to the kernels in its canonical orientation: the particle with the
//! smaller id first. That orientation, not storage order, fixes every sign and rounding.

use multiversion::multiversion;

use crate::engine::domain::{DIM, Domain, R_C};
use crate::engine::state::{SharedSlice, chunk_len};
use std::ops::Range;

/// One pair within the cut-off, in canonical orientation (`id[a] < id[b]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// Storage slot of the particle with the smaller id.
    pub a: usize,
    /// Storage slot of the particle with the larger id.
    pub b: usize,
    /// x_a - x_b, minimum image [r_c].
    pub dx: f64,
    /// y_a - y_b, minimum image [r_c].
    pub dy: f64,
    /// Squared distance [r_c^2], < 1.
    pub r2: f64,
    /// Whether the pair interacts across the periodic x boundary (the inlet/outlet plane).
    pub wraps_x: bool,
}

/// A cell list built by counting sort; rebuilt every step without allocating.
#[derive(Clone, Debug, Default)]
pub struct CellList {
    /// Cells along each axis (index x fastest), their inverse width [1 / r_c], the box's origin
    /// [r_c] and periodicity.
    n: [usize; DIM],
    inv_width: [f64; DIM],
    origin: [f64; DIM],
    periodic: [bool; DIM],
    /// Squared pair cut-off of the traversal [r_c^2]: 1, or (1 + skin)^2 for a Verlet list.
    cutoff2: f64,
    /// `start[c]..start[c + 1]` indexes `members` for cell c.
    start: Vec<u32>,
    /// Storage slots grouped by cell.
    members: Vec<u32>,
    /// Cell of each slot (scratch).
    cell_of: Vec<u32>,
    /// Per chunk of slots and cell: the count, then the next free place, during the sort
    /// (scratch).
    cursor: Vec<u32>,
    /// Scratch of [`Self::balanced_blocks`]: the weight of the cells before each cell.
    cumulative: Vec<u64>,
}

impl CellList {
    /// An empty cell list for `domain`; cells are as small as possible but at least r_c = 1.
    pub fn new(domain: &Domain) -> CellList {
        CellList::with_cutoff(domain, R_C)
    }

    /// An empty cell list whose traversal visits the pairs closer than `cutoff` [r_c] (>= 1);
    /// cells are as small as possible but at least `cutoff` wide.
    pub fn with_cutoff(domain: &Domain, cutoff: f64) -> CellList {
        let n = domain.length.map(|l| ((l / cutoff).floor() as usize).max(1));
        for (a, (&cells, &periodic)) in n.iter().zip(&domain.periodic).enumerate() {
            assert!(!periodic || cells >= 3, "a periodic direction needs at least 3 cells (axis {a})");
        }
        CellList {
            n,
            inv_width: std::array::from_fn(|a| n[a] as f64 / domain.length[a]),
            origin: domain.origin,
            periodic: domain.periodic,
            cutoff2: cutoff * cutoff,
            start: vec![0; n.iter().product::<usize>() + 1],
            members: Vec::new(),
            cell_of: Vec::new(),
            cursor: Vec::new(),
            cumulative: Vec::new(),
        }
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.n.iter().product()
    }

    /// Number of cell rows: layers of cells along the last axis.
    pub fn rows(&self) -> usize {
        self.n[DIM - 1]
    }

    /// Cells per row (the cells of one layer along the last axis).
    fn row_len(&self) -> usize {
        self.n[..DIM - 1].iter().product()
    }

    /// Cell index of a position: the cell's coordinate along each axis (clamped into the box),
    /// x fastest.
    #[inline]
    pub fn cell_index(&self, x: f64, y: f64) -> usize {
        self.index_of(self.cell_of_position([x, y]))
    }

    /// The cell's coordinate along each axis of `position` [r_c], clamped into the box.
    #[inline(always)]
    fn cell_of_position(&self, position: [f64; DIM]) -> [usize; DIM] {
        std::array::from_fn(|a| {
            let c = ((position[a] - self.origin[a]) * self.inv_width[a]) as isize;
            c.clamp(0, self.n[a] as isize - 1) as usize
        })
    }

    /// The index of the cell at coordinates `c`, x fastest.
    #[inline(always)]
    fn index_of(&self, c: [usize; DIM]) -> usize {
        (0..DIM).rev().fold(0, |index, a| index * self.n[a] + c[a])
    }

    /// Sorts the slots of all particles into cells (counting sort, stable in slot order), in
    /// parallel chunks of slots: each chunk finds its particles' cells and counts them per cell;
    /// the counts give each chunk its places in each cell (after those of the chunks before it,
    /// so the order is that of a sequential sort); then each chunk writes its slots there.
    pub fn build(&mut self, x: &[f64], y: &[f64]) {
        let n = x.len();
        let ncell = self.cell_count();
        self.cell_of.resize(n, 0);
        self.members.resize(n, 0);
        let len = chunk_len(n);
        let parts = n.div_ceil(len).max(1);
        self.cursor.clear();
        self.cursor.resize(parts * ncell, 0);
        let (mut cell_of, mut cursor) = (std::mem::take(&mut self.cell_of), std::mem::take(&mut self.cursor));
        let grid = &*self;
        let chunks = cell_of.chunks_mut(len).zip(cursor.chunks_mut(ncell)).zip(x.chunks(len)).zip(y.chunks(len));
        crate::engine::team::for_each(chunks, |(((cells, counts), x), y)| {
            cell_indices(grid, x, y, cells);
            for &c in &*cells {
                counts[c as usize] += 1;
            }
        });
        // Counts become places: cell by cell, the chunks in order.
        let mut place = 0;
        for c in 0..ncell {
            self.start[c] = place;
            for k in 0..parts {
                let count = cursor[k * ncell + c];
                cursor[k * ncell + c] = place;
                place += count;
            }
        }
        self.start[ncell] = place;
        let members = SharedSlice::new(&mut self.members);
        let chunks = cell_of.chunks(len).zip(cursor.chunks_mut(ncell)).enumerate();
        crate::engine::team::for_each(chunks, |(k, (cells, places))| {
            for (q, &c) in cells.iter().enumerate() {
                let place = places[c as usize] as usize;
                places[c as usize] += 1;
                assert!(place < n);
                // SAFETY: `place` is inside `members` (asserted), and the places of chunk k in
                // cell c (after the chunks before k, before those after it) belong to no other
                // chunk or cell, so no two threads write one entry.
                unsafe { members.write(place, (k * len + q) as u32) };
            }
        });
        self.cell_of = cell_of;
        self.cursor = cursor;
    }

    /// Tells the list that storage was just permuted by [`Self::cell_order`] (new slot k holds
    /// old slot `cell_order()[k]`), so that the slots are now in cell order: the cells keep
    /// their ranges and slot k is the k-th in order.
    pub fn relabel_as_sorted(&mut self) {
        for (k, m) in self.members.iter_mut().enumerate() {
            *m = k as u32;
        }
    }

    /// Whether `test` holds for some cell that meets the square of half-width `reach` [r_c]
    /// around `centre` (a position, or one up to a period outside the box along a periodic
    /// direction): the cells where [`Self::cell_index`] puts every position in the square (and its
    /// periodic images), wrapping along periodic directions and clamping along a bounded one. A
    /// cell may be tested twice when the square spans a period.
    pub fn any_cell_near(&self, centre: [f64; DIM], reach: f64, mut test: impl FnMut(usize) -> bool) -> bool {
        // Per axis, the cell coordinates the square spans (clamped along a bounded axis).
        let spans: [(isize, isize); DIM] = std::array::from_fn(|a| {
            let (lo, hi) = (centre[a] - self.origin[a] - reach, centre[a] - self.origin[a] + reach);
            let (lo, hi) = ((lo * self.inv_width[a]).floor() as isize, (hi * self.inv_width[a]).floor() as isize);
            let last = self.n[a] as isize - 1;
            if self.periodic[a] { (lo, hi) } else { (lo.clamp(0, last), hi.clamp(0, last)) }
        });
        // The cells of the spans, the first axis fastest, wrapped along periodic axes.
        let mut c: [isize; DIM] = spans.map(|s| s.0);
        loop {
            if test(self.index_of(std::array::from_fn(|a| c[a].rem_euclid(self.n[a] as isize) as usize))) {
                return true;
            }
            let mut a = 0;
            loop {
                if a == DIM {
                    return false;
                }
                c[a] += 1;
                if c[a] <= spans[a].1 {
                    break;
                }
                c[a] = spans[a].0;
                a += 1;
            }
        }
    }

    /// Storage slots in cell order: the permutation that sorts particles for locality.
    pub fn cell_order(&self) -> &[u32] {
        &self.members
    }

    /// Slots of the particles in cell `c`.
    #[inline]
    pub fn cell(&self, c: usize) -> &[u32] {
        &self.members[self.cell_range(c)]
    }

    /// The places of cell `c`'s particles in [`Self::cell_order`].
    #[inline]
    pub fn cell_range(&self, c: usize) -> Range<usize> {
        self.start[c] as usize..self.start[c + 1] as usize
    }

    /// Slots of the particles in the cell at (cx, cy) and the 8 cells around it, wrapping in the
    /// periodic directions: the candidates for a neighbour within r_c of a point in that cell.
    pub fn neighbourhood(&self, x: f64, y: f64) -> impl Iterator<Item = u32> + '_ {
        let home = self.cell_of_position([x, y]);
        let mut cells = Vec::with_capacity(3usize.pow(DIM as u32));
        // The offsets -1, 0, 1 along each axis, the last axis slowest (rows first, as x-major
        // cell order), each cell once.
        for k in 0..3usize.pow(DIM as u32) {
            let offset: [isize; DIM] = std::array::from_fn(|a| (k / 3usize.pow(a as u32) % 3) as isize - 1);
            if let Some(cell) = self.cell_at(home, offset)
                && !cells.contains(&cell)
            {
                cells.push(cell);
            }
        }
        cells.into_iter().flat_map(move |c| self.cell(c).iter().copied())
    }

    /// The home cells (ranges of cell indices, row by row) split into at most `parts`
    /// contiguous blocks of nearly equal total `weight` (one per cell), for the threaded
    /// traversal: found by bisection of the cumulative weights. The blocks cover every cell
    /// once, in order.
    pub fn balanced_blocks(&mut self, parts: usize, weight: &[u64]) -> Vec<Range<usize>> {
        let ncell = self.cell_count();
        let parts = parts.clamp(1, ncell.max(1));
        if parts == 1 {
            // One block: nothing to weigh.
            return std::iter::once(0..ncell).collect();
        }
        assert_eq!(weight.len(), ncell, "one weight per cell");
        let mut cumulative = std::mem::take(&mut self.cumulative);
        cumulative.clear();
        cumulative.push(0);
        let mut total = 0u64;
        cumulative.extend(weight.iter().map(|&w| {
            total += w;
            total
        }));
        let mut blocks = Vec::with_capacity(parts);
        let mut first = 0;
        for k in 1..parts {
            // The first cell boundary at or past k / parts of the weight.
            let share = (k as u64 * total).div_ceil(parts as u64);
            let end = cumulative.partition_point(|&w| w < share).clamp(first, ncell);
            blocks.push(first..end);
            first = end;
        }
        blocks.push(first..ncell);
        self.cumulative = cumulative;
        // Shares that fall in one cell leave empty blocks (never all: there are >= 3 cells).
        blocks.retain(|b| !b.is_empty());
        blocks
    }

    /// The candidate pairs of each home cell of the stencil, into `weight`: `left_out[q]` is 1
    /// for the q-th particle in cell order if its pairs with other such particles are not
    /// candidates (walls), else 0. A home cell of n particles, w of them left out, has
    /// n (n - 1) / 2 - w (w - 1) / 2 candidates inside it and n m - w v with each stencil
    /// neighbour of m particles, v left out; they are counted per cell, not per particle.
    pub fn candidate_weights(&self, left_out: &[u32], weight: &mut Vec<u64>) {
        assert_eq!(left_out.len(), self.members.len(), "one flag per particle in cell order");
        let ncell = self.cell_count();
        // Per cell: particles, and those left out.
        let census: Vec<(u64, u64)> = (0..ncell)
            .map(|c| {
                let range = self.start[c] as usize..self.start[c + 1] as usize;
                (range.len() as u64, left_out[range].iter().map(|&w| w as u64).sum::<u64>())
            })
            .collect();
        weight.clear();
        let mut home = [0; DIM];
        for (n, w) in census.iter().copied() {
            let mut candidates = n * n.saturating_sub(1) / 2 - w * w.saturating_sub(1) / 2;
            for offset in STENCIL {
                if let Some(other) = self.cell_at(home, offset) {
                    let (m, v) = census[other];
                    candidates += n * m - w * v;
                }
            }
            weight.push(candidates);
            self.next_cell(&mut home);
        }
    }

    /// Advances the cell coordinates `c` to the next cell in index order (x fastest).
    #[inline(always)]
    fn next_cell(&self, c: &mut [usize; DIM]) {
        for (k, &n) in c.iter_mut().zip(&self.n) {
            *k += 1;
            if *k < n {
                return;
            }
            *k = 0;
        }
    }

    /// The cell at `offset` (by at most one cell along each axis, as a [`STENCIL`] offset) from
    /// the cell at coordinates `home`: wrapping along the periodic axes; none past the edge of a
    /// bounded one.
    #[inline(always)]
    fn cell_at(&self, home: [usize; DIM], offset: [isize; DIM]) -> Option<usize> {
        let mut c = [0; DIM];
        for a in 0..DIM {
            let n = self.n[a] as isize;
            let mut k = home[a] as isize + offset[a];
            if k < 0 || k >= n {
                if !self.periodic[a] {
                    return None;
                }
                k = if k < 0 { k + n } else { k - n };
            }
            c[a] = k as usize;
        }
        Some(self.index_of(c))
    }

    /// Visits the home cells `homes` (cell indices, row by row) with their half-stencil
    /// neighbours: for each home cell, `visit(home, others)` where `others` are the right,
    /// upper-left, upper and upper-right neighbours (wrapping in the periodic directions; none
    /// above the top row of a bounded box). Cells are given as ranges of [`Self::cell_order`].
    /// Every unordered pair of particles of the whole box within the cell width lies either
    /// inside one home cell or between one home cell and one of its `others`, exactly once. The
    /// one traversal of the code's one `STENCIL`: [`Self::for_each_cell_pair_in_rows`] and the
    /// Verlet list build both go through it.
    #[inline(always)]
    pub fn for_each_home_cell(&self, homes: Range<usize>, mut visit: impl FnMut(Range<usize>, &[Range<usize>])) {
        let range = |c: usize| self.start[c] as usize..self.start[c + 1] as usize;
        let mut others: [Range<usize>; STENCIL.len()] = Default::default();
        // The coordinates of the home cell, advanced without divisions.
        let mut home: [usize; DIM] = {
            let mut rest = homes.start;
            std::array::from_fn(|a| {
                let c = rest % self.n[a];
                rest /= self.n[a];
                c
            })
        };
        for c in homes {
            let mut count = 0;
            for offset in STENCIL {
                if let Some(other) = self.cell_at(home, offset) {
                    others[count] = range(other);
                    count += 1;
                }
            }
            visit(range(c), &others[..count]);
            self.next_cell(&mut home);
        }
    }

    /// The half stencil of [`Self::for_each_home_cell`] as cell pairs, for the home cells in
    /// rows `rows`: for each home cell,
    /// `visit(home, None)` for the pairs inside it, then `visit(home, Some(other))` for each of
    /// its neighbours in the stencil's order.
    #[inline]
    pub fn for_each_cell_pair_in_rows(
        &self,
        rows: Range<usize>,
        mut visit: impl FnMut(Range<usize>, Option<Range<usize>>),
    ) {
        let row = self.row_len();
        self.for_each_home_cell(rows.start * row..rows.end * row, |home, others| {
            visit(home.clone(), None);
            for other in others {
                visit(home.clone(), Some(other.clone()));
            }
        });
    }

    /// Visits every pair within the cut-off (r_c = 1 unless built `with_cutoff`) whose
    /// half-stencil home cell lies in rows `rows`, in canonical orientation. Each unordered pair
    /// of the whole box has exactly one home cell.
    #[inline]
    pub fn for_each_pair_in_rows(
        &self,
        rows: Range<usize>,
        x: &[f64],
        y: &[f64],
        id: &[u32],
        domain: &Domain,
        mut visit: impl FnMut(Pair),
    ) {
        // The distance is computed in storage order and the pair turned to canonical orientation
        // only when it is within the cut-off: negation and the minimum image commute exactly
        // (a - b = -(b - a) in IEEE arithmetic, and the image tests are strict), so the result is
        // the same as orienting first.
        let cutoff2 = self.cutoff2;
        let mut emit = |i: usize, j: usize| {
            let raw_dx = x[i] - x[j];
            let dx = domain.image_x(raw_dx);
            let dy = domain.image_y(y[i] - y[j]);
            let r2 = dx * dx + dy * dy;
            if r2 < cutoff2 {
                let wraps_x = dx != raw_dx;
                if id[i] < id[j] {
                    visit(Pair { a: i, b: j, dx, dy, r2, wraps_x });
                } else {
                    visit(Pair { a: j, b: i, dx: -dx, dy: -dy, r2, wraps_x });
                }
            }
        };
        let members = &self.members;
        self.for_each_cell_pair_in_rows(rows, |home, other| {
            let home = &members[home];
            match other {
                None => {
                    for (k, &i) in home.iter().enumerate() {
                        for &j in &home[k + 1..] {
                            emit(i as usize, j as usize);
                        }
                    }
                }
                Some(other) => {
                    let other = &members[other];
                    for &i in home {
                        for &j in other {
                            emit(i as usize, j as usize);
                        }
                    }
                }
            }
        });
    }

    /// Squared cut-off of the traversal [r_c^2].
    pub fn cutoff2(&self) -> f64 {
        self.cutoff2
    }
}

/// All pairs within r_c by brute force, as sorted (smaller id, larger id): the reference that
/// tests compare the cell list against. O(N^2); for tests only.
pub fn brute_force_pairs(x: &[f64], y: &[f64], id: &[u32], domain: &Domain) -> Vec<(u32, u32)> {
    let mut pairs = Vec::new();
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let dx = domain.image_x(x[i] - x[j]);
            let dy = domain.image_y(y[i] - y[j]);
            if dx * dx + dy * dy < R_C * R_C {
                pairs.push((id[i].min(id[j]), id[i].max(id[j])));
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// All pairs the cell list visits, as sorted (smaller id, larger id).
pub fn cell_list_pairs(cells: &CellList, x: &[f64], y: &[f64], id: &[u32], domain: &Domain) -> Vec<(u32, u32)> {
    let mut pairs = Vec::new();
    cells.for_each_pair_in_rows(0..cells.rows(), x, y, id, domain, |p| pairs.push((id[p.a], id[p.b])));
    pairs.sort_unstable();
    pairs
}

/// The half stencil as offsets per axis (x, y) from a home cell: right, upper left, upper, upper
/// right: of the 3^D - 1 neighbours, those after the home cell in the order of cell indices, so
/// that each pair of neighbouring cells is visited once. The one stencil of the code
/// ([`CellList::for_each_home_cell`] and [`CellList::candidate_weights`]).
const STENCIL: [[isize; DIM]; 4] = [[1, 0], [-1, 1], [0, 1], [1, 1]];

/// [`CellList::cell_index`] of each position (`x`, `y`) into `cells`.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn cell_indices(grid: &CellList, x: &[f64], y: &[f64], cells: &mut [u32]) {
    let n = cells.len();
    let (x, y) = (&x[..n], &y[..n]);
    for k in 0..n {
        cells[k] = grid.cell_index(x[k], y[k]) as u32;
    }
}

#[cfg(test)]
mod tests;
