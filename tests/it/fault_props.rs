//! Properties of the reliability issue over generated inputs: every exit-2
//! error is exactly one line naming its location (file:line:column and
//! field, or the flag); no output — text, JSON, written files — holds NaN
//! or inf; nothing panics (exit 101) or exits outside {0, 1, 2}.
//! The generators draw from a pool of hostile cells (extreme, subnormal,
//! non-finite spellings, control and bidi characters, unit-less text).

use crate::support::root;
use assert_cmd::Command;
use proptest::prelude::*;
use std::path::Path;

const POOL: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "9.81",
    "15.04",
    "1e308",
    "-1.7976931348623157e308",
    "1e-320",
    "5e-324",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "0x10",
    "",
    " ",
    "abc",
    "50:27:00",
    "50°27'00\"",
    "90.0001",
    "-91",
    "1e6",
    "3.4e38",
    "\u{202e}1",
    "1\n2",
    "\"",
    "1,2",
];

/// Run the CLI; check the exit code rule and the one-line property.
/// Returns (code, stdout).
fn check(cwd: &Path, args: &[String]) -> (i32, String) {
    let out = Command::cargo_bin("strapcal")
        .unwrap()
        .current_dir(cwd)
        .arg("--quiet")
        .args(args)
        .timeout(std::time::Duration::from_secs(60))
        .output()
        .unwrap();
    let code = out.status.code().unwrap_or(-1);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(matches!(code, 0..=2), "{args:?}: exit {code}: {err}");
    if code != 0 {
        let errors: Vec<&str> = err
            .lines()
            .filter(|l| l.starts_with("strapcal: error:"))
            .collect();
        assert_eq!(errors.len(), 1, "{args:?}: {err:?}");
        assert_eq!(
            err.lines().filter(|l| !l.starts_with("warning")).count(),
            1,
            "{args:?}: not one line: {err:?}"
        );
        if code == 2 {
            let e = errors[0];
            let located = e.contains("field '")
                || e.contains(".csv:")
                || e.contains(".toml:")
                || e.contains("--");
            assert!(located, "{args:?}: no location: {e}");
        }
    }
    // Results never hold NaN/inf (an error may quote the user's own token).
    assert!(
        !has_non_finite(&stdout),
        "{args:?}: NaN/inf in output: {stdout}"
    );
    if code == 0 {
        assert!(
            !has_non_finite(&err),
            "{args:?}: NaN/inf in a warning: {err}"
        );
    }
    (code, stdout)
}

/// `NaN` or `inf` as a number in text (not inside a word like "info",
/// nor a quoted string such as an IMU named `"inf"` by the user).
fn has_non_finite(text: &str) -> bool {
    let b = text.as_bytes();
    let word = |i: usize, n: usize| {
        let before = i == 0 || !b[i - 1].is_ascii_alphabetic();
        let after = i + n >= b.len() || !b[i + n].is_ascii_alphabetic();
        // A quoted string that is the user's own token: `"inf"`, `"-inf"`,
        // `"+inf"`.
        let open = |j: usize| j > 0 && b[j - 1] == b'"';
        let signed = i > 0 && matches!(b[i - 1], b'-' | b'+') && open(i - 1);
        let quoted = (open(i) || signed) && i + n < b.len() && b[i + n] == b'"';
        before && after && !quoted
    };
    (0..b.len()).any(|i| {
        (b[i..].starts_with(b"NaN") && word(i, 3)) || (b[i..].starts_with(b"inf") && word(i, 3))
    })
}

fn files_have_no_non_finite(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            files_have_no_non_finite(&p);
        } else if p.extension().is_some_and(|x| x != "gz" && x != "png") {
            let t = String::from_utf8_lossy(&std::fs::read(&p).unwrap()).into_owned();
            // Skip prose (README), check data.
            if p.file_name().is_some_and(|n| n != "README.md") {
                assert!(!has_non_finite(&t), "{}: NaN/inf", p.display());
            }
        }
    }
}

