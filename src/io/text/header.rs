//! The first lines of a text file: the preview used to detect a layout,
//! the header (column names, non-empty and unique) and the field count of
//! a file without header. Read with the line-length limit of the format
//! rules; line numbers are the file's (1-based).

use super::rules::{is_comment, split_cells, strip_line_end, too_long, Delimiter, BOM};
use super::MAX_LINE_BYTES;
use crate::error::{Error, Location, Result};
use crate::io::open;
use std::io::{BufRead, BufReader};
use std::path::Path;

/// A header line: the column names.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// All column names as written (padding and quotes removed).
    pub names: Vec<String>,
    /// 1-based line of the header.
    pub line: u64,
}

impl Header {
    /// Split a header line (read as UTF-8, invalid bytes replaced).
    ///
    /// # Errors
    /// A quoting error, at `path:line:column`.
    pub fn parse(line: &[u8], delimiter: Delimiter, path: &Path, line_no: u64) -> Result<Header> {
        let text = String::from_utf8_lossy(strip_line_end(line));
        let names = split_cells(&text, delimiter)
            .map_err(|(c, m)| Error::input(Location::file(path).at(line_no, c), m))?;
        Ok(Header {
            names,
            line: line_no,
        })
    }

    /// Require a non-empty, unique name for every column.
    ///
    /// # Errors
    /// The first empty or repeated name, at `path:line:column`.
    pub fn check_names(&self, path: &Path) -> Result<()> {
        for (i, n) in self.names.iter().enumerate() {
            if n.is_empty() {
                return Err(Error::input(
                    Location::file(path).at(self.line, i as u64 + 1),
                    "empty column name in the header: expected a name for every column",
                ));
            }
            if self.names[..i].contains(n) {
                return Err(Error::input(
                    Location::file(path)
                        .at(self.line, i as u64 + 1)
                        .with_field(n.as_str()),
                    "duplicated column name in the header: expected unique names",
                ));
            }
        }
        Ok(())
    }
}

/// The first `max_lines` lines of `path` that are not comments, as
/// `(1-based line, bytes without line end)`; fewer at the end of the file.
/// A byte-order mark is removed.
///
/// # Errors
/// Unreadable or corrupt file; a line longer than [`MAX_LINE_BYTES`].
pub fn preview(path: &Path, max_lines: usize) -> Result<Vec<(u64, Vec<u8>)>> {
    preview_after(path, 0, max_lines)
}

/// [`preview`] after the first `skip` physical lines (a preamble: skipped
/// whatever they hold); line numbers stay those of the file.
///
/// # Errors
/// As [`preview`].
pub fn preview_after(path: &Path, skip: u64, max_lines: usize) -> Result<Vec<(u64, Vec<u8>)>> {
    let mut input = open::open(path)?;
    let gzip = input.is_gzip();
    let err = |e: std::io::Error| open::read_error(path, gzip, e);
    let mut r = BufReader::with_capacity(1 << 16, &mut input);
    let mut out = Vec::new();
    let mut buf = Vec::new();
    let mut line_no = 0u64;
    while out.len() < max_lines {
        buf.clear();
        let complete = read_line_capped(&mut r, &mut buf).map_err(err)?;
        if buf.is_empty() && !complete {
            break;
        }
        line_no += 1;
        if buf.len() > MAX_LINE_BYTES + 1 {
            return Err(too_long(path, line_no));
        }
        let mut line = strip_line_end(&buf);
        if line_no == 1 {
            line = line.strip_prefix(BOM).unwrap_or(line);
        }
        if line.len() > MAX_LINE_BYTES {
            return Err(too_long(path, line_no));
        }
        if line_no > skip && !is_comment(line) {
            out.push((line_no, line.to_vec()));
        }
        if !complete {
            break;
        }
    }
    Ok(out)
}

/// Append one line (with its `\n`) to `buf`, stopping early once it
/// exceeds the line limit. Returns whether a `\n` ended it.
fn read_line_capped(r: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<bool> {
    loop {
        let avail = match r.fill_buf() {
            Ok(a) => a,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok(false);
        }
        if let Some(i) = avail.iter().position(|&b| b == b'\n') {
            buf.extend_from_slice(&avail[..=i]);
            r.consume(i + 1);
            return Ok(true);
        }
        let n = avail.len();
        buf.extend_from_slice(avail);
        r.consume(n);
        if buf.len() > MAX_LINE_BYTES + 2 {
            return Ok(true);
        }
    }
}

/// Read a file's header: the first line that is not a comment, with a
/// non-empty, unique name for every column.
///
/// # Errors
/// No such line; an empty or repeated name; unreadable file.
pub fn read_header(path: &Path, delimiter: Delimiter) -> Result<Header> {
    read_header_after(path, delimiter, 0)
}

/// [`read_header`] after the first `skip` physical lines (a preamble).
///
/// # Errors
/// As [`read_header`].
pub fn read_header_after(path: &Path, delimiter: Delimiter, skip: u64) -> Result<Header> {
    let Some((line_no, line)) = preview_after(path, skip, 1)?.pop() else {
        return Err(Error::input(
            Location::file(path),
            "empty file: expected a header line naming the columns",
        ));
    };
    let header = Header::parse(&line, delimiter, path, line_no)?;
    header.check_names(path)?;
    Ok(header)
}

/// The number of fields of the first data line of a file without header
/// (the first line that is not a comment), with that line's number.
///
/// # Errors
/// No data line; a quoting error in it; unreadable file.
pub fn count_fields(path: &Path, delimiter: Delimiter) -> Result<(u64, usize)> {
    count_fields_after(path, delimiter, 0)
}

/// [`count_fields`] after the first `skip` physical lines (a preamble).
///
/// # Errors
/// As [`count_fields`].
pub fn count_fields_after(path: &Path, delimiter: Delimiter, skip: u64) -> Result<(u64, usize)> {
    let Some((line_no, line)) = preview_after(path, skip, 1)?.into_iter().next() else {
        return Err(Error::input(
            Location::file(path),
            "empty file: expected data rows",
        ));
    };
    let text = String::from_utf8_lossy(strip_line_end(&line));
    let cells = split_cells(&text, delimiter)
        .map_err(|(c, m)| Error::input(Location::file(path).at(line_no, c), m))?;
    Ok((line_no, cells.len()))
}
