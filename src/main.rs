//! The `strapcal` command: the command line (`cli`, one module per
//! command) over the library. clap, indicatif and terminal handling live
//! here only.

use clap::FromArgMatches;

mod cli;
use std::process::ExitCode;

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`strapcal … | head`) like other Unix
    // tools, instead of panicking in `println!`.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any other
    // thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    strapcal::io::atomic::install_signal_cleanup();
    let parsed = cli::command()
        .try_get_matches()
        .and_then(|m| cli::Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // One line: the message, what is missing or unexpected, and
            // clap's suggestion.
            eprintln!("strapcal: error: {} (see --help)", cli::clap_error_line(&e));
            return ExitCode::from(2);
        }
    };
    match cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("strapcal: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
