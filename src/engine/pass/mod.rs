//! The pair pass: one traversal of the Verlet-list pairs that evaluates a [`PairModel`] for each
//! pair within r_c and sums its forces and exchange rates per particle, followed, per piece of
//! particles, by what the step does next (`finish`).
//!
//! Determinism: pair noise words are keyed by (seed, stream, step, min id, max id); each pair is
//! evaluated in canonical orientation (smaller id first); and per-particle sums are kept in 64-bit
//! fixed point (2^-40 resolution), whose addition is exact and so independent of the order in
//! which pairs arrive. Threads each fill their own buffers over a contiguous share of the pair
//! list (over the window of slots that share touches; two threads share out the blocks of two
//! segments as they go, so the shares vary from pass to pass) and the buffers are added; the
//! result is bit-identical for any thread count and storage order, and the pair forces and
//! exchanges cancel exactly (total momentum and every carried scalar are conserved by the pair
//! terms to the last bit of the fixed-point sum).
//!
//! The files: `model` (the interface a pair model implements), `batch` (one block of pairs:
//! gather, evaluate, scatter; the per-worker sums), `loops` and `avx512` (the loops that read the
//! particles at the pairs' slots, portable and AVX-512), `worker` (one worker's share, per
//! instruction set), `duo` (how two workers share out the blocks), and here the driver and the
//! all-pairs reference.

#[cfg(target_arch = "x86_64")]
mod avx512;
mod batch;
mod duo;
mod loops;
pub mod model;
mod worker;

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

use arrayvec::ArrayVec;
use crossbeam_utils::CachePadded;

use batch::{SharedSums, hull, overlap};
use duo::{Duo, DuoCounts, Meet, Share};
use loops::SlotReads;
pub use model::{DIM, KindPairs, LaneResults, Lanes, MAX_KINDS, Pair, PairModel, PairResult, kind_pair};
use worker::{Job, Worker, run_worker_dispatch};

use crate::engine::domain::Domain;
use crate::engine::domain::R_C;
use crate::engine::fixed::FIXED_SCALE;
use crate::engine::neighbours::PairList;
use crate::engine::rng::{Stream, pair_words};
use crate::engine::simd::Instructions;
use crate::engine::state::{Kind, PIECE, SharedSlice, Store, chunk_len, claim_for_writing};
use crate::engine::team::{FromBothEnds, Handoff, MAX_THREADS, runs_together};

/// Slots per unit of the claims in which the two threads of a duo share out the finishing of
/// their chunks (a multiple of 8, a cache line of f64; a claim is at least two units).
const FINISH_UNIT: usize = 64;

/// Buffers reused from step to step (no allocation per step once sized).
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    workers: Vec<Worker>,
    /// Per chunk, the workers' fixed-point sums added for one piece of its slots (scratch of
    /// the final sum; room for the forces, x and y interleaved, or the exchange rates).
    total: Vec<i64>,
    /// Per chunk, the forces of one piece when they are not stored (x, then y; see
    /// [`PassSettings::store_forces`]).
    forces: Vec<f64>,
}

/// What the pair pass needs besides the particles and the model.
#[derive(Clone, Copy, Debug)]
pub struct PassSettings {
    /// Run seed.
    pub seed: u64,
    /// Noise stream (pair noise in a run; a separate one while preparing walls).
    pub stream: Stream,
    /// Step whose noise is drawn.
    pub step: u64,
    /// A constant force added to the pair force of each particle, per kind index and axis
    /// [energy / r_c] (in the channel, the body force that drives the flow).
    pub kind_force: [[f64; DIM]; MAX_KINDS],
    /// Whether the forces are stored in the particles' arrays. When not, they are handed to
    /// `finish` in a buffer of the piece only: for a step whose next step starts in `finish`
    /// and computes them anew before anything reads them.
    pub store_forces: bool,
    /// The instruction set the pass runs in: in a run, [`Instructions::widest`]; any other the
    /// CPU offers gives the same bits.
    pub instructions: Instructions,
}

impl PassSettings {
    /// The settings of step `step` of run `seed` with noise `stream`: no constant force, forces
    /// stored, the widest instruction set.
    pub fn new(seed: u64, stream: Stream, step: u64) -> PassSettings {
        PassSettings {
            seed,
            stream,
            step,
            kind_force: [[0.0; DIM]; MAX_KINDS],
            store_forces: true,
            instructions: Instructions::widest(),
        }
    }
}

