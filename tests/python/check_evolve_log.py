"""Reads an evolve log with the Python mcap reader alone (no mfea-rl code) and prints a JSON
summary that the Rust test compares with its own reading."""

import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

counts = {}
summary = {"counts": counts, "tasks": [], "best_fitness": None, "genes_per_genome": set(), "metadata": [],
           "attachments": [], "algorithm": None, "last_rmp": None, "donor_layers": 0, "operators": {},
           "weights_per_genome": set(), "learner_options": None, "training_steps": 0, "last_update": None,
           "injections": [], "last_observations": None}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, decoded in reader.iter_decoded_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/run":
            summary["tasks"] = [t.name for t in decoded.tasks]
            summary["dimension"] = decoded.layout.dimension
            summary["run_seed"] = decoded.run_seed
            summary["algorithm"] = decoded.algorithm.name
            if decoded.HasField("learner"):
                summary["learner_options"] = decoded.learner.WhichOneof("options")
        elif channel.topic == "/genomes":
            summary["genes_per_genome"].add(len(decoded.genes))
            summary["weights_per_genome"].add(len(decoded.weights))
            summary["operators"][decoded.operator] = summary["operators"].get(decoded.operator, 0) + 1
        elif channel.topic == "/matings":
            summary["donor_layers"] += sum(len(child.donor_layers) for child in decoded.children)
        elif channel.topic == "/rmp":
            summary["last_rmp"] = {"generation": decoded.generation, "layers": decoded.layers,
                                   "values": list(decoded.values)}
        elif channel.topic == "/observations":
            summary["last_observations"] = {"generation": decoded.generation,
                                            "count": [t.count for t in decoded.tasks],
                                            "mean": [list(t.mean) for t in decoded.tasks],
                                            "std": [list(t.std) for t in decoded.tasks]}
        elif channel.topic == "/training_episodes":
            summary["training_steps"] += decoded.length
        elif channel.topic == "/updates":
            summary["last_update"] = {"number": decoded.number, "step": decoded.step, "loss": decoded.loss}
        elif channel.topic == "/injections":
            summary["injections"].append({"operator": decoded.operator, "genome_id": decoded.genome_id,
                                          "source_id": decoded.source_id, "replaced_id": decoded.replaced_id,
                                          "task": decoded.task, "fitness_after": decoded.fitness_after})
        elif channel.topic == "/finished":
            summary["best_fitness"] = list(decoded.best_fitness)
    summary["metadata"] = sorted(m.name for m in reader.iter_metadata())
    summary["attachments"] = sorted(a.name for a in reader.iter_attachments())
summary["genes_per_genome"] = sorted(summary["genes_per_genome"])
summary["weights_per_genome"] = sorted(summary["weights_per_genome"])
print(json.dumps(summary))
