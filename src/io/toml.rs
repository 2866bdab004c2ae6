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

/// The dotted key (`table.key`) an error at byte `offset` of `text` is
/// about, from the TOML parser's spans (`toml::de::DeTable`, parsed with
/// recovery so a syntax error still has its keys): the deepest key whose
/// value contains the offset; else the deepest key written on the
/// offset's line; else the table whose header is on that line or above
/// it. Tables of an array (`[[step]]`) are named without their index
/// (`step.dwell_s`): the line and column say which one. `None` when the
/// offset is before every key and header.
pub fn key_at(text: &str, offset: usize) -> Option<String> {
    use toml::de::{DeTable, DeValue};
    /// One key of the document: its dotted path, the line of its key and
    /// the byte range of its value; `header` for a table's `[header]`.
    struct Entry {
        path: String,
        key_line: u64,
        value: std::ops::Range<usize>,
        header: bool,
    }
    fn walk(t: &DeTable<'_>, prefix: &str, text: &str, out: &mut Vec<Entry>) {
        for (k, v) in t.iter() {
            let key: &str = k.get_ref().as_ref();
            let path = if prefix.is_empty() {
                key.to_string()
            } else {
                format!("{prefix}.{key}")
            };
            let written = text.get(v.span()).unwrap_or("");
            let is_table = matches!(v.get_ref(), DeValue::Table(_));
            // A table made by a dotted key or a deeper header (`a` of
            // `[a.b]`) has no value of its own to point at.
            let implicit = is_table && !written.starts_with(['[', '{']);
            if !implicit {
                out.push(Entry {
                    path: path.clone(),
                    key_line: line_col(text, k.span().start).0,
                    value: v.span(),
                    header: is_table && written.starts_with('['),
                });
            }
            match v.get_ref() {
                DeValue::Table(inner) => walk(inner, &path, text, out),
                DeValue::Array(items) => {
                    for item in items.iter() {
                        if let DeValue::Table(inner) = item.get_ref() {
                            if text.get(item.span()).is_some_and(|s| s.starts_with("[[")) {
                                out.push(Entry {
                                    path: path.clone(),
                                    key_line: line_col(text, item.span().start).0,
                                    value: item.span(),
                                    header: true,
                                });
                            }
                            walk(inner, &path, text, out);
                        }
                    }
                }
                _ => {}
            }
        }
    }
    let (root, _) = DeTable::parse_recoverable(text);
    let mut entries = Vec::new();
    walk(root.get_ref(), "", text, &mut entries);
    let line = line_col(text, offset).0;
    let depth = |e: &&Entry| e.path.matches('.').count();
    let inside = entries
        .iter()
        .filter(|e| {
            !e.header && e.value.start <= offset && offset < e.value.end.max(e.value.start + 1)
        })
        .max_by_key(depth);
    let on_line = || {
        entries
            .iter()
            .filter(|e| !e.header && e.key_line == line)
            .max_by_key(depth)
    };
    let table = || {
        entries
            .iter()
            .filter(|e| e.header && e.value.start <= offset)
            .max_by_key(|e| e.value.start)
    };
    inside
        .or_else(on_line)
        .or_else(table)
        .map(|e| e.path.clone())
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
            if let Some(field) = key_at(text, span.start) {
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

/// The 1-based line and column of the value at `field` in `text`, from
/// the TOML parser's own spans (`toml::de::DeTable`). `field` is a dotted
/// key with optional array indices (`gyro.bias_deg_h.sigma`,
/// `bias_instability_tau_s[0]`, `step[2].dwell_s`); when only a prefix of
/// it exists, the deepest key found is given. `None` when the text does
/// not parse or not even the first key is there.
pub fn field_position(text: &str, field: &str) -> Option<(u64, u64)> {
    use toml::de::{DeTable, DeValue};
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let root = DeTable::parse(text).ok()?;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut found = None;
    for seg in field.split('.') {
        let (key, rest) = seg.split_once('[').unwrap_or((seg, ""));
        let next = match table {
            Some(t) => t
                .iter()
                .find(|(k, _)| AsRef::<str>::as_ref(k.get_ref()) == key)
                .map(|(_, v)| v),
            _ => None,
        };
        let Some(mut v) = next else { break };
        found = Some(v.span());
        for idx in rest.split('[') {
            let Ok(i) = idx.trim_end_matches(']').parse::<usize>() else {
                break;
            };
            match v.get_ref() {
                DeValue::Array(a) => match a.get(i) {
                    Some(x) => {
                        v = x;
                        found = Some(v.span());
                    }
                    None => break,
                },
                _ => break,
            }
        }
        table = v.get_ref().as_table();
    }
    found.map(|span| line_col(text, span.start))
}

/// Give a bad-input error about a field of the TOML file `origin` its
/// line and column from the parser's spans ([`field_position`]) when it
/// names the field but no line yet. Other errors pass unchanged.
pub fn locate(e: Error, text: &str, origin: &Path) -> Error {
    match e {
        Error::Input {
            mut location,
            message,
        } if location.line.is_none()
            && location.file.as_deref() == Some(origin)
            && location.field.is_some() =>
        {
            let field = location.field.clone().unwrap_or_default();
            let first = field.split('/').next().unwrap_or(&field);
            if let Some((line, col)) = field_position(text, first) {
                location = location.at(line, col);
            }
            Error::Input { location, message }
        }
        other => other,
    }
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

    /// The key an error is about, from the spans: a value's key (also in a
    /// syntax error, a multi-line array and a dotted key), a header's
    /// table, a table of an array without its index, nothing before the
    /// first key.
    #[test]
    fn error_keys_come_from_the_parser_spans() {
        let t = "name = \"x\"\nrate_hz = 12x\n[samples]\nfile = \"a.csv\"\ncolumns = [\n  1,\n  2]\n\n[[step]]\ndwell_s = 5\n[[step]]\ndwell_s = \"q\"\n[a.b]\nc.d = 3\n";
        let at = |needle: &str| key_at(t, t.find(needle).unwrap());
        assert_eq!(at("12x").as_deref(), Some("rate_hz"));
        assert_eq!(at("\"x\"").as_deref(), Some("name"));
        assert_eq!(at("[samples]").as_deref(), Some("samples"));
        assert_eq!(at("a.csv").as_deref(), Some("samples.file"));
        assert_eq!(at("2]").as_deref(), Some("samples.columns"));
        assert_eq!(at("\n\n[[step]]").as_deref(), Some("samples"));
        assert_eq!(at("\"q\"").as_deref(), Some("step.dwell_s"));
        assert_eq!(at("[[step]]\ndwell_s = \"q").as_deref(), Some("step"));
        assert_eq!(at("3\n").as_deref(), Some("a.b.c.d"));
        assert_eq!(at("[a.b]").as_deref(), Some("a.b"));
        assert_eq!(key_at("# c\nx = 1\n", 0), None);
    }

    #[test]
    fn field_positions_come_from_the_parser_spans() {
        let t = "name = \"x\"\ntau = [1.0, 2.0]\n[gyro.bias]\nsigma = [1, 2, 3]\n";
        assert_eq!(field_position(t, "tau[1]"), Some((2, 13)));
        assert_eq!(field_position(t, "gyro.bias.sigma"), Some((4, 9)));
        assert!(field_position(t, "gyro.bias.nothing").is_some());
        assert_eq!(field_position(t, "missing"), None);
    }

    #[test]
    fn byte_order_mark_is_skipped_and_offsets_are_char_safe() {
        assert!(parse::<T>("\u{feff}[samples]\nrate_hz = 1\n", Path::new("m")).is_ok());
        assert_eq!(line_col("aé\nb", 2), (1, 2));
    }
}
