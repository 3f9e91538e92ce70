//! Memory estimates made before a stage starts, so that settings that cannot fit are refused
//! with the estimate and the limit instead of growing until the kernel kills the process.
//!
//! The limit is four fifths of the machine's physical memory. Estimates count what grows with
//! the settings (episode results, genes, encoded log messages, buffered table rows) and leave
//! out the small fixed part; they are meant to catch what is far out of reach, not to budget
//! exactly. Not here: the settings themselves (see `config`).

use crate::{Error, Result};

/// The bytes a stage may plan to use: 4/5 of the physical memory (unknown: 16 GiB).
pub fn limit() -> u64 {
    physical_memory().unwrap_or(16 << 30) / 5 * 4
}

fn physical_memory() -> Option<u64> {
    #[cfg(unix)]
    {
        // SAFETY: sysconf only reads system constants.
        let (pages, size) =
            unsafe { (libc::sysconf(libc::_SC_PHYS_PAGES), libc::sysconf(libc::_SC_PAGESIZE)) };
        (pages > 0 && size > 0).then(|| pages as u64 * size as u64)
    }
    #[cfg(not(unix))]
    None
}

/// Bytes in a human unit.
pub(crate) fn describe(bytes: u64) -> String {
    let gib = bytes as f64 / (1u64 << 30) as f64;
    if gib >= 1.0 {
        format!("{gib:.1} GiB")
    } else {
        format!("{:.0} MiB", bytes as f64 / (1u64 << 20) as f64)
    }
}

/// Refuses `needed` bytes above `limit`, naming `what` needs them and which settings to lower.
pub fn check(what: &str, needed: u64, limit: u64, hint: &'static str) -> Result<()> {
    if needed <= limit {
        return Ok(());
    }
    Err(Error::TooLarge {
        what: what.to_string(),
        needed: describe(needed),
        limit: describe(limit),
        why: "four fifths of this machine's memory",
        hint,
    })
}

/// Per recorded episode of an evaluation: its result in memory and its encoded log entry.
pub(crate) const EVALUATION_EPISODE_BYTES: u64 = 32 + 24;
