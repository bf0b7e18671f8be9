//! The Verlet pair list: every pair of particles closer than r_c + skin, found through a cell
//! list of that width and kept until some particle has moved half the skin from where it was at
//! the build.
//!
//! Between rebuilds every pair within r_c is in the list: two particles whose displacements each
//! differ by less than skin / 2 from a common vector were less than r_c + skin apart at the build. The pair pass tests the distance of every
//! listed pair at the current positions, so it sees exactly the pairs within r_c that a cell list
//! of width r_c would give, in the same canonical orientation (smaller id first) and with the same
//! minimum-image arithmetic; and its fixed-point sums do not depend on the order of the pairs.
//! Results are therefore bit-identical for any skin (skin 0 rebuilds every step), which the
//! `determinism` validation case checks. The skin only trades the cost of rebuilds against the
//! cost of testing more candidate pairs.

use std::ops::Range;

use rayon::prelude::*;

use crate::cells::{CellList, Domain};
use crate::state::ParticleKind;

/// Relative margin on the half-skin displacement limit that absorbs rounding in the displacement
/// and distance arithmetic (both are exact to ~1e-16 relative; the margin is far larger).
const LIMIT_MARGIN: f64 = 1e-9;

/// Particle data in cell order, for the candidate loops of a build.
#[derive(Clone, Debug, Default)]
struct Sorted {
    x: Vec<f64>,
    y: Vec<f64>,
    id: Vec<u32>,
    wall: Vec<bool>,
}

/// The pairs whose half-stencil home cell lies in one block of cell rows: one thread builds it
/// and one thread evaluates it.
#[derive(Clone, Debug, Default)]
pub struct Segment {
    /// The cell rows.
    rows: Range<usize>,
    /// Slots of the smaller-id and of the larger-id particle of each pair.
    first: Vec<u32>,
    second: Vec<u32>,
    /// Their ids (fixed until storage is permuted).
    first_id: Vec<u32>,
    second_id: Vec<u32>,
    /// Entries of the four vectors above that are valid (they only grow).
    len: usize,
    /// The smallest range of slots the pairs touch.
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

    /// The smallest range of slots that the pairs touch (empty when there are none).
    pub fn window(&self) -> Range<usize> {
        self.window.clone()
    }

    /// Slots (smaller-id particle, larger-id particle) of pair `k`.
    #[inline]
    pub fn entry(&self, k: usize) -> (usize, usize) {
        (self.first[k] as usize, self.second[k] as usize)
    }

    /// Ids (smaller, larger) of the particles of pair `k`.
    #[inline]
    pub fn entry_ids(&self, k: usize) -> (u32, u32) {
        (self.first_id[k], self.second_id[k])
    }

    /// Lists the candidate pairs of this segment's rows within the cells' cut-off, leaving out
    /// wall-wall pairs. Candidates are written unconditionally and the count advanced only for
    /// the pairs kept, so that the loop has no data-dependent branch (about a third of the
    /// candidates are kept, which a branch would mispredict often).
    fn build(&mut self, cells: &CellList, sorted: &Sorted, domain: &Domain) {
        let order = cells.cell_order();
        let cutoff2 = cells.cutoff2();
        let (sx, sy, sid, swall) = (&sorted.x[..], &sorted.y[..], &sorted.id[..], &sorted.wall[..]);
        let mut count = 0;
        cells.for_each_cell_pair_in_rows(self.rows.clone(), |home, other| {
            let most = home.len() * other.as_ref().map_or(home.len(), |o| o.len());
            if self.first.len() < count + most {
                let grown = (count + most).max(2 * self.first.len());
                for v in [&mut self.first, &mut self.second, &mut self.first_id, &mut self.second_id] {
                    v.resize(grown, 0);
                }
            }
            let (first, second) = (&mut self.first[..], &mut self.second[..]);
            let (first_id, second_id) = (&mut self.first_id[..], &mut self.second_id[..]);
            // A local count keeps the loop-carried dependency in a register.
            let mut n = count;
            for i in home.clone() {
                let (xi, yi, id_i, wall_i) = (sx[i], sy[i], sid[i], swall[i]);
                let others = match &other {
                    None => i + 1..home.end,
                    Some(o) => o.clone(),
                };
                for j in others {
                    let dx = domain.image_x(xi - sx[j]);
                    let dy = domain.image_y(yi - sy[j]);
                    // Bitwise, not short-circuit, so that no branch is taken on the data.
                    let keep = (dx * dx + dy * dy < cutoff2) & !(wall_i & swall[j]);
                    let (a, b) = if sid[j] < id_i { (j, i) } else { (i, j) };
                    first[n] = order[a];
                    second[n] = order[b];
                    first_id[n] = sid[a];
                    second_id[n] = sid[b];
                    n += keep as usize;
                }
            }
            count = n;
        });
        self.len = count;
        let (mut lo, mut hi) = (u32::MAX, 0u32);
        for k in 0..count {
            lo = lo.min(self.first[k].min(self.second[k]));
            hi = hi.max(self.first[k].max(self.second[k]));
        }
        self.window = if lo > hi { 0..0 } else { lo as usize..hi as usize + 1 };
    }
}

