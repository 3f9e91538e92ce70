//! The ancestry of one genome: every ancestor reached through its parents, with generation,
//! operator, task and fitness, and the matings along the way that crossed tasks; as text, as
//! JSON for tools and as an SVG graph (ancestors coloured by task, cross-task matings marked).
//!
//! Not here: reading logs (it takes a [`RunLog`]) or the lineage of a whole run
//! (`lineage.parquet`, see `lineage`).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fmt::Write;

use serde::Serialize;

use super::svg::{COLOURS, escape};
use crate::log::RunLog;
use crate::{Error, Result};

/// One genome of an ancestry (the genome itself at depth 0).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ancestor {
    pub genome_id: u64,
    /// The fewest parent steps from the traced genome.
    pub depth: u32,
    pub generation: u32,
    pub operator: &'static str,
    pub parents: Vec<u64>,
    pub skill_factor: usize,
    pub task: String,
    /// The mean return of its evaluation on its own task; `None` if it was never evaluated.
    pub fitness: Option<f64>,
}

/// A genome whose parents (or whose parents and itself) belong to more than one task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossTaskMating {
    pub child: u64,
    pub generation: u32,
    pub operator: &'static str,
    pub child_task: String,
    /// (parent id, its task), in the order the log gives.
    pub parents: Vec<(u64, String)>,
}

/// The ancestry of `genome_id` in one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ancestry {
    pub genome_id: u64,
    pub tasks: Vec<String>,
    /// The genome first, then its ancestors by depth, then generation (newest first), then id.
    pub ancestors: Vec<Ancestor>,
    /// Oldest first.
    pub cross_task_matings: Vec<CrossTaskMating>,
}

/// Each evaluation's mean return by (genome, task): a genome's fitness on its own task.
pub(crate) fn own_fitness(log: &RunLog) -> HashMap<(u64, usize), f64> {
    log.evaluations.iter().map(|(_, e)| ((e.genome_id, e.task), e.mean)).collect()
}

/// The genomes a trace starts from by default: each task's best of the last generation.
pub fn final_bests(log: &RunLog) -> Vec<u64> {
    log.generations.last().map_or(Vec::new(), |g| g.best.iter().map(|b| b.genome_id).collect())
}

impl Ancestry {
    /// Walks the parents of `genome_id` breadth first; an unknown id is an error naming the log.
    pub fn trace(log: &RunLog, genome_id: u64) -> Result<Self> {
        Self::trace_with(log, genome_id, &own_fitness(log))
    }

    /// [`Ancestry::trace`] with the run's `own_fitness` computed once for several traces.
    pub(crate) fn trace_with(
        log: &RunLog,
        genome_id: u64,
        fitness: &HashMap<(u64, usize), f64>,
    ) -> Result<Self> {
        let tasks = log.header.task_names();
        let unknown = |id: u64, what: &str| Error::Corrupt {
            path: log.path.clone(),
            message: format!("{what} {id} has no /genomes record"),
        };
        if log.genome(genome_id).is_none() {
            return Err(Error::UnknownGenome { path: log.path.clone(), genome_id });
        }
        let mut depth: HashMap<u64, u32> = HashMap::from([(genome_id, 0)]);
        let mut queue = VecDeque::from([genome_id]);
        let mut ancestors = Vec::new();
        while let Some(id) = queue.pop_front() {
            let genome = log.genome(id).ok_or_else(|| unknown(id, "ancestor"))?;
            let d = depth[&id];
            for &parent in &genome.parents {
                if let std::collections::hash_map::Entry::Vacant(slot) = depth.entry(parent) {
                    slot.insert(d + 1);
                    queue.push_back(parent);
                }
            }
            ancestors.push(Ancestor {
                genome_id: id,
                depth: d,
                generation: genome.generation,
                operator: genome.operator.name(),
                parents: genome.parents.clone(),
                skill_factor: genome.skill_factor,
                task: tasks[genome.skill_factor].clone(),
                fitness: fitness.get(&(id, genome.skill_factor)).copied(),
            });
        }
        ancestors.sort_by_key(|a| (a.depth, std::cmp::Reverse(a.generation), a.genome_id));
        let skill: HashMap<u64, usize> = ancestors.iter().map(|a| (a.genome_id, a.skill_factor)).collect();
        let mut cross_task_matings: Vec<CrossTaskMating> = ancestors
            .iter()
            .filter(|a| a.parents.iter().any(|p| skill[p] != a.skill_factor))
            .map(|a| CrossTaskMating {
                child: a.genome_id,
                generation: a.generation,
                operator: a.operator,
                child_task: a.task.clone(),
                parents: a.parents.iter().map(|p| (*p, tasks[skill[p]].clone())).collect(),
            })
            .collect();
        cross_task_matings.sort_by_key(|m| (m.generation, m.child));
        Ok(Self { genome_id, tasks, ancestors, cross_task_matings })
    }

