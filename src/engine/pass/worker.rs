//! One worker of the pass: its share of the blocks of its duo, block by block through the three
//! passes of [`super::batch`], compiled once per instruction set.

use super::PassSettings;
#[cfg(target_arch = "x86_64")]
use super::avx512::Avx512Loops;
use super::batch::{Batch, WorkerSums, evaluate_lanes, gather_pairs, scatter_sums};
use super::duo::Share;
use super::loops::{Record, ScalarLoops, SlotLoops, SlotReads, Traits, record_window};
use super::model::PairModel;
use crate::engine::domain::Domain;
use crate::engine::rng::LANES;
use crate::engine::simd::Instructions;
use crate::engine::state::Kind;

/// What one worker keeps from pass to pass: its sums and its scratch. Aligned to two cache
/// lines, so that the workers of two threads share no line (each writes its batch length once
/// per block), as [`crate::engine::neighbours::Segment`].
#[derive(Clone, Debug, Default)]
#[repr(align(128))]
pub(super) struct Worker {
    pub sums: WorkerSums,
    batch: Batch,
    /// The particles' records and traits at the slots of the worker's blocks, where its slot
    /// loops read them ([`SlotLoops::READS_RECORDS`]; else empty).
    records: Vec<Record>,
    traits: Vec<Traits>,
}

/// What one worker evaluates: its share of the blocks of its duo's segments of the pair list
/// over the particles, with the model.
pub(super) struct Job<'a, K, const S: usize, M> {
    pub share: Share<'a>,
    pub domain: &'a Domain,
    /// The particles (their records and traits empty: the worker writes them).
    pub p: SlotReads<'a, K, S>,
    pub model: &'a M,
    pub s: &'a PassSettings,
}

/// One worker's share of the pair pass: the blocks it claims of its duo's segments, one by one;
/// the pairs of a block within r_c are gathered first, then evaluated `LANES` at a time.
/// Returns where the two workers of the duo met: the blocks the first one took.
#[inline(always)]
fn run_worker<L: SlotLoops, K: Kind, const S: usize, M: PairModel<S>>(worker: &mut Worker, job: Job<K, S, M>) -> usize {
    let Job { share, domain, p, model, s } = job;
    let Worker { sums, batch, records, traits } = worker;
    let n = p.id.len();
    let exchanges = model.exchanges();
    sums.reset(n, if exchanges { S } else { 0 });
    batch.hold_scalars(S);
    if L::READS_RECORDS {
        records.resize(n, Record::default());
        traits.resize(n, Traits::default());
    }
    let arrays = p;
    let mark_wrapped = model.needs_wrapped_x();
    let mut claims = share.claims();
    for blocks in claims.by_ref() {
        for b in blocks {
            let (segment, b) = share.duo.block(b);
            // The records of the slots the window gains (the window starts empty each pass).
            let before = sums.window.clone();
            sums.widen(segment.block_window(b), exchanges);
            if L::READS_RECORDS {
                record_window((records, traits), (before, sums.window.clone()), arrays);
            }
            let reads = SlotReads { records, traits, ..arrays };
            batch.len = L::within_cutoff(batch, segment.entries(segment.block(b)), reads, domain, mark_wrapped);
            gather_pairs::<L, K, S>(batch, reads, exchanges);
            for first in (0..batch.len).step_by(LANES) {
                evaluate_lanes(batch, first, s, model, exchanges);
            }
            scatter_sums::<S>(sums, batch, exchanges);
        }
    }
    claims.meeting_point()
}

/// [`run_worker`] compiled for AVX2, so that the lanes of the noise evaluate in 256-bit
/// registers. The arithmetic is the same IEEE arithmetic (Rust never fuses multiply-adds), so
/// the results are bit-identical to the portable build.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_worker_avx2<K: Kind, const S: usize, M: PairModel<S>>(worker: &mut Worker, job: Job<K, S, M>) -> usize {
    run_worker::<ScalarLoops, K, S, M>(worker, job)
}

/// [`run_worker`] compiled for AVX-512: the lanes of the noise and the kernels in 512-bit
/// registers (the noise's u32 -> f64 conversion one instruction, where AVX2 emulates it), and
/// the loops that read the particles at the pairs' slots in vectors ([`Avx512Loops`]). The same
/// bits as the portable build.
///
/// # Safety
/// The CPU must support AVX-512 F, DQ, VL and BW ([`Instructions::Avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512dq,avx512vl,avx512bw")]
unsafe fn run_worker_avx512<K: Kind, const S: usize, M: PairModel<S>>(worker: &mut Worker, job: Job<K, S, M>) -> usize {
    run_worker::<Avx512Loops, K, S, M>(worker, job)
}

/// [`run_worker`] in the instruction set `settings.instructions`.
pub(super) fn run_worker_dispatch<K: Kind, const S: usize, M: PairModel<S>>(
    worker: &mut Worker,
    job: Job<K, S, M>,
) -> usize {
    match job.s.instructions {
        Instructions::Portable => run_worker::<ScalarLoops, K, S, M>(worker, job),
        #[cfg(target_arch = "x86_64")]
        Instructions::Avx2 => {
            assert!(Instructions::available().contains(&Instructions::Avx2), "the CPU lacks AVX2");
            // SAFETY: AVX2 support was just checked.
            unsafe { run_worker_avx2(worker, job) }
        }
        #[cfg(target_arch = "x86_64")]
        Instructions::Avx512 => {
            assert!(Instructions::available().contains(&Instructions::Avx512), "the CPU lacks AVX-512");
            // SAFETY: AVX-512 support was just checked.
            unsafe { run_worker_avx512(worker, job) }
        }
        #[cfg(not(target_arch = "x86_64"))]
        _ => run_worker::<ScalarLoops, K, S, M>(worker, job),
    }
}
