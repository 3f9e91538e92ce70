//! `mfea-rl bench`: the evaluation benchmark (see `mfea_rl::bench`).

use clap::Args;
use mfea_rl::bench::{BenchSettings, Population, run};
use mfea_rl::env::TaskSpec;
use mfea_rl::policy::Activation;

/// Measure fitness-evaluation speed (env steps per second, network included) for every engine
/// side by side, on one thread and on all cores. Build with --release.
#[derive(Debug, Args)]
pub struct BenchCommand {
    /// Tasks to measure, each alone.
    #[arg(long, num_args = 1.., default_values = ["cartpole:A", "acrobot:A", "pendulum:A"])]
    tasks: Vec<String>,
    /// Random genomes per task.
    #[arg(long, default_value_t = 100, value_parser = at_least_one)]
    genomes: usize,
    /// Episodes per genome.
    #[arg(long, default_value_t = 50, value_parser = at_least_one_u32)]
    episodes: u32,
    /// Episode cap on top of each environment's time limit.
    #[arg(long, default_value_t = 300, value_parser = at_least_one_u32)]
    max_steps: u32,
    /// Hidden layer widths.
    #[arg(long, value_delimiter = ',', default_value = "16,16,16")]
    hidden: Vec<usize>,
    /// Hidden activation: relu or tanh.
    #[arg(long, default_value = "relu")]
    activation: String,
    /// Timed repetitions per configuration (each at least 0.1 s: a short evaluation is run
    /// back to back); the fastest is reported, as seconds per evaluation.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeat: usize,
    /// Engines to measure (scalar, lockstep-portable, lockstep-sse2, lockstep-avx2,
    /// lockstep-avx512, and the best of them with libm's physics one value at a time, such as
    /// lockstep-avx2-libm); all that this CPU has by default.
    #[arg(long, num_args = 1.., value_delimiter = ',')]
    engines: Vec<String>,
    /// Seed of the random genomes and their episodes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Measure the final population of this evolve log instead of random genomes, each member
    /// on its own task with its run's network: the steady state, where episodes run to the cap.
    /// Its tasks, network and population replace --tasks, --genomes, --hidden and --activation.
    #[arg(long, value_name = "LOG", conflicts_with_all = ["tasks", "genomes", "hidden", "activation"])]
    population_from: Option<std::path::PathBuf>,
    /// Hidden layers of the networks whose forward throughput is measured after the episodes
    /// (`64x64` is two layers of 64), each on cartpole's 4 and LunarLander's 8 inputs.
    #[arg(long, num_args = 1.., value_delimiter = ',', default_values = ["16x16x16", "64x64", "256x256"])]
    networks: Vec<String>,
}

/// A count of at least 1 (checked by clap, before anything is printed).
pub(super) fn at_least_one(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("must be a whole number of at least 1, got `{text}`")),
    }
}

pub(super) fn at_least_one_u64(text: &str) -> Result<u64, String> {
    at_least_one(text).map(|n| n as u64)
}

fn at_least_one_u32(text: &str) -> Result<u32, String> {
    at_least_one(text)
        .and_then(|n| u32::try_from(n).map_err(|_| format!("must be at most {}, got `{text}`", u32::MAX)))
}

/// The final population of the evolve log at `path`, members on their skill factors.
fn final_population(path: &std::path::Path) -> anyhow::Result<Population> {
    let log = mfea_rl::log::read_log(path)?;
    let header = &log.header;
    if let Some(task) = header.tasks.iter().find(|t| t.gym().is_some() || !t.has_episodes()) {
        anyhow::bail!(
            "--population-from {}: task {} is not a built-in environment (bench measures those; bench-bridge measures Gymnasium tasks)",
            path.display(),
            task.name()
        );
    }
    if header.settings.mfea().is_none() || header.settings.hybrid().is_some() {
        anyhow::bail!(
            "--population-from {}: a {} run has no evolved population of genes (its policies are learned weights)",
            path.display(),
            header.settings.algorithm_name()
        );
    }
    let last = log.generations.last().ok_or_else(|| {
        anyhow::anyhow!("--population-from {}: the log has no complete generation", path.display())
    })?;
    let members = last
        .survivors
        .iter()
        .map(|s| {
            let genome = log.genome(s.genome_id).ok_or_else(|| {
                anyhow::anyhow!(
                    "--population-from {}: survivor {} has no genome record",
                    path.display(),
                    s.genome_id
                )
            })?;
            Ok((genome.genes.clone(), s.skill_factor))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(Population { tasks: header.tasks.clone(), layout: header.experiment().layout()?, members })
}

impl BenchCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let settings = BenchSettings {
            tasks: super::args::split_list(&self.tasks)
                .iter()
                .map(|t| TaskSpec::parse(t))
                .collect::<Result<_, _>>()?,
            genomes: self.genomes,
            episodes: self.episodes,
            max_steps: self.max_steps,
            hidden: self.hidden,
            activation: Activation::parse(&self.activation)?,
            repeat: self.repeat,
            seed: self.seed,
            engines: self.engines,
            population: self.population_from.as_deref().map(final_population).transpose()?,
        };
        if cfg!(debug_assertions) {
            eprintln!("warning: a debug build; measure with `cargo run --release -- bench`");
        }
        println!(
            "{:<22} {:<18} {:>7} {:>12} {:>9} {:>12}",
            "task", "engine", "threads", "env steps", "seconds", "M steps/s"
        );
        run(&settings, &mut |row| {
            println!(
                "{:<22} {:<18} {:>7} {:>12} {:>9.4} {:>12.2}",
                row.task,
                row.engine,
                row.threads,
                row.env_steps,
                row.seconds,
                row.steps_per_second() / 1e6
            );
        })?;
        let networks = self
            .networks
            .iter()
            .map(|text| {
                let hidden: Option<Vec<usize>> = text.split('x').map(|w| w.trim().parse().ok()).collect();
                match hidden {
                    Some(hidden) if hidden.iter().all(|&w| (1..=4096).contains(&w)) => Ok(hidden),
                    _ => {
                        Err(anyhow::anyhow!("--networks: `{text}` is not widths like 64x64 (each 1 to 4096)"))
                    }
                }
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        // Outputs: cartpole's 2 actions, LunarLander's 4.
        let shapes: Vec<(usize, Vec<usize>, usize)> =
            networks.iter().flat_map(|h| [(4, h.clone(), 2), (8, h.clone(), 4)]).collect();
        let peak = mfea_rl::bench::mul_add_peak(1.0);
        println!();
        println!("peak of separate f32 multiplies and adds (no FMA), one thread: {peak:.1} GFLOP/s");
        println!(
            "{:<8} {:<14} {:>8} {:<10} {:>14} {:>9} {:>8}",
            "inputs", "hidden", "outputs", "kernel", "M passes/s", "GFLOP/s", "of peak"
        );
        mfea_rl::bench::forward_throughput(&shapes, 1.0, &mut |row| {
            let hidden: Vec<String> = row.hidden.iter().map(|w| w.to_string()).collect();
            println!(
                "{:<8} {:<14} {:>8} {:<10} {:>14.2} {:>9.1} {:>7.0}%",
                row.inputs,
                hidden.join("x"),
                row.outputs,
                row.kernel,
                row.passes_per_second / 1e6,
                row.gflops,
                100.0 * row.gflops / peak
            );
        })?;
        Ok(())
    }
}
