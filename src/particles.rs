//! The particles of the model: their kinds and the one list of the scalars each carries. The
//! store (struct of arrays, chunk views, shared views, permutation, fields by name for
//! checkpoints and the particle CSV) is generated from the list by [`crate::particle_fields!`];
//! a new carried scalar is one line of the list (plus its physics).

use crate::engine::state::Kind;

/// The phase a particle represents (Sec. II.B): liquid, biofilm or substratum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[repr(u8)]
pub enum ParticleKind {
    /// Liquid: moves, carries substrate.
    #[default]
    Fluid = 0,
    /// Biofilm: carries substrate and biomass; fixed in place in the non-deformable model.
    Biofilm = 1,
    /// Substratum (wall): frozen, carries nothing.
    Wall = 2,
}

impl ParticleKind {
    /// Number of kinds, for per-kind-pair tables.
    pub const COUNT: usize = 3;

    /// Every kind, by index.
    pub const ALL: [ParticleKind; 3] = [ParticleKind::Fluid, ParticleKind::Biofilm, ParticleKind::Wall];

    /// Name used in output files.
    pub fn name(self) -> &'static str {
        match self {
            ParticleKind::Fluid => "fluid",
            ParticleKind::Biofilm => "biofilm",
            ParticleKind::Wall => "wall",
        }
    }

    /// The kind called `name` in output files.
    pub fn from_name(name: &str) -> Option<ParticleKind> {
        ParticleKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The kind of index `index`, if it is one.
    pub fn from_index(index: u8) -> Option<ParticleKind> {
        ParticleKind::ALL.get(index as usize).copied()
    }
}

impl Kind for ParticleKind {
    #[inline(always)]
    fn index(self) -> u8 {
        self as u8
    }
}

crate::particle_fields! {
    kind: ParticleKind;
    scalars {
        /// Substrate concentration c_s (dimensionless, normalised by C_sm).
        c_s,
        /// Biomass density c_b (dimensionless, normalised by C_bm); zero except on biofilm.
        c_b,
        /// Backward crossings of the inlet plane not yet made up by forward ones (a count; read
        /// by the `net-lap` inlet rule only).
        laps_behind,
    }
}
