//! Flags several subcommands share, defined once so that the same idea is the same flag
//! everywhere (the user guide's table of flags lists which command takes which).

use clap::Args;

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
