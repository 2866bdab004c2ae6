//! `history` on units simulated with a known bias drift (4 units × 4
//! sessions 120 days apart, `--drift-per-year 100`): the flagged changes
//! are those whose true change (from the sessions' truth.json) exceeds
//! 3σ. Monte Carlo over the simulated drifts: a change whose true size is
//! under 0.5σ is never flagged and one over 5.5σ always (each fails with
//! probability ≈ 0.6 % for a Gaussian estimate; the seed is fixed), and
//! flag and truth agree on at least 85 % of all changes (docs/records.md
//! gives the rate measured). Run on both backends.

mod records_support;
use records_support::*;

fn truth_biases(dir: &std::path::Path) -> Vec<(String, f64)> {
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let e = &t["errors"];
    let mut v = Vec::new();
    for (i, a) in ["x", "y", "z"].iter().enumerate() {
        v.push((
            format!("gyro.bias.{a}"),
            e["gyro_bias_rad_s"][i].as_f64().unwrap(),
        ));
        v.push((
            format!("accel.bias.{a}"),
            e["accel_bias_m_s2"][i].as_f64().unwrap(),
        ));
    }
    v
}

#[test]
fn flagged_changes_are_the_true_changes_beyond_three_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "H", 4, 4, 100.0, 21);
    for b in backends("records_history", dir.path()) {
        ok(bin()
            .args(["batch", "--record", "--jobs", "2", "--db", &b.db])
            .arg(&lot));
        let (mut agree, mut total, mut flagged) = (0usize, 0usize, 0usize);
        for u in 1..=4 {
            let serial = format!("H-{u:04}");
            let h = json(&ok(
                bin().args(["history", &serial, "--json", "--db", &b.db])
            ));
            assert_eq!(h["calibrations"].as_array().unwrap().len(), 4);
            let truths: Vec<Vec<(String, f64)>> = (1..=4)
                .map(|k| truth_biases(&lot.join(format!("unit-{u:04}-s{k}"))))
                .collect();
            for p in h["parameters"].as_array().unwrap() {
                let name = p["name"].as_str().unwrap();
                if !name.contains(".bias.") {
                    continue;
                }
                for (k, c) in p["changes"].as_array().unwrap().iter().enumerate() {
                    let t = |s: usize| truths[s].iter().find(|(n, _)| n == name).unwrap().1;
                    let true_delta = t(k + 1) - t(k);
                    let sigma = c["sigma"].as_f64().unwrap();
                    let z_true = true_delta / sigma;
                    let f = c["flagged"].as_bool().unwrap();
                    if z_true.abs() < 0.5 {
                        assert!(!f, "{serial} {name} change {k}: flagged at true z {z_true}");
                    }
                    if z_true.abs() > 5.5 {
                        assert!(
                            f,
                            "{serial} {name} change {k}: not flagged at true z {z_true}"
                        );
                    }
                    total += 1;
                    flagged += usize::from(f);
                    agree += usize::from(f == (z_true.abs() > 3.0));
                }
            }
        }
        let rate = agree as f64 / total as f64;
        eprintln!(
            "{}: {flagged} of {total} bias changes flagged; flag and truth (|Δ_true| > 3σ) agree on {agree} ({:.1} %)",
            b.name,
            100.0 * rate
        );
        assert_eq!(total, 4 * 3 * 6);
        assert!(rate >= 0.85, "agreement {rate}");
        assert!(
            flagged > 0 && flagged < total,
            "the drift should flag some changes and not all"
        );
    }
}
