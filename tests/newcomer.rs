//! What a newcomer meets: the same flag for the same idea on every subcommand, outputs under the
//! run or the analysis folder, an analysis folder holding one analysis, and messages that say
//! what to do. (The documents' own commands run in `documents.rs`.)

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::{self, s, stderr, write_pipeline};

const SMALL: &str = r#"
name = "small"
seed = 7
[defaults]
population = 8
generations = 2
episodes = 3
max_steps = 40
test_episodes = 5
runs = 2
[[experiment]]
name = "alone"
tasks = ["cartpole:A"]
[[experiment]]
name = "pair"
tasks = ["cartpole:A", "acrobot:A"]
"#;

fn mfea_rl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
}

fn run_in(dir: &Path, args: &[&str]) -> Output {
    mfea_rl().current_dir(dir).args(args).output().unwrap()
}

fn ok(output: Output) -> Output {
    assert!(output.status.success(), "{}", stderr(&output));
    output
}

/// The files in `dir`, by name, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn small_study(dir: &Path) -> (PathBuf, PathBuf) {
    let file = write_pipeline(dir, "small.toml", SMALL);
    let out = dir.join("out");
    ok(run_in(dir, &["pipeline", s(&file), "--out", s(&out), "--quiet"]));
    (file, out)
}

// 3. The same idea, the same flag.

/// The guide's table of flags: (subcommand, [(flag, takes it)]).
fn flag_table() -> Vec<(String, Vec<(String, bool)>)> {
    let guide = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/guide.md")).unwrap();
    let start =
        guide.find("<!-- flags: checked by tests/newcomer.rs -->").expect("the guide's table of flags");
    let mut lines = guide[start..].lines().skip(1).take_while(|l| l.starts_with('|'));
    // The cells between the first and last `|`, empty ones kept.
    let cells = |line: &str| -> Vec<String> {
        let inner = line.trim().trim_start_matches('|').trim_end_matches('|');
        inner.split('|').map(|c| c.trim().trim_matches('`').to_string()).collect()
    };
    let header = cells(lines.next().unwrap());
    lines
        .skip(1)
        .map(|line| {
            let row = cells(line);
            let flags = header[1..]
                .iter()
                .zip(&row[1..])
                .map(|(flag, cell)| (flag.clone(), !cell.is_empty()))
                .collect();
            (row[0].clone(), flags)
        })
        .collect()
}

#[test]
fn every_subcommand_takes_the_shared_flags_the_guide_says_it_takes() {
    let table = flag_table();
    assert!(table.len() >= 10, "{table:?}");
    for (command, flags) in &table {
        let help = ok(mfea_rl().args([command.as_str(), "--help"]).output().unwrap());
        let help = String::from_utf8_lossy(&help.stdout).into_owned();
        for (flag, takes) in flags {
            let has = help.lines().map(str::trim_start).any(|line| {
                let line = line
                    .split_once(", ")
                    .filter(|(short, _)| short.len() == 2)
                    .map_or(line, |(_, long)| long);
                line == flag || line.starts_with(&format!("{flag} "))
            });
            assert_eq!(
                has,
                *takes,
                "`{command}` {} {flag}, the guide says otherwise\n{help}",
                if has { "takes" } else { "lacks" }
            );
        }
    }
}

#[test]
fn pipeline_runs_part_of_a_pipeline_as_evolve_does() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    ok(run_in(
        dir.path(),
        &["pipeline", s(&file), "--out", s(&out), "--experiment", "pair", "--run", "1", "--quiet"],
    ));
    assert_eq!(names(&out), ["analysis", "pair"]);
    assert_eq!(names(&out.join("pair")), ["run-1"]);
    let unknown = run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--experiment", "nope"]);
    assert_eq!(unknown.status.code(), Some(1));
    assert!(
        stderr(&unknown).contains("no experiment `nope` in the pipeline (known: alone, pair)"),
        "{}",
        stderr(&unknown)
    );
}

