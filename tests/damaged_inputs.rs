//! Bad input never crashes a stage: logs truncated at every chunk boundary and inside chunks,
//! flipped bytes, empty files, non-MCAP files, MCAP files of another tool, logs with missing
//! channels and absurd record lengths give clear errors (never a panic, never a silently
//! different result); a full disk leaves earlier outputs intact.

use crate::common;

use std::collections::BTreeMap;
use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{copy_tree, log_of_one_genome, s, stderr, write_pipeline};
use mfea_rl::log::read_log;

const PIPELINE: &str = r#"
name = "damaged"
seed = 2
[defaults]
population = 10
generations = 4
episodes = 3
max_steps = 60
test_episodes = 4
runs = 1
[[experiment]]
name = "mixed"
tasks = ["cartpole:A", "pendulum:B"]
"#;

/// A real log, evolved into `dir`, and its bytes.
fn real_log(dir: &Path) -> (PathBuf, Vec<u8>) {
    let pipeline = write_pipeline(dir, "p.toml", PIPELINE);
    let out = dir.join("out");
    let output = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    let log = out.join("mixed/run-0/evolve.mcap");
    let bytes = std::fs::read(&log).unwrap();
    (log, bytes)
}

/// Reads `bytes` as a log without letting a panic escape: Err(panic message) if it panicked.
fn read_bytes(dir: &Path, name: &str, bytes: &[u8]) -> Result<mfea_rl::Result<mfea_rl::log::RunLog>, String> {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    catch_unwind(AssertUnwindSafe(|| read_log(&path)))
        .map_err(|p| format!("{:?}", p.downcast_ref::<String>()))
}

#[test]
fn a_log_truncated_at_any_chunk_boundary_or_inside_a_chunk_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let (log, bytes) = real_log(dir.path());
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let mut cuts = vec![0, 1, 7, 8, 9, 20, bytes.len() - 1];
    for chunk in &summary.chunk_indexes {
        let (start, end) =
            (chunk.chunk_start_offset as usize, (chunk.chunk_start_offset + chunk.chunk_length) as usize);
        cuts.extend([start - 1, start, start + 1, start + 9, (start + end) / 2, end - 1, end, end + 1]);
    }
    cuts.extend((0..bytes.len()).step_by(bytes.len() / 50));
    cuts.sort();
    cuts.dedup();
    assert!(summary.chunk_indexes.len() >= 5, "one chunk per generation at least");
    let original = read_log(&log).unwrap();
    let mut readable_prefixes = 0;
    for cut in cuts {
        match read_bytes(dir.path(), "cut.mcap", &bytes[..cut]) {
            Err(panic) => panic!("cut at {cut} of {}: panicked: {panic}", bytes.len()),
            Ok(Ok(log)) => panic!(
                "cut at {cut} of {} read as a whole log ({} generations)",
                bytes.len(),
                log.generations.len()
            ),
            Ok(Err(e)) => {
                let message = e.to_string();
                assert!(
                    message.contains("cut.mcap` is not a readable mfea-rl log"),
                    "cut at {cut}: {message}"
                );
                readable_prefixes += usize::from(message.contains("generations 0 to"));
            }
        }
    }
    assert!(readable_prefixes > 0, "some cuts report the complete generations before them");
    assert_eq!(original.generations.len(), 5);
}

#[test]
fn flipped_bytes_give_an_error_or_the_same_content_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (log, bytes) = real_log(dir.path());
    let original = read_log(&log).unwrap();
    let mut errors = 0;
    for k in 0..400 {
        let position = (k * 7919 + 13) % bytes.len();
        let mut damaged = bytes.clone();
        damaged[position] ^= 1 << (k % 8);
        match read_bytes(dir.path(), "flipped.mcap", &damaged) {
            Err(panic) => panic!("flip at {position}: panicked: {panic}"),
            Ok(Err(_)) => errors += 1,
            // A flip outside the data (the summary's indexes, the footer) may go unnoticed by a
            // linear read, but must not change what the log says.
            // (Generations hold NaN costs where a genome was not evaluated: compare their text.)
            Ok(Ok(log)) => assert!(
                log.genomes == original.genomes
                    && format!("{:?}", log.generations) == format!("{:?}", original.generations)
                    && log.matings == original.matings
                    && log.evaluations == original.evaluations,
                "flip at {position} changed the content silently"
            ),
        }
    }
    assert!(errors > 300, "only {errors} of 400 flips were noticed");
}

