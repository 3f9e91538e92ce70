//! Flags several subcommands share, defined once so that the same idea is the same flag
//! everywhere (the user guide's table of flags lists which command takes which).

use clap::Args;
use mfea_rl::shard::{Placement, ShardRequest, process_env};

/// `--quiet`.
#[derive(Debug, Clone, Copy, Args)]
pub struct Quiet {
    /// Print no progress and no summaries (warnings and errors still).
    #[arg(long)]
    pub quiet: bool,
}

/// `--experiment` and `--run`: a part of a pipeline.
#[derive(Debug, Clone, Args)]
pub struct Selection {
    /// Only this experiment (repeatable).
    #[arg(long = "experiment", value_name = "NAME")]
    pub experiments: Vec<String>,
    /// Only this run index (repeatable).
    #[arg(long = "run", value_name = "N")]
    pub runs: Vec<u32>,
}

/// `--shard` and `--shards`: a share of the work, given or read from the scheduler.
#[derive(Debug, Clone, Args)]
pub struct Sharding {
    /// Run only shard I of N (I from 0; the k-th item belongs to shard k mod N), or `auto`: the
    /// shard from the scheduler's array variables (Slurm, Kubernetes Indexed Job, AWS Batch).
    #[arg(long, value_name = "I/N|auto")]
    pub shard: Option<String>,
    /// The shard count with `--shard auto` where the scheduler gives none (a Kubernetes Indexed
    /// Job; or set MFEA_RL_SHARDS), checked against the scheduler's where it gives one.
    #[arg(long, value_name = "N", requires = "shard", value_parser = clap::value_parser!(u32).range(1..))]
    pub shards: Option<u32>,
}

impl Sharding {
    /// Where this process runs: the shard given, or the scheduler's.
    pub fn placement(&self) -> mfea_rl::Result<Placement> {
        ShardRequest::parse(self.shard.as_deref(), self.shards.map(|n| n as usize))?.resolve(&process_env)
    }
}

/// Lists given as repeated values, as comma-separated ones, or both (`--tasks a,b --tasks c`).
/// A comma inside parentheses belongs to a task's parameters (`pendulum:A(g=9,m=2)`), not the list.
pub fn split_list(values: &[String]) -> Vec<String> {
    let mut items = Vec::new();
    for value in values {
        let (mut depth, mut start) = (0i32, 0);
        for (i, c) in value.char_indices() {
            match c {
                '(' => depth += 1,
                ')' => depth -= 1,
                ',' if depth == 0 => {
                    items.push(value[start..i].trim().to_string());
                    start = i + 1;
                }
                _ => {}
            }
        }
        items.push(value[start..].trim().to_string());
    }
    items.retain(|s| !s.is_empty());
    items
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_split_at_commas_outside_parentheses() {
        let given = ["cartpole:A,acrobot:A".to_string(), "pendulum:A(g=9,m=2)".to_string()];
        assert_eq!(split_list(&given), ["cartpole:A", "acrobot:A", "pendulum:A(g=9,m=2)"]);
        assert_eq!(split_list(&["a, b,".to_string()]), ["a", "b"]);
    }
}
