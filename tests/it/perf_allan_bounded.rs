//! The Allan analysis in bounded memory (issue 22): a channel whose running
//! sum is spilled to a temporary file (`strapcal::allan::phase`) gives the
//! same fully overlapping deviations as the in-memory path, and the peak
//! memory of `strapcal allan` does not grow with the log's length.
//!
//! The reference of the agreement tests is the in-memory path of today
//! (`CumulativeSum` + `oadev_many`), itself checked against the defining
//! sum, allantools and Stable32 in `tests/allan_correctness.rs`. The
//! acceptance tolerance of the issue is 1e-9 relative at every τ; the
//! spilled path is built to be bit-identical, which is asserted too.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::{Path, PathBuf};
use strapcal::allan::analysis::{analyse_log, Options};
use strapcal::allan::phase::{PhaseStore, Theta, DEFAULT_MEMORY_BUDGET_BYTES};
use strapcal::allan::{
    averaging_factors, oadev_many, oadev_stored, CumulativeSum, InputKind, TauGrid,
};
use strapcal::io::text::TimeColumn;

/// A real recording in `../shared/external`, or `None` with a notice
/// (a failure under `STRAPCAL_REQUIRE_EXTERNAL=1`).
fn external(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/external")
        .join(rel);
    if p.exists() {
        return Some(p);
    }
    if std::env::var("STRAPCAL_REQUIRE_EXTERNAL").as_deref() == Ok("1") {
        panic!("{} is absent but STRAPCAL_REQUIRE_EXTERNAL=1", p.display());
    }
    eprintln!(
        "skipping: {} not found (../shared/external absent)",
        p.display()
    );
    None
}

/// Simulated noise of one type, `n` samples, seeded.
fn simulate(kind: &str, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w = move || -> f64 { StandardNormal.sample(&mut rng) };
    match kind {
        // White rate noise (angle random walk): slope −1/2.
        "white" => (0..n).map(|_| 1e-3 * w()).collect(),
        // Rate random walk: integrated white noise, slope +1/2.
        "random-walk" => {
            let mut x = 0.0;
            (0..n)
                .map(|_| {
                    x += 1e-5 * w();
                    x
                })
                .collect()
        }
        // Flicker (1/f) rate noise, approximated by a sum of first-order
        // Gauss–Markov processes with time constants spaced by a factor
        // 10 from 1 to 10⁶ samples and equal power per decade (Keshner
        // 1982): a flat Allan curve over the middle decades.
        "flicker" => {
            let taus: Vec<f64> = (0..7).map(|i| 10f64.powi(i)).collect();
            let mut state = vec![0.0f64; taus.len()];
            (0..n)
                .map(|_| {
                    let mut y = 0.0;
                    for (s, &t) in state.iter_mut().zip(&taus) {
                        let a = (-1.0 / t).exp();
                        *s = a * *s + (1.0 - a * a).sqrt() * w();
                        y += *s;
                    }
                    1e-3 * y
                })
                .collect()
        }
        // Rate ramp plus white noise: slope +1 at long τ, on a large
        // offset (the running sum's offset handling is exercised).
        "rate-ramp" => (0..n)
            .map(|i| 50.0 + 1e-7 * i as f64 + 1e-3 * w())
            .collect(),
        _ => unreachable!("{kind}"),
    }
}

/// The deviations of `series` in memory and spilled (a 4 KiB budget, so
/// every channel goes to its file after 512 values), on `grid`, with 1
/// and 2 threads: every value bit-identical (and within 1e-9 relative,
/// the tolerance), the same term counts.
fn assert_spilled_equals_memory(series: &[Vec<f64>], grid: TauGrid) {
    let n = series[0].len();
    let factors = averaging_factors(grid, n);
    let mut mem = Vec::new();
    let mut spilled = Vec::new();
    for y in series {
        let mut cs = CumulativeSum::with_capacity(y.len());
        let mut ps = PhaseStore::new(4096);
        for &v in y {
            cs.push(v);
            ps.push(v).unwrap();
        }
        ps.finish().unwrap();
        assert!(ps.is_spilled());
        assert_eq!(ps.samples(), y.len());
        mem.push(cs);
        spilled.push(ps);
    }
    let slices: Vec<&[f64]> = mem.iter().map(|c| c.theta()).collect();
    let reference = oadev_many(&slices, &factors, 2, &|_| {});
    let stores: Vec<Theta> = spilled.iter().map(|p| p.theta()).collect();
    for threads in [1, 2] {
        let got = oadev_stored(&stores, &factors, threads, &|_| {}).unwrap();
        assert_eq!(got.len(), reference.len());
        for (c, (g, r)) in got.iter().zip(&reference).enumerate() {
            for (j, (a, b)) in g.iter().zip(r).enumerate() {
                let (a, na) = a.unwrap();
                let (b, nb) = b.unwrap();
                assert_eq!(na, nb, "channel {c}, m = {}", factors[j]);
                assert!(
                    (a - b).abs() <= 1e-9 * b,
                    "channel {c}, m = {}: {a} vs {b}",
                    factors[j]
                );
                assert_eq!(a.to_bits(), b.to_bits(), "channel {c}, m = {}", factors[j]);
            }
        }
    }
}

