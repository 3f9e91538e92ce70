//! A log's bytes are a function of its pipeline and seed: the same pipeline run on one thread
//! and on two, in shards, or killed and resumed gives byte-identical `evolve.mcap` files (and
//! replay outputs, and analysis tables but for wall seconds), for an MFEA, an A-MFEA, a DQN, a
//! DDPG and a CEC 2017 run. When and where a run ran is in its provenance file instead, which
//! these tests read too; `digest` lists the logs' SHA-256 for `sha256sum -c`.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{
    analysis_without_wall_time, complete_generations, evolve, kill_after, s, stderr, write_pipeline,
};
use mfea_rl::log::read_log;

/// One experiment of each kind whose log is promised byte for byte.
const EVERY_KIND: &str = r#"
name = "bytes"
seed = 5
[defaults]
population = 12
generations = 4
episodes = 2
max_steps = 60
runs = 1
test_episodes = 2
[[experiment]]
name = "mfea"
tasks = ["cartpole:A", "acrobot:A"]
[[experiment]]
name = "amfea"
tasks = ["cartpole:A", "pendulum:A"]
algorithm = "amfea"
[[experiment]]
name = "dqn"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 600
eval_every = 300
[[experiment]]
name = "ddpg"
tasks = ["pendulum:A"]
algorithm = "ddpg"
steps = 600
eval_every = 300
[[experiment]]
name = "cec"
tasks = ["cec17:PI-LS"]
"#;

const EXPERIMENTS: [&str; 5] = ["mfea", "amfea", "dqn", "ddpg", "cec"];

/// What each run folder must hold the same bytes of: the log and the replay outputs (a function
/// task's run has no replay).
fn promised(experiment: &str) -> &'static [&'static str] {
    match experiment {
        "cec" => &["evolve.mcap"],
        _ => &["evolve.mcap", "trajectories.parquet", "episodes.parquet", "policies.json", "replay.json"],
    }
}

fn mfea_rl_in(dir: &Path, args: &[&str], threads: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .current_dir(dir)
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn sha256(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The records of a run's provenance file, read as any JSON Lines reader would.
struct Records(Vec<serde_json::Value>);

impl Records {
    fn of(run: &Path) -> Self {
        let text = String::from_utf8(read(&run.join("evolve.provenance.jsonl"))).unwrap();
        Self(text.lines().map(|line| serde_json::from_str(line).unwrap()).collect())
    }

    /// Every record of one kind, in file order.
    fn all(&self, kind: &str) -> Vec<&serde_json::Value> {
        self.0.iter().filter(|r| r["record"] == kind).collect()
    }

    /// The one record of a kind.
    fn one(&self, kind: &str) -> &serde_json::Value {
        match self.all(kind)[..] {
            [one] => one,
            ref other => panic!("{} `{kind}` records in {:#?}", other.len(), self.0),
        }
    }
}

#[test]
fn the_same_pipeline_gives_the_same_bytes_on_one_thread_and_on_two() {
    let dir = tempfile::tempdir().unwrap();
    let mut analyses = Vec::new();
    for threads in ["1", "2"] {
        // Each in a folder of its own under the same relative name, as two machines would.
        let home = dir.path().join(format!("threads-{threads}"));
        std::fs::create_dir(&home).unwrap();
        write_pipeline(&home, "bytes.toml", EVERY_KIND);
        let ran = mfea_rl_in(&home, &["pipeline", "bytes.toml", "--out", "out", "--quiet"], threads);
        assert!(ran.status.success(), "{threads} threads: {}", stderr(&ran));
        analyses.push(home.join("out/analysis"));
    }
    let [one, two] = [dir.path().join("threads-1/out"), dir.path().join("threads-2/out")];
    for experiment in EXPERIMENTS {
        for file in promised(experiment) {
            let path = |out: &Path| out.join(experiment).join("run-0").join(file);
            assert!(
                read(&path(&one)) == read(&path(&two)),
                "{experiment}/{file} depends on the thread count"
            );
        }
    }
    // The analysis: every file the same but for the tables that hold wall seconds (compared
    // without those columns) and the pages that show them.
    let with_wall_time = [
        "algorithms.csv",
        "algorithms.parquet",
        "function-runs.csv",
        "function-runs.parquet",
        "tables.md",
        "report.html",
    ];
    let mut compared = 0;
    for entry in std::fs::read_dir(&analyses[0]).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if with_wall_time.contains(&name.as_str()) || name.ends_with("-seconds.svg") {
            continue;
        }
        assert!(read(&analyses[0].join(&name)) == read(&analyses[1].join(&name)), "analysis/{name} differs");
        compared += 1;
    }
    assert!(compared > 20, "only {compared} analysis files compared");
    assert_eq!(analysis_without_wall_time(&analyses[0]), analysis_without_wall_time(&analyses[1]));
}

#[test]
fn a_study_run_in_shards_gives_the_same_bytes_as_one_process() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "bytes.toml", EVERY_KIND);
    let whole = dir.path().join("whole");
    assert!(evolve(&pipeline, &whole, &[]).status().unwrap().success());
    let sharded = dir.path().join("sharded");
    for shard in ["0/3", "1/3", "2/3"] {
        let ran = evolve(&pipeline, &sharded, &["--shard", shard]).output().unwrap();
        assert!(ran.status.success(), "shard {shard}: {}", stderr(&ran));
    }
    for experiment in EXPERIMENTS {
        let log = |out: &Path| read(&out.join(experiment).join("run-0/evolve.mcap"));
        assert!(log(&whole) == log(&sharded), "{experiment}: the log depends on the shard layout");
        // Where it ran is told beside the log.
        let records = Records::of(&sharded.join(experiment).join("run-0"));
        let shard = &records.one("invocation")["shard"];
        assert!(shard.as_str().unwrap().ends_with("/3"), "{experiment}: {shard}");
    }
}

