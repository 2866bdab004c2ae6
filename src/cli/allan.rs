//! `strapcal allan`: overlapping Allan deviation of an IMU log, with χ²
//! intervals, identified noise terms, and optional CSV, plot and Kalibr
//! `imu.yaml` outputs. Field names and units: `docs/allan.md`.

use crate::cli::args::LogArgs;
use crate::cli::output::progress_bar;
use std::path::PathBuf;
use strapcal::allan::analysis::{analyse_dataset, analyse_log};
use strapcal::allan::kalibr;
use strapcal::allan::report::AllanDoc;
use strapcal::error::Result;
use strapcal::io::atomic::{ensure_not_input, ensure_replaceable, Publication};
use strapcal::io::json::to_json;
use strapcal::plot::allan as plot;

/// Arguments of `strapcal allan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The log: one sample per line, comma/semicolon/tab/whitespace
    /// separated, optional header, optionally gzip-compressed.
    #[arg(required_unless_present = "manifest")]
    pub log: Option<PathBuf>,
    /// Read the samples through a dataset manifest (`dataset.toml` or its
    /// folder) instead: its columns, units, counts scale and offset, and
    /// its files (one continuous log, or a file per triad); SI values.
    #[arg(long, conflicts_with_all = ["log", "columns", "time_column", "gyro_unit", "accel_unit", "input"])]
    pub manifest: Option<PathBuf>,
    /// How to read and analyse the log.
    #[command(flatten)]
    pub log_options: LogArgs,
    /// Replace output files that already exist (without it an existing
    /// output is refused).
    #[arg(long)]
    pub force: bool,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write the curves as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a log–log plot (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write Kalibr's imu.yaml.
    #[arg(long)]
    pub kalibr: Option<PathBuf>,
    /// `rostopic` written into the Kalibr file.
    #[arg(long, default_value = "/imu0")]
    pub rostopic: String,
    /// Record the run in the records database (--db or STRAPCAL_DB): the
    /// noise terms per axis; the unit's identity with --manifest.
    #[arg(long)]
    pub record: bool,
    #[command(flatten)]
    pub db: crate::cli::args::DbArgs,
}

/// Run `strapcal allan`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let opts = a.log_options.options()?;
    let input = match (&a.manifest, &a.log) {
        (Some(m), _) => m.clone(),
        (None, Some(l)) => l.clone(),
        (None, None) => {
            return Err(strapcal::error::Error::input(
                strapcal::error::Location::argument("log"),
                "expected a log file or --manifest",
            ))
        }
    };
    for (out, flag) in [(&a.csv, "csv"), (&a.plot, "plot"), (&a.kalibr, "kalibr")] {
        if let Some(p) = out {
            ensure_not_input(p, &[input.as_path()], flag)?;
            ensure_replaceable(p, a.force, flag)?;
        }
    }
    if let Some(p) = &a.plot {
        plot::check_path(p)?;
    }
    let db = if a.record { Some(a.db.target()?) } else { None };
    let len = std::fs::metadata(&input).map(|m| m.len()).unwrap_or(0);
    let read_bar = progress_bar(len, "reading", quiet);
    let calc_bar = std::sync::Mutex::new(None::<indicatif::ProgressBar>);
    let report = |stage: u8, done: u64, total: u64| match stage {
        0 => {
            if a.manifest.is_some() {
                read_bar.set_length(total);
            }
            read_bar.set_position(done)
        }
        _ => {
            if let Ok(mut g) = calc_bar.lock() {
                let pb = g.get_or_insert_with(|| {
                    read_bar.finish_and_clear();
                    progress_bar(total, "allan", quiet)
                });
                pb.set_position(done);
            }
        }
    };
    let analysis = match &a.manifest {
        Some(m) => analyse_dataset(m, &opts, &report),
        None => analyse_log(&input, &opts, &report),
    };
    read_bar.finish_and_clear();
    if let Ok(mut g) = calc_bar.lock() {
        if let Some(pb) = g.take() {
            pb.finish_and_clear();
        }
    }
    let analysis = analysis?;
    // Build every output before writing any, so a failure writes nothing.
    let kalibr_text = match &a.kalibr {
        Some(_) => Some(kalibr::imu_yaml(&analysis, &a.rostopic)?),
        None => None,
    };
    let doc = AllanDoc::new(&analysis, a.log_options.confidence);
    let plot_bytes = match &a.plot {
        Some(p) => Some(plot::render(&doc, p)?),
        None => None,
    };
    let csv_text = a
        .csv
        .as_ref()
        .map(|_| strapcal::allan::render::analysis_csv(&analysis));
    // The CSV, plot and Kalibr file are published together or not at all.
    let mut outputs = Publication::new(a.force);
    if let (Some(p), Some(t)) = (&a.csv, csv_text) {
        outputs.add(p, t.into_bytes(), "csv");
    }
    if let (Some(p), Some(b)) = (&a.plot, plot_bytes) {
        outputs.add(p, b, "plot");
    }
    if let (Some(p), Some(t)) = (&a.kalibr, kalibr_text) {
        outputs.add(p, t.into_bytes(), "kalibr");
    }
    outputs.publish()?;
    if let Some(target) = &db {
        let manifest = a.manifest.is_some();
        let (id, imu) = if manifest {
            let m = if input.is_dir() {
                input.join("dataset.toml")
            } else {
                input.clone()
            };
            let m = strapcal::dataset::manifest::Manifest::from_path(&m)?;
            (
                strapcal::dataset::conditions::UnitIdentity::of(&m).unwrap_or_default(),
                m.imu,
            )
        } else {
            (Default::default(), String::new())
        };
        let rec = strapcal::records::allan_record(
            &doc,
            id,
            imu,
            strapcal::records::allan_fingerprint(&input, manifest)?,
            strapcal::records::allan_key(&opts, if manifest { "manifest" } else { "log" }),
            crate::cli::output::command_line(),
            to_json(&doc)?,
        );
        let r = strapcal::records::record(target, &rec)?;
        crate::cli::output::warn_line(&crate::cli::args::recorded_line(r));
    }
    crate::cli::output::emit(
        &doc,
        a.json,
        crate::cli::output::KeyOrder::Declared,
        strapcal::allan::render::analysis_text,
    )?;
    for w in &analysis.warnings {
        crate::cli::output::warn_line(&format!("strapcal: warning: {w}"));
    }
    Ok(())
}
