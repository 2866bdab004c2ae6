//! One text reader for every input (`strapcal::io::text`): the same file
//! rules for datasets, the averages CSV and `allan` — gzip recognised by
//! its magic bytes whatever the name, `#`/`%`/`//` comments, a byte-order
//! mark (also before a comment), quoted header cells, CRLF — with the
//! numbers unchanged to the bit.

use assert_cmd::Command;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use strapcal::dataset::{load, LoadOptions};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/dataset-small")
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// A copy of the per-step fixture with each step file rewritten by `edit`
/// (and stored under `name(step)`).
fn variant(dir: &Path, name: impl Fn(&str) -> String, edit: impl Fn(&[u8]) -> Vec<u8>) -> PathBuf {
    std::fs::copy(fixture().join("procedure.toml"), dir.join("procedure.toml")).unwrap();
    let mut manifest = std::fs::read_to_string(fixture().join("dataset.toml")).unwrap();
    for step in ["up", "down", "spin", "rate"] {
        let bytes = std::fs::read(fixture().join(format!("{step}.csv"))).unwrap();
        std::fs::write(dir.join(name(step)), edit(&bytes)).unwrap();
        manifest = manifest.replace(&format!("\"{step}.csv\""), &format!("\"{}\"", name(step)));
    }
    std::fs::write(dir.join("dataset.toml"), manifest).unwrap();
    dir.to_path_buf()
}

