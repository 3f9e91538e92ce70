"""Runs the policies of a `policies.json` (written by `mfea-rl replay`) in real Gymnasium, with
the task's parameter changes applied and no mfea-rl code: a check that the exported networks
mean what they say.

    python3 analysis/run_policy_gymnasium.py RUN/policies.json [--onnx DIR]
    python3 analysis/run_policy_gymnasium.py RUN/policies.json EPISODES [--onnx DIR]

Without EPISODES, it replays replay's own test episodes (read from `episodes.parquet` beside the
policies): each starts where replay's started (a built-in task's initial state is set on the
Gymnasium environment; a Gymnasium task is reset with the episode's seed), so every return must
equal replay's exactly. With EPISODES, it runs that many fresh episodes from Gymnasium's own
resets instead, so agreement is statistical. With `--onnx DIR`, the models `mfea-rl export`
wrote into DIR act instead of the JSON weights (through ONNX Runtime).

Prints one JSON object per policy: task, genome, replay's test mean return, and what Gymnasium
gives here.
"""

import argparse
import json
import math
import sys
from pathlib import Path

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


def forward(policy, x):
    """The network on one observation, in mfea-rl's order of operations (schemas/policies-json.md):
    float32 throughout; each unit sums w[o][i] * x[i] for i ascending, rounding after every
    multiply and every add, then adds its bias. numpy's `W @ x` sums in another order, and in a
    chaotic environment the last bit decides the return."""
    layers = policy["layers"]
    for index, layer in enumerate(layers):
        w = np.asarray(layer["weights"], dtype=np.float32)
        acc = np.zeros(w.shape[0], dtype=np.float32)
        for i in range(w.shape[1]):
            acc = acc + w[:, i] * x[i]  # float32 arrays: each product and sum rounded, never fused
        x = acc + np.asarray(layer["bias"], dtype=np.float32)
        if index < len(layers) - 1:
            x = np.maximum(x, np.float32(0.0)) if policy["activation"] == "relu" else np.tanh(x)
    return x


class JsonActor:
    """Acts with the weights of policies.json."""

    def __init__(self, policy):
        self.policy = policy

    def outputs(self, x):
        normaliser = self.policy.get("observation_normaliser")
        if normaliser is not None:
            # float32, one rounding per operation, as mfea-rl and the ONNX model normalise.
            mean = np.asarray(normaliser["mean"], dtype=np.float32)
            std = np.asarray(normaliser["std"], dtype=np.float32)
            clip = np.float32(normaliser["clip"])
            x = np.clip((x - mean) / std, -clip, clip)
        return forward(self.policy, x)


class OnnxActor:
    """Acts with a model `mfea-rl export` wrote, through ONNX Runtime."""

    def __init__(self, path):
        import onnxruntime

        self.session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])

    def outputs(self, x):
        return self.session.run(["output"], {"obs": x.reshape(1, -1)})[0][0]


def onnx_models(folder):
    """(task, genome id) -> model path, from each model's metadata."""
    import onnx

    models = {}
    for path in sorted(Path(folder).glob("*.onnx")):
        meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
        models[(meta["mfea-rl.task"], int(meta["mfea-rl.genome_id"]))] = path
    return models


def act(policy, actor, obs, space):
    x = np.asarray(obs, dtype=np.float32).reshape(-1)  # observations flattened, as mfea-rl reads them
    y = actor.outputs(x)
    if policy["action"] == "argmax":
        return int(np.argmax(y))  # ties go to the lowest index, as in mfea-rl
    if policy["env"] == "gymnasium":
        # One output per component of the Box, clipped to its bounds as mfea-rl clips them.
        box = np.clip(np.asarray(y, dtype=np.float64), space.low.reshape(-1), space.high.reshape(-1))
        return box.astype(space.dtype).reshape(space.shape)
    y = np.asarray(y, dtype=np.float32)
    if policy["env"] == "mountaincar_continuous":
        return y  # float32, as the action space's samples: the car's arithmetic follows its dtype
    return y.astype(np.float64)  # the env clips pendulum's torque


def quiet_mujoco(env_id):
    """MuJoCo writes its warnings to MUJOCO_LOG.TXT in the current folder, which is the user's:
    send them to stderr instead, before a MuJoCo environment is made."""
    try:
        entry_point = str(gym.spec(env_id).entry_point)
    except Exception:
        return  # an unknown id: make says so
    if "mujoco" in entry_point:
        import mujoco

        mujoco.set_mju_user_warning(lambda text: print(f"MuJoCo warning: {text}", file=sys.stderr, flush=True))


