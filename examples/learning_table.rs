//! The gradient learners' learning table: DQN on cartpole:A and acrobot:A and DDPG on
//! pendulum:A, 5 seeds, with the paper's settings (keras-rl's, as its authors configured them),
//! 50,000 env steps or as many as the argument says. For each run: the greedy test return over
//! 250 fresh episodes after training (episodes capped at 300 steps), and the first env step at
//! which the periodic greedy evaluation (50 episodes every 1,000 steps, the fitness protocol)
//! reaches 295 / -100 / -200. (`analysis/dql_learning_table.py` makes the same table from a
//! pipeline's outputs.)
//!
//!     cargo run --release --example learning_table [STEPS]

use mfea_rl::config::{AlgorithmSettings, Experiment, ExperimentSettings};
use mfea_rl::engine::{Event, Observer, execute};
use mfea_rl::eval::{episode_seed, run_env_episode};
use mfea_rl::learn::{GradientAlgorithm, GradientLearner, GradientSettings};
use mfea_rl::rng::Purpose;

/// The first evaluation at or above the threshold.
struct FirstReach {
    threshold: f64,
    reached: Option<u64>,
}

impl Observer for FirstReach {
    fn observe(&mut self, event: Event<'_>) -> mfea_rl::Result<()> {
        let Event::Generation(e) = event else { return Ok(()) };
        if self.reached.is_none() && e.best[0].fitness >= self.threshold {
            self.reached = Some(e.env_steps);
        }
        Ok(())
    }
}

/// The paper's settings for the task's learner, trained `steps` env steps.
fn settings(discrete: bool, steps: u64) -> GradientSettings {
    let name = if discrete { "dqn" } else { "ddpg" };
    let mut settings = GradientSettings::new(GradientAlgorithm::parse(name).expect("a learner"));
    settings.training.steps = steps;
    settings
}

fn main() -> mfea_rl::Result<()> {
    let steps = match std::env::args().nth(1) {
        None => 50_000,
        Some(arg) => arg.parse().ok().filter(|&n| n > 0).ok_or(mfea_rl::Error::InvalidSetting {
            name: "STEPS",
            value: arg,
            rule: "a whole number of env steps, at least 1",
        })?,
    };
    println!("| task | learner | seed | test return (250 episodes) | first reaches | seconds |");
    println!("|---|---|---|---|---|---|");
    for (name, threshold) in [("cartpole:A", 295.0), ("acrobot:A", -100.0), ("pendulum:A", -200.0)] {
        let task = mfea_rl::env::TaskSpec::parse(name)?;
        let gradient = settings(task.discrete_actions().is_some(), steps);
        let experiment = Experiment {
            name: "learning-table".into(),
            tasks: vec![task.clone()],
            settings: ExperimentSettings {
                algorithm: AlgorithmSettings::Gradient(gradient.clone()),
                ..ExperimentSettings::default()
            },
        };
        let evaluator = experiment.evaluator()?;
        for seed in 0..5u64 {
            let learner = GradientLearner::new(gradient.clone(), &evaluator, seed)?;
            let mut watch = FirstReach { threshold, reached: None };
            let started = std::time::Instant::now();
            let (state, _) = execute(&learner, None, &mut watch)?;
            let seconds = started.elapsed().as_secs_f64();
            let mlp = state.network().to_mlp(&evaluator.layout().tasks[0].shape);
            let test: f64 = (0..250u32)
                .map(|e| {
                    let seed = episode_seed(seed, Purpose::TestEpisode, 0, 0, e);
                    run_env_episode(task.env().expect("a built-in task"), &mlp, e, seed, 300, &mut |_| {}).ret
                })
                .sum::<f64>()
                / 250.0;
            let reached = watch.reached.map_or("never".to_string(), |s| format!("{s} ({threshold})"));
            let learner = gradient.algorithm.name();
            println!("| {name} | {learner} | {seed} | {test:.1} | {reached} | {seconds:.1} |");
        }
    }
    Ok(())
}
