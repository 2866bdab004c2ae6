//! Overlapping Allan deviation of IMU channels, computed from one running
//! (cumulative) sum per channel, with χ² confidence intervals and noise
//! identification.
//!
//! # Estimator
//! For a rate series `y_i` (i = 0..n−1, sample interval τ₀) the integrated
//! series is `θ_k = τ₀ Σ_{i<k} y_i` (k = 0..n, `L = n + 1` values). The
//! overlapping Allan variance at `τ = m τ₀` is (IEEE Std 952-1997 eq. C.2;
//! NIST SP 1065, Riley 2008, eq. 14; method (`docs/method.md`), "Allan deviation")
//!
//! ```text
//! σ²(τ) = Σ_{k=0}^{L−2m−1} (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 τ² (L − 2m))
//! ```
//!
//! `L − 2m` is the number of terms (`n_terms`). [`CumulativeSum`] stores
//! `θ_k/τ₀` as one `f64` per sample (the memory bound: 8 bytes per sample
//! and channel, no other per-sample storage), accumulated with Kahan
//! compensation after subtracting the channel's first sample (a constant
//! rate only adds a straight line to θ, which the second difference
//! removes exactly), so the running sum stays small and exact to about one
//! ulp however long the log.
//!
//! # Units
//! The accumulator holds the input in the unit it was read in; the
//! deviation is scaled to SI (rad/s for gyros, m/s² for accelerometers)
//! once, by [`ChannelScale`]. Increment inputs (rad or m/s per sample) are
//! rates times τ₀ and are divided by τ₀ at the same point.
//!
//! Sub-modules: [`edf`] (equivalent degrees of freedom and χ² intervals),
//! [`identify`] (noise terms from the slopes of the curve), [`crate::plot::allan`]
//! (log–log figure), [`kalibr`] (Kalibr `imu.yaml`).

pub mod analysis;
pub mod edf;
pub mod identify;
pub mod kalibr;
pub mod phase;
pub mod render;
pub mod report;

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// What a sensor channel outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputKind {
    /// A rate (angular rate or specific force) per sample.
    Rate,
    /// An increment per sample (angle in rad/deg, velocity in m/s): the
    /// rate integrated over one sample interval.
    Increment,
}

/// The physical quantity of a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sensor {
    /// Gyroscope: SI deviation in rad/s.
    Gyro,
    /// Accelerometer: SI deviation in m/s².
    Accel,
}

/// Streaming running sum of one channel: `θ_k/τ₀ = Σ_{i<k} (y_i − y_0)`.
///
/// One `f64` per sample is stored. Kahan compensation keeps the stored
/// values correct to about one ulp of their magnitude (Higham 2002, §4.3).
#[derive(Debug, Clone, Default)]
pub struct CumulativeSum {
    theta: Vec<f64>,
    offset: f64,
    sum: f64,
    comp: f64,
    min: f64,
    max: f64,
}

impl CumulativeSum {
    /// An empty accumulator.
    pub fn new() -> Self {
        CumulativeSum {
            theta: vec![0.0],
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            ..Default::default()
        }
    }

    /// An empty accumulator with room for `samples` samples.
    pub fn with_capacity(samples: usize) -> Self {
        let mut theta = Vec::with_capacity(samples.saturating_add(1));
        theta.push(0.0);
        CumulativeSum {
            theta,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            ..Default::default()
        }
    }

    /// Append one sample (finite; the reader guarantees it).
    #[inline]
    pub fn push(&mut self, y: f64) {
        if self.theta.len() == 1 {
            self.offset = y;
        }
        self.min = self.min.min(y);
        self.max = self.max.max(y);
        // Kahan–Babuška step on (y − offset).
        let x = (y - self.offset) - self.comp;
        let t = self.sum + x;
        self.comp = (t - self.sum) - x;
        self.sum = t;
        self.theta.push(t);
    }

    /// Number of samples pushed.
    pub fn samples(&self) -> usize {
        self.theta.len() - 1
    }

    /// The stored running sum `θ_k/τ₀`, `samples() + 1` values.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// True when every sample had the same value (or there are none).
    pub fn is_constant(&self) -> bool {
        self.samples() == 0 || self.min == self.max
    }

    /// Smallest and largest sample, in the input unit.
    pub fn range(&self) -> (f64, f64) {
        (self.min, self.max)
    }

