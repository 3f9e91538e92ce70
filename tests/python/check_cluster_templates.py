"""Reads the Kubernetes manifests and AWS Batch job definitions of `pipelines/cluster/` as their
engines would, checks what the engines need of them, and prints what each one runs, so that the
tests run exactly those commands.

    check_cluster_templates.py CLUSTER_DIR

Prints one JSON document: a list of {"template", "role" ("shards" or "merge"), "command",
"env", "shards"}; exits non-zero naming the file and field at the first problem.
"""

import json
import sys
from pathlib import Path

import yaml


def fail(path, message):
    sys.exit(f"{path}: {message}")


def kubernetes(path):
    docs = [d for d in yaml.safe_load_all(path.read_text()) if d]
    if len(docs) != 1 or docs[0].get("kind") != "Job" or docs[0].get("apiVersion") != "batch/v1":
        fail(path, "is not one batch/v1 Job")
    job = docs[0]["spec"]
    pod = job["template"]["spec"]
    if pod.get("restartPolicy") != "Never":
        fail(path, "spec.template.spec.restartPolicy must be Never (the Job retries, not the kubelet)")
    [container] = pod["containers"]
    env = {e["name"]: str(e["value"]) for e in container.get("env", [])}
    command = container["command"]
    if "--shard" in command:
        if job.get("completionMode") != "Indexed":
            fail(path, "spec.completionMode must be Indexed")
        if str(job.get("completions")) != env.get("MFEA_RL_SHARDS"):
            fail(path, f"spec.completions {job.get('completions')} and MFEA_RL_SHARDS {env.get('MFEA_RL_SHARDS')} disagree")
        if job.get("parallelism", 1) > job["completions"]:
            fail(path, "spec.parallelism exceeds spec.completions")
        return {"role": "shards", "command": command, "env": env, "shards": job["completions"]}
    if job.get("backoffLimit") != 0:
        fail(path, "the merge's spec.backoffLimit must be 0 (a missing run is not fixed by retrying)")
    return {"role": "merge", "command": command, "env": env, "shards": None}


def aws_batch(path):
    definition = json.loads(path.read_text())
    for key in ["jobDefinitionName", "type", "containerProperties"]:
        if key not in definition:
            fail(path, f"has no {key}")
    command = definition["containerProperties"]["command"]
    role = "shards" if "--shard" in command else "merge"
    return {"role": role, "command": command, "env": {}, "shards": None}


def main():
    root = Path(sys.argv[1])
    found = []
    for path in sorted((root / "kubernetes").glob("*.yaml")):
        found.append({"template": f"kubernetes/{path.name}", **kubernetes(path)})
    for path in sorted((root / "aws-batch").glob("*.json")):
        found.append({"template": f"aws-batch/{path.name}", **aws_batch(path)})
    print(json.dumps(found))


if __name__ == "__main__":
    main()
