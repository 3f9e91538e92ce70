//! `mfea-rl analyse` and `mfea-rl pipeline`: tables, transfer matrices and convergence checked
//! against hand-made logs with known numbers; damaged and missing inputs reported, not fatal;
//! a sharded pipeline merges to the same results as an unsharded one.

use crate::common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{CsvTable, TINY, run_python, stderr, write_pipeline};
use mfea_rl::analyse::{AnalyseOptions, analyse};
use mfea_rl::config::{Experiment, ExperimentSettings};
use mfea_rl::engine::{
    Best, Event, FinishedEvent, GenerationEvent, GenomeEvent, Individual, Observer, Operator, Population,
    RmpMatrices, TransferCounts,
};
use mfea_rl::env::TaskSpec;
use mfea_rl::env::{EpisodeResult, NonFinite};
use mfea_rl::eval::Evaluation;
use mfea_rl::fsutil::{AtomicFile, Overwrite};
use mfea_rl::log::{Recorder, RecorderOptions, RunHeader, read_log};
use mfea_rl::mfea::{Algorithm, Observations};
use mfea_rl::replay::{PolicyTest, SelectedPolicy, TableOptions, write_episodes};

fn experiment(name: &str, tasks: &[&str], runs: u32) -> Experiment {
    let settings = ExperimentSettings { runs, ..ExperimentSettings::default() };
    Experiment {
        name: name.into(),
        tasks: tasks.iter().map(|t| TaskSpec::parse(t).unwrap()).collect(),
        settings,
    }
}

/// Writes a log whose generation g has best fitness `bests[g][k]` for task k (held by genome k),
/// whose final transfer counts are `transfer`, with `rmp[g]` after generation g (if any), and an
/// episodes.parquet with `returns[k]`.
fn hand_made_run(
    root: &Path,
    e: &Experiment,
    run: u32,
    (bests, rmp): (&[Vec<f64>], &[RmpMatrices]),
    transfer: TransferCounts,
    returns: &[Vec<f64>],
) {
    let dir = root.join(&e.name).join(format!("run-{run}"));
    std::fs::create_dir_all(&dir).unwrap();
    let header = RunHeader::new("hand-made", 1, e, run);
    let dimension = e.layout().unwrap().dimension;
    let k = e.tasks.len();
    let mut recorder =
        Recorder::create(dir.join("evolve.mcap"), &header, "# hand-made\n", &RecorderOptions::default())
            .unwrap();
    let genes = vec![0.5; dimension];
    for (task, &fitness) in bests[0].iter().enumerate() {
        recorder
            .observe(Event::Genome(&GenomeEvent {
                id: task as u64,
                generation: 0,
                operator: Operator::Initial,
                parents: vec![],
                skill_factor: task,
                genes: &genes,
                weights: &[],
            }))
            .unwrap();
        let episode =
            EpisodeResult { index: 0, seed: 0, ret: fitness, length: 1, terminated: true, non_finite: None };
        recorder
            .observe(Event::Evaluation {
                generation: 0,
                evaluation: &Evaluation {
                    genome_id: task as u64,
                    task,
                    episodes: vec![episode],
                    mean: fitness,
                    env_steps: 1,
                },
            })
            .unwrap();
    }
    for (g, best) in bests.iter().enumerate() {
        let population: Vec<Individual> = (0..k)
            .map(|task| {
                let mut fitness = vec![None; k];
                fitness[task] = Some(best[task]);
                let mut ranks = vec![None; k];
                ranks[task] = Some(1);
                Individual {
                    id: task as u64,
                    genes: genes.clone(),
                    fitness,
                    skill_factor: task,
                    ranks,
                    scalar_fitness: 1.0,
                }
            })
            .collect();
        let counts = if g + 1 == bests.len() { transfer.clone() } else { TransferCounts::new(k) };
        let best: Vec<Best> = best
            .iter()
            .enumerate()
            .map(|(task, &fitness)| Best { fitness, genome_id: task as u64 })
            .collect();
        if let Some(matrices) = rmp.get(g) {
            recorder.observe(Event::Rmp { generation: g as u32, rmp: matrices }).unwrap();
        }
        recorder
            .observe(Event::Generation(&GenerationEvent {
                generation: g as u32,
                best,
                evaluations: 100 * (g as u64 + 1),
                env_steps: 3_000 * (g as u64 + 1),
                population: Some(Population { members: &population, transfer: &counts }),
            }))
            .unwrap();
    }
    let last: Vec<Best> = bests
        .last()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(t, &fitness)| Best { fitness, genome_id: t as u64 })
        .collect();
    recorder
        .observe(Event::Finished(&FinishedEvent {
            generations: bests.len() as u32 - 1,
            evaluations: 0,
            env_steps: 0,
            best: last,
            diverged: None,
        }))
        .unwrap();
    recorder.finish().unwrap();

    let log = read_log(dir.join("evolve.mcap")).unwrap();
    let tests: Vec<PolicyTest> = returns
        .iter()
        .enumerate()
        .map(|(task, rets)| PolicyTest {
            policy: SelectedPolicy {
                task,
                genome_id: task as u64,
                generation: 0,
                network: e.layout().unwrap().decode(&genes, task),
                normaliser: None,
                training_fitness: 0.0,
            },
            episodes: rets
                .iter()
                .enumerate()
                // A NaN stands for an episode a non-finite reward of the environment ended.
                .map(|(i, &ret)| EpisodeResult {
                    index: i as u32,
                    seed: i as u64,
                    ret,
                    length: 1,
                    terminated: true,
                    non_finite: ret.is_nan().then_some(NonFinite { step: 1, observation: None, value: ret }),
                })
                .collect(),
        })
        .collect();
    let file = AtomicFile::create(dir.join("episodes.parquet"), Overwrite::Refuse).unwrap();
    write_episodes(file, &log, &tests, &TableOptions::default()).unwrap().commit().unwrap();
}

