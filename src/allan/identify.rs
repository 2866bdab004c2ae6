//! Noise identification on an Allan curve: each power-law term is reported
//! only over a τ range where the curve actually shows its slope; otherwise
//! it is "not identified" with the reason. No term is ever forced.
//!
//! # Terms (IEEE Std 952-1997 Annex C; El-Sheimy, Hou & Niu 2008, Table 1;
//! method (`docs/method.md`), "Allan deviation")
//!
//! | term | σ(τ) | slope | coefficient read at |
//! |---|---|---|---|
//! | quantisation Q | √3 Q / τ | −1 | τ = √3 s |
//! | white noise N (ARW / VRW) | N / √τ | −½ | τ = 1 s |
//! | bias instability B | √(2 ln 2 / π) B = 0.664 B | 0 | the flat minimum |
//! | random walk K (RRW / acceleration RW) | K √(τ/3) | +½ | τ = 3 s |
//! | ramp R | R τ / √2 | +1 | τ = √2 s |
//!
//! # Method
//! 1. Local slope at each point: least-squares slope of ln σ on ln τ over
//!    the points within a factor 2.05 of its τ (the two octave neighbours
//!    on an octave grid; more points on finer grids).
//! 2. A term with slope `s` is *supported* at a point when
//!    `|local slope − s| ≤ 0.2` ([`SLOPE_TOLERANCE`]). The term is
//!    identified on the longest run of consecutive supported points whose
//!    τ span is at least a factor 4 ([`MIN_SPAN`]: two octaves).
//! 3. The term's line (fixed slope `s`) goes through the run's point p
//!    whose local slope is nearest `s`, after subtracting from σ_p²
//!    the variance the other identified terms' lines contribute there
//!    (solved jointly; `refine`). Its value at the reading τ gives the
//!    coefficient; its confidence interval is p's χ² interval with the same
//!    subtraction. (A weighted fit over the whole run was tried and
//!    rejected: near the run's ends the neighbouring terms bias it by more
//!    than the interval.)
//!    Quantisation must reach the shortest τ (its run starts at one of the
//!    first two points): a slope −1 only at longer τ is what a periodic
//!    disturbance (vibration) produces, and is reported as such.
//! 4. Bias instability: the Allan *minimum* (τ, σ, interval) is always
//!    reported, named as such. `B = σ_min / 0.664` is reported only when
//!    the minimum lies inside a run of slope 0 ± 0.2 spanning a factor 4,
//!    and not at the curve's last point (a curve still falling there has
//!    not reached its minimum).

use super::{AllanCurve, AllanPoint, Sensor};
use crate::io::number_format::{compact, fixed, fixed_signed};
use serde::Serialize;

/// Tolerance on the local slope for a term to be supported.
pub const SLOPE_TOLERANCE: f64 = 0.2;
/// Minimum τ span (ratio τ_max/τ_min) of a supporting run.
pub const MIN_SPAN: f64 = 4.0;
pub use crate::sensor::noise::FLICKER_FACTOR;

/// The five power-law terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TermKind {
    /// Quantisation, slope −1.
    Quantization,
    /// White rate noise (angle or velocity random walk), slope −½.
    WhiteNoise,
    /// Bias instability (flicker), slope 0.
    BiasInstability,
    /// Rate (or acceleration) random walk, slope +½.
    RandomWalk,
    /// Rate (or acceleration) ramp, slope +1.
    Ramp,
}

impl TermKind {
    /// All terms in order of increasing slope.
    pub const ALL: [TermKind; 5] = [
        TermKind::Quantization,
        TermKind::WhiteNoise,
        TermKind::BiasInstability,
        TermKind::RandomWalk,
        TermKind::Ramp,
    ];

