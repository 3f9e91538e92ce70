//! Open-loop simulation: step an environment from a given raw state through a given action
//! sequence, as an audit tool that anyone can check against Gymnasium.
//!
//! [`simulate`] is pure; [`simulate_lines`] is the JSON Lines codec around it (the one place
//! this format is read and written). Input, one trajectory per line:
//! `{"traj_id": "...", "env": "cartpole:B", "params": {"length": 0.6}, "initial_state": [...],
//! "actions": [...], "max_steps": 300}` (`params` and `max_steps` optional; `env` is any task
//! specification). Output, one line per trajectory: `{"traj_id": ..., "steps": [{"t": 1,
//! "action": a, "obs": [...], "state": [...], "reward": r, "terminated": b, "truncated": b}]}`.
//! A trajectory stops at termination or truncation; actions left over are not used.
//!
//! Not here: file handling and the command line (see the `simulate` subcommand).

use std::collections::BTreeMap;
use std::io::{BufRead, Write};

use serde::{Deserialize, Serialize};

use crate::env::{Action, Dynamics, EnvKind, Episode, TaskSpec, check_state, checked_action, checked_state};
use crate::{Error, Result};

/// One open-loop trajectory to simulate.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub traj_id: String,
    pub spec: TaskSpec,
    pub initial_state: Vec<f64>,
    pub actions: Vec<Action>,
    pub max_steps: Option<u32>,
}

/// One simulated step, as Gymnasium's `step` returns it plus the internal state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimulatedStep {
    pub t: u32,
    #[serde(serialize_with = "serialize_action")]
    pub action: Action,
    pub obs: Vec<f32>,
    pub state: Vec<f64>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Steps the trajectory's environment until it terminates, truncates or runs out of actions.
pub fn simulate(trajectory: &Trajectory) -> Result<Vec<SimulatedStep>> {
    let Some(env) = trajectory.spec.env() else { return Err(builtin_only(&trajectory.spec)) };
    with_env!(env, d => run(d, trajectory))
}

fn builtin_only(spec: &TaskSpec) -> Error {
    Error::TaskSyntax { spec: spec.name(), reason: "simulate steps the built-in environments only".into() }
}

fn run<D: Dynamics>(dynamics: &D, trajectory: &Trajectory) -> Result<Vec<SimulatedStep>>
where
    D::Action: TryFrom<Action>,
{
    let kind = D::KIND;
    let actions = trajectory.actions.iter().map(|&a| checked_action(kind, a)).collect::<Result<Vec<_>>>()?;
    let initial = checked_state::<D::State>(kind, &trajectory.initial_state)?;
    let mut episode = Episode::new(dynamics, initial, trajectory.max_steps);
    let mut steps = Vec::new();
    for action in actions {
        let Ok(action_of_env) = D::Action::try_from(action) else {
            unreachable!("checked_action admits only this environment's actions")
        };
        let (transition, flags) = episode.step(action_of_env);
        let state = episode.state().as_ref().to_vec();
        if let Some(bad) = state.iter().chain([&transition.reward]).find(|v| !v.is_finite()) {
            return Err(Error::Diverged { task: trajectory.spec.name(), step: episode.steps(), value: *bad });
        }
        steps.push(SimulatedStep {
            t: episode.steps(),
            action,
            obs: episode.observe().as_ref().to_vec(),
            state,
            reward: transition.reward,
            terminated: flags.terminated,
            truncated: flags.truncated,
        });
        if flags.terminated || flags.truncated {
            break;
        }
    }
    Ok(steps)
}

