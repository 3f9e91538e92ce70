//! `mfea-rl inspect`: a log's header and its best fitness per task, generation by generation;
//! of a finished run or of one in progress, once or as it grows.

use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::{Args, ValueEnum};
use mfea_rl::engine::GenerationRecord;
use mfea_rl::log::{RunLog, read_log_in_progress};
use serde_json::json;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Text,
    Json,
}

/// Print what an evolve log holds: its run, and per generation the best fitness of each task
/// (and the best genome's id), evaluations and env steps spent, the effective-crossover counts
/// and (MFEA-II, A-MFEA) the last learned rmp. A run in progress (`evolve.mcap.partial`) shows
/// its complete generations.
#[derive(Debug, Args)]
pub struct InspectCommand {
    /// An evolve.mcap, its evolve.mcap.partial, or the run folder holding them; for a run still
    /// in progress, any of these works.
    log: PathBuf,
    /// `text` for people; `json` for tools (with --follow: one JSON object per line, a
    /// generation each, then the summary).
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
    /// Keep watching a run in progress and print each generation as it completes, until the run
    /// finishes (Ctrl-C to stop watching; the run goes on).
    #[arg(long)]
    follow: bool,
    /// Seconds between looks at the file with --follow.
    #[arg(long, default_value_t = 1.0, value_parser = positive_seconds)]
    interval: f64,
}

fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("expected seconds in (0, 3600], got `{text}`")),
    }
}

/// The finished log's name, for either name of a run's log.
fn finished_name(log: &Path) -> PathBuf {
    if log.extension().is_some_and(|e| e == "partial") { log.with_extension("") } else { log.to_path_buf() }
}

/// The file to read: the log itself, or while its run is in progress, its `.partial`.
fn existing(log: &Path) -> PathBuf {
    let partial = mfea_rl::run_folder::partial_log(log);
    if !log.exists() && partial.exists() { partial } else { log.to_path_buf() }
}

impl InspectCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let target = finished_name(&mfea_rl::run_folder::log_in(&self.log));
        if !self.follow {
            let log = read_log_in_progress(existing(&target))?;
            match self.format {
                Format::Text => {
                    print_header(&log);
                    log.generations.iter().for_each(|g| print_generation(&log, g));
                    print_summary(&log);
                }
                Format::Json => println!("{}", serde_json::to_string_pretty(&document(&log))?),
            }
            return Ok(());
        }
        let (mut printed, mut header_printed, mut waiting_said) = (0, false, false);
        let dir = mfea_rl::run_folder::folder_of(&target).to_path_buf();
        // Twice in a row, so that a writer between its rename and its exit is not taken for gone.
        let mut gone_looks = 0;
        let mut log = loop {
            let path = existing(&target);
            let writer = mfea_rl::fsutil::writer(&dir);
            let log = match read_log_in_progress(&path) {
                Ok(log) => log,
                Err(e) => {
                    if let (true, mfea_rl::fsutil::Writer::Gone(pid)) = (path.exists(), writer) {
                        gone_looks += 1;
                        if gone_looks > 1 {
                            anyhow::bail!(
                                "`{}` stopped growing before its first complete generation: its writer, \
                                 process {pid}, is gone ({e}). Run its `evolve` again (with --resume, \
                                 which starts it over)",
                                path.display()
                            );
                        }
                    }
                    // A run that has just started, or a look between its rename and ours.
                    if !waiting_said {
                        eprintln!("waiting for a complete generation ({e})");
                        waiting_said = true;
                    }
                    std::thread::sleep(Duration::from_secs_f64(self.interval));
                    continue;
                }
            };
            if !header_printed && self.format == Format::Text {
                print_header(&log);
                header_printed = true;
            }
            // A log started over (evolve --force) shows from the generation after the last one
            // printed.
            for g in &log.generations {
                if (g.generation as usize) < printed {
                    continue;
                }
                match self.format {
                    Format::Text => print_generation(&log, g),
                    Format::Json => println!("{}", generation_json(&log, g)),
                }
                printed = g.generation as usize + 1;
            }
            // A finished partial log whose writer lives is about to be published under its final
            // name: the summary names that (a finished one nobody writes stayed unpublished).
            let publishing = path != target && matches!(writer, mfea_rl::fsutil::Writer::Alive(_));
            if log.is_complete() && !publishing {
                break log;
            }
            if log.is_complete() {
                std::thread::sleep(Duration::from_secs_f64(self.interval));
                continue;
            }
            // A partial log nobody writes any more: the run was killed (or interrupted).
            let stopped = match writer {
                mfea_rl::fsutil::Writer::Alive(_) => None,
                mfea_rl::fsutil::Writer::Gone(pid) => Some(format!("its writer, process {pid}, is gone")),
                mfea_rl::fsutil::Writer::Nobody => Some("no process writes it".to_string()),
            };
            match stopped {
                Some(why) if gone_looks >= 1 => {
                    let complete = log.generations.last().map_or("no generation".to_string(), |g| {
                        format!("generations 0 to {}", g.generation)
                    });
                    anyhow::bail!(
                        "`{}` stopped growing: {why}; it keeps {complete}. Continue the run with \
                         `mfea-rl evolve PIPELINE --resume` (or run its `pipeline` again)",
                        path.display()
                    );
                }
                Some(_) => gone_looks += 1,
                None => gone_looks = 0,
            }
            std::thread::sleep(Duration::from_secs_f64(self.interval));
        };
        // The run finished while we watched: its log now has its final name.
        if target.exists() {
            log.path = target.clone();
        }
        match self.format {
            Format::Text => print_summary(&log),
            Format::Json => println!("{}", document(&log)),
        }
        Ok(())
    }
}

