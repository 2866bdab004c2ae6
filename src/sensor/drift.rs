//! Bias drift between two sessions of one unit: how far the biases a
//! calibration estimated have moved by the time of a later session, from
//! the IMU's noise model.
//!
//! Units: SI throughout — biases rad/s (gyro) and m/s² (accelerometer),
//! durations and gaps s, variances in the square of the bias unit. The
//! variances are per axis and the same for the three axes of a triad.
//!
//! # Model
//! The noise model is the simulator's ([`crate::sensor::imu`]): the bias
//! instability `B` is a sum of first-order Gauss–Markov processes with
//! correlation times `τ_p`, each of the standard deviation σ of
//! [`gm_sigma_for_flicker`] (the sum's Allan deviation has the IEEE 952
//! flicker floor `0.664 B` over the band), plus a rate random walk of
//! coefficient `K`. A session's bias estimate is the bias averaged over the
//! session's static time `D` (the fit weights its steps nearly equally).
//! For two sessions of static times `D₁`, `D₂` whose starts are `T` apart
//! (`T ≥ D₁`) the change of the session means has the variance
//!
//! ```text
//! Var Δ = Σ_p σ² [v(D₁, τ_p) + v(D₂, τ_p) − 2 c(D₁, D₂, T, τ_p)] + K² (T − D₁ + D₁/3 + D₂/3)
//! v(D, τ)  = 2 (τ/D)² (D/τ − 1 + e^(−D/τ))              (variance of a GM mean, /σ²)
//! c        = (τ²/(D₁D₂)) (1 − e^(−D₁/τ)) (1 − e^(−D₂/τ)) e^(−(T − D₁)/τ)
//! ```
//!
//! (Gelb, *Applied Optimal Estimation*, 1974, §3.8 for the Gauss–Markov
//! autocorrelation `σ² e^(−|t|/τ)`; the random-walk term splits `Δ` into
//! the walk over the gap and the two means' distances from the walk at the
//! sessions' ends, `K² D/3` each.) When the time between the sessions is
//! not known the Gauss–Markov processes are taken as independent between
//! them (`c = 0`, their full stationary spread, as for sessions far apart)
//! and the random walk only over the sessions themselves (`T = D₁`): the
//! walk over an unknown gap cannot be bounded, which
//! [`BiasDriftBasis::SessionsOnly`] says.

use crate::sensor::imu::{gm_sigma_for_flicker, NoiseModel, TriadNoise};
use serde::Serialize;

/// What the time between the sessions was taken from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BiasDriftBasis {
    /// The start times declared in both manifests (`[conditions] date`).
    DeclaredDates,
    /// No time between the sessions known: bias instability at its full
    /// stationary spread, rate random walk over the sessions only.
    SessionsOnly,
}

impl BiasDriftBasis {
    /// What the time between the sessions was taken from, in words (the
    /// text of `sweep` and of the report).
    pub fn describe(self) -> &'static str {
        match self {
            BiasDriftBasis::DeclaredDates => "time between the sessions from the manifests' dates",
            BiasDriftBasis::SessionsOnly => "time between the sessions unknown: bias instability at its full spread, rate random walk over the sessions only",
        }
    }
}

/// The two sessions' static times and, when known, the time between
/// their starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionPair {
    /// Static time of the earlier (calibration) session, s.
    pub first_s: f64,
    /// Static time of the later (measurement) session, s.
    pub second_s: f64,
    /// Start of the second session minus start of the first, s.
    pub gap_s: Option<f64>,
}

/// The bias drift between two sessions, per axis (1σ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BiasDrift {
    /// Gyro bias change, rad/s.
    pub gyro_bias_sigma_rad_s: f64,
    /// Accelerometer bias change, m/s².
    pub accel_bias_sigma_m_s2: f64,
    /// Static time of the calibration session used, s.
    pub calibration_static_s: f64,
    /// Static time of this session, s.
    pub session_static_s: f64,
    /// Start-to-start time between them, s, when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gap_s: Option<f64>,
    /// What the gap was taken from.
    pub basis: BiasDriftBasis,
}

/// Variance of the mean of a unit-variance Gauss–Markov process of
/// correlation time `tau` over `d` (1 at `d → 0`).
fn gm_mean_variance(d: f64, tau: f64) -> f64 {
    let x = d / tau;
    if x < 1e-6 {
        return 1.0 - x / 3.0;
    }
    2.0 * (x - 1.0 + (-x).exp()) / (x * x)
}

