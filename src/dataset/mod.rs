//! Datasets: a manifest (`dataset.toml`) describing an IMU recording on a
//! rotation table, and the samples it points to (see [`manifest`] for the
//! format and `docs/dataset.md` for the user documentation).
//!
//! [`load`] reads a dataset in one streaming pass per file (memory does not
//! grow with the number of samples; [`crate::io::text`], [`accumulate`]) and reduces
//! every procedure step to a [`StepReport`]: the [`StepAverage`] shared
//! with the estimators (means, standard errors, count, duration, integrated
//! angle for turns), the standard deviations, a static check and magnitude
//! checks. Continuous logs are cut into steps by explicit sample/time
//! ranges or by the static-interval detector ([`detect`]).
//!
//! Units: SI throughout (rad/s, m/s², rad, s); body frame = accelerometer
//! axes. Conversion from the manifest's units happens once, per sample,
//! as the values are read. Increment outputs (angle, velocity per sample)
//! are accumulated as increments and divided by the sample interval at the
//! end (exact, the statistics being linear or quadratic in the values).

// Channel-indexed numerics read best with explicit indices.
#![allow(clippy::needless_range_loop)]

pub mod accumulate;
pub mod averages_csv;
pub mod conditions;
mod continuous;
mod decode;
pub mod detect;
pub mod manifest;
pub mod procedure;
pub mod write;
pub mod write_log;

use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::earth::{Site, EARTH_RATE_RAD_S};
use crate::geo::frames::{Axis, Face};
use crate::geo::units::{AccelUnit, RateUnit, RAD_PER_DEG};
use crate::io::fingerprint::Fingerprint;
use crate::io::number_format::{exponent, fixed};
use crate::io::text::Block;
use crate::latitude::estimate::{accel_magnitude_warning, gyro_magnitude_warning, Grade};
use crate::sensor::average::StepAverage;
use accumulate::{Moments, StepAccumulator, StepStats, CHANNELS};
use decode::{Context, FilePlan, RowDecoder};
use detect::Detection;
use manifest::{Layout, Manifest};
use nalgebra::Vector3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Options of [`load`].
#[derive(Clone, Copy, Default)]
pub struct LoadOptions<'a> {
    /// Turn every warning (motion during a dwell, implausible magnitudes)
    /// into an [`Error::Input`].
    pub strict: bool,
    /// Called as the sample files are read with `(bytes read, total
    /// bytes)`, raw (compressed) bytes over all the dataset's sample files;
    /// from the reading thread. `None`: no report.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// The IMU grade of the magnitude checks, overriding the manifest's
    /// `imu_grade` (`--grade`).
    pub grade: Option<Grade>,
}

impl std::fmt::Debug for LoadOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadOptions")
            .field("strict", &self.strict)
            .field("grade", &self.grade)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

/// Sub-window drift ratio above which a static position counts as moving
/// (observed spread of sub-window means / white-noise expectation).
pub const DRIFT_RATIO_MAX: f64 = 5.0;
/// Peak-to-peak sub-window drift the gyro must also exceed to count as
/// motion, rad/s (0.01 °/s = 36 °/h: above the in-run bias drift of MEMS
/// gyros over a dwell).
pub const GYRO_DRIFT_FLOOR_RAD_S: f64 = 0.01 * RAD_PER_DEG;
/// Peak-to-peak drift floor of the accelerometer, m/s² (≈ 0.2 mrad tilt).
pub const ACCEL_DRIFT_FLOOR_M_S2: f64 = 2e-3;
/// Largest plausible |ω| at a static position, rad/s (10 °/s: above any
/// gyro bias, below a deg/h ↔ deg/s mix-up of the Earth rate, 15 °/s).
pub const STATIC_RATE_MAX_RAD_S: f64 = 10.0 * RAD_PER_DEG;
/// [`Dataset::earth_rate_sight_warning`]: the median |ω̄| at rest must be
/// within this factor of the Earth rate for latitude to mean anything
/// (a gyro whose bias exceeds Ω cannot find latitude at any grade).
pub const EARTH_RATE_SIGHT_FACTOR: f64 = 2.0;
/// [`Dataset::earth_rate_sight_warning`]: largest distance, degrees,
/// between the latitude the static steps give and the site's before the
/// result is called implausible.
pub const LATITUDE_SIGHT_DEG: f64 = 5.0;
/// Allowed relative deviation of |f| from gravity at a static position.
pub const GRAVITY_TOLERANCE: f64 = 0.1;
/// Allowed relative deviation of a turn's integrated angle.
pub const TURN_TOLERANCE: f64 = 0.15;
/// Allowed relative deviation of a rate segment's rate (plus 1 °/s).
pub const RATE_TOLERANCE: f64 = 0.1;
/// Fewest sub-windows for a static check.
pub const MIN_WINDOWS: usize = 4;

/// A loaded dataset.
#[derive(Debug, Clone, Serialize)]
pub struct Dataset {
    /// The manifest.
    #[serde(skip)]
    pub manifest: Manifest,
    /// The manifest file.
    pub manifest_path: PathBuf,
    /// The manifest's folder (paths are relative to it).
    pub dir: PathBuf,
    /// The procedure (resolved).
    #[serde(skip)]
    pub procedure: Procedure,
    /// The site. `latitude_rad` is the reference latitude, or 0 when the
    /// manifest gives none (see `reference_latitude_rad`); `gravity_m_s2`
    /// is the manifest's override, else normal gravity at the reference
    /// latitude and height, else standard gravity 9.80665 m/s².
    pub site: Site,
    /// The manifest's reference latitude, rad (`None` when not given).
    pub reference_latitude_rad: Option<f64>,
    /// Whether the log has gyro data (`false`: accelerometer only; the
    /// averages then carry zero gyro means without standard errors).
    pub gyro_present: bool,
    /// One report per procedure step, in procedure order.
    pub steps: Vec<StepReport>,
    /// Warnings not tied to one step.
    pub warnings: Vec<String>,
    /// The static-interval detection (automatic segmentation only).
    pub detection: Option<Detection>,
    /// 64-bit fingerprint of the manifest and sample bytes.
    pub fingerprint: String,
    #[serde(skip)]
    fingerprint_value: u64,
    /// The ROS recording read (ROS 1, ROS 2 and MCAP inputs only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<Recording>,
    /// The sample rate inferred from the time stamps (the inverse of the
    /// median interval of the first [`RATE_PROBE_SAMPLES`] samples) when
    /// the manifest gives no `rate_hz`, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inferred_rate_hz: Option<f64>,
}

/// Samples looked at to infer the rate from the time stamps.
pub const RATE_PROBE_SAMPLES: usize = 1001;

/// What a ROS recording held and which topic was read.
#[derive(Debug, Clone, Serialize)]
pub struct Recording {
    /// `ros1`, `ros2` or `mcap`.
    pub format: crate::io::ros::RosFormat,
    /// The storage file read.
    pub file: PathBuf,
    /// The topic read.
    pub topic: String,
    /// Its message type.
    pub message_type: String,
    /// Its messages (all read as samples).
    pub messages: u64,
    /// The `header.frame_id`s of its messages, in order of first
    /// appearance.
    pub frame_ids: Vec<String>,
    /// `header` (header.stamp) or `receive` (log time).
    pub time: String,
    /// Every topic of the recording.
    pub topics: Vec<crate::io::ros::TopicInfo>,
}

