//! Which share of a study this process runs, and where it runs. A shard is given as `I/N`, or
//! read (`--shard auto`) from the variables a scheduler sets in each task of an array: a Slurm
//! job array, a Kubernetes Indexed Job or an AWS Batch array job. The [`Placement`] (shard,
//! scheduler, job, array index, host) is what a log records beside a run: metadata, never part
//! of what the run computes.
//!
//! Not here: which runs a shard gets (the k-th of a list belongs to shard k mod N, see
//! [`Shard::select`]; the lists are the callers'), or any scheduler's commands. The environment
//! is an argument, so that every rule is tested without touching the process's own.

use crate::fsutil::host_name;
use crate::{Error, Result};

/// The environment variable of ours that gives the shard count where the scheduler gives none
/// (a Kubernetes Indexed Job), as `--shards` does.
pub(crate) const SHARDS_VARIABLE: &str = "MFEA_RL_SHARDS";

/// A share of a list of work: the items whose position is `index` mod `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` with `0 <= I < N`.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || Error::InvalidSetting {
            name: "--shard",
            value: text.to_string(),
            rule: "I/N with 0 <= I < N, e.g. 0/4, or `auto`",
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// This shard's items of `items`, in their order.
    pub fn select<T>(self, items: Vec<T>) -> Vec<T> {
        items
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index)
            .map(|(_, item)| item)
            .collect()
    }

    /// The shards that get at least one of `items` items: `count`, or fewer when there are fewer
    /// items than shards.
    pub fn useful(count: usize, items: usize) -> usize {
        count.min(items).max(1)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The schedulers whose array variables `--shard auto` reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheduler {
    Slurm,
    Kubernetes,
    AwsBatch,
}

impl Scheduler {
    pub fn name(self) -> &'static str {
        match self {
            Scheduler::Slurm => "slurm",
            Scheduler::Kubernetes => "kubernetes",
            Scheduler::AwsBatch => "aws-batch",
        }
    }
}

/// Where a process runs: its shard and, when a scheduler started it, which job and array task.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    pub shard: Shard,
    pub scheduler: Option<Scheduler>,
    /// The scheduler's name for this task (Slurm's `123_4`, AWS Batch's `id:4`), where it has one.
    pub job_id: Option<String>,
    /// The array index as the scheduler gave it (Slurm's task id may start above 0).
    pub array_index: Option<String>,
    pub host: String,
}

impl Placement {
    /// A shard given by hand (or the whole study), on this machine.
    pub fn given(shard: Shard) -> Self {
        Self { shard, scheduler: None, job_id: None, array_index: None, host: host_name() }
    }
}

/// What `--shard` and `--shards` asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardRequest {
    /// `--shard I/N`, or nothing (the whole study).
    Given(Shard),
    /// `--shard auto`, with the count of `--shards` if given.
    Auto { shards: Option<usize> },
}

impl ShardRequest {
    /// From the flags: `shard` is `I/N`, `auto` or absent; `shards` is the count for `auto`,
    /// and with `I/N` must be N.
    pub fn parse(shard: Option<&str>, shards: Option<usize>) -> Result<Self> {
        match shard.map(str::trim) {
            None => Ok(Self::Given(Shard::ALL)),
            Some("auto") => Ok(Self::Auto { shards }),
            Some(text) => {
                let shard = Shard::parse(text)?;
                match shards {
                    Some(n) if n != shard.count => Err(Error::InvalidSetting {
                        name: "--shards",
                        value: n.to_string(),
                        rule: "the count of `--shard I/N` when both are given (or give `--shard auto`)",
                    }),
                    _ => Ok(Self::Given(shard)),
                }
            }
        }
    }

    /// This process's placement: the shard given, or read from `env` (a variable's value by
    /// name; the process's own is [`process_env`]).
    pub fn resolve(self, env: &dyn Fn(&str) -> Option<String>) -> Result<Placement> {
        match self {
            Self::Given(shard) => Ok(Placement::given(shard)),
            Self::Auto { shards } => from_scheduler(shards, env),
        }
    }
}

