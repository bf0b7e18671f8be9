//! The command line: run writes its files; bad input fails with one line and writes nothing.

use std::path::PathBuf;

mod common;
use common::bin;

fn temp_dir(name: &str) -> PathBuf {
    common::temp_dir("cli", name)
}

#[test]
fn run_poiseuille_writes_config_observables_and_fields() {
    let out = temp_dir("run");
    let status = bin()
        .args(["run", "poiseuille", "--out"])
        .arg(&out)
        .args(["--set", "geometry.length=10", "--set", "run.duration=2", "--set", "output.interval=1"])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    assert!(out.join("config.toml").exists());
    let obs = std::fs::read_to_string(out.join("observables.csv")).unwrap();
    assert!(obs.starts_with("step,time,temperature,kinetic_energy,momentum_x,momentum_y"));
    assert_eq!(obs.lines().count(), 1 + 3, "header, t = 0 and two outputs");
    let field = std::fs::read_to_string(out.join("fields").join("000000200.csv")).unwrap();
    assert!(field.starts_with("ix,iy,x,y,count,density,vx,vy,c_s,c_b,frac_fluid,frac_biofilm,frac_wall"));
    assert_eq!(field.lines().count(), 1 + 60 * 30);
    assert!(out.join("panels").join("t0002.png").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_config_fails_with_one_line_and_writes_nothing() {
    let out = temp_dir("bad");
    for set in ["dpd.dt=-1", "dpd.sigma=2", "output.bins=[0, 30]", "nope.key=1", "dpd.density=-4"] {
        let o = bin().args(["run", "poiseuille", "--out"]).arg(&out).args(["--set", set]).output().unwrap();
        assert!(!o.status.success(), "{set} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{set}: {err}");
        let key = set.split('=').next().unwrap();
        assert!(err.contains(key), "{set}: {err}");
        assert!(!out.exists(), "{set}: output written");
    }
    let file = std::env::temp_dir().join(format!("biofilm-dpd-bad-{}.toml", std::process::id()));
    std::fs::write(&file, "[dpd]\ngama = 4.5\n").unwrap();
    let o = bin().arg("run").arg(&file).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("gama"));
    assert!(!out.exists());
    std::fs::remove_file(&file).unwrap();
}

#[test]
fn presets_and_config_print() {
    let o = bin().arg("presets").output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    for name in ["equilibrium", "poiseuille", "fig2", "fig6-fast"] {
        assert!(text.contains(name));
    }
    let o = bin().args(["config", "fig2"]).output().unwrap();
    let toml = String::from_utf8_lossy(&o.stdout);
    assert!(toml.contains("k4 = 2.0") && toml.contains("body_force = 0.02"), "{toml}");
}

/// `--out` naming an existing file is refused with one line naming the path, and the file stays.
#[test]
fn out_naming_a_file_names_the_path() {
    let dir = temp_dir("out-file");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "kept").unwrap();
    let o = bin().args(["run", "poiseuille", "--out"]).arg(&file).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(&file.display().to_string()), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "kept");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every preset, fig7 included, is listed by `presets` and named in the unknown-preset error.
#[test]
fn preset_lists_come_from_the_registry() {
    let listed = String::from_utf8_lossy(&bin().arg("presets").output().unwrap().stdout).to_string();
    let err = String::from_utf8_lossy(&bin().args(["run", "no-such-preset"]).output().unwrap().stderr).to_string();
    for (name, _) in biofilm_dpd::config::presets::PRESETS {
        assert!(listed.lines().any(|l| l.split_whitespace().next() == Some(name)), "{name} not listed");
        assert!(err.contains(name), "{name} not in: {err}");
    }
    assert!(listed.contains("fig7") && err.contains("fig7"));
}

/// The memory the refusal tests assume, so that they do not depend on this machine's.
const MEMORY_GIB: &str = "24";

/// A config whose binned fields alone would take 37 GiB is refused at once, with one line naming
/// `output.bins` and the estimate, and nothing written.
#[test]
fn a_config_that_would_exhaust_memory_is_refused_at_once() {
    let out = temp_dir("memory");
    let start = std::time::Instant::now();
    let o = bin()
        .env(biofilm_dpd::config::memory::MEMORY_VAR, MEMORY_GIB)
        .args(["run", "fig2", "--set", "output.bins=[10000,10000]", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("output.bins = [10000, 10000] need about 37.3 GiB"), "{err}");
    assert!(err.contains("allowed: at most 12.0 GiB, 50% of 24.0 GiB (BIOFILM_DPD_MEMORY_GIB)"), "{err}");
    assert!(start.elapsed().as_secs() < 10, "took {:?}", start.elapsed());
    assert!(!out.exists());
}

/// `run fig2 --set run.duration=2` runs: the panel times past the end are dropped with one
/// warning line, and the last output is rendered instead, named by its time, with its step in
/// the manifest; the biomass panel's colour bar carries ticks and numbers.
#[test]
fn a_shortened_run_drops_late_panel_times_and_names_panels_by_time() {
    let out = temp_dir("short");
    let o = bin()
        .args(["run", "fig2", "--set", "run.equilibration=1", "--set", "run.duration=2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(warnings[0].contains("output.panel_times 40.0, 80.0, 120.0, 160.0 lie past run.duration = 2"), "{err}");
    let panels = out.join("panels");
    assert!(panels.join("t0002.png").exists() && panels.join("t0002-biomass.png").exists());
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let listed = &manifest["panels"];
    assert_eq!(listed.as_array().map(|a| a.len()), Some(1), "{manifest}");
    assert_eq!(listed[0]["step"], 300);
    assert_eq!(listed[0]["time"], 2.0);
    assert_eq!(listed[0]["panel"], "panels/t0002.png");
    assert!(manifest["config_hash"].is_string(), "the run's manifest is kept");
    // The colour bar's strip holds dark ink beside the bar: its ticks and their numbers.
    let decoder =
        png::Decoder::new(std::io::BufReader::new(std::fs::File::open(panels.join("t0002-biomass.png")).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let (w, h) = (info.width as usize, info.height as usize);
    let domain_w = biofilm_dpd::render::biomass_domain_width(w as u32) as usize;
    let strip = w - domain_w;
    let bar_right = domain_w + strip / 6 + (strip / 5).max(4);
    let dark = (0..h)
        .flat_map(|y| (bar_right + 2..w).map(move |x| (x, y)))
        .filter(|&(x, y)| buf[y * info.line_size + 3 * x..][..3].iter().all(|&c| c < 100))
        .count();
    assert!(dark > 100, "{dark} dark pixels right of the colour bar");
    std::fs::remove_dir_all(&out).unwrap();
}

/// Every I/O error names its path: a directory that cannot be created, a run directory without
/// its config, a resume without a checkpoint.
#[test]
fn io_errors_name_their_path() {
    let cases: [(&[&str], &str); 3] = [
        (&["run", "poiseuille", "--out", "/proc/biofilm-dpd-test"], "/proc/biofilm-dpd-test"),
        (&["render", "/nonexistent/run-dir"], "/nonexistent/run-dir/config.toml"),
        (&["run", "--resume", "/nonexistent/run-dir"], "/nonexistent/run-dir"),
    ];
    for (args, path) in cases {
        let o = bin().args(args).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(path), "{args:?}: {err}");
    }
}
