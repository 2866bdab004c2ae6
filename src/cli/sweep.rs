//! `strapcal sweep DATASET`: latitude and latitude error per table heading,
//! before and (with `--calibration`, or `--holdout`) after calibration; the
//! first-harmonic fit of error versus heading and what it implies; the
//! noise-limited σ of each point; optionally the paper's Fig. 3 as SVG/PNG.
//! JSON field names in `docs/calibration.md`.

use crate::cli::args;
use crate::cli::output::LazyBar;
use std::path::PathBuf;
use strapcal::calibrate::file::CalibrationFile;
use strapcal::calibrate::model::{LatitudeMode, ModelKind, ModelOptions};
use strapcal::calibrate::session::site_for;
use strapcal::calibrate::sweep::{
    drift_since_calibration, heading_sweep_steps, holdout_errors, sweep_with_drift, After,
    AfterKind, AfterSigma, Harmonic, ImpliedBasis,
};
use strapcal::calibrate::uncertainty::SensorCovariance;
use strapcal::calibrate::CalibrationOptions;
use strapcal::dataset::{load, LoadOptions};
use strapcal::error::Result;
use strapcal::io::atomic::{ensure_not_input, ensure_replaceable};
use strapcal::io::number_format::fixed;
use strapcal::latitude::estimate::Estimator;
use strapcal::report::documents::SweepDoc;

/// Arguments of `strapcal sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The heading-sweep session: a `dataset.toml` or its folder.
    pub dataset: PathBuf,
    /// A calibration file (from `strapcal calibrate`) to apply for the "after" curve.
    #[arg(long, conflicts_with = "holdout")]
    pub calibration: Option<PathBuf>,
    /// Leave-one-position-out: each position corrected by a calibration fitted on the others.
    #[arg(long)]
    pub holdout: bool,
    /// Model of the --holdout calibrations (bias-scale or full).
    #[arg(long, default_value = "bias-scale")]
    pub model: ModelKind,
    /// Latitude estimator: nominal (paper eq. 1.4) or normalized.
    #[arg(long, default_value = "nominal")]
    pub estimator: Estimator,
    /// Site latitude (degrees or D:M:S) when the dataset gives none.
    #[arg(long, allow_hyphen_values = true, value_parser = args::latitude_deg)]
    pub latitude_deg: Option<f64>,
    /// Draw the figure (latitude error vs heading) to FILE.svg or FILE.png.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Replace output files that already exist (without it an existing
    /// output is refused).
    #[arg(long)]
    pub force: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub checks: crate::cli::args::CheckArgs,
    /// The one-face positions to use, by step label (comma-separated), when
    /// the dataset's procedure is not a heading sweep (e.g. four headings
    /// of a tumble).
    #[arg(long, value_delimiter = ',')]
    pub positions: Option<Vec<String>>,
    /// Apply a calibration of another IMU without the warning.
    #[arg(long)]
    pub allow_other_imu: bool,
    /// The IMU's noise model — a shipped preset, a preset or instance file,
    /// or `strapcal allan --json` output — for the biases' drift since the
    /// calibration session in the after curve's σ (bias instability, rate
    /// random walk; docs/calibration.md). Without it the drift is left out.
    #[arg(long, value_name = "IMU")]
    pub imu: Option<String>,
}

