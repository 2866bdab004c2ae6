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
//!
//! # Files, by concern
//! * `rules`: the line, comment, delimiter and cell rules ([`Delimiter`],
//!   [`is_comment`], [`split_cells`], [`records`]).
//! * `header`: the first lines of a file ([`Header`], [`preview`],
//!   [`read_header`], [`count_fields`]).
//! * `block`: the parallel block reader ([`Selection`], [`Block`],
//!   [`for_each_block`], [`parse_bytes`]).
//! * `cells`: the numeric cell parser the parsing threads run on each
//!   block (the hot loop).
//! * `layout`: a numeric log's layout, its time column found by name or by
//!   increasing values ([`read_log`], [`TimeColumn`], [`Layout`]).

mod block;
mod cells;
mod header;
mod layout;
mod rules;
#[cfg(test)]
mod tests;

pub use block::{for_each_block, parse_bytes, with_parse_workers, Block, Selection};
pub use header::{
    count_fields, count_fields_after, preview, preview_after, read_header, read_header_after,
    Header,
};
pub use layout::{read_log, ColumnSpec, Layout, TimeColumn};
pub use rules::{is_comment, records, split_cells, Delimiter};

/// Size of one read block, bytes.
pub const BLOCK_BYTES: usize = 1 << 20;

/// Longest accepted line, bytes (without its line end). A longer line is
/// an [`Error::Input`](crate::error::Error::Input) naming its line number.
pub const MAX_LINE_BYTES: usize = 1 << 20;
