//! Argument parsing shared by the commands: clap value parsers for the
//! values several commands take (angles, latitudes), and the rule that maps
//! the library's option names to this program's flags
//! ([`strapcal::error::Location::argument`] `rate_hz` → `--rate-hz`).

use strapcal::allan::analysis::{accel_unit_factor, gyro_unit_factor, Axis, Options};
use strapcal::allan::{default_threads, InputKind, TauGrid};
use strapcal::dataset::Dataset;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::latitude::Latitude;
use strapcal::io::text::TimeColumn;

/// `--ros-time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RosTimeArg {
    /// `header.stamp`.
    Header,
    /// The recorder's receive (log) time.
    Receive,
}

/// A site latitude in degrees or D:M:S, within ±90° (the site rule of
/// [`Latitude`]), as degrees.
pub fn latitude_deg(text: &str) -> std::result::Result<f64, String> {
    Latitude::parse(text).map(Latitude::deg)
}

/// A latitude at which a latitude is to be estimated (`plan`, `qualify`):
/// within ±89° ([`Latitude::estimable`]), as degrees.
pub fn estimable_latitude_deg(text: &str) -> std::result::Result<f64, String> {
    Latitude::parse(text)?.estimable().map(Latitude::deg)
}

/// A duration on the command line: one value (`10`) or a range `MIN:MAX`
/// (`2:9`), in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Seconds {
    /// One duration, s.
    Fixed(f64),
    /// A range `[min, max]`, s (each draw uniform within it).
    Range([f64; 2]),
}

impl Seconds {
    /// The single value, or `None` for a range.
    pub fn fixed(self) -> Option<f64> {
        match self {
            Seconds::Fixed(v) => Some(v),
            Seconds::Range(_) => None,
        }
    }
    /// The range, or `None` for a single value.
    pub fn range(self) -> Option<[f64; 2]> {
        match self {
            Seconds::Fixed(_) => None,
            Seconds::Range(r) => Some(r),
        }
    }
}

/// Parse `T` or `MIN:MAX` (seconds) into [`Seconds`]; the values' ranges
/// are checked by the library.
pub fn seconds(text: &str) -> std::result::Result<Seconds, String> {
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .map_err(|_| format!("'{t}' is not a number: expected seconds, T or MIN:MAX"))
    };
    match text.split_once(':') {
        None => num(text).map(Seconds::Fixed),
        Some((lo, hi)) => Ok(Seconds::Range([num(lo)?, num(hi)?])),
    }
}

/// The flag that sets the library option `name`: `--` and the name with
/// `_` written as `-` (every command names its options after the library's
/// fields).
pub fn flag_for(name: &str) -> String {
    name.split('/')
        .map(|n| format!("--{}", n.replace('_', "-")))
        .collect::<Vec<_>>()
        .join("/")
}

/// Refuse, in this program's words, a dataset without a site latitude when
/// none is given on the command line and the command needs it.
pub fn require_site_latitude(ds: &Dataset, given: bool, need_known: bool) -> Result<()> {
    if need_known && !given && ds.reference_latitude_rad.is_none() {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("site.latitude"),
            "the dataset gives no site latitude: add it to dataset.toml, pass --latitude-deg, or use --latitude free",
        ));
    }
    Ok(())
}

/// Input kind on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum InputArg {
    /// Rates (angular rate, specific force).
    Rate,
    /// Increments per sample (angle, velocity).
    Increment,
}

