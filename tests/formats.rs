//! Round trips of the visualisation and provenance files: a small fig2 state is written with
//! `formats::write_outputs` and `provenance::write_manifest`, read back with an XML parser
//! (roxmltree), a plain XYZ reader and serde_json, and compared exactly with the state in memory.

use biofilm_dpd::analysis::fields::FieldAccumulator;
use biofilm_dpd::config::Config;
use biofilm_dpd::config::presets::preset;
use biofilm_dpd::io::formats::{self, kind_from_code, kind_from_name, write_outputs};
use biofilm_dpd::io::provenance::{Manifest, config_hash, write_manifest};
use biofilm_dpd::particles::{ParticleKind, Particles};
use biofilm_dpd::sim::Simulation;
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-formats-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A reduced fig2 preset: 10 x 6 channel, inoculated after 5 steps, re-sorted every 3 steps so
/// that storage order differs from id order.
fn small_config() -> Config {
    let mut c = preset("fig2").unwrap();
    c.geometry.length = 10.0;
    c.geometry.width = 6.0;
    c.run.equilibration = 0.05;
    c.run.duration = 1.0;
    c.run.resort_interval = 3;
    c.biofilm.inoculum = 4;
    c.output.bins = [10, 8];
    c.output.panel_times.clear();
    c.validate().unwrap();
    c
}

/// One value of an averaged bin.
type BinValue = fn(&biofilm_dpd::analysis::fields::Bin) -> f64;

/// The particles in id order, as (id, kind, x, y, vx, vy, c_s, c_b).
type Row = (u32, ParticleKind, f64, f64, f64, f64, f64, f64);

fn rows(p: &Particles) -> Vec<Row> {
    let mut r: Vec<Row> =
        (0..p.len()).map(|k| (p.id[k], p.kind[k], p.x[k], p.y[k], p.vx[k], p.vy[k], p.c_s[k], p.c_b[k])).collect();
    r.sort_by_key(|r| r.0);
    r
}

fn parse_f64(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|w| w.parse::<f64>().unwrap()).collect()
}

/// The text of the `<DataArray Name=name>` below `node`.
fn array<'a>(node: roxmltree::Node<'a, 'a>, name: &str) -> (roxmltree::Node<'a, 'a>, &'a str) {
    let a = node
        .descendants()
        .find(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some(name))
        .unwrap_or_else(|| panic!("no DataArray {name}"));
    assert_eq!(a.attribute("format"), Some("ascii"));
    (a, a.text().unwrap_or(""))
}

fn read_vtu(path: &Path) -> (Vec<Row>, f64) {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "VTKFile");
    assert_eq!(root.attribute("type"), Some("UnstructuredGrid"));
    let piece = root.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    let n: usize = piece.attribute("NumberOfPoints").unwrap().parse().unwrap();
    assert_eq!(piece.attribute("NumberOfCells").unwrap(), n.to_string());
    let time = parse_f64(array(root, "TimeValue").1)[0];

    let (a, t) = array(piece, "id");
    assert_eq!(a.attribute("type"), Some("UInt32"));
    let ids: Vec<u32> = t.split_whitespace().map(|w| w.parse().unwrap()).collect();
    let (a, t) = array(piece, "kind");
    assert_eq!(a.attribute("type"), Some("UInt8"));
    let kinds: Vec<ParticleKind> = t.split_whitespace().map(|w| kind_from_code(w.parse().unwrap()).unwrap()).collect();
    let (a, t) = array(piece, "velocity");
    assert_eq!(a.attribute("NumberOfComponents"), Some("3"));
    let v = parse_f64(t);
    let c_s = parse_f64(array(piece, "c_s").1);
    let c_b = parse_f64(array(piece, "c_b").1);
    let points = piece.children().find(|c| c.has_tag_name("Points")).unwrap();
    let (a, t) = array(points, "Points");
    assert_eq!(a.attribute("NumberOfComponents"), Some("3"));
    let xyz = parse_f64(t);

    let cells = piece.children().find(|c| c.has_tag_name("Cells")).unwrap();
    let conn: Vec<usize> = array(cells, "connectivity").1.split_whitespace().map(|w| w.parse().unwrap()).collect();
    let offsets: Vec<usize> = array(cells, "offsets").1.split_whitespace().map(|w| w.parse().unwrap()).collect();
    let types: Vec<u8> = array(cells, "types").1.split_whitespace().map(|w| w.parse().unwrap()).collect();
    assert_eq!(conn, (0..n).collect::<Vec<_>>());
    assert_eq!(offsets, (1..=n).collect::<Vec<_>>());
    assert!(types.len() == n && types.iter().all(|&t| t == 1), "vertices");
    for len in [ids.len(), kinds.len(), c_s.len(), c_b.len()] {
        assert_eq!(len, n);
    }
    assert_eq!((v.len(), xyz.len()), (3 * n, 3 * n));
    let mut r: Vec<Row> = (0..n)
        .map(|k| {
            assert_eq!((v[3 * k + 2], xyz[3 * k + 2]), (0.0, 0.0), "z = 0");
            (ids[k], kinds[k], xyz[3 * k], xyz[3 * k + 1], v[3 * k], v[3 * k + 1], c_s[k], c_b[k])
        })
        .collect();
    r.sort_by_key(|r| r.0);
    (r, time)
}

