//! `strapcal batch LIST`: a table calibration of every dataset in LIST on
//! `--jobs` worker threads, each recorded with `--record`, continuing past
//! failed units (listed at the end; exit 1 if any failed), skipping units
//! recorded before (resumable), `--shard I/N` for a deterministic share by
//! serial (`strapcal::records::batch`, `docs/scale.md`). `--spec` gives
//! each unit the report's spec verdict, `--report-dir DIR` a
//! calibration-only report in `DIR/<serial>/` (as `strapcal report
//! --calibrate-on`).

use crate::cli::output::{emit, progress_bar, warn_line, KeyOrder};
use std::fmt::Write as _;
use std::path::PathBuf;
use strapcal::calibrate::model::{LatitudeMode, ModelKind, ModelOptions};
use strapcal::error::{Error, Result};
use strapcal::records::batch::{datasets, run_with, BatchReport, Shard, UnitOptions, UnitReports};
use strapcal::report::spec::Spec;

/// Arguments of `strapcal batch`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A folder of dataset folders, or a text file listing dataset paths (one a line).
    pub list: PathBuf,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Take shard I of N (0-based), by serial.
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Record every unit in the database (--db or STRAPCAL_DB).
    #[arg(long)]
    pub record: bool,
    #[command(flatten)]
    pub db: crate::cli::args::DbArgs,
    /// Sensor-error model: bias-scale or full.
    #[arg(long, default_value = "bias-scale")]
    pub model: ModelKind,
    /// Also fit the gyro g-sensitivity.
    #[arg(long)]
    pub g_sensitivity: bool,
    /// Site latitude: known or free.
    #[arg(long, default_value = "known")]
    pub latitude: LatitudeMode,
    /// Iteration limit of the solver.
    #[arg(long, default_value_t = 200)]
    pub max_iters: u64,
    /// A specification (TOML, as for `report --spec`): each unit's verdict
    /// in the batch document, and section 8 of its report.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Write a calibration-only report per unit into DIR/<serial>/
    /// (report.html, report.md, report.json, calibration.json; each
    /// unit's folder replaced whole).
    #[arg(long)]
    pub report_dir: Option<PathBuf>,
    /// Replace the unit folders of an existing, non-empty --report-dir
    /// (without it such a folder is refused).
    #[arg(long)]
    pub force: bool,
    /// Dataset warnings are errors.
    #[arg(long)]
    pub strict: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Run `strapcal batch`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    if a.jobs == 0 {
        return Err(Error::input(
            strapcal::error::Location::argument("jobs"),
            "expected at least 1 worker",
        ));
    }
    let list = datasets(&a.list)?;
    let spec = a.spec.as_deref().map(Spec::from_path).transpose()?;
    if let Some(d) = &a.report_dir {
        let occupied = std::fs::read_dir(d).is_ok_and(|mut e| e.next().is_some());
        if occupied && !a.force {
            return Err(Error::input(
                strapcal::error::Location::argument("report_dir"),
                format!(
                    "'{}' exists and is not empty; choose another folder or pass --force to replace its unit folders",
                    d.display()
                ),
            ));
        }
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    let created = crate::cli::output::created_unix_s()?;
    let units = |g, rate, ratio| crate::cli::args::UnitsArg::Auto.resolve(g, rate, ratio);
    let reports = UnitReports {
        spec: a.spec.as_deref().zip(spec.as_ref()),
        dir: a.report_dir.as_deref(),
        created_unix_s: created,
        units: &units,
    };
    let db = if a.record { Some(a.db.target()?) } else { None };
    let o = UnitOptions {
        model: ModelOptions {
            kind: a.model,
            g_sensitivity: a.g_sensitivity,
            latitude: a.latitude,
        },
        latitude_deg: None,
        max_iters: a.max_iters,
        strict: a.strict,
    };
    let bar = progress_bar(0, "calibrating", quiet);
    let r = run_with(
        &list,
        a.shard,
        a.jobs,
        &o,
        db.as_ref(),
        &reports,
        &crate::cli::output::command_line(),
        &|done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    emit(&r, a.json, KeyOrder::Declared, text)?;
    if !a.json {
        for u in r.units.iter().filter(|u| u.status == "failed") {
            warn_line(&format!(
                "failed: {}: {}",
                u.dataset.display(),
                u.error.as_deref().unwrap_or("unknown error")
            ));
        }
    }
    if r.failed > 0 {
        return Err(Error::io(
            &a.list,
            std::io::Error::other(format!("{} of {} unit(s) failed", r.failed, r.units.len())),
        ));
    }
    Ok(())
}

/// The text of `strapcal batch`: one line per unit and the counts.
fn text(r: &BatchReport) -> String {
    let mut s = String::new();
    for u in &r.units {
        let _ = writeln!(
            s,
            "{:<10} {:<16} {}{}{}{}",
            u.status,
            u.serial,
            u.dataset.display(),
            u.record_id
                .map_or(String::new(), |i| format!("  record {i}")),
            u.spec_verdict
                .as_ref()
                .map_or(String::new(), |v| format!("  spec {v}")),
            u.report
                .as_ref()
                .map_or(String::new(), |p| format!("  report {}", p.display()))
        );
    }
    let _ = writeln!(
        s,
        "{} unit(s): {} recorded, {} already recorded, {} failed",
        r.units.len(),
        r.recorded,
        r.skipped,
        r.failed
    );
    s
}