    /// Release spare capacity (after the last push).
    pub fn shrink_to_fit(&mut self) {
        self.theta.shrink_to_fit();
    }
}

/// Accumulate `Σ (z − 2y + x)²` over equal-length slices into `acc`
/// (8 independent lanes, so the compiler vectorises; with `FMA` the
/// update is a fused multiply–add).
#[inline(always)]
fn kernel<const FMA: bool>(x: &[f64], y: &[f64], z: &[f64], acc: &mut [f64; 8]) {
    let n = x.len().min(y.len()).min(z.len());
    let full = n - n % 8;
    let (xc, xr) = x[..n].split_at(full);
    let (yc, yr) = y[..n].split_at(full);
    let (zc, zr) = z[..n].split_at(full);
    for ((a, b), c) in xc
        .chunks_exact(8)
        .zip(yc.chunks_exact(8))
        .zip(zc.chunks_exact(8))
    {
        for j in 0..8 {
            let d = (c[j] + a[j]) - 2.0 * b[j];
            acc[j] = if FMA {
                d.mul_add(d, acc[j])
            } else {
                acc[j] + d * d
            };
        }
    }
    for ((a, b), c) in xr.iter().zip(yr).zip(zr) {
        let d = (c + a) - 2.0 * b;
        acc[0] += d * d;
    }
}

/// Elements of k per cache block: three 32 KiB segments stay in L1/L2.
const BLOCK: usize = 4096;
/// Elements of k per parallel job (fixed, so results do not depend on
/// the number of threads).
const CHUNK: usize = 1 << 20;

/// Per-factor partial sums of squared second differences over
/// `k ∈ [k0, k1)` (and `k < L − 2m`), cache-blocked: for each block of
/// k, every factor (ascending) is processed, so the segment at offset 2m
/// loaded for m is still cached when it is the offset-m segment of 2m.
#[inline(always)]
fn chunk_sums_impl<const FMA: bool>(
    theta: &[f64],
    factors: &[usize],
    k0: usize,
    k1: usize,
) -> Vec<[f64; 8]> {
    let l = theta.len();
    let mut acc = vec![[0.0f64; 8]; factors.len()];
    let mut b0 = k0;
    while b0 < k1 {
        let b1 = (b0 + BLOCK).min(k1);
        for (j, &m) in factors.iter().enumerate() {
            if m == 0 || l <= 2 * m {
                continue;
            }
            let end = b1.min(l - 2 * m);
            if end <= b0 {
                continue;
            }
            kernel::<FMA>(
                &theta[b0..end],
                &theta[b0 + m..end + m],
                &theta[b0 + 2 * m..end + 2 * m],
                &mut acc[j],
            );
        }
        b0 = b1;
    }
    acc
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chunk_sums_avx2(theta: &[f64], factors: &[usize], k0: usize, k1: usize) -> Vec<[f64; 8]> {
    chunk_sums_impl::<true>(theta, factors, k0, k1)
}

/// [`chunk_sums_impl`] with AVX2+FMA when the CPU has them (checked at
/// run time), else the portable SSE2 build.
fn chunk_sums(theta: &[f64], factors: &[usize], k0: usize, k1: usize) -> Vec<[f64; 8]> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU features the function is compiled for were
            // detected just above.
            return unsafe { chunk_sums_avx2(theta, factors, k0, k1) };
        }
    }
    chunk_sums_impl::<false>(theta, factors, k0, k1)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel_avx2(x: &[f64], y: &[f64], z: &[f64], acc: &mut [f64; 8]) {
    kernel::<true>(x, y, z, acc)
}

/// One [`kernel`] call with the same instruction choice as [`chunk_sums`]
/// (AVX2+FMA when the CPU has them), so a spilled channel
/// ([`phase::chunk_sums_file`]) is summed bit for bit as in memory.
fn kernel_dispatch(x: &[f64], y: &[f64], z: &[f64], acc: &mut [f64; 8]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU features the function is compiled for were
            // detected just above.
            return unsafe { kernel_avx2(x, y, z, acc) };
        }
    }
    kernel::<false>(x, y, z, acc)
}

