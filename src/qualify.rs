//! Qualification: the latitude accuracy an IMU can reach with a procedure,
//! from its noise terms alone, versus the dwell per position.
//!
//! Frames and units: ENU, body = accelerometer axes, SI inside (rad/s,
//! m/s², s); the report converts to arc-minutes.
//!
//! # Model
//! Each static position k of the procedure (dwell `T`, start time `t_k`)
//! yields mean outputs whose noise `e_k` (per axis, independent, isotropic)
//! is the time-mean over `[t_k, t_k + T]` of
//! * white noise of density `N` (ARW/VRW): `Var = N²/T`, independent
//!   between positions;
//! * bias instability: the simulator's sum of stationary first-order
//!   Gauss–Markov processes (variance `σ_i²`, correlation time `τ_i`, with
//!   `σ_i` from [`crate::sensor::imu::gm_sigma_for_flicker`]), whose time-means have
//!   `Cov_kl = σ² (τ/T)² ∫∫ e^{−|s−t|/τ}` (closed forms below) — correlated
//!   between positions, so this part does not average down over a sweep
//!   unless the sensitive axis is flipped;
//! * rate random walk `K` started at the session start:
//!   `Cov_kl = K² (min(t_k, t_l) + T/2)` for k ≠ l, `K² (t_k + T/3)` for k = l.
//!
//! The latitude error of position k is `s_k · e_k` with `s_k` the estimator's
//! first-order sensitivity (paper eq. 4.3, [`crate::latitude::estimate::sensitivity`])
//! at the error-free outputs of that position; the procedure's latitude is
//! the mean over its static positions, with variance
//! `Σ_kl Cov_kl (s_k · s_l) / K²` per triad.
//!
//! For one position this reduces to the classical limits of `docs/method.md`: white gyro
//! noise gives `N/(Ω cos φ √T)` (nominal estimator, vertical gyro) and
//! `N/(Ω √T)` (normalized), accelerometer white noise `VRW/(g cos φ √T)` and
//! `VRW/(g √T)`; the bias-instability floor is `≈ σ_min/(Ω cos φ)` with
//! `σ_min = 0.664 B` the Allan minimum.

use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Result};
use crate::geo::earth::{normal_gravity_m_s2, EARTH_RATE_RAD_S};
use crate::geo::frames::Face;
use crate::io::number_format::fixed;
use crate::latitude::estimate::{sensitivity, Estimator, Gravity, LatitudeOptions};
use crate::sensor::imu::{gm_sigma_for_flicker, NoiseModel, TriadNoise};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

/// Time-mean covariance of one noise process between two equal-length
/// windows `[a, a+T]` and `[b, b+T]`, per axis.
/// `gm_sigma` is the common σ of the Gauss–Markov components
/// ([`gm_sigma_for_flicker`], computed once by the caller).
fn window_cov(
    noise: &TriadNoise,
    gm_sigma: f64,
    taus: &[f64],
    a: f64,
    b: f64,
    t: f64,
) -> (f64, f64, f64) {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    let same = (b - a).abs() < 1e-12 * t.max(1.0);
    // White noise.
    let white = if same { noise.white.powi(2) / t } else { 0.0 };
    // Stationary Gauss–Markov sum.
    let sigma = gm_sigma;
    let mut gm = 0.0;
    if sigma > 0.0 {
        let s2 = sigma * sigma;
        for &tc in taus {
            let x = t / tc;
            if same {
                // 2σ²(τ/T)[1 − (τ/T)(1 − e^{−T/τ})]; series for small x.
                let v = if x < 1e-6 {
                    s2 * (1.0 - x / 3.0)
                } else {
                    2.0 * s2 / x * (1.0 - (1.0 - (-x).exp()) / x)
                };
                gm += v;
            } else {
                // σ²(τ/T)² [e^{−(b−a−T)/τ} − e^{−(b−a)/τ}] (1 − e^{−T/τ}).
                let d = b - a;
                let one_minus = if x < 1e-8 { x } else { 1.0 - (-x).exp() };
                let diff = (-(d - t) / tc).exp() - (-d / tc).exp();
                let v = if x < 1e-6 {
                    s2 * (-(d) / tc).exp()
                } else {
                    s2 / (x * x) * diff * one_minus
                };
                gm += v;
            }
        }
    }
    // Rate random walk from zero at the session start.
    let k2 = noise.random_walk.powi(2);
    let rw = if same {
        k2 * (a + t / 3.0)
    } else {
        k2 * (a + t / 2.0)
    };
    (white, gm, rw)
}

