//! Replay streams its rows to Parquet: its peak memory does not grow with the number of test
//! episodes. Alone in its own test binary, so that the peak resident size of this process's
//! children (`getrusage(RUSAGE_CHILDREN)`) is the replay's and no other test's.

use crate::common;

use std::process::Command;

use common::{stderr, write_pipeline};

const PENDULUM: &str = r#"
name = "memory"
seed = 5
[defaults]
population = 4
generations = 1
episodes = 2
max_steps = 200
runs = 1
[[experiment]]
name = "swing"
tasks = ["pendulum:A"]
"#;

/// The largest resident size of any child process waited for so far, in bytes.
fn children_peak_bytes() -> u64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) }, 0);
    usage.ru_maxrss as u64 * 1024
}

#[test]
fn replaying_four_million_steps_keeps_memory_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", PENDULUM);
    let out = dir.path().join("out");
    let bin = env!("CARGO_BIN_EXE_mfea-rl");
    let evolved = Command::new(bin)
        .args(["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(evolved.status.success(), "{}", stderr(&evolved));
    let log = out.join("swing/run-0/evolve.mcap");
    // Pendulum episodes never terminate: 20,000 episodes are exactly 4,000,000 rows, which
    // buffered as rows before writing took well over 800 MB.
    let replayed = Command::new(bin)
        .args(["replay", log.to_str().unwrap(), "--episodes", "20000", "--quiet"])
        .output()
        .unwrap();
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    let peak = children_peak_bytes();
    assert!(peak < 400 << 20, "replay peaked at {} MB", peak >> 20);
    let episodes = std::fs::metadata(out.join("swing/run-0/episodes.parquet")).unwrap().len();
    assert!(episodes > 0);
}
