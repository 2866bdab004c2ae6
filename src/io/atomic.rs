//! Publishing outputs — the one place that does it: atomic file writes
//! (temporary file in the same directory + rename, nothing left behind on
//! failure), folders staged beside their target and published by one
//! rename ([`StagedDir`]: reports, datasets written by `simulate` and
//! `apply`), and the refusal to overwrite an input of the command.
//! Temporaries are named `.NAME.tmp-PID` / `.NAME.old-PID`; those of killed
//! runs are recovered or removed by the next run on the same target.

use crate::error::{Error, Location, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Write `bytes` to `path` atomically ([`Publication`] of one file; the
/// same checks): a temporary file in the same directory, flushed and
/// renamed over the target. On any error the temporary file is removed and
/// the target is untouched. `option` names the flag that chose the path;
/// an existing file is replaced only with `force` ([`ensure_replaceable`]).
pub fn write_atomic(path: &Path, bytes: &[u8], option: &str, force: bool) -> Result<()> {
    let mut p = Publication::new(force);
    p.add(path, bytes.to_vec(), option);
    p.publish()
}

/// Refuse to write `output` (chosen by the flag `option`) when it is the
/// same file as one of `inputs`, or as any file this run has read
/// ([`crate::io::open::inputs_read`]: canonical paths, symlinks followed),
/// or when it exists and is not a regular file (a symbolic link, a device,
/// a folder: replacing it would replace the link or the node, not write
/// through it).
pub fn ensure_not_input(output: &Path, inputs: &[&Path], option: &str) -> Result<()> {
    let refuse = |why: String| Error::input(Location::argument(option), why);
    if let Ok(m) = std::fs::symlink_metadata(output) {
        let t = m.file_type();
        if !t.is_file() {
            let what = if t.is_symlink() {
                "a symbolic link"
            } else if t.is_dir() {
                "a folder"
            } else {
                "not a regular file (a device, FIFO or socket)"
            };
            return Err(refuse(format!(
                "'{}' exists and is {what}; refusing to replace it: give the path of a regular file",
                output.display()
            )));
        }
    }
    let out = std::fs::canonicalize(output).ok();
    let read = crate::io::open::inputs_read();
    let same_as = |input: &Path| match (&out, std::fs::canonicalize(input).ok()) {
        (Some(a), Some(b)) => *a == b,
        _ => output == input,
    };
    if inputs.iter().any(|i| same_as(i)) || read.iter().any(|i| same_as(i)) {
        return Err(refuse(format!(
            "'{}' is an input of this command; refusing to overwrite it",
            output.display()
        )));
    }
    Ok(())
}

/// Refuse to write `output` (chosen by the flag `option`) when something
/// is already there, unless `force`: replacing an output is always asked
/// for by `--force`, and the refusal names it. Commands call this before
/// their work, so a refusal costs nothing; [`Publication::check`] calls it
/// again.
///
/// # Errors
/// `output` exists and `force` is not set (bad input).
pub fn ensure_replaceable(output: &Path, force: bool, option: &str) -> Result<()> {
    if force || std::fs::symlink_metadata(output).is_err() {
        return Ok(());
    }
    Err(Error::input(
        Location::argument(option),
        format!(
            "'{}' exists; choose another path or pass --force to replace it",
            output.display()
        ),
    ))
}

/// Files published together: every target is checked
/// ([`ensure_not_input`], no two the same), every temporary written and
/// flushed, and only then are the targets replaced, an existing one being
/// kept aside until all are in place. When any step fails the old files
/// are put back and the new ones removed: the command's outputs change
/// all together or not at all (a kill between the renames leaves each
/// path with a complete old or new file, and `.NAME.old-PID` copies that
/// the next run on the same target recovers or removes).
#[derive(Debug, Default)]
pub struct Publication {
    files: Vec<(PathBuf, Vec<u8>, String)>,
    force: bool,
}

impl Publication {
    /// An empty publication; existing targets are replaced only with
    /// `force` ([`ensure_replaceable`]).
    pub fn new(force: bool) -> Publication {
        Publication {
            files: Vec::new(),
            force,
        }
    }

    /// Add an output file chosen by the flag `option`.
    pub fn add(&mut self, path: &Path, bytes: Vec<u8>, option: &str) {
        self.files
            .push((path.to_path_buf(), bytes, option.to_string()));
    }

    /// Check every target without writing anything.
    ///
    /// # Errors
    /// As [`ensure_not_input`] and [`ensure_replaceable`]; two outputs
    /// naming the same file.
    pub fn check(&self) -> Result<()> {
        for (k, (p, _, opt)) in self.files.iter().enumerate() {
            ensure_not_input(p, &[], opt)?;
            ensure_replaceable(p, self.force, opt)?;
            for (q, _, other) in &self.files[..k] {
                let same = match (std::fs::canonicalize(p), std::fs::canonicalize(q)) {
                    (Ok(a), Ok(b)) => a == b,
                    _ => p == q,
                };
                if same {
                    return Err(Error::input(
                        Location::argument(opt),
                        format!(
                            "'{}' is also the output of {other}: give each output its own file",
                            p.display()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Publish every file (see the type's documentation).
    ///
    /// # Errors
    /// As [`Publication::check`]; I/O (exit 1) — a missing folder, a full
    /// disk, a refused rename — with nothing changed.
    pub fn publish(self) -> Result<()> {
        self.check()?;
        for (p, _, _) in &self.files {
            recover_stale(p);
        }
        let mut temps: Vec<PathBuf> = Vec::new();
        let cleanup = |temps: &[PathBuf]| {
            for t in temps {
                let _ = std::fs::remove_file(t);
                unregister_temporary(t);
            }
        };
        for (p, bytes, _) in &self.files {
            let tmp = sibling(p, "tmp");
            // Created and registered in one step: a signal sees every
            // temporary that exists.
            let created = {
                let _cs = critical_section();
                let f = std::fs::File::create(&tmp);
                if f.is_ok() {
                    register_temporary(&tmp);
                }
                f
            };
            let r = created.and_then(|mut f| {
                f.write_all(bytes)?;
                f.sync_all()
            });
            if let Err(e) = r {
                let _ = std::fs::remove_file(&tmp);
                unregister_temporary(&tmp);
                cleanup(&temps);
                return Err(Error::io(p, e));
            }
            temps.push(tmp);
        }
        // Keep a hard link to each old file (several outputs), then rename
        // each new one over its target: every target always holds a
        // complete file. Undo everything on a failure. The whole sequence
        // is one critical section: a signal arriving meanwhile waits for
        // its end (see [`install_signal_cleanup`]).
        let cs = critical_section();
        let mut olds: Vec<(PathBuf, PathBuf)> = Vec::new();
        let mut placed: Vec<PathBuf> = Vec::new();
        let undo = |olds: &[(PathBuf, PathBuf)], placed: &[PathBuf]| {
            for p in placed {
                match olds.iter().find(|(_, q)| q == p) {
                    Some((o, _)) => {
                        let _ = std::fs::rename(o, p);
                    }
                    None => {
                        let _ = std::fs::remove_file(p);
                    }
                }
            }
            for (o, _) in olds {
                let _ = std::fs::remove_file(o);
                unregister_temporary(o);
            }
        };
        for ((p, _, _), tmp) in self.files.iter().zip(&temps) {
            if self.files.len() > 1 && p.exists() {
                let o = sibling(p, "old");
                let _ = std::fs::remove_file(&o);
                if let Err(e) = std::fs::hard_link(p, &o) {
                    undo(&olds, &placed);
                    cleanup(&temps);
                    return Err(Error::io(p, e));
                }
                register_temporary(&o);
                olds.push((o, p.clone()));
            }
            if let Err(e) = std::fs::rename(tmp, p) {
                undo(&olds, &placed);
                cleanup(&temps);
                return Err(Error::io(p, e));
            }
            unregister_temporary(tmp);
            placed.push(p.clone());
        }
        mark_published();
        drop(cs);
        // The old copies are registered temporaries: a signal from here on
        // removes them too.
        for (o, _) in &olds {
            let _ = std::fs::remove_file(o);
            unregister_temporary(o);
        }
        Ok(())
    }
}

/// A folder being filled, published by [`StagedDir::publish`]; removed on
/// drop when not published.
#[derive(Debug)]
pub struct StagedDir {
    dir: PathBuf,
    target: PathBuf,
    published: bool,
}

fn sibling(target: &Path, tag: &str) -> PathBuf {
    let parent = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    parent.join(format!(".{name}.{tag}-{}", std::process::id()))
}

fn is_nonempty_dir(p: &Path) -> bool {
    std::fs::read_dir(p).is_ok_and(|mut d| d.next().is_some())
}

impl StagedDir {
    /// Check that `target` may be (re)placed and create the staging folder.
    ///
    /// # Errors
    /// `target` is a file, a non-empty folder without `force`, or is/holds
    /// one of `inputs` (input error naming the option `out`); the staging
    /// folder cannot be created (I/O).
    pub fn new(target: &Path, inputs: &[&Path], force: bool) -> Result<StagedDir> {
        if std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(Error::input(
                Location::argument("out"),
                format!(
                    "'{}' is a symbolic link; refusing to replace it: give the path of a folder",
                    target.display()
                ),
            ));
        }
        if target.exists() && !target.is_dir() {
            return Err(Error::input(
                Location::argument("out"),
                format!("'{}' exists and is not a folder", target.display()),
            ));
        }
        if let Ok(t) = std::fs::canonicalize(target) {
            let read = crate::io::open::inputs_read();
            let all = inputs
                .iter()
                .map(|p| p.to_path_buf())
                .chain(read.iter().cloned());
            for i in all {
                if let Ok(c) = std::fs::canonicalize(&i) {
                    if c.starts_with(&t) {
                        return Err(Error::input(
                            Location::argument("out"),
                            format!(
                                "'{}' is inside the output directory '{}'; refusing to replace it",
                                i.display(),
                                target.display()
                            ),
                        ));
                    }
                }
            }
        }
        if is_nonempty_dir(target) && !force {
            return Err(Error::input(
                Location::argument("out/force"),
                format!(
                    "'{}' exists and is not empty; choose another folder or pass --force to replace it",
                    target.display()
                ),
            ));
        }
        recover_stale(target);
        if let Some(p) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
        }
        let dir = sibling(target, "tmp");
        let _ = std::fs::remove_dir_all(&dir);
        {
            // Created and registered in one step (see `Publication`).
            let _cs = critical_section();
            std::fs::create_dir(&dir).map_err(|e| Error::io(&dir, e))?;
            register_temporary(&dir);
        }
        Ok(StagedDir {
            dir,
            target: target.to_path_buf(),
            published: false,
        })
    }

    /// The staging folder (write the files here).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Write one file into the staging folder.
    ///
    /// # Errors
    /// I/O.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.dir.join(name);
        if let Some(d) = p.parent() {
            create_below(&self.dir, d)?;
        }
        std::fs::write(&p, bytes).map_err(|e| Error::io(&p, e))
    }

    /// Create the folder `sub` (relative) inside the staging folder, with
    /// its parents inside it — never the staging folder itself, so a
    /// writer cannot bring back a staging folder a signal removed.
    ///
    /// # Errors
    /// I/O (also when the staging folder is gone).
    pub fn create_dir(&self, sub: &str) -> Result<PathBuf> {
        let d = self.dir.join(sub);
        create_below(&self.dir, &d)?;
        Ok(d)
    }

    /// Rename the staging folder to the target (replacing an old one).
    ///
    /// # Errors
    /// I/O; the old folder is restored when the final rename fails.
    pub fn publish(mut self) -> Result<()> {
        let io = |p: &Path, e| Error::io(p, e);
        // The renames are one critical section: a signal arriving meanwhile
        // waits for its end, then finds the old or the new output complete
        // in the target (see [`install_signal_cleanup`]).
        let cs = critical_section();
        // Where the system can, swap the two folders in one step (the
        // target always holds a complete old or new output, even when the
        // process is killed here) and remove the old one from the staging
        // name.
        if is_nonempty_dir(&self.target) && exchange(&self.dir, &self.target) {
            self.published = true;
            mark_published();
            drop(cs);
            // The staging name now holds the old output, still registered:
            // a signal from here on removes it.
            let r = std::fs::remove_dir_all(&self.dir);
            unregister_temporary(&self.dir);
            return match r {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(&self.dir, e)),
                _ => Ok(()),
            };
        }
        let mut old = None;
        if self.target.exists() {
            if is_nonempty_dir(&self.target) {
                let o = sibling(&self.target, "old");
                let _ = std::fs::remove_dir_all(&o);
                std::fs::rename(&self.target, &o).map_err(|e| io(&self.target, e))?;
                register_temporary(&o);
                old = Some(o);
            } else {
                std::fs::remove_dir(&self.target).map_err(|e| io(&self.target, e))?;
            }
        }
        if let Err(e) = std::fs::rename(&self.dir, &self.target) {
            if let Some(o) = &old {
                if std::fs::rename(o, &self.target).is_ok() {
                    unregister_temporary(o);
                }
            }
            return Err(io(&self.target, e));
        }
        self.published = true;
        unregister_temporary(&self.dir);
        mark_published();
        drop(cs);
        if let Some(o) = old {
            let r = std::fs::remove_dir_all(&o);
            unregister_temporary(&o);
            if let Err(e) = r {
                if e.kind() != std::io::ErrorKind::NotFound {
                    return Err(io(&o, e));
                }
            }
        }
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.published {
            let _ = std::fs::remove_dir_all(&self.dir);
            unregister_temporary(&self.dir);
        }
    }
}

/// Swap two existing paths atomically (Linux `renameat2` with
/// `RENAME_EXCHANGE`); `false` where the system or file system cannot.
fn exchange(a: &Path, b: &Path) -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::os::unix::ffi::OsStrExt;
        let (Ok(ca), Ok(cb)) = (
            std::ffi::CString::new(a.as_os_str().as_bytes()),
            std::ffi::CString::new(b.as_os_str().as_bytes()),
        ) else {
            return false;
        };
        // SAFETY: two valid NUL-terminated paths; renameat2 only reads them.
        let r = unsafe {
            libc::renameat2(
                libc::AT_FDCWD,
                ca.as_ptr(),
                libc::AT_FDCWD,
                cb.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        r == 0
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        let _ = (a, b);
        false
    }
}

/// Create `d` and its parents, all inside `root`, without creating `root`
/// itself (it must exist).
fn create_below(root: &Path, d: &Path) -> Result<()> {
    let Ok(rel) = d.strip_prefix(root) else {
        return std::fs::create_dir_all(d).map_err(|e| Error::io(d, e));
    };
    let mut cur = root.to_path_buf();
    for c in rel.components() {
        cur.push(c);
        match std::fs::create_dir(&cur) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && cur.is_dir() => {}
            Err(e) => return Err(Error::io(&cur, e)),
        }
    }
    Ok(())
}

/// A private scratch folder outside every output (under the system's
/// temporary folder, `strapcal-TAG-PID-N`), removed on drop and by a
/// signal ([`install_signal_cleanup`]): where a helper program such as
/// Chromium keeps its profile.
#[derive(Debug)]
pub struct ScratchDir {
    dir: PathBuf,
}

impl ScratchDir {
    /// Create a fresh scratch folder.
    ///
    /// # Errors
    /// I/O.
    pub fn new(tag: &str) -> Result<ScratchDir> {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("strapcal-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let _cs = critical_section();
        std::fs::create_dir(&dir).map_err(|e| Error::io(&dir, e))?;
        register_temporary(&dir);
        Ok(ScratchDir { dir })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        unregister_temporary(&self.dir);
    }
}

/// Temporaries of this process (staging folders, temporary files, old
/// copies kept during a rename sequence, scratch folders) that a SIGINT,
/// SIGTERM or SIGHUP must remove ([`install_signal_cleanup`]).
static TEMPORARIES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Held while a temporary is created and registered and while a rename
/// sequence runs (the critical section of a publication); taken for good
/// by the signal thread before it removes the temporaries, and by
/// [`exit`] before the process ends.
static PUBLISHING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Set when a publication of this run has put its new output in place.
static PUBLISHED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Process groups of helper programs (Chromium) killed with strapcal.
static CHILD_GROUPS: std::sync::Mutex<Vec<i32>> = std::sync::Mutex::new(Vec::new());

fn critical_section() -> std::sync::MutexGuard<'static, ()> {
    PUBLISHING.lock().unwrap_or_else(|e| e.into_inner())
}

fn mark_published() {
    PUBLISHED.store(true, std::sync::atomic::Ordering::SeqCst);
}

fn register_temporary(p: &Path) {
    if let Ok(mut v) = TEMPORARIES.lock() {
        v.push(p.to_path_buf());
    }
}

fn unregister_temporary(p: &Path) {
    if let Ok(mut v) = TEMPORARIES.lock() {
        v.retain(|q| q != p);
    }
}

/// Record a helper program's process group (a child started with
/// `process_group(0)`): a signal to strapcal kills the whole group
/// (SIGKILL) before the temporaries are removed.
pub fn register_child_group(pgid: u32) {
    if let (Ok(mut v), Ok(g)) = (CHILD_GROUPS.lock(), i32::try_from(pgid)) {
        v.push(g);
    }
}

/// Forget a helper program's process group (it has been waited for).
pub fn unregister_child_group(pgid: u32) {
    if let (Ok(mut v), Ok(g)) = (CHILD_GROUPS.lock(), i32::try_from(pgid)) {
        v.retain(|q| *q != g);
    }
}

/// Kill a process group with SIGKILL (a helper program and its children).
pub fn kill_group(pgid: u32) {
    #[cfg(unix)]
    if let Ok(g) = i32::try_from(pgid) {
        if g > 1 {
            // SAFETY: kill(2) with a negative pid signals that group only.
            unsafe {
                libc::kill(-g, libc::SIGKILL);
            }
        }
    }
    #[cfg(not(unix))]
    let _ = pgid;
}

/// Remove every registered temporary (a few attempts: the writing thread
/// may still add a file to a staging folder while it is removed).
fn remove_temporaries() {
    let list = TEMPORARIES.lock().map(|v| v.clone()).unwrap_or_default();
    for p in list {
        for _ in 0..5 {
            let r = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            if r.is_ok() || !p.exists() {
                break;
            }
        }
    }
}

/// End the process with `code` once no publication is in progress: the
/// publication lock is taken for good first, so a signal being handled
/// decides the exit code alone, and one arriving later finds the process
/// gone. Standard output and error are flushed.
pub fn exit(code: u8) -> ! {
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    let guard = critical_section();
    std::mem::forget(guard);
    std::process::exit(i32::from(code))
}

/// Make SIGINT, SIGTERM and SIGHUP end the run cleanly. Call first thing
/// in `main`, before any other thread exists: the signals are blocked in
/// every thread and received by one waiting thread (`sigwait`), where
/// ordinary code may run — no work happens in a signal handler (this is
/// what the `signal-hook` crate's iterator does with a self-pipe and a
/// handler; blocking plus `sigwait` needs neither, so no crate is added).
///
/// On a signal the thread kills the process groups of helper programs
/// ([`register_child_group`]), waits for a rename sequence in progress to
/// finish (a publication is a critical section: it is never cut in the
/// middle, so the target holds the complete old or the complete new
/// output), takes the publication lock for good (no publication starts
/// after it), removes this run's temporaries and exits:
///
/// * with **0** when this run's output had been published before the
///   signal was handled (it is complete; only the summary on standard
///   output may be cut short);
/// * with **128 + the signal number** otherwise (the target holds the old
///   output, or nothing if there was none; nothing of this run is left).
///
/// SIGKILL cannot be caught: its temporaries are recovered or removed by
/// the next run on the same target.
pub fn install_signal_cleanup() {
    #[cfg(unix)]
    // SAFETY: sigset operations on a zeroed, then initialised, set; the
    // mask is changed before other threads exist (the caller's contract).
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, s);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        let waiting = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                let mut sig: libc::c_int = 0;
                if libc::sigwait(&set, &mut sig) == 0 {
                    let groups = CHILD_GROUPS.lock().map(|v| v.clone()).unwrap_or_default();
                    for g in groups {
                        libc::kill(-g, libc::SIGKILL);
                    }
                    let guard = critical_section();
                    std::mem::forget(guard);
                    remove_temporaries();
                    let code = if PUBLISHED.load(std::sync::atomic::Ordering::SeqCst) {
                        0
                    } else {
                        128 + sig
                    };
                    // `_exit`: no exit handlers, no stdout lock another
                    // thread may hold.
                    libc::_exit(code);
                }
            });
        if waiting.is_err() {
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}

/// Temporaries of killed runs beside `target` (`.NAME.tmp-PID`,
/// `.NAME.old-PID` of a process that no longer runs): a stale `old` is
/// renamed back when the target is missing (the run died between its two
/// renames), everything else is removed. Best effort: failures are ignored.
fn recover_stale(target: &Path) {
    let parent = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Some(name) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return;
    };
    for e in entries.flatten() {
        let f = e.file_name().to_string_lossy().into_owned();
        for tag in ["tmp", "old"] {
            let prefix = format!(".{name}.{tag}-");
            let Some(pid) = f.strip_prefix(&prefix).and_then(|p| p.parse::<u32>().ok()) else {
                continue;
            };
            if pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists() {
                continue;
            }
            let p = e.path();
            if tag == "old" && !target.exists() {
                let _ = std::fs::rename(&p, target);
            } else if p.is_dir() {
                let _ = std::fs::remove_dir_all(&p);
            } else {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
}
