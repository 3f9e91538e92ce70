//! Pipeline files: the shipped ones parse, and every kind of mistake gets a message naming the
//! file, the line and the key.

use std::path::Path;

use mfea_rl::config::Pipeline;
use mfea_rl::mfea::Algorithm;

fn error_of(text: &str) -> String {
    match Pipeline::parse(Path::new("bad.toml"), text.to_string()) {
        Ok(_) => panic!("parsed:\n{text}"),
        Err(e) => e.to_string(),
    }
}

const HEAD: &str = "name = \"p\"\nseed = 1\n";

/// An experiment block with `line` added after its tasks (line 6 of the file).
fn with_experiment_line(line: &str) -> String {
    format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\n{line}\n")
}

#[test]
fn malformed_pipelines_are_reported_with_file_line_and_key() {
    let cases: Vec<(String, &str)> = vec![
        ("name = \"p\"\nseed = \n".into(), "bad.toml line 2: "),
        (format!("{HEAD}population = 4\n"), "bad.toml line 3: unknown key `population`"),
        (
            format!("{HEAD}[defaults]\npopulaton = 4\n"),
            "bad.toml line 4: unknown key `populaton`; did you mean `population`? (at `populaton = 4`)",
        ),
        (
            with_experiment_line("foo = 1"),
            "bad.toml line 6: unknown key `foo` (the user guide's settings tables list every key)",
        ),
        (
            with_experiment_line("population = \"abc\""),
            "bad.toml line 6: invalid type: a string \"abc\", expected a whole number",
        ),
        (
            with_experiment_line("population = 0"),
            "bad.toml line 6: `population` must be an integer from 2 to 100000, got 0",
        ),
        (
            with_experiment_line("population = -4"),
            "bad.toml line 6: `population` must be an integer from 2 to 100000, got -4",
        ),
        (
            with_experiment_line("population = 7"),
            "bad.toml line 4: `experiment` `e`: setting `population` must be an even number",
        ),
        (with_experiment_line("rmp = 1.5"), "bad.toml line 6: `rmp` must be a number in [0, 1], got 1.5"),
        (with_experiment_line("rmp = nan"), "bad.toml line 6: `rmp` must be a number in [0, 1], got NaN"),
        (with_experiment_line("rmp = -0.1"), "`rmp` must be a number in [0, 1], got -0.1"),
        (
            with_experiment_line("pm_prob = 2.0"),
            "bad.toml line 6: `pm_prob` must be a number in [0, 1], got 2",
        ),
        (
            with_experiment_line("sbx_eta = inf"),
            "bad.toml line 6: `sbx_eta` must be a number in [0, 1000], got inf",
        ),
        (
            with_experiment_line("episodes = 0"),
            "bad.toml line 6: `episodes` must be an integer from 1 to 100000, got 0",
        ),
        (
            with_experiment_line("episodes = 100000000000"),
            "`episodes` must be an integer from 1 to 100000, got 100000000000",
        ),
        (
            with_experiment_line("hidden = [16, 0]"),
            "bad.toml line 6: `hidden` layer widths must be from 1 to 4096, got 0",
        ),
        (
            with_experiment_line("shared_layers = 9"),
            "bad.toml line 6: `shared_layers` must be at most the number of layers (4: 3 hidden and the output), got 9",
        ),
        (
            with_experiment_line("activation = \"sigmoid\""),
            "bad.toml line 6: `activation` must be one of relu, tanh, got `sigmoid`",
        ),
        (
            with_experiment_line("selection = \"tournament\""),
            "`selection` must be one of global, per_task, got `tournament`",
        ),
        (
            with_experiment_line("operators = \"nsga2\""),
            "`operators` must be one of mfea, ddmtolab, got `nsga2`",
        ),
        (
            two_task_experiment("algorithm = \"mfea2\"\noperators = \"ddmtolab\""),
            "setting `operators` must be mfea (ddmtolab goes with algorithm mfea only), got ddmtolab",
        ),
        (
            with_experiment_line("initial_evaluation = \"some\""),
            "`initial_evaluation` must be one of paper, all",
        ),
        (
            with_experiment_line("weight_range = [1.0, -1.0]"),
            "`weight_range` must be [lo, hi] with lo < hi, both finite and within f32's range",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = []\n"),
            "bad.toml line 5: `tasks` must list at least one task",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpol:A\"]\n"),
            "bad.toml line 5: task: unknown environment `cartpol`; did you mean `cartpole`? (the forms of a task: ENV[:PRESET][(NAME=VALUE, ...)] with ENV one of cartpole, acrobot, pendulum, mountaincar, mountaincar_continuous; cec17:PROBLEM:TASK, a CEC 2017 function; gymnasium:ID in a pipeline file, a Gymnasium task)",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:Z\"]\n"),
            "task: unknown preset `Z` for cartpole",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole(length=nan)\"]\n"),
            "cartpole parameter `length` must be a number in [0.01, 100], got NaN",
        ),
        (
            format!(
                "{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\n  \"cartpole:A\",\n  {{ env = \"cartpole\", length = -1 }},\n]\n"
            ),
            "bad.toml line 7: task: cartpole parameter `length` must be a number in [0.01, 100], got -1",
        ),
        (
            format!(
                "{HEAD}[[experiment]]\nname = \"e\"\ntasks = [{{ env = \"pendulum\", max_torque = \"big\" }}]\n"
            ),
            "task: parameter `max_torque` must be a number, got a string",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [{{ length = 0.5 }}]\n"),
            "a task table needs `env =",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\", \"cartpole:A\"]\n"),
            "task `cartpole:A` is listed twice",
        ),
        (
            format!(
                "{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\n[[experiment]]\nname = \"e\"\ntasks = [\"acrobot:A\"]\n"
            ),
            "bad.toml line 7: `name` `e` is used by an earlier experiment",
        ),
        (
            format!("{HEAD}[[experiment]]\nname = \"a/b\"\ntasks = [\"cartpole:A\"]\n"),
            "bad.toml line 4: `name` must be 1 to 100 letters",
        ),
        (HEAD.to_string(), "bad.toml line 1: no `[[experiment]]`"),
        ("seed = 1\n[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\n".into(), "missing field `name`"),
        (
            "name = \"p\"\nseed = -1\n[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\n".into(),
            "bad.toml line 2: `seed` must be a non-negative integer, got -1",
        ),
    ];
    for (text, expected) in cases {
        let message = error_of(&text);
        assert!(message.contains(expected), "for:\n{text}\nexpected: {expected}\ngot: {message}");
    }
}

