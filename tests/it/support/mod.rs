//! Helpers shared by the modules of the one integration-test binary
//! (`tests/it/main.rs`): where the checkout is, the built `strapcal`
//! binary as an `assert_cmd` command, and reading its JSON output.
//!
//! Paths are the checkout's own (`CARGO_MANIFEST_DIR`); no units here.
//! Helpers that exist in one module only stay in that module.

use assert_cmd::Command;
use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The checkout's root (`CARGO_MANIFEST_DIR`): the shipped data, the
/// procedures and the test fixtures are found from here.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The built `strapcal` binary as a command, in the test's current
/// directory, with no arguments yet.
pub fn strapcal() -> Command {
    Command::cargo_bin("strapcal").unwrap()
}

/// `strapcal --quiet` (no progress on stderr) run in `cwd`.
pub fn strapcal_quiet_in(cwd: &Path) -> Command {
    let mut c = strapcal();
    c.current_dir(cwd).arg("--quiet");
    c
}

/// `strapcal --quiet` run in the checkout's root, so that relative paths
/// such as `data/sim/…` resolve.
pub fn strapcal_quiet() -> Command {
    strapcal_quiet_in(&root())
}

/// `bytes` (a command's stdout) parsed as JSON.
///
/// # Panics
/// When they are not valid JSON.
pub fn json(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice(bytes).expect("valid JSON")
}

/// `s` as an `OsStr`, for argument lists that mix strings and paths.
pub fn os(s: &str) -> &OsStr {
    OsStr::new(s)
}

/// Every file under `p` (a file or a folder) with its bytes, by relative path.
pub fn snapshot(p: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    fn walk(base: &Path, p: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        if p.is_dir() {
            let mut entries: Vec<_> = std::fs::read_dir(p).unwrap().flatten().collect();
            entries.sort_by_key(|e| e.file_name());
            for e in entries {
                walk(base, &e.path(), out);
            }
        } else if p.exists() {
            let rel = p.strip_prefix(base).unwrap_or(p).to_path_buf();
            out.insert(rel, std::fs::read(p).unwrap());
        }
    }
    walk(p, p, &mut out);
    out
}

/// Temporaries left beside `target` (`.NAME.tmp-PID`, `.NAME.old-PID`,
/// the names `io::atomic` gives them).
pub fn temporaries(target: &Path) -> Vec<String> {
    let name = target.file_name().unwrap().to_string_lossy().into_owned();
    let parent = target.parent().unwrap();
    std::fs::read_dir(parent)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|f| {
            f.starts_with(&format!(".{name}.tmp-")) || f.starts_with(&format!(".{name}.old-"))
        })
        .collect()
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants): the
/// fixed-seed pseudo-random moments of the signal and kill tests, the
/// same every run.
pub struct Lcg(pub u64);
impl Lcg {
    /// The next value, uniform in [0, 1) (the top 53 bits).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Whether the PDF tests can run: Chromium at `/usr/bin/chromium` and
/// `pdftotext` on the PATH. Without them the test skips with a notice, or
/// fails under `STRAPCAL_REQUIRE_CHROMIUM=1` (CI).
pub fn pdf_tools() -> bool {
    let ok = Path::new("/usr/bin/chromium").is_file()
        && std::process::Command::new("pdftotext")
            .arg("-v")
            .output()
            .is_ok();
    if !ok {
        if std::env::var("STRAPCAL_REQUIRE_CHROMIUM").as_deref() == Ok("1") {
            panic!("STRAPCAL_REQUIRE_CHROMIUM=1 but /usr/bin/chromium or pdftotext is absent");
        }
        eprintln!("skipping: /usr/bin/chromium or pdftotext not found (set STRAPCAL_REQUIRE_CHROMIUM=1 to fail instead)");
    }
    ok
}
