//! Streaming, compensated statistics of the six IMU channels of one step.
//!
//! Channels are `[ωx, ωy, ωz, fx, fy, fz]` in SI units *per sample* (rad/s
//! and m/s² for rate outputs, rad and m/s for increment outputs; the caller
//! scales increments by the sample interval afterwards, which is exact
//! because the statistics are linear or quadratic in the values).
//!
//! # Method
//! Each value is shifted by the step's first sample (removing the large
//! common part, e.g. 9.81 m/s², before squaring), summed in plain `f64`
//! over chunks of at most [`CHUNK`] samples, and the chunk sums are added
//! into Neumaier-compensated accumulators (Neumaier 1974, the improved
//! Kahan–Babuška sum). The variance is `(Σd² − (Σd)²/n)/(n−1)` on the
//! shifted values `d` (the "shifted data" algorithm, Chan, Golub & LeVeque
//! 1983; [`Moments::from_shifted_sums`], with the plain-sum form
//! [`RunningMoments`] for short blocks). Memory is constant: besides the sums, the accumulator keeps the
//! means of 16–32 equal sub-windows (their length doubles as the step
//! grows) for the static check.

// Channel-indexed numerics read best with explicit indices.
#![allow(clippy::needless_range_loop)]

/// Number of channels: gyro x, y, z then accelerometer x, y, z.
pub const CHANNELS: usize = 6;
/// Plain-summation chunk length, samples.
pub const CHUNK: u64 = 4096;
/// Upper bound on the number of complete sub-windows kept.
pub const MAX_WINDOWS: usize = 32;

/// A Neumaier-compensated sum.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Neumaier {
    sum: f64,
    compensation: f64,
}

impl Neumaier {
    /// Add one term.
    #[inline]
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.compensation += (self.sum - t) + x;
        } else {
            self.compensation += (x - t) + self.sum;
        }
        self.sum = t;
    }
    /// The compensated value.
    pub fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}

/// Count, mean and sum of squared deviations (M2) per channel; mergeable
/// with Chan et al.'s pairwise formula.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    /// Number of samples.
    pub n: u64,
    /// Mean per channel.
    pub mean: [f64; CHANNELS],
    /// Sum of squared deviations from the mean per channel.
    pub m2: [f64; CHANNELS],
}

impl Moments {
    /// Merge `other` into `self` (Chan, Golub & LeVeque 1979, eq. 2.1b).
    pub fn merge(&mut self, other: &Moments) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = *other;
            return;
        }
        let na = self.n as f64;
        let nb = other.n as f64;
        let n = na + nb;
        for c in 0..CHANNELS {
            let delta = other.mean[c] - self.mean[c];
            self.mean[c] += delta * nb / n;
            self.m2[c] += other.m2[c] + delta * delta * na * nb / n;
        }
        self.n += other.n;
    }
    /// The moments of `n` samples from their sums `s1 = Σd`, `s2 = Σd²` of
    /// the shifted values `d = x − shift` (the "shifted data" algorithm,
    /// Chan, Golub & LeVeque 1983): mean `shift + s1/n`, M2
    /// `max(s2 − s1²/n, 0)`. The one place this formula is written; no
    /// samples gives empty moments.
    pub fn from_shifted_sums(
        n: u64,
        shift: &[f64; CHANNELS],
        s1: &[f64; CHANNELS],
        s2: &[f64; CHANNELS],
    ) -> Moments {
        let mut m = Moments {
            n,
            ..Default::default()
        };
        if n > 0 {
            let nf = n as f64;
            for c in 0..CHANNELS {
                m.mean[c] = shift[c] + s1[c] / nf;
                m.m2[c] = (s2[c] - s1[c] * s1[c] / nf).max(0.0);
            }
        }
        m
    }
    /// Sample standard deviation per channel (0 for fewer than 2 samples).
    pub fn std(&self) -> [f64; CHANNELS] {
        let mut s = [0.0; CHANNELS];
        if self.n >= 2 {
            for (c, v) in s.iter_mut().enumerate() {
                *v = (self.m2[c].max(0.0) / (self.n - 1) as f64).sqrt();
            }
        }
        s
    }
}

/// Running moments of the six channels by the shifted-data algorithm in
/// plain `f64` sums: the first sample is the shift, then `Σd` and `Σd²`
/// ([`Moments::from_shifted_sums`]). The blocks of static detection
/// (`dataset::detect`) use it as is; [`StepAccumulator`] sums each chunk
/// with it and adds the chunk sums ([`RunningMoments::take_sums`]) into
/// compensated accumulators, for steps of millions of samples and their
/// sub-window means.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningMoments {
    n: u64,
    shift: [f64; CHANNELS],
    s1: [f64; CHANNELS],
    s2: [f64; CHANNELS],
}