#[test]
fn defaults_apply_and_experiments_override_them() {
    let text = format!(
        "{HEAD}[defaults]\npopulation = 20\nrmp = 0.1\nhidden = [8, 8]\nshared_layers = 2\n\
         [[experiment]]\nname = \"a\"\ntasks = [\"cartpole:A\", {{ env = \"acrobot\", preset = \"B\", dt = 0.1 }}]\n\
         [[experiment]]\nname = \"b\"\ntasks = [\"pendulum:D\"]\nrmp = 0.9\nruns = 2\n"
    );
    let pipeline = Pipeline::parse(Path::new("ok.toml"), text).unwrap();
    let (a, b) = (&pipeline.experiments[0], &pipeline.experiments[1]);
    assert_eq!(
        (a.settings.mfea().unwrap().population, a.settings.mfea().unwrap().rmp, a.settings.runs),
        (20, 0.1, 5)
    );
    assert_eq!(
        (b.settings.mfea().unwrap().population, b.settings.mfea().unwrap().rmp, b.settings.runs),
        (20, 0.9, 2)
    );
    assert_eq!(a.settings.hidden, [8, 8]);
    assert_eq!(a.tasks[1].name(), "acrobot:B(dt=0.1)");
    assert_eq!(a.layout().unwrap().dimension, 56 + 72 + (18 + 27));
    assert_ne!(a.run_seed(1, 0), a.run_seed(1, 1));
    assert_ne!(a.run_seed(1, 0), b.run_seed(1, 0));
}

#[test]
fn the_shipped_pipelines_parse() {
    // Through the binary, with the outside-tools venv's Python: a pipeline of Gymnasium tasks
    // (pipelines/mujoco.toml) asks Python for their spaces as it is read.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines");
    let mut parsed = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let planned = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
                .args(["plan", "--shards", "1", path.to_str().unwrap()])
                .env("MFEA_RL_PYTHON", crate::common::outside_python())
                .output()
                .unwrap();
            assert!(planned.status.success(), "{}: {}", path.display(), crate::common::stderr(&planned));
            parsed += 1;
        }
    }
    assert!(parsed >= 10);
}

/// An experiment over two tasks with `lines` after its tasks (from line 6 of the file).
fn two_task_experiment(lines: &str) -> String {
    format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\", \"acrobot:A\"]\n{lines}\n")
}

