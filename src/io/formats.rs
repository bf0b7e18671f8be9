//! Snapshot files for visualisation tools: VTK XML for ParaView (`.vtu` particles, `.vti` binned
//! fields, `.pvd` time series) and extended XYZ for OVITO.
//!
//! Layout of a run directory `DIR`, one entry per output step:
//!
//! - `DIR/vtk/<step>.vtu`: the particles as a VTK UnstructuredGrid of vertices at (x, y, 0), in id
//!   order (point k is the particle with id k), with point data `id` (UInt32), `kind` (UInt8: 0
//!   fluid, 1 biofilm, 2 wall, as [`ParticleKind`]), `velocity` (Float64 x 3, z = 0), `c_s` and
//!   `c_b` (Float64), and field data `TimeValue`.
//! - `DIR/vtk/<step>.vti`: the averaged bins as VTK ImageData, one cell per bin, origin and spacing
//!   from the [`FieldAccumulator`], cell data `count`, `density`, `velocity` (x 3, z = 0), `c_s`,
//!   `c_b`, `frac_fluid`, `frac_biofilm`, `frac_wall` (Float64), as in the field CSV.
//! - `DIR/particles.pvd` and `DIR/fields.pvd`: VTK Collections listing each `.vtu` (`.vti`) with its
//!   time, so ParaView opens the run as one time series.
//! - `DIR/particles.xyz`: extended XYZ, one frame per output, in id order; the comment line is
//!   `Lattice="Lx 0 0 0 Ly 0 0 0 1" Origin="0 y0 0" Properties=id:I:1:species:S:1:pos:R:3:velo:R:3:c_s:R:1:c_b:R:1:laps_behind:R:1 Time=t Step=s pbc="T F F"`
//!   (`pbc="T T F"` for the periodic box), species `fluid`, `biofilm` or `wall`.
//!
//! Everything is ASCII. Floats are written with Rust's shortest round-trip formatting (`{:e}` for
//! data, `{}` for the header numbers), so reading a file back gives the in-memory values exactly.
//!
//! Every file is written with [`write_atomic`]. The `.xyz` and `.pvd` files, which grow by one
//! entry per output, are read, extended and rewritten atomically (temporary file + rename) at each
//! output, so an interrupted run leaves a complete file listing the outputs up to the last one.
//! This costs one read and one write of the whole file per output (quadratic in the number of
//! outputs, about 0.7 MB per frame at the paper's size); it keeps the writers stateless, so a run
//! needs no writer object and a restart continues the series. Entries at or after the step being
//! written are dropped first, so writing a step again replaces it; [`reset_series`] starts a new
//! series.

use crate::analysis::fields::FieldAccumulator;
use crate::io::output::{named, write_atomic};
use crate::particles::{ParticleKind, Particles, SCALARS};
use crate::sim::Domain;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Properties of the extended XYZ rows, for OVITO: id, species, position, velocity, then every
/// carried scalar of the field list.
pub fn xyz_properties() -> String {
    let scalars: String = SCALARS.iter().map(|s| format!(":{s}:R:1")).collect();
    format!("id:I:1:species:S:1:pos:R:3:velo:R:3{scalars}")
}

/// File name of an output step's VTK file with extension `ext` (`vtu` or `vti`), e.g.
/// `000000200.vtu`, matching the CSV names of [`crate::app::run::step_file`].
pub fn vtk_name(step: u64, ext: &str) -> String {
    format!("{step:09}.{ext}")
}

/// Appends `values` to `out`, `per_line` to a line, each in shortest round-trip scientific form.
fn push_floats(out: &mut String, values: impl Iterator<Item = f64>, per_line: usize) {
    for (k, v) in values.enumerate() {
        out.push_str(if k % per_line == 0 { "\n" } else { " " });
        write!(out, "{v:e}").expect("write to String");
    }
    out.push('\n');
}

/// Appends integer `values`, `per_line` to a line.
fn push_ints<T: std::fmt::Display>(out: &mut String, values: impl Iterator<Item = T>, per_line: usize) {
    for (k, v) in values.enumerate() {
        out.push_str(if k % per_line == 0 { "\n" } else { " " });
        write!(out, "{v}").expect("write to String");
    }
    out.push('\n');
}

/// Appends one ASCII `<DataArray>` element holding `body` (already formatted values).
fn data_array(out: &mut String, ty: &str, name: Option<&str>, components: usize, body: &str) {
    out.push_str("<DataArray type=\"");
    out.push_str(ty);
    out.push('"');
    if let Some(name) = name {
        write!(out, " Name=\"{name}\"").expect("write to String");
    }
    if components != 1 {
        write!(out, " NumberOfComponents=\"{components}\"").expect("write to String");
    }
    out.push_str(" format=\"ascii\">");
    out.push_str(body);
    out.push_str("</DataArray>\n");
}

