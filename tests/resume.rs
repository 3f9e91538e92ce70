//! Nothing lost: a real `evolve` killed with SIGKILL at several points resumes to exactly the
//! messages, and the bytes, of a run never interrupted; complete logs are left alone; logs of
//! other settings are refused.

use crate::common;

use std::process::Command;

use common::{complete_generations, evolve, kill_after, messages, stderr, write_pipeline};

const SLOW: &str = r#"
name = "killed"
seed = 11
[defaults]
population = 16
generations = 24
episodes = 6
max_steps = 500
runs = 1
[[experiment]]
name = "pair"
tasks = ["acrobot:A", "cartpole:B"]
"#;

#[test]
fn a_run_killed_at_any_point_resumes_to_the_uninterrupted_runs_messages() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "slow.toml", SLOW);
    let reference_out = dir.path().join("reference");
    assert!(evolve(&pipeline, &reference_out, &[]).status().unwrap().success());
    let reference = messages(&reference_out.join("pair/run-0/evolve.mcap"));
    let reference_bytes = std::fs::read(reference_out.join("pair/run-0/evolve.mcap")).unwrap();

    // Kill points: as soon as the partial log exists (inside generation 0), after 3 complete
    // generations, and after 15.
    for (case, kill_after_generations) in [(0, 0usize), (1, 3), (2, 15)] {
        let out = dir.path().join(format!("killed-{case}"));
        let partial = out.join("pair/run-0/evolve.mcap.partial");
        let killed_at = kill_after(evolve(&pipeline, &out, &[]), &partial, kill_after_generations);
        assert!(partial.exists(), "case {case}");
        assert!(
            !out.join("pair/run-0/evolve.mcap").exists(),
            "case {case}: an unfinished run has no final log"
        );

        let resumed = evolve(&pipeline, &out, &["--resume"]).output().unwrap();
        assert!(resumed.status.success(), "case {case}: {}", stderr(&resumed));
        let log = out.join("pair/run-0/evolve.mcap");
        assert_eq!(messages(&log), reference, "case {case} (killed after {killed_at} complete generations)");
        assert!(
            std::fs::read(&log).unwrap() == reference_bytes,
            "case {case} (killed after {killed_at} complete generations): the same messages, other bytes"
        );
        assert!(!partial.exists() && !out.join("pair/run-0/evolve.mcap.partial-next").exists());
    }
}

#[test]
fn resume_leaves_a_complete_log_alone_and_refuses_another_runs_log() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline =
        write_pipeline(dir.path(), "slow.toml", &SLOW.replace("generations = 24", "generations = 2"));
    let out = dir.path().join("out");
    assert!(evolve(&pipeline, &out, &[]).status().unwrap().success());
    let log = out.join("pair/run-0/evolve.mcap");
    let before = std::fs::read(&log).unwrap();
    let again = evolve(&pipeline, &out, &["--resume"]).output().unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(std::fs::read(&log).unwrap(), before, "a complete log is not rerun");
    let said = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--resume"])
        .output()
        .unwrap();
    assert!(stderr(&said).contains("already complete"), "{}", stderr(&said));

    // Same names, other settings: refused, and the log stays as it was.
    let other = write_pipeline(
        dir.path(),
        "other.toml",
        &SLOW.replace("generations = 24", "generations = 2\nrmp = 0.9"),
    );
    let refused = evolve(&other, &out, &["--resume"]).output().unwrap();
    assert_eq!(refused.status.code(), Some(1));
    assert!(stderr(&refused).contains("belongs to another run"), "{}", stderr(&refused));
    assert_eq!(std::fs::read(&log).unwrap(), before);

    // The same for a partial log of other settings.
    std::fs::rename(&log, out.join("pair/run-0/evolve.mcap.partial")).unwrap();
    let refused = evolve(&other, &out, &["--resume"]).output().unwrap();
    assert!(stderr(&refused).contains("belongs to another run"), "{}", stderr(&refused));
}