fn print_header(log: &RunLog) {
    let h = &log.header;
    println!(
        "{} / {} / run {} (run seed {}), {} tasks, algorithm {}",
        h.pipeline,
        h.experiment,
        h.run_index,
        h.run_seed,
        h.tasks.len(),
        h.settings.algorithm_name()
    );
    if let Some(clip) = h.settings.mfea().and_then(|m| m.observations.clip()) {
        let counted =
            log.observations.last().map_or(0, |(_, stats)| stats.iter().map(|s| s.count).sum::<u64>());
        println!("observations normalised (clip {clip}), from {counted} observations read so far");
    }
    let names = h.task_names();
    println!("{:>10} {:>11} {:>10}  {}", "generation", "evaluations", "M steps", names.join("  "));
}

fn print_generation(log: &RunLog, g: &GenerationRecord) {
    let names = log.header.task_names();
    let best: Vec<String> =
        g.best.iter().zip(&names).map(|(b, n)| format!("{:>w$.2}", b.fitness, w = n.len())).collect();
    println!(
        "{:>10} {:>11} {:>10.3}  {}",
        g.generation,
        g.evaluations,
        g.env_steps as f64 / 1e6,
        best.join("  ")
    );
}

fn print_summary(log: &RunLog) {
    let h = &log.header;
    let names = h.task_names();
    if let Some(last) = log.generations.last() {
        println!("best genome per task after generation {}:", last.generation);
        for (b, name) in last.best.iter().zip(&names) {
            match b.fitness.is_finite() {
                true => println!("  {name:<28} genome {:>8}  fitness {:.2}", b.genome_id, b.fitness),
                // Every genome of the task met a value of its environment that is not finite.
                false => println!("  {name:<28} genome {:>8}  no finite fitness", b.genome_id),
            }
        }
    }
    if let Some(gradient) = h.settings.gradient() {
        let steps: u64 = log.training_episodes.iter().map(|e| e.length as u64).sum();
        let budget: u64 = gradient.phases(h.tasks.len()).iter().map(|p| p.steps).sum();
        let last_loss = log.updates.last().map_or("none".to_string(), |u| format!("{}", u.loss));
        println!(
            "training: {} episodes, {steps} of {} env steps, {} updates recorded (every {}), last loss {last_loss}",
            log.training_episodes.len(),
            budget,
            log.updates.len(),
            gradient.training.log_every,
        );
    }
    if let Some(hybrid) = h.settings.hybrid() {
        let count = |operator| log.injections.iter().filter(|i| i.operator == operator).count();
        println!(
            "learners: {} updates recorded (every {}); {} migrations, {} refinements",
            log.updates.len(),
            hybrid.log_every,
            count(mfea_rl::engine::Operator::Migration),
            count(mfea_rl::engine::Operator::Refinement),
        );
    }
    for placement in &log.placements {
        let field = |name: &str| placement.get(name).map_or("", String::as_str);
        let scheduler = match (field("scheduler"), field("job_id")) {
            ("", _) => String::new(),
            (scheduler, "") => format!(", {scheduler} array task {}", field("array_index")),
            (scheduler, job) => format!(", {scheduler} job {job}"),
        };
        // Logs written before the provenance file have no dates.
        let dates = match (field("started"), field("ended")) {
            ("", _) => String::new(),
            (started, "") => format!(", from {started}"),
            (started, ended) => format!(", from {started} to {ended}"),
        };
        println!(
            "invocation {} ran shard {}{scheduler} on {}{dates}",
            field("invocation"),
            field("shard"),
            field("host")
        );
    }
    if let Some(why) = &log.timing_missing {
        println!("timing: not known ({why})");
    }
    if let Some(last) = log.generations.last().filter(|_| h.settings.gradient().is_none()) {
        println!("effective crossovers / attempts (row = donor, column = receiver):");
        for (donor, name) in names.iter().enumerate() {
            let cells: Vec<String> = (0..names.len())
                .map(|r| {
                    format!("{}/{}", last.transfer.effective(donor, r), last.transfer.attempts(donor, r))
                })
                .collect();
            println!("  {name:<28} {}", cells.join(" "));
        }
    }
    if let Some((generation, rmp)) = log.rmp.last() {
        println!(
            "learned rmp after generation {generation} (row = donor, column = receiver, per shared layer):"
        );
        for layer in 0..rmp.layers {
            for (donor, name) in names.iter().enumerate() {
                let cells: Vec<String> =
                    (0..names.len()).map(|r| format!("{:.3}", rmp.get(layer, donor, r))).collect();
                let tag = if rmp.layers > 1 { format!("layer {layer} ") } else { String::new() };
                println!("  {tag}{name:<28} {}", cells.join(" "));
            }
        }
    }
    match (&log.cut, log.is_complete()) {
        (_, true) => match log.divergence() {
            Some(d) => println!(
                "complete, diverged: the learner of {} {d}; its best are the last finite policies",
                names.get(d.task).map_or("?", String::as_str)
            ),
            None => println!("complete"),
        },
        (Some(cut), false) => {
            let complete = log
                .generations
                .last()
                .map_or("no generation".to_string(), |g| format!("generations 0-{}", g.generation));
            // A partial log being written ends inside its current chunk: that is a run, not damage.
            let dir = super::folder_of(&log.path);
            match mfea_rl::fsutil::writer(&dir) {
                mfea_rl::fsutil::Writer::Alive(pid) => {
                    println!("running (writer pid {pid}), {complete} complete")
                }
                mfea_rl::fsutil::Writer::Gone(pid) => println!(
                    "cut off: its writer, process {pid}, is gone; {complete} complete (continue it with --resume)"
                ),
                mfea_rl::fsutil::Writer::Nobody => println!("cut off ({cut}): {complete} complete are shown"),
            }
        }
        (None, false) => println!("incomplete: the run did not finish"),
    }
}

