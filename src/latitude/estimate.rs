//! Latitude of a fixed base from averaged gyro and accelerometer outputs —
//! the source paper's method (§1, eq. 1.4) — with its consistency checks and
//! first-order error model (§4, eq. 4.3).
//!
//! Inputs are body-frame vectors in SI units: the mean gyro output ω (rad/s)
//! and the mean accelerometer output f (specific force, m/s², the up axis
//! reads +γ). The latitude is the complement of the angle between the
//! Earth-rate vector and the vertical, so it does not depend on how the base
//! is tilted or turned (§2) — for error-free sensors.
//!
//! Two estimators:
//! * [`Estimator::Nominal`] — eq. (1.4) with measured specific force,
//!   `φ = asin(ω·f / (Ω g))`, dividing by the *nominal* magnitudes.
//! * [`Estimator::Normalized`] — `φ = asin(ω·f / (|ω||f|))`, the pure angle
//!   between the measured vectors (the form PSINS uses).

use crate::error::{Error, Location, Result};
use crate::geo::earth::{normal_gravity_m_s2, EARTH_RATE_RAD_S, PAPER_GRAVITY_M_S2};
use crate::geo::units::RAD_S_PER_DEG_H;
use crate::io::number_format::{fixed, fixed_signed};
pub use crate::sensor::grade::Grade;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which latitude formula to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// `asin(ω·f / (Ω g))`, eq. (1.4) with nominal magnitudes.
    Nominal,
    /// `asin(ω·f / (|ω||f|))`, the angle between the measured vectors.
    Normalized,
}

impl FromStr for Estimator {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "nominal" => Ok(Estimator::Nominal),
            "normalized" | "normalised" => Ok(Estimator::Normalized),
            o => Err(format!(
                "unknown estimator '{o}': expected nominal or normalized"
            )),
        }
    }
}

impl fmt::Display for Estimator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Estimator::Nominal => "nominal",
            Estimator::Normalized => "normalized",
        })
    }
}

/// The gravity magnitude `g` of the nominal estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gravity {
    /// A fixed value, m/s² (9.81 reproduces the paper).
    Fixed(f64),
    /// Somigliana normal gravity at the *estimated* latitude and the given
    /// height (m), found by fixed-point iteration.
    Normal {
        /// Height above the ellipsoid, m.
        height_m: f64,
    },
}

impl Gravity {
    /// Parse `--gravity`: a number in m/s², or `normal`.
    pub fn parse(text: &str, height_m: f64) -> std::result::Result<Gravity, String> {
        let t = text.trim();
        if t.eq_ignore_ascii_case("normal") {
            return Ok(Gravity::Normal { height_m });
        }
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(Gravity::Fixed(v)),
            _ => Err(format!(
                "'{t}' is not a gravity: expected a positive number in m/s2 (e.g. 9.81) or 'normal'"
            )),
        }
    }
}

/// Options of the estimators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatitudeOptions {
    /// Which formula.
    pub estimator: Estimator,
    /// Gravity for the nominal formula (ignored by `Normalized`).
    pub gravity: Gravity,
    /// Earth rate Ω, rad/s (WGS-84 by default).
    pub earth_rate_rad_s: f64,
}

impl Default for LatitudeOptions {
    /// `nominal` with Somigliana normal gravity at h = 0 and the WGS-84 rate:
    /// the physically right magnitude at any site (9.81 is 3.4′ wrong at 45°
    /// in the nominal form, see the method (`docs/method.md`)).
    fn default() -> Self {
        LatitudeOptions {
            estimator: Estimator::Nominal,
            gravity: Gravity::Normal { height_m: 0.0 },
            earth_rate_rad_s: EARTH_RATE_RAD_S,
        }
    }
}

impl LatitudeOptions {
    /// The paper's choice: nominal estimator, g = 9.81, WGS-84 Ω.
    pub fn paper() -> Self {
        LatitudeOptions {
            estimator: Estimator::Nominal,
            gravity: Gravity::Fixed(PAPER_GRAVITY_M_S2),
            earth_rate_rad_s: EARTH_RATE_RAD_S,
        }
    }
}

