//! Nothing lost, nothing silently wrong: concurrent processes on one run folder, settings that
//! changed under an existing output, runaway parameters, symbolic links where outputs go, a
//! full disk, and replays killed between their renames. Every test runs the real binary.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{SLOW, complete_generations, log_of_one_genome, messages, s, stderr, write_pipeline};
use mfea_rl::config::Pipeline;
use mfea_rl::log::{LogReader, read_log};
use mfea_rl::replay::{OutputsState, outputs_state};

const SMALL: &str = r#"
name = "small"
seed = 7
[defaults]
population = 8
generations = 2
episodes = 3
max_steps = 40
test_episodes = 5
runs = 1
[[experiment]]
name = "alone"
tasks = ["cartpole:A"]
"#;

fn mfea_rl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
}

/// Starts the binary with `args` in the background, its standard error kept or dropped.
fn spawn(args: &[&str], stderr: Stdio) -> Child {
    mfea_rl().args(args).stdout(Stdio::null()).stderr(stderr).spawn().unwrap()
}

fn run(args: &[&str]) -> Output {
    mfea_rl().args(args).output().unwrap()
}

/// Every file name in a folder, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Waits (at most a minute) until `done` holds, failing if `child` exits first.
fn wait_for(child: &mut Child, what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !done() {
        assert!(child.try_wait().unwrap().is_none(), "the process ended before {what}");
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Runs a command with a time limit; `None` if it had to be killed.
fn output_within(command: &mut Command, limit: Duration) -> Option<Output> {
    let mut child =
        command.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let deadline = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            child.wait().unwrap();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Some(child.wait_with_output().unwrap())
}

// 1. Concurrent runs.

#[test]
fn several_evolve_processes_on_one_run_folder_leave_one_writer_and_a_whole_log() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "slow.toml", SLOW);
    let out = dir.path().join("out");
    let children: Vec<_> = (0..4)
        .map(|_| spawn(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], Stdio::piped()))
        .collect();
    let outputs: Vec<Output> = children.into_iter().map(|c| c.wait_with_output().unwrap()).collect();
    let winners = outputs.iter().filter(|o| o.status.success()).count();
    assert_eq!(
        winners,
        1,
        "exactly one process writes: {:?}",
        outputs.iter().map(stderr).collect::<Vec<_>>()
    );
    for refused in outputs.iter().filter(|o| !o.status.success()) {
        let text = stderr(refused);
        assert_eq!(refused.status.code(), Some(1), "{text}");
        // The holder is named by its pid unless it had not written it yet ("another process").
        assert!(
            text.contains("is in use by") && text.contains("(it holds `.mfea-rl.lock`)")
                || text.contains("already exists; pass --force"),
            "refused with a reason: {text}"
        );
    }
    let run = out.join("pair/run-0");
    let log = read_log(run.join("evolve.mcap")).expect("the log reads whole");
    assert!(log.is_complete());
    assert_eq!(log.generations.len(), 61);
    assert_eq!(
        names(&run),
        ["evolve.mcap", "evolve.provenance.jsonl"],
        "no partial, temporary or lock file is left"
    );
}

#[test]
fn a_second_process_is_refused_at_once_while_a_run_is_in_progress() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "slow.toml", SLOW);
    let out = dir.path().join("out");
    let partial = out.join("pair/run-0/evolve.mcap.partial");
    let mut first = spawn(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], Stdio::null());
    wait_for(&mut first, "the first generation", || complete_generations(&partial) >= 1);
    let started = Instant::now();
    for args in [vec!["--force"], vec!["--resume"], vec![]] {
        let mut all = vec!["evolve", s(&pipeline), "--out", s(&out), "--quiet"];
        all.extend(args.iter());
        let second = run(&all);
        assert_eq!(second.status.code(), Some(1), "{args:?}: {}", stderr(&second));
        assert!(stderr(&second).contains("is in use by process"), "{args:?}: {}", stderr(&second));
    }
    let pipeline_run = run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]);
    assert!(stderr(&pipeline_run).contains("is in use by process"), "{}", stderr(&pipeline_run));
    assert!(started.elapsed() < Duration::from_secs(20), "refused at once, not after waiting");
    assert!(first.wait().unwrap().success(), "the first run is not disturbed");
    assert!(read_log(out.join("pair/run-0/evolve.mcap")).unwrap().is_complete());
}