#[test]
fn algorithm_keys_are_checked_against_the_algorithm_and_the_tasks() {
    let cases: Vec<(String, &str)> = vec![
        (
            two_task_experiment("algorithm = \"mfea3\""),
            "bad.toml line 6: `algorithm` must be one of mfea, mfea2, amfea, sequential-transfer, mfea-dql, dqn, ddpg, dql-transfer, multitask-dql, got `mfea3`",
        ),
        (
            two_task_experiment("freeze = false"),
            "bad.toml line 6: `freeze` applies to algorithms sequential-transfer and dql-transfer only; experiment `e` runs mfea",
        ),
        (
            two_task_experiment("algorithm = \"mfea2\"\nrmp_raise = 0.1"),
            "bad.toml line 7: `rmp_raise` applies to algorithm amfea only; experiment `e` runs mfea2",
        ),
        (
            two_task_experiment("algorithm = \"amfea\"\nrmp_bounds = [0.5, 0.2]"),
            "bad.toml line 7: `rmp_bounds` must be [min, max] with 0 <= min <= max <= 1, got [0.5, 0.2]",
        ),
        (
            two_task_experiment("algorithm = \"amfea\"\nrmp_bounds = [0.4, 0.9]"),
            "`e`: setting `rmp` must be within rmp_bounds with algorithm amfea, got 0.3",
        ),
        (
            two_task_experiment("algorithm = \"amfea\"\nrmp_lower = nan"),
            "bad.toml line 7: `rmp_lower` must be a number in [0, 1], got NaN",
        ),
        (
            two_task_experiment("algorithm = \"amfea\"\nshared_layers = 0"),
            "setting `shared_layers` must be at least 1 with algorithm amfea, got 0",
        ),
        (
            two_task_experiment("algorithm = \"sequential-transfer\"\nsource = \"pendulum:A\""),
            "bad.toml line 7: `source` `pendulum:A` is not a task of `e` (cartpole:A, acrobot:A)",
        ),
        (
            two_task_experiment("algorithm = \"sequential-transfer\"\nsource = \"pendulum:Z\""),
            "bad.toml line 7: `source` unknown preset",
        ),
        (
            two_task_experiment("algorithm = \"sequential-transfer\"\nsource_share = 1.0"),
            "bad.toml line 7: `source_share` must be a number strictly between 0 and 1, got 1",
        ),
        (
            two_task_experiment("algorithm = \"sequential-transfer\"\nselection = \"per_task\""),
            "setting `selection` must be global with algorithm sequential-transfer, got per_task",
        ),
        (
            format!(
                "{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\nalgorithm = \"sequential-transfer\"\n"
            ),
            "setting `tasks` must be at least 2 with algorithm sequential-transfer, got 1",
        ),
        (
            two_task_experiment("algorithm = \"sequential-transfer\"\npopulation = 4\ngenerations = 1"),
            "enough for the source and every target to get at least one generation",
        ),
    ];
    for (text, expected) in cases {
        let message = error_of(&text);
        assert!(message.contains(expected), "for:\n{text}\nexpected: {expected}\ngot: {message}");
    }
}

#[test]
fn algorithm_options_in_defaults_reach_the_experiments_that_use_them() {
    let text = format!(
        "{HEAD}[defaults]\nrmp_lower = 0.02\nsource = \"acrobot:A\"\nfreeze = false\n\
         [[experiment]]\nname = \"adaptive\"\ntasks = [\"cartpole:A\", \"acrobot:A\"]\nalgorithm = \"amfea\"\n\
         [[experiment]]\nname = \"sequential\"\ntasks = [\"cartpole:A\", \"acrobot:A\"]\nalgorithm = \"sequential-transfer\"\n\
         [[experiment]]\nname = \"plain\"\ntasks = [\"cartpole:A\", \"pendulum:A\"]\n"
    );
    let pipeline = Pipeline::parse(Path::new("ok.toml"), text).unwrap();
    let [adaptive, sequential, plain] = &pipeline.experiments[..] else { panic!("three experiments") };
    let Algorithm::Amfea(amfea) = adaptive.settings.mfea().unwrap().algorithm else { panic!("amfea") };
    assert_eq!(amfea.lower, 0.02);
    let Algorithm::SequentialTransfer(options) = sequential.settings.mfea().unwrap().algorithm else {
        panic!("sequential")
    };
    assert_eq!((options.source, options.freeze), (1, false));
    // `source` names a task `plain` does not have, but `plain` does not use it.
    assert_eq!(plain.settings.mfea().unwrap().algorithm.name(), "mfea");
}

