//! The integrated series ("phase") `θ_k/τ₀ = Σ_{i<k} (y_i − y₀)` of one
//! channel, stored in bounded memory: in RAM up to a budget, then spilled
//! to an unlinked temporary file, and the overlapping Allan sums computed
//! from that file by sequential passes.
//!
//! # Exactness
//! The stored values are the same `f64`s as [`super::CumulativeSum`]'s
//! (same Kahan–Babuška step, Higham 2002 §4.3), and the sums of squared
//! second differences `Σ_k (θ_{k+2m} − 2θ_{k+m} + θ_k)²` (IEEE Std
//! 952-1997 eq. C.2; NIST SP 1065 eq. 14) are accumulated by the same
//! kernel, in the same lanes, over the same jobs of 2²⁰ values of k, as
//! [`super::oadev_many`] does in memory: a spilled channel gives the fully
//! overlapping deviation bit for bit, not an approximation.
//!
//! # Memory
//! Per channel while reading: at most `budget / channels` bytes of θ in
//! RAM; beyond that, a write buffer of [`SPILL_VALUES`] values (512 KiB).
//! Per computing thread: one near window of θ (`θ[s..s+S+2m]` for every
//! `2m ≤ S`, [`SUB`] = S = 2¹⁶ values, ≤ 1 MiB) and three far windows of S
//! values (3 × 512 KiB) for the long τ, whatever the log's length or the
//! number of τ. The temporary file holds 8 bytes per sample and channel
//! (in `std::env::temp_dir()`, i.e. `$TMPDIR`), is unlinked at creation
//! (nothing is left behind on a crash or a signal) and is read back with
//! positioned reads (`pread`), which the page cache serves.
//!
//! Units: θ is kept in the channel's input unit (divided by τ₀); see the
//! parent module.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::Write;

/// Default budget of θ kept in memory before spilling, over all channels
/// of one analysis (48 MiB: a 6-channel log of up to about 1 M samples,
/// e.g. the 2.78 h ADIS16405 recording at 100 Hz, stays in memory).
pub const DEFAULT_MEMORY_BUDGET_BYTES: usize = 48 << 20;

/// Values buffered before each write to the spill file (512 KiB).
pub const SPILL_VALUES: usize = 1 << 16;

/// Values of k per sub-range of a job when computing from the spill file
/// (a multiple of 8, the kernel's lane count, so the lanes are those of
/// the in-memory pass).
pub const SUB: usize = 1 << 16;

/// The spill file of a channel.
#[derive(Debug)]
struct Spill {
    file: File,
    /// Values written so far.
    written: usize,
}

/// θ/τ₀ of one channel, in memory up to a limit and spilled beyond it.
#[derive(Debug)]
pub struct PhaseStore {
    /// In memory: all of θ. Spilled: the values not yet written.
    mem: Vec<f64>,
    spill: Option<Spill>,
    /// Values of θ kept in memory before spilling.
    limit: usize,
    /// Number of θ values (samples + 1).
    len: usize,
    offset: f64,
    sum: f64,
    comp: f64,
    min: f64,
    max: f64,
    bytes: Vec<u8>,
}