#[test]
fn files_that_are_not_our_logs_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    // Another tool's MCAP: a JSON channel of camera frames.
    let mut other = Cursor::new(Vec::new());
    {
        let mut writer = mcap::Writer::new(&mut other).unwrap();
        let channel = writer.add_channel(0, "/camera", "json", &BTreeMap::new()).unwrap();
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: 0,
                    log_time: 0,
                    publish_time: 0,
                },
                b"{}",
            )
            .unwrap();
        writer.finish().unwrap();
    }
    // A huge record length right after the magic: must be refused, not allocated.
    let (_, real) = real_log(dir.path());
    let mut huge = real.clone();
    huge[9..17].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", Vec::new(), "not a readable mfea-rl log"),
        ("text", b"seed = 1\n".to_vec(), "is a text file, not an evolve log"),
        (
            "other-tool",
            other.into_inner(),
            "it has no /run channel or message (is it an mfea-rl evolve log?)",
        ),
        ("huge-record", huge, "not a readable mfea-rl log"),
    ];
    for (name, bytes, expected) in cases {
        match read_bytes(dir.path(), &format!("{name}.mcap"), &bytes) {
            Err(panic) => panic!("{name}: panicked: {panic}"),
            Ok(Ok(_)) => panic!("{name}: read as a log"),
            Ok(Err(e)) => assert!(e.to_string().contains(expected), "{name}: {e}"),
        }
        // The real binary says the same and exits 1, not 101.
        let folder = dir.path().join(name);
        std::fs::create_dir_all(&folder).unwrap();
        std::fs::write(folder.join("evolve.mcap"), &bytes).unwrap();
        for stage in ["replay", "inspect"] {
            let output = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
                .args([stage, folder.join("evolve.mcap").to_str().unwrap()])
                .output()
                .unwrap();
            assert_eq!(output.status.code(), Some(1), "{stage} {name}: {}", stderr(&output));
            assert!(stderr(&output).contains(expected), "{stage} {name}: {}", stderr(&output));
        }
    }
}

#[test]
fn a_log_cut_before_its_first_chunk_has_no_complete_generation() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bytes) = real_log(dir.path());
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let first_chunk = summary.chunk_indexes[0].chunk_start_offset as usize;
    let path = dir.path().join("head.mcap");
    std::fs::write(&path, &bytes[..first_chunk]).unwrap();
    let error = read_log(&path).unwrap_err().to_string();
    assert!(error.contains("no generation is complete before that point"), "{error}");
}

