//! The library's one error type. Every message names the thing that is wrong (file, line, field,
//! parameter, value) so that a user can fix the input without reading our code.
//!
//! Messages say what is wrong, not which flag of the command line fixes it: the binary adds
//! that hint (`cli::hint`), since a library user has no flags.
//!
//! Not here: the CLI's reporting, which prints these with their chain and hint (`main.rs`).

use std::path::PathBuf;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(
        "unknown environment `{name}`{near} (the forms of a task: ENV[:PRESET][(NAME=VALUE, ...)] with ENV one of {known}; cec17:PROBLEM:TASK, a CEC 2017 function; gymnasium:ID in a pipeline file, a Gymnasium task)"
    )]
    UnknownEnv { name: String, known: String, near: String },

    #[error("unknown preset `{preset}` for {env} (known: {known})")]
    UnknownPreset { env: &'static str, preset: String, known: String },

    #[error("unknown {env} parameter `{name}` (known: {known})")]
    UnknownParameter { env: &'static str, name: String, known: String },

    #[error("{env} parameter `{name}` must be a number in [{lo}, {hi}], got {value}")]
    ParameterRange { env: &'static str, name: &'static str, value: f64, lo: f64, hi: f64 },

    #[error("setting `{name}` must be {rule}, got {value}")]
    InvalidSetting { name: &'static str, value: String, rule: &'static str },

    #[error(
        "`{learner}` learns tasks with {takes} actions, and {task} has {has} ones: use `{instead}` for it"
    )]
    WrongActions {
        learner: &'static str,
        takes: &'static str,
        task: String,
        has: &'static str,
        instead: &'static str,
    },

    #[error("Gymnasium task `{task}`: {message}")]
    Gymnasium { task: String, message: String },

    #[error("invalid task `{spec}`: {reason}")]
    TaskSyntax { spec: String, reason: String },

    #[error("unknown CEC 2017 problem `{name}` (known: {known})")]
    UnknownProblem { name: String, known: String },

    #[error("function task `{task}`: {message}")]
    FunctionTask { task: String, message: String },

    #[error("`{}`: nothing to replay: `{task}` is a function task, which has no episodes (its evaluations are the log's)", path.display())]
    NothingToReplay { path: PathBuf, task: String },

    #[error("{env} state has {expected} components ({names}), got {got}")]
    StateLength { env: &'static str, expected: usize, names: String, got: usize },

    #[error("{env} state component {index} must be finite, got {value}")]
    NonFiniteState { env: &'static str, index: usize, value: f64 },

    #[error("{env} {reason}, got {action}")]
    InvalidAction { env: &'static str, reason: String, action: String },

    #[error("{task}: the state became non-finite ({value}) at step {step}")]
    Diverged { task: String, step: u32, value: f64 },

    #[error("{} line {line}: {message}", path.display())]
    Pipeline { path: PathBuf, line: usize, message: String },

    #[error("no experiment `{name}` in the pipeline (known: {known})")]
    UnknownExperiment { name: String, known: String },

    #[error("unknown log channel `{name}`{near} (known: {known})")]
    UnknownChannel { name: String, near: String, known: String },

    #[error("vector environment of `{task}`: {reason}")]
    VectorTask { task: String, reason: String },

    #[error("{env}: {reason}")]
    VectorAction { env: &'static str, reason: String },

    #[error("`{}` belongs to another run: it holds {found}, made under other settings than this pipeline's {expected} ({changed})", path.display())]
    ForeignLog { path: PathBuf, found: String, expected: String, changed: String },

    #[error("cannot write the log `{}`: {message}", path.display())]
    LogWrite { path: PathBuf, message: String },

    #[error("`{}` is not a readable mfea-rl log: {message}", path.display())]
    Corrupt { path: PathBuf, message: String },

    #[error("`{}` has no genome {genome_id} (its genomes are numbered from 0 in creation order)", path.display())]
    UnknownGenome { path: PathBuf, genome_id: u64 },

    #[error("`{}`: {message}", path.display())]
    BadFile { path: PathBuf, message: String },

    #[error("`{}`: {what}", path.display())]
    NothingToDo { path: PathBuf, what: &'static str },

    #[error("`{}`: genome {genome} on {task}, episode {episode}: the log says {logged}, the replay gives {replayed}", path.display())]
    Mismatch { path: PathBuf, genome: u64, task: String, episode: u32, logged: String, replayed: String },

    #[error("cannot write `{}`: {message}", path.display())]
    TableWrite { path: PathBuf, message: String },

    #[error("{source_name} line {line}: {message}")]
    InputLine { source_name: String, line: usize, message: String },

    /// The operating system's error stays the `source()`, an `io::Error` a caller can inspect.
    #[error("{what} `{}`: {cause}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        cause: std::io::Error,
    },

    #[error("{} already exists", path.display())]
    WouldOverwrite { path: PathBuf },

    #[error("`{}` has no policy of task `{task}`; its policies are of: {known}", path.display())]
    NoSuchPolicy { path: PathBuf, task: String, known: String },

    #[error("`{}` is not an analysis folder: it holds {found}", path.display())]
    NotAnAnalysisFolder { path: PathBuf, found: String },

    #[error("`{}` is in use by {holder} (it holds `.mfea-rl.lock`)", path.display())]
    RunInUse { path: PathBuf, holder: String },

    #[error("`--shard auto`: {problem}; read {read}")]
    ShardFromScheduler { problem: String, read: String },

    #[error(
        "shard {shard} of `{}` is already running in {holder}; this process stops and leaves it alone (a requeued task racing one still running?)",
        out.display()
    )]
    ShardInUse { out: PathBuf, shard: String, holder: String },

    #[error(
        "cannot merge `{}`: {missing} of the {total} runs of pipeline `{pipeline}` are not done: {runs}; run their shards again (they resume an interrupted run and replay what is not replayed as the pipeline asks), then merge again",
        out.display()
    )]
    RunsMissing { out: PathBuf, pipeline: String, missing: usize, total: usize, runs: String },

    #[error("`{}` is a symbolic link to `{}`, which does not exist", path.display(), target.display())]
    DanglingLink { path: PathBuf, target: PathBuf },

    #[error("`{}` holds an interrupted run", path.display())]
    InterruptedRunExists { path: PathBuf },

    #[error("`{}` cannot be resumed: {message}", path.display())]
    DamagedPartial { path: PathBuf, message: String },

    #[error("interrupted: `{}` keeps {kept}", path.display())]
    Interrupted { path: PathBuf, kept: String },

    #[error(
        "interrupted: {runs}; run the same command again to continue (it resumes every partial run and starts the others)"
    )]
    PipelineInterrupted { runs: String },

    #[error("{what} would need about {needed}, more than the {limit} allowed ({why}); {hint}")]
    TooLarge { what: String, needed: String, limit: String, why: &'static str, hint: &'static str },

    #[error("the replay outputs in `{}` are {state}", path.display())]
    ReplayOutputs { path: PathBuf, state: String },

    #[error(
        "the replay outputs in `{}` were made from another log than its `evolve.mcap` (evolved again since?); replay it again: mfea-rl replay {}",
        path.display(),
        path.display()
    )]
    StaleReplay { path: PathBuf },

    #[error(
        "two outputs of this analysis would both be `{}`: names made from two experiments' names meet (rename one in the pipeline file)",
        path.display()
    )]
    OutputCollision { path: PathBuf },

    #[error(
        "`{}` and `{}` would both be mirrored into `{}` (the same experiment and run): give each its own --out",
        first.display(),
        second.display(),
        target.display()
    )]
    MirrorCollision { first: PathBuf, second: PathBuf, target: PathBuf },

    #[error("the finished log is left as `{}`, not published: its own reader refuses it: {message}", path.display())]
    Unpublishable { path: PathBuf, message: String },

    #[error("`{}` is {found}, not an evolve log", path.display())]
    NotALog { path: PathBuf, found: &'static str },
}

/// An error's message followed by each of its causes (`a: b: c`), so that what the operating
/// system said (for example "No space left on device") is never lost behind a wrapper's text.
pub(crate) fn chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let more = cause.to_string();
        if !text.contains(&more) {
            text.push_str(": ");
            text.push_str(&more);
        }
        source = cause.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_io_error_keeps_the_operating_systems_error_as_its_source_and_says_it_once() {
        let cause = std::io::Error::from(std::io::ErrorKind::NotFound);
        let error = Error::Io { what: "cannot open", path: "x.toml".into(), cause };
        let source = std::error::Error::source(&error).expect("the cause is the source");
        let io = source.downcast_ref::<std::io::Error>().expect("an io::Error");
        assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
        assert_eq!(chain(&error), error.to_string(), "the chain does not repeat the cause");
    }
}