/// White, flicker, random-walk and rate-ramp logs of 2.2 M samples (more
/// than two jobs of 2²⁰ values of k, and averaging factors up to 2¹⁹,
/// far beyond the spill pass's near window): exact agreement on the
/// octave grid.
#[test]
fn spilled_equals_memory_on_every_noise_type() {
    let n = 2_200_000;
    let series: Vec<Vec<f64>> = ["white", "flicker", "random-walk", "rate-ramp"]
        .iter()
        .enumerate()
        .map(|(i, k)| simulate(k, n, 22 + i as u64))
        .collect();
    assert_spilled_equals_memory(&series, TauGrid::Octave);
}

/// Grids whose long factors do not double (the spill pass reads two far
/// windows per factor instead of reusing one): decade and 10 per decade.
#[test]
fn spilled_equals_memory_on_decade_grids() {
    let n = 1_300_001;
    let series = vec![simulate("white", n, 7), simulate("random-walk", n, 8)];
    assert_spilled_equals_memory(&series, TauGrid::Decade);
    assert_spilled_equals_memory(&series, TauGrid::PerDecade(10));
}

/// A short log (fewer samples than the near window) spilled from the
/// first value: the same deviations.
#[test]
fn spilled_equals_memory_on_a_short_log() {
    let series = vec![simulate("white", 1000, 1), simulate("rate-ramp", 1000, 2)];
    assert_spilled_equals_memory(&series, TauGrid::PerDecade(20));
}

fn adis_options(budget: usize) -> Options {
    Options {
        columns: None,
        time: TimeColumn::Auto,
        gyro_unit: (std::f64::consts::PI / 180.0, "deg/s".into()),
        accel_unit: (9.80665, "g".into()),
        kind: InputKind::Rate,
        rate_hz: Some(100.0),
        axes: Vec::new(),
        grid: TauGrid::Octave,
        confidence: 0.683,
        threads: 2,
        memory_budget_bytes: budget,
        topic: None,
        ros_time: Default::default(),
    }
}

/// The ADIS16405 recording (1 M samples × 6 channels, SMAC-Group/imudata,
/// see ../shared/external/README.md): the whole analysis (curves,
/// intervals, identified terms, warnings) with every channel spilled
/// equals the in-memory analysis of today.
#[test]
fn adis16405_spilled_equals_memory() {
    let Some(log) = external("smac_imudata_adis16405/adis_16405_imu1.csv.gz") else {
        return;
    };
    let mem = analyse_log(&log, &adis_options(usize::MAX), &|_, _, _| {}).unwrap();
    let def = analyse_log(
        &log,
        &adis_options(DEFAULT_MEMORY_BUDGET_BYTES),
        &|_, _, _| {},
    )
    .unwrap();
    let spilled = analyse_log(&log, &adis_options(0), &|_, _, _| {}).unwrap();
    assert_eq!(mem.samples, 1_000_000);
    for (a, b) in mem.axes.iter().zip(&spilled.axes) {
        for (p, q) in a.curve.points.iter().zip(&b.curve.points) {
            assert!(
                (p.adev - q.adev).abs() <= 1e-9 * p.adev,
                "{:?} m = {}",
                a.axis,
                p.m
            );
        }
    }
    assert_eq!(mem, spilled);
    assert_eq!(mem, def);
}

