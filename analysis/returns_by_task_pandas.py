"""Test returns per task and experiment, and the convergence of the best policies, with pandas.

    python analysis/returns_by_task_pandas.py out/paper

Answers: which experiment gives each task its best policies (alone, with its family, or with
all nine tasks), and how many evaluations the best genome needed to reach 90% of its final
fitness. Reads replay's episodes.parquet files and analyse's convergence CSVs.
"""

import glob
import sys

import pandas as pd

root = sys.argv[1]
episodes = pd.concat(pd.read_parquet(p) for p in glob.glob(f"{root}/**/episodes.parquet", recursive=True))
# std with divisor n (ddof=0), as mfea-rl's own tables; pandas' default would divide by n - 1.
summary = (
    episodes.groupby(["task", "experiment"], observed=True)["return"]
    .agg(count="count", mean="mean", std_ddof0=lambda r: r.std(ddof=0))
    .round(2)
)
print(summary.to_string())
print()
print("best experiment per task:")
best = summary["mean"].groupby(level="task", observed=True).idxmax()
for task, (_, experiment) in best.items():
    print(f"  {task:<28} {experiment}")

print()
print("evaluations to reach 90% of the final best fitness (mean over runs):")
for path in sorted(glob.glob(f"{root}/analysis/convergence-*.csv")):
    curve = pd.read_csv(path)
    experiment = path.rsplit("convergence-", 1)[1][:-4]
    for task, rows in curve.groupby("task"):
        first, last = rows["best_fitness_mean"].iloc[0], rows["best_fitness_mean"].iloc[-1]
        target = first + 0.9 * (last - first)
        reached = rows[rows["best_fitness_mean"] >= target]["evaluations"].min()
        print(f"  {experiment:<24} {task:<28} {reached:>8}")
