"""mfea-rl's Gymnasium worker: steps Gymnasium environments for mfea-rl over stdin/stdout.

mfea-rl starts this script (`python -u -c <this file>`) in a pool of worker processes and owns
them; it is not meant to be run by hand. The protocol is binary and little-endian. Every frame
is a header `<B I` (a one-byte code, the payload's length) and the payload.

Requests (code):
  P  probe   JSON {"id", "kwargs"}: make the environment, reply its spaces as JSON
  M  make    u32 task, then JSON {"id", "kwargs"}: remember how to make task `task`
  R  reset   u32 task, u32 n, u64 seeds[n]: reset slots 0..n-1 of the task with those seeds
  S  step    u32 task, u32 n, u32 slots[n], actions: int64[n] (Discrete) or float32[n*k] (Box)
  T  step one  u32 task, then one action as in S: steps slot 0 of the task (a learner's session,
             one step per request, so the least per-request work)
  B  bench   JSON {"id", "kwargs", "steps", "resets", "seed"}: step it and reset it in plain
             Python loops, reply JSON {"steps", "step_seconds", "resets", "reset_seconds"}
             (Gymnasium's own costs, the baseline of the bridge's overhead)
  C  clock   reply JSON {"step_seconds", "reset_seconds", "busy_seconds", "idle_seconds"}: since
             the last C, the time inside Gymnasium's step and reset, handling requests (those
             calls included) and waiting for the next request; then start again from zero
  Q  quit
Replies: code O with the payload below, or E with a UTF-8 message.
  hello  (sent once, unasked) JSON {"gymnasium": version, "python": version}
  R      float32 obs[n*obs_dim]
  S      float32 obs[n*obs_dim], float64 rewards[n], uint8 flags[n] (1 terminated, 2 truncated)
  T      as S with n = 1

Observations are flattened and cast to float32, as the network reads them.
"""

import json
import signal
import struct
import sys
import time
import traceback

HEADER = struct.Struct("<BI")


