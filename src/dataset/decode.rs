//! How the samples of one file become SI per-sample values: the channel
//! decoding of the manifest (unit × counts scale, increment or rate,
//! saturation), the per-file column plan, and the row decoder with its
//! checks (time stamps monotonic and without gaps, saturation).

// Channel-indexed numerics read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::accumulate::CHANNELS;
use super::manifest::{ChannelSpec, ColumnRef, Manifest, OutputKind, SampleFormat};
use super::{manifest_loc, ManifestText};
use crate::error::{Error, Location, Result};
use crate::geo::units::{angle_increment_to_rad, velocity_increment_to_m_s, AccelUnit, RateUnit};
use crate::io::number_format::fixed;
use crate::io::text::{self, Block, Delimiter, Selection};
use crate::io::{binary, ros};
use std::path::Path;

/// The longest interval an increment sample is assumed to span when the
/// manifest gives no `rate_hz` (for the physical bound of increments), s.
pub(super) const LONGEST_INCREMENT_S: f64 = 10.0;

/// How one triad's values become SI per-sample values.
#[derive(Debug, Clone, Copy)]
pub(super) struct ChannelDecode {
    /// Multiply the raw value by this (counts_scale × unit factor).
    pub(super) factor: f64,
    /// Subtract this from the raw value first (`counts_offset`), raw units.
    pub(super) offset: f64,
    /// Increment output (divide by the sample interval at the end).
    pub(super) increment: bool,
    /// Saturation limit in raw units (|raw| ≥ limit is clipped).
    pub(super) saturation_raw: Option<f64>,
}

pub(super) fn decode_spec(
    spec: &ChannelSpec,
    gyro: bool,
    needs_columns: bool,
    mt: &ManifestText,
) -> Result<ChannelDecode> {
    let table = if gyro { "gyro" } else { "accel" };
    if spec.absent {
        // An absent triad needs no other key: nothing of it is decoded.
        return Ok(ChannelDecode {
            factor: 0.0,
            offset: 0.0,
            increment: false,
            saturation_raw: None,
        });
    }
    let loc = || manifest_loc(mt, table, "unit");
    let u = spec.unit.trim();
    if u.is_empty() {
        return Err(Error::input(
            manifest_loc(mt, table, "absent").with_field(format!("{table}.unit")),
            format!("missing: expected the unit of the {table} values (or absent = true)"),
        ));
    }
    let unit_factor = match (gyro, spec.output) {
        (true, OutputKind::Rate) => u
            .parse::<RateUnit>()
            .map_err(|m| Error::input(loc(), m))?
            .to_rad_s(),
        (true, OutputKind::Increment) => {
            angle_increment_to_rad(u).map_err(|m| Error::input(loc(), m))?
        }
        (false, OutputKind::Rate) => u
            .parse::<AccelUnit>()
            .map_err(|m| Error::input(loc(), m))?
            .to_m_s2(),
        (false, OutputKind::Increment) => {
            velocity_increment_to_m_s(u).map_err(|m| Error::input(loc(), m))?
        }
    };
    let scale = match spec.counts_scale {
        Some(s) if !(s.is_finite() && s != 0.0) => {
            return Err(Error::input(
                manifest_loc(mt, table, "counts_scale"),
                format!("counts_scale {s} is not usable: expected a finite, non-zero number"),
            ))
        }
        Some(s) => s,
        None => 1.0,
    };
    let saturation_raw = match spec.saturation {
        Some(s) if !(s.is_finite() && s > 0.0) => {
            return Err(Error::input(
                manifest_loc(mt, table, "saturation"),
                format!(
                    "saturation {s} is not usable: expected a positive number in '{}'",
                    spec.unit
                ),
            ))
        }
        Some(s) => Some(s / scale.abs()),
        None => None,
    };
    if needs_columns && !spec.absent && spec.columns.len() != 3 {
        return Err(Error::input(
            manifest_loc(mt, table, "columns"),
            format!(
                "{} column name(s) given: expected three (x, y, z), or absent = true",
                spec.columns.len()
            ),
        ));
    }
    let offset = match spec.counts_offset {
        Some(o) if !o.is_finite() => {
            return Err(Error::input(
                manifest_loc(mt, table, "counts_offset"),
                format!("counts_offset {o} is not usable: expected a finite number of counts"),
            ))
        }
        Some(o) => o,
        None => 0.0,
    };
    Ok(ChannelDecode {
        factor: scale * unit_factor,
        offset,
        increment: spec.output == OutputKind::Increment,
        saturation_raw,
    })
}