/// The standard deviation of a latitude, split by noise source, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct SigmaParts {
    /// From gyro white noise (ARW).
    pub gyro_white_rad: f64,
    /// From gyro bias instability.
    pub gyro_bias_instability_rad: f64,
    /// From gyro rate random walk.
    pub gyro_random_walk_rad: f64,
    /// From accelerometer white noise (VRW).
    pub accel_white_rad: f64,
    /// From accelerometer bias instability.
    pub accel_bias_instability_rad: f64,
    /// From accelerometer random walk.
    pub accel_random_walk_rad: f64,
    /// Root-sum-square of all parts.
    pub total_rad: f64,
}

/// A static position as seen by the qualification model.
#[derive(Debug, Clone)]
pub struct PositionModel {
    /// Step label.
    pub label: String,
    /// Nominal body→ENU rotation.
    pub r_nb: Matrix3<f64>,
}

/// The static positions of a procedure, optionally followed by the same
/// positions with the up axis turned over (`flip = true`).
pub fn positions(procedure: &Procedure, flip: bool) -> Vec<PositionModel> {
    let mut out: Vec<PositionModel> = procedure
        .steps
        .iter()
        .filter(|s| s.is_static())
        .map(|s| PositionModel {
            label: s.label().to_string(),
            r_nb: s.nominal_r_nb(),
        })
        .collect();
    if flip {
        let flipped: Vec<PositionModel> = procedure
            .steps
            .iter()
            .filter_map(|s| match s {
                Step::Static {
                    label,
                    face,
                    table_deg,
                    dwell_s,
                } => {
                    let st = Step::Static {
                        label: format!("{label} flipped"),
                        face: Face {
                            axis: face.axis,
                            up: !face.up,
                        },
                        table_deg: *table_deg,
                        dwell_s: *dwell_s,
                    };
                    Some(PositionModel {
                        label: st.label().to_string(),
                        r_nb: st.nominal_r_nb(),
                    })
                }
                _ => None,
            })
            .collect();
        out.extend(flipped);
    }
    out
}

/// `true` when every static position of the procedure has the same face up.
pub fn is_one_face(procedure: &Procedure) -> bool {
    let mut faces = procedure
        .steps
        .iter()
        .filter(|s| s.is_static())
        .map(|s| s.face());
    match faces.next() {
        Some(f0) => faces.all(|f| f == f0),
        None => false,
    }
}

/// Latitude standard deviation of the mean over `positions`, each dwelt on
/// for `dwell_s` with `transition_s` between positions, and of a single
/// position (the first), for an estimator at latitude `lat_rad`.
///
/// Returns `(mean over positions, single position)`.
pub fn latitude_sigma(
    noise: &NoiseModel,
    positions: &[PositionModel],
    lat_rad: f64,
    estimator: Estimator,
    dwell_s: f64,
    transition_s: f64,
) -> Result<(SigmaParts, SigmaParts)> {
    if positions.is_empty() {
        return Err(Error::Computation(
            "the procedure has no static position: latitude needs at least one".into(),
        ));
    }
    if !(dwell_s.is_finite() && dwell_s > 0.0) {
        return Err(Error::Computation(format!(
            "dwell {dwell_s} s must be positive"
        )));
    }
    let g = normal_gravity_m_s2(lat_rad, 0.0);
    let w_n = Vector3::new(
        0.0,
        EARTH_RATE_RAD_S * lat_rad.cos(),
        EARTH_RATE_RAD_S * lat_rad.sin(),
    );
    let f_n = Vector3::new(0.0, 0.0, g);
    let opts = LatitudeOptions {
        estimator,
        gravity: Gravity::Fixed(g),
        earth_rate_rad_s: EARTH_RATE_RAD_S,
    };
    let mut sens = Vec::with_capacity(positions.len());
    for p in positions {
        let w = p.r_nb.transpose() * w_n;
        let f = p.r_nb.transpose() * f_n;
        sens.push(sensitivity(&w, &f, &opts)?);
    }
    let taus = &noise.bias_instability_tau_s;
    let sg_gm = gm_sigma_for_flicker(noise.gyro.bias_instability, taus);
    let sa_gm = gm_sigma_for_flicker(noise.accel.bias_instability, taus);
    let n = positions.len();
    let start = |k: usize| k as f64 * (dwell_s + transition_s);
    let mut acc = [0.0f64; 6];
    for k in 0..n {
        for l in 0..n {
            let (gw, gb, gr) = window_cov(&noise.gyro, sg_gm, taus, start(k), start(l), dwell_s);
            let (aw, ab, ar) = window_cov(&noise.accel, sa_gm, taus, start(k), start(l), dwell_s);
            let sg = sens[k].d_lat_d_omega.dot(&sens[l].d_lat_d_omega);
            let sa = sens[k].d_lat_d_f.dot(&sens[l].d_lat_d_f);
            acc[0] += gw * sg;
            acc[1] += gb * sg;
            acc[2] += gr * sg;
            acc[3] += aw * sa;
            acc[4] += ab * sa;
            acc[5] += ar * sa;
        }
    }
    let nn = (n * n) as f64;
    let mean = parts(acc.map(|v| (v / nn).max(0.0)));
    let (gw, gb, gr) = window_cov(&noise.gyro, sg_gm, taus, 0.0, 0.0, dwell_s);
    let (aw, ab, ar) = window_cov(&noise.accel, sa_gm, taus, 0.0, 0.0, dwell_s);
    let sg = sens[0].d_lat_d_omega.norm_squared();
    let sa = sens[0].d_lat_d_f.norm_squared();
    let single = parts([gw * sg, gb * sg, gr * sg, aw * sa, ab * sa, ar * sa]);
    Ok((mean, single))
}

