//! The whole Allan analysis of a log: stream the file into one running sum
//! per channel, check the time stamps, compute the overlapping deviations
//! on the τ grid (in parallel over channels and τ), attach χ² intervals and
//! identify the noise terms.
//!
//! Axes are named `gx gy gz` (gyro, SI rad/s) and `ax ay az`
//! (accelerometer, SI m/s²). Input units are converted to SI once, when the
//! deviations are scaled ([`super::ChannelScale`]).
//!
//! # Time stamps
//! With a time column, the nominal interval is the median of the first
//! 1000 intervals. Each interval is then classified: `≤ 0` → error (time
//! does not increase; the line is named); `> 1.5` nominal → a gap;
//! `< 0.5` nominal → irregular. Nothing is resampled: the samples are used
//! as if contiguous and every gap or irregularity becomes a warning naming
//! the τ range it affects. τ₀ is `1/--rate-hz` when given (with a warning
//! when it disagrees with the time stamps by more than 1 %), else the mean
//! of the regular intervals.

use super::identify::{self, NoiseTerms};
use super::{
    averaging_factors, max_averaging_factor, oadev_stored, phase::PhaseStore, AllanCurve,
    ChannelScale, InputKind, Sensor, TauGrid,
};
use crate::error::{Error, Location, Result};
use crate::geo::units::{angle_increment_to_rad, velocity_increment_to_m_s, AccelUnit, RateUnit};
use crate::io::number_format::compact;
use crate::io::text::{self, ColumnSpec, TimeColumn};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One of the six IMU channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// gyro x
    Gx,
    /// gyro y
    Gy,
    /// gyro z
    Gz,
    /// accelerometer x
    Ax,
    /// accelerometer y
    Ay,
    /// accelerometer z
    Az,
}

impl Axis {
    /// All axes in column order.
    pub const ALL: [Axis; 6] = [Axis::Gx, Axis::Gy, Axis::Gz, Axis::Ax, Axis::Ay, Axis::Az];

    /// Position in the default column order (0..6).
    pub fn index(self) -> usize {
        Axis::ALL.iter().position(|a| *a == self).unwrap_or(0)
    }
    /// `gx`, …
    pub fn as_str(self) -> &'static str {
        match self {
            Axis::Gx => "gx",
            Axis::Gy => "gy",
            Axis::Gz => "gz",
            Axis::Ax => "ax",
            Axis::Ay => "ay",
            Axis::Az => "az",
        }
    }
    /// Gyro or accelerometer.
    pub fn sensor(self) -> Sensor {
        if self.index() < 3 {
            Sensor::Gyro
        } else {
            Sensor::Accel
        }
    }
}

impl std::str::FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Axis::ALL
            .into_iter()
            .find(|a| a.as_str().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("'{s}' is not an axis: expected gx, gy, gz, ax, ay or az"))
    }
}

/// Parse the gyro unit for `kind`: a rate unit (deg/h, deg/s, rad/s) for
/// rates, an angle unit (rad, deg, arcsec) for increments. Returns the
/// factor to SI (rad/s or rad).
pub fn gyro_unit_factor(text: &str, kind: InputKind) -> std::result::Result<f64, String> {
    match kind {
        InputKind::Rate => text.parse::<RateUnit>().map(|u| u.to_rad_s()),
        InputKind::Increment => angle_increment_to_rad(text),
    }
}

/// Parse the accelerometer unit for `kind`: m/s2, g, mg for rates; m/s for
/// increments. Returns the factor to SI (m/s² or m/s).
pub fn accel_unit_factor(text: &str, kind: InputKind) -> std::result::Result<f64, String> {
    match kind {
        InputKind::Rate => text.parse::<AccelUnit>().map(|u| u.to_m_s2()),
        InputKind::Increment => velocity_increment_to_m_s(text),
    }
}

