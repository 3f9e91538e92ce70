//! Ctrl-C (SIGINT) as a request to stop at the next generation boundary, so that an interrupted
//! run leaves a log whose every generation is complete and says how to continue it. A second
//! Ctrl-C stops the process at once, as usual (resume still works: the log is flushed after
//! every generation).
//!
//! Not here: what stopping means (the evolve stage checks [`requested`] after each generation).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// How many [`CatchInterrupts`] are alive (runs evolving at the same time share the handler).
static CATCHERS: Mutex<usize> = Mutex::new(0);

/// Whether Ctrl-C was pressed while a [`CatchInterrupts`] was alive.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// While any is alive, the first SIGINT sets [`requested`] instead of ending the process;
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
            }
        }
    }
}

#[cfg(unix)]
extern "C" fn on_interrupt(_: libc::c_int) {
    REQUESTED.store(true, Ordering::SeqCst);
    let note = b"\nstopping after the current generation (Ctrl-C again to stop at once)\n";
    // SAFETY: write(2) and signal(2) are async-signal-safe; the buffer outlives the call.
    unsafe {
        libc::write(2, note.as_ptr().cast(), note.len());
        libc::signal(libc::SIGINT, libc::SIG_DFL);
    }
}
