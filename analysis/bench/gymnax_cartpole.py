"""CartPole-v1 stepped by gymnax (JAX, on the CPU) with mfea-rl's policy network, for the
side-by-side comparison of `cartpole_vs_gymnax.sh`: env steps per second over ENVIRONMENTS
environments (8,192 unless given) for 500 steps, the policy a jitted 4-16-16-16-2 ReLU MLP
acting greedily, `vmap` over the environments and `lax.scan` over the steps, best of 3 timed
rollouts after one that compiles.

    python analysis/bench/gymnax_cartpole.py [ENVIRONMENTS]

gymnax resets a finished environment inside its step, so every environment steps every step
whatever the policy does: its figure is a steady state, which `mfea-rl bench --population-from`
matches with an evolved population whose episodes run to the cap. Prints one JSON object.
Needs `jax` and `gymnax` (a throwaway venv: the script is not part of the tests).
"""

import importlib.metadata
import json
import sys
import time

import gymnax
import jax
import jax.numpy as jnp

STEPS = 500
HIDDEN = [16, 16, 16]


def init(key, sizes):
    """Weights uniform in [-1, 1], as mfea-rl's genes decode into them."""
    layers = []
    for n_in, n_out in zip(sizes[:-1], sizes[1:]):
        key, kw, kb = jax.random.split(key, 3)
        layers.append((jax.random.uniform(kw, (n_in, n_out), minval=-1.0, maxval=1.0),
                       jax.random.uniform(kb, (n_out,), minval=-1.0, maxval=1.0)))
    return layers


def act(layers, obs):
    x = obs
    for w, b in layers[:-1]:
        x = jax.nn.relu(x @ w + b)
    w, b = layers[-1]
    return jnp.argmax(x @ w + b)


def main():
    environments = int(sys.argv[1]) if len(sys.argv) > 1 else 8192
    env, params = gymnax.make("CartPole-v1")
    layers = init(jax.random.PRNGKey(1), [4, *HIDDEN, 2])

    @jax.jit
    def rollout(key):
        key, reset_key = jax.random.split(key)
        obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(reset_key, environments), params)

        def step(carry, _):
            obs, state, key = carry
            key, step_key = jax.random.split(key)
            action = jax.vmap(act, in_axes=(None, 0))(layers, obs)
            stepped = jax.vmap(env.step, in_axes=(0, 0, 0, None))(
                jax.random.split(step_key, environments), state, action, params)
            # (obs, state, reward, done, info), or since gymnax 1.1 (obs, state, reward,
            # terminated, truncated, info).
            obs, state, reward = stepped[:3]
            done = stepped[3] if len(stepped) == 5 else stepped[3] | stepped[4]
            return (obs, state, key), (reward.sum(), done.sum())

        _, (rewards, dones) = jax.lax.scan(step, (obs, state, key), None, length=STEPS)
        return rewards.sum(), dones.sum()

    jax.block_until_ready(rollout(jax.random.PRNGKey(0)))  # compiles
    best = float("inf")
    for k in range(3):
        started = time.perf_counter()
        _, episodes_ended = jax.block_until_ready(rollout(jax.random.PRNGKey(k + 1)))
        best = min(best, time.perf_counter() - started)
    print(json.dumps({
        "environments": environments,
        "steps": STEPS,
        "seconds": best,
        "env_steps_per_second": environments * STEPS / best,
        "episodes_ended_in_last_rollout": int(episodes_ended),
        "jax": jax.__version__,
        "gymnax": importlib.metadata.version("gymnax"),
        "devices": [str(d) for d in jax.devices()],
    }))


if __name__ == "__main__":
    main()