    /// The term's key in JSON (`white_noise`, `bias_instability`, …).
    pub fn key(self) -> &'static str {
        match self {
            TermKind::Quantization => "quantization",
            TermKind::WhiteNoise => "white_noise",
            TermKind::BiasInstability => "bias_instability",
            TermKind::RandomWalk => "random_walk",
            TermKind::Ramp => "ramp",
        }
    }

    /// Log–log slope of σ(τ).
    pub fn slope(self) -> f64 {
        match self {
            TermKind::Quantization => -1.0,
            TermKind::WhiteNoise => -0.5,
            TermKind::BiasInstability => 0.0,
            TermKind::RandomWalk => 0.5,
            TermKind::Ramp => 1.0,
        }
    }

    /// τ at which σ of the term's line equals its coefficient, s
    /// (for bias instability: none, the floor is 0.664 B).
    pub fn read_at_tau_s(self) -> Option<f64> {
        match self {
            TermKind::Quantization => Some(3f64.sqrt()),
            TermKind::WhiteNoise => Some(1.0),
            TermKind::BiasInstability => None,
            TermKind::RandomWalk => Some(3.0),
            TermKind::Ramp => Some(2f64.sqrt()),
        }
    }

    /// Coefficient (SI) from the line `σ = c τ^slope` (c = σ at τ = 1 s).
    pub fn coefficient_from_line(self, c: f64) -> f64 {
        match self {
            TermKind::Quantization => c / 3f64.sqrt(),
            TermKind::WhiteNoise => c,
            TermKind::BiasInstability => c / FLICKER_FACTOR,
            TermKind::RandomWalk => c * 3f64.sqrt(),
            TermKind::Ramp => c * 2f64.sqrt(),
        }
    }

    /// Line coefficient `c` (σ = c τ^slope) from the term's coefficient.
    pub fn line_from_coefficient(self, k: f64) -> f64 {
        match self {
            TermKind::Quantization => k * 3f64.sqrt(),
            TermKind::WhiteNoise => k,
            TermKind::BiasInstability => k * FLICKER_FACTOR,
            TermKind::RandomWalk => k / 3f64.sqrt(),
            TermKind::Ramp => k / 2f64.sqrt(),
        }
    }

    /// Human name for a sensor (e.g. "angle random walk (ARW)").
    pub fn name(self, sensor: Sensor) -> &'static str {
        match (self, sensor) {
            (TermKind::Quantization, _) => "quantisation (Q)",
            (TermKind::WhiteNoise, Sensor::Gyro) => "angle random walk (ARW)",
            (TermKind::WhiteNoise, Sensor::Accel) => "velocity random walk (VRW)",
            (TermKind::BiasInstability, _) => "bias instability (B)",
            (TermKind::RandomWalk, Sensor::Gyro) => "rate random walk (RRW)",
            (TermKind::RandomWalk, Sensor::Accel) => "acceleration random walk",
            (TermKind::Ramp, Sensor::Gyro) => "rate ramp",
            (TermKind::Ramp, Sensor::Accel) => "acceleration ramp",
        }
    }

    /// Short label for legends and tables.
    pub fn short(self, sensor: Sensor) -> &'static str {
        match (self, sensor) {
            (TermKind::Quantization, _) => "Q",
            (TermKind::WhiteNoise, Sensor::Gyro) => "ARW",
            (TermKind::WhiteNoise, Sensor::Accel) => "VRW",
            (TermKind::BiasInstability, _) => "BI",
            (TermKind::RandomWalk, Sensor::Gyro) => "RRW",
            (TermKind::RandomWalk, Sensor::Accel) => "AccRW",
            (TermKind::Ramp, _) => "ramp",
        }
    }

    /// Display units of the coefficient: `(unit, factor from SI)`, the
    /// first one the headline unit.
    ///
    /// SI coefficient units: Q rad | m/s; N rad/s/√Hz | m/s²/√Hz;
    /// B rad/s | m/s²; K rad/s²/√Hz | m/s³/√Hz; R rad/s² | m/s³.
    pub fn units(self, sensor: Sensor) -> Vec<(&'static str, f64)> {
        let deg = 180.0 / std::f64::consts::PI;
        let ug = 1.0 / (crate::geo::units::STANDARD_GRAVITY_M_S2 * 1e-6);
        match (self, sensor) {
            (TermKind::Quantization, Sensor::Gyro) => {
                vec![("arcsec", deg * 3600.0), ("rad", 1.0)]
            }
            (TermKind::Quantization, Sensor::Accel) => vec![("m/s", 1.0)],
            (TermKind::WhiteNoise, Sensor::Gyro) => {
                vec![("deg/sqrt(h)", deg * 60.0), ("rad/s/sqrt(Hz)", 1.0)]
            }
            (TermKind::WhiteNoise, Sensor::Accel) => {
                vec![("m/s/sqrt(h)", 60.0), ("m/s2/sqrt(Hz)", 1.0)]
            }
            (TermKind::BiasInstability, Sensor::Gyro) => {
                vec![("deg/h", deg * 3600.0), ("rad/s", 1.0)]
            }
            (TermKind::BiasInstability, Sensor::Accel) => vec![("ug", ug), ("m/s2", 1.0)],
            (TermKind::RandomWalk, Sensor::Gyro) => {
                vec![
                    ("deg/h/sqrt(h)", deg * 3600.0 * 60.0),
                    ("rad/s2/sqrt(Hz)", 1.0),
                ]
            }
            (TermKind::RandomWalk, Sensor::Accel) => {
                vec![("m/s/h/sqrt(h)", 3600.0 * 60.0), ("m/s3/sqrt(Hz)", 1.0)]
            }
            (TermKind::Ramp, Sensor::Gyro) => {
                vec![("deg/h2", deg * 3600.0 * 3600.0), ("rad/s2", 1.0)]
            }
            (TermKind::Ramp, Sensor::Accel) => vec![("ug/h", ug * 3600.0), ("m/s3", 1.0)],
        }
    }
}

