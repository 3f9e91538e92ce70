//! `mfea-rl inspect`: a log's header and its best fitness per task, generation by generation.

use std::path::PathBuf;

use clap::Args;
use mfea_rl::log::read_log;

/// Print what an evolve log holds: its run, and per generation the best fitness of each task,
/// evaluations and env steps spent, the effective-crossover counts and (MFEA-II, A-MFEA) the
/// last learned rmp.
#[derive(Debug, Args)]
pub struct InspectCommand {
    /// An evolve.mcap file.
    log: PathBuf,
}

impl InspectCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let log = read_log(&self.log)?;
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
        let names = h.task_names();
        println!("{:>10} {:>11} {:>10}  {}", "generation", "evaluations", "M steps", names.join("  "));
        for g in &log.generations {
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
        if let Some(gradient) = &h.settings.gradient {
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
        if let Some(hybrid) = &h.settings.hybrid {
            let count = |operator| log.injections.iter().filter(|i| i.operator == operator).count();
            println!(
                "learners: {} updates recorded (every {}); {} migrations, {} refinements",
                log.updates.len(),
                hybrid.log_every,
                count(mfea_rl::mfea::Operator::Migration),
                count(mfea_rl::mfea::Operator::Refinement),
            );
        }
        if let Some(last) = log.generations.last().filter(|_| h.settings.gradient.is_none()) {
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
        println!("{}", if log.is_complete() { "complete" } else { "incomplete: the run did not finish" });
        Ok(())
    }
}