// 2. Settings drift under an existing output.

#[test]
fn pipeline_refuses_logs_of_other_settings_and_replays_when_replay_settings_change() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let pipeline = |text: &str| {
        let file = write_pipeline(dir.path(), "small.toml", text);
        run(&["pipeline", s(&file), "--out", s(&out), "--quiet"])
    };
    assert!(pipeline(SMALL).status.success());
    let log = out.join("alone/run-0/evolve.mcap");
    let log_bytes = std::fs::read(&log).unwrap();
    let policies = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("alone/run-0/policies.json")).unwrap())
            .unwrap()
    };
    let best = policies()["policies"][0]["genome_id"].clone();

    for (from, to) in [("population = 8", "population = 10"), ("seed = 7", "seed = 8")] {
        let changed = pipeline(&SMALL.replace(from, to));
        assert_eq!(changed.status.code(), Some(1), "{to}: {}", stderr(&changed));
        assert!(stderr(&changed).contains("belongs to another run"), "{to}: {}", stderr(&changed));
        assert_eq!(std::fs::read(&log).unwrap(), log_bytes, "{to}: the log is left as it was");
    }

    // Test episodes do not change what was evolved: the log stays, the replay is redone.
    let more = SMALL.replace("test_episodes = 5", "test_episodes = 7");
    assert!(pipeline(&more).status.success());
    assert_eq!(std::fs::read(&log).unwrap(), log_bytes);
    assert_eq!(policies()["policies"][0]["test_episodes"], 7);

    // Another selection replayed by hand is not what the pipeline asks for: redone.
    let manifest = || -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("alone/run-0/replay.json")).unwrap()).unwrap()
    };
    let other = run(&["replay", s(&log), "--generation", "0", "--episodes", "7", "--force", "--quiet"]);
    assert!(other.status.success(), "{}", stderr(&other));
    assert_eq!(manifest()["generation"], 0);
    assert!(pipeline(&more).status.success());
    assert_eq!(manifest()["generation"], serde_json::Value::Null);
    assert_eq!(policies()["policies"][0]["genome_id"], best);
    assert_eq!(policies()["policies"][0]["test_episodes"], 7);
}

// 3. Weights that do not fit f32, genes outside [0, 1].

#[test]
fn weight_ranges_beyond_f32_and_genes_outside_the_unit_interval_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let huge = SMALL.replace("runs = 1", "runs = 1\nweight_range = [-1e308, 1e308]");
    let file = write_pipeline(dir.path(), "huge.toml", &huge);
    let output = run(&["evolve", s(&file), "--out", s(&dir.path().join("out")), "--quiet"]);
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("huge.toml line 11: `weight_range` must be [lo, hi] with lo < hi, both finite and within f32's range"),
        "{}",
        stderr(&output)
    );
    assert!(!dir.path().join("out").exists(), "nothing was written");

    // A crafted log whose genes lie outside [0, 1] is refused by every reader.
    let pipeline = Pipeline::parse(Path::new("small.toml"), SMALL.to_string()).unwrap();
    let mut genes = vec![0.5; pipeline.experiments[0].layout().unwrap().dimension];
    genes[3] = 2.0;
    let log = dir.path().join("crafted/evolve.mcap");
    std::fs::create_dir_all(log.parent().unwrap()).unwrap();
    log_of_one_genome(&log, SMALL, &genes);
    let error = read_log(&log).unwrap_err().to_string();
    assert!(error.contains("genome 0 has gene 3 = 2, outside [0, 1]"), "{error}");
    let replay = run(&["replay", s(&log), "--quiet"]);
    assert!(stderr(&replay).contains("outside [0, 1]"), "{}", stderr(&replay));
}

// 4 and 10. A partial log is never discarded; Ctrl-C says how to resume; timing adds up.

