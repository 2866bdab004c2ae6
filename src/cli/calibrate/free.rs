//! `strapcal calibrate --fixture free` (and `auto` when it picks free):
//! fit the free fixture of [`strapcal::calibrate::free::fixture`] to one
//! session, write the calibration file (`fixture: "free"`), print the
//! parameters, the model-free checks (|f_calibrated| − g per position, the
//! gravity direction after each motion, the turns' angles), the holdout
//! and the misfit check; `--json` prints [`FreeCalibrateDoc`] (units in the field names:
//! SI, angles between directions in degrees; see `docs/calibration.md`).

use super::Args;
use crate::cli::output::{emit, warn_line, KeyOrder, LazyBar};
use std::fmt::Write as _;
use strapcal::calibrate::file::CalibrationFile;
use strapcal::calibrate::free::earth_vertical_rad_s;
use strapcal::calibrate::free::fixture::{
    calibrate_free, input_from_dataset, misfit, read_motions, FreeCalibration, FreeOptions,
};
use strapcal::calibrate::misfit::Supported;
use strapcal::calibrate::model::ParamKind;
use strapcal::dataset::Dataset;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::units::DisplayUnits;
use strapcal::io::atomic::write_atomic;
use strapcal::io::json::to_json;
use strapcal::io::number_format::{self, fixed};
use strapcal::latitude::estimate::Grade;
use strapcal::report::documents::rms;
use strapcal::report::documents::{FixtureChoice, FreeCalibrateDoc};

/// Run the free fixture on `ds` (already loaded and checked; `warnings`
/// are its dataset warnings), `choice` set when `--fixture auto` chose it.
pub(super) fn run(
    a: &Args,
    ds: &Dataset,
    mut warnings: Vec<String>,
    choice: Option<FixtureChoice>,
    supported: &Supported,
    quiet: bool,
) -> Result<()> {
    let grade = crate::cli::output::declared_grade(ds, a.checks.grade);
    let latitude_rad = a
        .latitude_deg
        .map(f64::to_radians)
        .or(ds.reference_latitude_rad);
    let earth_vertical_rad_s = earth_vertical_rad_s(grade, latitude_rad);
    let mut input = input_from_dataset(ds)?;
    let bar = LazyBar::new("reading motions", quiet);
    read_motions(ds, &mut input, &|done, total| bar.report(done, total))?;
    bar.finish();
    let opts = FreeOptions {
        earth_vertical_rad_s,
        holdout: a.holdout,
        latitude_rad,
        g_sensitivity: a.g_sensitivity,
        max_iters: a.max_iters,
        tolerances: strapcal::calibrate::determined::Tolerances::with_spec(
            grade,
            ds.manifest.tolerances.as_ref(),
        ),
        ..FreeOptions::default()
    };
    let cal = calibrate_free(&input, &opts).map_err(|e| e.in_file(&ds.manifest_path))?;
    let mf = misfit(&cal, &input, supported);
    let mut fit_warnings = cal.warnings.clone();
    if let Some(w) = mf.warning() {
        fit_warnings.push(w);
    }
    for w in &fit_warnings {
        if a.checks.strict {
            return Err(Error::input(
                Location::file(&ds.manifest_path),
                format!("{w} (an error in strict mode)"),
            ));
        }
        warn_line(&format!("warning: {}", strapcal::error::one_line(w)));
    }
    warnings.extend(fit_warnings);
    let mut site = ds.site;
    if let Some(lat) = latitude_rad {
        site.latitude_rad = lat;
    }
    let mut file = CalibrationFile::from_free(
        &cal,
        &ds.manifest.imu,
        &ds.procedure.name,
        &ds.fingerprint,
        &site,
        latitude_rad.is_some(),
    );
    file.recording = ds
        .recording
        .as_ref()
        .map(strapcal::calibrate::file::FileRecording::of);
    let json = file.to_json()?;
    if a.record {
        let target = a.db.target()?;
        let key = format!(
            "{} holdout={} max_iters={} strict={}",
            strapcal::records::calibrate_key(
                &file.model.to_string(),
                a.g_sensitivity,
                if latitude_rad.is_some() {
                    "known"
                } else {
                    "none"
                },
                a.latitude_deg,
                "free",
            ),
            a.holdout,
            a.max_iters,
            a.checks.strict
        );
        let doc = FreeCalibrateDoc::new(
            file.clone(),
            &cal,
            mf.clone(),
            choice.clone(),
            warnings.clone(),
        );
        let rec = strapcal::records::calibration_record(
            &file,
            Some(&mf),
            &ds.manifest,
            key,
            crate::cli::output::command_line(),
            to_json(&doc)?,
        );
        let r = strapcal::records::record(&target, &rec)?;
        warn_line(&crate::cli::args::recorded_line(r));
    }
    if let Some(out) = &a.out {
        write_atomic(out, json.as_bytes(), "out", a.force)?;
    }
    let units = units(&cal, grade, a.units);
    let doc = FreeCalibrateDoc::new(file, &cal, mf, choice, warnings);
    emit(&doc, a.json, KeyOrder::Declared, |d| {
        super::text(
            d.fixture_choice.as_ref(),
            &text(&cal, ds, &d.calibration, units),
            Some(&d.misfit),
            a.out.as_ref(),
        )
    })
}

