"""Tests of the worker script mfea-rl ships (src/bridge/gym_worker.py), through its protocol:
python tests/python/test_gym_worker.py (standard library unittest; needs gymnasium)."""

import json
import os
import struct
import subprocess
import sys
import unittest

import gymnasium as gym
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "src", "bridge", "gym_worker.py")
HEADER = struct.Struct("<BI")


class Worker:
    def __init__(self):
        self.process = subprocess.Popen([sys.executable, "-u", SCRIPT], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE)
        self.hello = json.loads(self.read("O"))

    def read(self, expected):
        code, length = HEADER.unpack(self.process.stdout.read(HEADER.size))
        payload = self.process.stdout.read(length)
        if chr(code) != expected:
            raise AssertionError(f"expected {expected}, got {chr(code)}: {payload!r}")
        return payload

    def ask(self, code, payload, expected="O"):
        self.process.stdin.write(HEADER.pack(ord(code), len(payload)) + payload)
        self.process.stdin.flush()
        return self.read(expected)

    def close(self):
        self.process.stdin.write(HEADER.pack(ord("Q"), 0))
        self.process.stdin.flush()
        self.process.wait(timeout=10)


def make(task, env_id, **kwargs):
    return struct.pack("<I", task) + json.dumps({"id": env_id, "kwargs": kwargs}).encode()


class WorkerTest(unittest.TestCase):
    def setUp(self):
        self.worker = Worker()

    def tearDown(self):
        self.worker.close()

    def test_hello_names_the_gymnasium_version(self):
        self.assertEqual(self.worker.hello["gymnasium"], gym.__version__)

    def test_probe_reports_spaces_and_the_time_limit(self):
        spaces = json.loads(self.worker.ask("P", json.dumps({"id": "CartPole-v1", "kwargs": {}}).encode()))
        self.assertEqual(spaces, {"obs_dim": 4, "action": {"discrete": 2}, "max_episode_steps": 500})
        spaces = json.loads(self.worker.ask("P", json.dumps({"id": "Pendulum-v1", "kwargs": {"g": 9.81}}).encode()))
        self.assertEqual(spaces["action"], {"low": [-2.0], "high": [2.0]})

    def test_an_unknown_id_is_an_error_reply_and_the_worker_lives_on(self):
        message = self.worker.ask("P", json.dumps({"id": "NoSuchEnv-v9", "kwargs": {}}).encode(), "E")
        self.assertIn(b"NoSuchEnv", message)
        self.test_probe_reports_spaces_and_the_time_limit()

    def test_the_clock_accounts_for_steps_resets_and_requests_then_starts_again(self):
        self.worker.ask("M", make(0, "CartPole-v1"))
        self.worker.ask("C", b"")
        self.worker.ask("R", struct.pack("<II2Q", 0, 2, 1, 2))
        for _ in range(5):
            self.worker.ask("S", struct.pack("<II2I2q", 0, 2, 0, 1, 1, 0))
        clock = json.loads(self.worker.ask("C", b""))
        self.assertGreater(clock["step_seconds"], 0)
        self.assertGreater(clock["reset_seconds"], 0)
        self.assertGreaterEqual(clock["busy_seconds"], clock["step_seconds"] + clock["reset_seconds"])
        self.assertGreater(clock["idle_seconds"], 0)
        again = json.loads(self.worker.ask("C", b""))
        self.assertEqual(again, dict.fromkeys(clock, 0.0))

    def test_steps_are_those_of_gymnasium_itself(self):
        self.worker.ask("M", make(0, "CartPole-v1"))
        seeds = [11, 12, 13]
        obs = np.frombuffer(self.worker.ask("R", struct.pack("<II3Q", 0, 3, *seeds)), dtype="<f4").reshape(3, 4)
        envs = [gym.make("CartPole-v1") for _ in seeds]
        expected = np.array([e.reset(seed=s)[0] for e, s in zip(envs, seeds)], dtype=np.float32)
        np.testing.assert_array_equal(obs, expected)
        # Step slots 2 and 0 only, with actions 1 and 0.
        reply = self.worker.ask("S", struct.pack("<II2I2q", 0, 2, 2, 0, 1, 0))
        stepped = np.frombuffer(reply[:32], dtype="<f4").reshape(2, 4)
        rewards = np.frombuffer(reply[32:48], dtype="<f8")
        flags = np.frombuffer(reply[48:], dtype=np.uint8)
        for row, (env, action) in enumerate([(envs[2], 1), (envs[0], 0)]):
            o, r, terminated, truncated, _ = env.step(action)
            np.testing.assert_array_equal(stepped[row], o)
            self.assertEqual(rewards[row], r)
            self.assertEqual(flags[row], int(terminated) | 2 * int(truncated))

    def test_box_actions_arrive_as_float32_vectors(self):
        self.worker.ask("M", make(4, "Pendulum-v1"))
        self.worker.ask("R", struct.pack("<IIQ", 4, 1, 5))
        reply = self.worker.ask("S", struct.pack("<IIIf", 4, 1, 0, 1.5))
        env = gym.make("Pendulum-v1")
        env.reset(seed=5)
        o, r, _, _, _ = env.step(np.array([1.5], dtype=np.float32))
        np.testing.assert_array_equal(np.frombuffer(reply[:12], dtype="<f4"), o.astype(np.float32))
        self.assertEqual(np.frombuffer(reply[12:20], dtype="<f8")[0], r)

    def test_the_plain_loop_baseline_counts_what_it_timed(self):
        request = {"id": "CartPole-v1", "kwargs": {}, "steps": 300, "resets": 10, "seed": 1}
        reply = json.loads(self.worker.ask("B", json.dumps(request).encode()))
        self.assertEqual((reply["steps"], reply["resets"]), (300, 10))
        self.assertGreater(reply["step_seconds"], 0)
        self.assertGreater(reply["reset_seconds"], 0)


if __name__ == "__main__":
    unittest.main()
