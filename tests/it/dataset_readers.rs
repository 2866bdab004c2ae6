//! The dataset readers for the logs people have (issue 9, item 8), on
//! small hand-made files whose expected means are worked out by hand in
//! each test: files without a header (columns by index), raw counts with
//! an offset, gzip by magic bytes, segmentation by a label column, the two
//! triads in separate files joined on the accelerometer's time stamps, and
//! the located errors of each.

use std::io::Write;
use std::path::Path;
use strapcal::dataset::{load, Dataset, LoadOptions};
use strapcal::Error;

/// Tolerance of means computed from a handful of exactly representable
/// values: a few ulps of the arithmetic.
const EXACT: f64 = 1e-12;

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

fn try_load(dir: &Path) -> strapcal::Result<Dataset> {
    load(&dir.join("dataset.toml"), &LoadOptions::default())
}

fn err_of(dir: &Path) -> (String, Error) {
    let e = try_load(dir).expect_err("expected a bad-input error");
    (e.to_string(), e)
}

/// The `(line, column, field)` of an input error.
fn loc(e: &Error) -> (Option<u64>, Option<u64>, Option<String>) {
    match e {
        Error::Input { location, .. } => (location.line, location.column, location.field.clone()),
        other => panic!("expected Error::Input, got {other}"),
    }
}

const HEAD: &str = "format_version = 1\nimu = \"t\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\nname = \"six-position\"\n";

/// Six faces, `n` rows each, f = ±9.81 along the face axis, ω = (1, 2, 3)
/// mrad/s; rows `t gx gy gz ax ay az` separated by `sep`.
fn six_faces_rows(n: usize, sep: &str) -> String {
    let mut s = String::new();
    let faces = [
        (3, 1.0),
        (3, -1.0),
        (4, 1.0),
        (4, -1.0),
        (5, 1.0),
        (5, -1.0),
    ];
    let mut k = 0;
    for (c, sign) in faces {
        for _ in 0..n {
            let mut v = [k as f64 * 0.01, 0.001, 0.002, 0.003, 0.0, 0.0, 0.0];
            v[c + 1] = 9.81 * sign;
            let cells: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
            s.push_str(&cells.join(sep));
            s.push('\n');
            k += 1;
        }
    }
    s
}

fn explicit_steps(n: u64) -> String {
    let labels = ["+x", "-x", "+y", "-y", "+z", "-z"];
    let mut s = String::new();
    for (i, l) in labels.iter().enumerate() {
        let a = i as u64 * n;
        s.push_str(&format!(
            "[[step]]\nlabel = \"{l}\"\nrows = [{a}, {}]\n",
            a + n
        ));
    }
    s
}

#[test]
fn a_headerless_whitespace_log_reads_by_index() {
    let d = tempfile::tempdir().unwrap();
    // Leading spaces and a comment line, as in imu_tk's `.mat` files.
    let rows: String = six_faces_rows(20, "   ")
        .lines()
        .map(|l| format!("   {l}\n"))
        .collect();
    write(d.path(), "log.txt", &format!("% no header\n{rows}"));
    write(
        d.path(),
        "dataset.toml",
        &format!(
            "{HEAD}[gyro]\nunit = \"rad/s\"\ncolumns = [1, 2, 3]\n[accel]\nunit = \"m/s2\"\ncolumns = [4, 5, 6]\n\
             [samples]\nheader = false\ndelimiter = \"whitespace\"\ntime_column = 0\nrate_hz = 100.0\nlayout = \"continuous\"\nfile = \"log.txt\"\n{}",
            explicit_steps(20)
        ),
    );
    let ds = try_load(d.path()).unwrap();
    // Hand values: every row of a face carries the same numbers.
    let a = &ds.steps[0].average;
    assert_eq!(a.count, 20);
    assert!((a.f_m_s2.x - 9.81).abs() < EXACT);
    assert!((a.omega_rad_s.z - 0.003).abs() < EXACT);
    let z = &ds.steps[5].average;
    assert!((z.f_m_s2.z + 9.81).abs() < EXACT);
}

