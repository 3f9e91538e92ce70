//! The command line: one file per subcommand, each a clap struct and a `run()`.
//!
//! Not here: logic. Subcommands turn raw arguments into library calls and print what they give;
//! `pipeline.rs` still runs the stages itself (their order, runs side by side, Ctrl-C), which is
//! to move into the library's `pipeline`.

mod analyse;
mod args;
mod bench;
mod bench_bridge;
mod bench_recording;
mod bench_training;
mod digest;
mod evolve;
mod export;
mod inspect;
mod layout;
mod lineage;
pub(crate) mod pipeline;
mod plan;
mod progress;
mod render;
mod replay;
mod simulate;
mod tensorboard;
mod verify_math;

use std::ffi::OsString;

use clap::{Parser, Subcommand};

/// The whole command line, for the binary and the Python package's `mfea-rl` script alike:
/// parses `args` (the program name first), runs the subcommand, and reports an error with its
/// chain and hint. Returns the exit status a shell expects.
pub fn main(args: impl IntoIterator<Item = OsString>) -> u8 {
    match Cli::parse_from(args).run() {
        Ok(()) => 0,
        Err(error) => {
            eprintln!("error: {}", failure_message(&error));
            // As a shell reports a process ended by the signal that stopped it.
            match error.downcast_ref::<mfea_rl::Error>() {
                Some(mfea_rl::Error::Interrupted { .. } | mfea_rl::Error::PipelineInterrupted { .. }) => {
                    mfea_rl::interrupt::exit_status()
                }
                _ => 1,
            }
        }
    }
}

/// An error as the command line reports it: its chain, then what to do in flags.
pub fn failure_message(error: &anyhow::Error) -> String {
    let hint = error.downcast_ref::<mfea_rl::Error>().and_then(hint).unwrap_or("");
    format!("{}{hint}", chain(error))
}

/// The error and each of its causes, `a: b: c`, leaving out a cause its message already says (an
/// I/O error's message quotes the operating system's, which is also its source).
fn chain(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let said = cause.to_string();
        if text.contains(&said) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&said);
    }
    text
}

/// Evolutionary multitask reinforcement learning (MFEA) with recorded, replayable logs.
#[derive(Debug, Parser)]
#[command(name = "mfea-rl", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Pipeline(pipeline::PipelineCommand),
    Plan(plan::PlanCommand),
    Evolve(evolve::EvolveCommand),
    Inspect(inspect::InspectCommand),
    Replay(replay::ReplayCommand),
    Render(render::RenderCommand),
    Analyse(analyse::AnalyseCommand),
    Export(export::ExportCommand),
    Simulate(simulate::SimulateCommand),
    Tensorboard(tensorboard::TensorboardCommand),
    Digest(digest::DigestCommand),
    Lineage(lineage::LineageCommand),
    Layout(layout::LayoutCommand),
    Bench(bench::BenchCommand),
    BenchBridge(bench_bridge::BenchBridgeCommand),
    BenchRecording(bench_recording::BenchRecordingCommand),
    BenchTraining(bench_training::BenchTrainingCommand),
    VerifyMath(verify_math::VerifyMathCommand),
}

/// What to do about an error, in the command line's terms: the flag that resolves it. The
/// library's messages stop before it (a library user has no flags).
fn hint(error: &mfea_rl::Error) -> Option<&'static str> {
    use mfea_rl::Error;
    Some(match error {
        Error::ForeignLog { .. } => "; move it away, use another --out, or pass --force to evolve it again",
        Error::WouldOverwrite { .. } => "; pass --force to overwrite it",
        Error::RunInUse { .. } => "; wait for it to finish, or use another --out",
        Error::ShardFromScheduler { .. } => "; give the shard as --shard I/N, or the count with --shards N",
        Error::InterruptedRunExists { .. } => {
            "; continue it with --resume, or pass --force to discard it and start over"
        }
        Error::DanglingLink { .. } => "; remove the link, or pass --force to replace it",
        Error::DamagedPartial { .. } => "; move it away, or pass --force to discard it and start over",
        Error::Interrupted { .. } => "; run the same command with --resume to continue",
        Error::ReplayOutputs { .. } => "; pass --force to write them again",
        Error::NotAnAnalysisFolder { .. } => {
            "; choose another --out, or pass --force to write beside what it holds"
        }
        _ => return None,
    })
}

impl Cli {
    pub fn run(self) -> anyhow::Result<()> {
        mfea_rl::learn::gradient::KernelLevel::from_env()?;
        match self.command {
            Command::Pipeline(command) => command.run(),
            Command::Plan(command) => command.run(),
            Command::Evolve(command) => command.run(),
            Command::Inspect(command) => command.run(),
            Command::Replay(command) => command.run(),
            Command::Render(command) => command.run(),
            Command::Analyse(command) => command.run(),
            Command::Export(command) => command.run(),
            Command::Simulate(command) => command.run(),
            Command::Tensorboard(command) => command.run(),
            Command::Digest(command) => command.run(),
            Command::Lineage(command) => command.run(),
            Command::Layout(command) => command.run(),
            Command::Bench(command) => command.run(),
            Command::BenchBridge(command) => command.run(),
            Command::BenchRecording(command) => command.run(),
            Command::BenchTraining(command) => command.run(),
            Command::VerifyMath(command) => command.run(),
        }
    }
}

/// "1 run", "2 runs" (`nouns` where the plural is not the noun and an s).
pub fn plural(n: u64, noun: &str, nouns: Option<&str>) -> String {
    match (n, nouns) {
        (1, _) => format!("1 {noun}"),
        (_, Some(nouns)) => format!("{n} {nouns}"),
        (_, None) => format!("{n} {noun}s"),
    }
}

/// The folder a file is in: where a command writes what it makes from the file by default
/// (`.` for a bare file name).
pub fn folder_of(path: &std::path::Path) -> std::path::PathBuf {
    mfea_rl::run_folder::folder_of(path).to_path_buf()
}