/// `<FieldData>` with the VTK time value, so a single file also shows its time.
fn time_field(out: &mut String, time: f64) {
    write!(
        out,
        "<FieldData>\n<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{time:e}</DataArray>\n</FieldData>\n"
    )
    .expect("write to String");
}

/// Floats formatted by [`push_floats`], as a string.
fn floats(values: impl Iterator<Item = f64>, per_line: usize) -> String {
    let mut s = String::new();
    push_floats(&mut s, values, per_line);
    s
}

/// Integers formatted by [`push_ints`], as a string.
fn ints<T: std::fmt::Display>(values: impl Iterator<Item = T>, per_line: usize) -> String {
    let mut s = String::new();
    push_ints(&mut s, values, per_line);
    s
}

/// The particles as a VTK XML UnstructuredGrid (`.vtu`, ASCII) at `time`: one vertex cell per
/// particle at (x, y, 0), in id order, with point data `id`, `kind`, `velocity` and every carried
/// scalar of the field list (`c_s`, `c_b`, `laps_behind`).
pub fn vtu_string(p: &Particles, time: f64) -> String {
    let order = p.slots_by_id();
    let n = p.len();
    let mut out = String::with_capacity(n * 160 + 1024);
    out.push_str("<?xml version=\"1.0\"?>\n");
    out.push_str("<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n");
    time_field(&mut out, time);
    writeln!(
        out,
        "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n<PointData Scalars=\"c_s\" Vectors=\"velocity\">"
    )
    .expect("write to String");
    data_array(&mut out, "UInt32", Some("id"), 1, &ints(order.iter().map(|&k| p.id[k]), 16));
    data_array(&mut out, "UInt8", Some("kind"), 1, &ints(order.iter().map(|&k| p.kind[k] as u8), 32));
    data_array(
        &mut out,
        "Float64",
        Some("velocity"),
        3,
        &floats(order.iter().flat_map(|&k| [p.vx[k], p.vy[k], 0.0]), 3),
    );
    for (c, &name) in SCALARS.iter().enumerate() {
        data_array(&mut out, "Float64", Some(name), 1, &floats(order.iter().map(|&k| p.scalar(c)[k]), 4));
    }
    out.push_str("</PointData>\n<Points>\n");
    data_array(&mut out, "Float64", Some("Points"), 3, &floats(order.iter().flat_map(|&k| [p.x[k], p.y[k], 0.0]), 3));
    out.push_str("</Points>\n<Cells>\n");
    data_array(&mut out, "Int64", Some("connectivity"), 1, &ints(0..n, 16));
    data_array(&mut out, "Int64", Some("offsets"), 1, &ints(1..=n, 16));
    // VTK_VERTEX = 1.
    data_array(&mut out, "UInt8", Some("types"), 1, &ints((0..n).map(|_| 1u8), 32));
    out.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    out
}