/// Sum of squared second differences `Σ_k (θ_{k+2m} − 2θ_{k+m} + θ_k)²`
/// over `k = 0..L−2m`, the core of the overlapping estimator (a plain
/// single-factor pass; [`oadev_many`] uses the cache-blocked, parallel
/// form). Returns `None` when `L ≤ 2m` (no terms).
pub fn sum_sq_second_diff(theta: &[f64], m: usize) -> Option<f64> {
    if m == 0 || theta.len() <= 2 * m {
        return None;
    }
    let n = theta.len() - 2 * m;
    let mut acc = [0.0f64; 8];
    kernel::<false>(
        &theta[..n],
        &theta[m..m + n],
        &theta[2 * m..2 * m + n],
        &mut acc,
    );
    Some(acc.iter().sum())
}

/// Overlapping Allan deviation at averaging factor `m` from a stored
/// running sum `θ/τ₀` (see [`CumulativeSum`]), in the unit of the rate
/// samples. Returns `(adev, n_terms)` or `None` without terms.
///
/// # Formula
/// `σ(mτ₀) = √(S / (2 (L − 2m))) / m`, `S` from [`sum_sq_second_diff`]
/// (τ₀ cancels because θ is stored divided by τ₀).
pub fn oadev_at(theta_over_tau0: &[f64], m: usize) -> Option<(f64, usize)> {
    let s = sum_sq_second_diff(theta_over_tau0, m)?;
    let n = theta_over_tau0.len() - 2 * m;
    Some(((s / (2.0 * n as f64)).sqrt() / m as f64, n))
}

/// The τ grid: which averaging factors `m` to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TauGrid {
    /// m = 1, 2, 4, 8, … (the default).
    Octave,
    /// m = 1, 2, 4, 10, 20, 40, 100, … (Stable32's "decade" spacing).
    Decade,
    /// `k` log-spaced values per decade, m = round(10^(i/k)), duplicates removed.
    PerDecade(u32),
}

impl std::str::FromStr for TauGrid {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let t = s.trim().to_ascii_lowercase();
        match t.as_str() {
            "octave" => Ok(TauGrid::Octave),
            "decade" => Ok(TauGrid::Decade),
            _ => {
                let num = t.strip_suffix("-per-decade").unwrap_or(&t);
                match num.parse::<u32>() {
                    Ok(k) if (1..=100).contains(&k) => Ok(TauGrid::PerDecade(k)),
                    _ => Err(format!(
                        "'{s}' is not a τ grid: expected octave, decade or N-per-decade (N = 1..100, e.g. 10-per-decade)"
                    )),
                }
            }
        }
    }
}

/// Largest averaging factor of the default grids for `samples` samples:
/// the record must hold at least three τ (m ≤ n/3), so every point has at
/// least two independent second differences. `0` when `samples < 3`.
pub fn max_averaging_factor(samples: usize) -> usize {
    samples / 3
}

/// The averaging factors of `grid` for a record of `samples` samples, up
/// to [`max_averaging_factor`], ascending and distinct.
pub fn averaging_factors(grid: TauGrid, samples: usize) -> Vec<usize> {
    let m_max = max_averaging_factor(samples);
    let mut out = Vec::new();
    if m_max == 0 {
        return out;
    }
    match grid {
        TauGrid::Octave => {
            let mut m = 1usize;
            while m <= m_max {
                out.push(m);
                m = match m.checked_mul(2) {
                    Some(v) => v,
                    None => break,
                };
            }
        }
        TauGrid::Decade => {
            let mut dec = 1usize;
            'outer: loop {
                for f in [1usize, 2, 4] {
                    let m = dec.saturating_mul(f);
                    if m > m_max {
                        break 'outer;
                    }
                    out.push(m);
                }
                dec = match dec.checked_mul(10) {
                    Some(v) => v,
                    None => break,
                };
            }
        }
        TauGrid::PerDecade(k) => {
            let mut i = 0u32;
            loop {
                let m = 10f64.powf(f64::from(i) / f64::from(k)).round() as usize;
                if m > m_max {
                    break;
                }
                if out.last() != Some(&m) {
                    out.push(m);
                }
                i += 1;
            }
        }
    }
    out
}

/// Number of worker threads: the machine's parallelism, at most `cap`.
pub fn default_threads(cap: usize) -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, cap.max(1))
}

