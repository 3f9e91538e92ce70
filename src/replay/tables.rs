//! The Parquet tables of replay: `trajectories.parquet` (one row per step) and
//! `episodes.parquet` (one row per test episode). Separate scalar columns (`obs_0`, `obs_1`, ...,
//! `state_0`, ..., null where an environment has fewer) read most naturally in pandas and
//! DuckDB. A file has as many as the widest of every built-in environment and of its own log's
//! tasks ([`TableWidths`]), so no component is ever dropped, and the files of every pipeline of
//! built-in tasks share one schema: a glob over a pipeline's folders is one table. String keys are dictionary-encoded; chunks are zstd-compressed. Each column carries
//! its description as field metadata; `schemas/trajectories.md` and `schemas/episodes.md`
//! document them.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use arrow_array::builder::{
    BooleanBuilder, Float32Builder, Float64Builder, Int32Builder, StringDictionaryBuilder, UInt32Builder,
    UInt64Builder,
};
use arrow_array::types::Int32Type;
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

use super::{PolicyTest, SelectedPolicy};
use crate::env::EpisodeResult;
use crate::env::{EnvKind, TaskSpec};
use crate::fsutil::{AtomicFile, Overwrite};
use crate::log::RunLog;
use crate::{Error, Result};

/// How many `obs_*` and `state_*` columns a trajectory table has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TableWidths {
    pub obs: usize,
    pub state: usize,
    /// Components of the widest continuous action: `action_continuous`, then
    /// `action_continuous_1` ... for a Gymnasium Box of several.
    pub action: usize,
}

impl TableWidths {
    /// The widest of every built-in environment and of `tasks`.
    pub fn for_tasks(tasks: &[TaskSpec]) -> Self {
        let builtin = EnvKind::ALL.iter().map(|k| (k.obs_dim(), k.state_names().len(), 1));
        let own = tasks.iter().map(|t| {
            (t.obs_dim(), t.state_dim(), if t.discrete_actions().is_some() { 1 } else { t.outputs() })
        });
        builtin.chain(own).fold(Self { obs: 0, state: 0, action: 0 }, |w, (obs, state, action)| Self {
            obs: w.obs.max(obs),
            state: w.state.max(state),
            action: w.action.max(action),
        })
    }
}

/// How tables are written.
#[derive(Debug, Clone)]
pub struct TableOptions {
    /// Rows per row group: large, for scanning.
    pub row_group_rows: usize,
    pub zstd_level: i32,
}

impl Default for TableOptions {
    fn default() -> Self {
        Self { row_group_rows: 1 << 20, zstd_level: 3 }
    }
}

/// One step of a test episode.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRow {
    pub step: u32,
    pub obs: Vec<f32>,
    pub state: Vec<f64>,
    pub action_discrete: Option<i32>,
    pub action_continuous: Option<f64>,
    /// Components 1.. of a Gymnasium Box action (`action_continuous` is component 0).
    pub action_components: Vec<f64>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// The columns that identify an episode, shared by both tables.
#[derive(Debug, Clone)]
pub struct EpisodeKey<'a> {
    pub experiment: &'a str,
    pub run: u32,
    pub task: &'a str,
    pub env: &'a str,
    pub genome_id: u64,
    pub episode: u32,
    pub episode_seed: u64,
}

fn field(name: &str, data_type: DataType, nullable: bool, description: &str) -> Field {
    Field::new(name, data_type, nullable)
        .with_metadata(HashMap::from([("description".to_string(), description.to_string())]))
}

/// The Arrow type of a string key column: dictionary-encoded UTF-8.
pub(crate) fn dictionary() -> DataType {
    DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
}

fn key_fields() -> Vec<Field> {
    vec![
        field("experiment", dictionary(), false, "experiment name, as in the pipeline"),
        field("run", DataType::UInt32, false, "run index within the experiment"),
        field("task", dictionary(), false, "task specification, e.g. cartpole:A"),
        field(
            "env",
            dictionary(),
            false,
            "environment family: cartpole, acrobot, pendulum, mountaincar, ...",
        ),
        field("genome_id", DataType::UInt64, false, "the policy's genome id in the evolve log"),
        field("episode", DataType::UInt32, false, "test episode index, from 0"),
        field("episode_seed", DataType::UInt64, false, "seed of the episode's reset (see src/rng.rs)"),
    ]
}