/// Options of [`analyse_log`].
#[derive(Debug, Clone)]
pub struct Options {
    /// Value columns (names or 0-based indices, as in a manifest) in the order gx, gy, gz,
    /// ax, ay, az; `None`: the file's non-time columns in order.
    pub columns: Option<Vec<String>>,
    /// The time column.
    pub time: TimeColumn,
    /// Gyro input unit → SI factor, and its spelling.
    pub gyro_unit: (f64, String),
    /// Accelerometer input unit → SI factor, and its spelling.
    pub accel_unit: (f64, String),
    /// Rates or increments.
    pub kind: InputKind,
    /// Sample rate, Hz, when given.
    pub rate_hz: Option<f64>,
    /// Axes to analyse; empty: all columns read.
    pub axes: Vec<Axis>,
    /// τ grid.
    pub grid: TauGrid,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// Worker threads.
    pub threads: usize,
    /// A ROS recording's `sensor_msgs/Imu` topic (the only Imu topic when
    /// `None`); ignored for text logs.
    pub topic: Option<String>,
    /// A ROS recording's sample time: `header.stamp` or the receive time.
    pub ros_time: crate::io::ros::TimeSource,
    /// Bytes of running sums kept in memory over all channels before they
    /// are spilled to a temporary file ([`super::phase`]; default
    /// [`super::phase::DEFAULT_MEMORY_BUDGET_BYTES`]). The result does not
    /// depend on it.
    pub memory_budget_bytes: usize,
}

/// A gap in the time stamps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    /// Interval across the gap, s.
    pub interval_s: f64,
    /// Line of the sample after the gap.
    pub line: u64,
    /// Time stamp before the gap (file unit, s).
    pub t_before_s: f64,
}

/// What the time column showed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    /// The column's name.
    pub column: String,
    /// Line of the first short interval.
    pub first_short_line: Option<u64>,
    /// The first gaps (at most 10).
    pub gaps: Vec<Gap>,
    /// Largest |interval − nominal| / nominal among regular intervals.
    pub max_jitter_rel: f64,
    /// Mean of the regular intervals, s.
    pub mean_interval_s: f64,
    /// Number of gaps (interval > 1.5 nominal).
    pub n_gaps: u64,
    /// Number of intervals shorter than half the nominal.
    pub n_short: u64,
    /// Median of the first (up to) 1000 intervals, s.
    pub nominal_interval_s: f64,
}

/// Streaming time-stamp checker.
#[derive(Debug, Default)]
struct TimeCheck {
    prev: Option<f64>,
    pending: Vec<(u64, f64, f64)>,
    nominal: Option<f64>,
    sum_regular: f64,
    n_regular: u64,
    max_jitter: f64,
    n_gaps: u64,
    gaps: Vec<Gap>,
    n_short: u64,
    first_short: Option<u64>,
}

impl TimeCheck {
    fn push(&mut self, path: &Path, line: u64, t: f64, column: &str) -> Result<()> {
        if let Some(p) = self.prev {
            let dt = t - p;
            if !dt.is_finite() {
                return Err(Error::input(
                    Location::file(path).line(line).with_field(column),
                    format!(
                        "time stamp {t} after the previous {p}: the interval overflows; expected time stamps in seconds"
                    ),
                ));
            }
            if dt <= 0.0 {
                return Err(Error::input(
                    Location::file(path).line(line).with_field(column),
                    format!(
                        "time stamp {t} does not increase (previous {p}): expected strictly increasing times"
                    ),
                ));
            }
            match self.nominal {
                Some(nom) => self.classify(line, p, dt, nom),
                None => {
                    self.pending.push((line, p, dt));
                    if self.pending.len() >= 1000 {
                        self.settle();
                    }
                }
            }
        }
        self.prev = Some(t);
        Ok(())
    }

    fn settle(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        let mut d: Vec<f64> = self.pending.iter().map(|x| x.2).collect();
        d.sort_by(f64::total_cmp);
        let nom = d[d.len() / 2];
        self.nominal = Some(nom);
        for (line, p, dt) in std::mem::take(&mut self.pending) {
            self.classify(line, p, dt, nom);
        }
    }

