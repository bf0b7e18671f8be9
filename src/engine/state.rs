//! Particle state as a struct of arrays, with stable ids apart from storage order, and its
//! views in contiguous chunks for the per-particle phases of a step.

use std::marker::PhantomData;
use std::ops::Range;

/// The phase a particle represents (Sec. II.B): liquid, biofilm or substratum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum ParticleKind {
    /// Liquid: moves, carries substrate.
    Fluid = 0,
    /// Biofilm: carries substrate and biomass; fixed in place in the non-deformable model.
    Biofilm = 1,
    /// Substratum (wall): frozen, carries nothing.
    Wall = 2,
}

impl ParticleKind {
    /// Number of kinds, for per-kind-pair tables.
    pub const COUNT: usize = 3;

    /// Name used in output files.
    pub fn name(self) -> &'static str {
        match self {
            ParticleKind::Fluid => "fluid",
            ParticleKind::Biofilm => "biofilm",
            ParticleKind::Wall => "wall",
        }
    }
}

/// All particles. Every array has one entry per particle, in the same storage order. Storage may
/// be permuted (for locality); `id` never changes and keys all randomness and outputs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    /// Stable particle id, 0..n.
    pub id: Vec<u32>,
    /// Phase of each particle.
    pub kind: Vec<ParticleKind>,
    /// Position x along the flow [r_c], in [0, length).
    pub x: Vec<f64>,
    /// Position y across the channel [r_c].
    pub y: Vec<f64>,
    /// Velocity x [r_c / time].
    pub vx: Vec<f64>,
    /// Velocity y [r_c / time].
    pub vy: Vec<f64>,
    /// Total force x at the current positions [energy / r_c].
    pub fx: Vec<f64>,
    /// Total force y at the current positions [energy / r_c].
    pub fy: Vec<f64>,
    /// Substrate concentration c_s (dimensionless, normalised by C_sm).
    pub c_s: Vec<f64>,
    /// Biomass density c_b (dimensionless, normalised by C_bm); zero except on biofilm.
    pub c_b: Vec<f64>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Appends a particle at rest with no substrate and no biomass; its id is the next free one.
    pub fn push(&mut self, kind: ParticleKind, x: f64, y: f64) {
        self.id.push(self.id.len() as u32);
        self.kind.push(kind);
        self.x.push(x);
        self.y.push(y);
        self.vx.push(0.0);
        self.vy.push(0.0);
        self.fx.push(0.0);
        self.fy.push(0.0);
        self.c_s.push(0.0);
        self.c_b.push(0.0);
    }

    /// Reorders storage so that new slot k holds old slot `order[k]`; `scratch` is reused from
    /// call to call so that re-sorting does not allocate.
    pub fn permute(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
        self.permute_all_but_forces(order, scratch);
        apply_permutation(&mut self.fx, order, &mut scratch.values);
        apply_permutation(&mut self.fy, order, &mut scratch.values);
    }

    /// [`Self::permute`] of every array but the forces, which are left in the old order: for a
    /// permutation just before the forces are computed anew.
    pub fn permute_all_but_forces(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
        debug_assert_eq!(order.len(), self.len());
        apply_permutation(&mut self.id, order, &mut scratch.ids);
        apply_permutation(&mut self.kind, order, &mut scratch.kinds);
        for v in [&mut self.x, &mut self.y, &mut self.vx, &mut self.vy, &mut self.c_s, &mut self.c_b] {
            apply_permutation(v, order, &mut scratch.values);
        }
    }

    /// Storage slot of each id: `slot[id] = k` where `self.id[k] == id`.
    pub fn slots_by_id(&self) -> Vec<usize> {
        let mut slot = vec![0usize; self.len()];
        for (k, &id) in self.id.iter().enumerate() {
            slot[id as usize] = k;
        }
        slot
    }
}

/// Permutes `v` by `order` (new slot k holds old slot `order[k]`): gathered into `scratch` in
/// parallel chunks, then swapped in, so that `scratch` keeps the old values (and its capacity)
/// for the next array.
pub fn apply_permutation<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    assert_eq!(order.len(), v.len(), "a permutation of every slot");
    let Some(&fill) = v.first() else { return };
    // (Only a scratch that grows is filled; every entry is overwritten below.)
    scratch.resize(v.len(), fill);
    let len = chunk_len(v.len());
    let source = &v[..];
    crate::engine::team::for_each(scratch.chunks_mut(len).zip(order.chunks(len)), |(target, order)| {
        for (t, &k) in target.iter_mut().zip(order) {
            *t = source[k as usize];
        }
    });
    std::mem::swap(v, scratch);
}