#[test]
fn lists_take_commas_as_well_as_repeated_values() {
    let tasks = "cartpole:A,pendulum:A(max_torque=2.5)";
    let output = mfea_rl()
        .args([
            "bench",
            "--tasks",
            tasks,
            "--genomes",
            "1",
            "--episodes",
            "1",
            "--max-steps",
            "2",
            "--repeat",
            "1",
        ])
        .args(["--engines", "scalar", "--networks", "4x4"])
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&output.stdout), stderr(&output));
    assert!(output.status.success(), "{text}");
    assert!(text.contains("cartpole:A") && text.contains("pendulum:A(max_torque=2.5)"), "{text}");
}

// 4. Outputs where the user looks.

#[test]
fn an_analysis_folder_holds_exactly_one_analysis() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = small_study(dir.path());
    let analysis = out.join("analysis");
    let listed = |dir: &Path| -> Vec<String> {
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("analysis.json")).unwrap()).unwrap();
        let mut files: Vec<String> =
            manifest["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect();
        files.push("analysis.json".into());
        files.sort();
        files
    };
    assert_eq!(listed(&analysis), names(&analysis));
    assert!(names(&analysis).contains(&"transfer-pair.csv".to_string()));
    // Again, of one experiment only: the other's files go, the folder holds what it says.
    let again = ok(run_in(dir.path(), &["analyse", s(&out.join("alone")), "--out", s(&analysis)]));
    assert_eq!(listed(&analysis), names(&analysis));
    assert!(!names(&analysis).iter().any(|n| n.contains("pair")), "{:?}", names(&analysis));
    let said = stderr(&again);
    let count = names(&analysis).len();
    assert!(said.contains(&format!("analysed 2 runs into {} ({count} files;", s(&analysis))), "{said}");
    // A folder of other files is not ours to fill or tidy.
    let mine = dir.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "mine").unwrap();
    let refused = run_in(dir.path(), &["analyse", s(&out), "--out", s(&mine)]);
    assert_eq!(refused.status.code(), Some(1));
    assert!(
        stderr(&refused).contains("is not an analysis folder: it holds notes.txt, and no analysis.json; choose another --out, or pass --force"),
        "{}",
        stderr(&refused)
    );
    assert_eq!(names(&mine), ["notes.txt"]);
    ok(run_in(dir.path(), &["analyse", s(&out), "--out", s(&mine), "--force", "--quiet"]));
    assert!(
        names(&mine).contains(&"notes.txt".to_string()) && names(&mine).contains(&"tables.md".to_string())
    );
}

#[test]
fn a_single_log_is_analysed_into_its_run_folder_and_drawings_land_beside_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (_, out) = small_study(dir.path());
    let run = out.join("pair/run-0");
    let before = names(dir.path());
    ok(run_in(dir.path(), &["analyse", s(&run.join("evolve.mcap")), "--quiet"]));
    assert!(run.join("analysis/tables.md").exists());
    ok(run_in(dir.path(), &["render", s(&run), "--task", "acrobot:A", "--quiet"]));
    let drawn: Vec<String> = names(&run).into_iter().filter(|n| n.ends_with(".svg")).collect();
    assert_eq!(drawn.len(), 1, "{:?}", names(&run));
    assert!(drawn[0].starts_with("acrobot-A-genome"), "{drawn:?}");
    let lineage = ok(run_in(dir.path(), &["lineage", s(&run.join("evolve.mcap")), "--svg"]));
    // Both tasks' final bests are traced, and both are drawn.
    let drawings: Vec<String> =
        names(&run).into_iter().filter(|n| n.starts_with("lineage-genome") && n.ends_with(".svg")).collect();
    assert_eq!(drawings.len(), 2, "{drawings:?}");
    assert_eq!(stderr(&lineage).matches("drew the ancestry of genome").count(), 2, "{}", stderr(&lineage));
    assert_eq!(names(dir.path()), before, "nothing lands in the current folder");
    // Drawing again is refused, not overwritten; --out chooses the folder.
    let again = run_in(dir.path(), &["render", s(&run), "--task", "acrobot:A"]);
    assert_eq!(again.status.code(), Some(1));
    assert!(stderr(&again).contains("already exists; pass --force to overwrite it"), "{}", stderr(&again));
    let elsewhere = dir.path().join("figures");
    ok(run_in(dir.path(), &["render", s(&run), "--task", "acrobot:A", "--out", s(&elsewhere), "--quiet"]));
    assert_eq!(names(&elsewhere).len(), 1);
}

