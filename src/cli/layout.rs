//! `mfea-rl layout`: shows the unified search space for a list of tasks.

use clap::Args;
use mfea_rl::env::TaskSpec;
use mfea_rl::policy::{Activation, UnifiedLayout};

/// Show which genes of the unified genome feed which layer of each task's network, and |X^U|.
#[derive(Debug, Args)]
pub struct LayoutCommand {
    /// Tasks, e.g. cartpole:A acrobot:B "pendulum(max_torque=2.5)".
    #[arg(required = true)]
    tasks: Vec<String>,
    /// Hidden layer widths.
    #[arg(long, value_delimiter = ',', default_value = "16,16,16")]
    hidden: Vec<usize>,
    /// Leading layers that share one slot across tasks (L_sh).
    #[arg(long, default_value_t = 3)]
    shared_layers: usize,
}

impl LayoutCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let tasks = self.tasks.iter().map(|t| TaskSpec::parse(t)).collect::<Result<Vec<_>, _>>()?;
        let layout = UnifiedLayout::for_tasks(
            &tasks,
            &self.hidden,
            Activation::Relu,
            self.shared_layers,
            (-1.0, 1.0),
        )?;
        let names: Vec<String> = tasks.iter().map(TaskSpec::name).collect();
        print!("{}", layout.report(&names));
        Ok(())
    }
}
