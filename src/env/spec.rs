//! Task specifications: the one parser for the names that select a configured environment.
//!
//! A specification is `ENV`, `ENV:PRESET`, or either followed by parameter overrides in
//! parentheses, e.g. `cartpole:A`, `pendulum:D`, `cartpole(length=0.55)`,
//! `acrobot:B(link_mass_2=0.8, dt=0.1)`. The presets are each environment's own (see its
//! `EnvSpec`): Table I of the paper for cartpole, acrobot and pendulum, ours for the mountain
//! cars. A bare `ENV` is Gymnasium's default configuration, which equals every preset A. Pipeline tables
//! (`{ env = "cartpole", length = 0.55 }`) and simulate's `params` go through [`TaskSpec::new`],
//! so every form is validated by the same code. `cec17:PROBLEM:TASK` names a benchmark function
//! instead (`cec17:CI-HS:1`; in a pipeline's task list `cec17:CI-HS` is both tasks).
//!
//! Not here: the dynamics (see the environment modules), the functions (see `functions`).

use super::gymnasium::{GYMNASIUM, GymActions, GymTask};
use super::{ActionSpace, Env, EnvKind};
use crate::functions::{self, FunctionTask, Problem};
use crate::{Error, Result};

/// A validated task specification: a built-in environment family with an optional preset and
/// overrides, a Gymnasium environment run out of process, or a benchmark function
/// (`cec17:CI-HS:1`), which has no episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    source: Source,
}

