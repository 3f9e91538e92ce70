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

/// Forgets a request that stopped earlier runs, so that a process that runs again (a Python
/// session calling the pipeline twice) starts without one. Only between runs: a request made
/// while runs are in progress belongs to them.
pub fn clear_request() {
    REQUESTED.store(0, Ordering::SeqCst);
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
            // SAFETY: the handler only stores to an atomic, writes to stderr and puts back the
            // disposition found here, all async-signal-safe.
            unsafe {
                let before = libc::signal(libc::SIGINT, on_interrupt as *const () as libc::sighandler_t);
                BEFORE_INT.store(before, Ordering::SeqCst);
                let before = libc::signal(libc::SIGTERM, on_terminate as *const () as libc::sighandler_t);
                BEFORE_TERM.store(before, Ordering::SeqCst);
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
            // SAFETY: the dispositions put back are the ones `install` found.
            unsafe {
                libc::signal(libc::SIGINT, BEFORE_INT.load(Ordering::SeqCst));
                libc::signal(libc::SIGTERM, BEFORE_TERM.load(Ordering::SeqCst));
            }
        }
    }
}

/// The dispositions found when the first [`CatchInterrupts`] was installed: the default in the
/// binary, Python's own handler in the Python package (whose Ctrl-C must work again after a run).
#[cfg(unix)]
static BEFORE_INT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(libc::SIG_DFL);
#[cfg(unix)]
static BEFORE_TERM: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(libc::SIG_DFL);

#[cfg(unix)]
extern "C" fn on_interrupt(_: libc::c_int) {
    let note = b"\nstopping after the current generation (Ctrl-C again to stop at once)\n";
    request_stop(note, libc::SIGINT, BEFORE_INT.load(Ordering::SeqCst));
}

#[cfg(unix)]
extern "C" fn on_terminate(_: libc::c_int) {
    request_stop(
        b"\nterminated: stopping after the current generation\n",
        libc::SIGTERM,
        BEFORE_TERM.load(Ordering::SeqCst),
    );
}

/// In a signal handler: asks the runs to stop, says so, and hands the next `signal` to the
/// disposition found before (the default ends the process).
#[cfg(unix)]
fn request_stop(note: &[u8], signal: libc::c_int, before: libc::sighandler_t) {
    REQUESTED.store(signal, Ordering::SeqCst);
    // SAFETY: write(2) and signal(2) are async-signal-safe; the buffer outlives the call.
    unsafe {
        libc::write(2, note.as_ptr().cast(), note.len());
        libc::signal(signal, before);
    }
}
