//! `strapcal calibrate --fixture free` (and `auto` when it picks free):
//! fit the free fixture of [`strapcal::calibrate::free::fixture`] to one
//! session, write the calibration file (`fixture: "free"`), print the
//! parameters, the model-free checks (|f_calibrated| − g per position, the
//! gravity direction after each motion, the turns' angles), the holdout
//! and the misfit check; `--json` prints [`FreeCalibrateDoc`] (SI, see
//! `docs/calibration.md`).

use super::calibrate::{fmt_sig, fmt_sigma, misfit_table, supported_for, Args};
use crate::cli::output::{fmt_num, LazyBar};
use strapcal::calibrate::file::CalibrationFile;
use strapcal::calibrate::free::fixture::{
    calibrate_free, input_from_dataset, misfit, read_motions, sensor_param_kinds_with,
    FreeCalibration, FreeOptions,
};
use strapcal::dataset::Dataset;
use strapcal::error::{Error, Location, Result};
use strapcal::geo::earth::EARTH_RATE_RAD_S;
use strapcal::geo::units::DisplayUnits;
use strapcal::io::atomic::write_atomic;
use strapcal::io::json::to_json;
use strapcal::latitude::estimate::Grade;
use strapcal::report::documents::{
    FixtureChoice, FreeCalibrateDoc, FreeHoldoutDoc, FreeMotionDoc, FreePositionDoc, FreeStageDoc,
    FreeTurnDoc,
};

/// Run the free fixture on `ds` (already loaded and checked; `warnings`
/// are its dataset warnings), `choice` set when `--fixture auto` chose it.
pub(crate) fn run(
    a: &Args,
    ds: &Dataset,
    mut warnings: Vec<String>,
    choice: Option<FixtureChoice>,
    quiet: bool,
) -> Result<()> {
    let grade = crate::cli::output::declared_grade(ds, a.checks.grade);
    let latitude_rad = a
        .latitude_deg
        .map(f64::to_radians)
        .or(ds.reference_latitude_rad);
    // Navigation and tactical gyros see the Earth rate: remove its
    // vertical part from the static means when the latitude is known.
    let earth_vertical_rad_s = match (grade, latitude_rad) {
        (Some(Grade::Navigation | Grade::Tactical), Some(lat)) => {
            Some(EARTH_RATE_RAD_S * lat.sin())
        }
        _ => None,
    };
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
    let supported = supported_for(a, ds)?;
    let mf = misfit(&cal, &input, &supported);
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
        eprintln!("warning: {}", strapcal::error::one_line(w));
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
    if let Some(out) = &a.out {
        write_atomic(out, json.as_bytes(), "out")?;
    }
    if a.json {
        let doc = document(file, &cal, mf, choice, warnings);
        print!("{}", to_json(&doc)?);
    } else {
        if let Some(c) = &choice {
            println!("fixture       {} (auto: {})", c.chosen, c.reason);
        }
        print!("{}", text(&cal, ds, &file, units(&cal, grade, a.units)));
        print!("{}", misfit_table(&mf));
        if let Some(out) = &a.out {
            println!("\nwrote {}", out.display());
        }
    }
    Ok(())
}