/// An identified term. Values in SI (see [`TermKind::units`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Identified {
    /// Coefficient, SI.
    pub value: f64,
    /// Lower end of its confidence interval, SI.
    pub ci_low: f64,
    /// Upper end of its confidence interval, SI.
    pub ci_high: f64,
    /// Shortest τ of the supporting run, s.
    pub tau_min_s: f64,
    /// Longest τ of the supporting run, s.
    pub tau_max_s: f64,
    /// Number of curve points in the run.
    pub n_points: usize,
    /// Line coefficient c of the fitted asymptote σ = c τ^slope, SI rate.
    pub line_c: f64,
    /// τ of the point the value was read from, s (for bias instability:
    /// the Allan minimum).
    pub read_from_tau_s: f64,
}

/// Outcome for one term.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum TermResult {
    /// Found, with its range and interval.
    Identified(Identified),
    /// Not found; why.
    NotIdentified(String),
}

impl TermResult {
    /// The identified value, if any.
    pub fn identified(&self) -> Option<&Identified> {
        match self {
            TermResult::Identified(i) => Some(i),
            TermResult::NotIdentified(_) => None,
        }
    }
}

/// The Allan minimum (the number datasheets often call "bias instability").
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AllanMinimum {
    /// τ of the smallest deviation, s.
    pub tau_s: f64,
    /// The smallest deviation, SI rate.
    pub adev: f64,
    /// Its confidence interval, SI rate.
    pub ci_low: f64,
    /// Its confidence interval, SI rate.
    pub ci_high: f64,
    /// True when it is the curve's last point (still falling: the true
    /// minimum lies beyond the record).
    pub at_longest_tau: bool,
}

/// Identification of all terms on one curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseTerms {
    /// One result per [`TermKind::ALL`] entry, same order.
    pub terms: Vec<(TermKind, TermResult)>,
    /// The Allan minimum, when the curve has points.
    pub minimum: Option<AllanMinimum>,
}

impl NoiseTerms {
    /// The result for `kind`.
    pub fn get(&self, kind: TermKind) -> &TermResult {
        self.terms
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|(_, r)| r)
            .unwrap_or(&self.terms[0].1)
    }
}

