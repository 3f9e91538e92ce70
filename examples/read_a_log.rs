//! Reads an evolve log as a stream of events, without loading it whole: the run it belongs to,
//! then per generation the best fitness per task and how many genomes each operator made.
//!
//!     cargo run --release --example read_a_log out/quickstart/three-envs/run-0/evolve.mcap
//!
//! The same file reads from Python with the `mcap` and `mcap-protobuf-support` packages, since
//! every log embeds its schemas (see `schemas/evolve-log.md`).

use std::collections::BTreeMap;

use mfea_rl::log::{LogEvent, LogReader};

fn main() -> mfea_rl::Result<()> {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: read_a_log PATH/evolve.mcap");
        std::process::exit(2);
    };
    let mut made: BTreeMap<&'static str, u64> = BTreeMap::new();
    for event in LogReader::open(&path)? {
        let event = event?;
        if let LogEvent::Run(header) = &event {
            println!(
                "{} / {} run {}: {}",
                header.pipeline,
                header.experiment,
                header.run_index,
                header.task_names().join(", ")
            );
        } else if let LogEvent::Genome(genome) = &event {
            *made.entry(genome.operator.name()).or_default() += 1;
        } else if let LogEvent::Generation(generation) = &event {
            let best: Vec<String> = generation.best.iter().map(|b| format!("{:.1}", b.fitness)).collect();
            let operators: Vec<String> = made.iter().map(|(op, n)| format!("{n} {op}")).collect();
            println!(
                "generation {:3}: best {} ({})",
                generation.generation,
                best.join(", "),
                operators.join(", ")
            );
            made.clear();
        } else if let LogEvent::Finished(finished) = &event {
            println!("finished: {} generations, {} evaluations", finished.generations, finished.evaluations);
        }
    }
    Ok(())
}