impl Dataset {
    /// The step averages in procedure order.
    pub fn averages(&self) -> Vec<StepAverage> {
        self.steps.iter().map(|s| s.average.clone()).collect()
    }
    /// A 64-bit fingerprint of the manifest bytes and every sample file's
    /// bytes as stored on disk ([`crate::io::fingerprint::Fingerprint`]), stable
    /// across machines.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint_value
    }
    /// Whether this dataset's gyro can find latitude at all, whatever grade
    /// is (or is not) declared: the commands that compute latitude
    /// (`sweep`, `latitude DATASET`, `report`) warn with this. `Some` when
    /// the median |ω̄| over the static steps is not within a factor of
    /// [`EARTH_RATE_SIGHT_FACTOR`] of the Earth rate (a gyro that does not
    /// see the Earth turn — a unit slip such as rad/s declared as deg/h, or
    /// a bias larger than the Earth rate itself), or when the latitude the
    /// static steps give (eq. 1.4, mean over the steps) is more than
    /// [`LATITUDE_SIGHT_DEG`] from the manifest's reference latitude.
    pub fn earth_rate_sight_warning(&self) -> Option<String> {
        use crate::latitude::estimate::{estimate, unit_slip, Gravity, LatitudeOptions};
        if !self.gyro_present {
            return None;
        }
        let statics: Vec<&StepAverage> = self
            .steps
            .iter()
            .filter(|s| s.kind == "static")
            .map(|s| &s.average)
            .collect();
        if statics.is_empty() {
            return None;
        }
        let mut norms: Vec<f64> = statics.iter().map(|a| a.omega_rad_s.norm()).collect();
        norms.sort_by(f64::total_cmp);
        let w = norms[norms.len() / 2];
        let ratio = w / EARTH_RATE_RAD_S;
        if !(ratio.is_finite()
            && (1.0 / EARTH_RATE_SIGHT_FACTOR..=EARTH_RATE_SIGHT_FACTOR).contains(&ratio))
        {
            return Some(format!(
                "the gyro does not see the Earth turn: median |omega| at rest = {} deg/h, {}x the Earth rate {} deg/h{} — latitude computed from it is meaningless",
                exponent(w / crate::geo::units::RAD_S_PER_DEG_H, 4),
                exponent(ratio, 3),
                fixed(EARTH_RATE_RAD_S / crate::geo::units::RAD_S_PER_DEG_H, 4),
                unit_slip(ratio).map_or(String::new(), |s| format!(" (looks like {s})"))
            ));
        }
        let reference = self.reference_latitude_rad?;
        let opts = LatitudeOptions {
            estimator: crate::latitude::estimate::Estimator::Nominal,
            gravity: Gravity::Fixed(self.site.gravity_m_s2),
            earth_rate_rad_s: EARTH_RATE_RAD_S,
        };
        let lats: Vec<f64> = statics
            .iter()
            .filter_map(|a| estimate(&a.omega_rad_s, &a.f_m_s2, &opts).ok())
            .map(|e| e.latitude_rad)
            .filter(|v| v.is_finite())
            .collect();
        if lats.is_empty() {
            return None;
        }
        let mean = lats.iter().sum::<f64>() / lats.len() as f64;
        ((mean - reference).abs() > LATITUDE_SIGHT_DEG.to_radians()).then(|| {
            format!(
                "the static steps give latitude {}° (mean of {}), {}° from the site's {}°: check the gyro unit and sign, the site, or the IMU's grade",
                fixed(mean.to_degrees(), 4),
                lats.len(),
                fixed((mean - reference).to_degrees(), 2),
                fixed(reference.to_degrees(), 4)
            )
        })
    }

    /// All warnings (dataset and steps).
    pub fn all_warnings(&self) -> Vec<String> {
        let mut w = self.warnings.clone();
        for s in &self.steps {
            w.extend(s.warnings.iter().cloned());
        }
        w
    }
}

/// Everything known about one step.
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    /// The averaged outputs.
    pub average: StepAverage,
    /// `static`, `rate` or `turn`.
    pub kind: String,
    /// Standard deviation of the gyro samples, rad/s.
    pub std_omega_rad_s: Option<Vector3<f64>>,
    /// Standard deviation of the accelerometer samples, m/s².
    pub std_f_m_s2: Option<Vector3<f64>>,
    /// The static check (static positions with samples).
    pub static_check: Option<StaticCheck>,
    /// |ω| and |f| of the means and what was expected.
    pub magnitude: MagnitudeCheck,
    /// Samples used, `[first, end)` (0-based data rows of the file).
    pub sample_range: Option<[u64; 2]>,
    /// Time span, s (from the time column, or sample index × interval).
    pub time_range_s: Option<[f64; 2]>,
    /// The file the samples came from.
    pub source: Option<PathBuf>,
    /// Warnings about this step (each names it).
    pub warnings: Vec<String>,
}

/// Drift of sub-window means against the white-noise expectation.
///
/// The step is cut into `windows` equal sub-windows of `window_len`
/// samples. For white noise of standard deviation σ the sub-window means
/// scatter with σ/√L; the ratio of their observed standard deviation to
/// that expectation is ≈ 1 at rest (Allan 1966: a flat Allan deviation),
/// grows with bias instability, and is large when the IMU moves. A channel
/// is flagged when the ratio exceeds [`DRIFT_RATIO_MAX`] *and* the
/// sub-window means span more than [`GYRO_DRIFT_FLOOR_RAD_S`] /
/// [`ACCEL_DRIFT_FLOOR_M_S2`] peak to peak.
#[derive(Debug, Clone, Serialize)]
pub struct StaticCheck {
    /// Number of sub-windows.
    pub windows: usize,
    /// Samples per sub-window.
    pub window_len: u64,
    /// Drift ratio per gyro axis (`None` without gyro or without noise).
    pub drift_ratio_omega: Option<[Option<f64>; 3]>,
    /// Drift ratio per accelerometer axis.
    pub drift_ratio_f: [Option<f64>; 3],
    /// Peak-to-peak of the gyro sub-window means, rad/s.
    pub peak_to_peak_omega_rad_s: Option<[f64; 3]>,
    /// Peak-to-peak of the accelerometer sub-window means, m/s².
    pub peak_to_peak_f_m_s2: [f64; 3],
    /// Standard deviation of the gyro sub-window means, rad/s: the scatter
    /// of a mean over `window_len` samples that the data themselves show,
    /// white noise and in-run drift together (what the calibration's
    /// misfit check compares its noise floors with).
    pub window_scatter_omega_rad_s: Option<[f64; 3]>,
    /// Standard deviation of the accelerometer sub-window means, m/s².
    pub window_scatter_f_m_s2: [f64; 3],
    /// |mean ω|, rad/s.
    pub rate_norm_rad_s: Option<f64>,
    /// Motion detected.
    pub moving: bool,
}

/// Magnitude plausibility of a step's means (catches unit mistakes).
#[derive(Debug, Clone, Serialize)]
pub struct MagnitudeCheck {
    /// |mean ω|, rad/s (`None` without gyro).
    pub norm_omega_rad_s: Option<f64>,
    /// |mean f|, m/s².
    pub norm_f_m_s2: f64,
    /// Gravity the static |f| is compared with, m/s².
    pub gravity_m_s2: f64,
    /// For rate segments: expected rate about the up axis, rad/s.
    pub expected_rate_rad_s: Option<f64>,
    /// For turns: expected angle about the turn axis, rad.
    pub expected_angle_rad: Option<f64>,
    /// All checks passed.
    pub ok: bool,
}