/// The process's own environment, for [`ShardRequest::resolve`].
pub fn process_env(name: &str) -> Option<String> {
    std::env::var(name).ok()
}

/// Every variable `--shard auto` reads (Slurm's, Kubernetes', AWS Batch's, ours), in the order
/// a refusal lists them.
pub const VARIABLES: [&str; 12] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "SLURM_ARRAY_TASK_STEP",
    "SLURM_ARRAY_JOB_ID",
    "SLURM_JOB_ID",
    "JOB_COMPLETION_INDEX",
    "AWS_BATCH_JOB_ARRAY_INDEX",
    "AWS_BATCH_JOB_ARRAY_SIZE",
    "AWS_BATCH_JOB_ID",
    SHARDS_VARIABLE,
];

/// The shard from whichever scheduler's variables are set; a refusal names every variable read.
fn from_scheduler(shards: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<Placement> {
    let ours = match env(SHARDS_VARIABLE) {
        None => None,
        Some(text) => match text.trim().parse::<usize>() {
            Ok(n) if n > 0 => Some(n),
            _ => return Err(refusal(env, &format!("{SHARDS_VARIABLE}={text} is not a positive count"))),
        },
    };
    let count = match (shards, ours) {
        (Some(a), Some(b)) if a != b => {
            return Err(refusal(env, &format!("--shards {a} and {SHARDS_VARIABLE}={b} disagree")));
        }
        (a, b) => a.or(b),
    };
    let found: Vec<Placement> = [slurm(count, env), kubernetes(count, env), aws_batch(count, env)]
        .into_iter()
        .filter_map(|found| found.transpose())
        .collect::<Result<_>>()?;
    match found.as_slice() {
        [] => Err(refusal(env, "no scheduler's array variables are set (is this a task of a job array?)")),
        [one] => Ok(one.clone()),
        [first, rest @ ..] => match rest.iter().find(|other| other.shard != first.shard) {
            None => Ok(first.clone()),
            Some(other) => Err(refusal(
                env,
                &format!(
                    "{} says shard {} and {} says shard {}",
                    scheduler_name(first),
                    first.shard,
                    scheduler_name(other),
                    other.shard
                ),
            )),
        },
    }
}

fn scheduler_name(placement: &Placement) -> &'static str {
    placement.scheduler.map_or("nobody", Scheduler::name)
}

/// The error of `--shard auto`: what is wrong, and every variable it read, with its value.
fn refusal(env: &dyn Fn(&str) -> Option<String>, problem: &str) -> Error {
    let read: Vec<String> = VARIABLES
        .iter()
        .map(|name| match env(name) {
            Some(value) => format!("{name}={value}"),
            None => format!("{name} unset"),
        })
        .collect();
    Error::ShardFromScheduler { problem: problem.to_string(), read: read.join(", ") }
}

