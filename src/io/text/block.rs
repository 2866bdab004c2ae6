//! The parallel block reader: one thread reads (and decompresses) blocks
//! of [`BLOCK_BYTES`] cut at a line end, parsing threads turn alternate
//! blocks into row-major `f64` buffers of the selected columns, and the
//! caller consumes them in file order. Queues are bounded and buffers
//! reused, so memory does not depend on the file's length. Values are
//! returned as written (no unit conversion).

use super::cells::LineParser;
use super::rules::{strip_line_end, too_long_message, Delimiter, BOM};
use super::{Header, BLOCK_BYTES, MAX_LINE_BYTES};
use crate::error::{Error, Location, Result};
use crate::io::open;
use std::io::Read;
use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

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
    /// The `columns` of a file with a header (from [`read_header`](super::read_header)).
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
    pub(super) skipped: Vec<u32>,
    /// With a label field: per row, an index into `label_texts`.
    pub(super) labels: Vec<u32>,
    /// The distinct labels of this block, in order of first appearance.
    pub(super) label_texts: Vec<String>,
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
pub(super) struct CellError {
    pub(super) rel_line: u64,
    /// 1-based; 0 for an error about the whole line.
    pub(super) column: usize,
    pub(super) message: String,
}

enum Job {
    Lines(Vec<u8>),
    /// The next line is longer than [`MAX_LINE_BYTES`].
    TooLong,
}

pub(super) struct Parsed {
    pub(super) block: Block,
    pub(super) lines: u64,
    pub(super) error: Option<CellError>,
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