/// The averaged fields of `fields` as VTK XML ImageData (`.vti`, ASCII) at `time`: one cell per
/// bin (x fastest, as [`FieldAccumulator::mean`]), origin (x0, y0, 0), spacing (dx, dy, 1).
pub fn vti_string(fields: &FieldAccumulator, time: f64) -> String {
    let bins = fields.mean();
    let (nx, ny) = (fields.nx, fields.ny);
    let mut out = String::with_capacity(bins.len() * 220 + 1024);
    out.push_str("<?xml version=\"1.0\"?>\n");
    writeln!(
        out,
        "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<ImageData WholeExtent=\"0 {nx} 0 {ny} 0 0\" Origin=\"{} {} 0\" Spacing=\"{} {} 1\">",
        fields.x0, fields.y0, fields.dx, fields.dy
    )
    .expect("write to String");
    time_field(&mut out, time);
    writeln!(
        out,
        "<Piece Extent=\"0 {nx} 0 {ny} 0 0\">\n<PointData>\n</PointData>\n<CellData Scalars=\"density\" Vectors=\"velocity\">"
    )
    .expect("write to String");
    let scalar = |out: &mut String, name: &str, f: fn(&crate::analysis::fields::Bin) -> f64| {
        data_array(out, "Float64", Some(name), 1, &floats(bins.iter().map(f), 4));
    };
    scalar(&mut out, "count", |b| b.count);
    scalar(&mut out, "density", |b| b.density);
    data_array(&mut out, "Float64", Some("velocity"), 3, &floats(bins.iter().flat_map(|b| [b.vx, b.vy, 0.0]), 3));
    scalar(&mut out, "c_s", |b| b.c_s);
    scalar(&mut out, "c_b", |b| b.c_b);
    scalar(&mut out, "frac_fluid", |b| b.frac_fluid);
    scalar(&mut out, "frac_biofilm", |b| b.frac_biofilm);
    scalar(&mut out, "frac_wall", |b| b.frac_wall);
    out.push_str("</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    out
}

/// A VTK Collection (`.pvd`) listing `(time, file)` entries, files relative to the `.pvd`.
pub fn pvd_string(entries: &[(f64, String)]) -> String {
    let mut out = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (time, file) in entries {
        writeln!(out, "<DataSet timestep=\"{time}\" group=\"\" part=\"0\" file=\"{file}\"/>").expect("write to String");
    }
    out.push_str("</Collection>\n</VTKFile>\n");
    out
}

/// One extended-XYZ frame of the particles at `time` (step `step`) in id order: the count line,
/// the comment line (lattice and origin from `domain`, `pbc` from its periodicity), then one row
/// `id species x y 0 vx vy 0` and the carried scalars (`c_s c_b laps_behind`) per particle.
pub fn xyz_frame(p: &Particles, domain: &Domain, step: u64, time: f64) -> String {
    let mut out = String::with_capacity(p.len() * 150 + 256);
    writeln!(out, "{}", p.len()).expect("write to String");
    writeln!(
        out,
        "Lattice=\"{} 0 0 0 {} 0 0 0 1\" Origin=\"0 {} 0\" Properties={} Time={time} Step={step} pbc=\"T {} F\"",
        domain.length[0],
        domain.length[1],
        domain.origin[1],
        xyz_properties(),
        if domain.periodic[1] { "T" } else { "F" }
    )
    .expect("write to String");
    for &k in &p.slots_by_id() {
        let (id, kind) = (p.id[k], p.kind[k].name());
        write!(out, "{id} {kind} {:e} {:e} 0e0 {:e} {:e} 0e0", p.x[k], p.y[k], p.vx[k], p.vy[k])
            .expect("write to String");
        for c in 0..SCALARS.len() {
            write!(out, " {:e}", p.scalar(c)[k]).expect("write to String");
        }
        out.push('\n');
    }
    out
}

/// Step of a `.pvd` entry line written by [`pvd_string`] for a file named by [`vtk_name`].
fn pvd_entry(line: &str) -> Option<(u64, f64, String)> {
    let attr = |name: &str| {
        let start = line.find(&format!(" {name}=\""))? + name.len() + 3;
        let len = line[start..].find('"')?;
        Some(line[start..start + len].to_string())
    };
    let file = attr("file")?;
    let time = attr("timestep")?.parse().ok()?;
    let stem = Path::new(&file).file_stem()?.to_str()?;
    Some((stem.parse().ok()?, time, file))
}

/// Rewrites the collection at `path` atomically with its entries before `step` and then
/// `(time, file)`.
fn extend_pvd(path: &Path, step: u64, time: f64, file: String) -> std::io::Result<()> {
    let old = std::fs::read_to_string(path).unwrap_or_default();
    let mut entries: Vec<(f64, String)> =
        old.lines().filter_map(pvd_entry).filter(|&(s, _, _)| s < step).map(|(_, t, f)| (t, f)).collect();
    entries.push((time, file));
    write_atomic(path, pvd_string(&entries).as_bytes())
}

/// Byte length of the frames of extended-XYZ `text` whose `Step=` is below `step` (frames are
/// kept in order; the first frame at or after `step`, or the first malformed one, ends the kept
/// part).
fn xyz_kept_len(text: &str, step: u64) -> usize {
    let mut pos = 0;
    while pos < text.len() {
        let rest = &text[pos..];
        let Some(count) = rest.lines().next().and_then(|l| l.trim().parse::<usize>().ok()) else {
            break;
        };
        let comment = rest.lines().nth(1).unwrap_or("");
        let frame_step =
            comment.split_whitespace().find_map(|w| w.strip_prefix("Step=")).and_then(|s| s.parse::<u64>().ok());
        if frame_step.is_none_or(|s| s >= step) {
            break;
        }
        // The frame is count + 2 lines.
        let mut end = pos;
        let mut complete = true;
        for _ in 0..count + 2 {
            match text[end..].find('\n') {
                Some(k) => end += k + 1,
                None => {
                    complete = false;
                    break;
                }
            }
        }
        if !complete {
            break;
        }
        pos = end;
    }
    pos
}

/// Appends `frame` for `step` to the extended-XYZ file at `path`, atomically: the file is read,
/// frames at or after `step` are dropped, `frame` is appended, and the result replaces the file
/// through [`write_atomic`].
pub fn append_xyz_frame(path: &Path, step: u64, frame: &str) -> std::io::Result<()> {
    let mut text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(named(e, "reading", path)),
    };
    text.truncate(xyz_kept_len(&text, step));
    text.push_str(frame);
    write_atomic(path, text.as_bytes())
}

