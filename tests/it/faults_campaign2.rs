//! The second fault campaign (issue 23): one regression test per case,
//! named after it (`case1_…` to `case11_…`, docs/reliability.md lists
//! them).
//!
//! The signal tests send SIGTERM, SIGINT or SIGHUP at pseudo-random
//! moments (a 64-bit LCG with a fixed seed: the same moments every run)
//! spread over each command's own measured run time, and check the rule of
//! `io::atomic::install_signal_cleanup`: exit 0 and the complete new
//! output, or exit 128 + the signal and the complete old output — nothing
//! else, and no `.NAME.tmp-PID` / `.NAME.old-PID` left.
#![cfg(unix)]

use crate::support::{root, snapshot, temporaries, Lcg};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_strapcal"))
}

fn strapcal(cwd: &Path) -> Command {
    let mut c = Command::new(bin());
    c.env("SOURCE_DATE_EPOCH", "1800000000")
        .arg("--quiet")
        .current_dir(cwd);
    c
}

/// Exit code and stderr.
fn run(c: &mut Command) -> (i32, String) {
    let out = c.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn run_to_end(args: &[String], cwd: &Path, env: &[(&str, String)]) -> Duration {
    let t = Instant::now();
    let out = strapcal(cwd)
        .args(args)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    t.elapsed()
}

/// Is `pid` a live (non-zombie) process?
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            let state = s.rsplit(')').next().unwrap_or("").trim_start();
            !state.starts_with('Z') && !state.starts_with('X')
        })
        .unwrap_or(false)
}

/// A stand-in for Chromium (`STRAPCAL_CHROMIUM`): records its pid under
/// `pids/`, sleeps `sleep_s`, then writes `pdf_body` to the
/// `--print-to-pdf=` path. Its sleep is a child process, so a kill of the
/// leader alone would leave it running: only a kill of the group stops
/// both.
fn fake_chromium(dir: &Path, sleep_s: &str, pdf_body: &str) -> PathBuf {
    let pids = dir.join("pids");
    std::fs::create_dir_all(&pids).unwrap();
    let p = dir.join(format!("fake-chromium-{sleep_s}"));
    let script = format!(
        "#!/bin/sh\nout=''\nfor a in \"$@\"; do case \"$a\" in --print-to-pdf=*) out=\"${{a#--print-to-pdf=}}\";; esac; done\n\
         echo $$ > '{pids}'/$$\nsleep {sleep_s} &\necho $! > '{pids}'/$!\nwait\nprintf '{pdf_body}' > \"$out\"\n",
        pids = pids.display()
    );
    std::fs::write(&p, script).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// Every process a fake Chromium recorded has ended.
fn assert_no_orphans(dir: &Path, what: &str) {
    let Ok(rd) = std::fs::read_dir(dir.join("pids")) else {
        return;
    };
    let deadline = Instant::now() + Duration::from_secs(3);
    for e in rd.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        while alive(pid) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            !alive(pid),
            "{what}: Chromium process {pid} outlived strapcal"
        );
        let _ = std::fs::remove_file(e.path());
    }
}

const VALID_PDF: &str = "%%PDF-1.4\\n1 0 obj << >> endobj\\ntrailer << >>\\n%%%%EOF\\n";