fn parts(v: [f64; 6]) -> SigmaParts {
    SigmaParts {
        gyro_white_rad: v[0].sqrt(),
        gyro_bias_instability_rad: v[1].sqrt(),
        gyro_random_walk_rad: v[2].sqrt(),
        accel_white_rad: v[3].sqrt(),
        accel_bias_instability_rad: v[4].sqrt(),
        accel_random_walk_rad: v[5].sqrt(),
        total_rad: v.iter().sum::<f64>().sqrt(),
    }
}

/// One estimator × flip variant of the prediction.
#[derive(Debug, Clone, Serialize)]
pub struct Variant {
    /// `nominal` or `normalized`.
    pub estimator: Estimator,
    /// `true` when the positions were followed by the same positions with
    /// the up axis turned over.
    pub flipped: bool,
    /// Number of static positions.
    pub positions: usize,
    /// σ of the procedure's latitude (mean over positions) at each grid dwell, arc-minutes.
    pub sigma_mean_arcmin: Vec<f64>,
    /// σ of one position's latitude at each grid dwell, arc-minutes.
    pub sigma_single_arcmin: Vec<f64>,
    /// Break-down at the requested dwell (mean over positions), arc-minutes.
    pub parts_at_dwell_arcmin: PartsArcmin,
    /// σ at the requested dwell (mean over positions), arc-minutes.
    pub sigma_at_dwell_arcmin: f64,
    /// Smallest dwell per position meeting the target, s (`None` if none).
    pub dwell_needed_s: Option<f64>,
    /// Smallest σ over the dwell grid, arc-minutes, and where.
    pub best_sigma_arcmin: f64,
    /// Dwell of the smallest σ, s.
    pub best_dwell_s: f64,
    /// `meets`, `meets-with-longer-dwell` or `cannot-meet`.
    pub verdict: String,
    /// The verdict in words.
    pub reason: String,
}

/// Break-down of a σ in arc-minutes.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PartsArcmin {
    /// Gyro white noise.
    pub gyro_white: f64,
    /// Gyro bias instability.
    pub gyro_bias_instability: f64,
    /// Gyro rate random walk.
    pub gyro_random_walk: f64,
    /// Accelerometer white noise.
    pub accel_white: f64,
    /// Accelerometer bias instability.
    pub accel_bias_instability: f64,
    /// Accelerometer random walk.
    pub accel_random_walk: f64,
}

const ARCMIN_PER_RAD: f64 = 180.0 * 60.0 / std::f64::consts::PI;

impl PartsArcmin {
    /// The accelerometer's part: root-sum-square of its white-noise,
    /// bias-instability and random-walk parts, arc-minutes.
    pub fn accel(&self) -> f64 {
        (self.accel_white.powi(2)
            + self.accel_bias_instability.powi(2)
            + self.accel_random_walk.powi(2))
        .sqrt()
    }
}

/// Above this σ (10°) the first-order model of the latitude no longer
/// describes its spread (asin is visibly curved and the estimate may clamp):
/// such predictions are reported as "cannot meet" with that reason.
pub const LINEAR_LIMIT_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