impl RunningMoments {
    /// No samples yet.
    pub fn new() -> Self {
        Self::default()
    }
    /// Add one sample.
    #[inline]
    pub fn push(&mut self, x: &[f64; CHANNELS]) {
        if self.n == 0 {
            self.shift = *x;
        }
        for c in 0..CHANNELS {
            let d = x[c] - self.shift[c];
            self.s1[c] += d;
            self.s2[c] += d * d;
        }
        self.n += 1;
    }
    /// Number of samples added.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// The moments of the samples added.
    pub fn moments(&self) -> Moments {
        Moments::from_shifted_sums(self.n, &self.shift, &self.s1, &self.s2)
    }
    /// Forget every sample (the next one becomes the shift).
    pub fn clear(&mut self) {
        *self = Self::default();
    }
    /// The shift (the first sample; zeros before any).
    pub fn shift(&self) -> &[f64; CHANNELS] {
        &self.shift
    }
    /// The sums `(Σd, Σd²)` since the last call, zeroed; the count and the
    /// shift stay. For a caller that adds them into compensated totals
    /// ([`StepAccumulator`]'s chunks); [`RunningMoments::moments`] is then
    /// that caller's to form.
    pub fn take_sums(&mut self) -> ([f64; CHANNELS], [f64; CHANNELS]) {
        let sums = (self.s1, self.s2);
        self.s1 = [0.0; CHANNELS];
        self.s2 = [0.0; CHANNELS];
        sums
    }
}

/// The finished statistics of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepStats {
    /// Count, mean and M2 per channel.
    pub moments: Moments,
    /// Means of the equal-length sub-windows, in time order.
    pub window_means: Vec<[f64; CHANNELS]>,
    /// Length of each sub-window, samples.
    pub window_len: u64,
}

/// The streaming accumulator (see the module documentation).
#[derive(Debug, Clone)]
pub struct StepAccumulator {
    /// The step's count and shift, and the plain sums of the current chunk.
    chunk: RunningMoments,
    s1: [Neumaier; CHANNELS],
    s2: [Neumaier; CHANNELS],
    chunk_n: u64,
    chunk_target: u64,
    win_len: u64,
    win_n: u64,
    win_sum: [Neumaier; CHANNELS],
    windows: Vec<[f64; CHANNELS]>,
}

impl Default for StepAccumulator {
    fn default() -> Self {
        Self::new()
    }
}

