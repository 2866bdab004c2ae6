//! Correctness of the overlapping Allan deviation, its EDFs and χ²
//! quantiles against peer tools (allantools, Stable32, scipy), and of the
//! noise identification against simulated logs with known terms.
//!
//! Reference values come from `tests/reference/allan_reference.py` (run
//! once; its outputs are committed next to it) and from Stable32's result
//! files in `../shared/external/allantools_stable32/` (skipped with a notice
//! when absent).

use crate::external::external;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::{Path, PathBuf};
use strapcal::allan::edf::{chi2_quantile, edf_overlapping, NoiseType};
use strapcal::allan::identify::{identify, TermKind, TermResult};
use strapcal::allan::{oadev_at, oadev_series, AllanCurve, CumulativeSum, TauGrid};

fn reference(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/reference")
        .join(name)
}

fn read_csv(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|s| s.trim().to_string()).collect())
        .collect()
}

fn series() -> Vec<f64> {
    read_csv(&reference("allan_series.csv"))
        .iter()
        .map(|r| r[0].parse().unwrap())
        .collect()
}

fn cumsum(y: &[f64]) -> CumulativeSum {
    let mut c = CumulativeSum::with_capacity(y.len());
    y.iter().for_each(|&v| c.push(v));
    c
}

/// allantools 2024.06 `oadev(y, rate=100, data_type="freq", taus=…)` on the
/// committed series; tolerance 1e-9 relative (the requirement).
#[test]
fn oadev_equals_allantools() {
    let y = series();
    assert_eq!(y.len(), 10_000);
    let cs = cumsum(&y);
    let rows = read_csv(&reference("allan_oadev_allantools.csv"));
    assert!(rows.len() > 15);
    for r in rows {
        let m: usize = r[0].parse().unwrap();
        let tau: f64 = r[1].parse().unwrap();
        let want: f64 = r[2].parse().unwrap();
        let n_want: usize = r[3].parse().unwrap();
        let (got, n) = oadev_at(cs.theta(), m).unwrap();
        assert_eq!(n, n_want, "n_terms at m={m}");
        assert!((tau - m as f64 * 0.01).abs() < 1e-12);
        let rel = (got - want).abs() / want;
        assert!(
            rel <= 1e-9,
            "m={m}: {got} vs allantools {want} (rel {rel:e})"
        );
    }
    // The grid path gives the same numbers.
    let c = oadev_series(&y, 0.01, TauGrid::Octave, 0.683).unwrap();
    assert_eq!(c.points.last().unwrap().m, 2048);
}

/// Stable32 overlapping Allan deviation, "all tau", of the OCXO frequency
/// record (y = (f − 1e7)/1e7), printed to 5 significant digits: we must
/// round to the printed value (tolerance half a unit of the 5th digit).
#[test]
fn oadev_equals_stable32_alltau_ocxo() {
    let (Some(data), Some(res)) = (
        external("allantools_stable32/ocxo/ocxo_frequency.txt"),
        external("allantools_stable32/ocxo/stable32_oadev_alltau.txt"),
    ) else {
        return;
    };
    let y: Vec<f64> = std::fs::read_to_string(data)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| (l.trim().parse::<f64>().unwrap() - 1e7) / 1e7)
        .collect();
    assert_eq!(y.len(), 19982);
    let cs = cumsum(&y);
    let mut checked = 0;
    for line in std::fs::read_to_string(res).unwrap().lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let m: usize = f[0].parse().unwrap();
        let n_want: usize = f[2].parse().unwrap();
        let sigma_txt = f[5];
        let want: f64 = sigma_txt.parse().unwrap();
        let (got, n) = oadev_at(cs.theta(), m).unwrap();
        assert_eq!(n, n_want, "terms at AF {m}");
        // Half a unit in the last printed digit (4 decimals of the mantissa).
        let exp = want.abs().log10().floor();
        let half_ulp = 0.5e-4 * 10f64.powf(exp);
        assert!(
            (got - want).abs() <= half_ulp * 1.0001,
            "AF {m}: {got:.6e} vs Stable32 {sigma_txt}"
        );
        checked += 1;
    }
    assert_eq!(checked, 273);
}

/// Stable32 overlapping Allan deviation of its sample phase file PHASE.DAT
/// (phase data, τ₀ = 1 s): the phase values are θ directly.
#[test]
fn oadev_equals_stable32_phase_dat() {
    let (Some(data), Some(res)) = (
        external("allantools_stable32/phasedat/PHASE.DAT"),
        external("allantools_stable32/phasedat/phase_dat_oadev.txt"),
    ) else {
        return;
    };
    let x: Vec<f64> = std::fs::read_to_string(data)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.trim().parse::<f64>().unwrap())
        .collect();
    assert_eq!(x.len(), 1001);
    let mut checked = 0;
    for line in std::fs::read_to_string(res).unwrap().lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        let m: usize = f[0].parse().unwrap();
        let n_want: usize = f[2].parse().unwrap();
        let want: f64 = f[5].parse().unwrap();
        let (got, n) = oadev_at(&x, m).unwrap();
        assert_eq!(n, n_want, "terms at AF {m}");
        let half_ulp = 0.5e-4 * 10f64.powf(want.abs().log10().floor());
        assert!(
            (got - want).abs() <= half_ulp * 1.0001,
            "AF {m}: {got:.6e} vs {}",
            f[5]
        );
        checked += 1;
    }
    assert_eq!(checked, 139);
}

