"""Writes golden trajectories from real Gymnasium for the Rust physics tests.

Output (in the folder given as argv[1]):
  classic-control.in.jsonl        inputs, in `mfea-rl simulate`'s input format
  classic-control.expected.jsonl  Gymnasium's steps, in `mfea-rl simulate`'s output format
  coverage.json                   which traps each trajectory exercises (terminate, truncate,
                                  wrap, clamp, clip), so the tests can check the data still does

Every float is written with Python's repr (shortest round trip); observations are the float32
values Gymnasium returns, written as the float64 holding them exactly. Pendulum torques are
passed as float64 arrays, as mfea-rl passes them.
"""

import json
import math
import sys

import gymnasium as gym
import numpy as np

GYM_IDS = {"cartpole": "CartPole-v1", "acrobot": "Acrobot-v1", "pendulum": "Pendulum-v1",
           "mountaincar": "MountainCar-v0", "mountaincar_continuous": "MountainCarContinuous-v0"}
TIME_LIMITS = {"cartpole": 500, "acrobot": 500, "pendulum": 200, "mountaincar": 200,
               "mountaincar_continuous": 999}
CONTINUOUS = {"pendulum", "mountaincar_continuous"}

# Table I of the paper.
PRESETS = {
    "cartpole": {"A": {"length": 0.5}, "B": {"length": 0.6}, "C": {"length": 0.7}, "D": {"length": 0.4}},
    "acrobot": {"A": {"link_length": 1.0}, "B": {"link_length": 1.2}, "C": {"link_length": 1.4},
                "D": {"link_length": 1.6}},
    "pendulum": {"A": {"max_speed": 8.0, "max_torque": 2.0}, "B": {"max_speed": 6.0, "max_torque": 2.0},
                 "C": {"max_speed": 10.0, "max_torque": 2.0}, "D": {"max_speed": 8.0, "max_torque": 2.5}},
}
# Ours (src/env/mountain_car.rs): one constant changed per preset.
CAR_PRESETS = {
    "mountaincar": {"A": {"force": 0.001}, "B": {"force": 0.0012}, "C": {"gravity": 0.0022},
                    "D": {"max_speed": 0.06}},
    "mountaincar_continuous": {"A": {"power": 0.0015}, "B": {"power": 0.0018}, "C": {"power": 0.0012},
                               "D": {"max_speed": 0.06}},
}
ALL_PRESETS = {**PRESETS, **CAR_PRESETS}


def apply_params(env_name, env, params):
    u = env.unwrapped
    for key, value in params.items():
        if env_name == "acrobot":
            if key == "link_length":
                u.LINK_LENGTH_1 = value
                u.LINK_LENGTH_2 = value
            else:
                attr = key if key == "dt" else key.upper()
                assert hasattr(u, attr), attr
                setattr(u, attr, value)
        else:
            assert hasattr(u, key), key
            setattr(u, key, value)
    if env_name == "cartpole":  # derived constants, computed once in CartPoleEnv.__init__
        u.total_mass = u.masspole + u.masscart
        u.polemass_length = u.masspole * u.length


def state_of(env_name, env):
    return [float(v) for v in np.asarray(env.unwrapped.state, dtype=np.float64)]


def run(env_name, params, initial_state, policy, max_steps=None):
    """Steps real Gymnasium from `initial_state`, choosing actions with `policy(state, t)`."""
    limit = TIME_LIMITS[env_name] if max_steps is None else min(max_steps, TIME_LIMITS[env_name])
    env = gym.make(GYM_IDS[env_name], max_episode_steps=limit)
    env.reset(seed=0)
    apply_params(env_name, env, params)
    env.unwrapped.state = np.array(initial_state, dtype=np.float64)
    actions, steps = [], []
    t = 0
    while True:
        t += 1
        action = policy(np.array(env.unwrapped.state), t)
        if env_name == "pendulum":
            obs, reward, terminated, truncated, _ = env.step(np.array([action], dtype=np.float64))
            actions.append(float(action))
        elif env_name == "mountaincar_continuous":
            # The action space's own dtype; mfea-rl takes the float32 of the number it is given.
            obs, reward, terminated, truncated, _ = env.step(np.array([action], dtype=np.float32))
            actions.append(float(action))
        else:
            obs, reward, terminated, truncated, _ = env.step(int(action))
            actions.append(int(action))
        steps.append({
            "t": t,
            "action": actions[-1],
            "obs": [float(v) for v in np.asarray(obs, dtype=np.float32)],
            "state": state_of(env_name, env),
            "reward": float(reward),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
        })
        if terminated or truncated:
            return actions, steps


