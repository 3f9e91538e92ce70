"""Stable-Baselines3's training throughput on the configurations `mfea-rl bench-training` runs,
for a side-by-side comparison (see run_training_bench.sh beside this file).

    python analysis/bench/training_sb3.py --steps 20000

Needs a throwaway venv with stable-baselines3 and gymnasium (torch comes with them); never part
of the test suite. One torch thread, as our training runs on one thread. Configurations:
- dqn cartpole:A paper: the paper's keras-rl settings as far as SB3 has them: the 16-16-16
  network, batch 32, memory 50,000, 100 warm-up steps, one update per env step, soft target
  updates 0.01 after every update, Adam lr 1e-3, gamma 0.99 (SB3 has no double DQN and no
  Boltzmann exploration: epsilon-greedy instead, which costs the same);
- dqn cartpole:A zoo: the rl-zoo's CartPole-v1 settings with the 16-16-16 network (batch 64,
  memory 100,000, 1,000 warm-up steps, 128 gradient steps every 256 env steps, hard target
  updates every 10 steps, lr 2.3e-3, epsilon 1 -> 0.04 over 16 %);
- ddpg pendulum:A paper: actor 16-16-16, critic 32-32-32, Ornstein-Uhlenbeck noise (theta 0.15,
  sigma 0.3, dt 0.01), memory 100,000, 100 warm-up steps, batch 32, tau 1e-3, lr 1e-3, gamma
  0.99, one update per env step.
Episodes of cartpole are capped at 300 steps as in the paper.
"""

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DDPG, DQN
from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

parser = argparse.ArgumentParser()
parser.add_argument("--steps", type=int, default=20_000)
parser.add_argument("--repeat", type=int, default=1)
args = parser.parse_args()
torch.set_num_threads(1)


def cartpole():
    return gym.make("CartPole-v1", max_episode_steps=300)


def dqn_paper():
    return DQN(
        "MlpPolicy", cartpole(), policy_kwargs=dict(net_arch=[16, 16, 16]), learning_rate=1e-3,
        buffer_size=50_000, learning_starts=100, batch_size=32, tau=0.01, gamma=0.99, train_freq=1,
        gradient_steps=1, target_update_interval=1, exploration_fraction=0.1, device="cpu", seed=1,
    )


def dqn_zoo():
    return DQN(
        "MlpPolicy", cartpole(), policy_kwargs=dict(net_arch=[16, 16, 16]), learning_rate=2.3e-3,
        buffer_size=100_000, learning_starts=1_000, batch_size=64, gamma=0.99, train_freq=256,
        gradient_steps=128, target_update_interval=10, exploration_fraction=0.16,
        exploration_final_eps=0.04, device="cpu", seed=1,
    )


def ddpg_paper():
    noise = OrnsteinUhlenbeckActionNoise(mean=np.zeros(1), sigma=0.3 * np.ones(1), theta=0.15, dt=1e-2)
    return DDPG(
        "MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs=dict(net_arch=dict(pi=[16, 16, 16], qf=[32, 32, 32])),
        learning_rate=1e-3, buffer_size=100_000, learning_starts=100, batch_size=32, tau=1e-3, gamma=0.99,
        train_freq=1, gradient_steps=1, action_noise=noise, device="cpu", seed=1,
    )


print(f"{'learner':<8} {'task':<12} {'settings':<8} {'env steps':>10} {'seconds':>9} {'steps/s':>12}")
for learner, task, name, make in [
    ("dqn", "cartpole:A", "paper", dqn_paper),
    ("dqn", "cartpole:A", "zoo", dqn_zoo),
    ("ddpg", "pendulum:A", "paper", ddpg_paper),
]:
    best = float("inf")
    for _ in range(args.repeat):
        model = make()
        started = time.perf_counter()
        model.learn(total_timesteps=args.steps)
        best = min(best, time.perf_counter() - started)
    print(f"{learner:<8} {task:<12} {name:<8} {args.steps:>10} {best:>9.3f} {args.steps / best:>12.0f}")