fn counts(k: usize, attempts: &[u64], effective: &[u64]) -> TransferCounts {
    TransferCounts { tasks: k, attempts: attempts.to_vec(), effective: effective.to_vec() }
}

#[test]
fn analysis_of_hand_made_logs_gives_the_hand_computed_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("out");
    let alone = experiment("alone", &["cartpole:A"], 2);
    let family = experiment("family", &["cartpole:A", "cartpole:B"], 2);
    let mixed = experiment("mixed", &["cartpole:A", "acrobot:A"], 3);
    for run in 0..2 {
        hand_made_run(
            &root,
            &alone,
            run,
            (&[vec![100.0], vec![200.0]], &[]),
            TransferCounts::new(1),
            &[vec![300.0, 300.0]],
        );
        hand_made_run(
            &root,
            &family,
            run,
            (&[vec![50.0, 60.0], vec![150.0, 160.0]], &[]),
            TransferCounts::new(2),
            &[vec![100.0, 200.0], vec![10.0, 20.0]],
        );
    }
    // Transfer: run 0 attempts [[2, 4], [5, 1]], effective [[1, 1], [0, 1]];
    //           run 1 attempts [[0, 2], [1, 3]], effective [[0, 2], [1, 0]].
    // Summed: attempts [[2, 6], [6, 4]], effective [[1, 3], [1, 1]] -> 50 %, 50 %, 16.67 %, 25 %.
    hand_made_run(
        &root,
        &mixed,
        0,
        (&[vec![10.0, -200.0], vec![20.0, -150.0]], &[]),
        counts(2, &[2, 4, 5, 1], &[1, 1, 0, 1]),
        &[vec![1.0, 3.0], vec![-100.0]],
    );
    hand_made_run(
        &root,
        &mixed,
        1,
        (&[vec![30.0, -100.0], vec![40.0, -100.0]], &[]),
        counts(2, &[0, 2, 1, 3], &[0, 2, 1, 0]),
        &[vec![5.0, 7.0], vec![-50.0]],
    );

    let out = root.join("analysis");
    let analysis = analyse(std::slice::from_ref(&root), &out, &AnalyseOptions::default()).unwrap();
    assert_eq!(analysis.runs, 6);

    let transfer = CsvTable::read(&out.join("transfer-mixed.csv"));
    let all: Vec<usize> = (0..transfer.rows.len()).filter(|&r| transfer.get(r, "scope") == "all").collect();
    let cells: Vec<(&str, &str, f64)> = all
        .iter()
        .map(|&r| {
            (
                transfer.get(r, "attempts"),
                transfer.get(r, "effective"),
                transfer.number(r, "effective_percent"),
            )
        })
        .collect();
    assert_eq!(cells, [("2", "1", 50.0), ("6", "3", 50.0), ("6", "1", 100.0 / 6.0), ("4", "1", 25.0)]);
    assert_eq!(
        (transfer.get(all[1], "donor"), transfer.get(all[1], "receiver")),
        ("cartpole:A", "acrobot:A"),
        "row = donor, column = receiver"
    );
    let run1 = transfer.find(&[("scope", "run-1")]);
    assert_eq!(transfer.get(run1, "effective_percent"), "", "no attempts: no percentage");
    assert!(std::fs::read_to_string(out.join("transfer-mixed.svg")).unwrap().contains(">16.7<"));

    // Convergence: cartpole:A at generation 1 is 20 and 40 over the two runs.
    let convergence = CsvTable::read(&out.join("convergence-mixed.csv"));
    let row = convergence.find(&[("generation", "1"), ("task", "cartpole:A")]);
    assert_eq!(
        convergence.header,
        ["generation", "evaluations", "task", "best_fitness_mean", "best_fitness_std", "runs", "env_steps"]
    );
    assert_eq!(convergence.rows[row][1..], ["200", "cartpole:A", "30", "10", "2", "6000"]);

    // Test returns pooled over runs: cartpole:A in mixed = {1, 3, 5, 7}: mean 4, std sqrt(5).
    // The per-run means are 2 and 6: their std is 2. Machines read one number per cell.
    let returns = CsvTable::read(&out.join("test-returns.csv"));
    let row = returns.find(&[("experiment", "mixed"), ("task", "cartpole:A")]);
    assert_eq!(returns.rows[row][2..6], ["2", "2", "0", "4"], "K, runs, diverged runs, test episodes");
    assert_eq!(returns.number(row, "test_return_mean"), 4.0);
    assert!((returns.number(row, "test_return_std") - 5f64.sqrt()).abs() < 1e-12);
    assert_eq!(returns.number(row, "test_return_std_of_run_means"), 2.0);
    assert_eq!(
        (returns.number(row, "final_training_best_mean"), returns.number(row, "final_training_best_std")),
        (30.0, 10.0)
    );
    // People read them formatted.
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(
        tables.contains("| mixed | cartpole:A | 2 | 2 | 4 | 4.00 ± 2.24 | 2.00 | 30.00 ± 10.00 |"),
        "{tables}"
    );
    // Table II: cartpole:A alone (300 ± 0) against family (100, 200, 100, 200: 150 ± 50, both
    // runs' means 150, so no spread between runs).
    let table2 = std::fs::read_to_string(out.join("table2.csv")).unwrap();
    assert!(table2.contains("cartpole:A,alone,mfea,300,0,0,2,0,150,50,0,2,0,family,mfea"), "{table2}");
    // Table III: only the experiment spanning two environments.
    assert!(out.join("table3-mixed.tex").exists() && !out.join("table3-family.csv").exists());
    assert!(std::fs::read_to_string(out.join("table2.tex")).unwrap().contains("300.00 $\\pm$ 0.00"));
    // What is missing is said.
    assert!(tables.contains("experiment mixed: run 2 of the 3 is missing"), "{tables}");
    // Lineage and ancestry exist for every run.
    assert!(out.join("lineage.parquet").exists());
    assert_eq!(CsvTable::read(&out.join("ancestry.csv")).rows.len(), 2 + 2 * 4 + 2 * 4);
}

