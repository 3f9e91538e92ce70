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

/// Runs `command` and returns its exit status and its own peak resident size in bytes (of it and
/// the descendants it waited for): `wait4` on its pid, not the whole test process's children,
/// which other tests running beside this one (a browser) would dominate.
#[expect(clippy::zombie_processes, reason = "the child is reaped by wait4, which std cannot see")]
fn run_measured(mut command: Command) -> (std::process::ExitStatus, u64) {
    use std::os::unix::process::ExitStatusExt;
    let child =
        command.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    let mut status = 0;
    // SAFETY: wait4 fills the status and the struct it is given, for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as libc::pid_t);
    (std::process::ExitStatus::from_raw(status), usage.ru_maxrss as u64 * 1024)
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
    let mut replay = Command::new(bin);
    replay.args(["replay", log.to_str().unwrap(), "--episodes", "20000", "--quiet"]);
    let (status, peak) = run_measured(replay);
    assert!(status.success(), "replay failed: {status}");
    assert!(peak < 400 << 20, "replay peaked at {} MB", peak >> 20);
    let episodes = std::fs::metadata(out.join("swing/run-0/episodes.parquet")).unwrap().len();
    assert!(episodes > 0);
}
