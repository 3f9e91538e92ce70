//! The quickstart on a real Slurm: a one-node cluster on this machine (Debian's `slurm-wlm` and
//! `munge`), started and stopped by the test, runs the shipped templates of
//! `pipelines/cluster/slurm/`: an array of 3 shards with `--shard auto` and the merge job after
//! it. Without Slurm installed the tests say so and fail under CI (`CI` or
//! `MFEA_RL_REQUIRE_SLURM` set; `.ci/run` installs Slurm and sets the latter), and are skipped
//! elsewhere.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::common::{analysis_without_wall_time, complete_generations, stderr};

/// The state and exit code of a job that ended well.
fn completed() -> (String, String) {
    ("COMPLETED".to_string(), "0:0".to_string())
}

/// One cluster at a time: each has the machine's two cores to itself.
static ONE_CLUSTER: Mutex<()> = Mutex::new(());

const DAEMONS: [&str; 3] = ["/usr/sbin/munged", "/usr/sbin/slurmctld", "/usr/sbin/slurmd"];

/// A one-node Slurm cluster in a folder of its own; its daemons are this test's children,
/// stopped by pid when it is dropped.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

/// Whether Slurm can run here; `None` (after saying why) where the test is to be skipped.
fn slurm_available() -> Option<()> {
    let missing: Vec<&str> =
        DAEMONS.iter().chain(&["/usr/bin/sbatch"]).copied().filter(|p| !Path::new(p).exists()).collect();
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let problem = match (missing.is_empty(), root) {
        (true, true) => return Some(()),
        (false, _) => format!("{} missing (Debian: apt-get install slurm-wlm munge)", missing.join(", ")),
        (true, false) => "slurmd needs root to start jobs".to_string(),
    };
    let required = std::env::var_os("CI").is_some() || std::env::var_os("MFEA_RL_REQUIRE_SLURM").is_some();
    assert!(!required, "the Slurm tests cannot run: {problem}; .ci/run installs Slurm");
    eprintln!("skipped: a real Slurm cannot run here: {problem}");
    None
}

/// A port free at this moment.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn short_host_name() -> String {
    let name = mfea_rl::fsutil::host_name();
    name.split('.').next().unwrap_or(&name).to_string()
}

