//! Fuzz target `ros2_sqlite`: the checks are in `fuzz/checks.rs`, shared with
//! the stable replay `tests/fuzz_replay.rs`.
#![no_main]

#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::ros2_sqlite(data));