/// Run `strapcal sweep`.
pub fn run(a: &Args, quiet: bool) -> Result<()> {
    let estimator = a.estimator;
    if let Some(p) = &a.plot {
        strapcal::plot::format_of(p, "plot")?;
    }
    let cal = match &a.calibration {
        Some(p) => Some(CalibrationFile::from_path(p)?),
        None => None,
    };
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
    crate::cli::output::dataset_warnings(&ds);
    let mut identity = crate::cli::output::earth_rate_sight(&ds, a.checks.strict)?;
    identity.extend(match &cal {
        Some(c) => crate::cli::output::other_imu(c, &ds, a.checks.strict, a.allow_other_imu)?,
        None => Vec::new(),
    });
    let procedure = heading_sweep_steps(&ds.procedure, a.positions.as_deref())?;
    if let Some(p) = &a.plot {
        let mut inputs = vec![ds.manifest_path.as_path()];
        if let Some(c) = &a.calibration {
            inputs.push(c.as_path());
        }
        ensure_not_input(p, &inputs, "plot")?;
        ensure_replaceable(p, a.force, "plot")?;
    }
    args::require_site_latitude(&ds, a.latitude_deg.is_some(), true)?;
    let site = site_for(&ds, a.latitude_deg, true)?;
    let averages = ds.averages();
    let errors = cal.as_ref().map(|c| c.sensor_errors());
    let covariance = match (&cal, &a.calibration) {
        (Some(c), Some(p)) => SensorCovariance::from_file(c).map_err(|e| e.in_file(p))?,
        _ => None,
    };
    let after = match (&cal, &errors) {
        (Some(c), Some(e)) => {
            let kind = if c.dataset_fingerprint == ds.fingerprint {
                AfterKind::InSample
            } else {
                AfterKind::OutOfSample
            };
            After::Errors(e, covariance.as_ref(), kind)
        }
        _ if a.holdout => {
            let opts = CalibrationOptions {
                model: ModelOptions {
                    kind: a.model,
                    g_sensitivity: false,
                    latitude: LatitudeMode::Known,
                },
                ..CalibrationOptions::default()
            };
            After::PerPosition(
                holdout_errors(&procedure, &site, &averages, &opts)
                    .map_err(|e| e.in_file(&ds.manifest_path))?,
            )
        }
        _ => After::None,
    };
    let drift = match (&a.imu, &after) {
        (Some(name), After::Errors(..)) => {
            let (_, noise, notes) = strapcal::allan::report::noise_model_named(name)?;
            for n in notes {
                crate::cli::output::warn_line(&format!("strapcal: note: {n}"));
            }
            Some(
                drift_since_calibration(&noise, &procedure, &averages)
                    .map_err(|e| e.in_file(&ds.manifest_path))?,
            )
        }
        _ => None,
    };
    let report = sweep_with_drift(
        &procedure,
        &site,
        &averages,
        estimator,
        after,
        drift.as_ref(),
    )
    .map_err(|e| e.in_file(&ds.manifest_path))?;
    if let Some(p) = &a.plot {
        let name = if ds.manifest.site.name.is_empty() {
            format!(
                "{}°",
                strapcal::io::number_format::fixed(site.latitude_rad.to_degrees(), 4)
            )
        } else {
            ds.manifest.site.name.clone()
        };
        let title = format!(
            "Latitude error vs heading — {name}, IMU {} ({estimator})",
            ds.manifest.imu
        );
        strapcal::plot::sweep::plot(&report, p, &title, a.force)?;
    }
    let mut doc = SweepDoc::new(&ds, cal.as_ref().zip(a.calibration.as_deref()), report);
    doc.warnings.extend(identity);
    crate::cli::output::emit(&doc, a.json, crate::cli::output::KeyOrder::Declared, |d| {
        text(d, a.plot.as_ref())
    })
}

fn harmonic_line(name: &str, h: &Option<Harmonic>) -> String {
    let Some(h) = h else {
        return format!("{name:<8} (too few positions for a first harmonic)");
    };
    let parts = |total: f64, noise: f64, cal: f64, drift: Option<f64>, unit: &str, d: usize| {
        format!(
            "{}{unit} (noise {}{unit}, calibration {}{unit}{})",
            fixed(total, d),
            fixed(noise, d),
            fixed(cal, d),
            drift.map_or(String::new(), |v| format!(", drift {}{unit}", fixed(v, d)))
        )
    };
    let (ms, as_, ps) = match &h.sigma_parts {
        Some(p) => (
            parts(
                h.mean_sigma_arcmin,
                p.mean_noise_arcmin,
                p.mean_calibration_arcmin,
                p.mean_drift_arcmin,
                "′",
                3,
            ),
            parts(
                h.amplitude_sigma_arcmin,
                p.amplitude_noise_arcmin,
                p.amplitude_calibration_arcmin,
                p.amplitude_drift_arcmin,
                "′",
                3,
            ),
            parts(
                h.phase_sigma_deg,
                p.phase_noise_deg,
                p.phase_calibration_deg,
                p.phase_drift_deg,
                "°",
                1,
            ),
        ),
        None => (
            format!("{}′", fixed(h.mean_sigma_arcmin, 3)),
            format!("{}′", fixed(h.amplitude_sigma_arcmin, 3)),
            format!("{}°", fixed(h.phase_sigma_deg, 1)),
        ),
    };
    let i = &h.implied;
    let implied = match i.basis {
        ImpliedBasis::FirstOrderModel => format!(
            "|b_a,horizontal| ≈ {} ± {} mg (first-order model with the calibration's scale and cross-axis terms; bias-only Aγ {} mg; the calibration predicts amplitude {}′), vertical gyro bias {} deg/h",
            fixed(i.horizontal_accel_bias_mg, 4),
            fixed(i.horizontal_accel_bias_sigma_mg, 4),
            fixed(i.bias_only_horizontal_accel_bias_mg, 4),
            i.calibration_predicted_amplitude_arcmin.map_or("—".into(), |v| fixed(v, 3)),
            fixed(i.vertical_gyro_bias_equivalent_deg_h, 5)
        ),
        ImpliedBasis::BiasOnlyApproximation => format!(
            "|b_a,horizontal| ≈ {} ± {} mg, vertical-gyro-bias equivalent of the mean {} deg/h (bias-only approximation)",
            fixed(i.horizontal_accel_bias_mg, 4),
            fixed(i.horizontal_accel_bias_sigma_mg, 4),
            fixed(i.vertical_gyro_bias_equivalent_deg_h, 5)
        ),
    };
    format!(
        "{name:<8} mean {}′ ± {ms}, amplitude {}′ ± {as_} at heading {}° ± {ps}, residual RMS {}′ → {implied}",
        fixed(h.mean_arcmin, 3),
        fixed(h.amplitude_arcmin, 3),
        fixed(h.phase_deg, 1),
        fixed(h.residual_rms_arcmin, 3),
    )
}