/// The schema of `trajectories.parquet`.
pub(crate) fn trajectory_schema(widths: TableWidths) -> Schema {
    let mut fields = key_fields();
    fields.push(field("step", DataType::UInt32, false, "1-based step number within the episode"));
    for i in 0..widths.obs {
        fields.push(field(
            &format!("obs_{i}"),
            DataType::Float32,
            true,
            "observation after the step (null past the env's size)",
        ));
    }
    for i in 0..widths.state {
        fields.push(field(
            &format!("state_{i}"),
            DataType::Float64,
            true,
            "internal f64 state after the step (null past the env's size)",
        ));
    }
    fields.push(field(
        "action_discrete",
        DataType::Int32,
        true,
        "discrete action; null for an environment with continuous actions",
    ));
    fields.push(field(
        "action_continuous",
        DataType::Float64,
        true,
        "continuous action as the policy gave it, before the environment bounds it; null otherwise",
    ));
    for i in 1..widths.action {
        fields.push(field(
            &format!("action_continuous_{i}"),
            DataType::Float64,
            true,
            "component i of a Gymnasium Box action, as sent (clipped to the box); null otherwise",
        ));
    }
    fields.push(field("reward", DataType::Float64, false, "reward of the step"));
    fields.push(field("terminated", DataType::Boolean, false, "the environment's terminal condition"));
    fields.push(field("truncated", DataType::Boolean, false, "the step count reached the episode limit"));
    Schema::new(fields).with_metadata(HashMap::from([("mfea-rl.table".into(), "trajectories/1".into())]))
}

/// The schema of `episodes.parquet`.
pub fn episode_schema(widths: TableWidths) -> Schema {
    let mut fields = key_fields();
    fields.push(field(
        "return",
        DataType::Float64,
        true,
        "sum of the episode's rewards; null for an episode a non-finite value of the environment ended",
    ));
    fields.push(field("length", DataType::UInt32, false, "steps in the episode"));
    fields.push(field(
        "terminated",
        DataType::Boolean,
        false,
        "whether it ended by termination (else truncation)",
    ));
    for i in 0..widths.obs {
        fields.push(field(
            &format!("initial_obs_{i}"),
            DataType::Float32,
            true,
            &format!("component {i} of the observation after reset; null past the environment's size or for a Gymnasium task"),
        ));
    }
    for i in 0..widths.state {
        fields.push(field(
            &format!("initial_state_{i}"),
            DataType::Float64,
            true,
            &format!(
                "component {i} of the internal state after reset; null past its size or for a Gymnasium task"
            ),
        ));
    }
    Schema::new(fields).with_metadata(HashMap::from([("mfea-rl.table".into(), "episodes/1".into())]))
}

struct Keys {
    experiment: StringDictionaryBuilder<Int32Type>,
    run: UInt32Builder,
    task: StringDictionaryBuilder<Int32Type>,
    env: StringDictionaryBuilder<Int32Type>,
    genome_id: UInt64Builder,
    episode: UInt32Builder,
    episode_seed: UInt64Builder,
}

impl Keys {
    fn new() -> Self {
        Self {
            experiment: StringDictionaryBuilder::new(),
            run: UInt32Builder::new(),
            task: StringDictionaryBuilder::new(),
            env: StringDictionaryBuilder::new(),
            genome_id: UInt64Builder::new(),
            episode: UInt32Builder::new(),
            episode_seed: UInt64Builder::new(),
        }
    }

    fn push(&mut self, key: &EpisodeKey) {
        self.experiment.append_value(key.experiment);
        self.run.append_value(key.run);
        self.task.append_value(key.task);
        self.env.append_value(key.env);
        self.genome_id.append_value(key.genome_id);
        self.episode.append_value(key.episode);
        self.episode_seed.append_value(key.episode_seed);
    }