/// SP 1065 Table 5 EDFs: allantools.edf_simple, and for flicker FM at m = 1
/// the SP 1065 formula evaluated by the reference script. 1e-9 relative.
#[test]
fn edf_matches_sp1065_reference() {
    for r in read_csv(&reference("allan_edf_reference.csv")) {
        let noise = match r[0].as_str() {
            "white_pm" => NoiseType::WhitePm,
            "white_fm" => NoiseType::WhiteFm,
            "flicker_fm" => NoiseType::FlickerFm,
            "random_walk_fm" => NoiseType::RandomWalkFm,
            other => panic!("{other}"),
        };
        let n: usize = r[1].parse().unwrap();
        let m: usize = r[2].parse().unwrap();
        let want: f64 = r[3].parse().unwrap();
        let got = edf_overlapping(noise, n, m);
        // Our EDF is clamped to [1, N − 2m].
        let want_c = want.clamp(1.0, (n - 2 * m) as f64);
        assert!(
            (got - want_c).abs() <= 1e-9 * want_c,
            "{noise:?} N={n} m={m}: {got} vs {want_c}"
        );
    }
}

/// χ² quantiles against scipy.stats.chi2.ppf (Wilson–Hilferty above 10⁴
/// degrees of freedom: 1e-6 relative there, 1e-9 below).
#[test]
fn chi2_quantiles_match_scipy() {
    for r in read_csv(&reference("allan_chi2_reference.csv")) {
        let p: f64 = r[0].parse().unwrap();
        let k: f64 = r[1].parse().unwrap();
        let want: f64 = r[2].parse().unwrap();
        let tol = if k > 1e4 { 1e-6 } else { 1e-9 };
        let got = chi2_quantile(p, k);
        assert!(
            (got - want).abs() <= tol * want,
            "p={p} k={k}: {got} vs {want}"
        );
    }
}

/// A simulated gyro: white rate noise (ARW `n_rad_sqrt_s`), flicker rate
/// noise (bias instability `b_rad_s`) as a sum of first-order Gauss–Markov
/// processes with log-spaced correlation times, and rate random walk
/// (`k_rad_s_sqrt_s`).
///
/// Discretisation (sample interval τ₀): white std `N/√τ₀`; random-walk
/// step std `K √τ₀`; flicker: GM processes with T_i = T_0·r^i, each of
/// stationary variance `q = B² ln r / π`, whose summed one-sided PSD
/// `Σ 4qT_i/(1+(2πfT_i)²) ≈ q/(f ln r) = B²/(π f)` is the flicker PSD whose
/// Allan floor is `√(2 ln 2/π)·B` (IEEE Std 952 Annex C; Barnes & Allan
/// 1966 for the 2 ln 2 h₋₁ flicker variance).
fn simulate(
    seed: u64,
    n: usize,
    tau0: f64,
    n_rad_sqrt_s: f64,
    b_rad_s: f64,
    k_rad_s_sqrt_s: f64,
) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let r: f64 = 10f64.sqrt();
    let gm_t: Vec<f64> = (0..14).map(|i| 0.03 * r.powi(i)).collect();
    let q = b_rad_s * b_rad_s * r.ln() / std::f64::consts::PI;
    let phis: Vec<f64> = gm_t.iter().map(|t| (-tau0 / t).exp()).collect();
    let drive: Vec<f64> = phis.iter().map(|p| (q * (1.0 - p * p)).sqrt()).collect();
    let mut gm: Vec<f64> = (0..gm_t.len())
        .map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            q.sqrt() * z
        })
        .collect();
    let mut walk = 0.0;
    let sw = n_rad_sqrt_s / tau0.sqrt();
    let sk = k_rad_s_sqrt_s * tau0.sqrt();
    (0..n)
        .map(|_| {
            let w: f64 = StandardNormal.sample(&mut rng);
            let k: f64 = StandardNormal.sample(&mut rng);
            walk += sk * k;
            let mut flick = 0.0;
            if b_rad_s > 0.0 {
                for ((x, p), d) in gm.iter_mut().zip(&phis).zip(&drive) {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    *x = p * *x + d * e;
                    flick += *x;
                }
            }
            sw * w + flick + walk
        })
        .collect()
}

