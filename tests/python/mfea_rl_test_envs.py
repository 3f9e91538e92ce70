"""Gymnasium environments that misbehave on purpose, for the tests of mfea-rl's worker bridge.

`gymnasium.make("mfea_rl_test_envs:Trapped-v0", trap=PATH, mode="die" | "hang" | "raise")` is
CartPole-v1 until the file PATH holds a count that its resets (of every worker) bring to zero;
that reset then removes the file and kills its process, hangs, or raises. Without the file it is
plain CartPole, so a run resumed after the trap fired goes on normally.
`NeedsExtra-v0` fails to make as an environment whose optional dependency is missing does.
`NonFinite-v0(what="reward" | "observation" | "infinity", after=N)` is CartPole-v1 whose step N
of every episode returns a NaN reward, an observation with a NaN in it, or an infinite reward
(after=0: the observation after reset has the NaN). `NonFinitePendulum-v0` is the same on
Pendulum-v1, for learners of continuous actions.
"""

import fcntl
import os
import time

import gymnasium as gym
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.envs.classic_control.pendulum import PendulumEnv


class Trapped(CartPoleEnv):
    def __init__(self, trap="", mode="die", **kwargs):
        super().__init__(**kwargs)
        self.trap, self.mode = trap, mode

    def reset(self, *, seed=None, options=None):
        if self.trap and self._spring():
            if self.mode == "die":
                os._exit(3)
            if self.mode == "hang":
                time.sleep(3600)
            raise RuntimeError("the trapped environment refused this reset")
        return super().reset(seed=seed, options=options)

    def _spring(self):
        try:
            f = open(self.trap, "r+")
        except FileNotFoundError:
            return False
        with f:
            fcntl.flock(f, fcntl.LOCK_EX)
            if not os.path.exists(self.trap):
                return False  # another worker sprang it while this one waited for the lock
            text = f.read().strip()
            left = int(text) - 1 if text else 0
            if left > 0:
                f.seek(0)
                f.truncate()
                f.write(str(left))
                return False
            os.remove(self.trap)
            return True


class NeedsExtra(CartPoleEnv):
    def __init__(self, **kwargs):
        raise gym.error.DependencyNotInstalled(
            'Box2D is not installed, you can install it by `pip install swig` followed by `pip install "gymnasium[box2d]"`'
        )


def _non_finite(base):
    class NonFinite(base):
        def __init__(self, what="reward", after=3, **kwargs):
            super().__init__(**kwargs)
            self.what, self.after, self.steps = what, after, 0

        def reset(self, *, seed=None, options=None):
            self.steps = 0
            obs, info = super().reset(seed=seed, options=options)
            if self.after == 0:
                obs = obs.copy()
                obs[0] = float("nan")
            return obs, info

        def step(self, action):
            obs, reward, terminated, truncated, info = super().step(action)
            self.steps += 1
            if self.steps == self.after:
                if self.what == "reward":
                    reward = float("nan")
                elif self.what == "infinity":
                    reward = float("inf")
                else:
                    obs = obs.copy()
                    obs[0] = float("nan")
            return obs, reward, terminated, truncated, info

    return NonFinite


NonFinite = _non_finite(CartPoleEnv)
NonFinitePendulum = _non_finite(PendulumEnv)


gym.register(id="Trapped-v0", entry_point=Trapped, max_episode_steps=500)
gym.register(id="NonFinite-v0", entry_point=NonFinite, max_episode_steps=500)
gym.register(id="NonFinitePendulum-v0", entry_point=NonFinitePendulum, max_episode_steps=200)
gym.register(id="NeedsExtra-v0", entry_point=NeedsExtra)
