"""Checks a TensorBoard event file of mfea-rl against the evolve log it mirrors, from outside:
TensorBoard's own event-file reader reads every record (length and data checksums included),
and the scalars are exactly those computed here from the log's messages, read with the Python
mcap reader (no mfea-rl code).

    check_tensorboard.py evolve.mcap events.out.tfevents.0.mfea-rl

Prints a JSON summary (scalars per tag); exits non-zero at the first difference.
"""

import calendar
import datetime
import json
import os
import sys
from collections import defaultdict

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
from tensorboard.util import tensor_util

GRADIENT = {"dqn", "ddpg", "dql-transfer", "multitask-dql"}


def f32(value):
    return float(np.float32(value))


def expected(log_path):
    """(tag, step, value, wall time) in log order, as the documented mapping gives them."""
    out = []
    with open(log_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        clock = {}
        for record in reader.iter_metadata():
            if record.name == "mfea-rl.clock":
                clock[int(record.metadata["generation"])] = float(record.metadata["seconds"])
    origin = 0.0
    if not clock:
        # Logs since the provenance file keep their wall clock beside them, not inside, and
        # their wall times count from the date the run first started.
        provenance = os.path.join(os.path.dirname(log_path), "evolve.provenance.jsonl")
        with open(provenance) as f:
            records = [json.loads(line) for line in f]
        clock = {r["generation"]: r["seconds"] for r in records if r["record"] == "generation"}
        started = next(r["started"] for r in records if r["record"] == "invocation")
        date = datetime.datetime.fromisoformat(started)
        millis = calendar.timegm(date.utctimetuple()) * 1000 + date.microsecond // 1000
        origin = millis / 1000
    with open(log_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        tasks, discrete, population, env_steps, seconds = [], [], True, 0, 0.0

        def tag(base, task):
            return base if len(tasks) == 1 else f"{base}/{tasks[task]}"

        def add(name, step, value):
            out.append((name, step, f32(value), origin + seconds))

        for _, channel, _, m in reader.iter_decoded_messages():
            topic = channel.topic
            if topic == "/run":
                tasks = [t.name for t in m.tasks]
                discrete = [t.action_rule == "argmax" for t in m.tasks]
                population = m.algorithm.name not in GRADIENT
            elif topic == "/generations":
                now = clock.get(m.generation, 0.0)
                elapsed, stepped = now - seconds, m.env_steps - env_steps
                env_steps, seconds = m.env_steps, now
                for t, best in enumerate(m.best_fitness):
                    add(tag("fitness/best", t), m.env_steps, best)
                if population:
                    for t in range(len(tasks)):
                        costs = [s.factorial_costs[t] for s in m.survivors if not np.isnan(s.factorial_costs[t])]
                        if costs:
                            total = 0.0
                            for c in costs:
                                total += -c
                            add(tag("fitness/mean", t), m.env_steps, total / len(costs))
                add("charts/iteration", m.env_steps, m.generation)
                add("charts/evaluations", m.env_steps, m.evaluations)
                add("charts/env_steps", m.env_steps, m.env_steps)
                if elapsed > 0 and m.generation > 0:
                    add("charts/SPS", m.env_steps, stepped / elapsed)
            elif topic == "/training_episodes":
                add(tag("charts/episodic_return", m.task), m.steps, m.episode_return)
                add(tag("charts/episodic_length", m.task), m.steps, m.length)
            elif topic == "/updates":
                loss = "losses/td_loss" if discrete[m.task] else "losses/critic_loss"
                add(tag(loss, m.task), m.step, m.loss)
                add(tag("losses/q_values", m.task), m.step, m.mean_q)
                add(tag("losses/gradient_norm", m.task), m.step, m.gradient_norm)
                add(tag("charts/exploration", m.task), m.step, m.exploration)
                if m.actor_updated:
                    add(tag("losses/actor_gradient_norm", m.task), m.step, m.actor_gradient_norm)
            elif topic == "/rmp":
                k = len(tasks)
                for layer in range(m.layers):
                    for donor in range(k):
                        for receiver in range(k):
                            if donor != receiver:
                                pair = f"{tasks[donor]} -> {tasks[receiver]}"
                                name = f"rmp/{pair}" if m.layers == 1 else f"rmp/layer{layer}/{pair}"
                                add(name, env_steps, m.values[(layer * k + donor) * k + receiver])
    return out


def read(events_path):
    found = []
    events = list(EventFileLoader(events_path).Load())
    if events[0].file_version != "brain.Event:2":
        sys.exit(f"{events_path}: the first event is not the file version")
    for event in events[1:]:
        for value in event.summary.value:
            # TensorBoard's loader turns simple_value into a scalar tensor.
            number = float(tensor_util.make_ndarray(value.tensor)) if value.HasField("tensor") else value.simple_value
            found.append((value.tag, event.step, f32(number), event.wall_time))
    return found


def main():
    want, got = expected(sys.argv[1]), read(sys.argv[2])
    if len(want) != len(got):
        sys.exit(f"{len(got)} scalars in the event file, {len(want)} from the log")
    for i, (w, g) in enumerate(zip(want, got)):
        if w[:3] != g[:3] or abs(w[3] - g[3]) > 1e-9:
            sys.exit(f"scalar {i}: event file {g}, log {w}")
    tags = defaultdict(int)
    for name, *_ in got:
        tags[name] += 1
    print(json.dumps({"scalars": len(got), "tags": dict(sorted(tags.items()))}))


if __name__ == "__main__":
    main()
