//! A study split over the tasks of a job array, without a real scheduler: shards read from the
//! scheduler's variables, the merge that waits for every run, the same shard started twice, a
//! task terminated and run again, and `plan`. (`slurm.rs` runs the same on a real Slurm.)

use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{
    SLOW, TINY, analysis_without_wall_time, as_scheduled, complete_generations, messages, s, stderr,
    write_pipeline,
};

fn output(args: &[&str], vars: &[(&str, &str)]) -> Output {
    as_scheduled(args, vars).output().unwrap()
}

fn ok(args: &[&str], vars: &[(&str, &str)]) -> String {
    let done = output(args, vars);
    assert!(done.status.success(), "{args:?}: {}", stderr(&done));
    stderr(&done)
}

/// The variables of task `id` of a Slurm array `--array=1-3` (job 77).
fn slurm_task(id: &str) -> [(&'static str, &str); 5] {
    [
        ("SLURM_ARRAY_TASK_ID", id),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_MAX", "3"),
        ("SLURM_ARRAY_JOB_ID", "77"),
    ]
}

/// The run folders below a pipeline's output folder, as `experiment/run-N`.
fn run_folders(out: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for experiment in std::fs::read_dir(out).unwrap() {
        let experiment = experiment.unwrap().path();
        if !experiment.is_dir() {
            continue;
        }
        for run in std::fs::read_dir(&experiment).unwrap() {
            let run = run.unwrap().path();
            found.push(format!(
                "{}/{}",
                experiment.file_name().unwrap().to_string_lossy(),
                run.file_name().unwrap().to_string_lossy()
            ));
        }
    }
    found.sort();
    found
}

fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(start.elapsed() < Duration::from_secs(120), "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn shards_read_from_slurm_variables_merge_into_the_unsharded_analysis_once_all_are_done() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let whole = dir.path().join("whole");
    ok(&["pipeline", s(&file), "--out", s(&whole), "--quiet"], &[]);

    let shared = dir.path().join("shared");
    let shard =
        |id: &str| ok(&["pipeline", s(&file), "--out", s(&shared), "--shard", "auto"], &slurm_task(id));
    let said = shard("1");
    let closing = said.lines().last().unwrap();
    assert!(closing.starts_with("pipeline tiny shard 0/3: 2 runs done in"), "{closing}");
    assert!(closing.ends_with(&format!(
        "merge them: mfea-rl pipeline {} --merge --out {}",
        s(&file),
        s(&shared)
    )));
    shard("2");
    // Pairs in pipeline order: alone 0, alone 1, family 0, family 1, mixed 0, mixed 1; shard k mod 3.
    assert_eq!(run_folders(&shared), ["alone/run-0", "alone/run-1", "family/run-1", "mixed/run-0"]);
    assert!(!shared.join("analysis").exists(), "a shard analyses nothing: others may still be writing");

    let merge = ["pipeline", s(&file), "--out", s(&shared), "--merge"];
    let refused = output(&merge, &[]);
    assert_eq!(refused.status.code(), Some(1), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains(&format!(
            "cannot merge `{}`: 2 of the 6 runs of pipeline `tiny` are not done: family run 0 (not started), \
             mixed run 1 (not started); run their shards again (they resume an interrupted run and \
             replay what is not replayed as the pipeline asks), then merge again",
            s(&shared)
        )),
        "{}",
        stderr(&refused)
    );
    assert!(!shared.join("analysis").exists());

    shard("3");
    ok(&merge, &[]);
    assert_eq!(
        analysis_without_wall_time(&shared.join("analysis")),
        analysis_without_wall_time(&whole.join("analysis"))
    );

    // Each log says where it ran; the run itself is the unsharded one's.
    let log = shared.join("mixed/run-0/evolve.mcap");
    assert_eq!(messages(&log), messages(&whole.join("mixed/run-0/evolve.mcap")));
    let json = as_scheduled(&["inspect", s(&log), "--format", "json"], &[]).output().unwrap();
    let document: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let placement = &document["placements"][0];
    assert_eq!(placement["shard"], "1/3");
    assert_eq!(placement["scheduler"], "slurm");
    assert_eq!(placement["job_id"], "77_2");
    assert_eq!(placement["array_index"], "2");
    assert_eq!(placement["invocation"], "0");
    assert!(!placement["host"].as_str().unwrap().is_empty());
    let text = as_scheduled(&["inspect", s(&log)], &[]).output().unwrap();
    assert!(String::from_utf8_lossy(&text.stdout).contains("invocation 0 ran shard 1/3, slurm job 77_2 on "));
}

#[test]
fn the_same_shard_started_twice_at_once_stops_the_second_and_spares_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "slow.toml", &SLOW.replace("runs = 1", "runs = 2"));
    let out = dir.path().join("out");
    let args = ["pipeline", s(&file), "--out", s(&out), "--shard", "0/2", "--quiet"];
    let first = as_scheduled(&args, &[]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let partial = out.join("pair/run-0/evolve.mcap.partial");
    wait_for("the first shard's first generation", || complete_generations(&partial) >= 1);
    let second = output(&args, &[]);
    let said = stderr(&second);
    assert_eq!(second.status.code(), Some(1), "{said}");
    assert!(
        said.contains(&format!(
            "shard 0/2 of `{}` is already running in process {} on ",
            s(&out),
            first.id()
        )) && said.contains("this process stops and leaves it alone"),
        "{said}"
    );
    let first_done = first.wait_with_output().unwrap();
    assert!(first_done.status.success(), "{}", stderr(&first_done));
    let log = mfea_rl::log::read_log(out.join("pair/run-0/evolve.mcap")).unwrap();
    assert!(log.is_complete());
    assert_eq!(log.generations.len(), 61);
    assert_eq!(log.placements.len(), 1, "one writer: {:?}", log.placements);
    assert!(!out.join(".mfea-rl-shard-0-of-2.lock").exists(), "the lock goes with its holder");
    assert!(!out.join("pair/run-1").exists(), "the other shard's run is left to it");
}

