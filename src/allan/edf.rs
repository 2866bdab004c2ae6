//! Equivalent degrees of freedom (EDF) of the overlapping Allan variance and
//! the χ² confidence interval built from them.
//!
//! # Formulas (NIST SP 1065, Riley 2008, §5.3 and Table 5 — Howe, Allan &
//! Barnes 1981 simplified forms; `N` = number of *phase* (integrated)
//! points = samples + 1, `m` = averaging factor)
//!
//! | noise (IMU name) | ADEV slope | EDF |
//! |---|---|---|
//! | white PM (quantisation) | −1 | `(N+1)(N−2m) / (2(N−m))` |
//! | white FM (ARW / VRW) | −½ | `[3(N−1)/(2m) − 2(N−2)/N] · 4m²/(4m²+5)` |
//! | flicker FM (bias instability) | 0 | m = 1: `2(N−2)²/(2.3N−4.9)`; m ≥ 2: `5N²/(4m(N+3m))` |
//! | random-walk FM (RRW, and ramp) | ≥ +½ | `(N−2)/(m(N−3)²) · [(N−1)² − 3m(N−1) + 4m²]` |
//!
//! The noise type of each point is taken from the local log–log slope of
//! the curve ([`NoiseType::from_adev_slope`]); flicker PM cannot be told
//! from white PM by the Allan slope and is treated as white PM. The EDF is
//! clamped to `[1, L−2m]`.
//!
//! # Interval
//! `σ² edf / χ²_{(1+c)/2}(edf) ≤ σ²_true ≤ σ² edf / χ²_{(1−c)/2}(edf)`
//! (SP 1065 eq. 40), `c` the confidence level. χ² quantiles: inversion of
//! statrs' regularised incomplete gamma by bisection to 1e-13 relative for
//! edf ≤ 10⁴; the Wilson–Hilferty cube-root approximation above (relative
//! error below 1e-6 there; Johnson, Kotz & Balakrishnan 1994, §18.5).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Power-law noise type assumed for the EDF of one point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseType {
    /// White phase noise (IMU: quantisation), ADEV slope −1.
    WhitePm,
    /// White frequency noise (IMU: angle/velocity random walk), slope −½.
    WhiteFm,
    /// Flicker frequency noise (IMU: bias instability), slope 0.
    FlickerFm,
    /// Random-walk frequency noise (IMU: rate random walk), slope +½.
    RandomWalkFm,
}

impl NoiseType {
    /// The type whose Allan slope is nearest `slope` (boundaries at
    /// −¾, −¼, +¼).
    pub fn from_adev_slope(slope: f64) -> NoiseType {
        if slope < -0.75 {
            NoiseType::WhitePm
        } else if slope < -0.25 {
            NoiseType::WhiteFm
        } else if slope < 0.25 {
            NoiseType::FlickerFm
        } else {
            NoiseType::RandomWalkFm
        }
    }
}

/// EDF of the overlapping Allan variance (SP 1065 Table 5) for
/// `phase_points` = N = samples + 1 and averaging factor `m`, clamped to
/// `[1, N − 2m]`. Returns 1 when there are no terms.
pub fn edf_overlapping(noise: NoiseType, phase_points: usize, m: usize) -> f64 {
    let n = phase_points as f64;
    let mf = m as f64;
    let terms = phase_points.saturating_sub(2 * m) as f64;
    if terms < 1.0 || m == 0 {
        return 1.0;
    }
    let e = match noise {
        NoiseType::WhitePm => (n + 1.0) * (n - 2.0 * mf) / (2.0 * (n - mf)),
        NoiseType::WhiteFm => {
            (3.0 * (n - 1.0) / (2.0 * mf) - 2.0 * (n - 2.0) / n) * 4.0 * mf * mf
                / (4.0 * mf * mf + 5.0)
        }
        NoiseType::FlickerFm => {
            if m == 1 {
                2.0 * (n - 2.0).powi(2) / (2.3 * n - 4.9)
            } else {
                5.0 * n * n / (4.0 * mf * (n + 3.0 * mf))
            }
        }
        NoiseType::RandomWalkFm => {
            (n - 2.0) / (mf * (n - 3.0).powi(2))
                * ((n - 1.0).powi(2) - 3.0 * mf * (n - 1.0) + 4.0 * mf * mf)
        }
    };
    if e.is_finite() {
        e.clamp(1.0, terms.max(1.0))
    } else {
        1.0
    }
}