    /// As a table, one row per ancestor in [`Ancestry::ancestors`]' order: `genome_id`,
    /// `depth`, `generation`, `operator`, `parents` (a list), `skill_factor`, `task`, `fitness`
    /// (null if never evaluated) and `crosses_tasks` (it is in [`Ancestry::cross_task_matings`]).
    pub fn to_batch(&self) -> arrow_array::RecordBatch {
        use arrow_array::builder::{ListBuilder, UInt64Builder};
        use arrow_array::{ArrayRef, BooleanArray, Float64Array, StringArray, UInt32Array, UInt64Array};
        use arrow_schema::{DataType, Field, Schema};
        use std::sync::Arc;
        let rows = &self.ancestors;
        let crossed: std::collections::HashSet<u64> =
            self.cross_task_matings.iter().map(|m| m.child).collect();
        let mut parents =
            ListBuilder::new(UInt64Builder::new()).with_field(Field::new("item", DataType::UInt64, false));
        for ancestor in rows {
            parents.values().append_slice(&ancestor.parents);
            parents.append(true);
        }
        let columns: Vec<(&str, ArrayRef, bool)> = vec![
            ("genome_id", Arc::new(UInt64Array::from_iter_values(rows.iter().map(|a| a.genome_id))), false),
            ("depth", Arc::new(UInt32Array::from_iter_values(rows.iter().map(|a| a.depth))), false),
            ("generation", Arc::new(UInt32Array::from_iter_values(rows.iter().map(|a| a.generation))), false),
            ("operator", Arc::new(StringArray::from_iter_values(rows.iter().map(|a| a.operator))), false),
            ("parents", Arc::new(parents.finish()), false),
            (
                "skill_factor",
                Arc::new(UInt32Array::from_iter_values(rows.iter().map(|a| a.skill_factor as u32))),
                false,
            ),
            ("task", Arc::new(StringArray::from_iter_values(rows.iter().map(|a| a.task.as_str()))), false),
            ("fitness", Arc::new(Float64Array::from_iter(rows.iter().map(|a| a.fitness))), true),
            (
                "crosses_tasks",
                Arc::new(BooleanArray::from_iter(rows.iter().map(|a| Some(crossed.contains(&a.genome_id))))),
                false,
            ),
        ];
        let schema = Schema::new(
            columns
                .iter()
                .map(|(name, array, nullable)| Field::new(*name, array.data_type().clone(), *nullable))
                .collect::<Vec<_>>(),
        );
        let arrays = columns.into_iter().map(|(_, array, _)| array).collect();
        arrow_array::RecordBatch::try_new(Arc::new(schema), arrays).expect("columns built to their schema")
    }

    /// The traced genome itself.
    pub fn root(&self) -> &Ancestor {
        &self.ancestors[0]
    }

    /// Ancestors (the genome itself excluded) per task, in task order.
    pub(crate) fn count_by_task(&self) -> Vec<usize> {
        let mut counts = vec![0; self.tasks.len()];
        for a in &self.ancestors[1..] {
            counts[a.skill_factor] += 1;
        }
        counts
    }