#[test]
fn headerless_column_errors_are_located_at_the_manifest_key() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "log.csv", &six_faces_rows(4, ","));
    let manifest = |gyro_cols: &str, time: &str, header: &str| {
        format!(
            "{HEAD}[gyro]\nunit = \"rad/s\"\ncolumns = {gyro_cols}\n[accel]\nunit = \"m/s2\"\ncolumns = [4, 5, 6]\n\
             [samples]\n{header}time_column = {time}\nrate_hz = 100.0\nlayout = \"continuous\"\nfile = \"log.csv\"\n{}",
            explicit_steps(4)
        )
    };
    // Line 9 of the manifest is `columns = …` of [gyro] (column 10: the
    // manifest locator's rule, `=` + 2).
    write(
        d.path(),
        "dataset.toml",
        &manifest("[1, 2, 7]", "0", "header = false\n"),
    );
    let (msg, e) = err_of(d.path());
    assert_eq!(
        loc(&e),
        (Some(9), Some(10), Some("gyro.columns".into())),
        "{msg}"
    );
    assert!(msg.contains("column index 7 is out of range"), "{msg}");
    assert!(msg.contains("have 7 fields"), "{msg}");
    // A name for a file without header.
    write(
        d.path(),
        "dataset.toml",
        &manifest("[\"gx\", 2, 3]", "0", "header = false\n"),
    );
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).2.as_deref(), Some("gyro.columns"), "{msg}");
    assert!(
        msg.contains("column name 'gx' given but samples.header = false"),
        "{msg}"
    );
    // A time index for a file with a header.
    write(
        d.path(),
        "log.csv",
        &format!("t,gx,gy,gz,ax,ay,az\n{}", six_faces_rows(4, ",")),
    );
    write(d.path(), "dataset.toml", &manifest("[1, 2, 3]", "0", ""));
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).2.as_deref(), Some("samples.time_column"), "{msg}");
    assert!(msg.contains("has a header"), "{msg}");
    // A negative index: the TOML error rule, at the key.
    write(d.path(), "log.csv", &six_faces_rows(4, ","));
    write(
        d.path(),
        "dataset.toml",
        &manifest("[1, 2, -3]", "0", "header = false\n"),
    );
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).0, Some(9), "{msg}");
    assert!(msg.contains("negative"), "{msg}");
}

#[test]
fn counts_offset_and_scale_give_si_and_saturation_stays_in_units() {
    let d = tempfile::tempdir().unwrap();
    // 16-bit ADC centred on 32768; 400 counts per m/s², 5000 per rad/s.
    // +z up: az = 32768 + 400 · 9.81 = 36692; ω = 0.01 rad/s → 50 counts.
    let mut s = String::from("t,gx,gy,gz,ax,ay,az\n");
    for k in 0..50 {
        s.push_str(&format!(
            "{},32818,32768,32768,32768,32768,36692\n",
            k as f64 * 0.01
        ));
    }
    write(d.path(), "log.csv", &s);
    let manifest = |sat: &str| {
        format!(
            "format_version = 1\nimu = \"t\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\nname = \"static\"\n\
             [gyro]\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\ncounts_offset = 32768.0\ncounts_scale = 0.0002\n\
             [accel]\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]\ncounts_offset = 32768.0\ncounts_scale = 0.0025\n{sat}\
             [samples]\ntime_column = \"t\"\nrate_hz = 100.0\nlayout = \"continuous\"\nfile = \"log.csv\"\n\
             [[step]]\nlabel = \"static\"\nrows = [0, 50]\n"
        )
    };
    write(d.path(), "dataset.toml", &manifest(""));
    let ds = try_load(d.path()).unwrap();
    let a = &ds.steps[0].average;
    // (36692 − 32768) × 0.0025 = 9.81; (32818 − 32768) × 0.0002 = 0.01.
    assert!((a.f_m_s2.z - 9.81).abs() < EXACT, "{}", a.f_m_s2.z);
    assert!(a.f_m_s2.x.abs() < EXACT);
    assert!((a.omega_rad_s.x - 0.01).abs() < EXACT);
    // Saturation at 9.81 m/s² (in `unit`): |36692 − 32768| · 0.0025 ≥ 9.81.
    write(d.path(), "dataset.toml", &manifest("saturation = 9.81\n"));
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).0, Some(2), "{msg}");
    assert_eq!(loc(&e).2.as_deref(), Some("az"), "{msg}");
    assert!(
        msg.contains("saturation limit") && msg.contains("counts_offset 32768"),
        "{msg}"
    );
    // Just above: no clipping (the raw 36692 alone would be far beyond).
    write(d.path(), "dataset.toml", &manifest("saturation = 9.82\n"));
    try_load(d.path()).unwrap();
    // A non-finite offset is refused at its key.
    let bad = manifest("").replacen("counts_offset = 32768.0", "counts_offset = nan", 1);
    write(d.path(), "dataset.toml", &bad);
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).2.as_deref(), Some("gyro.counts_offset"), "{msg}");
}

