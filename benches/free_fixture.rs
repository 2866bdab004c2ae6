//! Free-fixture calibration speed on imu_tk's Xsens recording (38
//! positions, 37 motions, about 51,000 samples per triad in two
//! headerless count files): reading the dataset (static detection), the
//! second pass for the motions, and both fits — what `strapcal calibrate
//! tests/data/readers/imutk_xsens --fixture free` does before printing.
//! imu_tk needs about 0.9 s for the same work. Skips (prints a notice)
//! without `../shared/external`.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use strapcal::calibrate::free::fixture::{
    calibrate_free, input_from_dataset, read_motions, FreeOptions,
};
use strapcal::dataset::{load, LoadOptions};

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join("../shared/external/imutk_xsens").exists() {
        eprintln!("skipping: ../shared/external/imutk_xsens absent");
        return;
    }
    let m = root.join("tests/data/readers/imutk_xsens");
    let mut g = c.benchmark_group("free_fixture");
    g.sample_size(20);
    g.bench_function("xsens_read_and_calibrate", |b| {
        b.iter(|| {
            let ds = load(&m, &LoadOptions::default()).unwrap();
            let mut input = input_from_dataset(&ds).unwrap();
            read_motions(&ds, &mut input, &|_, _| {}).unwrap();
            calibrate_free(&input, &FreeOptions::default()).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
