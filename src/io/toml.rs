//! TOML inputs (manifests, procedures, IMU files, specifications): one
//! parse with one error rule — the file, the 1-based line and column of the
//! offending span, the key there (`table.key`) when the span lies on a
//! `key = value` line, and the parser's message on **one** line (its
//! first; the excerpt with the caret is dropped). A byte-order mark is
//! skipped.

use crate::error::{Error, Location, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// 1-based line and column (in characters) of a byte offset in `text`.
pub fn line_col(text: &str, offset: usize) -> (u64, u64) {
    let mut o = offset.min(text.len());
    while !text.is_char_boundary(o) {
        o -= 1;
    }
    let before = &text[..o];
    let line = before.matches('\n').count() as u64 + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) as u64 + 1;
    (line, col)
}

/// The dotted key (`table.key`) written on 1-based `line`, or the table
/// when the line is a header or not a `key = value` line.
pub fn key_at_line(text: &str, line: u64) -> Option<String> {
    let mut table = String::new();
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            table = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
        }
        if i as u64 + 1 == line {
            let key = t.split('=').next()?.trim();
            if t.starts_with('[') || key.is_empty() || !t.contains('=') {
                return (!table.is_empty()).then_some(table);
            }
            return Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            });
        }
    }
    None
}

/// Parse `text` as `T`; errors located in `origin` (see the module docs).
///
/// # Errors
/// TOML syntax or a value that does not fit `T`, as bad input.
pub fn parse<T: DeserializeOwned>(text: &str, origin: &Path) -> Result<T> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    toml::from_str(text).map_err(|e| {
        let mut loc = Location::file(origin);
        if let Some(span) = e.span() {
            let (line, col) = line_col(text, span.start);
            loc = loc.at(line, col);
            if let Some(field) = key_at_line(text, line) {
                loc = loc.with_field(field);
            }
        }
        let message = e
            .message()
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty())
            .unwrap_or("invalid TOML")
            .to_string();
        Error::input(loc, message)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct T {
        samples: S,
    }
    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct S {
        rate_hz: f64,
    }

    #[test]
    fn errors_are_one_line_with_line_column_and_key() {
        let e = parse::<T>("[samples]\nrate_hz = \"x\"\n", Path::new("m.toml")).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("m.toml:2:"), "{s}");
        assert!(s.contains("samples.rate_hz"), "{s}");
        assert_eq!(s.lines().count(), 1, "{s}");
        let e = parse::<T>("[samples\n", Path::new("m.toml")).unwrap_err();
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }

    #[test]
    fn byte_order_mark_is_skipped_and_offsets_are_char_safe() {
        assert!(parse::<T>("\u{feff}[samples]\nrate_hz = 1\n", Path::new("m")).is_ok());
        assert_eq!(line_col("aé\nb", 2), (1, 2));
    }
}
