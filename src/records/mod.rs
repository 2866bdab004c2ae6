//! The lab's memory: one record per recorded run (`calibrate --record`,
//! `batch --record`), kept in a database — SQLite for one workstation,
//! PostgreSQL for a lab — behind one small trait, [`Store`].
//!
//! A record says who and what (the unit's identity and the conditions from
//! the manifest, [`crate::dataset::conditions`]), how (command, procedure,
//! fixture, model, strapcal version and commit, the command line), on what
//! (the dataset fingerprint), every parameter with its value, 1σ and
//! whether the procedure determined it, the key figures of the fit, and
//! the command's JSON document itself. Values are SI, as in the
//! calibration file (`rad/s`, `m/s2`, `1`); each parameter carries its
//! unit. Times are Unix seconds (UTC) and RFC 3339 text.
//!
//! Recording is idempotent: a run is keyed by its dataset fingerprint and
//! its `command_key` (the command and the options that change its result),
//! and a second recording of the same key returns the first record.
//! Every record is written in one transaction, so a killed process leaves
//! a whole record or none. The schema is versioned
//! ([`schema::MIGRATIONS`]) and migrated on first use; `docs/records.md`
//! documents it and why these crates.

pub mod batch;
pub mod history;
pub mod lot;
pub mod lot_document;
pub mod postgres;
pub mod schema;
pub mod sqlite;

use crate::dataset::conditions::{Timestamp, UnitIdentity};
use crate::error::{Error, Location, Result};
use serde::{Deserialize, Serialize};

/// Environment variable naming the database when `--db` is not given.
pub const DB_ENV: &str = "STRAPCAL_DB";

/// One parameter of a record (SI, as in the calibration file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordParameter {
    /// Stable name (`gyro.bias.x`, …).
    pub name: String,
    /// SI unit (`rad/s`, `m/s2`, `1`, …).
    pub unit: String,
    /// Value, SI.
    pub value: f64,
    /// 1σ, SI (`null`: not individually determined).
    pub sigma: Option<f64>,
    /// Determined individually by the procedure.
    pub observable: bool,
    /// Held at its prior (not fitted).
    pub held_at_prior: bool,
}

/// One key figure of a record (fit statistics, misfit ratios, …).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordFigure {
    /// Name (`fit.chi2`, `misfit.accel.ratio`, …).
    pub name: String,
    /// Value.
    pub value: f64,
    /// Unit (`1` for counts and ratios).
    pub unit: String,
}

/// What a run records (everything but the database's own id and time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewRecord {
    /// The command (`calibrate`).
    pub command: String,
    /// The command and the options that change its result; with the
    /// fingerprint, the record's key.
    pub command_key: String,
    /// The dataset fingerprint (of the combined sessions).
    pub fingerprint: String,
    /// Unit serial (manifest `serial`).
    pub serial: Option<String>,
    /// Unit model (manifest `model`).
    pub model: Option<String>,
    /// Lot (manifest `lot`).
    pub lot: Option<String>,
    /// IMU name (manifest `imu`).
    pub imu: String,
    /// Procedure name.
    pub procedure: String,
    /// Fixture model (`table`, `free`).
    pub fixture: Option<String>,
    /// Calibration model tag (`bias-scale`, `full`).
    pub calibration_model: Option<String>,
    /// When the data were taken (`[conditions] date`, RFC 3339).
    pub taken_at: Option<String>,
    /// The same, Unix seconds.
    pub taken_at_unix_s: Option<f64>,
    /// Temperature, °C.
    pub temperature_c: Option<f64>,
    /// Operator.
    pub operator: Option<String>,
    /// Station (table or fixture).
    pub station: Option<String>,
    /// strapcal's version.
    pub strapcal_version: String,
    /// strapcal's git commit.
    pub strapcal_commit: String,
    /// The command line.
    pub command_line: String,
    /// The run's own verdict (`fit-ok`, `misfit`), if it has one.
    pub verdict: Option<String>,
    /// Every parameter.
    pub parameters: Vec<RecordParameter>,
    /// Key figures.
    pub figures: Vec<RecordFigure>,
    /// The command's JSON document.
    pub document: String,
}

