//! SIGKILL of a recording batch at pseudo-random moments (30 tries per
//! backend): afterwards the database opens, holds only whole records
//! (every record's parameter count is the one it was written with), and
//! the next run completes the batch with exactly one record per unit.
#![cfg(unix)]

mod records_support;
use records_support::*;
use std::time::Duration;

#[test]
fn sigkill_leaves_only_whole_records_and_the_batch_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let lot = dir.path().join("lot");
    simulate_lot(&lot, "K", 6, 1, 0.0, 13);
    // A fixed LCG (Knuth's MMIX constants): the same moments every run.
    let mut state: u64 = 0x5eed;
    let mut next_ms = |max: u64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) % max
    };
    for b in backends("records_kill", dir.path()) {
        // How long one full batch takes here bounds the kill moments.
        let t0 = std::time::Instant::now();
        let probe = dir.path().join(format!("probe-{}.db", b.name));
        ok(bin()
            .args(["batch", "--record", "--jobs", "2", "--db"])
            .arg(&probe)
            .arg(&lot));
        let full_ms = (t0.elapsed().as_millis() as u64).max(50);
        for _ in 0..30 {
            let mut child = bin()
                .args(["batch", "--record", "--jobs", "2", "--db", &b.db])
                .arg(&lot)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(next_ms(full_ms)));
            let _ = child.kill(); // SIGKILL
            let _ = child.wait();
            let recs = records(&b.db, &[]);
            assert_whole(&recs);
            assert!(recs.len() <= 6);
        }
        let done = json(&ok(bin()
            .args(["batch", "--record", "--jobs", "2", "--json", "--db", &b.db])
            .arg(&lot)));
        assert_eq!(done["failed"], 0);
        let recs = records(&b.db, &[]);
        assert_eq!(recs.len(), 6, "{}", b.name);
        assert_whole(&recs);
    }
}
