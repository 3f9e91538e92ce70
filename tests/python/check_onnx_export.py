"""Checks the models of `mfea-rl export` from outside: onnx.checker accepts each, and ONNX Runtime
on every observation of replay's recorded test episodes gives the recorded action.

    check_onnx_export.py RUN_FOLDER EXPORT_DIR

For each model: the observation before step t is the one recorded after step t-1, or for step 1
the episode's initial observation (episodes.parquet). Discrete actions must equal the recorded
ones; continuous actions the recorded action clipped to its bounds, within 1e-5. `output` must lie
within 1e-5 (relative, past 1) of the network computed here in mfea-rl's documented order (from policies.json), and
equal it exactly for a model exported with `--arithmetic sequential`. Prints one JSON line per
model; exits non-zero at the first failure.
"""

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import onnx
import onnxruntime
import pyarrow.compute as pc
import pyarrow.parquet as pq


def forward(policy, x):
    """policies.json's network on a batch, in mfea-rl's order: float32, inputs in ascending order,
    each product and sum rounded, then the bias."""
    layers = policy["layers"]
    for index, layer in enumerate(layers):
        w = np.asarray(layer["weights"], dtype=np.float32)
        acc = np.zeros((x.shape[0], w.shape[0]), dtype=np.float32)
        for i in range(w.shape[1]):
            acc = acc + x[:, i : i + 1] * w[None, :, i]
        x = acc + np.asarray(layer["bias"], dtype=np.float32)
        if index < len(layers) - 1:
            x = np.maximum(x, np.float32(0.0)) if policy["activation"] == "relu" else np.tanh(x)
    return x


def numbered(row, prefix):
    keys = sorted((k for k in row if k.startswith(prefix) and k[len(prefix):].isdigit()), key=lambda k: int(k[len(prefix):]))
    return [row[k] for k in keys]


def fail(message):
    print(message, file=sys.stderr)
    sys.exit(1)


def main():
    run, export = Path(sys.argv[1]), Path(sys.argv[2])
    policies = json.loads((run / "policies.json").read_text())["policies"]
    steps = pq.read_table(run / "trajectories.parquet")
    episodes = pq.read_table(run / "episodes.parquet")
    models = sorted(export.glob("*.onnx"))
    if not models:
        fail(f"{export}: no models")
    for path in models:
        model = onnx.load(str(path))
        onnx.checker.check_model(model, full_check=True)
        meta = {p.key: p.value for p in model.metadata_props}
        # The model names the very bytes of the log it comes from.
        digest = hashlib.sha256((run / "evolve.mcap").read_bytes()).hexdigest()
        if meta.get("mfea-rl.log_sha256") != digest:
            fail(f"{path.name}: mfea-rl.log_sha256 {meta.get('mfea-rl.log_sha256')} is not the log's {digest}")
        task, genome = meta["mfea-rl.task"], int(meta["mfea-rl.genome_id"])
        policy = next(p for p in policies if p["task"] == task and p["genome_id"] == genome)
        sequential = any(n.op_type == "Split" for n in model.graph.node)
        width = len(json.loads(meta["mfea-rl.observation"]))

        def rows(table):
            mask = pc.and_(pc.equal(table["task"].cast("string"), task), pc.equal(table["genome_id"], genome))
            return table.filter(mask)

        starts = {r["episode"]: numbered(r, "initial_obs_")[:width] for r in rows(episodes).to_pylist()}
        recorded = rows(steps).sort_by([("episode", "ascending"), ("step", "ascending")]).to_pylist()
        if not recorded:
            fail(f"{path.name}: no recorded steps of {task} genome {genome}")
        observations, previous = [], None
        for r in recorded:
            before = starts[r["episode"]] if r["step"] == 1 else previous
            if any(v is None for v in before):
                fail(f"{path.name}: episode {r['episode']} has no initial observation")
            observations.append(before)
            previous = numbered(r, "obs_")[:width]
        x = np.asarray(observations, dtype=np.float32)
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        output, action = session.run(["output", "action"], {"obs": x})
        ours = forward(policy, x)
        # Within 1e-5, relative to the value where it exceeds 1 (float32 has 7 significant digits).
        scale = np.maximum(1.0, np.abs(ours.astype(np.float64)))
        gap = float(np.max(np.abs(output.astype(np.float64) - ours.astype(np.float64)) / scale))
        if gap > 1e-5:
            fail(f"{path.name}: outputs differ from mfea-rl's by {gap}")
        if sequential and not np.array_equal(output.view(np.uint32), ours.view(np.uint32)):
            fail(f"{path.name}: a sequential model's outputs differ from mfea-rl's in some bit")
        if policy["action"] == "argmax":
            want = np.asarray([r["action_discrete"] for r in recorded], dtype=np.int64)
            if not np.array_equal(np.argmax(ours, axis=1), want):
                fail(f"{path.name}: the documented arithmetic does not give the recorded actions")
            bad = np.nonzero(action != want)[0]
            if bad.size:
                i = int(bad[0])
                fail(f"{path.name}: step {recorded[i]['step']} of episode {recorded[i]['episode']}: action {action[i]}, recorded {want[i]}")
        else:
            low, high = json.loads(meta["mfea-rl.action_low"]), json.loads(meta["mfea-rl.action_high"])
            raw = np.asarray([[r["action_continuous"]] + numbered(r, "action_continuous_") for r in recorded], dtype=np.float64)
            raw = raw[:, : len(low)]
            want = np.clip(raw, low, high)
            gap_action = float(np.max(np.abs(action.astype(np.float64) - want)))
            if gap_action > 1e-5:
                fail(f"{path.name}: actions differ from the recorded ones by {gap_action}")
        print(json.dumps({"model": path.name, "task": task, "genome_id": genome, "steps": len(recorded), "output_gap": gap, "sequential": sequential}))


if __name__ == "__main__":
    main()