// 6. Messages that say what to do.

#[test]
fn a_log_of_other_settings_is_refused_naming_the_setting_that_changed_and_force_replaces_it() {
    let dir = tempfile::tempdir().unwrap();
    let (file, out) = small_study(dir.path());
    std::fs::write(&file, SMALL.replace("episodes = 3", "episodes = 4")).unwrap();
    let refused = run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--quiet"]);
    assert_eq!(refused.status.code(), Some(1));
    let said = stderr(&refused);
    assert!(said.contains("made under other settings than this pipeline's small / alone run "), "{said}");
    assert!(said.contains("pass --force to evolve it again"), "{said}");
    assert!(said.contains("settings.episodes: 3 in the log, 4 in the pipeline"), "{said}");
    assert!(!said.contains("fingerprint"), "{said}");
    // Another algorithm: the variant that changed is named, not every field below it.
    std::fs::write(
        &file,
        SMALL.replace("tasks = [\"cartpole:A\"]\n", "tasks = [\"cartpole:A\"]\nalgorithm = \"mfea2\"\n"),
    )
    .unwrap();
    let said = stderr(&run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--quiet"]));
    assert!(
        said.contains(
            "settings.algorithm.Evolution.algorithm: \"Mfea\" in the log, \"Mfea2\" in the pipeline"
        ),
        "{said}"
    );
    assert!(!said.contains("none in the"), "{said}");
    std::fs::write(&file, SMALL.replace("episodes = 3", "episodes = 4")).unwrap();
    let log = out.join("alone/run-0/evolve.mcap");
    let before = std::fs::read(&log).unwrap();
    ok(run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--force", "--quiet"]));
    assert_ne!(std::fs::read(&log).unwrap(), before, "evolved again under the new settings");
    ok(run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--quiet"]));
}

#[test]
fn the_pipelines_closing_line_counts_runs_in_words_and_points_to_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "one.toml", &SMALL.replace("runs = 2", "runs = 1"));
    let out = dir.path().join("out");
    let said =
        stderr(&ok(run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--experiment", "alone"])));
    let last = said.lines().last().unwrap();
    let report = out.join("analysis/report.html");
    // What each stage took, and what the runs were.
    assert!(last.starts_with("pipeline small: 1 run evolved in "), "{last}");
    assert!(last.contains(" s, 1 replayed in ") && last.contains(" s; 1 run analysed into"), "{last}");
    assert!(last.contains(" s in all); open "), "{last}");
    assert!(last.ends_with(&format!("; open {}", s(&report))), "{last}");
    // Nothing left to do: the line says only the analysis.
    let again =
        stderr(&ok(run_in(dir.path(), &["pipeline", s(&file), "--out", s(&out), "--experiment", "alone"])));
    assert!(again.lines().last().unwrap().starts_with("pipeline small: 1 run analysed into"), "{again}");
    // A learner's run is trained, not evolved.
    let learner = "name = \"l\"\nseed = 1\n[defaults]\nsteps = 200\neval_every = 100\nepisodes = 1\ntest_episodes = 2\nruns = 1\n\
                   [[experiment]]\nname = \"dqn\"\ntasks = [\"cartpole:A\"]\nalgorithm = \"dqn\"\n";
    let learner = write_pipeline(dir.path(), "learner.toml", learner);
    let said = stderr(&ok(run_in(dir.path(), &["pipeline", s(&learner), "--out", s(&dir.path().join("l"))])));
    assert!(said.contains("trained dqn run 0 in ") && !said.contains("evolved"), "{said}");
    assert!(said.lines().last().unwrap().starts_with("pipeline l: 1 run trained in "), "{said}");
    // The report shows each experiment's budget in its own family's settings.
    let report = std::fs::read_to_string(dir.path().join("l/analysis/report.html")).unwrap();
    assert!(report.contains("<td>200 steps, evaluated every 100</td>"), "{report}");
    assert!(!report.contains("generations</td>"), "no evolution settings for a learner");
    let evolved = std::fs::read_to_string(out.join("analysis/report.html")).unwrap();
    assert!(evolved.contains("<td>population 8, 2 generations</td>"));
    assert!(evolved.contains("<td>3 episodes of at most 40 steps</td>"));
    assert!(!said.contains("shard"), "{said}");
    let sharded = stderr(&ok(run_in(
        dir.path(),
        &["pipeline", s(&file), "--out", s(&dir.path().join("s")), "--shard", "0/2"],
    )));
    assert!(sharded.contains("pipeline small shard 0/2: 1 run done in"), "{sharded}");
    assert!(sharded.contains("once every shard is done, merge them: mfea-rl pipeline"), "{sharded}");
}

#[test]
fn another_experiments_gymnasium_task_is_not_started_when_one_experiment_is_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{SMALL}[[experiment]]\nname = \"gym\"\ntasks = [\"gymnasium:CartPole-v1\"]\n");
    let file = write_pipeline(dir.path(), "gym.toml", &text);
    let out = dir.path().join("out");
    let no_python = [("MFEA_RL_PYTHON", "/nonexistent/python")];
    let evolved = mfea_rl()
        .args(["evolve", s(&file), "--out", s(&out), "--experiment", "alone", "--quiet"])
        .envs(no_python)
        .output()
        .unwrap();
    ok(evolved);
    let all = mfea_rl()
        .args(["evolve", s(&file), "--out", s(&dir.path().join("all"))])
        .envs(no_python)
        .output()
        .unwrap();
    assert_eq!(all.status.code(), Some(1));
    assert!(stderr(&all).contains("MFEA_RL_PYTHON"), "{}", stderr(&all));
}

#[test]
fn a_dangling_link_where_a_partial_log_goes_is_called_what_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "small.toml", SMALL);
    let out = dir.path().join("out");
    let run = out.join("alone/run-0");
    std::fs::create_dir_all(&run).unwrap();
    std::os::unix::fs::symlink(dir.path().join("gone.mcap"), run.join("evolve.mcap.partial")).unwrap();
    for extra in [&[][..], &["--resume"][..]] {
        let output = common::evolve(&file, &out, extra)
            .args(["--experiment", "alone", "--run", "0"])
            .output()
            .unwrap();
        assert_eq!(output.status.code(), Some(1));
        let said = stderr(&output);
        assert!(said.contains("evolve.mcap.partial` is a symbolic link to `"), "{said}");
        assert!(
            said.contains("gone.mcap`, which does not exist; remove the link, or pass --force"),
            "{said}"
        );
        assert!(!said.contains("interrupted run"), "{said}");
    }
    ok(common::evolve(&file, &out, &["--experiment", "alone", "--run", "0", "--force"]).output().unwrap());
    assert!(!dir.path().join("gone.mcap").exists(), "the link is replaced, nothing is written through it");
}

