//! Seeing a study through the real binary: `render` draws one frame per step of a replayed
//! episode on every built-in environment (and the same episode from policies.json and its
//! seed), `lineage` follows a best policy back to the initial population, `inspect` reads a run
//! in progress and speaks JSON, `analyse` tells two folders of the same pipeline apart and
//! writes `report.html`, which opens in headless Chromium without errors.

use crate::common;

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use arrow_array::cast::{AsArray, as_dictionary_array};
use arrow_array::types::{Int32Type, UInt32Type, UInt64Type};
use common::{mfea_rl, outside_python, stderr, write_pipeline};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

const EVERY_ENV: &str = r#"
name = "see-it"
seed = 3
[defaults]
population = 12
generations = 3
episodes = 2
max_steps = 80
test_episodes = 2
runs = 1
[[experiment]]
name = "classic"
tasks = ["cartpole:A", "acrobot:A", "pendulum:A", "mountaincar:A", "mountaincar_continuous:A"]
"#;

const TASKS: [&str; 5] =
    ["cartpole:A", "acrobot:A", "pendulum:A", "mountaincar:A", "mountaincar_continuous:A"];

fn ok(args: &[&str]) -> String {
    let output = mfea_rl(args, "");
    assert!(output.status.success(), "mfea-rl {args:?}: {}", stderr(&output));
    String::from_utf8(output.stdout).unwrap()
}

