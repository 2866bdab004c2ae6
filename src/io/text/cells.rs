//! The numeric cell parser run by the parsing threads on each block (the
//! hot loop of the ingest): cells split by the delimiter, the selected
//! fields parsed as finite `f64` ([`crate::io::number`]), the label
//! field kept as text, and the first malformed cell reported in
//! block-relative terms. Values are returned exactly as written.

use super::block::{Block, CellError, Parsed, Selection};
use super::rules::{line_is_skipped, Delimiter};
use crate::io::number;

pub(super) struct LineParser {
    delimiter: Delimiter,
    nfields: usize,
    /// For every field, its output slot (or `usize::MAX` when not wanted).
    wanted: Vec<usize>,
    pub(super) stride: usize,
    /// What the field count is compared with, for messages.
    reference: &'static str,
    /// The text (label) field, or `usize::MAX`.
    label: usize,
    /// Whether every output slot is filled by exactly one field of every
    /// parsed row (distinct columns inside the row): then a reused buffer
    /// need not be cleared first, since no stale value can show.
    dense: bool,
}

/// Where a row's label cell is: a byte range of the block (plain cells)
/// or its unquoted text.
enum LabelCell {
    None,
    Range(usize, usize),
    Owned(String),
}

impl LineParser {
    pub(super) fn new(sel: &Selection) -> Self {
        let mut wanted = vec![usize::MAX; sel.nfields];
        for (slot, &c) in sel.columns.iter().enumerate() {
            if c < sel.nfields {
                wanted[c] = slot;
            }
        }
        let stride = sel.columns.len();
        let mut filled = vec![false; stride];
        for &slot in wanted.iter().filter(|&&s| s < stride) {
            filled[slot] = true;
        }
        LineParser {
            dense: filled.iter().all(|&f| f),
            delimiter: sel.delimiter,
            nfields: sel.nfields,
            wanted,
            stride: sel.columns.len(),
            reference: if sel.header.is_some() {
                "the header"
            } else {
                "the first line"
            },
            label: sel.label.filter(|&l| l < sel.nfields).unwrap_or(usize::MAX),
        }
    }

