//! The real recordings in `../shared/external` (see its README for
//! licences and formats), shared by the test files that read them.
//!
//! A fresh clone has no `../shared`: a test that needs a recording then
//! prints a notice and skips. CI has it, and `.ci/run` sets
//! `STRAPCAL_REQUIRE_EXTERNAL=1`, which turns the skip into a failure (a
//! skip inside `cargo test` would otherwise look like a pass).

use std::path::{Path, PathBuf};

/// The path of `rel` under `../shared/external`, or `None` (with a notice
/// on stderr) when it is absent.
///
/// # Panics
/// When it is absent and `STRAPCAL_REQUIRE_EXTERNAL` is set to `1`.
pub fn external(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/external")
        .join(rel);
    if p.exists() {
        return Some(p);
    }
    if std::env::var("STRAPCAL_REQUIRE_EXTERNAL").as_deref() == Ok("1") {
        panic!(
            "{} is absent but STRAPCAL_REQUIRE_EXTERNAL=1: the real-data tests must run here",
            p.display()
        );
    }
    eprintln!(
        "skipping: {} not found (../shared/external absent)",
        p.display()
    );
    None
}

/// The sections of imucal's `example_ferraris_session_list.json`: label,
/// first row, end row (0-based, end excluded).
#[allow(dead_code)]
pub const FERRARIS_SECTIONS: [(&str, u64, u64); 9] = [
    ("x_p", 540, 1271),
    ("x_a", 1620, 2361),
    ("y_p", 2814, 3298),
    ("y_a", 3740, 4152),
    ("z_p", 4522, 4975),
    ("z_a", 5376, 5983),
    ("x_rot", 6770, 7093),
    ("y_rot", 8081, 8405),
    ("z_rot", 9205, 9512),
];

/// The manifest of WHU's accelerometer-only six-position recording `gz`
/// (velocity increments at 200 Hz, auto segmentation, the procedure file
/// `whu.toml` beside the manifest, the README's local gravity).
#[allow(dead_code)]
pub fn whu_six_position_manifest(gz: &Path) -> String {
    format!(
        "format_version = 1\nimu = \"WHU course\"\n[site]\ngravity_m_s2 = 9.7936174\n\
         [procedure]\npath = \"whu.toml\"\n[gyro]\nabsent = true\n\
         [accel]\noutput = \"increment\"\nunit = \"m/s\"\ncolumns = [\"dv_x\", \"dv_y\", \"dv_z\"]\n\
         [samples]\nrate_hz = 200.0\ntime_column = \"t_gps_sow\"\nlayout = \"continuous\"\n\
         file = \"{}\"\nsegmentation = \"auto\"\n",
        gz.display()
    )
}

/// WHU's six-position recording as a dataset folder `dir` (created): the
/// procedure file and [`whu_six_position_manifest`]. Returns `dir`.
#[allow(dead_code)]
pub fn whu_six_position_dataset(dir: &Path, gz: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/six-position-whu.toml"),
        dir.join("whu.toml"),
    )
    .unwrap();
    std::fs::write(dir.join("dataset.toml"), whu_six_position_manifest(gz)).unwrap();
    dir.to_path_buf()
}

/// imucal's example Ferraris session (`csv`, 102.4 Hz, SI) as a dataset
/// folder `dir` (created): the procedure `tests/procedures/ferraris-imucal.toml`
/// (−360° turns) and a manifest cutting [`FERRARIS_SECTIONS`] by explicit
/// rows (imucal's g = 9.81, Erlangen). Returns `dir`.
#[allow(dead_code)]
pub fn ferraris_example_dataset(dir: &Path, csv: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/procedures/ferraris-imucal.toml"),
        dir.join("ferraris.toml"),
    )
    .unwrap();
    let mut m = format!(
        "format_version = 1\nimu = \"imucal example\"\n[site]\nlatitude = \"49.6\"\ngravity_m_s2 = 9.81\n[procedure]\npath = \"ferraris.toml\"\n\
         [gyro]\noutput = \"rate\"\nunit = \"deg/s\"\ncolumns = [\"gyr_x\", \"gyr_y\", \"gyr_z\"]\n\
         [accel]\noutput = \"rate\"\nunit = \"m/s2\"\ncolumns = [\"acc_x\", \"acc_y\", \"acc_z\"]\n\
         [samples]\nrate_hz = 102.4\nlayout = \"continuous\"\nfile = \"{}\"\nsegmentation = \"explicit\"\n",
        csv.display()
    );
    for (l, a, b) in FERRARIS_SECTIONS {
        m.push_str(&format!("[[step]]\nlabel = \"{l}\"\nrows = [{a}, {b}]\n"));
    }
    std::fs::write(dir.join("dataset.toml"), m).unwrap();
    dir.to_path_buf()
}
