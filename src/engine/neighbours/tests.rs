//! Tests of the pair list.

use super::build::*;
use super::drift::*;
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
        Domain::new([0.0, -1.0], [12.3, 7.5], [true, false]),
        Domain::new([0.0, 0.0], [9.0, 6.2], [true, true]),
        Domain::new([0.0, 0.0], [3.5, 3.2], [true, true]),
    ] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = (4.0 * d.length[0] * d.length[1]) as usize;
        let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
        let mut y: Vec<f64> = (0..n).map(|_| d.origin[1] + rng.random::<f64>() * d.length[1]).collect();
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
                x[k] = (x[k] + 0.04 * (rng.random::<f64>() - 0.5)).rem_euclid(d.length[0]);
                let yk = y[k] + 0.04 * (rng.random::<f64>() - 0.5);
                y[k] = if d.periodic[1] {
                    d.origin[1] + (yk - d.origin[1]).rem_euclid(d.length[1])
                } else {
                    yk.clamp(d.origin[1], d.origin[1] + d.length[1])
                };
            }
        }
        assert!(rebuilds > 1 && rebuilds < 40, "{rebuilds} rebuilds in 40 updates");
    }
}

/// Random points at density 4 in `d` (seeded by `seed`), with ids scrambled from storage
/// order, and the layer of width 1 above `d.y0` made of walls.
fn points_with_walls(d: &Domain, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<u32>, Vec<u8>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = (4.0 * d.length[0] * d.length[1]) as usize;
    let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let y: Vec<f64> = (0..n).map(|_| d.origin[1] + rng.random::<f64>() * d.length[1]).collect();
    let id: Vec<u32> = (0..n as u32).map(|k| (k * 7919) % n as u32).collect();
    let kind = y.iter().map(|&y| if y < d.origin[1] + 1.0 { WALL } else { FLUID }).collect();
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
    for d in [Domain::new([0.0, -1.0], [12.3, 7.5], [true, false]), Domain::new([0.0, 0.0], [9.0, 6.2], [true, true])] {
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
    let d = Domain::new([0.0, -1.0], [30.3, 12.5], [true, false]);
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
    let d = Domain::new([0.0, -1.0], [12.3, 7.5], [true, false]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let n = (4.0 * d.length[0] * d.length[1]) as usize;
    let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let mut y: Vec<f64> = (0..n).map(|_| d.origin[1] + rng.random::<f64>() * d.length[1]).collect();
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
    let d = Domain::new([0.0, 0.0], [3.0, 3.0], [true, true]);
    assert_eq!(PairList::new(&d, 0.3).skin(), 0.0);
    let d = Domain::new([0.0, 0.0], [3.6, 30.0], [true, true]);
    assert!((PairList::new(&d, 0.3).skin() - 0.2).abs() < 1e-9);
}

#[test]
fn skin_zero_rebuilds_every_update_and_matches_the_cell_list() {
    let d = Domain::new([0.0, 0.0], [8.0, 5.0], [true, true]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let x: Vec<f64> = (0..160).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let y: Vec<f64> = (0..160).map(|_| rng.random::<f64>() * d.length[1]).collect();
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
        (Domain::new([0.0, -1.0], [12.0, 8.0], [true, false]), 4 * 37 + 3),
        (Domain::new([0.0, 0.0], [9.0, 9.0], [true, true]), 5),
    ] {
        let x_ref: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
        let y_ref: Vec<f64> = (0..n).map(|_| d.origin[1] + rng.random::<f64>() * d.length[1]).collect();
        // Moves of up to 0.2, wrapped into the box, and one NaN, which the box passes over.
        let wrap = |v: f64, l: f64| v.rem_euclid(l);
        let mut x: Vec<f64> = x_ref.iter().map(|&v| wrap(v + 0.4 * rng.random::<f64>() - 0.2, d.length[0])).collect();
        let y: Vec<f64> = y_ref
            .iter()
            .map(|&v| {
                if d.periodic[1] {
                    d.origin[1] + wrap(v - d.origin[1] + 0.4 * rng.random::<f64>() - 0.2, d.length[1])
                } else {
                    v + 0.4 * rng.random::<f64>() - 0.2
                }
            })
            .collect();
        x[n / 2] = f64::NAN;
        let mut plain = Drift::EMPTY;
        for k in 0..n {
            let (dx, dy) = displacement(k, (&x, &y), (&x_ref, &y_ref), &d);
            plain =
                Drift { lo: (plain.lo.0.min(dx), plain.lo.1.min(dy)), hi: (plain.hi.0.max(dx), plain.hi.1.max(dy)) };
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
    let d = Domain::new([0.0, 0.0], [40.0, 40.0], [true, true]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let n = 3 * STALE_BLOCK + 100;
    let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let mut y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[1]).collect();
    let moved = [(3, (1.0, 0.0)), (STALE_BLOCK + 7, (-1.0, 0.0)), (2 * STALE_BLOCK, (0.0, 1.0)), (n - 1, (0.0, -1.0))];
    for &(k, (ux, uy)) in &moved {
        x.push((x[k] + 1.35 * ux).rem_euclid(d.length[0]));
        y.push((y[k] + 1.35 * uy).rem_euclid(d.length[1]));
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
            x[k] = (x[k] + step * ux).rem_euclid(d.length[0]);
            y[k] = (y[k] + step * uy).rem_euclid(d.length[1]);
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
    let d = Domain::new([0.0, 0.0], [64.0, 32.0], [true, true]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let n = 8192;
    let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[1]).collect();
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
                x[slot] = (x[slot] + sign * 0.18).rem_euclid(d.length[0]);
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
    let d = Domain::new([0.0, 0.0], [20.0, 20.0], [true, false]);
    let mut list = PairList::new(&d, 0.3);
    let width = d.length[0] / (list.cells.cell_count() / list.cells.rows()) as f64;
    assert!(width >= 1.3 && (d.length[1] / list.cells.rows() as f64 - width).abs() < 1e-12);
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
    let d = Domain::new([0.0, 0.0], [20.0, 20.0], [true, false]);
    let mut list = PairList::new(&d, 0.3);
    let width = d.length[0] / (list.cells.cell_count() / list.cells.rows()) as f64;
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
    let d = Domain::new([0.0, 0.0], [40.0, 40.0], [true, false]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let n = (2.0 * d.length[0] * d.length[1]) as usize;
    let mut x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let mut y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * d.length[1]).collect();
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
            x[k] = (x[k] + 0.01 * y[k] / d.length[1] + 0.03 * (rng.random::<f64>() - 0.5)).rem_euclid(d.length[0]);
            y[k] = (y[k] + 0.03 * (rng.random::<f64>() - 0.5)).clamp(d.origin[1], d.origin[1] + d.length[1]);
        }
    }
    // The first update builds the list.
    assert!(
        rebuilds > 2 && rebuilds - 1 < beyond_half_skin,
        "{rebuilds} rebuilds, {beyond_half_skin} updates beyond skin / 2"
    );
}
