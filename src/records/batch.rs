//! Batch runs: a table calibration of every dataset of a list on N worker
//! threads, each unit recorded (when a database is given), continuing
//! past a failed unit, skipping units already recorded with the same
//! fingerprint and command key (so an interrupted batch resumes), and
//! `--shard I/N`: a deterministic share of the list by serial, so that a
//! Slurm job array or a Kubernetes Indexed Job can split a lot across
//! machines writing to one database (`docs/scale.md`).
//!
//! With a specification each unit's calibration gets the report's spec
//! verdict ([`crate::report::spec::evaluate`]), and with a report folder
//! each unit gets a calibration-only report (the `report` command's
//! library path, [`crate::report::build`] with the calibration fitted on
//! the unit's dataset, published by [`crate::report::publish::write_report`])
//! in `DIR/<serial>/` (`DIR/<serial>/<dataset folder>/` when several
//! datasets of the list share the serial: repeat sessions), replaced whole
//! on every run; a unit whose report fails is a failed unit like any other.
//!
//! A shard is `FNV-1a-64(serial) mod N` (Fowler, Noll & Vo; the 64-bit
//! offset basis and prime of the reference), the serial being the
//! manifest's `serial`, else the dataset folder's name.

use super::{calibrate_key, calibration_record, Inserted, Store, Target};
use crate::calibrate::file::CalibrationFile;
use crate::calibrate::misfit::{assess, Supported};
use crate::calibrate::model::{LatitudeMode, ModelOptions};
use crate::calibrate::session::site_for;
use crate::calibrate::{calibrate, CalibrationOptions, CalibrationResult};
use crate::dataset::manifest::Manifest;
use crate::dataset::{load, Dataset, LoadOptions};
use crate::error::{Error, Location, Result};
use crate::geo::units::DisplayUnits;
use crate::latitude::estimate::Grade;
use crate::report::documents::CalibrateDoc;
use crate::report::spec::Spec;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// A share of a list: shard `index` of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// 0-based.
    pub index: u32,
    /// ≥ 1.
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("'{s}' is not I/N (e.g. 0/4)"))?;
        let index: u32 = i
            .trim()
            .parse()
            .map_err(|_| format!("'{i}' is not a shard index"))?;
        let count: u32 = n
            .trim()
            .parse()
            .map_err(|_| format!("'{n}' is not a shard count"))?;
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: expected 0 ≤ I < N"));
        }
        Ok(Shard { index, count })
    }
}

/// FNV-1a, 64 bit.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl Shard {
    /// Whether `serial` belongs to this shard.
    pub fn takes(&self, serial: &str) -> bool {
        fnv1a64(serial.as_bytes()) % u64::from(self.count) == u64::from(self.index)
    }
}

/// The datasets of `list`: a folder whose subfolders hold a
/// `dataset.toml` (sorted by name), or a text file of dataset paths, one
/// per line (`#` comments and blank lines skipped; relative paths are
/// relative to the list's folder).
///
/// # Errors
/// An unreadable list (I/O); an empty one, as bad input.
pub fn datasets(list: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    if list.is_dir() {
        let rd = std::fs::read_dir(list).map_err(|e| Error::io(list, e))?;
        for e in rd {
            let e = e.map_err(|e| Error::io(list, e))?;
            let p = e.path();
            if p.join("dataset.toml").is_file() {
                out.push(p);
            }
        }
        out.sort();
    } else {
        let text = crate::io::open::read_text(list)?;
        let base = list.parent().unwrap_or(Path::new("."));
        for l in text.lines() {
            let l = l.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let p = Path::new(l);
            out.push(if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            });
        }
    }
    if out.is_empty() {
        return Err(Error::input(
            Location::file(list),
            "no datasets: expected a folder of dataset folders or a file listing them",
        ));
    }
    Ok(out)
}