fn manifest_loc(m: &ManifestText, table: &str, key: &str) -> Location {
    m.key_location(table, key)
}

/// The manifest text, kept to point errors at lines.
struct ManifestText {
    path: PathBuf,
    text: String,
}

impl ManifestText {
    /// Location of `key` in `[table]` (first occurrence), else the file.
    fn key_location(&self, table: &str, key: &str) -> Location {
        let mut current = String::new();
        for (i, line) in self.text.lines().enumerate() {
            let t = line.trim();
            if t.starts_with('[') {
                current = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
                continue;
            }
            if current == table {
                if let Some(rest) = t.strip_prefix(key) {
                    if rest.trim_start().starts_with('=') {
                        let col = line.find('=').map_or(1, |c| c + 2) as u64;
                        return Location::file(&self.path).at(i as u64 + 1, col).with_field(
                            if table.is_empty() {
                                key.to_string()
                            } else {
                                format!("{table}.{key}")
                            },
                        );
                    }
                }
            }
        }
        Location::file(&self.path).with_field(format!("{table}.{key}"))
    }
}

/// Collected statistics of one step before reporting.
struct Collected {
    stats: StepStats,
    range: [u64; 2],
    time: Option<[f64; 2]>,
    source: PathBuf,
    dt: Option<f64>,
}

/// Read a dataset. `manifest_path` is a `dataset.toml` or a folder holding one.
///
/// The work is split in three: `resolve` reads and checks the manifest
/// (procedure, site, units, step specs) before any sample is read,
/// `collect_*` stream the sample files through the row decoder into
/// per-step accumulators (the I/O is `read_samples`: fingerprint and
/// progress report on the raw bytes), and `assemble` turns the statistics
/// into step reports. Progress goes to [`LoadOptions::progress`]; `load`
/// draws nothing.
///
/// # Errors
/// [`Error::Input`] with `file:line:column` and the field for every bad
/// input (manifest keys, units, CSV cells, time stamps, saturated values,
/// empty steps, a log shorter than the procedure, unmatched auto
/// segmentation), and under `strict` for every warning.
pub fn load(manifest_path: &Path, opts: &LoadOptions<'_>) -> Result<Dataset> {
    let mut r = resolve(manifest_path)?;
    if opts.grade.is_some() {
        r.ctx.grade = opts.grade;
    }
    let layout = r.ctx.manifest.samples.layout;
    if layout == Layout::Averages {
        return load_averages(r, opts);
    }
    let inferred_rate_hz = if layout == Layout::Continuous && r.ctx.rate_hz.is_none() {
        let rate = continuous::infer_rate(&r.ctx, &r.dir)?;
        r.ctx.rate_hz = rate;
        rate
    } else {
        None
    };
    let progress = Progress {
        report: opts.progress,
        total: file_sizes(&r.ctx.manifest, &r.dir),
        done: AtomicU64::new(0),
    };
    let specs: Vec<Option<&manifest::StepSpec>> = r
        .specs
        .iter()
        .map(|k| k.map(|k| &r.ctx.manifest.steps[k]))
        .collect();
    let (collected, detection, found, warnings, recording) = match layout {
        Layout::Averages => unreachable!("the averages layout returned above"),
        Layout::PerStep => (
            collect_per_step(&r.ctx, &r.procedure, &specs, &r.dir, &mut r.fp, &progress)?,
            None,
            None,
            Vec::new(),
            None,
        ),
        Layout::Continuous => {
            let c =
                continuous::collect(&r.ctx, &r.procedure, &specs, &r.dir, &mut r.fp, &progress)?;
            (
                c.collected,
                c.detection,
                c.procedure,
                c.warnings,
                c.recording,
            )
        }
    };
    drop(specs);
    if let Some(p) = found {
        // Free positions: the steps found in the recording.
        r.procedure = p;
    }
    let mut ds = assemble(r, &collected, detection, warnings, opts)?;
    ds.recording = recording;
    ds.inferred_rate_hz = inferred_rate_hz;
    Ok(ds)
}

pub use continuous::{SampleRow, SampleSource};

/// Stream every sample of a dataset's recording in file order, in SI per
/// sample (after `counts_offset`, `counts_scale` and the unit; increments
/// stay increments), without cutting it into steps: for `allan
/// --manifest`. [`sample_source`] says what the samples are before any is
/// read; `progress` gets `(bytes read, total)`.
///
/// Layouts: `continuous`, one log or a file per triad (joined on the
/// accelerometer's stamps as in [`load`]); the per-step and averages
/// layouts are refused (a recording of several files has no one time
/// line).
///
/// # Errors
/// As [`load`] for the manifest and the sample files; another layout;
/// triads of different output kinds.
pub fn for_each_sample(
    manifest_path: &Path,
    progress: &(dyn Fn(u64, u64) + Sync),
    mut each: impl FnMut(&SampleRow<'_>) -> Result<()>,
) -> Result<SampleSource> {
    continuous::for_each_sample(manifest_path, progress, Some(&mut each))
}

/// What [`for_each_sample`] would read (files, columns, kind, rate),
/// checked, without reading a sample.
///
/// # Errors
/// As [`for_each_sample`] before its first sample.
pub fn sample_source(manifest_path: &Path) -> Result<SampleSource> {
    continuous::for_each_sample(manifest_path, &|_, _| {}, None)
}

/// A manifest read and checked: everything but the samples.
struct Resolved {
    manifest_path: PathBuf,
    dir: PathBuf,
    procedure: Procedure,
    site: Site,
    reference_latitude_rad: Option<f64>,
    ctx: Context,
    /// For each procedure step, the index of its `[[step]]` in the manifest.
    specs: Vec<Option<usize>>,
    /// The fingerprint so far (the manifest).
    fp: Fingerprint,
}

/// Read the manifest and resolve and check everything it says (procedure,
/// site, delimiter, rate, units, step specs) before any sample is read.
fn resolve(manifest_path: &Path) -> Result<Resolved> {
    let manifest_path = if manifest_path.is_dir() {
        manifest_path.join("dataset.toml")
    } else {
        manifest_path.to_path_buf()
    };
    let text = crate::io::open::read_text(&manifest_path)?;
    let manifest = Manifest::from_toml_str(&text, &manifest_path)?;
    let dir = manifest_path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let mut fp = Fingerprint::new();
    fp.update_framed(text.as_bytes());
    let mt = ManifestText {
        path: manifest_path.clone(),
        text,
    };
    let procedure = resolve_procedure(&manifest, &mt, &dir)?;
    let (site, reference_latitude_rad) = resolve_site(&manifest, &mt)?;
    let mut manifest = manifest;
    let text = text_settings(&manifest, &mt)?;
    let format = manifest.samples.format.unwrap_or_default();
    if matches!(
        format,
        manifest::SampleFormat::Ros1 | manifest::SampleFormat::Ros2 | manifest::SampleFormat::Mcap
    ) || (format == manifest::SampleFormat::Auto && auto_is_ros(&manifest, &dir)?)
    {
        ros_channels(&mut manifest, &mt)?;
    }
    if let Some(r) = manifest.samples.rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::input(
                manifest_loc(&mt, "samples", "rate_hz"),
                format!("sample rate {r} Hz is not usable: expected a positive number"),
            ));
        }
    }
    let needs_columns = manifest.samples.layout != Layout::Averages;
    let gyro = decode::decode_spec(&manifest.gyro, true, needs_columns, &mt)?;
    let accel = decode::decode_spec(&manifest.accel, false, needs_columns, &mt)?;
    if manifest.accel.absent {
        return Err(Error::input(
            manifest_loc(&mt, "accel", "absent"),
            "the accelerometer is required (it defines the body frame and the face up)",
        ));
    }
    if manifest.detect.is_some()
        && (manifest.samples.layout != Layout::Continuous
            || manifest
                .samples
                .segmentation
                .is_some_and(|s| s != manifest::Segmentation::Auto)
            || (manifest.samples.segmentation.is_none() && !manifest.steps.is_empty()))
    {
        return Err(Error::input(
            manifest_loc(
                &mt,
                "detect",
                match &manifest.detect {
                    Some(d) if d.min_dwell_s.is_none() => "init_rest_s",
                    _ => "min_dwell_s",
                },
            ),
            "[detect] sets the static-interval detector, which only automatic segmentation runs: expected layout = \"continuous\" with segmentation = \"auto\", or no [detect]",
        ));
    }
    if manifest.samples.layout != Layout::Continuous {
        for (table, spec) in [("gyro", &manifest.gyro), ("accel", &manifest.accel)] {
            if spec.file.is_some() {
                return Err(Error::input(
                    manifest_loc(&mt, table, "file"),
                    "a file per triad needs layout = \"continuous\"",
                ));
            }
        }
        if procedure.free.is_some() {
            return Err(Error::input(
                manifest_loc(&mt, "samples", "layout"),
                format!(
                    "procedure '{}' has free positions, found in one recording: expected layout = \"continuous\" and segmentation = \"auto\"",
                    procedure.name
                ),
            ));
        }
    }
    let specs = resolve_step_specs(&manifest, &procedure, &mt)?;
    let grade = match &manifest.imu_grade {
        Some(g) => Some(
            g.parse::<Grade>()
                .map_err(|m| Error::input(mt.key_location("", "imu_grade"), m))?,
        ),
        None => None,
    };
    if let Some(t) = &manifest.tolerances {
        t.validate()
            .map_err(|(field, m)| Error::input(mt.key_location("tolerances", field), m))?;
    }
    let ctx = Context {
        grade,
        mt,
        text,
        format,
        gyro,
        accel,
        gyro_present: !manifest.gyro.absent,
        rate_hz: manifest.samples.rate_hz,
        manifest,
    };
    Ok(Resolved {
        manifest_path,
        dir,
        procedure,
        site,
        reference_latitude_rad,
        ctx,
        specs,
        fp,
    })
}

