//! The format rules every text input follows, line by line: the
//! byte-order mark, comment and blank lines, the line-length limit, the
//! delimiter and the cell rules (padding, quotes). Bytes in, cells out; no
//! numbers and no units here.

use super::MAX_LINE_BYTES;
use crate::error::{Error, Location, Result};
use std::path::Path;

/// The UTF-8 byte-order mark.
pub(super) const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Field separator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delimiter {
    /// `,`
    Comma,
    /// `;`
    Semicolon,
    /// tab
    Tab,
    /// `|`
    Pipe,
    /// Runs of spaces and tabs (leading and trailing ones ignored).
    Whitespace,
}

impl Delimiter {
    /// The delimiter byte (`None` for [`Delimiter::Whitespace`]).
    pub fn byte(self) -> Option<u8> {
        match self {
            Delimiter::Comma => Some(b','),
            Delimiter::Semicolon => Some(b';'),
            Delimiter::Tab => Some(b'\t'),
            Delimiter::Pipe => Some(b'|'),
            Delimiter::Whitespace => None,
        }
    }

    /// Guess the delimiter from a (header or data) line: a comma if there
    /// is one, else a semicolon, else a tab when the line has tabs and no
    /// spaces, else whitespace.
    pub fn detect(line: &[u8]) -> Delimiter {
        if line.contains(&b',') {
            Delimiter::Comma
        } else if line.contains(&b';') {
            Delimiter::Semicolon
        } else if line.contains(&b'\t') && !line.trim_ascii().contains(&b' ') {
            Delimiter::Tab
        } else {
            Delimiter::Whitespace
        }
    }

    /// Parse a delimiter's name: `,`, `;`, `|`, `tab` (or `\t`),
    /// `whitespace` (or `space`, ` `).
    ///
    /// # Errors
    /// An unknown name, with the accepted ones.
    pub fn from_name(name: &str) -> std::result::Result<Delimiter, String> {
        match name {
            "," => Ok(Delimiter::Comma),
            ";" => Ok(Delimiter::Semicolon),
            "|" => Ok(Delimiter::Pipe),
            "tab" | "\t" | "\\t" => Ok(Delimiter::Tab),
            "whitespace" | "space" | " " => Ok(Delimiter::Whitespace),
            other => Err(format!(
                "unknown delimiter '{other}': expected ',', ';', '|', 'tab' or 'whitespace'"
            )),
        }
    }

    #[inline(always)]
    pub(super) fn is(self, b: u8) -> bool {
        match self {
            Delimiter::Whitespace => b == b' ' || b == b'\t',
            d => d.byte() == Some(b),
        }
    }

    /// Padding around a cell: spaces, and tabs unless tab delimits.
    #[inline(always)]
    pub(super) fn is_pad(self, b: u8) -> bool {
        b == b' ' || (b == b'\t' && self != Delimiter::Tab)
    }
}

/// Whether a line (with or without its line end) is skipped: blank, or a
/// comment starting with `#`, `%` or `//` after optional spaces and tabs.
pub fn is_comment(line: &[u8]) -> bool {
    line_is_skipped(line, 0)
}

/// [`is_comment`] for the line starting at `pos` of a block.
#[inline]
pub(super) fn line_is_skipped(b: &[u8], mut pos: usize) -> bool {
    while pos < b.len() && (b[pos] == b' ' || b[pos] == b'\t') {
        pos += 1;
    }
    if pos >= b.len() {
        return true;
    }
    match b[pos] {
        b'#' | b'%' | b'\n' | b'\r' => true,
        b'/' => b.get(pos + 1) == Some(&b'/'),
        _ => false,
    }
}

/// A line without its line end (`\n`, `\r\n`).
pub(super) fn strip_line_end(mut l: &[u8]) -> &[u8] {
    if let [rest @ .., b'\n'] = l {
        l = rest;
    }
    while let [rest @ .., b'\r'] = l {
        l = rest;
    }
    l
}

/// Split one line (without its line end) into cells by the format rules:
/// padding removed, quoted cells unquoted.
///
/// # Errors
/// `(1-based column, message)` for an unterminated quote or text after a
/// closing quote.
pub fn split_cells(line: &str, d: Delimiter) -> std::result::Result<Vec<String>, (u64, String)> {
    let b = line.as_bytes();
    let n = b.len();
    let mut cells = Vec::new();
    let mut pos = 0usize;
    let skip_pad = |pos: &mut usize| {
        while *pos < n && d.is_pad(b[*pos]) {
            *pos += 1;
        }
    };
    skip_pad(&mut pos);
    if pos >= n {
        return Ok(cells);
    }
    loop {
        skip_pad(&mut pos);
        let column = cells.len() as u64 + 1;
        if pos < n && b[pos] == b'"' {
            let mut text = String::new();
            pos += 1;
            loop {
                let Some(q) = line[pos..].find('"').map(|q| pos + q) else {
                    return Err((
                        column,
                        "unterminated quote: expected a closing '\"' on the same line".into(),
                    ));
                };
                text.push_str(&line[pos..q]);
                if b.get(q + 1) == Some(&b'"') {
                    text.push('"');
                    pos = q + 2;
                } else {
                    pos = q + 1;
                    break;
                }
            }
            skip_pad(&mut pos);
            if pos < n && !d.is(b[pos]) {
                return Err((
                    column,
                    "text after a closing quote: expected a delimiter".into(),
                ));
            }
            cells.push(text);
        } else {
            let start = pos;
            while pos < n && !d.is(b[pos]) {
                pos += 1;
            }
            let mut end = pos;
            while end > start && d.is_pad(b[end - 1]) {
                end -= 1;
            }
            cells.push(line[start..end].to_string());
        }
        if pos >= n {
            break;
        }
        // At a delimiter.
        if d == Delimiter::Whitespace {
            skip_pad(&mut pos);
            if pos >= n {
                break;
            }
        } else {
            pos += 1;
            if pos >= n {
                // Trailing delimiter: one more, empty, cell.
                cells.push(String::new());
                break;
            }
        }
    }
    Ok(cells)
}

pub(super) fn too_long(path: &Path, line: u64) -> Error {
    Error::input(Location::file(path).line(line), too_long_message())
}

pub(super) fn too_long_message() -> String {
    format!(
        "line longer than {} MiB: expected a text file with one row per line",
        MAX_LINE_BYTES >> 20
    )
}

/// Every line of a (small, in-memory) text that is not a comment, split
/// into cells by the format rules: `(1-based line, cells)`. A byte-order
/// mark at the start is ignored.
///
/// # Errors
/// A quoting error or a line longer than [`MAX_LINE_BYTES`], at
/// `origin:line:column`.
pub fn records(text: &str, delimiter: Delimiter, origin: &Path) -> Result<Vec<(u64, Vec<String>)>> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    for (i, line) in text.split_inclusive('\n').enumerate() {
        let n = i as u64 + 1;
        let line = line.strip_suffix('\n').unwrap_or(line);
        let line = line.trim_end_matches('\r');
        if line.len() > MAX_LINE_BYTES {
            return Err(too_long(origin, n));
        }
        if is_comment(line.as_bytes()) {
            continue;
        }
        let cells = split_cells(line, delimiter)
            .map_err(|(c, m)| Error::input(Location::file(origin).at(n, c), m))?;
        out.push((n, cells));
    }
    Ok(out)
}