#[test]
fn a_run_whose_test_episodes_met_a_non_finite_value_is_counted_apart_never_averaged() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("out");
    let alone = experiment("alone", &["cartpole:A"], 2);
    let bests: &[Vec<f64>] = &[vec![100.0], vec![200.0]];
    hand_made_run(&root, &alone, 0, (bests, &[]), TransferCounts::new(1), &[vec![300.0, 100.0]]);
    hand_made_run(&root, &alone, 1, (bests, &[]), TransferCounts::new(1), &[vec![f64::NAN, 500.0]]);
    // The cut episode's return is null in the table: no number, not a NaN.
    let file = std::fs::File::open(root.join("alone/run-1/episodes.parquet")).unwrap();
    let batch = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let column = batch.column_by_name("return").unwrap();
    assert_eq!((column.null_count(), column.len()), (1, 2));
    let out = root.join("analysis");
    analyse(std::slice::from_ref(&root), &out, &AnalyseOptions::default()).unwrap();
    let returns = CsvTable::read(&out.join("test-returns.csv"));
    let row = returns.find(&[("experiment", "alone"), ("task", "cartpole:A")]);
    // Run 0 alone is averaged (300, 100: mean 200); run 1 (its other episode's 500 included)
    // is counted apart.
    assert_eq!(returns.rows[row][2..6], ["1", "1", "1", "2"], "K, runs, diverged runs, test episodes");
    assert_eq!(returns.number(row, "test_return_mean"), 200.0);
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(tables.contains("1 of its test episodes have no finite return"), "{tables}");
    assert!(!tables.contains("NaN"), "{tables}");
}