#[test]
fn an_unfinished_log_is_replayed_only_at_a_completed_generation() {
    use mfea_rl::config::Pipeline;
    use mfea_rl::engine::Learner;
    use mfea_rl::log::{Recorder, RecorderOptions, RunHeader};
    use mfea_rl::mfea::Evolution;
    let dir = tempfile::tempdir().unwrap();
    let pipeline = Pipeline::parse(Path::new("p.toml"), PIPELINE.to_string()).unwrap();
    let experiment = &pipeline.experiments[0];
    let header = RunHeader::new(&pipeline.name, pipeline.seed, experiment, 0);
    let evaluator = experiment.evaluator().unwrap();
    let mfea =
        Evolution::new(experiment.settings.mfea().unwrap().clone(), &evaluator, header.run_seed).unwrap();
    let log = dir.path().join("evolve.mcap");
    let mut recorder =
        Recorder::create(&log, &header, &pipeline.source, &RecorderOptions::default()).unwrap();
    let state = mfea.init(&mut recorder).unwrap();
    mfea.next_iter(state, &mut recorder).unwrap();
    drop(recorder); // closes a readable file without /finished
    let bin = env!("CARGO_BIN_EXE_mfea-rl");
    let output = Command::new(bin).args(["replay", log.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("the run did not finish (no /finished message); pass --generation"),
        "{}",
        stderr(&output)
    );
    let output = Command::new(bin)
        .args(["replay", log.to_str().unwrap(), "--generation", "1", "--quiet"])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    let inspected = Command::new(bin).args(["inspect", log.to_str().unwrap()]).output().unwrap();
    assert!(String::from_utf8_lossy(&inspected.stdout).contains("incomplete: the run did not finish"));
}

fn limited(command: &str) -> std::process::Output {
    // A file-size limit makes writes fail as on a full disk; SIGXFSZ ignored, so they return EFBIG.
    Command::new("bash")
        .args(["-c", &format!("trap '' XFSZ; ulimit -f 96; exec {command}")])
        .output()
        .unwrap()
}

#[test]
fn a_full_disk_is_a_clear_error_and_earlier_outputs_stay_intact() {
    let dir = tempfile::tempdir().unwrap();
    let (log, bytes) = real_log(dir.path());
    let bin = env!("CARGO_BIN_EXE_mfea-rl");
    let pipeline = dir.path().join("p.toml");
    let out = dir.path().join("out");

    // Evolve again over the existing log: the new log cannot be written; the old one survives.
    let output =
        limited(&format!("{bin} evolve {} --out {} --force --quiet", pipeline.display(), out.display()));
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    // The operating system's reason is kept behind the recorder's own words.
    assert!(
        stderr(&output).contains("cannot write the log") && stderr(&output).contains("File too large"),
        "{}",
        stderr(&output)
    );
    assert_eq!(std::fs::read(&log).unwrap(), bytes);

    // Replay: earlier outputs stay as they were, and no temporary file is left.
    assert!(Command::new(bin).args(["replay", log.to_str().unwrap(), "--quiet"]).status().unwrap().success());
    let run = log.parent().unwrap();
    let before: Vec<Vec<u8>> = ["trajectories.parquet", "episodes.parquet", "policies.json"]
        .iter()
        .map(|f| std::fs::read(run.join(f)).unwrap())
        .collect();
    let output = limited(&format!("{bin} replay {} --episodes 400 --force --quiet", log.display()));
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert!(stderr(&output).contains("File too large"), "{}", stderr(&output));
    let after: Vec<Vec<u8>> = ["trajectories.parquet", "episodes.parquet", "policies.json"]
        .iter()
        .map(|f| std::fs::read(run.join(f)).unwrap())
        .collect();
    assert_eq!(before, after);
    let names: Vec<String> = std::fs::read_dir(run)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    // Replay's temporary files and the run folder's lock are gone; evolve's own partial log
    // stays, for `--resume`.
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
    assert!(names.contains(&"replay.json".to_string()), "the earlier set stays whole: {names:?}");
    assert!(names.contains(&"evolve.mcap.partial".to_string()), "{names:?}");

    // An output folder that cannot be created.
    let output = Command::new(bin)
        .args(["evolve", pipeline.to_str().unwrap(), "--out", "/proc/mfea-rl-cannot", "--quiet"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("cannot create the folder `/proc/mfea-rl-cannot"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn a_crafted_log_with_wrong_gene_counts_is_refused_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("evolve.mcap");
    log_of_one_genome(&log, PIPELINE, &[0.5; 3]);
    let error = read_log(&log).unwrap_err().to_string();
    assert!(error.contains("genome 0 has 3 genes and skill factor 0 (the run has"), "{error}");
    let output =
        Command::new(env!("CARGO_BIN_EXE_mfea-rl")).args(["replay", log.to_str().unwrap()]).output().unwrap();
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
}

/// `PIPELINE` and a second experiment, which a damaged log of the first must not stop.
const SECOND_EXPERIMENT: &str = "[[experiment]]\nname = \"alone\"\ntasks = [\"acrobot:A\"]\n";

#[test]
fn every_stage_that_reads_a_log_refuses_a_damaged_one_clearly_and_analyse_goes_on_with_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", &format!("{PIPELINE}{SECOND_EXPERIMENT}"));
    let whole = dir.path().join("whole");
    let made = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["pipeline", pipeline.to_str().unwrap(), "--out", whole.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", stderr(&made));
    let bytes = std::fs::read(whole.join("mixed/run-0/evolve.mcap")).unwrap();
    let original = common::messages(&whole.join("mixed/run-0/evolve.mcap"));
    let n = bytes.len();
    let flipped = |at: &[usize]| {
        let mut b = bytes.clone();
        at.iter().for_each(|&i| b[i] ^= 0x5a);
        b
    };
    let mut random = vec![0u8; 4096];
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for b in random.iter_mut() {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        *b = x as u8;
    }
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("cut at 50 %", bytes[..n / 2].to_vec()),
        ("cut at 75 %", bytes[..n * 3 / 4].to_vec()),
        ("cut at 99 %", bytes[..n * 99 / 100].to_vec()),
        ("flipped in the middle", flipped(&[n / 2])),
        ("flipped at three places", flipped(&[n / 3, n / 2, 2 * n / 3])),
        ("empty", Vec::new()),
        ("random bytes", random),
        ("text", b"name = \"not a log\"\n".to_vec()),
    ];
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_mfea-rl")).args(args).output().unwrap();
    for (k, (case, damaged)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("case-{k}"));
        copy_tree(&whole, &out);
        std::fs::remove_dir_all(out.join("analysis")).unwrap();
        let log = out.join("mixed/run-0/evolve.mcap");
        std::fs::write(&log, damaged).unwrap();
        let s = |p: &Path| p.to_str().unwrap().to_string();
        let never_a_panic = |stage: &str, output: &std::process::Output| {
            let said = stderr(output);
            assert!(
                output.status.code() != Some(101) && !said.contains("panicked"),
                "{case}: {stage} panicked\n{said}"
            );
            said
        };

        // analyse: the damaged log is skipped, by name; the other experiment is analysed.
        let analysed = run(&["analyse", &s(&out), "--out", &s(&out.join("analysis"))]);
        let said = never_a_panic("analyse", &analysed);
        assert!(analysed.status.success(), "{case}: analyse stopped on one damaged log\n{said}");
        assert!(said.contains("mixed/run-0/evolve.mcap"), "{case}: the damaged log is not named\n{said}");
        let returns = std::fs::read_to_string(out.join("analysis/test-returns.csv")).unwrap();
        assert!(returns.contains("alone,acrobot:A"), "{case}: {returns}");

        // replay, inspect, lineage, render: a clear error or a reading of what is whole.
        let replayed = run(&["replay", &s(&log), "--force"]);
        let said = never_a_panic("replay", &replayed);
        assert_eq!(replayed.status.code(), Some(1), "{case}: replay of a damaged log\n{said}");
        assert!(said.contains(&s(&log)), "{case}: {said}");
        for stage in [
            vec!["inspect".to_string(), s(&log)],
            vec!["inspect".to_string(), s(&log), "--format".into(), "json".into()],
            vec!["lineage".to_string(), s(&log)],
            vec!["render".to_string(), s(&out.join("mixed/run-0")), "--out".into(), s(&out.join("drawings"))],
        ] {
            let args: Vec<&str> = stage.iter().map(String::as_str).collect();
            let output = run(&args);
            let said = never_a_panic(args[0], &output);
            if !output.status.success() {
                assert!(said.contains("error: "), "{case}: {} fails without saying why\n{said}", args[0]);
            }
        }

        // evolve --resume over the damaged log as a partial one: the uninterrupted log, or a refusal.
        std::fs::rename(&log, out.join("mixed/run-0/evolve.mcap.partial")).unwrap();
        let resumed = run(&[
            "evolve",
            &s(&pipeline),
            "--out",
            &s(&out),
            "--resume",
            "--experiment",
            "mixed",
            "--quiet",
        ]);
        let said = never_a_panic("evolve --resume", &resumed);
        if resumed.status.success() {
            assert_eq!(common::messages(&log), original, "{case}: resume gave another log\n{said}");
        } else {
            assert!(said.contains("evolve.mcap.partial"), "{case}: {said}");
        }
    }
}

#[test]
fn a_symbolic_link_loop_in_a_study_folder_neither_stalls_a_search_nor_doubles_its_logs() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "damaged.toml", PIPELINE);
    let out = dir.path().join("out");
    assert!(common::evolve(&pipeline, &out, &[]).status().unwrap().success());
    std::os::unix::fs::symlink(".", out.join("a")).unwrap();
    std::os::unix::fs::symlink(".", out.join("b")).unwrap();
    let tb = dir.path().join("tb");
    let commands: [&[&str]; 4] = [
        &["digest", s(&out)],
        &["replay", s(&out), "--quiet"],
        &["tensorboard", s(&out), "--out", s(&tb), "--quiet"],
        &["analyse", s(&out), "--quiet"],
    ];
    for args in commands {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        while child.try_wait().unwrap().is_none() {
            if Instant::now() > deadline {
                child.kill().unwrap();
                panic!("`{}` still runs after 60 s", args.join(" "));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let output = child.wait_with_output().unwrap();
        assert!(output.status.success(), "{}: {}", args.join(" "), stderr(&output));
        if args[0] == "digest" {
            let listed = String::from_utf8(output.stdout).unwrap();
            assert_eq!(listed.lines().filter(|l| !l.starts_with('#')).count(), 1, "{listed}");
        }
    }
}

#[test]
fn a_log_whose_experiment_name_is_a_path_is_refused_by_every_reader_and_nothing_escapes() {
    use mfea_rl::config::Pipeline;
    use mfea_rl::log::{Recorder, RecorderOptions, RunHeader};
    let dir = tempfile::tempdir().unwrap();
    let pipeline = Pipeline::parse(Path::new("p.toml"), PIPELINE.to_string()).unwrap();
    let mut header = RunHeader::new(&pipeline.name, pipeline.seed, &pipeline.experiments[0], 0);
    // A valid fingerprint: the recorder computes it over the name as given.
    header.experiment = "../../../ESCAPED".into();
    let log = dir.path().join("in/x/run-0/evolve.mcap");
    std::fs::create_dir_all(log.parent().unwrap()).unwrap();
    Recorder::create(&log, &header, &pipeline.source, &RecorderOptions::default()).unwrap().finish().unwrap();
    let (input, deep, tb) =
        (dir.path().join("in"), dir.path().join("deep/a/b/analysis"), dir.path().join("tb"));
    let commands: [&[&str]; 6] = [
        &["inspect", s(&log)],
        &["analyse", s(&input), "--out", s(&deep), "--quiet"],
        &["tensorboard", s(&input), "--out", s(&tb), "--quiet"],
        &["replay", s(&log), "--quiet"],
        &["lineage", s(&log)],
        &["digest", s(&input)],
    ];
    for args in commands {
        let output = common::mfea_rl(args, "");
        let said = stderr(&output);
        assert!(!output.status.success(), "{}: accepted", args[0]);
        assert!(
            said.contains("its experiment name must be 1 to 100 letters")
                && said.contains("`../../../ESCAPED`"),
            "{}: {said}",
            args[0]
        );
    }
    let mut pending = vec![dir.path().to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let path = entry.unwrap().path();
            assert!(!path.to_string_lossy().contains("ESCAPED"), "{} was written", path.display());
            if path.is_dir() {
                pending.push(path);
            }
        }
    }
}

#[test]
fn a_wrong_kind_of_file_is_named_for_what_it_is_and_a_run_folder_is_taken_wherever_a_log_is() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "damaged.toml", PIPELINE);
    let out = dir.path().join("out");
    assert!(common::evolve(&pipeline, &out, &[]).status().unwrap().success());
    let run = out.join("mixed/run-0");
    let mfea_rl = |args: &[&str]| common::mfea_rl(args, "");
    assert!(mfea_rl(&["replay", s(&run), "--quiet"]).status.success());
    let tb = dir.path().join("tb");
    let (trajectories, policies) = (run.join("trajectories.parquet"), run.join("policies.json"));
    let wrong: [(&[&str], &str); 4] = [
        (&["inspect", s(&trajectories)], "trajectories.parquet` is a Parquet table, not an evolve log"),
        (
            &["tensorboard", s(&policies), "--out", s(&tb)],
            "policies.json` is a policies file (policies.json), not an evolve log",
        ),
        (&["replay", s(&policies)], "policies.json` is a policies file (policies.json), not an evolve log"),
        (&["lineage", s(&pipeline)], "damaged.toml` is a text file, not an evolve log"),
    ];
    for (args, said) in wrong {
        let output = mfea_rl(args);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {}", stderr(&output));
        assert!(stderr(&output).contains(said), "{args:?}: {}", stderr(&output));
    }
    for command in ["inspect", "lineage"] {
        let output = mfea_rl(&[command, s(&run)]);
        assert!(output.status.success(), "{command} of a run folder: {}", stderr(&output));
    }
    // A user's own analysis.json is not replaced, even with --force.
    let mine = dir.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("analysis.json"), "{\"my\": \"notes\"}").unwrap();
    let analysed = mfea_rl(&["analyse", s(&out), "--out", s(&mine), "--force", "--quiet"]);
    assert!(!analysed.status.success());
    assert!(stderr(&analysed).contains("it is not the list of an mfea-rl analysis"), "{}", stderr(&analysed));
    assert_eq!(std::fs::read_to_string(mine.join("analysis.json")).unwrap(), "{\"my\": \"notes\"}");
    // An experiment renamed in the pipeline file: its old runs are analysed, and that is said.
    let renamed = write_pipeline(
        dir.path(),
        "renamed.toml",
        &PIPELINE.replace("name = \"mixed\"", "name = \"mixed2\""),
    );
    let piped = mfea_rl(&["pipeline", s(&renamed), "--out", s(&out), "--quiet"]);
    assert!(piped.status.success(), "{}", stderr(&piped));
    assert!(stderr(&piped).contains("holds runs of experiment `mixed`, which"), "{}", stderr(&piped));
}

