"""The figures of analysis/hybrid.md from the outputs of `mfea-rl pipeline pipelines/hybrid.toml`
(and, for the gradient learners alone, of `pipelines/dql.toml`). Standard library only.

    python3 analysis/hybrid_targets.py out/hybrid [out/dql]

Per environment (the mean over its tasks), for each experiment pair (MFEA, mfea-dql) of RQ2 and
RQ3: the mean test return over runs and the spread of the per-run means (each run's mean over the
environment's tasks of its policies' test means, from policies.json), and the env steps at which
mfea-dql's mean training best first reaches MFEA's final one (from the analysis' convergence
CSVs), as a share of MFEA's whole budget; and multitask-dql (no evolution) where it ran. With the dql outputs: DQN / DDPG trained alone on each
of the same tasks (their own budget), the same per-environment mean.
"""

import csv
import glob
import json
import os
import statistics
import sys


def per_run_env_means(out, experiment):
    """{env: [per-run mean over the env's tasks of the test mean return]}"""
    by_env = {}
    for path in sorted(glob.glob(os.path.join(out, experiment, "run-*", "policies.json"))):
        with open(path) as f:
            policies = json.load(f)["policies"]
        returns = {}
        for p in policies:
            returns.setdefault(p["env"], []).append(p["test_mean_return"])
        for env, values in returns.items():
            by_env.setdefault(env, []).append(statistics.fmean(values))
    return by_env


def learner_runs(dql_out):
    """{(task, run): test mean return} of dql.toml's dqn-/ddpg- experiments (50,000 steps)."""
    runs = {}
    for path in sorted(glob.glob(os.path.join(dql_out, "d*-*-?", "run-*", "policies.json"))):
        experiment, run = path.split(os.sep)[-3], path.split(os.sep)[-2]
        if not (experiment.startswith("dqn-") or experiment.startswith("ddpg-")) or "100k" in experiment:
            continue
        with open(path) as f:
            for p in json.load(f)["policies"]:
                runs[(p["task"], run)] = p["test_mean_return"]
    return runs


def learner_env_means(runs, tasks):
    """[per-run mean over `tasks`] of the learners trained on each task alone."""
    by_run = {}
    for (task, run), value in runs.items():
        if task in tasks:
            by_run.setdefault(run, []).append(value)
    return [statistics.fmean(v) for _, v in sorted(by_run.items()) if len(v) == len(tasks)]


def experiment_tasks(out, experiment):
    """{env: [tasks]} of an experiment, from its first run's policies."""
    with open(sorted(glob.glob(os.path.join(out, experiment, "run-*", "policies.json")))[0]) as f:
        tasks = {}
        for p in json.load(f)["policies"]:
            tasks.setdefault(p["env"], []).append(p["task"])
        return tasks


def curve(out, experiment):
    """[(env_steps, {env: mean over its tasks of the mean training best})] per generation."""
    rows = {}
    with open(os.path.join(out, "analysis", f"convergence-{experiment}.csv")) as f:
        for r in csv.DictReader(f):
            g = int(r["generation"])
            env = r["task"].split(":")[0]
            steps, envs = rows.setdefault(g, (float(r["env_steps"]), {}))
            envs.setdefault(env, []).append(float(r["best_fitness_mean"]))
    return [(steps, {e: statistics.fmean(v) for e, v in envs.items()}) for _, (steps, envs) in sorted(rows.items())]


def cell(values):
    if not values:
        return "–"
    spread = statistics.pstdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.2f} ± {spread:.2f} ({len(values)} runs)"


def main():
    out = sys.argv[1]
    learners = learner_runs(sys.argv[2]) if len(sys.argv) > 2 else {}
    pairs = [
        ("RQ2", [(f"rq2-{env}", f"rq2-{env}-hybrid", f"rq2-{env}-multitask") for env in ("cartpole", "acrobot", "pendulum")]),
        ("RQ3", [("rq3", "rq3-hybrid", "rq3-multitask")]),
    ]
    print("| study | environment | MFEA | mfea-dql | multitask-dql (50,000 steps per task) | DQN / DDPG alone (50,000 steps) | mfea-dql >= MFEA | mfea-dql >= DQN / DDPG alone | env steps for mfea-dql to reach MFEA's final training best (share of MFEA's budget) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for study, experiments in pairs:
        for mfea, hybrid, multitask in experiments:
            ours, theirs = per_run_env_means(out, hybrid), per_run_env_means(out, mfea)
            together = per_run_env_means(out, multitask)
            mfea_curve, hybrid_curve = curve(out, mfea), curve(out, hybrid)
            for env in sorted(ours):
                target = mfea_curve[-1][1][env]
                budget = mfea_curve[-1][0]
                reached = next((steps for steps, envs in hybrid_curve if envs[env] >= target), None)
                reach = "not reached" if reached is None else f"{reached / 1e6:.1f} M ({reached / budget:.1%})"
                learner = learner_env_means(learners, experiment_tasks(out, hybrid)[env])
                beats = lambda a, b: "–" if not b else ("yes" if statistics.fmean(a) >= statistics.fmean(b) else "no")
                print(f"| {study} | {env} | {cell(theirs[env])} | {cell(ours[env])} | {cell(together.get(env, []))} | {cell(learner)} | "
                      f"{beats(ours[env], theirs[env])} | {beats(ours[env], learner)} | {reach} |")


if __name__ == "__main__":
    main()