/// The manifest's `samples.delimiter` (default `,`).
pub(super) fn manifest_delimiter(value: Option<&str>) -> std::result::Result<Delimiter, String> {
    value.map_or(Ok(Delimiter::Comma), Delimiter::from_name)
}

/// Which triads a sample file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Triads {
    /// Gyro and accelerometer (one file for the whole recording).
    Both,
    /// The gyro only (its own `[gyro] file`).
    Gyro,
    /// The accelerometer only (its own `[accel] file`).
    Accel,
}

/// The per-file plan: which columns feed which channel.
pub(super) struct FilePlan {
    pub(super) sel: Selection,
    /// 1-based line of the header (0 for a file without one).
    pub(super) header_line: u64,
    /// Output slot of the time column (always slot 0 when present).
    pub(super) has_time: bool,
    /// For each of the 6 channels, its slot in the row (None = absent).
    pub(super) slots: [Option<usize>; CHANNELS],
    pub(super) names: [String; CHANNELS],
    pub(super) time_name: Option<String>,
    /// Where the blocks come from.
    pub(super) source: Source,
}

/// Lines of a text file searched for the real header when the first one
/// lacks a declared column (a preamble).
pub(super) const PREAMBLE_LINES: usize = 20;

impl FilePlan {
    /// The ROS recording of this plan, once streamed.
    pub(super) fn recording(&self) -> Option<super::Recording> {
        let Source::Ros(r) = &self.source else {
            return None;
        };
        let summary = r
            .summary
            .lock()
            .ok()
            .and_then(|g| g.clone())
            .unwrap_or_default();
        Some(super::Recording {
            format: r.format,
            file: self.sel.path.clone(),
            topic: r.topic.name.clone(),
            message_type: r.topic.msg_type.clone(),
            messages: summary.messages,
            frame_ids: summary.frame_ids,
            time: match r.time {
                ros::TimeSource::Header => "header",
                ros::TimeSource::Receive => "receive",
            }
            .to_string(),
            topics: r.topics.clone(),
        })
    }

    /// Stream the plan's blocks in file order (text, binary records or a
    /// ROS topic), `on_raw` seeing the raw bytes.
    pub(super) fn for_each_block(
        &self,
        on_raw: impl FnMut(&[u8]) + Send,
        consume: impl FnMut(&Block) -> Result<()>,
    ) -> Result<()> {
        match &self.source {
            Source::Text => text::for_each_block(&self.sel, on_raw, consume),
            Source::Binary(layout) => {
                binary::for_each_block(&self.sel.path, layout, &self.sel.columns, on_raw, consume)
            }
            Source::Ros(r) => {
                let summary = ros::for_each_block(
                    &self.sel.path,
                    r.format,
                    &r.topic.name,
                    r.time,
                    on_raw,
                    consume,
                )?;
                if let Ok(mut g) = r.summary.lock() {
                    *g = Some(summary);
                }
                Ok(())
            }
        }
    }
}

/// How a text sample file is read: delimiter, header, preamble.
#[derive(Debug, Clone, Copy)]
pub(super) struct TextSettings {
    pub(super) delimiter: Delimiter,
    pub(super) header: bool,
    pub(super) skip_lines: u64,
}

/// Where a plan's blocks come from.
pub(super) enum Source {
    /// Delimited text ([`crate::io::text`]).
    Text,
    /// Fixed-size binary records ([`crate::io::binary`]).
    Binary(binary::RecordLayout),
    /// A `sensor_msgs/Imu` topic of a ROS recording ([`crate::io::ros`]).
    Ros(RosPlan),
}