/// Particles below which a per-particle phase runs as one chunk on the calling thread: there a
/// fork-join would cost more than the work.
const SERIAL_BELOW: usize = 2_048;

/// Length of the chunks that a per-particle phase over `n` particles is cut into: one chunk per
/// thread ([`crate::engine::team::threads`]; the phases cost the same per particle), or one chunk for
/// small systems. A
/// per-particle update gives the same bits for any chunking, and every reduction over chunks is
/// exact (integer and fixed-point sums, minima, maxima), so results never depend on it.
pub fn chunk_len(n: usize) -> usize {
    let threads = crate::engine::team::threads();
    if threads == 1 || n < SERIAL_BELOW { n.max(1) } else { n.div_ceil(threads) }
}

/// Asks the core to fetch the cache lines of `values` for writing (x86-64 `PREFETCHW`, where the
/// CPU has it; nothing elsewhere), without waiting. Lines that another core has read since this
/// core last wrote them must be taken from that core's cache before a store can complete; a phase
/// that is about to write many such lines claims them first, so that the transfers overlap one
/// another and the phase's arithmetic instead of stalling its stores one by one. A hint only: no
/// value changes.
pub fn claim_for_writing<T>(values: &[T]) {
    #[cfg(target_arch = "x86_64")]
    if crate::engine::simd::prefetchw_available() {
        const LINE: usize = 64;
        let start = values.as_ptr() as usize;
        let end = start + std::mem::size_of_val(values);
        let mut line = start & !(LINE - 1);
        while line < end {
            // SAFETY: the CPU has the instruction (checked above); a prefetch reads and writes
            // nothing and never faults (the addresses are those of `values` anyway).
            unsafe { std::arch::asm!("prefetchw [{}]", in(reg) line, options(nostack, readonly, preserves_flags)) };
            line += LINE;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = values;
}

/// Particles per piece when a chunk goes through several per-particle passes in a row (for
/// example predict, boundaries and displacements): each piece goes through all of them while
/// its ~100 bytes per particle (about 200 KB) stay in the core's L2 cache, instead of each pass
/// streaming the whole chunk from memory.
pub const PIECE: usize = 2_048;

/// The particles of a contiguous range of slots: every array of [`Particles`] as a slice (ids
/// and kinds read-only), for the per-particle phases.
#[derive(Debug)]
pub struct Chunk<'a> {
    /// First slot of the range.
    pub offset: usize,
    /// See [`Particles`] for each array and its units.
    pub id: &'a [u32],
    pub kind: &'a [ParticleKind],
    pub x: &'a mut [f64],
    pub y: &'a mut [f64],
    pub vx: &'a mut [f64],
    pub vy: &'a mut [f64],
    pub fx: &'a mut [f64],
    pub fy: &'a mut [f64],
    pub c_s: &'a mut [f64],
    pub c_b: &'a mut [f64],
}

impl<'a> Chunk<'a> {
    /// The chunk cut into consecutive pieces of `len` particles (the last one shorter).
    pub fn pieces(self, len: usize) -> impl Iterator<Item = Chunk<'a>> {
        assert!(len >= 1, "pieces of at least one particle");
        let mut rest = Some(self);
        std::iter::from_fn(move || {
            let chunk = rest.take().filter(|c| !c.is_empty())?;
            let mid = len.min(chunk.len());
            let (head, tail) = chunk.split_at(mid);
            rest = Some(tail);
            Some(head)
        })
    }

    /// The first `mid` particles and the rest.
    pub fn split_at(self, mid: usize) -> (Chunk<'a>, Chunk<'a>) {
        let (id, id_rest) = self.id.split_at(mid);
        let (kind, kind_rest) = self.kind.split_at(mid);
        let (x, x_rest) = self.x.split_at_mut(mid);
        let (y, y_rest) = self.y.split_at_mut(mid);
        let (vx, vx_rest) = self.vx.split_at_mut(mid);
        let (vy, vy_rest) = self.vy.split_at_mut(mid);
        let (fx, fx_rest) = self.fx.split_at_mut(mid);
        let (fy, fy_rest) = self.fy.split_at_mut(mid);
        let (c_s, c_s_rest) = self.c_s.split_at_mut(mid);
        let (c_b, c_b_rest) = self.c_b.split_at_mut(mid);
        let head = Chunk { offset: self.offset, id, kind, x, y, vx, vy, fx, fy, c_s, c_b };
        let tail = Chunk {
            offset: self.offset + mid,
            id: id_rest,
            kind: kind_rest,
            x: x_rest,
            y: y_rest,
            vx: vx_rest,
            vy: vy_rest,
            fx: fx_rest,
            fy: fy_rest,
            c_s: c_s_rest,
            c_b: c_b_rest,
        };
        (head, tail)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether the chunk holds no particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}

impl Particles {
    /// All particles as one chunk.
    pub fn whole(&mut self) -> Chunk<'_> {
        Chunk {
            offset: 0,
            id: &self.id,
            kind: &self.kind,
            x: &mut self.x,
            y: &mut self.y,
            vx: &mut self.vx,
            vy: &mut self.vy,
            fx: &mut self.fx,
            fy: &mut self.fy,
            c_s: &mut self.c_s,
            c_b: &mut self.c_b,
        }
    }

    /// The particles in consecutive chunks of `len` >= 1 slots (the last may be shorter).
    pub fn chunks(&mut self, len: usize) -> impl Iterator<Item = Chunk<'_>> {
        self.whole().pieces(len)
    }
}