#[test]
fn a_terminated_task_stops_after_its_generation_and_its_rerun_resumes_recording_both_placements() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "slow.toml", SLOW);
    let reference = dir.path().join("reference");
    ok(&["evolve", s(&file), "--out", s(&reference), "--quiet"], &[]);

    let out = dir.path().join("out");
    let task =
        [("AWS_BATCH_JOB_ARRAY_INDEX", "0"), ("AWS_BATCH_JOB_ARRAY_SIZE", "1"), ("AWS_BATCH_JOB_ID", "j1:0")];
    let args = ["pipeline", s(&file), "--out", s(&out), "--shard", "auto", "--quiet"];
    let child = as_scheduled(&args, &task).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let partial = out.join("pair/run-0/evolve.mcap.partial");
    wait_for("three generations", || complete_generations(&partial) >= 3);
    // What a scheduler sends before it kills a task (scancel, preemption, a pod's deletion).
    // SAFETY: signals our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) }, 0);
    let stopped = child.wait_with_output().unwrap();
    let said = stderr(&stopped);
    assert_eq!(stopped.status.code(), Some(143), "as a shell reports SIGTERM: {said}");
    assert!(said.contains("terminated: stopping after the current generation"), "{said}");
    assert!(said.contains("evolve.mcap.partial` keeps generations 0 to"), "{said}");
    let kept = complete_generations(&partial);
    assert!((3..61).contains(&kept), "{kept}");

    // The scheduler runs the task again (a retry: same index, another attempt).
    let retry = [
        ("AWS_BATCH_JOB_ARRAY_INDEX", "0"),
        ("AWS_BATCH_JOB_ARRAY_SIZE", "1"),
        ("AWS_BATCH_JOB_ID", "j1:0#2"),
    ];
    ok(&args, &retry);
    let log = out.join("pair/run-0/evolve.mcap");
    assert_eq!(messages(&log), messages(&reference.join("pair/run-0/evolve.mcap")));
    let placements = mfea_rl::log::read_log(&log).unwrap().placements;
    let field = |k: usize, name: &str| placements[k][name].clone();
    assert_eq!(placements.len(), 2, "{placements:?}");
    assert_eq!((field(0, "invocation"), field(0, "job_id")), ("0".to_string(), "j1:0".to_string()));
    assert_eq!((field(1, "invocation"), field(1, "job_id")), ("1".to_string(), "j1:0#2".to_string()));
    assert!(placements.iter().all(|p| p["scheduler"] == "aws-batch" && p["shard"] == "0/1"));
}

