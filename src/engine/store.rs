//! The particle store generated from one list of fields: [`crate::particle_fields!`] takes the kind type
//! and the carried scalars, and writes the struct of arrays (`Particles`), its chunk views
//! (`Chunk`), its views shared by the threads of a phase (`SharedParticles`), the permutation of
//! storage, the fields by name (for checkpoints and the particle CSV) and the engine's traits
//! ([`crate::engine::state::Store`]). Every particle has the engine's core fields (id, kind,
//! position, velocity, force) beside the carried scalars; adding a scalar is one line of the list.

/// Writes the particle store of the fields listed (see the module docs): in the calling module,
/// `Particles`, `Chunk`, `SharedParticles`, `PermuteScratch`, `SCALARS` (the scalars' names, by
/// index) and `scalar` (a module with each scalar's index as a constant of its name).
///
/// ```ignore
/// particle_fields! {
///     kind: ParticleKind;
///     scalars {
///         /// Substrate concentration (dimensionless).
///         c_s,
///     }
/// }
/// ```
#[macro_export]
macro_rules! particle_fields {
    (
        kind: $kind:ty;
        scalars { $( $(#[$doc:meta])* $s:ident ),+ $(,)? }
    ) => {
        /// The index of each carried scalar in [`SCALARS`], as a constant of the scalar's name.
        #[allow(non_upper_case_globals, dead_code)]
        pub mod scalar {
            #[allow(non_camel_case_types)]
            enum Index { $($s),+ }
            $( pub const $s: usize = Index::$s as usize; )+
        }

        /// The names of the carried scalars, by index.
        pub const SCALARS: &[&str] = &[$(stringify!($s)),+];

        /// All particles as a struct of arrays: every array has one entry per particle, in the
        /// same storage order. Storage may be permuted (for locality); `id` never changes and
        /// keys all randomness and outputs.
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct Particles {
            /// Stable particle id, 0..n.
            pub id: Vec<u32>,
            /// Kind of each particle.
            pub kind: Vec<$kind>,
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
            $( $(#[$doc])* pub $s: Vec<f64>, )+
        }

        impl Particles {
            /// The f64 fields by name: the core ones, then the carried scalars.
            pub const FLOAT_FIELDS: &[&str] = &["x", "y", "vx", "vy", "fx", "fy", $(stringify!($s)),+];

            /// Number of particles.
            pub fn len(&self) -> usize {
                self.id.len()
            }

            /// Whether there are no particles.
            pub fn is_empty(&self) -> bool {
                self.id.is_empty()
            }

            /// Appends a particle of `kind` at (`x`, `y`) at rest, with every carried scalar 0;
            /// its id is the next free one.
            pub fn push(&mut self, kind: $kind, x: f64, y: f64) {
                self.id.push(self.id.len() as u32);
                self.kind.push(kind);
                self.x.push(x);
                self.y.push(y);
                for v in [&mut self.vx, &mut self.vy, &mut self.fx, &mut self.fy $(, &mut self.$s)+] {
                    v.push(0.0);
                }
            }

            /// The f64 fields as (name, values), in the order of [`Self::FLOAT_FIELDS`].
            pub fn float_fields(&self) -> Vec<(&'static str, &Vec<f64>)> {
                let values = [&self.x, &self.y, &self.vx, &self.vy, &self.fx, &self.fy $(, &self.$s)+];
                Self::FLOAT_FIELDS.iter().copied().zip(values).collect()
            }

            /// The f64 fields as (name, values) to write, in the order of [`Self::FLOAT_FIELDS`].
            pub fn float_fields_mut(&mut self) -> Vec<(&'static str, &mut Vec<f64>)> {
                let values =
                    [&mut self.x, &mut self.y, &mut self.vx, &mut self.vy, &mut self.fx, &mut self.fy $(, &mut self.$s)+];
                Self::FLOAT_FIELDS.iter().copied().zip(values).collect()
            }

            /// The carried scalar of index `c` (see [`scalar`]).
            pub fn scalar(&self, c: usize) -> &[f64] {
                [$(&self.$s[..]),+][c]
            }

            /// Reorders storage so that new slot k holds old slot `order[k]`; `scratch` is reused
            /// from call to call so that re-sorting does not allocate.
            pub fn permute(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
                use $crate::engine::state::apply_permutation;
                self.permute_all_but_forces(order, scratch);
                apply_permutation(&mut self.fx, order, &mut scratch.values);
                apply_permutation(&mut self.fy, order, &mut scratch.values);
            }

            /// [`Self::permute`] of every array but the forces, which are left in the old order:
            /// for a permutation just before the forces are computed anew.
            pub fn permute_all_but_forces(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
                use $crate::engine::state::apply_permutation;
                debug_assert_eq!(order.len(), self.len());
                apply_permutation(&mut self.id, order, &mut scratch.ids);
                apply_permutation(&mut self.kind, order, &mut scratch.kinds);
                for v in [&mut self.x, &mut self.y, &mut self.vx, &mut self.vy $(, &mut self.$s)+] {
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
                    $( $s: &mut self.$s, )+
                }
            }

            /// The particles in consecutive chunks of `len` >= 1 slots (the last may be shorter).
            pub fn chunks(&mut self, len: usize) -> impl Iterator<Item = Chunk<'_>> {
                self.whole().pieces(len)
            }
        }

        /// Buffers for [`Particles::permute`] and for permuting per-particle arrays kept beside
        /// the state.
        #[derive(Clone, Debug, Default)]
        pub struct PermuteScratch {
            /// The permutation itself, when it is computed into a buffer (cell order).
            pub order: Vec<u32>,
            /// Scratch for f64 arrays.
            pub values: Vec<f64>,
            ids: Vec<u32>,
            kinds: Vec<$kind>,
        }

        /// The particles of a contiguous range of slots: every array of [`Particles`] as a
        /// slice (ids and kinds read-only), for the per-particle phases.
        #[derive(Debug)]
        pub struct Chunk<'a> {
            /// First slot of the range.
            pub offset: usize,
            /// See [`Particles`] for each array and its units.
            pub id: &'a [u32],
            pub kind: &'a [$kind],
            pub x: &'a mut [f64],
            pub y: &'a mut [f64],
            pub vx: &'a mut [f64],
            pub vy: &'a mut [f64],
            pub fx: &'a mut [f64],
            pub fy: &'a mut [f64],
            $( pub $s: &'a mut [f64], )+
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
                let Chunk { offset, id, kind, x, y, vx, vy, fx, fy, $($s),+ } = self;
                let (id, kind) = (id.split_at(mid), kind.split_at(mid));
                let (x, y, vx, vy) = (x.split_at_mut(mid), y.split_at_mut(mid), vx.split_at_mut(mid), vy.split_at_mut(mid));
                let (fx, fy) = (fx.split_at_mut(mid), fy.split_at_mut(mid));
                $( let $s = $s.split_at_mut(mid); )+
                let head = Chunk {
                    offset, id: id.0, kind: kind.0, x: x.0, y: y.0, vx: vx.0, vy: vy.0, fx: fx.0, fy: fy.0, $($s: $s.0),+
                };
                let tail = Chunk {
                    offset: offset + mid,
                    id: id.1, kind: kind.1, x: x.1, y: y.1, vx: vx.1, vy: vy.1, fx: fx.1, fy: fy.1, $($s: $s.1),+
                };
                (head, tail)
            }

            /// The engine's fields of the chunk ([`$crate::engine::state::Core`]).
            pub fn core(&mut self) -> $crate::engine::state::Core<'_, $kind> {
                $crate::engine::state::Core {
                    kind: self.kind,
                    x: &mut *self.x,
                    y: &mut *self.y,
                    vx: &mut *self.vx,
                    vy: &mut *self.vy,
                    fx: &*self.fx,
                    fy: &*self.fy,
                }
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

        /// Every array of [`Particles`] shared by the threads of one phase, each array as a
        /// [`$crate::engine::state::SharedSlice`] (ids and kinds, which no phase writes, as plain
        /// slices): in the pair pass one thread reads positions and velocities over its window of
        /// slots while another updates the slots of its chunk outside that window.
        #[derive(Clone, Copy)]
        pub struct SharedParticles<'a> {
            /// See [`Particles`] for each array and its units.
            pub id: &'a [u32],
            pub kind: &'a [$kind],
            pub x: $crate::engine::state::SharedSlice<'a, f64>,
            pub y: $crate::engine::state::SharedSlice<'a, f64>,
            pub vx: $crate::engine::state::SharedSlice<'a, f64>,
            pub vy: $crate::engine::state::SharedSlice<'a, f64>,
            pub fx: $crate::engine::state::SharedSlice<'a, f64>,
            pub fy: $crate::engine::state::SharedSlice<'a, f64>,
            $( pub $s: $crate::engine::state::SharedSlice<'a, f64>, )+
        }

        impl<'a> SharedParticles<'a> {
            /// The particles `p`, borrowed for the phase.
            pub fn new(p: &'a mut Particles) -> SharedParticles<'a> {
                use $crate::engine::state::SharedSlice;
                let Particles { id, kind, x, y, vx, vy, fx, fy, $($s),+ } = p;
                SharedParticles {
                    id,
                    kind,
                    x: SharedSlice::new(x),
                    y: SharedSlice::new(y),
                    vx: SharedSlice::new(vx),
                    vy: SharedSlice::new(vy),
                    fx: SharedSlice::new(fx),
                    fy: SharedSlice::new(fy),
                    $( $s: SharedSlice::new($s), )+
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
        }

        // SAFETY: `chunk` hands out the slots of `range` of every array but the ids and kinds,
        // which is all the caller's promise covers.
        unsafe impl<'a> $crate::engine::state::Store<'a> for SharedParticles<'a> {
            type Kind = $kind;
            type Chunk = Chunk<'a>;

            fn ids(&self) -> &'a [u32] {
                self.id
            }

            fn kinds(&self) -> &'a [$kind] {
                self.kind
            }

            fn positions(&self) -> ($crate::engine::state::SharedSlice<'a, f64>, $crate::engine::state::SharedSlice<'a, f64>) {
                (self.x, self.y)
            }

            fn scalar(&self, c: usize) -> $crate::engine::state::SharedSlice<'a, f64> {
                [$(self.$s),+][c]
            }

            fn forces(&self) -> ($crate::engine::state::SharedSlice<'a, f64>, $crate::engine::state::SharedSlice<'a, f64>) {
                (self.fx, self.fy)
            }

            unsafe fn chunk(&self, range: std::ops::Range<usize>, (fx, fy): (&'a mut [f64], &'a mut [f64])) -> Chunk<'a> {
                let r = range;
                assert!(fx.len() == r.len() && fy.len() == r.len(), "forces for another range");
                // SAFETY: accessed by this thread only (the caller's promise); `slots_mut` checks
                // bounds.
                unsafe {
                    Chunk {
                        offset: r.start,
                        id: &self.id[r.clone()],
                        kind: &self.kind[r.clone()],
                        x: self.x.slots_mut(r.clone()),
                        y: self.y.slots_mut(r.clone()),
                        vx: self.vx.slots_mut(r.clone()),
                        vy: self.vy.slots_mut(r.clone()),
                        fx,
                        fy,
                        $( $s: self.$s.slots_mut(r.clone()), )+
                    }
                }
            }
        }
    };
}
