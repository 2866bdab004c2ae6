//! Replays the committed fuzz corpus on the stable toolchain: every file in
//! `fuzz/corpus/<target>/` and `fuzz/artifacts-found/<target>/` goes
//! through the same checks as the libFuzzer target (`fuzz/checks.rs`, one
//! copy for both). A corpus folder that is missing or empty fails the test
//! (nothing is skipped); known, documented findings that still reproduce
//! are counted and printed (see `checks::KNOWN` and docs/reliability.md).

#[path = "../../fuzz/checks.rs"]
mod checks;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .map(|e| e.expect("read a corpus folder entry").path())
            .filter(|p| p.is_file())
            .collect(),
        Err(_) => Vec::new(),
    };
    v.sort();
    v
}

fn replay(target: &str, check: fn(&[u8])) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let corpus = files(&root.join("corpus").join(target));
    assert!(
        !corpus.is_empty(),
        "fuzz/corpus/{target}/ is missing or empty: the replay has nothing to check"
    );
    let found = files(&root.join("artifacts-found").join(target));
    let start = Instant::now();
    struct Cleanup;
    impl Drop for Cleanup {
        fn drop(&mut self) {
            checks::remove_scratch();
        }
    }
    let _cleanup = Cleanup;
    let mut failures = Vec::new();
    for path in corpus.iter().chain(&found) {
        let bytes = std::fs::read(path).expect("read a corpus file");
        let r = std::panic::catch_unwind(|| check(&bytes));
        if let Err(p) = r {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            failures.push(format!("{}: {msg}", path.display()));
        }
    }
    // Straight to stderr, past the test harness's capture: these lines
    // show in every `cargo test` run.
    let mut err = std::io::stderr().lock();
    let _ = writeln!(
        err,
        "fuzz replay {target}: {} corpus file(s), {} found artifact(s), {:.1} s",
        corpus.len(),
        found.len(),
        start.elapsed().as_secs_f64()
    );
    for (id, n) in checks::take_tolerated() {
        let _ = writeln!(
            err,
            "fuzz replay {target}: known finding [{id}] still reproduces ({n} violation(s)); see docs/reliability.md, Findings"
        );
    }
    assert!(
        failures.is_empty(),
        "{target}: {} input(s) fail the checks:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn number() {
    replay("number", checks::number);
}

#[test]
fn manifest() {
    replay("manifest", checks::manifest);
}

#[test]
fn procedure() {
    replay("procedure", checks::procedure);
}

#[test]
fn imu() {
    replay("imu", checks::imu);
}

#[test]
fn calibration() {
    replay("calibration", checks::calibration);
}

#[test]
fn averages_csv() {
    replay("averages_csv", checks::averages_csv);
}

#[test]
fn sample_csv() {
    replay("sample_csv", checks::sample_csv);
}

#[test]
fn gzip() {
    replay("gzip", checks::gzip);
}

#[test]
fn allan_log() {
    replay("allan_log", checks::allan_log);
}

#[test]
fn ros1() {
    replay("ros1", checks::ros1);
}

#[test]
fn ros2_sqlite() {
    replay("ros2_sqlite", checks::ros2_sqlite);
}

#[test]
fn mcap() {
    replay("mcap", checks::mcap);
}

#[test]
fn binary() {
    replay("binary", checks::binary);
}