    /// A summary line, then every ancestor up to `max_depth` and the cross-task matings.
    pub fn text(&self, max_depth: Option<u32>) -> String {
        let root = self.root();
        let mut s = String::new();
        let by_task: Vec<String> =
            self.tasks.iter().zip(self.count_by_task()).map(|(t, n)| format!("{t} {n}")).collect();
        let _ = writeln!(
            s,
            "genome {} ({}, generation {}, {}, fitness {}): {} ancestors ({}), {} cross-task matings",
            root.genome_id,
            root.task,
            root.generation,
            root.operator,
            fitness_text(root.fitness),
            self.ancestors.len() - 1,
            by_task.join(", "),
            self.cross_task_matings.len()
        );
        let _ = writeln!(
            s,
            "{:>6} {:>10} {:>10} {:<11} {:<28} {:>10}  parents",
            "depth", "generation", "genome", "operator", "task", "fitness"
        );
        let shown = self.ancestors.iter().filter(|a| max_depth.is_none_or(|m| a.depth <= m));
        for a in shown {
            let parents: Vec<String> = a.parents.iter().map(u64::to_string).collect();
            let _ = writeln!(
                s,
                "{:>6} {:>10} {:>10} {:<11} {:<28} {:>10}  {}",
                a.depth,
                a.generation,
                a.genome_id,
                a.operator,
                a.task,
                fitness_text(a.fitness),
                parents.join(" ")
            );
        }
        if let Some(m) = max_depth {
            let hidden = self.ancestors.iter().filter(|a| a.depth > m).count();
            if hidden > 0 {
                let _ = writeln!(s, "({hidden} ancestors deeper than {m} not listed)");
            }
        }
        let _ = writeln!(s, "cross-task matings (oldest first):");
        if self.cross_task_matings.is_empty() {
            let _ = writeln!(s, "  none");
        }
        for m in &self.cross_task_matings {
            let parents: Vec<String> = m.parents.iter().map(|(id, task)| format!("{id} ({task})")).collect();
            let _ = writeln!(
                s,
                "  generation {:>5}: {} {} ({}) of {}",
                m.generation,
                m.operator,
                m.child,
                m.child_task,
                parents.join(" x ")
            );
        }
        s
    }