/// The manifest's procedure (by name or path), re-oriented to `up`.
/// The text settings of the one log (`[samples]`) and of the triads' own
/// files (`[gyro]`, `[accel]`, defaulting to `[samples]`).
fn text_settings(m: &Manifest, mt: &ManifestText) -> Result<[decode::TextSettings; 3]> {
    let delimiter = |v: Option<&str>, table: &str| {
        decode::manifest_delimiter(v)
            .map_err(|e| Error::input(manifest_loc(mt, table, "delimiter"), e))
    };
    let s = &m.samples;
    let base = decode::TextSettings {
        delimiter: delimiter(s.delimiter.as_deref(), "samples")?,
        header: s.header.unwrap_or(true),
        skip_lines: s.skip_lines.unwrap_or(0),
    };
    let own = |c: &manifest::ChannelSpec, table: &str| -> Result<decode::TextSettings> {
        Ok(decode::TextSettings {
            delimiter: match &c.delimiter {
                Some(d) => delimiter(Some(d), table)?,
                None => base.delimiter,
            },
            header: c.header.unwrap_or(base.header),
            skip_lines: c.skip_lines.unwrap_or(base.skip_lines),
        })
    };
    Ok([base, own(&m.gyro, "gyro")?, own(&m.accel, "accel")?])
}

/// `format = "auto"`: whether `samples.file` is a ROS recording.
fn auto_is_ros(m: &Manifest, dir: &Path) -> Result<bool> {
    match &m.samples.file {
        Some(f) => {
            let p = dir.join(f);
            Ok(p.exists() && crate::io::ros::detect(&p)?.is_some())
        }
        None => Ok(false),
    }
}

/// ROS recordings: the gyro is `angular_velocity` in rad/s and the
/// accelerometer `linear_acceleration` in m/s², rates; `[gyro]`/`[accel]`
/// give no columns and no other unit.
fn ros_channels(m: &mut Manifest, mt: &ManifestText) -> Result<()> {
    for (table, spec, unit) in [
        ("gyro", &mut m.gyro, "rad/s"),
        ("accel", &mut m.accel, "m/s2"),
    ] {
        if spec.absent {
            continue;
        }
        if !spec.columns.is_empty() {
            return Err(Error::input(
                manifest_loc(mt, table, "columns"),
                format!("a ROS recording's sensor_msgs/Imu has fixed fields: expected no [{table}] columns"),
            ));
        }
        if spec.output == manifest::OutputKind::Increment {
            return Err(Error::input(
                manifest_loc(mt, table, "output"),
                "sensor_msgs/Imu holds rates: expected output = \"rate\"",
            ));
        }
        let given = spec.unit.trim();
        if !given.is_empty() && given != unit {
            return Err(Error::input(
                manifest_loc(mt, table, "unit"),
                format!("sensor_msgs/Imu is in {unit}: expected unit = \"{unit}\" or no unit"),
            ));
        }
        spec.unit = unit.to_string();
        for i in 1..=3 {
            spec.columns.push(manifest::ColumnRef::Index(i));
        }
    }
    Ok(())
}

fn resolve_procedure(manifest: &Manifest, mt: &ManifestText, dir: &Path) -> Result<Procedure> {
    let pref = &manifest.procedure;
    let which = match (&pref.name, &pref.path) {
        (Some(n), None) => n.clone(),
        (None, Some(p)) => p.clone(),
        _ => {
            return Err(Error::input(
                Location::file(&mt.path).with_field("procedure"),
                "expected exactly one of procedure.name or procedure.path",
            ))
        }
    };
    let procedure = crate::dataset::procedure::resolve(&which, dir).map_err(|e| match e {
        Error::Input { message, .. } => Error::input(
            manifest_loc(
                mt,
                "procedure",
                if pref.name.is_some() { "name" } else { "path" },
            ),
            message,
        ),
        other => other,
    })?;
    match &pref.up {
        None => Ok(procedure),
        Some(up) => {
            let face: crate::geo::frames::Face = up
                .parse()
                .map_err(|m: String| Error::input(manifest_loc(mt, "procedure", "up"), m))?;
            procedure.reoriented(face).map_err(|e| match e {
                Error::Input { message, .. } => {
                    Error::input(manifest_loc(mt, "procedure", "up"), message)
                }
                other => other,
            })
        }
    }
}