/// A stored record as `records list --json` shows it (the document is
/// left out of listings).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The database's id (the record number).
    pub id: i64,
    /// When it was recorded (RFC 3339 UTC).
    pub recorded_at: String,
    /// The same, Unix seconds.
    pub recorded_at_unix_s: i64,
    /// The record itself.
    #[serde(flatten)]
    pub run: NewRecordSummary,
}

/// The listed part of a record: [`NewRecord`] without its document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewRecordSummary {
    /// See [`NewRecord::command`].
    pub command: String,
    /// See [`NewRecord::command_key`].
    pub command_key: String,
    /// See [`NewRecord::fingerprint`].
    pub fingerprint: String,
    /// See [`NewRecord::serial`].
    pub serial: Option<String>,
    /// See [`NewRecord::model`].
    pub model: Option<String>,
    /// See [`NewRecord::lot`].
    pub lot: Option<String>,
    /// See [`NewRecord::imu`].
    pub imu: String,
    /// See [`NewRecord::procedure`].
    pub procedure: String,
    /// See [`NewRecord::fixture`].
    pub fixture: Option<String>,
    /// See [`NewRecord::calibration_model`].
    pub calibration_model: Option<String>,
    /// See [`NewRecord::taken_at`].
    pub taken_at: Option<String>,
    /// See [`NewRecord::taken_at_unix_s`].
    pub taken_at_unix_s: Option<f64>,
    /// See [`NewRecord::temperature_c`].
    pub temperature_c: Option<f64>,
    /// See [`NewRecord::operator`].
    pub operator: Option<String>,
    /// See [`NewRecord::station`].
    pub station: Option<String>,
    /// See [`NewRecord::strapcal_version`].
    pub strapcal_version: String,
    /// See [`NewRecord::strapcal_commit`].
    pub strapcal_commit: String,
    /// See [`NewRecord::command_line`].
    pub command_line: String,
    /// See [`NewRecord::verdict`].
    pub verdict: Option<String>,
    /// Parameters the record was written with (equals
    /// `parameters.len()` for a whole record).
    pub n_parameters: usize,
    /// See [`NewRecord::parameters`].
    pub parameters: Vec<RecordParameter>,
    /// See [`NewRecord::figures`].
    pub figures: Vec<RecordFigure>,
}

impl Record {
    /// The instant the record stands for: when the data were taken, else
    /// when it was recorded, Unix seconds.
    pub fn time_unix_s(&self) -> f64 {
        self.run
            .taken_at_unix_s
            .unwrap_or(self.recorded_at_unix_s as f64)
    }

    /// A parameter by name.
    pub fn parameter(&self, name: &str) -> Option<&RecordParameter> {
        self.run.parameters.iter().find(|p| p.name == name)
    }

    /// A figure by name.
    pub fn figure(&self, name: &str) -> Option<f64> {
        self.run
            .figures
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.value)
    }
}

/// What [`Store::insert`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "status", content = "id", rename_all = "lowercase")]
pub enum Inserted {
    /// A new record with this id.
    New(i64),
    /// The key was recorded already, as this id; nothing was written.
    Existing(i64),
}

impl Inserted {
    /// The record's id.
    pub fn id(self) -> i64 {
        match self {
            Inserted::New(i) | Inserted::Existing(i) => i,
        }
    }
}

/// Which records [`Store::list`] returns.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only this serial.
    pub serial: Option<String>,
    /// Only this lot.
    pub lot: Option<String>,
    /// Only runs whose data were taken (else recorded) at or after this
    /// Unix time, s.
    pub since_unix_s: Option<f64>,
    /// Only this command.
    pub command: Option<String>,
}

