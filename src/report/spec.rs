//! A specification of limits and its evaluation against a calibration
//! (section 8 of the report): limits on |bias|, |scale error| and
//! |misalignment| per triad, on the noise terms identified by the Allan
//! analyses (`--allan`), and on the RMS latitude error after
//! calibration, each line PASS / FAIL with its margin (limit − |value|),
//! and an overall verdict. Format (TOML, every key optional; display
//! units in the key names) in `docs/report.md`:
//!
//! ```toml
//! [gyro]
//! bias_deg_h = 0.01
//! scale_ppm = 100
//! misalignment_arcsec = 30
//! arw_deg_rt_h = 0.005
//! bias_instability_deg_h = 0.01
//! [accel]
//! bias_mg = 0.5
//! scale_ppm = 200
//! misalignment_arcsec = 30
//! vrw_m_s_rt_h = 0.01
//! bias_instability_mg = 0.05
//! [latitude]
//! rms_error_after_arcmin = 2.0
//! ```
//!
//! Stability limits (`bias_stability_deg_h` under `[gyro]`,
//! `bias_stability_mg` under `[accel]`, `scale_stability_ppm` and
//! `misalignment_stability_arcsec` under either) bound the change of a
//! parameter between two consecutive calibrations of one unit; the report
//! does not use them, `strapcal history --spec` flags a change beyond them.
//!
//! A misalignment is a cross-axis term of the `full` model read as a small
//! angle (a term ε couples ε rad of the other axis). A parameter the
//! procedure could not determine is `NOT DETERMINED`, never PASS.

use crate::calibrate::file::CalibrationFile;
use crate::error::{Error, Location, Result};
use crate::geo::units::{RAD_PER_ARCSEC, RAD_S_PER_DEG_H, STANDARD_GRAVITY_M_S2};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Limits of one triad (display units; absent = not specified).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TriadLimits {
    /// |gyro bias|, deg/h.
    pub bias_deg_h: Option<f64>,
    /// |accelerometer bias|, mg.
    pub bias_mg: Option<f64>,
    /// |scale-factor error|, ppm.
    pub scale_ppm: Option<f64>,
    /// |misalignment| (each cross-axis term), arcsec.
    pub misalignment_arcsec: Option<f64>,
    /// Gyro angle random walk (Allan white-noise term), deg/√h.
    pub arw_deg_rt_h: Option<f64>,
    /// Accelerometer velocity random walk, m/s/√h.
    pub vrw_m_s_rt_h: Option<f64>,
    /// Gyro bias instability B, deg/h.
    pub bias_instability_deg_h: Option<f64>,
    /// Accelerometer bias instability B, mg.
    pub bias_instability_mg: Option<f64>,
    /// Stability of the gyro bias: the largest change between two
    /// consecutive calibrations of a unit before a recalibration or a
    /// repair is due (`strapcal history --spec`), deg/h.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias_stability_deg_h: Option<f64>,
    /// Stability of the accelerometer bias (as `bias_stability_deg_h`), mg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias_stability_mg: Option<f64>,
    /// Stability of the scale-factor errors, ppm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_stability_ppm: Option<f64>,
    /// Stability of each misalignment (cross-axis term), arcsec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub misalignment_stability_arcsec: Option<f64>,
}

/// Limits on the latitude result.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LatitudeLimits {
    /// RMS latitude error over the sweep after calibration, arc-minutes.
    pub rms_error_after_arcmin: Option<f64>,
}

/// A specification.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Gyro triad.
    #[serde(default)]
    pub gyro: TriadLimits,
    /// Accelerometer triad.
    #[serde(default)]
    pub accel: TriadLimits,
    /// Latitude.
    #[serde(default)]
    pub latitude: LatitudeLimits,
}