#[test]
fn the_budget_is_generations_or_max_evaluations_and_at_least_one_generation() {
    let cases: Vec<(String, &str)> = vec![
        (
            with_experiment_line("generations = 10\nmax_evaluations = 1000"),
            "bad.toml line 7: `max_evaluations` and `generations` are two ways to set the budget: set one of them",
        ),
        (
            with_experiment_line("max_evaluations = 150"),
            "setting `max_evaluations` must be at least one generation after the initial population: the initial evaluations plus `population`, got 150",
        ),
        (
            with_experiment_line("hidden = []"),
            "bad.toml line 6: `hidden` = [] makes 1 layer(s) (the hidden ones and the output), fewer than the default `shared_layers` = 3; set `shared_layers` to at most 1",
        ),
        (
            format!(
                "{HEAD}[defaults]\nhidden = [8]\n[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\nshared_layers = 3\n"
            ),
            "bad.toml line 4: `hidden` = [8] makes 2 layer(s) (the hidden ones and the output), fewer than `shared_layers` = 3",
        ),
    ];
    for (text, expected) in cases {
        let message = error_of(&text);
        assert!(message.contains(expected), "for:\n{text}\nexpected: {expected}\ngot: {message}");
    }
    // A table's budget replaces the one it inherits.
    let text = format!(
        "{HEAD}[defaults]\ngenerations = 15\n[[experiment]]\nname = \"e\"\ntasks = [\"cartpole:A\"]\nmax_evaluations = 1000\n\
         [[experiment]]\nname = \"f\"\ntasks = [\"cartpole:A\"]\n"
    );
    let pipeline = Pipeline::parse(Path::new("ok.toml"), text).unwrap();
    let (e, f) = (&pipeline.experiments[0], &pipeline.experiments[1]);
    assert_eq!(e.settings.mfea().unwrap().max_evaluations, Some(1000));
    assert_eq!(
        e.settings.mfea().unwrap().generation_limit(1),
        9,
        "(1000 - 100 initial) / 100 per generation"
    );
    assert_eq!(
        (f.settings.mfea().unwrap().max_evaluations, f.settings.mfea().unwrap().generation_limit(1)),
        (None, 15)
    );
}

