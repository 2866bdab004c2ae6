//! Kill tests of the atomic outputs (the reliability issue): SIGKILLs at
//! pseudo-random moments during `simulate`, `apply`, `calibrate --out`,
//! `allan --csv --plot` and `report`. After each kill every output path
//! holds the complete old output or the complete new one — never a mix,
//! never nothing where something was — and the next run on the same
//! target leaves no temporary behind (`.NAME.tmp-PID`, `.NAME.old-PID`).
//!
//! The moments are spread over each command's own measured run time
//! (a 64-bit LCG, fixed seed: the same moments every run).

use crate::support::{root, snapshot, temporaries, Lcg};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_strapcal"))
}

fn run_to_end(args: &[String], cwd: &Path) -> Duration {
    let t = Instant::now();
    let out = Command::new(bin())
        .env("SOURCE_DATE_EPOCH", "1800000000")
        .arg("--quiet")
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    t.elapsed()
}

/// One command under test: its arguments producing the "old" and the
/// "new" output, and the output paths to check.
struct Case {
    name: &'static str,
    old: Vec<String>,
    new: Vec<String>,
    outputs: Vec<PathBuf>,
}

fn kill_case(case: &Case, cwd: &Path, kills: usize, rng: &mut Lcg) {
    // The new output, from a complete run, then the old one in place.
    run_to_end(&case.new, cwd);
    let new: Vec<_> = case.outputs.iter().map(|p| snapshot(p)).collect();
    let mut took = run_to_end(&case.old, cwd);
    let old: Vec<_> = case.outputs.iter().map(|p| snapshot(p)).collect();
    assert_ne!(old, new, "{}: old and new outputs must differ", case.name);
    took = took.max(Duration::from_millis(20));
    for k in 0..kills {
        let delay = took.mul_f64(1.3 * rng.next_f64());
        let mut child = Command::new(bin())
            .env("SOURCE_DATE_EPOCH", "1800000000")
            .arg("--quiet")
            .args(&case.new)
            .current_dir(cwd)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        for (i, p) in case.outputs.iter().enumerate() {
            let now = snapshot(p);
            assert!(
                now == old[i] || now == new[i],
                "{} kill {k} after {delay:?}: {} is neither the old nor the new output",
                case.name,
                p.display()
            );
        }
        // Restore the old output with a complete run: it must clean up.
        run_to_end(&case.old, cwd);
        for p in &case.outputs {
            let left = temporaries(p);
            assert!(
                left.is_empty(),
                "{} kill {k}: temporaries left {left:?}",
                case.name
            );
            assert!(
                snapshot(p) == old[case.outputs.iter().position(|q| q == p).unwrap()],
                "{}: the old output was not restored",
                case.name
            );
        }
    }
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

#[test]
fn sigkill_at_random_moments_leaves_old_or_new_outputs_never_a_mix() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let mut rng = Lcg(0x5eed_2026_1216);
    let tumble = root().join("data/sim/kyiv-rlg/tumble-24");
    let sweep = root().join("data/sim/kyiv-rlg/heading-sweep-30");
    let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
    // A static log for allan.
    let mut log = String::from("gx,gy,gz\n");
    let mut r = Lcg(7);
    for _ in 0..200_000 {
        log.push_str(&format!(
            "{:.6},{:.6},{:.6}\n",
            r.next_f64() - 0.5,
            r.next_f64() - 0.5,
            r.next_f64() - 0.5
        ));
    }
    std::fs::write(cwd.join("log.csv"), log).unwrap();
    let sim = |seed: &str| {
        s(&[
            "simulate",
            "--imu",
            "industrial-mems",
            "--procedure",
            "tumble-24",
            "--latitude-deg",
            "50",
            "--rate-hz",
            "50",
            "--dwell-s",
            "20",
            "--seed",
            seed,
            "--out",
            "sim",
            "--force",
        ])
    };
    let t_s = tumble.to_string_lossy().into_owned();
    let w_s = sweep.to_string_lossy().into_owned();
    let c_s = cal.to_string_lossy().into_owned();
    let cases = vec![
        Case {
            name: "simulate",
            old: sim("1"),
            new: sim("2"),
            outputs: vec![cwd.join("sim")],
        },
        Case {
            name: "calibrate --out",
            old: s(&["calibrate", &t_s, "--force", "--out", "cal.json"]),
            new: s(&[
                "calibrate",
                &t_s,
                "--model",
                "full",
                "--force",
                "--out",
                "cal.json",
            ]),
            outputs: vec![cwd.join("cal.json")],
        },
        Case {
            name: "allan --csv --plot",
            old: s(&[
                "allan",
                "log.csv",
                "--rate-hz",
                "100",
                "--csv",
                "a.csv",
                "--plot",
                "a.svg",
                "--force",
            ]),
            new: s(&[
                "allan",
                "log.csv",
                "--rate-hz",
                "200",
                "--csv",
                "a.csv",
                "--plot",
                "a.svg",
                "--force",
            ]),
            outputs: vec![cwd.join("a.csv"), cwd.join("a.svg")],
        },
        Case {
            name: "apply",
            old: s(&["apply", &w_s, "--calibration", &c_s, "--out", "applied"]),
            new: s(&["apply", &t_s, "--calibration", &c_s, "--out", "applied"]),
            outputs: vec![cwd.join("applied")],
        },
        Case {
            name: "report",
            old: s(&[
                "report",
                "--sweep",
                &w_s,
                "--calibration",
                &c_s,
                "--out",
                "rep",
                "--force",
            ]),
            new: s(&[
                "report",
                "--sweep",
                &w_s,
                "--model",
                "full",
                "--calibrate-on",
                &t_s,
                "--out",
                "rep",
                "--force",
            ]),
            outputs: vec![cwd.join("rep")],
        },
    ];
    let mut total = 0;
    for c in &cases {
        kill_case(c, cwd, 11, &mut rng);
        total += 11;
    }
    assert!(total >= 50);
}