impl StepAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        StepAccumulator {
            chunk: RunningMoments::new(),
            s1: [Neumaier::default(); CHANNELS],
            s2: [Neumaier::default(); CHANNELS],
            chunk_n: 0,
            chunk_target: 1,
            win_len: 1,
            win_n: 0,
            win_sum: [Neumaier::default(); CHANNELS],
            windows: Vec::with_capacity(MAX_WINDOWS),
        }
    }

    /// Number of samples added.
    pub fn count(&self) -> u64 {
        self.chunk.count()
    }

    /// Add one sample.
    #[inline]
    pub fn push(&mut self, x: &[f64; CHANNELS]) {
        self.chunk.push(x);
        self.chunk_n += 1;
        if self.chunk_n == self.chunk_target {
            self.flush();
        }
    }

    fn flush(&mut self) {
        let (chunk_s1, chunk_s2) = self.chunk.take_sums();
        for c in 0..CHANNELS {
            self.s1[c].add(chunk_s1[c]);
            self.s2[c].add(chunk_s2[c]);
            self.win_sum[c].add(chunk_s1[c]);
        }
        self.win_n += self.chunk_n;
        self.chunk_n = 0;
        if self.win_n == self.win_len {
            let mut w = [0.0; CHANNELS];
            for (c, v) in w.iter_mut().enumerate() {
                *v = self.win_sum[c].value();
            }
            self.windows.push(w);
            self.win_sum = [Neumaier::default(); CHANNELS];
            self.win_n = 0;
            if self.windows.len() == MAX_WINDOWS {
                let merged: Vec<[f64; CHANNELS]> = self
                    .windows
                    .chunks(2)
                    .map(|p| {
                        let mut m = [0.0; CHANNELS];
                        for c in 0..CHANNELS {
                            m[c] = p[0][c] + p[1][c];
                        }
                        m
                    })
                    .collect();
                self.windows = merged;
                self.win_len *= 2;
            }
        }
        self.chunk_target = CHUNK.min(self.win_len - self.win_n);
    }

    /// Finish: the step's moments and sub-window means. The last, partial
    /// sub-window counts in the moments but not in the sub-windows.
    pub fn finish(mut self) -> StepStats {
        if self.chunk_n > 0 {
            // Totals only: do not complete a partial window.
            let (chunk_s1, chunk_s2) = self.chunk.take_sums();
            for c in 0..CHANNELS {
                self.s1[c].add(chunk_s1[c]);
                self.s2[c].add(chunk_s2[c]);
            }
        }
        let shift = *self.chunk.shift();
        let m = Moments::from_shifted_sums(
            self.chunk.count(),
            &shift,
            &self.s1.map(|s| s.value()),
            &self.s2.map(|s| s.value()),
        );
        let len = self.win_len as f64;
        let window_means = self
            .windows
            .iter()
            .map(|w| {
                let mut out = [0.0; CHANNELS];
                for c in 0..CHANNELS {
                    out[c] = shift[c] + w[c] / len;
                }
                out
            })
            .collect();
        StepStats {
            moments: m,
            window_means,
            window_len: self.win_len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neumaier_beats_naive() {
        // 1 + 1e100 + 1 - 1e100 = 2 exactly (Neumaier's example).
        let mut s = Neumaier::default();
        for x in [1.0, 1e100, 1.0, -1e100] {
            s.add(x);
        }
        assert_eq!(s.value(), 2.0);
    }

    #[test]
    fn moments_match_two_pass() {
        let xs: Vec<f64> = (0..10_007)
            .map(|i| 9.81 + 1e-3 * ((i * 7919) % 1000) as f64)
            .collect();
        let mut acc = StepAccumulator::new();
        for &x in &xs {
            acc.push(&[x, -x, 0.0, x * 2.0, 1.0, x]);
        }
        let st = acc.finish();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert!((st.moments.mean[0] - mean).abs() < 1e-13);
        assert!((st.moments.std()[0] - var.sqrt()).abs() < 1e-13);
        assert!((st.moments.mean[1] + mean).abs() < 1e-13);
        assert!(st.window_means.len() >= 16 && st.window_means.len() < 32);
        let wl = st.window_len as usize;
        for (j, w) in st.window_means.iter().enumerate() {
            let m: f64 = xs[j * wl..(j + 1) * wl].iter().sum::<f64>() / wl as f64;
            assert!((w[0] - m).abs() < 1e-12);
        }
    }

    /// `RunningMoments` against an independent two-pass computation (mean
    /// first, then the squared deviations from it) on values with a large
    /// common part, where the naive one-pass `Σx² − (Σx)²/n` loses most of
    /// its digits. Tolerances: 1e-12 relative on the mean, 1e-9 on the
    /// standard deviation (the two-pass result itself carries ~1e-13 of
    /// rounding here).
    #[test]
    fn running_moments_match_two_pass() {
        let xs: Vec<f64> = (0..5_003)
            .map(|i| 1.0e4 + 1e-4 * (((i * 104_729) % 997) as f64 - 498.0))
            .collect();
        let mut r = RunningMoments::new();
        for &x in &xs {
            r.push(&[x, -x, 0.5 * x, 1.0, x - 1.0e4, 3.0]);
        }
        let m = r.moments();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert_eq!(m.n, xs.len() as u64);
        assert!((m.mean[0] - mean).abs() <= 1e-12 * mean.abs());
        assert!((m.mean[1] + mean).abs() <= 1e-12 * mean.abs());
        assert!((m.std()[0] - sd).abs() <= 1e-9 * sd, "{} {sd}", m.std()[0]);
        assert!((m.std()[2] - 0.5 * sd).abs() <= 1e-9 * sd);
        assert_eq!(m.std()[3], 0.0);
        assert_eq!(m.std()[5], 0.0);
        // The step accumulator (compensated chunk sums, same shift and
        // formula) agrees to rounding.
        let mut acc = StepAccumulator::new();
        let mut short = RunningMoments::new();
        for &x in &xs[..1000] {
            acc.push(&[x, -x, 0.5 * x, 1.0, x - 1.0e4, 3.0]);
            short.push(&[x, -x, 0.5 * x, 1.0, x - 1.0e4, 3.0]);
        }
        let (a, b) = (acc.finish().moments, short.moments());
        assert_eq!(a.n, b.n);
        for c in 0..CHANNELS {
            assert!((a.mean[c] - b.mean[c]).abs() <= 1e-12 * (1.0 + a.mean[c].abs()));
            assert!((a.std()[c] - b.std()[c]).abs() <= 1e-9 * (1e-12 + a.std()[c]));
        }
        short.clear();
        assert_eq!(short.moments(), Moments::default());
    }

    #[test]
    fn merge_matches_direct() {
        let mut a = StepAccumulator::new();
        let mut b = StepAccumulator::new();
        let mut all = StepAccumulator::new();
        for i in 0..1000 {
            let x = [i as f64 * 0.1, 1.0, 2.0, 3.0, 4.0, (i % 7) as f64];
            if i < 300 {
                a.push(&x);
            } else {
                b.push(&x);
            }
            all.push(&x);
        }
        let mut m = a.finish().moments;
        m.merge(&b.finish().moments);
        let d = all.finish().moments;
        for c in 0..CHANNELS {
            assert!((m.mean[c] - d.mean[c]).abs() < 1e-12);
            assert!((m.m2[c] - d.m2[c]).abs() < 1e-8 * (1.0 + d.m2[c]));
        }
    }
}
