//! Tests of the team.

use super::*;
use std::sync::Barrier;

#[test]
fn every_member_runs_once_per_task_and_results_combine_in_item_order() {
    for size in [1, 2, 3] {
        with_team(size, || {
            assert_eq!(threads(), size);
            for round in 0..200u64 {
                let items = (0..5u64).map(|k| k + round);
                let joined = map_reduce(
                    items,
                    |k| vec![k * k],
                    Vec::new,
                    |mut a, b| {
                        a.extend(b);
                        a
                    },
                );
                assert_eq!(joined, (0..5u64).map(|k| (k + round) * (k + round)).collect::<Vec<_>>());
            }
        });
    }
}

#[test]
fn a_panic_in_a_member_reaches_the_caller_and_the_team_goes_on() {
    with_team(2, || {
        let caught = catch_unwind(AssertUnwindSafe(|| {
            for_each(0..2, |k| assert!(k != 1, "member task failed"));
        }));
        assert!(caught.is_err());
        let sum = map_reduce(0..2u32, |k| k + 1, || 0, |a, b| a + b);
        assert_eq!(sum, 3);
    });
}

/// In a phase whose items run together, each item waits for what the other hands over; an
/// item that panics before it hands its value over makes the waiter panic instead of wait
/// for ever. Without a team, or inside a phase, items need not run together.
#[test]
fn items_that_run_together_hand_values_over_and_a_panic_does_not_hang() {
    assert!(!runs_together(2) && runs_together(1));
    with_team(2, || {
        assert!(runs_together(2) && !runs_together(3));
        for round in 0..100u64 {
            let handoffs: [Handoff<u64>; 2] = Default::default();
            let seen = map_reduce(
                0..2usize,
                |k| {
                    handoffs[k].promise().keep(round + k as u64);
                    vec![handoffs[1 - k].wait()]
                },
                Vec::new,
                |mut a, b| {
                    a.extend(b);
                    a
                },
            );
            assert_eq!(seen, vec![round + 1, round]);
        }
        let nested = map_reduce(0..2, |_| runs_together(2), || true, |a, b| a && b);
        assert!(!nested, "a phase inside a phase runs its items one after another");
        let handoffs: [Handoff<u64>; 2] = Default::default();
        let caught = catch_unwind(AssertUnwindSafe(|| {
            for_each(0..2usize, |k| {
                let promise = handoffs[k].promise();
                assert!(k != 1, "item 1 fails before it hands over");
                promise.keep(7);
                handoffs[1 - k].wait();
            });
        }));
        assert!(caught.is_err());
    });
}

/// Two members claiming from either end take every unit once, the first those before the
/// meeting point and the second those after it, both see the same meeting point, the last
/// claim is of the smallest size, a member slowed down takes less, and the claims are far
/// fewer than the units; a member alone takes every unit.
#[test]
fn two_members_claim_every_unit_once_from_either_end() {
    for (count, smallest) in [(0, 1), (1, 1), (90, 1), (1_000, 4), (20_000, 1)] {
        for slow in [None, Some(false), Some(true)] {
            let taken = AtomicUsize::new(0);
            // Both members start together; a slow one waits 1 ms before each claim, so that
            // only a host that stalls the other member for milliseconds could let it take
            // half (the test once failed with 300 us after each claim and no common start).
            let start = Barrier::new(2);
            let claims = |from_back: bool| {
                let mut claims = FromBothEnds::new(&taken, count, smallest, from_back);
                let mut mine = Vec::new();
                start.wait();
                let pause = || {
                    if slow == Some(from_back) {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                };
                pause();
                for units in claims.by_ref() {
                    assert!(!units.is_empty());
                    mine.push(units);
                    pause();
                }
                (claims.meeting_point(), mine)
            };
            let ((front_meet, front), (meet, mut back)) = std::thread::scope(|scope| {
                let first = scope.spawn(|| claims(false));
                let second = scope.spawn(|| claims(true));
                (first.join().expect("front"), second.join().expect("back"))
            });
            assert_eq!(front_meet, meet, "one meeting point");
            back.reverse();
            let joined = |claims: &[Range<usize>], from: usize| {
                claims.iter().fold(from, |end, units| {
                    assert_eq!(units.start, end, "claims adjoin");
                    units.end
                })
            };
            assert_eq!(joined(&front, 0), meet);
            assert_eq!(joined(&back, meet), count);
            // The claim that took the last units was of the smallest size (or what was left).
            let last = front.last().into_iter().chain(back.first()).map(|u| u.len()).min();
            assert!(last.is_none_or(|len| len <= smallest), "claims shrink to the meeting point");
            if count >= 1_000 {
                match slow {
                    Some(false) => assert!(meet < count / 2, "the slow first member took {meet} of {count}"),
                    Some(true) => {
                        assert!(meet > count / 2, "the slow second member took {} of {count}", count - meet)
                    }
                    None => {}
                }
                assert!(
                    front.len() + back.len() < count / smallest / 4,
                    "{} claims of {count}",
                    front.len() + back.len()
                );
            }
        }
        // Alone, from either end.
        for from_back in [false, true] {
            let taken = AtomicUsize::new(0);
            let mut claims = FromBothEnds::new(&taken, count, smallest, from_back);
            let units: usize = claims.by_ref().map(|u| u.len()).sum();
            assert_eq!(units, count);
            assert_eq!(claims.meeting_point(), if from_back { 0 } else { count });
        }
    }
}

#[test]
fn without_a_team_the_phases_run_on_rayon() {
    let sum = map_reduce(0..4u32, |k| k, || 0, |a, b| a + b);
    assert_eq!(sum, 6);
}
