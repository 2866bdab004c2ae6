//! Performance measurement of the 24 h, 1 kHz, 6-channel case (5.18e8
//! samples): samples are synthesised on the fly (white noise plus a random
//! walk per channel, seeded ChaCha8) and streamed into one
//! [`CumulativeSum`] per channel — one f64 per sample and channel, nothing
//! else per sample — then the octave-τ overlapping Allan deviation, χ²
//! intervals and noise identification run for all six channels on the
//! worker threads.
//!
//! With a fourth argument `bounded`, the running sums are
//! [`PhaseStore`]s with the default budget of `strapcal allan` (48 MiB over
//! the six channels, then spilled to a temporary file, `allan::phase`),
//! which is what bounds the CLI's memory.
//!
//! Run (and measure peak memory) with
//! `cargo build --release --example allan_24h &&
//!  /usr/bin/time -v target/release/examples/allan_24h [hours] [rate_hz] [threads] [bounded]`.
//! Prints the wall time of each stage and the bytes per sample and channel
//! held by the running sums; `/usr/bin/time -v` gives the peak RSS.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::time::Instant;
use strapcal::allan::identify::identify;
use strapcal::allan::phase::{PhaseStore, Theta, DEFAULT_MEMORY_BUDGET_BYTES};
use strapcal::allan::{averaging_factors, oadev_stored, AllanCurve, TauGrid};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let hours: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(24.0);
    let rate_hz: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000.0);
    let threads: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2);
    let budget = if args.get(4).map(String::as_str) == Some("bounded") {
        DEFAULT_MEMORY_BUDGET_BYTES / 6
    } else {
        usize::MAX
    };
    let n = (hours * 3600.0 * rate_hz) as usize;
    let tau0 = 1.0 / rate_hz;
    println!(
        "{n} samples per channel x 6 channels = {:.3e} samples, {threads} threads",
        6.0 * n as f64
    );
    let t_all = Instant::now();
    // Stage 1: synthesise and stream into the running sums, channels split
    // over the threads (a file reader would feed the same push()).
    let per = 6usize.div_ceil(threads);
    let sums: Vec<PhaseStore> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || {
                    (t * per..((t + 1) * per).min(6))
                        .map(|c| {
                            let mut rng = ChaCha8Rng::seed_from_u64(1000 + c as u64);
                            let mut cs = PhaseStore::new(budget);
                            let mut walk = 0.0f64;
                            let (sw, sk) = (1e-3, 1e-7);
                            for _ in 0..n {
                                let w: f64 = StandardNormal.sample(&mut rng);
                                let k: f64 = StandardNormal.sample(&mut rng);
                                walk += sk * k;
                                cs.push(0.01 + sw * w + walk).unwrap();
                            }
                            cs.finish().unwrap();
                            cs
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let t_ingest = t_all.elapsed().as_secs_f64();
    let spilled = sums.iter().filter(|c| c.is_spilled()).count();
    println!(
        "stage 1 synthesise + stream into running sums: {t_ingest:.2} s; {spilled} of 6 channels spilled to temporary files"
    );
    // Stage 2: octave OADEV of all channels.
    let t2 = Instant::now();
    let factors = averaging_factors(TauGrid::Octave, n);
    let thetas: Vec<Theta> = sums.iter().map(|c| c.theta()).collect();
    let raw = oadev_stored(&thetas, &factors, threads, &|_| {}).unwrap();
    let t_adev = t2.elapsed().as_secs_f64();
    // Stage 3: intervals and identification.
    let t3 = Instant::now();
    for (c, r) in raw.iter().enumerate() {
        let devs: Vec<(usize, f64, usize)> = factors
            .iter()
            .zip(r)
            .filter_map(|(&m, x)| x.map(|(d, k)| (m, d, k)))
            .collect();
        let curve = AllanCurve::from_deviations(tau0, n, &devs, 0.683).unwrap();
        let terms = identify(&curve);
        if c == 0 {
            println!(
                "channel 0: {} tau values, tau_max = {:.0} s, sigma(tau0) = {:.4e}, minimum {:.3e} at {:.0} s",
                curve.points.len(),
                curve.points.last().unwrap().tau_s,
                curve.points[0].adev,
                terms.minimum.unwrap().adev,
                terms.minimum.unwrap().tau_s
            );
        }
    }
    let t_id = t3.elapsed().as_secs_f64();
    println!(
        "stage 2 octave OADEV, 6 channels x {} tau: {t_adev:.2} s",
        factors.len()
    );
    println!("stage 3 chi2 intervals + identification: {t_id:.3} s");
    println!("total: {:.2} s", t_all.elapsed().as_secs_f64());
}
