//! Static-interval detection in a continuous IMU log, and matching of the
//! detected intervals to a procedure's sequence of steps.
//!
//! Works on SI rates (gyro rad/s, accelerometer m/s², body frame) and can
//! be used without a manifest ([`static_intervals_from_samples`]).
//!
//! # Method
//! 1. The log is cut into blocks of `block_s` seconds (default 0.25 s);
//!    per block and channel the mean and variance are kept ([`BlockStats`],
//!    `O(N / block length)` memory, 104 bytes per block).
//! 2. *Quiet blocks.* For each triad the block's noise level is the root
//!    sum of the three axis variances, `s = √(σx² + σy² + σz²)`. The noise
//!    floor is the `floor_quantile` (default 20 %) quantile of `s` over the
//!    whole log — a calibration log is mostly static, so this is the sensor
//!    noise at rest — or, with `init_rest_s`, the median of `s` over the
//!    whole blocks of the log's first `init_rest_s` seconds, which the user
//!    declares to be at rest (the initialization period of Tedaldi, Pretto
//!    & Menegatti 2014, §IV-A, whose variance sets imu_tk's threshold; here
//!    the block median, robust to a bump in it). A warning says so when the
//!    first hold found covers less than 90 % of that rest. A block is quiet when
//!    `s ≤ std_factor · floor + abs floor` for the accelerometer and (when
//!    present) the gyro; defaults `std_factor = 3`, abs floors 1e-3 m/s²
//!    and 1e-4 rad/s (guard against quantised, zero-variance logs).
//! 3. *Stable mean.* Consecutive quiet blocks form one interval while each
//!    block's mean stays within a tolerance of the interval's running mean:
//!    `|m_block − m_interval| ≤ max(mean_tol_sigmas · floor / √L, abs)`,
//!    with `L` samples per block, `mean_tol_sigmas = 8`, abs = 0.01 m/s²
//!    (≈ 1 mrad of tilt) for the accelerometer and 0.05 °/s for the gyro.
//!    This splits an interval when the IMU turns slowly without vibrating
//!    (e.g. a smooth turn about the vertical seen only as a tilt change by
//!    the accelerometer).
//! 4. Two intervals separated by at most `merge_gap_s` (1.5 s: a bump, a
//!    burst of vibration) are merged when their means agree within the
//!    tolerances above and the gyro turned by less than 2° in between.
//!    Then intervals shorter than `min_static_s` are dropped (manifest
//!    `[detect] min_dwell_s`; default [`FREE_MIN_DWELL_S`] = 1 s for free
//!    positions, [`TABLE_MIN_DWELL_S`] = 2 s for a table procedure, where a
//!    pause inside a hand turn must not cut the turn in two). The
//!    face of each interval is the body axis closest to the mean specific
//!    force ([`Face::closest_to`]); `off_face_deg` is the angle between the
//!    two.
//! 5. *Motions* are the gaps between consecutive static intervals (and
//!    before the first / after the last); for each the gyro output is
//!    integrated (`Σ ω·Δt`) to an angle vector.
//! 6. *Rejected holds* ([`RejectedHold`], [`RejectReason`]): stretches of
//!    quiet blocks cut only by the stable-mean test, none of whose pieces
//!    was kept: `drifting` when the stretch lasts `min_static_s`, else
//!    `too_short` when it lasts [`MIN_REPORTED_HOLD_S`] (0.5 s); and, with
//!    a gyro, stretches of at least `min_static_s` where the accelerometer
//!    alone was quiet and steady but the kept intervals cover less than
//!    half of it (`gyro_moving`: a turn about the direction of gravity).
//!    Rejections never change the intervals kept.
//!
//! # Matching to a procedure ([`match_procedure`])
//! An order-preserving alignment (dynamic programming) of the procedure's
//! steps to the detected items: a static step takes a static interval of
//! its face (within 25° of it), a turn takes a motion whose integrated
//! angle has its largest component about the turn's axis, with the turn's
//! sign and within ±35 % of its angle. Unmatched detected items (rests
//! between moves) are skipped. Among the valid alignments the one with the
//! largest total static duration wins (long dwells over short rests).
//! Rate segments cannot be located automatically (give explicit ranges).

// Channel-indexed numerics read best with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::dataset::accumulate::{Moments, RunningMoments, CHANNELS};
use crate::dataset::procedure::{Procedure, Step};
use crate::error::{Error, Location, Result};
use crate::geo::frames::Face;
use crate::io::number_format::fixed;
use nalgebra::Vector3;
use serde::Serialize;

