"""The Python package, tested from the wheel installed in the test venv (`.ci/run` runs
`pip install .` into it, then `pytest tests/python/test_package.py`).

Logs are checked against the Python mcap reader's own decoding, message for message; the vector
environments against Gymnasium's `SyncVectorEnv`, bit for bit.
"""

import math
import os
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pyarrow.parquet as pq
import pytest
from google.protobuf.descriptor import FieldDescriptor
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import mfea_rl
from mfea_rl import vector

REPO = Path(__file__).resolve().parents[2]
MFEA_RL = Path(sys.executable).parent / "mfea-rl"

EVERY_ALGORITHM = """
name = "every-algorithm"
seed = 5
[defaults]
population = 10
generations = 3
episodes = 2
max_steps = 40
test_episodes = 3
runs = 1
steps = 160
eval_every = 80
warmup = 20
hidden = [8]
shared_layers = 1
"""
ALGORITHMS = [
    ("mfea", '["cartpole:A", "acrobot:A"]', ""),
    ("mfea2", '["cartpole:A", "acrobot:A"]', ""),
    ("amfea", '["cartpole:A", "cartpole:B"]', ""),
    ("sequential-transfer", '["cartpole:A", "cartpole:B"]', 'source = "cartpole:A"\n'),
    ("mfea-dql", '["cartpole:A", "cartpole:B"]', ""),
    ("dqn", '["cartpole:A"]', ""),
    ("ddpg", '["pendulum:A"]', ""),
    ("dql-transfer", '["cartpole:A", "cartpole:B"]', 'source = "cartpole:A"\n'),
    ("multitask-dql", '["cartpole:A", "cartpole:B"]', ""),
]


def write_every_algorithm(folder: Path, extra: str = "") -> Path:
    text = EVERY_ALGORITHM + extra
    for name, tasks, more in ALGORITHMS:
        text += f'[[experiment]]\nname = "{name}"\nalgorithm = "{name}"\ntasks = {tasks}\n{more}'
    path = folder / "every-algorithm.toml"
    path.write_text(text)
    return path


def cli(*args, check=True):
    ran = subprocess.run([str(MFEA_RL), *map(str, args)], capture_output=True, text=True)
    if check:
        assert ran.returncode == 0, ran.stderr
    return ran


@pytest.fixture(scope="session")
def every_log(tmp_path_factory):
    """Every algorithm's log, and (same runs) written with compact genes."""
    folder = tmp_path_factory.mktemp("logs")
    pipeline = write_every_algorithm(folder)
    cli("pipeline", pipeline, "--out", folder / "out", "--quiet")
    cli("evolve", pipeline, "--out", folder / "compact", "--compact-genes", "--quiet")
    return folder


def log_of(folder: Path, algorithm: str, out: str = "out") -> Path:
    return folder / out / algorithm / "run-0" / "evolve.mcap"


def same(a, b) -> bool:
    """Equality with floats by their bits (NaN equal to itself, -0.0 not equal to 0.0)."""
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, float) and isinstance(b, float) and struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def repeated(field) -> bool:
    return field.is_repeated


def as_python(message) -> dict:
    """A protobuf message as read_log's rows say it: every field, enums by name, absent
    messages None."""
    row = {}
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)

        def one(v):
            if field.type == FieldDescriptor.TYPE_MESSAGE:
                return as_python(v)
            if field.type == FieldDescriptor.TYPE_ENUM:
                known = field.enum_type.values_by_number.get(v)
                return known.name if known else str(v)
            return v

        if repeated(field):
            row[field.name] = [one(v) for v in value]
        elif field.type == FieldDescriptor.TYPE_MESSAGE and not message.HasField(field.name):
            row[field.name] = None
        else:
            row[field.name] = one(value)
    return row


def decoded_by_mcap(path: Path) -> dict:
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            row = as_python(decoded)
            if channel.topic != "/run":
                row = {"log_time": message.log_time, "sequence": message.sequence, **row}
            topics.setdefault(channel.topic, []).append(row)
    return topics


