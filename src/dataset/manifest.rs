//! The dataset manifest, `dataset.toml` (format version 1).
//!
//! A manifest names the IMU, says how its outputs are encoded (rates or
//! increments, units, raw counts with a scale factor, columns), where the
//! site is, which procedure was run, and where each step's samples are:
//! one CSV per step, one continuous log with explicit sample or time
//! ranges, or one continuous log segmented automatically. The degenerate
//! case is a per-position averages CSV (means only).
//!
//! Unknown keys are rejected. Paths are relative to the manifest's folder
//! (absolute paths work too). Files without a header give columns by
//! 0-based index; a text column can name each row's step; the two triads
//! can come in separate files, joined on the accelerometer's time stamps
//! (`docs/dataset.md`).
//!
//! ```toml
//! format_version = 1
//! imu = "paper-rlg unit 1"
//!
//! [site]
//! name = "Kyiv"
//! latitude = "50:27:00"      # optional reference (degrees or D:M:S)
//! height_m = 180.0
//! # gravity_m_s2 = 9.81      # optional override of normal gravity
//!
//! [procedure]
//! name = "heading-sweep-30"  # a shipped procedure, or
//! # path = "my-procedure.toml"
//! # up = "+y"                # optional: re-orient a one-face procedure
//!
//! # serial = "SN-0042"       # optional identity (top level, before the tables):
//! # model = "ADIS16405"      # serial, model, lot
//! # [conditions]             # optional: date (RFC 3339), temperature_c,
//! # date = "2024-03-01T09:30:00Z"  # operator, station
//!
//! [gyro]
//! output = "rate"            # rate | increment
//! unit = "deg/h"             # rate: deg/h, deg/s, rad/s; increment: rad, deg, arcsec
//! columns = ["gx", "gy", "gz"]   # or [1, 2, 3] with samples.header = false
//! # counts_scale = 0.06     # raw counts: physical unit per count
//! # counts_offset = 32768.0 # raw counts: subtracted first (unsigned ADC)
//! # file = "gyro.txt"       # the triads in separate files (with [accel] file)
//! # time_column = 0         # this triad's file's time column
//!
//! [accel]
//! output = "rate"            # rate (specific force) | increment (velocity)
//! unit = "m/s2"              # rate: m/s2, g, mg; increment: m/s
//! columns = ["ax", "ay", "az"]
//!
//! [samples]
//! rate_hz = 100.0
//! # time_column = "t"        # optional, seconds (an index without header)
//! # header = true            # false: no header line, columns by 0-based index
//! # delimiter = ","
//! layout = "per-step"        # per-step | continuous | averages
//! # file = "log.csv.gz"      # continuous: the log; averages: the CSV
//! # segmentation = "explicit" # continuous: explicit | auto | column
//! # label_column = "part"    # column: the text column naming each row's step
//! # skip_lines = 4           # text: lines before the header (a preamble)
//! # format = "text"          # text | binary | ros1 | ros2 | mcap | auto
//! # topic = "/imu/data"      # ros1/ros2/mcap: the sensor_msgs/Imu topic
//! # time = "header"          # ros: header (header.stamp) | receive (log time)
//! # record = ["f64", "f64"]  # binary: one type per field
//! # byte_order = "little"    # binary: little | big
//! # skip_bytes = 0           # binary: a fixed file header
//!
//! # [detect]                 # automatic segmentation only (docs/dataset.md)
//! # min_dwell_s = 1.0        # shortest hold kept, s (default 1 free positions, 2 table)
//! # init_rest_s = 50.0       # the log starts at rest this long: threshold from its noise
//!
//! [[step]]
//! label = "+y 000"           # must match the procedure's step labels
//! file = "steps/y000.csv"    # per-step
//! # rows = [0, 30000]        # continuous+explicit: 0-based sample range, end excluded
//! # time_s = [0.0, 300.0]    # or a time range (needs time_column)
//! # column_label = "x_p"     # column segmentation: the file's label (default: label)
//! ```