#[test]
fn algorithms_on_the_same_tasks_are_compared_with_hand_computed_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("out");
    let alone = experiment("alone", &["cartpole:A"], 1);
    let family = experiment("family", &["cartpole:A", "cartpole:B"], 1);
    let mut adaptive = experiment("family-amfea", &["cartpole:A", "cartpole:B"], 1);
    adaptive.settings.algorithm.mfea_mut().unwrap().algorithm = Algorithm::parse("amfea").unwrap();
    hand_made_run(&root, &alone, 0, (&[vec![100.0]], &[]), TransferCounts::new(1), &[vec![300.0]]);
    hand_made_run(
        &root,
        &family,
        0,
        (&[vec![50.0, 60.0], vec![150.0, 160.0]], &[]),
        TransferCounts::new(2),
        &[vec![100.0, 200.0], vec![10.0, 20.0]],
    );
    // rmp per shared layer (3) and ordered pair: 0.3 everywhere, then cartpole:A -> B at 0.5 in
    // layer 1.
    let start = RmpMatrices::uniform(2, 3, 0.3);
    let mut moved = start.clone();
    moved.set(1, 0, 1, 0.5);
    hand_made_run(
        &root,
        &adaptive,
        0,
        (&[vec![40.0, 60.0], vec![250.0, 100.0], vec![260.0, 110.0]], &[start.clone(), moved.clone(), moved]),
        TransferCounts::new(2),
        &[vec![250.0, 250.0], vec![30.0, 30.0]],
    );
    // The same algorithm on normalised observations is another problem: it is compared with
    // nothing here, never with the raw runs.
    let mut normalised = experiment("family-amfea-normalised", &["cartpole:A", "cartpole:B"], 1);
    normalised.settings = adaptive.settings.clone();
    normalised.settings.algorithm.mfea_mut().unwrap().observations = Observations::Normalised { clip: 5.0 };
    let start = RmpMatrices::uniform(2, 3, 0.3);
    hand_made_run(
        &root,
        &normalised,
        0,
        (&[vec![900.0, 900.0]], &[start]),
        TransferCounts::new(2),
        &[vec![900.0, 900.0], vec![900.0, 900.0]],
    );
    let out = dir.path().join("analysis");
    analyse(std::slice::from_ref(&root), &out, &AnalyseOptions::default()).unwrap();
    let table = CsvTable::read(&out.join("algorithms.csv"));
    assert!(table.rows.iter().all(|r| !r.contains(&"family-amfea-normalised".to_string())));
    let row = |task: &str, experiment: &str| table.find(&[("task", task), ("experiment", experiment)]);
    // cartpole:A: from the worst initial best, 40, to the best seen, 260: 90 % is 238, reached
    // by the A-MFEA run at its generation 1 (200 evaluations); 99 % is 257.8, at generation 2.
    let (mfea, amfea) = (row("cartpole:A", "family"), row("cartpole:A", "family-amfea"));
    let cells =
        |r: usize, names: &[&str]| names.iter().map(|n| table.get(r, n).to_string()).collect::<Vec<_>>();
    assert_eq!(cells(mfea, &["tasks", "algorithm"]), ["family", "mfea"]);
    assert_eq!(table.get(amfea, "algorithm"), "amfea");
    let reach = ["evaluations_to_90_percent", "evaluations_to_99_percent"]
        .map(|n| [format!("{n}_mean"), format!("{n}_std"), format!("{n}_reached")]);
    let reach: Vec<&str> = reach.iter().flatten().map(String::as_str).collect();
    assert_eq!(cells(mfea, &reach), ["", "", "0", "", "", "0"], "not reached");
    assert_eq!(cells(amfea, &reach), ["200", "0", "1", "300", "0", "1"]);
    assert_eq!(
        cells(amfea, &["env_steps_to_90_percent_mean", "env_steps_to_99_percent_mean"]),
        ["6000", "9000"],
        "and in env steps"
    );
    assert_eq!(cells(mfea, &["test_return_mean", "test_return_std"]), ["150", "50"]);
    assert_eq!(cells(amfea, &["test_return_mean", "test_return_std"]), ["250", "0"]);
    // cartpole:B: from 60 to 160: the MFEA run reaches both levels at generation 1.
    assert_eq!(table.get(row("cartpole:B", "family"), "evaluations_to_90_percent_mean"), "200");
    assert_eq!(table.get(row("cartpole:B", "family-amfea"), "evaluations_to_90_percent_reached"), "0");
    // People read the same cells formatted.
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(tables.contains("| 250.00 ± 0.00 | 0.00 | 200 ± 0 (1/1) | 300 ± 0 (1/1) |"), "{tables}");
    assert!(tables.contains("not reached (0/1)"), "{tables}");
    // The gap: alone 300, MFEA 150, A-MFEA 250: two thirds recovered, +66.7 % against MFEA;
    // cartpole:B was never evolved alone: only its change against MFEA (15 to 30).
    let gap = CsvTable::read(&out.join("gap.csv"));
    assert_eq!(gap.header[7..], ["recovered_percent", "change_against_mfea_percent"]);
    assert_eq!(gap.rows[0][1..7], ["cartpole:A", "300", "150", "amfea", "family-amfea", "250"]);
    assert!((gap.number(0, "recovered_percent") - 200.0 / 3.0).abs() < 1e-9);
    assert!((gap.number(0, "change_against_mfea_percent") - 200.0 / 3.0).abs() < 1e-9);
    assert_eq!(gap.rows[1][1..], ["cartpole:B", "", "15", "amfea", "family-amfea", "30", "", "100"]);
    // Over the environment: MFEA 82.5, A-MFEA 140; no "alone" for every task, so no share.
    assert_eq!(gap.rows[2][1..7], ["cartpole (mean of 2 tasks)", "", "82.5", "amfea", "family-amfea", "140"]);
    assert_eq!(gap.get(2, "recovered_percent"), "");
    assert_eq!(gap.rows.len(), 3);
    assert!(tables.contains("| 67 % | +66.7 % |") && tables.contains("| – | +69.7 % |"), "{tables}");
    // The learned rmp, long form: 3 generations x 3 layers x 2 ordered pairs.
    let rmp = CsvTable::read(&out.join("rmp-family-amfea.csv"));
    assert_eq!(rmp.rows.len(), 18);
    assert!(rmp.rows.iter().any(|r| r[1..] == ["2", "1", "cartpole:A", "cartpole:B", "0.5"]));
    for file in ["algorithms-family.svg", "rmp-family-amfea.svg", "rmp-final-family-amfea-layer2.svg"] {
        assert!(std::fs::read_to_string(out.join(file)).unwrap().starts_with("<svg"), "{file}");
    }
    assert!(!out.join("rmp-family.csv").exists(), "MFEA learns no rmp");
    common::assert_analysis_tables_documented(&out);
}

