//! Writing simulated datasets: files, determinism, atomicity, refusal to
//! overwrite, and the CLI's errors.

use crate::support::strapcal;
use std::io::Read;
use std::path::Path;
use strapcal::dataset::manifest::Manifest;
use strapcal::dataset::procedure::resolve;
use strapcal::sensor::imu::ImuPreset;
use strapcal::simulate::{write_dataset, SimConfig};

fn cfg(gzip: bool) -> SimConfig {
    let p = resolve("ferraris", Path::new(".")).unwrap();
    let imu = ImuPreset::builtin("tactical-fog").unwrap().draw_instance(4);
    let mut c = SimConfig::new(p, imu, 50.45f64.to_radians(), 11);
    c.dwell_s = Some(2.0);
    c.rate_hz = 20.0;
    c.gzip = gzip;
    c
}

fn read_all(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn dataset_files_are_complete_and_byte_identical() {
    let tmp = tempfile::tempdir().unwrap();
    for gzip in [false, true] {
        let (a, b) = (
            tmp.path().join(format!("a{gzip}")),
            tmp.path().join(format!("b{gzip}")),
        );
        let c = cfg(gzip);
        let (s, w) = write_dataset(&c, &a, false, &[], &[], &mut |_| {}).unwrap();
        write_dataset(&c, &b, false, &[], &[], &mut |_| {}).unwrap();
        assert_eq!(
            read_all(&a),
            read_all(&b),
            "same inputs and seed, different bytes"
        );
        let m = Manifest::from_path(&a.join("dataset.toml")).unwrap();
        let labels: Vec<&str> = m.steps.iter().map(|s| s.label.as_str()).collect();
        let want: Vec<&str> = c.procedure.steps.iter().map(|s| s.label()).collect();
        assert_eq!(labels, want);
        assert_eq!(m.procedure.name.as_deref(), Some("ferraris"));
        // Every step file: the header and one row per sample.
        for (spec, avg) in m.steps.iter().zip(&s.averages) {
            let path = a.join(spec.file.as_ref().unwrap());
            let mut text = String::new();
            if gzip {
                flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap())
                    .read_to_string(&mut text)
                    .unwrap();
            } else {
                text = std::fs::read_to_string(&path).unwrap();
            }
            let mut lines = text.lines();
            assert_eq!(lines.next(), Some("t,gx,gy,gz,ax,ay,az"));
            let rows: Vec<&str> = lines.collect();
            assert_eq!(rows.len() as u64, avg.count);
            // The file's mean equals the in-memory mean to the printed precision.
            let mean_ax: f64 = rows
                .iter()
                .map(|r| r.split(',').nth(4).unwrap().parse::<f64>().unwrap())
                .sum::<f64>()
                / rows.len() as f64;
            assert!((mean_ax - avg.f_m_s2.x).abs() < 1e-8 * (1.0 + avg.f_m_s2.x.abs()));
        }
        let truth: serde_json::Value =
            serde_json::from_slice(&std::fs::read(a.join("truth.json")).unwrap()).unwrap();
        assert_eq!(truth["seed"], 11);
        assert_eq!(truth["imu"]["instance_seed"], 4);
        assert!(w.files.contains(&"imu-instance.toml".to_string()));
        // The saved instance is the one used.
        let inst = strapcal::sensor::imu::ImuInstance::from_toml_str(
            &std::fs::read_to_string(a.join("imu-instance.toml")).unwrap(),
            Path::new("i"),
        )
        .unwrap();
        assert!(
            (inst.errors.gyro.bias - c.imu.errors.gyro.bias).norm()
                < 1e-11 * c.imu.errors.gyro.bias.norm()
        );
    }
    // Nothing temporary left next to the outputs.
    let names: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
}

#[test]
fn refuses_a_non_empty_directory_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let e = write_dataset(&cfg(false), &out, false, &[], &[], &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("pass --force"), "{e}");
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "mine"
    );
    // An input inside the directory is never replaced, even with --force.
    let e = write_dataset(
        &cfg(false),
        &out,
        true,
        &[&out.join("keep.txt")],
        &[],
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("inside the output directory"), "{e}");
    write_dataset(&cfg(false), &out, true, &[], &[], &mut |_| {}).unwrap();
    assert!(!out.join("keep.txt").exists());
    assert!(out.join("dataset.toml").exists());
}

#[test]
fn failure_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let mut c = cfg(false);
    c.rate_hz = -1.0;
    assert!(write_dataset(&c, &out, false, &[], &[], &mut |_| {}).is_err());
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);
}

#[test]
fn cli_bad_input_exits_2_with_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--imu", "no-such-imu"], "--imu"),
        (
            vec!["--imu", "nav-rlg", "--procedure", "no-such"],
            "procedure",
        ),
        (
            vec!["--imu", "nav-rlg", "--latitude-deg", "95"],
            "--latitude-deg",
        ),
        (vec!["--imu", "nav-rlg", "--rate-hz", "0"], "--rate-hz"),
        (vec!["--imu", "nav-rlg", "--output", "counts"], "--output"),
        (vec!["--imu", "nav-rlg", "--up", "+q"], "--up"),
        (
            vec!["--imu", "nav-rlg", "--procedure", "tumble-24", "--up", "+x"],
            "cannot be re-oriented",
        ),
        (
            vec!["--imu", "nav-rlg", "--mount-arcsec", "1,2"],
            "--mount-arcsec",
        ),
    ];
    for (args, field) in cases {
        let mut cmd = strapcal();
        cmd.arg("--quiet").arg("simulate");
        let mut all: Vec<&str> = vec![
            "--procedure",
            "six-position",
            "--latitude-deg",
            "50.45",
            "--out",
        ];
        let out_s = out.to_str().unwrap();
        all.push(out_s);
        // Later flags override earlier ones in the defaults above.
        let mut merged: Vec<String> = Vec::new();
        let mut i = 0;
        while i < all.len() {
            if !args.contains(&all[i]) {
                merged.push(all[i].into());
                merged.push(all[i + 1].into());
            }
            i += 2;
        }
        merged.extend(args.iter().map(|s| s.to_string()));
        let o = cmd.args(&merged).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{merged:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(field), "{merged:?}: {err}");
        assert!(!out.exists(), "{merged:?} wrote output");
    }
}