/// The site and the reference latitude (rad), checked.
fn resolve_site(manifest: &Manifest, mt: &ManifestText) -> Result<(Site, Option<f64>)> {
    let reference_latitude_rad = match &manifest.site.latitude {
        Some(l) => Some(
            crate::geo::latitude::Latitude::parse(l)
                .map_err(|m| Error::input(manifest_loc(mt, "site", "latitude"), m))?
                .rad(),
        ),
        None => None,
    };
    let height_m = manifest.site.height_m;
    let (h_lo, h_hi) = crate::geo::earth::SITE_HEIGHT_RANGE_M;
    if !(height_m.is_finite() && (h_lo..=h_hi).contains(&height_m)) {
        return Err(Error::input(
            manifest_loc(mt, "site", "height_m"),
            format!(
                "height {} m is out of range: expected a site height from {h_lo} to {h_hi} m",
                crate::error::short_number(height_m)
            ),
        ));
    }
    let (g_lo, g_hi) = crate::geo::earth::SITE_GRAVITY_RANGE_M_S2;
    let gravity_m_s2 = match manifest.site.gravity_m_s2 {
        Some(g) if !(g.is_finite() && (g_lo..=g_hi).contains(&g)) => {
            return Err(Error::input(
                manifest_loc(mt, "site", "gravity_m_s2"),
                format!(
                    "gravity {} m/s² is out of range: expected {g_lo} to {g_hi} m/s²",
                    crate::error::short_number(g)
                ),
            ))
        }
        Some(g) => g,
        None => match reference_latitude_rad {
            Some(lat) => crate::geo::earth::normal_gravity_m_s2(lat, height_m),
            None => crate::geo::units::STANDARD_GRAVITY_M_S2,
        },
    };
    let site = Site {
        latitude_rad: reference_latitude_rad.unwrap_or(0.0),
        height_m,
        gravity_m_s2,
    };
    Ok((site, reference_latitude_rad))
}

/// For each procedure step, the index of its `[[step]]` (by label); every
/// `[[step]]` must name a procedure step, once.
fn resolve_step_specs(
    manifest: &Manifest,
    procedure: &Procedure,
    mt: &ManifestText,
) -> Result<Vec<Option<usize>>> {
    let mut specs: Vec<Option<usize>> = vec![None; procedure.steps.len()];
    for (i, s) in manifest.steps.iter().enumerate() {
        let Some(k) = procedure.steps.iter().position(|p| p.label() == s.label) else {
            return Err(Error::input(
                step_loc(mt, &s.label),
                format!(
                    "step '{}' is not in procedure '{}': expected one of {}",
                    s.label,
                    procedure.name,
                    procedure
                        .steps
                        .iter()
                        .map(|p| format!("'{}'", p.label()))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        };
        if specs[k].is_some() {
            return Err(Error::input(
                step_loc(mt, &s.label),
                format!("step '{}' is listed twice", s.label),
            ));
        }
        specs[k] = Some(i);
    }
    Ok(specs)
}

/// Progress of the sample reading: raw bytes read over all files.
struct Progress<'a> {
    report: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    total: u64,
    done: AtomicU64,
}

impl Progress<'_> {
    fn advance(&self, bytes: u64) {
        if let Some(report) = self.report {
            let done = self.done.fetch_add(bytes, Ordering::Relaxed) + bytes;
            report(done, self.total);
        }
    }
}

/// The I/O of every layout: stream one sample file through `consume`,
/// block by block, feeding its raw bytes to the fingerprint and the
/// progress report.
fn read_samples(
    plan: &FilePlan,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
    consume: impl FnMut(&Block) -> Result<()>,
) -> Result<()> {
    plan.for_each_block(
        |b| {
            fp.update(b);
            progress.advance(b.len() as u64);
        },
        consume,
    )?;
    fp.frame_end();
    Ok(())
}

/// One file per step: every row of the file goes to its step.
fn collect_per_step(
    ctx: &Context,
    procedure: &Procedure,
    specs: &[Option<&manifest::StepSpec>],
    dir: &Path,
    fp: &mut Fingerprint,
    progress: &Progress<'_>,
) -> Result<Vec<Option<Collected>>> {
    let mut out = Vec::new();
    for (k, step) in procedure.steps.iter().enumerate() {
        let spec = specs[k].ok_or_else(|| missing_step(&ctx.mt, step.label(), procedure))?;
        let Some(file) = &spec.file else {
            return Err(Error::input(
                step_loc(&ctx.mt, step.label()),
                format!(
                    "step '{}' has no file: expected file = \"...\" for the per-step layout",
                    step.label()
                ),
            ));
        };
        let path = dir.join(file);
        check_sample_path(&path, file, || {
            step_loc(&ctx.mt, step.label()).with_field("step.file")
        })?;
        let plan = ctx.plan(&path, decode::Triads::Both, false)?;
        let mut dec = RowDecoder::new(&plan, ctx);
        let mut acc = StepAccumulator::new();
        let mut x = [0.0; CHANNELS];
        read_samples(&plan, fp, progress, |block| {
            for r in 0..block.rows() {
                dec.decode(block, r, &mut x)?;
                acc.push(&x);
            }
            Ok(())
        })?;
        let n = acc.count();
        if n == 0 {
            return Err(Error::input(
                Location::file(&path).line(plan.header_line + 1),
                format!(
                    "step '{}' has no samples: expected data rows after the header",
                    step.label()
                ),
            ));
        }
        let dt = dec.dt_nominal.or_else(|| match (dec.first_t, dec.prev_t) {
            (Some(a), Some(b)) if n > 1 => Some((b - a) / (n - 1) as f64),
            _ => None,
        });
        out.push(Some(Collected {
            stats: acc.finish(),
            range: [0, n],
            time: dec.first_t.zip(dec.prev_t).map(|(a, b)| [a, b]),
            source: path,
            dt,
        }));
    }
    Ok(out)
}

/// Step reports from the collected statistics, the dataset warnings, and
/// the strict check.
fn assemble(
    r: Resolved,
    collected: &[Option<Collected>],
    detection: Option<Detection>,
    mut warnings: Vec<String>,
    opts: &LoadOptions<'_>,
) -> Result<Dataset> {
    // Noise of the static steps for turn standard errors.
    let static_noise = static_gyro_noise(&r.procedure, collected, &r.ctx);
    let mut steps = Vec::new();
    for (k, step) in r.procedure.steps.iter().enumerate() {
        let c = collected[k].as_ref().expect("every step collected");
        steps.push(report_step(step, c, &r.ctx, &r.site, static_noise)?);
    }
    if !r.ctx.gyro_present {
        warnings.push("the log has no gyro: gyro means are reported as zero".to_string());
    }
    let ds = Dataset {
        manifest: r.ctx.manifest.clone(),
        manifest_path: r.manifest_path,
        dir: r.dir,
        procedure: r.procedure,
        site: r.site,
        reference_latitude_rad: r.reference_latitude_rad,
        gyro_present: r.ctx.gyro_present,
        steps,
        warnings,
        detection,
        fingerprint: format!("{:016x}", r.fp.value()),
        fingerprint_value: r.fp.value(),
        recording: None,
        inferred_rate_hz: None,
    };
    if opts.strict {
        strict_check(&ds, &r.ctx.mt)?;
    }
    Ok(ds)
}

fn strict_check(ds: &Dataset, mt: &ManifestText) -> Result<()> {
    for s in &ds.steps {
        if let Some(w) = s.warnings.first() {
            return Err(Error::input(
                step_loc(mt, &s.average.label),
                format!("{w} (an error in strict mode)"),
            ));
        }
    }
    Ok(())
}

fn file_sizes(m: &Manifest, dir: &Path) -> u64 {
    let mut files: Vec<&String> = m.steps.iter().filter_map(|s| s.file.as_ref()).collect();
    files.extend(continuous::files(m));
    files
        .iter()
        .filter_map(|f| std::fs::metadata(dir.join(f)).ok())
        .map(|md| md.len())
        .sum()
}

/// A manifest `file` must name a file: an empty value or a folder is bad
/// input located at the manifest key (not at the folder).
fn check_sample_path(path: &Path, file: &str, loc: impl Fn() -> Location) -> Result<()> {
    if file.trim().is_empty() {
        return Err(Error::input(
            loc(),
            "empty: expected the path of a sample file",
        ));
    }
    if path.is_dir() && !path.join("metadata.yaml").is_file() {
        return Err(Error::input(
            loc(),
            format!("'{file}' is a folder: expected the path of a sample file (or a rosbag2 folder with metadata.yaml)"),
        ));
    }
    Ok(())
}

fn step_loc(mt: &ManifestText, label: &str) -> Location {
    let needle_a = format!("\"{label}\"");
    let needle_b = format!("'{label}'");
    for (i, line) in mt.text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with("label") && (line.contains(&needle_a) || line.contains(&needle_b)) {
            let col = line.find('=').map_or(1, |c| c + 2) as u64;
            return Location::file(&mt.path)
                .at(i as u64 + 1, col)
                .with_field("step.label");
        }
    }
    Location::file(&mt.path).with_field(format!("step '{label}'"))
}