#[test]
fn a_gzip_headerless_log_is_read_by_magic_bytes_whatever_its_name() {
    let d = tempfile::tempdir().unwrap();
    let plain = six_faces_rows(10, ",");
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(plain.as_bytes()).unwrap();
    std::fs::write(d.path().join("log.csv"), gz.finish().unwrap()).unwrap();
    write(
        d.path(),
        "dataset.toml",
        &format!(
            "{HEAD}[gyro]\nunit = \"rad/s\"\ncolumns = [1, 2, 3]\n[accel]\nunit = \"m/s2\"\ncolumns = [4, 5, 6]\n\
             [samples]\nheader = false\ntime_column = 0\nrate_hz = 100.0\nlayout = \"continuous\"\nfile = \"log.csv\"\n{}",
            explicit_steps(10)
        ),
    );
    let gz_ds = try_load(d.path()).unwrap();
    std::fs::write(d.path().join("log.csv"), &plain).unwrap();
    let plain_ds = try_load(d.path()).unwrap();
    assert_eq!(gz_ds.averages(), plain_ds.averages());
    assert!((gz_ds.steps[2].average.f_m_s2.y - 9.81).abs() < EXACT);
}

/// A labelled log: `part` then `ax ay az gx gy gz`; `runs` are
/// `(label, rows, az)`.
fn labelled(runs: &[(&str, usize, f64)]) -> String {
    let mut s = String::from("part,ax,ay,az,gx,gy,gz\n");
    for (label, n, az) in runs {
        for _ in 0..*n {
            s.push_str(&format!("{label},0,0,{az},0,0,0\n"));
        }
    }
    s
}

fn label_manifest(steps: &str) -> String {
    format!(
        "format_version = 1\nimu = \"t\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\npath = \"two.toml\"\n\
         [gyro]\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\n[accel]\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]\n\
         [samples]\nrate_hz = 10.0\nlayout = \"continuous\"\nfile = \"log.csv\"\nsegmentation = \"column\"\nlabel_column = \"part\"\n{steps}"
    )
}

const TWO_FACES: &str =
    "name = \"two\"\n[[step]]\nkind = \"static\"\nlabel = \"+z\"\nface = \"+z\"\n\
                         [[step]]\nkind = \"static\"\nlabel = \"-z\"\nface = \"-z\"\n";

#[test]
fn a_label_column_cuts_the_steps_and_skips_unmapped_labels() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "two.toml", TWO_FACES);
    // "-z" has no [[step]]: it takes the rows labelled with its own label.
    // "junk" rows (az = 100) belong to no step and are skipped.
    write(
        d.path(),
        "log.csv",
        &labelled(&[
            ("junk", 3, 100.0),
            ("z_p", 5, 9.8),
            ("junk", 2, 100.0),
            ("-z", 4, -9.8),
        ]),
    );
    write(
        d.path(),
        "dataset.toml",
        &label_manifest("[[step]]\nlabel = \"+z\"\ncolumn_label = \"z_p\"\n"),
    );
    let ds = try_load(d.path()).unwrap();
    let (up, down) = (&ds.steps[0], &ds.steps[1]);
    assert_eq!(up.average.count, 5);
    assert!((up.average.f_m_s2.z - 9.8).abs() < EXACT);
    assert_eq!(up.sample_range, Some([3, 8]));
    assert_eq!(down.average.count, 4);
    assert!((down.average.f_m_s2.z + 9.8).abs() < EXACT);
    assert_eq!(down.sample_range, Some([10, 14]));
    // Quoted and padded labels read the same.
    write(
        d.path(),
        "log.csv",
        &labelled(&[(" \"z_p\" ", 5, 9.8), ("-z", 4, -9.8)]),
    );
    let q = try_load(d.path()).unwrap();
    assert_eq!(q.steps[0].average.count, 5);
}