fn rms(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

fn units(
    cal: &FreeCalibration,
    grade: Option<Grade>,
    units: crate::cli::args::UnitsArg,
) -> DisplayUnits {
    use strapcal::calibrate::model::ParamKind as P;
    let (mut rate, mut ratio) = (0.0f64, 0.0f64);
    for (k, (_, v)) in sensor_param_kinds_with(
        cal.gyro_bias.is_some(),
        cal.gyro_bias
            .as_ref()
            .is_some_and(|b| b.g_sensitivity.is_some()),
    )
    .iter()
    .zip(&cal.values)
    {
        match k {
            P::GyroBias(_) => rate = rate.max(v.abs()),
            P::GyroScale(_) | P::AccelScale(_) | P::GyroCross(..) | P::AccelCross(..) => {
                ratio = ratio.max(v.abs())
            }
            _ => {}
        }
    }
    units.resolve(grade, rate, ratio)
}

fn held_out(cal: &FreeCalibration, i: usize) -> bool {
    cal.holdout.is_some() && i % 2 == 1
}

fn document(
    file: CalibrationFile,
    cal: &FreeCalibration,
    misfit: strapcal::calibrate::misfit::Misfit,
    choice: Option<FixtureChoice>,
    warnings: Vec<String>,
) -> FreeCalibrateDoc {
    let g = cal.accel.gravity_m_s2;
    let data = cal.gyro_data.as_ref();
    let positions = cal
        .labels
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let d = data.map_or_else(nalgebra::Vector3::zeros, |d| d.directions[i]);
            FreePositionDoc {
                label: l.clone(),
                norm_residual_m_s2: norm_residual(cal, i, g),
                up_direction: [d.x, d.y, d.z],
                held_out: held_out(cal, i),
            }
        })
        .collect();
    let motions = motion_rows(cal)
        .into_iter()
        .map(|(from, to, e, h)| FreeMotionDoc {
            from,
            to,
            direction_error_deg: e.to_degrees(),
            held_out: h,
        })
        .collect();
    let turns = cal
        .turn_angles_rad
        .iter()
        .map(|(l, a)| FreeTurnDoc {
            label: l.clone(),
            angle_deg: a.to_degrees(),
        })
        .collect();
    let acc = &cal.accel;
    let accel_fit = FreeStageDoc {
        n_residuals: acc.residuals_m_s2.len(),
        n_fitted: acc.fitted.iter().filter(|&&f| f).count(),
        chi2: acc.chi2,
        dof: acc.dof,
        rank: acc.rank,
        condition: acc.condition,
        noise_floor: acc.noise_floor_m_s2,
        rms: acc.rms_m_s2,
        rms_unit: "m/s2",
    };
    let gyro_fit = cal.gyro.as_ref().map(|gf| FreeStageDoc {
        n_residuals: data.map_or(0, |d| 2 * d.motions.len() + 3 * d.turns.len()),
        n_fitted: gf.fitted.iter().filter(|&&f| f).count(),
        chi2: gf.chi2,
        dof: gf.dof,
        rank: gf.rank,
        condition: gf.condition,
        noise_floor: gf.motion_floor_rad,
        rms: rms(&gf.motion_errors_rad).unwrap_or(0.0).to_degrees(),
        rms_unit: "deg",
    });
    let holdout = cal.holdout.as_ref().map(|h| FreeHoldoutDoc {
        train_positions: cal.labels.len() - h.test_positions.len(),
        test_positions: h.test_positions.len(),
        train_norm_rms_m_s2: h.train_norm_rms_m_s2,
        test_norm_rms_m_s2: h.test_norm_rms_m_s2,
        train_motion_rms_deg: h.train_motion_rms_rad.map(f64::to_degrees),
        test_motion_rms_deg: h.test_motion_rms_rad.map(f64::to_degrees),
    });
    FreeCalibrateDoc {
        format: "strapcal-calibrate",
        format_version: 1,
        fixture: "free",
        calibration: file,
        positions,
        motions,
        turns,
        accel_fit,
        gyro_fit,
        holdout,
        misfit,
        fixture_choice: choice,
        warnings,
    }
}

/// `|f_cal| − g` at position `i` under the fitted accelerometer (held-out
/// positions included).
fn norm_residual(cal: &FreeCalibration, i: usize, g: f64) -> f64 {
    match (&cal.gyro_data, cal.holdout.as_ref()) {
        (_, Some(h)) if i % 2 == 1 => h.test_norm_residuals_m_s2[i / 2],
        (_, Some(_)) => cal.accel.residuals_m_s2[i / 2],
        _ => cal.accel.residuals_m_s2.get(i).copied().unwrap_or(g * 0.0),
    }
}

/// (from, to, direction error rad, held out) for every motion, in
/// recording order.
fn motion_rows(cal: &FreeCalibration) -> Vec<(String, String, f64, bool)> {
    let Some(gf) = &cal.gyro else {
        return Vec::new();
    };
    let mut rows: Vec<(String, String, f64, bool)> = cal
        .motion_labels
        .iter()
        .zip(&gf.motion_errors_rad)
        .map(|(l, e)| (l.0.clone(), l.1.clone(), *e, false))
        .collect();
    if let Some(h) = &cal.holdout {
        rows.extend(
            h.test_motions
                .iter()
                .zip(&h.test_motion_errors_rad)
                .map(|(l, e)| (l.0.clone(), l.1.clone(), *e, true)),
        );
        let pos = |label: &str| cal.labels.iter().position(|l| l == label).unwrap_or(0);
        rows.sort_by_key(|r| pos(&r.0));
    }
    rows
}