def test_the_package_is_imported_from_the_installed_wheel_with_its_command_on_the_venvs_path():
    assert not Path(mfea_rl.__file__).resolve().is_relative_to(REPO / "python"), mfea_rl.__file__
    assert shutil.which("mfea-rl", path=str(MFEA_RL.parent)) == str(MFEA_RL)
    ran = cli("--version")
    assert ran.stdout.strip() == f"mfea-rl {mfea_rl.__version__}"


@pytest.mark.parametrize("algorithm", [a for a, _, _ in ALGORITHMS])
def test_read_log_equals_what_the_mcap_reader_decodes_message_for_message(every_log, algorithm):
    path = log_of(every_log, algorithm)
    expected = decoded_by_mcap(path)
    tables = mfea_rl.read_log(path)
    assert same(tables["/run"], expected["/run"][0])
    assert set(tables) == {"/run", *mfea_rl.TOPICS[1:]}
    for topic in mfea_rl.TOPICS[1:]:
        rows = tables[topic].to_pylist()
        assert len(rows) == len(expected.get(topic, [])), topic
        for i, (row, want) in enumerate(zip(rows, expected.get(topic, []))):
            assert same(row, want), f"{algorithm} {topic} message {i}: {row} != {want}"
    assert tables["/genomes"].num_rows > 0 and tables["/evaluations"].num_rows > 0


@pytest.mark.parametrize("algorithm", ["mfea", "amfea", "mfea-dql"])
def test_a_compact_logs_genes_column_holds_the_same_genes_as_the_plain_log(every_log, algorithm):
    plain = mfea_rl.read_log(log_of(every_log, algorithm), ["genomes"])["/genomes"]
    compact = mfea_rl.read_log(log_of(every_log, algorithm, "compact"), ["genomes"])["/genomes"]
    assert compact.column("compact").null_count < compact.num_rows, "no genome was written compactly"
    assert same(compact.column("genes").to_pylist(), plain.column("genes").to_pylist())
    assert compact.drop_columns(["compact"]).equals(plain.drop_columns(["compact"]))


def test_iter_batches_streams_the_rows_of_read_log_in_batches_of_at_most_the_size_asked(every_log):
    path = log_of(every_log, "mfea")
    whole = mfea_rl.read_log(path)
    seen = {}
    for topic, batch in mfea_rl.iter_batches(path, batch_size=7):
        assert 0 < batch.num_rows <= 7
        seen.setdefault(topic, []).extend(batch.to_pylist())
    for topic, rows in seen.items():
        assert same(rows, whole[topic].to_pylist()), topic
    assert {t for t in mfea_rl.TOPICS[1:] if whole[t].num_rows} == set(seen)


def cli_error(*args) -> str:
    ran = cli(*args, check=False)
    assert ran.returncode != 0
    return ran.stderr.strip().removeprefix("error: ")