/// The pipeline evolved, replayed and analysed into `dir/out`; the run folder.
fn study(dir: &Path, text: &str, out: &str) -> PathBuf {
    let pipeline = write_pipeline(dir, "p.toml", text);
    let out = dir.join(out);
    ok(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    out
}

/// (task, genome, episode) -> (length, reset seed), from episodes.parquet.
fn episodes(run: &Path) -> BTreeMap<(String, u64, u32), (u32, u64)> {
    let file = std::fs::File::open(run.join("episodes.parquet")).unwrap();
    let mut rows = BTreeMap::new();
    for batch in ParquetRecordBatchReaderBuilder::try_new(file).unwrap().build().unwrap() {
        let batch = batch.unwrap();
        let task = as_dictionary_array::<Int32Type>(batch.column_by_name("task").unwrap());
        let names = task.values().as_string::<i32>();
        let column = |name| batch.column_by_name(name).unwrap().clone();
        let (genome, episode, length, seed) =
            (column("genome_id"), column("episode"), column("length"), column("episode_seed"));
        for i in 0..batch.num_rows() {
            rows.insert(
                (
                    names.value(task.keys().value(i) as usize).to_string(),
                    genome.as_primitive::<UInt64Type>().value(i),
                    episode.as_primitive::<UInt32Type>().value(i),
                ),
                (length.as_primitive::<UInt32Type>().value(i), seed.as_primitive::<UInt64Type>().value(i)),
            );
        }
    }
    rows
}

/// Every `values` list of an animated SVG, split into its entries.
fn value_lists(svg: &str) -> Vec<usize> {
    svg.split(r#"values=""#).skip(1).map(|rest| rest[..rest.find('"').unwrap()].split(';').count()).collect()
}

#[test]
fn render_draws_one_frame_per_step_of_a_replayed_episode_on_every_environment() {
    let dir = tempfile::tempdir().unwrap();
    let run = study(dir.path(), EVERY_ENV, "out").join("classic/run-0");
    let episodes = episodes(&run);
    for task in TASKS {
        for episode in [0u32, 1] {
            let ((_, genome, _), (length, seed)) =
                episodes.iter().find(|((t, _, e), _)| t == task && *e == episode).unwrap();
            let folder = dir.path().join(format!("{}-{episode}", task.replace(':', "-")));
            ok(&[
                "render",
                run.to_str().unwrap(),
                "--task",
                task,
                "--episode",
                &episode.to_string(),
                "--out",
                folder.to_str().unwrap(),
            ]);
            let svg_path =
                folder.join(format!("{}-genome{genome}-episode{episode}.svg", task.replace(':', "-")));
            let svg = std::fs::read_to_string(&svg_path).unwrap();
            assert!(svg.contains(&format!(r#"data-frames="{length}""#)), "{task} episode {episode}");
            let lists = value_lists(&svg);
            assert!(lists.len() >= 2, "{task}: a moving part and the caption");
            assert!(lists.iter().all(|&n| n == *length as usize), "{task}: {lists:?} against {length} steps");
            assert!(svg.contains(&format!("step {length}/{length}")), "{task}");

            // The same episode from the exported network and its reset seed.
            let again = dir.path().join("again");
            ok(&[
                "render",
                run.join("policies.json").to_str().unwrap(),
                "--task",
                task,
                "--genome",
                &genome.to_string(),
                "--seed",
                &seed.to_string(),
                "--out",
                again.to_str().unwrap(),
                "--force",
            ]);
            let again = again.join(format!("{}-genome{genome}-seed{seed}.svg", task.replace(':', "-")));
            assert_eq!(std::fs::read_to_string(&again).unwrap(), svg, "{task} episode {episode}");
        }
    }
    // An existing file is kept; bad choices are named.
    let folder = dir.path().join("cartpole-A-0");
    let refused = mfea_rl(&["render", run.to_str().unwrap(), "--out", folder.to_str().unwrap()], "");
    assert!(stderr(&refused).contains("already exists; pass --force"), "{}", stderr(&refused));
    let unknown = mfea_rl(&["render", run.to_str().unwrap(), "--task", "cartpole:D"], "");
    assert!(
        stderr(&unknown).contains("no episode 0 of cartpole:D") && stderr(&unknown).contains("acrobot:A")
    );
    let seedless = mfea_rl(&["render", run.join("policies.json").to_str().unwrap()], "");
    assert!(stderr(&seedless).contains("--seed is needed"), "{}", stderr(&seedless));
}

#[test]
fn lineage_follows_each_best_policy_back_to_the_initial_population() {
    let dir = tempfile::tempdir().unwrap();
    let run = study(dir.path(), EVERY_ENV, "out").join("classic/run-0");
    let log = run.join("evolve.mcap");
    let json: serde_json::Value =
        serde_json::from_str(&ok(&["lineage", log.to_str().unwrap(), "--format", "json"])).unwrap();
    assert_eq!(json["format"], "mfea-rl/lineage/1");
    let traced = json["genomes"].as_array().unwrap();
    assert_eq!(traced.len(), TASKS.len(), "each task's final best");
    let inspected: serde_json::Value =
        serde_json::from_str(&ok(&["inspect", log.to_str().unwrap(), "--format", "json"])).unwrap();
    let last = inspected["generations"].as_array().unwrap().last().unwrap().clone();
    for (k, ancestry) in traced.iter().enumerate() {
        assert_eq!(ancestry["genome_id"], last["best"][k]["genome_id"], "the best inspect names");
        let ancestors = ancestry["ancestors"].as_array().unwrap();
        assert_eq!(ancestors[0]["depth"], 0);
        assert_eq!(ancestors[0]["task"], TASKS[k]);
        let ids: HashSet<u64> = ancestors.iter().map(|a| a["genome_id"].as_u64().unwrap()).collect();
        let task_of: BTreeMap<u64, &str> = ancestors
            .iter()
            .map(|a| (a["genome_id"].as_u64().unwrap(), a["task"].as_str().unwrap()))
            .collect();
        for a in ancestors {
            for parent in a["parents"].as_array().unwrap() {
                assert!(ids.contains(&parent.as_u64().unwrap()), "every parent is listed");
            }
            if a["operator"] == "initial" {
                assert_eq!(a["generation"], 0);
            }
        }
        // Every chain ends in the initial population.
        assert!(
            ancestors
                .iter()
                .all(|a| a["operator"] != "initial" || a["parents"].as_array().unwrap().is_empty())
        );
        assert!(ancestors.iter().any(|a| a["operator"] == "initial"));
        for mating in ancestry["cross_task_matings"].as_array().unwrap() {
            let child_task = mating["child_task"].as_str().unwrap();
            let parent_tasks: Vec<&str> = mating["parents"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| task_of[&p[0].as_u64().unwrap()])
                .collect();
            assert!(parent_tasks.iter().any(|t| *t != child_task), "{mating}");
        }
    }
    // Text for people, an SVG for the report; a file in the way is kept.
    let genome = traced[0]["genome_id"].as_u64().unwrap().to_string();
    let drawings = dir.path().join("drawings");
    let svg = drawings.join(format!("lineage-genome{genome}.svg"));
    let text = ok(&[
        "lineage",
        log.to_str().unwrap(),
        "--genome",
        &genome,
        "--svg",
        "--out",
        drawings.to_str().unwrap(),
    ]);
    assert!(text.contains(&format!("genome {genome} (cartpole:A, generation")), "{text}");
    assert!(text.contains("cross-task matings (oldest first):"), "{text}");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("ancestry of genome"));
    let kept = mfea_rl(
        &[
            "lineage",
            log.to_str().unwrap(),
            "--genome",
            &genome,
            "--svg",
            "--out",
            drawings.to_str().unwrap(),
        ],
        "",
    );
    assert!(stderr(&kept).contains("already exists; pass --force"), "{}", stderr(&kept));
    // Refused before the work: nothing of the report is printed.
    assert!(kept.stdout.is_empty(), "{}", String::from_utf8_lossy(&kept.stdout));
    // The caption counts ancestors without the genome itself: with room for the genome's own
    // generation only, none of its ancestors is drawn and all of them are left out.
    let deepest = traced.iter().max_by_key(|t| t["ancestors"].as_array().map_or(0, Vec::len)).unwrap();
    let ancestors = deepest["ancestors"].as_array().unwrap().len();
    assert!(ancestors > 1, "{deepest}");
    let id = deepest["genome_id"].as_u64().unwrap().to_string();
    let small = dir.path().join("small");
    ok(&[
        "lineage",
        log.to_str().unwrap(),
        "--genome",
        &id,
        "--svg",
        "--out",
        small.to_str().unwrap(),
        "--max-nodes",
        "1",
    ]);
    let small = small.join(format!("lineage-genome{id}.svg"));
    let caption = std::fs::read_to_string(&small).unwrap();
    let drawn = format!("{n} ancestors, the newest 0 drawn ({n} older left out)", n = ancestors - 1);
    assert!(caption.contains(&drawn), "{drawn}\n{caption}");
    let unknown = mfea_rl(&["lineage", log.to_str().unwrap(), "--genome", "999999"], "");
    assert!(stderr(&unknown).contains("has no genome 999999"), "{}", stderr(&unknown));
}

#[test]
fn inspect_reads_the_complete_generations_of_a_run_in_progress() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(
        dir.path(),
        "p.toml",
        &EVERY_ENV.replace("generations = 3", "generations = 6").replace("runs = 1", "runs = 1\n"),
    );
    let out = dir.path().join("out");
    ok(&["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let log = out.join("classic/run-0/evolve.mcap");
    let whole: serde_json::Value =
        serde_json::from_str(&ok(&["inspect", log.to_str().unwrap(), "--format", "json"])).unwrap();
    assert_eq!(whole["complete"], true);
    assert_eq!(whole["generations"].as_array().unwrap().len(), 7);

    // What a killed run leaves: its partial log cut in the middle of a later generation.
    let bytes = std::fs::read(&log).unwrap();
    let partial = dir.path().join("cut/evolve.mcap.partial");
    std::fs::create_dir_all(partial.parent().unwrap()).unwrap();
    std::fs::write(&partial, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let cut: serde_json::Value = serde_json::from_str(&ok(&[
        "inspect",
        partial.with_extension("").to_str().unwrap(),
        "--format",
        "json",
    ]))
    .unwrap();
    assert_eq!(cut["complete"], false);
    assert!(cut["cut"].as_str().unwrap().contains("generations 0 to"), "{}", cut["cut"]);
    let generations = cut["generations"].as_array().unwrap();
    assert!(!generations.is_empty() && generations.len() < 7, "{}", generations.len());
    for (g, partial_g) in generations.iter().enumerate() {
        assert_eq!(partial_g, &whole["generations"][g], "generation {g} as in the whole log");
    }
    let text = ok(&["inspect", partial.to_str().unwrap()]);
    // Nobody writes it (no lock): a cut log, not a running one.
    assert!(text.contains("cut off (") && text.contains("complete are shown"), "{text}");
    assert!(text.contains("best genome per task after generation"), "{text}");

    // --follow on a finished run prints every generation, then the summary, and ends.
    let followed =
        ok(&["inspect", log.to_str().unwrap(), "--follow", "--format", "json", "--interval", "0.05"]);
    let lines: Vec<&str> = followed.lines().collect();
    assert_eq!(lines.len(), 8, "{followed}");
    let summary: serde_json::Value = serde_json::from_str(lines[7]).unwrap();
    assert_eq!(summary, whole);
    let bad = mfea_rl(&["inspect", log.to_str().unwrap(), "--follow", "--interval", "0"], "");
    assert!(stderr(&bad).contains("expected seconds in (0, 3600], got `0`"), "{}", stderr(&bad));
}

#[test]
fn inspect_follow_watches_a_run_as_it_grows() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(
        dir.path(),
        "p.toml",
        &EVERY_ENV
            .replace("generations = 3", "generations = 40")
            .replace("population = 12", "population = 40"),
    );
    let out = dir.path().join("out");
    let mut evolve = common::evolve(&pipeline, &out, &[]).spawn().unwrap();
    let log = out.join("classic/run-0/evolve.mcap");
    let mut follow = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["inspect", log.to_str().unwrap(), "--follow", "--format", "json", "--interval", "0.05"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut stdout = follow.stdout.take().unwrap();
    let reading = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut text).unwrap();
        text
    });
    // A run that never finished would keep --follow waiting: bound the wait, fail loudly.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    while follow.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            follow.kill().unwrap();
            panic!("inspect --follow did not end after the run finished");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(evolve.wait().unwrap().success());
    assert!(follow.wait().unwrap().success());
    let followed = reading.join().unwrap();
    let lines: Vec<serde_json::Value> = followed.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 42, "41 generations and the summary");
    for (g, line) in lines[..41].iter().enumerate() {
        assert_eq!(line["generation"], g as u64);
    }
    assert_eq!(lines[41]["complete"], true);
}

const TWO_ALGORITHMS: &str = r#"
name = "versions"
seed = 5
[defaults]
population = 12
generations = 3
episodes = 2
max_steps = 60
test_episodes = 2
runs = 2
[[experiment]]
name = "pair"
tasks = ["cartpole:A", "acrobot:A"]
"#;

#[test]
fn analyse_labels_two_folders_of_the_same_pipeline_by_folder() {
    let dir = tempfile::tempdir().unwrap();
    let first = study(dir.path(), TWO_ALGORITHMS, "seed5");
    let second = study(dir.path(), &TWO_ALGORITHMS.replace("seed = 5", "seed = 6"), "seed6");
    let out = dir.path().join("both");
    let output = mfea_rl(
        &["analyse", first.to_str().unwrap(), second.to_str().unwrap(), "--out", out.to_str().unwrap()],
        "",
    );
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(!stderr(&output).contains("already read"), "{}", stderr(&output));
    let returns = std::fs::read_to_string(out.join("test-returns.csv")).unwrap();
    assert!(
        returns.contains("pair@seed5,cartpole:A") && returns.contains("pair@seed6,cartpole:A"),
        "{returns}"
    );
    let compared = std::fs::read_to_string(out.join("algorithms.csv")).unwrap();
    assert!(compared.contains("pair@seed5") && compared.contains("pair@seed6"), "{compared}");
    assert!(out.join("convergence-pair@seed6.svg").exists());

    // Shards of one study (no run in both) still merge into one experiment.
    let shards = dir.path().join("shards");
    let pipeline = write_pipeline(dir.path(), "p.toml", TWO_ALGORITHMS);
    for shard in ["0/2", "1/2"] {
        ok(&[
            "pipeline",
            pipeline.to_str().unwrap(),
            "--out",
            shards.join(shard.replace('/', "-")).to_str().unwrap(),
            "--shard",
            shard,
            "--quiet",
        ]);
    }
    let merged = dir.path().join("merged");
    ok(&[
        "analyse",
        shards.join("0-2").to_str().unwrap(),
        shards.join("1-2").to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    let returns = std::fs::read_to_string(merged.join("test-returns.csv")).unwrap();
    assert!(returns.contains("pair,cartpole:A,2,2,"), "{returns}");
}

#[test]
fn the_quickstart_report_opens_in_a_browser_without_errors() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = dir.path().join("quickstart");
    ok(&[
        "pipeline",
        root.join("pipelines/quickstart.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let report = out.join("analysis/report.html");
    let html = std::fs::read_to_string(&report).unwrap();
    let namespaces = html.matches("http://www.w3.org/2000/svg").count();
    assert_eq!(html.matches("http").count(), namespaces, "no address but the SVG namespace");

    let chromium = std::env::var("MFEA_RL_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    assert!(
        Path::new(&chromium).exists(),
        "{chromium} is missing: install Debian's chromium (apt-get install chromium), as .ci/run does"
    );
    let screenshot = root.join("target/report-screenshot.png");
    let output = std::process::Command::new(outside_python())
        .arg(root.join("tests/python/check_report.py"))
        .args([&report, &screenshot])
        .env("MFEA_RL_CHROMIUM", &chromium)
        .output()
        .unwrap();
    assert!(output.status.success(), "check_report.py: {}", String::from_utf8_lossy(&output.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(seen["errors"], serde_json::json!([]), "console errors");
    assert_eq!(seen["outside_requests"], serde_json::json!([]));
    let figures = seen["figures"].as_array().unwrap();
    for figure in figures {
        assert!(
            figure["width"].as_f64().unwrap() > 50.0 && figure["height"].as_f64().unwrap() > 50.0,
            "{figure}"
        );
    }
    // Quickstart: 1 + 4 + 3 + 3 tasks, each final best with its lineage and one animated episode.
    let animations = figures.iter().filter(|f| !f["frames"].is_null()).count();
    assert_eq!(animations, 11);
    let lineages =
        figures.iter().filter(|f| f["caption"].as_str().unwrap().starts_with("lineage of genome")).count();
    assert_eq!(lineages, 11);
    for kind in ["convergence-", "transfer-", "algorithms-", "rmp-"] {
        assert!(figures.iter().any(|f| f["caption"].as_str().unwrap().starts_with(kind)), "{kind} figures");
    }
    assert_eq!(seen["clock_runs"], true, "the animations play");
    let contents: Vec<&str> =
        seen["contents"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    for heading in ["Study", "Test returns", "Algorithms compared", "Experiment three-envs", "Problems"] {
        assert!(contents.contains(&heading), "{heading} in {contents:?}");
    }
    assert!(std::fs::metadata(&screenshot).unwrap().len() > 10_000);
    // Nothing cut off on a 1,300-pixel-wide window: wide tables scroll within the page.
    let tables = seen["tables"].as_array().unwrap();
    assert!(!tables.is_empty());
    assert!(
        tables.iter().any(|t| t["table_width"].as_f64() > t["box_width"].as_f64()),
        "a table wider than the page"
    );
    for table in tables {
        let f = |k: &str| table[k].as_f64().unwrap();
        assert!(f("box_right") <= f("window") && f("caption_right") <= f("window"), "{table}");
        assert!(table["scrolls"] == true && f("box_height") <= f("screen"), "{table}");
    }
}

#[test]
fn evolve_shows_a_progress_bar_with_eta_and_best_on_a_terminal_and_nothing_in_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", EVERY_ENV);
    let evolve = |out: &str| {
        format!(
            "{} evolve {} --out {}",
            env!("CARGO_BIN_EXE_mfea-rl"),
            pipeline.display(),
            dir.path().join(out).display()
        )
    };
    // `script` runs the command on a pseudo-terminal, as a user's shell would.
    let typescript = dir.path().join("typescript");
    let on_terminal = std::process::Command::new("script")
        .args(["-qec", &evolve("tty"), typescript.to_str().unwrap()])
        .stdin(std::process::Stdio::null())
        .output()
        .expect("util-linux `script` runs");
    assert!(on_terminal.status.success(), "{}", stderr(&on_terminal));
    let screen = String::from_utf8_lossy(&std::fs::read(&typescript).unwrap()).into_owned();
    assert!(screen.contains("generations,") && screen.contains("ETA"), "{screen}");
    assert!(screen.contains("best: cartpole:A "), "{screen}");

    let piped = mfea_rl(
        &["evolve", pipeline.to_str().unwrap(), "--out", dir.path().join("pipe").to_str().unwrap()],
        "",
    );
    assert!(piped.status.success());
    assert!(!stderr(&piped).contains("ETA"), "{}", stderr(&piped));
    assert!(
        stderr(&piped).contains("classic run 0: evolved in 3 generations"),
        "the summary stays: {}",
        stderr(&piped)
    );
}

#[test]
fn a_logs_summary_keeps_every_genome_and_evaluation_without_genes_or_episodes() {
    use mfea_rl::log::{read_log, read_log_summary};
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", EVERY_ENV);
    let out = dir.path().join("out");
    ok(&["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let path = out.join("classic/run-0/evolve.mcap");
    let (whole, summary) = (read_log(&path).unwrap(), read_log_summary(&path).unwrap());
    assert_eq!(summary.genomes.len(), whole.genomes.len());
    for (s, w) in summary.genomes.iter().zip(&whole.genomes) {
        assert!(s.genes.is_empty() && !w.genes.is_empty());
        assert_eq!(
            (s.id, s.generation, s.operator, &s.parents, s.skill_factor),
            (w.id, w.generation, w.operator, &w.parents, w.skill_factor)
        );
    }
    assert_eq!(summary.evaluations.len(), whole.evaluations.len());
    for ((sg, s), (wg, w)) in summary.evaluations.iter().zip(&whole.evaluations) {
        assert!(s.episodes.is_empty() && !w.episodes.is_empty());
        assert_eq!(
            (sg, s.genome_id, s.task, s.mean.to_bits(), s.env_steps),
            (wg, w.genome_id, w.task, w.mean.to_bits(), w.env_steps)
        );
    }
    for (s, w) in summary.generations.iter().zip(&whole.generations) {
        assert!(s.survivors.is_empty() && !w.survivors.is_empty());
        assert_eq!(
            (s.generation, &s.best, s.evaluations, s.env_steps),
            (w.generation, &w.best, w.evaluations, w.env_steps)
        );
    }
}
