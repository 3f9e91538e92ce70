//! `mfea-rl export`: policies as ONNX models or safetensors, for other tools.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use mfea_rl::export::{Arithmetic, ExportFormat, ExportOptions, policies_at, write_all};
use mfea_rl::fsutil::Overwrite;

use super::args::{Quiet, split_list};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// An ONNX model per policy: the network and its action rule.
    Onnx,
    /// A safetensors file per policy: the layers' weights and biases.
    Safetensors,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Sums {
    /// One Gemm per layer: standard; the runtime's order of summation.
    Gemm,
    /// mfea-rl's order as Mul and Add nodes: outputs bit for bit mfea-rl's.
    Sequential,
}

/// Export policies for other tools: each as an ONNX model (input `obs`, outputs `output` and
/// `action`) or as safetensors weights, named `<task>.genome-<id>.<format>`, with the task,
/// genome, log fingerprint and observation and action layouts in the file's metadata.
#[derive(Debug, Args)]
pub struct ExportCommand {
    /// A run folder (the policies its replay selected), a policies.json, or an evolve.mcap (each
    /// task's final best, or --genome).
    path: PathBuf,
    #[arg(long, value_enum, default_value = "onnx")]
    format: Format,
    /// This genome of the log (on its skill factor) instead of the selected policies.
    #[arg(long)]
    genome: Option<u64>,
    /// ONNX: each layer as one Gemm, or as mfea-rl's own sequence of products and sums (every
    /// output then equals mfea-rl's bit for bit, which chaotic environments need to reproduce a
    /// return).
    #[arg(long, value_enum, default_value = "gemm")]
    arithmetic: Sums,
    /// Only the policies of these tasks (repeatable, or comma-separated).
    #[arg(long = "task", value_name = "TASK")]
    tasks: Vec<String>,
    /// The folder the files go into [default: `export` in the run's folder].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace existing files.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
}

impl ExportCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let format = match self.format {
            Format::Onnx => ExportFormat::Onnx,
            Format::Safetensors => ExportFormat::Safetensors,
        };
        let overwrite = if self.force { Overwrite::Replace } else { Overwrite::Refuse };
        let arithmetic = match self.arithmetic {
            Sums::Gemm => Arithmetic::Gemm,
            Sums::Sequential => Arithmetic::Sequential,
        };
        let options = ExportOptions {
            format,
            genome: self.genome,
            tasks: split_list(&self.tasks),
            arithmetic,
            overwrite,
        };
        let policies = policies_at(&self.path, &options)?;
        let out = match self.out {
            Some(dir) => dir,
            None if self.path.is_dir() => self.path.join("export"),
            None => super::folder_of(&self.path).join("export"),
        };
        let written = write_all(&policies, &out, &options)?;
        if !self.quiet.quiet {
            for (policy, path) in policies.iter().zip(&written) {
                eprintln!("{}: {} genome {}", path.display(), policy.task, policy.genome_id);
            }
        }
        Ok(())
    }
}
