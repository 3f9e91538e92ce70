-- How well does each evolved policy do, per experiment and task, pooled over runs?
-- (The paper's Tables II and III, straight from replay's output.)
-- Run: python3 analysis/duckdb/run.py analysis/duckdb/test_returns.sql out/paper
-- (or with the duckdb CLI: duckdb -c "$(sed 's#{root}#out/paper#g' analysis/duckdb/test_returns.sql)")
SELECT experiment,
       task,
       count(DISTINCT run)           AS runs,
       count(*)                      AS episodes,
       round(avg("return"), 2)       AS mean_return,
       round(stddev_pop("return"), 2) AS std_return
FROM read_parquet('{root}/**/episodes.parquet')
GROUP BY experiment, task
ORDER BY experiment, task;