/// Frames of an extended XYZ file: (comment line, rows).
fn read_xyz(path: &Path) -> Vec<(String, Vec<Row>)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let mut frames = Vec::new();
    while let Some(count) = lines.next() {
        let n: usize = count.trim().parse().unwrap();
        let comment = lines.next().unwrap().to_string();
        let mut rows = Vec::with_capacity(n);
        for _ in 0..n {
            let f: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
            assert_eq!(f.len(), 8 + biofilm_dpd::particles::SCALARS.len(), "id species pos:3 velo:3 and the scalars");
            let num = |k: usize| f[k].parse::<f64>().unwrap();
            assert_eq!((num(4), num(7)), (0.0, 0.0), "z = 0");
            rows.push((
                f[0].parse().unwrap(),
                kind_from_name(f[1]).unwrap(),
                num(2),
                num(3),
                num(5),
                num(6),
                num(8),
                num(9),
            ));
        }
        rows.sort_by_key(|r: &Row| r.0);
        frames.push((comment, rows));
    }
    frames
}

/// `key="value"` or `key=value` from an extended XYZ comment line.
fn xyz_key(comment: &str, key: &str) -> String {
    let start = comment.find(&format!("{key}=")).unwrap() + key.len() + 1;
    let rest = &comment[start..];
    if let Some(q) = rest.strip_prefix('"') {
        q[..q.find('"').unwrap()].to_string()
    } else {
        rest.split_whitespace().next().unwrap().to_string()
    }
}

fn pvd_entries(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    assert_eq!(doc.root_element().attribute("type"), Some("Collection"));
    doc.descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .map(|n| (n.attribute("timestep").unwrap().parse().unwrap(), n.attribute("file").unwrap().to_string()))
        .collect()
}