/// Overlapping deviations of several channels at several averaging
/// factors. Work is split into fixed jobs (channel × chunk of 2²⁰ values
/// of k), shared by `threads` scoped threads through an atomic counter; each
/// job runs the cache-blocked kernel for all factors at once, and the
/// partial sums are added in job order, so the result does not depend on
/// the number of threads. `result[c][j]` belongs to `channels[c]` and
/// `factors[j]`; values are in the channels' input unit.
///
/// `progress` is called with the number of finished jobs out of
/// [`job_count`].
pub fn oadev_many(
    channels: &[&[f64]],
    factors: &[usize],
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<Vec<Option<(f64, usize)>>> {
    let stores: Vec<phase::Theta> = channels.iter().map(|c| phase::Theta::Memory(c)).collect();
    // In memory nothing can fail.
    oadev_stored(&stores, factors, threads, progress).unwrap_or_default()
}

/// Per channel, per averaging factor: `(deviation, n_terms)` or `None`.
pub type Deviations = Vec<Vec<Option<(f64, usize)>>>;

/// [`oadev_many`] over stored θ, in memory or spilled to a file
/// ([`phase::PhaseStore`]): the same jobs, the same kernel and the same
/// order of additions, so a spilled channel gives the same bits as in
/// memory.
///
/// # Errors
/// A spill file cannot be read (I/O).
pub fn oadev_stored(
    channels: &[phase::Theta],
    factors: &[usize],
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Deviations> {
    let mut sorted: Vec<usize> = factors.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let jobs: Vec<(usize, usize, usize)> = channels
        .iter()
        .enumerate()
        .flat_map(|(c, th)| {
            let n = th.len().saturating_sub(2);
            (0..n.div_ceil(CHUNK)).map(move |i| (c, i * CHUNK, ((i + 1) * CHUNK).min(n)))
        })
        .collect();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let threads = threads.clamp(1, jobs.len().max(1));
    type Part = (usize, Result<Vec<[f64; 8]>>);
    let collected: Vec<Vec<Part>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&(c, k0, k1)) = jobs.get(i) else {
                            break;
                        };
                        let part = match channels[c] {
                            phase::Theta::Memory(th) => Ok(chunk_sums(th, &sorted, k0, k1)),
                            phase::Theta::File(f, l) => {
                                phase::chunk_sums_file(f, l, &sorted, k0, k1)
                            }
                        };
                        let failed = part.is_err();
                        mine.push((i, part));
                        if failed {
                            // Stop this worker; the error is reported below.
                            next.store(jobs.len(), Ordering::Relaxed);
                            break;
                        }
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut partial: Vec<Option<Vec<[f64; 8]>>> = vec![None; jobs.len()];
    for (i, v) in collected.into_iter().flatten() {
        partial[i] = Some(v?);
    }
    let mut sums: Vec<Vec<[f64; 8]>> = channels
        .iter()
        .map(|_| vec![[0.0f64; 8]; sorted.len()])
        .collect();
    for (i, p) in partial.into_iter().enumerate() {
        let Some(p) = p else { continue };
        for (acc, part) in sums[jobs[i].0].iter_mut().zip(p) {
            for (a, b) in acc.iter_mut().zip(part) {
                *a += b;
            }
        }
    }
    Ok(channels
        .iter()
        .enumerate()
        .map(|(c, th)| {
            factors
                .iter()
                .map(|&m| {
                    if m == 0 || th.len() <= 2 * m {
                        return None;
                    }
                    let j = sorted.binary_search(&m).ok()?;
                    let s: f64 = sums[c][j].iter().sum();
                    let n = th.len() - 2 * m;
                    Some(((s / (2.0 * n as f64)).sqrt() / m as f64, n))
                })
                .collect()
        })
        .collect())
}

/// Number of jobs [`oadev_many`] splits `channels` into (for progress bars).
pub fn job_count(channels: &[&[f64]]) -> usize {
    channels
        .iter()
        .map(|th| th.len().saturating_sub(2).div_ceil(CHUNK))
        .sum()
}

/// Number of jobs [`oadev_stored`] splits `channels` into.
pub fn job_count_stored(channels: &[phase::Theta]) -> usize {
    channels
        .iter()
        .map(|th| th.len().saturating_sub(2).div_ceil(CHUNK))
        .sum()
}

/// How a channel's stored values become SI deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelScale {
    /// Multiply an input value by this to get SI units of the input
    /// (rad/s or m/s² for rates; rad or m/s for increments).
    pub to_si: f64,
    /// Rate or increment.
    pub kind: InputKind,
}