/// A variable as a whole number, `None` when unset; a refusal when it is not a number.
fn number(env: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<usize>> {
    match env(name) {
        None => Ok(None),
        Some(text) => text
            .trim()
            .parse()
            .map(Some)
            .map_err(|_| refusal(env, &format!("{name}={text} is not a whole number"))),
    }
}

/// The shard count: the scheduler's (`count`, from the variable `count_name`) or else the one
/// given; refuses counts that disagree, and no count at all.
fn count_of(
    scheduler: Scheduler,
    count: Option<usize>,
    given: Option<usize>,
    count_name: &str,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<usize> {
    match (count, given) {
        (Some(a), Some(b)) if a != b => {
            Err(refusal(env, &format!("{count_name} says {a} shards but {b} were given")))
        }
        (Some(n), _) | (None, Some(n)) => Ok(n),
        (None, None) => Err(refusal(
            env,
            &format!("{} gives no shard count: pass --shards N (or set {SHARDS_VARIABLE})", scheduler.name()),
        )),
    }
}

/// Shard `index` of `count`; refuses an index outside the count.
fn shard_of(index: usize, count: usize, env: &dyn Fn(&str) -> Option<String>) -> Result<Shard> {
    if count == 0 || index >= count {
        return Err(refusal(env, &format!("shard index {index} is outside the count {count}")));
    }
    Ok(Shard { index, count })
}

/// A Slurm array task: index `(ID - MIN) / STEP`, count `SLURM_ARRAY_TASK_COUNT`.
fn slurm(given: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<Option<Placement>> {
    let Some(id) = number(env, "SLURM_ARRAY_TASK_ID")? else {
        return match env("SLURM_JOB_ID") {
            Some(job) => {
                Err(refusal(env, &format!("Slurm job {job} is not an array (submit it with sbatch --array)")))
            }
            None => Ok(None),
        };
    };
    let min = number(env, "SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
    let step = number(env, "SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
    if id < min || (id - min) % step != 0 {
        return Err(refusal(env, &format!("task {id} is not in the array from {min} by {step}")));
    }
    let counted = number(env, "SLURM_ARRAY_TASK_COUNT")?;
    let count = count_of(Scheduler::Slurm, counted, given, "SLURM_ARRAY_TASK_COUNT", env)?;
    let max = number(env, "SLURM_ARRAY_TASK_MAX")?;
    // Checked: the variables are the environment's, and a wrapped product could match `max`.
    let last = count.checked_sub(1).and_then(|c| c.checked_mul(step)).and_then(|s| s.checked_add(min));
    if let Some(max) = max.filter(|&max| last != Some(max)) {
        return Err(refusal(
            env,
            &format!(
                "the array is not one range of {count} tasks from {min} to {max} (a list or gaps?): submit --array=0-{}",
                count.saturating_sub(1)
            ),
        ));
    }
    let shard = shard_of((id - min) / step, count, env)?;
    let job_id = match env("SLURM_ARRAY_JOB_ID") {
        Some(array) => Some(format!("{array}_{id}")),
        None => env("SLURM_JOB_ID"),
    };
    Ok(Some(Placement {
        shard,
        scheduler: Some(Scheduler::Slurm),
        job_id,
        array_index: Some(id.to_string()),
        host: host_name(),
    }))
}

/// A Kubernetes Indexed Job's pod: index `JOB_COMPLETION_INDEX`; Kubernetes exposes no count.
fn kubernetes(given: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<Option<Placement>> {
    let Some(index) = number(env, "JOB_COMPLETION_INDEX")? else { return Ok(None) };
    let shard = shard_of(index, count_of(Scheduler::Kubernetes, None, given, "", env)?, env)?;
    Ok(Some(Placement {
        shard,
        scheduler: Some(Scheduler::Kubernetes),
        // The pod's name (its host name) says which Job it belongs to.
        job_id: None,
        array_index: Some(index.to_string()),
        host: host_name(),
    }))
}

/// An AWS Batch array child: index `AWS_BATCH_JOB_ARRAY_INDEX` of `AWS_BATCH_JOB_ARRAY_SIZE`.
fn aws_batch(given: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<Option<Placement>> {
    let Some(index) = number(env, "AWS_BATCH_JOB_ARRAY_INDEX")? else {
        return match env("AWS_BATCH_JOB_ID") {
            Some(job) => Err(refusal(
                env,
                &format!("AWS Batch job {job} is not an array child (give it arrayProperties)"),
            )),
            None => Ok(None),
        };
    };
    let size = number(env, "AWS_BATCH_JOB_ARRAY_SIZE")?;
    let count = count_of(Scheduler::AwsBatch, size, given, "AWS_BATCH_JOB_ARRAY_SIZE", env)?;
    let shard = shard_of(index, count, env)?;
    Ok(Some(Placement {
        shard,
        scheduler: Some(Scheduler::AwsBatch),
        job_id: env("AWS_BATCH_JOB_ID"),
        array_index: Some(index.to_string()),
        host: host_name(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_of(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let pairs: Vec<(String, String)> =
            pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |name| pairs.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
    }

    fn auto(shards: Option<usize>, pairs: &[(&str, &str)]) -> Result<Placement> {
        ShardRequest::Auto { shards }.resolve(&env_of(pairs))
    }

    fn refused(result: Result<Placement>) -> String {
        match result {
            Err(error @ Error::ShardFromScheduler { .. }) => error.to_string(),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn a_slurm_range_too_large_to_compute_is_refused_not_wrapped() {
        let pairs = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "9223372036854775809"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_MAX", "0"),
        ];
        let said = refused(auto(None, &pairs));
        assert!(
            said.contains("the array is not one range of 9223372036854775809 tasks from 0 to 0"),
            "{said}"
        );
    }

    #[test]
    fn a_slurm_array_from_zero_gives_the_task_id_of_the_count() {
        let placement = auto(
            None,
            &[
                ("SLURM_ARRAY_TASK_ID", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_MAX", "2"),
                ("SLURM_ARRAY_JOB_ID", "41"),
                ("SLURM_JOB_ID", "44"),
            ],
        )
        .unwrap();
        assert_eq!(placement.shard, Shard { index: 2, count: 3 });
        assert_eq!(placement.scheduler, Some(Scheduler::Slurm));
        assert_eq!(placement.job_id.as_deref(), Some("41_2"));
        assert_eq!(placement.array_index.as_deref(), Some("2"));
    }

    #[test]
    fn a_slurm_array_that_starts_above_zero_counts_from_its_min() {
        let env =
            [("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_COUNT", "3"), ("SLURM_ARRAY_TASK_MIN", "4")];
        assert_eq!(auto(None, &env).unwrap().shard, Shard { index: 1, count: 3 });
        // Without its min, task 5 of 3 is outside the count.
        let without_min = [("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_COUNT", "3")];
        assert!(refused(auto(None, &without_min)).contains("shard index 5 is outside the count 3"));
    }

    #[test]
    fn a_slurm_array_with_a_step_counts_in_steps() {
        let env = [
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "9"),
            ("SLURM_ARRAY_TASK_STEP", "3"),
        ];
        assert_eq!(auto(None, &env).unwrap().shard, Shard { index: 2, count: 4 });
    }

    #[test]
    fn a_slurm_array_that_is_a_list_is_refused() {
        let env = [
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
        ];
        let message = refused(auto(None, &env));
        assert!(message.contains("not one range of 3 tasks from 1 to 7"), "{message}");
        assert!(message.contains("--array=0-2"), "{message}");
    }

    #[test]
    fn a_slurm_count_that_disagrees_with_shards_is_refused_naming_both() {
        let env = [("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")];
        let message = refused(auto(Some(4), &env));
        assert!(message.contains("SLURM_ARRAY_TASK_COUNT says 3 shards but 4 were given"), "{message}");
        assert!(message.contains("SLURM_ARRAY_TASK_ID=0"), "{message}");
        assert_eq!(auto(Some(3), &env).unwrap().shard, Shard { index: 0, count: 3 });
    }

    #[test]
    fn a_slurm_job_that_is_not_an_array_is_refused() {
        let message = refused(auto(None, &[("SLURM_JOB_ID", "12")]));
        assert!(message.contains("Slurm job 12 is not an array"), "{message}");
    }

    #[test]
    fn a_kubernetes_indexed_job_takes_its_count_from_the_flag_or_our_variable() {
        let env = [("JOB_COMPLETION_INDEX", "4")];
        let placement = auto(Some(8), &env).unwrap();
        assert_eq!(placement.shard, Shard { index: 4, count: 8 });
        assert_eq!(placement.scheduler, Some(Scheduler::Kubernetes));
        let with_ours = [("JOB_COMPLETION_INDEX", "4"), ("MFEA_RL_SHARDS", "5")];
        assert_eq!(auto(None, &with_ours).unwrap().shard, Shard { index: 4, count: 5 });
        let message = refused(auto(None, &env));
        assert!(message.contains("kubernetes gives no shard count: pass --shards N (or set MFEA_RL_SHARDS)"));
        assert!(refused(auto(Some(3), &env)).contains("shard index 4 is outside the count 3"));
        assert!(refused(auto(Some(6), &with_ours)).contains("--shards 6 and MFEA_RL_SHARDS=5 disagree"));
    }

    #[test]
    fn an_aws_batch_array_child_gives_its_index_of_the_array_size() {
        let env = [
            ("AWS_BATCH_JOB_ARRAY_INDEX", "1"),
            ("AWS_BATCH_JOB_ARRAY_SIZE", "2"),
            ("AWS_BATCH_JOB_ID", "a1b2:1"),
        ];
        let placement = auto(None, &env).unwrap();
        assert_eq!(placement.shard, Shard { index: 1, count: 2 });
        assert_eq!(placement.scheduler, Some(Scheduler::AwsBatch));
        assert_eq!(placement.job_id.as_deref(), Some("a1b2:1"));
        assert!(
            refused(auto(Some(3), &env)).contains("AWS_BATCH_JOB_ARRAY_SIZE says 2 shards but 3 were given")
        );
        let parent = [("AWS_BATCH_JOB_ID", "a1b2")];
        assert!(refused(auto(None, &parent)).contains("AWS Batch job a1b2 is not an array child"));
    }

    #[test]
    fn no_scheduler_or_a_malformed_value_is_refused_naming_every_variable_read() {
        let message = refused(auto(None, &[]));
        assert!(message.contains("no scheduler's array variables are set"), "{message}");
        for name in
            ["SLURM_ARRAY_TASK_ID unset", "JOB_COMPLETION_INDEX unset", "AWS_BATCH_JOB_ARRAY_INDEX unset"]
        {
            assert!(message.contains(name), "{message}");
        }
        let message = refused(auto(None, &[("SLURM_ARRAY_TASK_ID", "two")]));
        assert!(message.contains("SLURM_ARRAY_TASK_ID=two is not a whole number"), "{message}");
        assert!(
            refused(auto(None, &[("MFEA_RL_SHARDS", "0")]))
                .contains("MFEA_RL_SHARDS=0 is not a positive count")
        );
    }

    #[test]
    fn two_schedulers_that_disagree_are_refused_and_two_that_agree_are_not() {
        let disagree =
            [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3"), ("JOB_COMPLETION_INDEX", "2")];
        let message = refused(auto(Some(3), &disagree));
        assert!(message.contains("slurm says shard 1/3 and kubernetes says shard 2/3"), "{message}");
        let agree =
            [("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3"), ("JOB_COMPLETION_INDEX", "1")];
        assert_eq!(auto(Some(3), &agree).unwrap().shard, Shard { index: 1, count: 3 });
    }

    #[test]
    fn a_given_shard_must_agree_with_shards() {
        assert_eq!(
            ShardRequest::parse(Some("1/3"), Some(3)).unwrap(),
            ShardRequest::Given(Shard { index: 1, count: 3 })
        );
        assert!(ShardRequest::parse(Some("1/3"), Some(4)).is_err());
        assert!(ShardRequest::parse(Some("3/3"), None).is_err());
        assert_eq!(ShardRequest::parse(None, None).unwrap(), ShardRequest::Given(Shard::ALL));
        assert_eq!(
            ShardRequest::parse(Some("auto"), Some(2)).unwrap(),
            ShardRequest::Auto { shards: Some(2) }
        );
    }

    #[test]
    fn a_shard_selects_every_count_th_item_from_its_index() {
        let shard = Shard { index: 1, count: 3 };
        assert_eq!(shard.select((0..8).collect()), vec![1, 4, 7]);
        assert_eq!(Shard::useful(10, 8), 8);
        assert_eq!(Shard::useful(3, 8), 3);
    }
}