/// Detector parameters (see the module documentation for their meaning).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetectParams {
    /// Block length, s.
    pub block_s: f64,
    /// Minimum static interval duration, s.
    pub min_static_s: f64,
    /// Quiet-block threshold in units of the noise floor.
    pub std_factor: f64,
    /// Quantile of the block noise level taken as the noise floor.
    pub floor_quantile: f64,
    /// Mean-stability tolerance in standard errors of a block mean.
    pub mean_tol_sigmas: f64,
    /// Absolute floor of the accelerometer mean tolerance, m/s².
    pub accel_mean_tol_m_s2: f64,
    /// Absolute floor of the gyro mean tolerance, rad/s.
    pub gyro_mean_tol_rad_s: f64,
    /// Absolute addition to the accelerometer quiet threshold, m/s².
    pub accel_std_abs_m_s2: f64,
    /// Absolute addition to the gyro quiet threshold, rad/s.
    pub gyro_std_abs_rad_s: f64,
    /// Two intervals separated by at most this much (a bump, a glitch) are
    /// merged when their means agree and the gyro turned less than
    /// `merge_max_angle_rad` in between, s.
    pub merge_gap_s: f64,
    /// Largest gyro angle over a merged gap, rad.
    pub merge_max_angle_rad: f64,
    /// The log starts at rest for this long, s: the noise floor is the
    /// median block noise of that interval instead of the
    /// `floor_quantile` quantile over the whole log (`None`: quantile).
    pub init_rest_s: Option<f64>,
}

/// Default shortest hold of a free-positions recording, s (`[detect]
/// min_dwell_s`): about imu_tk's 100-sample intervals at 100 Hz (Tedaldi,
/// Pretto & Menegatti 2014 average each static interval over at least
/// 100 samples).
pub const FREE_MIN_DWELL_S: f64 = 1.0;
/// Default shortest static interval matched to a table procedure, s: a
/// pause inside a hand turn must not cut the turn into two motions.
pub const TABLE_MIN_DWELL_S: f64 = 2.0;
/// Shortest isolated quiet stretch reported as a rejected hold, s (shorter
/// ones are not holds anyone made: single quiet blocks in a motion).
pub const MIN_REPORTED_HOLD_S: f64 = 0.5;

impl Default for DetectParams {
    fn default() -> Self {
        DetectParams {
            block_s: 0.25,
            min_static_s: TABLE_MIN_DWELL_S,
            std_factor: 3.0,
            floor_quantile: 0.2,
            mean_tol_sigmas: 8.0,
            accel_mean_tol_m_s2: 0.01,
            gyro_mean_tol_rad_s: 0.05f64.to_radians(),
            accel_std_abs_m_s2: 1e-3,
            gyro_std_abs_rad_s: 1e-4,
            merge_gap_s: 1.5,
            merge_max_angle_rad: 2f64.to_radians(),
            init_rest_s: None,
        }
    }
}

impl DetectParams {
    /// The defaults for free positions (hand-held holds): holds down to
    /// [`FREE_MIN_DWELL_S`].
    pub fn free_positions() -> Self {
        DetectParams {
            min_static_s: FREE_MIN_DWELL_S,
            ..DetectParams::default()
        }
    }
}

/// Per-block statistics of a log.
#[derive(Debug, Clone, Default)]
pub struct BlockStats {
    /// Samples per block (the last block may be shorter).
    pub block_len: u64,
    /// Sample interval, s.
    pub dt_s: f64,
    /// Whether the gyro channels are present.
    pub gyro: bool,
    /// The blocks in time order.
    pub blocks: Vec<Moments>,
}

impl BlockStats {
    /// Total number of samples.
    pub fn samples(&self) -> u64 {
        self.blocks.iter().map(|b| b.n).sum()
    }
    /// Merged moments of blocks `[b0, b1)`.
    pub fn merged(&self, b0: usize, b1: usize) -> Moments {
        let mut m = Moments::default();
        for b in &self.blocks[b0..b1] {
            m.merge(b);
        }
        m
    }
}

/// Builds [`BlockStats`] one sample at a time.
#[derive(Debug, Clone)]
pub struct BlockBuilder {
    stats: BlockStats,
    sums: RunningMoments,
}

impl BlockBuilder {
    /// A builder for samples at `rate_hz`; `gyro` says whether channels
    /// 0–2 carry gyro data.
    pub fn new(rate_hz: f64, gyro: bool, params: &DetectParams) -> Self {
        let block_len = ((params.block_s * rate_hz).round() as u64).max(4);
        BlockBuilder {
            stats: BlockStats {
                block_len,
                dt_s: 1.0 / rate_hz,
                gyro,
                blocks: Vec::new(),
            },
            sums: RunningMoments::new(),
        }
    }
    /// Add one sample `[ωx, ωy, ωz, fx, fy, fz]` (rad/s, m/s²).
    #[inline]
    pub fn push(&mut self, x: &[f64; CHANNELS]) {
        self.sums.push(x);
        if self.sums.count() == self.stats.block_len {
            self.close();
        }
    }
    fn close(&mut self) {
        if self.sums.count() == 0 {
            return;
        }
        self.stats.blocks.push(self.sums.moments());
        self.sums.clear();
    }
    /// Finish (the last partial block is kept).
    pub fn finish(mut self) -> BlockStats {
        self.close();
        self.stats
    }
}

