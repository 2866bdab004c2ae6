//! `batch` on one thread against two: a simulated lot of 20 units
//! (`strapcal simulate --lot 20 … --imu industrial-mems`, six-position,
//! 60 s faces at 100 Hz, 3.6 MB per unit), calibrated through the public
//! `records::batch::run` without a database. Issue 22, item 3 asks for
//! the two-thread wall time ≤ 0.55 × the one-thread time on 2 cores;
//! figures in `docs/performance.md` ("Lots on all cores").

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::{Path, PathBuf};
use std::process::Command;
use strapcal::records::batch::{datasets, run, UnitOptions};

fn lot() -> Vec<PathBuf> {
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-batch");
    let lot = out.join("lot");
    if !lot.join("unit-0020").is_dir() {
        std::fs::create_dir_all(&out).unwrap();
        let status = Command::new(env!("CARGO_BIN_EXE_strapcal"))
            .args(["--quiet", "simulate", "--lot", "20", "--lot-name", "B20"])
            .args(["--imu", "industrial-mems", "--procedure", "six-position"])
            .args([
                "--latitude-deg",
                "50.45",
                "--dwell-s",
                "60",
                "--rate-hz",
                "100",
            ])
            .args(["--seed", "7", "--force", "--out"])
            .arg(&lot)
            .status()
            .unwrap();
        assert!(status.success(), "simulate --lot failed");
    }
    datasets(&lot).unwrap()
}

fn bench(c: &mut Criterion) {
    let units = lot();
    let o = UnitOptions {
        model: Default::default(),
        latitude_deg: None,
        max_iters: 200,
        strict: false,
    };
    let mut g = c.benchmark_group("batch_20_units");
    g.throughput(Throughput::Elements(units.len() as u64));
    g.sample_size(20);
    for jobs in [1, 2] {
        g.bench_function(format!("jobs_{jobs}"), |b| {
            b.iter(|| {
                let r = run(&units, None, jobs, &o, None, "bench", &|_, _| {}).unwrap();
                assert_eq!(r.failed, 0);
                r.units.len()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