#[test]
fn gradient_learner_keys_are_checked_against_the_learner_the_task_and_the_algorithm() {
    let dqn = |lines: &str| with_experiment_line(&format!("algorithm = \"dqn\"\n{lines}"));
    let cases: Vec<(String, &str)> = vec![
        (
            format!("{HEAD}[[experiment]]\nname = \"e\"\ntasks = [\"pendulum:A\"]\nalgorithm = \"dqn\"\n"),
            "`e`: `dqn` learns tasks with discrete actions, and pendulum:A has continuous ones: use `ddpg` for it",
        ),
        (two_task_experiment("algorithm = \"dqn\""), "one task per experiment with a gradient learner"),
        (
            dqn("population = 10"),
            "bad.toml line 7: `population` applies to algorithms mfea, mfea2, amfea, sequential-transfer and mfea-dql only; experiment `e` runs dqn",
        ),
        (
            dqn("clipnorm = 1.0"),
            "bad.toml line 7: `clipnorm` applies to algorithms mfea-dql, ddpg, dql-transfer and multitask-dql only; experiment `e` runs dqn",
        ),
        (
            with_experiment_line("algorithm = \"ddpg\"\ndouble_dqn = false")
                .replace("cartpole:A", "pendulum:A"),
            "bad.toml line 7: `double_dqn` applies to algorithms mfea-dql, dqn, dql-transfer and multitask-dql only; experiment `e` runs ddpg",
        ),
        (
            with_experiment_line("steps = 100"),
            "bad.toml line 6: `steps` applies to algorithms dqn, ddpg and multitask-dql only; experiment `e` runs mfea",
        ),
        (
            with_experiment_line("learning_rate = 0.01"),
            "bad.toml line 6: `learning_rate` applies to algorithms mfea-dql, dqn, ddpg, dql-transfer and multitask-dql only; experiment `e` runs mfea",
        ),
        (
            dqn("epsilon = [1.0, 0.1]"),
            "bad.toml line 7: `epsilon` applies to exploration epsilon_greedy only",
        ),
        (
            dqn("exploration = \"softmax\""),
            "`exploration` must be one of boltzmann, epsilon_greedy, got `softmax`",
        ),
        (
            dqn("target_update = 1.5"),
            "`target_update` must be a soft rate in (0, 1) or a whole number of updates from 1 to 1e9, got 1.5",
        ),
        (dqn("learning_rate = 0.0"), "`learning_rate` must be a number in (0, 1], got 0"),
        (dqn("learning_rate = nan"), "`learning_rate` must be a number in (0, 1], got NaN"),
        (dqn("batch = 0"), "`batch` must be an integer from 1 to 65536, got 0"),
        (dqn("steps = 0"), "`steps` must be an integer from 1 to 1000000000, got 0"),
        (
            dqn("activation = \"tanh\""),
            "setting `activation` must be relu (the gradient learners' networks are ReLU networks)",
        ),
        (
            dqn("source_steps = 10"),
            "bad.toml line 7: `source_steps` applies to algorithm dql-transfer only; experiment `e` runs dqn",
        ),
        (
            two_task_experiment("algorithm = \"dql-transfer\"\nsteps = 100"),
            "bad.toml line 7: `steps` does not apply to algorithm dql-transfer (experiment `e`): set `source_steps` and `target_steps`, the budgets of its phases",
        ),
        (
            two_task_experiment("algorithm = \"dql-transfer\"\nsource = \"pendulum:A\""),
            "`source` `pendulum:A` is not a task of `e` (cartpole:A, acrobot:A)",
        ),
        (
            two_task_experiment("algorithm = \"dql-transfer\"\ntransfer_layers = 5"),
            "`transfer_layers` must be an integer from 0 to 4, got 5",
        ),
        (
            two_task_experiment("algorithm = \"dql-transfer\"\nrmp = 0.5"),
            "`rmp` applies to algorithms mfea, mfea2, amfea, sequential-transfer and mfea-dql only; experiment `e` runs dql-transfer",
        ),
        (
            with_experiment_line("algorithm = \"dql-transfer\""),
            "setting `tasks` must be at least 2 with algorithm dql-transfer, got 1",
        ),
    ];
    for (text, expected) in cases {
        let message = error_of(&text);
        assert!(message.contains(expected), "for:\n{text}\nexpected: {expected}\ngot: {message}");
    }
}

#[test]
fn learner_options_in_defaults_reach_the_learners_that_use_them() {
    use mfea_rl::learn::GradientAlgorithm;
    use mfea_rl::learn::gradient::{DiscreteExploration, TargetUpdate};
    let text = format!(
        "{HEAD}[defaults]\nsteps = 20000\nlearning_rate = 0.0005\ndouble_dqn = false\nclipnorm = inf\npopulation = 10\n\
         [[experiment]]\nname = \"dqn\"\ntasks = [\"cartpole:A\"]\nalgorithm = \"dqn\"\nexploration = \"epsilon_greedy\"\nepsilon = [0.5, 0.01]\ntarget_update = 250\n\
         [[experiment]]\nname = \"ddpg\"\ntasks = [\"pendulum:A\"]\nalgorithm = \"ddpg\"\n\
         [[experiment]]\nname = \"evolved\"\ntasks = [\"cartpole:A\"]\n"
    );
    let pipeline = Pipeline::parse(Path::new("ok.toml"), text).unwrap();
    let [dqn, ddpg, evolved] = &pipeline.experiments[..] else { panic!("three experiments") };
    let dqn = dqn.settings.gradient().unwrap();
    assert_eq!((dqn.training.steps, dqn.training.memory), (20_000, 50_000));
    let GradientAlgorithm::Dqn(options) = &dqn.algorithm else { panic!("dqn") };
    assert_eq!((options.update.adam.learning_rate, options.update.double), (0.0005, false));
    assert_eq!(options.update.target, TargetUpdate::Hard(250));
    assert_eq!(
        options.exploration,
        DiscreteExploration::EpsilonGreedy { start: 0.5, end: 0.01, steps: 10_000 }
    );
    // DDPG keeps its own memory default and takes the shared keys, and `double_dqn` (DQN's) is
    // left to the experiments it fits.
    let ddpg = ddpg.settings.gradient().unwrap();
    assert_eq!((ddpg.training.steps, ddpg.training.memory), (20_000, 100_000));
    let GradientAlgorithm::Ddpg(options) = &ddpg.algorithm else { panic!("ddpg") };
    assert_eq!(
        (options.update.actor_adam.learning_rate, options.update.critic_adam.clipnorm),
        (0.0005, None)
    );
    assert_eq!((evolved.settings.gradient(), evolved.settings.mfea().unwrap().population), (None, 10));
}