impl Spec {
    /// Parse a specification; `origin` names the file in errors.
    ///
    /// # Errors
    /// TOML syntax, an unknown key, a non-positive or non-finite limit,
    /// `bias_mg` under `[gyro]` or `bias_deg_h` under `[accel]`.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Spec> {
        // Semantic errors get their line and column from the parser's spans.
        Spec::checked(text, origin).map_err(|e| crate::io::toml::locate(e, text, origin))
    }

    fn checked(text: &str, origin: &Path) -> Result<Spec> {
        let spec: Spec = crate::io::toml::parse(text, origin)?;
        let check = |field: &str, v: Option<f64>| -> Result<()> {
            match v {
                Some(x) if !(x.is_finite() && x > 0.0) => Err(Error::input(
                    Location::file(origin).with_field(field),
                    format!("a limit must be a positive number, got {x}"),
                )),
                _ => Ok(()),
            }
        };
        check("gyro.bias_deg_h", spec.gyro.bias_deg_h)?;
        check("gyro.scale_ppm", spec.gyro.scale_ppm)?;
        check("gyro.misalignment_arcsec", spec.gyro.misalignment_arcsec)?;
        check("accel.bias_mg", spec.accel.bias_mg)?;
        check("accel.scale_ppm", spec.accel.scale_ppm)?;
        check("accel.misalignment_arcsec", spec.accel.misalignment_arcsec)?;
        check("gyro.arw_deg_rt_h", spec.gyro.arw_deg_rt_h)?;
        check(
            "gyro.bias_instability_deg_h",
            spec.gyro.bias_instability_deg_h,
        )?;
        check("accel.vrw_m_s_rt_h", spec.accel.vrw_m_s_rt_h)?;
        check("accel.bias_instability_mg", spec.accel.bias_instability_mg)?;
        for (triad, t) in [("gyro", &spec.gyro), ("accel", &spec.accel)] {
            check(
                &format!("{triad}.bias_stability_deg_h"),
                t.bias_stability_deg_h,
            )?;
            check(&format!("{triad}.bias_stability_mg"), t.bias_stability_mg)?;
            check(
                &format!("{triad}.scale_stability_ppm"),
                t.scale_stability_ppm,
            )?;
            check(
                &format!("{triad}.misalignment_stability_arcsec"),
                t.misalignment_stability_arcsec,
            )?;
        }
        for (triad, field, hint) in [
            (
                "gyro",
                spec.gyro.vrw_m_s_rt_h.map(|_| "vrw_m_s_rt_h"),
                "a gyro noise limit is arw_deg_rt_h",
            ),
            (
                "gyro",
                spec.gyro.bias_instability_mg.map(|_| "bias_instability_mg"),
                "a gyro bias-instability limit is bias_instability_deg_h",
            ),
            (
                "gyro",
                spec.gyro.bias_stability_mg.map(|_| "bias_stability_mg"),
                "a gyro bias-stability limit is bias_stability_deg_h",
            ),
            (
                "accel",
                spec.accel
                    .bias_stability_deg_h
                    .map(|_| "bias_stability_deg_h"),
                "an accelerometer bias-stability limit is bias_stability_mg",
            ),
            (
                "accel",
                spec.accel.arw_deg_rt_h.map(|_| "arw_deg_rt_h"),
                "an accelerometer noise limit is vrw_m_s_rt_h",
            ),
            (
                "accel",
                spec.accel
                    .bias_instability_deg_h
                    .map(|_| "bias_instability_deg_h"),
                "an accelerometer bias-instability limit is bias_instability_mg",
            ),
        ] {
            if let Some(f) = field {
                return Err(Error::input(
                    Location::file(origin).with_field(format!("{triad}.{f}")),
                    hint,
                ));
            }
        }
        check(
            "latitude.rms_error_after_arcmin",
            spec.latitude.rms_error_after_arcmin,
        )?;
        if spec.gyro.bias_mg.is_some() {
            return Err(Error::input(
                Location::file(origin).with_field("gyro.bias_mg"),
                "a gyro bias limit is bias_deg_h",
            ));
        }
        if spec.accel.bias_deg_h.is_some() {
            return Err(Error::input(
                Location::file(origin).with_field("accel.bias_deg_h"),
                "an accelerometer bias limit is bias_mg",
            ));
        }
        Ok(spec)
    }

    /// Read and parse a specification file.
    ///
    /// # Errors
    /// I/O, or as [`Spec::from_toml_str`].
    pub fn from_path(path: &Path) -> Result<Spec> {
        let text = crate::io::open::read_text(path)?;
        Spec::from_toml_str(&text, path)
    }
}