    /// Parse a block of whole lines into `values` (a reused buffer, any
    /// content).
    pub(super) fn parse(&self, bytes: &[u8], mut values: Vec<f64>) -> Parsed {
        let stride = self.stride;
        // Buffers sized from the first data line's length (IMU logs have
        // rows of nearly equal width) plus 1/8: rarely regrown; a block
        // whose estimate was far too high is shrunk before it is queued.
        let initial = {
            let mut p = 0;
            let mut first_len = bytes.len();
            while p < bytes.len() {
                let end = bytes[p..]
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(bytes.len(), |e| p + e + 1);
                if !line_is_skipped(bytes, p) {
                    first_len = end - p;
                    break;
                }
                p = end;
            }
            let est_rows = bytes.len() / first_len.max(1) + 1;
            (est_rows + est_rows / 8 + 16) * stride
        };
        // A reused buffer keeps its old content when every row overwrites
        // all of its slots ([`LineParser::dense`]); only the growth is
        // initialised.
        if !self.dense {
            values.clear();
        }
        values.resize(initial, 0.0);
        let mut skipped = Vec::new();
        let mut labels: Vec<u32> = Vec::new();
        let mut label_texts: Vec<String> = Vec::new();
        let mut rows = 0usize;
        let mut rel_line = 0u64;
        let mut pos = 0usize;
        let n = bytes.len();
        let mut error = None;
        while pos < n {
            if line_is_skipped(bytes, pos) {
                skipped.push(rel_line as u32);
                pos = match bytes[pos..].iter().position(|&b| b == b'\n') {
                    Some(p) => pos + p + 1,
                    None => n,
                };
            } else {
                let at = rows * stride;
                if at + stride > values.len() {
                    let len = values.len() + values.len() / 2 + stride;
                    values.resize(len, 0.0);
                }
                let out = &mut values[at..at + stride];
                let mut cell = LabelCell::None;
                let fast = match self.delimiter.byte() {
                    Some(d) => self.parse_row_fast(bytes, pos, d, out, &mut cell),
                    None => None,
                };
                let parsed = match fast {
                    Some(next) => Ok(next),
                    None => self.parse_row(bytes, pos, out, &mut cell),
                };
                match parsed {
                    Ok(next) => {
                        if self.label != usize::MAX {
                            let text: std::borrow::Cow<'_, str> = match &cell {
                                LabelCell::Range(a, b) => String::from_utf8_lossy(&bytes[*a..*b]),
                                LabelCell::Owned(t) => t.as_str().into(),
                                LabelCell::None => "".into(),
                            };
                            let i = match label_texts.iter().rposition(|l| *l == *text) {
                                Some(i) => i,
                                None => {
                                    label_texts.push(text.into_owned());
                                    label_texts.len() - 1
                                }
                            };
                            labels.push(i as u32);
                        }
                        rows += 1;
                        pos = next;
                    }
                    Err((column, message)) => {
                        error = Some(CellError {
                            rel_line,
                            column,
                            message,
                        });
                        break;
                    }
                }
            }
            rel_line += 1;
        }
        values.truncate(rows * stride);
        if values.capacity() > values.len() + values.len() / 4 + 1024 {
            values.shrink_to_fit();
        }
        Parsed {
            block: Block {
                values,
                stride,
                first_row: 0,
                first_line: 0,
                skipped,
                labels,
                label_texts,
            },
            lines: rel_line,
            error,
        }
    }

    /// The common case only: plain numbers separated by exactly one
    /// delimiter byte, `\n` or `\r\n` line end. `None` sends the row to
    /// [`Self::parse_row`], which handles everything else and words errors.
    #[inline]
    fn parse_row_fast(
        &self,
        b: &[u8],
        mut pos: usize,
        delim: u8,
        out: &mut [f64],
        cell: &mut LabelCell,
    ) -> Option<usize> {
        let n = b.len();
        let last = self.nfields.checked_sub(1)?;
        for (field, &slot) in self.wanted.iter().enumerate() {
            if slot < out.len() {
                let rest = b.get(pos..)?;
                let short = if rest.len() >= 17 {
                    number::parse_short(rest)
                } else {
                    None
                };
                let (v, d, len) = match short {
                    Some(r) => r,
                    None => {
                        let r = number::parse_general(rest)?;
                        if !r.0.is_finite() {
                            return None;
                        }
                        r
                    }
                };
                out[slot] = v / d;
                pos += len;
            } else {
                let start = pos;
                while pos < n && b[pos] != delim && b[pos] != b'\n' && b[pos] != b'\r' {
                    pos += 1;
                }
                if field == self.label {
                    // Plain labels only: quotes, padding and empty cells
                    // take the general path.
                    let text = &b[start..pos];
                    let plain = |c: &u8| *c != b'"' && *c != b' ' && *c != b'\t';
                    if !(text.first().is_some_and(plain) && text.last().is_some_and(plain))
                        || text.contains(&b'"')
                    {
                        return None;
                    }
                    *cell = LabelCell::Range(start, pos);
                }
            }
            if field < last {
                if b.get(pos) == Some(&delim) {
                    pos += 1;
                } else {
                    return None;
                }
            } else {
                return match b.get(pos) {
                    None => Some(pos),
                    Some(b'\n') => Some(pos + 1),
                    Some(b'\r') if b.get(pos + 1) == Some(&b'\n') => Some(pos + 2),
                    _ => None,
                };
            }
        }
        None
    }

    /// Parse the data row starting at `pos` into `out`; returns the position
    /// after its line end, or (1-based column, message).
    #[inline]
    fn parse_row(
        &self,
        b: &[u8],
        mut pos: usize,
        out: &mut [f64],
        cell: &mut LabelCell,
    ) -> std::result::Result<usize, (usize, String)> {
        let n = b.len();
        let d = self.delimiter;
        let ws = d == Delimiter::Whitespace;
        let is_eol = |c: u8| c == b'\n' || c == b'\r';
        let skip_pad = |pos: &mut usize| {
            while *pos < n && d.is_pad(b[*pos]) {
                *pos += 1;
            }
        };
        let mut field = 0usize;
        skip_pad(&mut pos);
        loop {
            if field >= self.nfields {
                return Err((
                    field + 1,
                    format!(
                        "row has more than {} fields: expected {} as in {}",
                        self.nfields, self.nfields, self.reference
                    ),
                ));
            }
            skip_pad(&mut pos);
            let slot = self.wanted[field];
            let start = pos;
            if slot != usize::MAX {
                let quoted = pos < n && b[pos] == b'"';
                if quoted {
                    pos += 1;
                }
                let Some((v, div, len)) = number::parse_split(&b[pos..]) else {
                    return Err((field + 1, bad_cell(b, start, d)));
                };
                pos += len;
                if quoted {
                    if pos < n && b[pos] == b'"' {
                        pos += 1;
                    } else {
                        return Err((field + 1, bad_cell(b, start, d)));
                    }
                }
                if !ws {
                    skip_pad(&mut pos);
                }
                if pos < n && !d.is(b[pos]) && !is_eol(b[pos]) {
                    return Err((field + 1, bad_cell(b, start, d)));
                }
                if !v.is_finite() {
                    return Err((
                        field + 1,
                        format!(
                            "'{}' is not finite: expected a finite number",
                            cell_text(b, start, d)
                        ),
                    ));
                }
                out[slot] = v / div;
            } else if field == self.label {
                let (text, next) = label_text(b, pos, d).map_err(|m| (field + 1, m))?;
                *cell = LabelCell::Owned(text);
                pos = next;
            } else {
                while pos < n && !d.is(b[pos]) && !is_eol(b[pos]) {
                    pos += 1;
                }
            }
            field += 1;
            if pos >= n || is_eol(b[pos]) {
                break;
            }
            // At a delimiter.
            if ws {
                skip_pad(&mut pos);
                if pos >= n || is_eol(b[pos]) {
                    break;
                }
            } else {
                pos += 1;
                let mut p = pos;
                while p < n && d.is_pad(b[p]) {
                    p += 1;
                }
                if p >= n || is_eol(b[p]) {
                    // Trailing delimiter: one more, empty, field. An empty
                    // label cell is an error wherever the label column is
                    // (the documented rule; it used to be dropped silently
                    // in the last column).
                    if field == self.label {
                        return Err((field + 1, "empty label cell: expected a text label".into()));
                    }
                    if field < self.nfields && self.wanted[field] != usize::MAX {
                        return Err((field + 1, "empty cell: expected a number".into()));
                    }
                    field += 1;
                    pos = p;
                    break;
                }
            }
        }
        if field != self.nfields {
            return Err((
                field + 1,
                format!(
                    "row has {field} field(s): expected {} as in {}",
                    self.nfields, self.reference
                ),
            ));
        }
        // Consume the line end (`\n`, `\r\n`).
        while pos < n && b[pos] == b'\r' {
            pos += 1;
        }
        if pos < n && b[pos] == b'\n' {
            pos += 1;
        } else if pos < n {
            return Err((
                field,
                "stray carriage return inside a row: expected one row per line".into(),
            ));
        }
        Ok(pos)
    }
}