/// What [`Store::migrate`] did.
#[derive(Debug, Clone, Serialize)]
pub struct Migrated {
    /// Backend (`sqlite`, `postgresql`).
    pub backend: &'static str,
    /// Schema version before.
    pub from_version: u32,
    /// Schema version now ([`schema::CURRENT_VERSION`]).
    pub to_version: u32,
    /// Migrations applied now (`version: description`).
    pub applied: Vec<String>,
}

/// A records database. Implementations: [`sqlite::SqliteStore`],
/// [`postgres::PostgresStore`]. Every method runs in its own transaction.
pub trait Store: Send {
    /// Backend name (`sqlite`, `postgresql`).
    fn backend(&self) -> &'static str;
    /// Apply the migrations not yet applied (concurrent callers serialise;
    /// a schema newer than this build is an error).
    fn migrate(&mut self) -> Result<Migrated>;
    /// Record a run unless its key (fingerprint, command key) is recorded.
    fn insert(&mut self, r: &NewRecord) -> Result<Inserted>;
    /// The record of a key, if any.
    fn find(&mut self, fingerprint: &str, command_key: &str) -> Result<Option<i64>>;
    /// Records matching `f`, in time order (data taken, else recorded;
    /// then id).
    fn list(&mut self, f: &Filter) -> Result<Vec<Record>>;
    /// The JSON document of record `id`.
    fn document(&mut self, id: i64) -> Result<Option<String>>;
}

/// Where the database is: `--db`, else `STRAPCAL_DB`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A SQLite file (a path or `sqlite:PATH`).
    Sqlite(std::path::PathBuf),
    /// A PostgreSQL connection URL (`postgres://…`, `postgresql://…`).
    Postgres(String),
}

impl Target {
    /// Parse `--db` (`option` names it in errors).
    ///
    /// # Errors
    /// An empty value or another URL scheme, as bad input.
    pub fn parse(text: &str, option: &str) -> Result<Target> {
        let t = text.trim();
        if t.is_empty() {
            return Err(Error::input(
                Location::argument(option),
                "empty database: expected a SQLite path, sqlite:PATH or postgres://…",
            ));
        }
        if t.starts_with("postgres://") || t.starts_with("postgresql://") {
            return Ok(Target::Postgres(t.to_string()));
        }
        if let Some(p) = t.strip_prefix("sqlite://").or(t.strip_prefix("sqlite:")) {
            if p.is_empty() {
                return Err(Error::input(
                    Location::argument(option),
                    "sqlite: needs a path (sqlite:lab.db)",
                ));
            }
            return Ok(Target::Sqlite(p.into()));
        }
        if let Some((scheme, _)) = t.split_once("://") {
            return Err(Error::input(
                Location::argument(option),
                format!("database scheme '{scheme}' is not supported: expected a SQLite path, sqlite:PATH or postgres://…"),
            ));
        }
        Ok(Target::Sqlite(t.into()))
    }

    /// `--db` if given, else `STRAPCAL_DB`; `None` when neither is set.
    pub fn from_option_or_env(db: Option<&str>, option: &str) -> Result<Option<Target>> {
        match db {
            Some(d) => Target::parse(d, option).map(Some),
            None => match std::env::var(DB_ENV) {
                Ok(v) if !v.trim().is_empty() => Target::parse(&v, option).map(Some),
                _ => Ok(None),
            },
        }
    }

    /// The target for messages, without a password.
    pub fn display(&self) -> String {
        match self {
            Target::Sqlite(p) => p.display().to_string(),
            Target::Postgres(u) => redact(u),
        }
    }
}

/// A URL with its password replaced by `***`.
pub fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let (auth, host) = match rest.split_once('@') {
        Some((a, h)) => (a, h),
        None => return url.to_string(),
    };
    match auth.split_once(':') {
        Some((user, _)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_string(),
    }
}