/// Paths written by [`write_outputs`] for one step.
#[derive(Clone, Debug, PartialEq)]
pub struct WrittenFiles {
    /// `DIR/vtk/<step>.vtu`.
    pub vtu: PathBuf,
    /// `DIR/vtk/<step>.vti`.
    pub vti: PathBuf,
    /// `DIR/particles.pvd`.
    pub particles_pvd: PathBuf,
    /// `DIR/fields.pvd`.
    pub fields_pvd: PathBuf,
    /// `DIR/particles.xyz`.
    pub xyz: PathBuf,
}

/// Writes the visualisation outputs of one output step into run directory `dir`:
/// `vtk/<step>.vtu` (particles), `vtk/<step>.vti` (the averaged `fields`, to be called before
/// `fields.clear()`), adds them to `particles.pvd` and `fields.pvd` at `time`, and appends a frame
/// to `particles.xyz`. `time` is the time the files are labelled with (the run driver's
/// convention: time from inoculation, [`crate::sim::Simulation::time`]); `domain` gives the XYZ
/// lattice. Every file is written atomically; see the module documentation for the growing files.
/// Call [`reset_series`] once before the first output of a new run in a reused directory.
pub fn write_outputs(
    dir: &Path,
    step: u64,
    time: f64,
    particles: &Particles,
    fields: &FieldAccumulator,
    domain: &Domain,
) -> std::io::Result<WrittenFiles> {
    let vtk = dir.join("vtk");
    let (vtu_name, vti_name) = (vtk_name(step, "vtu"), vtk_name(step, "vti"));
    let files = WrittenFiles {
        vtu: vtk.join(&vtu_name),
        vti: vtk.join(&vti_name),
        particles_pvd: dir.join("particles.pvd"),
        fields_pvd: dir.join("fields.pvd"),
        xyz: dir.join("particles.xyz"),
    };
    write_atomic(&files.vtu, vtu_string(particles, time).as_bytes())?;
    write_atomic(&files.vti, vti_string(fields, time).as_bytes())?;
    extend_pvd(&files.particles_pvd, step, time, format!("vtk/{vtu_name}"))?;
    extend_pvd(&files.fields_pvd, step, time, format!("vtk/{vti_name}"))?;
    append_xyz_frame(&files.xyz, step, &xyz_frame(particles, domain, step, time))?;
    Ok(files)
}

/// Starts new series in run directory `dir`: removes `particles.pvd`, `fields.pvd`,
/// `particles.xyz` and the `vtk/` folder where they exist, so that a run reusing a directory does
/// not list a previous run's outputs.
pub fn reset_series(dir: &Path) -> std::io::Result<()> {
    for name in ["particles.pvd", "fields.pvd", "particles.xyz"] {
        let path = dir.join(name);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(named(e, "removing", &path)),
            _ => {}
        }
    }
    let vtk = dir.join("vtk");
    match std::fs::remove_dir_all(&vtk) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(named(e, "removing", &vtk)),
        _ => Ok(()),
    }
}

/// Kind code written to VTK files (0 fluid, 1 biofilm, 2 wall), and back.
pub fn kind_from_code(code: u8) -> Option<ParticleKind> {
    match code {
        0 => Some(ParticleKind::Fluid),
        1 => Some(ParticleKind::Biofilm),
        2 => Some(ParticleKind::Wall),
        _ => None,
    }
}

/// Kind from its XYZ species name ([`ParticleKind::name`]).
pub fn kind_from_name(name: &str) -> Option<ParticleKind> {
    [ParticleKind::Fluid, ParticleKind::Biofilm, ParticleKind::Wall].into_iter().find(|k| k.name() == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xyz_frames_at_or_after_a_step_are_replaced() {
        let mut p = Particles::default();
        p.push(ParticleKind::Fluid, 0.5, 0.25);
        let d = Domain::new([0.0, 0.0], [2.0, 1.0], [true, true]);
        let a = xyz_frame(&p, &d, 10, 0.1);
        let b = xyz_frame(&p, &d, 20, 0.2);
        let text = format!("{a}{b}");
        assert_eq!(xyz_kept_len(&text, 30), text.len());
        assert_eq!(xyz_kept_len(&text, 20), a.len());
        assert_eq!(xyz_kept_len(&text, 5), 0);
        assert!(a.contains("pbc=\"T T F\"") && a.contains("Lattice=\"2 0 0 0 1 0 0 0 1\""));
    }

    #[test]
    fn pvd_entries_parse_back() {
        let text = pvd_string(&[(0.5, "vtk/000000050.vtu".into())]);
        let e: Vec<_> = text.lines().filter_map(pvd_entry).collect();
        assert_eq!(e, vec![(50, 0.5, "vtk/000000050.vtu".to_string())]);
    }
}