/// One publishing command under test: the arguments giving the old and
/// the new output, and the output paths.
struct Case {
    name: &'static str,
    old: Vec<String>,
    new: Vec<String>,
    outputs: Vec<PathBuf>,
    env: Vec<(&'static str, String)>,
}

const SIGNALS: [(i32, &str); 3] = [
    (libc::SIGTERM, "SIGTERM"),
    (libc::SIGINT, "SIGINT"),
    (libc::SIGHUP, "SIGHUP"),
];

/// `n` signals at random moments of `case`'s run; returns how many ended
/// with the new output (exit 0) and how many with the old (128 + signal).
fn signal_case(case: &Case, cwd: &Path, n: usize, rng: &mut Lcg) -> (usize, usize) {
    run_to_end(&case.new, cwd, &case.env);
    let new: Vec<_> = case.outputs.iter().map(|p| snapshot(p)).collect();
    let mut took = Duration::ZERO;
    for _ in 0..2 {
        took = took.max(run_to_end(&case.old, cwd, &case.env));
    }
    let old: Vec<_> = case.outputs.iter().map(|p| snapshot(p)).collect();
    assert_ne!(old, new, "{}: old and new outputs must differ", case.name);
    took = took.max(Duration::from_millis(20));
    let (mut kept_new, mut kept_old) = (0, 0);
    for k in 0..n {
        let delay = took.mul_f64(1.2 * rng.next_f64());
        let (sig, sig_name) = SIGNALS[k % 3];
        let mut child = strapcal(cwd)
            .args(&case.new)
            .envs(case.env.iter().map(|(k, v)| (k, v)))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        // SAFETY: kill(2) on our own child's pid (not yet waited for).
        unsafe {
            libc::kill(child.id() as i32, sig);
        }
        let status = child.wait().unwrap();
        // A signal before strapcal's signal thread exists (the first
        // instants after exec, before `main`) ends it by the signal's
        // default action, before any output was touched: the shell
        // reports 128 + N for it too.
        use std::os::unix::process::ExitStatusExt;
        let code = status
            .code()
            .or_else(|| status.signal().filter(|&s| s == sig).map(|s| 128 + s));
        let what = format!("{} {sig_name} {k} after {delay:?}", case.name);
        let want = match code {
            Some(0) => {
                kept_new += 1;
                &new
            }
            Some(c) if c == 128 + sig => {
                kept_old += 1;
                &old
            }
            other => panic!("{what}: exit {other:?}, expected 0 or {}", 128 + sig),
        };
        for (i, p) in case.outputs.iter().enumerate() {
            assert!(
                snapshot(p) == want[i],
                "{what}: exit {code:?} but {} is not the complete {} output",
                p.display(),
                if code == Some(0) { "new" } else { "old" }
            );
            let left = temporaries(p);
            assert!(left.is_empty(), "{what}: temporaries left {left:?}");
        }
        assert_no_orphans(cwd, &what);
        if code == Some(0) {
            run_to_end(&case.old, cwd, &case.env);
        }
    }
    (kept_new, kept_old)
}

fn static_log(path: &Path, rows: usize) {
    let mut log = String::from("gx,gy,gz,ax,ay,az\n");
    let mut r = Lcg(7);
    for _ in 0..rows {
        let mut v = [0.0; 6];
        for x in &mut v {
            *x = 0.01 * (r.next_f64() - 0.5);
        }
        v[5] += 9.81;
        log.push_str(&format!(
            "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
            v[0], v[1], v[2], v[3], v[4], v[5]
        ));
    }
    std::fs::write(path, log).unwrap();
}

fn sim_args(seed: &str, out: &str) -> Vec<String> {
    s(&[
        "simulate",
        "--imu",
        "industrial-mems",
        "--procedure",
        "tumble-24",
        "--latitude-deg",
        "50",
        "--rate-hz",
        "20",
        "--dwell-s",
        "5",
        "--seed",
        seed,
        "--out",
        out,
        "--force",
    ])
}

/// Case 1: a signal during publishing never destroys the old output —
/// simulate --force, apply into an existing folder, allan with three
/// outputs, report with and without --pdf: ≥ 50 signals each.
#[test]
fn case1_a_signal_during_publishing_leaves_the_old_or_the_new_output() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let mut rng = Lcg(0x23_2026_0523);
    static_log(&cwd.join("log.csv"), 20_000);
    let tumble = root().join("data/sim/kyiv-rlg/tumble-24");
    let sweep = root().join("data/sim/kyiv-rlg/heading-sweep-30");
    let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
    let (t_s, w_s, c_s) = (
        tumble.to_string_lossy().into_owned(),
        sweep.to_string_lossy().into_owned(),
        cal.to_string_lossy().into_owned(),
    );
    let fake = fake_chromium(cwd, "0.05", VALID_PDF);
    let allan = |rate: &str| {
        s(&[
            "allan",
            "log.csv",
            "--rate-hz",
            rate,
            "--csv",
            "a.csv",
            "--kalibr",
            "a.yaml",
            "--plot",
            "a.svg",
            "--force",
        ])
    };
    let report = |pdf: bool, calibrate: bool| {
        let mut v = s(&["report", "--sweep", &w_s]);
        if calibrate {
            v.extend(s(&["--model", "full", "--calibrate-on", &t_s]));
        } else {
            v.extend(s(&["--calibration", &c_s]));
        }
        let out = if pdf { "rep-pdf" } else { "rep" };
        v.extend(s(&["--out", out, "--force"]));
        if pdf {
            v.push("--pdf".into());
        }
        v
    };
    let cases = vec![
        Case {
            name: "simulate --force",
            old: sim_args("1", "sim"),
            new: sim_args("2", "sim"),
            outputs: vec![cwd.join("sim")],
            env: vec![],
        },
        Case {
            name: "apply",
            old: s(&["apply", &w_s, "--calibration", &c_s, "--out", "applied"]),
            new: s(&["apply", &t_s, "--calibration", &c_s, "--out", "applied"]),
            outputs: vec![cwd.join("applied")],
            env: vec![],
        },
        Case {
            name: "allan --csv --kalibr --plot",
            old: allan("100"),
            new: allan("200"),
            outputs: vec![cwd.join("a.csv"), cwd.join("a.yaml"), cwd.join("a.svg")],
            env: vec![],
        },
        Case {
            name: "report",
            old: report(false, false),
            new: report(false, true),
            outputs: vec![cwd.join("rep")],
            env: vec![],
        },
        Case {
            name: "report --pdf",
            old: report(true, false),
            new: report(true, true),
            outputs: vec![cwd.join("rep-pdf")],
            env: vec![("STRAPCAL_CHROMIUM", fake.to_string_lossy().into_owned())],
        },
    ];
    for c in &cases {
        let (new, old) = signal_case(c, cwd, 50, &mut rng);
        eprintln!(
            "case 1, {}: 50 signals, {new} ended with the new output (exit 0), {old} with the old",
            c.name
        );
        assert!(old > 0, "{}: no signal interrupted the run", c.name);
    }
}

