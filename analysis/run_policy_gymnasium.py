"""Runs the policies of a `policies.json` (written by `mfea-rl replay`) in real Gymnasium, with
the task's parameter changes applied, and no mfea-rl code: a check that the exported networks
mean what they say.

    python analysis/run_policy_gymnasium.py out/quickstart/three-envs/run-0/policies.json [EPISODES]

Prints one JSON object per policy: task, genome, the test mean return replay measured, and the
mean and standard error Gymnasium gives here (its resets differ from ours, so agreement is
statistical, not exact).
"""

import json
import math
import sys

import gymnasium as gym
import numpy as np

GYM_IDS = {
    "cartpole": "CartPole-v1",
    "acrobot": "Acrobot-v1",
    "pendulum": "Pendulum-v1",
    "mountaincar": "MountainCar-v0",
    "mountaincar_continuous": "MountainCarContinuous-v0",
}


def apply_params(env_name, env, params):
    """Sets mfea-rl's parameter names on the Gymnasium environment (see schemas/simulate-jsonl.md)."""
    u = env.unwrapped
    for key, value in params.items():
        if env_name == "acrobot":
            if key == "link_length":
                u.LINK_LENGTH_1 = u.LINK_LENGTH_2 = value
            else:
                setattr(u, key if key == "dt" else key.upper(), value)
        else:
            setattr(u, key, value)
    if env_name == "cartpole":  # constants CartPoleEnv derives once in __init__
        u.total_mass = u.masspole + u.masscart
        u.polemass_length = u.masspole * u.length


def act(policy, obs, space):
    x = np.asarray(obs, dtype=np.float32).reshape(-1)  # observations flattened, as mfea-rl reads them
    layers = policy["layers"]
    for i, layer in enumerate(layers):
        w = np.asarray(layer["weights"], dtype=np.float32)
        b = np.asarray(layer["bias"], dtype=np.float32)
        x = w @ x + b
        if i < len(layers) - 1:
            x = np.maximum(x, 0.0) if policy["activation"] == "relu" else np.tanh(x)
    if policy["action"] == "argmax":
        return int(np.argmax(x))  # ties go to the lowest index, as in mfea-rl
    if policy["env"] == "gymnasium":
        # One output per component of the Box, clipped to its bounds as mfea-rl clips them.
        box = np.clip(x.astype(np.float64), space.low.reshape(-1), space.high.reshape(-1))
        return box.astype(space.dtype).reshape(space.shape)
    return x.astype(np.float64)  # pendulum's torque, the mountain car's force: the env clips it


def make(policy):
    if policy["env"] == "gymnasium":
        # `params` are the keyword arguments of `gymnasium.make`.
        return gym.make(policy["gymnasium_id"], max_episode_steps=policy["max_steps"], **policy["params"])
    return gym.make(GYM_IDS[policy["env"]], max_episode_steps=policy["max_steps"])


def evaluate(policy, episodes, seed):
    env = make(policy)
    returns = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        if policy["env"] != "gymnasium":
            apply_params(policy["env"], env, policy["params"])
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(policy, obs, env.action_space))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return returns


def main():
    path = sys.argv[1]
    episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 100
    with open(path) as f:
        document = json.load(f)
    assert document["format"] == "mfea-rl/policies/1", document["format"]
    for i, policy in enumerate(document["policies"]):
        returns = evaluate(policy, episodes, seed=1000 * i)
        mean = sum(returns) / len(returns)
        sd = math.sqrt(sum((r - mean) ** 2 for r in returns) / max(1, len(returns) - 1))
        print(json.dumps({
            "task": policy["task"],
            "genome_id": policy["genome_id"],
            "replay_test_mean": policy["test_mean_return"],
            "gymnasium_mean": mean,
            "gymnasium_sd": sd,
            "gymnasium_stderr": sd / math.sqrt(len(returns)),
            "episodes": len(returns),
        }))


if __name__ == "__main__":
    main()