#[test]
fn an_interrupted_run_is_kept_says_how_to_resume_and_its_timing_adds_up() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "slow.toml", SLOW);
    let reference = dir.path().join("reference");
    assert!(run(&["evolve", s(&pipeline), "--out", s(&reference), "--quiet"]).status.success());

    let out = dir.path().join("out");
    let partial = out.join("pair/run-0/evolve.mcap.partial");
    let mut child = spawn(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], Stdio::piped());
    wait_for(&mut child, "three generations", || complete_generations(&partial) >= 3);
    // SAFETY: sends SIGINT to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let interrupted = child.wait_with_output().unwrap();
    let text = stderr(&interrupted);
    assert_eq!(interrupted.status.code(), Some(130), "{text}");
    assert!(text.contains("stopping after the current generation"), "{text}");
    assert!(
        text.contains("interrupted: `") && text.contains("evolve.mcap.partial` keeps generations 0 to"),
        "{text}"
    );
    assert!(text.contains("run the same command with --resume to continue"), "{text}");
    let kept = complete_generations(&partial);
    assert!((3..61).contains(&kept), "{kept}");
    let partial_bytes = std::fs::read(&partial).unwrap();

    // Without --resume the partial log is neither discarded nor touched.
    let again = run(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"]);
    assert_eq!(again.status.code(), Some(1));
    assert!(
        stderr(&again).contains("holds an interrupted run; continue it with --resume, or pass --force"),
        "{}",
        stderr(&again)
    );
    assert_eq!(std::fs::read(&partial).unwrap(), partial_bytes);

    let resumed = run(&["evolve", s(&pipeline), "--out", s(&out), "--resume", "--quiet"]);
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    let log = out.join("pair/run-0/evolve.mcap");
    assert_eq!(messages(&log), messages(&reference.join("pair/run-0/evolve.mcap")));

    // Two invocations, each with the generations it completed; seconds summed over both.
    let mut reader = LogReader::open(&log).unwrap();
    while reader.next_raw().unwrap().is_some() {}
    let invocations: Vec<(String, f64)> = reader
        .invocations()
        .expect("timing metadata names the invocations")
        .split(',')
        .map(|part| {
            let (span, seconds) = part.split_once(' ').unwrap();
            (span.to_string(), seconds.parse().unwrap())
        })
        .collect();
    let last_kept = kept - 1;
    assert_eq!(
        invocations.iter().map(|(span, _)| span.as_str()).collect::<Vec<_>>(),
        [format!("0-{last_kept}"), format!("{}-60", last_kept + 1)]
    );
    let total: f64 = invocations.iter().map(|(_, s)| s).sum();
    let wall = reader.wall_seconds().unwrap();
    assert!((wall - total).abs() < 0.01, "wall {wall} against the invocations' {total}");
    assert!(invocations.iter().all(|(_, s)| *s > 0.0));
    let clock = reader.clock();
    assert_eq!(clock.iter().map(|c| c.generation).collect::<Vec<_>>(), (0..=60).collect::<Vec<_>>());
    assert!(clock.windows(2).all(|w| w[0].seconds <= w[1].seconds), "the clock only moves forward");
    assert_eq!(clock[last_kept].invocation, 0);
    assert_eq!(clock[last_kept + 1].invocation, 1);
}

// 5. Every accepted parameter steps in bounded time.