def read_exactly(stream, n):
    data = bytearray()
    while len(data) < n:
        chunk = stream.read(n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return bytes(data)


def send(out, code, payload):
    out.write(HEADER.pack(ord(code), len(payload)) + payload)
    out.flush()


def finite_or_none(values):
    return [float(v) if abs(float(v)) != float("inf") else None for v in values]


class Worker:
    def __init__(self, gym, np):
        self.gym, self.np = gym, np
        self.factories = {}  # task -> (id, kwargs, spaces)
        self.envs = {}  # task -> [env, ...]
        self.mujoco_warnings_redirected = False
        self.clock = {"step_seconds": 0.0, "reset_seconds": 0.0, "busy_seconds": 0.0, "idle_seconds": 0.0}

    def make(self, env_id, kwargs):
        self.redirect_mujoco_warnings(env_id)
        return self.gym.make(env_id, **kwargs)

    def redirect_mujoco_warnings(self, env_id):
        """MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working folder, which is the
        user's: before a MuJoCo environment is made, send them to stderr instead (whose last
        lines go into the error of a worker that fails)."""
        if self.mujoco_warnings_redirected:
            return
        try:
            entry_point = str(self.gym.spec(env_id).entry_point)
        except Exception:
            return  # an unknown id: make says so
        if "mujoco" not in entry_point:
            return
        import mujoco

        mujoco.set_mju_user_warning(lambda text: print(f"MuJoCo warning: {text}", file=sys.stderr, flush=True))
        self.mujoco_warnings_redirected = True

    def spaces(self, env):
        gym, np = self.gym, self.np
        obs = env.observation_space
        if not isinstance(obs, gym.spaces.Box):
            raise ValueError(f"observation space {obs} is not a Box: mfea-rl's networks read flat vectors")
        act = env.action_space
        if isinstance(act, gym.spaces.Discrete):
            if int(act.start) != 0:
                raise ValueError(f"action space {act} does not start at 0")
            action = {"discrete": int(act.n)}
        elif isinstance(act, gym.spaces.Box) and len(act.shape) == 1:
            action = {"low": finite_or_none(act.low), "high": finite_or_none(act.high)}
        else:
            raise ValueError(f"action space {act} is neither Discrete nor a one-dimensional Box")
        limit = env.spec.max_episode_steps if env.spec is not None else None
        return {"obs_dim": int(np.prod(obs.shape)), "action": action, "max_episode_steps": limit or 0}

    def probe(self, request):
        env = self.make(request["id"], request["kwargs"])
        try:
            return self.spaces(env)
        finally:
            env.close()

    def bench(self, request):
        """Gymnasium's own step cost: a plain loop, fixed actions, a reset when an episode ends."""
        import time
        gym, np = self.gym, self.np
        env = self.make(request["id"], request["kwargs"])
        space = env.action_space
        discrete = isinstance(space, gym.spaces.Discrete)
        zero = None if discrete else np.zeros(space.shape, dtype=space.dtype)
        total, seed = int(request["steps"]), int(request["seed"])
        # Steps, with the resets between episodes left out of the time.
        env.reset(seed=seed)
        steps, episodes, step_seconds = 0, 0, 0.0
        while steps < total:
            started = time.perf_counter()
            for _ in range(min(1000, total - steps)):
                _, _, terminated, truncated, _ = env.step(steps % space.n if discrete else zero)
                steps += 1
                if terminated or truncated:
                    break
            step_seconds += time.perf_counter() - started
            if terminated or truncated:
                episodes += 1
                env.reset(seed=seed + episodes)
        resets = int(request["resets"])
        started = time.perf_counter()
        for k in range(resets):
            env.reset(seed=seed + k)
        reset_seconds = time.perf_counter() - started
        env.close()
        return {"steps": steps, "step_seconds": step_seconds, "resets": resets, "reset_seconds": reset_seconds}

    def register(self, task, request):
        env = self.make(request["id"], request["kwargs"])
        spaces = self.spaces(env)
        spaces["flat"] = len(env.observation_space.shape) == 1
        self.factories[task] = (request["id"], request["kwargs"], spaces)
        self.envs[task] = [env]

    def slots(self, task, n):
        envs = self.envs[task]
        env_id, kwargs, _ = self.factories[task]
        while len(envs) < n:
            envs.append(self.make(env_id, kwargs))
        return envs

    def reset(self, payload):
        np = self.np
        task, n = struct.unpack_from("<II", payload)
        seeds = struct.unpack_from(f"<{n}Q", payload, 8)
        obs_dim = self.factories[task][2]["obs_dim"]
        obs = np.empty((n, obs_dim), dtype=np.float32)
        envs = self.slots(task, n)
        started = time.perf_counter()
        for i, (env, seed) in enumerate(zip(envs, seeds)):
            o, _ = env.reset(seed=int(seed))
            obs[i] = np.asarray(o, dtype=np.float32).reshape(-1)
        self.clock["reset_seconds"] += time.perf_counter() - started
        return obs.tobytes()

    def step(self, payload):
        np = self.np
        task, n = struct.unpack_from("<II", payload)
        slots = struct.unpack_from(f"<{n}I", payload, 8)
        spaces = self.factories[task][2]
        offset = 8 + 4 * n
        if "discrete" in spaces["action"]:
            actions = struct.unpack_from(f"<{n}q", payload, offset)
        else:
            k = len(spaces["action"]["low"])
            actions = np.frombuffer(payload, dtype="<f4", count=n * k, offset=offset).reshape(n, k)
        envs = self.envs[task]
        # The least Python per step (it is the bridge's cost over Gymnasium's own): the steps
        # first, then every observation cast to float32 at once (as assigning them one by one
        # would: the same rounding), rewards and flags.
        clock, in_step, stepped = time.perf_counter, 0.0, []
        for slot, action in zip(slots, actions):
            started = clock()
            stepped.append(envs[slot].step(action))
            in_step += clock() - started
        self.clock["step_seconds"] += in_step
        if spaces["flat"]:
            obs = np.array([s[0] for s in stepped], dtype=np.float32)
        else:
            obs = np.array([np.asarray(s[0]).reshape(-1) for s in stepped], dtype=np.float32)
        rewards = np.array([s[1] for s in stepped], dtype="<f8")
        flags = bytes((1 if s[2] else 0) | (2 if s[3] else 0) for s in stepped)
        return obs.tobytes() + rewards.tobytes() + flags


    def step_one(self, payload):
        (task,) = struct.unpack_from("<I", payload)
        spaces = self.factories[task][2]
        if "discrete" in spaces["action"]:
            (action,) = struct.unpack_from("<q", payload, 4)
        else:
            action = self.np.frombuffer(payload, dtype="<f4", offset=4)
        started = time.perf_counter()
        o, r, terminated, truncated, _ = self.envs[task][0].step(action)
        self.clock["step_seconds"] += time.perf_counter() - started
        flags = (1 if terminated else 0) | (2 if truncated else 0)
        return self.np.asarray(o, dtype=self.np.float32).tobytes() + struct.pack("<dB", r, flags)


def describe(error):
    lines = traceback.format_exception_only(type(error), error)
    return "".join(lines).strip()


def main():
    # mfea-rl starts us in a process group of our own; should a Ctrl-C reach us all the same, it
    # is mfea-rl's to handle (it stops after the current generation and tells us to quit).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    stdin, out = sys.stdin.buffer, sys.stdout.buffer
    # Anything a library prints must not corrupt the frames: stdout is ours alone.
    sys.stdout = sys.stderr
    try:
        import gymnasium as gym
        import numpy as np
    except ImportError as error:
        send(out, "E", f"{sys.executable} cannot import gymnasium ({error}); install it with "
                       f"`{sys.executable} -m pip install gymnasium`, or set MFEA_RL_PYTHON to a Python "
                       f"that has it".encode())
        return
    send(out, "O", json.dumps({"gymnasium": gym.__version__, "python": sys.version.split()[0]}).encode())
    worker = Worker(gym, np)
    replied = time.perf_counter()
    while True:
        try:
            code, length = HEADER.unpack(read_exactly(stdin, HEADER.size))
            payload = read_exactly(stdin, length)
        except EOFError:
            return
        code = chr(code)
        received = time.perf_counter()
        try:
            if code == "Q":
                return
            elif code == "C":
                # The wait for this request is not the bridge's: it is the caller's pause.
                reply = json.dumps(worker.clock).encode()
                worker.clock = dict.fromkeys(worker.clock, 0.0)
                send(out, "O", reply)
                replied = time.perf_counter()
                continue
            elif code == "B":
                reply = json.dumps(worker.bench(json.loads(payload))).encode()
            elif code == "P":
                reply = json.dumps(worker.probe(json.loads(payload))).encode()
            elif code == "M":
                (task,) = struct.unpack_from("<I", payload)
                worker.register(task, json.loads(payload[4:]))
                reply = b""
            elif code == "R":
                reply = worker.reset(payload)
            elif code == "S":
                reply = worker.step(payload)
            elif code == "T":
                reply = worker.step_one(payload)
            else:
                raise ValueError(f"unknown request {code!r}")
        except Exception as error:  # reported to mfea-rl, which stops the run with it
            send(out, "E", describe(error).encode())
            continue
        send(out, "O", reply)
        now = time.perf_counter()
        worker.clock["idle_seconds"] += received - replied
        worker.clock["busy_seconds"] += now - received
        replied = now


if __name__ == "__main__":
    main()