fn missing_step(mt: &ManifestText, label: &str, p: &Procedure) -> Error {
    Error::input(
        Location::file(&mt.path).with_field("step"),
        format!(
            "procedure '{}' has step '{label}' but the manifest has no [[step]] for it: expected one [[step]] per procedure step",
            p.name
        ),
    )
}

fn static_gyro_noise(
    procedure: &Procedure,
    collected: &[Option<Collected>],
    ctx: &Context,
) -> Option<[f64; 3]> {
    if !ctx.gyro_present {
        return None;
    }
    let mut per_axis: [Vec<f64>; 3] = Default::default();
    for (k, step) in procedure.steps.iter().enumerate() {
        if let (true, Some(c)) = (step.is_static(), &collected[k]) {
            let scale = if ctx.gyro.increment { 1.0 / c.dt? } else { 1.0 };
            let s = c.stats.moments.std();
            for a in 0..3 {
                per_axis[a].push(s[a] * scale);
            }
        }
    }
    if per_axis[0].is_empty() {
        return None;
    }
    let mut out = [0.0; 3];
    for a in 0..3 {
        let v = &mut per_axis[a];
        v.sort_by(|x, y| x.total_cmp(y));
        out[a] = v[v.len() / 2];
    }
    Some(out)
}

fn vec3(a: &[f64], first: usize, scale: f64) -> Vector3<f64> {
    Vector3::new(a[first] * scale, a[first + 1] * scale, a[first + 2] * scale)
}

/// A step's means and spreads in SI (increments divided by the sample
/// interval), the inputs of the per-kind checks of [`report_step`].
struct StepMeans {
    label: String,
    /// Samples.
    n: u64,
    /// Sample interval, s, when known.
    dt: Option<f64>,
    /// Gyro and accelerometer factors from stored values to rates.
    g_scale: f64,
    a_scale: f64,
    /// Sample standard deviation per stored channel (stored units).
    std: [f64; CHANNELS],
    /// Mean angular rate, rad/s (zero without a gyro).
    omega: Vector3<f64>,
    /// Mean specific force, m/s².
    f: Vector3<f64>,
    /// |ω|, rad/s, with a gyro.
    norm_omega: Option<f64>,
}

/// A step's magnitude check and warnings, filled by the per-kind checks.
struct StepChecks {
    magnitude: MagnitudeCheck,
    warnings: Vec<String>,
}

impl StepMeans {
    /// Step 1 of [`report_step`]: the means, with the sample interval a
    /// step needs (increments and turns) and the physical bound of the
    /// means checked.
    fn of(step: &Step, c: &Collected, ctx: &Context) -> Result<StepMeans> {
        let label = step.label().to_string();
        let m: &Moments = &c.stats.moments;
        let n = m.n;
        let dt = c.dt;
        let need_dt = ctx.gyro.increment || ctx.accel.increment || step_kind(step) != "static";
        if dt.is_none() && need_dt {
            return Err(Error::input(
                Location::file(&ctx.mt.path).with_field("samples.rate_hz"),
                format!("step '{label}': the sample interval is unknown (increment outputs and turns need it): expected samples.rate_hz or a time column"),
            ));
        }
        let g_scale = if ctx.gyro.increment {
            1.0 / dt.unwrap_or(1.0)
        } else {
            1.0
        };
        let a_scale = if ctx.accel.increment {
            1.0 / dt.unwrap_or(1.0)
        } else {
            1.0
        };
        let std = m.std();
        let omega = if ctx.gyro_present {
            vec3(&m.mean, 0, g_scale)
        } else {
            Vector3::zeros()
        };
        let f = vec3(&m.mean, 3, a_scale);
        // Per-sample values were bounded as they were read; an increment's
        // sample interval taken from the time column can still scale a mean
        // past the bound.
        for (gyro, v) in [(true, omega), (false, f)] {
            for x in v.iter() {
                crate::sensor::limits::check(gyro, *x).map_err(|m| {
                    Error::input(
                        Location::file(&ctx.mt.path).with_field("samples"),
                        format!("step '{label}': mean {m}"),
                    )
                })?;
            }
        }
        Ok(StepMeans {
            label,
            n,
            dt,
            g_scale,
            a_scale,
            std,
            omega,
            f,
            norm_omega: ctx.gyro_present.then(|| omega.norm()),
        })
    }