#[test]
fn label_column_errors_name_the_step_or_the_second_run() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "two.toml", TWO_FACES);
    write(
        d.path(),
        "dataset.toml",
        &label_manifest("[[step]]\nlabel = \"+z\"\ncolumn_label = \"z_p\"\n"),
    );
    // A mapped label without rows.
    write(d.path(), "log.csv", &labelled(&[("z_p", 5, 9.8)]));
    let (msg, _) = err_of(d.path());
    assert!(
        msg.contains("step '-z' has no rows") && msg.contains("label '-z'"),
        "{msg}"
    );
    // A label in two runs: the error is at the first row of the second
    // run (line 1 header, z_p on lines 2–4, -z on 5–6, z_p again on 7).
    write(
        d.path(),
        "log.csv",
        &labelled(&[("z_p", 3, 9.8), ("-z", 2, -9.8), ("z_p", 1, 9.8)]),
    );
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e), (Some(7), Some(1), Some("part".into())), "{msg}");
    assert!(
        msg.contains("second run") && msg.contains("line 4"),
        "{msg}"
    );
    // Two steps on one label.
    write(
        d.path(),
        "dataset.toml",
        &label_manifest(
            "[[step]]\nlabel = \"+z\"\ncolumn_label = \"a\"\n[[step]]\nlabel = \"-z\"\ncolumn_label = \"a\"\n",
        ),
    );
    let (msg, _) = err_of(d.path());
    assert!(msg.contains("mapped to steps '+z' and '-z'"), "{msg}");
    // No label column.
    let no_col = label_manifest("").replace("label_column = \"part\"\n", "");
    write(d.path(), "dataset.toml", &no_col);
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).2.as_deref(), Some("samples.segmentation"), "{msg}");
    // An empty label cell.
    write(
        d.path(),
        "dataset.toml",
        &label_manifest("[[step]]\nlabel = \"+z\"\ncolumn_label = \"z_p\"\n"),
    );
    write(
        d.path(),
        "log.csv",
        "part,ax,ay,az,gx,gy,gz\nz_p,0,0,9.8,0,0,0\n,0,0,9.8,0,0,0\n",
    );
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).0, Some(3), "{msg}");
    assert!(msg.contains("empty label"), "{msg}");
}

fn split_manifest(extra_samples: &str) -> String {
    format!(
        "format_version = 1\nimu = \"t\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\nname = \"static\"\n\
         [gyro]\nunit = \"rad/s\"\ncolumns = [1, 2, 3]\nfile = \"gyro.txt\"\n\
         [accel]\nunit = \"m/s2\"\ncolumns = [1, 2, 3]\nfile = \"acc.txt\"\n\
         [samples]\nheader = false\ndelimiter = \"whitespace\"\ntime_column = 0\nrate_hz = 10.0\nlayout = \"continuous\"\n{extra_samples}\
         [[step]]\nlabel = \"static\"\nrows = [0, 20]\n"
    )
}

#[test]
fn separate_triad_files_are_joined_on_the_accelerometer_stamps() {
    let d = tempfile::tempdir().unwrap();
    // Accelerometer at t = 0.00, 0.10, …, 1.90 (20 rows, 10 Hz).
    let acc: String = (0..20)
        .map(|k| format!("{:.2} 0 0 9.81\n", k as f64 * 0.1))
        .collect();
    // Gyro at 20 Hz from t = 0.025 to 1.825: ωx = t rad/s (linear, so the
    // interpolation is exact), ωy = 2, ωz = 0.
    let gyro: String = (0..37)
        .map(|k| {
            let t = 0.025 + k as f64 * 0.05;
            format!("{t:.3} {t:.3} 2 0\n")
        })
        .collect();
    write(d.path(), "acc.txt", &acc);
    write(d.path(), "gyro.txt", &gyro);
    write(d.path(), "dataset.toml", &split_manifest(""));
    let ds = try_load(d.path()).unwrap();
    let a = &ds.steps[0].average;
    // Kept: accelerometer stamps 0.1 … 1.8 (18 samples; 0.0 is before the
    // first gyro stamp 0.025, 1.9 after the last 1.825). Mean ωx = mean of
    // t over 0.1 … 1.8 = 0.95 rad/s; ωy = 2.
    assert_eq!(a.count, 18);
    assert!(
        (a.omega_rad_s.x - 0.95).abs() < 1e-12,
        "{}",
        a.omega_rad_s.x
    );
    assert!((a.omega_rad_s.y - 2.0).abs() < EXACT);
    assert!((a.f_m_s2.z - 9.81).abs() < EXACT);
    assert_eq!(ds.steps[0].sample_range, Some([1, 19]));
    let w = ds.warnings.join("\n");
    assert!(
        w.contains("1 accelerometer sample(s) before the first and 1 after the last"),
        "{w}"
    );
}