/// The text report.
fn text(
    cal: &FreeCalibration,
    ds: &Dataset,
    file: &CalibrationFile,
    units: DisplayUnits,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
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
        fmt_num(acc.gravity_m_s2, 6),
        ds.fingerprint
    );
    let _ = writeln!(
        s,
        "accel fit     {} positions, {} parameters ({} weighting), χ² = {} for {} dof, floor {} mm/s², rank {}, condition {}{}",
        acc.residuals_m_s2.len(),
        acc.fitted.iter().filter(|&&f| f).count(),
        acc.weighting.name(),
        fmt_num(acc.chi2, 2),
        acc.dof,
        fmt_num(acc.noise_floor_m_s2 * 1e3, 4),
        acc.rank,
        acc.condition.map_or("—".into(), |c| fmt_num(c, 1)),
        if acc.sigma_from_sems_only {
            "; dof 0: σ from the SEMs alone"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "              |f_calibrated| − g: RMS {} mm/s², largest {} mm/s²",
        fmt_num(acc.rms_m_s2 * 1e3, 4),
        fmt_num(
            acc.residuals_m_s2
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                * 1e3,
            4
        )
    );
    match (&cal.gyro, &cal.gyro_bias) {
        (Some(gf), _) => {
            let _ = writeln!(
                s,
                "gyro fit      {} residuals, 9 parameters, χ² = {} for {} dof, motion floor {} arcsec, rank {}, condition {}",
                cal.gyro_data
                    .as_ref()
                    .map_or(0, |d| 2 * d.motions.len() + 3 * d.turns.len()),
                fmt_num(gf.chi2, 2),
                gf.dof,
                fmt_num(gf.motion_floor_rad.to_degrees() * 3600.0, 1),
                gf.rank,
                gf.condition.map_or("—".into(), |c| fmt_num(c, 1))
            );
            if let Some(r) = rms(&gf.motion_errors_rad) {
                let _ = writeln!(
                    s,
                    "              gravity direction after each motion (calibrated gyro vs accelerometer): RMS {}°, largest {}°",
                    fmt_num(r.to_degrees(), 4),
                    fmt_num(
                        gf.motion_errors_rad.iter().fold(0.0f64, |m, v| m.max(*v)).to_degrees(),
                        4
                    )
                );
            }
            for (l, a) in &cal.turn_angles_rad {
                let _ = writeln!(
                    s,
                    "              turn '{l}': calibrated angle about its axis {}°",
                    fmt_num(a.to_degrees(), 3)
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
    if let Some(h) = &cal.holdout {
        let _ = writeln!(
            s,
            "holdout       fitted on {} even positions{}; held out {} positions: |f_calibrated| − g RMS {} mm/s² (in-sample {}){}",
            cal.labels.len() - h.test_positions.len(),
            h.train_motion_rms_rad
                .map_or(String::new(), |_| " and the motions from them".into()),
            h.test_positions.len(),
            fmt_num(h.test_norm_rms_m_s2 * 1e3, 4),
            fmt_num(h.train_norm_rms_m_s2 * 1e3, 4),
            match (h.test_motion_rms_rad, h.train_motion_rms_rad) {
                (Some(t), Some(r)) => format!(
                    "; {} held-out motions: gravity direction RMS {}° (in-sample {}°)",
                    h.test_motions.len(),
                    fmt_num(t.to_degrees(), 4),
                    fmt_num(r.to_degrees(), 4)
                ),
                _ => String::new(),
            }
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "{:<26} {:>16} {:>14}  unit", "parameter", "value", "1σ");
    for (k, p) in sensor_param_kinds_with(
        cal.gyro_bias.is_some(),
        cal.gyro_bias
            .as_ref()
            .is_some_and(|b| b.g_sensitivity.is_some()),
    )
    .iter()
    .zip(&file.parameters)
    {
        if p.observable {
            let (unit, f) = k.display_in(units);
            let _ = writeln!(
                s,
                "{:<26} {:>16} {:>14}  {}",
                p.name,
                fmt_sig(p.value * f),
                p.sigma.map_or("—".into(), |v| fmt_sigma(v * f)),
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
    let undetermined: Vec<&strapcal::calibrate::file::FileParameter> =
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
    let _ = writeln!(
        s,
        "\nframe         body = the calibrated accelerometer frame (z along the z accelerometer's sensitive axis, y in the plane of the y and z sensitive axes): the accelerometer's lower cross-axis terms are zero by definition"
    );
    s
}