/// One evaluated limit.
#[derive(Debug, Clone, Serialize)]
pub struct SpecLine {
    /// What is limited (`gyro bias`, …).
    pub quantity: String,
    /// Parameter name (`gyro.bias.x`) or `latitude.rms_error_after`.
    pub parameter: String,
    /// Unit of `value`, `limit`, `margin`.
    pub unit: String,
    /// |value|, when determined.
    pub abs_value: Option<f64>,
    /// The limit.
    pub limit: f64,
    /// limit − |value| (positive: inside the limit).
    pub margin: Option<f64>,
    /// `PASS`, `FAIL` or `NOT DETERMINED`.
    pub verdict: String,
}

/// The evaluation of a specification.
#[derive(Debug, Clone, Serialize)]
pub struct SpecReport {
    /// The limits.
    pub spec: Spec,
    /// One line per limited quantity and axis.
    pub lines: Vec<SpecLine>,
    /// `PASS` (every line passes), `FAIL` (some line fails) or
    /// `INCOMPLETE` (none fails, some could not be determined).
    pub verdict: String,
}

fn line(quantity: &str, parameter: &str, unit: &str, value: Option<f64>, limit: f64) -> SpecLine {
    let value = value.filter(|v| v.is_finite()).map(f64::abs);
    let margin = value.map(|v| limit - v);
    let verdict = match margin {
        Some(m) if m >= 0.0 => "PASS",
        Some(_) => "FAIL",
        None => "NOT DETERMINED",
    };
    SpecLine {
        quantity: quantity.into(),
        parameter: parameter.into(),
        unit: unit.into(),
        abs_value: value,
        limit,
        margin,
        verdict: verdict.into(),
    }
}

/// Evaluate `spec` against a calibration file (SI values), the noise
/// analyses and the RMS latitude error after calibration: the calibration's
/// lines, the noise terms' lines, the latitude line, and the overall verdict
/// (FAIL if any line fails, INCOMPLETE if any is not determined).
pub fn evaluate(
    spec: &Spec,
    cal: Option<&CalibrationFile>,
    rms_after_arcmin: Option<f64>,
    noise: &[crate::report::NoiseSection],
) -> SpecReport {
    let mut lines = calibration_lines(spec, cal);
    lines.extend(noise_lines(spec, noise));
    if let Some(l) = spec.latitude.rms_error_after_arcmin {
        lines.push(line(
            "RMS latitude error after calibration",
            "latitude.rms_error_after",
            "arcmin",
            rms_after_arcmin,
            l,
        ));
    }
    let verdict = if lines.iter().any(|l| l.verdict == "FAIL") {
        "FAIL"
    } else if lines.iter().any(|l| l.verdict != "PASS") {
        "INCOMPLETE"
    } else {
        "PASS"
    };
    SpecReport {
        spec: *spec,
        lines,
        verdict: verdict.into(),
    }
}

/// The calibration's lines: per triad, the bias, scale-error and
/// misalignment limits against each axis's determined parameter (NOT
/// DETERMINED when the procedure did not determine it).
fn calibration_lines(spec: &Spec, cal: Option<&CalibrationFile>) -> Vec<SpecLine> {
    let mut lines = Vec::new();
    const AX: [&str; 3] = ["x", "y", "z"];
    let value = |name: &str, k: f64| -> Option<f64> {
        cal.and_then(|c| c.parameters.iter().find(|p| p.name == name))
            .filter(|p| p.observable && p.determined)
            .map(|p| p.value * k)
    };
    for (triad, limits, bias, bias_unit, bias_k) in [
        (
            "gyro",
            &spec.gyro,
            spec.gyro.bias_deg_h,
            "deg/h",
            1.0 / RAD_S_PER_DEG_H,
        ),
        (
            "accel",
            &spec.accel,
            spec.accel.bias_mg,
            "mg",
            1.0 / (STANDARD_GRAVITY_M_S2 * 1e-3),
        ),
    ] {
        if let Some(l) = bias {
            for a in AX {
                let n = format!("{triad}.bias.{a}");
                lines.push(line(
                    &format!("{triad} bias"),
                    &n,
                    bias_unit,
                    value(&n, bias_k),
                    l,
                ));
            }
        }
        if let Some(l) = limits.scale_ppm {
            for a in AX {
                let n = format!("{triad}.scale.{a}");
                lines.push(line(
                    &format!("{triad} scale error"),
                    &n,
                    "ppm",
                    value(&n, 1e6),
                    l,
                ));
            }
        }
        if let Some(l) = limits.misalignment_arcsec {
            for i in AX {
                for j in AX {
                    if i == j {
                        continue;
                    }
                    let n = format!("{triad}.cross.{i}{j}");
                    lines.push(line(
                        &format!("{triad} misalignment"),
                        &n,
                        "arcsec",
                        value(&n, 1.0 / RAD_PER_ARCSEC),
                        l,
                    ));
                }
            }
        }
    }
    lines
}

