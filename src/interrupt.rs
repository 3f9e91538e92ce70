//! Ctrl-C (SIGINT), and SIGTERM (what Slurm's `scancel` and preemption, Kubernetes and AWS
//! Batch send before they kill a task), as a request to stop at the next generation boundary, so
//! that an interrupted run leaves a log whose every generation is complete and says how to
//! continue it. A second signal stops the process at once, as usual (resume still works: the
//! log is flushed after every generation).
//!
//! Not here: what stopping means (the evolve stage checks [`requested`] after each generation).

use std::sync::Mutex;
use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that asked to stop; 0 while none has.
static REQUESTED: AtomicI32 = AtomicI32::new(0);

/// How many [`CatchInterrupts`] are alive (runs evolving at the same time share the handler).
static CATCHERS: Mutex<usize> = Mutex::new(0);

/// Whether Ctrl-C was pressed (or SIGTERM received) while a [`CatchInterrupts`] was alive.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst) != 0
}

/// The exit status a shell gives a process that signal ended (130 for SIGINT, 143 for SIGTERM):
/// what a stopped run exits with, so that a scheduler sees how it ended. 130 when none came.
pub fn exit_status() -> u8 {
    match REQUESTED.load(Ordering::SeqCst) {
        signal @ 1..=127 => 128 + signal as u8,
        _ => 130,
    }
}

/// While any is alive, the first SIGINT or SIGTERM sets [`requested`] instead of ending the process;
/// dropping the last restores the default.
#[derive(Debug)]
pub struct CatchInterrupts(());

impl CatchInterrupts {
    pub fn install() -> Self {
        let mut alive = CATCHERS.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        #[cfg(unix)]
        if *alive == 0 {
            // SAFETY: the handler only stores to an atomic, writes to stderr and resets the
            // disposition, all async-signal-safe.
            unsafe {
                libc::signal(libc::SIGINT, on_interrupt as *const () as libc::sighandler_t);
                libc::signal(libc::SIGTERM, on_terminate as *const () as libc::sighandler_t);
            }
        }
        *alive += 1;
        Self(())
    }
}

impl Drop for CatchInterrupts {
    fn drop(&mut self) {
        let mut alive = CATCHERS.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        *alive -= 1;
        #[cfg(unix)]
        if *alive == 0 {
            // SAFETY: SIG_DFL is always a valid disposition.
            unsafe {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                libc::signal(libc::SIGTERM, libc::SIG_DFL);
            }
        }
    }
}

#[cfg(unix)]
extern "C" fn on_interrupt(_: libc::c_int) {
    request_stop(b"\nstopping after the current generation (Ctrl-C again to stop at once)\n", libc::SIGINT);
}

#[cfg(unix)]
extern "C" fn on_terminate(_: libc::c_int) {
    request_stop(b"\nterminated: stopping after the current generation\n", libc::SIGTERM);
}

/// In a signal handler: asks the runs to stop, says so, and lets the next `signal` end the process.
#[cfg(unix)]
fn request_stop(note: &[u8], signal: libc::c_int) {
    REQUESTED.store(signal, Ordering::SeqCst);
    // SAFETY: write(2) and signal(2) are async-signal-safe; the buffer outlives the call.
    unsafe {
        libc::write(2, note.as_ptr().cast(), note.len());
        libc::signal(signal, libc::SIG_DFL);
    }
}
