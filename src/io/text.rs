//! The one reader of delimited numeric text (CSV, TSV, whitespace-separated
//! columns), plain, gzip- or zstd-compressed, used by datasets, the averages CSV
//! and `allan`.
//!
//! # Format rules (the same for every input)
//! * **Compression**: gzip and zstd are recognised by their magic bytes, never by the
//!   file name ([`super::open`]).
//! * **Lines**: `\n` or `\r\n`; at most [`MAX_LINE_BYTES`] bytes each
//!   (a longer line is an input error naming it, memory does not grow).
//!   A UTF-8 byte-order mark at the start of the file is ignored (also
//!   before a comment line).
//! * **Comments**: blank lines and lines whose first non-blank characters
//!   are `#`, `%` or `//` are skipped everywhere ([`is_comment`]). They do
//!   not count as data rows but keep their line numbers.
//! * **Delimiter** ([`Delimiter`]): `,`, `;`, tab, `|` or runs of spaces and
//!   tabs; given by the caller or detected from the first line
//!   ([`Delimiter::detect`]).
//! * **Cells**: padded with spaces (and tabs, unless tab is the delimiter);
//!   a cell may be quoted (`"ax"`, `"1.5"`; `""` inside quotes is one `"`);
//!   a quote elsewhere in a cell is an ordinary character.
//! * **Header**: the first line that is not a comment, when the file has
//!   one; columns are then known by name, else by 0-based index.
//! * **Numbers**: [`super::number`] (the grammar of `str::parse::<f64>`);
//!   NaN and infinities are rejected.
//!
//! # Pipeline
//! [`for_each_block`] streams the data rows: one thread reads (and
//! decompresses) blocks of [`BLOCK_BYTES`] cut at a line end, worker
//! threads parse alternate blocks into row-major `f64` buffers holding only
//! the selected columns, and the caller's thread consumes the blocks
//! strictly in file order. Every queue is bounded (two blocks per worker),
//! so memory does not depend on the file's length. Byte blocks and value
//! buffers are handed back for reuse (at most eight of each kept), so a
//! long file costs no allocation, page fault or zeroing per block.
//!
//! Every error carries `file:line:column` and the column's name. Values are
//! returned exactly as written (no unit conversion): units are the
//! caller's business.

use super::number;
use super::open;
use crate::error::{Error, Location, Result};
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

/// Size of one read block, bytes.
pub const BLOCK_BYTES: usize = 1 << 20;

