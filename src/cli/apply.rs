//! `strapcal apply DATASET --calibration cal.json --out DIR`: write a
//! corrected dataset — the step averages with the calibration's sensor
//! errors removed (`ω = (I + M_g)⁻¹(ω̃ − b_g − G_g f)`, `f = (I + M_a)⁻¹(f̃ − b_a)`),
//! as an averages-layout dataset (`DIR/dataset.toml`, `DIR/averages.csv`,
//! `DIR/procedure.toml`) that every other command reads. The averages
//! layout has no integrated turn angles, so turn steps are left out (the
//! written procedure lists the kept steps). Nothing is written on failure;
//! the output folder must not be the input's.

use crate::calibrate::correct::corrected_dataset;
use crate::calibrate::file::CalibrationFile;
use crate::cli::output::LazyBar;
use crate::dataset::{load, LoadOptions};
use crate::error::{Error, Location, Result};
use crate::io::atomic::{ensure_not_input, StagedDir};
use std::path::PathBuf;

/// Arguments of `strapcal apply`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dataset to correct: a `dataset.toml` or its folder.
    pub dataset: PathBuf,
    /// The calibration file.
    #[arg(long)]
    pub calibration: PathBuf,
    /// Output folder (created; must not be the input dataset's folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub checks: crate::cli::args::CheckArgs,
    /// Apply a calibration of another IMU without the warning.
    #[arg(long)]
    pub allow_other_imu: bool,
}

/// Run `strapcal apply`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let cal = CalibrationFile::from_path(&a.calibration)?;
    let bar = LazyBar::new("reading samples", quiet);
    let ds = load(
        &a.dataset,
        &LoadOptions {
            strict: a.checks.strict,
            grade: a.checks.grade,
            progress: Some(&|done, total| bar.report(done, total)),
        },
    );
    bar.finish();
    let ds = ds?;
    let mut warnings = crate::cli::output::dataset_warnings(&ds);
    warnings.extend(crate::cli::output::other_imu(
        &cal,
        &ds,
        a.checks.strict,
        a.allow_other_imu,
    )?);
    let out_dir = &a.out;
    if out_dir.exists()
        && std::fs::canonicalize(out_dir).ok() == std::fs::canonicalize(&ds.dir).ok()
    {
        return Err(Error::input(
            Location::argument("out"),
            format!(
                "'{}' is the input dataset's folder; refusing to overwrite it",
                out_dir.display()
            ),
        ));
    }
    let manifest_out = out_dir.join("dataset.toml");
    ensure_not_input(
        &manifest_out,
        &[ds.manifest_path.as_path(), a.calibration.as_path()],
        "out",
    )?;
    let out = corrected_dataset(&ds, &cal, &a.calibration)?;
    // Replace an existing folder only when it holds nothing but an earlier
    // apply's files (never a user's other files).
    let ours = |n: &std::ffi::OsStr| out.files.iter().any(|(f, _)| n == f.as_str());
    let replace = std::fs::read_dir(out_dir)
        .map(|d| d.flatten().all(|e| ours(&e.file_name())))
        .unwrap_or(true);
    let staged = StagedDir::new(
        out_dir,
        &[
            ds.manifest_path.as_path(),
            ds.dir.as_path(),
            a.calibration.as_path(),
        ],
        replace,
    )?;
    for (name, bytes) in &out.files {
        staged.write(name, bytes)?;
    }
    staged.publish()?;
    let (procedure, skipped) = (out.procedure, out.skipped);
    if a.json {
        let doc = serde_json::json!({
            "format": "strapcal-apply",
            "format_version": 1,
            "out": out_dir,
            "steps_written": procedure.steps.len(),
            "turn_steps_left_out": skipped,
            "calibration_model": cal.model.to_string(),
            "warnings": warnings,
        });
        print!("{}", crate::io::json::to_json(&doc)?);
    } else {
        println!(
            "wrote {} ({} steps corrected{})",
            manifest_out.display(),
            procedure.steps.len(),
            if skipped.is_empty() {
                String::new()
            } else {
                format!("; turn steps left out: {}", skipped.join(", "))
            }
        );
    }
    Ok(())
}