#[test]
fn plan_lists_each_shards_runs_and_the_array_size_to_submit() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    ok(&["pipeline", s(&file), "--out", s(&out), "--shard", "1/4", "--quiet"], &[]);
    let planned = output(&["plan", s(&file), "--shards", "4", "--out", s(&out)], &[]);
    assert!(planned.status.success(), "{}", stderr(&planned));
    let text = String::from_utf8(planned.stdout).unwrap();
    let expected = format!(
        "pipeline tiny: 6 runs in 4 shards, into {}\n\
         submit an array of 4: Slurm `sbatch --array=0-3`, Kubernetes `completions: 4` (and --shards 4), AWS Batch `arrayProperties.size: 4`\n\
         shard 0/4: alone run 0, mixed run 0\n\
         shard 1/4: alone run 1 (done), mixed run 1 (done)\n\
         shard 2/4: family run 0\n\
         shard 3/4: family run 1\n\
         2 of the 6 runs are done already\n",
        s(&out)
    );
    assert_eq!(text, expected);
    let many = output(&["plan", s(&file), "--shards", "10"], &[]);
    assert!(String::from_utf8_lossy(&many.stdout).contains("(10 shards asked; only 6 would get runs)"));
    let size = output(&["plan", s(&file), "--shards", "10", "--array-size"], &[]);
    assert_eq!(String::from_utf8_lossy(&size.stdout), "6\n");
}

#[test]
fn shard_auto_outside_a_job_array_is_refused_naming_the_variables_it_read() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    let args = ["pipeline", s(&file), "--out", s(&out), "--shard", "auto"];
    let refused = output(&args, &[]);
    let said = stderr(&refused);
    assert_eq!(refused.status.code(), Some(1), "{said}");
    assert!(said.contains("error: `--shard auto`: no scheduler's array variables are set"), "{said}");
    assert!(
        said.contains("SLURM_ARRAY_TASK_ID unset") && said.contains("JOB_COMPLETION_INDEX unset"),
        "{said}"
    );
    assert!(said.contains("; give the shard as --shard I/N, or the count with --shards N"), "{said}");
    let kubernetes = stderr(&output(&args, &[("JOB_COMPLETION_INDEX", "2")]));
    assert!(kubernetes.contains("kubernetes gives no shard count: pass --shards N (or set MFEA_RL_SHARDS)"));
    assert!(kubernetes.contains("JOB_COMPLETION_INDEX=2"), "{kubernetes}");
    let outside =
        stderr(&output(&[&args[..], &["--shards", "2"]].concat(), &[("JOB_COMPLETION_INDEX", "2")]));
    assert!(outside.contains("shard index 2 is outside the count 2"), "{outside}");
    assert!(!out.exists(), "nothing is written before the shard is known");
}