/// A slice whose slots the threads of one parallel phase share, each writing slots that no
/// other thread reads or writes meanwhile (for example the places of a counting sort, or the
/// per-thread sums of the pair pass that another thread adds up). Reads and writes go through
/// the raw pointer, so that no reference covers slots another thread writes.
#[derive(Debug)]
pub struct SharedSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: PhantomData<&'a mut [T]>,
}

impl<T> Clone for SharedSlice<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for SharedSlice<'_, T> {}

// SAFETY: the slice is only reached through the unsafe methods below, whose callers promise
// that no slot is written by one thread while another reads or writes it.
unsafe impl<T: Send + Sync> Send for SharedSlice<'_, T> {}
unsafe impl<T: Send + Sync> Sync for SharedSlice<'_, T> {}

impl<'a, T: Copy> SharedSlice<'a, T> {
    /// The slice `v`, borrowed for the phase.
    pub fn new(v: &'a mut [T]) -> SharedSlice<'a, T> {
        SharedSlice { ptr: v.as_mut_ptr(), len: v.len(), _borrow: PhantomData }
    }

    /// Writes `value` into slot `k`.
    ///
    /// # Safety
    /// `k` is inside the slice, and no other thread reads or writes slot `k` meanwhile.
    #[inline(always)]
    pub unsafe fn write(&self, k: usize, value: T) {
        debug_assert!(k < self.len);
        // SAFETY: in bounds, and accessed by this thread only (the caller's promise).
        unsafe { *self.ptr.add(k) = value };
    }

    /// The value of slot `k`.
    ///
    /// # Safety
    /// `k` is inside the slice, and no other thread writes slot `k` meanwhile.
    #[inline(always)]
    pub unsafe fn read(&self, k: usize) -> T {
        debug_assert!(k < self.len);
        // SAFETY: in bounds, and not written meanwhile (the caller's promise).
        unsafe { *self.ptr.add(k) }
    }

    /// The first slot, for SIMD gathers; reads through it follow the rules of [`Self::read`].
    #[inline(always)]
    pub fn as_ptr(&self) -> *const T {
        self.ptr
    }

    /// Number of slots.
    #[inline(always)]
    pub fn slot_count(&self) -> usize {
        self.len
    }

    /// Slots `range` as a slice to read.
    ///
    /// # Safety
    /// No other thread writes these slots while the returned slice lives.
    #[inline]
    pub unsafe fn slots(&self, range: Range<usize>) -> &'a [T] {
        assert!(range.start <= range.end && range.end <= self.len, "slots {range:?} of {}", self.len);
        // SAFETY: in bounds (asserted), and not written meanwhile (the caller's promise).
        unsafe { std::slice::from_raw_parts(self.ptr.add(range.start), range.len()) }
    }