/// Runs the pair pass over the pairs of `list` (which must be up to date for the current
/// positions, see [`PairList::update`]) with `model`: writes the pair force plus the constant
/// force per kind of `settings` into `p.fx`, `p.fy` [energy / r_c] (or, without
/// [`PassSettings::store_forces`], into a buffer of each piece that `finish` sees as the piece's
/// forces) (the velocities the model sees are `vel`, in a step the predicted velocities of the
/// integrator [r_c / time]) and, when the model exchanges, the rate of each carried scalar
/// `scalars[c]` into `rates[c]` [1 / time]. One worker per segment
/// of the list, in parallel; workers 2m and 2m + 1 share out the blocks of their two segments as
/// they go ([`Duo`]). Then, per chunk of particles in parallel and piece by piece, the
/// sums and `finish` on the piece, its predicted velocities and its exchange rates (in a time
/// step the integrator's second half, the reactions, possibly the first half of the next step;
/// nothing otherwise), whose results are combined
/// with `combine` in slot order from `R::default()`: exact combinations give results independent
/// of the thread count.
///
/// When the workers and chunks run together on a team ([`runs_together`]), each thread goes on
/// from its worker to its chunk in the same phase, and the two threads of a duo share out the
/// slots of their two chunks as they go ([`FromBothEnds`], claims of at least 2 [`FINISH_UNIT`]
/// from either end of the duo's span): first slots that no other worker's window holds (no
/// other thread reads them or adds to them), then, once those workers have handed over their
/// sums ([`Handoff`]), the rest. So a faster thread takes more pairs and more particles, and a
/// step has one parallel phase fewer. Otherwise the workers run in one phase and the chunks
/// (`len` slots each) in the next.
#[allow(clippy::too_many_arguments)]
pub fn pair_pass<'a, const S: usize, P: Store<'a>, M: PairModel<S>, R: Send + Default>(
    list: &PairList,
    domain: &Domain,
    (p, scalars): (P, [usize; S]),
    vel: (&mut [f64], &mut [f64]),
    (model, settings): (&M, &PassSettings),
    rates: [&mut [f64]; S],
    work: &'a mut Workspace,
    finish: impl Fn(&mut P::Chunk, (&mut [f64], &mut [f64]), [&[f64]; S]) -> R + Sync,
    combine: impl Fn(R, R) -> R + Sync,
) -> R {
    let n = p.ids().len();
    assert_eq!(list.particle_count(), n, "the pair list was built for other particles");
    assert!(rates.iter().all(|r| r.len() == n), "one exchange rate per particle and scalar");
    assert!(vel.0.len() == n && vel.1.len() == n, "one predicted velocity per particle");
    let exchanges = model.exchanges();
    let segments = list.segments();
    let Workspace { workers, total, forces } = work;
    workers.resize_with(segments.len(), Worker::default);
    assert!(workers.len() <= MAX_THREADS, "at most one worker per thread of a team");
    let len = chunk_len(n);
    let chunks = n.div_ceil(len);
    // What the two workers (threads) of each duo count ([`DuoCounts`]).
    let counts: ArrayVec<CachePadded<DuoCounts>, { MAX_THREADS.div_ceil(2) }> =
        (0..segments.len().max(chunks).div_ceil(2)).map(|_| CachePadded::default()).collect();
    // On a team where the workers and chunks are one per thread, the two threads of each duo
    // share out the slots of its two chunks as they finish them: claims of `FINISH_UNIT` slots
    // (at least two) from either end of the duo's span ([`FromBothEnds`]).
    let split = runs_together(segments.len().max(chunks)) && chunks == segments.len();
    // The slots that chunk k finishes, from the start of the duo's span to the meeting point or
    // from there to its end (or its own `len` slots without a split), and whether it claims
    // them from the back.
    let span_of = |k: usize| {
        let fixed = |k: usize| (k * len).min(n)..((k + 1) * len).min(n);
        if !split {
            return (fixed(k), false);
        }
        let first = k / 2 * 2;
        let partner = (first + 1 < chunks).then_some(first + 1);
        (fixed(first).start..fixed(partner.unwrap_or(first)).end, partner == Some(k))
    };
    // Once the chunks are done: the slots chunk k finished.
    let finished = |k: usize| {
        let (span, from_back) = span_of(k);
        if !split {
            return span;
        }
        let at = (span.start + counts[k / 2].met.load(Ordering::Relaxed) * FINISH_UNIT).min(span.end);
        if from_back { at..span.end } else { span.start..at }
    };
    // Room per chunk for a piece's sums: two force components, or the S exchange rates, per slot.
    let width = S.max(2);
    total.resize(chunks * width * PIECE, 0);
    forces.resize(chunks * 2 * PIECE, 0.0);
    // Chunk k's piece of forces, when they are not stored, at 2 k PIECE (x) and (2 k + 1) PIECE (y).
    let force_buffer = SharedSlice::new(&mut forces[..]);
    let vel = (SharedSlice::new(vel.0), SharedSlice::new(vel.1));
    let rates = rates.map(SharedSlice::new);
    let ((x, y), stored_forces, kinds) = (p.positions(), p.forces(), p.kinds());
    let scalars = scalars.map(|c| p.scalar(c));
    let reads = SlotReads { id: p.ids(), kind: kinds, x, y, vel, scalars, records: &[], traits: &[] };
    // Worker k hands its sums over to the chunks once its pass is done.
    // (Each in its own cache line: the worker writes it once, the others poll it.)
    let handed: ArrayVec<CachePadded<Handoff<SharedSums>>, MAX_THREADS> =
        (0..workers.len()).map(|_| CachePadded::default()).collect();
    let handoffs = &handed[..];
    let share = |k: usize| Share { duo: Duo::of(k, segments, &counts), from_back: k % 2 == 1 };
    // Worker k's pass; then, since every block of its duo is taken, how they were shared out.
    let pass = |k: usize, worker| -> Meet {
        // Not `worker: &mut Worker` above, which would make the closure accept references of any
        // lifetime, too short to hand over.
        let worker: &mut Worker = worker;
        let promise = handoffs[k].promise();
        let share = share(k);
        let front = run_worker_dispatch(worker, Job { share, domain, p: reads, model, s: settings });
        promise.keep(SharedSums::of(&mut worker.sums));
        let partner = k ^ 1;
        Meet { partner: (partner < handoffs.len()).then(|| (partner, share.duo.window(share.partners_blocks(front)))) }
    };
    // The sums of chunk k's slots added up, plus the body force, then `finish` on each piece
    // while its forces are in this core's cache, the results combined in slot order (with
    // `split`, the slots of a duo's span are shared out as the two threads go). Thread k sets
    // the sums of worker k (its own, in its cache) back to 0 over the slots it finishes, so that
    // the next pass need not clear them again.
    // `meet`: what this thread knows of the pass: `None` once every pass is done, else what its
    // own worker's pass found (see `pass`; nothing for a thread without a worker).
    let add_up = |k: usize, total: &mut [i64], meet: Option<Meet>| -> R {
        // The slots worker j may have written: its window where known, else every slot its duo
        // may touch.
        let reach = |j: usize| match &meet {
            None => {
                let window = handoffs[j].wait().window;
                window.0..window.1
            }
            Some(Meet { partner: Some((partner, window)) }) if *partner == j => window.clone(),
            Some(_) => share(j).duo.reach(),
        };
        let mut sums = [None; MAX_THREADS];
        let own = handoffs.get(k).map(|h| h.wait());
        sums[k] = own;
        let mut part = |slots: Range<usize>, sums: &[Option<SharedSums>]| {
            let mut result = R::default();
            for start in slots.clone().step_by(PIECE) {
                let piece = start..(start + PIECE).min(slots.end);
                // SAFETY: the slots of this claim are updated by this thread alone, and those of
                // other workers' windows only once those workers are done (below).
                let (mut rates, vx, vy) = unsafe {
                    (
                        rates.map(|r| r.slots_mut(piece.clone())),
                        vel.0.slots_mut(piece.clone()),
                        vel.1.slots_mut(piece.clone()),
                    )
                };
                let (fx, fy) = if settings.store_forces {
                    // SAFETY: as above.
                    unsafe { (stored_forces.0.slots_mut(piece.clone()), stored_forces.1.slots_mut(piece.clone())) }
                } else {
                    let at = 2 * k * PIECE;
                    // SAFETY: chunk k's part of the buffer, which only this thread (that of chunk
                    // k) uses.
                    unsafe {
                        (
                            force_buffer.slots_mut(at..at + piece.len()),
                            force_buffer.slots_mut(at + PIECE..at + PIECE + piece.len()),
                        )
                    }
                };
                let force_sums = &mut total[..2 * piece.len()];
                total_of(force_sums, &piece, sums, own, (|w| w.force, 2));
                let (kind_force, kinds) = (&settings.kind_force, &kinds[piece.clone()]);
                for ((f, t), kind) in fx.iter_mut().zip(force_sums.chunks_exact(2)).zip(kinds) {
                    *f = t[0] as f64 / FIXED_SCALE + kind_force[kind.index() as usize][0];
                }
                for ((f, t), kind) in fy.iter_mut().zip(force_sums.chunks_exact(2)).zip(kinds) {
                    *f = t[1] as f64 / FIXED_SCALE + kind_force[kind.index() as usize][1];
                }
                // SAFETY: as above.
                let mut c = unsafe { p.chunk(piece.clone(), (fx, fy)) };
                if exchanges {
                    let total = &mut total[..S * piece.len()];
                    total_of(total, &piece, sums, own, (|w| w.exchange, S));
                    for (scalar, rate) in rates.iter_mut().enumerate() {
                        for (r, t) in rate.iter_mut().zip(total.iter().skip(scalar).step_by(S)) {
                            *r = *t as f64 / FIXED_SCALE;
                        }
                    }
                }
                result = combine(result, finish(&mut c, (vx, vy), rates.each_ref().map(|r| &**r)));
            }
            result
        };
        // The claims start at the ends of the span, which no other worker's window reaches,
        // and meet where the two workers' windows overlap, by when both passes are usually done.
        let (span, from_back) = span_of(k);
        let lone = AtomicUsize::new(0);
        let counter = if split { &counts[k / 2].slots } else { &lone };
        let mut claims = FromBothEnds::new(counter, span.len().div_ceil(FINISH_UNIT), 2, from_back);
        let mut result = R::default();
        for units in claims.by_ref() {
            let slots = span.start + units.start * FINISH_UNIT..(span.start + units.end * FINISH_UNIT).min(span.end);
            // The slots of the claim in other workers' windows (one range, which may hold some
            // slots that no window holds), once those workers have handed their sums over.
            let mut shared = slots.end..slots.end;
            for j in (0..handoffs.len()).filter(|&j| j != k) {
                let within = overlap(&reach(j), &slots);
                if !within.is_empty() {
                    sums[j] = Some(handoffs[j].wait());
                    shared = if shared.is_empty() { within } else { hull(&shared, &within) };
                }
            }
            if !settings.store_forces && !shared.is_empty() {
                // A step whose next step begins in `finish` writes the positions and predicted
                // velocities there, and the other workers have just read some of them.
                // SAFETY: those workers are done, and no other thread reads these slots now.
                for values in unsafe { [x, y, vel.0, vel.1].map(|v| v.slots(shared.clone())) } {
                    claim_for_writing(values);
                }
            }
            let claimed = part(slots, &sums);
            result = if from_back { combine(claimed, result) } else { combine(result, claimed) };
        }
        if split {
            counts[k / 2].met.store(claims.meeting_point(), Ordering::Relaxed);
        }
        result
    };
    let items = handoffs.len().max(chunks);
    let buffers = total.chunks_mut(width * PIECE);
    let result = if runs_together(items) {
        let workers = workers.iter_mut().map(Some).chain(std::iter::repeat_with(|| None));
        let buffers = buffers.map(Some).chain(std::iter::repeat_with(|| None));
        let items = (0..items).zip(workers).zip(buffers);
        let both = |((k, worker), buffers): ((usize, Option<_>), Option<_>)| {
            let meet = worker.map(|worker| pass(k, worker)).unwrap_or_default();
            buffers.map_or_else(R::default, |b| add_up(k, b, Some(meet)))
        };
        crate::engine::team::map_reduce(items, both, R::default, &combine)
    } else {
        crate::engine::team::for_each(workers.iter_mut().enumerate(), |(k, worker)| {
            pass(k, worker);
        });
        crate::engine::team::map_reduce(buffers.enumerate(), |(k, b)| add_up(k, b, None), R::default, &combine)
    };
    drop(handed);
    // What the chunks set back to 0: worker k's sums over the slots chunk k finished.
    for (k, w) in workers.iter_mut().enumerate().take(chunks) {
        w.sums.cleared(finished(k), exchanges);
    }
    result
}

