//! Provenance of a run: `DIR/manifest.json` records what produced the run directory.
//!
//! Fields: `crate_version`, `git_commit` (the `HEAD` of the source checkout the binary was built
//! from, read at run time with `git rev-parse HEAD`; `null` where git or the checkout is missing),
//! `git_dirty` (whether that checkout had uncommitted changes; `null` likewise), `config_toml` (the
//! resolved configuration, [`Config::to_toml`]), `config_hash` (`fnv1a64:<16 hex digits>` of that
//! text: a stable identity of the configuration, not a security hash), `seed`, `threads` (rayon's
//! worker count), `start_time` and `end_time` (RFC 3339, UTC), `command_line`, and, once panels
//! are rendered, `panels` (each panel's time, step and files, [`PanelRecord`]).

use crate::config::Config;
use crate::io::output::write_atomic;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{SystemTime, UNIX_EPOCH};

/// The contents of `manifest.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Manifest {
    /// Version of this crate.
    pub crate_version: String,
    /// `git rev-parse HEAD` of the source checkout, where available.
    pub git_commit: Option<String>,
    /// Whether the source checkout had uncommitted changes, where available.
    pub git_dirty: Option<bool>,
    /// The resolved configuration as TOML.
    pub config_toml: String,
    /// `fnv1a64:` and the FNV-1a 64-bit hash of `config_toml` in hex (identity, not security).
    pub config_hash: String,
    /// The run's seed.
    pub seed: u64,
    /// Rayon worker threads.
    pub threads: usize,
    /// When the run started, RFC 3339 UTC.
    pub start_time: String,
    /// When the run ended (or the manifest was written), RFC 3339 UTC.
    pub end_time: String,
    /// The command line, `std::env::args` (lossy for non-UTF-8 arguments).
    pub command_line: Vec<String>,
}

/// FNV-1a 64-bit hash of `bytes`: stable across platforms and versions, for identity only (it is
/// not collision-resistant against an adversary).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The configuration hash written to the manifest: `fnv1a64:` and 16 hex digits of
/// [`fnv1a64`] over `config.to_toml()`.
pub fn config_hash(config: &Config) -> String {
    format!("fnv1a64:{:016x}", fnv1a64(config.to_toml().as_bytes()))
}

/// `time` as RFC 3339 in UTC with millisecond precision, e.g. `2024-03-01T12:00:00.000Z`. Times
/// before 1970 are written as the epoch.
pub fn rfc3339_utc(time: SystemTime) -> String {
    let d = time.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60,
        d.subsec_millis()
    )
}

/// Output of `git <args>` in the crate's source directory, trimmed; `None` where git is missing,
/// fails, or the directory is not a checkout.
fn git(args: &[&str]) -> Option<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !dir.is_dir() {
        return None;
    }
    let out =
        Command::new("git").args(args).current_dir(dir).stdin(Stdio::null()).stderr(Stdio::null()).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

impl Manifest {
    /// The manifest of a run of `config` that started at `start` and ended at `end`.
    pub fn new(config: &Config, start: SystemTime, end: SystemTime) -> Manifest {
        let commit = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
        let dirty = commit
            .as_ref()
            .and_then(|_| git(&["status", "--porcelain", "--untracked-files=no"]))
            .map(|s| !s.is_empty());
        let toml = config.to_toml();
        Manifest {
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: commit,
            git_dirty: dirty,
            config_hash: format!("fnv1a64:{:016x}", fnv1a64(toml.as_bytes())),
            config_toml: toml,
            seed: config.seed,
            threads: rayon::current_num_threads(),
            start_time: rfc3339_utc(start),
            end_time: rfc3339_utc(end),
            command_line: std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect(),
        }
    }

    /// The manifest as pretty-printed JSON with a trailing newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a Manifest always serialises");
        s.push('\n');
        s
    }
}

/// Writes `dir/manifest.json` atomically for a run of `config` between `start` and `end` (call it
/// at the start with `end = start` and again at the end, or once at the end); returns what was
/// written.
pub fn write_manifest(dir: &Path, config: &Config, start: SystemTime, end: SystemTime) -> std::io::Result<Manifest> {
    let manifest = Manifest::new(config, start, end);
    write_atomic(&dir.join("manifest.json"), manifest.to_json().as_bytes())?;
    Ok(manifest)
}

/// One rendered panel as `manifest.json` lists it under `panels`.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct PanelRecord {
    /// Time from inoculation [time].
    pub time: f64,
    /// The output step it shows (the name of its `fields/` and `particles/` files).
    pub step: u64,
    /// The Figs. 2-4 style picture, relative to the run directory.
    pub panel: String,
    /// The Fig. 5 style picture, relative to the run directory.
    pub biomass: String,
}

/// Adds `panels` to the `panels` list of `dir/manifest.json` (a record of the same step is
/// replaced; the list stays ordered by step), creating the file with only that list where there
/// is none; written atomically.
pub fn record_panels(dir: &Path, panels: &[PanelRecord]) -> std::io::Result<()> {
    let path = dir.join("manifest.json");
    let mut manifest = match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str::<serde_json::Value>(&text).map_err(|e| {
            std::io::Error::new(std::io::ErrorKind::InvalidData, format!("reading {}: {e}", path.display()))
        })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => serde_json::json!({}),
        Err(e) => return Err(crate::io::output::named(e, "reading", &path)),
    };
    let object = manifest.as_object_mut().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidData, format!("reading {}: not a JSON object", path.display()))
    })?;
    let mut list: Vec<serde_json::Value> = match object.remove("panels") {
        Some(serde_json::Value::Array(items)) => items,
        _ => Vec::new(),
    };
    for p in panels {
        list.retain(|item| item.get("step").and_then(|s| s.as_u64()) != Some(p.step));
        list.push(serde_json::to_value(p).expect("a panel record serialises"));
    }
    list.sort_by_key(|item| item.get("step").and_then(|s| s.as_u64()).unwrap_or(0));
    object.insert("panels".into(), serde_json::Value::Array(list));
    let mut text = serde_json::to_string_pretty(&manifest).expect("JSON serialises");
    text.push('\n');
    write_atomic(&path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn fnv1a64_matches_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn rfc3339_of_known_instants() {
        let at = |s: u64, ms: u64| rfc3339_utc(UNIX_EPOCH + Duration::from_secs(s) + Duration::from_millis(ms));
        assert_eq!(at(0, 0), "1970-01-01T00:00:00.000Z");
        assert_eq!(at(951_782_400, 0), "2000-02-29T00:00:00.000Z");
        assert_eq!(at(1_709_294_400, 250), "2024-03-01T12:00:00.250Z");
        assert_eq!(at(4_102_444_799, 999), "2099-12-31T23:59:59.999Z");
    }
}
