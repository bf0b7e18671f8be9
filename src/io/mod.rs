//! Files: checkpoints, particle and field outputs, VTK and XYZ formats, provenance.

pub mod checkpoint;
pub mod formats;
pub mod output;
pub mod provenance;