def test_a_cut_or_foreign_file_raises_log_error_with_the_command_lines_message(every_log, tmp_path):
    whole = log_of(every_log, "mfea").read_bytes()
    complete = mfea_rl.read_log(log_of(every_log, "mfea"))
    final = complete["/generations"].column("generation").to_pylist()[-1]
    cut = tmp_path / "evolve.mcap"
    # A small log's index is much of its file: cut it where a generation is lost.
    for eighths in range(6, 0, -1):
        cut.write_bytes(whole[: len(whole) * eighths // 8])
        with pytest.raises(mfea_rl.LogError) as caught:
            mfea_rl.read_log(cut)
        assert str(caught.value) == cli_error("replay", cut)
        with pytest.warns(mfea_rl.PartialLogWarning, match="last complete generation"):
            kept = mfea_rl.read_log(cut, partial=True)
        last = kept["/generations"].column("generation").to_pylist()[-1]
        if last < final:
            break
    assert last < final
    # Streamed in small batches, a partial read hands out no row it later finds incomplete.
    with pytest.warns(mfea_rl.PartialLogWarning):
        streamed = {}
        for topic, batch in mfea_rl.iter_batches(cut, batch_size=3, partial=True):
            streamed.setdefault(topic, []).extend(batch.to_pylist())
    for topic, table in kept.items():
        if topic != "/run":
            assert same(streamed.get(topic, []), table.to_pylist()), topic
    # What is kept is the whole log's first messages, up to and including the last complete generation.
    for topic in ["/genomes", "/evaluations", "/matings", "/generations"]:
        rows = kept[topic].to_pylist()
        assert rows and max(r["generation"] for r in rows) == last, topic
        assert same(rows, complete[topic].to_pylist()[: len(rows)]), topic
        assert complete[topic].slice(len(rows)).column("generation").to_pylist()[0] > last, topic

    foreign = tmp_path / "table.parquet"
    shutil.copy(next(log_of(every_log, "mfea").parent.glob("*.parquet")), foreign)
    with pytest.raises(mfea_rl.LogError) as caught:
        mfea_rl.read_log(foreign)
    assert str(caught.value) == cli_error("replay", foreign)
    with pytest.raises(mfea_rl.Error, match="unknown log channel `genome`; did you mean `/genomes`?"):
        mfea_rl.read_log(log_of(every_log, "mfea"), ["genome"])


def test_lineage_is_the_ancestry_table_the_genomes_table_implies(every_log):
    path = log_of(every_log, "mfea")
    genomes = {g["id"]: g for g in mfea_rl.read_log(path, ["genomes"])["/genomes"].to_pylist()}
    last = max(genomes)
    table = mfea_rl.lineage(path, last)
    rows = table.to_pylist()
    assert rows[0]["genome_id"] == last and rows[0]["depth"] == 0
    ids = {r["genome_id"] for r in rows}
    for row in rows:
        genome = genomes[row["genome_id"]]
        assert row["parents"] == genome["parents"] and set(row["parents"]) <= ids
        assert row["crosses_tasks"] == any(genomes[p]["skill_factor"] != genome["skill_factor"] for p in genome["parents"])
    with pytest.raises(mfea_rl.Error, match=f"genome {last + 1}"):
        mfea_rl.lineage(path, last + 1)


def test_a_policy_computes_the_actions_replay_recorded(every_log):
    for algorithm in ["mfea", "ddpg"]:
        policies = mfea_rl.policies(log_of(every_log, algorithm).parent)
        steps = pq.read_table(log_of(every_log, algorithm).parent / "trajectories.parquet").to_pandas()
        assert policies
        for policy in policies:
            rows = steps[(steps.genome_id == policy.genome_id) & (steps.task == policy.task)]
            obs = rows[[f"obs_{i}" for i in range(len(policy.observation))]].to_numpy(np.float32)
            same_episode = rows.episode.to_numpy()[1:] == rows.episode.to_numpy()[:-1]
            actions = policy(obs[:-1])[same_episode]
            if policy.action_rule == "argmax":
                assert (actions[:, ] == rows.action_discrete.to_numpy()[1:][same_episode]).all()
            else:
                recorded = rows.action_continuous.to_numpy()[1:][same_episode]
                assert (actions[:, 0].astype(np.float64) == recorded).all()


def test_run_pipeline_runs_the_stages_and_ctrl_c_stops_it_after_the_generation(tmp_path):
    quick = tmp_path / "quick.toml"
    quick.write_text(EVERY_ALGORITHM + '[[experiment]]\nname = "one"\ntasks = ["cartpole:A"]\n')
    out = mfea_rl.run_pipeline(quick, tmp_path / "quick", quiet=True)
    assert (Path(out) / "analysis" / "report.html").is_file()

    long = tmp_path / "long.toml"
    long.write_text(
        'name = "long"\nseed = 1\n[defaults]\npopulation = 60\ngenerations = 3000\nepisodes = 4\nruns = 1\n'
        '[[experiment]]\nname = "slow"\ntasks = ["acrobot:A", "acrobot:B"]\n'
    )
    before = signal.getsignal(signal.SIGINT)
    partial = tmp_path / "long" / "slow" / "run-0" / "evolve.mcap.partial"

    def press_ctrl_c():
        # Once the run's log exists its handler is in place (a Ctrl-C before it would reach
        # Python's, which cannot stop Rust code); after 60 s in any case.
        deadline = time.monotonic() + 60
        while not partial.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGINT)

    presser = threading.Thread(target=press_ctrl_c)
    presser.start()
    with pytest.raises(mfea_rl.Interrupted) as caught:
        mfea_rl.run_pipeline(long, tmp_path / "long", quiet=True)
    presser.join()
    assert isinstance(caught.value, KeyboardInterrupt)
    assert "0 of the 1 runs are complete" in str(caught.value), caught.value
    assert (tmp_path / "long" / "slow" / "run-0" / "evolve.mcap.partial").exists()
    # Python's own Ctrl-C handler is back.
    assert signal.getsignal(signal.SIGINT) is before
    with pytest.raises(mfea_rl.Error, match="no experiment `nope`"):
        mfea_rl.run_pipeline(quick, tmp_path / "quick", experiments=["nope"])


PRESETS = {
    "CartPole-v1": {"A": {"length": 0.5}, "B": {"length": 0.6}, "C": {"length": 0.7}, "D": {"length": 0.4}},
    "Acrobot-v1": {p: {"link_length": v} for p, v in zip("ABCD", [1.0, 1.2, 1.4, 1.6])},
    "Pendulum-v1": {
        "A": {"max_speed": 8.0, "max_torque": 2.0},
        "B": {"max_speed": 6.0, "max_torque": 2.0},
        "C": {"max_speed": 10.0, "max_torque": 2.0},
        "D": {"max_speed": 8.0, "max_torque": 2.5},
    },
    "MountainCar-v0": {"A": {"force": 0.001}, "B": {"force": 0.0012}, "C": {"gravity": 0.0022}, "D": {"max_speed": 0.06}},
    "MountainCarContinuous-v0": {"A": {"power": 0.0015}, "B": {"power": 0.0018}, "C": {"power": 0.0012}, "D": {"max_speed": 0.06}},
}


def gymnasium_with(env_id, num_envs, params):
    """Gymnasium's SyncVectorEnv with the preset's constants set as our presets set them."""
    reference = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync")
    for env in reference.envs:
        u = env.unwrapped
        for key, value in params.items():
            if key == "link_length":
                u.LINK_LENGTH_1 = u.LINK_LENGTH_2 = value
            else:
                assert hasattr(u, key), key
                setattr(u, key, value)
        if env_id == "CartPole-v1":
            u.total_mass = u.masspole + u.masscart
            u.polemass_length = u.masspole * u.length
    return reference


def assert_same_step(ours, theirs, where):
    for name, a, b in zip(["observations", "rewards", "terminations", "truncations"], ours[:4], theirs[:4]):
        assert a.dtype == b.dtype and a.shape == b.shape, (where, name, a.dtype, b.dtype)
        assert a.tobytes() == b.tobytes(), (where, name, a, b)
    assert ours[4] == theirs[4] == {}, where


@pytest.mark.parametrize("env_id", vector.ENV_IDS)
@pytest.mark.parametrize("preset", "ABCD")
def test_a_random_rollout_equals_sync_vector_envs_bit_for_bit(env_id, preset):
    """10,000 steps of each of 3 environments, resets included, from the same seeds and the
    same actions (drawn from our action space, whose bounds follow the preset)."""
    num_envs = 3
    ours = vector.make(env_id, num_envs, preset=preset)
    theirs = gymnasium_with(env_id, num_envs, PRESETS[env_id][preset])
    if preset == "A":
        assert ours.single_observation_space == theirs.single_observation_space
        assert ours.single_action_space == theirs.single_action_space
        assert ours.observation_space == theirs.observation_space and ours.action_space == theirs.action_space
    a, b = ours.reset(seed=11), theirs.reset(seed=11)
    assert a[0].tobytes() == b[0].tobytes() and a[1] == b[1] == {}
    ours.action_space.seed(5)
    ended = 0
    for t in range(10_000):
        actions = ours.action_space.sample()
        one, other = ours.step(actions), theirs.step(actions)
        assert_same_step(one, other, (env_id, preset, t))
        ended += int(np.sum(one[2] | one[3]))
    assert ended > 0, "no episode ended: the resets were not exercised"


def test_threads_seed_lists_and_reset_masks_keep_gymnasiums_bits():
    # Acrobot steps 256 environments per thread's task, Pendulum 1,024: both split here.
    for env_id, n, draw in [
        ("Acrobot-v1", 1500, lambda rng, n: rng.integers(0, 3, size=n)),
        ("Pendulum-v1", 2500, lambda rng, n: rng.uniform(-2.5, 2.5, size=(n, 1)).astype(np.float32)),
    ]:
        single, threaded = vector.make(env_id, n), vector.make(env_id, n, threads=2)
        single.reset(seed=3), threaded.reset(seed=3)
        rng = np.random.default_rng(0)
        for t in range(600):
            actions = draw(rng, n)
            assert_same_step(single.step(actions), threaded.step(actions), (env_id, "threads", t))

    ours, theirs = vector.make("CartPole-v1", 4), gym.make_vec("CartPole-v1", num_envs=4, vectorization_mode="sync")
    seeds = [4, None, 9, 2**70]
    a, b = ours.reset(seed=seeds[:1] + [1] + seeds[2:]), theirs.reset(seed=seeds[:1] + [1] + seeds[2:])
    assert a[0].tobytes() == b[0].tobytes()
    for t in range(60):
        actions = np.array([t % 2, 1, 0, (t // 3) % 2])
        assert_same_step(ours.step(actions), theirs.step(actions), ("mask", t))
        if t % 17 == 5:
            mask = np.array([True, False, t % 2 == 1, True])
            a, b = ours.reset(seed=[t, None, None, 7], options={"reset_mask": mask}), theirs.reset(
                seed=[t, None, None, 7], options={"reset_mask": mask.copy()}
            )
            assert a[0].tobytes() == b[0].tobytes(), t


def test_wrong_actions_and_settings_are_refused_naming_what_is_wrong():
    env = vector.make("CartPole-v1", 3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"CartPole-v1: takes actions in 0\.\.2; environment 1 got 5"):
        env.step(np.array([0, 5, 1]))
    with pytest.raises(ValueError, match="takes integer actions"):
        env.step(np.array([0.0, 1.0, 1.0]))
    car = vector.make("MountainCarContinuous-v0", 2)
    car.reset(seed=0)
    with pytest.raises(ValueError, match="takes float32 actions"):
        car.step(np.zeros((2, 1), dtype=np.float64))
    with pytest.raises(ValueError, match="unknown preset `E` for cartpole"):
        vector.make("CartPole-v1", 2, preset="E")
    with pytest.raises(ValueError, match="unknown cartpole parameter `lenght`"):
        vector.make("CartPole-v1", 2, lenght=0.5)
    with pytest.raises(ValueError, match="unknown environment `LunarLander-v3`"):
        vector.make("LunarLander-v3", 2)
    assert math.isfinite(env.step(np.array([0, 1, 1]))[1].sum())


def test_the_cleanrl_style_dqn_example_learns_from_the_vector_env():
    ran = subprocess.run(
        [sys.executable, str(REPO / "examples/python/dqn_cartpole.py"), "--total-timesteps", "4000", "--learning-starts", "400"],
        capture_output=True,
        text=True,
    )
    assert ran.returncode == 0, ran.stderr
    assert "episodic_return=" in ran.stdout and "td_loss=" in ran.stdout, ran.stdout[-500:]
