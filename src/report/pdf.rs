//! `report.pdf`: the HTML report printed by headless Chromium
//! (`--print-to-pdf`), with a fresh empty profile in a scratch folder
//! outside the output, every background network service off, no
//! header/footer, in its own process group and under a time limit.
//! strapcal has no PDF writer of its own; without Chromium the PDF is
//! refused with one line saying how to get it.
//!
//! Chromium is trusted as little as possible: its output is checked (a
//! non-empty file starting with `%PDF-` and ending with `%%EOF`, ISO
//! 32000-1:2008 §7.5.2 and §7.5.5), it is killed with its whole process
//! group on a timeout or when strapcal receives SIGINT/SIGTERM/SIGHUP
//! ([`crate::io::atomic::register_child_group`]), and its profile is removed
//! in every case. Time in seconds.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Environment variable naming the Chromium binary to use (overrides the
/// search of [`find_chromium`]).
pub const CHROMIUM_ENV: &str = "STRAPCAL_CHROMIUM";

/// Environment variable overriding [`DEFAULT_TIMEOUT_S`] (seconds, a
/// positive number).
pub const TIMEOUT_ENV: &str = "STRAPCAL_CHROMIUM_TIMEOUT_S";

/// How long Chromium may take to print the report before it is killed: the
/// Kyiv report prints in ≈ 3 s (docs/report.md), so 120 s is far beyond a
/// healthy run on a loaded machine.
pub const DEFAULT_TIMEOUT_S: f64 = 120.0;

/// Environment variable that keeps Chromium's sandbox off even when
/// strapcal does not run as root (`1`): for containers without user
/// namespaces, where the sandbox cannot start.
pub const NO_SANDBOX_ENV: &str = "STRAPCAL_CHROMIUM_NO_SANDBOX";

/// Refuse a `--pdf` run up front, before any work, when no Chromium is
/// found ([`find_chromium`]): an I/O failure (exit 1) naming the fix.
///
/// # Errors
/// No Chromium binary.
pub fn require_chromium() -> crate::error::Result<()> {
    match find_chromium() {
        Some(_) => Ok(()),
        None => Err(crate::error::Error::io(
            "chromium",
            std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "not found: install chromium (apt-get install -y chromium) or omit --pdf",
            ),
        )),
    }
}

/// The Chromium binary: `$STRAPCAL_CHROMIUM` when set, else
/// `/usr/bin/chromium`, else `chromium` (or `chromium-browser`) on `PATH`.
pub fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(CHROMIUM_ENV).filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let fixed = Path::new("/usr/bin/chromium");
    if fixed.is_file() {
        return Some(fixed.to_path_buf());
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser"] {
            let c = dir.join(name);
            if c.is_file() {
                return Some(c);
            }
        }
    }
    None
}

/// The flags that keep headless Chromium off the network and out of the
/// user's environment (docs/report.md explains each): no background
/// networking (variations, safe-browsing lists, …), no component or
/// extension updates, no sync, no first-run or default apps, no domain
/// reliability or crash reports, no DNS prefetching, no field trials, no
/// translation, no breakpad — and, since Debian's Chromium still asked
/// for `accounts.google.com` and `update.googleapis.com` with all of
/// those, a host resolver that resolves nothing (the report is a
/// `file://` page and loads nothing from elsewhere).
pub const QUIET_FLAGS: &[&str] = &[
    "--headless",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-domain-reliability",
    "--disable-breakpad",
    "--disable-crash-reporter",
    "--disable-client-side-phishing-detection",
    "--disable-component-extensions-with-background-pages",
    "--disable-features=Translate,OptimizationHints,MediaRouter,NetworkTimeServiceQuerying,CertificateTransparencyComponentUpdater,AutofillServerCommunication,InterestFeedContentSuggestions,DialMediaRouteProvider",
    "--dns-prefetch-disable",
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--metrics-recording-only",
    "--no-pings",
    "--no-service-autorun",
    "--password-store=basic",
    "--use-mock-keychain",
];

/// Whether the sandbox is switched off (`--no-sandbox`): when strapcal
/// runs as root (Chromium refuses to start its sandbox as root) or when
/// [`NO_SANDBOX_ENV`] is `1`. Otherwise the sandbox stays on.
pub fn sandbox_off() -> bool {
    #[cfg(unix)]
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    #[cfg(not(unix))]
    let root = false;
    root || std::env::var(NO_SANDBOX_ENV).is_ok_and(|v| v == "1")
}

/// The headless flags used for every rendering (PDF, screenshot, DOM):
/// [`QUIET_FLAGS`], `--no-sandbox` when [`sandbox_off`], and the profile.
pub fn headless_command(chromium: &Path, profile: &Path) -> Command {
    let mut c = Command::new(chromium);
    c.args(QUIET_FLAGS);
    if sandbox_off() {
        c.arg("--no-sandbox");
    }
    c.arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// A `file://` URL for an absolute path (percent-encoding what a URL path
/// may not hold).
pub fn file_url(path: &Path) -> String {
    let mut s = String::from("file://");
    for b in path.to_string_lossy().bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => {
                s.push(b as char)
            }
            _ => s.push_str(&format!("%{b:02X}")),
        }
    }
    s
}

