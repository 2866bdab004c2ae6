//! Helpers shared by the modules of the one integration-test binary
//! (`tests/it/main.rs`): where the checkout is, the built `strapcal`
//! binary as an `assert_cmd` command, and reading its JSON output.
//!
//! Paths are the checkout's own (`CARGO_MANIFEST_DIR`); no units here.
//! Helpers that exist in one module only stay in that module.

use assert_cmd::Command;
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