    /// A static position: gravity within 10 %, |ω| plausible at rest (the
    /// Earth rate within the grade), no motion during the dwell.
    fn check_static(
        &self,
        c: &Collected,
        ctx: &Context,
        site: &Site,
        checks: &mut StepChecks,
    ) -> Option<StaticCheck> {
        let label = &self.label;
        let norm_f = self.f.norm();
        let magnitude = &mut checks.magnitude;
        let warnings = &mut checks.warnings;
        // Gravity within 10 % whatever the grade (an uncalibrated
        // accelerometer's bias exceeds its grade's calibrated tolerance;
        // unit slips are factors of 9.81 or 1000); a ratio near a unit
        // factor is named as the probable slip.
        let f_tol = GRAVITY_TOLERANCE * site.gravity_m_s2;
        if let Some(m) = accel_magnitude_warning(norm_f, site.gravity_m_s2, f_tol, None) {
            magnitude.ok = false;
            warnings.push(format!("position '{label}': {m}"));
        }
        if let Some(w) = self.norm_omega {
            // A datasheet zero-rate tolerance declared above 10 °/s
            // raises the bound (the deg/h ↔ deg/s slip then stays to
            // the ratio test).
            let declared = ctx
                .manifest
                .tolerances
                .as_ref()
                .and_then(|t| t.gyro_bias_deg_s)
                .map(|d| d * RAD_PER_DEG);
            // So does the declared grade's turn-on tolerance (consumer
            // MEMS: 25 °/s zero-rate output).
            let graded = ctx.grade.map(|g| g.raw_gyro_tolerance_rad_s());
            let rate_max = declared
                .into_iter()
                .chain(graded)
                .fold(STATIC_RATE_MAX_RAD_S, f64::max);
            if w > rate_max {
                magnitude.ok = false;
                warnings.push(format!(
                    "position '{label}': |ω| = {} °/s at rest exceeds {} °/s: check the gyro unit, output kind or counts_scale",
                    fixed(w.to_degrees(), 4),
                    fixed(rate_max.to_degrees(), 0)
                ));
            } else {
                // The Earth rate within the grade (consumer without one).
                // A declared datasheet zero-rate tolerance replaces
                // the grade's.
                let grade = ctx.grade.unwrap_or(Grade::Consumer);
                let tol = ctx
                    .manifest
                    .tolerances
                    .as_ref()
                    .and_then(|t| t.gyro_bias_deg_s)
                    .map_or(grade.raw_gyro_tolerance_rad_s(), |d| d * RAD_PER_DEG);
                if let Some(m) = gyro_magnitude_warning(w, tol, ctx.grade) {
                    magnitude.ok = false;
                    warnings.push(format!("position '{label}': {m}"));
                }
            }
        }
        let check = static_check_of(
            &c.stats,
            &self.std,
            ctx.gyro_present,
            self.g_scale,
            self.a_scale,
            self.norm_omega,
        );
        if let Some(ch) = &check {
            if ch.moving {
                warnings.push(format!(
                    "position '{label}': motion during the dwell: {}",
                    moving_reason(ch)
                ));
            }
        }
        check
    }

    /// A rate segment: the rate about the face's axis within
    /// [`RATE_TOLERANCE`] (+ 1 °/s) of the procedure's.
    fn check_rate(&self, face: &Face, rate_deg_s: f64, ctx: &Context, checks: &mut StepChecks) {
        let sign = if face.up { 1.0 } else { -1.0 };
        let want = rate_deg_s.to_radians() * sign;
        checks.magnitude.expected_rate_rad_s = Some(want);
        if ctx.gyro_present {
            let got = self.omega[face.axis.index()];
            if (got - want).abs() > RATE_TOLERANCE * want.abs() + RAD_PER_DEG {
                checks.magnitude.ok = false;
                checks.warnings.push(format!(
                    "rate segment '{}': ω{} = {} °/s, expected {} °/s: check the gyro unit or the procedure",
                    self.label,
                    face.axis.name(),
                    fixed(got.to_degrees(), 4),
                    fixed(want.to_degrees(), 4)
                ));
            }
        }
    }

    /// A turn: the integrated angle (with its σ from the static noise)
    /// about the turn's axis within [`TURN_TOLERANCE`] of the procedure's.
    fn check_turn(
        &self,
        (axis, angle_deg): (&Axis, f64),
        ctx: &Context,
        static_noise: Option<[f64; 3]>,
        average: &mut StepAverage,
        checks: &mut StepChecks,
    ) {
        let nf = self.n as f64;
        let want = angle_deg.to_radians();
        checks.magnitude.expected_angle_rad = Some(want);
        if ctx.gyro_present {
            let d = self.dt.unwrap_or(0.0);
            let angle = self.omega * nf * d;
            average.integrated_angle_rad = Some(angle);
            average.integrated_angle_sem_rad =
                static_noise.map(|s| Vector3::new(s[0], s[1], s[2]) * d * nf.sqrt());
            average.omega_sem_rad_s =
                static_noise.map(|s| Vector3::new(s[0], s[1], s[2]) / nf.sqrt());
            let got = angle[axis.index()];
            if (got - want).abs() > TURN_TOLERANCE * want.abs() {
                checks.magnitude.ok = false;
                checks.warnings.push(format!(
                    "turn '{}': integrated angle about {} is {}°, expected {}°: check the gyro unit or the segmentation",
                    self.label,
                    axis.name(),
                    fixed(got.to_degrees(), 2),
                    fixed(angle_deg, 2)
                ));
            }
        }
    }
}

/// One step's report: its SI average with standard errors
/// ([`StepMeans::of`]), then the checks of its kind
/// ([`StepMeans::check_static`], [`StepMeans::check_rate`],
/// [`StepMeans::check_turn`]).
fn report_step(
    step: &Step,
    c: &Collected,
    ctx: &Context,
    site: &Site,
    static_noise: Option<[f64; 3]>,
) -> Result<StepReport> {
    let means = StepMeans::of(step, c, ctx)?;
    let StepMeans {
        n,
        dt,
        g_scale,
        a_scale,
        omega,
        f,
        ..
    } = means;
    let std = &means.std;
    let nf = n as f64;
    let std_omega = ctx.gyro_present.then(|| vec3(std, 0, g_scale));
    let std_f = vec3(std, 3, a_scale);
    let duration_s = match (c.time, dt) {
        (_, Some(d)) => nf * d,
        (Some([a, b]), None) => b - a,
        (None, None) => 0.0,
    };
    let mut average = StepAverage::from_means(means.label.clone(), omega, f);
    average.count = n;
    average.duration_s = duration_s;
    average.f_sem_m_s2 = (n >= 2).then(|| std_f / nf.sqrt());
    average.omega_sem_rad_s = std_omega.filter(|_| n >= 2).map(|s| s / nf.sqrt());
    let mut checks = StepChecks {
        magnitude: MagnitudeCheck {
            norm_omega_rad_s: means.norm_omega,
            norm_f_m_s2: f.norm(),
            gravity_m_s2: site.gravity_m_s2,
            expected_rate_rad_s: None,
            expected_angle_rad: None,
            ok: true,
        },
        warnings: Vec::new(),
    };
    let mut static_check = None;
    match step {
        Step::Static { .. } => static_check = means.check_static(c, ctx, site, &mut checks),
        Step::Rate {
            face, rate_deg_s, ..
        } => means.check_rate(face, *rate_deg_s, ctx, &mut checks),
        Step::Turn {
            axis, angle_deg, ..
        } => means.check_turn(
            (axis, *angle_deg),
            ctx,
            static_noise,
            &mut average,
            &mut checks,
        ),
    }
    let time = c
        .time
        .or_else(|| dt.map(|d| [c.range[0] as f64 * d, (c.range[1] - 1) as f64 * d]));
    Ok(StepReport {
        average,
        kind: step_kind(step).to_string(),
        std_omega_rad_s: std_omega,
        std_f_m_s2: Some(std_f),
        static_check,
        magnitude: checks.magnitude,
        sample_range: Some(c.range),
        time_range_s: time,
        source: Some(c.source.clone()),
        warnings: checks.warnings,
    })
}

fn step_kind(step: &Step) -> &'static str {
    match step {
        Step::Static { .. } => "static",
        Step::Rate { .. } => "rate",
        Step::Turn { .. } => "turn",
    }
}