use crate::error::{Error, Location, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The newest manifest format this build understands.
pub const FORMAT_VERSION: u32 = 1;

/// `[tolerances]`: an IMU's datasheet tolerances (largest error of an
/// uncalibrated part), each optional; the grade's value where absent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TolerancesSpec {
    /// Gyro zero-rate output (turn-on bias), °/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_bias_deg_s: Option<f64>,
    /// Gyro scale-factor error, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_scale_percent: Option<f64>,
    /// Gyro cross-axis sensitivity or misalignment, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_cross_axis_percent: Option<f64>,
    /// Gyro g-sensitivity, (°/s)/g.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_g_sensitivity_deg_s_per_g: Option<f64>,
    /// Accelerometer zero-g offset, mg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_bias_mg: Option<f64>,
    /// Accelerometer scale-factor error, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_scale_percent: Option<f64>,
    /// Accelerometer cross-axis sensitivity or misalignment, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_cross_axis_percent: Option<f64>,
}

impl TolerancesSpec {
    /// `Err` with the field's name and the reason when a declared value is
    /// not finite and positive.
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        let fields = [
            ("gyro_bias_deg_s", self.gyro_bias_deg_s),
            ("gyro_scale_percent", self.gyro_scale_percent),
            ("gyro_cross_axis_percent", self.gyro_cross_axis_percent),
            (
                "gyro_g_sensitivity_deg_s_per_g",
                self.gyro_g_sensitivity_deg_s_per_g,
            ),
            ("accel_bias_mg", self.accel_bias_mg),
            ("accel_scale_percent", self.accel_scale_percent),
            ("accel_cross_axis_percent", self.accel_cross_axis_percent),
        ];
        for (name, v) in fields {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0 && v < 1e6) {
                    return Err((
                        name,
                        format!("expected a positive finite tolerance, got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A dataset manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Format version (1).
    pub format_version: u32,
    /// IMU name or serial.
    pub imu: String,
    /// The IMU's grade (`navigation`, `tactical`, `industrial`,
    /// `consumer`): the tolerance of the static magnitude checks
    /// (|ω| against the Earth rate, |f| against gravity). Optional; without
    /// it the checks use the loosest (consumer) tolerance for the gyro and
    /// 10 % of gravity for the accelerometer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imu_grade: Option<String>,
    /// This IMU's own tolerances (its datasheet's), overriding the grade's
    /// table in the magnitude checks and the determined-ness rule
    /// (`docs/calibration.md`, "Determined means determined").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerances: Option<TolerancesSpec>,
    /// The unit's serial number (optional; the key of its history in the
    /// records database, [`crate::dataset::conditions`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub serial: Option<String>,
    /// The unit's model or part number (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// The production or qualification lot (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lot: Option<String>,
    /// When, by whom, on which station and at which temperature the data
    /// were taken (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conditions: Option<crate::dataset::conditions::Conditions>,
    /// Where the recording was made.
    pub site: SiteSpec,
    /// The procedure run on the table.
    pub procedure: ProcedureRef,
    /// Gyro encoding.
    pub gyro: ChannelSpec,
    /// Accelerometer encoding.
    pub accel: ChannelSpec,
    /// Sample layout.
    pub samples: SamplesSpec,
    /// Static-interval detector settings (`[detect]`; automatic
    /// segmentation only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detect: Option<DetectSpec>,
    /// Where each step's samples are (may be empty for `auto` segmentation
    /// and for `averages`).
    #[serde(default, rename = "step")]
    pub steps: Vec<StepSpec>,
}

/// The `[detect]` table: what the static-interval detector
/// ([`crate::dataset::detect`]) may assume about the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectSpec {
    /// Shortest static hold kept, s (default
    /// [`crate::dataset::detect::FREE_MIN_DWELL_S`] for free positions,
    /// [`crate::dataset::detect::TABLE_MIN_DWELL_S`] for a table
    /// procedure).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_dwell_s: Option<f64>,
    /// The log starts with the IMU at rest for this long, s: the quiet
    /// threshold is taken from the noise of that interval (Tedaldi, Pretto
    /// & Menegatti 2014, §IV-A, "initialization period") instead of a
    /// quantile over the whole log.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_rest_s: Option<f64>,
}

/// The site.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteSpec {
    /// Site name.
    #[serde(default)]
    pub name: String,
    /// Reference latitude, degrees or D:M:S (optional).
    #[serde(default)]
    pub latitude: Option<String>,
    /// Height above the ellipsoid, m.
    #[serde(default)]
    pub height_m: f64,
    /// Gravity override, m/s² (default: Somigliana normal gravity).
    #[serde(default)]
    pub gravity_m_s2: Option<f64>,
}

/// Which procedure: a shipped name or a path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcedureRef {
    /// Name of a shipped procedure (`procedures/NAME.toml`).
    #[serde(default)]
    pub name: Option<String>,
    /// Path to a procedure file, relative to the manifest.
    #[serde(default)]
    pub path: Option<String>,
    /// Re-orient a one-face procedure to this up face (`+x` … `-z`).
    #[serde(default)]
    pub up: Option<String>,
}

/// How a triad's outputs are encoded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// `rate` (angular rate / specific force) or `increment` (angle /
    /// velocity increment per sample). Default `rate`.
    #[serde(default)]
    pub output: OutputKind,
    /// Unit of the physical quantity (after `counts_scale`). Required
    /// unless the triad is `absent`.
    #[serde(default)]
    pub unit: String,
    /// Columns for x, y, z: header names, or 0-based field indices when
    /// `samples.header = false`. Empty for an accelerometer-only or
    /// gyro-only log is not allowed: use `absent = true`.
    #[serde(default)]
    pub columns: Vec<ColumnRef>,
    /// Raw counts: multiply each value (after `counts_offset`) by this to
    /// get `unit`.
    #[serde(default)]
    pub counts_scale: Option<f64>,
    /// Raw counts: subtracted from each value before `counts_scale`
    /// (e.g. 32768 for an unsigned 16-bit ADC); in raw counts. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts_offset: Option<f64>,
    /// This triad's own file (continuous layout, the two triads in separate
    /// files joined on the accelerometer's time stamps); both triads then
    /// need one. Default: `samples.file`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// The time column of this triad's `file` (overrides
    /// `samples.time_column` for it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_column: Option<ColumnRef>,
    /// The field delimiter of this triad's `file` (default:
    /// `samples.delimiter`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delimiter: Option<String>,
    /// Whether this triad's `file` has a header line (default:
    /// `samples.header`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub header: Option<bool>,
    /// Lines skipped at the start of this triad's `file`, before its
    /// header (default: `samples.skip_lines`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skip_lines: Option<u64>,
    /// The triad is not in the log (e.g. an accelerometer-only recording).
    #[serde(default)]
    pub absent: bool,
    /// Saturation limit in `unit` (after scaling); samples at or beyond it
    /// are reported as clipped.
    #[serde(default)]
    pub saturation: Option<f64>,
}

