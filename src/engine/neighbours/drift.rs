//! When the pair list is stale: the box of the displacements since the build, and the test of
//! the particles beyond half the skin against the particles around them.

use multiversion::multiversion;
use std::ops::Range;

use super::PairList;
use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::engine::state::chunk_len;

/// Relative margin on the half-skin displacement limit that absorbs rounding in the displacement
/// and distance arithmetic (both are exact to ~1e-16 relative; the margin is far larger).
const LIMIT_MARGIN: f64 = 1e-9;

impl PairList {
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
            reach: R_C + (half.0 * half.0 + half.1 * half.1).sqrt(),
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
        let around = [x[i] - centre.0, y[i] - centre.1];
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
    pub(super) lo: (f64, f64),
    /// Largest displacement along x and along y.
    pub(super) hi: (f64, f64),
}

/// The bounding box of the displacements (minimum image) from (`x_ref`, `y_ref`) to (`x`, `y`)
/// [r_c], compiled for the widest vectors the CPU offers (min and max are exact, so every
/// version and every grouping gives the same box; NaN is passed over).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
pub(super) fn displacement_box(x: &[f64], y: &[f64], x_ref: &[f64], y_ref: &[f64], domain: &Domain) -> Drift {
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
pub(super) fn displacement(
    k: usize,
    (x, y): (&[f64], &[f64]),
    (x_ref, y_ref): (&[f64], &[f64]),
    domain: &Domain,
) -> (f64, f64) {
    offset((x[k], y[k]), (x_ref[k], y_ref[k]), domain)
}

/// The displacement (minimum image) from `reference` to `position` [r_c]: the one arithmetic of
/// [`displacement_box`] and [`count_beyond`].
#[inline(always)]
fn offset(position: (f64, f64), reference: (f64, f64), domain: &Domain) -> (f64, f64) {
    (domain.image_x(position.0 - reference.0), domain.image_y(position.1 - reference.1))
}

/// Particles per block of the test of each displacement in [`PairList::stale_after`].
pub(super) const STALE_BLOCK: usize = 256;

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
pub(super) fn count_beyond(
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
    pub(super) fn centre(self) -> (f64, f64) {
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