/// Local log–log slopes (step 1 of the method). Points with σ ≤ 0 get 0.
pub fn local_slopes(taus: &[f64], devs: &[f64]) -> Vec<f64> {
    let n = taus.len();
    let lt: Vec<f64> = taus.iter().map(|t| t.ln()).collect();
    let ld: Vec<Option<f64>> = devs
        .iter()
        .map(|&d| {
            if d > 0.0 && d.is_finite() {
                Some(d.ln())
            } else {
                None
            }
        })
        .collect();
    let half = (2.05f64).ln();
    (0..n)
        .map(|i| {
            let mut idx: Vec<usize> = (0..n)
                .filter(|&j| (lt[j] - lt[i]).abs() <= half && ld[j].is_some())
                .collect();
            if idx.len() < 2 {
                // Nearest neighbours when the grid is coarser than octaves.
                idx = [i.checked_sub(1), Some(i), (i + 1 < n).then_some(i + 1)]
                    .into_iter()
                    .flatten()
                    .filter(|&j| ld[j].is_some())
                    .collect();
            }
            if idx.len() < 2 {
                return 0.0;
            }
            let k = idx.len() as f64;
            let mx = idx.iter().map(|&j| lt[j]).sum::<f64>() / k;
            let my = idx.iter().map(|&j| ld[j].unwrap_or(0.0)).sum::<f64>() / k;
            let sxx: f64 = idx.iter().map(|&j| (lt[j] - mx).powi(2)).sum();
            let sxy: f64 = idx
                .iter()
                .map(|&j| (lt[j] - mx) * (ld[j].unwrap_or(0.0) - my))
                .sum();
            if sxx > 0.0 {
                sxy / sxx
            } else {
                0.0
            }
        })
        .collect()
}

fn fmt_slope(s: f64) -> &'static str {
    match s {
        -1.0 => "−1",
        -0.5 => "−½",
        0.0 => "0",
        0.5 => "+½",
        _ => "+1",
    }
}

/// The longest run (by τ span) of consecutive points supporting `slope`:
/// `(first, last)` indices, plus the overall best span for messages.
fn best_run(points: &[AllanPoint], slopes: &[f64], slope: f64) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut start: Option<usize> = None;
    let span = |a: usize, b: usize| points[b].tau_s / points[a].tau_s;
    for i in 0..=points.len() {
        let ok = i < points.len()
            && points[i].adev > 0.0
            && (slopes[i] - slope).abs() <= SLOPE_TOLERANCE;
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                let e = i - 1;
                if best.is_none_or(|(a, b)| span(s, e) > span(a, b)) {
                    best = Some((s, e));
                }
                start = None;
            }
            _ => {}
        }
    }
    best
}

/// Identify all terms on `curve` for a `sensor` (step 2–4 of the method).
pub fn identify(curve: &AllanCurve) -> NoiseTerms {
    let pts = &curve.points;
    let taus: Vec<f64> = pts.iter().map(|p| p.tau_s).collect();
    let devs: Vec<f64> = pts.iter().map(|p| p.adev).collect();
    let slopes = local_slopes(&taus, &devs);
    let positive = pts.iter().any(|p| p.adev > 0.0);
    let minimum = if positive {
        pts.iter()
            .enumerate()
            .filter(|(_, p)| p.adev > 0.0)
            .min_by(|a, b| a.1.adev.total_cmp(&b.1.adev))
            .map(|(i, p)| AllanMinimum {
                tau_s: p.tau_s,
                adev: p.adev,
                ci_low: p.ci_low,
                ci_high: p.ci_high,
                at_longest_tau: i + 1 == pts.len(),
            })
    } else {
        None
    };
    let (smin, smax) = slopes
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &s| {
            (a.min(s), b.max(s))
        });
    let terms = TermKind::ALL
        .iter()
        .map(|&kind| {
            let r = if pts.len() < 3 || !positive {
                TermResult::NotIdentified(format!(
                    "the curve has {} usable point(s); a slope needs at least 3 spanning a factor {MIN_SPAN}",
                    pts.iter().filter(|p| p.adev > 0.0).count()
                ))
            } else {
                identify_one(kind, pts, &slopes, minimum.as_ref(), (smin, smax))
            };
            (kind, r)
        })
        .collect::<Vec<_>>();
    let mut terms = terms;
    refine(&mut terms, pts, minimum.as_ref());
    NoiseTerms { terms, minimum }
}