fn generation_json(log: &RunLog, g: &GenerationRecord) -> serde_json::Value {
    let names = log.header.task_names();
    json!({
        "generation": g.generation,
        "evaluations": g.evaluations,
        "env_steps": g.env_steps,
        "best": g.best.iter().zip(&names).map(|(b, task)| json!({
            "task": task, "fitness": b.fitness, "genome_id": b.genome_id,
        })).collect::<Vec<_>>(),
    })
}

fn document(log: &RunLog) -> serde_json::Value {
    let h = &log.header;
    let names = h.task_names();
    let k = names.len();
    let transfer = log.generations.last().filter(|_| h.settings.gradient().is_none()).map(|last| {
        json!({
            "effective": (0..k).map(|d| (0..k).map(|r| last.transfer.effective(d, r)).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "attempts": (0..k).map(|d| (0..k).map(|r| last.transfer.attempts(d, r)).collect::<Vec<_>>()).collect::<Vec<_>>(),
        })
    });
    let rmp = log.rmp.last().map(|(generation, rmp)| {
        json!({
            "generation": generation,
            "layers": (0..rmp.layers).map(|l| (0..k).map(|d| (0..k).map(|r| rmp.get(l, d, r)).collect::<Vec<_>>()).collect::<Vec<_>>()).collect::<Vec<_>>(),
        })
    });
    json!({
        "format": "mfea-rl/inspect/1",
        "log": log.path,
        "pipeline": h.pipeline,
        "experiment": h.experiment,
        "run": h.run_index,
        "run_seed": h.run_seed,
        "algorithm": h.settings.algorithm_name(),
        "tasks": names,
        "complete": log.is_complete(),
        "diverged": log.divergence().map(|d| json!({
            "iteration": d.iteration,
            "task": d.task,
            "update": d.update,
            "quantity": d.quantity,
            "value": d.value.to_string(),
        })),
        "cut": log.cut,
        "wall_seconds": log.wall_seconds,
        "placements": log.placements,
        "timing_missing": log.timing_missing,
        "generations": log.generations.iter().map(|g| generation_json(log, g)).collect::<Vec<_>>(),
        "transfer": transfer,
        "rmp": rmp,
    })
}