/// Slow enough to be killed part way, one of each kind: evolutions (continued from their last
/// complete generation) and learners (run again from their start).
const KILLABLE: &str = r#"
name = "killable"
seed = 13
[defaults]
population = 16
generations = 24
episodes = 6
max_steps = 500
runs = 1
[[experiment]]
name = "amfea"
tasks = ["acrobot:A", "acrobot:B"]
algorithm = "amfea"
[[experiment]]
name = "cec"
tasks = ["cec17:CI-HS"]
population = 100
generations = 1500
[[experiment]]
name = "dqn"
tasks = ["acrobot:A"]
algorithm = "dqn"
steps = 20000
eval_every = 1000
[[experiment]]
name = "ddpg"
tasks = ["pendulum:A"]
algorithm = "ddpg"
steps = 12000
eval_every = 1000
"#;

#[test]
fn a_run_killed_and_resumed_gives_the_bytes_of_a_run_never_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "killable.toml", KILLABLE);
    let reference = dir.path().join("reference");
    assert!(evolve(&pipeline, &reference, &[]).status().unwrap().success());
    // (experiment, complete generations to kill after): inside the first generation, and later.
    let cases = [("amfea", 0), ("amfea", 5), ("cec", 40), ("dqn", 2), ("ddpg", 1)];
    for (case, (experiment, after)) in cases.into_iter().enumerate() {
        let out = dir.path().join(format!("killed-{case}"));
        let run = out.join(experiment).join("run-0");
        kill_after(
            evolve(&pipeline, &out, &["--experiment", experiment]),
            &run.join("evolve.mcap.partial"),
            after,
        );
        // What the kill left, not what was seen before it: a generation may complete between.
        let killed = complete_generations(&run.join("evolve.mcap.partial"));
        assert!(!run.join("evolve.mcap").exists(), "{experiment}: an unfinished run has no final log");
        let resumed = evolve(&pipeline, &out, &["--experiment", experiment, "--resume"]).output().unwrap();
        assert!(resumed.status.success(), "{experiment}: {}", stderr(&resumed));
        let log = read(&run.join("evolve.mcap"));
        assert!(
            log == read(&reference.join(experiment).join("run-0/evolve.mcap")),
            "{experiment}, killed after {killed} complete generations: the resumed log's bytes differ"
        );
        // The provenance file describes the resumed log, and every invocation that made it.
        let records = Records::of(&run);
        assert_eq!(records.one("finished")["log_sha256"], sha256(&log), "{experiment}");
        let numbers: Vec<u64> =
            records.all("invocation").iter().map(|i| i["invocation"].as_u64().unwrap()).collect();
        let continued = matches!(experiment, "amfea" | "cec") && killed > 0;
        assert_eq!(numbers, if continued { vec![0, 1] } else { vec![0] }, "{experiment}: {:#?}", records.0);
        let generations: Vec<u64> =
            records.all("generation").iter().map(|c| c["generation"].as_u64().unwrap()).collect();
        let all = read_log(run.join("evolve.mcap")).unwrap().generations.len() as u64;
        assert_eq!(
            generations,
            (0..all).collect::<Vec<_>>(),
            "{experiment}: one clock record per generation"
        );
    }
}

