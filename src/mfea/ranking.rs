//! Factorial ranks, scalar fitness, skill factors and selection.
//!
//! A task's factorial rank orders the individuals evaluated on that task by fitness (best first,
//! ties to the lower genome id, i.e. the older); individuals not evaluated on a task have no rank
//! there, so they are never credited with a task they did not attempt. Scalar fitness is
//! `1 / min rank`, the skill factor the task of that minimum (ties to the lower task index).

use super::Selection;
use crate::engine::Individual;

/// Orders fitness values best first. A NaN fitness (an evaluation an environment's non-finite
/// value cut, which ends the run) is the worst of all, never a best or an elite.
pub fn better_first(a: f64, b: f64) -> std::cmp::Ordering {
    let ranked = |f: f64| if f.is_nan() { f64::NEG_INFINITY } else { f };
    ranked(b).total_cmp(&ranked(a))
}

/// Ranks of every individual on every task (`None` where not evaluated), in pool order.
pub fn factorial_ranks(pool: &[Individual], tasks: usize) -> Vec<Vec<Option<u32>>> {
    let mut ranks = vec![vec![None; tasks]; pool.len()];
    #[allow(clippy::needless_range_loop)] // `task` indexes both the fitness and the rank tables
    for task in 0..tasks {
        let mut evaluated: Vec<usize> =
            (0..pool.len()).filter(|&i| pool[i].fitness[task].is_some()).collect();
        evaluated.sort_by(|&a, &b| {
            let (fa, fb) = (pool[a].fitness[task].unwrap(), pool[b].fitness[task].unwrap());
            better_first(fa, fb).then(pool[a].id.cmp(&pool[b].id))
        });
        for (position, &i) in evaluated.iter().enumerate() {
            ranks[i][task] = Some(position as u32 + 1);
        }
    }
    ranks
}

/// Sets each individual's ranks, scalar fitness and skill factor.
pub fn assign(pool: &mut [Individual], tasks: usize) {
    let ranks = factorial_ranks(pool, tasks);
    for (individual, ranks) in pool.iter_mut().zip(ranks) {
        let (skill, best) = ranks
            .iter()
            .enumerate()
            .filter_map(|(task, rank)| rank.map(|r| (task, r)))
            .min_by_key(|&(task, rank)| (rank, task))
            .expect("every individual is evaluated on at least one task");
        individual.ranks = ranks;
        individual.skill_factor = skill;
        individual.scalar_fitness = 1.0 / best as f64;
    }
}

/// Orders by scalar fitness (best first), ties to the lower id.
fn by_scalar_fitness(a: &Individual, b: &Individual) -> std::cmp::Ordering {
    b.scalar_fitness.total_cmp(&a.scalar_fitness).then(a.id.cmp(&b.id))
}

/// Keeps `size` individuals of a ranked pool, returned best first by scalar fitness.
pub fn select(mut pool: Vec<Individual>, size: usize, tasks: usize, selection: Selection) -> Vec<Individual> {
    pool.sort_by(by_scalar_fitness);
    match selection {
        Selection::Global => pool.truncate(size),
        Selection::PerTask => {
            // Each task keeps its best skill-factor members up to an equal quota (the first
            // `size % tasks` tasks one more); slots a task cannot fill go to the best of the rest.
            let mut taken = vec![false; pool.len()];
            for task in 0..tasks {
                let quota = size / tasks + usize::from(task < size % tasks);
                let mut members: Vec<usize> =
                    (0..pool.len()).filter(|&i| pool[i].skill_factor == task).collect();
                members.sort_by_key(|&i| (pool[i].ranks[task], pool[i].id));
                for &i in members.iter().take(quota) {
                    taken[i] = true;
                }
            }
            let mut missing = size.saturating_sub(taken.iter().filter(|&&t| t).count());
            for t in taken.iter_mut() {
                if missing > 0 && !*t {
                    *t = true;
                    missing -= 1;
                }
            }
            let mut kept: Vec<Individual> =
                pool.into_iter().zip(taken).filter_map(|(individual, t)| t.then_some(individual)).collect();
            kept.truncate(size);
            pool = kept;
        }
    }
    pool
}