#[test]
fn cli_draws_an_instance_that_imu_accepts() {
    let tmp = tempfile::tempdir().unwrap();
    let inst = tmp.path().join("unit.toml");
    strapcal()
        .args([
            "simulate",
            "--draw-instance",
            inst.to_str().unwrap(),
            "--imu",
            "consumer-mems",
            "--instance-seed",
            "3",
        ])
        .assert()
        .success();
    let out = tmp.path().join("o");
    let o = strapcal()
        .args([
            "--quiet",
            "simulate",
            "--procedure",
            "six-position",
            "--imu",
            inst.to_str().unwrap(),
            "--latitude-deg",
            "50:27:00",
            "--seed",
            "2",
            "--dwell-s",
            "1",
            "--rate-hz",
            "10",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["instance_seed"], 3);
    assert_eq!(doc["steps"].as_array().unwrap().len(), 6);
    // --draw-instance refuses an instance as its source.
    let o = strapcal()
        .args([
            "simulate",
            "--draw-instance",
            tmp.path().join("x.toml").to_str().unwrap(),
            "--imu",
            inst.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn cli_procedure_show_json() {
    let o = strapcal()
        .args([
            "procedure",
            "show",
            "heading-sweep-30",
            "--latitude-deg",
            "50:27:00",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let steps = doc["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 12);
    // +y up, heading 0 at 50.45°: body y up reads Ω sin φ = 11.5977 deg/h,
    // body z (south) reads −Ω cos φ = −9.5774 deg/h (Ω = 15.041067 deg/h).
    let w = &steps[0]["omega_deg_h"];
    assert!((w[1].as_f64().unwrap() - 11.5977).abs() < 1e-4);
    assert!((w[2].as_f64().unwrap() + 9.5774).abs() < 1e-4);
    let o = strapcal()
        .args(["procedure", "list", "--json"])
        .output()
        .unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The shipped procedures (procedures/*.toml, dataset::procedure::BUILTIN).
    assert_eq!(doc["procedures"].as_array().unwrap().len(), 8);
    let o = strapcal()
        .args(["procedure", "show", "tumble-24", "--up", "+x"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn cli_accepts_json_instances_and_procedure_files() {
    let tmp = tempfile::tempdir().unwrap();
    // An instance as JSON (the InstanceFile fields).
    let inst = ImuPreset::builtin("nav-rlg").unwrap().draw_instance(8);
    let json = tmp.path().join("unit.json");
    std::fs::write(&json, serde_json::to_string(&inst.to_file()).unwrap()).unwrap();
    // A procedure given by path, re-oriented.
    let proc_path = tmp.path().join("mine.toml");
    std::fs::write(
        &proc_path,
        "name = \"mine\"\n[[step]]\nkind = \"static\"\nlabel = \"+z 000\"\nface = \"+z\"\n\n[[step]]\nkind = \"static\"\nlabel = \"+z 180\"\nface = \"+z\"\ntable_deg = 180.0\n",
    )
    .unwrap();
    let out = tmp.path().join("o");
    let o = strapcal()
        .args([
            "--quiet",
            "simulate",
            "--procedure",
            proc_path.to_str().unwrap(),
            "--up",
            "-x",
            "--imu",
            json.to_str().unwrap(),
            "--latitude-deg",
            "10",
            "--dwell-s",
            "1",
            "--rate-hz",
            "5",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = Manifest::from_path(&out.join("dataset.toml")).unwrap();
    assert_eq!(m.procedure.path.as_deref(), Some("procedure.toml"));
    assert_eq!(m.procedure.up.as_deref(), Some("-x"));
    assert_eq!(m.steps[1].label, "-x 180");
    assert_eq!(
        std::fs::read(out.join("procedure.toml")).unwrap(),
        std::fs::read(&proc_path).unwrap()
    );
    let t: strapcal::simulate::Truth =
        serde_json::from_slice(&std::fs::read(out.join("truth.json")).unwrap()).unwrap();
    assert_eq!(t.imu.instance_seed, Some(8));
    // A malformed instance file: exit 2 with file:line:column.
    let bad = tmp.path().join("bad.toml");
    std::fs::write(
        &bad,
        "format_version = 1\nkind = \"instance\"\nname = \"x\"\npreset = \"p\"\ncolour = 1\n",
    )
    .unwrap();
    let drawn = tmp.path().join("x.toml");
    let o = strapcal()
        .args([
            "simulate",
            "--draw-instance",
            drawn.to_str().unwrap(),
            "--imu",
            bad.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.toml:"), "{err}");
    assert!(!drawn.exists());
}