    fn classify(&mut self, line: u64, p: f64, dt: f64, nom: f64) {
        if dt > 1.5 * nom {
            self.n_gaps += 1;
            if self.gaps.len() < 10 {
                self.gaps.push(Gap {
                    line,
                    t_before_s: p,
                    interval_s: dt,
                });
            }
        } else if dt < 0.5 * nom {
            self.n_short += 1;
            self.first_short.get_or_insert(line);
        } else {
            self.sum_regular += dt;
            self.n_regular += 1;
            self.max_jitter = self.max_jitter.max((dt - nom).abs() / nom);
        }
    }

    fn finish(mut self, column: String) -> Option<TimeStats> {
        self.settle();
        let nominal = self.nominal?;
        Some(TimeStats {
            column,
            nominal_interval_s: nominal,
            mean_interval_s: if self.n_regular > 0 {
                self.sum_regular / self.n_regular as f64
            } else {
                nominal
            },
            max_jitter_rel: self.max_jitter,
            n_gaps: self.n_gaps,
            gaps: self.gaps,
            n_short: self.n_short,
            first_short_line: self.first_short,
        })
    }
}

/// The result for one axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisResult {
    /// The axis.
    pub axis: Axis,
    /// Gyro or accelerometer.
    pub sensor: Sensor,
    /// Column it came from.
    pub column: String,
    /// Input unit as given.
    pub input_unit: String,
    /// True when every sample was equal (no curve).
    pub constant: bool,
    /// The curve (SI).
    pub curve: AllanCurve,
    /// Identified terms.
    pub terms: NoiseTerms,
}

/// The analysis of one log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// The log.
    pub path: PathBuf,
    /// Samples per channel.
    pub samples: usize,
    /// Sample interval τ₀, s.
    pub tau0_s: f64,
    /// Record length n τ₀, s.
    pub duration_s: f64,
    /// Rates or increments.
    pub input: InputKind,
    /// Time-column statistics, when there is a time column.
    pub time: Option<TimeStats>,
    /// One result per analysed axis.
    pub axes: Vec<AxisResult>,
    /// Warnings (gaps, irregular time stamps, constant channels, rate
    /// mismatch), each naming what it affects.
    pub warnings: Vec<String>,
}

/// Run the analysis (see the module documentation).
///
/// `progress(stage, done, total)` reports reading (`stage` 0, bytes) and
/// computing (`stage` 1, jobs of [`super::oadev_many`]).
///
/// Steps: the options checked (`check_log_options`), the rows read into
/// a `RowSink` from a text log ([`text::read_log`]) or a ROS recording
/// (`read_ros`), then `analyse_read`.
pub fn analyse_log(
    path: &Path,
    opts: &Options,
    progress: &(dyn Fn(u8, u64, u64) + Sync),
) -> Result<Analysis> {
    let spec = ColumnSpec {
        columns: opts.columns.clone(),
        time: opts.time.clone(),
        max_values: 6,
    };
    check_log_options(opts)?;
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let mut sink = RowSink::new(path, opts);
    let ros = match crate::io::ros::detect(path)? {
        Some(found) => Some(found),
        None if opts.topic.is_some() => {
            return Err(Error::input(
                Location::argument("topic"),
                format!(
                    "{} is not a ROS 1 bag, ROS 2 .db3 or MCAP file: expected --topic only with a ROS recording",
                    path.display()
                ),
            ))
        }
        None => None,
    };
    let (layout, rows) = match ros {
        None => text::read_log(
            path,
            &spec,
            |lay, line, t, vals| sink.push(lay, line, t, vals),
            |bytes| progress(0, bytes, file_len),
        )?,
        Some((format, file)) => read_ros(opts, format, &file, file_len, progress, &mut sink)?,
    };
    let names: Vec<String> = layout.values.iter().map(|v| v.1.clone()).collect();
    let time_name = layout.time.as_ref().map(|t| t.1.clone());
    analyse_read(
        path,
        opts,
        Read {
            sums: sink.sums,
            selected: sink.selected,
            names,
            time_name,
            tc: sink.tc,
            rows,
        },
        progress,
    )
}