/// The text units: `--units`, `auto` deciding from the grade or the
/// largest gyro bias and scale or cross-axis term
/// ([`ParamKind::display_magnitudes`]).
fn units(
    cal: &FreeCalibration,
    grade: Option<Grade>,
    units: crate::cli::args::UnitsArg,
) -> DisplayUnits {
    let kinds: Vec<(ParamKind, f64)> = cal
        .estimates
        .iter()
        .filter_map(|e| e.kind().map(|k| (k, e.value)))
        .collect();
    let (rate, ratio) = ParamKind::display_magnitudes(kinds.iter().map(|(k, v)| (k, *v)));
    units.resolve(grade, rate, ratio)
}

/// The text report: the session and the accelerometer fit
/// ([`accel_lines`]), the gyro fit ([`gyro_lines`]), the holdout
/// ([`holdout_line`]), the parameters ([`parameter_rows`]) and the frame.
fn text(
    cal: &FreeCalibration,
    ds: &Dataset,
    file: &CalibrationFile,
    units: DisplayUnits,
) -> String {
    let mut s = String::new();
    accel_lines(&mut s, cal, ds);
    gyro_lines(&mut s, cal);
    holdout_line(&mut s, cal);
    let _ = writeln!(s);
    parameter_rows(&mut s, file, units);
    let _ = writeln!(
        s,
        "\nframe         body = the calibrated accelerometer frame (z along the z accelerometer's sensitive axis, y in the plane of the y and z sensitive axes): the accelerometer's lower cross-axis terms are zero by definition"
    );
    s
}