/// Case 2: `apply --out` into a hand-made dataset folder (only
/// `dataset.toml` and `samples/`) is refused without `--force`; the
/// user's files are untouched; with `--force` it is replaced.
#[test]
fn case2_apply_does_not_delete_a_hand_made_folder() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let mine = cwd.join("mine");
    std::fs::create_dir_all(mine.join("samples")).unwrap();
    std::fs::write(mine.join("dataset.toml"), "format_version = 1\n").unwrap();
    std::fs::write(mine.join("samples/log.csv"), "t,gx\n0,1\n").unwrap();
    let before = snapshot(&mine);
    let tumble = root().join("data/sim/kyiv-rlg/tumble-24");
    let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
    let apply = |extra: &[&str]| {
        let mut c = strapcal(cwd);
        c.arg("apply")
            .arg(&tumble)
            .arg("--calibration")
            .arg(&cal)
            .args(["--out", "mine"])
            .args(extra);
        run(&mut c)
    };
    let (code, err) = apply(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--force"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_eq!(snapshot(&mine), before, "the user's folder changed");
    // An earlier apply's own output is replaced without --force …
    let (code, err) = apply(&["--force"]);
    assert_eq!(code, 0, "{err}");
    assert!(mine.join("dataset.toml").is_file());
    assert!(!mine.join("samples/log.csv").exists());
    let (code, err) = apply(&[]);
    assert_eq!(code, 0, "{err}");
    // … but not once the user adds a file of their own.
    std::fs::write(mine.join("samples/notes.txt"), "mine").unwrap();
    std::fs::write(mine.join("README"), "mine").unwrap();
    let (code, err) = apply(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(mine.join("README").is_file());
}

fn report_args(out: &str) -> Vec<String> {
    let sweep = root().join("data/sim/kyiv-rlg/heading-sweep-30");
    let cal = root().join("data/calibrations/kyiv-rlg-tumble-24-full.json");
    vec![
        "report".into(),
        "--sweep".into(),
        sweep.to_string_lossy().into_owned(),
        "--calibration".into(),
        cal.to_string_lossy().into_owned(),
        "--out".into(),
        out.into(),
        "--pdf".into(),
    ]
}

/// Leftovers of a report run: the output, staging folders, Chromium
/// profiles under the temporary folder given to the run.
fn assert_nothing_published(cwd: &Path, tmp: &Path, out: &str, what: &str) {
    assert!(!cwd.join(out).exists(), "{what}: an output was published");
    let left = temporaries(&cwd.join(out));
    assert!(left.is_empty(), "{what}: temporaries left {left:?}");
    let profiles: Vec<_> = std::fs::read_dir(tmp)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|f| f.starts_with("strapcal-"))
        .collect();
    assert!(
        profiles.is_empty(),
        "{what}: scratch folders left {profiles:?}"
    );
}

/// Case 3: a PDF that is empty or truncated (Chromium on a full disk) is
/// refused: exit 1, nothing published, the profile outside the output and
/// removed.
#[test]
fn case3_report_pdf_checks_the_pdf_and_publishes_nothing_on_failure() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let tmp = cwd.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    for (name, body) in [
        ("empty", ""),
        (
            "truncated",
            "%%PDF-1.4\\n1 0 obj << /Length 900 >> stream\\nxx",
        ),
        ("not a PDF", "<html>error</html>"),
    ] {
        let fake = fake_chromium(cwd, "0", body);
        let (code, err) = run(strapcal(cwd)
            .args(report_args("rep"))
            .env("STRAPCAL_CHROMIUM", &fake)
            .env("TMPDIR", &tmp));
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains("PDF"), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        assert_nothing_published(cwd, &tmp, "rep", name);
    }
    // A valid one is published, and the profile was not in the output.
    let fake = fake_chromium(cwd, "0", VALID_PDF);
    let (code, err) = run(strapcal(cwd)
        .args(report_args("rep"))
        .env("STRAPCAL_CHROMIUM", &fake)
        .env("TMPDIR", &tmp));
    assert_eq!(code, 0, "{err}");
    assert!(std::fs::read(cwd.join("rep/report.pdf"))
        .unwrap()
        .starts_with(b"%PDF-"));
    assert!(!cwd.join("rep/.chromium-profile").exists());
}

