//! Watches a run with an observer of your own: the paper's MFEA on two cartpole tasks, driven by
//! the engine's executor, with an observer that prints every generation's best fitness and counts
//! the crossovers that produced a better child than the parent it imitates. Nothing is recorded:
//! the MCAP recorder is only another observer (`mfea_rl::log::Recorder`).
//!
//!     cargo run --release --example watch_a_run

use mfea_rl::config::{AlgorithmSettings, Experiment, ExperimentSettings};
use mfea_rl::engine::{Event, Observer, execute};
use mfea_rl::env::TaskSpec;
use mfea_rl::mfea::{Evolution, MfeaSettings};

/// Prints each generation and keeps count of effective crossover children.
#[derive(Default)]
struct Watcher {
    children: u64,
    effective: u64,
}

impl Observer for Watcher {
    fn observe(&mut self, event: Event<'_>) -> mfea_rl::Result<()> {
        if let Event::Mating(mating) = event
            && mating.crossover
        {
            self.children += mating.children.len() as u64;
            self.effective += mating.children.iter().filter(|c| c.effective).count() as u64;
        } else if let Event::Generation(generation) = event {
            let best: Vec<String> = generation.best.iter().map(|b| format!("{:6.1}", b.fitness)).collect();
            println!(
                "generation {:2}: best {} after {} evaluations",
                generation.generation,
                best.join(" "),
                generation.evaluations
            );
        }
        Ok(())
    }
}

fn main() -> mfea_rl::Result<()> {
    let mfea = MfeaSettings { population: 30, generations: 8, ..MfeaSettings::default() };
    let experiment = Experiment {
        name: "watched".into(),
        tasks: vec![TaskSpec::parse("cartpole:A")?, TaskSpec::parse("cartpole:C")?],
        settings: ExperimentSettings {
            algorithm: AlgorithmSettings::Evolution(mfea.clone()),
            episodes: 10,
            ..ExperimentSettings::default()
        },
    };
    let evaluator = experiment.evaluator()?;
    let evolution = Evolution::new(mfea, &evaluator, experiment.run_seed(1, 0))?;
    let mut watcher = Watcher::default();
    let (_, finished) = execute(&evolution, None, &mut watcher)?;
    println!(
        "{} generations, {} evaluations; {} of {} crossover children beat the parent they imitate",
        finished.generations, finished.evaluations, watcher.effective, watcher.children
    );
    Ok(())
}