/// A Verlet pair list over storage slots, in segments of cell rows; see the module
/// documentation.
#[derive(Clone, Debug)]
pub struct PairList {
    /// Skin actually used [r_c]: the requested one, reduced where the box is too small for three
    /// cells of width r_c + skin along a periodic direction.
    skin: f64,
    /// Cells of width >= r_c + skin, traversed with that cut-off at a rebuild.
    cells: CellList,
    /// The pairs, one segment per block of cell rows.
    segments: Vec<Segment>,
    /// Scratch: the particles in cell order at the last build.
    sorted: Sorted,
    /// Positions at the last build [r_c].
    x_ref: Vec<f64>,
    y_ref: Vec<f64>,
    /// Whether the list belongs to the current storage order.
    valid: bool,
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
            x_ref: Vec::new(),
            y_ref: Vec::new(),
            valid: false,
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
    }

    /// Makes the list hold every pair within r_c at positions (`x`, `y`), rebuilding it if it is
    /// stale or the particles have moved too far since the last build (see
    /// [`Self::moved_half_skin`]); returns whether it was rebuilt. The segments are built in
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
        self.cells.build(x, y);
        // Positions, ids and wall flags in cell order, so that the candidate loops read
        // contiguous memory.
        let order = self.cells.cell_order();
        let sorted = &mut self.sorted;
        sorted.x.clear();
        sorted.x.extend(order.iter().map(|&k| x[k as usize]));
        sorted.y.clear();
        sorted.y.extend(order.iter().map(|&k| y[k as usize]));
        sorted.id.clear();
        sorted.id.extend(order.iter().map(|&k| id[k as usize]));
        sorted.wall.clear();
        sorted.wall.extend(order.iter().map(|&k| kind[k as usize] == ParticleKind::Wall));
        let rows = self.cells.rows();
        let parts = rayon::current_num_threads().clamp(1, rows);
        self.segments.resize_with(parts, Segment::default);
        for (w, segment) in self.segments.iter_mut().enumerate() {
            segment.rows = (w * rows / parts)..((w + 1) * rows / parts);
        }
        let (cells, sorted) = (&self.cells, &self.sorted);
        if parts == 1 {
            self.segments[0].build(cells, sorted, domain);
        } else {
            self.segments.par_iter_mut().for_each(|segment| segment.build(cells, sorted, domain));
        }
        self.x_ref.clear();
        self.x_ref.extend_from_slice(x);
        self.y_ref.clear();
        self.y_ref.extend_from_slice(y);
        self.valid = true;
        self.generation += 1;
    }

    /// Whether the next `update` at positions (`x`, `y`) will rebuild the list.
    pub fn stale(&self, x: &[f64], y: &[f64], domain: &Domain) -> bool {
        !self.valid || x.len() != self.x_ref.len() || self.moved_half_skin(x, y, domain)
    }

    /// Whether the displacements since the build could have brought a pair not in the list
    /// within r_c. A pair's separation changes by d_i - d_j, and |d_i - d_j| <= |d_i - u| +
    /// |d_j - u| for any common vector u, so the list stays complete while every displacement
    /// lies within skin / 2 (less a rounding margin) of one u. u is the centre of the bounding box
    /// of the displacements: a uniform drift (the mean flow) then costs no rebuilds; only the
    /// spread of the displacements (thermal motion, shear) does. Always true for skin 0.
    fn moved_half_skin(&self, x: &[f64], y: &[f64], domain: &Domain) -> bool {
        let displacement = |k: usize| (domain.image_x(x[k] - self.x_ref[k]), domain.image_y(y[k] - self.y_ref[k]));
        let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
        for k in 0..x.len() {
            let (dx, dy) = displacement(k);
            lo = (lo.0.min(dx), lo.1.min(dy));
            hi = (hi.0.max(dx), hi.1.max(dy));
        }
        let centre = (0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1));
        let limit = 0.5 * self.skin * (1.0 - LIMIT_MARGIN);
        let limit2 = limit * limit;
        (0..x.len()).any(|k| {
            let (dx, dy) = displacement(k);
            let (ux, uy) = (dx - centre.0, dy - centre.1);
            ux * ux + uy * uy >= limit2
        })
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
                    assert!((0..s.len()).all(|k| s.entry_ids(k) == (id[s.entry(k).0], id[s.entry(k).1])));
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
}