const ALGORITHMS: &str = r#"
name = "cut"
seed = 5
[defaults]
population = 12
generations = 8
episodes = 3
max_steps = 60
runs = 1
[[experiment]]
name = "adaptive"
tasks = ["acrobot:A", "cartpole:B"]
algorithm = "amfea"
[[experiment]]
name = "learned"
tasks = ["acrobot:A", "cartpole:B"]
algorithm = "mfea2"
[[experiment]]
name = "sequential"
tasks = ["acrobot:A", "cartpole:B", "pendulum:A"]
algorithm = "sequential-transfer"
"#;

#[test]
fn every_algorithm_resumes_from_a_log_cut_after_any_chunk_to_the_uninterrupted_runs_messages() {
    // A killed run leaves its log cut after some chunk (one closes every generation): cut the
    // complete log there instead of racing a kill, at every chunk boundary.
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "cut.toml", ALGORITHMS);
    let reference_out = dir.path().join("reference");
    assert!(evolve(&pipeline, &reference_out, &[]).status().unwrap().success());
    for experiment in ["adaptive", "learned", "sequential"] {
        let log = reference_out.join(experiment).join("run-0/evolve.mcap");
        let (reference, bytes) = (messages(&log), std::fs::read(&log).unwrap());
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        assert!(summary.chunk_indexes.len() >= 8, "{experiment}: a chunk per generation");
        let mut resumptions = 0;
        for chunk in &summary.chunk_indexes {
            let cut = (chunk.chunk_start_offset + chunk.chunk_length) as usize;
            let out = dir.path().join(format!("{experiment}-{cut}"));
            let run = out.join(experiment).join("run-0");
            std::fs::create_dir_all(&run).unwrap();
            let partial = run.join("evolve.mcap.partial");
            std::fs::write(&partial, &bytes[..cut]).unwrap();
            let complete = complete_generations(&partial);
            let resumed = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
                .args(["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()])
                .args(["--resume", "--experiment", experiment])
                .output()
                .unwrap();
            assert!(resumed.status.success(), "{experiment} cut at {cut}: {}", stderr(&resumed));
            if complete > 0 {
                let said = format!("{experiment} run 0: resumed after generation {}", complete - 1);
                assert!(stderr(&resumed).contains(&said), "{experiment} cut at {cut}: {}", stderr(&resumed));
                resumptions += 1;
            }
            assert_eq!(messages(&run.join("evolve.mcap")), reference, "{experiment} cut at {cut}");
        }
        assert!(resumptions >= 7, "{experiment}: {resumptions} cuts resumed mid-run");
    }
}

#[test]
fn a_partial_log_damaged_in_any_chunk_resumes_to_the_uninterrupted_log_or_is_refused() {
    // One bit flipped inside each chunk of a log cut after its last generation's chunk: resume
    // must give exactly the uninterrupted run's messages (continuing before the damage, and
    // saying so) or refuse naming the damage; never exit 0 with another log.
    let dir = tempfile::tempdir().unwrap();
    let text =
        SLOW.replace("generations = 24", "generations = 6").replace("max_steps = 500", "max_steps = 80");
    let pipeline = write_pipeline(dir.path(), "damaged.toml", &text);
    for compact in [false, true] {
        let flags: &[&str] = if compact { &["--compact-genes"] } else { &[] };
        let reference_out = dir.path().join(format!("reference-{compact}"));
        assert!(evolve(&pipeline, &reference_out, flags).status().unwrap().success());
        let log = reference_out.join("pair/run-0/evolve.mcap");
        let (reference, bytes) = (messages(&log), std::fs::read(&log).unwrap());
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let chunks = &summary.chunk_indexes;
        let last = chunks.last().unwrap();
        // A partial log as a kill leaves it, every chunk whole.
        let cut = (last.chunk_start_offset + last.chunk_length) as usize;
        let (mut continued, mut refused) = (0, 0);
        for (k, chunk) in chunks.iter().enumerate() {
            let out = dir.path().join(format!("damaged-{compact}-{k}"));
            let run = out.join("pair/run-0");
            std::fs::create_dir_all(&run).unwrap();
            let mut damaged = bytes[..cut].to_vec();
            // Inside the chunk's records, past its header.
            let at = (chunk.chunk_start_offset + chunk.chunk_length * 3 / 4) as usize;
            damaged[at] ^= 0x10;
            std::fs::write(run.join("evolve.mcap.partial"), &damaged).unwrap();
            let resumed = evolve(&pipeline, &out, &[flags, &["--resume"]].concat()).output().unwrap();
            let said = stderr(&resumed);
            if resumed.status.success() {
                assert_eq!(
                    messages(&run.join("evolve.mcap")),
                    reference,
                    "compact {compact}, chunk {k} damaged: exit 0 with another log\n{said}"
                );
                assert!(
                    said.contains("is damaged after generation"),
                    "chunk {k}: the damage is not said\n{said}"
                );
                continued += 1;
            } else {
                assert!(said.contains("cannot be resumed") && said.contains("damaged"), "chunk {k}: {said}");
                assert!(!said.contains("panicked"), "{said}");
                refused += 1;
            }
        }
        assert!(continued >= chunks.len() - 2, "compact {compact}: {continued} continued, {refused} refused");
    }
}

#[test]
fn a_partial_log_that_is_not_ours_cut_short_is_refused_never_discarded() {
    const TWO: &str = r#"
name = "two"
seed = 4
[defaults]
population = 8
generations = 3
episodes = 2
max_steps = 50
runs = 1
[[experiment]]
name = "mfea"
tasks = ["cartpole:A", "acrobot:A"]
[[experiment]]
name = "dqn"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 300
eval_every = 150
"#;
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "two.toml", TWO);
    let reference = dir.path().join("reference");
    assert!(evolve(&pipeline, &reference, &[]).status().unwrap().success());
    let mut foreign = std::io::Cursor::new(Vec::new());
    {
        let mut writer = mcap::Writer::new(&mut foreign).unwrap();
        let channel = writer.add_channel(0, "/camera", "json", &Default::default()).unwrap();
        let header =
            mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time: 0, publish_time: 0 };
        writer.write_to_known_channel(&header, b"{}").unwrap();
        writer.finish().unwrap();
    }
    for experiment in ["mfea", "dqn"] {
        let whole = std::fs::read(reference.join(experiment).join("run-0/evolve.mcap")).unwrap();
        let mut damaged = whole[..whole.len() / 2].to_vec();
        damaged[1] ^= 0x20; // `MCAP` becomes `mCAP`
        let cases: [(&str, &[u8], Option<&str>); 4] = [
            (
                "damaged magic",
                &damaged,
                Some("it does not start as an MCAP file (damaged, or another kind of file)"),
            ),
            (
                "another tool's MCAP",
                foreign.get_ref(),
                Some("it is an MCAP file without an mfea-rl `/run` message (another tool's?)"),
            ),
            ("empty", b"", None),
            ("cut inside the magic", &whole[..5], None),
        ];
        for (case, bytes, refused) in cases {
            let out = dir.path().join(format!("{experiment}-{}", case.replace(' ', "-")));
            let partial = out.join(experiment).join("run-0/evolve.mcap.partial");
            std::fs::create_dir_all(partial.parent().unwrap()).unwrap();
            std::fs::write(&partial, bytes).unwrap();
            let pipeline_run = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
                .args(["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
                .args(["--experiment", experiment])
                .output()
                .unwrap();
            let resumed =
                evolve(&pipeline, &out, &["--resume", "--experiment", experiment]).output().unwrap();
            match refused {
                Some(why) => {
                    for (command, output) in [("pipeline", &pipeline_run), ("evolve --resume", &resumed)] {
                        let said = stderr(output);
                        assert_eq!(output.status.code(), Some(1), "{experiment}, {case}, {command}: {said}");
                        assert!(
                            said.contains(why) && said.contains("evolve.mcap.partial"),
                            "{experiment}, {case}, {command}: {said}"
                        );
                    }
                    assert_eq!(
                        std::fs::read(&partial).unwrap(),
                        bytes,
                        "{experiment}, {case}: the partial log is kept"
                    );
                }
                None => {
                    assert!(pipeline_run.status.success(), "{experiment}, {case}: {}", stderr(&pipeline_run));
                    let log = std::fs::read(out.join(experiment).join("run-0/evolve.mcap")).unwrap();
                    assert!(log == whole, "{experiment}, {case}: started over to the same log");
                }
            }
        }
    }
}