#[test]
fn an_acrobot_time_step_too_large_to_wrap_is_refused_instead_of_spinning() {
    for dt in ["100", "20", "50"] {
        let input = format!(
            "{{\"traj_id\": \"a\", \"env\": \"acrobot(dt={dt})\", \"initial_state\": [0, 0, 0, 0], \"actions\": [0, 1, 2]}}\n"
        );
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("in.jsonl");
        std::fs::write(&file, input).unwrap();
        let output = output_within(mfea_rl().args(["simulate", s(&file)]), Duration::from_secs(30))
            .unwrap_or_else(|| panic!("acrobot(dt={dt}) did not finish within 30 s"));
        assert_eq!(output.status.code(), Some(1));
        assert!(
            stderr(&output)
                .contains(&format!("acrobot parameter `dt` must be a number in [0.001, 1], got {dt}")),
            "{}",
            stderr(&output)
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let text = SMALL.replace("\"cartpole:A\"", "{ env = \"acrobot\", dt = 1e6 }");
    let file = write_pipeline(dir.path(), "dt.toml", &text);
    let output = output_within(
        mfea_rl().args(["evolve", s(&file), "--out", s(&dir.path().join("out"))]),
        Duration::from_secs(30),
    )
    .expect("evolve with dt = 1e6 ends");
    assert!(
        stderr(&output).contains("acrobot parameter `dt` must be a number in [0.001, 1], got 1000000"),
        "{}",
        stderr(&output)
    );
}

// 6. Memory.

#[test]
fn a_generation_too_large_for_memory_is_refused_with_its_estimate_and_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let text = SMALL
        .replace("population = 8", "population = 100000")
        .replace("episodes = 3", "episodes = 100000")
        .replace("max_steps = 40", "max_steps = 1");
    let file = write_pipeline(dir.path(), "big.toml", &text);
    let output = output_within(
        mfea_rl().args(["evolve", s(&file), "--out", s(&dir.path().join("out"))]),
        Duration::from_secs(30),
    )
    .expect("refused at once, not after filling memory");
    assert_eq!(output.status.code(), Some(1));
    let text = stderr(&output);
    assert!(text.contains("a generation of `alone` would need about"), "{text}");
    assert!(
        text.contains("GiB, more than the") && text.contains("four fifths of this machine's memory"),
        "{text}"
    );
    // The advice names what dominates the estimate: here the episodes, not the genes.
    assert!(text.ends_with("; lower `population` or `episodes`\n"), "{text}");
    assert!(!dir.path().join("out/alone/run-0").join("evolve.mcap.partial").exists());
}

#[test]
fn a_population_whose_genes_do_not_fit_is_refused_by_the_same_memory_rule() {
    let dir = tempfile::tempdir().unwrap();
    let text = SMALL.replace("population = 8", "population = 100000\nhidden = [4096, 4096, 4096, 4096]");
    let file = write_pipeline(dir.path(), "genes.toml", &text);
    let output = output_within(
        mfea_rl().args(["evolve", s(&file), "--out", s(&dir.path().join("out"))]),
        Duration::from_secs(30),
    )
    .expect("refused at once");
    assert_eq!(output.status.code(), Some(1));
    let text = stderr(&output);
    assert!(text.contains("a generation of `alone` would need about"), "{text}");
    assert!(text.contains("four fifths of this machine's memory") && !text.contains("4 GiB"), "{text}");
    assert!(
        text.contains("; lower `hidden` (the genome's length grows with the square of its widths)"),
        "{text}"
    );
}

// 7. Symbolic links where outputs go.

#[test]
fn outputs_are_never_written_through_a_symbolic_link() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    let run_dir = out.join("alone/run-0");
    std::fs::create_dir_all(&run_dir).unwrap();
    let precious = dir.path().join("precious.txt");
    std::fs::write(&precious, "a user's file").unwrap();
    std::os::unix::fs::symlink(&precious, run_dir.join("evolve.mcap.partial")).unwrap();

    let plain = run(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"]);
    assert_eq!(plain.status.code(), Some(1));
    assert!(stderr(&plain).contains("holds an interrupted run"), "{}", stderr(&plain));
    // Resume finds no generation to keep behind the link: the link goes, its target stays.
    let resumed = run(&["evolve", s(&pipeline), "--out", s(&out), "--resume", "--quiet"]);
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "a user's file");
    assert!(std::fs::symlink_metadata(run_dir.join("evolve.mcap")).unwrap().is_file());
    std::os::unix::fs::symlink(&precious, run_dir.join("evolve.mcap.partial")).unwrap();
    let forced = run(&["evolve", s(&pipeline), "--out", s(&out), "--force", "--quiet"]);
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "a user's file");
    assert!(std::fs::symlink_metadata(run_dir.join("evolve.mcap")).unwrap().is_file());
    assert!(!run_dir.join("evolve.mcap.partial").exists());

    // Replay's outputs: a link there is replaced (with --force), never followed.
    std::os::unix::fs::symlink(&precious, run_dir.join("trajectories.parquet")).unwrap();
    let log = run_dir.join("evolve.mcap");
    let refused = run(&["replay", s(&log), "--quiet"]);
    assert!(stderr(&refused).contains("are incomplete"), "{}", stderr(&refused));
    assert!(run(&["replay", s(&log), "--force", "--quiet"]).status.success());
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "a user's file");
    assert!(std::fs::symlink_metadata(run_dir.join("trajectories.parquet")).unwrap().is_file());
    assert!(matches!(outputs_state(&run_dir), OutputsState::Complete(_)));
}