// 2. What the analyses need.

#[test]
fn the_analysis_requirements_name_every_package_the_shipped_scripts_import() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let requirements = std::fs::read_to_string(root.join("analysis/requirements.txt")).unwrap();
    let listed: Vec<String> = requirements
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split(['=', '<', '>', ' ']).next().unwrap().to_lowercase())
        .collect();
    // Import name -> package name, where they differ.
    let package = |module: &str| match module {
        "mcap_protobuf" => "mcap-protobuf-support".to_string(),
        "stable_baselines3" => "stable-baselines3".to_string(),
        "google" => "protobuf".to_string(),
        other => other.to_string(),
    };
    let standard = [
        "argparse",
        "collections",
        "csv",
        "glob",
        "hashlib",
        "importlib",
        "itertools",
        "json",
        "math",
        "os",
        "pathlib",
        "re",
        "statistics",
        "struct",
        "subprocess",
        "sys",
        "tempfile",
        "time",
    ];
    for entry in std::fs::read_dir(root.join("analysis"))
        .unwrap()
        .chain(std::fs::read_dir(root.join("analysis/bench")).unwrap())
    {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "py") {
            continue;
        }
        for line in std::fs::read_to_string(&path).unwrap().lines() {
            let line = line.trim_start();
            let module = match line.split_whitespace().collect::<Vec<_>>()[..] {
                ["import", m, ..] | ["from", m, "import", ..] => {
                    m.split('.').next().unwrap().trim_end_matches(',')
                }
                _ => continue,
            };
            // The package of this checkout, as the binary is (the file's first line says so).
            if standard.contains(&module) || module == "__future__" || module == "mfea_rl" {
                continue;
            }
            assert!(
                listed.contains(&package(module)),
                "{} imports {module}: not in analysis/requirements.txt",
                path.display()
            );
        }
    }
}