/// A latitude estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LatitudeEstimate {
    /// Latitude, rad.
    pub latitude_rad: f64,
    /// Estimator used.
    pub estimator: Estimator,
    /// Gravity magnitude in the denominator, m/s² (nominal), or the measured
    /// |f| (normalized).
    pub gravity_m_s2: f64,
    /// Earth-rate magnitude in the denominator, rad/s (nominal: Ω; normalized: |ω|).
    pub earth_rate_rad_s: f64,
    /// The argument of asin before clamping.
    pub sin_argument: f64,
    /// `true` when |argument| > 1 and it was clamped.
    pub clamped: bool,
    /// Iterations of the normal-gravity fixed point (0 otherwise).
    pub gravity_iterations: u32,
}

/// Estimate the latitude from mean ω (rad/s) and f (m/s²) in the body frame.
///
/// # Formula
/// Nominal (paper eq. 1.4 with f = −g): `φ = asin(ω·f / (Ω g))`;
/// normalized: `φ = asin(ω·f / (|ω||f|))`. With `Gravity::Normal`, g = γ(φ)
/// is iterated to a fixed point (converges in 3–4 steps: dγ/dφ/γ ≈ 5e-3).
///
/// # Errors
/// Non-finite components, or a zero vector (the direction is undefined).
///
/// # Examples
/// ```
/// use nalgebra::Vector3;
/// use strapcal::latitude::estimate::{estimate, LatitudeOptions};
/// use strapcal::geo::units::RAD_S_PER_DEG_H;
/// // The paper's Kyiv averages (deg/h, m/s²), g = 9.81: 50°36'22.6".
/// let w = Vector3::new(9.426, 11.663, -1.055) * RAD_S_PER_DEG_H;
/// let f = Vector3::new(-0.0437, 9.8117, -0.0070);
/// let e = estimate(&w, &f, &LatitudeOptions::paper()).unwrap();
/// assert!((e.latitude_rad.to_degrees() - 50.606285).abs() < 1.0 / 3600.0);
/// ```
pub fn estimate(
    omega_rad_s: &Vector3<f64>,
    f_m_s2: &Vector3<f64>,
    opts: &LatitudeOptions,
) -> Result<LatitudeEstimate> {
    check_vector(omega_rad_s, "gyro")?;
    check_vector(f_m_s2, "accel")?;
    let dot = omega_rad_s.dot(f_m_s2);
    let clamp = |a: f64| -> (f64, bool) {
        if a > 1.0 {
            (1.0, true)
        } else if a < -1.0 {
            (-1.0, true)
        } else {
            (a, false)
        }
    };
    match opts.estimator {
        Estimator::Normalized => {
            let (wn, fn_) = (omega_rad_s.norm(), f_m_s2.norm());
            let arg = dot / (wn * fn_);
            let (a, clamped) = clamp(arg);
            Ok(LatitudeEstimate {
                latitude_rad: a.asin(),
                estimator: Estimator::Normalized,
                gravity_m_s2: fn_,
                earth_rate_rad_s: wn,
                sin_argument: arg,
                clamped,
                gravity_iterations: 0,
            })
        }
        Estimator::Nominal => {
            let omega = opts.earth_rate_rad_s;
            match opts.gravity {
                Gravity::Fixed(g) => {
                    let arg = dot / (omega * g);
                    let (a, clamped) = clamp(arg);
                    Ok(LatitudeEstimate {
                        latitude_rad: a.asin(),
                        estimator: Estimator::Nominal,
                        gravity_m_s2: g,
                        earth_rate_rad_s: omega,
                        sin_argument: arg,
                        clamped,
                        gravity_iterations: 0,
                    })
                }
                Gravity::Normal { height_m } => {
                    let mut g = normal_gravity_m_s2(45f64.to_radians(), height_m);
                    let mut lat = 0.0;
                    let mut arg = 0.0;
                    let mut clamped = false;
                    let mut iterations = 0;
                    for i in 1..=50 {
                        arg = dot / (omega * g);
                        let (a, c) = clamp(arg);
                        clamped = c;
                        let new_lat = a.asin();
                        let new_g = normal_gravity_m_s2(new_lat, height_m);
                        iterations = i;
                        let done = (new_lat - lat).abs() < 1e-14 && (new_g - g).abs() < 1e-13;
                        lat = new_lat;
                        g = new_g;
                        if done {
                            break;
                        }
                    }
                    // Final evaluation with the converged g.
                    let (a, c) = clamp(dot / (omega * g));
                    if iterations > 0 {
                        arg = dot / (omega * g);
                        clamped = c;
                        lat = a.asin();
                    }
                    Ok(LatitudeEstimate {
                        latitude_rad: lat,
                        estimator: Estimator::Nominal,
                        gravity_m_s2: g,
                        earth_rate_rad_s: omega,
                        sin_argument: arg,
                        clamped,
                        gravity_iterations: iterations,
                    })
                }
            }
        }
    }
}

