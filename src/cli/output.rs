//! Output helpers shared by the commands: the one way a command's result
//! reaches stdout ([`emit`]: its typed document as JSON, or the text
//! rendered from it), progress bars on stderr (hidden when stderr is not a
//! terminal or with `--quiet`), the warnings printed on stderr, and number
//! formatting that never prints NaN.
//!
//! Only this module writes to stdout and stderr (the final error line
//! aside, printed by `main`): every command builds its `Serialize`
//! document, renders its text into a `String` with its own `text`
//! function and hands both to [`emit`]; its warnings go through
//! [`warn_line`] (`tests/it/cli_render.rs` keeps the rule; qualify's text
//! table still prints itself until it becomes the table shared with the
//! report).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use strapcal::io::number_format::fixed;

/// The key order of a command's JSON document.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyOrder {
    /// The fields in the order the document type declares them.
    Declared,
    /// Every object's keys in alphabetical order, at every level: the
    /// commands whose JSON has always been printed sorted (`apply`,
    /// `budget`, `inspect`, `latitude`, `procedure`) keep their bytes.
    Sorted,
}

/// Write a command's result on stdout: with `json`, the document `doc`
/// (pretty-printed, one trailing newline, keys in `order`); otherwise the
/// text `text` renders from it. The only place a command's result is
/// printed; the whole output is written at once, after the computation.
///
/// # Errors
/// A document that cannot be serialized, or a failed write to stdout
/// (a closed pipe ends the process quietly: SIGPIPE has its default
/// action).
pub fn emit<D: serde::Serialize>(
    doc: &D,
    json: bool,
    order: KeyOrder,
    text: impl FnOnce(&D) -> String,
) -> strapcal::error::Result<()> {
    let out = if !json {
        text(doc)
    } else if order == KeyOrder::Sorted {
        strapcal::io::json::to_json_sorted(doc)?
    } else {
        strapcal::io::json::to_json(doc)?
    };
    stdout_bytes(out.as_bytes())
}

/// Write bytes to stdout and flush (the generated completion script and
/// manual page, and [`emit`]'s output).
///
/// # Errors
/// A failed write, naming `<stdout>`.
pub fn stdout_bytes(b: &[u8]) -> strapcal::error::Result<()> {
    use std::io::Write;
    let mut so = std::io::stdout().lock();
    so.write_all(b)
        .and_then(|()| so.flush())
        .map_err(|source| strapcal::error::Error::Io {
            path: "<stdout>".into(),
            source,
        })
}

/// A line on stderr: the warnings and notes of a command (its result goes
/// through [`emit`]).
pub fn warn_line(line: &str) {
    eprintln!("{line}");
}

/// A progress bar on stderr, hidden when stderr is not a terminal or when
/// `quiet` is set.
pub fn progress_bar(len: u64, message: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
    }
    let pb = ProgressBar::new(len);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% {elapsed_precise} eta {eta}")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(message.to_string());
    pb
}

/// A [`progress_bar`] made on the first report, for library calls that
/// report `(done, total)` through a callback (`dataset::load`).
pub struct LazyBar {
    bar: std::sync::OnceLock<ProgressBar>,
    message: &'static str,
    quiet: bool,
}

impl LazyBar {
    /// A bar with this message, not drawn yet.
    pub fn new(message: &'static str, quiet: bool) -> Self {
        LazyBar {
            bar: std::sync::OnceLock::new(),
            message,
            quiet,
        }
    }
    /// Report progress (callable from any thread). The bar may be reused
    /// for several calls with different totals.
    pub fn report(&self, done: u64, total: u64) {
        let pb = self
            .bar
            .get_or_init(|| progress_bar(total, self.message, self.quiet));
        pb.set_length(total);
        pb.set_position(done);
    }
    /// Clear the bar, if it was drawn.
    pub fn finish(&self) {
        if let Some(pb) = self.bar.get() {
            pb.finish_and_clear();
        }
    }
}

/// The command line as typed, the program named `strapcal`, arguments
/// other than plain words single-quoted for a POSIX shell; lossless for
/// non-UTF-8 arguments only as far as `to_string_lossy` (never a panic).
pub fn command_line() -> String {
    let mut parts = vec!["strapcal".to_string()];
    for a in std::env::args_os().skip(1) {
        let a = a.to_string_lossy().into_owned();
        let plain = !a.is_empty()
            && a.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./:,+=@%".contains(c));
        parts.push(if plain {
            a
        } else {
            format!("'{}'", a.replace('\'', "'\\''"))
        });
    }
    parts.join(" ")
}

/// How many of a dataset's warnings are printed in full on stderr (the
/// rest are counted; `strapcal inspect` and `--json` list them all).
pub const WARNINGS_SHOWN: usize = 5;

