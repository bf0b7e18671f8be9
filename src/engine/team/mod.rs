//! A team of threads for the parallel phases of a time step: one task per thread, threads that
//! stay awake between phases.
//!
//! A step has five or six short parallel phases (tens of microseconds each in the paper channel).
//! Between them rayon's idle workers yield and then sleep, and waking a sleeping worker cost
//! 15-20 microseconds per phase on the development VM (measured with a join after a 14
//! microsecond serial gap), a fifth of a two-thread step. A [`Team`] keeps its helpers spinning
//! for [`SPIN`] after each task and parks them only after that, so a phase starts within a
//! fraction of a microsecond. A hand-over is a chain of cache-line transfers between the cores
//! (about 0.1-0.2 microseconds each on the development VM), so the task and its epoch share one
//! line, and each item and its result have their own: an empty two-thread phase costs about
//! 1 microsecond (1.2-1.4 with a mutex for the task and for each item). The run driver installs
//! one for its step loop ([`with_team`]); elsewhere (tests, validation, the per-phase
//! benchmarks) [`for_each`] and [`map_reduce`] run on rayon. The split of the work is the same in
//! both cases (one item per thread), and results do not depend on which thread runs which item.

use std::cell::{RefCell, UnsafeCell};
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, AtomicUsize, Ordering};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

use arrayvec::ArrayVec;
use crossbeam_utils::CachePadded;
use rayon::prelude::*;

/// How long a helper spins for the next task before it parks.
const SPIN: Duration = Duration::from_micros(200);

/// Largest team (items per phase).
pub const MAX_THREADS: usize = 64;