    /// The ancestry graph: one column per generation (oldest left), ancestors coloured by task,
    /// edges from parent to child, cross-task ones red. At most `max_nodes` ancestors are drawn,
    /// the newest generations first; the caption says how many older ones are left out.
    pub fn svg(&self, title: &str, max_nodes: usize) -> String {
        let mut by_generation: BTreeMap<u32, Vec<&Ancestor>> = BTreeMap::new();
        for a in &self.ancestors {
            by_generation.entry(a.generation).or_default().push(a);
        }
        let mut kept: Vec<(u32, Vec<&Ancestor>)> = Vec::new();
        let mut count = 0;
        for (generation, mut members) in by_generation.into_iter().rev() {
            if count > 0 && count + members.len() > max_nodes {
                break;
            }
            count += members.len();
            members.sort_by_key(|a| (a.skill_factor, a.genome_id));
            kept.push((generation, members));
        }
        kept.reverse();
        let left_out = self.ancestors.len() - count;
        let tallest = kept.iter().map(|(_, m)| m.len()).max().unwrap_or(1);
        let column = (900.0 / kept.len().max(1) as f64).clamp(6.0, 40.0);
        let row = (420.0 / tallest as f64).clamp(5.0, 18.0);
        let radius = (row.min(column) * 0.35).clamp(1.5, 5.0);
        let (left, top) = (50.0, 78.0);
        let legend_w: f64 = self.tasks.iter().map(|t| 24.0 + 6.5 * t.len() as f64).sum();
        let width = (left + column * kept.len() as f64 + 30.0).max(legend_w + 20.0).max(420.0);
        let height = top + row * tallest as f64 + 44.0;
        let mut at: HashMap<u64, (f64, f64)> = HashMap::new();
        for (c, (_, members)) in kept.iter().enumerate() {
            // Columns centred on one another, so that lines of descent read left to right.
            let shift = (tallest - members.len()) as f64 / 2.0;
            for (r, a) in members.iter().enumerate() {
                at.insert(
                    a.genome_id,
                    (left + column * (c as f64 + 0.5), top + row * (r as f64 + shift + 0.5)),
                );
            }
        }
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif" font-size="11">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ =
            writeln!(s, r#"<text x="10" y="20" font-size="14" font-weight="bold">{}</text>"#, escape(title));
        // `count` includes the genome itself, which is not one of its ancestors.
        let caption = if left_out > 0 {
            format!(
                "{} ancestors, the newest {} drawn ({left_out} older left out); red: a mating across tasks; ringed: the genome",
                self.ancestors.len() - 1,
                count - 1
            )
        } else {
            format!("{} ancestors; red: a mating across tasks; ringed: the genome", self.ancestors.len() - 1)
        };
        let _ = writeln!(s, r#"<text x="10" y="36" fill="dimgray">{}</text>"#, escape(&caption));
        let mut x = 10.0;
        for (t, task) in self.tasks.iter().enumerate() {
            let colour = COLOURS[t % COLOURS.len()];
            let _ = writeln!(
                s,
                r#"<circle cx="{:.1}" cy="52" r="4" fill="{colour}"/><text x="{:.1}" y="56">{}</text>"#,
                x + 4.0,
                x + 12.0,
                escape(task)
            );
            x += 24.0 + 6.5 * task.len() as f64;
        }
        let crossing: std::collections::HashSet<u64> =
            self.cross_task_matings.iter().map(|m| m.child).collect();
        // Edges as two paths (plain and across tasks), nodes grouped by task: a graph of hundreds
        // of ancestors stays small enough to embed many in a report.
        let (mut plain, mut across) = (String::new(), String::new());
        for a in self.ancestors.iter().filter(|a| at.contains_key(&a.genome_id)) {
            let (cx, cy) = at[&a.genome_id];
            let path = if crossing.contains(&a.genome_id) { &mut across } else { &mut plain };
            for &(px, py) in a.parents.iter().filter_map(|p| at.get(p)) {
                let _ = write!(path, "M{px:.1} {py:.1}L{cx:.1} {cy:.1}");
            }
        }
        let _ = writeln!(s, r##"<path d="{plain}" stroke="#bbbbbb" stroke-width="0.7" fill="none"/>"##);
        let _ = writeln!(s, r##"<path d="{across}" stroke="#d62728" stroke-width="1.4" fill="none"/>"##);
        for t in 0..self.tasks.len() {
            let _ = writeln!(s, r#"<g fill="{}">"#, COLOURS[t % COLOURS.len()]);
            for a in self.ancestors.iter().filter(|a| a.skill_factor == t && at.contains_key(&a.genome_id)) {
                let (cx, cy) = at[&a.genome_id];
                let _ = writeln!(
                    s,
                    r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="{radius:.1}"><title>genome {}, generation {}, {}, fitness {}</title></circle>"#,
                    a.genome_id,
                    a.generation,
                    a.operator,
                    fitness_text(a.fitness)
                );
            }
            s.push_str("</g>\n");
        }
        let (rx, ry) = at[&self.genome_id];
        let _ = writeln!(
            s,
            r#"<circle cx="{rx:.1}" cy="{ry:.1}" r="{:.1}" fill="none" stroke="black" stroke-width="1.5"/>"#,
            radius + 3.0
        );
        let axis_y = top + row * tallest as f64 + 16.0;
        let step = kept.len().div_ceil(10).max(1);
        for (c, (generation, _)) in
            kept.iter().enumerate().filter(|(c, _)| c % step == 0 || *c + 1 == kept.len())
        {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{axis_y:.1}" text-anchor="middle">{generation}</text>"#,
                left + column * (c as f64 + 0.5)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="dimgray">generation</text>"#,
            left + column * kept.len() as f64 / 2.0,
            axis_y + 16.0
        );
        s.push_str("</svg>\n");
        s
    }
}

fn fitness_text(fitness: Option<f64>) -> String {
    match fitness {
        None => "–".to_string(),
        Some(f) if f.is_finite() => format!("{f:.2}"),
        // Its evaluation met a value of the environment that is not finite.
        Some(_) => "none (not finite)".to_string(),
    }
}