/// Open the database and bring its schema up to date (the first use of a
/// database creates it).
///
/// # Errors
/// A database that cannot be opened or reached, as an I/O error (exit 1);
/// a schema newer than this build, as bad input.
pub fn open(target: &Target) -> Result<Box<dyn Store>> {
    let mut s: Box<dyn Store> = match target {
        Target::Sqlite(p) => Box::new(sqlite::SqliteStore::open(p)?),
        Target::Postgres(u) => Box::new(postgres::PostgresStore::connect(u)?),
    };
    s.migrate()?;
    Ok(s)
}

/// A database failure as an I/O error on the target (exit 1).
pub(crate) fn db_error(target: &str, what: &str, e: impl std::fmt::Display) -> Error {
    Error::io(
        target,
        std::io::Error::other(format!("records database: {what}: {e}")),
    )
}

/// Now, Unix seconds.
pub(crate) fn now_unix_s() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64)
}

/// The git commit strapcal was built from (`unknown` outside a checkout).
pub const GIT_COMMIT: &str = env!("STRAPCAL_GIT_COMMIT");

/// The record of a table or free-fixture calibration: the calibration
/// file's parameters and fit statistics, the misfit check, the unit's
/// identity and the command's document (`document`, its JSON).
pub fn calibration_record(
    file: &crate::calibrate::file::CalibrationFile,
    misfit: Option<&crate::calibrate::misfit::Misfit>,
    manifest: &crate::dataset::manifest::Manifest,
    command_key: String,
    command_line: String,
    document: String,
) -> NewRecord {
    record_of_file(
        file,
        misfit,
        UnitIdentity::of(manifest).unwrap_or_default(),
        manifest.imu.clone(),
        command_key,
        command_line,
        document,
    )
}

/// [`calibration_record`] with the identity and IMU name given.
fn record_of_file(
    file: &crate::calibrate::file::CalibrationFile,
    misfit: Option<&crate::calibrate::misfit::Misfit>,
    id: UnitIdentity,
    imu: String,
    command_key: String,
    command_line: String,
    document: String,
) -> NewRecord {
    let cond = id.conditions.clone().unwrap_or_default();
    let fit = &file.fit;
    let mut figures = vec![
        fig("fit.chi2", fit.chi2, "1"),
        fig("fit.dof", fit.dof as f64, "1"),
        fig("fit.sigma_scale", fit.sigma_scale, "1"),
        fig("fit.iterations", fit.iterations as f64, "1"),
        fig("fit.n_observations", fit.n_observations as f64, "1"),
        fig(
            "fit.noise_floor.gyro_rad_s",
            fit.noise_floor.gyro_rad_s,
            "rad/s",
        ),
        fig(
            "fit.noise_floor.accel_m_s2",
            fit.noise_floor.accel_m_s2,
            "m/s2",
        ),
        fig(
            "fit.noise_floor.angle_rad",
            fit.noise_floor.angle_rad,
            "rad",
        ),
        fig("observability.rank", file.observability.rank as f64, "1"),
        fig("observability.condition", file.observability.condition, "1"),
    ];
    if let Some(m) = misfit {
        figures.push(fig("misfit.flagged", f64::from(u8::from(m.flagged)), "1"));
        for g in &m.groups {
            if let Some(r) = g.ratio {
                figures.push(fig(&format!("misfit.{}.ratio", g.group), r, "1"));
            }
        }
    }
    figures.retain(|f| f.value.is_finite());
    NewRecord {
        command: "calibrate".into(),
        command_key,
        fingerprint: file.dataset_fingerprint.clone(),
        serial: id.serial,
        model: id.model,
        lot: id.lot,
        imu,
        procedure: file.procedure.clone(),
        fixture: Some(
            match file.fixture() {
                crate::calibrate::file::Fixture::Table => "table",
                crate::calibrate::file::Fixture::Free => "free",
            }
            .into(),
        ),
        calibration_model: Some(file.model.to_string()),
        taken_at: cond.date.as_ref().map(|d| d.as_str().to_string()),
        taken_at_unix_s: cond.date.as_ref().map(Timestamp::unix_s),
        temperature_c: cond.temperature_c,
        operator: cond.operator,
        station: cond.station,
        strapcal_version: env!("CARGO_PKG_VERSION").into(),
        strapcal_commit: GIT_COMMIT.into(),
        command_line,
        verdict: misfit.map(|m| if m.flagged { "misfit" } else { "fit-ok" }.to_string()),
        parameters: file
            .parameters
            .iter()
            .filter(|p| p.value.is_finite())
            .map(|p| RecordParameter {
                name: p.name.clone(),
                unit: p.unit.clone(),
                value: p.value,
                sigma: p.sigma.filter(|s| s.is_finite()),
                observable: p.observable,
                held_at_prior: p.held_at_prior,
            })
            .collect(),
        figures,
        document,
    }
}