/// Peak resident memory (kB) of `strapcal allan` reading `rows` rows of
/// six channels from a named pipe, the log generated on the fly (a block
/// of 65 537 pseudo-random rows repeated; the reader opens the input
/// twice, once for its layout preview, so the writer starts over when the
/// reader closes the pipe early).
#[cfg(target_os = "linux")]
// The child is reaped by `wait4`, which also gives its own peak memory.
#[allow(clippy::zombie_processes)]
fn peak_rss_kb(rows: usize) -> i64 {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("log.csv");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(rows as u64);
    let mut block = String::new();
    for _ in 0..65_537 {
        let v: Vec<String> = (0..6)
            .map(|_| {
                let x: f64 = StandardNormal.sample(&mut rng);
                format!("{:.6}", 1e-3 * x)
            })
            .collect();
        block.push_str(&v.join(","));
        block.push('\n');
    }
    // Whole lines in writes of at most PIPE_BUF (4096) bytes, which a
    // pipe takes whole or not at all: whatever the reader's preview
    // leaves in the pipe when it closes is whole lines, so the log the
    // analysis reads is always valid (a few rows shorter at most).
    let lines: Vec<&str> = block.lines().collect();
    let mut chunks: Vec<(String, usize)> = Vec::new();
    let mut cur = (String::new(), 0usize);
    for l in &lines {
        if cur.0.len() + l.len() + 1 > 4096 {
            chunks.push(std::mem::take(&mut cur));
        }
        cur.0.push_str(l);
        cur.0.push('\n');
        cur.1 += 1;
    }
    chunks.push(cur);
    let writer_path = fifo.clone();
    let writer = std::thread::spawn(move || loop {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(&writer_path)
            .unwrap();
        let mut left = rows;
        let mut closed = false;
        'pass: while left > 0 {
            for (text, n) in &chunks {
                if *n > left {
                    break 'pass;
                }
                if f.write_all(text.as_bytes()).is_err() {
                    closed = true;
                    break 'pass;
                }
                left -= n;
            }
        }
        if !closed {
            return;
        }
    });
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_strapcal"))
        .args([
            "allan",
            fifo.to_str().unwrap(),
            "--rate-hz",
            "1000",
            "--json",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: plain struct of integers, filled by wait4.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our child; status and usage are valid pointers.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid);
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "strapcal allan failed on {rows} rows (status {status})"
    );
    writer.join().unwrap();
    usage.ru_maxrss
}

/// Run [`peak_rss_kb`] in a fresh, small process (this test binary
/// again, only [`peak_rss_helper`]): a spawned child's peak RSS starts
/// from its parent's (Linux keeps the high-water mark across exec, and
/// `posix_spawn` shares the parent's memory until then), and the parent
/// here is a test process whose other tests hold large arrays.
#[cfg(target_os = "linux")]
fn peak_rss_in_fresh_process(rows: usize) -> i64 {
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "perf_allan_bounded::peak_rss_helper",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("STRAPCAL_PEAK_RSS_ROWS", rows.to_string())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // The harness prints "test peak_rss_helper ... " on the same line.
    let at = text
        .find("PEAK_RSS_KB=")
        .unwrap_or_else(|| panic!("no PEAK_RSS_KB in {text}"));
    text[at + "PEAK_RSS_KB=".len()..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .unwrap()
}

/// Helper of [`peak_rss_in_fresh_process`]; does nothing unless
/// `STRAPCAL_PEAK_RSS_ROWS` is set.
#[cfg(target_os = "linux")]
#[test]
fn peak_rss_helper() {
    let Ok(rows) = std::env::var("STRAPCAL_PEAK_RSS_ROWS") else {
        return;
    };
    println!("PEAK_RSS_KB={}", peak_rss_kb(rows.parse().unwrap()));
}

/// The peak memory of `strapcal allan` on 20 M rows × 6 channels (20 s at
/// 1 kHz short of 5.6 h) is at most 1.2 × that on 2 M rows: bounded, not
/// 8 bytes per sample and channel (which would be 10×). The longer runs
/// (48 h × 1 kHz × 6 channels) are documented in docs/performance.md.
#[cfg(target_os = "linux")]
#[test]
fn peak_memory_does_not_grow_with_the_log() {
    let small = peak_rss_in_fresh_process(2_000_000);
    let large = peak_rss_in_fresh_process(20_000_000);
    eprintln!("peak RSS: 2 M rows {small} kB, 20 M rows {large} kB");
    assert!(
        (large as f64) <= 1.2 * small as f64,
        "peak RSS {large} kB at 20 M rows vs {small} kB at 2 M rows"
    );
}

/// `allan --manifest` (the dataset reader, `analyse_dataset`) spills the
/// same way: the WHU static log's manifest (tests/data/readers/whu_static,
/// 70 s at 200 Hz, increments × 6 channels) analysed with every channel
/// spilled equals the in-memory analysis.
#[test]
fn manifest_analysis_spilled_equals_memory() {
    use strapcal::allan::analysis::analyse_dataset;
    // The manifest's samples are ../shared/external/whu_imu_course.
    if external("whu_imu_course/staticdata.txt").is_none() {
        return;
    }
    let m = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/readers/whu_static");
    let mut opts = adis_options(usize::MAX);
    opts.rate_hz = None;
    opts.grid = TauGrid::PerDecade(10);
    let mem = analyse_dataset(&m, &opts, &|_, _, _| {}).unwrap();
    opts.memory_budget_bytes = 0;
    let spilled = analyse_dataset(&m, &opts, &|_, _, _| {}).unwrap();
    assert!(mem.samples > 1000);
    assert_eq!(mem, spilled);
}