#[test]
fn a_damaged_log_is_named_and_skipped_and_the_rest_is_analysed() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("out");
    let alone = experiment("alone", &["cartpole:A"], 2);
    hand_made_run(&root, &alone, 0, (&[vec![1.0], vec![2.0]], &[]), TransferCounts::new(1), &[vec![3.0]]);
    let broken = root.join("alone/run-1");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("evolve.mcap"), b"\x89MCAP0\r\nnot really").unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["analyse", root.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("alone/run-1/evolve.mcap` is not a readable mfea-rl log"),
        "{}",
        stderr(&output)
    );
    let tables = std::fs::read_to_string(root.join("analysis/tables.md")).unwrap();
    assert!(tables.contains("skipped: `") && tables.contains("run 1 of the 2 is missing"), "{tables}");
    // Nothing readable at all is an error, not an empty report.
    let empty = dir.path().join("nothing");
    std::fs::create_dir_all(&empty).unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["analyse", empty.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert!(stderr(&output).contains("no readable evolve log"), "{}", stderr(&output));
}

fn pipeline(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .arg("pipeline")
        .args(args)
        .arg("--quiet")
        .output()
        .unwrap()
}

#[test]
fn the_pipeline_runs_every_stage_and_resumes_without_redoing_work() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    let first = pipeline(&[file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(first.status.success(), "{}", stderr(&first));
    for name in [
        "tables.md",
        "test-returns.csv",
        "table2.csv",
        "table2.tex",
        "table3-mixed.csv",
        "table3-mixed.tex",
        "transfer-mixed.svg",
        "transfer-family.csv",
        "convergence-alone.svg",
        "lineage.parquet",
        "ancestry.csv",
    ] {
        assert!(out.join("analysis").join(name).exists(), "{name} missing");
    }
    let log = out.join("mixed/run-1/evolve.mcap");
    let modified = std::fs::metadata(&log).unwrap().modified().unwrap();
    std::fs::remove_file(out.join("family/run-0/episodes.parquet")).unwrap();
    let second = pipeline(&[file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(second.status.success(), "{}", stderr(&second));
    assert_eq!(
        std::fs::metadata(&log).unwrap().modified().unwrap(),
        modified,
        "a complete run is not evolved again"
    );
    assert!(out.join("family/run-0/episodes.parquet").exists(), "a missing replay is redone");
}

#[test]
fn shards_merge_to_the_same_analysis_as_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let whole = dir.path().join("whole");
    assert!(pipeline(&[file.to_str().unwrap(), "--out", whole.to_str().unwrap()]).status.success());
    let (a, b) = (dir.path().join("shard-0"), dir.path().join("shard-1"));
    assert!(
        pipeline(&[file.to_str().unwrap(), "--out", a.to_str().unwrap(), "--shard", "0/2"]).status.success()
    );
    assert!(
        pipeline(&[file.to_str().unwrap(), "--out", b.to_str().unwrap(), "--shard", "1/2"]).status.success()
    );
    assert!(a.join("alone/run-0/evolve.mcap").exists() && !a.join("alone/run-1").exists());
    let merged = dir.path().join("merged");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["analyse", a.to_str().unwrap(), b.to_str().unwrap(), "--out", merged.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    for name in
        ["test-returns.csv", "table2.csv", "transfer-mixed.csv", "convergence-mixed.csv", "ancestry.csv"]
    {
        assert_eq!(
            std::fs::read_to_string(merged.join(name)).unwrap(),
            std::fs::read_to_string(whole.join("analysis").join(name)).unwrap(),
            "{name}"
        );
    }
    let bad = pipeline(&[file.to_str().unwrap(), "--shard", "2/2"]);
    assert!(
        stderr(&bad).contains("setting `--shard` must be I/N with 0 <= I < N, e.g. 0/4, or `auto`, got 2/2"),
        "{}",
        stderr(&bad)
    );
}

#[test]
fn the_shipped_duckdb_and_pandas_examples_run_on_a_pipelines_output() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    assert!(pipeline(&[file.to_str().unwrap(), "--out", out.to_str().unwrap()]).status.success());
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis");
    let printed = run_python("run_examples.py", &[&root, &out]);
    for example in [
        "test_returns.sql",
        "how_cartpole_episodes_end.sql",
        "offspring_by_operator.sql",
        "returns_by_task_pandas.py",
    ] {
        assert!(printed.contains(&format!("== {example}")), "{example} did not run:\n{printed}");
    }
    assert!(printed.contains("mixed") && printed.contains("acrobot:A"), "{printed}");

    // The pandas example's spread is ours: the std with divisor n, labelled so.
    let pandas = printed.split("== returns_by_task_pandas.py").nth(1).unwrap();
    assert!(
        pandas.lines().any(|l| l.contains("count") && l.contains("mean") && l.contains("std_ddof0")),
        "{pandas}"
    );
    // Rows are `task experiment count mean std`, the task left blank after its first row.
    let mut theirs = BTreeMap::new();
    let mut task = String::new();
    for line in pandas.lines().take_while(|l| !l.starts_with("best experiment")) {
        let words: Vec<&str> = line.split_whitespace().collect();
        let (experiment, std) = match words[..] {
            [t, e, _, _, std] if std.parse::<f64>().is_ok() => {
                task = t.to_string();
                (e, std)
            }
            [e, _, _, std] if std.parse::<f64>().is_ok() => (e, std),
            _ => continue,
        };
        theirs.insert((task.clone(), experiment.to_string()), std.parse::<f64>().unwrap());
    }
    let ours = CsvTable::read(&out.join("analysis/test-returns.csv"));
    assert_eq!(theirs.len(), ours.rows.len(), "{pandas}");
    for r in 0..ours.rows.len() {
        let (experiment, task) = (ours.get(r, "experiment"), ours.get(r, "task"));
        let std = ours.number(r, "test_return_std");
        let pandas_std = theirs[&(task.to_string(), experiment.to_string())];
        assert!((pandas_std - std).abs() <= 0.011, "{task} {experiment}: pandas {pandas_std}, ours {std}");
    }
}

#[test]
fn the_lineage_and_ancestry_documents_name_every_column_written() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    assert!(pipeline(&[file.to_str().unwrap(), "--out", out.to_str().unwrap()]).status.success());
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/lineage.md")).unwrap();
    let lineage = std::fs::File::open(out.join("analysis/lineage.parquet")).unwrap();
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(lineage).unwrap();
    let schema = reader.schema();
    assert_eq!(schema.metadata()["mfea-rl.table"], "lineage/2");
    for field in schema.fields() {
        assert!(
            doc.contains(&format!("| `{}` |", field.name())),
            "lineage column `{}` is not documented",
            field.name()
        );
    }
    let ancestry = std::fs::read_to_string(out.join("analysis/ancestry.csv")).unwrap();
    for column in ancestry.lines().next().unwrap().split(',') {
        assert!(doc.contains(&format!("| `{column}` |")), "ancestry column `{column}` is not documented");
    }
    common::assert_analysis_tables_documented(&out.join("analysis"));
}

/// One experiment of every algorithm, each as short as it can be.
const EVERY_ALGORITHM: &str = r#"
name = "every"
seed = 6
[defaults]
population = 10
generations = 3
episodes = 2
max_steps = 50
test_episodes = 3
runs = 1
[[experiment]]
name = "mfea"
tasks = ["cartpole:A", "acrobot:A"]
[[experiment]]
name = "mfea2"
tasks = ["cartpole:A", "acrobot:A"]
algorithm = "mfea2"
[[experiment]]
name = "amfea"
tasks = ["cartpole:A", "acrobot:A"]
algorithm = "amfea"
[[experiment]]
name = "sequential"
tasks = ["cartpole:A", "cartpole:B"]
algorithm = "sequential-transfer"
[[experiment]]
name = "hybrid"
tasks = ["cartpole:A", "pendulum:A"]
algorithm = "mfea-dql"
updates_per_generation = 20
migration_period = 2
[[experiment]]
name = "dqn"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 200
eval_every = 100
[[experiment]]
name = "ddpg"
tasks = ["pendulum:A"]
algorithm = "ddpg"
steps = 200
eval_every = 100
[[experiment]]
name = "multitask"
tasks = ["cartpole:A", "pendulum:A"]
algorithm = "multitask-dql"
steps = 200
eval_every = 100
[[experiment]]
name = "transfer"
tasks = ["cartpole:A", "cartpole:B"]
algorithm = "dql-transfer"
source_steps = 200
target_steps = 200
eval_every = 100
"#;

/// The rows a DuckDB query printed under its `== name` heading, as their fields.
fn printed_rows<'a>(printed: &'a str, name: &str) -> Vec<Vec<&'a str>> {
    let section =
        printed.split(&format!("== {name}\n")).nth(1).unwrap_or_else(|| panic!("{name} did not run"));
    section
        .lines()
        .take_while(|l| !l.starts_with("== "))
        .map(|l| l.trim_matches(|c| c == '(' || c == ')').split(", ").map(|f| f.trim_matches('\'')).collect())
        .collect()
}