#[test]
fn the_kubernetes_and_aws_batch_templates_run_every_shard_of_the_quickstart_and_then_merge() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let read = crate::common::run_python("check_cluster_templates.py", &[&root.join("pipelines/cluster")]);
    let templates: Vec<serde_json::Value> = serde_json::from_str(&read).unwrap();
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(root.join("pipelines"), dir.path().join("pipelines")).unwrap();
    for (engine, index_variable) in
        [("kubernetes", "JOB_COMPLETION_INDEX"), ("aws-batch", "AWS_BATCH_JOB_ARRAY_INDEX")]
    {
        let of = |role: &str| {
            templates
                .iter()
                .find(|t| t["role"] == role && t["template"].as_str().unwrap().starts_with(engine))
                .unwrap_or_else(|| panic!("no {engine} {role} template"))
        };
        let (shards, merge) = (of("shards"), of("merge"));
        // The templates' shared volume is mounted at /data: here, a folder of the test's.
        let data = dir.path().join(engine);
        let args = |template: &serde_json::Value| -> Vec<String> {
            let command = template["command"].as_array().unwrap();
            assert_eq!(command[0], "mfea-rl");
            let local = |a: &serde_json::Value| a.as_str().unwrap().replace("/data", s(&data));
            command[1..].iter().map(local).collect()
        };
        let run = |template: &serde_json::Value, vars: &[(&str, &str)]| {
            let args = args(template);
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            as_scheduled(&args, vars).current_dir(dir.path()).output().unwrap()
        };
        let count = shards["shards"].as_u64().unwrap_or(3).to_string();
        let env: Vec<(String, String)> = shards["env"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_str().unwrap().to_string()))
            .collect();
        for index in 0..3 {
            if index == 2 {
                let early = run(merge, &[]);
                assert_eq!(early.status.code(), Some(1), "{engine}: {}", stderr(&early));
                assert!(stderr(&early).contains("of the 8 runs of pipeline `quickstart` are not done"));
            }
            let index = index.to_string();
            let mut vars: Vec<(&str, &str)> = env.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            vars.push((index_variable, &index));
            if engine == "aws-batch" {
                vars.push(("AWS_BATCH_JOB_ARRAY_SIZE", &count));
            }
            let done = run(shards, &vars);
            assert!(done.status.success(), "{engine} shard {index}: {}", stderr(&done));
        }
        let merged = run(merge, &[]);
        assert!(merged.status.success(), "{engine}: {}", stderr(&merged));
        assert!(data.join("quickstart/analysis/report.html").exists());
        let log = mfea_rl::log::read_log(data.join("quickstart/three-envs/run-1/evolve.mcap")).unwrap();
        assert_eq!(log.placements[0]["scheduler"], engine);
        assert_eq!(log.placements[0]["shard"], "2/3");
    }
}

#[test]
fn evolve_and_replay_take_their_shard_of_the_runs_and_of_the_logs() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    ok(&["evolve", s(&file), "--out", s(&out), "--shard", "1/3", "--quiet"], &[]);
    // Pairs 1 and 4 of the pipeline's six.
    assert_eq!(run_folders(&out), ["alone/run-1", "mixed/run-0"]);
    ok(&["evolve", s(&file), "--out", s(&out), "--resume", "--quiet"], &[]);
    assert_eq!(run_folders(&out).len(), 6);
    // Logs in path order: alone 0, alone 1, family 0, family 1, mixed 0, mixed 1.
    ok(
        &["replay", s(&out), "--shard", "auto", "--quiet"],
        &[("JOB_COMPLETION_INDEX", "0"), ("MFEA_RL_SHARDS", "2")],
    );
    let replayed: Vec<String> =
        run_folders(&out).into_iter().filter(|run| out.join(run).join("replay.json").exists()).collect();
    assert_eq!(replayed, ["alone/run-0", "family/run-0", "mixed/run-0"]);
}

#[test]
fn a_merge_says_what_differs_in_a_run_replayed_under_other_test_settings() {
    let dir = tempfile::tempdir().unwrap();
    let text = "name = \"t\"\nseed = 1\n[defaults]\npopulation = 6\ngenerations = 2\nepisodes = 2\nmax_steps = 30\nruns = 1\ntest_episodes = 2\n[[experiment]]\nname = \"cp\"\ntasks = [\"cartpole:A\"]\n";
    let first = write_pipeline(dir.path(), "t.toml", text);
    let out = dir.path().join("out");
    assert!(output(&["pipeline", s(&first), "--out", s(&out), "--quiet"], &[]).status.success());
    let second =
        write_pipeline(dir.path(), "t2.toml", &text.replace("test_episodes = 2", "test_episodes = 3"));
    let refused = output(&["pipeline", s(&second), "--out", s(&out), "--merge"], &[]);
    assert_eq!(refused.status.code(), Some(1), "{}", stderr(&refused));
    assert!(
        stderr(&refused)
            .contains("cp run 0 (evolved; replayed with 2 test episodes where the pipeline asks 3)"),
        "{}",
        stderr(&refused)
    );
    // Running it again replays it as asked; then the merge goes through.
    let again = output(&["pipeline", s(&second), "--out", s(&out), "--quiet"], &[]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(output(&["pipeline", s(&second), "--out", s(&out), "--merge", "--quiet"], &[]).status.success());
}