#[test]
fn the_provenance_file_says_when_where_and_from_which_build_each_invocation_ran() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "bytes.toml", EVERY_KIND);
    let out = dir.path().join("out");
    assert!(evolve(&pipeline, &out, &["--experiment", "mfea"]).status().unwrap().success());
    let run = out.join("mfea/run-0");
    let log = read_log(run.join("evolve.mcap")).unwrap();
    let records = Records::of(&run);
    // The run first, then the invocation, its generations, its end and the finished log.
    let kinds: Vec<&str> = records.0.iter().map(|r| r["record"].as_str().unwrap()).collect();
    let mut expected = vec!["run", "invocation"];
    expected.extend(vec!["generation"; log.generations.len()]);
    expected.extend(["ended", "finished"]);
    assert_eq!(kinds, expected);
    let run_record = records.one("run");
    assert_eq!(run_record["format"], "mfea-rl/provenance/1");
    assert_eq!(run_record["experiment"], "mfea");
    assert_eq!(run_record["run_index"], 0);
    assert_eq!(run_record["fingerprint"], log.header.to_proto().unwrap().fingerprint);
    let bytes = read(&run.join("evolve.mcap"));
    let finished = records.one("finished");
    assert_eq!(finished["log_bytes"], bytes.len());
    assert_eq!(finished["log_sha256"], sha256(&bytes));

    let invocation = records.one("invocation");
    let date = |record: &serde_json::Value, key: &str| {
        chrono::DateTime::parse_from_rfc3339(record[key].as_str().unwrap()).unwrap()
    };
    assert!(date(invocation, "started") <= date(records.one("ended"), "ended"), "{invocation}");
    assert_eq!(invocation["invocation"], 0);
    assert_eq!(records.one("ended")["invocation"], 0);
    assert_eq!(invocation["shard"], "0/1");
    assert_eq!(invocation["scheduler"], "");
    assert!(!invocation["host"].as_str().unwrap().is_empty());
    assert_eq!(invocation["version"], env!("CARGO_PKG_VERSION"));
    let head = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success());
    if let Some(head) = head {
        assert_eq!(invocation["commit"], String::from_utf8(head.stdout).unwrap().trim());
    }

    // The clock: one record a generation, moving forward, up to the run's wall seconds; and the
    // readers show the same.
    let seconds: Vec<f64> =
        records.all("generation").iter().map(|c| c["seconds"].as_f64().unwrap()).collect();
    assert!(seconds.windows(2).all(|w| w[0] <= w[1]), "{seconds:?}");
    let wall = finished["wall_seconds"].as_f64().unwrap();
    assert!(wall >= *seconds.last().unwrap());
    assert_eq!(log.wall_seconds, Some(wall));
    assert_eq!(log.clock.iter().map(|c| c.seconds).collect::<Vec<_>>(), seconds);
    assert_eq!(log.placements[0]["started"], invocation["started"].as_str().unwrap());
    let inspect = common::mfea_rl(&["inspect", s(&run.join("evolve.mcap"))], "");
    let text = String::from_utf8_lossy(&inspect.stdout);
    assert!(text.contains("invocation 0 ran shard 0/1 on ") && text.contains(", from 20"), "{text}");
}