/// The session (positions, motions, turns) and the accelerometer fit with
/// its |f_calibrated| − g.
fn accel_lines(s: &mut String, cal: &FreeCalibration, ds: &Dataset) {
    let acc = &cal.accel;
    let n_motions = cal.gyro_data.as_ref().map_or(0, |d| d.motions.len());
    let n_turns = cal.gyro_data.as_ref().map_or(0, |d| d.turns.len());
    let _ = writeln!(
        s,
        "calibration   fixture free (unknown attitudes; Tedaldi et al. 2014), procedure {}, IMU {}",
        ds.procedure.name, ds.manifest.imu
    );
    let _ = writeln!(
        s,
        "data          {} static positions, {} motions between them, {} known-angle turns; gravity {} m/s², dataset fingerprint {}",
        cal.labels.len(),
        n_motions,
        n_turns,
        fixed(acc.gravity_m_s2, 6),
        ds.fingerprint
    );
    let _ = writeln!(
        s,
        "accel fit     {} positions, {} parameters ({} weighting), χ² = {} for {} dof, floor {} mm/s², rank {}, condition {}{}",
        acc.residuals_m_s2.len(),
        acc.fitted.iter().filter(|&&f| f).count(),
        acc.weighting.name(),
        fixed(acc.chi2, 2),
        acc.dof,
        fixed(acc.noise_floor_m_s2 * 1e3, 4),
        acc.rank,
        acc.condition.map_or("—".into(), |c| fixed(c, 1)),
        if acc.sigma_from_sems_only {
            "; dof 0: σ from the SEMs alone"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "              |f_calibrated| − g: RMS {} mm/s², largest {} mm/s²",
        fixed(acc.rms_m_s2 * 1e3, 4),
        fixed(
            acc.residuals_m_s2
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                * 1e3,
            4
        )
    );
}

/// The gyro fit: its statistics, the gravity direction after each motion
/// and the calibrated turn angles (or why there is no gyro fit).
fn gyro_lines(s: &mut String, cal: &FreeCalibration) {
    match (&cal.gyro, &cal.gyro_bias) {
        (Some(gf), _) => {
            let _ = writeln!(
                s,
                "gyro fit      {} residuals, 9 parameters, χ² = {} for {} dof, motion floor {} arcsec, rank {}, condition {}",
                cal.gyro_data
                    .as_ref()
                    .map_or(0, |d| 2 * d.motions.len() + 3 * d.turns.len()),
                fixed(gf.chi2, 2),
                gf.dof,
                fixed(gf.motion_floor_rad.to_degrees() * 3600.0, 1),
                gf.rank,
                gf.condition.map_or("—".into(), |c| fixed(c, 1))
            );
            if let Some(r) = rms(&gf.motion_errors_rad) {
                let _ = writeln!(
                    s,
                    "              gravity direction after each motion (calibrated gyro vs accelerometer): RMS {}°, largest {}°",
                    fixed(r.to_degrees(), 4),
                    fixed(
                        gf.motion_errors_rad.iter().fold(0.0f64, |m, v| m.max(*v)).to_degrees(),
                        4
                    )
                );
            }
            for (l, a) in &cal.turn_angles_rad {
                let _ = writeln!(
                    s,
                    "              turn '{l}': calibrated angle about its axis {}°",
                    fixed(a.to_degrees(), 3)
                );
            }
        }
        (None, Some(_)) => {
            let _ = writeln!(
                s,
                "gyro fit      bias only: no motions or known-angle turns, so scale and misalignment are not observable"
            );
        }
        _ => {
            let _ = writeln!(
                s,
                "triads        accelerometer only: no gyro term is fitted or written"
            );
        }
    }
}

/// The holdout: the held-out positions' and motions' checks beside the
/// in-sample ones.
fn holdout_line(s: &mut String, cal: &FreeCalibration) {
    if let Some(h) = &cal.holdout {
        let _ = writeln!(
            s,
            "holdout       fitted on {} even positions{}; held out {} positions: |f_calibrated| − g RMS {} mm/s² (in-sample {}){}",
            cal.labels.len() - h.test_positions.len(),
            h.train_motion_rms_rad
                .map_or(String::new(), |_| " and the motions from them".into()),
            h.test_positions.len(),
            fixed(h.test_norm_rms_m_s2 * 1e3, 4),
            fixed(h.train_norm_rms_m_s2 * 1e3, 4),
            match (h.test_motion_rms_rad, h.train_motion_rms_rad) {
                (Some(t), Some(r)) => format!(
                    "; {} held-out motions: gravity direction RMS {}° (in-sample {}°)",
                    h.test_motions.len(),
                    fixed(t.to_degrees(), 4),
                    fixed(r.to_degrees(), 4)
                ),
                _ => String::new(),
            }
        );
    }
}

/// One row per parameter in `units`, then the undetermined terms and why.
fn parameter_rows(s: &mut String, file: &CalibrationFile, units: DisplayUnits) {
    let _ = writeln!(s, "{:<26} {:>16} {:>14}  unit", "parameter", "value", "1σ");
    for (k, p) in file
        .parameters
        .iter()
        .filter_map(|p| p.kind().map(|k| (k, p)))
    {
        if p.observable {
            let (unit, f) = k.display_in(units);
            let _ = writeln!(
                s,
                "{:<26} {:>16} {:>14}  {}",
                p.name,
                number_format::signed(p.value * f),
                p.sigma.map_or("—".into(), |v| number_format::sigma(v * f)),
                unit
            );
        } else if !p.determined {
            let _ = writeln!(
                s,
                "{:<26} {:>31}  (held at 0, not applied)",
                p.name, "NOT DETERMINED"
            );
        } else {
            let _ = writeln!(s, "{:<26} {:>31}  (held at 0)", p.name, "not observable");
        }
    }
    let undetermined: Vec<&strapcal::calibrate::estimate::Estimate> =
        file.undetermined_sensor_terms();
    if !undetermined.is_empty() {
        let _ = writeln!(
            s,
            "\nnot determined by this session (held at 0, not applied):"
        );
        for p in undetermined {
            if let Some(u) = &p.undetermined {
                let _ = writeln!(s, "  - {}: {}", p.name, u.reason);
            }
        }
    }
}
