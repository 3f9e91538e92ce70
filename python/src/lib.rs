//! `mfea_rl._native`: the Rust half of the Python package. The Python modules beside it
//! (`python/mfea_rl`) hold the public names; this file only converts: paths and numpy arrays
//! in, Arrow streams (the C data interface, no copy), numpy arrays and typed exceptions out.
//!
//! Not here: any logic of its own. The command line is the binary's own `cli` module, compiled
//! in once more so that the `mfea-rl` script of a venv is the same program.

#[path = "../../src/cli/mod.rs"]
mod cli;

use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use arrow_array::ffi_stream::FFI_ArrowArrayStream;
use arrow_array::{RecordBatch, RecordBatchIterator};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyCapsule;

use mfea_rl::log::{TableOptions, TableReader, Topic};
use mfea_rl::vector::{Actions, StepOutput, VectorEnv};

create_exception!(
    mfea_rl,
    Error,
    PyException,
    "An error of mfea-rl, with the message its command line gives."
);
create_exception!(
    mfea_rl,
    LogError,
    Error,
    "A file that is not a readable mfea-rl log: damaged, truncated, foreign."
);
create_exception!(
    mfea_rl,
    Interrupted,
    PyKeyboardInterrupt,
    "Ctrl-C stopped a run after its generation; the message says what is kept."
);

/// A Python object's Rust state (a panic inside a call cannot leave it half-changed: the
/// calls that change it are single Rust calls).
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A library error as the command line words it (its causes chained), as the right exception.
fn raise(error: mfea_rl::Error) -> PyErr {
    let error = anyhow::Error::from(error);
    exception(error.downcast_ref::<mfea_rl::Error>(), cli::failure_message(&error))
}

/// The exception for an error of this kind: a stopped run, a file that is not a readable log,
/// or any other error.
fn exception(error: Option<&mfea_rl::Error>, message: String) -> PyErr {
    match error {
        Some(mfea_rl::Error::Interrupted { .. } | mfea_rl::Error::PipelineInterrupted { .. }) => {
            Interrupted::new_err(message)
        }
        Some(mfea_rl::Error::Corrupt { .. } | mfea_rl::Error::NotALog { .. }) => LogError::new_err(message),
        _ => Error::new_err(message),
    }
}

/// A record batch as an object with `__arrow_c_stream__`, which `pyarrow.table()` and
/// `pyarrow.RecordBatchReader.from_stream()` take without a copy.
#[pyclass(module = "mfea_rl._native")]
struct ArrowStream {
    // A Mutex only for `Sync`, which a Python object needs: the stream is taken once.
    stream: Mutex<Option<FFI_ArrowArrayStream>>,
}

impl ArrowStream {
    fn of(batch: RecordBatch) -> Self {
        let schema = batch.schema();
        let reader = RecordBatchIterator::new(vec![Ok(batch)], schema);
        Self { stream: Mutex::new(Some(FFI_ArrowArrayStream::new(Box::new(reader)))) }
    }
}

#[pymethods]
impl ArrowStream {
    #[pyo3(signature = (requested_schema = None))]
    fn __arrow_c_stream__<'py>(
        &self,
        py: Python<'py>,
        requested_schema: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyCapsule>> {
        // Our columns are what they are: a requested schema is for the consumer to cast to.
        let _ = requested_schema;
        let stream = lock(&self.stream)
            .take()
            .ok_or_else(|| PyValueError::new_err("this Arrow stream was read already"))?;
        PyCapsule::new_with_value(py, stream, c"arrow_array_stream")
    }
}

fn options(topics: Option<Vec<String>>, partial: bool, batch_rows: usize) -> TableOptions {
    TableOptions { topics, partial, batch_rows }
}

/// A whole log for Python: the `/run` message (a one-row stream), one stream per channel, and
/// why a partial read stopped early.
type LogForPython = (ArrowStream, Vec<(String, ArrowStream)>, Option<String>);

