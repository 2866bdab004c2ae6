//! The command-line interface: argument definitions (clap) and one `run`
//! function per command. Each command builds one typed `Serialize`
//! document and hands it to [`output::emit`] with its own `text` function:
//! a human-readable table by default, the stable JSON document with
//! `--json` (field names carry their units; documented in the README).
//! Warnings and notes go to stderr through [`output::warn_line`] and the
//! dataset helpers of [`output`]; nothing else prints.

use clap::{Parser, Subcommand};
use strapcal::error::Result;

pub mod allan;
pub mod apply;
pub mod args;
pub mod batch;
pub mod budget;
pub mod calibrate;
pub mod history;
pub mod inspect;
pub mod latitude;
pub mod lot;
pub mod output;
pub mod plan;
pub mod procedure;
pub mod qualify;
pub mod records;
pub mod report;
pub mod simulate;
pub mod sweep;

/// strapcal — latitude, calibration and qualification for strapdown IMUs.
#[derive(Debug, Parser)]
#[command(name = "strapcal", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// Hide progress bars.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands. (Parsed once per process, so variant sizes do not matter.)
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Latitude and coarse alignment from averaged gyro and accelerometer outputs.
    Latitude(latitude::Args),
    /// The error budget: allowed vertical-gyro drift and accelerometer error for latitude targets.
    Budget(budget::Args),
    /// Rotation-table procedures: list them, show their steps and expected outputs.
    Procedure(procedure::Args),
    /// Simulate an IMU session on a rotation table and write it as a dataset.
    Simulate(simulate::Args),
    /// Read a dataset and print per-step averages, spreads, standard errors and checks.
    Inspect(inspect::Args),
    /// Overlapping Allan deviation of an IMU log: curves, χ² intervals, noise terms, plot, Kalibr imu.yaml.
    Allan(allan::Args),
    /// Predict the latitude accuracy an IMU can reach with a procedure, and the dwell it needs.
    Qualify(qualify::Args),
    /// Fit the sensor errors to a rotation-table session; write a calibration file.
    Calibrate(calibrate::Args),
    /// Write a dataset corrected with a calibration file.
    Apply(apply::Args),
    /// Latitude error versus table heading before/after calibration (the paper's Fig. 3).
    Sweep(sweep::Args),
    /// Expected precision of a procedure for an IMU class, before any data.
    Plan(plan::Args),
    /// One report per calibration run: summary, provenance, data quality, calibration, Fig. 3 (HTML, Markdown, JSON, PDF).
    Report(report::Args),
    /// The records database: apply its migrations, list its records.
    Records(records::Args),
    /// Every recorded calibration of one unit: values with U (k = 2), changes, z, drift per year, flags.
    History(history::Args),
    /// Lot qualification from the records: verdicts, yield, mean/SD/Cpk per parameter, outliers.
    Lot(lot::Args),
    /// Calibrate (and record) every dataset of a list on worker threads; resumable, shardable.
    Batch(batch::Args),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) on stdout.
    Completions(CompletionsArgs),
    /// Print the manual page (roff, `man -l -`) on stdout.
    Man,
}

/// Arguments of `strapcal completions`.
#[derive(Debug, clap::Args)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: clap_complete::Shell,
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    run_command(cli).map_err(|e| e.map_argument(args::flag_for))
}

fn run_command(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Latitude(a) => latitude::run(&a, cli.quiet),
        Command::Budget(a) => budget::run(&a),
        Command::Procedure(a) => procedure::run(&a),
        Command::Simulate(a) => simulate::run(&a, cli.quiet),
        Command::Inspect(a) => inspect::run(&a, cli.quiet),
        Command::Allan(a) => allan::run(&a, cli.quiet),
        Command::Qualify(a) => qualify::run(&a),
        Command::Calibrate(a) => calibrate::run(&a, cli.quiet),
        Command::Apply(a) => apply::run(&a, cli.quiet),
        Command::Sweep(a) => sweep::run(&a, cli.quiet),
        Command::Plan(a) => plan::run(&a),
        Command::Report(a) => report::run(&a, cli.quiet),
        Command::Records(a) => records::run(&a),
        Command::History(a) => history::run(&a),
        Command::Lot(a) => lot::run(&a),
        Command::Batch(a) => batch::run(&a, cli.quiet),
        Command::Completions(a) => {
            let mut out = Vec::new();
            clap_complete::generate(a.shell, &mut command(), "strapcal", &mut out);
            output::stdout_bytes(&out)
        }
        Command::Man => {
            let mut out = Vec::new();
            clap_mangen::Man::new(command())
                .render(&mut out)
                .map_err(|e| {
                    strapcal::error::Error::Computation(format!(
                        "cannot render the manual page: {e}"
                    ))
                })?;
            output::stdout_bytes(&out)
        }
    }
}

/// The command-line definition with one change to clap's defaults: every
/// option that takes a value accepts a negative number (`--rate-hz -1`
/// reaches the command's own validation, which names the flag and the
/// range, instead of clap's "unexpected argument '-1'").
pub fn command() -> clap::Command {
    fn negatives(c: clap::Command) -> clap::Command {
        let c = c.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        });
        let names: Vec<String> = c
            .get_subcommands()
            .map(|s| s.get_name().to_string())
            .collect();
        names.iter().fold(c, |c, n| c.mut_subcommand(n, negatives))
    }
    negatives(<Cli as clap::CommandFactory>::command())
}

/// One line from a clap error: its message, the missing or unexpected
/// arguments and clap's "did you mean" tip, without the usage block.
pub fn clap_error_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let mut parts: Vec<String> = Vec::new();
    for line in text.lines() {
        let l = line.trim();
        if l.starts_with("Usage:") || l.starts_with("For more information") {
            break;
        }
        if !l.is_empty() {
            parts.push(l.strip_prefix("error: ").unwrap_or(l).to_string());
        }
    }
    let mut out = String::new();
    for p in parts {
        if out.is_empty() {
            out = p;
        } else if out.ends_with(':') {
            out = format!("{out} {p}");
        } else if p.starts_with("tip:") {
            out = format!("{out}; {p}");
        } else {
            out = format!("{out}, {p}");
        }
    }
    if out.is_empty() {
        "bad arguments".to_string()
    } else {
        strapcal::error::one_line(&out)
    }
}