fn serialize_action<S: serde::Serializer>(action: &Action, s: S) -> std::result::Result<S::Ok, S::Error> {
    match *action {
        Action::Discrete(a) => s.serialize_u32(a),
        Action::Continuous(u) => s.serialize_f64(u),
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RequestLine {
    traj_id: String,
    env: String,
    #[serde(default)]
    params: BTreeMap<String, f64>,
    initial_state: Vec<f64>,
    actions: Vec<serde_json::Number>,
    #[serde(default)]
    max_steps: Option<u32>,
}

#[derive(Serialize)]
struct ResponseLine<'a> {
    traj_id: &'a str,
    steps: &'a [SimulatedStep],
}

/// Why an input line is not a trajectory: it is not a JSON object of the line's fields, or one
/// field is wrong (named as the line writes it, `actions[3]`).
#[derive(Debug, thiserror::Error)]
pub enum BadTrajectory {
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    #[error("field `{field}`: {reason}")]
    Field { field: String, reason: String },
}

/// Parses one input line.
pub fn parse_trajectory(line: &str) -> std::result::Result<Trajectory, BadTrajectory> {
    let request: RequestLine = serde_json::from_str(line)?;
    fn field(name: &'static str) -> impl Fn(Error) -> BadTrajectory {
        move |e| BadTrajectory::Field { field: name.to_string(), reason: e.to_string() }
    }
    let base = TaskSpec::parse(&request.env).map_err(field("env"))?;
    let mut overrides = base.overrides().to_vec();
    overrides.extend(request.params);
    let kind = base.kind().ok_or_else(|| field("env")(builtin_only(&base)))?;
    let spec = TaskSpec::new(kind, base.preset(), overrides).map_err(field("params"))?;
    let actions = request
        .actions
        .iter()
        .enumerate()
        .map(|(i, number)| {
            parse_action(kind, number)
                .map_err(|e| BadTrajectory::Field { field: format!("actions[{i}]"), reason: e.to_string() })
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    check_state(kind, &request.initial_state).map_err(field("initial_state"))?;
    if request.max_steps == Some(0) {
        return Err(BadTrajectory::Field { field: "max_steps".into(), reason: "must be at least 1".into() });
    }
    Ok(Trajectory {
        traj_id: request.traj_id,
        spec,
        initial_state: request.initial_state,
        actions,
        max_steps: request.max_steps,
    })
}

fn parse_action(kind: EnvKind, number: &serde_json::Number) -> Result<Action> {
    // Anything that is not a small non-negative integer reaches checked_action as a float, whose
    // refusal message names the environment's action space.
    let action = match number.as_u64() {
        Some(a) if kind.discrete_actions().is_some() => {
            Action::Discrete(u32::try_from(a).unwrap_or(u32::MAX))
        }
        _ => Action::Continuous(number.as_f64().unwrap_or(f64::NAN)),
    };
    checked_action(kind, action)
}

/// What a run of [`simulate_lines`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Summary {
    pub trajectories: usize,
    pub steps: u64,
}

/// Reads JSON Lines trajectories from `input` and writes one result line per trajectory.
/// Blank lines are skipped; the first bad line stops the run with an error naming
/// `source_name`, the line number and the field.
pub fn simulate_lines(input: impl BufRead, source_name: &str, mut output: impl Write) -> Result<Summary> {
    let mut summary = Summary::default();
    for (index, line) in input.lines().enumerate() {
        let line_error = |message: String| Error::InputLine {
            source_name: source_name.to_string(),
            line: index + 1,
            message,
        };
        let line = line.map_err(|e| line_error(format!("cannot read: {e}")))?;
        if line.trim().is_empty() {
            continue;
        }
        let trajectory = parse_trajectory(&line).map_err(|e| line_error(e.to_string()))?;
        let steps = simulate(&trajectory).map_err(|e| line_error(e.to_string()))?;
        let encoded = serde_json::to_string(&ResponseLine { traj_id: &trajectory.traj_id, steps: &steps })
            .expect("steps hold only finite numbers");
        writeln!(output, "{encoded}").map_err(|e| Error::Io {
            what: "cannot write the output",
            path: "-".into(),
            cause: e,
        })?;
        summary.trajectories += 1;
        summary.steps += steps.len() as u64;
    }
    Ok(summary)
}
