//! Config hygiene: every malformed configuration in `tests/config_corpus/` is refused by
//! `biofilm-dpd run FILE --out DIR` with a non-zero exit, exactly one line on stderr that contains
//! the expected key or reason, no panic, and no output directory.
//!
//! The expected substring is the file's first line, `# expect: <substring>`; files that cannot
//! carry a comment (binary garbage, invalid UTF-8) have a sidecar `FILE.expect` holding it. The
//! file's own path is blanked out of stderr before the check, so a file name that happens to
//! contain the key does not make the check pass. The memory check assumes 24 GiB, whatever this
//! machine has.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a refusal may take; a config wrongly accepted starts a run and is killed after this.
const TIMEOUT: Duration = Duration::from_secs(30);

fn corpus() -> Vec<(PathBuf, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/config_corpus");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_none_or(|e| e != "expect"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let sidecar = PathBuf::from(format!("{}.expect", path.display()));
            let expect = if sidecar.exists() {
                std::fs::read_to_string(&sidecar).unwrap().trim().to_string()
            } else {
                let bytes = std::fs::read(&path).unwrap();
                let text = String::from_utf8_lossy(&bytes);
                let first = text.lines().next().unwrap_or("");
                first
                    .strip_prefix("# expect: ")
                    .unwrap_or_else(|| panic!("{} lacks `# expect: ` and a sidecar", path.display()))
                    .trim()
                    .to_string()
            };
            assert!(!expect.is_empty(), "{}: empty expectation", path.display());
            (path, expect)
        })
        .collect()
}

/// Runs the binary on `config`, killing it after [`TIMEOUT`]; returns (exit code, stderr).
fn run(config: &Path, out: &Path) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_biofilm-dpd"))
        .env(biofilm_dpd::config::memory::MEMORY_VAR, "24")
        .arg("run")
        .arg(config)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > TIMEOUT {
            child.kill().unwrap();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let output = child.wait_with_output().unwrap();
    (output.status.code(), String::from_utf8_lossy(&output.stderr).into_owned())
}

#[test]
fn corpus_has_at_least_fifty_configs() {
    assert!(corpus().len() >= 50, "{} configs", corpus().len());
}

#[test]
fn every_malformed_config_is_refused_with_one_line_naming_the_key() {
    let base = std::env::temp_dir().join(format!("biofilm-dpd-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let mut failures = Vec::new();
    for (path, expect) in corpus() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let out = base.join(&name);
        let (code, stderr) = run(&path, &out);
        let blanked = stderr.replace(&path.display().to_string(), "<file>");
        let lines: Vec<&str> = stderr.lines().collect();
        let mut why = Vec::new();
        match code {
            Some(0) => why.push("exit status 0".to_string()),
            None => why.push("killed (timeout or signal)".to_string()),
            Some(_) => {}
        }
        if lines.len() != 1 {
            why.push(format!("{} lines on stderr", lines.len()));
        }
        if !blanked.contains(&expect) {
            why.push(format!("stderr lacks {expect:?}"));
        }
        if stderr.contains("panicked") {
            why.push("panicked".into());
        }
        if out.exists() {
            why.push("left an output directory".into());
        }
        if !why.is_empty() {
            let first = stderr.lines().next().unwrap_or("").to_string();
            failures.push(format!("{name}: {} | {first}", why.join(", ")));
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    assert!(failures.is_empty(), "{} of the corpus failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn an_empty_file_is_a_valid_config() {
    use biofilm_dpd::config::Config;
    assert_eq!(Config::from_toml("", "empty").unwrap(), Config::default());
}