/// `(run, [(topic, stream)], cut)`: the whole log, one stream per channel.
#[pyfunction]
#[pyo3(signature = (path, topics = None, partial = false))]
fn read_log_tables(
    py: Python<'_>,
    path: PathBuf,
    topics: Option<Vec<String>>,
    partial: bool,
) -> PyResult<LogForPython> {
    let tables =
        py.detach(|| mfea_rl::log::read_tables(&path, &options(topics, partial, 0))).map_err(raise)?;
    let run = ArrowStream::of(tables.run);
    let streams = tables
        .tables
        .into_iter()
        .map(|(topic, batch)| (topic.name().to_string(), ArrowStream::of(batch)))
        .collect();
    Ok((run, streams, tables.cut))
}

/// A log's batches one at a time, each `(topic, stream)`.
#[pyclass(module = "mfea_rl._native")]
struct BatchIterator {
    reader: Mutex<TableReader>,
}

#[pymethods]
impl BatchIterator {
    #[new]
    #[pyo3(signature = (path, topics = None, batch_rows = 65536, partial = false))]
    fn new(path: PathBuf, topics: Option<Vec<String>>, batch_rows: usize, partial: bool) -> PyResult<Self> {
        if batch_rows == 0 {
            return Err(PyValueError::new_err("batch_size must be at least 1"));
        }
        let reader = TableReader::open(&path, &options(topics, partial, batch_rows)).map_err(raise)?;
        Ok(Self { reader: Mutex::new(reader) })
    }

    /// The `/run` message, a one-row stream.
    fn run(&self) -> PyResult<ArrowStream> {
        Ok(ArrowStream::of(lock(&self.reader).run().map_err(raise)?.clone()))
    }

    /// Why a partial read stopped early, once it has.
    fn cut(&self) -> Option<String> {
        lock(&self.reader).cut().map(str::to_string)
    }

    fn __iter__(this: PyRef<'_, Self>) -> PyRef<'_, Self> {
        this
    }

    fn __next__(&self, py: Python<'_>) -> PyResult<Option<(String, ArrowStream)>> {
        let mut guard = lock(&self.reader);
        let reader: &mut TableReader = &mut guard;
        let next = py.detach(|| reader.next_batch()).map_err(raise)?;
        Ok(next.map(|(topic, batch)| (topic.name().to_string(), ArrowStream::of(batch))))
    }
}

/// The topics a log can hold, in channel order.
#[pyfunction]
fn topics() -> Vec<&'static str> {
    Topic::ALL.iter().map(|t| t.name()).collect()
}

/// The ancestry of a genome, one row per ancestor (the genome first).
#[pyfunction]
fn lineage_table(py: Python<'_>, path: PathBuf, genome_id: u64) -> PyResult<ArrowStream> {
    let batch = py
        .detach(|| -> mfea_rl::Result<RecordBatch> {
            let log = mfea_rl::log::read_log(&path)?;
            let ancestry = mfea_rl::analyse::Ancestry::trace(&log, genome_id)?;
            Ok(ancestry.to_batch())
        })
        .map_err(raise)?;
    Ok(ArrowStream::of(batch))
}

/// The command line with `argv` (the program name first); returns its exit status. The
/// `mfea-rl` script of the package.
#[pyfunction]
fn cli_main(py: Python<'_>, argv: Vec<OsString>) -> u8 {
    mfea_rl::interrupt::clear_request();
    py.detach(|| cli::main(argv))
}

/// Writes a pipeline's messages to Python's `sys.stderr` (a notebook shows them in its cell),
/// from whichever thread reports them.
struct PythonStderr {
    quiet: bool,
}

impl PythonStderr {
    fn write(&self, text: &str) {
        Python::attach(|py| {
            // A stderr that cannot be written to loses the line, never the run.
            let _ = py
                .import("sys")
                .and_then(|sys| sys.getattr("stderr")?.call_method1("write", (format!("{text}\n"),)));
        });
    }
}

impl mfea_rl::pipeline::Reporter for PythonStderr {
    fn done(&self, line: &str) {
        if !self.quiet {
            self.write(line);
        }
    }

    fn warning(&self, text: &str) {
        self.write(&format!("warning: {text}"));
    }

    fn note(&self, text: &str) {
        self.write(&format!("note: {text}"));
    }
}