    fn finish(&mut self) -> Vec<ArrayRef> {
        vec![
            Arc::new(self.experiment.finish()),
            Arc::new(self.run.finish()),
            Arc::new(self.task.finish()),
            Arc::new(self.env.finish()),
            Arc::new(self.genome_id.finish()),
            Arc::new(self.episode.finish()),
            Arc::new(self.episode_seed.finish()),
        ]
    }
}

/// A Parquet file being written under a temporary name: zstd chunks, large row groups, and
/// Parquet dictionary encoding for exactly the schema's dictionary (string key) columns.
pub(crate) struct TableFile {
    writer: ArrowWriter<AtomicFile>,
    schema: Arc<Schema>,
    path: PathBuf,
}

impl TableFile {
    pub(crate) fn create(file: AtomicFile, schema: Schema, options: &TableOptions) -> Result<Self> {
        let path = file.target().to_path_buf();
        let fail = |e: parquet::errors::ParquetError| Error::TableWrite {
            path: path.clone(),
            message: crate::error::chain(&e),
        };
        let level = ZstdLevel::try_new(options.zstd_level).map_err(fail)?;
        let mut properties = WriterProperties::builder()
            .set_compression(Compression::ZSTD(level))
            .set_max_row_group_row_count(Some(options.row_group_rows))
            .set_dictionary_enabled(false);
        for key in schema.fields().iter().filter(|f| matches!(f.data_type(), DataType::Dictionary(..))) {
            properties = properties.set_column_dictionary_enabled(key.name().as_str().into(), true);
        }
        let schema = Arc::new(schema);
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(properties.build())).map_err(fail)?;
        Ok(Self { writer, schema, path })
    }

    pub(crate) fn write(&mut self, columns: Vec<ArrayRef>) -> Result<()> {
        let fail = |message: String| Error::TableWrite { path: self.path.clone(), message };
        let batch =
            RecordBatch::try_new(self.schema.clone(), columns).map_err(|e| fail(crate::error::chain(&e)))?;
        self.writer.write(&batch).map_err(|e| fail(crate::error::chain(&e)))
    }

    /// Writes `columns`' buffered rows as one batch once there are at least `rows` of them (and
    /// at least one).
    fn write_from(&mut self, columns: &mut impl Buffered, rows: usize) -> Result<()> {
        if columns.buffered() >= rows.max(1) {
            self.write(columns.finish())?;
        }
        Ok(())
    }

    /// Writes the footer; the file is published by the caller's commit.
    pub(crate) fn close(self) -> Result<AtomicFile> {
        let path = self.path.clone();
        self.writer.into_inner().map_err(|e| Error::TableWrite { path, message: crate::error::chain(&e) })
    }
}

/// Column builders that buffer rows until they are written as a batch.
trait Buffered {
    fn buffered(&self) -> usize;
    /// The buffered rows as columns in schema order; the builders start empty again.
    fn finish(&mut self) -> Vec<ArrayRef>;
}

/// The key columns of one test episode.
fn episode_key<'a>(
    log: &'a RunLog,
    names: &'a [String],
    policy: &SelectedPolicy,
    episode: &EpisodeResult,
) -> EpisodeKey<'a> {
    EpisodeKey {
        experiment: &log.header.experiment,
        run: log.header.run_index,
        task: &names[policy.task],
        env: log.header.tasks[policy.task].family(),
        genome_id: policy.genome_id,
        episode: episode.index,
        episode_seed: episode.seed,
    }
}

/// Rows buffered before a record batch is handed to the writer.
const BATCH_ROWS: usize = 1 << 16;

/// The builders of `trajectories.parquet`'s columns.
struct TrajectoryColumns {
    keys: Keys,
    step: UInt32Builder,
    obs: Vec<Float32Builder>,
    state: Vec<Float64Builder>,
    action_discrete: Int32Builder,
    action_continuous: Float64Builder,
    action_components: Vec<Float64Builder>,
    reward: Float64Builder,
    terminated: BooleanBuilder,
    truncated: BooleanBuilder,
    rows: usize,
}