/// What evaluates a task: our own dynamics or Gymnasium in worker processes (episodes), or a
/// function (one value per genome).
#[derive(Debug, Clone, Copy)]
pub enum Runner<'a> {
    Builtin(&'a Env),
    Gymnasium(&'a GymTask),
    Function(&'a FunctionTask),
}

#[derive(Debug, Clone, PartialEq)]
enum Source {
    Builtin { kind: EnvKind, preset: Option<&'static str>, overrides: Vec<(String, f64)>, env: Env },
    Gymnasium(GymTask),
    Function(FunctionTask),
}

impl TaskSpec {
    /// Builds and validates a specification from its parts.
    pub fn new(kind: EnvKind, preset: Option<&str>, overrides: Vec<(String, f64)>) -> Result<Self> {
        let spec = kind.spec();
        let preset = preset
            .map(|p| {
                spec.presets.iter().map(|&(letter, _)| letter).find(|letter| *letter == p).ok_or_else(|| {
                    Error::UnknownPreset {
                        env: kind.name(),
                        preset: p.to_string(),
                        known: spec.preset_names(),
                    }
                })
            })
            .transpose()?;
        for (i, (name, _)) in overrides.iter().enumerate() {
            if overrides[..i].iter().any(|(earlier, _)| earlier == name) {
                return Err(Error::TaskSyntax {
                    spec: kind.name().to_string(),
                    reason: format!("parameter `{name}` is given twice"),
                });
            }
        }
        let settings = preset
            .and_then(|p| spec.preset(p))
            .unwrap_or(&[])
            .iter()
            .map(|&(name, value)| (name, value))
            .chain(overrides.iter().map(|(name, value)| (name.as_str(), *value)));
        let env = Env::build(kind, settings)?;
        Ok(Self { source: Source::Builtin { kind, preset, overrides, env } })
    }

    /// A Gymnasium task whose spaces are known (asked of Python, or read from a log).
    pub fn gymnasium(task: GymTask) -> Self {
        Self { source: Source::Gymnasium(task) }
    }

    /// Task `index` (1 or 2) of a CEC 2017 problem.
    pub fn function(problem: Problem, index: u32) -> Result<Self> {
        Ok(Self { source: Source::Function(FunctionTask::new(problem, index)?) })
    }

    /// The tasks a name in a pipeline's task list stands for: a CEC 2017 problem without a task
    /// number (`cec17:CI-HS`) is its two tasks, anything else the one task [`TaskSpec::parse`]
    /// gives.
    pub(crate) fn parse_list_item(text: &str) -> Result<Vec<Self>> {
        match text.trim().split(':').collect::<Vec<_>>()[..] {
            [family, problem] if family.trim() == functions::FAMILY => {
                let problem = Problem::parse(problem)?;
                (1..=2).map(|index| Self::function(problem, index)).collect()
            }
            _ => Ok(vec![Self::parse(text)?]),
        }
    }

    /// Parses `ENV[:PRESET][(NAME=VALUE, ...)]`, or `cec17:PROBLEM:TASK`.
    pub fn parse(text: &str) -> Result<Self> {
        let syntax = |reason: String| Error::TaskSyntax { spec: text.to_string(), reason };
        let trimmed = text.trim();
        let (head, overrides) = match trimmed.split_once('(') {
            None => (trimmed, Vec::new()),
            Some((head, rest)) => {
                let inner = rest
                    .strip_suffix(')')
                    .ok_or_else(|| syntax("parameter list must end with `)`".to_string()))?;
                (head.trim_end(), parse_overrides(inner).map_err(syntax)?)
            }
        };
        let (env_name, preset) = match head.split_once(':') {
            Some((env, preset)) => (env.trim(), Some(preset.trim())),
            None => (head, None),
        };
        if env_name.is_empty() {
            return Err(syntax("no environment name".to_string()));
        }
        if crate::names::same(env_name, functions::FAMILY) {
            return Self::parse_function(text, preset.unwrap_or(""), !overrides.is_empty());
        }
        if crate::names::same(env_name, GYMNASIUM) {
            return Err(syntax(
                "a Gymnasium task is made by Python: give it in a pipeline file, \
                 where its spaces are asked of Gymnasium"
                    .to_string(),
            ));
        }
        Self::new(EnvKind::parse(env_name)?, preset, overrides)
    }

    /// `cec17:PROBLEM:TASK`: `text` whole, `rest` what follows `cec17:`.
    fn parse_function(text: &str, rest: &str, has_overrides: bool) -> Result<Self> {
        let syntax = |reason: &str| Error::TaskSyntax { spec: text.to_string(), reason: reason.to_string() };
        if has_overrides {
            return Err(syntax("a function task takes no parameters"));
        }
        let Some((problem, index)) = rest.split_once(':') else {
            return Err(syntax(
                "a CEC 2017 problem has two tasks: name one (`:1` or `:2`), \
                 or list the problem itself among a pipeline's tasks for both",
            ));
        };
        let problem = Problem::parse(problem)?;
        match index.trim() {
            "1" => Self::function(problem, 1),
            "2" => Self::function(problem, 2),
            _ => Err(syntax("a CEC 2017 problem has the tasks 1 and 2")),
        }
    }

    /// The built-in environment family; `None` for a Gymnasium or function task.
    pub fn kind(&self) -> Option<EnvKind> {
        match &self.source {
            Source::Builtin { kind, .. } => Some(*kind),
            Source::Gymnasium(_) | Source::Function(_) => None,
        }
    }

    /// The configured built-in environment; `None` for a Gymnasium or function task.
    pub fn env(&self) -> Option<&Env> {
        match &self.source {
            Source::Builtin { env, .. } => Some(env),
            Source::Gymnasium(_) | Source::Function(_) => None,
        }
    }

    /// What evaluates the task.
    pub(crate) fn runner(&self) -> Runner<'_> {
        match &self.source {
            Source::Builtin { env, .. } => Runner::Builtin(env),
            Source::Gymnasium(task) => Runner::Gymnasium(task),
            Source::Function(task) => Runner::Function(task),
        }
    }

    /// The Gymnasium task, if this is one.
    pub fn gym(&self) -> Option<&GymTask> {
        match &self.source {
            Source::Gymnasium(task) => Some(task),
            Source::Builtin { .. } | Source::Function(_) => None,
        }
    }

    /// The benchmark function, if this is a function task.
    pub fn function_task(&self) -> Option<&FunctionTask> {
        match &self.source {
            Source::Function(task) => Some(task),
            Source::Builtin { .. } | Source::Gymnasium(_) => None,
        }
    }

    /// Whether the task has episodes (an environment), rather than one value per genome.
    pub fn has_episodes(&self) -> bool {
        self.function_task().is_none()
    }

    /// The family as logs and tables name it: `cartpole`, ..., `gymnasium` or `cec17`.
    pub fn family(&self) -> &'static str {
        match &self.source {
            Source::Builtin { kind, .. } => kind.name(),
            Source::Gymnasium(_) => GYMNASIUM,
            Source::Function(_) => functions::FAMILY,
        }
    }

    /// Components of the task's observation (the network's inputs); none for a function task.
    pub fn obs_dim(&self) -> usize {
        match &self.source {
            Source::Builtin { kind, .. } => kind.obs_dim(),
            Source::Gymnasium(task) => task.spaces.obs_dim,
            Source::Function(_) => 0,
        }
    }

    /// Components of the task's internal state (none that we can read for a Gymnasium task).
    pub(crate) fn state_dim(&self) -> usize {
        self.kind().map_or(0, |kind| kind.state_names().len())
    }

    /// Discrete actions `0..n` (`Some(n)`), or continuous ones (`None`).
    pub fn discrete_actions(&self) -> Option<u32> {
        match &self.source {
            Source::Builtin { kind, .. } => kind.discrete_actions(),
            Source::Gymnasium(task) => match task.spaces.actions {
                GymActions::Discrete(n) => Some(n),
                GymActions::Box { .. } => None,
            },
            Source::Function(_) => None,
        }
    }

    /// The bounds a continuous action is clipped to, per component, before it acts: by the
    /// environment for a built-in one (pendulum's `max_torque`, the mountain car's unit force),
    /// by mfea-rl for a Gymnasium Box. `None` for discrete actions.
    pub(crate) fn action_bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        match &self.source {
            Source::Builtin { env: Env::Pendulum(p), .. } => {
                let limit = p.params().max_torque;
                Some((vec![-limit], vec![limit]))
            }
            Source::Builtin { env: Env::MountainCarContinuous(_), .. } => Some((vec![-1.0], vec![1.0])),
            Source::Builtin { .. } | Source::Function(_) => None,
            Source::Gymnasium(task) => match &task.spaces.actions {
                GymActions::Discrete(_) => None,
                GymActions::Box { low, high } => Some((low.clone(), high.clone())),
            },
        }
    }

    /// Where a built-in task's episode from reset seed `seed` starts: its observation and
    /// internal state (the same draw every episode runner makes). `None` for a Gymnasium task,
    /// which Gymnasium itself resets from the seed.
    pub fn start(&self, seed: u64) -> Option<(Vec<f32>, Vec<f64>)> {
        use super::Dynamics;
        self.env().map(|env| {
            with_env!(env, d => {
                let state = d.reset(&mut crate::rng::rng_for(seed));
                (d.observe(&state).as_ref().to_vec(), state.as_ref().to_vec())
            })
        })
    }

    /// The observation's components by name (`obs_0`, ... for a Gymnasium task, flattened).
    pub(crate) fn observation_names(&self) -> Vec<String> {
        match self.kind() {
            Some(kind) => kind.spec().observation.iter().map(|n| n.to_string()).collect(),
            None => (0..self.obs_dim()).map(|i| format!("obs_{i}")).collect(),
        }
    }

    /// The discrete actions by name (`0`, `1`, ... for a Gymnasium task); empty for continuous
    /// actions.
    pub(crate) fn action_names(&self) -> Vec<String> {
        match self.kind().map(|kind| kind.spec().actions) {
            Some(ActionSpace::Discrete(names)) => names.iter().map(|n| n.to_string()).collect(),
            Some(ActionSpace::Continuous(_)) => Vec::new(),
            None => (0..self.discrete_actions().unwrap_or(0)).map(|a| a.to_string()).collect(),
        }
    }

    /// The network's outputs: one per discrete action, or per continuous component; a function
    /// task's decision variables.
    pub fn outputs(&self) -> usize {
        match &self.source {
            Source::Builtin { kind, .. } => kind.discrete_actions().map_or(1, |n| n as usize),
            Source::Gymnasium(task) => task.outputs(),
            Source::Function(task) => task.dim,
        }
    }

    /// The environment's own time limit, if it has one.
    pub(crate) fn time_limit(&self) -> Option<u32> {
        match &self.source {
            Source::Builtin { kind, .. } => Some(kind.time_limit()),
            Source::Gymnasium(task) => (task.spaces.time_limit > 0).then_some(task.spaces.time_limit),
            Source::Function(_) => None,
        }
    }

    /// The steps an episode can last under a cap of `max_steps`.
    pub(crate) fn episode_limit(&self, max_steps: u32) -> u32 {
        self.time_limit().map_or(max_steps, |limit| limit.min(max_steps))
    }

    /// Every physical parameter with its value (none for a Gymnasium task: see its kwargs).
    pub fn params(&self) -> Vec<(&'static str, f64)> {
        self.env().map_or_else(Vec::new, Env::params)
    }

    pub fn preset(&self) -> Option<&'static str> {
        match &self.source {
            Source::Builtin { preset, .. } => *preset,
            Source::Gymnasium(_) | Source::Function(_) => None,
        }
    }

    pub fn overrides(&self) -> &[(String, f64)] {
        match &self.source {
            Source::Builtin { overrides, .. } => overrides,
            Source::Gymnasium(_) | Source::Function(_) => &[],
        }
    }

    /// The canonical name, which parses back to the same specification: `cartpole:A`,
    /// `cartpole(length=0.55)`, `gymnasium:LunarLander-v3(continuous=true)`. Floats are printed
    /// shortest round-trip.
    pub fn name(&self) -> String {
        let (kind, preset, overrides) = match &self.source {
            Source::Builtin { kind, preset, overrides, .. } => (kind, preset, overrides),
            Source::Gymnasium(task) => return task.name(),
            Source::Function(task) => return task.name(),
        };
        let mut name = kind.name().to_string();
        if let Some(preset) = preset {
            name.push(':');
            name.push_str(preset);
        }
        if !overrides.is_empty() {
            let list: Vec<String> = overrides.iter().map(|(k, v)| format!("{k}={v:?}")).collect();
            name.push('(');
            name.push_str(&list.join(", "));
            name.push(')');
        }
        name
    }
}

