//! The `mfea-rl` binary: parse the command line, run the subcommand, report errors with their
//! chain and a non-zero exit code.

mod cli;

use std::process::ExitCode;

use clap::Parser;

/// mimalloc, not glibc's: the learners allocate a few kilobyte-sized matrices per update, past
/// glibc's per-thread cache, where its general path was a tenth of a DQN run.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    restore_default_sigpipe();
    match cli::Cli::parse().run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let hint = error.downcast_ref::<mfea_rl::Error>().and_then(cli::hint).unwrap_or("");
            eprintln!("error: {}{hint}", chain(&error));
            // As a shell reports a process ended by the signal that stopped it.
            match error.downcast_ref::<mfea_rl::Error>() {
                Some(mfea_rl::Error::Interrupted { .. } | mfea_rl::Error::PipelineInterrupted { .. }) => {
                    ExitCode::from(mfea_rl::interrupt::exit_status())
                }
                _ => ExitCode::FAILURE,
            }
        }
    }
}

/// The error and each of its causes, `a: b: c`, leaving out a cause its message already says (an
/// I/O error's message quotes the operating system's, which is also its source).
fn chain(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let said = cause.to_string();
        if text.contains(&said) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&said);
    }
    text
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
