"""Reads replay's Parquet outputs with pyarrow and DuckDB alone and prints a JSON summary that
the Rust test compares with its own reading."""

import json
import sys

import duckdb
import pyarrow.parquet as pq

folder = sys.argv[1]
trajectories = pq.read_table(f"{folder}/trajectories.parquet")
episodes = pq.read_table(f"{folder}/episodes.parquet")
con = duckdb.connect()
per_task = con.execute(
    f"SELECT task, count(*), avg(\"return\") FROM '{folder}/episodes.parquet' GROUP BY task ORDER BY task"
).fetchall()
# Every episode's return is the sum of its steps' rewards, and its length their count.
mismatched = con.execute(f"""
    SELECT count(*) FROM '{folder}/episodes.parquet' e
    JOIN (SELECT task, genome_id, episode, sum(reward) AS total, count(*) AS steps, max(step) AS last
          FROM '{folder}/trajectories.parquet' GROUP BY ALL) t USING (task, genome_id, episode)
    WHERE abs(t.total - e."return") > 1e-9 * greatest(1, abs(e."return")) OR t.steps != e.length OR t.last != e.length
""").fetchone()[0]
print(json.dumps({
    "trajectory_columns": trajectories.schema.names,
    "trajectory_types": [str(t) for t in trajectories.schema.types],
    "episode_columns": episodes.schema.names,
    "trajectory_rows": trajectories.num_rows,
    "episode_rows": episodes.num_rows,
    "descriptions": {f.name: (f.metadata or {}).get(b"description", b"").decode() for f in trajectories.schema},
    "table": (trajectories.schema.metadata or {}).get(b"mfea-rl.table", b"").decode(),
    "per_task": [[task, count, mean] for task, count, mean in per_task],
    "mismatched_episodes": mismatched,
}))