// 8. A full disk: the operating system's reason reaches the user.

/// A file that takes `room` bytes and then fails as a full disk does.
struct FullDisk {
    room: usize,
    written: std::io::Cursor<Vec<u8>>,
}

impl std::io::Write for FullDisk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.written.get_ref().len() + buf.len() > self.room {
            return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
        }
        self.written.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for FullDisk {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.written.seek(to)
    }
}

#[test]
fn a_full_disk_under_the_recorder_names_no_space_left_on_device() {
    use mfea_rl::log::{Recorder, RecorderOptions, RunHeader};
    use mfea_rl::mfea::Evolution;
    let pipeline = Pipeline::parse(Path::new("small.toml"), SMALL.to_string()).unwrap();
    let experiment = &pipeline.experiments[0];
    let header = RunHeader::new(&pipeline.name, pipeline.seed, experiment, 0);
    let disk = FullDisk { room: 60_000, written: std::io::Cursor::new(Vec::new()) };
    let path = PathBuf::from("out/alone/run-0/evolve.mcap.partial");
    let evaluator = experiment.evaluator().unwrap();
    let mfea =
        Evolution::new(experiment.settings.mfea().unwrap().clone(), &evaluator, header.run_seed).unwrap();
    let result = Recorder::new(disk, &path, &header, &pipeline.source, &RecorderOptions::default())
        .and_then(|mut recorder| mfea.run(&mut recorder).and_then(|_| recorder.finish()));
    let error = result.expect_err("the disk is full").to_string();
    assert!(error.contains("cannot write the log `out/alone/run-0/evolve.mcap.partial`"), "{error}");
    assert!(error.contains("No space left on device"), "the cause is kept: {error}");
}

// 9. Replay outputs are one set.

/// The pid of a process that has ended.
fn dead_pid() -> u32 {
    let mut child = Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

const MEMBERS: [&str; 3] = ["trajectories.parquet", "episodes.parquet", "policies.json"];

#[test]
fn a_replay_killed_at_any_rename_is_detected_and_the_pipeline_repairs_it() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    assert!(run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]).status.success());
    let run_dir = out.join("alone/run-0");
    let log = run_dir.join("evolve.mcap");
    let new: Vec<Vec<u8>> = MEMBERS.iter().map(|m| std::fs::read(run_dir.join(m)).unwrap()).collect();
    let manifest = std::fs::read(run_dir.join("replay.json")).unwrap();
    assert!(run(&["replay", s(&log), "--episodes", "2", "--force", "--quiet"]).status.success());
    let old: Vec<Vec<u8>> = MEMBERS.iter().map(|m| std::fs::read(run_dir.join(m)).unwrap()).collect();
    assert_ne!(old, new);

    // A replay publishes the members in order, then the manifest, having removed the old one
    // first: a kill after `renamed` renames leaves the first `renamed` new members, the rest
    // old, and no manifest. Also: a member missing, and a stale temporary of a dead process.
    for renamed in 0..=3 {
        for (i, member) in MEMBERS.iter().enumerate() {
            let bytes = if i < renamed { &new[i] } else { &old[i] };
            std::fs::write(run_dir.join(member), bytes).unwrap();
        }
        std::fs::remove_file(run_dir.join("replay.json")).ok();
        let stale = run_dir.join(format!(".trajectories.parquet.partial-{}-0", dead_pid()));
        std::fs::write(&stale, vec![0u8; 4096]).unwrap();

        assert!(matches!(outputs_state(&run_dir), OutputsState::Incomplete(_)), "renamed {renamed}");
        let plain = run(&["replay", s(&log), "--quiet"]);
        assert_eq!(plain.status.code(), Some(1), "renamed {renamed}");
        assert!(
            stderr(&plain).contains("are incomplete (trajectories.parquet, episodes.parquet, policies.json present without replay.json"),
            "renamed {renamed}: {}",
            stderr(&plain)
        );
        assert!(!stale.exists(), "renamed {renamed}: the dead process's temporary is removed");

        assert!(run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]).status.success());
        for (i, member) in MEMBERS.iter().enumerate() {
            assert!(std::fs::read(run_dir.join(member)).unwrap() == new[i], "renamed {renamed}: {member}");
        }
        assert_eq!(std::fs::read(run_dir.join("replay.json")).unwrap(), manifest, "renamed {renamed}");
    }

    std::fs::remove_file(run_dir.join("episodes.parquet")).unwrap();
    assert_eq!(
        outputs_state(&run_dir),
        OutputsState::Incomplete("incomplete (episodes.parquet is missing)".into())
    );
    std::fs::write(run_dir.join("episodes.parquet"), &old[1]).unwrap();
    assert!(
        matches!(outputs_state(&run_dir), OutputsState::Incomplete(why) if why.contains("episodes.parquet has"))
    );
    assert!(run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]).status.success());
    assert_eq!(std::fs::read(run_dir.join("episodes.parquet")).unwrap(), new[1]);
}