#[test]
fn a_missing_damaged_or_foreign_provenance_file_loses_the_timing_never_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "bytes.toml", EVERY_KIND);
    let out = dir.path().join("out");
    assert!(
        evolve(&pipeline, &out, &["--experiment", "mfea", "--experiment", "dqn"]).status().unwrap().success()
    );
    let (run, file) = (out.join("mfea/run-0"), out.join("mfea/run-0/evolve.provenance.jsonl"));
    let ours = String::from_utf8(read(&file)).unwrap();
    let other = String::from_utf8(read(&out.join("dqn/run-0/evolve.provenance.jsonl"))).unwrap();
    // A line damaged before the last (a last line cut in two is what a kill leaves: passed over).
    let damaged: String = ours
        .lines()
        .enumerate()
        .map(|(k, l)| if k == 1 { "{oops\n".into() } else { format!("{l}\n") })
        .collect();
    let cases: [(&str, Option<&str>, &str); 3] = [
        ("damaged", Some(&damaged), "line 2: key must be a string"),
        ("another run's", Some(&other), "is another run's (fingerprint"),
        ("missing", None, "No such file"),
    ];
    for (case, content, said) in cases {
        match content {
            Some(bytes) => std::fs::write(&file, bytes).unwrap(),
            None => std::fs::remove_file(&file).unwrap(),
        }
        let log = read_log(run.join("evolve.mcap")).unwrap();
        assert!(log.is_complete() && log.clock.is_empty() && log.wall_seconds.is_none(), "{case}");
        let why = log.timing_missing.clone().unwrap_or_default();
        assert!(why.contains("evolve.provenance.jsonl") && why.contains(said), "{case}: {why}");
        let inspect = common::mfea_rl(&["inspect", s(&run.join("evolve.mcap"))], "");
        assert!(inspect.status.success(), "{case}: {}", stderr(&inspect));
        assert!(String::from_utf8_lossy(&inspect.stdout).contains("timing: not known ("), "{case}");
        let analysis = dir.path().join(format!("analysis-{}", case.replace(' ', "-")));
        let analysed = common::mfea_rl(&["analyse", s(&out), "--out", s(&analysis)], "");
        assert!(analysed.status.success(), "{case}: {}", stderr(&analysed));
    }
    // A log replaced by another of the same run: its provenance file describes other bytes.
    let fingerprint = |text: &str| {
        let run: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
        run["fingerprint"].as_str().unwrap().to_string()
    };
    std::fs::write(&file, other.replace(&fingerprint(&other), &fingerprint(&ours))).unwrap();
    let why = read_log(run.join("evolve.mcap")).unwrap().timing_missing.unwrap();
    assert!(why.contains("describes a log of") && why.contains("bytes, this one has"), "{why}");
    // Cut inside its last line, as a kill while appending leaves it: the rest still counts.
    std::fs::write(&file, &ours[..ours.len() - 5]).unwrap();
    let log = read_log(run.join("evolve.mcap")).unwrap();
    assert!(log.timing_missing.is_none() && log.wall_seconds.is_none(), "{:?}", log.timing_missing);
    assert_eq!(log.clock.len(), log.generations.len());
}

#[test]
fn a_log_written_before_the_provenance_file_still_shows_its_own_timing() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/old-logs/mfea.mcap");
    let log = read_log(&golden).unwrap();
    assert_eq!(log.clock.len(), log.generations.len());
    assert!(log.wall_seconds.is_some() && log.timing_missing.is_none());
    let inspect = common::mfea_rl(&["inspect", s(&golden)], "");
    assert!(!String::from_utf8_lossy(&inspect.stdout).contains("timing: not known"));
}