/// Mount a tmpfs of `size` on `dir` (root only); `false` when not possible.
fn mount_tmpfs(dir: &Path, size: &str) -> bool {
    Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
        .arg(dir)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

struct Unmount(PathBuf);
impl Drop for Unmount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Case 3 on a real nearly full disk: the report folder on a small tmpfs;
/// the fake Chromium's 4 MiB PDF does not fit (its write fails part-way,
/// as Chromium's did, and it exits 0). Skipped with a notice when not
/// root or when mount is refused.
#[test]
fn case3_report_pdf_on_a_nearly_full_disk_publishes_nothing() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipping case 3 (full disk): needs root to mount a tmpfs");
        return;
    }
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path().join("small");
    std::fs::create_dir(&cwd).unwrap();
    if !mount_tmpfs(&cwd, "2m") {
        eprintln!("skipping case 3 (full disk): mount -t tmpfs refused");
        return;
    }
    let _guard = Unmount(cwd.clone());
    let tmp = t.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let fake = t.path().join("fake-big");
    std::fs::write(
        &fake,
        "#!/bin/sh\nfor a in \"$@\"; do case \"$a\" in --print-to-pdf=*) out=\"${a#--print-to-pdf=}\";; esac; done\n\
         { printf '%%PDF-1.4\\n'; head -c 4194304 /dev/zero; printf '%%%%EOF\\n'; } > \"$out\" 2>/dev/null\nexit 0\n",
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let (code, err) = run(strapcal(&cwd)
        .args(report_args("rep"))
        .env("STRAPCAL_CHROMIUM", &fake)
        .env("TMPDIR", &tmp));
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_nothing_published(&cwd, &tmp, "rep", "full disk");
    let left: Vec<_> = std::fs::read_dir(&cwd).unwrap().flatten().collect();
    assert!(left.is_empty(), "full disk: left {left:?}");
}

/// Case 4: a hung Chromium is stopped after the time limit
/// (`STRAPCAL_CHROMIUM_TIMEOUT_S`) with its whole process group; exit 1,
/// nothing published, no profile left.
#[test]
fn case4_a_hung_chromium_is_stopped_by_the_timeout_with_its_group() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let tmp = cwd.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let fake = fake_chromium(cwd, "600", VALID_PDF);
    let start = Instant::now();
    let (code, err) = run(strapcal(cwd)
        .args(report_args("rep"))
        .env("STRAPCAL_CHROMIUM", &fake)
        .env("STRAPCAL_CHROMIUM_TIMEOUT_S", "1")
        .env("TMPDIR", &tmp));
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("did not finish in 1 s"), "{err}");
    assert!(err.contains("STRAPCAL_CHROMIUM_TIMEOUT_S"), "{err}");
    // Not a timing test: only that the 600 s sleep did not run out.
    assert!(start.elapsed() < Duration::from_secs(300));
    assert_nothing_published(cwd, &tmp, "rep", "timeout");
    assert_no_orphans(cwd, "timeout");
    // A bad limit is a user's mistake, refused before anything is written.
    let (code, err) = run(strapcal(cwd)
        .args(report_args("rep"))
        .env("STRAPCAL_CHROMIUM", &fake)
        .env("STRAPCAL_CHROMIUM_TIMEOUT_S", "-3")
        .env("TMPDIR", &tmp));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("STRAPCAL_CHROMIUM_TIMEOUT_S"), "{err}");
}