/// The `--columns` count (1 to 6) and `--rate-hz` (positive) of a log's
/// analysis.
fn check_log_options(opts: &Options) -> Result<()> {
    if let Some(c) = &opts.columns {
        if c.is_empty() || c.len() > 6 {
            return Err(Error::input(
                Location::argument("columns"),
                format!(
                    "{} column(s): expected 1 to 6, in the order gx,gy,gz,ax,ay,az",
                    c.len()
                ),
            ));
        }
    }
    if let Some(r) = opts.rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::input(
                Location::argument("rate_hz"),
                format!("{r}: expected a positive sample rate in Hz"),
            ));
        }
    }
    Ok(())
}

/// The reading phase of [`analyse_log`], row by row: the analysed axes
/// (chosen at the first row), one running sum per axis, the time check and
/// every stored value's physical bound.
struct RowSink<'a> {
    path: &'a Path,
    opts: &'a Options,
    sums: Vec<PhaseStore>,
    tc: TimeCheck,
    /// The analysed value columns (indices in the order gx..az).
    selected: Vec<usize>,
    started: bool,
    /// Span of one increment, s (`None` for rates).
    span_s: Option<f64>,
    /// Input unit to SI, per column order gx..az.
    to_si: Vec<f64>,
    /// Physical bound of a stored value, input units, per column order.
    limits: Vec<f64>,
}

impl<'a> RowSink<'a> {
    fn new(path: &'a Path, opts: &'a Options) -> Self {
        // Physical bound of a stored value per column order gx..az
        // (crate::sensor::limits), in input units; increments over at most
        // 1.5 sample intervals (10 s when the rate comes from the time column).
        let span_s = match opts.kind {
            InputKind::Rate => None,
            InputKind::Increment => Some(opts.rate_hz.map_or(10.0, |r| 1.5 / r)),
        };
        let to_si: Vec<f64> = Axis::ALL
            .iter()
            .map(|a| match a.sensor() {
                Sensor::Gyro => opts.gyro_unit.0,
                Sensor::Accel => opts.accel_unit.0,
            })
            .collect();
        let limits: Vec<f64> = Axis::ALL
            .iter()
            .zip(&to_si)
            .map(|(a, k)| {
                crate::sensor::limits::sample_bound(a.sensor() == Sensor::Gyro, span_s) / k
            })
            .collect();
        RowSink {
            path,
            opts,
            sums: Vec::new(),
            tc: TimeCheck::default(),
            selected: Vec::new(),
            started: false,
            span_s,
            to_si,
            limits,
        }
    }

    /// At the first row: columns map to gx..az in order; select the wanted
    /// axes and size their sums.
    fn start(&mut self, n: usize) -> Result<()> {
        self.selected = if self.opts.axes.is_empty() {
            (0..n).collect()
        } else {
            let mut v = Vec::new();
            for a in &self.opts.axes {
                if a.index() >= n {
                    return Err(Error::input(
                            Location::argument("axes"),
                            format!(
                                "axis {} needs column {} in the order gx,gy,gz,ax,ay,az, but only {n} value column(s) are read",
                                a.as_str(),
                                a.index() + 1
                            ),
                        ));
                }
                v.push(a.index());
            }
            v
        };
        let per_channel = self.opts.memory_budget_bytes / self.selected.len().max(1);
        self.sums = self
            .selected
            .iter()
            .map(|_| PhaseStore::new(per_channel))
            .collect();
        Ok(())
    }