fn check_vector(v: &Vector3<f64>, what: &str) -> Result<()> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::input(
            Location::field(what),
            "vector has a non-finite component",
        ));
    }
    if v.norm() == 0.0 {
        return Err(Error::input(
            Location::field(what),
            "zero vector: its direction (and the latitude) is undefined",
        ));
    }
    Ok(())
}

/// Ratios that betray a unit mistake, with the mistake's description.
const UNIT_SLIPS: [(f64, &str); 8] = [
    (57.29577951308232, "deg/s data declared as rad/s (x57.3)"),
    (
        1.0 / 57.29577951308232,
        "rad/s data declared as deg/s (x1/57.3)",
    ),
    (3600.0, "deg/h data declared as deg/s (x3600)"),
    (1.0 / 3600.0, "deg/s data declared as deg/h (x1/3600)"),
    (206264.80624709636, "deg/h data declared as rad/s (x206265)"),
    (
        1.0 / 206264.80624709636,
        "rad/s data declared as deg/h (x1/206265)",
    ),
    (60.0, "a per-minute unit declared as per-second (x60)"),
    (
        1.0 / 60.0,
        "a per-second unit declared as per-minute (x1/60)",
    ),
];

/// Consistency of the measured magnitudes with the Earth rate and gravity.
/// Returns human-readable warnings (empty when consistent).
///
/// |ω| must match Ω and |f| must match g to within the grade's tolerance.
/// A ratio close to a unit-conversion factor (57.3, 3600, 9.81, 1000, …)
/// is named as the probable mistake; any other disagreement suggests
/// motion during the dwell or a grossly wrong sensor.
pub fn magnitude_warnings(
    omega_rad_s: &Vector3<f64>,
    f_m_s2: &Vector3<f64>,
    gravity_m_s2: f64,
    grade: Grade,
) -> Vec<String> {
    let mut out = Vec::new();
    let wn = omega_rad_s.norm();
    let fnorm = f_m_s2.norm();
    out.extend(gyro_magnitude_warning(
        wn,
        grade.gyro_tolerance_rad_s(),
        Some(grade),
    ));
    out.extend(accel_magnitude_warning(
        fnorm,
        gravity_m_s2,
        grade.accel_tolerance_m_s2(),
        Some(grade),
    ));
    out
}

/// The unit slip a ratio |ω|/Ω (or |f|/g) within 5 % of a unit factor
/// points at, in words.
pub fn unit_slip(ratio: f64) -> Option<&'static str> {
    UNIT_SLIPS
        .iter()
        .find(|(r, _)| (ratio / r - 1.0).abs() < 0.05)
        .map(|(_, s)| *s)
}

/// The gyro half of [`magnitude_warnings`]: |ω| = `wn` (rad/s) against the
/// Earth rate within `tolerance_rad_s` — both ways, so that a unit slip
/// that makes |ω| vanish (rad/s data declared as deg/h, ×1/206265) is as
/// loud as one that inflates it — naming a ratio near a unit factor.
/// `grade` is named in the message (`None`: undeclared).
pub fn gyro_magnitude_warning(
    wn: f64,
    tolerance_rad_s: f64,
    grade: Option<Grade>,
) -> Option<String> {
    let dw = wn - EARTH_RATE_RAD_S;
    if dw.abs() <= tolerance_rad_s {
        return None;
    }
    let ratio = wn / EARTH_RATE_RAD_S;
    let slip = UNIT_SLIPS
        .iter()
        .find(|(r, _)| (ratio / r - 1.0).abs() < 0.05)
        .map(|(_, s)| format!(" — looks like {s}"))
        .unwrap_or_else(|| {
            " — motion during the dwell, or a gyro error beyond the declared grade".into()
        });
    Some(format!(
        "|omega| = {} deg/h but the Earth rate is {} deg/h (difference {} deg/h, {}x; tolerance {} deg/h for grade {}){}",
        fixed(wn / RAD_S_PER_DEG_H, 4),
        fixed(EARTH_RATE_RAD_S / RAD_S_PER_DEG_H, 4),
        fixed_signed(dw / RAD_S_PER_DEG_H, 4),
        fixed(ratio, 3),
        fixed(tolerance_rad_s / RAD_S_PER_DEG_H, 3),
        grade.map_or("undeclared (consumer)".to_string(), |g| g.to_string()),
        slip
    ))
}