impl TrajectoryColumns {
    fn new(widths: TableWidths) -> Self {
        Self {
            keys: Keys::new(),
            step: UInt32Builder::new(),
            obs: (0..widths.obs).map(|_| Float32Builder::new()).collect(),
            state: (0..widths.state).map(|_| Float64Builder::new()).collect(),
            action_discrete: Int32Builder::new(),
            action_continuous: Float64Builder::new(),
            action_components: (1..widths.action).map(|_| Float64Builder::new()).collect(),
            reward: Float64Builder::new(),
            terminated: BooleanBuilder::new(),
            truncated: BooleanBuilder::new(),
            rows: 0,
        }
    }

    fn push(&mut self, key: &EpisodeKey, row: &StepRow) {
        self.keys.push(key);
        self.step.append_value(row.step);
        for (i, b) in self.obs.iter_mut().enumerate() {
            b.append_option(row.obs.get(i).copied());
        }
        for (i, b) in self.state.iter_mut().enumerate() {
            b.append_option(row.state.get(i).copied());
        }
        self.action_discrete.append_option(row.action_discrete);
        self.action_continuous.append_option(row.action_continuous);
        for (i, b) in self.action_components.iter_mut().enumerate() {
            b.append_option(row.action_components.get(i).copied());
        }
        self.reward.append_value(row.reward);
        self.terminated.append_value(row.terminated);
        self.truncated.append_value(row.truncated);
        self.rows += 1;
    }
}

impl Buffered for TrajectoryColumns {
    fn buffered(&self) -> usize {
        self.rows
    }

