//! strapcal's integration tests, as one test binary (`cargo test --test it`):
//! one module per topic, linked once instead of once per file (ripgrep's
//! `tests/tests.rs` layout). Test names read `it::<module>::<test>`, e.g.
//! `cargo test --release --test it faults::` runs the fault tests only.
//!
//! Shared helpers: [`support`] (the checkout's root, the `strapcal` command,
//! JSON), [`external`] (the real recordings in `../shared/external`, skipped
//! with a notice when absent), [`calibrate_support`] and
//! [`handheld_support`] (simulated sessions with known errors). A new test
//! file is `tests/it/<topic>.rs` plus one `mod <topic>;` line below.

mod support;

#[allow(dead_code)]
mod calibrate_support;
mod external;
#[allow(dead_code)]
mod handheld_support;
#[allow(dead_code)]
mod records_support;

mod alignment;
mod allan_cli;
mod allan_correctness;
mod allan_manifest;
mod allan_properties;
mod apply_log;
mod budget_paper;
mod calibrate_cli;
mod calibrate_ferraris;
mod calibrate_free;
mod calibrate_joint;
mod calibrate_model;
mod calibrate_sim;
mod calibration_files;
mod calibration_roundtrip;
mod certificate;
mod cli_foundation;
mod cli_language;
mod cli_render;
mod dataset;
mod dataset_checks;
mod dataset_corpus;
mod dataset_props;
mod dataset_readers;
mod dataset_shipped;
mod detect_real;
mod edge_sigma;
mod fault_props;
mod faults;
mod faults_campaign2;
mod first_contact;
mod fit_recovery;
mod formats_apply;
mod formats_external;
mod formats_reference;
mod free_fixture;
mod free_fixture_sim;
mod fuzz_replay;
mod holds_detect;
#[cfg(unix)]
mod kill;
mod lab3;
mod latitude_dataset;
mod latitude_paper;
mod layers;
mod misfit;
mod nist_strd;
mod number_format;
mod number_format_library;
mod perf3;
mod perf_allan_bounded;
mod perf_ingest_parallel;
mod plan_free;
mod procedure_builtin;
mod qualify_cli;
mod qualify_model;
mod qualify_monte_carlo;
mod real_readers;
mod records_commands;
mod records_concurrency;
mod records_history;
mod records_kill;
mod records_lot;
mod records_manifest;
mod report_browser;
mod report_cli;
mod report_first_page;
mod shipped_calibration;
mod simulate_dataset;
mod simulate_handheld;
mod simulate_model;
mod simulate_roundtrip;
mod simulate_shipped;
mod sweep_harmonic;
mod sweep_sim;
mod sweep_uncertainty;
mod text_ingest;