impl ChannelScale {
    /// Factor from a deviation of the stored values to SI rate units at
    /// sample interval `tau0_s`.
    pub fn deviation_factor(&self, tau0_s: f64) -> f64 {
        match self.kind {
            InputKind::Rate => self.to_si,
            InputKind::Increment => self.to_si / tau0_s,
        }
    }
}

/// One point of an Allan curve. Deviations in SI (rad/s or m/s²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AllanPoint {
    /// Averaging factor m (τ = m τ₀).
    pub m: usize,
    /// Averaging time τ, s.
    pub tau_s: f64,
    /// Overlapping Allan deviation, SI.
    pub adev: f64,
    /// Lower end of the confidence interval, SI.
    pub ci_low: f64,
    /// Upper end of the confidence interval, SI.
    pub ci_high: f64,
    /// Number of terms (overlapping second differences), `L − 2m`.
    pub n_terms: usize,
    /// Equivalent degrees of freedom used for the interval.
    pub edf: f64,
    /// Noise type assumed for the EDF (from the local slope).
    pub noise: edf::NoiseType,
}

/// The Allan curve of one channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AllanCurve {
    /// Sample interval τ₀, s.
    pub tau0_s: f64,
    /// Number of samples n.
    pub samples: usize,
    /// Confidence level of the intervals (e.g. 0.683).
    pub confidence: f64,
    /// The points, ascending τ.
    pub points: Vec<AllanPoint>,
}

impl AllanCurve {
    /// Build the curve from raw deviations (`(m, adev_si, n_terms)`,
    /// ascending m): assign each point a noise type from the local slope,
    /// its EDF (SP 1065 Table 5) and its χ² interval at `confidence`.
    pub fn from_deviations(
        tau0_s: f64,
        samples: usize,
        raw: &[(usize, f64, usize)],
        confidence: f64,
    ) -> Result<AllanCurve> {
        if !(0.0 < confidence && confidence < 1.0) {
            return Err(Error::Computation(format!(
                "confidence level {confidence} must lie strictly between 0 and 1"
            )));
        }
        let taus: Vec<f64> = raw.iter().map(|r| r.0 as f64 * tau0_s).collect();
        let devs: Vec<f64> = raw.iter().map(|r| r.1).collect();
        let slopes = identify::local_slopes(&taus, &devs);
        let phase_points = samples + 1;
        let points = raw
            .iter()
            .zip(taus.iter().zip(&slopes))
            .map(|(&(m, adev, n_terms), (&tau_s, &slope))| {
                let noise = edf::NoiseType::from_adev_slope(slope);
                let e = edf::edf_overlapping(noise, phase_points, m);
                let (lo, hi) = edf::chi2_interval(adev, e, confidence);
                AllanPoint {
                    m,
                    tau_s,
                    adev,
                    ci_low: lo,
                    ci_high: hi,
                    n_terms,
                    edf: e,
                    noise,
                }
            })
            .collect();
        Ok(AllanCurve {
            tau0_s,
            samples,
            confidence,
            points,
        })
    }
}