/// The serial a dataset is sharded by: its manifest's `serial`, else its
/// folder's name. A manifest that cannot be read gives the folder name
/// too (the unit then fails in its own run, with the manifest's error).
pub fn serial_of(dataset: &Path) -> String {
    let manifest = if dataset.is_dir() {
        dataset.join("dataset.toml")
    } else {
        dataset.to_path_buf()
    };
    let folder = || {
        let d = if dataset.is_dir() {
            dataset
        } else {
            dataset.parent().unwrap_or(dataset)
        };
        d.file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| dataset.display().to_string())
    };
    Manifest::from_path(&manifest)
        .ok()
        .and_then(|m| m.serial)
        .unwrap_or_else(folder)
}

/// How each unit is calibrated (the table fixture).
#[derive(Debug, Clone, Copy)]
pub struct UnitOptions {
    /// The model.
    pub model: ModelOptions,
    /// Site latitude override, degrees.
    pub latitude_deg: Option<f64>,
    /// Solver iteration limit.
    pub max_iters: u64,
    /// Warnings are errors.
    pub strict: bool,
}

/// One unit's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct UnitOutcome {
    /// The dataset.
    pub dataset: PathBuf,
    /// Its serial (shard key).
    pub serial: String,
    /// `recorded` (new record), `skipped` (recorded before),
    /// `calibrated` (no database), `failed`.
    pub status: &'static str,
    /// The record's id.
    pub record_id: Option<i64>,
    /// Dataset fingerprint.
    pub fingerprint: Option<String>,
    /// The error of a failed unit (one line).
    pub error: Option<String>,
    /// With a specification: the report's verdict on the unit's
    /// calibration (`PASS`, `FAIL` or `INCOMPLETE`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec_verdict: Option<String>,
    /// With a report folder: the unit's report folder (`DIR/<serial>`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report: Option<PathBuf>,
}

/// What a batch makes per unit besides the calibration: a spec verdict
/// and a report.
#[derive(Clone, Copy)]
pub struct UnitReports<'a> {
    /// The specification and the path it was read from.
    pub spec: Option<(&'a Path, &'a Spec)>,
    /// The folder of the units' reports (`DIR/<serial>/`).
    pub dir: Option<&'a Path>,
    /// The reports' creation time, Unix s.
    pub created_unix_s: u64,
    /// The parameter table's units from the declared grade and the largest
    /// gyro bias (rad/s) and scale/cross term (as `report --units auto`).
    pub units: &'a (dyn Fn(Option<Grade>, f64, f64) -> DisplayUnits + Sync),
}

impl std::fmt::Debug for UnitReports<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UnitReports")
            .field("spec", &self.spec)
            .field("dir", &self.dir)
            .field("created_unix_s", &self.created_unix_s)
            .finish_non_exhaustive()
    }
}

fn auto_units(_: Option<Grade>, rate: f64, ratio: f64) -> DisplayUnits {
    DisplayUnits::auto(rate, ratio)
}

impl UnitReports<'_> {
    /// Neither a spec verdict nor a report.
    pub const NONE: UnitReports<'static> = UnitReports {
        spec: None,
        dir: None,
        created_unix_s: 0,
        units: &auto_units,
    };
}

/// The document of `strapcal batch --json`.
#[derive(Debug, Clone, Serialize)]
pub struct BatchReport {
    /// `strapcal-batch`.
    pub format: &'static str,
    /// 1.
    pub format_version: u32,
    /// The shard run, if any.
    pub shard: Option<Shard>,
    /// Datasets in the list.
    pub listed: usize,
    /// Datasets of this shard, in list order.
    pub units: Vec<UnitOutcome>,
    /// New records.
    pub recorded: usize,
    /// Already recorded.
    pub skipped: usize,
    /// Failed.
    pub failed: usize,
}

/// Calibrate one dataset on the table fixture: the calibration file, the
/// misfit check and the `calibrate --json` document (as `calibrate`
/// writes them) and the manifest.
pub fn calibrate_unit(
    dataset: &Path,
    o: &UnitOptions,
) -> Result<(CalibrationFile, CalibrateDoc, Manifest)> {
    let u = calibrate_dataset(dataset, o)?;
    Ok((u.file, u.doc, u.dataset.manifest))
}