fn fig(name: &str, value: f64, unit: &str) -> RecordFigure {
    RecordFigure {
        name: name.into(),
        value,
        unit: unit.into(),
    }
}

/// The command key of a calibration: the command and the options that
/// change its result.
pub fn calibrate_key(
    model: &str,
    g_sensitivity: bool,
    latitude: &str,
    latitude_deg: Option<f64>,
    fixture: &str,
) -> String {
    let mut k = format!(
        "calibrate model={model} g_sensitivity={g_sensitivity} latitude={latitude} fixture={fixture}"
    );
    if let Some(l) = latitude_deg {
        k.push_str(&format!(" latitude_deg={l}"));
    }
    k
}

/// Record a calibration document (`calibrate --record`): open `target`
/// (migrating it on first use) and insert the run unless its key is
/// recorded.
///
/// # Errors
/// The database cannot be opened or written (I/O).
pub fn record_calibration(
    target: &Target,
    doc: &crate::report::documents::CalibrateDoc,
    manifest: &crate::dataset::manifest::Manifest,
    command_key: String,
    command_line: String,
) -> Result<Inserted> {
    let json = crate::io::json::to_json(doc)?;
    let rec = calibration_record(
        &doc.calibration,
        doc.misfit.as_ref(),
        manifest,
        command_key,
        command_line,
        json,
    );
    open(target)?.insert(&rec)
}

/// The command key of a report: the command, every input's fingerprint
/// (datasets, calibration file, specification, noise analyses) and the
/// options that change its numbers (estimator, qualification target,
/// display units). The creation time and the command line are not part
/// of it, so the same report made twice is one record.
pub fn report_key(r: &crate::report::Report) -> String {
    let p = &r.provenance;
    let datasets: Vec<String> = p
        .datasets
        .iter()
        .map(|d| format!("{}:{}", d.role, d.fingerprint))
        .collect();
    let noise: Vec<&str> = r.noise.iter().map(|n| n.fingerprint.as_str()).collect();
    let mut k = format!(
        "report datasets={} calibration={} spec={} noise={} units={:?}",
        datasets.join(","),
        p.calibration_file
            .as_ref()
            .map_or("none", |f| f.fingerprint.as_str()),
        p.specification_file
            .as_ref()
            .map_or("none", |f| f.fingerprint.as_str()),
        if noise.is_empty() {
            "none".to_string()
        } else {
            noise.join(",")
        },
        r.parameter_units,
    );
    if let Some(s) = &r.sweep {
        k.push_str(&format!(" estimator={:?}", s.report.estimator));
    }
    if let Some(q) = &r.qualification {
        k.push_str(&format!(
            " target_arcmin={} dwell_s={} transition_s={}",
            q.qualify.qualification.target_arcmin,
            q.qualify.qualification.dwell_s,
            q.qualify.qualification.transition_s
        ));
    }
    k
}