    /// One row (`line` 1-based): bounds checked, values summed, time
    /// stamp checked.
    fn push(&mut self, lay: &text::Layout, line: u64, t: Option<f64>, vals: &[f64]) -> Result<()> {
        if !self.started {
            self.started = true;
            self.start(vals.len())?;
        }
        for (s, &i) in self.sums.iter_mut().zip(&self.selected) {
            let v = vals[i];
            if v.abs() > self.limits[i] {
                let (col, name) = &lay.values[i];
                return Err(Error::input(
                    Location::file(self.path)
                        .at(line, *col as u64 + 1)
                        .with_field(name.as_str()),
                    crate::sensor::limits::sample_error(i < 3, v * self.to_si[i], self.span_s),
                ));
            }
            s.push(v)?;
        }
        if let Some(t) = t {
            self.tc.push(
                self.path,
                line,
                t,
                lay.time.as_ref().map_or("time", |c| c.1.as_str()),
            )?;
        }
        Ok(())
    }
}

/// The rows of a ROS recording's `sensor_msgs/Imu` topic (rates in rad/s
/// and m/s², time from the header stamp or the receive time) into `sink`;
/// returns the fixed layout of those messages and the number of rows.
fn read_ros(
    opts: &Options,
    format: crate::io::ros::RosFormat,
    file: &Path,
    file_len: u64,
    progress: &(dyn Fn(u8, u64, u64) + Sync),
    sink: &mut RowSink<'_>,
) -> Result<(text::Layout, u64)> {
    if opts.columns.is_some() || !matches!(opts.time, TimeColumn::Auto) {
        return Err(Error::input(
            Location::argument("columns"),
            "a ROS recording's sensor_msgs/Imu has fixed fields: expected no --columns or --time-column (use --topic)",
        ));
    }
    if opts.kind != InputKind::Rate || opts.gyro_unit.0 != 1.0 || opts.accel_unit.0 != 1.0 {
        return Err(Error::input(
            Location::argument("gyro_unit"),
            "sensor_msgs/Imu holds rates in rad/s and m/s2: expected no --input, --gyro-unit or --accel-unit",
        ));
    }
    let topics = crate::io::ros::topics(file, format)?;
    let topic = crate::io::ros::check_topic(
        &topics,
        opts.topic.as_deref(),
        file,
        Location::argument("topic"),
    )?
    .name
    .clone();
    let lay = text::Layout {
        path: file.to_path_buf(),
        header: None,
        delimiter: text::Delimiter::Comma,
        n_fields: crate::io::ros::STRIDE,
        values: crate::io::ros::VALUE_NAMES
            .iter()
            .enumerate()
            .map(|(i, n)| (i + 1, n.to_string()))
            .collect(),
        time: Some((
            0,
            match opts.ros_time {
                crate::io::ros::TimeSource::Header => "header.stamp",
                crate::io::ros::TimeSource::Receive => "receive time",
            }
            .to_string(),
        )),
        time_auto: false,
    };
    let mut rows = 0u64;
    let mut raw = 0u64;
    crate::io::ros::for_each_block(
        file,
        format,
        &topic,
        opts.ros_time,
        |b| {
            raw += b.len() as u64;
            progress(0, raw, file_len);
        },
        |block| {
            for r in 0..block.rows() {
                let v = block.row(r);
                sink.push(&lay, block.first_line + r as u64, Some(v[0]), &v[1..])?;
            }
            rows += block.rows() as u64;
            Ok(())
        },
    )?;
    Ok((lay, rows))
}

/// What the reading phase of an analysis gathered.
struct Read {
    /// Running sums of the selected channels.
    sums: Vec<PhaseStore>,
    /// The selected channels (indices in the order gx..az).
    selected: Vec<usize>,
    /// Column names in the order gx..az.
    names: Vec<String>,
    /// The time column's name, when there is one.
    time_name: Option<String>,
    tc: TimeCheck,
    rows: u64,
}