def make(policy):
    if policy["env"] == "gymnasium":
        quiet_mujoco(policy["gymnasium_id"])
        # `params` are the keyword arguments of `gymnasium.make`.
        return gym.make(policy["gymnasium_id"], max_episode_steps=policy["max_steps"], **policy["params"])
    return gym.make(GYM_IDS[policy["env"]], max_episode_steps=policy["max_steps"])


def run_episode(policy, actor, env, start):
    """One episode; `start` is (seed, initial state or None, initial observation or None)."""
    seed, state, initial_obs = start
    obs, _ = env.reset(seed=seed)
    if policy["env"] != "gymnasium":
        apply_params(policy["env"], env, policy["params"])
        if state is not None:
            env.unwrapped.state = np.array(state, dtype=np.float64)
            obs = np.array(initial_obs, dtype=np.float32)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(policy, actor, obs, env.action_space))
        total += float(reward)
        done = terminated or truncated
    return total


def recorded_starts(episodes_path, policy):
    """replay's test episodes of `policy`: (seed, initial state, initial observation, return)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    table = pq.read_table(episodes_path)
    mask = pc.and_(pc.equal(table["task"].cast("string"), policy["task"]), pc.equal(table["genome_id"], policy["genome_id"]))
    rows = table.filter(mask).sort_by("episode").to_pylist()
    starts = []
    for row in rows:
        state = [row[k] for k in sorted((k for k in row if k.startswith("initial_state_")), key=lambda k: int(k.rsplit("_", 1)[1]))]
        obs = [row[k] for k in sorted((k for k in row if k.startswith("initial_obs_")), key=lambda k: int(k.rsplit("_", 1)[1]))]
        state = [v for v in state if v is not None] or None
        obs = [v for v in obs if v is not None] or None
        starts.append((row["episode_seed"], state, obs, row["return"]))
    return starts


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policies", help="a policies.json written by mfea-rl replay")
    parser.add_argument("episodes", nargs="?", type=int, help="run this many fresh episodes instead of replay's own")
    parser.add_argument("--onnx", metavar="DIR", help="act with the ONNX models mfea-rl export wrote into DIR")
    args = parser.parse_args()
    path = Path(args.policies)
    document = json.loads(path.read_text())
    assert document["format"] in ("mfea-rl/policies/1", "mfea-rl/policies/2"), document["format"]
    episodes_path = path.parent / "episodes.parquet"
    if args.episodes is None and not episodes_path.exists():
        parser.error(f"{episodes_path} is missing: give EPISODES to run fresh episodes instead")
    models = onnx_models(args.onnx) if args.onnx else None
    for i, policy in enumerate(document["policies"]):
        if models is None:
            actor = JsonActor(policy)
        else:
            key = (policy["task"], policy["genome_id"])
            if key not in models:
                parser.error(f"{args.onnx} has no model of {key[0]} genome {key[1]}")
            actor = OnnxActor(models[key])
        env = make(policy)
        line = {"task": policy["task"], "genome_id": policy["genome_id"], "replay_test_mean": policy["test_mean_return"]}
        if args.episodes is None:
            starts = recorded_starts(episodes_path, policy)
            if policy["env"] != "gymnasium" and any(start[1] is None for start in starts):
                parser.error(f"{episodes_path} has no initial states (a replay of an older mfea-rl): "
                             "replay the run again with --force, or give EPISODES to run fresh episodes")
            returns = [run_episode(policy, actor, env, start[:3]) for start in starts]
            line["reproduced"] = sum(r == start[3] for r, start in zip(returns, starts))
        else:
            returns = [run_episode(policy, actor, env, (1000 * i + e, None, None)) for e in range(args.episodes)]
        mean = sum(returns) / len(returns)
        sd = math.sqrt(sum((r - mean) ** 2 for r in returns) / max(1, len(returns) - 1))
        line.update({
            "gymnasium_mean": mean,
            "gymnasium_sd": sd,
            "gymnasium_stderr": sd / math.sqrt(len(returns)),
            "episodes": len(returns),
        })
        print(json.dumps(line))


if __name__ == "__main__":
    main()