#[test]
fn a_replay_killed_at_random_points_never_passes_for_complete_and_is_repaired() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline =
        write_pipeline(dir.path(), "small.toml", &SMALL.replace("test_episodes = 5", "test_episodes = 3000"));
    let out = dir.path().join("out");
    assert!(run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]).status.success());
    let run_dir = out.join("alone/run-0");
    let log = run_dir.join("evolve.mcap");
    let complete: Vec<Vec<u8>> = MEMBERS.iter().map(|m| std::fs::read(run_dir.join(m)).unwrap()).collect();
    for delay_ms in [1, 20, 60, 150, 400] {
        let mut child =
            spawn(&["replay", s(&log), "--episodes", "2999", "--force", "--quiet"], Stdio::null());
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL, at any point
        child.wait().unwrap();
        if let OutputsState::Complete(settings) = outputs_state(&run_dir) {
            // Only a replay that got to its manifest reads as complete, and then it is whole.
            let members: Vec<Vec<u8>> =
                MEMBERS.iter().map(|m| std::fs::read(run_dir.join(m)).unwrap()).collect();
            assert!(settings.test_episodes == 3000 && members == complete || settings.test_episodes == 2999);
        }
        assert!(run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]).status.success());
        let members: Vec<Vec<u8>> = MEMBERS.iter().map(|m| std::fs::read(run_dir.join(m)).unwrap()).collect();
        assert!(members == complete, "after a kill at {delay_ms} ms the pipeline restores the set");
        assert_eq!(
            names(&run_dir),
            [
                "episodes.parquet",
                "evolve.mcap",
                "evolve.provenance.jsonl",
                "policies.json",
                "replay.json",
                "trajectories.parquet"
            ]
        );
    }
}

/// Every corner of an environment's parameter ranges (each parameter at its lowest or highest).
fn corners(kind: mfea_rl::env::EnvKind) -> Vec<mfea_rl::env::TaskSpec> {
    let params = kind.spec().params;
    (0..1u32 << params.len())
        .map(|bits| {
            let overrides = params
                .iter()
                .enumerate()
                .map(|(i, p)| (p.name.to_string(), if bits >> i & 1 == 1 { p.hi } else { p.lo }))
                .collect();
            mfea_rl::env::TaskSpec::new(kind, None, overrides).unwrap()
        })
        .collect()
}