/// The text cell starting at `pos` (padding skipped): unquoted (`""`
/// inside quotes is one `"`) and trimmed; returns it and the position of
/// the delimiter or line end after it.
fn label_text(
    b: &[u8],
    mut pos: usize,
    d: Delimiter,
) -> std::result::Result<(String, usize), String> {
    let n = b.len();
    let is_eol = |c: u8| c == b'\n' || c == b'\r';
    let text = if pos < n && b[pos] == b'"' {
        pos += 1;
        let mut t = Vec::new();
        loop {
            match b.get(pos) {
                Some(b'"') if b.get(pos + 1) == Some(&b'"') => {
                    t.push(b'"');
                    pos += 2;
                }
                Some(b'"') => {
                    pos += 1;
                    break;
                }
                Some(&c) if !is_eol(c) => {
                    t.push(c);
                    pos += 1;
                }
                _ => return Err("unterminated quote in a label: expected a closing '\"'".into()),
            }
        }
        while pos < n && d.is_pad(b[pos]) && !d.is(b[pos]) {
            pos += 1;
        }
        if pos < n && !d.is(b[pos]) && !is_eol(b[pos]) {
            return Err("text after a closing quote: expected a delimiter".into());
        }
        String::from_utf8_lossy(&t).into_owned()
    } else {
        let start = pos;
        while pos < n && !d.is(b[pos]) && !is_eol(b[pos]) {
            pos += 1;
        }
        String::from_utf8_lossy(&b[start..pos]).trim().to_string()
    };
    if text.is_empty() {
        return Err("empty label cell: expected a text label".into());
    }
    Ok((text, pos))
}

fn cell_text(line: &[u8], start: usize, d: Delimiter) -> String {
    let mut end = start;
    while end < line.len() && !d.is(line[end]) && line[end] != b'\n' && line[end] != b'\r' {
        end += 1;
    }
    let s = String::from_utf8_lossy(&line[start..end])
        .trim()
        .to_string();
    s.chars().take(40).collect()
}

fn bad_cell(line: &[u8], start: usize, d: Delimiter) -> String {
    let t = cell_text(line, start, d);
    if t.is_empty() {
        "empty cell: expected a number".into()
    } else {
        format!("'{t}' is not a number: expected a decimal number")
    }
}
