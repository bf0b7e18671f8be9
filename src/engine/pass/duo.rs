//! How the two workers of a duo share out the blocks of the pair list as they go.

use std::ops::Range;
use std::sync::atomic::AtomicUsize;

use crossbeam_utils::CachePadded;

use super::batch::hull;
use crate::engine::neighbours::Segment;
use crate::engine::team::FromBothEnds;

/// The blocks of the list that two workers share out: those of two adjacent segments (one, for
/// a worker without a partner), in cell order. The first worker takes blocks from the front,
/// the second from the back, in claims that shrink as the blocks left do ([`FromBothEnds`]),
/// until they meet. So a thread whose core runs faster takes more of the pairs, and each
/// worker's blocks stay contiguous in cell order, which keeps its window of slots narrow. Which
/// worker evaluates a pair does not change a bit: the sums are exact.
#[derive(Clone, Copy)]
pub(super) struct Duo<'a> {
    /// The first worker's segment, then the second's (if any).
    pub segments: &'a [Segment],
    /// Claims made so far by either worker (may run past the last).
    pub taken: &'a AtomicUsize,
}

impl<'a> Duo<'a> {
    /// The duo of worker `k` among the workers of `segments` (one per segment): workers 2m
    /// and 2m + 1 share the blocks of segments 2m and 2m + 1.
    pub(super) fn of(k: usize, segments: &'a [Segment], counts: &'a [CachePadded<DuoCounts>]) -> Duo<'a> {
        let first = k / 2 * 2;
        Duo { segments: &segments[first..(first + 2).min(segments.len())], taken: &counts[k / 2].blocks }
    }

    pub(super) fn block_count(&self) -> usize {
        self.segments.iter().map(Segment::block_count).sum()
    }

    /// Block `b` of the duo: its segment and the block's index there.
    pub(super) fn block(&self, b: usize) -> (&'a Segment, usize) {
        let in_first = self.segments[0].block_count();
        if b < in_first { (&self.segments[0], b) } else { (&self.segments[1], b - in_first) }
    }

    /// The smallest range of slots that the pairs of `blocks` touch.
    pub(super) fn window(&self, blocks: Range<usize>) -> Range<usize> {
        blocks.map(|b| self.block(b)).fold(0..0, |w, (segment, b)| hull(&w, &segment.block_window(b)))
    }

    /// The slots that any block of the duo may touch: what a worker of the duo may write,
    /// before the blocks are shared out.
    pub(super) fn reach(&self) -> Range<usize> {
        self.segments.iter().fold(0..0, |w, segment| hull(&w, &segment.window()))
    }
}

/// What a worker's thread knows once its pass is done, when every block of its duo is taken.
#[derive(Clone, Debug, Default)]
pub(super) struct Meet {
    /// The other worker of the duo, if any, and its window (that worker may still be at work).
    pub partner: Option<(usize, Range<usize>)>,
}

/// What the two workers of a duo count in one pass, in one cache line: their claims of blocks
/// ([`Duo`]) and of slots to finish, and where the latter met (in units of [`FINISH_UNIT`]
/// slots, stored by both threads, read once the phase is over).
#[derive(Default)]
pub(super) struct DuoCounts {
    pub blocks: AtomicUsize,
    pub slots: AtomicUsize,
    pub met: AtomicUsize,
}

/// A worker's side of its duo.
#[derive(Clone, Copy)]
pub(super) struct Share<'a> {
    pub duo: Duo<'a>,
    /// Whether the worker takes the blocks from the back (the second of the duo).
    pub from_back: bool,
}