#[test]
fn every_corner_of_every_parameter_range_steps_in_bounded_time() {
    use mfea_rl::env::EnvKind;
    use mfea_rl::eval::{Candidate, EpisodeSettings, Evaluator};
    use mfea_rl::policy::{Activation, UnifiedLayout};
    use mfea_rl::rng::Purpose;
    let started = Instant::now();
    for &kind in EnvKind::ALL {
        for task in corners(kind) {
            let tasks = vec![task];
            let layout =
                UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], Activation::Relu, 3, (-1.0, 1.0)).unwrap();
            let genes: Vec<Vec<f64>> = (0..3)
                .map(|g| (0..layout.dimension).map(|i| ((i * 7 + g * 13) % 101) as f64 / 100.0).collect())
                .collect();
            let evaluator = Evaluator::new(tasks, layout, EpisodeSettings::new(2, 500).unwrap()).unwrap();
            let candidates: Vec<Candidate> = genes
                .iter()
                .enumerate()
                .map(|(g, genes)| Candidate { genome_id: g as u64, genes, task: 0 })
                .collect();
            for evaluation in evaluator.evaluate(1, Purpose::TrainingEpisode, &candidates).unwrap() {
                assert!(evaluation.episodes.iter().all(|e| e.length >= 1 && e.length <= 500));
            }
        }
    }
    // 880 configurations, 6 episodes each: a spinning step would take for ever.
    assert!(started.elapsed() < Duration::from_secs(120), "{:?}", started.elapsed());
}

#[test]
fn every_parameter_range_is_documented_where_users_read_it() {
    use mfea_rl::env::EnvKind;
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/simulate-jsonl.md"))
            .unwrap();
    let shown = |x: f64| {
        if x == std::f64::consts::PI { "π".to_string() } else { format!("{x}") }
    };
    for &kind in EnvKind::ALL {
        let env = kind.name();
        for &mfea_rl::env::ParamSpec { name, lo, hi, .. } in kind.spec().params {
            let row = doc
                .lines()
                .find(|l| l.starts_with(&format!("| {env} | `{name}`")))
                .unwrap_or_else(|| panic!("{env} `{name}` has no row in schemas/simulate-jsonl.md"));
            let range = format!("[{}, {}]", shown(lo), shown(hi));
            assert!(
                row.ends_with(&format!("| {range} |")),
                "{env} `{name}`: the code says {range}, the doc: {row}"
            );
        }
    }
}

// 12. Smaller: counts of zero are refused before anything is printed.

#[test]
fn bench_refuses_zero_counts_before_printing_anything() {
    for args in [
        &["bench", "--genomes", "0"][..],
        &["bench", "--repeat", "0"],
        &["bench", "--episodes", "0"],
        &["bench-recording", "pipelines/quickstart.toml", "--repeat", "0"],
    ] {
        let output = mfea_rl().current_dir(env!("CARGO_MANIFEST_DIR")).args(args).output().unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert!(output.stdout.is_empty(), "{args:?}: {}", String::from_utf8_lossy(&output.stdout));
        let flag = args.iter().find(|a| a.starts_with("--")).unwrap();
        let text = String::from_utf8_lossy(&output.stderr);
        assert!(
            text.contains(&format!("invalid value '0' for '{flag}")) && text.contains("at least 1"),
            "{text}"
        );
    }
}

// 7. Ctrl-C and killed writers.

/// Sends `signal` to the process group `group` (as a terminal's Ctrl-C reaches every process
/// of its foreground group).
fn signal_group(group: u32, signal: libc::c_int) {
    // SAFETY: signals a process group this test made (its leader is our child).
    assert_eq!(unsafe { libc::kill(-(group as libc::pid_t), signal) }, 0);
}

/// Spawns the binary as the leader of a process group of its own, as a shell runs a job.
fn spawn_in_group(args: &[&str], vars: &[(&str, &std::ffi::OsStr)]) -> Child {
    use std::os::unix::process::CommandExt;
    let mut command = mfea_rl();
    command.args(args).stdout(Stdio::null()).stderr(Stdio::piped()).process_group(0);
    for (name, value) in vars {
        command.env(name, value);
    }
    command.spawn().unwrap()
}

