"""The learning table of gradient learners from a pipeline's outputs, with outside tools only
(the Python mcap reader and the JSON policies): per run, the greedy test return of the final
network (policies.json) and the first env step at which the periodic greedy evaluation reached
the task's threshold (the /generations messages of evolve.mcap).

    python analysis/dql_learning_table.py out/dql [EXPERIMENT_PREFIX...]

Thresholds: cartpole 295 (of 300, the episode cap), acrobot -100, pendulum -200.
Needs: pip install mcap mcap-protobuf-support.
"""

import json
import pathlib
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

THRESHOLDS = {"cartpole": 295.0, "acrobot": -100.0, "pendulum": -200.0}

root = pathlib.Path(sys.argv[1])
prefixes = sys.argv[2:]
print("| experiment | task | run | test return (episodes) | first reaches threshold at env step | greedy evaluations |")
print("|---|---|---|---|---|---|")
for log in sorted(root.glob("*/run-*/evolve.mcap")):
    experiment = log.parent.parent.name
    if prefixes and not any(experiment.startswith(p) for p in prefixes):
        continue
    reached, evaluations, task = None, 0, None
    with open(log, "rb") as f:
        for _, channel, _, message in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/run", "/generations"]
        ):
            if channel.topic == "/run":
                task = message.tasks[0].name
                threshold = THRESHOLDS[message.tasks[0].env]
            else:
                evaluations += 1
                if reached is None and message.best_fitness[0] >= threshold:
                    reached = message.env_steps
    policy = json.loads((log.parent / "policies.json").read_text())["policies"][0]
    first = "never" if reached is None else f"{reached}"
    print(
        f"| {experiment} | {task} | {log.parent.name[4:]} | {policy['test_mean_return']:.1f} ({policy['test_episodes']}) "
        f"| {first} | {evaluations} |"
    )
