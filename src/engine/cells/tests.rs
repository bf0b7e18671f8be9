//! Tests of the cell list.

use super::*;
use rand::{RngExt, SeedableRng};

fn random_points(n: usize, d: &Domain, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<u32>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let x = (0..n).map(|_| rng.random::<f64>() * d.length[0]).collect();
    let y = (0..n).map(|_| d.origin[1] + rng.random::<f64>() * d.length[1]).collect();
    let mut id: Vec<u32> = (0..n as u32).collect();
    id.reverse();
    (x, y, id)
}

/// Every position in the square around a centre (taken inside the box or up to a period
/// outside it), wrapped into the box, lies in a cell that `any_cell_near` visits, in a
/// periodic box and a bounded one, for squares narrower and wider than a cell.
#[test]
fn the_cells_near_a_square_hold_every_position_in_it() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for d in [Domain::new([0.0, -1.0], [9.1, 6.5], [true, false]), Domain::new([0.0, 0.0], [8.0, 7.3], [true, true])] {
        let cells = CellList::with_cutoff(&d, 1.3);
        for _ in 0..200 {
            let centre = (
                rng.random_range(-d.length[0]..2.0 * d.length[0]),
                d.origin[1] + rng.random_range(-d.length[1]..2.0 * d.length[1]),
            );
            let reach = rng.random_range(0.05..3.0);
            let mut visited = vec![false; cells.cell_count()];
            assert!(!cells.any_cell_near([centre.0, centre.1], reach, |c| {
                visited[c] = true;
                false
            }));
            for _ in 0..200 {
                let x = (centre.0 + reach * rng.random_range(-1.0..1.0)).rem_euclid(d.length[0]);
                let y = centre.1 + reach * rng.random_range(-1.0..1.0);
                let y = if d.periodic[1] { d.origin[1] + (y - d.origin[1]).rem_euclid(d.length[1]) } else { y };
                assert!(visited[cells.cell_index(x, y)], "({x}, {y}) near {centre:?} within {reach}");
            }
        }
    }
}

#[test]
fn cell_list_finds_the_brute_force_pairs() {
    for (k, d) in [
        Domain::new([0.0, 0.0], [7.3, 5.5], [true, true]),
        Domain::new([0.0, -1.0], [10.0, 6.0], [true, false]),
        Domain::new([0.0, 0.0], [3.0, 3.0], [true, true]),
    ]
    .iter()
    .enumerate()
    {
        let (x, y, id) = random_points(400, d, k as u64);
        let mut cells = CellList::new(d);
        cells.build(&x, &y);
        assert_eq!(cell_list_pairs(&cells, &x, &y, &id, d), brute_force_pairs(&x, &y, &id, d));
    }
}

/// Above the serial size the sort runs in parallel chunks: the members are those of a
/// sequential stable sort of the slots by cell.
#[test]
fn the_sort_in_chunks_is_the_stable_sort_by_cell() {
    let d = Domain::new([0.0, -1.0], [30.0, 22.0], [true, false]);
    let (x, y, _) = random_points(6000, &d, 8);
    let mut cells = CellList::new(&d);
    cells.build(&x, &y);
    let mut slots: Vec<u32> = (0..6000).collect();
    slots.sort_by_key(|&k| cells.cell_index(x[k as usize], y[k as usize]));
    assert_eq!(cells.cell_order(), &slots[..]);
    for c in [0, 17, cells.cell_count() - 1] {
        assert!(cells.cell(c).iter().all(|&k| cells.cell_index(x[k as usize], y[k as usize]) == c));
    }
}

#[test]
fn candidate_weights_count_the_stencil_pairs_and_blocks_split_them_evenly() {
    for (d, walls) in [
        (Domain::new([0.0, 0.0], [10.0, 7.0], [true, true]), false),
        (Domain::new([0.0, -1.0], [10.0, 9.0], [true, false]), false),
        (Domain::new([0.0, -1.0], [10.0, 9.0], [true, false]), true),
    ] {
        let (x, y, _) = random_points(400, &d, 3);
        let mut cells = CellList::new(&d);
        cells.build(&x, &y);
        let ncell = cells.cell_count();
        // Walls: the layers below y = 0 and above y = 7, flagged in cell order.
        let wall = |k: u32| walls && !(0.0..7.0).contains(&y[k as usize]);
        let left_out: Vec<u32> = cells.cell_order().iter().map(|&k| wall(k) as u32).collect();
        // Candidate pairs per home cell, counted pair by pair over the cell pairs of the
        // stencil (each home cell is visited first alone, then with each neighbour).
        let members = cells.cell_order().to_vec();
        let mut weight = Vec::with_capacity(ncell);
        cells.for_each_cell_pair_in_rows(0..cells.rows(), |home, other| {
            let home = &members[home];
            let kept = |i: u32, j: u32| !(wall(i) && wall(j)) as usize;
            match other {
                None => weight.push(
                    (0..home.len())
                        .flat_map(|a| (a + 1..home.len()).map(move |b| (a, b)))
                        .map(|(a, b)| kept(home[a], home[b]))
                        .sum(),
                ),
                Some(o) => {
                    *weight.last_mut().unwrap() += home
                        .iter()
                        .flat_map(|&i| members[o.clone()].iter().map(move |&j| (i, j)))
                        .map(|(i, j)| kept(i, j))
                        .sum::<usize>()
                }
            }
        });
        assert_eq!(weight.len(), ncell);
        let mut counted = Vec::new();
        cells.candidate_weights(&left_out, &mut counted);
        assert_eq!(counted, weight.iter().map(|&w| w as u64).collect::<Vec<_>>());
        let total: usize = weight.iter().sum();
        let heaviest = *weight.iter().max().unwrap();
        for parts in [1, 2, 3, 7] {
            let blocks = cells.balanced_blocks(parts, &counted);
            assert_eq!(blocks.len(), parts);
            assert_eq!(blocks.first().unwrap().start, 0);
            assert_eq!(blocks.last().unwrap().end, ncell);
            assert!(blocks.windows(2).all(|w| w[0].end == w[1].start));
            // Each block is within one cell's candidates of its share.
            let counts: Vec<usize> = blocks.iter().map(|b| weight[b.clone()].iter().sum()).collect();
            assert!(counts.iter().all(|&n| n.abs_diff(total / parts) <= heaviest), "{counts:?}");
        }
        let many = cells.balanced_blocks(500, &counted);
        assert!(many.len() <= ncell && many.iter().all(|b| !b.is_empty()));
        assert_eq!(many.iter().map(|b| weight[b.clone()].iter().sum::<usize>()).sum::<usize>(), total);
    }
}