// 5. The words a pipeline file meets.

/// `evolve`'s error for `SMALL` with `line` added to experiment `alone`.
fn refusal_with(dir: &Path, line: &str) -> String {
    let text = SMALL.replace("tasks = [\"cartpole:A\"]\n", &format!("tasks = [\"cartpole:A\"]\n{line}\n"));
    let file = write_pipeline(dir, "words.toml", &text);
    let output = run_in(dir, &["evolve", s(&file), "--out", s(&dir.join("out")), "--quiet"]);
    assert_eq!(output.status.code(), Some(1), "{line}: {}", stderr(&output));
    stderr(&output)
}

#[test]
fn every_name_takes_its_hyphen_and_underscore_spellings() {
    let dir = tempfile::tempdir().unwrap();
    let text = SMALL
        .replace("test_episodes = 5", "Test-Episodes = 5\nselection = \"per-task\"\nactivation = \"ReLU\"")
        .replace(
            "tasks = [\"cartpole:A\", \"acrobot:A\"]",
            "tasks = [\"CartPole:A\", \"acrobot:A\"]\nalgorithm = \"mfea-2\"",
        );
    let file = write_pipeline(dir.path(), "spelled.toml", &text);
    let out = dir.path().join("out");
    ok(run_in(dir.path(), &["evolve", s(&file), "--out", s(&out), "--quiet"]));
    let log = mfea_rl::log::read_log(out.join("pair/run-0/evolve.mcap")).unwrap();
    assert_eq!(log.header.settings.algorithm_name(), "mfea2");
    assert_eq!(log.header.task_names(), ["cartpole:A", "acrobot:A"]);
    assert_eq!(log.header.settings.test_episodes, 5);
    // A learner's options too: `epsilon-greedy` is `epsilon_greedy`.
    let learner = "name = \"l\"\nseed = 1\n[defaults]\nsteps = 200\neval_every = 100\nepisodes = 1\n\
                   [[experiment]]\nname = \"dqn\"\ntasks = [\"cartpole:A\"]\nalgorithm = \"DQN\"\nexploration = \"epsilon-greedy\"\n";
    let file = write_pipeline(dir.path(), "learner.toml", learner);
    ok(run_in(dir.path(), &["evolve", s(&file), "--out", s(&dir.path().join("l")), "--quiet"]));
}