#[test]
fn a_pipeline_interrupted_with_two_runs_in_progress_names_both_and_says_to_run_it_again() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "slow.toml", &SLOW.replace("runs = 1", "runs = 3"));
    let out = dir.path().join("out");
    let partials: Vec<PathBuf> =
        (0..2).map(|r| out.join(format!("pair/run-{r}/evolve.mcap.partial"))).collect();
    let mut child = spawn_in_group(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"], &[]);
    wait_for(&mut child, "both runs under way", || partials.iter().all(|p| complete_generations(p) >= 2));
    signal_group(child.id(), libc::SIGINT);
    let interrupted = child.wait_with_output().unwrap();
    let text = stderr(&interrupted);
    assert_eq!(interrupted.status.code(), Some(130), "{text}");
    for partial in &partials {
        assert!(text.contains(&format!("`{}` keeps generations 0 to", partial.display())), "{text}");
    }
    assert!(text.contains("1 not started"), "{text}");
    assert!(text.contains("run the same command again to continue"), "{text}");
    assert!(!text.contains("--resume"), "pipeline has no --resume: {text}");
    // What it says resumes it.
    let again = run(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(out.join("analysis/test-returns.csv").exists());
}

#[test]
fn ctrl_c_on_a_gymnasium_run_stops_after_the_generation_and_spares_the_workers() {
    let dir = tempfile::tempdir().unwrap();
    let text = SLOW.replace(
        r#"tasks = ["acrobot:A", "cartpole:B"]"#,
        r#"tasks = ["gymnasium:CartPole-v1", "acrobot:A"]"#,
    );
    let pipeline = write_pipeline(dir.path(), "bridge.toml", &text);
    let out = dir.path().join("out");
    let partial = out.join("pair/run-0/evolve.mcap.partial");
    let python = common::outside_python();
    let mut child = spawn_in_group(
        &["evolve", s(&pipeline), "--out", s(&out), "--quiet"],
        &[("MFEA_RL_PYTHON", python.as_os_str()), ("MFEA_RL_GYM_WORKERS", std::ffi::OsStr::new("2"))],
    );
    wait_for(&mut child, "two generations", || complete_generations(&partial) >= 2);
    // The terminal's Ctrl-C: the whole foreground group.
    signal_group(child.id(), libc::SIGINT);
    let interrupted = child.wait_with_output().unwrap();
    let said = stderr(&interrupted);
    assert_eq!(interrupted.status.code(), Some(130), "{said}");
    assert!(said.contains("stopping after the current generation"), "{said}");
    assert!(said.contains("evolve.mcap.partial` keeps generations 0 to"), "{said}");
    assert!(!said.contains("KeyboardInterrupt") && !said.contains("worker"), "{said}");
}

#[test]
fn inspect_follow_stops_and_says_how_to_resume_when_the_writer_was_killed() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "slow.toml", SLOW);
    let out = dir.path().join("out");
    let partial = out.join("pair/run-0/evolve.mcap.partial");
    let mut child = spawn(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], Stdio::null());
    wait_for(&mut child, "two generations", || complete_generations(&partial) >= 2);
    child.kill().unwrap(); // SIGKILL: the lock file stays, naming a dead process
    child.wait().unwrap();
    assert!(out.join("pair/run-0/.mfea-rl.lock").exists());
    let mut follow = mfea_rl();
    follow.args(["inspect", s(&out.join("pair/run-0/evolve.mcap")), "--follow", "--interval", "0.05"]);
    let followed =
        output_within(&mut follow, Duration::from_secs(30)).expect("inspect --follow stops by itself");
    let said = stderr(&followed);
    assert_eq!(followed.status.code(), Some(1), "{said}");
    assert!(said.contains(&format!("its writer, process {}, is gone", child.id())), "{said}");
    assert!(said.contains("--resume"), "{said}");
}

#[test]
fn inspect_follow_in_json_names_the_finished_log_not_its_vanished_partial() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline =
        write_pipeline(dir.path(), "slow.toml", &SLOW.replace("generations = 60", "generations = 12"));
    let out = dir.path().join("out");
    let log = out.join("pair/run-0/evolve.mcap");
    let mut child = spawn(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], Stdio::null());
    wait_for(&mut child, "a generation", || {
        complete_generations(&mfea_rl::run_folder::partial_log(&log)) >= 1
    });
    let mut follow = mfea_rl();
    follow.args(["inspect", s(&log), "--follow", "--format", "json", "--interval", "0.01"]);
    let followed =
        output_within(&mut follow, Duration::from_secs(60)).expect("inspect --follow ends with the run");
    assert!(child.wait().unwrap().success());
    assert!(followed.status.success(), "{}", stderr(&followed));
    let stdout = String::from_utf8(followed.stdout).unwrap();
    let summary: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(summary["log"].as_str(), Some(s(&log)), "{stdout}");
}
