"""Checks the safetensors files of `mfea-rl export` from outside: every layer's weights and biases
equal those of policies.json bit for bit, with the shapes PyTorch's nn.Linear uses.

    check_safetensors.py POLICIES.json EXPORT_DIR

Prints one JSON line per file; exits non-zero at the first difference.
"""

import json
import sys
from pathlib import Path

import numpy as np
from safetensors import safe_open


def main():
    policies = json.loads(Path(sys.argv[1]).read_text())["policies"]
    files = sorted(Path(sys.argv[2]).glob("*.safetensors"))
    if not files:
        sys.exit(f"{sys.argv[2]}: no safetensors files")
    for path in files:
        with safe_open(str(path), framework="numpy") as f:
            meta = f.metadata()
            policy = next(p for p in policies if p["task"] == meta["mfea-rl.task"] and p["genome_id"] == int(meta["mfea-rl.genome_id"]))
            for l, layer in enumerate(policy["layers"]):
                for name, want in [("weight", layer["weights"]), ("bias", layer["bias"])]:
                    got = f.get_tensor(f"layer{l}.{name}")
                    want = np.asarray(want, dtype=np.float32)
                    if got.dtype != np.float32 or got.shape != want.shape or not np.array_equal(got.view(np.uint32), want.view(np.uint32)):
                        sys.exit(f"{path.name}: layer{l}.{name} differs from policies.json")
            if len(f.keys()) != 2 * len(policy["layers"]):
                sys.exit(f"{path.name}: {len(f.keys())} tensors for {len(policy['layers'])} layers")
        print(json.dumps({"file": path.name, "task": meta["mfea-rl.task"], "layers": len(policy["layers"])}))


if __name__ == "__main__":
    main()