fn averages_bits(path: &Path) -> Vec<u64> {
    let ds = load(path, &LoadOptions::default()).unwrap();
    ds.steps
        .iter()
        .flat_map(|s| {
            let a = &s.average;
            a.omega_rad_s
                .iter()
                .chain(a.f_m_s2.iter())
                .chain(s.std_f_m_s2.as_ref().unwrap().iter())
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn gzip_is_recognised_by_content_not_by_name() {
    let want = averages_bits(&fixture());
    let d = tempfile::tempdir().unwrap();
    // Compressed files that do not say so.
    let renamed = variant(d.path(), |s| format!("{s}.csv"), gzip);
    assert_eq!(averages_bits(&renamed), want);
    // Plain files named .gz.
    let d2 = tempfile::tempdir().unwrap();
    let plain_gz = variant(d2.path(), |s| format!("{s}.csv.gz"), |b| b.to_vec());
    assert_eq!(averages_bits(&plain_gz), want);
    // The command line: inspect a renamed .csv.gz.
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .args(["inspect", renamed.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn comments_bom_quotes_and_crlf_in_datasets() {
    let want = averages_bits(&fixture());
    let d = tempfile::tempdir().unwrap();
    let dressed = variant(
        d.path(),
        |s| format!("{s}.csv"),
        |b| {
            let text = String::from_utf8(b.to_vec()).unwrap();
            let mut lines = text.lines();
            let header = lines.next().unwrap();
            let quoted: Vec<String> = header.split(',').map(|h| format!("\"{h}\"")).collect();
            let mut out = String::from("\u{feff}% exported by a logger\r\n// columns below\r\n");
            out.push_str(&quoted.join(","));
            out.push_str("\r\n");
            for (i, l) in lines.enumerate() {
                if i % 50 == 7 {
                    out.push_str("  # a remark\r\n% another\r\n\r\n");
                }
                out.push_str(l);
                out.push_str("\r\n");
            }
            out.into_bytes()
        },
    );
    assert_eq!(averages_bits(&dressed), want);
}

#[test]
fn progress_reports_raw_bytes_up_to_the_total() {
    let d = tempfile::tempdir().unwrap();
    let packed = variant(d.path(), |s| format!("{s}.csv.gz"), gzip);
    let total: u64 = ["up", "down", "spin", "rate"]
        .iter()
        .map(|s| {
            std::fs::metadata(packed.join(format!("{s}.csv.gz")))
                .unwrap()
                .len()
        })
        .sum();
    let last = AtomicU64::new(0);
    let calls = AtomicU64::new(0);
    let report = |done: u64, t: u64| {
        assert_eq!(t, total);
        assert!(done >= last.load(Ordering::Relaxed) && done <= total);
        last.store(done, Ordering::Relaxed);
        calls.fetch_add(1, Ordering::Relaxed);
    };
    load(
        &packed,
        &LoadOptions {
            strict: false,
            progress: Some(&report),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(last.load(Ordering::Relaxed), total);
    assert!(calls.load(Ordering::Relaxed) >= 4);
}

const AVERAGES: &str = "label,reference_latitude,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2\n\
Kyiv,50°27'00\",9.426,11.663,-1.055,-0.0437,9.8117,-0.0070\n";

fn latitude(path: &Path) -> std::process::Output {
    Command::cargo_bin("strapcal")
        .unwrap()
        .args(["latitude", "--averages", path.to_str().unwrap(), "--json"])
        .output()
        .unwrap()
}

/// The results without the file name and the rows' line numbers.
fn results(out: &std::process::Output) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v.as_object_mut().unwrap().remove("file");
    for row in v["rows"].as_array_mut().unwrap() {
        row.as_object_mut().unwrap().remove("line");
    }
    v
}

#[test]
fn averages_csv_follows_the_same_rules() {
    let d = tempfile::tempdir().unwrap();
    let plain = d.path().join("a.csv");
    std::fs::write(&plain, AVERAGES).unwrap();
    let want = latitude(&plain);
    assert!(
        want.status.success(),
        "{}",
        String::from_utf8_lossy(&want.stderr)
    );
    // gzip, with and without the extension.
    for name in ["a2.csv.gz", "a3.csv"] {
        let p = d.path().join(name);
        std::fs::write(&p, gzip(AVERAGES.as_bytes())).unwrap();
        let got = latitude(&p);
        assert!(
            got.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&got.stderr)
        );
        assert_eq!(results(&got), results(&want), "{name}");
    }
    // BOM before a comment, `%` and `//` comments, quoted header cells, CRLF.
    let dressed = format!(
        "\u{feff}# from the paper\r\n% table 1\r\n{}",
        AVERAGES
            .replacen("label,", "\"label\",", 1)
            .replace('\n', "\r\n// row done\r\n")
    );
    let p = d.path().join("dressed.csv");
    std::fs::write(&p, dressed).unwrap();
    let got = latitude(&p);
    assert!(
        got.status.success(),
        "{}",
        String::from_utf8_lossy(&got.stderr)
    );
    assert_eq!(results(&got), results(&want));
    // Errors name the real line: the header is on line 3 here.
    let p = d.path().join("bad.csv");
    std::fs::write(
        &p,
        format!("# c\n% c\n{}", AVERAGES.replace("9.426", "nine")),
    )
    .unwrap();
    let out = latitude(&p);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("bad.csv:4:3: field 'omega_x_deg_h': 'nine' is not a number"),
        "{e}"
    );
}

#[test]
fn allan_reads_a_renamed_gzip_log() {
    let d = tempfile::tempdir().unwrap();
    let mut text = String::from("t,gx\n");
    for i in 0..400 {
        text.push_str(&format!(
            "{},{}\n",
            i as f64 * 0.01,
            ((i * 37) % 11) as f64 * 0.01
        ));
    }
    let plain = d.path().join("log.csv");
    std::fs::write(&plain, &text).unwrap();
    let renamed = d.path().join("log2.csv");
    std::fs::write(&renamed, gzip(text.as_bytes())).unwrap();
    let run = |p: &Path| {
        Command::cargo_bin("strapcal")
            .unwrap()
            .args([
                "allan",
                p.to_str().unwrap(),
                "--json",
                "--gyro-unit",
                "deg/s",
            ])
            .output()
            .unwrap()
    };
    let a = run(&plain);
    let b = run(&renamed);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let strip = |o: &std::process::Output| {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter(|l| !l.contains("log.csv") && !l.contains("log2.csv"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&a), strip(&b));
}