/// A detected static interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticInterval {
    /// First sample, 0-based.
    pub start: u64,
    /// One past the last sample.
    pub end: u64,
    /// The face up (closest body axis to the mean specific force).
    pub face: Face,
    /// Angle between the mean specific force and the face's axis, degrees.
    pub off_face_deg: f64,
    /// Mean specific force, m/s².
    pub mean_f_m_s2: [f64; 3],
    /// Mean gyro output, rad/s (when the gyro is present).
    pub mean_omega_rad_s: Option<[f64; 3]>,
    #[serde(skip)]
    block_range: (usize, usize),
}

impl StaticInterval {
    /// Its block range `[b0, b1)` in the [`BlockStats`].
    pub fn blocks(&self) -> (usize, usize) {
        self.block_range
    }
}

/// A motion: the samples between two static intervals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Motion {
    /// First sample, 0-based.
    pub start: u64,
    /// One past the last sample.
    pub end: u64,
    /// Gyro output integrated over the motion, rad (when present).
    pub integrated_angle_rad: Option<[f64; 3]>,
    #[serde(skip)]
    block_range: (usize, usize),
}

/// Why a candidate hold was not kept ([`RejectedHold`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// Quiet with a steady mean, but shorter than `min_static_s`.
    TooShort,
    /// Quiet for at least `min_static_s`, but its mean kept moving: the
    /// stable-mean test cut it into pieces each shorter than the minimum
    /// (a slow motion, or a hold that sagged).
    Drifting,
    /// The accelerometer was quiet and steady for at least `min_static_s`
    /// but the gyro was not (a turn about the direction of gravity).
    GyroMoving,
}

impl RejectReason {
    /// A short phrase for messages.
    pub fn phrase(self) -> &'static str {
        match self {
            RejectReason::TooShort => "too short",
            RejectReason::Drifting => "mean drifting",
            RejectReason::GyroMoving => "gyro turning",
        }
    }
}

/// A stretch that looked like a hold but was not kept as a static interval.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RejectedHold {
    /// First sample, 0-based.
    pub start: u64,
    /// One past the last sample.
    pub end: u64,
    /// Its duration, s.
    pub duration_s: f64,
    /// Why it was rejected.
    pub reason: RejectReason,
    /// Change of the accelerometer mean across it (first to last piece),
    /// m/s² (`Drifting`; 0 otherwise).
    pub accel_drift_m_s2: f64,
    /// |mean gyro output| over it, rad/s (when the gyro is present).
    pub rate_norm_rad_s: Option<f64>,
}

impl RejectedHold {
    /// One line for a warning: where, how long, why.
    pub fn describe(&self, dt_s: f64, min_static_s: f64) -> String {
        let t0 = self.start as f64 * dt_s;
        let t1 = self.end as f64 * dt_s;
        let why = match self.reason {
            RejectReason::TooShort => {
                format!(
                    "too short, {} s < min_dwell_s {min_static_s} s",
                    fixed(self.duration_s, 2)
                )
            }
            RejectReason::Drifting => format!(
                "mean drifting, the accelerometer moved {} m/s² over {} s",
                fixed(self.accel_drift_m_s2, 3),
                fixed(self.duration_s, 2)
            ),
            RejectReason::GyroMoving => format!(
                "gyro turning at {} °/s while the accelerometer was still",
                fixed(self.rate_norm_rad_s.unwrap_or(0.0).to_degrees(), 2)
            ),
        };
        format!("{t0}–{t1} s ({why})", t0 = fixed(t0, 2), t1 = fixed(t1, 2))
    }
}

/// Where the quiet thresholds came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseFloorSource {
    /// `"quantile"` (the `floor_quantile` quantile of the block noise over
    /// the whole log) or `"initial_rest"` (the median block noise over the
    /// first `init_rest_s`).
    pub method: &'static str,
    /// The initial rest used, s (`initial_rest`).
    pub init_rest_s: Option<f64>,
    /// Blocks the floor was taken from.
    pub blocks: usize,
    /// Quiet threshold of the accelerometer block noise, m/s².
    pub accel_threshold_m_s2: f64,
    /// Quiet threshold of the gyro block noise, rad/s (when present).
    pub gyro_threshold_rad_s: Option<f64>,
}

/// The detector's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// Static intervals in time order.
    pub statics: Vec<StaticInterval>,
    /// Motions in time order (gaps between, before and after the statics).
    pub motions: Vec<Motion>,
    /// Accelerometer noise floor (block `√Σσ²`), m/s².
    pub accel_floor_m_s2: f64,
    /// Gyro noise floor, rad/s (when present).
    pub gyro_floor_rad_s: Option<f64>,
    /// How the floors and thresholds were found.
    pub floor: NoiseFloorSource,
    /// Candidate holds not kept, in time order, with the reason.
    pub rejected: Vec<RejectedHold>,
    /// The detector's own warnings (an initial rest that was not at rest).
    pub warnings: Vec<String>,
    /// Samples per block.
    pub block_len: u64,
    /// Sample interval, s.
    pub dt_s: f64,
    /// Parameters used.
    pub params: DetectParams,
}

fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    v[i]
}