/// Case 4: SIGTERM while Chromium prints kills Chromium's whole group and
/// removes the staging folder and the profile.
#[test]
fn case4_a_signal_while_chromium_prints_kills_it_and_removes_temporaries() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let tmp = cwd.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let fake = fake_chromium(cwd, "600", VALID_PDF);
    let mut child = strapcal(cwd)
        .args(report_args("rep"))
        .env("STRAPCAL_CHROMIUM", &fake)
        .env("TMPDIR", &tmp)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the fake Chromium and its sleep run.
    let deadline = Instant::now() + Duration::from_secs(120);
    while std::fs::read_dir(cwd.join("pids")).map_or(0, |d| d.count()) < 2 {
        assert!(Instant::now() < deadline, "the fake Chromium never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: kill(2) on our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(128 + libc::SIGTERM));
    assert_nothing_published(cwd, &tmp, "rep", "SIGTERM");
    assert_no_orphans(cwd, "SIGTERM");
}

/// Case 4: the flags that keep Chromium off the network (docs/report.md).
#[test]
fn case4_chromium_runs_with_every_background_network_service_off() {
    let flags = strapcal::report::pdf::QUIET_FLAGS;
    for f in [
        "--headless",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-default-apps",
        "--disable-domain-reliability",
        "--dns-prefetch-disable",
        "--disable-breakpad",
        "--disable-client-side-phishing-detection",
        "--no-pings",
    ] {
        assert!(flags.contains(&f), "{f} missing");
    }
    let doc = std::fs::read_to_string(root().join("docs/report.md")).unwrap();
    for f in flags {
        let name = f.split('=').next().unwrap();
        assert!(doc.contains(name), "docs/report.md does not explain {name}");
    }
    assert!(doc.contains("--no-sandbox"));
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Case 5: a subnormal correlation time next to a normal one is refused
/// at its file:line:column by simulate, plan and qualify (it made simulate
/// write NaN samples with exit 0).
#[test]
fn case5_a_subnormal_time_constant_is_refused_at_its_line_and_column() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let shipped = std::fs::read_to_string(root().join("data/imu/industrial-mems.toml")).unwrap();
    let text = if shipped.contains("bias_instability_tau_s") {
        shipped
            .lines()
            .map(|l| {
                if l.trim_start().starts_with("bias_instability_tau_s") {
                    "bias_instability_tau_s = [1e-320, 30.0]".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    } else {
        let at = shipped.find("\n[").unwrap();
        format!(
            "{}\nbias_instability_tau_s = [1e-320, 30.0]{}",
            &shipped[..at],
            &shipped[at..]
        )
    };
    let line = text
        .lines()
        .position(|l| l.starts_with("bias_instability_tau_s"))
        .unwrap()
        + 1;
    write(cwd, "imu.toml", &text);
    let want = format!("imu.toml:{line}:27");
    for args in [
        sim_args("1", "out"),
        s(&["plan", "--procedure", "tumble-24", "--latitude-deg", "50"]),
        s(&[
            "qualify",
            "--procedure",
            "tumble-24",
            "--latitude-deg",
            "50",
            "--target-arcmin",
            "6",
        ]),
    ] {
        let mut c = strapcal(cwd);
        c.args(&args).args(["--imu", "imu.toml"]);
        if args[0] == "simulate" {
            // --imu given twice otherwise; rebuild.
            let mut a = args.clone();
            let k = a.iter().position(|x| x == "industrial-mems").unwrap();
            a[k] = "imu.toml".into();
            c = strapcal(cwd);
            c.args(&a);
        }
        let (code, err) = run(&mut c);
        assert_eq!(code, 2, "{}: {err}", args[0]);
        assert!(err.contains(&want), "{}: {err} (want {want})", args[0]);
        assert!(err.contains("bias_instability_tau_s[0]"), "{err}");
        assert!(!cwd.join("out").exists());
    }
}

fn tumble_copy(dir: &Path) -> PathBuf {
    let src = root().join("data/sim/kyiv-rlg/tumble-24");
    let dst = dir.join("tumble");
    std::fs::create_dir_all(dst.join("steps")).unwrap();
    for e in std::fs::read_dir(&src).unwrap().flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
        }
    }
    for e in std::fs::read_dir(src.join("steps")).unwrap().flatten() {
        std::fs::copy(e.path(), dst.join("steps").join(e.file_name())).unwrap();
    }
    dst
}

/// Case 6: `[site]` heights and gravity out of their documented ranges
/// are refused at their line (height 1e7 gave gravity −21 m/s² and a fit
/// with exit 0; 1e300 a 300-digit number).
#[test]
fn case6_site_values_out_of_range_are_refused_at_their_line() {
    let t = tempfile::tempdir().unwrap();
    let ds = tumble_copy(t.path());
    let manifest = std::fs::read_to_string(ds.join("dataset.toml")).unwrap();
    for (key, value) in [
        ("height_m", "1e7"),
        ("height_m", "1e300"),
        ("height_m", "-600.0"),
        ("gravity_m_s2", "-1.0"),
        ("gravity_m_s2", "1e300"),
        ("gravity_m_s2", "0.5"),
    ] {
        let mut text = String::new();
        let mut line = 0;
        for (i, l) in manifest.lines().enumerate() {
            if l.trim_start().starts_with("height_m") || l.trim_start().starts_with("gravity_m_s2")
            {
                continue;
            }
            text.push_str(l);
            text.push('\n');
            if l.trim() == "[site]" {
                text.push_str(&format!("{key} = {value}\n"));
                line = text.lines().count();
            }
            let _ = i;
        }
        assert!(line > 0, "the manifest has no [site]");
        std::fs::write(ds.join("dataset.toml"), &text).unwrap();
        let (code, err) = run(strapcal(t.path()).args(["calibrate", "tumble"]));
        assert_eq!(code, 2, "{key} = {value}: {err}");
        assert!(
            err.contains(&format!("dataset.toml:{line}")),
            "{key} = {value}: {err}"
        );
        assert!(err.contains(key), "{err}");
        assert!(err.len() < 300, "{err}");
    }
}

/// Case 9: a specification's semantic error carries its line and column.
#[test]
fn case9_specification_errors_have_their_line_and_column() {
    let t = tempfile::tempdir().unwrap();
    let spec = write(
        t.path(),
        "spec.toml",
        "# limits\n[gyro]\nscale_ppm = 100.0\nbias_deg_h = -1\n",
    );
    let e = strapcal::report::spec::Spec::from_path(&spec).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("spec.toml:4:14"), "{msg}");
    assert!(msg.contains("gyro.bias_deg_h"), "{msg}");
}

const TWO_FACES: &str =
    "name = \"two\"\n[[step]]\nkind = \"static\"\nlabel = \"+z\"\nface = \"+z\"\n\
                         [[step]]\nkind = \"static\"\nlabel = \"-z\"\nface = \"-z\"\n";

/// A recording of the two faces in two triad files (10 Hz, 240 s);
/// `gyro_scale` multiplies the gyro file's stamps (1000: milliseconds).
fn split_triads(dir: &Path, gyro_scale: f64) {
    write(dir, "two.toml", TWO_FACES);
    let mut a = String::from("t,ax,ay,az\n");
    let mut g = String::from("t,gx,gy,gz\n");
    for i in 0..2400 {
        let t = i as f64 * 0.1;
        let az = if i < 1200 { 9.81 } else { -9.81 };
        a.push_str(&format!("{t:.1},0,0,{az}\n"));
        g.push_str(&format!("{},0,0,0\n", t * gyro_scale));
    }
    write(dir, "accel.csv", &a);
    write(dir, "gyro.csv", &g);
    write(
        dir,
        "dataset.toml",
        "format_version = 1\nimu = \"t\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\npath = \"two.toml\"\n\
         [gyro]\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\nfile = \"gyro.csv\"\n\
         [accel]\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]\nfile = \"accel.csv\"\n\
         [samples]\nrate_hz = 10.0\nlayout = \"continuous\"\ntime_column = \"t\"\n\
         [[step]]\nlabel = \"+z\"\nrows = [0, 1200]\n[[step]]\nlabel = \"-z\"\nrows = [1200, 2400]\n",
    );
}

/// Case 7: gyro stamps in ms against accelerometer stamps in s are
/// refused, naming both files, the shares and the likely unit (2 397 of
/// 2 400 gyro rows were never used, silently).
#[test]
fn case7_split_triad_files_on_different_time_scales_are_refused() {
    let t = tempfile::tempdir().unwrap();
    split_triads(t.path(), 1.0);
    let (code, err) = run(strapcal(t.path()).args(["inspect", "."]));
    assert_eq!(code, 0, "same scale: {err}");
    split_triads(t.path(), 1000.0);
    let (code, err) = run(strapcal(t.path()).args(["inspect", "."]));
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    for want in [
        "accel.csv",
        "gyro.csv",
        "milliseconds against seconds",
        "% of the gyro's 2400 rows",
    ] {
        assert!(err.contains(want), "{want}: {err}");
    }
}

/// Case 8: an empty label cell is an error in the last column as in the
/// first (398 of 400 rows were dropped silently when it was last).
#[test]
fn case8_empty_label_cells_are_an_error_in_the_first_and_the_last_column() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    write(d, "two.toml", TWO_FACES);
    let manifest = "format_version = 1\nimu = \"t\"\n[site]\ngravity_m_s2 = 9.81\n[procedure]\npath = \"two.toml\"\n\
         [gyro]\nunit = \"rad/s\"\ncolumns = [\"gx\", \"gy\", \"gz\"]\n[accel]\nunit = \"m/s2\"\ncolumns = [\"ax\", \"ay\", \"az\"]\n\
         [samples]\nrate_hz = 10.0\nlayout = \"continuous\"\nfile = \"log.csv\"\nsegmentation = \"column\"\nlabel_column = \"part\"\n";
    write(d, "dataset.toml", manifest);
    for last in [false, true] {
        let mut log = String::from(if last {
            "ax,ay,az,gx,gy,gz,part\n"
        } else {
            "part,ax,ay,az,gx,gy,gz\n"
        });
        for i in 0..400 {
            let (label, az) = match i {
                0..=199 => ("+z", 9.81),
                _ => ("-z", -9.81),
            };
            let label = if i == 1 || i == 300 { "" } else { label };
            if last {
                log.push_str(&format!("0,0,{az},0,0,0,{label}\n"));
            } else {
                log.push_str(&format!("{label},0,0,{az},0,0,0\n"));
            }
        }
        write(d, "log.csv", &log);
        let (code, err) = run(strapcal(d).args(["inspect", "."]));
        let col = if last { 7 } else { 1 };
        assert_eq!(code, 2, "label column last = {last}: {err}");
        assert!(err.contains(&format!("log.csv:3:{col}")), "{err}");
        assert!(err.contains("empty label cell"), "{err}");
    }
}