#[test]
fn digest_lists_every_log_with_its_run_in_the_format_sha256sum_checks() {
    let dir = tempfile::tempdir().unwrap();
    write_pipeline(dir.path(), "bytes.toml", EVERY_KIND);
    let ran = mfea_rl_in(dir.path(), &["evolve", "bytes.toml", "--out", "out", "--quiet"], "2");
    assert!(ran.status.success(), "{}", stderr(&ran));
    let listed = mfea_rl_in(dir.path(), &["digest", "out"], "2");
    assert!(listed.status.success(), "{}", stderr(&listed));
    let text = String::from_utf8(listed.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2 * EXPERIMENTS.len(), "{text}");
    let mut sorted = EXPERIMENTS.to_vec();
    sorted.sort();
    for (pair, experiment) in lines.chunks(2).zip(sorted) {
        let log = PathBuf::from(format!("out/{experiment}/run-0/evolve.mcap"));
        let header = read_log(dir.path().join(&log)).unwrap().header;
        let fingerprint = header.to_proto().unwrap().fingerprint;
        assert_eq!(pair[0], format!("# bytes / {experiment} run 0, fingerprint {fingerprint}"));
        assert_eq!(pair[1], format!("{}  {}", sha256(&read(&dir.path().join(&log))), log.display()));
    }
    // A run folder and a log are taken too.
    let one = mfea_rl_in(dir.path(), &["digest", "out/mfea/run-0", "out/cec/run-0/evolve.mcap"], "1");
    assert_eq!(String::from_utf8(one.stdout).unwrap().lines().count(), 4);

    // sha256sum checks the list, and finds a changed byte.
    std::fs::write(dir.path().join("bytes.sha256"), &text).unwrap();
    let check = |dir: &Path| {
        Command::new("sha256sum").args(["--check", "--strict", "bytes.sha256"]).current_dir(dir).output()
    };
    let Ok(checked) = check(dir.path()) else { return }; // no coreutils here
    assert!(checked.status.success(), "{}", String::from_utf8_lossy(&checked.stdout));
    let log = dir.path().join("out/dqn/run-0/evolve.mcap");
    let mut bytes = read(&log);
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&log, bytes).unwrap();
    let checked = check(dir.path()).unwrap();
    assert!(!checked.status.success());
    assert!(String::from_utf8_lossy(&checked.stdout).contains("out/dqn/run-0/evolve.mcap: FAILED"));
}

/// The published list: `mfea-rl digest out/quickstart` of the quickstart's eight logs. A change
/// that is meant to change logs regenerates it (and says so in its commit):
///
///     MFEA_RL_UPDATE_DIGESTS=1 cargo test --test tests byte_identity
fn quickstart_digests() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/quickstart.sha256")
}

#[test]
fn the_quickstarts_eight_logs_have_the_published_digests_on_one_thread_and_on_two() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/quickstart.toml");
    let mut listed = Vec::new();
    for threads in ["1", "2"] {
        let home = dir.path().join(format!("threads-{threads}"));
        std::fs::create_dir(&home).unwrap();
        let ran = mfea_rl_in(&home, &["evolve", s(&pipeline), "--out", "out/quickstart", "--quiet"], threads);
        assert!(ran.status.success(), "{}", stderr(&ran));
        let digest = mfea_rl_in(&home, &["digest", "out/quickstart"], threads);
        assert!(digest.status.success(), "{}", stderr(&digest));
        listed.push(String::from_utf8(digest.stdout).unwrap());
    }
    assert_eq!(listed[0], listed[1], "the logs depend on the thread count");
    assert_eq!(listed[0].lines().filter(|l| !l.starts_with('#')).count(), 8);
    if std::env::var_os("MFEA_RL_UPDATE_DIGESTS").is_some() {
        std::fs::write(quickstart_digests(), &listed[0]).unwrap();
        return;
    }
    let published = std::fs::read_to_string(quickstart_digests()).unwrap();
    assert_eq!(listed[0], published, "a quickstart log changed (see quickstart_digests)");
}