fn triad_noise(m: &Moments, first: usize) -> f64 {
    if m.n < 2 {
        return 0.0;
    }
    let d = (m.n - 1) as f64;
    (first..first + 3).map(|c| m.m2[c] / d).sum::<f64>().sqrt()
}

fn dist(a: &[f64; CHANNELS], b: &[f64; CHANNELS], first: usize) -> f64 {
    (first..first + 3)
        .map(|c| (a[c] - b[c]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A run of quiet blocks with a stable mean, `[b0, b1)`; `split_after`:
/// it ended because the next quiet block's mean differed (not because the
/// next block was noisy).
#[derive(Debug, Clone, Copy)]
struct Run {
    b0: usize,
    b1: usize,
    split_after: bool,
}

/// Grow runs of blocks that pass `quiet`, cut where a block's mean leaves
/// the run's running mean (`stable`).
fn grow_runs(
    blocks: &[Moments],
    quiet: impl Fn(&Moments) -> bool,
    stable: impl Fn(&Moments, &Moments) -> bool,
) -> Vec<Run> {
    let mut runs = Vec::new();
    let mut cur: Option<(usize, Moments)> = None;
    for (i, b) in blocks.iter().enumerate() {
        if quiet(b) {
            if let Some((start, m)) = cur.as_mut() {
                if stable(b, m) {
                    m.merge(b);
                    continue;
                }
                runs.push(Run {
                    b0: *start,
                    b1: i,
                    split_after: true,
                });
            }
            cur = Some((i, *b));
        } else if let Some((start, _)) = cur.take() {
            runs.push(Run {
                b0: start,
                b1: i,
                split_after: false,
            });
        }
    }
    if let Some((start, _)) = cur {
        runs.push(Run {
            b0: start,
            b1: blocks.len(),
            split_after: false,
        });
    }
    runs
}

/// The noise floor of the quiet test and the gates derived from it.
struct Gates {
    /// Floor of the accelerometer's (and gyro's) triad noise, SI.
    floor_a: f64,
    floor_g: f64,
    /// How the floor was found (`initial_rest` or `quantile`).
    method: &'static str,
    /// Blocks the floor was taken from.
    floor_blocks: usize,
    /// Whole blocks of the initial rest, when it gave the floor.
    rest_blocks: Option<usize>,
    /// Quiet thresholds of a block's triad noise, SI.
    thr_a: f64,
    thr_g: f64,
    /// Stable-mean tolerances, SI.
    tol_a: f64,
    tol_g: f64,
}

impl Gates {
    /// The floor from the initial rest (whole blocks inside
    /// `[0, init_rest_s)`) when given, else a quantile of the full blocks;
    /// thresholds `std_factor` × floor + absolute, tolerances
    /// `mean_tol_sigmas` × floor / √L (at least the absolute ones).
    fn new(stats: &BlockStats, params: &DetectParams, block_s: f64) -> Gates {
        let blocks = &stats.blocks;
        let full: Vec<&Moments> = blocks.iter().filter(|b| b.n == stats.block_len).collect();
        // The initial rest: whole blocks inside [0, init_rest_s).
        let rest_blocks = params
            .init_rest_s
            .map(|t| ((t / block_s).floor() as usize).min(blocks.len()))
            .filter(|&n| n > 0 && blocks[..n].iter().any(|b| b.n == stats.block_len));
        let (floor_a, floor_g, method, floor_blocks) = match rest_blocks {
            Some(n) => {
                let rest: Vec<&Moments> = blocks[..n]
                    .iter()
                    .filter(|b| b.n == stats.block_len)
                    .collect();
                (
                    quantile(rest.iter().map(|b| triad_noise(b, 3)).collect(), 0.5),
                    quantile(rest.iter().map(|b| triad_noise(b, 0)).collect(), 0.5),
                    "initial_rest",
                    rest.len(),
                )
            }
            None => (
                quantile(
                    full.iter().map(|b| triad_noise(b, 3)).collect(),
                    params.floor_quantile,
                ),
                quantile(
                    full.iter().map(|b| triad_noise(b, 0)).collect(),
                    params.floor_quantile,
                ),
                "quantile",
                full.len(),
            ),
        };
        let thr_a = params.std_factor * floor_a + params.accel_std_abs_m_s2;
        let thr_g = params.std_factor * floor_g + params.gyro_std_abs_rad_s;
        let sqrt_l = (stats.block_len as f64).sqrt();
        let tol_a = (params.mean_tol_sigmas * floor_a / sqrt_l).max(params.accel_mean_tol_m_s2);
        let tol_g = (params.mean_tol_sigmas * floor_g / sqrt_l).max(params.gyro_mean_tol_rad_s);
        Gates {
            floor_a,
            floor_g,
            method,
            floor_blocks,
            rest_blocks,
            thr_a,
            thr_g,
            tol_a,
            tol_g,
        }
    }
}

/// Detect static intervals from per-block statistics.
///
/// Steps: the noise floor and gates (`Gates::new`), runs of quiet blocks
/// with a stable mean (`grow_runs`), short glitches merged
/// (`merge_glitches`), the runs long enough kept as statics
/// (`static_of_run`), the rejected holds (`rejected_holds`), the
/// initial-rest check (`initial_rest_warning`) and the motions between
/// the statics (`motions_between`).
pub fn static_intervals(stats: &BlockStats, params: &DetectParams) -> Detection {
    let blocks = &stats.blocks;
    let block_s = stats.block_len as f64 * stats.dt_s;
    let gates = Gates::new(stats, params, block_s);
    let (thr_a, thr_g, tol_a, tol_g) = (gates.thr_a, gates.thr_g, gates.tol_a, gates.tol_g);
    let quiet_a = |b: &Moments| b.n >= 2 && triad_noise(b, 3) <= thr_a;
    let quiet = |b: &Moments| quiet_a(b) && (!stats.gyro || triad_noise(b, 0) <= thr_g);
    let stable_a = |b: &Moments, m: &Moments| dist(&b.mean, &m.mean, 3) <= tol_a;
    let stable = |b: &Moments, m: &Moments| {
        stable_a(b, m) && (!stats.gyro || dist(&b.mean, &m.mean, 0) <= tol_g)
    };
    // Grow intervals of quiet blocks with a stable mean.
    let runs = grow_runs(blocks, quiet, stable);
    // Merge runs separated by short glitches when nothing changed.
    let runs = merge_glitches(runs, stats, params, &gates, block_s);
    // Sample offsets of blocks.
    let mut offset = Vec::with_capacity(blocks.len() + 1);
    let mut acc = 0u64;
    offset.push(0);
    for b in blocks {
        acc += b.n;
        offset.push(acc);
    }
    let min_samples = ((params.min_static_s / stats.dt_s).ceil() as u64).max(1);
    let long_enough = |b0: usize, b1: usize| offset[b1] - offset[b0] >= min_samples;
    let statics: Vec<StaticInterval> = runs
        .iter()
        .filter(|r| long_enough(r.b0, r.b1))
        .map(|r| static_of_run(stats, r, &offset))
        .collect();
    let rejected = rejected_holds(stats, &runs, &statics, &offset, min_samples, |bs| {
        grow_runs(bs, quiet_a, stable_a)
    });
    let warnings: Vec<String> = initial_rest_warning(&gates, params, &statics, block_s)
        .into_iter()
        .collect();
    let motions = motions_between(stats, &statics, &offset);
    Detection {
        statics,
        motions,
        accel_floor_m_s2: gates.floor_a,
        gyro_floor_rad_s: stats.gyro.then_some(gates.floor_g),
        floor: NoiseFloorSource {
            method: gates.method,
            init_rest_s: gates.rest_blocks.and(params.init_rest_s),
            blocks: gates.floor_blocks,
            accel_threshold_m_s2: thr_a,
            gyro_threshold_rad_s: stats.gyro.then_some(thr_g),
        },
        rejected,
        warnings,
        block_len: stats.block_len,
        dt_s: stats.dt_s,
        params: *params,
    }
}

/// Merge runs separated by at most `merge_gap_s` of glitch when nothing
/// changed: the same means on both sides, and (with a gyro) an angle
/// turned during the gap of at most `merge_max_angle_rad`.
fn merge_glitches(
    runs: Vec<Run>,
    stats: &BlockStats,
    params: &DetectParams,
    gates: &Gates,
    block_s: f64,
) -> Vec<Run> {
    let (tol_a, tol_g) = (gates.tol_a, gates.tol_g);
    let max_gap_blocks = (params.merge_gap_s / block_s).floor() as usize;
    let mut merged_runs: Vec<Run> = Vec::new();
    for run in runs {
        if let Some(last) = merged_runs.last_mut() {
            let gap = run.b0 - last.b1;
            if gap <= max_gap_blocks {
                let a = stats.merged(last.b0, last.b1);
                let b = stats.merged(run.b0, run.b1);
                let g = stats.merged(last.b1, run.b0);
                let angle = (0..3)
                    .map(|c| (g.mean[c] * g.n as f64 * stats.dt_s).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let same = dist(&a.mean, &b.mean, 3) <= tol_a
                    && (!stats.gyro
                        || (dist(&a.mean, &b.mean, 0) <= tol_g
                            && angle <= params.merge_max_angle_rad));
                if same {
                    last.b1 = run.b1;
                    last.split_after = run.split_after;
                    continue;
                }
            }
        }
        merged_runs.push(run);
    }
    merged_runs
}

/// The static interval of a kept run: its means, the face closest to its
/// specific force and the angle between the two, degrees.
fn static_of_run(stats: &BlockStats, r: &Run, offset: &[u64]) -> StaticInterval {
    let (b0, b1) = (r.b0, r.b1);
    let (start, end) = (offset[b0], offset[b1]);
    let m = stats.merged(b0, b1);
    let f = Vector3::new(m.mean[3], m.mean[4], m.mean[5]);
    let face = Face::closest_to(&f);
    let axis = face.axis.unit() * if face.up { 1.0 } else { -1.0 };
    let off = if f.norm() > 0.0 {
        (f.dot(&axis) / f.norm())
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    } else {
        90.0
    };
    StaticInterval {
        start,
        end,
        face,
        off_face_deg: off,
        mean_f_m_s2: [m.mean[3], m.mean[4], m.mean[5]],
        mean_omega_rad_s: stats.gyro.then_some([m.mean[0], m.mean[1], m.mean[2]]),
        block_range: (b0, b1),
    }
}

/// With an initial rest, it must be one hold from the start: else the
/// quiet threshold came from a moving interval, and the warning says so.
fn initial_rest_warning(
    gates: &Gates,
    params: &DetectParams,
    statics: &[StaticInterval],
    block_s: f64,
) -> Option<String> {
    let (Some(n), Some(t)) = (gates.rest_blocks, params.init_rest_s) else {
        return None;
    };
    let covered = statics
        .iter()
        .find(|s| s.block_range.0 <= 1)
        .map_or(0, |s| s.block_range.1.min(n) - s.block_range.0);
    ((covered as f64) < 0.9 * n as f64).then(|| {
        format!(
            "init_rest_s = {t} s: the first hold found covers {} s of it (expected the whole initial rest at rest): the quiet threshold was taken from an interval with motion; shorten init_rest_s to the rest the recording starts with",
            fixed(covered as f64 * block_s, 1)
        )
    })
}

/// The motions: the gaps before, between and after the statics, each with
/// its integrated angle (rad, with a gyro).
fn motions_between(stats: &BlockStats, statics: &[StaticInterval], offset: &[u64]) -> Vec<Motion> {
    let blocks = &stats.blocks;
    let mut motions = Vec::new();
    let mut prev = 0usize;
    let mut gaps: Vec<(usize, usize)> = Vec::new();
    for s in statics {
        gaps.push((prev, s.block_range.0));
        prev = s.block_range.1;
    }
    gaps.push((prev, blocks.len()));
    for (b0, b1) in gaps {
        if b1 <= b0 {
            continue;
        }
        let angle = stats.gyro.then(|| {
            let mut a = [0.0; 3];
            for b in &blocks[b0..b1] {
                for (c, v) in a.iter_mut().enumerate() {
                    *v += b.mean[c] * b.n as f64 * stats.dt_s;
                }
            }
            a
        });
        motions.push(Motion {
            start: offset[b0],
            end: offset[b1],
            integrated_angle_rad: angle,
            block_range: (b0, b1),
        });
    }
    motions
}

/// The candidate holds not kept (see [`RejectReason`]): stretches of
/// touching runs (cut only by the stable-mean test) none of which was
/// kept, `Drifting` when the stretch lasts `min_samples`, else `TooShort`
/// when it lasts [`MIN_REPORTED_HOLD_S`]; and, with a gyro, stretches where
/// the accelerometer alone was quiet and steady for `min_samples` that the
/// kept statics cover less than half of (`GyroMoving`; the entries of the
/// first kind inside one are dropped). `accel_runs` grows the
/// accelerometer-only runs.
fn rejected_holds(
    stats: &BlockStats,
    runs: &[Run],
    statics: &[StaticInterval],
    offset: &[u64],
    min_samples: u64,
    accel_runs: impl Fn(&[Moments]) -> Vec<Run>,
) -> Vec<RejectedHold> {
    let samples = |b0: usize, b1: usize| offset[b1] - offset[b0];
    let min_reported = ((MIN_REPORTED_HOLD_S / stats.dt_s).ceil() as u64).max(1);
    let kept = |b0: usize, b1: usize| samples(b0, b1) >= min_samples;
    let rate_norm = |m: &Moments| {
        stats
            .gyro
            .then(|| (0..3).map(|c| m.mean[c].powi(2)).sum::<f64>().sqrt())
    };
    let mut out = Vec::new();
    let mut k = 0;
    while k < runs.len() {
        let mut j = k;
        while j + 1 < runs.len() && runs[j].split_after && runs[j].b1 == runs[j + 1].b0 {
            j += 1;
        }
        let stretch = &runs[k..=j];
        k = j + 1;
        if stretch.iter().any(|r| kept(r.b0, r.b1)) {
            continue;
        }
        let (b0, b1) = (stretch[0].b0, stretch[stretch.len() - 1].b1);
        let n = samples(b0, b1);
        let reason = if n >= min_samples {
            RejectReason::Drifting
        } else if n >= min_reported {
            RejectReason::TooShort
        } else {
            continue;
        };
        let first = stats.merged(stretch[0].b0, stretch[0].b1);
        let last = stats.merged(stretch[stretch.len() - 1].b0, b1);
        out.push(RejectedHold {
            start: offset[b0],
            end: offset[b1],
            duration_s: n as f64 * stats.dt_s,
            reason,
            accel_drift_m_s2: if reason == RejectReason::Drifting {
                dist(&first.mean, &last.mean, 3)
            } else {
                0.0
            },
            rate_norm_rad_s: rate_norm(&stats.merged(b0, b1)),
        });
    }
    if stats.gyro {
        for r in accel_runs(&stats.blocks) {
            if !kept(r.b0, r.b1) {
                continue;
            }
            let (s0, s1) = (offset[r.b0], offset[r.b1]);
            let covered: u64 = statics
                .iter()
                .map(|s| s.end.min(s1).saturating_sub(s.start.max(s0)))
                .sum();
            if 2 * covered >= s1 - s0 {
                continue;
            }
            out.retain(|h| !(h.start >= s0 && h.end <= s1));
            out.push(RejectedHold {
                start: s0,
                end: s1,
                duration_s: (s1 - s0) as f64 * stats.dt_s,
                reason: RejectReason::GyroMoving,
                accel_drift_m_s2: 0.0,
                rate_norm_rad_s: rate_norm(&stats.merged(r.b0, r.b1)),
            });
        }
        out.sort_by_key(|h| h.start);
    }
    out
}

/// Detect static intervals in sample arrays (rad/s and m/s², body frame)
/// at `rate_hz`. `omega` is `None` for an accelerometer-only log.
///
/// # Examples
/// ```
/// use strapcal::dataset::detect::{static_intervals_from_samples, DetectParams};
/// // 10 s at rest with +z up, 2 s of tumbling, 10 s with +x up (100 Hz).
/// let mut f = Vec::new();
/// for i in 0..2200 {
///     let n = 1e-3 * (((i * 7919) % 101) as f64 - 50.0);
///     f.push(match i {
///         0..=999 => [n, -n, 9.81 + n],
///         1000..=1199 => [9.81 * (i as f64 * 0.1).sin(), n, 9.81 * (i as f64 * 0.1).cos()],
///         _ => [9.81 + n, n, -n],
///     });
/// }
/// let d = static_intervals_from_samples(None, &f, 100.0, &DetectParams::default());
/// assert_eq!(d.statics.len(), 2);
/// assert_eq!(d.statics[0].face.to_string(), "+z");
/// assert_eq!(d.statics[1].face.to_string(), "+x");
/// ```
pub fn static_intervals_from_samples(
    omega_rad_s: Option<&[[f64; 3]]>,
    f_m_s2: &[[f64; 3]],
    rate_hz: f64,
    params: &DetectParams,
) -> Detection {
    let mut b = BlockBuilder::new(rate_hz, omega_rad_s.is_some(), params);
    for (i, f) in f_m_s2.iter().enumerate() {
        let w = omega_rad_s
            .and_then(|o| o.get(i))
            .copied()
            .unwrap_or([0.0; 3]);
        b.push(&[w[0], w[1], w[2], f[0], f[1], f[2]]);
    }
    static_intervals(&b.finish(), params)
}

/// A procedure step located in the log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Located {
    /// Index of the step in the procedure.
    pub step: usize,
    /// First sample, 0-based.
    pub start: u64,
    /// One past the last sample.
    pub end: u64,
    /// Block range `[b0, b1)` in the [`BlockStats`].
    #[serde(skip)]
    pub blocks: (usize, usize),
}

#[derive(Clone, Copy)]
enum Item {
    Static(usize),
    Motion(usize),
}

/// Largest face deviation a static interval may have to match a step, deg.
pub const MAX_OFF_FACE_DEG: f64 = 25.0;
/// Relative tolerance on a turn's integrated angle.
pub const TURN_ANGLE_TOLERANCE: f64 = 0.35;

/// Match the detection to `procedure` (see the module documentation).
///
/// # Errors
/// A rate segment in the procedure, a turn without gyro data, or a step
/// that no detected interval can take (the error names it and lists what
/// was detected).
pub fn match_procedure(
    det: &Detection,
    procedure: &Procedure,
    origin: &Location,
) -> Result<Vec<Located>> {
    let items = items_in_order(det);
    let steps = &procedure.steps;
    check_locatable(det, steps, origin)?;
    let dp = alignment(det, steps, &items);
    let (k_n, n) = (steps.len(), items.len());
    if dp[k_n][n] == f64::NEG_INFINITY {
        return Err(unmatched(det, steps, &dp, origin));
    }
    Ok(backtrack(det, &dp, &items))
}

/// The detected statics and motions merged in time order.
fn items_in_order(det: &Detection) -> Vec<Item> {
    let mut items = Vec::new();
    let (mut si, mut mi) = (0usize, 0usize);
    while si < det.statics.len() || mi < det.motions.len() {
        let take_motion = match (det.statics.get(si), det.motions.get(mi)) {
            (Some(s), Some(m)) => m.start < s.start,
            (None, Some(_)) => true,
            _ => false,
        };
        if take_motion {
            items.push(Item::Motion(mi));
            mi += 1;
        } else {
            items.push(Item::Static(si));
            si += 1;
        }
    }
    items
}

/// Automatic segmentation locates static positions, and turns when there
/// is a gyro; a rate segment (or a turn without gyro) is refused.
fn check_locatable(det: &Detection, steps: &[Step], origin: &Location) -> Result<()> {
    for s in steps {
        match s {
            Step::Rate { label, .. } => {
                return Err(Error::input(
                    origin.clone().with_field("segmentation"),
                    format!("step '{label}' is a rate segment: automatic segmentation locates static positions and turns only; give explicit rows or time_s ranges"),
                ))
            }
            Step::Turn { label, .. } if det.gyro_floor_rad_s.is_none() => {
                return Err(Error::input(
                    origin.clone().with_field("segmentation"),
                    format!("step '{label}' is a turn but the log has no gyro: turns cannot be located automatically"),
                ))
            }
            _ => {}
        }
    }
    Ok(())
}

/// The score of placing `step` on `item`: a static interval with the
/// step's face up (within [`MAX_OFF_FACE_DEG`]) scores its length in
/// samples, a motion turning about the step's axis by its angle (within
/// [`TURN_ANGLE_TOLERANCE`]) scores 1; `None` when the item cannot take
/// the step.
fn step_score(det: &Detection, step: &Step, item: Item) -> Option<f64> {
    match (step, item) {
        (Step::Static { face, .. }, Item::Static(i)) => {
            let s = &det.statics[i];
            (s.face == *face && s.off_face_deg <= MAX_OFF_FACE_DEG)
                .then(|| (s.end - s.start) as f64)
        }
        (
            Step::Turn {
                axis, angle_deg, ..
            },
            Item::Motion(i),
        ) => {
            let a = det.motions[i].integrated_angle_rad?;
            let ai = axis.index();
            let dominant = (0..3).all(|c| a[c].abs() <= a[ai].abs());
            let want = angle_deg.to_radians();
            let ok = dominant
                && a[ai].signum() == want.signum()
                && (a[ai] - want).abs() <= TURN_ANGLE_TOLERANCE * want.abs();
            ok.then_some(1.0)
        }
        _ => None,
    }
}

/// The dynamic-programming table of the in-order alignment:
/// `dp[k][j]` is the best score placing steps `[0, k)` into items
/// `[0, j)` (−∞ when impossible).
fn alignment(det: &Detection, steps: &[Step], items: &[Item]) -> Vec<Vec<f64>> {
    let k_n = steps.len();
    let n = items.len();
    let neg = f64::NEG_INFINITY;
    // dp[k][j]: best score placing steps [0, k) into items [0, j).
    let mut dp = vec![vec![neg; n + 1]; k_n + 1];
    for j in 0..=n {
        dp[0][j] = 0.0;
    }
    for k in 0..k_n {
        for j in 0..n {
            let skip = dp[k + 1][j];
            let take = if dp[k][j] > neg {
                step_score(det, &steps[k], items[j]).map_or(neg, |s| dp[k][j] + s)
            } else {
                neg
            };
            dp[k + 1][j + 1] = skip.max(take);
        }
    }
    dp
}

/// The error when not every step can be placed: the first step that
/// cannot, what it needs and what was detected.
fn unmatched(det: &Detection, steps: &[Step], dp: &[Vec<f64>], origin: &Location) -> Error {
    let k_n = steps.len();
    let n = dp[0].len() - 1;
    let neg = f64::NEG_INFINITY;
    let matched = (0..=k_n).rev().find(|&k| dp[k][n] > neg).unwrap_or(0);
    let found: Vec<String> = det
        .statics
        .iter()
        .map(|s| {
            format!(
                "{} {}-{} s",
                s.face,
                fixed(s.start as f64 * det.dt_s, 1),
                fixed(s.end as f64 * det.dt_s, 1)
            )
        })
        .collect();
    let step = &steps[matched];
    let what = match step {
        Step::Static { face, .. } => format!("a static interval with {face} up"),
        Step::Turn {
            axis, angle_deg, ..
        } => {
            format!("a motion turning {angle_deg}° about {}", axis.name())
        }
        Step::Rate { .. } => "a rate segment".into(),
    };
    Error::input(
        origin.clone().with_field("segmentation"),
        format!(
            "cannot locate step '{}' ({} of {}): expected {what} after the steps before it; detected static intervals: [{}] (is the log shorter than the procedure?)",
            step.label(),
            matched + 1,
            k_n,
            found.join(", ")
        ),
    )
}

/// The best alignment read back from the table, one [`Located`] per step
/// in procedure order.
fn backtrack(det: &Detection, dp: &[Vec<f64>], items: &[Item]) -> Vec<Located> {
    let k_n = dp.len() - 1;
    let n = items.len();
    let mut out = Vec::with_capacity(k_n);
    let (mut k, mut j) = (k_n, n);
    while k > 0 {
        if dp[k][j] == dp[k][j - 1] {
            j -= 1;
            continue;
        }
        let item = items[j - 1];
        let (start, end, blocks) = match item {
            Item::Static(i) => (
                det.statics[i].start,
                det.statics[i].end,
                det.statics[i].block_range,
            ),
            Item::Motion(i) => (
                det.motions[i].start,
                det.motions[i].end,
                det.motions[i].block_range,
            ),
        };
        out.push(Located {
            step: k - 1,
            start,
            end,
            blocks,
        });
        k -= 1;
        j -= 1;
    }
    out.reverse();
    out
}