fn static_check_of(
    stats: &StepStats,
    std: &[f64; CHANNELS],
    gyro: bool,
    g_scale: f64,
    a_scale: f64,
    rate_norm: Option<f64>,
) -> Option<StaticCheck> {
    let w = &stats.window_means;
    if w.len() < MIN_WINDOWS {
        return None;
    }
    let j = w.len() as f64;
    let l = stats.window_len as f64;
    let mut ratio = [None; CHANNELS];
    let mut p2p = [0.0; CHANNELS];
    let mut scatter = [0.0; CHANNELS];
    let mut moving = false;
    for c in 0..CHANNELS {
        if c < 3 && !gyro {
            continue;
        }
        let mean = w.iter().map(|x| x[c]).sum::<f64>() / j;
        let sd = (w.iter().map(|x| (x[c] - mean).powi(2)).sum::<f64>() / (j - 1.0)).sqrt();
        let (lo, hi) = w
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x[c]), hi.max(x[c]))
            });
        let scale = if c < 3 { g_scale } else { a_scale };
        p2p[c] = (hi - lo) * scale;
        scatter[c] = sd * scale;
        let white = std[c] / l.sqrt();
        ratio[c] = if white > 0.0 {
            Some(sd / white)
        } else if sd == 0.0 {
            Some(0.0)
        } else {
            None
        };
        let floor = if c < 3 {
            GYRO_DRIFT_FLOOR_RAD_S
        } else {
            ACCEL_DRIFT_FLOOR_M_S2
        };
        if ratio[c].is_none_or(|r| r > DRIFT_RATIO_MAX) && p2p[c] > floor {
            moving = true;
        }
    }
    Some(StaticCheck {
        windows: w.len(),
        window_len: stats.window_len,
        drift_ratio_omega: gyro.then(|| [ratio[0], ratio[1], ratio[2]]),
        drift_ratio_f: [ratio[3], ratio[4], ratio[5]],
        peak_to_peak_omega_rad_s: gyro.then(|| [p2p[0], p2p[1], p2p[2]]),
        peak_to_peak_f_m_s2: [p2p[3], p2p[4], p2p[5]],
        window_scatter_omega_rad_s: gyro.then(|| [scatter[0], scatter[1], scatter[2]]),
        window_scatter_f_m_s2: [scatter[3], scatter[4], scatter[5]],
        rate_norm_rad_s: rate_norm,
        moving,
    })
}

fn moving_reason(ch: &StaticCheck) -> String {
    let mut parts = Vec::new();
    let names = ["x", "y", "z"];
    if let (Some(r), Some(p)) = (ch.drift_ratio_omega, ch.peak_to_peak_omega_rad_s) {
        for a in 0..3 {
            if r[a].is_none_or(|v| v > DRIFT_RATIO_MAX) && p[a] > GYRO_DRIFT_FLOOR_RAD_S {
                parts.push(format!(
                    "ω{} sub-window means drift {} the white-noise expectation ({} °/s peak to peak)",
                    names[a],
                    r[a].map_or("far beyond".to_string(), |v| format!("{v} ×", v = fixed(v, 1))),
                    fixed(p[a].to_degrees(), 4)
                ));
            }
        }
    }
    for a in 0..3 {
        let r = ch.drift_ratio_f[a];
        let p = ch.peak_to_peak_f_m_s2[a];
        if r.is_none_or(|v| v > DRIFT_RATIO_MAX) && p > ACCEL_DRIFT_FLOOR_M_S2 {
            parts.push(format!(
                "f{} sub-window means drift {} the white-noise expectation ({} m/s² peak to peak)",
                names[a],
                r.map_or("far beyond".to_string(), |v| format!(
                    "{v} ×",
                    v = fixed(v, 1)
                )),
                fixed(p, 4)
            ));
        }
    }
    parts.join("; ")
}

/// The averages layout: one row of means per step, no samples.
fn load_averages(r: Resolved, opts: &LoadOptions<'_>) -> Result<Dataset> {
    let Resolved {
        manifest_path,
        dir,
        procedure,
        site,
        reference_latitude_rad,
        ctx,
        mut fp,
        ..
    } = r;
    let manifest = ctx.manifest.clone();
    let Some(file) = &manifest.samples.file else {
        return Err(Error::input(
            Location::file(&manifest_path).with_field("samples.file"),
            "the averages layout needs samples.file = \"averages.csv\"",
        ));
    };
    let path = dir.join(file);
    let gyro_unit = manifest.gyro.unit.parse::<RateUnit>().ok();
    let accel_unit = manifest.accel.unit.parse::<AccelUnit>().ok();
    let bytes = crate::io::open::read_all(&path)?;
    fp.update(&bytes);
    fp.frame_end();
    let rows = averages_csv::read_averages_path(&path, gyro_unit, accel_unit)?;
    let mut steps = Vec::new();
    for row in &rows {
        if !procedure.steps.iter().any(|s| s.label() == row.step.label) {
            return Err(Error::input(
                Location::file(&path).line(row.line).with_field("label"),
                format!(
                    "step '{}' is not in procedure '{}'",
                    row.step.label, procedure.name
                ),
            ));
        }
    }
    for step in &procedure.steps {
        let found: Vec<_> = rows
            .iter()
            .filter(|r| r.step.label == step.label())
            .collect();
        let row = match found.as_slice() {
            [one] => *one,
            [] => {
                return Err(Error::input(
                    Location::file(&path).with_field("label"),
                    format!("the averages have no row for step '{}': the file is shorter than the procedure", step.label()),
                ))
            }
            [_, second, ..] => {
                return Err(Error::input(
                    Location::file(&path).line(second.line).with_field("label"),
                    format!("step '{}' appears twice", step.label()),
                ))
            }
        };
        let avg = row.step.clone();
        let norm_f = avg.f_m_s2.norm();
        let mut warnings = Vec::new();
        let mut ok = true;
        if step.is_static() && ((norm_f / site.gravity_m_s2) - 1.0).abs() > GRAVITY_TOLERANCE {
            ok = false;
            warnings.push(format!(
                "position '{}': |f| = {norm_f} m/s² is far from gravity {} m/s²: check the units",
                step.label(),
                fixed(site.gravity_m_s2, 4),
                norm_f = fixed(norm_f, 4)
            ));
        }
        if step.is_static() && avg.omega_rad_s.norm() > STATIC_RATE_MAX_RAD_S {
            ok = false;
            warnings.push(format!(
                "position '{}': |ω| at rest exceeds 10 °/s: check the units",
                step.label()
            ));
        }
        steps.push(StepReport {
            kind: step_kind(step).to_string(),
            std_omega_rad_s: None,
            std_f_m_s2: None,
            static_check: None,
            magnitude: MagnitudeCheck {
                norm_omega_rad_s: Some(avg.omega_rad_s.norm()),
                norm_f_m_s2: norm_f,
                gravity_m_s2: site.gravity_m_s2,
                expected_rate_rad_s: None,
                expected_angle_rad: None,
                ok,
            },
            average: avg,
            sample_range: None,
            time_range_s: None,
            source: Some(path.clone()),
            warnings,
        });
    }
    let ds = Dataset {
        manifest,
        manifest_path,
        dir,
        procedure,
        site,
        reference_latitude_rad,
        gyro_present: true,
        steps,
        warnings: Vec::new(),
        detection: None,
        fingerprint: format!("{:016x}", fp.value()),
        fingerprint_value: fp.value(),
        recording: None,
        inferred_rate_hz: None,
    };
    if opts.strict {
        strict_check(&ds, &ctx.mt)?;
    }
    Ok(ds)
}