def coverage(env_name, params, initial_state, steps):
    """Names the traps a trajectory exercises, from Gymnasium's own output."""
    seen = set()
    last = steps[-1]
    if last["terminated"]:
        seen.add("terminate")
    if last["truncated"]:
        seen.add("truncate")
    prev = initial_state
    for step in steps:
        s = step["state"]
        if env_name == "cartpole" and step["terminated"]:
            seen.add("terminate on x" if abs(s[0]) > params.get("x_threshold", 2.4) else "terminate on theta")
        if env_name == "acrobot":
            # Integration without wrapping would move an angle by far less than 2 pi in one step.
            if any(abs(s[i] - prev[i]) > math.pi for i in (0, 1)):
                seen.add("wrap")
            if abs(s[2]) == 4 * math.pi or abs(s[3]) == 9 * math.pi:
                seen.add("clamp")
        if env_name == "pendulum":
            max_speed = params.get("max_speed", 8.0)
            max_torque = params.get("max_torque", 2.0)
            if abs(s[1]) == max_speed:
                seen.add("clamp")
            if abs(step["action"]) > max_torque:
                seen.add("clip")
            if abs(s[0]) > math.pi:
                seen.add("unwrapped angle")
        if env_name.startswith("mountaincar"):
            max_speed = params.get("max_speed", 0.07)
            if abs(s[1]) in (max_speed, float(np.float32(max_speed))):
                seen.add("speed clip")
            if s[0] in (-1.2, float(np.float32(-1.2))) and s[1] == 0.0 and prev[1] < 0:
                seen.add("left wall")
            if env_name in CONTINUOUS and abs(step["action"]) > 1.0:
                seen.add("action clip")
        prev = s
    return sorted(seen)


def gym_reset_state(env_name, seed):
    env = gym.make(GYM_IDS[env_name])
    env.reset(seed=seed)
    return state_of(env_name, env)


