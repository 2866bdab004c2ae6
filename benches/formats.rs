//! Reading the `sensor_msgs/Imu` topic of a ROS 1 bag (bz2 chunks), a ROS 2
//! sqlite3 bag and an MCAP file against the CSV reader on the same 3061
//! samples: robot_localization's `test2.bag` and its conversions and
//! lossless CSV extract in `../shared/external/robot_localization_bags`
//! (skipped with a notice when absent). Each iteration loads a one-step
//! dataset through the public `dataset::load` (the one ingest path:
//! reading, decoding, checks, accumulation). Figures: `docs/dataset.md`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::{Path, PathBuf};
use strapcal::dataset::{load, LoadOptions};

fn manifests(d: &Path, out: &Path) -> Vec<(&'static str, PathBuf)> {
    let head = "format_version = 1\nimu = \"jackal\"\n[site]\nname = \"robot\"\n[procedure]\nname = \"static\"\n";
    let step = "[[step]]\nlabel = \"static\"\nrows = [0, 3061]\n";
    let ros = |fmt: &str, file: &str| {
        format!(
            "{head}[gyro]\n[accel]\n[samples]\nlayout = \"continuous\"\nrate_hz = 50.0\nformat = \"{fmt}\"\nfile = {:?}\ntopic = \"/imu/data\"\n{step}",
            d.join(file)
        )
    };
    let csv = format!(
        "{head}[gyro]\nunit = \"rad/s\"\ncolumns = [\"wx_rad_s\", \"wy_rad_s\", \"wz_rad_s\"]\n[accel]\nunit = \"m/s2\"\ncolumns = [\"ax_m_s2\", \"ay_m_s2\", \"az_m_s2\"]\n[samples]\nlayout = \"continuous\"\nrate_hz = 50.0\nfile = {:?}\ntime_column = \"t_stamp_s\"\n{step}",
        d.join("test2_imu_data.csv.gz")
    );
    let list = [
        ("csv.gz", csv),
        ("ros1 bz2", ros("ros1", "test2.bag")),
        (
            "ros2 sqlite3",
            ros("ros2", "ros2/test2_sqlite3/test2_sqlite3.db3"),
        ),
        ("mcap", ros("mcap", "ros2/test2_mcap/test2_mcap.mcap")),
    ];
    list.into_iter()
        .map(|(name, text)| {
            let p = out.join(format!("{}.toml", name.replace([' ', '.'], "_")));
            std::fs::write(&p, text).unwrap();
            (name, p)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let d =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/external/robot_localization_bags");
    if !d.join("test2.bag").is_file() {
        eprintln!("skipped: {} is absent", d.display());
        return;
    }
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-formats");
    std::fs::create_dir_all(&out).unwrap();
    let mut g = c.benchmark_group("imu_topic_3061_samples");
    g.throughput(Throughput::Elements(3061));
    for (name, m) in manifests(&d, &out) {
        g.bench_function(name, |b| {
            b.iter(|| load(&m, &LoadOptions::default()).unwrap().steps.len())
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