/// Print the warnings of the dataset at `path` on stderr — the count and
/// the first [`WARNINGS_SHOWN`], each naming its step — and return them
/// all for the command's JSON `warnings`. Under `--strict` the dataset
/// reader has already turned the first one into an error (exit 2).
pub fn dataset_warnings(ds: &strapcal::dataset::Dataset) -> Vec<String> {
    let all = ds.all_warnings();
    if !all.is_empty() {
        warn_line(&format!(
            "warning: {} warning(s) on dataset {}{}",
            all.len(),
            strapcal::error::one_line(&ds.manifest_path.display().to_string()),
            if all.len() > WARNINGS_SHOWN {
                format!(" (first {WARNINGS_SHOWN}; `strapcal inspect` lists them all)")
            } else {
                String::new()
            }
        ));
        for w in all.iter().take(WARNINGS_SHOWN) {
            warn_line(&format!("warning: {}", strapcal::error::one_line(w)));
        }
    }
    all
}

/// The identity check of a command that applies a calibration file to a
/// dataset (`sweep`, `apply`, `report`): a calibration of another IMU is a
/// warning on stderr (returned for the JSON `warnings`), an error (exit
/// 2) under `--strict`, and accepted silently with `--allow-other-imu`.
/// An accelerometer-only calibration applied to a dataset with a gyro is
/// a warning too (its gyro stays uncorrected), an error under `--strict`.
///
/// # Errors
/// Under `strict`, naming `--calibration`.
pub fn other_imu(
    cal: &strapcal::calibrate::file::CalibrationFile,
    ds: &strapcal::dataset::Dataset,
    strict: bool,
    allow: bool,
) -> strapcal::error::Result<Vec<String>> {
    let mut out = Vec::new();
    if let Some(w) = cal.other_imu_warning(&ds.manifest.imu).filter(|_| !allow) {
        if strict {
            return Err(strapcal::error::Error::input(
                strapcal::error::Location::argument("calibration"),
                format!("{w} (an error in strict mode; --allow-other-imu accepts it)"),
            ));
        }
        warn_line(&format!(
            "warning: {} (--allow-other-imu accepts it)",
            strapcal::error::one_line(&w)
        ));
        out.push(w);
    }
    if let Some(w) = cal.absent_triad_warning(ds.gyro_present) {
        if strict {
            return Err(strapcal::error::Error::input(
                strapcal::error::Location::argument("calibration"),
                format!("{w} (an error in strict mode)"),
            ));
        }
        warn_line(&format!("warning: {}", strapcal::error::one_line(&w)));
        out.push(w);
    }
    // Undetermined terms are the calibration's stated limit, not a
    // suspicious result: said once, never an error.
    if let Some(w) = cal.undetermined_warning() {
        warn_line(&format!("note: {}", strapcal::error::one_line(&w)));
        out.push(w);
    }
    Ok(out)
}

/// The warning of [`strapcal::dataset::Dataset::earth_rate_sight_warning`]
/// for a command that computes latitude: printed on stderr and returned,
/// an error (exit 2) under `--strict`.
///
/// # Errors
/// Under `strict`, naming the manifest.
pub fn earth_rate_sight(
    ds: &strapcal::dataset::Dataset,
    strict: bool,
) -> strapcal::error::Result<Vec<String>> {
    let Some(w) = ds.earth_rate_sight_warning() else {
        return Ok(Vec::new());
    };
    if strict {
        return Err(strapcal::error::Error::input(
            strapcal::error::Location::file(&ds.manifest_path),
            format!("{w} (an error in strict mode)"),
        ));
    }
    warn_line(&format!("warning: {}", strapcal::error::one_line(&w)));
    Ok(vec![w])
}

/// The grade a dataset's IMU is declared at: `--grade`, else the manifest's
/// `imu_grade` (already checked when the dataset was read).
pub fn declared_grade(
    ds: &strapcal::dataset::Dataset,
    flag: Option<strapcal::latitude::estimate::Grade>,
) -> Option<strapcal::latitude::estimate::Grade> {
    flag.or_else(|| {
        ds.manifest
            .imu_grade
            .as_deref()
            .and_then(|g| g.parse().ok())
    })
}

/// A byte count in the binary unit that shows its digits: `512 B`,
/// `3.00 KiB`, `1.50 MiB`, `2.25 GiB` (three significant digits from KiB
/// up; the free-space message once said "needs about 0.00 GiB but only
/// 0.00 GiB are free").
pub fn bytes_text(n: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if n < 1024 {
        return format!("{n} B");
    }
    let mut v = n as f64 / 1024.0;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    let digits = if v >= 100.0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{} {}", fixed(v, digits), UNITS[u])
}

/// The creation time: `SOURCE_DATE_EPOCH` when set (reproducible builds'
/// convention), else now.
pub fn created_unix_s() -> strapcal::error::Result<u64> {
    match std::env::var("SOURCE_DATE_EPOCH") {
        Ok(v) => v.trim().parse::<u64>().map_err(|_| {
            strapcal::error::Error::input(
                strapcal::error::Location::field("SOURCE_DATE_EPOCH"),
                format!("'{v}': expected whole seconds since 1970-01-01 UTC"),
            )
        }),
        Err(_) => Ok(std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs())),
    }
}
