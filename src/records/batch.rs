//! Batch runs: a table calibration of every dataset of a list on N worker
//! threads, each unit recorded (when a database is given), continuing
//! past a failed unit, skipping units already recorded with the same
//! fingerprint and command key (so an interrupted batch resumes), and
//! `--shard I/N`: a deterministic share of the list by serial, so that a
//! Slurm job array or a Kubernetes Indexed Job can split a lot across
//! machines writing to one database (`docs/scale.md`).
//!
//! A shard is `FNV-1a-64(serial) mod N` (Fowler, Noll & Vo; the 64-bit
//! offset basis and prime of the reference), the serial being the
//! manifest's `serial`, else the dataset folder's name.

use super::{calibrate_key, calibration_record, Inserted, Store, Target};
use crate::calibrate::file::CalibrationFile;
use crate::calibrate::misfit::{assess, Supported};
use crate::calibrate::model::{LatitudeMode, ModelOptions};
use crate::calibrate::session::site_for;
use crate::calibrate::{calibrate, CalibrationOptions};
use crate::dataset::manifest::Manifest;
use crate::dataset::{load, LoadOptions};
use crate::error::{Error, Location, Result};
use crate::report::documents::CalibrateDoc;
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
    Ok((file, doc, ds.manifest))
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
                    let outcome = if jobs > 1 {
                        crate::io::text::with_parse_workers(1, || {
                            one_unit(path, serial, o, &key, db, &mut store, command_line)
                        })
                    } else {
                        one_unit(path, serial, o, &key, db, &mut store, command_line)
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

fn one_unit(
    path: &Path,
    serial: &str,
    o: &UnitOptions,
    key: &str,
    db: Option<&Target>,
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
    };
    let r = (|| -> Result<(&'static str, Option<i64>, String)> {
        let (file, doc, manifest) = calibrate_unit(path, o)?;
        let fp = file.dataset_fingerprint.clone();
        let Some(t) = db else {
            return Ok(("calibrated", None, fp));
        };
        if store.is_none() {
            *store = Some(super::open(t)?);
        }
        let Some(s) = store.as_mut() else {
            return Err(Error::Computation("records database not open".into()));
        };
        if let Some(id) = s.find(&fp, key)? {
            return Ok(("skipped", Some(id), fp));
        }
        let json = crate::io::json::to_json(&doc)?;
        let rec = calibration_record(
            &file,
            doc.misfit.as_ref(),
            &manifest,
            key.to_string(),
            format!("{command_line} # unit {}", path.display()),
            json,
        );
        Ok(match s.insert(&rec)? {
            Inserted::New(id) => ("recorded", Some(id), fp),
            Inserted::Existing(id) => ("skipped", Some(id), fp),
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