/// The task of the current phase, lifetime erased (see [`Team::run`]).
type Task = *const (dyn Fn(usize) + Sync + 'static);

/// What the calling thread and the helpers share.
struct Shared {
    /// The current task and its epoch, in one cache line: a helper that sees the new epoch has
    /// the task with the same transfer from the caller's core.
    posted: CachePadded<Posted>,
    /// Helpers that have not finished the current task (its own line: the helpers write it).
    pending: CachePadded<AtomicUsize>,
    /// Whether a helper's task panicked.
    panicked: AtomicBool,
    /// Whether the helpers should exit.
    stop: AtomicBool,
    /// Per helper: whether it is about to park (so the caller must unpark it).
    parking: Vec<AtomicBool>,
}

/// The task of the current phase and its number.
struct Posted {
    /// Advanced once per task, after `task` is written.
    epoch: AtomicU64,
    /// Written by the caller only while no helper runs a task (`pending` is 0); read by a
    /// helper only between seeing a new `epoch` and decrementing `pending`. The epoch's
    /// release and acquire and those of `pending` order the two, so they never race. It is not
    /// cleared after a task: the dangling pointer is never read before the next task replaces it.
    task: UnsafeCell<Option<SendTask>>,
}

// SAFETY: `task` is accessed as its documentation says, so never by two threads at once
// without a happens-before order.
unsafe impl Sync for Posted {}

/// A task pointer that may cross threads: the task is `Sync`, and [`Team::run`] keeps it alive
/// until every helper is done with it.
#[derive(Clone, Copy)]
struct SendTask(Task);
// SAFETY: the pointee is `Sync` and outlives every use (see `Team::run`).
unsafe impl Send for SendTask {}

/// A fixed team of threads: the calling thread is member 0, helpers are members 1..size.
pub struct Team {
    shared: Arc<Shared>,
    helpers: Vec<(Thread, JoinHandle<()>)>,
    /// Whether a task is running (a nested `run` executes its items on the calling thread).
    busy: AtomicBool,
}

impl Team {
    /// A team of `size` >= 1 threads (the caller and `size - 1` helpers).
    pub fn new(size: usize) -> Team {
        assert!((1..=MAX_THREADS).contains(&size), "team size {size} outside 1..={MAX_THREADS}");
        let shared = Arc::new(Shared {
            posted: CachePadded::new(Posted { epoch: AtomicU64::new(0), task: UnsafeCell::new(None) }),
            pending: CachePadded::new(AtomicUsize::new(0)),
            panicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            parking: (1..size).map(|_| AtomicBool::new(false)).collect(),
        });
        let helpers = (1..size)
            .map(|member| {
                let shared = Arc::clone(&shared);
                let handle = std::thread::Builder::new()
                    .name(format!("team-{member}"))
                    .spawn(move || helper(&shared, member))
                    .expect("spawn a team thread");
                (handle.thread().clone(), handle)
            })
            .collect();
        Team { shared, helpers, busy: AtomicBool::new(false) }
    }

    /// Number of members.
    pub fn size(&self) -> usize {
        self.helpers.len() + 1
    }

    /// Runs `task(member)` for every member, member 0 on the calling thread, and returns when all
    /// are done. A panic in any member is raised here after all have finished.
    pub fn run(&self, task: &(dyn Fn(usize) + Sync)) {
        if self.helpers.is_empty() || self.busy.swap(true, Ordering::Acquire) {
            // One member, or a task started from inside a task: every member's part here.
            (0..self.size()).for_each(task);
            return;
        }
        // SAFETY: the lifetime is erased only while this call waits for every helper to finish
        // the task (`pending` reaches 0 below, also when a task panics), so no helper uses the
        // pointer after `task` is gone.
        let erased: Task = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Task>(task) };
        let shared = &*self.shared;
        // SAFETY: no helper is running a task (the last `run` waited for `pending` to reach 0),
        // so none reads `task` now (see `Posted::task`).
        unsafe { *shared.posted.task.get() = Some(SendTask(erased)) };
        shared.pending.store(self.helpers.len(), Ordering::SeqCst);
        shared.posted.epoch.fetch_add(1, Ordering::SeqCst);
        for (k, (thread, _)) in self.helpers.iter().enumerate() {
            if shared.parking[k].load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
        let mine = catch_unwind(AssertUnwindSafe(|| task(0)));
        // Spin for the helpers (yielding the core after a while).
        let waiting = Instant::now();
        while shared.pending.load(Ordering::Acquire) != 0 {
            pause(waiting);
        }
        self.busy.store(false, Ordering::Release);
        if let Err(payload) = mine {
            resume_unwind(payload);
        }
        if shared.panicked.swap(false, Ordering::SeqCst) {
            panic!("a team thread panicked (its message is above)");
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        for (thread, _) in &self.helpers {
            thread.unpark();
        }
        for (_, handle) in self.helpers.drain(..) {
            let _ = handle.join();
        }
    }
}

/// One round of a wait that began at `since`: a spin-loop hint for [`SPIN`], then the core
/// yielded, in case the thread waited for is waiting for a core (more runnable threads than
/// cores).
#[inline]
fn pause(since: Instant) {
    if since.elapsed() < SPIN {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

/// The loop of helper `member`: wait for a new task (spinning, then parked), run its part.
fn helper(shared: &Shared, member: usize) {
    let mut seen = 0;
    loop {
        let mut since = Instant::now();
        let mut spins = 0u32;
        loop {
            let epoch = shared.posted.epoch.load(Ordering::SeqCst);
            if epoch != seen {
                seen = epoch;
                break;
            }
            if shared.stop.load(Ordering::SeqCst) {
                return;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(1024) || since.elapsed() < SPIN {
                std::hint::spin_loop();
                continue;
            }
            // Announce the park, then look again, so that a task posted meanwhile is seen
            // either here or through the caller's unpark.
            let flag = &shared.parking[member - 1];
            flag.store(true, Ordering::SeqCst);
            if shared.posted.epoch.load(Ordering::SeqCst) == seen && !shared.stop.load(Ordering::SeqCst) {
                std::thread::park_timeout(Duration::from_millis(10));
            }
            flag.store(false, Ordering::SeqCst);
            since = Instant::now();
        }
        // SAFETY: a new epoch was seen and `pending` not yet decremented (see `Posted::task`).
        let task = unsafe { *shared.posted.task.get() }.expect("a task was posted");
        // SAFETY: the caller keeps the task alive until `pending` reaches 0 (see `Team::run`).
        let outcome = catch_unwind(AssertUnwindSafe(|| unsafe { (*task.0)(member) }));
        if outcome.is_err() {
            shared.panicked.store(true, Ordering::SeqCst);
        }
        shared.pending.fetch_sub(1, Ordering::AcqRel);
    }
}

thread_local! {
    /// The team installed on this thread by [`with_team`].
    static CURRENT: RefCell<Option<Arc<Team>>> = const { RefCell::new(None) };
}

/// Runs `body` with a team of `size` threads installed on this thread: the phases it starts
/// through [`for_each`] and [`map_reduce`] run on the team instead of rayon.
pub fn with_team<R>(size: usize, body: impl FnOnce() -> R) -> R {
    let team = Arc::new(Team::new(size.clamp(1, MAX_THREADS)));
    let previous = CURRENT.with(|c| c.replace(Some(team)));
    let result = catch_unwind(AssertUnwindSafe(body));
    CURRENT.with(|c| *c.borrow_mut() = previous);
    result.unwrap_or_else(|payload| resume_unwind(payload))
}

/// The team installed on this thread, if any.
fn current() -> Option<Arc<Team>> {
    CURRENT.with(|c| c.borrow().clone())
}

/// Number of parts a parallel phase is split into: the installed team's size, else rayon's
/// thread count.
pub fn threads() -> usize {
    current().map_or_else(rayon::current_num_threads, |t| t.size()).clamp(1, MAX_THREADS)
}

/// Whether a phase of `count` items ([`for_each`], [`map_reduce`]) runs them all at the same
/// time, item k on member k of the installed team, so that an item may wait for what another
/// hands over ([`Handoff`]): not on rayon, whose items may run one after another on one thread,
/// nor in a phase started from inside a phase. A single item always does.
pub fn runs_together(count: usize) -> bool {
    count <= 1 || current().is_some_and(|team| count <= team.size() && !team.busy.load(Ordering::Acquire))
}

/// A value that one item of a parallel phase hands over to the others, which wait for it: within
/// a phase whose items run together ([`runs_together`]), or in a later phase.
pub struct Handoff<T> {
    /// [`OPEN`], [`PROMISED`], [`HANDED`] or [`ABANDONED`]; `value` is written before `HANDED`
    /// is stored (release) and read after it is loaded (acquire).
    state: AtomicU8,
    value: UnsafeCell<Option<T>>,
}

/// States of a [`Handoff`]: nothing yet, promised by an item, handed over, and abandoned (the
/// item that promised it panicked).
const OPEN: u8 = 0;
const PROMISED: u8 = 1;
const HANDED: u8 = 2;
const ABANDONED: u8 = 3;

// SAFETY: `value` is written once, by the holder of the only `Promise`, before `HANDED` is
// stored with release ordering, and read only after `HANDED` is loaded with acquire ordering.
unsafe impl<T: Send + Sync> Sync for Handoff<T> {}

impl<T> Default for Handoff<T> {
    fn default() -> Self {
        Handoff { state: AtomicU8::new(OPEN), value: UnsafeCell::new(None) }
    }
}

impl<T: Copy> Handoff<T> {
    /// The promise to hand the value over, which one item takes before it computes the value.
    /// Panics if the value was promised before.
    pub fn promise(&self) -> Promise<'_, T> {
        let taken = self.state.compare_exchange(OPEN, PROMISED, Ordering::Acquire, Ordering::Relaxed);
        assert!(taken.is_ok(), "a value handed over once only");
        Promise { handoff: self, kept: false }
    }

    /// The value, once handed over: spins for it (yielding the core after [`SPIN`]). Panics
    /// when the item that promised it panicked.
    pub fn wait(&self) -> T {
        let waiting = Instant::now();
        loop {
            match self.state.load(Ordering::Acquire) {
                // SAFETY: handed over, so written before and never written again.
                HANDED => return unsafe { *self.value.get() }.expect("the value is set before it is handed over"),
                ABANDONED => panic!("the item that was to hand over a value panicked"),
                _ => pause(waiting),
            }
        }
    }
}

/// The promise of a [`Handoff`]'s value: [`Promise::keep`] hands it over; dropped unkept (the
/// item panicked) it makes the waiters panic rather than wait for ever.
pub struct Promise<'a, T> {
    handoff: &'a Handoff<T>,
    kept: bool,
}

impl<T> Promise<'_, T> {
    /// Hands `value` over to the waiters.
    pub fn keep(mut self, value: T) {
        // SAFETY: the only promise, so no other thread writes `value`, and none reads it before
        // `HANDED` is stored below.
        unsafe { *self.handoff.value.get() = Some(value) };
        self.handoff.state.store(HANDED, Ordering::Release);
        self.kept = true;
    }
}

impl<T> Drop for Promise<'_, T> {
    fn drop(&mut self) {
        if !self.kept {
            self.handoff.state.store(ABANDONED, Ordering::Release);
        }
    }
}

/// Units of work `0..count` that the two members of a pair share out as they go: the first
/// claims them from the front, the second from the back, until they meet, so that a member
/// whose core runs faster takes more (on a shared host one core may run a third slower than the
/// other for seconds). Each claim is one atomic increment of `taken` (shared by the pair, 0 at
/// the start), and claims shrink as the work left does: claim v takes a quarter of what the
/// claims before it left, at least `smallest` units. The sizes follow from v alone, so each
/// member knows where its claims lie from its own, and once the units run out, where the two
/// met (a cache-line transfer between the cores per claim costs about 0.1 microsecond on the
/// development VM: the paper channel's pair pass shares out its 90 blocks in 17 claims).
/// A member alone (or one whose partner never claims) takes every unit.
pub struct FromBothEnds<'a> {
    taken: &'a AtomicUsize,
    count: usize,
    smallest: usize,
    from_back: bool,
    /// The last claim whose start this member has worked out, and that start.
    claim: usize,
    claimed_before: usize,
    /// The end of this member's units so far (the first member), or their start (the second).
    edge: usize,
}