/// Rate or increment output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputKind {
    /// Angular rate or specific force.
    #[default]
    Rate,
    /// Angle or velocity increment per sample.
    Increment,
}

/// Sample layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplesSpec {
    /// Sample rate, Hz (required unless there is a time column or the
    /// layout is `averages`).
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// Time column (seconds): a header name, or a 0-based field index when
    /// `header = false`.
    #[serde(default)]
    pub time_column: Option<ColumnRef>,
    /// Whether the sample files start with a header line naming the
    /// columns (default `true`). Without one, columns are 0-based indices.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub header: Option<bool>,
    /// `segmentation = "column"`: the column holding each row's text label
    /// (mapped to procedure steps by `[[step]] column_label`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label_column: Option<ColumnRef>,
    /// Field delimiter (default `,`; `whitespace` for whitespace-separated).
    #[serde(default)]
    pub delimiter: Option<String>,
    /// Lines skipped at the start of every text sample file before its
    /// header (a metadata preamble), counted as physical lines (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skip_lines: Option<u64>,
    /// How the sample files are stored (default `text`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format: Option<SampleFormat>,
    /// ROS recordings: the `sensor_msgs/Imu` topic to read.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topic: Option<String>,
    /// ROS recordings: which time stamp is the sample time (default
    /// `header`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<TimeSource>,
    /// Binary records: the type of each field, in order (`u8` … `u64`,
    /// `i8` … `i64`, `f32`, `f64`); fields are numbered from 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub record: Option<Vec<String>>,
    /// Binary records: `little` (default) or `big` endian.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub byte_order: Option<String>,
    /// Binary records: bytes of a fixed file header skipped before the
    /// first record (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skip_bytes: Option<u64>,
    /// `per-step`, `continuous` or `averages`.
    pub layout: Layout,
    /// The log (continuous) or averages CSV (averages).
    #[serde(default)]
    pub file: Option<String>,
    /// Continuous logs: `explicit` ranges in `[[step]]` or `auto` detection.
    #[serde(default)]
    pub segmentation: Option<Segmentation>,
}