/// Overlapping Allan curve of one in-memory rate series (SI or any unit;
/// the result is in the same unit), on `grid`. A convenience for tests and
/// library users; the CLI streams through [`CumulativeSum`].
///
/// # Errors
/// Fewer than three samples (shorter than 3 τ₀), a non-finite sample, or
/// a non-positive τ₀.
///
/// # Examples
/// ```
/// use strapcal::allan::{oadev_series, TauGrid};
/// // Alternating ±1: every second difference of θ is ±2, so σ(τ₀) = √(4/2).
/// let y: Vec<f64> = (0..1000).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
/// let c = oadev_series(&y, 1.0, TauGrid::Octave, 0.683).unwrap();
/// assert!((c.points[0].adev - 2f64.sqrt()).abs() < 1e-12);
/// ```
pub fn oadev_series(y: &[f64], tau0_s: f64, grid: TauGrid, confidence: f64) -> Result<AllanCurve> {
    if !(tau0_s.is_finite() && tau0_s > 0.0) {
        return Err(Error::Computation(format!(
            "sample interval {tau0_s} s must be positive"
        )));
    }
    if y.len() < 3 {
        return Err(Error::Computation(format!(
            "{} sample(s): the Allan deviation needs a record of at least 3 τ₀ (3 samples)",
            y.len()
        )));
    }
    let mut cs = CumulativeSum::with_capacity(y.len());
    for (i, &v) in y.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::Computation(format!("sample {i} is not finite")));
        }
        cs.push(v);
    }
    let factors = averaging_factors(grid, y.len());
    let raw: Vec<(usize, f64, usize)> = factors
        .iter()
        .filter_map(|&m| oadev_at(cs.theta(), m).map(|(d, n)| (m, d, n)))
        .collect();
    AllanCurve::from_deviations(tau0_s, y.len(), &raw, confidence)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids() {
        assert_eq!(
            averaging_factors(TauGrid::Octave, 100),
            vec![1, 2, 4, 8, 16, 32]
        );
        assert_eq!(
            averaging_factors(TauGrid::Decade, 1000),
            vec![1, 2, 4, 10, 20, 40, 100, 200]
        );
        assert_eq!(
            averaging_factors(TauGrid::PerDecade(2), 100),
            vec![1, 3, 10, 32]
        );
        assert!(averaging_factors(TauGrid::Octave, 2).is_empty());
        assert_eq!(averaging_factors(TauGrid::Octave, 3), vec![1]);
        assert_eq!(
            "10-per-decade".parse::<TauGrid>(),
            Ok(TauGrid::PerDecade(10))
        );
        assert_eq!("5".parse::<TauGrid>(), Ok(TauGrid::PerDecade(5)));
        assert!("weekly".parse::<TauGrid>().is_err());
    }

    #[test]
    fn direct_formula_matches_vectorised_sum() {
        // Straight evaluation of the defining sum (method (`docs/method.md`)) on a small
        // deterministic series.
        let y: Vec<f64> = (0..203)
            .map(|i| ((i * 7919) % 101) as f64 * 0.01 - 0.3)
            .collect();
        let mut theta = vec![0.0];
        for v in &y {
            let last = *theta.last().unwrap();
            theta.push(last + v);
        }
        let mut cs = CumulativeSum::new();
        y.iter().for_each(|&v| cs.push(v));
        for m in [1usize, 2, 3, 5, 17, 50, 67] {
            let l = theta.len();
            let s: f64 = (0..l - 2 * m)
                .map(|k| (theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k]).powi(2))
                .sum();
            let direct = (s / (2.0 * (m * m) as f64 * (l - 2 * m) as f64)).sqrt();
            let (got, n) = oadev_at(cs.theta(), m).unwrap();
            assert_eq!(n, l - 2 * m);
            assert!((got - direct).abs() <= 1e-12 * direct, "m={m}");
        }
        assert!(oadev_at(cs.theta(), 102).is_none());
    }

    #[test]
    fn many_matches_single() {
        let y: Vec<f64> = (0..5000).map(|i| ((i * 31) % 17) as f64).collect();
        let mut cs = CumulativeSum::new();
        y.iter().for_each(|&v| cs.push(v));
        let f = averaging_factors(TauGrid::Octave, y.len());
        let r = oadev_many(&[cs.theta(), cs.theta()], &f, 2, &|_| {});
        for (j, &m) in f.iter().enumerate() {
            let (a, n) = r[0][j].unwrap();
            let (b, nb) = oadev_at(cs.theta(), m).unwrap();
            assert_eq!(n, nb);
            assert!((a - b).abs() <= 1e-12 * b, "m={m}");
            assert_eq!(r[1][j], r[0][j]);
        }
        // Independent of the thread count, across several chunks.
        let y: Vec<f64> = (0..3 * CHUNK + 17).map(|i| ((i * 7) % 23) as f64).collect();
        let mut cs = CumulativeSum::new();
        y.iter().for_each(|&v| cs.push(v));
        let f = averaging_factors(TauGrid::Octave, y.len());
        let one = oadev_many(&[cs.theta()], &f, 1, &|_| {});
        let two = oadev_many(&[cs.theta()], &f, 2, &|_| {});
        assert_eq!(one, two);
        for (j, &m) in f.iter().enumerate() {
            let (b, _) = oadev_at(cs.theta(), m).unwrap();
            assert!((one[0][j].unwrap().0 - b).abs() <= 1e-11 * b, "m={m}");
        }
    }
}