/// The text of `strapcal sweep`: what the after curve is, one row per
/// position, the first harmonics and the RMS errors.
fn text(doc: &SweepDoc, plot: Option<&PathBuf>) -> String {
    use std::fmt::Write;
    let r = &doc.report;
    let imu = &doc.imu;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "sweep       {} positions, IMU {imu}, estimator {}, site latitude {}°, g = {} m/s²",
        r.positions.len(),
        r.estimator,
        fixed(r.site_latitude_deg, 6),
        fixed(r.gravity_m_s2, 5)
    );
    match (r.after, &doc.calibration) {
        (AfterKind::OutOfSample, Some(c)) => {
            let _ = writeln!(s, "after       calibration from another session (procedure {}, dataset {}): out-of-sample", c.procedure, c.dataset_fingerprint);
        }
        (AfterKind::InSample, _) => {
            let _ = writeln!(
                s,
                "after       calibration fitted on THIS session: in-sample (optimistic)"
            );
        }
        (AfterKind::Holdout, _) => {
            let _ = writeln!(s, "after       leave-one-position-out calibrations on this session (out-of-sample per position)");
        }
        _ => {}
    }
    match r.after_sigma {
        AfterSigma::NoiseAndCalibration => {
            let _ = writeln!(s, "after σ     noise and the calibration's covariance (first order, correlated between positions)");
        }
        AfterSigma::NoiseOnlyNoCovariance => {
            let _ = writeln!(s, "after σ     NOISE ONLY: the calibration file carries no covariance (written before it was added); recalibrate to include the calibration's uncertainty");
        }
        AfterSigma::NoiseOnlyHoldout => {
            let _ = writeln!(
                s,
                "after σ     noise only: the leave-one-out calibrations' uncertainty is not propagated"
            );
        }
        AfterSigma::NoiseOnlyModelUndefined => {
            let _ = writeln!(s, "after σ     noise only: the first-order latitude model is undefined at some position (a pole or implausible outputs), so the calibration's uncertainty is not propagated");
        }
        AfterSigma::None => {}
    }
    if let Some(d) = &r.bias_drift {
        let _ = writeln!(
            s,
            "drift       the biases' change since the calibration session in the after σ: gyro {} °/h, accel {} mg per axis (1σ, from the noise model; {})",
            fixed(d.gyro_bias_sigma_rad_s / strapcal::geo::units::RAD_S_PER_DEG_H, 4),
            fixed(d.accel_bias_sigma_m_s2 / (1e-3 * strapcal::geo::units::STANDARD_GRAVITY_M_S2), 4),
            d.basis.describe()
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<12} {:>9} {:>14} {:>11} {:>9} {:>14} {:>11} {:>9} {:>9} {:>9}",
        "position",
        "heading°",
        "latitude°",
        "error′",
        "1σ′",
        "after°",
        "after′",
        "after 1σ′",
        "noise′",
        "calib.′"
    );
    for p in &r.positions {
        let _ = writeln!(
            s,
            "{:<12} {:>9} {:>14} {:>11} {:>9} {:>14} {:>11} {:>9} {:>9} {:>9}",
            p.label,
            fixed(p.heading_deg, 1),
            fixed(p.latitude_deg, 6),
            fixed(p.error_arcmin, 3),
            p.sigma_arcmin.map_or("—".into(), |v| fixed(v, 3)),
            p.latitude_after_deg.map_or("—".into(), |v| fixed(v, 6)),
            p.error_after_arcmin.map_or("—".into(), |v| fixed(v, 3)),
            p.sigma_after_arcmin.map_or("—".into(), |v| fixed(v, 3)),
            p.sigma_after_noise_arcmin
                .map_or("—".into(), |v| fixed(v, 3)),
            p.sigma_after_calibration_arcmin
                .map_or("—".into(), |v| fixed(v, 3)),
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "{}", harmonic_line("before", &r.harmonic_before));
    if r.after != AfterKind::None {
        let _ = writeln!(s, "{}", harmonic_line("after", &r.harmonic_after));
    }
    let _ = writeln!(
        s,
        "RMS error   before {}′{}; noise-limited σ (RMS of the points) {}",
        fixed(r.rms_before_arcmin, 3),
        r.rms_after_arcmin
            .map_or(String::new(), |v| format!(", after {}′", fixed(v, 3))),
        r.noise_sigma_rms_arcmin
            .map_or("— (no standard errors)".into(), |v| format!(
                "{}′",
                fixed(v, 3)
            ))
    );
    if let Some(c) = r.calibration_sigma_rms_arcmin {
        let _ = writeln!(
            s,
            "calibration σ after (RMS of the points) {}′",
            fixed(c, 3)
        );
    }
    if let Some(p) = plot {
        let _ = writeln!(s, "wrote {}", p.display());
    }
    s
}
