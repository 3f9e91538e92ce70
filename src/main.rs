//! The `mfea-rl` binary: the command line of `cli`, with the process-wide settings a binary
//! owns (the allocator, SIGPIPE).

mod cli;

use std::process::ExitCode;

/// mimalloc, not glibc's: the learners allocate a few kilobyte-sized matrices per update, past
/// glibc's per-thread cache, where its general path was a tenth of a DQN run.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    restore_default_sigpipe();
    ExitCode::from(cli::main(std::env::args_os()))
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
