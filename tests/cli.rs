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
    assert!(out.join("panels").join("000000200.png").exists());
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