#[test]
fn every_shipped_query_and_script_answers_right_on_every_algorithms_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_pipeline(dir.path(), "every.toml", EVERY_ALGORITHM);
    let out = dir.path().join("out");
    let ran = pipeline(&[file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ran.status.success(), "{}", stderr(&ran));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis");
    let printed = run_python("run_examples.py", &[&root, &out]);
    let experiments =
        ["mfea", "mfea2", "amfea", "sequential", "hybrid", "dqn", "ddpg", "multitask", "transfer"];

    // How offspring were made, counted from the logs themselves.
    let mut expected: BTreeMap<(String, String), u64> = BTreeMap::new();
    for experiment in experiments {
        let log = read_log(out.join(experiment).join("run-0/evolve.mcap")).unwrap();
        let task_of = |id: u64| log.genome(id).map(|g| g.skill_factor);
        for genome in log.genomes.iter().filter(|g| g.operator != Operator::Initial) {
            if genome.parents.first().and_then(|&p| task_of(p)).is_none() {
                continue; // the query joins on the first parent
            }
            let kind = match genome.operator {
                Operator::Mutation => "mutation alone",
                Operator::Crossover if task_of(genome.parents[0]) == task_of(genome.parents[1]) => {
                    "crossover within a task"
                }
                Operator::Crossover => "crossover across tasks",
                other => other.name(),
            };
            *expected.entry((experiment.to_string(), kind.to_string())).or_default() += 1;
        }
    }
    let mut found: BTreeMap<(String, String), u64> = BTreeMap::new();
    for row in printed_rows(&printed, "offspring_by_operator.sql") {
        found.insert((row[0].to_string(), row[1].to_string()), row[2].parse().unwrap());
    }
    assert_eq!(found, expected, "offspring_by_operator.sql");
    for learner in ["dqn", "ddpg", "multitask", "transfer"] {
        assert!(
            !found.keys().any(|(e, kind)| e == learner && kind.starts_with("crossover")),
            "{learner} has no crossover"
        );
    }

    // Test returns: DuckDB's counts and means are ours.
    let ours = CsvTable::read(&out.join("analysis/test-returns.csv"));
    let returns = printed_rows(&printed, "test_returns.sql");
    assert_eq!(returns.len(), ours.rows.len(), "{printed}");
    for row in &returns {
        let mine = ours.find(&[("experiment", row[0]), ("task", row[1])]);
        assert_eq!(row[3], ours.get(mine, "test_episodes"), "{row:?}: episodes");
        let mean: f64 = row[4].parse().unwrap();
        assert!((mean - ours.number(mine, "test_return_mean")).abs() <= 0.006, "{row:?}");
    }
    // Every cartpole test episode ends one way or another, once.
    let endings = printed_rows(&printed, "how_cartpole_episodes_end.sql");
    for mine in (0..ours.rows.len()).filter(|&r| ours.get(r, "task").starts_with("cartpole")) {
        let (experiment, task) = (ours.get(mine, "experiment"), ours.get(mine, "task"));
        let counted: u64 = endings
            .iter()
            .filter(|r| r[0] == experiment && r[1] == task)
            .map(|r| r[3].parse::<u64>().unwrap())
            .sum();
        assert_eq!(counted.to_string(), ours.get(mine, "test_episodes"), "{experiment} {task}");
    }
    // Table III says how each experiment's tasks were learned together, by which algorithm.
    let tables = std::fs::read_to_string(out.join("analysis/tables.md")).unwrap();
    for heading in [
        "Table III: multitask, 2 tasks of 2 environments trained together by multitask-dql",
        "Table III: hybrid, 2 tasks of 2 environments evolved and trained together by mfea-dql",
    ] {
        assert!(tables.contains(heading), "{heading}\n{tables}");
    }
    // Table II names the algorithm of every row: two learners of cartpole:A beside MFEA's.
    let table2 = CsvTable::read(&out.join("analysis/table2.csv"));
    let alone: Vec<(&str, &str)> = (0..table2.rows.len())
        .map(|r| (table2.get(r, "experiment_alone"), table2.get(r, "algorithm_alone")))
        .collect();
    assert!(alone.contains(&("dqn", "dqn")) && alone.contains(&("ddpg", "ddpg")), "{alone:?}");
    // The pandas script covers every experiment.
    let pandas = printed.split("== returns_by_task_pandas.py").nth(1).unwrap();
    for experiment in experiments {
        assert!(
            pandas.contains(experiment),
            "{experiment} missing from the pandas script's output\n{pandas}"
        );
    }
}