    /// Slots `range` as a slice of their own.
    ///
    /// # Safety
    /// No other thread reads or writes these slots while the returned slice lives.
    #[inline]
    pub unsafe fn slots_mut(&self, range: Range<usize>) -> &'a mut [T] {
        assert!(range.start <= range.end && range.end <= self.len, "slots {range:?} of {}", self.len);
        // SAFETY: in bounds (asserted), and accessed by this thread only (the caller's promise).
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }
}

/// Every array of [`Particles`] shared by the threads of one phase, each array as a
/// [`SharedSlice`] (ids and kinds, which no phase writes, as plain slices): in the pair pass one
/// thread reads positions and velocities over its window of slots while another updates the
/// slots of its chunk outside that window.
#[derive(Clone, Copy)]
pub struct SharedParticles<'a> {
    /// See [`Particles`] for each array and its units.
    pub id: &'a [u32],
    pub kind: &'a [ParticleKind],
    pub x: SharedSlice<'a, f64>,
    pub y: SharedSlice<'a, f64>,
    pub vx: SharedSlice<'a, f64>,
    pub vy: SharedSlice<'a, f64>,
    pub fx: SharedSlice<'a, f64>,
    pub fy: SharedSlice<'a, f64>,
    pub c_s: SharedSlice<'a, f64>,
    pub c_b: SharedSlice<'a, f64>,
}

impl<'a> SharedParticles<'a> {
    /// The particles `p`, borrowed for the phase.
    pub fn new(p: &'a mut Particles) -> SharedParticles<'a> {
        let Particles { id, kind, x, y, vx, vy, fx, fy, c_s, c_b } = p;
        SharedParticles {
            id,
            kind,
            x: SharedSlice::new(x),
            y: SharedSlice::new(y),
            vx: SharedSlice::new(vx),
            vy: SharedSlice::new(vy),
            fx: SharedSlice::new(fx),
            fy: SharedSlice::new(fy),
            c_s: SharedSlice::new(c_s),
            c_b: SharedSlice::new(c_b),
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The particles of slots `range` as a chunk of their own.
    ///
    /// # Safety
    /// No other thread reads or writes these slots of any array but `id` and `kind` while the
    /// chunk lives.
    pub unsafe fn chunk(&self, range: Range<usize>) -> Chunk<'a> {
        let r = range;
        // SAFETY: accessed by this thread only (the caller's promise); `slots_mut` checks bounds.
        unsafe {
            Chunk {
                offset: r.start,
                id: &self.id[r.clone()],
                kind: &self.kind[r.clone()],
                x: self.x.slots_mut(r.clone()),
                y: self.y.slots_mut(r.clone()),
                vx: self.vx.slots_mut(r.clone()),
                vy: self.vy.slots_mut(r.clone()),
                fx: self.fx.slots_mut(r.clone()),
                fy: self.fy.slots_mut(r.clone()),
                c_s: self.c_s.slots_mut(r.clone()),
                c_b: self.c_b.slots_mut(r),
            }
        }
    }
}

/// Buffers for [`Particles::permute`] and for permuting per-particle arrays kept beside the state.
#[derive(Clone, Debug, Default)]
pub struct PermuteScratch {
    /// The permutation itself, when it is computed into a buffer (cell order).
    pub order: Vec<u32>,
    /// Scratch for f64 arrays.
    pub values: Vec<f64>,
    ids: Vec<u32>,
    kinds: Vec<ParticleKind>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Above the serial size the gather runs in parallel chunks: the result is the sequential
    /// gather, and the scratch is left holding the old values.
    #[test]
    fn a_permutation_in_parallel_chunks_is_the_sequential_gather() {
        let n = 3 * SERIAL_BELOW + 7;
        let order: Vec<u32> = (0..n as u32).map(|k| (k * 7919 + 13) % n as u32).collect();
        let old: Vec<f64> = (0..n).map(|k| k as f64 * 0.5).collect();
        let (mut v, mut scratch) = (old.clone(), Vec::new());
        apply_permutation(&mut v, &order, &mut scratch);
        assert_eq!(v, order.iter().map(|&k| old[k as usize]).collect::<Vec<_>>());
        assert_eq!(scratch, old);
    }
}