fn identify_one(
    kind: TermKind,
    pts: &[AllanPoint],
    slopes: &[f64],
    minimum: Option<&AllanMinimum>,
    (smin, smax): (f64, f64),
) -> TermResult {
    let s = kind.slope();
    let Some((a, b)) = best_run(pts, slopes, s) else {
        return TermResult::NotIdentified(format!(
            "no point has a local slope within {} ± {SLOPE_TOLERANCE} (local slopes range {} … {} over τ {} … {} s)",
            fmt_slope(s),
            fixed_signed(smin, 2),
            fixed_signed(smax, 2),
            compact(pts[0].tau_s),
            compact(pts[pts.len() - 1].tau_s)
        ));
    };
    let span = pts[b].tau_s / pts[a].tau_s;
    if span < MIN_SPAN * (1.0 - 1e-9) {
        return TermResult::NotIdentified(format!(
            "slope {} ± {SLOPE_TOLERANCE} holds only over τ {} … {} s (a factor {}; needs {MIN_SPAN})",
            fmt_slope(s),
            compact(pts[a].tau_s),
            compact(pts[b].tau_s),
            fixed(span, 1)
        ));
    }
    if kind == TermKind::Quantization && a > 1 {
        return TermResult::NotIdentified(format!(
            "slope −1 over τ {} … {} s does not reach the shortest τ: that is the signature of a periodic disturbance (e.g. vibration), not of quantisation",
            compact(pts[a].tau_s),
            compact(pts[b].tau_s)
        ));
    }
    let run = &pts[a..=b];
    // The reading point: the run's point whose local slope is nearest the
    // term's (the least contaminated by neighbouring terms).
    let best = (a..=b)
        .min_by(|&i, &j| {
            (slopes[i] - s)
                .abs()
                .total_cmp(&(slopes[j] - s).abs())
                .then(pts[j].edf.total_cmp(&pts[i].edf))
        })
        .map(|i| pts[i])
        .unwrap_or(run[0]);
    if kind == TermKind::BiasInstability {
        let Some(min) = minimum else {
            return TermResult::NotIdentified("the curve has no positive point".into());
        };
        if min.at_longest_tau {
            return TermResult::NotIdentified(format!(
                "the curve still falls at its longest τ ({} s): the minimum is beyond the record",
                compact(min.tau_s)
            ));
        }
        if min.tau_s < pts[a].tau_s * (1.0 - 1e-12) || min.tau_s > pts[b].tau_s * (1.0 + 1e-12) {
            return TermResult::NotIdentified(format!(
                "the Allan minimum (τ = {} s) lies outside the flat region τ {} … {} s",
                compact(min.tau_s),
                compact(pts[a].tau_s),
                compact(pts[b].tau_s)
            ));
        }
        return TermResult::Identified(Identified {
            value: min.adev / FLICKER_FACTOR,
            ci_low: min.ci_low / FLICKER_FACTOR,
            ci_high: min.ci_high / FLICKER_FACTOR,
            tau_min_s: pts[a].tau_s,
            tau_max_s: pts[b].tau_s,
            n_points: run.len(),
            line_c: min.adev,
            read_from_tau_s: min.tau_s,
        });
    }
    // Provisional: the line through the best-determined point; refined in
    // `refine` once every term is known.
    let c = best.adev / best.tau_s.powf(s);
    let value = kind.coefficient_from_line(c);
    TermResult::Identified(Identified {
        value,
        ci_low: value * best.ci_low / best.adev,
        ci_high: value * best.ci_high / best.adev,
        tau_min_s: pts[a].tau_s,
        tau_max_s: pts[b].tau_s,
        n_points: run.len(),
        line_c: c,
        read_from_tau_s: best.tau_s,
    })
}