#[test]
fn dql_transfer_takes_each_learners_keys_and_its_own() {
    use mfea_rl::learn::GradientAlgorithm;
    use mfea_rl::learn::gradient::TargetUpdate;
    let text = format!(
        "{HEAD}[defaults]\nshared_layers = 2\nlearning_rate = 0.002\n[[experiment]]\nname = \"t\"\n\
         tasks = [\"cartpole:A\", \"pendulum:B\", \"acrobot:A\"]\nalgorithm = \"dql-transfer\"\nsource = \"acrobot:A\"\n\
         freeze = false\ntarget_steps = 777\ntarget_update = 100\nclipnorm = 2.0\nmemory = 999\n"
    );
    let pipeline = Pipeline::parse(Path::new("ok.toml"), text).unwrap();
    let gradient = pipeline.experiments[0].settings.gradient().unwrap();
    let GradientAlgorithm::Transfer(t) = &gradient.algorithm else { panic!("dql-transfer") };
    assert_eq!((t.source, t.freeze, t.source_steps, t.target_steps, t.layers), (2, false, 50_000, 777, 2));
    // The hard target copies are DQN's; DDPG keeps its soft rate, and takes its clipnorm.
    assert_eq!(t.dqn.update.target, TargetUpdate::Hard(100));
    assert_eq!((t.ddpg.update.tau, t.ddpg.update.critic_adam.clipnorm), (0.001, Some(2.0)));
    assert_eq!((t.dqn.update.adam.learning_rate, t.ddpg.update.actor_adam.learning_rate), (0.002, 0.002));
    assert_eq!((gradient.training.memory, t.ddpg_memory), (999, 999));
    assert_eq!(
        gradient.iteration_limit(3),
        50 + 1 + 1 + 1 + 1,
        "50 stretches, then per target a transfer and one"
    );
}

#[test]
fn multitask_dql_and_mfea_dql_take_their_keys_and_multitask_memory_counts_every_task() {
    use mfea_rl::learn::GradientAlgorithm;
    let text = format!(
        "{HEAD}[defaults]\nmemory = 1000\nlearning_rate = 0.002\nsteps = 777\n\
         [[experiment]]\nname = \"one\"\ntasks = [\"cartpole:A\"]\nalgorithm = \"dqn\"\n\
         [[experiment]]\nname = \"three\"\ntasks = [\"cartpole:A\", \"cartpole:B\", \"cartpole:C\"]\n\
         algorithm = \"multitask-dql\"\nshared_layers = 2\nshared_trunk = false\n\
         [[experiment]]\nname = \"hybrid\"\ntasks = [\"cartpole:A\", \"pendulum:A\"]\nalgorithm = \"mfea-dql\"\n\
         refinement = \"baldwinian\"\nrefine = 3\nmigration_period = 0\nshared_trunk = true\n"
    );
    let pipeline = Pipeline::parse(Path::new("ok.toml"), text).unwrap();
    let [one, three, hybrid] = &pipeline.experiments[..] else { panic!("three experiments") };
    let gradient = three.settings.gradient().unwrap();
    let GradientAlgorithm::Multitask(m) = &gradient.algorithm else { panic!("multitask-dql") };
    assert_eq!((m.shared_trunk, gradient.training.steps, three.settings.shared_layers), (false, 777, 2));
    assert_eq!(m.dqn.update.adam.learning_rate, 0.002);
    // Three memories of 1,000 cartpole transitions (4 bytes x (two 4-float observations, an
    // action, a reward, a flag)) where the single learner has one.
    let memory = 1000 * 4 * (2 * 4 + 3);
    assert_eq!(three.generation_bytes().unwrap() - one.generation_bytes().unwrap(), 2 * memory);
    // `steps` in [defaults] is a learner's key the hybrid leaves; its own keys and the memory apply.
    let h = hybrid.settings.hybrid().unwrap();
    assert_eq!((h.lamarckian, h.refine, h.migration_period, h.shared_trunk), (false, 3, 0, true));
    assert_eq!((h.memory, h.ddpg_memory, h.dqn.update.adam.learning_rate), (1000, 1000, 0.002));
    assert_eq!(hybrid.settings.algorithm_name(), "mfea-dql");
}