impl From<SigmaParts> for PartsArcmin {
    fn from(p: SigmaParts) -> Self {
        PartsArcmin {
            gyro_white: p.gyro_white_rad * ARCMIN_PER_RAD,
            gyro_bias_instability: p.gyro_bias_instability_rad * ARCMIN_PER_RAD,
            gyro_random_walk: p.gyro_random_walk_rad * ARCMIN_PER_RAD,
            accel_white: p.accel_white_rad * ARCMIN_PER_RAD,
            accel_bias_instability: p.accel_bias_instability_rad * ARCMIN_PER_RAD,
            accel_random_walk: p.accel_random_walk_rad * ARCMIN_PER_RAD,
        }
    }
}

/// The qualification of one IMU for one procedure and target.
#[derive(Debug, Clone, Serialize)]
pub struct Qualification {
    /// Site latitude, degrees.
    pub latitude_deg: f64,
    /// Target latitude 1σ, arc-minutes.
    pub target_arcmin: f64,
    /// Requested dwell per position, s.
    pub dwell_s: f64,
    /// Time between positions (turning the table), s.
    pub transition_s: f64,
    /// Dwell grid of the σ curves, s.
    pub dwell_grid_s: Vec<f64>,
    /// Longest dwell the noise model is trusted for, s (the grid ends there).
    pub model_valid_up_to_s: f64,
    /// The classical one-position limits of the method (`docs/method.md`), arc-minutes:
    /// white gyro `N/(Ω cos φ √T)` (nominal) and `N/(Ω √T)` (normalized) at
    /// the requested dwell, and the Allan-minimum floor `0.664 B/(Ω cos φ)`.
    pub classical: Classical,
    /// Every estimator × flip variant.
    pub variants: Vec<Variant>,
}

/// Closed-form limits from the method (`docs/method.md`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Classical {
    /// `N/(Ω cos φ √T)`, arc-minutes.
    pub white_nominal_arcmin: f64,
    /// `N/(Ω √T)`, arc-minutes.
    pub white_normalized_arcmin: f64,
    /// `0.664 B/(Ω cos φ)`, arc-minutes.
    pub floor_nominal_arcmin: f64,
}

/// Log-spaced dwell grid, 1 s up to `max_s` (≤ 10⁶ s), 10 points per decade.
pub fn dwell_grid(max_s: f64) -> Vec<f64> {
    let top = max_s.clamp(10.0, 1e6).log10();
    let n = (top * 10.0).ceil() as usize;
    (0..=n)
        .map(|i| 10f64.powf((i as f64 / 10.0).min(top)))
        .collect()
}

/// The longest dwell for which the noise model is trusted: the longest
/// Gauss–Markov correlation time of the bias-instability band (beyond it
/// the band-limited model averages the bias down, which real flicker noise
/// does not), or 10⁶ s without bias instability.
pub fn model_limit_s(noise: &NoiseModel) -> f64 {
    let has_bi = noise.gyro.bias_instability > 0.0 || noise.accel.bias_instability > 0.0;
    if has_bi {
        noise
            .bias_instability_tau_s
            .iter()
            .cloned()
            .fold(0.0, f64::max)
            .min(1e6)
    } else {
        1e6
    }
}