impl<'a> Share<'a> {
    /// The worker's claims of its duo's blocks ([`FromBothEnds`], down to one block, so that
    /// the workers meet within a block of each other); each claim's blocks are read forward (a
    /// worker that stepped back block by block through memory would defeat the prefetchers).
    pub(super) fn claims(&self) -> FromBothEnds<'a> {
        FromBothEnds::new(self.duo.taken, self.duo.block_count(), 1, self.from_back)
    }

    /// The other worker's blocks, once every block is taken and the first worker took `front`.
    pub(super) fn partners_blocks(&self, front: usize) -> Range<usize> {
        if self.from_back { 0..front } else { front..self.duo.block_count() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::domain::Domain;
    use crate::engine::neighbours::PairList;
    use rand::{RngExt, SeedableRng};
    use std::time::Duration;

    /// The pair list of random points at density 4 in a periodic box `lx` x `ly`, built on two
    /// threads (two segments).
    fn list_of_two_segments(lx: f64, ly: f64) -> PairList {
        let domain = Domain::new([0.0, 0.0], [lx, ly], [true, true]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = (4.0 * lx * ly) as usize;
        let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * lx).collect();
        let y: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * ly).collect();
        let id: Vec<u32> = (0..n as u32).collect();
        let kind = vec![0u8; n];
        let mut list = PairList::new(&domain, 0.3);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
        pool.install(|| list.update(&x, &y, &id, (&kind, crate::engine::state::KindSet::default()), &domain));
        assert_eq!(list.segments().len(), 2, "one segment per thread");
        list
    }

    /// The two workers of a duo claim every block of both segments once: the first worker the
    /// blocks before the meeting point, the second those after it, each side computes the same
    /// meeting point and the other's blocks, and a worker slowed down takes fewer blocks. Each
    /// block's window holds the slots of its pairs, and the smallest and largest of them. In a
    /// short list and a long one.
    #[test]
    fn the_workers_of_a_duo_take_every_block_once_and_meet() {
        for (lx, ly) in [(40.0, 20.0), (160.0, 80.0)] {
            let list = list_of_two_segments(lx, ly);
            let segments = list.segments();
            for slow in [None, Some(false), Some(true)] {
                let counts: [CachePadded<DuoCounts>; 1] = Default::default();
                let duo = Duo::of(0, segments, &counts);
                assert_eq!(duo.segments.len(), 2);
                let count = duo.block_count();
                let claims = |from_back: bool| {
                    let share = Share { duo, from_back };
                    let (mut claims, mut blocks) = (share.claims(), Vec::new());
                    for group in claims.by_ref() {
                        blocks.extend(group);
                        if slow == Some(from_back) {
                            std::thread::sleep(Duration::from_millis(2));
                        }
                    }
                    (share, claims.meeting_point(), blocks)
                };
                let ((front, front_meet, front_blocks), (back, meet, mut back_blocks)) = std::thread::scope(|scope| {
                    let first = scope.spawn(|| claims(false));
                    let second = scope.spawn(|| claims(true));
                    (first.join().expect("front"), second.join().expect("back"))
                });
                back_blocks.sort_unstable();
                assert_eq!(front_meet, meet, "both sides see one meeting point");
                assert_eq!(front_blocks, (0..meet).collect::<Vec<_>>());
                assert_eq!(back_blocks, (meet..count).collect::<Vec<_>>());
                assert_eq!(front.partners_blocks(meet), meet..count);
                assert_eq!(back.partners_blocks(meet), 0..meet);
                match slow {
                    Some(false) => assert!(meet < count / 2, "the slow first worker took {meet} of {count}"),
                    Some(true) => assert!(meet > count / 2, "the slow second worker took {} of {count}", count - meet),
                    None => {}
                }
            }
            // Block windows: tight around the slots of the block's pairs.
            let counts: [CachePadded<DuoCounts>; 1] = Default::default();
            let duo = Duo::of(1, segments, &counts);
            for b in 0..duo.block_count() {
                let (segment, k) = duo.block(b);
                let [first, second] = segment.entries(segment.block(k));
                let lo = first.iter().chain(second).min().copied().expect("a full block") as usize;
                let hi = first.iter().chain(second).max().copied().expect("a full block") as usize;
                assert_eq!(duo.window(b..b + 1), lo..hi + 1, "block {b}");
            }
            assert_eq!(duo.window(0..duo.block_count()), duo.reach());
        }
    }
}
