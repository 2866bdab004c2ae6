//! The calibration shipped for the README's main command is exactly what
//! `strapcal calibrate` produces from the shipped tumble session today.

use assert_cmd::Command;

#[test]
fn shipped_calibration_is_reproduced_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.json");
    let status = Command::cargo_bin("strapcal")
        .unwrap()
        .args([
            "calibrate",
            "data/sim/kyiv-rlg/tumble-24",
            "--model",
            "full",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let shipped = std::fs::read("data/calibrations/kyiv-rlg-tumble-24-full.json").unwrap();
    let fresh = std::fs::read(&out).unwrap();
    assert!(
        shipped == fresh,
        "regenerate with: strapcal calibrate data/sim/kyiv-rlg/tumble-24 --model full --out data/calibrations/kyiv-rlg-tumble-24-full.json --force"
    );
}
