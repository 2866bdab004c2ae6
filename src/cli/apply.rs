//! `strapcal apply DATASET --calibration cal.json --out DIR`: write a
//! corrected dataset with the calibration's sensor errors removed
//! (`ω = (I + M_g)⁻¹(ω̃ − b_g − G_g f)`, `f = (I + M_a)⁻¹(f̃ − b_a)`).
//!
//! By default the corrected **sample log**: the input's layout, files,
//! columns, units, time stamps and compression, every sample corrected
//! ([`strapcal::dataset::write_log`], [`strapcal::calibrate::correct::SampleCorrector`]),
//! so every command reads it as it read the input; a ROS 1, ROS 2 or MCAP
//! input gives one MCAP file with every topic copied and the Imu topic
//! corrected ([`strapcal::io::ros::rewrite`]). With `--averages-only`
//! (and for an input that is itself an averages dataset) the corrected step
//! averages as an averages-layout dataset (`DIR/dataset.toml`,
//! `DIR/averages.csv`, `DIR/procedure.toml`; turn steps are left out, the
//! averages layout having no integrated angles). Both are staged and
//! published by one rename; nothing is written on failure; the output
//! folder must not be the input's.

use crate::cli::output::LazyBar;
use std::path::PathBuf;
use strapcal::calibrate::correct::{corrected_dataset, SampleCorrector};
use strapcal::calibrate::file::CalibrationFile;
use strapcal::dataset::manifest::Layout;
use strapcal::dataset::write::APPLY_STAMP;
use strapcal::dataset::{load, LoadOptions};
use strapcal::error::{Error, Location, Result};
use strapcal::io::atomic::{ensure_not_input, StagedDir};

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
    /// Write only the corrected step averages (an averages-layout dataset)
    /// instead of the corrected sample log.
    #[arg(long)]
    pub averages_only: bool,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub checks: crate::cli::args::CheckArgs,
    /// Replace an existing non-empty output folder that is not an earlier
    /// `apply`'s output (never one that is or holds an input).
    #[arg(long)]
    pub force: bool,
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
    let averages_only = a.averages_only || ds.manifest.samples.layout == Layout::Averages;
    // Replace an existing folder only when it is an earlier apply's output
    // (its stamped manifest and nothing else), or when forced: never a
    // user's hand-made dataset.
    let replace = a.force || strapcal::dataset::write::is_replaceable_apply_output(out_dir);
    let staged = StagedDir::new(
        out_dir,
        &[
            ds.manifest_path.as_path(),
            ds.dir.as_path(),
            a.calibration.as_path(),
        ],
        replace,
    )?;
    let summary = if averages_only {
        let out = corrected_dataset(&ds, &cal, &a.calibration)?;
        for (name, bytes) in &out.files {
            if name == "dataset.toml" {
                let mut stamped = APPLY_STAMP.as_bytes().to_vec();
                stamped.extend_from_slice(bytes);
                staged.write(name, &stamped)?;
            } else {
                staged.write(name, bytes)?;
            }
        }
        Summary {
            layout: "averages",
            steps: out.procedure.steps.len(),
            skipped: out.skipped,
            files: Vec::new(),
        }
    } else {
        let corrector = SampleCorrector::new(&cal.sensor_errors(), !cal.gyro_absent())?;
        let separate = ds.manifest.gyro.file.is_some();
        if separate && corrector.gyro_needs_accel() {
            return Err(Error::input(
                Location::argument("calibration"),
                "the calibration has a gyro g-sensitivity, which needs the specific force of each gyro sample, but this dataset's triads are in separate files: use --averages-only",
            ));
        }
        let map = |x: &mut [f64; 6]| corrector.rates(x);
        let out = strapcal::dataset::write_log::rewrite_samples(&ds, staged.dir(), &map)?;
        if let Some((name, bytes)) = &out.procedure_file {
            staged.write(name, bytes)?;
        }
        let text = format!("{APPLY_STAMP}{}", out.manifest.to_toml_string()?);
        staged.write("dataset.toml", text.as_bytes())?;
        Summary {
            layout: match ds.manifest.samples.layout {
                Layout::PerStep => "per-step",
                _ => "continuous",
            },
            steps: ds.procedure.steps.len(),
            skipped: Vec::new(),
            files: out.files,
        }
    };
    staged.publish()?;
    let doc = ApplyDoc {
        format: "strapcal-apply",
        format_version: 1,
        out: out_dir,
        layout: summary.layout,
        steps_written: summary.steps,
        turn_steps_left_out: &summary.skipped,
        sample_files: summary
            .files
            .iter()
            .map(|(f, n)| SampleFile { file: f, rows: *n })
            .collect(),
        calibration_model: cal.model.to_string(),
        warnings: &warnings,
    };
    crate::cli::output::emit(&doc, a.json, crate::cli::output::KeyOrder::Sorted, text)
}

/// The text of `strapcal apply`: what was written where.
fn text(doc: &ApplyDoc) -> String {
    let manifest_out = doc.out.join("dataset.toml");
    if doc.layout == "averages" {
        format!(
            "wrote {} ({} steps corrected, averages only{})\n",
            manifest_out.display(),
            doc.steps_written,
            if doc.turn_steps_left_out.is_empty() {
                String::new()
            } else {
                format!(
                    "; turn steps left out: {}",
                    doc.turn_steps_left_out.join(", ")
                )
            }
        )
    } else {
        let rows: u64 = doc.sample_files.iter().map(|f| f.rows).sum();
        format!(
            "wrote {} ({} layout, {} steps, {} corrected samples in {} file(s))\n",
            manifest_out.display(),
            doc.layout,
            doc.steps_written,
            rows,
            doc.sample_files.len()
        )
    }
}

/// What `apply` wrote.
/// The document of `strapcal apply --json` (keys in alphabetical order).
#[derive(serde::Serialize)]
struct ApplyDoc<'a> {
    /// `strapcal-apply`.
    format: &'static str,
    /// 1.
    format_version: u32,
    /// The corrected dataset's folder.
    out: &'a std::path::Path,
    /// `averages`, `per-step` or `continuous`.
    layout: &'static str,
    /// Steps in the corrected dataset.
    steps_written: usize,
    /// Turn steps an averages-only output cannot hold.
    turn_steps_left_out: &'a [String],
    /// The sample files written, with their data rows.
    sample_files: Vec<SampleFile<'a>>,
    /// The calibration's sensor model.
    calibration_model: String,
    /// The dataset's warnings.
    warnings: &'a [String],
}

/// One sample file of [`ApplyDoc`].
#[derive(serde::Serialize)]
struct SampleFile<'a> {
    /// Its name, relative to `out`.
    file: &'a str,
    /// Its data rows.
    rows: u64,
}

struct Summary {
    layout: &'static str,
    steps: usize,
    skipped: Vec<String>,
    files: Vec<(String, u64)>,
}