/// The record of a report (`report --record`): the calibration's
/// parameters and fit figures when it has one, the sweep's RMS latitude
/// errors before and after and the first-harmonic amplitudes (arcmin),
/// the qualification and specification verdicts (the specification's is
/// the record's verdict, else the qualification's), the unit's identity
/// and conditions, and `report.json` itself. Its fingerprint is the
/// first dataset's (the sweep, else the calibration session).
pub fn report_record(
    r: &crate::report::Report,
    command_line: String,
    document: String,
) -> NewRecord {
    let id = r.provenance.unit.clone().unwrap_or_default();
    let cond = id.conditions.clone().unwrap_or_default();
    let cal = r.calibration.as_ref().and_then(|c| {
        c.calibrate
            .as_ref()
            .map(|d| &d.calibration)
            .or(c.file.as_ref())
    });
    let misfit = r
        .calibration
        .as_ref()
        .and_then(|c| c.calibrate.as_ref())
        .and_then(|d| d.misfit.as_ref());
    let mut rec = match cal {
        Some(file) => {
            // The identity fields are set from the report's below.
            let mut m = record_of_file(
                file,
                misfit,
                UnitIdentity::default(),
                String::new(),
                String::new(),
                String::new(),
                String::new(),
            );
            m.verdict = None;
            m
        }
        None => base_record(
            "report",
            String::new(),
            String::new(),
            UnitIdentity::default(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
        ),
    };
    let s = &r.summary;
    for (name, v) in [
        ("sweep.rms_before_arcmin", s.rms_before_arcmin),
        ("sweep.rms_after_arcmin", s.rms_after_arcmin),
        (
            "sweep.harmonic_before_arcmin",
            s.harmonic_amplitude_before_arcmin,
        ),
        (
            "sweep.harmonic_after_arcmin",
            s.harmonic_amplitude_after_arcmin,
        ),
        ("qualification.target_arcmin", s.qualification_target_arcmin),
    ] {
        if let Some(v) = v.filter(|v| v.is_finite()) {
            rec.figures.push(fig(name, v, "arcmin"));
        }
    }
    if let Some(sp) = &r.specification {
        let count = |v: &str| sp.lines.iter().filter(|l| l.verdict == v).count() as f64;
        rec.figures
            .push(fig("spec.lines_failed", count("FAIL"), "1"));
        rec.figures.push(fig(
            "spec.lines_not_determined",
            count("NOT DETERMINED"),
            "1",
        ));
    }
    rec.command = "report".into();
    rec.command_key = report_key(r);
    rec.fingerprint = r
        .provenance
        .datasets
        .first()
        .map(|d| d.fingerprint.clone())
        .or(cal.map(|c| c.dataset_fingerprint.clone()))
        .unwrap_or_default();
    rec.serial = id.serial;
    rec.model = id.model;
    rec.lot = id.lot;
    rec.imu = r.provenance.imu.clone();
    rec.procedure = r
        .provenance
        .datasets
        .first()
        .map(|d| d.procedure.clone())
        .or(cal.map(|c| c.procedure.clone()))
        .unwrap_or_default();
    rec.taken_at = cond.date.as_ref().map(|d| d.as_str().to_string());
    rec.taken_at_unix_s = cond.date.as_ref().map(Timestamp::unix_s);
    rec.temperature_c = cond.temperature_c;
    rec.operator = cond.operator;
    rec.station = cond.station;
    rec.command_line = command_line;
    rec.verdict = s
        .specification_verdict
        .clone()
        .or(s.qualification_verdict.clone());
    rec.document = document;
    rec
}

/// A record with no parameters, figures or verdict yet: who, what and
/// when from `id`, the rest as given.
#[allow(clippy::too_many_arguments)]
fn base_record(
    command: &str,
    command_key: String,
    fingerprint: String,
    id: UnitIdentity,
    imu: String,
    procedure: String,
    command_line: String,
    document: String,
) -> NewRecord {
    let cond = id.conditions.clone().unwrap_or_default();
    NewRecord {
        command: command.into(),
        command_key,
        fingerprint,
        serial: id.serial,
        model: id.model,
        lot: id.lot,
        imu,
        procedure,
        fixture: None,
        calibration_model: None,
        taken_at: cond.date.as_ref().map(|d| d.as_str().to_string()),
        taken_at_unix_s: cond.date.as_ref().map(Timestamp::unix_s),
        temperature_c: cond.temperature_c,
        operator: cond.operator,
        station: cond.station,
        strapcal_version: env!("CARGO_PKG_VERSION").into(),
        strapcal_commit: GIT_COMMIT.into(),
        command_line,
        verdict: None,
        parameters: Vec::new(),
        figures: Vec::new(),
        document,
    }
}

/// The command key of an Allan analysis: the command, how the input was
/// named (`log` or `manifest`) and the options that change its numbers
/// (columns, time column, units, input kind, rate, axes, τ grid,
/// confidence, ROS topic and time source; not the threads or the memory
/// budget, which change only how it is computed).
pub fn allan_key(o: &crate::allan::analysis::Options, source: &str) -> String {
    format!(
        "allan source={source} columns={:?} time={:?} gyro_unit={} accel_unit={} kind={:?} rate_hz={:?} axes={:?} grid={:?} confidence={} topic={:?} ros_time={:?}",
        o.columns,
        o.time,
        o.gyro_unit.1,
        o.accel_unit.1,
        o.kind,
        o.rate_hz,
        o.axes,
        o.grid,
        o.confidence,
        o.topic,
        o.ros_time
    )
}

/// The record of an Allan analysis (`allan --record`): one figure per
/// identified noise term and axis (`allan.gx.white_noise`, SI value and
/// unit) with its confidence interval (`….ci_low`, `….ci_high`), the
/// Allan minimum per axis (`allan.gx.minimum_adev`, SI), and the
/// document. `id` and `imu` from the manifest when the log was read
/// through one; `fingerprint` that of the dataset or the log file.
pub fn allan_record(
    doc: &crate::allan::report::AllanDoc,
    id: UnitIdentity,
    imu: String,
    fingerprint: String,
    command_key: String,
    command_line: String,
    document: String,
) -> NewRecord {
    let mut rec = base_record(
        "allan",
        command_key,
        fingerprint,
        id,
        imu,
        String::new(),
        command_line,
        document,
    );
    for ax in &doc.axes {
        if let Some(m) = &ax.allan_minimum {
            rec.figures.push(fig(
                &format!("allan.{}.minimum_adev", ax.name),
                m.adev,
                &ax.unit,
            ));
        }
        for (key, t) in &ax.terms {
            let (Some(v), true) = (t.value_si, t.identified) else {
                continue;
            };
            let unit = t.unit_si.clone().unwrap_or_else(|| "1".into());
            let name = format!("allan.{}.{key}", ax.name);
            rec.figures.push(fig(&name, v, &unit));
            if let Some(lo) = t.ci_low_si {
                rec.figures.push(fig(&format!("{name}.ci_low"), lo, &unit));
            }
            if let Some(hi) = t.ci_high_si {
                rec.figures.push(fig(&format!("{name}.ci_high"), hi, &unit));
            }
        }
    }
    rec.figures.retain(|f| f.value.is_finite());
    rec.figures
        .push(fig("allan.samples", doc.samples as f64, "1"));
    rec.figures.push(fig("allan.rate_hz", doc.rate_hz, "Hz"));
    rec.figures.retain(|f| f.value.is_finite());
    rec
}

/// The record of a qualification (`qualify --record`): per estimator
/// variant (`nominal`, `normalized`; `.flipped` for the flipped
/// procedure) the σ at the dwell and the dwell needed (figures
/// `qualify.nominal.sigma_at_dwell_arcmin`, `….dwell_needed_s`), the
/// target, dwell and transition; the verdict of the nominal estimator on
/// the procedure as given. `fingerprint` identifies the noise model and
/// the procedure (the caller's [`crate::io::fingerprint`] of both).
pub fn qualify_record(
    doc: &crate::report::documents::QualifyDoc,
    fingerprint: String,
    command_key: String,
    command_line: String,
    document: String,
) -> NewRecord {
    let q = &doc.qualification;
    let mut rec = base_record(
        "qualify",
        command_key,
        fingerprint,
        UnitIdentity::default(),
        doc.imu.clone(),
        doc.procedure.clone(),
        command_line,
        document,
    );
    rec.figures
        .push(fig("qualify.target_arcmin", q.target_arcmin, "arcmin"));
    rec.figures.push(fig("qualify.dwell_s", q.dwell_s, "s"));
    rec.figures
        .push(fig("qualify.transition_s", q.transition_s, "s"));
    rec.figures
        .push(fig("qualify.latitude_deg", q.latitude_deg, "deg"));
    for v in &q.variants {
        let estimator = format!("{:?}", v.estimator).to_lowercase();
        let flipped = if v.flipped { ".flipped" } else { "" };
        let name = format!("qualify.{estimator}{flipped}");
        rec.figures.push(fig(
            &format!("{name}.sigma_at_dwell_arcmin"),
            v.sigma_at_dwell_arcmin,
            "arcmin",
        ));
        if let Some(d) = v.dwell_needed_s {
            rec.figures
                .push(fig(&format!("{name}.dwell_needed_s"), d, "s"));
        }
    }
    rec.figures.retain(|f| f.value.is_finite());
    rec.verdict = q
        .variants
        .iter()
        .find(|v| !v.flipped && v.estimator == crate::latitude::estimate::Estimator::Nominal)
        .or(q.variants.first())
        .map(|v| v.verdict.clone());
    rec
}

/// The fingerprint of an Allan analysis' input: of the log file's bytes
/// ([`crate::io::open::file_fingerprint`]); read through a manifest, of
/// the manifest's and its sample file's, framed in that order.
///
/// # Errors
/// A file cannot be read (I/O).
pub fn allan_fingerprint(input: &std::path::Path, manifest: bool) -> Result<String> {
    if !manifest {
        return Ok(format!(
            "{:016x}",
            crate::io::open::file_fingerprint(input)?
        ));
    }
    let m = if input.is_dir() {
        input.join("dataset.toml")
    } else {
        input.to_path_buf()
    };
    let src = crate::dataset::sample_source(&m)?;
    let mut f = crate::io::fingerprint::Fingerprint::new();
    f.update_framed(format!("{:016x}", crate::io::open::file_fingerprint(&m)?).as_bytes());
    f.update_framed(format!("{:016x}", crate::io::open::file_fingerprint(&src.path)?).as_bytes());
    Ok(format!("{:016x}", f.value()))
}

/// The fingerprint of a qualification's inputs: the noise model (every
/// coefficient, SI) and the procedure (its steps), framed.
pub fn qualify_fingerprint(
    noise: &crate::sensor::imu::NoiseModel,
    procedure: &crate::dataset::procedure::Procedure,
) -> String {
    let mut f = crate::io::fingerprint::Fingerprint::new();
    f.update_framed(format!("{noise:?}").as_bytes());
    f.update_framed(format!("{:?}", procedure.steps).as_bytes());
    format!("{:016x}", f.value())
}

/// Open `target` (migrating it on first use) and insert `rec` unless its
/// key is recorded.
///
/// # Errors
/// The database cannot be opened or written (I/O).
pub fn record(target: &Target, rec: &NewRecord) -> Result<Inserted> {
    open(target)?.insert(rec)
}

/// The command line of this process, arguments joined by spaces.
pub fn this_command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets() {
        assert_eq!(
            Target::parse("lab.db", "db").unwrap(),
            Target::Sqlite("lab.db".into())
        );
        assert_eq!(
            Target::parse("sqlite:/x/lab.db", "db").unwrap(),
            Target::Sqlite("/x/lab.db".into())
        );
        assert!(matches!(
            Target::parse("postgres://u:p@h/db", "db").unwrap(),
            Target::Postgres(_)
        ));
        assert!(Target::parse("mysql://h/db", "db").is_err());
        assert_eq!(redact("postgres://u:secret@h/db"), "postgres://u:***@h/db");
    }
}
