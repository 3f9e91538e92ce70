//! The hot loop: a candidate's episodes stepped together, the network run over blocks of
//! [`LANES`] episodes and each block's physics stepped as a group (four lanes at a time where
//! the environment has a lane step), finished episodes compacted out so no lane is wasted on
//! them.

use super::Actor;
use crate::env::EpisodeResult;
use crate::env::{Physics, Transition};
use crate::policy::{Kernel, LANES, LaneBuffers, Lanes, Mlp};
use crate::rng::rng_for;

/// What the loop keeps of an episode besides its state.
struct Progress {
    index: u32,
    seed: u64,
    ret: f64,
    steps: u32,
    done: bool,
}

/// Runs one episode per `(index, seed)` to its end, all in lockstep; results in `seeds` order.
/// `physics` says how blocks of episodes step (every choice gives the same bits).
pub fn run_lockstep<D: Actor>(
    dynamics: &D,
    kernel: Kernel,
    physics: Physics,
    mlp: &Mlp,
    seeds: &[(u32, u64)],
    max_steps: u32,
) -> Vec<EpisodeResult> {
    let limit = max_steps.min(D::KIND.time_limit());
    // States and progress side by side, in the same order: a block of states steps as a group.
    let mut lanes: Vec<(D::State, D::Shared)> = Vec::with_capacity(seeds.len());
    let mut progress: Vec<Progress> = Vec::with_capacity(seeds.len());
    for &(index, seed) in seeds {
        let state = dynamics.reset(&mut rng_for(seed));
        lanes.push((state, dynamics.shared(&state)));
        progress.push(Progress { index, seed, ret: 0.0, steps: 0, done: false });
    }
    let mut finished = Vec::with_capacity(seeds.len());
    let inputs = mlp.shape().inputs;
    let mut x: Vec<Lanes> = vec![[0.0; LANES]; inputs];
    let mut buffers = LaneBuffers::default();
    let mut actions = Vec::with_capacity(LANES);
    let mut transitions = [Transition { reward: 0.0, terminated: false }; LANES];
    while !lanes.is_empty() {
        let finished_before = finished.len();
        for (block, block_progress) in lanes.chunks_mut(LANES).zip(progress.chunks_mut(LANES)) {
            for (lane, (state, shared)) in block.iter().enumerate() {
                let obs = dynamics.observe_shared(state, shared);
                for (i, &v) in obs.as_ref().iter().enumerate() {
                    x[i][lane] = v;
                }
            }
            let y = mlp.forward_first_lanes(kernel, &x, block.len(), &mut buffers);
            actions.clear();
            actions.extend((0..block.len()).map(|lane| D::act_lane(y, lane)));
            let block_transitions = &mut transitions[..block.len()];
            dynamics.step_group(block, &actions, block_transitions, physics);
            for (episode, &Transition { reward, terminated }) in
                block_progress.iter_mut().zip(block_transitions.iter())
            {
                episode.ret += reward;
                episode.steps += 1;
                if terminated || episode.steps >= limit {
                    finished.push(EpisodeResult {
                        index: episode.index,
                        seed: episode.seed,
                        ret: episode.ret,
                        length: episode.steps,
                        terminated,
                        non_finite: None,
                    });
                    episode.done = true;
                }
            }
        }
        // Compact only after a sweep in which some episode ended (long episodes mostly do not).
        if finished.len() > finished_before {
            let mut done = progress.iter().map(|episode| episode.done);
            lanes.retain(|_| !done.next().unwrap_or(true));
            progress.retain(|episode| !episode.done);
        }
    }
    finished.sort_by_key(|e| e.index);
    finished
}