/// A unit calibrated: the dataset (its sessions combined), the fit, the
/// calibration file and the `calibrate --json` document.
struct Calibrated {
    dataset: Dataset,
    result: CalibrationResult,
    file: CalibrationFile,
    doc: CalibrateDoc,
}

fn calibrate_dataset(dataset: &Path, o: &UnitOptions) -> Result<Calibrated> {
    let ds = load(
        dataset,
        &LoadOptions {
            strict: o.strict,
            grade: None,
            progress: None,
        },
    )?;
    let ds = crate::calibrate::session::combine_sessions(vec![ds])?;
    let need_known = o.model.latitude == LatitudeMode::Known && ds.gyro_present;
    if need_known && o.latitude_deg.is_none() && ds.reference_latitude_rad.is_none() {
        return Err(Error::input(
            Location::file(&ds.manifest_path).with_field("site.latitude"),
            "the dataset gives no site latitude: add it to dataset.toml, pass --latitude-deg, or use --latitude free",
        ));
    }
    let site = site_for(&ds, o.latitude_deg, need_known)?;
    let opts = CalibrationOptions {
        model: o.model,
        max_iters: o.max_iters,
        gyro_absent: !ds.gyro_present,
        ..CalibrationOptions::default()
    };
    let cal = calibrate(&ds.procedure, site, &ds.averages(), &opts)
        .map_err(|e| e.in_file(&ds.manifest_path))?;
    let misfit = assess(&cal, &Supported::from_dataset(&ds));
    let mut warnings = ds.all_warnings();
    warnings.extend(misfit.warning());
    let file =
        CalibrationFile::from_result(&cal, &ds.manifest.imu, &ds.procedure.name, &ds.fingerprint);
    let doc = CalibrateDoc::new(file.clone(), &cal, warnings)
        .with_misfit(misfit)
        .with_unit(&ds.manifest);
    Ok(Calibrated {
        dataset: ds,
        result: cal,
        file,
        doc,
    })
}

/// A folder name for a serial: the serial with every character but ASCII
/// letters, digits, `-`, `_` and `.` replaced by `_` (and `_` for an empty
/// or dot-only one), so that a serial cannot name a path outside `DIR`.
pub fn report_folder(serial: &str) -> String {
    let s: String = serial
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.chars().all(|c| c == '.') {
        "_".into()
    } else {
        s
    }
}

/// The spec verdict and the report of one calibrated unit (see the
/// module's documentation); returns the verdict and the report folder.
fn unit_report(
    path: &Path,
    serial: &str,
    shared: bool,
    u: &Calibrated,
    reports: &UnitReports<'_>,
    command_line: &str,
) -> Result<(Option<String>, Option<PathBuf>)> {
    let Some(dir) = reports.dir else {
        let verdict = reports
            .spec
            .map(|(_, spec)| crate::report::spec::evaluate(spec, Some(&u.file), None, &[]).verdict);
        return Ok((verdict, None));
    };
    let ds = &u.dataset;
    let json = u.file.to_json()?;
    let grade = crate::report::declared_grade(None, &[ds]);
    let (rate, ratio) = crate::report::parameter_magnitudes(&u.file);
    let report = crate::report::build(crate::report::Inputs {
        grade,
        units: (reports.units)(grade.map(|g| g.grade), rate, ratio),
        paper: crate::report::Paper::A4,
        warnings: Vec::new(),
        noise: Vec::new(),
        qualification: None,
        sweep: None,
        calibration: Some(crate::report::CalibrationInput::Fitted {
            sessions: vec![crate::report::Session { path, dataset: ds }],
            combined: ds,
            result: &u.result,
            file: u.file.clone(),
            file_name: PathBuf::from("calibration.json"),
            file_bytes: json.as_bytes(),
        }),
        estimator: crate::latitude::estimate::Estimator::Nominal,
        latitude_deg: None,
        spec: reports.spec.map(|(p, s)| (p, *s)),
        command_line: format!("{command_line} # unit {}", path.display()),
        created_unix_s: reports.created_unix_s,
        // No sweep in a unit's calibration report, so no drift to add.
        drift_noise: None,
    })?;
    let mut out = dir.join(report_folder(serial));
    if shared {
        let folder = path
            .file_name()
            .map_or_else(|| "dataset".into(), |f| f.to_string_lossy().into_owned());
        std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
        out = out.join(report_folder(&folder));
    }
    let mut inputs: Vec<&Path> = vec![path, &ds.manifest_path, &ds.dir];
    inputs.extend(reports.spec.map(|(p, _)| p));
    crate::report::publish::write_report(
        &report,
        &[("calibration.json", json.as_bytes())],
        &out,
        &inputs,
        true,
        false,
        None,
    )
    .map_err(|e| Error::Computation(format!("report {}: {e}", out.display())))?;
    Ok((
        report.specification.as_ref().map(|s| s.verdict.clone()),
        Some(out),
    ))
}