/// Case 9: qualify's errors name their flag; an echoed header is capped;
/// the free-space message uses a unit that shows its digits.
#[test]
fn case9_errors_name_their_place_and_cap_echoed_text() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let q = |extra: &[&str]| {
        let mut c = strapcal(d);
        c.args([
            "qualify",
            "--imu",
            "industrial-mems",
            "--latitude-deg",
            "50",
        ])
        .args(extra);
        run(&mut c)
    };
    let (code, err) = q(&["--procedure", "tumble-24", "--target-arcmin", "4.9e-324"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--target-arcmin"), "{err}");
    write(
        d,
        "turns.toml",
        "name = \"turns\"\n[[step]]\nkind = \"turn\"\nlabel = \"t1\"\nface = \"+z\"\ntable_deg = 0.0\naxis = \"z\"\nangle_deg = 90.0\nduration_s = 10.0\n",
    );
    let (code, err) = q(&["--procedure", "turns.toml", "--target-arcmin", "6"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--procedure"), "{err}");
    assert!(err.contains("no static position"), "{err}");
    // A missing column quotes at most 200 characters of the header.
    let names: Vec<String> = (0..20_000).map(|k| format!("c{k}")).collect();
    let log = format!("{}\n{}\n", names.join(","), vec!["0"; 20_000].join(","));
    write(d, "wide.csv", &log);
    let (code, err) =
        run(strapcal(d).args(["allan", "wide.csv", "--rate-hz", "100", "--columns", "gx"]));
    assert_eq!(code, 2, "{err}");
    assert!(
        err.len() < 1000,
        "{} bytes: {}",
        err.len(),
        &err[..300.min(err.len())]
    );
    assert_eq!(
        strapcal::error::echo(&"x".repeat(1000)),
        format!("{}… (800 more characters)", "x".repeat(200))
    );
}

/// Case 10: the free fixture honours `--max-iters` and names it when the
/// limit is reached.
#[test]
fn case10_the_free_fixture_honours_max_iters() {
    let t = tempfile::tempdir().unwrap();
    // A hand-held session: 18 random attitudes, the free fixture's design.
    let (code, err) = run(strapcal(t.path()).args([
        "simulate",
        "--imu",
        "industrial-mems",
        "--procedure",
        "free-positions",
        "--positions",
        "18",
        "--latitude-deg",
        "50",
        "--rate-hz",
        "50",
        "--dwell-s",
        "5",
        "--seed",
        "3",
        "--out",
        "hh",
    ]));
    assert_eq!(code, 0, "{err}");
    let (code, err) = run(strapcal(t.path()).args(["calibrate", "hh", "--fixture", "free"]));
    assert_eq!(code, 0, "{err}");
    let (code, err) =
        run(strapcal(t.path()).args(["calibrate", "hh", "--fixture", "free", "--max-iters", "1"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--max-iters"), "{err}");
    assert!(err.contains("within 1 iterations"), "{err}");
}

/// Case 11: an allocation failure (under `ulimit -v`) is one line and exit
/// 1, not an abort (exit 134) with a backtrace. The log (3 million rows,
/// a 130 KB gzip) needs more than the 50 MB allowed: the bounded Allan
/// store keeps up to 48 MiB of running sums in memory before it spills
/// (docs/allan.md), beside the reader's buffers.
#[test]
fn case11_an_allocation_failure_is_one_line_and_exit_1() {
    let t = tempfile::tempdir().unwrap();
    let path = t.path().join("big.csv.gz");
    {
        use std::io::Write;
        let f = std::fs::File::create(&path).unwrap();
        let mut gz = flate2::write::GzEncoder::new(f, flate2::Compression::default());
        gz.write_all(b"gx,gy,gz\n").unwrap();
        let rows = "0.001,0.002,0.003\n".repeat(10_000);
        for _ in 0..300 {
            gz.write_all(rows.as_bytes()).unwrap();
        }
        gz.finish().unwrap();
    }
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 50000 && exec '{}' --quiet allan '{}' --rate-hz 100",
            bin().display(),
            path.display()
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("strapcal: error: out of memory: an allocation of "),
        "{err}"
    );
}

/// Case 4: no DNS query while Chromium prints the PDF. Chromium runs
/// under `strace` (a wrapper given as `STRAPCAL_CHROMIUM`); the trace
/// must show no `connect` to port 53 and no query for a Google host
/// (before the fix: `clients2.google.com`, `accounts.google.com`). Skipped
/// with a notice without /usr/bin/chromium or strace.
#[test]
fn case4_no_dns_query_while_chromium_prints() {
    let chromium = Path::new("/usr/bin/chromium");
    let strace = Path::new("/usr/bin/strace");
    if !chromium.is_file() || !strace.is_file() {
        if std::env::var("STRAPCAL_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1") {
            panic!("STRAPCAL_REQUIRE_CHROMIUM=1 but chromium or strace is absent");
        }
        eprintln!("skipping case 4 (DNS): needs /usr/bin/chromium and /usr/bin/strace");
        return;
    }
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let trace = cwd.join("trace.txt");
    let wrapper = write(
        cwd,
        "traced-chromium",
        &format!(
            "#!/bin/sh\nexec {} -f -qq -s 64 -e trace=connect,sendto,sendmmsg -o '{}' {} \"$@\"\n",
            strace.display(),
            trace.display(),
            chromium.display()
        ),
    );
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755)).unwrap();
    let (code, err) = run(strapcal(cwd)
        .args(report_args("rep"))
        .env("STRAPCAL_CHROMIUM", &wrapper));
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&trace).expect("strace wrote no trace");
    assert!(
        text.lines().count() > 10,
        "the trace is too short to be Chromium's"
    );
    let dns: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("htons(53)") || l.contains("\\6google") || l.contains("googleapis"))
        .take(5)
        .collect();
    assert!(dns.is_empty(), "DNS traffic: {dns:?}");
}

/// A little-endian MCAP string or byte array: its length, then the bytes.
fn mcap_prefixed(len_bytes: usize, b: &[u8]) -> Vec<u8> {
    let mut v = (b.len() as u64).to_le_bytes()[..len_bytes].to_vec();
    v.extend_from_slice(b);
    v
}

fn mcap_record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut v = vec![opcode];
    v.extend_from_slice(&(body.len() as u64).to_le_bytes());
    v.extend_from_slice(body);
    v
}