fn cell() -> impl Strategy<Value = String> {
    prop::sample::select(POOL).prop_map(|s| s.to_string())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn averages_csv_cells(cells in prop::collection::vec(cell(), 10)) {
        let t = tempfile::tempdir().unwrap();
        let csv = format!(
            "label,reference_latitude,omega_x_deg_h,omega_y_deg_h,omega_z_deg_h,f_x_m_s2,f_y_m_s2,f_z_m_s2,published_latitude,table_heading_deg\nup,{}\n",
            cells.iter().map(|c| format!("\"{}\"", c.replace('"', "\"\""))).collect::<Vec<_>>()[..9].join(",")
        );
        std::fs::write(t.path().join("a.csv"), csv).unwrap();
        let (code, out) = check(t.path(), &["latitude".into(), "--averages".into(), "a.csv".into(), "--json".into()]);
        if code == 0 {
            serde_json::from_str::<serde_json::Value>(&out).unwrap();
        }
        check(t.path(), &["latitude".into(), "--averages".into(), "a.csv".into()]);
    }

    #[test]
    fn latitude_flags(g in cell(), f in cell(), r in cell()) {
        let t = tempfile::tempdir().unwrap();
        let mut args: Vec<String> = vec![
            "latitude".into(),
            format!("--gyro=3.5,{g},11.6"),
            format!("--accel=0.1,9.8,{f}"),
        ];
        if !r.is_empty() {
            args.push(format!("--reference-deg={r}"));
        }
        check(t.path(), &args);
        args.push("--json".into());
        check(t.path(), &args);
    }

    #[test]
    fn simulate_flags(m in cell(), tilt in cell(), grav in cell(), rate in cell()) {
        let t = tempfile::tempdir().unwrap();
        let args: Vec<String> = vec![
            "simulate".into(), "--imu".into(), "consumer-mems".into(),
            "--procedure".into(), "six-position".into(), "--latitude-deg".into(), "45".into(),
            "--dwell-s".into(), "2".into(),
            format!("--rate-hz={}", if rate.parse::<f64>().is_ok_and(|v| v > 0.0 && v < 200.0) { rate.clone() } else { "10".into() }),
            format!("--mount-arcsec={m},0,0"),
            format!("--table-tilt-arcsec={tilt},0"),
            format!("--gravity-m-s2={grav}"),
            "--out".into(), "sim".into(),
        ];
        let (code, _) = check(t.path(), &args);
        if code == 0 {
            files_have_no_non_finite(&t.path().join("sim"));
        }
    }

    #[test]
    fn manifest_values(k in 0usize..40, v in cell()) {
        let t = tempfile::tempdir().unwrap();
        let src = root().join("data/sim/kyiv-rlg/heading-sweep-30");
        let text = std::fs::read_to_string(src.join("dataset.toml")).unwrap()
            .replace("\"steps/", &format!("\"{}/", src.join("steps").display()));
        // Replace the value of the k-th `key = value` line by the cell.
        let mut n = 0;
        let edited: Vec<String> = text.lines().map(|l| {
            if let Some((key, _)) = l.split_once(" = ") {
                n += 1;
                if n == k + 1 {
                    return format!("{key} = \"{}\"", v.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n"));
                }
            }
            l.to_string()
        }).collect();
        std::fs::create_dir_all(t.path().join("d")).unwrap();
        std::fs::write(t.path().join("d/dataset.toml"), edited.join("\n")).unwrap();
        check(t.path(), &["inspect".into(), "d".into(), "--json".into()]);
    }
}

#[test]
fn simulate_size_and_signals() {
    let t = tempfile::tempdir().unwrap();
    let (code, _) = check(
        t.path(),
        &[
            "simulate",
            "--imu",
            "nav-rlg",
            "--procedure",
            "tumble-24",
            "--latitude-deg",
            "45",
            "--dwell-s",
            "1e7",
            "--rate-hz",
            "100",
            "--out",
            "big",
        ]
        .map(String::from),
    );
    assert_eq!(code, 2);
    assert!(!t.path().join("big").exists());
    // SIGTERM during a long simulation: exit 143, no temporaries left.
    #[cfg(unix)]
    {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_strapcal"))
            .current_dir(t.path())
            .args([
                "--quiet",
                "simulate",
                "--imu",
                "nav-rlg",
                "--procedure",
                "tumble-24",
                "--latitude-deg",
                "45",
                "--dwell-s",
                "300",
                "--rate-hz",
                "1000",
                "--out",
                "long",
            ])
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(800));
        // SAFETY: sending SIGTERM to our own child process.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGTERM);
        }
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(143));
        let left: Vec<_> = std::fs::read_dir(t.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}

#[test]
fn the_non_finite_check_spares_the_users_own_quoted_token() {
    // Seen in CI: a manifest whose `imu` is the string "-inf" was taken
    // for a printed number.
    for quoted in [
        "\"imu\": \"inf\"",
        "\"imu\": \"-inf\"",
        "\"imu\": \"+inf\"",
        "info",
    ] {
        assert!(!has_non_finite(quoted), "{quoted}");
    }
    for bare in ["\"x\": inf", "-inf", "NaN", "\"x\": -inf,", "1 inf'"] {
        assert!(has_non_finite(bare), "{bare}");
    }
}