/// Covariance of the means of a unit-variance Gauss–Markov process over
/// `[0, d1]` and `[t, t + d2]` (`t ≥ d1`).
fn gm_mean_covariance(d1: f64, d2: f64, t: f64, tau: f64) -> f64 {
    let f = |d: f64| {
        let x = d / tau;
        if x < 1e-6 {
            1.0 - x / 2.0
        } else {
            -(-x).exp_m1() / x
        }
    };
    f(d1) * f(d2) * (-(t - d1).max(0.0) / tau).exp()
}

/// Variance of the change of one axis's session-mean bias (see the module
/// docs), in the square of the bias unit.
pub fn bias_change_variance(triad: &TriadNoise, taus: &[f64], pair: &SessionPair) -> f64 {
    let (d1, d2) = (pair.first_s.max(0.0), pair.second_s.max(0.0));
    let sigma = gm_sigma_for_flicker(triad.bias_instability, taus);
    let gm: f64 = taus
        .iter()
        .map(|&tau| {
            let cross = pair
                .gap_s
                .map_or(0.0, |t| gm_mean_covariance(d1, d2, t.max(d1), tau));
            gm_mean_variance(d1, tau) + gm_mean_variance(d2, tau) - 2.0 * cross
        })
        .sum::<f64>()
        * sigma
        * sigma;
    let walk_gap = pair.gap_s.map_or(0.0, |t| (t - d1).max(0.0));
    let walk = triad.random_walk.powi(2) * (walk_gap + (d1 + d2) / 3.0);
    (gm + walk).max(0.0)
}

impl BiasDrift {
    /// The drift of both triads' biases between the sessions of `pair`.
    pub fn between(noise: &NoiseModel, pair: &SessionPair) -> BiasDrift {
        let taus = &noise.bias_instability_tau_s;
        BiasDrift {
            gyro_bias_sigma_rad_s: bias_change_variance(&noise.gyro, taus, pair).sqrt(),
            accel_bias_sigma_m_s2: bias_change_variance(&noise.accel, taus, pair).sqrt(),
            calibration_static_s: pair.first_s,
            session_static_s: pair.second_s,
            gap_s: pair.gap_s,
            basis: if pair.gap_s.is_some() {
                BiasDriftBasis::DeclaredDates
            } else {
                BiasDriftBasis::SessionsOnly
            },
        }
    }

    /// `true` when the drift adds nothing (a noise model without bias
    /// instability or random walk).
    pub fn is_zero(&self) -> bool {
        self.gyro_bias_sigma_rad_s == 0.0 && self.accel_bias_sigma_m_s2 == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force double integral of the Gauss–Markov autocorrelation.
    fn brute(d1: f64, d2: f64, t: f64, tau: f64) -> (f64, f64) {
        let n = 2000;
        let mean = |a0: f64, a: f64, b0: f64, b: f64| {
            let mut s = 0.0;
            for i in 0..n {
                for j in 0..n {
                    let x = a0 + a * (i as f64 + 0.5) / n as f64;
                    let y = b0 + b * (j as f64 + 0.5) / n as f64;
                    s += (-(x - y).abs() / tau).exp();
                }
            }
            s / (n * n) as f64
        };
        (mean(0.0, d1, 0.0, d1), mean(0.0, d1, t, d2))
    }

    #[test]
    fn closed_forms_match_the_double_integral() {
        for &(d1, d2, t, tau) in &[(100.0, 50.0, 300.0, 30.0), (10.0, 20.0, 10.0, 300.0)] {
            let (v, c) = brute(d1, d2, t, tau);
            assert!((gm_mean_variance(d1, tau) / v - 1.0).abs() < 1e-3, "{v}");
            assert!(
                (gm_mean_covariance(d1, d2, t, tau) / c - 1.0).abs() < 1e-3,
                "{c}"
            );
        }
    }

    #[test]
    fn a_pure_random_walk_grows_with_the_gap() {
        let triad = TriadNoise {
            white: 0.0,
            bias_instability: 0.0,
            random_walk: 2.0,
            quantization: 0.0,
        };
        // Adjacent sessions of 3 s each: K² (3/3 + 3/3) = 8.
        let p = SessionPair {
            first_s: 3.0,
            second_s: 3.0,
            gap_s: None,
        };
        assert!((bias_change_variance(&triad, &[], &p) - 8.0).abs() < 1e-12);
        let p = SessionPair {
            gap_s: Some(103.0),
            ..p
        };
        assert!((bias_change_variance(&triad, &[], &p) - 408.0).abs() < 1e-9);
    }
}
