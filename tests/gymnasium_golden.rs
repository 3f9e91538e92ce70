//! The physics against real Gymnasium 1.4.0, bit for bit: every state component, observation,
//! reward and flag of every step of the golden trajectories (regenerate them with
//! `tests/golden/generate.sh`).

use crate::common;

use common::{Step, golden_lines, parse_output_line};
use mfea_rl::env::{Action, EnvKind};
use mfea_rl::simulate::{parse_trajectory, simulate};

fn ours(input_line: &str) -> (String, Vec<Step>) {
    let trajectory = parse_trajectory(input_line).expect("golden input parses");
    let steps = simulate(&trajectory).expect("golden input simulates");
    let steps = steps
        .into_iter()
        .map(|s| Step {
            t: s.t as u64,
            action: match s.action {
                Action::Discrete(a) => a as f64,
                Action::Continuous(u) => u,
            },
            obs: s.obs,
            state: s.state,
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
        })
        .collect();
    (trajectory.traj_id, steps)
}

/// Counts values equal bit for bit and describes the first few that are not.
fn compare(id: &str, expected: &[Step], got: &[Step], exact: &mut u64, mismatches: &mut Vec<String>) {
    if expected.len() != got.len() {
        mismatches.push(format!("{id}: {} steps expected, {} simulated", expected.len(), got.len()));
    }
    for (e, g) in expected.iter().zip(got) {
        let mut check = |what: String, same: bool| {
            if same {
                *exact += 1;
            } else if mismatches.len() < 20 {
                mismatches.push(format!("{id} step {}: {what}", e.t));
            }
        };
        for (i, (a, b)) in e.state.iter().zip(&g.state).enumerate() {
            check(format!("state[{i}] {a:?} != {b:?}"), a.to_bits() == b.to_bits());
        }
        for (i, (a, b)) in e.obs.iter().zip(&g.obs).enumerate() {
            check(format!("obs[{i}] {a:?} != {b:?}"), a.to_bits() == b.to_bits());
        }
        check(format!("reward {:?} != {:?}", e.reward, g.reward), e.reward.to_bits() == g.reward.to_bits());
        check(format!("terminated {} != {}", e.terminated, g.terminated), e.terminated == g.terminated);
        check(format!("truncated {} != {}", e.truncated, g.truncated), e.truncated == g.truncated);
        check(format!("t {} != {}", e.t, g.t), e.t == g.t);
        check(format!("action {} != {}", e.action, g.action), e.action.to_bits() == g.action.to_bits());
        check("state length".into(), e.state.len() == g.state.len());
        check("obs length".into(), e.obs.len() == g.obs.len());
    }
}

#[test]
fn every_golden_step_matches_gymnasium_bit_for_bit() {
    let inputs = golden_lines("classic-control.in.jsonl");
    let expected = golden_lines("classic-control.expected.jsonl");
    assert_eq!(inputs.len(), expected.len());
    assert!(inputs.len() >= 40, "the golden set has shrunk to {}", inputs.len());
    let (mut exact, mut mismatches, mut steps) = (0u64, Vec::new(), 0usize);
    for (input, expected) in inputs.iter().zip(&expected) {
        let (id, expected_steps) = parse_output_line(expected);
        let (our_id, our_steps) = ours(input);
        assert_eq!(id, our_id);
        steps += expected_steps.len();
        compare(&id, &expected_steps, &our_steps, &mut exact, &mut mismatches);
    }
    println!("{exact} values bit-exact over {steps} steps of {} trajectories", inputs.len());
    assert!(mismatches.is_empty(), "differences from Gymnasium:\n{}", mismatches.join("\n"));
}

#[test]
fn the_golden_set_exercises_every_trap_on_every_preset() {
    let coverage: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(common::golden_dir().join("coverage.json")).unwrap())
            .unwrap();
    let trajectories = coverage["trajectories"].as_object().unwrap();
    let traps_of = |prefix: &str| -> Vec<String> {
        let mut traps: Vec<String> = trajectories
            .iter()
            .filter(|(id, _)| id.starts_with(prefix))
            .flat_map(|(_, t)| t.as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()))
            .collect();
        traps.sort();
        traps.dedup();
        traps
    };
    for &kind in EnvKind::ALL {
        for &(preset, _) in kind.spec().presets {
            let traps = traps_of(&format!("{kind}:{preset}/"));
            let needed: &[&str] = match kind {
                EnvKind::CartPole => &["terminate on theta", "terminate on x", "truncate"],
                EnvKind::Acrobot => &["terminate", "truncate", "clamp"],
                EnvKind::Pendulum => &["truncate", "clip", "clamp", "unwrapped angle"],
                EnvKind::MountainCar => &["terminate", "truncate", "left wall", "speed clip"],
                EnvKind::MountainCarContinuous => {
                    &["terminate", "truncate", "left wall", "speed clip", "action clip"]
                }
            };
            for trap in needed {
                assert!(traps.iter().any(|t| t == trap), "{kind}:{preset} lacks `{trap}`: {traps:?}");
            }
        }
    }
    assert!(traps_of("acrobot").contains(&"wrap".to_string()));
    for &kind in EnvKind::ALL {
        let custom = format!("{kind}-custom");
        assert!(trajectories.contains_key(&custom), "{custom} is missing");
    }
    // Both time limits of the mountain cars, not just a cap.
    let lengths = |id: &str| {
        common::golden_lines("classic-control.expected.jsonl")
            .iter()
            .map(|line| parse_output_line(line))
            .find(|(traj, _)| traj == id)
            .map(|(_, steps)| steps.len())
            .unwrap()
    };
    assert_eq!(lengths("mountaincar:A/random"), 200);
    assert_eq!(lengths("mountaincar_continuous:A/random"), 999);
}