/// Longest accepted line, bytes (without its line end). A longer line is
/// an [`Error::Input`] naming its line number.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The UTF-8 byte-order mark.
const BOM: &[u8] = b"\xEF\xBB\xBF";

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
    fn is(self, b: u8) -> bool {
        match self {
            Delimiter::Whitespace => b == b' ' || b == b'\t',
            d => d.byte() == Some(b),
        }
    }

    /// Padding around a cell: spaces, and tabs unless tab delimits.
    #[inline(always)]
    fn is_pad(self, b: u8) -> bool {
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
fn line_is_skipped(b: &[u8], mut pos: usize) -> bool {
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
fn strip_line_end(mut l: &[u8]) -> &[u8] {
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

fn too_long(path: &Path, line: u64) -> Error {
    Error::input(Location::file(path).line(line), too_long_message())
}

fn too_long_message() -> String {
    format!(
        "line longer than {} MiB: expected a text file with one row per line",
        MAX_LINE_BYTES >> 20
    )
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

/// What to read: the file, its delimiter, its header (if any) and which
/// columns (0-based field indices) in which order.
#[derive(Debug, Clone)]
pub struct Selection {
    /// The file.
    pub path: PathBuf,
    /// Delimiter.
    pub delimiter: Delimiter,
    /// The header; `None` for a file without one (data from line 1,
    /// columns known by index).
    pub header: Option<Header>,
    /// Fields per row.
    pub nfields: usize,
    /// Field indices (0-based) of the columns to return, in output order.
    pub columns: Vec<usize>,
    /// One field (0-based index) read as text instead of a number
    /// ([`Selection::with_label`]): each row's cell is returned as a label
    /// ([`Block::label`]). `None`: every selected field is numeric.
    pub label: Option<usize>,
    /// Physical lines skipped before the data of a file without header
    /// (a preamble, [`Selection::skipping`]); with a header, the data start
    /// after the header's line.
    pub skip_lines: u64,
}

impl Selection {
    /// The `columns` of a file with a header (from [`read_header`]).
    pub fn new(
        path: impl Into<PathBuf>,
        delimiter: Delimiter,
        header: Header,
        columns: Vec<usize>,
    ) -> Self {
        Selection {
            path: path.into(),
            delimiter,
            nfields: header.names.len(),
            header: Some(header),
            columns,
            label: None,
            skip_lines: 0,
        }
    }

    /// The `columns` of a file without header, `nfields` fields per row.
    pub fn headerless(
        path: impl Into<PathBuf>,
        delimiter: Delimiter,
        nfields: usize,
        columns: Vec<usize>,
    ) -> Self {
        Selection {
            path: path.into(),
            delimiter,
            header: None,
            nfields,
            columns,
            label: None,
            skip_lines: 0,
        }
    }

    /// Also read field `field` (0-based) as text: every row's cell becomes
    /// its label ([`Block::label`]), padding removed and quotes undone by
    /// the cell rules. The field must not also be in `columns`.
    pub fn with_label(mut self, field: usize) -> Self {
        self.label = Some(field);
        self
    }

    /// Skip the first `lines` physical lines of a file without header (a
    /// preamble).
    pub fn skipping(mut self, lines: u64) -> Self {
        self.skip_lines = lines;
        self
    }

    /// Lines before the first data line (the header and what precedes it).
    fn lines_before_data(&self) -> u64 {
        self.header.as_ref().map_or(self.skip_lines, |h| h.line)
    }

    /// Name of field `i` (0-based): its header name, else `column i+1`.
    pub fn column_name(&self, i: usize) -> Option<String> {
        match &self.header {
            Some(h) => h.names.get(i).cloned(),
            None => (i < self.nfields).then(|| format!("column {}", i + 1)),
        }
    }
}

/// One parsed block: the selected columns of consecutive data rows.
#[derive(Debug, Default)]
pub struct Block {
    /// Row-major values, `stride` per row.
    pub values: Vec<f64>,
    /// Number of values per row.
    pub stride: usize,
    /// 0-based index of the block's first data row in the file.
    pub first_row: u64,
    /// 1-based line of the block's first line.
    pub first_line: u64,
    /// Relative indices (0-based, within the block) of skipped lines
    /// (blank or comment), ascending.
    skipped: Vec<u32>,
    /// With a label field: per row, an index into `label_texts`.
    labels: Vec<u32>,
    /// The distinct labels of this block, in order of first appearance.
    label_texts: Vec<String>,
}

impl Block {
    /// A block of `values`, `stride` per row, from a reader other than the
    /// text reader (binary records, ROS messages): row `r` is "line"
    /// `first_line + r` (the 1-based record or message number).
    pub fn from_values(values: Vec<f64>, stride: usize, first_row: u64) -> Block {
        Block {
            values,
            stride,
            first_row,
            first_line: first_row + 1,
            ..Block::default()
        }
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.values.len().checked_div(self.stride).unwrap_or(0)
    }
    /// The values of row `r` (0-based within the block).
    pub fn row(&self, r: usize) -> &[f64] {
        &self.values[r * self.stride..(r + 1) * self.stride]
    }
    /// 1-based file line of row `r` of this block (linear in the number of
    /// skipped lines before it; [`Block::lines`] walks all rows at once).
    pub fn line_of(&self, r: usize) -> u64 {
        let mut rel = r as u64;
        for &s in &self.skipped {
            if u64::from(s) <= rel {
                rel += 1;
            } else {
                break;
            }
        }
        self.first_line + rel
    }
    /// The text of row `r`'s label field (`None` without a label field,
    /// [`Selection::with_label`]).
    pub fn label(&self, r: usize) -> Option<&str> {
        self.labels
            .get(r)
            .map(|&i| self.label_texts[i as usize].as_str())
    }
    /// The 1-based file line of every row, in order.
    pub fn lines(&self) -> impl Iterator<Item = u64> + '_ {
        let mut skipped = self.skipped.iter().peekable();
        let mut rel = 0u64;
        (0..self.rows()).map(move |_| {
            while skipped.peek().is_some_and(|&&s| u64::from(s) == rel) {
                skipped.next();
                rel += 1;
            }
            let line = self.first_line + rel;
            rel += 1;
            line
        })
    }
}

/// A cell or row error found by a worker, in block-relative terms.
#[derive(Debug)]
struct CellError {
    rel_line: u64,
    /// 1-based; 0 for an error about the whole line.
    column: usize,
    message: String,
}

enum Job {
    Lines(Vec<u8>),
    /// The next line is longer than [`MAX_LINE_BYTES`].
    TooLong,
}

struct Parsed {
    block: Block,
    lines: u64,
    error: Option<CellError>,
}

/// Buffers handed back for reuse: the byte blocks (parsing threads to the
/// reading thread) and the value buffers (consumer to the parsing
/// threads). Reusing them saves an allocation, the page faults of fresh
/// memory and the zeroing of every block; at most [`POOL_MAX`] of each
/// are kept, so memory stays bounded.
#[derive(Default)]
struct Pool {
    bytes: std::sync::Mutex<Vec<Vec<u8>>>,
    values: std::sync::Mutex<Vec<Vec<f64>>>,
}

/// Most buffers of each kind a [`Pool`] keeps.
const POOL_MAX: usize = 8;

impl Pool {
    fn take<T>(list: &std::sync::Mutex<Vec<Vec<T>>>) -> Vec<T> {
        list.lock()
            .ok()
            .and_then(|mut l| l.pop())
            .unwrap_or_default()
    }
    fn give<T>(list: &std::sync::Mutex<Vec<Vec<T>>>, v: Vec<T>) {
        if v.capacity() == 0 {
            return;
        }
        if let Ok(mut l) = list.lock() {
            if l.len() < POOL_MAX {
                l.push(v);
            }
        }
    }
}

std::thread_local! {
    /// The parsing threads of [`for_each_block`] calls made on this
    /// thread ([`with_parse_workers`]); 0: the machine's cores.
    static PARSE_WORKERS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Number of parsing threads: the machine's cores (1–4), unless
/// [`with_parse_workers`] says otherwise.
fn workers() -> usize {
    match PARSE_WORKERS.with(|w| w.get()) {
        0 => std::thread::available_parallelism()
            .map_or(2, |n| n.get())
            .clamp(1, 4),
        n => n,
    }
}

/// Run `f` with every [`for_each_block`] it makes on this thread using
/// `workers` parsing threads (at least 1). Results never depend on it —
/// blocks are consumed in file order whatever thread parsed them — which
/// is what the tests comparing one worker with several check.
pub fn with_parse_workers<R>(workers: usize, f: impl FnOnce() -> R) -> R {
    let before = PARSE_WORKERS.with(|w| w.replace(workers.max(1)));
    let out = f();
    PARSE_WORKERS.with(|w| w.set(before));
    out
}

/// Stream the data rows of `sel` block by block, in file order, calling
/// `consume` on each parsed [`Block`]. `on_raw` is called with the raw
/// bytes read from disk (for progress bars and hashing); it runs on the
/// reading thread.
///
/// # Errors
/// The first malformed row in file order (wrong field count, a cell that
/// is not a finite number, a line longer than [`MAX_LINE_BYTES`]) as
/// [`Error::Input`] with `file:line:column` and the column name; any error
/// returned by `consume` (the rows before a malformed row are consumed
/// first); corrupt gzip; I/O errors.
pub fn for_each_block<F, B>(sel: &Selection, on_raw: B, mut consume: F) -> Result<()>
where
    F: FnMut(&Block) -> Result<()>,
    B: FnMut(&[u8]) + Send,
{
    let path = sel.path.clone();
    let input = open::open_with(&path, on_raw)?;
    let skip = sel.lines_before_data();
    let parser = LineParser::new(sel);
    let n_workers = workers();
    let pool = Pool::default();
    std::thread::scope(|scope| -> Result<()> {
        let mut job_tx: Vec<SyncSender<Job>> = Vec::new();
        let mut res_rx: Vec<Receiver<Parsed>> = Vec::new();
        let mut parsers = Vec::new();
        for _ in 0..n_workers {
            let (jtx, jrx) = sync_channel::<Job>(2);
            let (rtx, rrx) = sync_channel::<Parsed>(2);
            job_tx.push(jtx);
            res_rx.push(rrx);
            let p = &parser;
            let pool = &pool;
            parsers.push(scope.spawn(move || {
                for job in jrx {
                    let parsed = match job {
                        Job::Lines(bytes) => {
                            let values = Pool::take(&pool.values);
                            let parsed = p.parse(&bytes, values);
                            Pool::give(&pool.bytes, bytes);
                            parsed
                        }
                        Job::TooLong => Parsed {
                            block: Block {
                                stride: p.stride,
                                ..Block::default()
                            },
                            lines: 0,
                            error: Some(CellError {
                                rel_line: 0,
                                column: 0,
                                message: too_long_message(),
                            }),
                        },
                    };
                    if rtx.send(parsed).is_err() {
                        break;
                    }
                }
            }));
        }
        let pool_ref = &pool;
        let reader = scope.spawn(move || read_blocks(input, skip, &job_tx, pool_ref));
        // Consume in order.
        let mut seq = 0usize;
        let mut row = 0u64;
        let mut line = skip + 1;
        let outcome = loop {
            let Ok(parsed) = res_rx[seq % n_workers].recv() else {
                break Ok(());
            };
            let mut block = parsed.block;
            block.first_row = row;
            block.first_line = line;
            let rows = block.rows() as u64;
            if let Err(e) = consume(&block) {
                break Err(e);
            }
            Pool::give(&pool.values, std::mem::take(&mut block.values));
            if let Some(err) = parsed.error {
                let at = line + err.rel_line;
                let loc = if err.column == 0 {
                    Location::file(&sel.path).line(at)
                } else {
                    let loc = Location::file(&sel.path).at(at, err.column as u64);
                    match sel.column_name(err.column - 1) {
                        Some(n) => loc.with_field(n),
                        None => loc,
                    }
                };
                break Err(Error::input(loc, err.message));
            }
            row += rows;
            line += parsed.lines;
            seq += 1;
        };
        drop(res_rx);
        let read_result = reader
            .join()
            .unwrap_or_else(|_| Err(Error::Computation("the reading thread panicked".into())));
        // A parsing thread that died early would look like the end of
        // the file to the loop above.
        if parsers.into_iter().any(|h| h.join().is_err()) {
            return Err(Error::Computation("a parsing thread panicked".into()));
        }
        outcome?;
        read_result
    })
}

/// The reading thread: blocks of whole lines after the first `skip` lines,
/// dealt round-robin to the workers. Stops quietly when the consumer has
/// stopped.
fn read_blocks(
    mut src: open::Input<'_>,
    skip: u64,
    job_tx: &[SyncSender<Job>],
    pool: &Pool,
) -> Result<()> {
    let mut carry: Vec<u8> = Vec::new();
    let mut seq = 0usize;
    let mut skipped = 0u64;
    let mut at_start = true;
    let send = |seq: &mut usize, job: Job| -> bool {
        let ok = job_tx[*seq % job_tx.len()].send(job).is_ok();
        *seq += 1;
        ok
    };
    loop {
        // A reused buffer is still initialised up to its old length (about
        // a block), so the resize zeroes only the growth; `read_to_end`
        // would zero the whole spare capacity before every read.
        let mut buf = Pool::take(&pool.bytes);
        let carried = carry.len();
        buf.resize(carried + BLOCK_BYTES, 0);
        buf[..carried].copy_from_slice(&carry);
        carry.clear();
        let mut got = 0usize;
        while got < BLOCK_BYTES {
            match src.read(&mut buf[carried + got..]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(src.error(e)),
            }
        }
        buf.truncate(carried + got);
        let eof = got < BLOCK_BYTES;
        if at_start {
            at_start = false;
            if buf.starts_with(BOM) {
                buf.drain(..BOM.len());
            }
        }
        if skipped < skip {
            // Drop everything up to and including the header line (already
            // checked by the header reader).
            let mut off = 0usize;
            while skipped < skip {
                match buf[off..].iter().position(|&b| b == b'\n') {
                    Some(p) => {
                        off += p + 1;
                        skipped += 1;
                    }
                    None => {
                        off = buf.len();
                        break;
                    }
                }
            }
            buf.drain(..off);
            if skipped < skip {
                if eof {
                    return Ok(());
                }
                continue;
            }
        }
        // The first line may have started in the previous block: check
        // its length (the other lines are shorter than a block).
        let first_end = buf[carried.min(buf.len())..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|p| p + carried.min(buf.len()));
        let first_len = first_end.unwrap_or(buf.len());
        let first_len = strip_line_end(&buf[..first_len]).len();
        if first_len > MAX_LINE_BYTES {
            send(&mut seq, Job::TooLong);
            return Ok(());
        }
        if !eof {
            match buf.iter().rposition(|&b| b == b'\n') {
                Some(p) => carry.extend_from_slice(&buf[p + 1..]),
                None => {
                    // The line goes on in the next block.
                    carry = buf;
                    continue;
                }
            }
            let keep = buf.len() - carry.len();
            buf.truncate(keep);
        }
        if !buf.is_empty() && !send(&mut seq, Job::Lines(buf)) {
            return Ok(()); // the consumer stopped
        }
        if eof {
            return Ok(());
        }
    }
}

/// Parse an in-memory buffer of complete data lines (no header) with
/// `nfields` fields per row, returning the `columns` (field indices) of
/// every row. Single-threaded; errors carry buffer-relative lines. Used by
/// the parse benchmark and handy for tests.
///
/// # Errors
/// The first malformed row.
pub fn parse_bytes(
    bytes: &[u8],
    delimiter: Delimiter,
    nfields: usize,
    columns: &[usize],
) -> Result<Block> {
    let sel = Selection::headerless(PathBuf::new(), delimiter, nfields, columns.to_vec());
    let parsed = LineParser::new(&sel).parse(bytes, Vec::new());
    if let Some(e) = parsed.error {
        return Err(Error::input(
            Location::default().at(e.rel_line + 1, e.column as u64),
            e.message,
        ));
    }
    let mut block = parsed.block;
    block.first_line = 1;
    Ok(block)
}

struct LineParser {
    delimiter: Delimiter,
    nfields: usize,
    /// For every field, its output slot (or `usize::MAX` when not wanted).
    wanted: Vec<usize>,
    stride: usize,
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
    fn new(sel: &Selection) -> Self {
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
    fn parse(&self, bytes: &[u8], mut values: Vec<f64>) -> Parsed {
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

/// Which column holds time stamps ([`read_log`]).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum TimeColumn {
    /// A header column named `t`, `time`, `timestamp`, `time_s`, … or, in a
    /// file without header, a first column that is strictly increasing over
    /// the first rows when there is exactly one more column than values
    /// requested.
    #[default]
    Auto,
    /// No time column.
    Absent,
    /// A column by header name or 0-based index (as in a manifest).
    Named(String),
}

/// What [`read_log`] reads.
#[derive(Debug, Clone, Default)]
pub struct ColumnSpec {
    /// Value columns by header name or 0-based index (as in a manifest),
    /// in output order.
    /// `None`: all non-time columns in file order.
    pub columns: Option<Vec<String>>,
    /// The time column.
    pub time: TimeColumn,
    /// At most this many value columns when `columns` is `None`.
    pub max_values: usize,
}

/// The layout [`read_log`] found in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The file.
    pub path: PathBuf,
    /// Header names, when the file has a header.
    pub header: Option<Vec<String>>,
    /// Field separator.
    pub delimiter: Delimiter,
    /// Fields per line.
    pub n_fields: usize,
    /// Value columns: (0-based field index, name).
    pub values: Vec<(usize, String)>,
    /// Time column: (0-based field index, name), when present.
    pub time: Option<(usize, String)>,
    /// True when the time column was found by [`TimeColumn::Auto`].
    pub time_auto: bool,
}

/// Lines looked at to detect a log's layout.
const LAYOUT_LINES: usize = 50;

fn is_time_name(name: &str) -> bool {
    let n = name.trim().to_ascii_lowercase();
    matches!(
        n.as_str(),
        "t" | "time"
            | "timestamp"
            | "time_s"
            | "t_s"
            | "time(s)"
            | "time [s]"
            | "sec"
            | "seconds"
            | "t_gps_sow"
            | "gps_time"
            | "stamp"
    ) || n.starts_with("time_")
        || n.starts_with("timestamp")
}

/// A column by header name (case-insensitive) or 0-based field index (the
/// convention of a manifest's `columns`; its name, without a header, is
/// `column N` with N counted from 1 like an error's column).
fn resolve(
    key: &str,
    what: &str,
    header: Option<&Header>,
    n_fields: usize,
    path: &Path,
) -> Result<(usize, String)> {
    let k = key.trim();
    if let Some(h) = header {
        if let Some(i) = h.names.iter().position(|n| n.eq_ignore_ascii_case(k)) {
            return Ok((i, h.names[i].clone()));
        }
    }
    if let Ok(i) = k.parse::<usize>() {
        if i < n_fields {
            let name = header.map_or_else(|| format!("column {}", i + 1), |h| h.names[i].clone());
            return Ok((i, name));
        }
    }
    let (loc, known) = match header {
        Some(h) => (
            Location::file(path).line(h.line).with_field(k),
            format!(
                "expected a name in the header ({})",
                crate::error::echo(&h.names.join(", "))
            ),
        ),
        None => (
            Location::file(path).with_field(k),
            format!(
                "the file has no header: expected a 0-based index 0..{}",
                n_fields.saturating_sub(1)
            ),
        ),
    };
    Err(Error::input(
        loc,
        format!("{what} '{k}' not found: {known}"),
    ))
}

/// Read the numeric log at `path` (the format rules above; a header is
/// recognised as a first line with a cell that is not a finite number),
/// calling `row(layout, line, time, values)` for every data line (`line`
/// 1-based) in file order. `progress` gets the raw bytes read so far (from
/// the reading thread). Returns the layout and the number of rows.
///
/// # Errors
/// Unreadable file; no data line; a named column missing; a line with the
/// wrong number of fields; a cell that is not a finite number (the error
/// names file:line:column and the column's name); any error of `row`.
pub fn read_log(
    path: &Path,
    spec: &ColumnSpec,
    mut row: impl FnMut(&Layout, u64, Option<f64>, &[f64]) -> Result<()>,
    mut progress: impl FnMut(u64) + Send,
) -> Result<(Layout, u64)> {
    let first = preview(path, LAYOUT_LINES)?;
    let Some((line0_no, line0)) = first.first() else {
        return Err(Error::input(
            Location::file(path),
            "no data lines: expected one sample per line",
        ));
    };
    let delimiter = Delimiter::detect(line0);
    let cells = |l: &[u8], n: u64| -> Result<Vec<String>> {
        split_cells(&String::from_utf8_lossy(l), delimiter)
            .map_err(|(c, m)| Error::input(Location::file(path).at(n, c), m))
    };
    let fields = cells(line0, *line0_no)?;
    let header_line = fields
        .iter()
        .any(|f| number::parse_finite(f.as_bytes()).is_none());
    let header = header_line.then(|| Header {
        names: fields.clone(),
        line: *line0_no,
    });
    let n_fields = fields.len();
    let data_start = usize::from(header_line);
    if first.len() <= data_start {
        return Err(Error::input(
            Location::file(path),
            "only a header line, no samples: expected one sample per line",
        ));
    }
    let time_what = "time column";
    let (time, time_auto) = match &spec.time {
        TimeColumn::Absent => (None, false),
        TimeColumn::Named(k) => (
            Some(resolve(k, time_what, header.as_ref(), n_fields, path)?),
            false,
        ),
        TimeColumn::Auto => match &header {
            Some(h) => (
                h.names
                    .iter()
                    .position(|n| is_time_name(n))
                    .map(|i| (i, h.names[i].clone())),
                true,
            ),
            None => {
                let want = spec
                    .columns
                    .as_ref()
                    .map(|c| c.len())
                    .unwrap_or(spec.max_values);
                let mut col0 = Vec::new();
                for (n, l) in &first[data_start..] {
                    let f = cells(l, *n)?;
                    col0.push(f.first().and_then(|c| number::parse_finite(c.as_bytes())));
                }
                let increasing = col0.len() >= 3
                    && col0
                        .windows(2)
                        .all(|w| matches!(w, [Some(a), Some(b)] if b > a));
                if n_fields == want + 1 && increasing {
                    (Some((0, "column 1".to_string())), true)
                } else {
                    (None, true)
                }
            }
        },
    };
    let values: Vec<(usize, String)> = match &spec.columns {
        Some(keys) => keys
            .iter()
            .map(|k| resolve(k, "column", header.as_ref(), n_fields, path))
            .collect::<Result<_>>()?,
        None => {
            let all: Vec<(usize, String)> = (0..n_fields)
                .filter(|&i| time.as_ref().is_none_or(|t| t.0 != i))
                .map(|i| {
                    let name = header
                        .as_ref()
                        .map_or_else(|| format!("column {}", i + 1), |h| h.names[i].clone());
                    (i, name)
                })
                .collect();
            if all.len() > spec.max_values {
                return Err(Error::input(
                    Location::file(path).line(*line0_no),
                    format!(
                        "{} value columns ({}): expected at most {}; select the columns to read",
                        all.len(),
                        all.iter()
                            .map(|c| c.1.as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                        spec.max_values
                    ),
                ));
            }
            all
        }
    };
    if let Some(t) = &time {
        if let Some(v) = values.iter().find(|v| v.0 == t.0) {
            return Err(Error::input(
                Location::file(path).with_field(v.1.as_str()),
                format!(
                    "'{}' is the time column: expected it not to be a value column too",
                    v.1
                ),
            ));
        }
    }
    let mut columns: Vec<usize> = time.iter().map(|t| t.0).collect();
    columns.extend(values.iter().map(|v| v.0));
    let sel = match header.clone() {
        Some(h) => Selection::new(path, delimiter, h, columns),
        None => Selection::headerless(path, delimiter, n_fields, columns),
    };
    let layout = Layout {
        path: path.to_path_buf(),
        header: header.map(|h| h.names),
        delimiter,
        n_fields,
        values,
        time,
        time_auto,
    };
    let off = usize::from(layout.time.is_some());
    let mut rows = 0u64;
    let mut raw = 0u64;
    for_each_block(
        &sel,
        |b| {
            raw += b.len() as u64;
            progress(raw);
        },
        |block| {
            for (r, line) in block.lines().enumerate() {
                let v = block.row(r);
                let t = (off == 1).then(|| v[0]);
                row(&layout, line, t, &v[off..])?;
            }
            rows += block.rows() as u64;
            Ok(())
        },
    )?;
    Ok((layout, rows))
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write(dir: &Path, name: &str, text: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::File::create(&p).unwrap().write_all(text).unwrap();
        p
    }

    fn gzip(text: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(text).unwrap();
        e.finish().unwrap()
    }

    fn read_all(path: &Path, delimiter: Delimiter, cols: &[&str]) -> Result<Vec<Vec<f64>>> {
        let header = read_header(path, delimiter)?;
        let columns = cols
            .iter()
            .map(|c| header.names.iter().position(|n| n == c).unwrap())
            .collect();
        let sel = Selection::new(path, delimiter, header, columns);
        let mut rows = Vec::new();
        for_each_block(
            &sel,
            |_| {},
            |b| {
                for r in 0..b.rows() {
                    rows.push(b.row(r).to_vec());
                }
                Ok(())
            },
        )?;
        Ok(rows)
    }

    #[test]
    fn reads_selected_columns_in_order() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "a.csv",
            b"# comment\nt, a ,b\n0,1.5,2\n\n1, -3e2 ,4\r\n2,5,6",
        );
        let rows = read_all(&p, Delimiter::Comma, &["b", "a"]).unwrap();
        assert_eq!(
            rows,
            vec![vec![2.0, 1.5], vec![4.0, -300.0], vec![6.0, 5.0]]
        );
    }

    #[test]
    fn one_rule_for_comments_bom_quotes_crlf_and_gzip() {
        let d = tempfile::tempdir().unwrap();
        let text = b"\xEF\xBB\xBF# made by a logger\r\n% matlab\r\n  // c++\r\n\"t\" ,\"ax\"\r\n0,\"1.5\"\r\n  # x\r\n1 ,\t2.5\r\n%\r\n2,3\r\n";
        let want = vec![vec![0.0, 1.5], vec![1.0, 2.5], vec![2.0, 3.0]];
        // Plain, gzip named .csv, gzip named .gz: all the same.
        let plain = write(d.path(), "plain.csv", text);
        let renamed = write(d.path(), "renamed.csv", &gzip(text));
        let gz = write(d.path(), "log.csv.gz", &gzip(text));
        for p in [&plain, &renamed, &gz] {
            let h = read_header(p, Delimiter::Comma).unwrap();
            assert_eq!(h.names, ["t", "ax"]);
            assert_eq!(h.line, 4);
            assert_eq!(read_all(p, Delimiter::Comma, &["t", "ax"]).unwrap(), want);
        }
        // Line numbers survive comments: the bad cell is on line 9.
        let bad = write(
            d.path(),
            "bad.csv",
            b"\xEF\xBB\xBF# c\nt,ax\n0,1\n% c\n// c\n1,2\n#\n\n2,zz\n",
        );
        let e = read_all(&bad, Delimiter::Comma, &["ax"]).unwrap_err();
        assert!(e.to_string().contains("bad.csv:9:2: field 'ax'"), "{e}");
    }

    #[test]
    fn headerless_files_by_index() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "h.txt", b"# no header\n1 2 3\n  4\t5 6\n");
        let sel = Selection::headerless(&p, Delimiter::Whitespace, 3, vec![2, 0]);
        let mut rows = Vec::new();
        let mut lines = Vec::new();
        for_each_block(
            &sel,
            |_| {},
            |b| {
                lines.extend(b.lines());
                for r in 0..b.rows() {
                    rows.push(b.row(r).to_vec());
                }
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(rows, vec![vec![3.0, 1.0], vec![6.0, 4.0]]);
        assert_eq!(lines, vec![2, 3]);
        let p = write(d.path(), "r.txt", b"1 2 3\n4 5\n");
        let sel = Selection::headerless(&p, Delimiter::Whitespace, 3, vec![0]);
        let e = for_each_block(&sel, |_| {}, |_| Ok(())).unwrap_err();
        assert!(
            e.to_string().contains(
                "r.txt:2:3: field 'column 3': row has 2 field(s): expected 3 as in the first line"
            ),
            "{e}"
        );
    }

    #[test]
    fn whitespace_delimited() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "a.txt", b"t x y\n  1   2\t3\n4 5 6\n");
        let rows = read_all(&p, Delimiter::Whitespace, &["t", "y"]).unwrap();
        assert_eq!(rows, vec![vec![1.0, 3.0], vec![4.0, 6.0]]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "a.csv", b"t,a\n0,1\n\n1,x\n");
        let e = read_all(&p, Delimiter::Comma, &["t", "a"]).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("a.csv:4:2: field 'a'"), "{s}");
        let p = write(d.path(), "b.csv", b"t,a\n0,1\n1\n");
        let s = read_all(&p, Delimiter::Comma, &["t"])
            .unwrap_err()
            .to_string();
        assert!(s.contains("b.csv:3:"), "{s}");
        let p = write(d.path(), "c.csv", b"t,a\n0,inf\n");
        let s = read_all(&p, Delimiter::Comma, &["a"])
            .unwrap_err()
            .to_string();
        assert!(s.contains("c.csv:2:2") && s.contains("not finite"), "{s}");
    }

    #[test]
    fn long_lines_are_refused_with_their_line_number() {
        let d = tempfile::tempdir().unwrap();
        let mut text = b"t,a\n0,1\n1,2\n".to_vec();
        text.extend(std::iter::repeat_n(b'7', MAX_LINE_BYTES + 10));
        text.extend_from_slice(b",1\n2,3\n");
        let p = write(d.path(), "long.csv", &text);
        let e = read_all(&p, Delimiter::Comma, &["a"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("long.csv:4: line longer than 1 MiB"), "{e}");
        // In the header too.
        let mut text = b"# c\n".to_vec();
        text.extend(std::iter::repeat_n(b'a', MAX_LINE_BYTES + 10));
        let p = write(d.path(), "longh.csv", &text);
        let e = read_header(&p, Delimiter::Comma).unwrap_err().to_string();
        assert!(e.contains("longh.csv:2: line longer than 1 MiB"), "{e}");
        // Exactly at the limit is fine, across a block boundary.
        let mut text = b"a\n".to_vec();
        text.extend(std::iter::repeat_n(b'0', BLOCK_BYTES - 10));
        text.push(b'\n');
        text.extend(std::iter::repeat_n(b'0', MAX_LINE_BYTES - 1));
        text.extend_from_slice(b"5\n");
        let p = write(d.path(), "edge.csv", &text);
        let rows = read_all(&p, Delimiter::Comma, &["a"]).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1], vec![5.0]);
    }

    #[test]
    fn cells_split_by_the_format_rules() {
        let s = |l: &str, d| split_cells(l, d).unwrap();
        assert_eq!(s(" a , \"b,c\" ,d", Delimiter::Comma), ["a", "b,c", "d"]);
        assert_eq!(s("50°27'00\",x", Delimiter::Comma), ["50°27'00\"", "x"]);
        assert_eq!(
            s("\"say \"\"hi\"\"\";2", Delimiter::Semicolon),
            ["say \"hi\"", "2"]
        );
        assert_eq!(s("a,,b,", Delimiter::Comma), ["a", "", "b", ""]);
        assert_eq!(s("  a \t b  ", Delimiter::Whitespace), ["a", "b"]);
        assert_eq!(s("a\t\tb", Delimiter::Tab), ["a", "", "b"]);
        assert_eq!(s("", Delimiter::Comma), Vec::<String>::new());
        assert!(split_cells("\"open,b", Delimiter::Comma).is_err());
        assert!(split_cells("\"a\"b,c", Delimiter::Comma).is_err());
        assert_eq!(Delimiter::detect(b"a;b"), Delimiter::Semicolon);
        assert_eq!(Delimiter::detect(b"a\tb"), Delimiter::Tab);
        assert_eq!(Delimiter::detect(b"a b\tc"), Delimiter::Whitespace);
        assert!(is_comment(b"  // x") && is_comment(b"%") && is_comment(b" \r\n"));
        assert!(!is_comment(b"/5") && !is_comment(b"-1"));
    }

    #[test]
    fn block_lines_walk_the_skipped_lines() {
        let block = parse_bytes(b"1\n#\n\n2\n3\n%\n4\n", Delimiter::Comma, 1, &[0]).unwrap();
        let lines: Vec<u64> = block.lines().collect();
        assert_eq!(lines, vec![1, 4, 5, 7]);
        assert!((0..block.rows()).all(|r| block.line_of(r) == lines[r]));
    }

    #[test]
    fn many_blocks_keep_order_and_line_numbers() {
        let d = tempfile::tempdir().unwrap();
        let mut text = String::from("i,v\n");
        let n = 300_000;
        for i in 0..n {
            text.push_str(&format!("{i},{}.25\n", i % 97));
        }
        text.push_str("300000,oops\n");
        let p = write(d.path(), "big.csv", text.as_bytes());
        let s = read_all(&p, Delimiter::Comma, &["i"]).unwrap();
        assert_eq!(s.len(), n + 1);
        assert!(s.iter().enumerate().all(|(k, r)| r[0] == k as f64));
        let e = read_all(&p, Delimiter::Comma, &["i", "v"])
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("big.csv:{}:2", n + 2)), "{e}");
    }

    #[test]
    fn log_layout_detection() {
        let d = tempfile::tempdir().unwrap();
        // Headerless with an increasing first column: time.
        let mut text = String::from("% exported\n");
        for i in 0..10 {
            text.push_str(&format!("{}\t{}\t{}\n", i as f64 * 0.1, i, 2 * i));
        }
        let p = write(d.path(), "l.tsv", text.as_bytes());
        let spec = ColumnSpec {
            columns: None,
            time: TimeColumn::Auto,
            max_values: 2,
        };
        let mut seen = Vec::new();
        let (layout, rows) = read_log(
            &p,
            &spec,
            |_, line, t, v| {
                seen.push((line, t, v.to_vec()));
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        assert_eq!(rows, 10);
        assert_eq!(layout.delimiter, Delimiter::Tab);
        assert_eq!(layout.time, Some((0, "column 1".into())));
        assert_eq!(seen[3], (5, Some(0.30000000000000004), vec![3.0, 6.0]));
        // A quoted header; columns by name, time by name.
        let p = write(
            d.path(),
            "q.csv",
            b"\"time\",\"gx\",\"ax\"\n0,1,2\n1,3,4\n2,5,6\n",
        );
        let spec = ColumnSpec {
            columns: Some(vec!["ax".into()]),
            time: TimeColumn::Auto,
            max_values: 6,
        };
        let mut vals = Vec::new();
        let (layout, _) = read_log(
            &p,
            &spec,
            |_, _, t, v| {
                vals.push((t.unwrap(), v[0]));
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        assert_eq!(
            layout.header.as_deref(),
            Some(&["time".to_string(), "gx".into(), "ax".into()][..])
        );
        assert_eq!(vals, vec![(0.0, 2.0), (1.0, 4.0), (2.0, 6.0)]);
        // A missing column names the file, the header line and the key.
        let spec = ColumnSpec {
            columns: Some(vec!["gz".into()]),
            ..spec
        };
        let e = read_log(&p, &spec, |_, _, _, _| Ok(()), |_| {})
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("q.csv:1: field 'gz': column 'gz' not found"),
            "{e}"
        );
    }
}