fn within(r: &TermResult, truth: f64, what: &str) -> f64 {
    match r {
        TermResult::Identified(i) => {
            assert!(
                i.ci_low <= truth && truth <= i.ci_high,
                "{what}: truth {truth:e} outside [{:e}, {:e}] (estimate {:e}, τ {}–{} s)",
                i.ci_low,
                i.ci_high,
                i.value,
                i.tau_min_s,
                i.tau_max_s
            );
            i.value
        }
        TermResult::NotIdentified(why) => panic!("{what} not identified: {why}"),
    }
}

fn curve(y: &[f64], tau0: f64, confidence: f64) -> AllanCurve {
    oadev_series(y, tau0, TauGrid::Octave, confidence).unwrap()
}

const DEG_H: f64 = std::f64::consts::PI / 180.0 / 3600.0;
const DEG_SQRT_H: f64 = std::f64::consts::PI / 180.0 / 60.0;

/// ARW + bias instability: both identified, the truth inside their 95 %
/// intervals; no rate random walk (not identified, with a reason).
#[test]
fn simulated_arw_and_bias_instability_identified() {
    let tau0 = 0.01;
    let n_true = 0.1 * DEG_SQRT_H; // 0.1 °/√h
    let b_true = 5.0 * DEG_H; // 5 °/h
    let y = simulate(7, 2_000_000, tau0, n_true, b_true, 0.0);
    let c = curve(&y, tau0, 0.95);
    let t = identify(&c);
    let n = within(t.get(TermKind::WhiteNoise), n_true, "ARW");
    let b = within(t.get(TermKind::BiasInstability), b_true, "bias instability");
    assert!((n / n_true - 1.0).abs() < 0.02 && (b / b_true - 1.0).abs() < 0.15);
    assert!(matches!(
        t.get(TermKind::RandomWalk),
        TermResult::NotIdentified(_)
    ));
    assert!(matches!(
        t.get(TermKind::Ramp),
        TermResult::NotIdentified(_)
    ));
}

/// ARW + rate random walk: both identified within their 95 % intervals;
/// no flat region, so no bias-instability coefficient (the Allan minimum
/// is still reported).
#[test]
fn simulated_arw_and_rrw_identified() {
    let tau0 = 0.01;
    let n_true = 0.1 * DEG_SQRT_H;
    let k_true = 30.0 * DEG_H / 60.0; // 30 °/h/√h in rad/s/√s
    let y = simulate(11, 2_000_000, tau0, n_true, 0.0, k_true);
    let c = curve(&y, tau0, 0.95);
    let t = identify(&c);
    within(t.get(TermKind::WhiteNoise), n_true, "ARW");
    within(t.get(TermKind::RandomWalk), k_true, "RRW");
    match t.get(TermKind::BiasInstability) {
        TermResult::NotIdentified(why) => assert!(!why.is_empty()),
        TermResult::Identified(i) => panic!("bias instability forced: {i:?}"),
    }
    assert!(t.minimum.is_some());
}

/// Pure white noise: ARW only (truth inside the 95 % interval); every other term is "not identified" with a
/// reason, and the curve never contains a non-finite number.
#[test]
fn white_noise_only_identifies_arw_only() {
    let tau0 = 0.005;
    let n_true = 0.01 * DEG_SQRT_H;
    let y = simulate(3, 200_000, tau0, n_true, 0.0, 0.0);
    let c = curve(&y, tau0, 0.95);
    for p in &c.points {
        assert!(p.adev.is_finite() && p.ci_low.is_finite() && p.ci_high.is_finite());
        assert!(p.ci_low <= p.adev && p.adev <= p.ci_high);
    }
    let t = identify(&c);
    within(t.get(TermKind::WhiteNoise), n_true, "ARW");
    for k in [TermKind::Quantization, TermKind::RandomWalk, TermKind::Ramp] {
        assert!(matches!(t.get(k), TermResult::NotIdentified(_)), "{k:?}");
    }
}

/// Long records: the Kahan-compensated running sum stays exact enough that
/// a large constant bias does not change the deviation (a constant adds a
/// straight line to θ, which the second difference removes): 10⁶ samples
/// of white noise plus a bias of 10⁴ times its standard deviation.
#[test]
fn large_bias_does_not_change_the_deviation() {
    let y = simulate(5, 1_000_000, 0.01, 1e-4, 0.0, 0.0);
    let biased: Vec<f64> = y.iter().map(|v| v + 1e4 * 1e-3).collect();
    let a = cumsum(&y);
    let b = cumsum(&biased);
    for m in [1usize, 16, 1024, 100_000, 300_000] {
        let (da, _) = oadev_at(a.theta(), m).unwrap();
        let (db, _) = oadev_at(b.theta(), m).unwrap();
        assert!((da - db).abs() <= 1e-9 * da, "m={m}: {da} vs {db}");
    }
}