    fn finish(&mut self) -> Vec<ArrayRef> {
        self.rows = 0;
        let mut columns = self.keys.finish();
        columns.push(Arc::new(self.step.finish()));
        columns.extend(self.obs.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        columns.extend(self.state.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        columns.push(Arc::new(self.action_discrete.finish()));
        columns.push(Arc::new(self.action_continuous.finish()));
        columns.extend(self.action_components.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        columns.push(Arc::new(self.reward.finish()));
        columns.push(Arc::new(self.terminated.finish()));
        columns.push(Arc::new(self.truncated.finish()));
        columns
    }
}

/// The builders of `episodes.parquet`'s columns.
struct EpisodeColumns {
    keys: Keys,
    ret: Float64Builder,
    length: UInt32Builder,
    terminated: BooleanBuilder,
    initial_obs: Vec<Float32Builder>,
    initial_state: Vec<Float64Builder>,
    rows: usize,
}

impl EpisodeColumns {
    fn new(widths: TableWidths) -> Self {
        Self {
            keys: Keys::new(),
            ret: Float64Builder::new(),
            length: UInt32Builder::new(),
            terminated: BooleanBuilder::new(),
            initial_obs: (0..widths.obs).map(|_| Float32Builder::new()).collect(),
            initial_state: (0..widths.state).map(|_| Float64Builder::new()).collect(),
            rows: 0,
        }
    }

    /// One episode of `task`; its start is the reset its seed gives.
    fn push(&mut self, key: &EpisodeKey, task: &TaskSpec, episode: &EpisodeResult) {
        self.keys.push(key);
        // A return a non-finite value cut short is no return of the policy's: no number at all.
        self.ret.append_option(episode.non_finite.is_none().then_some(episode.ret));
        self.length.append_value(episode.length);
        self.terminated.append_value(episode.terminated);
        let (obs, state) = task.start(episode.seed).unwrap_or_default();
        for (i, b) in self.initial_obs.iter_mut().enumerate() {
            b.append_option(obs.get(i).copied());
        }
        for (i, b) in self.initial_state.iter_mut().enumerate() {
            b.append_option(state.get(i).copied());
        }
        self.rows += 1;
    }
}

impl Buffered for EpisodeColumns {
    fn buffered(&self) -> usize {
        self.rows
    }

    fn finish(&mut self) -> Vec<ArrayRef> {
        self.rows = 0;
        let mut columns = self.keys.finish();
        columns.push(Arc::new(self.ret.finish()));
        columns.push(Arc::new(self.length.finish()));
        columns.push(Arc::new(self.terminated.finish()));
        columns.extend(self.initial_obs.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        columns.extend(self.initial_state.iter_mut().map(|b| Arc::new(b.finish()) as ArrayRef));
        columns
    }
}

/// Writes one row per test episode into `file`.
pub fn write_episodes(
    file: AtomicFile,
    log: &RunLog,
    tests: &[PolicyTest],
    options: &TableOptions,
) -> Result<AtomicFile> {
    let widths = TableWidths::for_tasks(&log.header.tasks);
    let mut table = TableFile::create(file, episode_schema(widths), options)?;
    let mut columns = EpisodeColumns::new(widths);
    let names = log.header.task_names();
    for test in tests {
        for episode in &test.episodes {
            let task = &log.header.tasks[test.policy.task];
            columns.push(&episode_key(log, &names, &test.policy, episode), task, episode);
        }
    }
    table.write(columns.finish())?;
    table.close()
}

/// Both tables of a replay, written as its episodes arrive (in episode order), so that memory
/// holds one batch of rows at a time, not the whole replay.
pub(super) struct ReplayTables<'a> {
    log: &'a RunLog,
    names: Vec<String>,
    trajectories: TableFile,
    steps: TrajectoryColumns,
    episodes: TableFile,
    episode_rows: EpisodeColumns,
    /// Trajectory rows written so far.
    pub rows: u64,
}

impl<'a> ReplayTables<'a> {
    pub(super) fn create(
        log: &'a RunLog,
        trajectories: &std::path::Path,
        episodes: &std::path::Path,
        overwrite: Overwrite,
        options: &TableOptions,
    ) -> Result<Self> {
        let widths = TableWidths::for_tasks(&log.header.tasks);
        Ok(Self {
            log,
            names: log.header.task_names(),
            trajectories: TableFile::create(
                AtomicFile::create(trajectories, overwrite)?,
                trajectory_schema(widths),
                options,
            )?,
            steps: TrajectoryColumns::new(widths),
            episodes: TableFile::create(
                AtomicFile::create(episodes, overwrite)?,
                episode_schema(widths),
                options,
            )?,
            episode_rows: EpisodeColumns::new(widths),
            rows: 0,
        })
    }

    /// Adds one episode and its steps.
    pub(super) fn push(
        &mut self,
        policy: &SelectedPolicy,
        episode: &EpisodeResult,
        steps: &[StepRow],
    ) -> Result<()> {
        let key = episode_key(self.log, &self.names, policy, episode);
        for row in steps {
            if row.obs.len() > self.steps.obs.len()
                || row.state.len() > self.steps.state.len()
                || row.action_components.len() > self.steps.action_components.len()
            {
                return Err(Error::TableWrite {
                    path: self.trajectories.path.clone(),
                    message: format!(
                        "a step of {} has {} observation, {} state and {} action components, wider than the table",
                        key.task,
                        row.obs.len(),
                        row.state.len(),
                        row.action_components.len() + 1
                    ),
                });
            }
            self.steps.push(&key, row);
            self.rows += 1;
            self.trajectories.write_from(&mut self.steps, BATCH_ROWS)?;
        }
        self.episode_rows.push(&key, &self.log.header.tasks[policy.task], episode);
        self.episodes.write_from(&mut self.episode_rows, BATCH_ROWS)
    }

    /// Writes what is buffered and both footers; returns the files (trajectories, episodes),
    /// still to commit.
    pub(super) fn close(mut self) -> Result<(AtomicFile, AtomicFile)> {
        self.trajectories.write_from(&mut self.steps, 1)?;
        self.episodes.write_from(&mut self.episode_rows, 1)?;
        Ok((self.trajectories.close()?, self.episodes.close()?))
    }
}