impl std::fmt::Display for TaskSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

fn parse_overrides(inner: &str) -> std::result::Result<Vec<(String, f64)>, String> {
    inner
        .split(',')
        .map(str::trim)
        .filter(|item| !item.is_empty())
        .map(|item| {
            let (name, value) =
                item.split_once('=').ok_or_else(|| format!("`{item}` is not of the form NAME=VALUE"))?;
            let (name, value) = (name.trim(), value.trim());
            let number: f64 = value
                .parse()
                .map_err(|_| format!("value `{value}` of parameter `{name}` is not a number"))?;
            Ok((name.to_string(), number))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_set_the_papers_table_one_values() {
        let length = |spec: &str| match TaskSpec::parse(spec).unwrap().env().unwrap() {
            Env::CartPole(c) => c.params().length,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            [length("cartpole:A"), length("cartpole:B"), length("cartpole:C"), length("cartpole:D")],
            [0.5, 0.6, 0.7, 0.4]
        );
        match TaskSpec::parse("pendulum:D").unwrap().env().unwrap() {
            Env::Pendulum(p) => assert_eq!((p.params().max_speed, p.params().max_torque), (8.0, 2.5)),
            other => panic!("{other:?}"),
        }
        match TaskSpec::parse("acrobot:C").unwrap().env().unwrap() {
            Env::Acrobot(a) => assert_eq!(a.params().link_length, 1.4),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn overrides_apply_on_top_of_a_preset() {
        let spec = TaskSpec::parse(" pendulum:B ( max_torque = 1.5 ) ").unwrap();
        match spec.env().unwrap() {
            Env::Pendulum(p) => assert_eq!((p.params().max_speed, p.params().max_torque), (6.0, 1.5)),
            other => panic!("{other:?}"),
        }
        assert_eq!(spec.name(), "pendulum:B(max_torque=1.5)");
        assert_eq!(TaskSpec::parse(&spec.name()).unwrap(), spec);
    }

    #[test]
    fn changing_length_updates_polemass_length() {
        let spec = TaskSpec::parse("cartpole(length=0.55, masspole=0.2)").unwrap();
        assert_eq!(spec.name(), "cartpole(length=0.55, masspole=0.2)");
        let Some(Env::CartPole(c)) = spec.env() else { panic!() };
        assert_eq!(c.polemass_length(), 0.2 * 0.55);
        assert_eq!(c.total_mass(), 0.2 + 1.0);
    }
}