/// How sample files are stored (`samples.format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleFormat {
    /// Delimited text ([`crate::io::text`]).
    #[default]
    Text,
    /// Fixed-size binary records ([`crate::io::binary`]).
    Binary,
    /// A ROS 1 bag, format 2.0 ([`crate::io::ros::bag1`]).
    Ros1,
    /// A ROS 2 bag in sqlite3 storage ([`crate::io::ros::db3`]).
    Ros2,
    /// An MCAP file ([`crate::io::ros::mcap_file`]).
    Mcap,
    /// By the file's magic bytes: a ROS 1 bag, MCAP, sqlite3, else text.
    Auto,
}

/// Which time stamp of a ROS message is the sample time (`samples.time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeSource {
    /// The message's `header.stamp`.
    #[default]
    Header,
    /// The time the recorder received it (the bag's or MCAP's log time).
    Receive,
}

/// Sample layout kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// One CSV per step.
    PerStep,
    /// One continuous log.
    Continuous,
    /// Means only (per-position averages CSV).
    Averages,
}

impl std::fmt::Display for Layout {
    /// The name a manifest writes (`per-step`, `continuous`, `averages`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Layout::PerStep => "per-step",
            Layout::Continuous => "continuous",
            Layout::Averages => "averages",
        })
    }
}

/// Segmentation of a continuous log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Segmentation {
    /// Sample or time ranges given per step.
    Explicit,
    /// Static-interval detection matched to the procedure.
    Auto,
    /// A text column (`samples.label_column`) names each row's step.
    Column,
}

/// Where one step's samples are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepSpec {
    /// The procedure step's label.
    pub label: String,
    /// Per-step layout: the step's CSV.
    #[serde(default)]
    pub file: Option<String>,
    /// Continuous, explicit: 0-based sample range `[start, end)`.
    #[serde(default)]
    pub rows: Option<[u64; 2]>,
    /// Continuous, explicit: time range `[t0, t1)`, s.
    #[serde(default)]
    pub time_s: Option<[f64; 2]>,
    /// Column segmentation: the text in `samples.label_column` that marks
    /// this step's rows (default: the step's `label`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub column_label: Option<String>,
}

/// A column of a sample file: a header name, or a 0-based field index
/// (files without a header). In TOML a string or a non-negative integer.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum ColumnRef {
    /// A header name.
    Name(String),
    /// A 0-based field index.
    Index(usize),
}

impl std::fmt::Display for ColumnRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ColumnRef::Name(n) => f.write_str(n),
            ColumnRef::Index(i) => write!(f, "column {i}"),
        }
    }
}

impl From<&str> for ColumnRef {
    fn from(name: &str) -> Self {
        ColumnRef::Name(name.to_string())
    }
}

impl Serialize for ColumnRef {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            ColumnRef::Name(n) => s.serialize_str(n),
            ColumnRef::Index(i) => s.serialize_u64(*i as u64),
        }
    }
}

impl<'de> Deserialize<'de> for ColumnRef {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = ColumnRef;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a column name or a 0-based column index")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<ColumnRef, E> {
                Ok(ColumnRef::Name(v.to_string()))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<ColumnRef, E> {
                usize::try_from(v).map(ColumnRef::Index).map_err(|_| {
                    E::custom(format!(
                        "column index {v} is negative: expected a 0-based column index"
                    ))
                })
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<ColumnRef, E> {
                usize::try_from(v)
                    .map(ColumnRef::Index)
                    .map_err(|_| E::custom(format!("column index {v} is too large")))
            }
        }
        d.deserialize_any(V)
    }
}

impl Manifest {
    /// Parse manifest TOML; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Manifest> {
        let m: Manifest = crate::io::toml::parse(text, origin)?;
        if m.format_version > FORMAT_VERSION {
            return Err(Error::input(
                Location::file(origin).with_field("format_version"),
                format!(
                    "format version {} is newer than this strapcal understands ({FORMAT_VERSION}); upgrade strapcal",
                    m.format_version
                ),
            ));
        }
        Ok(m)
    }

    /// Read a manifest file.
    pub fn from_path(path: &Path) -> Result<Manifest> {
        let text = crate::io::open::read_text(path)?;
        Manifest::from_toml_str(&text, path)
    }

    /// Serialize to TOML.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string_pretty(self)
            .map_err(|e| Error::Computation(format!("cannot write manifest: {e}")))
    }
}