#[test]
fn unknown_keys_and_names_are_answered_with_the_closest_known_ones() {
    let dir = tempfile::tempdir().unwrap();
    let said = refusal_with(dir.path(), "populaton = 30");
    assert!(
        said.contains("unknown key `populaton`; did you mean `population`? (at `populaton = 30`)"),
        "{said}"
    );
    assert!(!said.contains("sbx_eta"), "no list of every key: {said}");
    let said = refusal_with(dir.path(), "algorithm = \"mfea3\"");
    assert!(said.contains("got `mfea3`; did you mean `mfea` or `mfea2`?"), "{said}");
    let said = refusal_with(dir.path(), "selection = \"globl\"");
    assert!(
        said.contains("`selection` must be one of global, per_task, got `globl`; did you mean `global`?"),
        "{said}"
    );
}

#[test]
fn types_are_named_as_the_pipeline_file_writes_them() {
    let dir = tempfile::tempdir().unwrap();
    let said = refusal_with(dir.path(), "population = \"30\"");
    assert!(said.contains("invalid type: a string \"30\", expected a whole number"), "{said}");
    let said = refusal_with(dir.path(), "rmp = \"high\"");
    assert!(said.contains("expected a number") && !said.contains("f64"), "{said}");
    let said = refusal_with(dir.path(), "hidden = 16");
    assert!(said.contains("expected a list ([...])"), "{said}");
}

#[test]
fn an_unknown_task_is_answered_with_every_form_a_task_takes() {
    let dir = tempfile::tempdir().unwrap();
    let text = SMALL.replace("\"cartpole:A\"]\n[[experiment]]", "\"cec2017:CI-HS:1\"]\n[[experiment]]");
    let file = write_pipeline(dir.path(), "task.toml", &text);
    let said = stderr(&run_in(dir.path(), &["evolve", s(&file), "--out", s(&dir.path().join("out"))]));
    assert!(said.contains("unknown environment `cec2017`; did you mean `cec17`?"), "{said}");
    for form in
        ["ENV[:PRESET][(NAME=VALUE, ...)]", "cec17:PROBLEM:TASK", "gymnasium:ID", "mountaincar_continuous"]
    {
        assert!(said.contains(form), "{form}: {said}");
    }
    // A learner on a task of the other kind of actions is told which learner takes it.
    let learner = "name = \"l\"\nseed = 1\n[[experiment]]\nname = \"e\"\ntasks = [\"pendulum:A\"]\nalgorithm = \"dqn\"\n";
    let file = write_pipeline(dir.path(), "learner.toml", learner);
    let said = stderr(&run_in(dir.path(), &["evolve", s(&file), "--out", s(&dir.path().join("l"))]));
    assert!(
        said.contains(
            "`dqn` learns tasks with discrete actions, and pendulum:A has continuous ones: use `ddpg`"
        ),
        "{said}"
    );
}

#[test]
fn a_long_run_in_a_pipe_prints_plain_progress_lines_at_a_bounded_rate() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "small.toml", &SMALL.replace("generations = 2", "generations = 4"));
    let piped = |out: &str, every: &str, quiet: bool| {
        let mut command = mfea_rl();
        command.current_dir(dir.path()).args(["pipeline", s(&file), "--out", out]);
        if quiet {
            command.arg("--quiet");
        }
        stderr(&ok(command.env("MFEA_RL_PROGRESS_SECONDS", every).output().unwrap()))
    };
    // No interval: a line at every generation of every run, naming the run.
    let every = piped("a", "0", false);
    let lines: Vec<&str> = every.lines().filter(|l| l.starts_with("progress: ")).collect();
    assert!(lines.len() >= 4 * 5, "{every}");
    assert!(lines.iter().any(|l| l.contains("(pair run 1): ") && l.contains(" generations, ")), "{every}");
    assert!(lines.iter().all(|l| l.contains("; best: ")), "{every}");
    // An hour between lines: the first line only; quiet: none.
    let hourly = piped("b", "3600", false);
    assert_eq!(hourly.lines().filter(|l| l.starts_with("progress: ")).count(), 1, "{hourly}");
    assert!(!piped("c", "0", true).contains("progress: "));
}