#[test]
fn vtu_vti_pvd_and_xyz_round_trip_exactly() {
    let config = small_config();
    let mut sim = Simulation::new(&config).unwrap();
    let mut fields = FieldAccumulator::new(&sim.domain, config.output.bins[0], config.output.bins[1]);
    let dir = temp_dir("round-trip");
    let mut written = Vec::new();
    for _ in 0..2 {
        for _ in 0..4 {
            sim.advance();
            fields.sample(&sim.particles);
        }
        let files = write_outputs(&dir, sim.step, sim.time(), &sim.particles, &fields, &sim.domain).unwrap();
        let expected = rows(&sim.particles);

        // Particles, VTU.
        let (vtu, time) = read_vtu(&files.vtu);
        assert_eq!(time, sim.time());
        assert_eq!(vtu, expected, "vtu at step {}", sim.step);

        // Fields, VTI.
        let text = std::fs::read_to_string(&files.vti).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let image = doc.descendants().find(|n| n.has_tag_name("ImageData")).unwrap();
        let (nx, ny) = (fields.nx, fields.ny);
        assert_eq!(image.attribute("WholeExtent").unwrap(), format!("0 {nx} 0 {ny} 0 0"));
        assert_eq!(parse_f64(image.attribute("Origin").unwrap()), vec![fields.x0, fields.y0, 0.0]);
        assert_eq!(parse_f64(image.attribute("Spacing").unwrap()), vec![fields.dx, fields.dy, 1.0]);
        let cells = image.descendants().find(|n| n.has_tag_name("CellData")).unwrap();
        let bins = fields.mean();
        let scalars: [(&str, BinValue); 7] = [
            ("count", |b| b.count),
            ("density", |b| b.density),
            ("c_s", |b| b.c_s),
            ("c_b", |b| b.c_b),
            ("frac_fluid", |b| b.frac_fluid),
            ("frac_biofilm", |b| b.frac_biofilm),
            ("frac_wall", |b| b.frac_wall),
        ];
        for (name, f) in scalars {
            let values = parse_f64(array(cells, name).1);
            assert_eq!(values, bins.iter().map(f).collect::<Vec<_>>(), "{name}");
        }
        let v = parse_f64(array(cells, "velocity").1);
        let want: Vec<f64> = bins.iter().flat_map(|b| [b.vx, b.vy, 0.0]).collect();
        assert_eq!(v, want, "velocity");
        fields.clear();

        written.push((sim.step, sim.time(), expected));
    }
    assert!(written[1].2.iter().any(|r| r.1 == ParticleKind::Biofilm && r.7 > 0.0), "the state has inoculated biofilm");
    let slots_permuted = sim.particles.id.iter().enumerate().any(|(k, &id)| id as usize != k);
    assert!(slots_permuted, "storage order differs from id order");

    // Time series.
    for (pvd, ext) in [("particles.pvd", "vtu"), ("fields.pvd", "vti")] {
        let entries = pvd_entries(&dir.join(pvd));
        let want: Vec<(f64, String)> =
            written.iter().map(|(s, t, _)| (*t, format!("vtk/{}", formats::vtk_name(*s, ext)))).collect();
        assert_eq!(entries, want, "{pvd}");
        for (_, file) in &entries {
            assert!(dir.join(file).exists(), "{file}");
        }
    }

    // Extended XYZ: one frame per output.
    let frames = read_xyz(&dir.join("particles.xyz"));
    assert_eq!(frames.len(), written.len());
    for ((comment, rows), (step, time, expected)) in frames.iter().zip(&written) {
        assert_eq!(rows, expected, "xyz at step {step}");
        assert_eq!(
            xyz_key(comment, "Properties"),
            "id:I:1:species:S:1:pos:R:3:velo:R:3:c_s:R:1:c_b:R:1:laps_behind:R:1"
        );
        assert_eq!(xyz_key(comment, "Time").parse::<f64>().unwrap(), *time);
        assert_eq!(xyz_key(comment, "Step"), step.to_string());
        assert_eq!(xyz_key(comment, "pbc"), "T F F");
        assert_eq!(
            parse_f64(&xyz_key(comment, "Lattice")),
            vec![sim.domain.length[0], 0.0, 0.0, 0.0, sim.domain.length[1], 0.0, 0.0, 0.0, 1.0]
        );
        assert_eq!(parse_f64(&xyz_key(comment, "Origin")), vec![0.0, sim.domain.origin[1], 0.0]);
    }

    // Writing the last step again replaces its entries instead of adding them.
    let (step, time, _) = &written[1];
    write_outputs(&dir, *step, *time, &sim.particles, &fields, &sim.domain).unwrap();
    assert_eq!(read_xyz(&dir.join("particles.xyz")).len(), 2);
    assert_eq!(pvd_entries(&dir.join("particles.pvd")).len(), 2);

    // No temporary files are left behind.
    for d in [dir.clone(), dir.join("vtk")] {
        for e in std::fs::read_dir(&d).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "{name}");
        }
    }
    // KEEP_FORMATS_DIR=1 keeps the files for inspection (in the temporary directory).
    if std::env::var_os("KEEP_FORMATS_DIR").is_some() {
        return;
    }
    formats::reset_series(&dir).unwrap();
    assert!(!dir.join("particles.xyz").exists() && !dir.join("vtk").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn manifest_records_version_config_hash_seed_threads_and_times() {
    let config = small_config();
    let dir = temp_dir("manifest");
    let start = std::time::SystemTime::now();
    let end = start + std::time::Duration::from_secs(90);
    let written = write_manifest(&dir, &config, start, end).unwrap();
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let read: Manifest = serde_json::from_str(&text).unwrap();
    assert_eq!(read, written);
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "crate_version",
        "git_commit",
        "git_dirty",
        "config_toml",
        "config_hash",
        "seed",
        "threads",
        "start_time",
        "end_time",
        "command_line",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
    assert_eq!(read.crate_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(Config::from_toml(&read.config_toml, "manifest").unwrap(), config);
    assert_eq!(read.config_hash, config_hash(&config));
    assert!(read.config_hash.starts_with("fnv1a64:") && read.config_hash.len() == 8 + 16);
    let mut other = config.clone();
    other.seed += 1;
    assert_ne!(config_hash(&other), read.config_hash);
    assert_eq!(read.seed, config.seed);
    assert_eq!(read.threads, rayon::current_num_threads());
    if let Some(commit) = &read.git_commit {
        assert!(commit.len() >= 40 && commit.chars().all(|c| c.is_ascii_hexdigit()));
    }
    for t in [&read.start_time, &read.end_time] {
        assert_eq!(t.len(), "2024-03-01T12:00:00.000Z".len(), "{t}");
        assert!(t.ends_with('Z') && &t[10..11] == "T", "{t}");
    }
    assert!(read.end_time > read.start_time);
    assert!(!read.command_line.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
