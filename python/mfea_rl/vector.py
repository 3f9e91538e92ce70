"""mfea-rl's built-in environments as a Gymnasium vector env, stepped in Rust.

`make("CartPole-v1", num_envs=1024)` behaves as `gymnasium.make_vec("CartPole-v1", 1024,
vectorization_mode="sync")` does: the same spaces and dtypes, `reset(seed=s)` seeding
environment i with s + i (numpy's generator, as Gymnasium's environments use it), the
next-step autoreset, empty infos, and the same float bits for the same seeds and actions.
Continuous actions keep Gymnasium's arithmetic of their dtype: float32 (the action space's) on
both, float64 on Pendulum too (MountainCarContinuous refuses float64, whose arithmetic it does
not reproduce). `preset` ("A" to "D", the paper's configurations) and parameters
(`length=0.6`) change the physics; Gymnasium's ids and ours (`cartpole`) are both accepted.
`threads` > 1 steps on several threads with the same bits.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _native

__all__ = ["ENV_IDS", "VectorEnv", "make"]

#: The environments, by Gymnasium id.
ENV_IDS = ("CartPole-v1", "Acrobot-v1", "Pendulum-v1", "MountainCar-v0", "MountainCarContinuous-v0")


def make(env_id: str, num_envs: int = 1, preset: str | None = None, threads: int = 1, **params: float) -> VectorEnv:
    """A `VectorEnv` of `num_envs` copies of `env_id` (see the module's description)."""
    return VectorEnv(env_id, num_envs, preset=preset, threads=threads, **params)


def _spaces(gym_id: str, params: dict[str, float]) -> tuple[spaces.Space, spaces.Space]:
    """The single observation and action spaces, as Gymnasium's environment builds them."""
    f32 = np.float32
    if gym_id == "CartPole-v1":
        theta = 12 * 2 * math.pi / 360
        high = np.array([2.4 * 2, np.inf, theta * 2, np.inf], dtype=f32)
        return spaces.Box(-high, high, dtype=f32), spaces.Discrete(2)
    if gym_id == "Acrobot-v1":
        high = np.array([1.0, 1.0, 1.0, 1.0, 4 * math.pi, 9 * math.pi], dtype=f32)
        return spaces.Box(low=-high, high=high, dtype=f32), spaces.Discrete(3)
    if gym_id == "Pendulum-v1":
        high = np.array([1.0, 1.0, params["max_speed"]], dtype=f32)
        torque = params["max_torque"]
        return spaces.Box(low=-high, high=high, dtype=f32), spaces.Box(low=-torque, high=torque, shape=(1,), dtype=f32)
    low = np.array([-1.2, -params["max_speed"]], dtype=f32)
    high = np.array([0.6, params["max_speed"]], dtype=f32)
    observation = spaces.Box(low, high, dtype=f32)
    if gym_id == "MountainCar-v0":
        return observation, spaces.Discrete(3)
    return observation, spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=f32)


class VectorEnv(gymnasium.vector.VectorEnv):
    """`num_envs` built-in environments of one configuration, stepped in Rust."""

    def __init__(self, env_id: str, num_envs: int, preset: str | None = None, threads: int = 1, **params: float):
        try:
            self._core = _native.VectorCore(env_id, int(num_envs), preset, [(k, float(v)) for k, v in params.items()], int(threads))
        except _native.Error as error:
            raise ValueError(str(error)) from None
        self.num_envs = int(num_envs)
        self.gym_id = self._core.gym_id
        self.single_observation_space, self.single_action_space = _spaces(self.gym_id, dict(self._core.params()))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = None
        self._observations = np.zeros((self.num_envs, self._core.obs_dim), dtype=np.float32)
        self._discrete = isinstance(self.single_action_space, spaces.Discrete)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """As `SyncVectorEnv.reset`: environment i from seed + i (or its own seed in a list);
        `options={"reset_mask": mask}` resets only those environments."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [None if s is None else int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"If seeds are passed as a list the length must match num_envs={self.num_envs} but got length={len(seeds)}."
                )
        if any(s is not None and s < 0 for s in seeds):
            raise ValueError(f"seeds must be non-negative integers, got {seed}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(f"reset options {sorted(options)} are not supported (only reset_mask)")
        if mask is not None:
            if not isinstance(mask, np.ndarray) or mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise TypeError(f"`options['reset_mask']` must be a numpy bool array of shape ({self.num_envs},)")
            if not mask.any():
                raise ValueError("`options['reset_mask']` must contain at least one True value")
        self._core.reset(seeds, mask, self._observations)
        return self._observations.copy(), {}

    def step(self, actions):
        """One step of every environment; one that ended at the step before is reset instead
        (its reward 0, neither terminated nor truncated)."""
        if self._discrete:
            actions = np.asarray(actions)
            if actions.dtype.kind not in "iu":
                raise ValueError(f"{self.gym_id} takes integer actions, got {actions.dtype}")
            actions = np.ascontiguousarray(actions.reshape(self.num_envs), dtype=np.int64)
        else:
            actions = np.asarray(actions)
            if actions.dtype not in (np.float32, np.float64):
                actions = actions.astype(np.float32)
            actions = np.ascontiguousarray(actions.reshape(self.num_envs))
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminations = np.zeros(self.num_envs, dtype=np.bool_)
        truncations = np.zeros(self.num_envs, dtype=np.bool_)
        try:
            self._core.step(actions, self._observations, rewards, terminations, truncations)
        except _native.Error as error:
            raise ValueError(str(error)) from None
        return self._observations.copy(), rewards, terminations, truncations, {}

    def close_extras(self, **kwargs):
        self._core = None
