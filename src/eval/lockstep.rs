//! The hot loop: a candidate's episodes stepped together, the network run over blocks of
//! [`LANES`] episodes, finished episodes compacted out so no lane is wasted on them.

use super::{Actor, EpisodeResult};
use crate::env::Transition;
use crate::policy::{Kernel, LANES, LaneBuffers, Lanes, Mlp};
use crate::rng::rng_for;

struct Running<S, T> {
    state: S,
    shared: T,
    index: u32,
    seed: u64,
    ret: f64,
    steps: u32,
    done: bool,
}

/// Runs one episode per `(index, seed)` to its end, all in lockstep; results in `seeds` order.
pub fn run_lockstep<D: Actor>(
    dynamics: &D,
    kernel: Kernel,
    mlp: &Mlp,
    seeds: &[(u32, u64)],
    max_steps: u32,
) -> Vec<EpisodeResult> {
    let limit = max_steps.min(D::KIND.time_limit());
    let mut running: Vec<Running<D::State, D::Shared>> = seeds
        .iter()
        .map(|&(index, seed)| {
            let state = dynamics.reset(&mut rng_for(seed));
            let shared = dynamics.shared(&state);
            Running { state, shared, index, seed, ret: 0.0, steps: 0, done: false }
        })
        .collect();
    let mut finished = Vec::with_capacity(seeds.len());
    let inputs = mlp.shape().inputs;
    let mut x: Vec<Lanes> = vec![[0.0; LANES]; inputs];
    let mut buffers = LaneBuffers::default();
    while !running.is_empty() {
        for block in running.chunks_mut(LANES) {
            for (lane, episode) in block.iter().enumerate() {
                let obs = dynamics.observe_shared(&episode.state, &episode.shared);
                for (i, &v) in obs.as_ref().iter().enumerate() {
                    x[i][lane] = v;
                }
            }
            let y = mlp.forward_lanes_on(kernel, &x, &mut buffers);
            for (lane, episode) in block.iter_mut().enumerate() {
                let action = D::act_lane(y, lane);
                let Transition { reward, terminated } =
                    dynamics.step_shared(&mut episode.state, &episode.shared, action);
                episode.ret += reward;
                episode.steps += 1;
                if terminated || episode.steps >= limit {
                    finished.push(EpisodeResult {
                        index: episode.index,
                        seed: episode.seed,
                        ret: episode.ret,
                        length: episode.steps,
                        terminated,
                    });
                    episode.done = true;
                } else {
                    episode.shared = dynamics.shared(&episode.state);
                }
            }
        }
        running.retain(|episode| !episode.done);
    }
    finished.sort_by_key(|e| e.index);
    finished
}