/// The accelerometer half of [`magnitude_warnings`]: |f| = `fnorm` (m/s²)
/// against `gravity_m_s2` within `tolerance_m_s2`, naming a ratio near a
/// unit factor (9.81, 1000).
pub fn accel_magnitude_warning(
    fnorm: f64,
    gravity_m_s2: f64,
    tolerance_m_s2: f64,
    grade: Option<Grade>,
) -> Option<String> {
    let df = fnorm - gravity_m_s2;
    if df.abs() <= tolerance_m_s2 {
        return None;
    }
    let ratio = fnorm / gravity_m_s2;
    let accel_slips = [
        (
            crate::geo::units::STANDARD_GRAVITY_M_S2,
            "m/s2 data declared as g (x9.81)",
        ),
        (
            1.0 / crate::geo::units::STANDARD_GRAVITY_M_S2,
            "g data declared as m/s2 (x1/9.81)",
        ),
        (1000.0, "g data declared as mg (x1000)"),
        (1e-3, "mg data declared as g (x1/1000)"),
    ];
    let slip = accel_slips
        .iter()
        .find(|(r, _)| (ratio / r - 1.0).abs() < 0.05)
        .map(|(_, s)| format!(" — looks like {s}"))
        .unwrap_or_else(|| " — motion or vibration during the dwell, or an accelerometer error beyond the declared grade".into());
    Some(format!(
        "|f| = {} m/s2 but gravity is {} m/s2 (difference {} m/s2; tolerance {} m/s2 for grade {}){}",
        fixed(fnorm, 5),
        fixed(gravity_m_s2, 5),
        fixed_signed(df, 5),
        (tolerance_m_s2 * 1e4).round() / 1e4,
        grade.map_or("any (10 % of gravity)".to_string(), |g| g.to_string()),
        slip
    ))
}

/// First-order sensitivity of an estimator at a measurement: `∂φ/∂ω`
/// (rad per rad/s) and `∂φ/∂f` (rad per m/s²), body frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sensitivity {
    /// ∂φ/∂ω per body axis, rad / (rad/s).
    pub d_lat_d_omega: Vector3<f64>,
    /// ∂φ/∂f per body axis, rad / (m/s²).
    pub d_lat_d_f: Vector3<f64>,
}

impl Sensitivity {
    /// Latitude error (rad) produced by gyro errors `d_omega` (rad/s) and
    /// accelerometer errors `d_f` (m/s²), to first order.
    pub fn error_rad(&self, d_omega: &Vector3<f64>, d_f: &Vector3<f64>) -> f64 {
        self.d_lat_d_omega.dot(d_omega) + self.d_lat_d_f.dot(d_f)
    }
    /// 1σ latitude error (rad) from independent per-axis 1σ errors.
    pub fn sigma_rad(&self, sigma_omega: &Vector3<f64>, sigma_f: &Vector3<f64>) -> f64 {
        (self.d_lat_d_omega.component_mul(sigma_omega).norm_squared()
            + self.d_lat_d_f.component_mul(sigma_f).norm_squared())
        .sqrt()
    }
}

/// The general first-order error model, paper eq. (4.3), for either
/// estimator, evaluated at the measurement (ω, f).
///
/// # Formula
/// Nominal, fixed g: `∂φ/∂ω = f / (Ω g cos φ)`, `∂φ/∂f = ω / (Ω g cos φ)` —
/// eq. (4.3), where `Ω g cos φ = √(Ω²g² − (ω·f)²)` (the paper's sign is for
/// gravity `g = −f`). With normal gravity g(φ) the denominator becomes
/// `Ω (g cos φ + g′(φ) sin φ)`.
/// Normalized, with `s = ω·f/(|ω||f|)`:
/// `∂φ/∂ω = (f/(|ω||f|) − s ω/|ω|²) / cos φ`, and symmetrically for f.
///
/// # Errors
/// As [`estimate`]; also when cos φ = 0 (a pole: the latitude is not
/// differentiable there).
pub fn sensitivity(
    omega_rad_s: &Vector3<f64>,
    f_m_s2: &Vector3<f64>,
    opts: &LatitudeOptions,
) -> Result<Sensitivity> {
    let est = estimate(omega_rad_s, f_m_s2, opts)?;
    let c = est.latitude_rad.cos();
    if c < 1e-12 || est.clamped {
        return Err(Error::Computation(
            "latitude at a pole (or asin argument clamped): the first-order model is undefined"
                .into(),
        ));
    }
    match opts.estimator {
        Estimator::Nominal => {
            let denom = match opts.gravity {
                Gravity::Fixed(g) => opts.earth_rate_rad_s * g * c,
                Gravity::Normal { height_m } => {
                    let h = 1e-6;
                    let phi = est.latitude_rad;
                    let dg = (normal_gravity_m_s2(phi + h, height_m)
                        - normal_gravity_m_s2(phi - h, height_m))
                        / (2.0 * h);
                    opts.earth_rate_rad_s * (est.gravity_m_s2 * c + dg * phi.sin())
                }
            };
            Ok(Sensitivity {
                d_lat_d_omega: f_m_s2 / denom,
                d_lat_d_f: omega_rad_s / denom,
            })
        }
        Estimator::Normalized => {
            let (wn, fnn) = (omega_rad_s.norm(), f_m_s2.norm());
            let s = est.sin_argument;
            let dw = (f_m_s2 / (wn * fnn) - omega_rad_s * (s / (wn * wn))) / c;
            let df = (omega_rad_s / (wn * fnn) - f_m_s2 * (s / (fnn * fnn))) / c;
            Ok(Sensitivity {
                d_lat_d_omega: dw,
                d_lat_d_f: df,
            })
        }
    }
}