#[test]
fn inspect_calls_a_run_being_written_running_with_its_writer_not_damaged() {
    let dir = tempfile::tempdir().unwrap();
    let slow =
        PIPELINE.replace("generations = 4", "generations = 400").replace("max_steps = 60", "max_steps = 500");
    let pipeline = write_pipeline(dir.path(), "slow.toml", &slow);
    let out = dir.path().join("out");
    let run = out.join("mixed/run-0");
    let mut child = common::evolve(&pipeline, &out, &[]).spawn().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while common::complete_generations(&run.join("evolve.mcap.partial")) < 1 {
        assert!(std::time::Instant::now() < deadline && child.try_wait().unwrap().is_none(), "no generation");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let inspected = common::mfea_rl(&["inspect", s(&run)], "");
    child.kill().unwrap();
    child.wait().unwrap();
    let text = String::from_utf8_lossy(&inspected.stdout);
    assert!(inspected.status.success(), "{}", stderr(&inspected));
    assert!(text.contains(&format!("running (writer pid {})", child.id())), "{text}");
    assert!(!text.contains("truncated or damaged"), "{text}");
}

#[test]
fn a_finished_log_its_own_reader_refuses_is_never_published() {
    use mfea_rl::config::Pipeline;
    use mfea_rl::engine::{Event, Observer};
    use mfea_rl::eval::ObservationStats;
    use mfea_rl::log::{Recorder, RecorderOptions, RunHeader};
    // Statistics no observations give: what a recorder could be handed if a non-finite value
    // got past the evaluation's rule.
    let dir = tempfile::tempdir().unwrap();
    let pipeline = Pipeline::parse(Path::new("p.toml"), PIPELINE.to_string()).unwrap();
    let header = RunHeader::new(&pipeline.name, pipeline.seed, &pipeline.experiments[0], 0);
    let (partial, log) = (dir.path().join("evolve.mcap.partial"), dir.path().join("evolve.mcap"));
    let mut recorder =
        Recorder::create(&partial, &header, &pipeline.source, &RecorderOptions::default()).unwrap();
    let stats = ObservationStats { count: 1, sum: vec![f64::NAN; 4], sum_squares: vec![1.0; 4] };
    let tasks = pipeline.experiments[0].tasks.len();
    recorder.observe(Event::Observations { generation: 0, stats: &vec![stats; tasks] }).unwrap();
    let refused = recorder.finish_as(&log).unwrap_err().to_string();
    assert!(refused.contains("not published: its own reader refuses it"), "{refused}");
    assert!(refused.contains("sums that no observations give"), "{refused}");
    assert!(partial.exists() && !log.exists());
}