/// Runs a pipeline's stages as `mfea-rl pipeline` does (`mfea_rl::pipeline::run`), raising
/// instead of exiting.
#[pyfunction]
#[pyo3(signature = (path, out, experiments, runs, force, quiet, compact_genes, tensorboard))]
#[allow(clippy::too_many_arguments)]
fn run_pipeline(
    py: Python<'_>,
    path: PathBuf,
    out: PathBuf,
    experiments: Vec<String>,
    runs: Vec<u32>,
    force: bool,
    quiet: bool,
    compact_genes: bool,
    tensorboard: Option<PathBuf>,
) -> PyResult<()> {
    let started = std::time::Instant::now();
    let pipeline = mfea_rl::config::Pipeline::load_only(&path, &experiments).map_err(raise)?;
    let mut options = mfea_rl::pipeline::RunOptions::new(out);
    (options.experiments, options.runs, options.force) = (experiments, runs, force);
    (options.compact_genes, options.tensorboard) = (compact_genes, tensorboard);
    let reporter = PythonStderr { quiet };
    mfea_rl::interrupt::clear_request();
    let summary = py.detach(|| mfea_rl::pipeline::run(&pipeline, &options, &reporter)).map_err(raise)?;
    if !quiet {
        for line in cli::pipeline::closing_lines(&pipeline, &summary, started.elapsed().as_secs_f64()) {
            reporter.write(&line);
        }
    }
    Ok(())
}

/// The name a pipeline file gives its study (the default output folder is `out/<name>`).
#[pyfunction]
fn pipeline_name(path: PathBuf) -> PyResult<String> {
    Ok(mfea_rl::config::Pipeline::load(&path).map_err(raise)?.name)
}

/// One replayed policy: its network, normaliser and action rule, as `export` reads them.
#[pyclass(module = "mfea_rl._native", frozen)]
struct Policy {
    policy: mfea_rl::export::ExportedPolicy,
}

#[pymethods]
impl Policy {
    #[getter]
    fn experiment(&self) -> &str {
        &self.policy.experiment
    }
    #[getter]
    fn run(&self) -> u32 {
        self.policy.run
    }
    #[getter]
    fn task(&self) -> &str {
        &self.policy.task
    }
    #[getter]
    fn env(&self) -> &str {
        &self.policy.env
    }
    #[getter]
    fn genome_id(&self) -> u64 {
        self.policy.genome_id
    }
    #[getter]
    fn observation(&self) -> Vec<String> {
        self.policy.observation.clone()
    }
    #[getter]
    fn actions(&self) -> Vec<String> {
        self.policy.actions.clone()
    }
    /// `argmax` (the index of the largest output) or `identity` (the outputs are the action).
    #[getter]
    fn action_rule(&self) -> &'static str {
        self.policy.action.name()
    }

    /// The network's outputs for a batch of observations (rows), float32, normalised first
    /// where the run normalised its observations.
    fn outputs<'py>(
        &self,
        py: Python<'py>,
        observations: numpy::PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let shape = observations.shape();
        let inputs = self.policy.network.shape().inputs;
        if shape[1] != inputs {
            return Err(PyValueError::new_err(format!(
                "the policy of {} reads {inputs} values per observation, got {}",
                self.policy.task, shape[1]
            )));
        }
        let flat = observations.as_array().iter().copied().collect::<Vec<f32>>();
        let outputs = self.policy.network.shape().outputs;
        let mut result = Vec::with_capacity(shape[0] * outputs);
        let (mut scratch, mut normalised) = (Vec::new(), Vec::new());
        for row in flat.chunks(inputs) {
            let input = match &self.policy.normaliser {
                Some(normaliser) => {
                    normaliser.apply_into(row, &mut normalised);
                    &normalised[..]
                }
                None => row,
            };
            result.extend_from_slice(self.policy.network.forward(input, &mut scratch));
        }
        let array = PyArray1::from_vec(py, result);
        array.reshape([shape[0], outputs])
    }
}

/// The policies of a run folder (replayed), a `policies.json` or an evolve log.
#[pyfunction]
fn load_policies(py: Python<'_>, path: PathBuf) -> PyResult<Vec<Policy>> {
    let policies = py
        .detach(|| mfea_rl::export::policies_at(&path, &mfea_rl::export::ExportOptions::default()))
        .map_err(raise)?;
    Ok(policies.into_iter().map(|policy| Policy { policy }).collect())
}