def main(out_dir):
    rng = np.random.default_rng(20261212)
    cases = []  # (traj_id, env, spec, params, initial_state, policy, max_steps)

    def random_discrete(n):
        return lambda s, t: int(rng.integers(n))

    for env_name, presets in PRESETS.items():
        for letter, preset_params in presets.items():
            spec = f"{env_name}:{letter}"
            seed = len(cases)
            if env_name == "cartpole":
                cases.append((f"{spec}/random", env_name, spec, {}, gym_reset_state(env_name, seed),
                              random_discrete(2), None))
                # A PD controller that balances for the whole episode: truncation at 500.
                cases.append((f"{spec}/balance", env_name, spec, {}, gym_reset_state(env_name, seed + 1),
                              lambda s, t: int(s[2] + 0.3 * s[3] + 0.01 * s[0] + 0.05 * s[1] > 0), None))
                # Balances while coasting off the track: terminates on the cart position.
                cases.append((f"{spec}/drift", env_name, spec, {}, [1.5, 1.0, 0.0, 0.0],
                              lambda s, t: int(s[2] + 0.3 * s[3] > 0), None))
                # The episode cap on top of the time limit.
                cases.append((f"{spec}/capped", env_name, spec, {}, gym_reset_state(env_name, seed + 2),
                              lambda s, t: int(s[2] + 0.3 * s[3] > 0), 300))
            elif env_name == "acrobot":
                cases.append((f"{spec}/random", env_name, spec, {}, gym_reset_state(env_name, seed),
                              random_discrete(3), None))
                # Energy pumping: swings up and terminates.
                cases.append((f"{spec}/pump", env_name, spec, {}, gym_reset_state(env_name, seed + 1),
                              lambda s, t: 2 if s[2] + s[3] > 0 else 0, None))
                # Fast spins: angle wrapping and both velocity clamps from the first step.
                cases.append((f"{spec}/spin", env_name, spec, {}, [3.0, -3.1, 20.0, -40.0],
                              random_discrete(3), 120))
            else:
                cases.append((f"{spec}/random", env_name, spec, {}, gym_reset_state(env_name, seed),
                              lambda s, t: float(rng.uniform(-3.0, 3.0)), None))
                # Bang-bang pumping: torque clipping, the speed limit, angles far beyond pi.
                cases.append((f"{spec}/pump", env_name, spec, {}, gym_reset_state(env_name, seed + 1),
                              lambda s, t: 5.0 if s[1] >= 0 else -5.0, None))
                cases.append((f"{spec}/overspeed", env_name, spec, {}, [-7.5, 14.0],
                              lambda s, t: float(rng.normal(0.0, 2.0)), 60))

    # Custom variants: every other physical constant away from its default.
    cases.append(("cartpole-custom", "cartpole", "cartpole",
                  {"length": 0.55, "gravity": 9.81, "masscart": 1.3, "masspole": 0.15, "force_mag": 12.0,
                   "tau": 0.015, "x_threshold": 2.0, "theta_threshold_radians": 0.25},
                  gym_reset_state("cartpole", 100), lambda s, t: int(s[2] + 0.3 * s[3] > 0), None))
    cases.append(("acrobot-custom", "acrobot", "acrobot",
                  {"link_length": 1.3, "link_mass_1": 1.2, "link_mass_2": 0.8, "link_com_pos_1": 0.45,
                   "link_com_pos_2": 0.55, "link_moi": 0.9, "dt": 0.1, "max_vel_1": 10.0, "max_vel_2": 25.0},
                  gym_reset_state("acrobot", 101), lambda s, t: 2 if s[2] + s[3] > 0 else 0, None))
    cases.append(("pendulum-custom", "pendulum", "pendulum",
                  {"max_speed": 7.0, "max_torque": 1.5, "g": 9.81, "m": 1.2, "l": 0.9, "dt": 0.04},
                  gym_reset_state("pendulum", 102), lambda s, t: 3.0 if s[1] >= 0 else -3.0, None))

    # The mountain cars, after everything else so the earlier cases keep their random draws.
    def along_velocity(push):
        return lambda s, t: push(1.0 if s[1] >= 0 else -1.0)

    for env_name, presets in CAR_PRESETS.items():
        continuous = env_name in CONTINUOUS
        for letter in presets:
            spec = f"{env_name}:{letter}"
            seed = len(cases)
            if continuous:
                random_policy = lambda s, t: float(rng.uniform(-1.5, 1.5))
                pump = along_velocity(lambda d: 0.8 * d)  # in range: float32 arithmetic throughout
                hard = along_velocity(lambda d: 1.7 * d)  # clipped: Python floats enter
            else:
                random_policy = random_discrete(3)
                pump = along_velocity(lambda d: 2 if d > 0 else 0)
                hard = pump
            # Random pushes rarely climb the hill: the time limit (200 / 999).
            cases.append((f"{spec}/random", env_name, spec, {}, gym_reset_state(env_name, seed),
                          random_policy, None))
            # Pushing along the velocity swings up, bouncing off the left wall on the way.
            cases.append((f"{spec}/pump", env_name, spec, {}, gym_reset_state(env_name, seed + 1), pump, None))
            cases.append((f"{spec}/hard", env_name, spec, {}, [-1.0, -0.05], hard, None))
            # Close to the speed limit and still pushing: velocity clipping.
            cases.append((f"{spec}/overspeed", env_name, spec, {}, [-1.1, 0.065], hard, 40))
            cases.append((f"{spec}/capped", env_name, spec, {}, gym_reset_state(env_name, seed + 2),
                          random_policy, 150))
    cases.append(("mountaincar-custom", "mountaincar", "mountaincar",
                  {"force": 0.0015, "gravity": 0.003, "max_speed": 0.05, "goal_position": 0.4,
                   "goal_velocity": 0.01}, gym_reset_state("mountaincar", 103),
                  along_velocity(lambda d: 2 if d > 0 else 0), None))
    cases.append(("mountaincar_continuous-custom", "mountaincar_continuous", "mountaincar_continuous",
                  {"power": 0.002, "max_speed": 0.05, "goal_position": 0.4, "goal_velocity": 0.01},
                  gym_reset_state("mountaincar_continuous", 104), along_velocity(lambda d: 0.9 * d), None))

    inputs, outputs, cover = [], [], {}
    for traj_id, env_name, spec, params, initial_state, policy, max_steps in cases:
        resolved = dict(ALL_PRESETS[env_name][spec.split(":")[1]]) if ":" in spec else {}
        resolved.update(params)
        actions, steps = run(env_name, resolved, initial_state, policy, max_steps)
        request = {"traj_id": traj_id, "env": spec, "params": params, "initial_state": initial_state,
                   "actions": actions}
        if max_steps is not None:
            request["max_steps"] = max_steps
        inputs.append(request)
        outputs.append({"traj_id": traj_id, "steps": steps})
        cover[traj_id] = coverage(env_name, resolved, initial_state, steps)

    with open(f"{out_dir}/classic-control.in.jsonl", "w") as f:
        for line in inputs:
            f.write(json.dumps(line, separators=(",", ":")) + "\n")
    with open(f"{out_dir}/classic-control.expected.jsonl", "w") as f:
        for line in outputs:
            f.write(json.dumps(line, separators=(",", ":")) + "\n")
    with open(f"{out_dir}/coverage.json", "w") as f:
        json.dump({"gymnasium": gym.__version__, "numpy": np.__version__, "trajectories": cover}, f, indent=1)
        f.write("\n")
    for traj_id, traps in cover.items():
        print(f"{traj_id:28} {len(outputs[list(cover).index(traj_id)]['steps']):4} steps  {', '.join(traps)}")


if __name__ == "__main__":
    main(sys.argv[1])
