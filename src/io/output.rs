//! Files: atomic writes and the particle snapshot format.

use crate::particles::{Particles, SCALARS};
use std::io::Write;
use std::path::Path;

/// Writes `contents` to `path` atomically: to a temporary file in the same directory, flushed,
/// then renamed over `path`. A run killed mid-write leaves the old file or none, never half a file.
/// Errors name the path.
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    create_dir(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| named(e, "writing", path))
}

/// Creates directory `dir` and its parents; the error names the path.
pub fn create_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| named(e, "creating directory", dir))
}

/// `e` with the action and the path in its message.
pub(crate) fn named(e: std::io::Error, action: &str, path: &Path) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{action} {}: {e}", path.display()))
}

/// The columns of a particle snapshot: id, kind, position, velocity, then every carried scalar
/// of the field list ([`SCALARS`]).
pub fn particles_header() -> String {
    let core = ["id", "kind", "x", "y", "vx", "vy"];
    core.iter().chain(SCALARS).copied().collect::<Vec<_>>().join(",")
}

/// The particles as CSV in id order ([`particles_header`]): positions and velocities to 5
/// decimals, carried scalars to 6.
pub fn particles_csv(p: &Particles) -> String {
    use std::fmt::Write;
    let mut out = String::with_capacity(p.len() * 72);
    out.push_str(&particles_header());
    out.push('\n');
    for &k in &p.slots_by_id() {
        let (id, kind) = (p.id[k], p.kind[k].name());
        let _ = write!(out, "{id},{kind},{:.5},{:.5},{:.5},{:.5}", p.x[k], p.y[k], p.vx[k], p.vy[k]);
        for c in 0..SCALARS.len() {
            let _ = write!(out, ",{:.6}", p.scalar(c)[k]);
        }
        out.push('\n');
    }
    out
}

/// Reads a particle snapshot written by [`particles_csv`] as views for rendering (the columns
/// found by the header's names).
pub fn read_particles(path: &Path) -> Result<Vec<crate::render::ParticleView>, String> {
    use crate::particles::ParticleKind;
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let bad = |line: usize| format!("{}: malformed line {line}", path.display());
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header.iter().position(|&h| h == name).ok_or_else(|| format!("{}: no column {name:?}", path.display()))
    };
    let (kind, x, y, c_b) = (column("kind")?, column("x")?, column("y")?, column("c_b")?);
    lines
        .enumerate()
        .map(|(n, line)| {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != header.len() {
                return Err(bad(n + 2));
            }
            let kind = ParticleKind::from_name(f[kind]).ok_or_else(|| bad(n + 2))?;
            let num = |s: &str| s.parse::<f64>().map_err(|_| bad(n + 2));
            Ok(crate::render::ParticleView { x: num(f[x])?, y: num(f[y])?, kind, c_b: num(f[c_b])? })
        })
        .collect()
}

/// Reads a field file written by [`crate::analysis::fields::FieldAccumulator::to_csv`] into the renderer's
/// binned field (extent from the bin centres and the bin count).
pub fn read_field(path: &Path) -> Result<crate::render::BinnedField, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut rows = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
        let f = f.map_err(|_| format!("{}: malformed line {}", path.display(), n + 1))?;
        if f.len() != 13 {
            return Err(format!("{}: malformed line {}", path.display(), n + 1));
        }
        rows.push(f);
    }
    let nx = rows.iter().map(|r| r[0] as usize).max().ok_or("empty field file")? + 1;
    let ny = rows.len() / nx;
    if nx * ny != rows.len() || ny < 2 || nx < 2 {
        return Err(format!("{}: not a full grid of bins", path.display()));
    }
    let (dx, dy) = (rows[1][2] - rows[0][2], rows[nx][3] - rows[0][3]);
    Ok(crate::render::BinnedField {
        nx,
        ny,
        x0: rows[0][2] - dx / 2.0,
        y0: rows[0][3] - dy / 2.0,
        lx: dx * nx as f64,
        ly: dy * ny as f64,
        vx: rows.iter().map(|r| r[6]).collect(),
        vy: rows.iter().map(|r| r[7]).collect(),
        c_s: rows.iter().map(|r| r[8]).collect(),
        frac_wall: rows.iter().map(|r| r[12]).collect(),
    })
}