/// The time limit: [`TIMEOUT_ENV`] when set, else [`DEFAULT_TIMEOUT_S`].
///
/// # Errors
/// The variable is not a positive finite number of seconds (input error
/// naming the variable).
pub fn timeout() -> Result<Duration> {
    match std::env::var(TIMEOUT_ENV) {
        Err(_) => Ok(Duration::from_secs_f64(DEFAULT_TIMEOUT_S)),
        Ok(v) => match v.trim().parse::<f64>() {
            Ok(s) if s.is_finite() && s > 0.0 && s <= 86_400.0 => Ok(Duration::from_secs_f64(s)),
            _ => Err(Error::input(
                crate::error::Location::field(format!("${TIMEOUT_ENV}")),
                format!("'{v}' must be a number of seconds in (0, 86400]"),
            )),
        },
    }
}

/// Check that `bytes` look like a complete PDF file: non-empty, the header
/// `%PDF-` first (ISO 32000-1 §7.5.2) and the end-of-file marker `%%EOF`
/// among the last 1024 bytes, followed only by white space (§7.5.5).
///
/// # Errors
/// A description of what is wrong.
pub fn check_pdf(bytes: &[u8]) -> std::result::Result<(), String> {
    if bytes.is_empty() {
        return Err("Chromium wrote an empty file".into());
    }
    if !bytes.starts_with(b"%PDF-") {
        return Err("Chromium's output does not start with %PDF-".into());
    }
    let end = bytes
        .iter()
        .rposition(|b| !b.is_ascii_whitespace())
        .map_or(0, |i| i + 1);
    let tail = &bytes[..end];
    if !tail.ends_with(b"%%EOF") {
        return Err(format!(
            "Chromium's output ({} bytes) does not end with %%EOF: it is truncated (a full disk?)",
            bytes.len()
        ));
    }
    Ok(())
}

fn failed(chromium: &Path, why: String) -> Error {
    Error::io(chromium, std::io::Error::other(why))
}

/// Print `html` (a file) to `pdf` with headless Chromium. A relative `pdf`
/// is taken beside `html`. The profile is a scratch folder under the
/// system's temporary folder, removed afterwards; Chromium runs in its own
/// process group, killed after [`timeout`] or on a signal to strapcal.
///
/// # Errors
/// Chromium missing (an I/O error saying how to install it; exit code 1),
/// failing, timing out, or producing anything but a complete PDF (I/O,
/// exit code 1; the bad file is removed); a bad [`TIMEOUT_ENV`].
pub fn print_to_pdf(html: &Path, pdf: &Path) -> Result<()> {
    let limit = timeout()?;
    let chromium = find_chromium().ok_or_else(|| {
        Error::io(
            "chromium",
            std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "a PDF needs headless Chromium: install chromium (apt-get install -y chromium) or do without the PDF",
            ),
        )
    })?;
    let html = std::fs::canonicalize(html).map_err(|e| Error::io(html, e))?;
    let pdf = match pdf.file_name() {
        Some(n) if pdf.is_relative() => html.with_file_name(n),
        _ => pdf.to_path_buf(),
    };
    let pdf = pdf.as_path();
    let profile = crate::io::atomic::ScratchDir::new("chromium")?;
    let stderr_file = profile.path().join("stderr.txt");
    let stderr = std::fs::File::create(&stderr_file).map_err(|e| Error::io(&stderr_file, e))?;
    let mut cmd = headless_command(&chromium, &profile.path().join("profile"));
    cmd.arg(format!("--print-to-pdf={}", pdf.display()))
        .arg("--no-pdf-header-footer")
        .arg(file_url(&html))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        cmd.process_group(0);
    }
    let mut child = cmd.spawn().map_err(|e| Error::io(&chromium, e))?;
    let pgid = child.id();
    crate::io::atomic::register_child_group(pgid);
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Ok(s),
            Ok(None) if start.elapsed() >= limit => break Err(None),
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => break Err(Some(e)),
        }
    };
    // The browser's helpers (renderer, GPU, zygote) share its group: none
    // outlives the run.
    crate::io::atomic::kill_group(pgid);
    if status.is_err() {
        let _ = child.kill();
        let _ = child.wait();
    }
    crate::io::atomic::unregister_child_group(pgid);
    let last_line = || {
        std::fs::read_to_string(&stderr_file)
            .unwrap_or_default()
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .map(|l| l.chars().take(200).collect::<String>())
            .unwrap_or_default()
    };
    let bad = |why: String| {
        let _ = std::fs::remove_file(pdf);
        failed(&chromium, why)
    };
    let status = match status {
        Ok(s) => s,
        Err(None) => {
            return Err(bad(format!(
                "printing to PDF did not finish in {} s and was stopped (set {TIMEOUT_ENV} to allow more)",
                limit.as_secs_f64()
            )))
        }
        Err(Some(e)) => return Err(bad(format!("waiting for Chromium failed: {e}"))),
    };
    if !status.success() {
        return Err(bad(format!(
            "printing to PDF failed ({status}): {}",
            last_line()
        )));
    }
    let bytes = match std::fs::read(pdf) {
        Ok(b) => b,
        Err(e) => {
            return Err(bad(format!(
                "printing to PDF wrote no readable file ({e}): {}",
                last_line()
            )))
        }
    };
    check_pdf(&bytes).map_err(|why| bad(format!("printing to PDF failed: {why}")))
}
