//! A numeric log's layout, found from its first lines: the delimiter, a
//! header (a first line with a cell that is not a finite number), the time
//! column (a conventional name such as `t` or `time_s`, or a strictly
//! increasing first column) and the value columns; then [`read_log`]
//! streams the rows through the block reader. Values and times are
//! returned as written (seconds by convention, no conversion).

use super::block::{for_each_block, Selection};
use super::header::{preview, Header};
use super::rules::{split_cells, Delimiter};
use crate::error::{Error, Location, Result};
use crate::io::number;
use std::path::{Path, PathBuf};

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

/// The first lines of a log and what they say about it: the delimiter, a
/// header (a first line with a cell that is not a finite number) and the
/// number of fields.
struct FirstLines {
    /// Up to [`LAYOUT_LINES`] lines that are not comments: `(line, bytes)`.
    lines: Vec<(u64, Vec<u8>)>,
    delimiter: Delimiter,
    header: Option<Header>,
    n_fields: usize,
    /// Index in `lines` of the first data line (1 after a header).
    data_start: usize,
}

impl FirstLines {
    /// Step 1 of [`read_log`]: read and classify the first lines.
    fn read(path: &Path) -> Result<FirstLines> {
        let lines = preview(path, LAYOUT_LINES)?;
        let Some((line0_no, line0)) = lines.first() else {
            return Err(Error::input(
                Location::file(path),
                "no data lines: expected one sample per line",
            ));
        };
        let delimiter = Delimiter::detect(line0);
        let fields = cells_of(line0, *line0_no, delimiter, path)?;
        let header_line = fields
            .iter()
            .any(|f| number::parse_finite(f.as_bytes()).is_none());
        let header = header_line.then(|| Header {
            names: fields.clone(),
            line: *line0_no,
        });
        let n_fields = fields.len();
        let data_start = usize::from(header_line);
        if lines.len() <= data_start {
            return Err(Error::input(
                Location::file(path),
                "only a header line, no samples: expected one sample per line",
            ));
        }
        Ok(FirstLines {
            lines,
            delimiter,
            header,
            n_fields,
            data_start,
        })
    }

    /// 1-based line of the first line that is not a comment.
    fn line0(&self) -> u64 {
        self.lines[0].0
    }

    /// Step 2 of [`read_log`]: the time column `(field, name)` and whether
    /// [`TimeColumn::Auto`] found it (a conventional name in the header;
    /// without a header, a strictly increasing first column when there is
    /// exactly one field more than values wanted).
    fn time_column(
        &self,
        spec: &ColumnSpec,
        path: &Path,
    ) -> Result<(Option<(usize, String)>, bool)> {
        let time_what = "time column";
        Ok(match &spec.time {
            TimeColumn::Absent => (None, false),
            TimeColumn::Named(k) => (
                Some(resolve(
                    k,
                    time_what,
                    self.header.as_ref(),
                    self.n_fields,
                    path,
                )?),
                false,
            ),
            TimeColumn::Auto => match &self.header {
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
                    for (n, l) in &self.lines[self.data_start..] {
                        let f = cells_of(l, *n, self.delimiter, path)?;
                        col0.push(f.first().and_then(|c| number::parse_finite(c.as_bytes())));
                    }
                    let increasing = col0.len() >= 3
                        && col0
                            .windows(2)
                            .all(|w| matches!(w, [Some(a), Some(b)] if b > a));
                    if self.n_fields == want + 1 && increasing {
                        (Some((0, "column 1".to_string())), true)
                    } else {
                        (None, true)
                    }
                }
            },
        })
    }

    /// Step 3 of [`read_log`]: the value columns `(field, name)`, the
    /// requested ones or every non-time column (at most
    /// `spec.max_values`); none of them the time column.
    fn value_columns(
        &self,
        spec: &ColumnSpec,
        time: Option<&(usize, String)>,
        path: &Path,
    ) -> Result<Vec<(usize, String)>> {
        let header = &self.header;
        let n_fields = self.n_fields;
        let values: Vec<(usize, String)> = match &spec.columns {
            Some(keys) => keys
                .iter()
                .map(|k| resolve(k, "column", header.as_ref(), n_fields, path))
                .collect::<Result<_>>()?,
            None => {
                let all: Vec<(usize, String)> = (0..n_fields)
                    .filter(|&i| time.is_none_or(|t| t.0 != i))
                    .map(|i| {
                        let name = header
                            .as_ref()
                            .map_or_else(|| format!("column {}", i + 1), |h| h.names[i].clone());
                        (i, name)
                    })
                    .collect();
                if all.len() > spec.max_values {
                    return Err(Error::input(
                        Location::file(path).line(self.line0()),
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
        if let Some(t) = time {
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
        Ok(values)
    }
}

/// The cells of line `line_no` of a log by the format rules.
fn cells_of(line: &[u8], line_no: u64, delimiter: Delimiter, path: &Path) -> Result<Vec<String>> {
    split_cells(&String::from_utf8_lossy(line), delimiter)
        .map_err(|(c, m)| Error::input(Location::file(path).at(line_no, c), m))
}

/// Read the numeric log at `path` (the format rules above; a header is
/// recognised as a first line with a cell that is not a finite number),
/// calling `row(layout, line, time, values)` for every data line (`line`
/// 1-based) in file order. `progress` gets the raw bytes read so far (from
/// the reading thread). Returns the layout and the number of rows.
///
/// Steps: the first lines (`FirstLines::read`), the time column
/// (`FirstLines::time_column`), the value columns
/// (`FirstLines::value_columns`), then the rows through
/// [`for_each_block`].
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
    let first = FirstLines::read(path)?;
    let (time, time_auto) = first.time_column(spec, path)?;
    let values = first.value_columns(spec, time.as_ref(), path)?;
    let FirstLines {
        delimiter,
        header,
        n_fields,
        ..
    } = first;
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