/// A batch of built-in environments: the stepping half of `mfea_rl.vector.VectorEnv`.
#[pyclass(module = "mfea_rl._native")]
struct VectorCore {
    env: Mutex<VectorEnv>,
}

#[pymethods]
impl VectorCore {
    /// `env` a Gymnasium id (`CartPole-v1`) or ours (`cartpole`), with a preset letter and
    /// parameters over it.
    #[new]
    #[pyo3(signature = (env, num_envs, preset = None, params = Vec::new(), threads = 1))]
    fn new(
        env: &str,
        num_envs: usize,
        preset: Option<&str>,
        params: Vec<(String, f64)>,
        threads: usize,
    ) -> PyResult<Self> {
        let kind = match mfea_rl::env::EnvKind::ALL.iter().find(|k| k.spec().gym_id == env) {
            Some(&kind) => kind,
            None => mfea_rl::env::EnvKind::parse(env).map_err(raise)?,
        };
        let spec = mfea_rl::env::TaskSpec::new(kind, preset, params).map_err(raise)?;
        Ok(Self { env: Mutex::new(VectorEnv::new(&spec, num_envs, threads).map_err(raise)?) })
    }

    /// Gymnasium's id of the environment.
    #[getter]
    fn gym_id(&self) -> &'static str {
        lock(&self.env).kind().spec().gym_id
    }

    /// The environment's physical parameters, by name.
    fn params(&self) -> Vec<(&'static str, f64)> {
        lock(&self.env).params()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        lock(&self.env).obs_dim()
    }

    /// Resets the environments `mask` selects into `observations` (rows).
    fn reset(
        &self,
        seeds: Vec<Option<u128>>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        mut observations: PyReadwriteArray2<'_, f32>,
    ) -> PyResult<()> {
        let mask = mask
            .as_ref()
            .map(|m| m.as_slice())
            .transpose()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let observations = observations.as_slice_mut().map_err(|e| PyValueError::new_err(e.to_string()))?;
        lock(&self.env).reset(&seeds, mask, observations).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// One step; writes every output array in place.
    fn step(
        &self,
        py: Python<'_>,
        actions: Bound<'_, PyAny>,
        mut observations: PyReadwriteArray2<'_, f32>,
        mut rewards: numpy::PyReadwriteArray1<'_, f64>,
        mut terminations: numpy::PyReadwriteArray1<'_, bool>,
        mut truncations: numpy::PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let invalid = |e: numpy::AsSliceError| PyValueError::new_err(e.to_string());
        let out = StepOutput {
            observations: observations.as_slice_mut().map_err(invalid)?,
            rewards: rewards.as_slice_mut().map_err(invalid)?,
            terminations: terminations.as_slice_mut().map_err(invalid)?,
            truncations: truncations.as_slice_mut().map_err(invalid)?,
        };
        let mut guard = lock(&self.env);
        let env: &mut VectorEnv = &mut guard;
        let stepped = if let Ok(a) = actions.extract::<PyReadonlyArray1<'_, i64>>() {
            let a = a.as_slice().map_err(invalid)?;
            py.detach(|| env.step(Actions::Int(a), out))
        } else if let Ok(a) = actions.extract::<PyReadonlyArray1<'_, f32>>() {
            let a = a.as_slice().map_err(invalid)?;
            py.detach(|| env.step(Actions::F32(a), out))
        } else if let Ok(a) = actions.extract::<PyReadonlyArray1<'_, f64>>() {
            let a = a.as_slice().map_err(invalid)?;
            py.detach(|| env.step(Actions::F64(a), out))
        } else {
            return Err(PyValueError::new_err(
                "actions must be a one-dimensional int64, float32 or float64 array",
            ));
        };
        stepped.map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("LogError", py.get_type::<LogError>())?;
    m.add("Interrupted", py.get_type::<Interrupted>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<ArrowStream>()?;
    m.add_class::<BatchIterator>()?;
    m.add_class::<Policy>()?;
    m.add_class::<VectorCore>()?;
    m.add_function(wrap_pyfunction!(read_log_tables, m)?)?;
    m.add_function(wrap_pyfunction!(topics, m)?)?;
    m.add_function(wrap_pyfunction!(lineage_table, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(run_pipeline, m)?)?;
    m.add_function(wrap_pyfunction!(load_policies, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline_name, m)?)?;
    Ok(())
}