/// Quantile `x` with `P(χ²_k ≤ x) = p` for `0 < p < 1`, `k > 0`.
pub fn chi2_quantile(p: f64, k: f64) -> f64 {
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    if k > 1e4 {
        // Wilson–Hilferty: (X/k)^(1/3) ≈ Normal(1 − 2/(9k), 2/(9k)).
        let z = normal_quantile(p);
        let v = 2.0 / (9.0 * k);
        return k * (1.0 - v + z * v.sqrt()).powi(3);
    }
    let Ok(dist) = ChiSquared::new(k) else {
        return f64::NAN;
    };
    let mut lo = 0.0f64;
    let mut hi = k + 10.0 * (2.0 * k).sqrt() + 10.0;
    while dist.cdf(hi) < p {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if dist.cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Standard normal quantile (Acklam's rational approximation refined by
/// one Halley step on statrs' erfc; |error| < 1e-15 in practice).
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let pl = 0.02425;
    let x = if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    // One Halley step.
    let e = 0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// χ² confidence interval of a deviation `sigma` with `edf` degrees of
/// freedom at confidence `confidence` (e.g. 0.683): `(low, high)`.
pub fn chi2_interval(sigma: f64, edf: f64, confidence: f64) -> (f64, f64) {
    let edf = edf.max(1.0);
    let a = (1.0 - confidence) / 2.0;
    let q_hi = chi2_quantile(1.0 - a, edf);
    let q_lo = chi2_quantile(a, edf);
    let lo = sigma * (edf / q_hi).sqrt();
    let hi = sigma * (edf / q_lo).sqrt();
    (
        if lo.is_finite() { lo } else { 0.0 },
        if hi.is_finite() { hi } else { f64::MAX },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_quantiles_match_scipy() {
        // scipy.stats.chi2.ppf(p, k), scipy 1.x (tests/reference/allan_reference.py
        // prints the same table); tolerance 1e-9 relative.
        let cases = [
            (0.1585, 1.0, 0.03999006879561293),
            (0.8415, 1.0, 1.9884790397914105),
            (0.1585, 10.0, 5.6786568854839095),
            (0.8415, 10.0, 14.32916131025781),
            (0.025, 100.0, 74.22192747492373),
            (0.975, 100.0, 129.5611971858366),
        ];
        for (p, k, want) in cases {
            let got = chi2_quantile(p, k);
            assert!(
                (got - want).abs() <= 1e-9 * want,
                "p={p} k={k}: {got} vs {want}"
            );
        }
        // Wilson–Hilferty branch against scipy.stats.chi2.ppf(0.8415, 1e5) =
        // 100447.49999504, to 1e-6 relative.
        let got = chi2_quantile(0.8415, 1e5);
        assert!((got - 100447.49999504).abs() < 1e-6 * 100447.5, "{got}");
    }

    #[test]
    fn edf_white_fm_m1_large_n() {
        // SP 1065 Table 5 white FM at m = 1: [3(N−1)/2 − 2(N−2)/N]·4/9.
        let n = 10001usize;
        let want = (3.0 * 10000.0 / 2.0 - 2.0 * 9999.0 / 10001.0) * 4.0 / 9.0;
        assert!((edf_overlapping(NoiseType::WhiteFm, n, 1) - want).abs() < 1e-9);
        // Interval contains the estimate.
        let (lo, hi) = chi2_interval(1.0, 50.0, 0.683);
        assert!(lo < 1.0 && hi > 1.0);
    }
}