impl<'a> FromBothEnds<'a> {
    /// The claims of the first member (`from_back` false) or of the second of units `0..count`.
    pub fn new(taken: &'a AtomicUsize, count: usize, smallest: usize, from_back: bool) -> FromBothEnds<'a> {
        let edge = if from_back { count } else { 0 };
        FromBothEnds { taken, count, smallest: smallest.max(1), from_back, claim: 0, claimed_before: 0, edge }
    }

    /// Units of a claim made when `before` units were claimed.
    fn size(&self, before: usize) -> usize {
        let left = self.count - before;
        (left / 4).max(self.smallest).min(left)
    }

    /// Whether this member claims from the back (the second of the pair).
    pub fn from_back(&self) -> bool {
        self.from_back
    }

    /// Where the two members met (the first member's units are `0..meeting_point()`), once
    /// [`Iterator::next`] has returned `None`.
    pub fn meeting_point(&self) -> usize {
        self.edge
    }
}

impl Iterator for FromBothEnds<'_> {
    type Item = Range<usize>;

    /// The units of this member's next claim, or `None` when every unit is taken.
    fn next(&mut self) -> Option<Range<usize>> {
        let v = self.taken.fetch_add(1, Ordering::Relaxed);
        while self.claim < v && self.claimed_before < self.count {
            self.claimed_before += self.size(self.claimed_before);
            self.claim += 1;
        }
        if self.claimed_before >= self.count {
            return None;
        }
        let size = self.size(self.claimed_before);
        let units = if self.from_back { self.edge - size..self.edge } else { self.edge..self.edge + size };
        self.edge = if self.from_back { units.start } else { units.end };
        Some(units)
    }
}