/// How to read and analyse a static log for the Allan deviation (shared
/// by `allan` and `report --allan`).
#[derive(Debug, Clone, clap::Args)]
pub struct LogArgs {
    /// Value columns (header names or 0-based indices, as in a manifest's
    /// `columns`), in the order gx,gy,gz,ax,ay,az; default: every non-time
    /// column in file order.
    #[arg(long, value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Time column (header name or 0-based index, as in a manifest), or `none`; default:
    /// a header column named t/time/timestamp/…, or an increasing first
    /// column in a header-less file with one extra column.
    #[arg(long)]
    pub time_column: Option<String>,
    /// Gyro unit: deg/h, deg/s, rad/s for rates; rad, deg, arcsec for increments.
    #[arg(long)]
    pub gyro_unit: Option<String>,
    /// Accelerometer unit: m/s2, g, mg for rates; m/s for increments.
    #[arg(long)]
    pub accel_unit: Option<String>,
    /// Sample rate, Hz (required without a time column; overrides it otherwise).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Whether the columns hold rates or per-sample increments.
    #[arg(long, value_enum, default_value = "rate")]
    pub input: InputArg,
    /// Axes to analyse (subset of gx,gy,gz,ax,ay,az); default: all columns read.
    #[arg(long, value_delimiter = ',')]
    pub axes: Option<Vec<String>>,
    /// τ grid: octave, decade (1,2,4×10^k) or N-per-decade.
    #[arg(long, default_value = "octave")]
    pub taus: String,
    /// Confidence level of the intervals.
    #[arg(long, default_value_t = 0.683)]
    pub confidence: f64,
    /// Worker threads (default: the machine's cores, at most 6).
    #[arg(long)]
    pub threads: Option<usize>,
    /// A ROS recording (ROS 1 bag, ROS 2 .db3 or bag folder, MCAP): the
    /// sensor_msgs/Imu topic to read (default: the only Imu topic).
    #[arg(long)]
    pub topic: Option<String>,
    /// A ROS recording's sample time: `header` (header.stamp) or
    /// `receive` (the recorder's log time).
    #[arg(long, value_enum, default_value = "header")]
    pub ros_time: RosTimeArg,
}

impl LogArgs {
    /// The analysis options; errors name the option (mapped to its flag).
    ///
    /// # Errors
    /// An unknown unit, τ grid or axis; a confidence outside (0, 1).
    pub fn options(&self) -> Result<Options> {
        let kind = match self.input {
            InputArg::Rate => InputKind::Rate,
            InputArg::Increment => InputKind::Increment,
        };
        let (gdef, adef) = match kind {
            InputKind::Rate => ("rad/s", "m/s2"),
            InputKind::Increment => ("rad", "m/s"),
        };
        let gname = self.gyro_unit.clone().unwrap_or_else(|| gdef.into());
        let aname = self.accel_unit.clone().unwrap_or_else(|| adef.into());
        let g = gyro_unit_factor(&gname, kind)
            .map_err(|m| Error::input(Location::argument("gyro_unit"), m))?;
        let acc = accel_unit_factor(&aname, kind)
            .map_err(|m| Error::input(Location::argument("accel_unit"), m))?;
        let grid: TauGrid = self
            .taus
            .parse()
            .map_err(|m: String| Error::input(Location::argument("taus"), m))?;
        let axes = match &self.axes {
            Some(list) => list
                .iter()
                .map(|s| s.parse::<Axis>())
                .collect::<std::result::Result<Vec<_>, _>>()
                .map_err(|m| Error::input(Location::argument("axes"), m))?,
            None => Vec::new(),
        };
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::input(
                Location::argument("confidence"),
                format!(
                    "{}: expected a level strictly between 0 and 1 (e.g. 0.683)",
                    self.confidence
                ),
            ));
        }
        // Indices were 1-based before issue 24 (manifests were 0-based):
        // say so whenever one is given, so an old script's shift is seen.
        let is_index = |c: &str| c.trim().parse::<usize>().is_ok();
        if self.columns.iter().flatten().any(|c| is_index(c))
            || self.time_column.as_deref().is_some_and(is_index)
        {
            crate::cli::output::warn_line(
                "warning: --columns and --time-column indices are 0-based, as in a manifest's columns (strapcal 0.1 read them 1-based): name the columns to be sure",
            );
        }
        let time = match self.time_column.as_deref() {
            None => TimeColumn::Auto,
            Some(s) if s.eq_ignore_ascii_case("none") => TimeColumn::Absent,
            Some(s) => TimeColumn::Named(s.to_string()),
        };
        Ok(Options {
            columns: self.columns.clone(),
            time,
            gyro_unit: (g, gname),
            accel_unit: (acc, aname),
            kind,
            rate_hz: self.rate_hz,
            axes,
            grid,
            confidence: self.confidence,
            threads: self.threads.unwrap_or_else(|| default_threads(6)).max(1),
            topic: self.topic.clone(),
            ros_time: match self.ros_time {
                RosTimeArg::Header => strapcal::io::ros::TimeSource::Header,
                RosTimeArg::Receive => strapcal::io::ros::TimeSource::Receive,
            },
            memory_budget_bytes: strapcal::allan::phase::DEFAULT_MEMORY_BUDGET_BYTES,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_follow_option_names() {
        assert_eq!(flag_for("rate_hz"), "--rate-hz");
        assert_eq!(flag_for("gravity_m_s2"), "--gravity-m-s2");
        assert_eq!(flag_for("gyro/accel"), "--gyro/--accel");
    }

    #[test]
    fn seconds_take_a_value_or_a_range() {
        assert_eq!(seconds("2.5"), Ok(Seconds::Fixed(2.5)));
        assert_eq!(seconds("2:9"), Ok(Seconds::Range([2.0, 9.0])));
        assert!(seconds("2:").is_err());
        assert!(seconds("abc").is_err());
    }

    #[test]
    fn latitude_is_range_checked() {
        assert_eq!(latitude_deg("50:27:00").unwrap(), 50.45);
        assert!(latitude_deg("91").is_err());
    }
}

/// The dataset checks' options, shared by every command that loads a
/// dataset (`inspect`, `calibrate`, `sweep`, `apply`, `report`).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct CheckArgs {
    /// Treat warnings (the dataset's checks: motion during a dwell,
    /// implausible magnitudes, probable unit slips) as errors (exit 2).
    #[arg(long)]
    pub strict: bool,
    /// IMU grade of the magnitude checks (navigation, tactical, industrial,
    /// consumer), overriding the manifest's `imu_grade`.
    #[arg(long)]
    pub grade: Option<strapcal::latitude::estimate::Grade>,
}

