//! Lineage: every genome of every run as a Parquet table, and the ancestry of each best policy
//! (its ancestors, counted by the task they were evaluated on).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::ArrayRef;
use arrow_array::builder::{Float64Builder, StringDictionaryBuilder, UInt32Builder, UInt64Builder};
use arrow_array::types::Int32Type;
use arrow_schema::{DataType, Field, Schema};

use super::ancestry::own_fitness;
use super::{Ancestry, Cell, RunData, Table};
use crate::Result;
use crate::fsutil::{AtomicFile, ClosedFile, Overwrite};
use crate::replay::{TableFile, TableOptions, dictionary};

pub fn schema() -> Schema {
    Schema::new(vec![
        Field::new("experiment", dictionary(), false),
        Field::new("run", DataType::UInt32, false),
        Field::new("genome_id", DataType::UInt64, false),
        Field::new("generation", DataType::UInt32, false),
        Field::new("operator", dictionary(), false),
        Field::new("parent_a", DataType::UInt64, true),
        Field::new("parent_b", DataType::UInt64, true),
        // A-MFEA's children of two tasks: the own task's crossover partner.
        Field::new("parent_c", DataType::UInt64, true),
        Field::new("skill_factor", DataType::UInt32, false),
        Field::new("task", dictionary(), false),
        Field::new("fitness", DataType::Float64, true),
    ])
    .with_metadata(HashMap::from([("mfea-rl.table".into(), "lineage/2".into())]))
}

/// Where an ancestry row sorts: (experiment, run, policy task, ancestor task).
type AncestryKey = (String, u32, usize, usize);

/// `lineage.parquet` being written a run at a time, and the ancestry table of the runs so far.
pub(crate) struct LineageWriter {
    table: TableFile,
    ancestry: Vec<(AncestryKey, Vec<Cell>)>,
}

impl LineageWriter {
    pub fn create(path: &Path) -> Result<Self> {
        let file = AtomicFile::create(path, Overwrite::Replace)?;
        Ok(Self { table: TableFile::create(file, schema(), &TableOptions::default())?, ancestry: Vec::new() })
    }

    /// Every genome of one run, and the ancestry of its final best per task, which it returns.
    pub fn add(&mut self, name: &str, run: &RunData) -> Result<Vec<Ancestry>> {
        let log = &run.log;
        let tasks = log.header.task_names();
        let fitness = own_fitness(log);
        let mut experiment = StringDictionaryBuilder::<Int32Type>::new();
        let (mut run_col, mut id, mut generation, mut skill) =
            (UInt32Builder::new(), UInt64Builder::new(), UInt32Builder::new(), UInt32Builder::new());
        let (mut operator, mut task) =
            (StringDictionaryBuilder::<Int32Type>::new(), StringDictionaryBuilder::<Int32Type>::new());
        let (mut parent_a, mut parent_b, mut parent_c, mut fit) =
            (UInt64Builder::new(), UInt64Builder::new(), UInt64Builder::new(), Float64Builder::new());
        for g in &log.genomes {
            experiment.append_value(name);
            run_col.append_value(log.header.run_index);
            id.append_value(g.id);
            generation.append_value(g.generation);
            operator.append_value(g.operator.name());
            parent_a.append_option(g.parents.first().copied());
            parent_b.append_option(g.parents.get(1).copied());
            parent_c.append_option(g.parents.get(2).copied());
            skill.append_value(g.skill_factor as u32);
            task.append_value(&tasks[g.skill_factor]);
            fit.append_option(fitness.get(&(g.id, g.skill_factor)).copied());
        }
        let columns: Vec<ArrayRef> = vec![
            Arc::new(experiment.finish()),
            Arc::new(run_col.finish()),
            Arc::new(id.finish()),
            Arc::new(generation.finish()),
            Arc::new(operator.finish()),
            Arc::new(parent_a.finish()),
            Arc::new(parent_b.finish()),
            Arc::new(parent_c.finish()),
            Arc::new(skill.finish()),
            Arc::new(task.finish()),
            Arc::new(fit.finish()),
        ];
        self.table.write(columns)?;
        let bests = super::final_bests(log)
            .into_iter()
            .map(|best| Ancestry::trace_with(log, best, &fitness))
            .collect::<Result<Vec<_>>>()?;
        for (k, ancestry) in bests.iter().enumerate() {
            for (t, count) in ancestry.count_by_task().iter().enumerate() {
                let key = (name.to_string(), log.header.run_index, k, t);
                self.ancestry.push((
                    key,
                    vec![
                        Cell::text(name),
                        Cell::count(log.header.run_index),
                        Cell::text(&tasks[k]),
                        Cell::count(ancestry.genome_id),
                        Cell::text(&tasks[t]),
                        Cell::count(*count),
                    ],
                ));
            }
        }
        Ok(bests)
    }

    /// Publishes `lineage.parquet`; the ancestry table by experiment, run and task.
    /// The lineage file, complete but still to be moved into place, and the ancestry table.
    pub fn finish(self) -> Result<(ClosedFile, Table)> {
        let file = self.table.close()?.close()?;
        let mut rows = self.ancestry;
        rows.sort_by(|a, b| a.0.cmp(&b.0));
        let mut ancestry = Table::new(
            "Ancestors of each best policy, by the task they were evaluated on",
            &[
                ("experiment", "experiment"),
                ("run", "run"),
                ("policy task", "policy_task"),
                ("genome_id", "genome_id"),
                ("ancestor task", "ancestor_task"),
                ("ancestors", "ancestors"),
            ],
        );
        rows.into_iter().for_each(|(_, row)| ancestry.push(row));
        Ok((file, ancestry))
    }
}
