//! The size of a simulated dataset before it is written: an estimate of
//! its bytes from its sample rows, against the limit a simulation may
//! write without being told to, and against the free space of the file
//! system it goes to (a `--dwell-s 1e7 --rate-hz 100` session would have
//! written hundreds of GB).
//!
//! Units: bytes; rows are sample rows of the dataset's log files.

use std::path::{Path, PathBuf};

/// Largest estimated session written without explicit permission, bytes.
pub const MAX_SESSION_BYTES: u64 = 8 << 30;

/// Estimated bytes per sample row: a row of seven numbers is 104 bytes as
/// text; gzip reaches 12 (an RLG's quantised noise) to about 45 (MEMS
/// noise), so 50 bounds it.
pub fn bytes_per_row(gzip: bool) -> u64 {
    if gzip {
        50
    } else {
        110
    }
}

/// Why a session cannot be written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SpaceProblem {
    /// Its estimate `bytes` exceeds [`MAX_SESSION_BYTES`] and large
    /// sessions were not allowed.
    AboveLimit {
        /// Estimated size, bytes.
        bytes: u64,
    },
    /// Its estimate `bytes` exceeds the `free` bytes of the file system
    /// holding `dir` (the output's nearest existing ancestor).
    NotEnoughSpace {
        /// The folder whose file system was asked.
        dir: PathBuf,
        /// Estimated size, bytes.
        bytes: u64,
        /// Free bytes there.
        free: u64,
    },
}

/// Check a session of `rows` sample rows written to `out` (gzip or not):
/// `None` when it may be written; the limit applies unless `allow_large`,
/// the free space always (where the platform tells it).
pub fn check_space(rows: u64, gzip: bool, out: &Path, allow_large: bool) -> Option<SpaceProblem> {
    let bytes = rows.saturating_mul(bytes_per_row(gzip));
    if bytes > MAX_SESSION_BYTES && !allow_large {
        return Some(SpaceProblem::AboveLimit { bytes });
    }
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let existing = parent
        .ancestors()
        .find(|p| p.exists())
        .unwrap_or(Path::new("."));
    match free_bytes(existing) {
        Some(free) if bytes > free => Some(SpaceProblem::NotEnoughSpace {
            dir: existing.to_path_buf(),
            bytes,
            free,
        }),
        _ => None,
    }
}

/// Free bytes on the file system holding `p` (`None` where unknown).
pub fn free_bytes(p: &Path) -> Option<u64> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
        // SAFETY: a valid NUL-terminated path and a zeroed out-struct.
        let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
            return None;
        }
        Some((s.f_bavail as u64).saturating_mul(s.f_frsize as u64))
    }
    #[cfg(not(unix))]
    {
        let _ = p;
        None
    }
}