/// Predict the latitude σ of `procedure` for an IMU with `noise` at
/// `lat_rad`, and answer whether `target_rad` is met at `dwell_s`, with
/// which dwell it would be, or why no dwell suffices.
pub fn qualify(
    noise: &NoiseModel,
    procedure: &Procedure,
    lat_rad: f64,
    target_rad: f64,
    dwell_s: f64,
    transition_s: f64,
) -> Result<Qualification> {
    if !(target_rad.is_finite() && target_rad > 0.0) {
        return Err(Error::Computation(
            "the target must be a positive angle".into(),
        ));
    }
    crate::geo::latitude::Latitude::from_rad(lat_rad)
        .and_then(|l| l.estimable())
        .map_err(Error::Computation)?;
    let limit = model_limit_s(noise);
    let grid = dwell_grid(limit);
    let mut variants = Vec::new();
    let flips: &[bool] = if is_one_face(procedure) {
        &[false, true]
    } else {
        &[false]
    };
    for &flip in flips {
        let pos = positions(procedure, flip);
        for est in [Estimator::Nominal, Estimator::Normalized] {
            let sigma_at = |t: f64| latitude_sigma(noise, &pos, lat_rad, est, t, transition_s);
            let mut mean = Vec::with_capacity(grid.len());
            let mut single = Vec::with_capacity(grid.len());
            for &t in &grid {
                let (m, s) = sigma_at(t)?;
                mean.push(m.total_rad);
                single.push(s.total_rad);
            }
            let (at, _) = sigma_at(dwell_s)?;
            let (bi, best) = mean
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |b, (i, v)| if *v < b.1 { (i, *v) } else { b },
                );
            // First grid dwell meeting the target, refined by bisection.
            let needed = match mean.iter().position(|v| *v <= target_rad) {
                None => None,
                Some(0) => Some(grid[0]),
                Some(i) => {
                    let (mut lo, mut hi) = (grid[i - 1], grid[i]);
                    for _ in 0..40 {
                        let mid = (lo * hi).sqrt();
                        if sigma_at(mid)?.0.total_rad <= target_rad {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    Some(hi)
                }
            };
            let at_arcmin = at.total_rad * ARCMIN_PER_RAD;
            let t_arcmin = target_rad * ARCMIN_PER_RAD;
            let (verdict, reason) = if best > LINEAR_LIMIT_RAD {
                (
                    "cannot-meet",
                    format!(
                        "the smallest predicted σ ({}°) is beyond the range of the first-order model (≤ {}°): this IMU's noise swamps the Earth rate, it cannot find latitude with this procedure",
                        fixed(best.to_degrees(), 1),
                        fixed(LINEAR_LIMIT_RAD.to_degrees(), 0)
                    ),
                )
            } else if at.total_rad <= target_rad {
                (
                    "meets",
                    format!(
                        "σ = {at_arcmin}′ ≤ {t_arcmin}′ at {dwell_s} s per position",
                        at_arcmin = fixed(at_arcmin, 3),
                        t_arcmin = fixed(t_arcmin, 3),
                        dwell_s = fixed(dwell_s, 0)
                    ),
                )
            } else if let Some(t) = needed {
                (
                    "meets-with-longer-dwell",
                    format!(
                        "σ = {at_arcmin}′ at {dwell_s} s; the target {t_arcmin}′ needs ≥ {t} s per position",
                        at_arcmin = fixed(at_arcmin, 3),
                        dwell_s = fixed(dwell_s, 0),
                        t_arcmin = fixed(t_arcmin, 3),
                        t = fixed(t, 0)
                    ),
                )
            } else {
                let (b, _) = sigma_at(grid[bi])?;
                let floor = (b.gyro_bias_instability_rad.powi(2)
                    + b.accel_bias_instability_rad.powi(2)
                    + b.gyro_random_walk_rad.powi(2)
                    + b.accel_random_walk_rad.powi(2))
                .sqrt()
                    * ARCMIN_PER_RAD;
                (
                    "cannot-meet",
                    format!(
                        "no dwell up to {limit} s per position (where the bias-instability model holds) suffices: the best σ is {}′ at {} s, where bias instability and random walk alone give {floor}′ — above the target {t_arcmin}′{}",
                        fixed(best * ARCMIN_PER_RAD, 3),
                        fixed(grid[bi], 0),
                        if !flip && is_one_face(procedure) { "; turning the up axis over (flips) cancels the vertical bias" } else { "" },
                        limit = fixed(limit, 0),
                        floor = fixed(floor, 3),
                        t_arcmin = fixed(t_arcmin, 3)
                    ),
                )
            };
            variants.push(Variant {
                estimator: est,
                flipped: flip,
                positions: pos.len(),
                sigma_mean_arcmin: mean.iter().map(|v| v * ARCMIN_PER_RAD).collect(),
                sigma_single_arcmin: single.iter().map(|v| v * ARCMIN_PER_RAD).collect(),
                parts_at_dwell_arcmin: at.into(),
                sigma_at_dwell_arcmin: at_arcmin,
                dwell_needed_s: needed,
                best_sigma_arcmin: best * ARCMIN_PER_RAD,
                best_dwell_s: grid[bi],
                verdict: verdict.into(),
                reason,
            });
        }
    }
    let om = EARTH_RATE_RAD_S;
    let c = lat_rad.cos();
    let n = noise.gyro.white;
    Ok(Qualification {
        latitude_deg: lat_rad.to_degrees(),
        target_arcmin: target_rad * ARCMIN_PER_RAD,
        dwell_s,
        transition_s,
        dwell_grid_s: grid,
        model_valid_up_to_s: limit,
        classical: Classical {
            white_nominal_arcmin: n / (om * c * dwell_s.sqrt()) * ARCMIN_PER_RAD,
            white_normalized_arcmin: n / (om * dwell_s.sqrt()) * ARCMIN_PER_RAD,
            floor_nominal_arcmin: crate::sensor::noise::FLICKER_FACTOR
                * noise.gyro.bias_instability
                / (om * c)
                * ARCMIN_PER_RAD,
        },
        variants,
    })
}
