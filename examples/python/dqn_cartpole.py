"""DQN on mfea-rl's vector CartPole, in the single-file style of CleanRL's `dqn.py`, with numpy
alone (no deep-learning framework): a 64-64 Q-network trained by Adam on a replay buffer, an
epsilon-greedy schedule and a target network.

    python examples/python/dqn_cartpole.py --total-timesteps 50000 --num-envs 4

The environments step in Rust (`mfea_rl.vector.make`) and match Gymnasium's SyncVectorEnv bit
for bit, so the same script on `gymnasium.make_vec("CartPole-v1", 4, vectorization_mode="sync")`
takes the same steps. Their autoreset is Gymnasium's default (next-step): the step after an
episode ends returns the reset observation, and that step is not a transition to learn from.
"""

import argparse
import time

import numpy as np

from mfea_rl import vector


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="CartPole-v1")
    p.add_argument("--preset", default=None, help="the paper's configuration A-D (default: Gymnasium's)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--total-timesteps", type=int, default=50_000)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--learning-rate", type=float, default=2.5e-4)
    p.add_argument("--buffer-size", type=int, default=10_000)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--target-network-frequency", type=int, default=250, help="vector steps between target copies")
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--start-e", type=float, default=1.0)
    p.add_argument("--end-e", type=float, default=0.05)
    p.add_argument("--exploration-fraction", type=float, default=0.5)
    p.add_argument("--learning-starts", type=int, default=1_000)
    p.add_argument("--train-frequency", type=int, default=1, help="vector steps between updates")
    return p.parse_args()


class QNetwork:
    """obs -> 64 -> 64 -> actions, ReLU, in float32."""

    def __init__(self, inputs, outputs, rng):
        sizes = [inputs, 64, 64, outputs]
        self.params = []
        for a, b in zip(sizes, sizes[1:]):
            bound = 1 / np.sqrt(a)
            self.params += [rng.uniform(-bound, bound, (a, b)).astype(np.float32), np.zeros(b, np.float32)]
        self.moments = [(np.zeros_like(p), np.zeros_like(p)) for p in self.params]
        self.steps = 0

    def forward(self, x):
        activations = [x]
        for i in range(0, len(self.params), 2):
            x = x @ self.params[i] + self.params[i + 1]
            if i < len(self.params) - 2:
                x = np.maximum(x, 0)
            activations.append(x)
        return x, activations

    def __call__(self, x):
        return self.forward(x)[0]

    def train(self, obs, actions, targets, lr):
        """One Adam step on the mean squared TD error of the taken actions."""
        q, activations = self.forward(obs)
        rows = np.arange(len(actions))
        error = q[rows, actions] - targets
        grad = np.zeros_like(q)
        grad[rows, actions] = 2 * error / len(actions)
        grads = [None] * len(self.params)
        for i in range(len(self.params) - 2, -1, -2):
            grads[i], grads[i + 1] = activations[i // 2].T @ grad, grad.sum(0)
            if i > 0:
                grad = (grad @ self.params[i].T) * (activations[i // 2] > 0)
        self.steps += 1
        b1, b2 = 0.9, 0.999
        for p, g, (m, v) in zip(self.params, grads, self.moments):
            m *= b1
            m += (1 - b1) * g
            v *= b2
            v += (1 - b2) * g * g
            p -= lr * (m / (1 - b1**self.steps)) / (np.sqrt(v / (1 - b2**self.steps)) + 1e-8)
        return float(np.mean(error**2))

    def copy_from(self, other):
        self.params = [p.copy() for p in other.params]


def main():
    args = parse_args()
    rng = np.random.default_rng(args.seed)
    envs = vector.make(args.env_id, args.num_envs, preset=args.preset)
    obs_dim, n_actions = envs.single_observation_space.shape[0], envs.single_action_space.n
    q, target = QNetwork(obs_dim, n_actions, rng), QNetwork(obs_dim, n_actions, rng)
    target.copy_from(q)
    buffer = {
        "obs": np.zeros((args.buffer_size, obs_dim), np.float32),
        "next": np.zeros((args.buffer_size, obs_dim), np.float32),
        "action": np.zeros(args.buffer_size, np.int64),
        "reward": np.zeros(args.buffer_size, np.float32),
        "done": np.zeros(args.buffer_size, np.float32),
    }
    stored = 0
    obs, _ = envs.reset(seed=args.seed)
    ended = np.zeros(args.num_envs, bool)
    returns, lengths = np.zeros(args.num_envs), np.zeros(args.num_envs, int)
    finished = []
    started = time.time()
    for step in range(0, args.total_timesteps, args.num_envs):
        fraction = min(1.0, step / (args.exploration_fraction * args.total_timesteps))
        epsilon = args.start_e + fraction * (args.end_e - args.start_e)
        actions = np.argmax(q(obs), axis=1)
        explore = rng.random(args.num_envs) < epsilon
        actions[explore] = rng.integers(0, n_actions, explore.sum())
        next_obs, rewards, terminations, truncations, _ = envs.step(actions)
        for i in np.flatnonzero(~ended):  # an autoreset step is no transition
            slot = stored % args.buffer_size
            buffer["obs"][slot], buffer["next"][slot], buffer["action"][slot] = obs[i], next_obs[i], actions[i]
            buffer["reward"][slot], buffer["done"][slot] = rewards[i], terminations[i]
            stored += 1
            returns[i] += rewards[i]
            lengths[i] += 1
        ended = terminations | truncations
        for i in np.flatnonzero(ended):
            finished.append(returns[i])
            print(f"global_step={step + args.num_envs}, episodic_return={returns[i]:.0f}, episodic_length={lengths[i]}")
            returns[i], lengths[i] = 0, 0
        obs = next_obs
        if step > args.learning_starts and (step // args.num_envs) % args.train_frequency == 0:
            batch = rng.integers(0, min(stored, args.buffer_size), args.batch_size)
            best_next = target(buffer["next"][batch]).max(axis=1)
            targets = buffer["reward"][batch] + args.gamma * best_next * (1 - buffer["done"][batch])
            loss = q.train(buffer["obs"][batch], buffer["action"][batch], targets.astype(np.float32), args.learning_rate)
            if (step // args.num_envs) % 100 == 0:
                sps = int((step + args.num_envs) / (time.time() - started))
                print(f"global_step={step + args.num_envs}, td_loss={loss:.4f}, SPS={sps}")
        if (step // args.num_envs) % args.target_network_frequency == 0:
            target.copy_from(q)
    last = finished[-20:]
    print(f"episodes={len(finished)}, mean_return_last_20={np.mean(last) if last else float('nan'):.1f}")


if __name__ == "__main__":
    main()