/// The Allan deviation of a dataset's samples (`dataset.toml`), read by
/// the dataset reader ([`crate::dataset::for_each_sample`]): SI values
/// after unit and counts conversion, every layout of one recording (a log,
/// or a file per triad joined on the accelerometer's stamps). `opts`'
/// units, input kind and columns are replaced by the manifest's; its rate,
/// when given, overrides the manifest's.
///
/// # Errors
/// The dataset reader's errors; a per-step or averages layout; triads of
/// different output kinds; as [`analyse_log`].
pub fn analyse_dataset(
    manifest_path: &Path,
    opts: &Options,
    progress: &(dyn Fn(u8, u64, u64) + Sync),
) -> Result<Analysis> {
    let info = crate::dataset::sample_source(manifest_path)?;
    let mut opts = opts.clone();
    opts.kind = if info.increment {
        InputKind::Increment
    } else {
        InputKind::Rate
    };
    let (g, a) = match opts.kind {
        InputKind::Rate => ("rad/s", "m/s2"),
        InputKind::Increment => ("rad", "m/s"),
    };
    opts.gyro_unit = (1.0, g.to_string());
    opts.accel_unit = (1.0, a.to_string());
    opts.rate_hz = opts.rate_hz.or(info.rate_hz);
    let selected: Vec<usize> = if opts.axes.is_empty() {
        if info.gyro_present {
            (0..6).collect()
        } else {
            (3..6).collect()
        }
    } else {
        opts.axes.iter().map(|a| a.index()).collect()
    };
    if !info.gyro_present && selected.iter().any(|&c| c < 3) {
        return Err(Error::input(
            Location::argument("axes"),
            "the dataset has no gyro ([gyro] absent = true): expected accelerometer axes only",
        ));
    }
    let per_channel = opts.memory_budget_bytes / selected.len().max(1);
    let mut sums: Vec<PhaseStore> = selected
        .iter()
        .map(|_| PhaseStore::new(per_channel))
        .collect();
    let mut tc = TimeCheck::default();
    let mut rows = 0u64;
    crate::dataset::for_each_sample(
        manifest_path,
        &|done, total| progress(0, done, total),
        |s| {
            for (sum, &i) in sums.iter_mut().zip(&selected) {
                sum.push(s.x[i])?;
            }
            if let (Some(t), Some(name)) = (s.t, s.time_name) {
                tc.push(s.path, s.line, t, name)?;
            }
            rows += 1;
            Ok(())
        },
    )?;
    analyse_read(
        &info.path,
        &opts,
        Read {
            sums,
            selected,
            names: info.names.to_vec(),
            time_name: info.time_name,
            tc,
            rows,
        },
        progress,
    )
}

/// The analysis once the samples are read (shared by [`analyse_log`] and
/// [`analyse_dataset`]).
///
/// Steps: the sums finished, τ₀ ([`sample_interval`]), the time-stamp
/// warnings ([`time_warnings`]), the deviations of the non-constant
/// channels ([`LiveDeviations::compute`]), one [`AxisResult`] per analysed
/// axis ([`LiveDeviations::axis`]).
fn analyse_read(
    path: &Path,
    opts: &Options,
    read: Read,
    progress: &(dyn Fn(u8, u64, u64) + Sync),
) -> Result<Analysis> {
    let Read {
        mut sums,
        selected,
        names,
        time_name,
        tc,
        rows,
    } = read;
    let samples = rows as usize;
    if samples < 3 {
        return Err(Error::input(
            Location::file(path),
            format!(
                "{samples} sample(s): shorter than 3 τ₀; the Allan deviation needs at least 3 samples"
            ),
        ));
    }
    for s in &mut sums {
        s.finish()?;
    }
    let mut warnings = Vec::new();
    let time = match &time_name {
        Some(name) => tc.finish(name.clone()),
        None => None,
    };
    let tau0_s = sample_interval(path, opts, time.as_ref(), &mut warnings)?;
    if let Some(ts) = &time {
        time_warnings(ts, samples, tau0_s, &mut warnings);
    }
    let devs = LiveDeviations::compute(opts, &sums, samples, progress)?;
    let mut axes = Vec::new();
    for (c, &col) in selected.iter().enumerate() {
        axes.push(devs.axis(
            AxisContext {
                path,
                opts,
                tau0_s,
                samples,
            },
            c,
            col,
            &sums[c],
            names[col].clone(),
            &mut warnings,
        )?);
    }
    Ok(Analysis {
        path: path.to_path_buf(),
        samples,
        tau0_s,
        duration_s: samples as f64 * tau0_s,
        input: opts.kind,
        time,
        axes,
        warnings,
    })
}

