-- Lineage: per experiment, how offspring were made (crossover within a task, crossover across
-- tasks, mutation alone, or by a learner: gradient, transfer, migration, refinement) and how
-- often each kind beat the parent whose task it inherited.
WITH lineage AS (SELECT * FROM read_parquet('{root}/analysis/lineage.parquet')),
offspring AS (
    SELECT c.experiment, c.run, c.genome_id, c.operator, c.task, c.fitness,
           pa.task AS task_a, pb.task AS task_b,
           -- the parent whose skill factor the child took (the first one on a tie)
           CASE WHEN pa.task = c.task THEN pa.fitness ELSE pb.fitness END AS imitated_fitness
    FROM lineage c
    JOIN lineage pa ON pa.experiment = c.experiment AND pa.run = c.run AND pa.genome_id = c.parent_a
    LEFT JOIN lineage pb ON pb.experiment = c.experiment AND pb.run = c.run AND pb.genome_id = c.parent_b
    WHERE c.operator <> 'initial'
)
SELECT experiment,
       CASE WHEN operator = 'mutation' THEN 'mutation alone'
            WHEN operator = 'crossover' AND task_a = task_b THEN 'crossover within a task'
            WHEN operator = 'crossover' THEN 'crossover across tasks'
            -- gradient, transfer, migration, refinement: made by a learner, not by mating
            ELSE operator END AS kind,
       count(*) AS offspring,
       round(100.0 * avg(CASE WHEN fitness > imitated_fitness THEN 1 ELSE 0 END), 1) AS pct_better_than_parent
FROM offspring
GROUP BY ALL
ORDER BY experiment, kind;