/// Read access to a stored θ.
#[derive(Debug, Clone, Copy)]
pub enum Theta<'a> {
    /// All values in memory.
    Memory(&'a [f64]),
    /// `len` values in a spill file (little-endian `f64`).
    File(&'a File, usize),
}

impl Theta<'_> {
    /// Number of θ values (samples + 1).
    pub fn len(&self) -> usize {
        match self {
            Theta::Memory(s) => s.len(),
            Theta::File(_, n) => *n,
        }
    }

    /// True without values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

fn spill_error(e: std::io::Error) -> Error {
    Error::io(std::env::temp_dir(), e)
}

impl PhaseStore {
    /// An empty store keeping at most `memory_bytes` of θ in memory (at
    /// least one value; beyond it, θ goes to a temporary file).
    pub fn new(memory_bytes: usize) -> Self {
        PhaseStore {
            mem: vec![0.0],
            spill: None,
            limit: (memory_bytes / 8).max(1),
            len: 1,
            offset: 0.0,
            sum: 0.0,
            comp: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            bytes: Vec::new(),
        }
    }

    /// Append one sample (finite; the reader guarantees it).
    ///
    /// # Errors
    /// The temporary file cannot be created or written (I/O, in the
    /// temporary directory).
    #[inline]
    pub fn push(&mut self, y: f64) -> Result<()> {
        if self.len == 1 {
            self.offset = y;
        }
        self.min = self.min.min(y);
        self.max = self.max.max(y);
        // Kahan–Babuška step on (y − offset), as CumulativeSum::push.
        let x = (y - self.offset) - self.comp;
        let t = self.sum + x;
        self.comp = (t - self.sum) - x;
        self.sum = t;
        if self.mem.len() == self.mem.capacity() {
            self.make_room()?;
        }
        self.mem.push(t);
        self.len += 1;
        Ok(())
    }

    /// Before a push into a full vector: spill (or write the buffer) at
    /// the limit, else grow by doubling but never beyond the limit.
    #[cold]
    fn make_room(&mut self) -> Result<()> {
        if self.spill.is_some() {
            return self.write_buffer();
        }
        if self.mem.len() >= self.limit {
            return self.start_spill();
        }
        let cap = (2 * self.mem.capacity()).clamp(16, self.limit);
        self.mem.reserve_exact(cap - self.mem.len());
        Ok(())
    }

    fn start_spill(&mut self) -> Result<()> {
        let file = tempfile::tempfile().map_err(spill_error)?;
        self.spill = Some(Spill { file, written: 0 });
        self.write_buffer()?;
        // Give the in-memory θ back; keep one write buffer.
        self.mem = Vec::with_capacity(SPILL_VALUES);
        Ok(())
    }

    fn write_buffer(&mut self) -> Result<()> {
        let Some(sp) = &mut self.spill else {
            return Ok(());
        };
        for part in self.mem.chunks(SPILL_VALUES) {
            self.bytes.clear();
            for v in part {
                self.bytes.extend_from_slice(&v.to_le_bytes());
            }
            sp.file.write_all(&self.bytes).map_err(spill_error)?;
        }
        sp.written += self.mem.len();
        self.mem.clear();
        Ok(())
    }

    /// Write what is buffered (after the last push) and release spare
    /// memory.
    ///
    /// # Errors
    /// As [`push`](Self::push).
    pub fn finish(&mut self) -> Result<()> {
        if self.spill.is_some() {
            self.write_buffer()?;
            self.mem = Vec::new();
            self.bytes = Vec::new();
            if let Some(sp) = &mut self.spill {
                sp.file.flush().map_err(spill_error)?;
            }
        } else {
            self.mem.shrink_to_fit();
        }
        Ok(())
    }

    /// Number of samples pushed.
    pub fn samples(&self) -> usize {
        self.len - 1
    }

    /// True when θ went to a temporary file.
    pub fn is_spilled(&self) -> bool {
        self.spill.is_some()
    }

    /// True when every sample had the same value (or there are none).
    pub fn is_constant(&self) -> bool {
        self.samples() == 0 || self.min == self.max
    }

    /// Smallest and largest sample, in the input unit.
    pub fn range(&self) -> (f64, f64) {
        (self.min, self.max)
    }

    /// The stored θ (call [`finish`](Self::finish) first).
    pub fn theta(&self) -> Theta<'_> {
        match &self.spill {
            None => Theta::Memory(&self.mem),
            Some(sp) => Theta::File(&sp.file, sp.written),
        }
    }
}

/// Read `buf.len()` values of θ starting at value `k`.
fn read_values(
    file: &File,
    k: usize,
    buf: &mut Vec<f64>,
    n: usize,
    bytes: &mut Vec<u8>,
) -> Result<()> {
    bytes.resize(n * 8, 0);
    read_exact_at(file, bytes, (k as u64) * 8).map_err(spill_error)?;
    buf.clear();
    buf.extend(
        bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])),
    );
    Ok(())
}