/// Fuzz finding of issue 23 item 12 (target `mcap`): a zstd chunk whose
/// first inner record claims 2⁶⁰ bytes made the `mcap` crate reserve them
/// (exit 1 "out of memory" at best). Built by hand from the MCAP
/// specification (mcap.dev/spec: header 0x01, chunk 0x06 with
/// start/end time, uncompressed size and CRC, compression string and
/// records byte array; data end 0x0F; footer 0x02): bad input, exit 2,
/// one line naming the file.
#[test]
fn case12_an_mcap_chunk_claiming_a_huge_record_is_bad_input() {
    let t = tempfile::tempdir().unwrap();
    let cwd = t.path();
    let mut inner = vec![0x05u8];
    inner.extend_from_slice(&(1u64 << 60).to_le_bytes());
    inner.extend_from_slice(&[0u8; 16]);
    let compressed = zstd::encode_all(&inner[..], 3).unwrap();
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes());
    chunk.extend(mcap_prefixed(4, b"zstd"));
    chunk.extend(mcap_prefixed(8, &compressed));
    let mut header = mcap_prefixed(4, b"ros2");
    header.extend(mcap_prefixed(4, b"hand-made"));
    let mut file = b"\x89MCAP0\r\n".to_vec();
    file.extend(mcap_record(0x01, &header));
    file.extend(mcap_record(0x06, &chunk));
    file.extend(mcap_record(0x0F, &0u32.to_le_bytes()));
    file.extend(mcap_record(0x02, &[0u8; 20]));
    file.extend_from_slice(b"\x89MCAP0\r\n");
    std::fs::write(cwd.join("corrupt.mcap"), &file).unwrap();
    for args in [
        s(&["allan", "corrupt.mcap", "--topic", "/imu/data"]),
        s(&["allan", "corrupt.mcap"]),
    ] {
        let (code, err) = run(strapcal(cwd).args(&args));
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains("corrupt.mcap"), "{args:?}: {err}");
        assert!(!err.contains("out of memory"), "{args:?}: {err}");
    }
}