/// The sample interval τ₀, s: `1/--rate-hz` when given (with a warning
/// when the time column's mean interval differs by more than 1 %), else
/// the time column's mean interval.
///
/// # Errors
/// Neither a rate nor a time column; an interval that is not finite and
/// positive.
fn sample_interval(
    path: &Path,
    opts: &Options,
    time: Option<&TimeStats>,
    warnings: &mut Vec<String>,
) -> Result<f64> {
    let tau0_s = match (opts.rate_hz, time) {
        (Some(r), Some(ts)) => {
            let t0 = 1.0 / r;
            if (ts.mean_interval_s - t0).abs() > 0.01 * t0 {
                warnings.push(format!(
                    "the given sample rate {r} Hz gives τ₀ = {} s but the time column '{}' has mean interval {} s; using the given rate: every τ scales with τ₀",
                    compact(t0),
                    ts.column,
                    compact(ts.mean_interval_s)
                ));
            }
            t0
        }
        (Some(r), None) => 1.0 / r,
        (None, Some(ts)) => ts.mean_interval_s,
        (None, None) => {
            return Err(Error::input(
                Location::argument("rate_hz"),
                format!(
                    "{} has no time column: give the sample rate (or name the time column)",
                    path.display()
                ),
            ))
        }
    };
    if !(tau0_s.is_finite() && tau0_s > 0.0) {
        return Err(Error::input(
            Location::file(path),
            format!(
                "sample interval τ₀ = {} s: expected a finite positive interval (time stamps in seconds)",
                compact(tau0_s)
            ),
        ));
    }
    Ok(tau0_s)
}

/// Warnings for the gaps and the short intervals of the time column, each
/// naming the τ range it affects.
fn time_warnings(ts: &TimeStats, samples: usize, tau0_s: f64, warnings: &mut Vec<String>) {
    let phase_points = samples + 1;
    let m_max = max_averaging_factor(samples);
    if ts.n_gaps > 0 {
        let g = ts
            .gaps
            .iter()
            .max_by(|a, b| a.interval_s.total_cmp(&b.interval_s))
            .copied();
        // Fraction of terms straddling a gap ≈ n_gaps · 2m / (L − 2m).
        let m10 = (0.1 * phase_points as f64 / (2.0 * ts.n_gaps as f64 + 0.2))
            .ceil()
            .max(1.0);
        let affected = if (m10 as usize) <= m_max {
            format!(
                "at least 10 % of the terms straddle a gap for τ ≥ {} s",
                compact(m10 * tau0_s)
            )
        } else {
            "fewer than 10 % of the terms straddle a gap at every τ of the curve".to_string()
        };
        let largest = g
            .map(|g| {
                format!(
                    " (largest {} s after t = {} at line {})",
                    compact(g.interval_s),
                    g.t_before_s,
                    g.line
                )
            })
            .unwrap_or_default();
        warnings.push(format!(
            "{} gap(s) in the time column '{}'{largest}: samples are used as if contiguous (not resampled); terms straddling a gap are biased at every τ; {affected}",
            ts.n_gaps, ts.column
        ));
    }
    if ts.n_short > 0 {
        warnings.push(format!(
            "{} interval(s) in '{}' shorter than half the nominal {} s (first at line {}): non-uniform sampling, not resampled; it affects mostly the short τ (τ ≲ 10 τ₀ = {} s)",
            ts.n_short,
            ts.column,
            compact(ts.nominal_interval_s),
            ts.first_short_line.unwrap_or(0),
            compact(10.0 * tau0_s)
        ));
    }
}