/// Step 3 of the method: at each identified term's reading point p the
/// variance of the other identified terms' lines is subtracted,
/// `c_j² = (σ_p² − Σ_{k≠j} c_k² τ_p^{2s_k}) / τ_p^{2s_j}` (Gauss–Seidel,
/// to convergence; the flicker floor enters as a term of slope 0 read at
/// the Allan minimum). The interval is the point's χ² interval with the same
/// subtraction. The reported bias instability stays `σ_min / 0.664`.
fn refine(
    terms: &mut [(TermKind, TermResult)],
    pts: &[AllanPoint],
    minimum: Option<&AllanMinimum>,
) {
    struct T {
        idx: usize,
        slope: f64,
        tau: f64,
        var: f64,
        lo: f64,
        hi: f64,
        c2: f64,
    }
    let mut ts: Vec<T> = Vec::new();
    for (idx, (kind, r)) in terms.iter().enumerate() {
        let TermResult::Identified(i) = r else {
            continue;
        };
        let (tau, adev, lo, hi) = if *kind == TermKind::BiasInstability {
            match minimum {
                Some(m) => (m.tau_s, m.adev, m.ci_low, m.ci_high),
                None => continue,
            }
        } else {
            match pts.iter().find(|p| p.tau_s == i.read_from_tau_s) {
                Some(p) => (p.tau_s, p.adev, p.ci_low, p.ci_high),
                None => continue,
            }
        };
        let slope = kind.slope();
        ts.push(T {
            idx,
            slope,
            tau,
            var: adev * adev,
            lo: lo * lo,
            hi: hi * hi,
            c2: adev * adev / tau.powf(2.0 * slope),
        });
    }
    let other = |ts: &[T], j: usize| -> f64 {
        ts.iter()
            .enumerate()
            .filter(|(k, _)| *k != j)
            .map(|(_, t)| t.c2 * ts[j].tau.powf(2.0 * t.slope))
            .sum()
    };
    for _ in 0..100 {
        let mut change = 0.0f64;
        for j in 0..ts.len() {
            let o = other(&ts, j);
            let new = (ts[j].var - o).max(0.01 * ts[j].var) / ts[j].tau.powf(2.0 * ts[j].slope);
            change = change.max((new / ts[j].c2 - 1.0).abs());
            ts[j].c2 = new;
        }
        if change < 1e-12 {
            break;
        }
    }
    for j in 0..ts.len() {
        let (kind, r) = &mut terms[ts[j].idx];
        if *kind == TermKind::BiasInstability {
            continue;
        }
        let o = other(&ts, j);
        let scale = ts[j].tau.powf(ts[j].slope);
        let c = ts[j].c2.sqrt();
        let c_lo = (ts[j].lo - o).max(0.0).sqrt() / scale;
        let c_hi = (ts[j].hi - o).max(ts[j].c2 * scale * scale).sqrt() / scale;
        if let TermResult::Identified(i) = r {
            i.line_c = c;
            i.value = kind.coefficient_from_line(c);
            i.ci_low = kind.coefficient_from_line(c_lo);
            i.ci_high = kind.coefficient_from_line(c_hi);
        }
    }
}

/// Upper bound on a term's coefficient from the whole curve: every
/// component's variance is at most the total, so `c ≤ σ_hi(τ)/τ^s` at each
/// point (σ_hi the upper end of the interval); the smallest over the curve.
/// Used where a consumer (Kalibr) needs a number for a term the curve does
/// not show; always labelled as a bound.
pub fn upper_bound(kind: TermKind, curve: &AllanCurve) -> Option<f64> {
    curve
        .points
        .iter()
        .filter(|p| p.ci_high > 0.0 && p.ci_high.is_finite())
        .map(|p| kind.coefficient_from_line(p.ci_high / p.tau_s.powf(kind.slope())))
        .min_by(|a, b| a.total_cmp(b))
}