fn wait_until<T>(what: &str, timeout: Duration, mut check: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(found) = check() {
            return found;
        }
        assert!(start.elapsed() < timeout, "timed out after {timeout:?} waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

impl Cluster {
    fn start() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        // munged refuses a socket folder that others cannot enter, and a key others can read.
        std::fs::set_permissions(root, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
        for sub in ["state", "spool", "log"] {
            std::fs::create_dir(root.join(sub)).unwrap();
        }
        let key: Vec<u8> = (0..1024u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
        std::fs::write(root.join("munge.key"), key).unwrap();
        std::fs::set_permissions(root.join("munge.key"), std::os::unix::fs::PermissionsExt::from_mode(0o400))
            .unwrap();
        let host = short_host_name();
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let r = root.display();
        let conf = root.join("slurm.conf");
        std::fs::write(
            &conf,
            format!(
                "ClusterName=mfearltest\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\n\
                 SlurmctldPort={}\nSlurmdPort={}\nAuthType=auth/munge\nCredType=cred/munge\n\
                 AuthInfo=socket={r}/munge.socket\nStateSaveLocation={r}/state\nSlurmdSpoolDir={r}/spool\n\
                 SlurmctldPidFile={r}/slurmctld.pid\nSlurmdPidFile={r}/slurmd.pid\n\
                 SlurmctldLogFile={r}/log/slurmctld.log\nSlurmdLogFile={r}/log/slurmd.log\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
                 AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nMpiDefault=none\nReturnToService=2\n\
                 MinJobAge=3600\nKillWait=30\n\
                 NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\n\
                 PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
                free_port(),
                free_port()
            ),
        )
        .unwrap();
        let mut cluster = Self { dir, conf, daemons: Vec::new() };
        let root = cluster.dir.path().to_path_buf();
        let munged = [
            "-F".to_string(),
            format!("--key-file={}", root.join("munge.key").display()),
            format!("--socket={}", root.join("munge.socket").display()),
            format!("--pid-file={}", root.join("munged.pid").display()),
            format!("--log-file={}", root.join("log/munged.log").display()),
            format!("--seed-file={}", root.join("munge.seed").display()),
        ];
        cluster.spawn("/usr/sbin/munged", &munged);
        wait_until("munged's socket", Duration::from_secs(20), || {
            root.join("munge.socket").exists().then_some(())
        });
        let conf = cluster.conf.display().to_string();
        cluster.spawn("/usr/sbin/slurmctld", &["-D".into(), "-f".into(), conf.clone()]);
        cluster.spawn("/usr/sbin/slurmd", &["-D".into(), "-f".into(), conf]);
        wait_until("the node to be idle", Duration::from_secs(60), || {
            let state = cluster.slurm("sinfo").args(["-h", "-o", "%t"]).output().ok()?;
            String::from_utf8_lossy(&state.stdout).trim().starts_with("idle").then_some(())
        });
        cluster
    }

    fn spawn(&mut self, program: &'static str, args: &[String]) {
        let name = Path::new(program).file_name().unwrap().to_string_lossy().into_owned();
        let log = std::fs::File::create(self.dir.path().join(format!("log/{name}.console"))).unwrap();
        let child = Command::new(program)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("{program}: {e}"));
        self.daemons.push((program, child));
    }

    /// A Slurm client command of this cluster.
    fn slurm(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", &self.conf);
        command
    }

    /// `scontrol show job`'s fields of `job`.
    fn job(&self, job: &str) -> Option<(String, String)> {
        let shown = self.slurm("scontrol").args(["show", "job", "-o", job]).output().ok()?;
        let text = String::from_utf8_lossy(&shown.stdout).into_owned();
        let field = |name: &str| {
            text.split_whitespace().find_map(|w| w.strip_prefix(&format!("{name}="))).map(str::to_string)
        };
        Some((field("JobState")?, field("ExitCode")?))
    }

    /// Waits for `job` to end; its state and exit code.
    fn wait_for_end(&self, job: &str) -> (String, String) {
        wait_until(&format!("job {job} to end"), Duration::from_secs(300), || {
            let (state, exit) = self.job(job)?;
            let running =
                ["PENDING", "RUNNING", "CONFIGURING", "COMPLETING", "REQUEUED", "RESIZING", "SUSPENDED"];
            (!running.contains(&state.as_str())).then_some((state, exit))
        })
    }

    /// Says what the daemons logged, for a failing test's message.
    fn logs(&self) -> String {
        let mut text = String::new();
        for name in ["slurmctld.log", "slurmd.log", "munged.log"] {
            let log = std::fs::read_to_string(self.dir.path().join("log").join(name)).unwrap_or_default();
            let tail: Vec<&str> = log.lines().rev().take(15).collect();
            text += &format!("--- {name}\n{}\n", tail.into_iter().rev().collect::<Vec<_>>().join("\n"));
        }
        text
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Jobs first, so that no job step outlives its daemons; then the daemons, by pid.
        let _ = self.slurm("scancel").args(["--quiet", "--user", "root"]).status();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(40) {
            let queue = self.slurm("squeue").args(["-h", "-o", "%i"]).output();
            if queue.is_ok_and(|q| q.stdout.is_empty()) {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        for (_, child) in self.daemons.iter_mut().rev() {
            // SAFETY: signals our own child process.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            let start = Instant::now();
            while child.try_wait().ok().flatten().is_none() && start.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The test's working folder: the binary, the templates and the quickstart, and the output
/// folders of the unsharded reference and of the array.
struct Study {
    dir: tempfile::TempDir,
}

impl Study {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        std::os::unix::fs::symlink(root.join("pipelines"), dir.path().join("pipelines")).unwrap();
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// The unsharded quickstart, run directly.
    fn unsharded(&self) {
        let done = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
            .current_dir(self.dir.path())
            .args(["pipeline", "pipelines/quickstart.toml", "--out", "unsharded", "--quiet"])
            .output()
            .unwrap();
        assert!(done.status.success(), "{}", stderr(&done));
    }

    /// Submits the quickstart as 3 shards with the shipped script: the array's and the merge's job ids.
    fn submit(&self, cluster: &Cluster) -> (String, String) {
        let mut submit = cluster.slurm("sh");
        for name in mfea_rl::shard::VARIABLES {
            submit.env_remove(name);
        }
        // One core per task: two tasks run at once on two cores.
        let submitted = submit
            .current_dir(self.dir.path())
            .env("MFEA_RL", env!("CARGO_BIN_EXE_mfea-rl"))
            .args([
                "pipelines/cluster/slurm/submit.sh",
                "pipelines/quickstart.toml",
                "3",
                "sharded",
                "--cpus-per-task=1",
            ])
            .output()
            .unwrap();
        assert!(submitted.status.success(), "{}\n{}", stderr(&submitted), cluster.logs());
        let jobs = std::fs::read_to_string(self.path("sharded/slurm/jobs")).unwrap();
        let (array, merge) = jobs.trim().split_once(' ').unwrap();
        (array.to_string(), merge.to_string())
    }

    fn scheduler_output(&self, name: &str) -> String {
        std::fs::read_to_string(self.path("sharded/slurm").join(name)).unwrap_or_default()
    }

    fn assert_merged_equals_unsharded(&self) {
        assert_eq!(
            analysis_without_wall_time(&self.path("sharded/analysis")),
            analysis_without_wall_time(&self.path("unsharded/analysis"))
        );
    }
}

/// The quickstart run unsharded, and submitted as 3 shards to a cluster of its own.
struct Submitted {
    cluster: Cluster,
    study: Study,
    array: String,
    merge: String,
    /// Held until the cluster is stopped.
    _one: std::sync::MutexGuard<'static, ()>,
}

impl Submitted {
    /// `None` where Slurm cannot run here (see [`slurm_available`]).
    fn quickstart() -> Option<Self> {
        let one = ONE_CLUSTER.lock().unwrap_or_else(|p| p.into_inner());
        slurm_available()?;
        let study = Study::new();
        study.unsharded();
        let cluster = Cluster::start();
        let (array, merge) = study.submit(&cluster);
        Some(Self { cluster, study, array, merge, _one: one })
    }
}

#[test]
fn the_quickstart_as_a_slurm_array_of_three_shards_merges_into_the_unsharded_analysis() {
    // Bindings drop last first: the cluster, then the study's folder, then the guard.
    let Some(Submitted { _one, study, cluster, array, merge }) = Submitted::quickstart() else { return };
    let merged = cluster.wait_for_end(&merge);
    assert_eq!(merged, completed(), "{}", study.scheduler_output(&format!("merge-{merge}.out")));
    for task in 0..3 {
        let id = format!("{array}_{task}");
        assert_eq!(cluster.job(&id).unwrap(), completed(), "task {id}");
    }
    study.assert_merged_equals_unsharded();
    // Every log says which task ran it.
    let log = mfea_rl::log::read_log(study.path("sharded/three-envs/run-1/evolve.mcap")).unwrap();
    let placement = &log.placements[0];
    assert_eq!(placement["scheduler"], "slurm");
    assert_eq!(placement["shard"], "2/3");
    assert_eq!(placement["job_id"], format!("{array}_2"));
}

#[test]
fn a_cancelled_and_requeued_array_task_resumes_and_the_merge_waits_for_it() {
    // Bindings drop last first: the cluster, then the study's folder, then the guard.
    let Some(Submitted { _one, study, cluster, array, merge }) = Submitted::quickstart() else { return };
    // Shard 1 gets the quickstart's pairs 1, 4 and 7: cartpole-alone run 1 first.
    let first = study.path("sharded/cartpole-alone/run-1/evolve.mcap.partial");
    wait_until("shard 1's first generation", Duration::from_secs(120), || {
        (complete_generations(&first) >= 1).then_some(())
    });
    let task = format!("{array}_1");
    assert!(cluster.slurm("scancel").arg(&task).status().unwrap().success());
    let (state, _) = cluster.wait_for_end(&task);
    assert_eq!(state, "CANCELLED");
    // What the cancel left of shard 1's runs: those before it done, the one it stopped kept
    // partial (SIGTERM ends it after its generation), the rest not started.
    let shard_runs = [("cartpole-alone", 1), ("three-envs", 0), ("three-envs-amfea", 1)];
    let folder = |(experiment, run): (&str, u32)| study.path(&format!("sharded/{experiment}/run-{run}"));
    let undone: Vec<(&str, u32)> =
        shard_runs.iter().copied().filter(|&r| !folder(r).join("replay.json").exists()).collect();
    assert!(!undone.is_empty(), "shard 1 finished before it was cancelled");
    let stopped = undone.iter().copied().find(|&r| folder(r).join("evolve.mcap.partial").exists());
    let shard_said = study.scheduler_output(&format!("shard-{array}_1.out"));
    if stopped.is_some() {
        assert!(shard_said.contains("terminated: stopping after the current generation"), "{shard_said}");
    }

    // The merge runs after every task has ended, and fails naming what shard 1 left undone.
    let refused = cluster.wait_for_end(&merge);
    let merge_said = study.scheduler_output(&format!("merge-{merge}.out"));
    assert_eq!(refused, ("FAILED".to_string(), "1:0".to_string()), "{merge_said}");
    let head = format!(
        "cannot merge `sharded`: {} of the 8 runs of pipeline `quickstart` are not done",
        undone.len()
    );
    assert!(merge_said.contains(&head), "{merge_said}");
    for &(experiment, run) in &undone {
        let state = match stopped == Some((experiment, run)) {
            true => "(interrupted, ",
            false => "(",
        };
        assert!(
            merge_said.contains(&format!("{experiment} run {run} {state}")),
            "{experiment} {run}: {merge_said}"
        );
    }
    assert!(!study.path("sharded/analysis").exists());

    // Requeued (now, not after Slurm's requeue delay), the task resumes; the merge again succeeds.
    assert!(cluster.slurm("scontrol").args(["requeue", &task]).status().unwrap().success());
    let now = format!("JobId={task}");
    assert!(cluster.slurm("scontrol").args(["update", &now, "StartTime=now"]).status().unwrap().success());
    let rerun = cluster.wait_for_end(&task);
    let shard_said = study.scheduler_output(&format!("shard-{array}_1.out"));
    assert_eq!(rerun, completed(), "{shard_said}");
    let again = cluster
        .slurm("sbatch")
        .current_dir(study.dir.path())
        .env("MFEA_RL", env!("CARGO_BIN_EXE_mfea-rl"))
        .env("MFEA_RL_PIPELINE", "pipelines/quickstart.toml")
        .env("MFEA_RL_OUT", "sharded")
        .args(["--parsable", "--output=sharded/slurm/merge-%j.out", "pipelines/cluster/slurm/merge.sbatch"])
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    let second = String::from_utf8_lossy(&again.stdout).trim().to_string();
    let merged = cluster.wait_for_end(&second);
    assert_eq!(merged, completed(), "{}", study.scheduler_output(&format!("merge-{second}.out")));
    study.assert_merged_equals_unsharded();
    // The interrupted run's log names both invocations' task: the same array task, run twice.
    if let Some(run) = stopped {
        let log = mfea_rl::log::read_log(folder(run).join("evolve.mcap")).unwrap();
        let invocations: Vec<(&str, &str)> =
            log.placements.iter().map(|p| (p["invocation"].as_str(), p["job_id"].as_str())).collect();
        assert_eq!(invocations, [("0", task.as_str()), ("1", task.as_str())]);
    }
}