/// Calls `f` on every item (at most [`MAX_THREADS`]) in parallel, item k on member k of the
/// installed team, else on rayon.
pub fn for_each<T: Send>(items: impl Iterator<Item = T>, f: impl Fn(T) + Sync) {
    map_reduce(items, f, || (), |(), ()| ());
}

/// `f` of every item (at most [`MAX_THREADS`]) in parallel, as [`for_each`], combined with
/// `combine` in item order starting from `identity()`: the result does not depend on the
/// thread count when `combine` is exact.
pub fn map_reduce<T: Send, R: Send>(
    items: impl Iterator<Item = T>,
    f: impl Fn(T) -> R + Sync,
    identity: impl Fn() -> R,
    combine: impl Fn(R, R) -> R,
) -> R {
    // Only the slots of the items are written (a phase's 64 padded slots would be 64 lines).
    let mut slots = Slots(ArrayVec::new());
    for item in items {
        assert!(!slots.0.is_full(), "more than {MAX_THREADS} items in one parallel phase");
        slots.0.push(CachePadded::new(Slot { input: UnsafeCell::new(Some(item)), output: UnsafeCell::new(None) }));
    }
    let count = slots.0.len();
    let part = |k: usize| {
        if k < count {
            // SAFETY: item k is run by exactly one member (see the callers of `part` below), and
            // the slots are read again only after every member is done.
            let slot = slots.get(k);
            let item = unsafe { (*slot.input.get()).take() }.expect("each item once");
            unsafe { *slot.output.get() = Some(f(item)) };
        }
    };
    match current() {
        Some(team) if count > 1 => {
            // Members beyond the team size would not run: give each member every size-th item.
            let size = team.size();
            team.run(&|member| (member..count).step_by(size).for_each(part));
        }
        _ if count > 1 => (0..count).into_par_iter().for_each(part),
        _ => (0..count).for_each(part),
    }
    let mut result = identity();
    for slot in slots.0.iter_mut() {
        result = combine(result, slot.output.get_mut().take().expect("every item ran"));
    }
    result
}

/// One item of a parallel phase and its result, in its own cache line(s): the member that runs
/// the item reads and writes only its slot, so members do not share lines.
struct Slot<T, R> {
    input: UnsafeCell<Option<T>>,
    output: UnsafeCell<Option<R>>,
}

/// The slots of a phase, one per item, shared by its members.
struct Slots<T, R>(ArrayVec<CachePadded<Slot<T, R>>, MAX_THREADS>);
// SAFETY: each slot is accessed by one member at a time (see `map_reduce`); items and results
// move between threads, hence `Send`.
unsafe impl<T: Send, R: Send> Sync for Slots<T, R> {}

impl<T, R> Slots<T, R> {
    fn get(&self, k: usize) -> &Slot<T, R> {
        &self.0[k]
    }
}

#[cfg(test)]
mod tests;