/// A ROS recording's topic, and what streaming it found.
pub(super) struct RosPlan {
    pub(super) format: ros::RosFormat,
    pub(super) topic: ros::TopicInfo,
    pub(super) topics: Vec<ros::TopicInfo>,
    pub(super) time: ros::TimeSource,
    pub(super) summary: std::sync::Mutex<Option<ros::ImuSummary>>,
}

pub(super) struct Context {
    pub(super) mt: ManifestText,
    /// Text settings of `samples` (one log), `[gyro]` and `[accel]` files.
    pub(super) text: [TextSettings; 3],
    /// `samples.format`, `auto` resolved per file.
    pub(super) format: SampleFormat,
    pub(super) gyro: ChannelDecode,
    pub(super) accel: ChannelDecode,
    pub(super) gyro_present: bool,
    pub(super) rate_hz: Option<f64>,
    pub(super) manifest: Manifest,
    /// The grade of the magnitude checks (`--grade`, else the manifest's).
    pub(super) grade: Option<crate::latitude::estimate::Grade>,
}

/// Where a file's columns are: by header name, or by index in rows of
/// `nfields` fields (no header).
enum Columns {
    Header(text::Header),
    Indexed(usize),
}

impl Context {
    /// The text settings of a file holding `which`.
    pub(super) fn text_of(&self, which: Triads) -> TextSettings {
        match which {
            Triads::Both => self.text[0],
            Triads::Gyro => self.text[1],
            Triads::Accel => self.text[2],
        }
    }

    /// The time column of a file holding `which` (a triad's own
    /// `time_column` before `samples.time_column`), with the manifest
    /// table it was given in.
    pub(super) fn time_column(&self, which: Triads) -> Option<(&ColumnRef, &'static str)> {
        let own = match which {
            Triads::Both => None,
            Triads::Gyro => self.manifest.gyro.time_column.as_ref().map(|c| (c, "gyro")),
            Triads::Accel => self
                .manifest
                .accel
                .time_column
                .as_ref()
                .map(|c| (c, "accel")),
        };
        own.or_else(|| {
            self.manifest
                .samples
                .time_column
                .as_ref()
                .map(|c| (c, "samples"))
        })
    }

    /// The plan of a file holding `which` triads (and, with
    /// `label_column`, the label field of column segmentation).
    pub(super) fn plan(&self, path: &Path, which: Triads, with_label: bool) -> Result<FilePlan> {
        let format = match self.format {
            SampleFormat::Auto => match ros::detect(path)? {
                Some((ros::RosFormat::Ros1, _)) => SampleFormat::Ros1,
                Some((ros::RosFormat::Ros2, _)) => SampleFormat::Ros2,
                Some((ros::RosFormat::Mcap, _)) => SampleFormat::Mcap,
                None => SampleFormat::Text,
            },
            f => f,
        };
        match format {
            SampleFormat::Ros1 | SampleFormat::Ros2 | SampleFormat::Mcap => {
                return self.ros_plan(path, format, which, with_label)
            }
            SampleFormat::Binary => return self.binary_plan(path, which, with_label),
            SampleFormat::Text | SampleFormat::Auto => {}
        }
        let ts = self.text_of(which);
        let cols = if ts.header {
            let h = text::read_header_after(path, ts.delimiter, ts.skip_lines)?;
            self.check_preamble(path, &h, ts, which)?;
            Columns::Header(h)
        } else {
            Columns::Indexed(text::count_fields_after(path, ts.delimiter, ts.skip_lines)?.1)
        };
        let mut columns = Vec::new();
        let time = self.time_column(which);
        let mut time_name = None;
        if let Some((t, table)) = time {
            let (idx, name) =
                self.column_index(&cols, t, path, ts.delimiter, table, "time_column")?;
            columns.push(idx);
            time_name = Some(name);
        }
        let mut slots = [None; CHANNELS];
        let mut names: [String; CHANNELS] = Default::default();
        for (first, spec, table) in [
            (0usize, &self.manifest.gyro, "gyro"),
            (3, &self.manifest.accel, "accel"),
        ] {
            let wanted = match which {
                Triads::Both => true,
                Triads::Gyro => first == 0,
                Triads::Accel => first == 3,
            };
            if spec.absent || !wanted {
                continue;
            }
            for (a, cref) in spec.columns.iter().enumerate() {
                let (idx, name) =
                    self.column_index(&cols, cref, path, ts.delimiter, table, "columns")?;
                if columns.contains(&idx) {
                    return Err(Error::input(
                        manifest_loc(&self.mt, table, "columns").with_field(name.as_str()),
                        format!(
                            "column '{name}' is used twice: expected a distinct column per axis"
                        ),
                    ));
                }
                slots[first + a] = Some(columns.len());
                names[first + a] = name;
                columns.push(idx);
            }
        }
        let label = match (&self.manifest.samples.label_column, with_label) {
            (Some(l), true) => {
                let (idx, name) =
                    self.column_index(&cols, l, path, ts.delimiter, "samples", "label_column")?;
                if columns.contains(&idx) {
                    return Err(Error::input(
                        manifest_loc(&self.mt, "samples", "label_column"),
                        format!(
                            "column '{name}' is also a time or value column: expected a column of text labels"
                        ),
                    ));
                }
                Some(idx)
            }
            _ => None,
        };
        let (sel, header_line) = match cols {
            Columns::Header(h) => {
                let line = h.line;
                (Selection::new(path, ts.delimiter, h, columns), line)
            }
            Columns::Indexed(n) => (
                Selection::headerless(path, ts.delimiter, n, columns).skipping(ts.skip_lines),
                ts.skip_lines,
            ),
        };
        let sel = match label {
            Some(l) => sel.with_label(l),
            None => sel,
        };
        Ok(FilePlan {
            header_line,
            sel,
            has_time: time.is_some(),
            slots,
            names,
            time_name,
            source: Source::Text,
        })
    }

