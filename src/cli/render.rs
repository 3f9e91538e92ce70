//! `mfea-rl render`: an episode as an animated SVG.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use mfea_rl::env::TaskSpec;
use mfea_rl::fsutil::{Overwrite, write_whole};
use mfea_rl::render::{animate, episode_frames};
use mfea_rl::replay::{EpisodeChoice, read_episode, read_policies};
use mfea_rl::run_folder::{POLICIES, TRAJECTORIES};

use super::args::Quiet;

/// Draw an episode as Gymnasium's renderer does, into an animated SVG that plays in a browser:
/// a replayed test episode (from trajectories.parquet, or the run folder holding it), or a
/// policy of policies.json re-run from a reset seed.
#[derive(Debug, Args)]
pub struct RenderCommand {
    /// A run folder, its trajectories.parquet, or a policies.json (then --seed is needed).
    source: PathBuf,
    /// The task to draw [default: the file's first].
    #[arg(long)]
    task: Option<String>,
    /// The genome (trajectories: whose episode; policies.json: which policy) [default: the first
    /// of the task].
    #[arg(long)]
    genome: Option<u64>,
    /// Which test episode of trajectories.parquet.
    #[arg(long, default_value_t = 0)]
    episode: u32,
    /// With policies.json: the reset seed (a trajectories row's `episode_seed` gives the same
    /// episode).
    #[arg(long)]
    seed: Option<u64>,
    /// The folder to write <task>-genome<id>-episode<n>.svg into [default: the folder of the
    /// run drawn].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace an existing drawing.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
}

impl RenderCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let source = if self.source.is_dir() {
            let trajectories = self.source.join(TRAJECTORIES);
            let log = self.source.join(mfea_rl::run_folder::LOG);
            if !trajectories.exists() && log.exists() {
                let header = mfea_rl::log::read_header(&log)?;
                if let Some(task) = header.tasks.iter().find(|t| !t.has_episodes()) {
                    bail!(
                        "`{}` is a run of the function task `{}`, which has no episodes to render",
                        self.source.display(),
                        task.name()
                    );
                }
            }
            if !trajectories.exists() {
                bail!(
                    "`{}` has no {TRAJECTORIES} (run `mfea-rl replay` on it, or pass its {POLICIES} with --seed)",
                    self.source.display()
                );
            }
            mfea_rl::replay::check_current(&self.source)?;
            trajectories
        } else {
            self.source.clone()
        };
        let from_policies = source.extension().is_some_and(|e| e == "json");
        let (task_name, genome, label, frames) = if from_policies {
            let Some(seed) = self.seed else {
                bail!("--seed is needed to re-run a policy of {}", source.display())
            };
            let policies = read_policies(&source)?;
            let policy = policies
                .iter()
                .find(|p| {
                    self.task.as_ref().is_none_or(|t| *t == p.task)
                        && self.genome.is_none_or(|g| g == p.genome_id)
                })
                .with_context(|| {
                    let known: Vec<String> =
                        policies.iter().map(|p| format!("{} (genome {})", p.task, p.genome_id)).collect();
                    format!("`{}` has no such policy (it has: {})", source.display(), known.join(", "))
                })?;
            let task = parse_builtin(&policy.task)?;
            let Some(env) = task.env() else { bail!("{}: not a built-in environment", policy.task) };
            let frames = episode_frames(env, &policy.network, seed, policy.max_steps);
            (policy.task.clone(), policy.genome_id, format!("seed{seed}"), frames)
        } else {
            if self.seed.is_some() {
                bail!(
                    "--seed re-runs a policy of policies.json; a trajectories file holds its episodes' own seeds"
                );
            }
            let choice =
                EpisodeChoice { task: self.task.clone(), genome: self.genome, episode: self.episode };
            let episode = read_episode(&source, &choice)?;
            (episode.task, episode.genome_id, format!("episode{}", self.episode), episode.frames)
        };
        let task = parse_builtin(&task_name)?;
        let Some(env) = task.env() else { bail!("{task_name}: not a built-in environment") };
        let title = format!("{task_name}, genome {genome}");
        let svg = animate(env, &title, &frames)?;
        let name = format!(
            "{}-genome{genome}-{label}.svg",
            mfea_rl::run_folder::slug(&task_name).replace(['(', ')', ',', '=', ' '], "-")
        );
        // The run's folder: where its trajectories or policies are.
        let folder = match &self.out {
            Some(dir) => dir.clone(),
            None => super::folder_of(&source),
        };
        mfea_rl::fsutil::create_dir(&folder)?;
        let out = folder.join(name);
        let overwrite = if self.force { Overwrite::Replace } else { Overwrite::Refuse };
        write_whole(&out, svg.as_bytes(), overwrite)?;
        if !self.quiet.quiet {
            eprintln!(
                "{}: {} steps, return {}",
                out.display(),
                frames.len(),
                mfea_rl::vecmath::fixed(frames.last().map_or(0.0, |f| f.ret), 2)
            );
        }
        Ok(())
    }
}

/// A policy's task, refusing what cannot be drawn before parsing (a Gymnasium task would ask
/// Python for its spaces).
fn parse_builtin(task: &str) -> anyhow::Result<TaskSpec> {
    if task.starts_with("gymnasium") {
        bail!(
            "{task}: only built-in environments can be drawn (run it in Gymnasium with render_mode=\"human\")"
        );
    }
    Ok(TaskSpec::parse(task)?)
}