/// The command key of a table calibration with these options.
pub fn unit_key(o: &UnitOptions) -> String {
    calibrate_key(
        &o.model.kind.to_string(),
        o.model.g_sensitivity,
        match o.model.latitude {
            LatitudeMode::Known => "known",
            LatitudeMode::Free => "free",
        },
        o.latitude_deg,
        "table",
    )
}

/// Run a batch over `datasets` (this shard's share) on `jobs` threads,
/// recording into `db` when given. `progress(done, total)` is called from
/// the workers. Failed units are in the report, not an error.
///
/// # Errors
/// The database cannot be opened (before any unit runs).
pub fn run(
    datasets: &[PathBuf],
    shard: Option<Shard>,
    jobs: usize,
    o: &UnitOptions,
    db: Option<&Target>,
    command_line: &str,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BatchReport> {
    run_with(
        datasets,
        shard,
        jobs,
        o,
        db,
        &UnitReports::NONE,
        command_line,
        progress,
    )
}

/// As [`run`], with a spec verdict and a report per unit as `reports`
/// asks.
///
/// # Errors
/// As [`run`].
#[allow(clippy::too_many_arguments)]
pub fn run_with(
    datasets: &[PathBuf],
    shard: Option<Shard>,
    jobs: usize,
    o: &UnitOptions,
    db: Option<&Target>,
    reports: &UnitReports<'_>,
    command_line: &str,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BatchReport> {
    let mine: Vec<(PathBuf, String)> = datasets
        .iter()
        .map(|d| (d.clone(), serial_of(d)))
        .filter(|(_, s)| shard.is_none_or(|sh| sh.takes(s)))
        .collect();
    // Open (and migrate) once before the workers, so a bad database fails
    // the batch at once instead of every unit.
    if let Some(t) = db {
        drop(super::open(t)?);
    }
    let key = unit_key(o);
    let mut per_serial = std::collections::BTreeMap::<&str, usize>::new();
    for (_, s) in &mine {
        *per_serial.entry(s.as_str()).or_default() += 1;
    }
    let shared: Vec<bool> = mine
        .iter()
        .map(|(_, s)| per_serial[s.as_str()] > 1)
        .collect();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Vec<Mutex<Option<UnitOutcome>>> = mine.iter().map(|_| Mutex::new(None)).collect();
    let total = mine.len();
    let jobs = jobs.clamp(1, total.max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                let mut store: Option<Box<dyn Store>> = None;
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= total {
                        break;
                    }
                    let (path, serial) = &mine[i];
                    // With several units in flight the cores are already
                    // busy: one parsing thread per unit avoids
                    // oversubscription (results never depend on it).
                    let mut run_unit = || {
                        one_unit(
                            path,
                            serial,
                            shared[i],
                            o,
                            &key,
                            db,
                            reports,
                            &mut store,
                            command_line,
                        )
                    };
                    let outcome = if jobs > 1 {
                        crate::io::text::with_parse_workers(1, run_unit)
                    } else {
                        run_unit()
                    };
                    if let Ok(mut slot) = results[i].lock() {
                        *slot = Some(outcome);
                    }
                    progress(done.fetch_add(1, Ordering::SeqCst) + 1, total);
                }
            });
        }
    });
    let units: Vec<UnitOutcome> = results
        .into_iter()
        .zip(&mine)
        .map(|(m, (p, s))| {
            m.into_inner()
                .ok()
                .flatten()
                .unwrap_or_else(|| UnitOutcome {
                    dataset: p.clone(),
                    serial: s.clone(),
                    status: "failed",
                    record_id: None,
                    fingerprint: None,
                    error: Some("the worker did not finish this unit".into()),
                    spec_verdict: None,
                    report: None,
                })
        })
        .collect();
    let count = |s: &str| units.iter().filter(|u| u.status == s).count();
    Ok(BatchReport {
        format: "strapcal-batch",
        format_version: 1,
        shard,
        listed: datasets.len(),
        recorded: count("recorded"),
        skipped: count("skipped"),
        failed: count("failed"),
        units,
    })
}

