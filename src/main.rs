//! The `mfea-rl` binary: parse the command line, run the subcommand, report errors with their
//! chain and a non-zero exit code.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    restore_default_sigpipe();
    match cli::Cli::parse().run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let hint = error.downcast_ref::<mfea_rl::Error>().and_then(cli::hint).unwrap_or("");
            eprintln!("error: {error:#}{hint}");
            // As a shell reports a process ended by SIGINT.
            match error.downcast_ref::<mfea_rl::Error>() {
                Some(mfea_rl::Error::Interrupted { .. } | mfea_rl::Error::PipelineInterrupted { .. }) => {
                    ExitCode::from(130)
                }
                _ => ExitCode::FAILURE,
            }
        }
    }
}

/// Rust ignores SIGPIPE, so writing to a closed pipe (`mfea-rl inspect ... | head`) would panic;
/// like other command-line tools we let the signal end the process quietly instead.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any thread exists; SIG_DFL is always valid.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