/// What every axis of an analysis shares.
#[derive(Clone, Copy)]
struct AxisContext<'a> {
    path: &'a Path,
    opts: &'a Options,
    tau0_s: f64,
    samples: usize,
}

/// The raw (input-unit) overlapping deviations of the non-constant
/// channels on the τ grid.
struct LiveDeviations {
    /// The averaging factors m of the grid.
    factors: Vec<usize>,
    /// Indices (into the sums) of the non-constant channels.
    live: Vec<usize>,
    /// Per live channel and factor: (deviation, number of terms).
    raw: super::Deviations,
}

impl LiveDeviations {
    /// The deviations, in parallel over channels and τ.
    fn compute(
        opts: &Options,
        sums: &[PhaseStore],
        samples: usize,
        progress: &(dyn Fn(u8, u64, u64) + Sync),
    ) -> Result<LiveDeviations> {
        let factors = averaging_factors(opts.grid, samples);
        let live: Vec<usize> = (0..sums.len())
            .filter(|&c| !sums[c].is_constant())
            .collect();
        let thetas: Vec<super::phase::Theta> = live.iter().map(|&c| sums[c].theta()).collect();
        let total = super::job_count_stored(&thetas) as u64;
        let raw = oadev_stored(&thetas, &factors, opts.threads, &|done| {
            progress(1, done as u64, total)
        })?;
        Ok(LiveDeviations { factors, live, raw })
    }

    /// The result of the `c`-th analysed channel (column order `col` of
    /// gx..az, named `column`): its SI curve with χ² intervals and its
    /// noise terms, or a warning when it is constant.
    fn axis(
        &self,
        cx: AxisContext<'_>,
        c: usize,
        col: usize,
        sum: &PhaseStore,
        column: String,
        warnings: &mut Vec<String>,
    ) -> Result<AxisResult> {
        let AxisContext {
            path,
            opts,
            tau0_s,
            samples,
        } = cx;
        let axis = Axis::ALL[col];
        let sensor = axis.sensor();
        let (to_si, unit) = match sensor {
            Sensor::Gyro => (opts.gyro_unit.0, opts.gyro_unit.1.clone()),
            Sensor::Accel => (opts.accel_unit.0, opts.accel_unit.1.clone()),
        };
        let scale = ChannelScale {
            to_si,
            kind: opts.kind,
        }
        .deviation_factor(tau0_s);
        let constant = sum.is_constant();
        let devs: Vec<(usize, f64, usize)> = match self.live.iter().position(|&l| l == c) {
            Some(li) => self
                .factors
                .iter()
                .zip(&self.raw[li])
                .filter_map(|(&m, r)| r.map(|(d, n)| (m, d * scale, n)))
                .collect(),
            None => {
                let (v, _) = sum.range();
                warnings.push(format!(
                    "channel {} ('{column}') is constant (every sample = {v} {unit}): its Allan deviation is zero at every τ; no noise term can be identified",
                    axis.as_str()
                ));
                Vec::new()
            }
        };
        if let Some(&(m, _, _)) = devs.iter().find(|(_, d, _)| !d.is_finite()) {
            return Err(Error::input(
                Location::file(path).with_field(column.as_str()),
                format!(
                    "the Allan deviation at τ = {} s is not finite: values too large for the arithmetic",
                    compact(m as f64 * tau0_s)
                ),
            ));
        }
        let curve = AllanCurve::from_deviations(tau0_s, samples, &devs, opts.confidence)?;
        let terms = identify::identify(&curve);
        Ok(AxisResult {
            axis,
            sensor,
            column,
            input_unit: unit,
            constant,
            curve,
            terms,
        })
    }
}