#[allow(clippy::too_many_arguments)]
fn one_unit(
    path: &Path,
    serial: &str,
    shared: bool,
    o: &UnitOptions,
    key: &str,
    db: Option<&Target>,
    reports: &UnitReports<'_>,
    store: &mut Option<Box<dyn Store>>,
    command_line: &str,
) -> UnitOutcome {
    let mut out = UnitOutcome {
        dataset: path.to_path_buf(),
        serial: serial.to_string(),
        status: "failed",
        record_id: None,
        fingerprint: None,
        error: None,
        spec_verdict: None,
        report: None,
    };
    let r = (|| -> Result<(&'static str, Option<i64>, String)> {
        let unit = calibrate_dataset(path, o)?;
        let fp = unit.file.dataset_fingerprint.clone();
        out.fingerprint = Some(fp.clone());
        // The record first, then the report: a unit whose report fails
        // keeps its record, and the next run finds it and retries the
        // report.
        let recorded = record_unit(&unit, path, key, db, store, command_line)?;
        out.record_id = recorded.map(|(_, id)| id);
        let (verdict, report) = unit_report(path, serial, shared, &unit, reports, command_line)?;
        out.spec_verdict = verdict;
        out.report = report;
        Ok(match recorded {
            Some((status, id)) => (status, Some(id), fp),
            None => ("calibrated", None, fp),
        })
    })();
    match r {
        Ok((status, id, fp)) => {
            out.status = status;
            out.record_id = id;
            out.fingerprint = Some(fp);
        }
        Err(e) => {
            // A lost connection is not kept for the next unit.
            if matches!(e, Error::Io { .. }) {
                *store = None;
            }
            out.error = Some(e.to_string());
        }
    }
    out
}

/// Record a calibrated unit in `db` (when given): `recorded` or `skipped`
/// with the record's id.
fn record_unit(
    unit: &Calibrated,
    path: &Path,
    key: &str,
    db: Option<&Target>,
    store: &mut Option<Box<dyn Store>>,
    command_line: &str,
) -> Result<Option<(&'static str, i64)>> {
    let (file, doc, manifest) = (&unit.file, &unit.doc, &unit.dataset.manifest);
    let fp = file.dataset_fingerprint.clone();
    let Some(t) = db else {
        return Ok(None);
    };
    if store.is_none() {
        *store = Some(super::open(t)?);
    }
    let Some(s) = store.as_mut() else {
        return Err(Error::Computation("records database not open".into()));
    };
    if let Some(id) = s.find(&fp, key)? {
        return Ok(Some(("skipped", id)));
    }
    let json = crate::io::json::to_json(doc)?;
    let rec = calibration_record(
        file,
        doc.misfit.as_ref(),
        manifest,
        key.to_string(),
        format!("{command_line} # unit {}", path.display()),
        json,
    );
    Ok(Some(match s.insert(&rec)? {
        Inserted::New(id) => ("recorded", id),
        Inserted::Existing(id) => ("skipped", id),
    }))
}