#[cfg(test)]
mod tests {
    use super::*;

    fn individual(id: u64, fitness: &[Option<f64>]) -> Individual {
        Individual {
            id,
            genes: Vec::new(),
            fitness: fitness.to_vec(),
            skill_factor: 0,
            ranks: Vec::new(),
            scalar_fitness: 0.0,
        }
    }

    #[test]
    fn ranks_scalar_fitness_and_skill_factors_match_a_hand_computation() {
        // Two tasks. Task 0 evaluated on ids 0, 1, 2; task 1 on ids 2, 3; id 2 on both.
        let mut pool = vec![
            individual(0, &[Some(10.0), None]),
            individual(1, &[Some(30.0), None]),
            individual(2, &[Some(20.0), Some(-5.0)]),
            individual(3, &[None, Some(-1.0)]),
        ];
        assign(&mut pool, 2);
        // Task 0: 1 (30) > 2 (20) > 0 (10). Task 1: 3 (-1) > 2 (-5).
        assert_eq!(pool[0].ranks, [Some(3), None]);
        assert_eq!(pool[1].ranks, [Some(1), None]);
        assert_eq!(pool[2].ranks, [Some(2), Some(2)]);
        assert_eq!(pool[3].ranks, [None, Some(1)]);
        assert_eq!(pool.iter().map(|p| p.scalar_fitness).collect::<Vec<_>>(), [1.0 / 3.0, 1.0, 0.5, 1.0]);
        // Id 2 ties at rank 2 on both tasks: the lower task index wins.
        assert_eq!(pool.iter().map(|p| p.skill_factor).collect::<Vec<_>>(), [0, 0, 0, 1]);
    }

    #[test]
    fn equal_fitness_ranks_the_older_genome_first() {
        let mut pool = vec![individual(7, &[Some(300.0)]), individual(3, &[Some(300.0)])];
        assign(&mut pool, 1);
        assert_eq!(pool[1].ranks[0], Some(1));
        assert_eq!(pool[0].ranks[0], Some(2));
    }

    #[test]
    fn global_selection_keeps_the_best_scalar_fitness() {
        let mut pool: Vec<Individual> = (0..6).map(|i| individual(i, &[Some(i as f64), None])).collect();
        pool.push(individual(6, &[None, Some(0.0)]));
        assign(&mut pool, 2);
        let kept: Vec<u64> = select(pool, 3, 2, Selection::Global).iter().map(|p| p.id).collect();
        // Rank 1 on task 0 is id 5, rank 1 on task 1 is id 6 (both phi = 1, id order), then id 4.
        assert_eq!(kept, [5, 6, 4]);
    }

    #[test]
    fn per_task_selection_fills_quotas_where_global_selection_follows_ties() {
        // Three tasks, two members each; size 4 gives quotas 2, 1, 1.
        let pool = vec![
            individual(10, &[Some(2.0), None, None]),
            individual(11, &[Some(1.0), None, None]),
            individual(20, &[None, Some(2.0), None]),
            individual(21, &[None, Some(1.0), None]),
            individual(0, &[None, None, Some(2.0)]),
            individual(1, &[None, None, Some(1.0)]),
        ];
        let mut ranked = pool;
        assign(&mut ranked, 3);
        let ids = |kept: Vec<Individual>| {
            let mut ids: Vec<u64> = kept.iter().map(|p| p.id).collect();
            ids.sort();
            ids
        };
        // Global: the three rank-1 genomes, then the rank-2 genome with the lowest id (1).
        assert_eq!(ids(select(ranked.clone(), 4, 3, Selection::Global)), [0, 1, 10, 20]);
        // Per task: task 0's quota of 2 takes its rank-2 genome instead.
        assert_eq!(ids(select(ranked, 4, 3, Selection::PerTask)), [0, 10, 11, 20]);
    }
}