/// `--units`: display units of text output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitsArg {
    /// By the declared grade (`--grade` or the manifest's `imu_grade`), else
    /// by magnitude: °/s and % at consumer/industrial MEMS magnitudes (rates
    /// from 0.01 °/s, errors from 0.1 %), °/h and ppm below.
    Auto,
    /// °/h and ppm.
    Nav,
    /// °/s and %.
    Mems,
}

impl UnitsArg {
    /// The units, `auto` deciding from the declared IMU grade when there is
    /// one (navigation and tactical: °/h and ppm; industrial and consumer:
    /// °/s and %), else from the largest rate (rad/s) and the largest
    /// dimensionless error shown.
    pub fn resolve(
        self,
        grade: Option<strapcal::latitude::estimate::Grade>,
        max_rate_rad_s: f64,
        max_ratio: f64,
    ) -> strapcal::geo::units::DisplayUnits {
        use strapcal::geo::units::DisplayUnits;
        use strapcal::latitude::estimate::Grade;
        match (self, grade) {
            (UnitsArg::Auto, Some(Grade::Navigation | Grade::Tactical)) => DisplayUnits::Nav,
            (UnitsArg::Auto, Some(_)) => DisplayUnits::Mems,
            (UnitsArg::Auto, None) => DisplayUnits::auto(max_rate_rad_s, max_ratio),
            (UnitsArg::Nav, _) => DisplayUnits::Nav,
            (UnitsArg::Mems, _) => DisplayUnits::Mems,
        }
    }
}

/// `--fixture`: which fixture model `calibrate` and `plan` use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FixtureArg {
    /// A rotation table: declared faces and table angles.
    Table,
    /// Unknown static attitudes and the motions between them (hand-held,
    /// box or cube; Tedaldi et al. 2014).
    Free,
    /// The table first; the free fixture when the table fit's misfit check
    /// flags it, or when the procedure declares no faces.
    Auto,
}

impl From<FixtureArg> for strapcal::calibrate::Fixture {
    fn from(f: FixtureArg) -> Self {
        match f {
            FixtureArg::Table => strapcal::calibrate::Fixture::Table,
            FixtureArg::Free => strapcal::calibrate::Fixture::Free,
            FixtureArg::Auto => strapcal::calibrate::Fixture::Auto,
        }
    }
}

/// The database option every recording command shares.
#[derive(Debug, Clone, clap::Args)]
pub struct DbArgs {
    /// Records database: a SQLite path, sqlite:PATH, or postgres://… (default: env STRAPCAL_DB).
    #[arg(long)]
    pub db: Option<String>,
}

impl DbArgs {
    /// The target, required.
    pub fn target(&self) -> strapcal::error::Result<strapcal::records::Target> {
        strapcal::records::Target::from_option_or_env(self.db.as_deref(), "db")?.ok_or_else(|| {
            strapcal::error::Error::input(
                strapcal::error::Location::argument("db"),
                "no records database: pass --db PATH|URL or set STRAPCAL_DB",
            )
        })
    }
}

/// What a recording did, in one line for stderr.
pub fn recorded_line(r: strapcal::records::Inserted) -> String {
    match r {
        strapcal::records::Inserted::New(id) => format!("recorded as record {id}"),
        strapcal::records::Inserted::Existing(id) => {
            format!("already recorded as record {id} (same dataset and command): nothing new")
        }
    }
}
