-- Why do cartpole test episodes end: the pole falls (|theta| past the limit), the cart leaves
-- the track (|x| > 2.4), or the time runs out? Uses each episode's last step in the trajectories.
SELECT experiment,
       task,
       CASE WHEN truncated AND NOT terminated THEN 'time limit'
            WHEN abs(state_0) > 2.4 THEN 'cart off the track'
            ELSE 'pole fell' END AS ending,
       count(*) AS episodes,
       round(avg(step), 1) AS mean_length
FROM (
    SELECT *, row_number() OVER (PARTITION BY experiment, run, task, genome_id, episode ORDER BY step DESC) AS from_end
    FROM read_parquet('{root}/**/trajectories.parquet')
    WHERE env = 'cartpole'
)
WHERE from_end = 1
GROUP BY ALL
ORDER BY experiment, task, ending;