#[test]
fn an_analysis_that_fails_leaves_no_folder_behind() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let cases: [(&str, std::path::PathBuf, std::path::PathBuf); 3] = [
        ("a typo", dir.path().join("out/typo"), dir.path().join("out/typo/analysis")),
        ("an empty folder", empty.clone(), empty.join("analysis")),
        ("a folder of pipelines", dir.path().join("pipelines"), dir.path().join("deep/new/analysis")),
    ];
    std::fs::create_dir(dir.path().join("pipelines")).unwrap();
    std::fs::write(dir.path().join("pipelines/p.toml"), "name = \"p\"\n").unwrap();
    for (case, input, out) in cases {
        let output = common::mfea_rl(
            &["analyse", input.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"],
            "",
        );
        assert!(!output.status.success(), "{case}");
        assert!(!out.exists(), "{case}: {} was left behind", out.display());
    }
    assert!(
        !dir.path().join("out").exists() && !dir.path().join("deep").exists(),
        "no missing parent is left"
    );
    assert!(empty.exists(), "a folder that was there stays");
}

#[test]
fn pipeline_refuses_an_analysis_folder_of_the_users_before_it_runs_anything() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(
        dir.path(),
        "p.toml",
        &format!(
            "name = \"p\"\nseed = 1\n{}",
            r#"
[defaults]
population = 6
generations = 2
episodes = 2
max_steps = 30
runs = 1
[[experiment]]
name = "solo"
tasks = ["cartpole:A"]
"#
        ),
    );
    let home = dir.path().join("home");
    std::fs::create_dir_all(home.join("analysis")).unwrap();
    std::fs::write(home.join("analysis/report.html"), "my own report").unwrap();
    let ran = common::mfea_rl(
        &["pipeline", pipeline.to_str().unwrap(), "--out", home.to_str().unwrap(), "--quiet"],
        "",
    );
    assert_eq!(ran.status.code(), Some(1), "{}", stderr(&ran));
    assert!(stderr(&ran).contains("choose another --out, or pass --force"), "{}", stderr(&ran));
    assert_eq!(std::fs::read_to_string(home.join("analysis/report.html")).unwrap(), "my own report");
    assert!(!home.join("solo").exists(), "nothing ran");
}