/// The sum over the workers' `sums` of their fixed-point sums `pick` for `slots` into `total`
/// (`width` entries per slot, as `pick` holds them): each worker's window is added where it
/// overlaps (plain loops over slices, which the compiler vectorises). Then the sums of `own` over
/// `slots` are set to 0.
fn total_of<'a>(
    total: &mut [i64],
    slots: &Range<usize>,
    sums: &[Option<SharedSums<'a>>],
    own: Option<SharedSums<'a>>,
    (pick, width): (fn(&SharedSums<'a>) -> SharedSlice<'a, i64>, usize),
) {
    assert_eq!(total.len(), width * slots.len(), "room for the sums of the slots");
    let entries = |r: Range<usize>| width * r.start..width * r.end;
    total.fill(0);
    for w in sums.iter().flatten() {
        let within = w.within(slots);
        if within.is_empty() {
            continue;
        }
        let at = width * (within.start - slots.start);
        // SAFETY: the workers are done, and only the thread of `own` writes these sums, over
        // the slots it finishes, after reading them (below); threads finish disjoint slots.
        let part = unsafe { pick(w).slots(entries(within)) };
        for (t, s) in total[at..at + part.len()].iter_mut().zip(part) {
            *t += s;
        }
    }
    if let Some(w) = own {
        // SAFETY: this thread alone finishes these slots, and the sums of `own` are written by
        // this thread only.
        unsafe { pick(&w).slots_mut(entries(w.within(slots))) }.fill(0);
    }
}

/// What the all-pairs reference gives per particle (slot order): the pair forces [energy / r_c]
/// and the rate of each carried scalar [1 / time].
#[derive(Clone, Debug, PartialEq)]
pub struct BruteForce<const S: usize> {
    pub force: [Vec<f64>; DIM],
    pub rates: [Vec<f64>; S],
}

/// The forces (without the constant force per kind) and exchange rates of `model` by brute force
/// over all pairs of the particles (`id`, `kind`, `x`, `y`) with carried scalars `scalars`, in
/// plain floating point, with [`PairModel::pair`] and the noise of `settings`: the reference that
/// tests compare the cell-list pass against. Pairs of silent kinds are evaluated too, so that a
/// model that calls a pair silent and yet makes it interact differs. O(N^2).
pub fn brute_force<K: Kind, const S: usize, M: PairModel<S>>(
    domain: &Domain,
    (id, kind, x, y): (&[u32], &[K], &[f64], &[f64]),
    scalars: [&[f64]; S],
    vel: (&[f64], &[f64]),
    (model, settings): (&M, &PassSettings),
) -> BruteForce<S> {
    let n = id.len();
    let mut out =
        BruteForce { force: std::array::from_fn(|_| vec![0.0; n]), rates: std::array::from_fn(|_| vec![0.0; n]) };
    let exchanges = model.exchanges();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = if id[i] < id[j] { (i, j) } else { (j, i) };
            let raw_dx = x[a] - x[b];
            let dx = domain.image_x(raw_dx);
            let dy = domain.image_y(y[a] - y[b]);
            let r2 = dx * dx + dy * dy;
            if r2 >= R_C * R_C {
                continue;
            }
            let r = r2.sqrt();
            let e = [dx / r, dy / r];
            let words = pair_words(settings.seed, settings.stream, settings.step, id[a], id[b]);
            let scalar = |k: usize| scalars.map(|c| if exchanges { c[k] } else { 0.0 });
            let pair = Pair {
                r,
                e,
                e_dot_dv: e[0] * (vel.0[a] - vel.0[b]) + e[1] * (vel.1[a] - vel.1[b]),
                kinds: kind_pair(kind[a].index(), kind[b].index()),
                wrapped_x: dx != raw_dx,
                scalars: [scalar(a), scalar(b)],
                noise: [words[0], words[1]],
            };
            let result = model.pair(&pair);
            for (force, e) in out.force.iter_mut().zip(e) {
                force[a] += result.force * e;
                force[b] -= result.force * e;
            }
            for c in 0..S {
                if exchanges {
                    out.rates[c][a] += result.exchange[c];
                    out.rates[c][b] -= result.exchange[c];
                }
            }
        }
    }
    out
}