/// Check values published alongside averaged inputs (e.g. a paper's printed
/// |ω|, |f| and latitude) against what the inputs give.
///
/// Each comparison allows for the rounding of the printed digits: half a
/// unit of the last printed decimal of each input, propagated to first order
/// (worst case, summed), plus the published value's own half-unit. The
/// latitude is recomputed the way the source paper did it (nominal form,
/// g = 9.81 m/s², WGS-84 Ω). Returns one warning per disagreement.
pub fn published_warnings(row: &crate::sensor::average::AveragesRow) -> Vec<String> {
    let mut out = Vec::new();
    let w = row.step.omega_rad_s;
    let f = row.step.f_m_s2;
    let hu = row.rounding_half_units;
    let hw = Vector3::new(hu[0], hu[1], hu[2]);
    let hf = Vector3::new(hu[3], hu[4], hu[5]);
    if let Some((pn, ph)) = row.published.norm_omega_rad_s {
        let n = w.norm();
        let tol = w.abs().dot(&hw) / n + ph;
        if (n - pn).abs() > tol {
            out.push(format!(
                "published |omega| = {} deg/h disagrees with the norm of the published components, {} deg/h (difference {} deg/h, rounding allows {}): at least one published gyro value is inconsistent",
                fixed(pn / RAD_S_PER_DEG_H, 4), fixed(n / RAD_S_PER_DEG_H, 4), fixed_signed((pn - n) / RAD_S_PER_DEG_H, 4), fixed(tol / RAD_S_PER_DEG_H, 4)
            ));
        }
    }
    if let Some((pn, ph)) = row.published.norm_f_m_s2 {
        let n = f.norm();
        let tol = f.abs().dot(&hf) / n + ph;
        if (n - pn).abs() > tol {
            out.push(format!(
                "published |f| = {pn} m/s2 disagrees with the norm of the published components, {n} m/s2 (difference {}, rounding allows {tol}): at least one published accelerometer value is inconsistent",
                fixed_signed(pn - n, 5),
                pn = fixed(pn, 5),
                n = fixed(n, 5),
                tol = fixed(tol, 5)
            ));
        }
    }
    if let Some((plat, ph)) = row.published.latitude_rad {
        let opts = LatitudeOptions::paper();
        if let (Ok(e), Ok(s)) = (estimate(&w, &f, &opts), sensitivity(&w, &f, &opts)) {
            let tol = s.d_lat_d_omega.abs().dot(&hw) + s.d_lat_d_f.abs().dot(&hf) + ph;
            let d = e.latitude_rad - plat;
            if d.abs() > tol {
                out.push(format!(
                    "published latitude {} does not follow from the published inputs: eq. (1.4) with g = 9.81 gives {} ({}\" from the published value; input rounding allows {}\"): the published inputs are inconsistent with the published result",
                    crate::geo::units::format_dms(plat.to_degrees(), 0),
                    crate::geo::units::format_dms(e.latitude_rad.to_degrees(), 1),
                    fixed_signed(d.to_degrees() * 3600.0, 1),
                    fixed(tol.to_degrees() * 3600.0, 1)
                ));
            }
        }
    }
    out
}