#[test]
fn separate_triad_file_errors() {
    let d = tempfile::tempdir().unwrap();
    let acc: String = (0..20)
        .map(|k| format!("{:.2} 0 0 9.81\n", k as f64 * 0.1))
        .collect();
    write(d.path(), "acc.txt", &acc);
    // A gyro gap: stamps every 0.05 s, then a jump from 0.5 to 0.7 (line 12).
    let mut gyro = String::new();
    for k in 0..=10 {
        gyro.push_str(&format!("{:.2} 0 0 0\n", k as f64 * 0.05));
    }
    for k in 14..40 {
        gyro.push_str(&format!("{:.2} 0 0 0\n", k as f64 * 0.05));
    }
    write(d.path(), "gyro.txt", &gyro);
    write(d.path(), "dataset.toml", &split_manifest(""));
    let (msg, e) = err_of(d.path());
    assert!(
        msg.starts_with(&d.path().join("gyro.txt").display().to_string()),
        "{msg}"
    );
    assert_eq!(loc(&e).0, Some(12), "{msg}");
    assert!(msg.contains("gap of"), "{msg}");
    // samples.file together with triad files.
    write(
        d.path(),
        "dataset.toml",
        &split_manifest("file = \"acc.txt\"\n"),
    );
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).2.as_deref(), Some("samples.file"), "{msg}");
    // One triad file only.
    let one = split_manifest("").replace("file = \"gyro.txt\"\n", "");
    write(d.path(), "dataset.toml", &one);
    let (msg, e) = err_of(d.path());
    assert_eq!(loc(&e).2.as_deref(), Some("accel.file"), "{msg}");
    // No time column for joining.
    let no_time = split_manifest("").replace("time_column = 0\n", "");
    write(d.path(), "dataset.toml", &no_time);
    let (msg, e) = err_of(d.path());
    assert!(msg.contains("expected a time column"), "{msg}");
    assert!(loc(&e).2.is_some(), "{msg}");
}

#[test]
fn per_triad_time_columns_override_the_samples_one() {
    let d = tempfile::tempdir().unwrap();
    // Accelerometer `t x y z`; gyro `x y z t` (time last).
    let acc: String = (0..10)
        .map(|k| format!("{:.1} 0 0 9.81\n", k as f64 * 0.1))
        .collect();
    let gyro: String = (0..10)
        .map(|k| format!("0.5 0 0 {:.1}\n", k as f64 * 0.1))
        .collect();
    write(d.path(), "acc.txt", &acc);
    write(d.path(), "gyro.txt", &gyro);
    let m = split_manifest("")
        .replace(
            "columns = [1, 2, 3]\nfile = \"gyro.txt\"\n",
            "columns = [0, 1, 2]\nfile = \"gyro.txt\"\ntime_column = 3\n",
        )
        .replace("rows = [0, 20]", "rows = [0, 10]");
    write(d.path(), "dataset.toml", &m);
    let ds = try_load(d.path()).unwrap();
    // Identical stamps: every sample kept, ωx = 0.5 exactly.
    assert_eq!(ds.steps[0].average.count, 10);
    assert!((ds.steps[0].average.omega_rad_s.x - 0.5).abs() < EXACT);
    assert!(ds.warnings.iter().all(|w| !w.contains("dropped")));
}
