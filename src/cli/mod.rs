//! The command line: one file per subcommand, each a clap struct and a `run()`.
//!
//! Not here: logic. Subcommands turn raw arguments into library calls and nothing more.

mod bench;
mod layout;
mod simulate;

use clap::{Parser, Subcommand};

/// Evolutionary multitask reinforcement learning (MFEA) with recorded, replayable logs.
#[derive(Debug, Parser)]
#[command(name = "mfea-rl", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Simulate(simulate::SimulateCommand),
    Layout(layout::LayoutCommand),
    Bench(bench::BenchCommand),
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            Command::Simulate(command) => command.run(),
            Command::Layout(command) => command.run(),
            Command::Bench(command) => command.run(),
        }
    }
}
