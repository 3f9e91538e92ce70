//! The gradient learners' learning table: DQN on cartpole:A and acrobot:A and DDPG on
//! pendulum:A with the paper's settings (keras-rl's, as its authors configured them), 50,000
//! env steps, 5 seeds. For each run: the greedy test return over 250 fresh episodes after
//! training (episodes capped at 300 steps), and the first env step at which the periodic
//! greedy evaluation (50 episodes every 1,000 steps, the fitness protocol) reaches 295 / -100 /
//! -200.
//!
//!     cargo run --release --example learning_table

use mfea_rl::env::TaskSpec;
use mfea_rl::eval::{episode_seed, run_env_episode};
use mfea_rl::learn::train::{
    DdpgSettings, DqnSettings, GreedyEvaluation, TrainingObserver, TrainingSettings, train_ddpg, train_dqn,
};
use mfea_rl::policy::{Activation, NetworkShape};
use mfea_rl::rng::Purpose;

/// The first evaluation at or above the threshold.
struct FirstReach {
    threshold: f64,
    reached: Option<u64>,
}

impl TrainingObserver for FirstReach {
    fn evaluation(&mut self, e: &GreedyEvaluation) -> mfea_rl::Result<()> {
        if self.reached.is_none() && e.mean >= self.threshold {
            self.reached = Some(e.steps);
        }
        Ok(())
    }
}

fn main() -> mfea_rl::Result<()> {
    let settings =
        TrainingSettings { eval_every: Some(1_000), eval_episodes: 50, ..TrainingSettings::default() };
    println!("| task | learner | seed | test return (250 episodes) | first reaches | seconds |");
    println!("|---|---|---|---|---|---|");
    for (name, threshold) in [("cartpole:A", 295.0), ("acrobot:A", -100.0), ("pendulum:A", -200.0)] {
        let task = TaskSpec::parse(name)?;
        for seed in 0..5u64 {
            let mut watch = FirstReach { threshold, reached: None };
            let started = std::time::Instant::now();
            let (learner, trained) = match task.kind().discrete_actions() {
                Some(_) => {
                    ("dqn", train_dqn(&task, 0, seed, &settings, &DqnSettings::default(), &mut watch)?)
                }
                None => {
                    ("ddpg", train_ddpg(&task, 0, seed, &settings, &DdpgSettings::default(), &mut watch)?)
                }
            };
            let seconds = started.elapsed().as_secs_f64();
            let shape = NetworkShape::for_env(task.kind(), &settings.hidden, Activation::Relu)?;
            let mlp = trained.network.to_mlp(&shape);
            let test: f64 = (0..250u32)
                .map(|e| {
                    let seed = episode_seed(seed, Purpose::TestEpisode, 0, 0, e);
                    run_env_episode(task.env(), &mlp, e, seed, 300, &mut |_| {}).ret
                })
                .sum::<f64>()
                / 250.0;
            let reached = watch.reached.map_or("never".to_string(), |s| format!("{s} ({threshold})"));
            println!("| {name} | {learner} | {seed} | {test:.1} | {reached} | {seconds:.1} |");
        }
    }
    Ok(())
}