/// The noise terms' lines: one per analysed axis of each `--allan` input
/// (NOT DETERMINED when the term was not identified or nothing was
/// analysed).
fn noise_lines(spec: &Spec, noise: &[crate::report::NoiseSection]) -> Vec<SpecLine> {
    let mut lines = Vec::new();
    let deg_h = 1.0 / RAD_S_PER_DEG_H;
    let noise_limits = [
        (
            "gyro",
            "white_noise",
            "angle random walk",
            "deg/rt-h",
            spec.gyro.arw_deg_rt_h,
            deg_h / 60.0,
        ),
        (
            "gyro",
            "bias_instability",
            "bias instability",
            "deg/h",
            spec.gyro.bias_instability_deg_h,
            deg_h,
        ),
        (
            "accel",
            "white_noise",
            "velocity random walk",
            "m/s/rt-h",
            spec.accel.vrw_m_s_rt_h,
            60.0,
        ),
        (
            "accel",
            "bias_instability",
            "bias instability",
            "mg",
            spec.accel.bias_instability_mg,
            1.0 / (STANDARD_GRAVITY_M_S2 * 1e-3),
        ),
    ];
    for (triad, key, what, unit, limit, k) in noise_limits {
        let Some(l) = limit else { continue };
        let sensor = if triad == "gyro" {
            crate::allan::Sensor::Gyro
        } else {
            crate::allan::Sensor::Accel
        };
        let mut any = false;
        for n in noise {
            let file = n
                .path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            for ax in n.allan.axes.iter().filter(|a| a.sensor == sensor) {
                any = true;
                let v = ax
                    .terms
                    .get(key)
                    .filter(|t| t.identified)
                    .and_then(|t| t.value_si)
                    .map(|v| v * k);
                let param = if noise.len() > 1 {
                    format!("{}.{key} ({file})", ax.name)
                } else {
                    format!("{}.{key}", ax.name)
                };
                lines.push(line(&format!("{triad} {what}"), &param, unit, v, l));
            }
        }
        if !any {
            lines.push(line(
                &format!("{triad} {what}"),
                &format!("{triad}.{key}"),
                unit,
                None,
                l,
            ));
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margins_and_verdicts() {
        // 1.5 against a limit of 2: margin 0.5, PASS; 3 against 2: FAIL.
        let l = line("q", "p", "u", Some(-1.5), 2.0);
        assert_eq!(l.verdict, "PASS");
        assert_eq!(l.margin, Some(0.5));
        assert_eq!(line("q", "p", "u", Some(3.0), 2.0).verdict, "FAIL");
        assert_eq!(line("q", "p", "u", None, 2.0).verdict, "NOT DETERMINED");
    }

    #[test]
    fn parse_rejects_unknown_and_negative() {
        let p = Path::new("spec.toml");
        assert!(Spec::from_toml_str("[gyro]\nbias_deg_h = 0.1\n", p).is_ok());
        let e = Spec::from_toml_str("[gyro]\nbias = 0.1\n", p).unwrap_err();
        assert!(e.to_string().contains("spec.toml:2"), "{e}");
        assert!(Spec::from_toml_str("[accel]\nbias_mg = -1\n", p).is_err());
    }

    #[test]
    fn latitude_line_without_sweep_is_not_determined() {
        let s = Spec {
            latitude: LatitudeLimits {
                rms_error_after_arcmin: Some(2.0),
            },
            ..Spec::default()
        };
        let r = evaluate(&s, None, None, &[]);
        assert_eq!(r.verdict, "INCOMPLETE");
        assert_eq!(evaluate(&s, None, Some(1.5), &[]).verdict, "PASS");
    }
}