#[test]
fn two_experiments_whose_names_make_the_same_file_name_are_refused_not_one_lost() {
    let dir = tempfile::tempdir().unwrap();
    let body = r#"
[defaults]
population = 8
generations = 2
episodes = 2
max_steps = 30
runs = 1
algorithm = "amfea"
[[experiment]]
name = "x"
tasks = ["cartpole:A", "cartpole:B"]
[[experiment]]
name = "final-x-layer0"
tasks = ["cartpole:A", "cartpole:C"]
"#;
    let pipeline = write_pipeline(dir.path(), "p.toml", &format!("name = \"p\"\nseed = 1\n{body}"));
    let out = dir.path().join("out");
    let evolved = common::mfea_rl(
        &["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"],
        "",
    );
    assert!(evolved.status.success(), "{}", stderr(&evolved));
    // An earlier analysis of experiment x alone: the refused one leaves every file of it as
    // it was, since an analysis is published whole or not at all.
    let only_x = common::mfea_rl(
        &[
            "analyse",
            out.join("x").to_str().unwrap(),
            "--out",
            out.join("analysis").to_str().unwrap(),
            "--quiet",
        ],
        "",
    );
    assert!(only_x.status.success(), "{}", stderr(&only_x));
    common::copy_tree(&out.join("analysis"), &dir.path().join("before"));
    let before = std::fs::read_dir(dir.path().join("before")).unwrap().count();
    let analysed = common::mfea_rl(&["analyse", out.to_str().unwrap(), "--quiet"], "");
    assert!(!analysed.status.success());
    assert!(
        stderr(&analysed).contains("two outputs of this analysis would both be")
            && stderr(&analysed).contains("rmp-final-x-layer0"),
        "{}",
        stderr(&analysed)
    );
    let mut after = Vec::new();
    for entry in std::fs::read_dir(out.join("analysis")).unwrap() {
        let path = entry.unwrap().path();
        let earlier = std::fs::read(dir.path().join("before").join(path.file_name().unwrap()));
        assert_eq!(earlier.ok(), Some(std::fs::read(&path).unwrap()), "{} changed", path.display());
        after.push(path);
    }
    assert_eq!(after.len(), before, "no file added or removed");
}