    /// The header lacks a declared column but a later line of the first
    /// [`PREAMBLE_LINES`] has all of them: a preamble; the error names that
    /// line and the `skip_lines` that reads it as the header.
    fn check_preamble(
        &self,
        path: &Path,
        h: &text::Header,
        ts: TextSettings,
        which: Triads,
    ) -> Result<()> {
        let mut refs: Vec<&ColumnRef> = Vec::new();
        if let Some((t, _)) = self.time_column(which) {
            refs.push(t);
        }
        for (first, spec) in [(0usize, &self.manifest.gyro), (3, &self.manifest.accel)] {
            let in_file = match which {
                Triads::Both => true,
                Triads::Gyro => first == 0,
                Triads::Accel => first == 3,
            };
            if in_file && !spec.absent {
                refs.extend(spec.columns.iter());
            }
        }
        let wanted: Vec<&str> = refs
            .iter()
            .filter_map(|c| match c {
                ColumnRef::Name(n) => Some(n.as_str()),
                ColumnRef::Index(_) => None,
            })
            .collect();
        let Some(missing) = wanted.iter().find(|w| !h.names.iter().any(|n| n == *w)) else {
            return Ok(());
        };
        for (line, bytes) in text::preview_after(path, h.line, PREAMBLE_LINES)? {
            if line > PREAMBLE_LINES as u64 + ts.skip_lines {
                break;
            }
            let cells = text::split_cells(&String::from_utf8_lossy(&bytes), ts.delimiter)
                .unwrap_or_default();
            if wanted.iter().all(|w| cells.iter().any(|c| c == w)) {
                let table = match which {
                    Triads::Both => "samples",
                    Triads::Gyro => "gyro",
                    Triads::Accel => "accel",
                };
                return Err(Error::input(
                    Location::file(path).line(h.line).with_field(*missing),
                    format!(
                        "missing column '{missing}': the header (line {}) has {}, but line {line} has all the declared columns: a preamble? expected skip_lines = {} in [{table}]",
                        h.line,
                        h.names.join(", "),
                        line - 1
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The plan of a ROS recording: the `sensor_msgs/Imu` topic's
    /// angular velocity and linear acceleration, with the time stamp.
    fn ros_plan(
        &self,
        path: &Path,
        format: SampleFormat,
        which: Triads,
        with_label: bool,
    ) -> Result<FilePlan> {
        let s = &self.manifest.samples;
        if which != Triads::Both || with_label {
            return Err(Error::input(
                manifest_loc(&self.mt, "samples", "format"),
                "a ROS recording holds both triads in one topic: expected samples.file (not a file per triad) and no label column",
            ));
        }
        let rf = match format {
            SampleFormat::Ros1 => ros::RosFormat::Ros1,
            SampleFormat::Ros2 => ros::RosFormat::Ros2,
            _ => ros::RosFormat::Mcap,
        };
        let file = ros::storage_file(path)?;
        if let Some((found, _)) = ros::detect(&file)? {
            if found != rf {
                return Err(Error::input(
                    manifest_loc(&self.mt, "samples", "format"),
                    format!(
                        "format = \"{}\" but {} is a {} recording: expected format = \"{}\" (or \"auto\")",
                        rf.name(),
                        file.display(),
                        found.name(),
                        found.name()
                    ),
                ));
            }
        }
        let topics = ros::topics(&file, rf)?;
        let loc = if s.topic.is_some() {
            manifest_loc(&self.mt, "samples", "topic")
        } else {
            manifest_loc(&self.mt, "samples", "format").with_field("samples.topic")
        };
        let topic = ros::check_topic(&topics, s.topic.as_deref(), &file, loc)?.clone();
        let time = match s.time.unwrap_or_default() {
            super::manifest::TimeSource::Header => ros::TimeSource::Header,
            super::manifest::TimeSource::Receive => ros::TimeSource::Receive,
        };
        let mut slots = [None; CHANNELS];
        let mut names: [String; CHANNELS] = Default::default();
        for c in 0..CHANNELS {
            if c >= 3 || !self.manifest.gyro.absent {
                slots[c] = Some(c + 1);
                names[c] = ros::VALUE_NAMES[c].to_string();
            }
        }
        Ok(FilePlan {
            sel: Selection::headerless(
                &file,
                Delimiter::Comma,
                ros::STRIDE,
                (0..ros::STRIDE).collect(),
            ),
            header_line: 0,
            has_time: true,
            slots,
            names,
            time_name: Some(
                match time {
                    ros::TimeSource::Header => "header.stamp",
                    ros::TimeSource::Receive => "receive time",
                }
                .to_string(),
            ),
            source: Source::Ros(RosPlan {
                format: rf,
                topic,
                topics,
                time,
                summary: std::sync::Mutex::new(None),
            }),
        })
    }

    /// The plan of a binary record file: fields by 0-based index.
    fn binary_plan(&self, path: &Path, which: Triads, with_label: bool) -> Result<FilePlan> {
        let s = &self.manifest.samples;
        if with_label {
            return Err(Error::input(
                manifest_loc(&self.mt, "samples", "label_column"),
                "binary records have no text column: expected segmentation other than \"column\"",
            ));
        }
        let Some(record) = &s.record else {
            return Err(Error::input(
                manifest_loc(&self.mt, "samples", "format").with_field("samples.record"),
                "missing: format = \"binary\" needs record = [\"f64\", …], one type per field",
            ));
        };
        let mut fields = Vec::new();
        for f in record {
            fields.push(
                binary::FieldType::from_name(f)
                    .map_err(|m| Error::input(manifest_loc(&self.mt, "samples", "record"), m))?,
            );
        }
        let big_endian = match s.byte_order.as_deref().map(str::trim) {
            None | Some("little") => false,
            Some("big") => true,
            Some(other) => {
                return Err(Error::input(
                    manifest_loc(&self.mt, "samples", "byte_order"),
                    format!("byte order '{other}': expected \"little\" or \"big\""),
                ))
            }
        };
        let n = fields.len();
        let field = |c: &ColumnRef, table: &str, key: &str| -> Result<usize> {
            match c {
                ColumnRef::Index(i) if *i < n => Ok(*i),
                ColumnRef::Index(i) => Err(Error::input(
                    manifest_loc(&self.mt, table, key),
                    format!("field {i} is out of range: a record has {n} fields, expected an index from 0 to {}", n.saturating_sub(1)),
                )),
                ColumnRef::Name(name) => Err(Error::input(
                    manifest_loc(&self.mt, table, key),
                    format!("column name '{name}' given but binary records have no header: expected a 0-based field index"),
                )),
            }
        };
        let mut columns = Vec::new();
        let mut time_name = None;
        let time = self.time_column(which);
        if let Some((t, table)) = time {
            let i = field(t, table, "time_column")?;
            columns.push(i);
            time_name = Some(format!("field {i}"));
        }
        let mut slots = [None; CHANNELS];
        let mut names: [String; CHANNELS] = Default::default();
        for (first, spec, table) in [
            (0usize, &self.manifest.gyro, "gyro"),
            (3, &self.manifest.accel, "accel"),
        ] {
            let wanted = match which {
                Triads::Both => true,
                Triads::Gyro => first == 0,
                Triads::Accel => first == 3,
            };
            if spec.absent || !wanted {
                continue;
            }
            for (a, cref) in spec.columns.iter().enumerate() {
                let i = field(cref, table, "columns")?;
                if columns.contains(&i) {
                    return Err(Error::input(
                        manifest_loc(&self.mt, table, "columns"),
                        format!("field {i} is used twice: expected a distinct field per axis"),
                    ));
                }
                slots[first + a] = Some(columns.len());
                names[first + a] = format!("field {i}");
                columns.push(i);
            }
        }
        Ok(FilePlan {
            sel: Selection::headerless(path, Delimiter::Comma, n, columns),
            header_line: 0,
            has_time: time.is_some(),
            slots,
            names,
            time_name,
            source: Source::Binary(binary::RecordLayout {
                fields,
                big_endian,
                skip_bytes: s.skip_bytes.unwrap_or(0),
            }),
        })
    }

    /// The 0-based field index of `cref` in a file, and the column's name
    /// in messages (its header name, else `column N`, N 1-based as the
    /// column of `file:line:column`).
    fn column_index(
        &self,
        cols: &Columns,
        cref: &ColumnRef,
        path: &Path,
        delimiter: Delimiter,
        table: &str,
        key: &str,
    ) -> Result<(usize, String)> {
        let file = path.display();
        // One field per row under another delimiter: most likely a
        // whitespace-separated file read as comma-separated.
        let one_field = |one_with_blank: bool| {
            if delimiter != Delimiter::Whitespace && one_with_blank {
                format!("; rows of {file} are one field with blanks in it under delimiter {}: a whitespace-separated file? expected delimiter = \"whitespace\" in [samples] (or in the triad's own table for its own file)", delimiter_name(delimiter))
            } else {
                String::new()
            }
        };
        match (cols, cref) {
            (Columns::Header(h), ColumnRef::Name(name)) => {
                match h.names.iter().position(|n| n == name) {
                    Some(i) => Ok((i, name.clone())),
                    None => Err(Error::input(
                        Location::file(path).line(h.line).with_field(name.as_str()),
                        format!(
                            "missing column '{}': expected it in the header, which has {}{}",
                            crate::error::echo(name),
                            crate::error::echo(&h.names.join(", ")),
                            one_field(
                                h.names.len() == 1
                                    && h.names[0].trim().contains([' ', '\t'])
                            )
                        ),
                    )),
                }
            }
            (Columns::Header(_), ColumnRef::Index(i)) => Err(Error::input(
                manifest_loc(&self.mt, table, key),
                format!(
                    "column index {i} given but {file} has a header: expected a column name (or samples.header = false)"
                ),
            )),
            (Columns::Indexed(n), ColumnRef::Name(name)) => Err(Error::input(
                manifest_loc(&self.mt, table, key),
                format!(
                    "column name '{name}' given but samples.header = false: expected a 0-based column index (rows of {file} have {n} fields)"
                ),
            )),
            (Columns::Indexed(n), ColumnRef::Index(i)) if i >= n => Err(Error::input(
                manifest_loc(&self.mt, table, key),
                format!(
                    "column index {i} is out of range: rows of {file} have {n} fields, expected an index from 0 to {}{}",
                    n - 1,
                    one_field(*n == 1 && first_row_has_blanks(path))
                ),
            )),
            (Columns::Indexed(_), ColumnRef::Index(i)) => Ok((*i, format!("column {}", i + 1))),
        }
    }
}

/// The manifest's spelling of a delimiter.
fn delimiter_name(d: Delimiter) -> &'static str {
    match d {
        Delimiter::Comma => "','",
        Delimiter::Semicolon => "';'",
        Delimiter::Pipe => "'|'",
        Delimiter::Tab => "'tab'",
        Delimiter::Whitespace => "'whitespace'",
    }
}

/// Whether the first line of `path` that is not blank or a comment has
/// blanks between non-blank characters (for the whitespace hint only: an
/// unreadable file says no).
fn first_row_has_blanks(path: &Path) -> bool {
    use std::io::Read;
    let Ok(input) = crate::io::open::open(path) else {
        return false;
    };
    let mut head = Vec::new();
    if input.take(1 << 16).read_to_end(&mut head).is_err() {
        return false;
    }
    String::from_utf8_lossy(&head)
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .is_some_and(|l| l.contains([' ', '\t']))
}

/// Row-level checks and decoding shared by all layouts: time stamps
/// (monotonic, no gaps), saturation, SI conversion.
pub(super) struct RowDecoder<'a> {
    pub(super) plan: &'a FilePlan,
    /// Row slot of each channel (0 for an absent channel, whose factor is 0).
    pub(super) slot: [usize; CHANNELS],
    pub(super) factor: [f64; CHANNELS],
    pub(super) offset: [f64; CHANNELS],
    pub(super) saturation: [Option<f64>; CHANNELS],
    pub(super) any_saturation: bool,
    /// Physical bound of each decoded value ([`crate::sensor::limits`]), SI
    /// per sample.
    pub(super) limit: [f64; CHANNELS],
    /// The longest span of an increment sample, s (1.5 nominal intervals,
    /// [`LONGEST_INCREMENT_S`] when unknown); `None` for rate outputs.
    pub(super) increment_span_s: [Option<f64>; CHANNELS],
    pub(super) dt_nominal: Option<f64>,
    pub(super) prev_t: Option<f64>,
    pub(super) first_t: Option<f64>,
}

impl<'a> RowDecoder<'a> {
    pub(super) fn new(plan: &'a FilePlan, ctx: &Context) -> Self {
        let mut factor = [0.0; CHANNELS];
        let mut offset = [0.0; CHANNELS];
        let mut slot = [0; CHANNELS];
        let mut saturation = [None; CHANNELS];
        let mut limit = [f64::INFINITY; CHANNELS];
        let mut increment_span_s = [None; CHANNELS];
        let interval = ctx.rate_hz.map_or(LONGEST_INCREMENT_S, |r| 1.5 / r);
        for c in 0..CHANNELS {
            let d = if c < 3 { ctx.gyro } else { ctx.accel };
            if let Some(s) = plan.slots[c] {
                slot[c] = s;
                factor[c] = d.factor;
                offset[c] = d.offset;
                saturation[c] = d.saturation_raw;
                increment_span_s[c] = d.increment.then_some(interval);
                limit[c] = crate::sensor::limits::sample_bound(c < 3, increment_span_s[c]);
            }
        }
        RowDecoder {
            plan,
            slot,
            factor,
            offset,
            any_saturation: saturation.iter().any(Option::is_some),
            saturation,
            limit,
            increment_span_s,
            dt_nominal: ctx.rate_hz.map(|r| 1.0 / r),
            prev_t: None,
            first_t: None,
        }
    }

    /// Decode row `r` of `block` into SI per-sample values; returns the time.
    #[inline(always)]
    pub(super) fn decode(
        &mut self,
        block: &Block,
        r: usize,
        out: &mut [f64; CHANNELS],
    ) -> Result<Option<f64>> {
        let row = block.row(r);
        let mut outside = false;
        for c in 0..CHANNELS {
            out[c] = (row[self.slot[c]] - self.offset[c]) * self.factor[c];
            outside |= out[c].abs() > self.limit[c];
        }
        if outside {
            return Err(self.bound_error(block, r, out));
        }
        if self.any_saturation {
            self.check_saturation(block, r)?;
        }
        if !self.plan.has_time {
            return Ok(None);
        }
        let t = row[0];
        match (self.prev_t, self.dt_nominal) {
            (Some(p), Some(nom)) if t - p > 0.5 * nom && t - p <= 1.5 * nom => {}
            (None, _) => self.first_t = Some(t),
            (Some(p), _) => self.check_time_step(block, r, p, t)?,
        }
        self.prev_t = Some(t);
        Ok(Some(t))
    }

    /// The error of a value past its physical bound (the first such channel).
    #[cold]
    #[inline(never)]
    fn bound_error(&self, block: &Block, r: usize, out: &[f64; CHANNELS]) -> Error {
        let c = (0..CHANNELS)
            .find(|&c| out[c].abs() > self.limit[c])
            .unwrap_or(0);
        let message = crate::sensor::limits::sample_error(c < 3, out[c], self.increment_span_s[c]);
        self.cell_error(block, r, self.slot[c], &self.plan.names[c], message)
    }

    #[cold]
    #[inline(never)]
    fn check_saturation(&self, block: &Block, r: usize) -> Result<()> {
        let row = block.row(r);
        for c in 0..CHANNELS {
            if let (Some(s), Some(lim)) = (self.plan.slots[c], self.saturation[c]) {
                let v = row[s];
                if (v - self.offset[c]).abs() >= lim {
                    return Err(self.cell_error(
                        block,
                        r,
                        s,
                        &self.plan.names[c],
                        if self.offset[c] == 0.0 {
                            format!(
                                "value {v} is at the saturation limit ({lim} raw units): clipped sample, expected values inside the measurement range"
                            )
                        } else {
                            format!(
                                "value {v} is at the saturation limit ({lim} raw units from counts_offset {}): clipped sample, expected values inside the measurement range",
                                self.offset[c]
                            )
                        },
                    ));
                }
            }
        }
        Ok(())
    }

    /// The slow path of the time-stamp check: sets the nominal interval
    /// from the first step when there is no `rate_hz`, else words the error.
    #[cold]
    #[inline(never)]
    fn check_time_step(&mut self, block: &Block, r: usize, p: f64, t: f64) -> Result<()> {
        let dt = t - p;
        let name = self.plan.time_name.as_deref().unwrap_or_default();
        if !dt.is_finite() {
            return Err(self.cell_error(
                block,
                r,
                0,
                name,
                format!("time {t} s after the previous sample's {p} s: the interval overflows; expected time stamps in seconds"),
            ));
        }
        if dt <= 0.0 {
            return Err(self.cell_error(
                block,
                r,
                0,
                name,
                format!("time {t} s is not after the previous sample's {p} s: expected increasing time stamps"),
            ));
        }
        match self.dt_nominal {
            Some(nom) => {
                if dt > 1.5 * nom {
                    return Err(self.cell_error(
                        block,
                        r,
                        0,
                        name,
                        format!(
                            "gap of {dt} s after t = {p} s (about {} missing samples): expected a sample every {nom} s",
                            fixed(dt / nom - 1.0, 0),
                            dt = fixed(dt, 6)
                        ),
                    ));
                }
                Err(self.cell_error(
                    block,
                    r,
                    0,
                    name,
                    format!("time step {dt} s after t = {p} s is less than half the sample interval {nom} s: expected a sample every {nom} s"),
                ))
            }
            None => {
                self.dt_nominal = Some(dt);
                Ok(())
            }
        }
    }

    fn cell_error(
        &self,
        block: &Block,
        r: usize,
        slot: usize,
        name: &str,
        message: String,
    ) -> Error {
        let col = self.plan.sel.columns[slot] as u64 + 1;
        Error::input(
            Location::file(&self.plan.sel.path)
                .at(block.line_of(r), col)
                .with_field(name),
            message,
        )
    }
}
