//! Typed errors of the library.
//!
//! Every error that comes from user input carries *where* it happened
//! ([`Location`]: file, line, column, field) and *what was expected*, so the
//! binary can print one line and exit with code 2. Errors never carry NaN
//! values or partial results.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in the user's input an error was found. All parts are optional:
/// a command-line argument has only a `field` (the flag name), a CSV cell
/// has all four.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Location {
    /// File the input came from.
    pub file: Option<PathBuf>,
    /// 1-based line number.
    pub line: Option<u64>,
    /// 1-based column (field index for CSV, character column for TOML).
    pub column: Option<u64>,
    /// Name of the field or column (in a file), of a caller-supplied
    /// option when [`is_argument`](Self::is_argument), or of the
    /// command-line flag once the CLI has mapped the option to it.
    pub field: Option<String>,
    /// `field` names a caller-supplied option (an options-struct field such
    /// as `rate_hz`, see [`Location::argument`]). The library names
    /// options, never flags; the CLI maps each to its flag (`--rate-hz`)
    /// before printing.
    pub is_argument: bool,
}

impl Location {
    /// A location that is only a named field or argument (e.g. `--gyro`).
    pub fn field(name: impl Into<String>) -> Self {
        Location {
            field: Some(name.into()),
            ..Default::default()
        }
    }

    /// A caller-supplied option (an options-struct field such as
    /// `rate_hz`, in the library's words). The CLI turns it into its flag.
    pub fn argument(name: impl Into<String>) -> Self {
        Location {
            field: Some(name.into()),
            is_argument: true,
            ..Default::default()
        }
    }

    /// A location in a file.
    pub fn file(path: impl AsRef<Path>) -> Self {
        Location {
            file: Some(path.as_ref().to_path_buf()),
            ..Default::default()
        }
    }

    /// Builder: set the line and column (both 1-based).
    pub fn at(mut self, line: u64, column: u64) -> Self {
        self.line = Some(line);
        self.column = Some(column);
        self
    }

    /// Builder: set the line only.
    pub fn line(mut self, line: u64) -> Self {
        self.line = Some(line);
        self
    }

    /// Builder: set the field name.
    pub fn with_field(mut self, name: impl Into<String>) -> Self {
        self.field = Some(name.into());
        self
    }
}

impl fmt::Display for Location {
    /// `file:line:column: field 'name'`, omitting what is unknown.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut wrote = false;
        if let Some(file) = &self.file {
            write!(f, "{}", file.display())?;
            if let Some(l) = self.line {
                write!(f, ":{l}")?;
                if let Some(c) = self.column {
                    write!(f, ":{c}")?;
                }
            }
            wrote = true;
        } else if let Some(l) = self.line {
            write!(f, "line {l}")?;
            if let Some(c) = self.column {
                write!(f, ", column {c}")?;
            }
            wrote = true;
        }
        if let Some(field) = &self.field {
            if wrote {
                write!(f, ": ")?;
            }
            if self.is_argument {
                write!(f, "option '{field}'")?;
            } else {
                write!(f, "field '{field}'")?;
            }
            wrote = true;
        }
        if !wrote {
            write!(f, "input")?;
        }
        Ok(())
    }
}

/// `text` on one line whatever it holds: control characters (newlines,
/// tabs, ANSI escapes) and the bidirectional-override characters that can
/// disguise a message are written as escapes (`\n`, `\u{1b}`, `\u{202e}`).
/// Every error message passes through here, so user text echoed in an
/// error can neither split nor disguise it.
pub fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        let bidi = matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}');
        if c.is_control() || bidi {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// The most characters of user text (a header line, a cell, a list of
/// names) an error message quotes: a missing-column error once quoted a
/// whole 968 975-byte header.
pub const MAX_ECHO_CHARS: usize = 200;

/// `text` cut to [`MAX_ECHO_CHARS`] characters, saying how much was left
/// out (`… (968775 more characters)`).
pub fn echo(text: &str) -> String {
    let mut it = text.char_indices();
    match it.nth(MAX_ECHO_CHARS) {
        None => text.to_string(),
        Some((cut, _)) => format!(
            "{}… ({} more characters)",
            &text[..cut],
            text[cut..].chars().count()
        ),
    }
}

/// A number echoed in an error message, short whatever its size: `{}`
/// for ordinary magnitudes, `{:e}` with 6 significant digits beyond
/// (1e300 is `1e300`, not 301 digits).
pub fn short_number(v: f64) -> String {
    if v == 0.0 || (v.is_finite() && (1e-4..1e7).contains(&v.abs())) {
        format!("{v}")
    } else {
        let s = format!("{v:.5e}");
        // Trim the mantissa's trailing zeros: 1.00000e300 → 1e300.
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    }
}

/// The library's error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Malformed or inconsistent user input (a value, a unit, a CSV cell, a
    /// manifest key). The CLI exits with code 2.
    #[error("{}", one_line(&format!("{location}: {message}")))]
    Input {
        /// Where the bad input is.
        location: Location,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}", one_line(&format!("{}: {source}", path.display())))]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The data are valid but the requested computation is not possible
    /// (e.g. a fit did not converge, a procedure cannot observe anything).
    /// The message says why; the CLI exits with code 2.
    #[error("{}", one_line(.0))]
    Computation(String),
}

impl Error {
    /// Shorthand for an [`Error::Input`].
    pub fn input(location: Location, message: impl Into<String>) -> Self {
        Error::Input {
            location,
            message: message.into(),
        }
    }

    /// Shorthand for an [`Error::Io`].
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// Exit code the CLI uses for this error: 2 for bad input or an
    /// impossible computation, 1 for I/O failures.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Input { .. } | Error::Computation(_) => 2,
            Error::Io { .. } => 1,
        }
    }
}

impl Error {
    /// Locate an error that came from computing on the data of `path` (a
    /// dataset's manifest): an input error without a file (a step named by
    /// its field, a flag excepted) gets the file; a computation error
    /// ("fit did not converge", "normal matrix singular") is prefixed
    /// with it. Errors that already name a file, flags and I/O errors are
    /// returned unchanged.
    pub fn in_file(self, path: &Path) -> Self {
        match self {
            Error::Input {
                mut location,
                message,
            } if location.file.is_none() && !location.is_argument => {
                location.file = Some(path.to_path_buf());
                Error::Input { location, message }
            }
            Error::Computation(m) => Error::Computation(format!("{}: {m}", path.display())),
            other => other,
        }
    }

    /// Rename the option an input error names (see [`Location::argument`])
    /// with `name`, e.g. to the command-line flag that set it. Other errors
    /// are returned unchanged.
    pub fn map_argument(self, name: impl Fn(&str) -> String) -> Self {
        match self {
            Error::Input {
                mut location,
                message,
            } => {
                if location.is_argument {
                    location.field = location.field.as_deref().map(name);
                    location.is_argument = false;
                }
                Error::Input { location, message }
            }
            e => e,
        }
    }
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;
