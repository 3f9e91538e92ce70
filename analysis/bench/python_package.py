"""Side-by-side figures for the Python package (not a test): reading a log into tables against
the Python mcap reader decoding it, and `mfea_rl.vector` against Gymnasium's SyncVectorEnv,
EnvPool and gymnax, all in one run on the same machine.

    python analysis/bench/python_package.py [--log LOG] [--threads 2] [--envs 1024,8192]

Without `--log` the script makes the usual 43 MB log (one CEC 2017 run of the MFEA, 100,100
evaluations) with the `mfea-rl` command of its venv. Every vector engine runs the same loop:
numpy draws the actions each step (`integers` for discrete tasks, float32 `uniform` torques for
Pendulum), then one `step` of all environments; env steps per second over about 2 s after a
warm-up. An engine whose package is missing is left out, saying so. Needs, besides the package:
`mcap`, `mcap-protobuf-support`, and for the comparisons `envpool`, `gymnax` (with `jax`, `six`).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mfea_rl
from mfea_rl import vector

REPO = Path(__file__).resolve().parents[2]
TASKS = ["CartPole-v1", "Acrobot-v1", "Pendulum-v1"]


def make_log(folder: str) -> Path:
    command = Path(sys.executable).parent / "mfea-rl"
    subprocess.run(
        [str(command), "evolve", str(REPO / "pipelines/cec17.toml"), "--experiment", "CI-HS-mfea", "--run", "0",
         "--out", folder, "--quiet"],
        check=True,
    )
    return Path(folder) / "CI-HS-mfea" / "run-0" / "evolve.mcap"


def bench_read(path: Path):
    mfea_rl.read_log(path)  # a log just written is still being flushed: read it once first
    best = float("inf")
    for _ in range(5):
        started = time.perf_counter()
        tables = mfea_rl.read_log(path)
        best = min(best, time.perf_counter() - started)
    ours = sum(t.num_rows for k, t in tables.items() if k != "/run") + 1
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    started = time.perf_counter()
    theirs = 0
    with open(path, "rb") as f:
        for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            theirs += 1
    decoded = time.perf_counter() - started
    assert ours == theirs, (ours, theirs)
    size = path.stat().st_size / 1e6
    print(f"\n## Reading a {size:.0f} MB log ({ours:,} messages)\n")
    print("| reader | seconds | |\n|---|---|---|")
    print(f"| `mfea_rl.read_log` (Arrow tables, best of 5) | {best:.3f} | {decoded / best:.0f}x |")
    print(f"| Python `mcap` reader, `iter_decoded_messages` | {decoded:.2f} | 1x |")


def draw(rng, task, n):
    if task == "Pendulum-v1":
        return rng.uniform(-2.0, 2.0, size=(n, 1)).astype(np.float32)
    return rng.integers(0, 3 if task == "Acrobot-v1" else 2, size=n)


def timed(step, task, n, seconds=2.0):
    """Env steps per second of `step(actions)` in the common loop."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        step(draw(rng, task, n))
    steps, started = 0, time.perf_counter()
    while time.perf_counter() - started < seconds:
        for _ in range(10):
            step(draw(rng, task, n))
        steps += 10
    return steps * n / (time.perf_counter() - started)


def ours(task, n, threads):
    env = vector.make(task, n, threads=threads)
    env.reset(seed=0)
    return env.step


def sync_vector_env(task, n, threads):
    import gymnasium as gym

    env = gym.make_vec(task, num_envs=n, vectorization_mode="sync")
    env.reset(seed=0)
    return env.step


def envpool_env(task, n, threads):
    import envpool

    env = envpool.make(task, env_type="gymnasium", num_envs=n, batch_size=n, num_threads=threads, seed=0)
    env.reset()
    return env.step


def gymnax_env(task, n, threads):
    import gymnax
    import jax

    env, params = gymnax.make(task)
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    step_all = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    held = {"state": state, "key": jax.random.PRNGKey(1), "t": 0}

    def step(actions):
        held["t"] += 1
        keys = jax.random.split(jax.random.fold_in(held["key"], held["t"]), n)
        actions = actions[:, 0] if actions.ndim == 2 else actions
        _, held["state"], reward, done, _ = step_all(keys, held["state"], actions, params)
        reward.block_until_ready()

    return step


ENGINES = [
    ("mfea-rl `vector`", ours),
    ("mfea-rl `vector`, 1 thread", lambda t, n, _: ours(t, n, 1)),
    ("EnvPool", envpool_env),
    ("gymnax (jit, vmap)", gymnax_env),
    ("Gymnasium SyncVectorEnv", sync_vector_env),
]


def bench_vector(sizes, threads):
    print(f"\n## Vector environments: million env steps per second ({threads} threads where an engine takes them)\n")
    header = "| engine | " + " | ".join(f"{t} {n:,}" for t in TASKS for n in sizes) + " |"
    print(header + "\n|---|" + "---|" * (len(TASKS) * len(sizes)))
    baseline = {}
    for name, make in ENGINES:
        cells = []
        for task in TASKS:
            for n in sizes:
                if make is sync_vector_env and n > 1024:
                    cells.append("(not run)")
                    continue
                try:
                    rate = timed(make(task, n, threads), task, n, seconds=1.0 if make is sync_vector_env else 2.0)
                except ImportError as error:
                    cells.append(f"missing: {error.name}")
                    continue
                if make is envpool_env:
                    baseline[(task, n)] = rate
                cells.append(f"{rate / 1e6:.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    return baseline


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--log", type=Path)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--envs", default="1024,8192")
    args = parser.parse_args()
    print(f"# mfea-rl Python package, {time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as folder:
        bench_read(args.log or make_log(folder))
    bench_vector([int(n) for n in args.envs.split(",")], args.threads)


if __name__ == "__main__":
    main()