#[cfg(unix)]
fn read_exact_at(file: &File, buf: &mut [u8], at: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, buf, at)
}

#[cfg(windows)]
fn read_exact_at(file: &File, mut buf: &mut [u8], mut at: u64) -> std::io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !buf.is_empty() {
        match file.seek_read(buf, at) {
            Ok(0) => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    "spill file shorter than written",
                ))
            }
            Ok(n) => {
                buf = &mut buf[n..];
                at += n as u64;
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// A window of θ read from the spill file: values `θ[s0+offset ..]` of the
/// current sub-range.
struct Window {
    key: Option<(usize, usize)>,
    used: u64,
    values: Vec<f64>,
}

/// Per-factor partial sums over `k ∈ [k0, k1)` of θ in `file` (`l`
/// values), exactly as [`super::chunk_sums`] computes them in memory:
/// the same kernel over the same k for each factor, in ascending k, so
/// every lane receives the same additions in the same order.
pub(super) fn chunk_sums_file(
    file: &File,
    l: usize,
    factors: &[usize],
    k0: usize,
    k1: usize,
) -> Result<Vec<[f64; 8]>> {
    let mut acc = vec![[0.0f64; 8]; factors.len()];
    let near_max = factors
        .iter()
        .copied()
        .filter(|&m| 2 * m <= SUB)
        .max()
        .unwrap_or(0);
    let mut near = Vec::new();
    let mut windows: Vec<Window> = (0..3)
        .map(|_| Window {
            key: None,
            used: 0,
            values: Vec::new(),
        })
        .collect();
    let mut clock = 0u64;
    let mut bytes = Vec::new();
    let mut s0 = k0;
    while s0 < k1 {
        let s1 = (s0 + SUB).min(k1);
        let near_end = (s1 + 2 * near_max).min(l);
        read_values(file, s0, &mut near, near_end - s0, &mut bytes)?;
        for (j, &m) in factors.iter().enumerate() {
            if m == 0 || l <= 2 * m {
                continue;
            }
            let end = s1.min(l - 2 * m);
            if end <= s0 {
                continue;
            }
            let n = end - s0;
            if 2 * m <= SUB {
                super::kernel_dispatch(
                    &near[..n],
                    &near[m..m + n],
                    &near[2 * m..2 * m + n],
                    &mut acc[j],
                );
                continue;
            }
            let iy = load(
                file,
                l,
                &mut windows,
                &mut clock,
                s0,
                s1,
                m,
                usize::MAX,
                &mut bytes,
            )?;
            let iz = load(
                file,
                l,
                &mut windows,
                &mut clock,
                s0,
                s1,
                2 * m,
                iy,
                &mut bytes,
            )?;
            super::kernel_dispatch(
                &near[..n],
                &windows[iy].values[..n],
                &windows[iz].values[..n],
                &mut acc[j],
            );
        }
        s0 = s1;
    }
    Ok(acc)
}

/// The window at `offset` for the sub-range starting at `s0`: the cached
/// one, or the least recently used slot other than `keep` refilled.
#[allow(clippy::too_many_arguments)]
fn load(
    file: &File,
    l: usize,
    windows: &mut [Window],
    clock: &mut u64,
    s0: usize,
    s1: usize,
    offset: usize,
    keep: usize,
    bytes: &mut Vec<u8>,
) -> Result<usize> {
    *clock += 1;
    if let Some(i) = windows.iter().position(|w| w.key == Some((s0, offset))) {
        windows[i].used = *clock;
        return Ok(i);
    }
    let i = (0..windows.len())
        .filter(|&i| i != keep)
        .min_by_key(|&i| windows[i].used)
        .unwrap_or(0);
    let start = s0 + offset;
    let end = (s1 + offset).min(l);
    read_values(file, start, &mut windows[i].values, end - start, bytes)?;
    windows[i].key = Some((s0, offset));
    windows[i].used = *clock;
    Ok(i)
}
