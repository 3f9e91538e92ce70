//! Helpers shared by the integration tests: the golden Gymnasium data and the real binary.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mfea_rl::engine::{Event, MatingEvent, Observer, Operator, RmpMatrices, TransferCounts};
use mfea_rl::eval::Evaluation;

pub fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

pub fn golden_lines(name: &str) -> Vec<String> {
    let path = golden_dir().join(name);
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .lines()
        .map(str::to_string)
        .collect()
}

/// Runs the real `mfea-rl` binary with `args`, feeding `stdin`.
pub fn mfea_rl(args: &[&str], stdin: &str) -> Output {
    use std::io::Write;
    let mut child = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary starts");
    // A process that refuses its arguments may exit before reading its input.
    match child.stdin.take().unwrap().write_all(stdin.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
        other => other.unwrap(),
    }
    child.wait_with_output().unwrap()
}

pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// One expected or produced step, with observations held as the f32 they are.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub t: u64,
    pub action: f64,
    pub obs: Vec<f32>,
    pub state: Vec<f64>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Parses one `simulate` output line (ours or Gymnasium's) into its id and steps.
pub fn parse_output_line(line: &str) -> (String, Vec<Step>) {
    let value: serde_json::Value = serde_json::from_str(line).expect("valid JSON");
    let floats = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
    };
    let steps = value["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| Step {
            t: s["t"].as_u64().unwrap(),
            action: s["action"].as_f64().unwrap(),
            // Gymnasium's float32 observations are written as the float64 holding them exactly.
            obs: floats(&s["obs"]).into_iter().map(|x| x as f32).collect(),
            state: floats(&s["state"]),
            reward: s["reward"].as_f64().unwrap(),
            terminated: s["terminated"].as_bool().unwrap(),
            truncated: s["truncated"].as_bool().unwrap(),
        })
        .collect();
    (value["traj_id"].as_str().unwrap().to_string(), steps)
}

/// The Python of the outside-tools venv (mcap, pyarrow, DuckDB, Gymnasium), created on first use
/// by `tests/python/setup-venv.sh` under `target/` (CI creates it up front in `.ci/run`).
/// `MFEA_RL_PYTHON` points at another interpreter instead.
pub fn outside_python() -> PathBuf {
    if let Some(python) = std::env::var_os("MFEA_RL_PYTHON") {
        return PathBuf::from(python);
    }
    static SETUP: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _once = SETUP.lock().unwrap_or_else(|e| e.into_inner());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let venv = root.join("target/python-venv");
    let status = Command::new("bash")
        .arg(root.join("tests/python/setup-venv.sh"))
        .arg(&venv)
        .status()
        .expect("bash runs");
    assert!(
        status.success(),
        "tests/python/setup-venv.sh failed: the outside-tool checks need python3 and PyPI"
    );
    venv.join("bin/python")
}

/// Runs a script of `tests/python/` with the outside-tools Python; returns its standard output.
pub fn run_python(script: &str, args: &[&Path]) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let output = Command::new(outside_python())
        .arg(root.join("tests/python").join(script))
        .args(args)
        .output()
        .unwrap();
    assert!(output.status.success(), "{script} failed:\n{}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8(output.stdout).unwrap()
}

/// `mfea-rl evolve PIPELINE --out OUT --quiet` with `extra` arguments, to run or spawn.
pub fn evolve(pipeline: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_mfea-rl"));
    command
        .args(["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .args(extra);
    command
}

/// A temporary path as an argument (the tests' paths are UTF-8).
pub fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Writes a pipeline file into `dir` and returns its path.
pub fn write_pipeline(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A genome as (id, generation, operator, parents, skill factor, gene bits).
pub type GenomeRow = (u64, u32, Operator, Vec<u64>, usize, Vec<u64>);
/// A generation as (number, [(id, skill factor, scalar fitness bits)], evaluations, env steps, transfer).
pub type GenerationRow = (u32, Vec<(u64, usize, u64)>, u64, u64, TransferCounts);

/// Records every event of a run, as the MCAP recorder would.
#[derive(Default, Debug, PartialEq)]
pub struct EventCollector {
    pub genomes: Vec<GenomeRow>,
    pub evaluations: Vec<(u32, Evaluation)>,
    pub matings: Vec<MatingEvent>,
    pub generations: Vec<GenerationRow>,
    /// Per generation, per task: (best fitness bits, genome id).
    pub best: Vec<Vec<(u64, u64)>>,
    /// MFEA-II and A-MFEA: the rmp in force after each generation.
    pub rmp: Vec<(u32, RmpMatrices)>,
}

impl Observer for EventCollector {
    fn observe(&mut self, event: Event<'_>) -> mfea_rl::Result<()> {
        // The kinds it collects; the others are not compared.
        if let Event::Genome(e) = event {
            let genes = e.genes.iter().map(|g| g.to_bits()).collect();
            self.genomes.push((e.id, e.generation, e.operator, e.parents.clone(), e.skill_factor, genes));
        } else if let Event::Evaluation { generation, evaluation } = event {
            self.evaluations.push((generation, evaluation.clone()));
        } else if let Event::Mating(e) = event {
            self.matings.push(e.clone());
        } else if let Event::Rmp { generation, rmp } = event {
            self.rmp.push((generation, rmp.clone()));
        } else if let Event::Generation(e) = event {
            let population = e.population.expect("an evolutionary run reports its population");
            let members = population
                .members
                .iter()
                .map(|p| (p.id, p.skill_factor, p.scalar_fitness.to_bits()))
                .collect();
            let transfer = population.transfer.clone();
            self.generations.push((e.generation, members, e.evaluations, e.env_steps, transfer));
            self.best.push(e.best.iter().map(|b| (b.fitness.to_bits(), b.genome_id)).collect());
        }
        Ok(())
    }
}

/// Copies a folder tree.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// Every message of a log as (topic, log time, bytes).
pub fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .map(|m| (m.channel.topic.clone(), m.log_time, m.data.into_owned()))
        .collect()
}

/// Starts `command` (an `evolve` writing `partial`) and kills it with SIGKILL once `partial`
/// holds `after` complete generations; returns how many it held when the kill was sent (one more
/// may complete before the process dies). Panics if the run finishes first: make it slower.
pub fn kill_after(mut command: Command, partial: &Path, after: usize) -> usize {
    use std::time::{Duration, Instant};
    let mut child =
        command.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let done = complete_generations(partial);
        if (partial.exists() && done >= after) || Instant::now() > deadline {
            child.kill().unwrap();
            child.wait().unwrap();
            return done;
        }
        if child.try_wait().unwrap().is_some() {
            panic!("{}: the run finished before it could be killed; make it slower", partial.display());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Complete generations readable in a (possibly truncated, possibly growing) log.
pub fn complete_generations(path: &Path) -> usize {
    use mfea_rl::log::{LogEvent, LogReader};
    let Ok(reader) = LogReader::open(path) else { return 0 };
    reader.map_while(|e| e.ok()).filter(|e| matches!(e, LogEvent::Generation(_))).count()
}

/// Writes a log at `path` for run 0 of the first experiment of `pipeline` (a pipeline file's
/// text) holding one initial genome with `genes`, finished: a crafted log for readers to refuse.
pub fn log_of_one_genome(path: &Path, pipeline: &str, genes: &[f64]) {
    use mfea_rl::config::Pipeline;
    use mfea_rl::engine::GenomeEvent;
    use mfea_rl::log::{Recorder, RecorderOptions, RunHeader};
    let pipeline = Pipeline::parse(Path::new("p.toml"), pipeline.to_string()).unwrap();
    let header = RunHeader::new(&pipeline.name, pipeline.seed, &pipeline.experiments[0], 0);
    let mut recorder =
        Recorder::create(path, &header, &pipeline.source, &RecorderOptions::default()).unwrap();
    let event = GenomeEvent {
        id: 0,
        generation: 0,
        operator: Operator::Initial,
        parents: vec![],
        skill_factor: 0,
        genes,
        weights: &[],
    };
    recorder.observe(Event::Genome(&event)).unwrap();
    recorder.finish().unwrap();
}

/// Keys under which a DQN learner diverges within its first updates: TD targets that feed back on
/// themselves (gamma 1, the target network the online one, no double DQN, no terminal at the
/// cap), a learning rate of 1 and wide layers. Seeded, so where it diverges is fixed.
pub const DIVERGING_DQN: &str = "learning_rate = 1.0\ngamma = 1.0\ntarget_update = 1\ndouble_dqn = false\n\
                                 truncation_is_terminal = false\nhidden = [64, 64, 64]\n";

/// An analysis CSV read by its column names (the machine columns of `schemas/analysis-tables.md`).
#[derive(Debug, PartialEq)]
pub struct CsvTable {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// Reads `path` (our CSVs quote only cells holding a comma or a quote).
    pub fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines().map(split_csv_line);
        let header = lines.next().unwrap_or_default();
        Self { header, rows: lines.collect() }
    }

    /// The cell of row `row` in column `name`.
    pub fn get(&self, row: usize, name: &str) -> &str {
        let k = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header));
        &self.rows[row][k]
    }

    /// The first row whose cells in the named columns are the given ones.
    pub fn find(&self, key: &[(&str, &str)]) -> usize {
        (0..self.rows.len())
            .find(|&r| key.iter().all(|(name, value)| self.get(r, name) == *value))
            .unwrap_or_else(|| panic!("no row {key:?}"))
    }

    /// The cell in column `name` as a number.
    pub fn number(&self, row: usize, name: &str) -> f64 {
        let cell = self.get(row, name);
        cell.parse().unwrap_or_else(|_| panic!("{name} = {cell:?} is not a number"))
    }
}

fn split_csv_line(line: &str) -> Vec<String> {
    let (mut cells, mut cell, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

/// Every analysis CSV in `dir` holds plain cells, every column is documented in
/// `schemas/analysis-tables.md`, and its Parquet twin has the same columns and a documented tag.
pub fn assert_analysis_tables_documented(dir: &Path) {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/analysis-tables.md"))
            .unwrap();
    let mut checked = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "csv") {
            continue;
        }
        let table = CsvTable::read(&path);
        for column in &table.header {
            assert!(
                doc.contains(&format!("| `{column}` |")),
                "{}: column `{column}` is not documented",
                path.display()
            );
        }
        for row in &table.rows {
            for cell in row {
                let formatted =
                    ["NaN", "–", "±", " %", "not reached", "diverged)"].iter().any(|bad| cell.contains(bad));
                assert!(!formatted, "{}: a formatted cell {cell:?}", path.display());
            }
        }
        let parquet = path.with_extension("parquet");
        let file = std::fs::File::open(&parquet).unwrap_or_else(|e| panic!("{}: {e}", parquet.display()));
        let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
        let schema = reader.schema().clone();
        let names: Vec<&String> = schema.fields().iter().map(|f| f.name()).collect();
        assert_eq!(names, table.header.iter().collect::<Vec<_>>(), "{}", parquet.display());
        let tag = &schema.metadata()["mfea-rl.table"];
        let kind = tag
            .strip_prefix("analysis/")
            .and_then(|t| t.strip_suffix("/1"))
            .unwrap_or_else(|| panic!("tag {tag}"));
        assert!(
            doc.contains(&format!("## `{kind}`")),
            "{}: table `{kind}` is not documented",
            parquet.display()
        );
        let rows: usize = reader.build().unwrap().map(|b| b.unwrap().num_rows()).sum();
        assert_eq!(rows, table.rows.len(), "{}", parquet.display());
        checked += 1;
    }
    assert!(checked > 0, "no analysis table in {}", dir.display());
}

/// Every CSV of an analysis folder, by file name, without its wall-time columns (any whose name
/// says `seconds`): what two analyses of the same runs must agree on, wherever they ran.
pub fn analysis_without_wall_time(dir: &Path) -> std::collections::BTreeMap<String, CsvTable> {
    let mut tables = std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "csv") {
            continue;
        }
        let table = CsvTable::read(&path);
        let keep: Vec<usize> =
            (0..table.header.len()).filter(|&k| !table.header[k].contains("seconds")).collect();
        let pick = |row: &Vec<String>| keep.iter().map(|&k| row[k].clone()).collect::<Vec<_>>();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        tables.insert(
            name,
            CsvTable { header: pick(&table.header), rows: table.rows.iter().map(pick).collect() },
        );
    }
    tables
}

/// The binary with `args`, in an environment whose scheduler variables are `vars` alone.
pub fn as_scheduled(args: &[&str], vars: &[(&str, &str)]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_mfea-rl"));
    command.args(args);
    // Removed first, so that a test run inside a real job array is not taken for a task of it.
    for name in mfea_rl::shard::VARIABLES {
        command.env_remove(name);
    }
    command.envs(vars.iter().copied());
    command
}

/// Long enough (a second or more) to be running while other processes start or signals arrive.
pub const SLOW: &str = r#"
name = "slow"
seed = 11
[defaults]
population = 16
generations = 60
episodes = 6
max_steps = 500
runs = 1
[[experiment]]
name = "pair"
tasks = ["acrobot:A", "cartpole:B"]
"#;

/// Three experiments of two runs each, over every built-in family: seconds for a whole pipeline.
pub const TINY: &str = r#"
name = "tiny"
seed = 5
[defaults]
population = 8
generations = 2
episodes = 3
max_steps = 50
test_episodes = 5
runs = 2
[[experiment]]
name = "alone"
tasks = ["cartpole:A"]
[[experiment]]
name = "family"
tasks = ["cartpole:A", "cartpole:B"]
[[experiment]]
name = "mixed"
tasks = ["cartpole:C", "acrobot:A", "pendulum:A"]
"#;

/// `mfea-rl ARGS` with the Gymnasium bridge on the venv's Python, the test environments
/// (`tests/python/mfea_rl_test_envs.py`) importable, and `vars` set.
pub fn bridged(args: &[&str], vars: &[(&str, &str)]) -> Output {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut command = Command::new(env!("CARGO_BIN_EXE_mfea-rl"));
    command.args(args).env("MFEA_RL_PYTHON", outside_python()).env("PYTHONPATH", root.join("tests/python"));
    for (name, value) in vars {
        command.env(name, value);
    }
    command.output().unwrap()
}

/// Writes `text` as pipeline `name` in `dir` and runs it through every stage with the bridge
/// ([`bridged`]) into `dir/out`, which it returns; the run must succeed.
pub fn bridged_pipeline(dir: &Path, name: &str, text: &str) -> PathBuf {
    let pipeline = write_pipeline(dir, name, text);
    let out = dir.join("out");
    let ran = bridged(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"], &[]);
    assert!(ran.status.success(), "{}", stderr(&ran));
    out
}

/// `analysis/run_policy_gymnasium.py POLICIES EXTRA..` in the policies' folder: one JSON object
/// per policy. The script leaves nothing where it runs (MuJoCo's MUJOCO_LOG.TXT included).
pub fn gymnasium_script(policies: &Path, extra: &[&str]) -> Vec<serde_json::Value> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis/run_policy_gymnasium.py");
    let folder = policies.parent().unwrap();
    let mut command = Command::new(outside_python());
    command.current_dir(folder).arg(script).arg(policies).args(extra);
    let output = command.output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(!folder.join("MUJOCO_LOG.TXT").exists(), "the script wrote MUJOCO_LOG.TXT where it ran");
    String::from_utf8(output.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// A recorder of run `run` of `experiment` writing into memory, and the handle on its bytes.
pub fn memory_recorder(
    pipeline: &mfea_rl::config::Pipeline,
    experiment: &mfea_rl::config::Experiment,
    run: u32,
) -> (mfea_rl::log::Recorder, MemoryLog) {
    use mfea_rl::log::{Recorder, RecorderOptions, RunHeader};
    let header = RunHeader::new(&pipeline.name, pipeline.seed, experiment, run);
    let out = MemoryLog::default();
    let options = RecorderOptions::default();
    let recorder =
        Recorder::new(out.clone(), Path::new("memory"), &header, &pipeline.source, &options).unwrap();
    (recorder, out)
}

/// A log written into memory: the writer a recorder owns, the test keeping a handle on its bytes.
#[derive(Clone, Default)]
pub struct MemoryLog(std::sync::Arc<std::sync::Mutex<std::io::Cursor<Vec<u8>>>>);

impl MemoryLog {
    /// Everything written so far.
    pub fn bytes(&self) -> Vec<u8> {
        self.0.lock().unwrap().get_ref().clone()
    }
}

impl std::io::Write for MemoryLog {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for MemoryLog {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.lock().unwrap().seek(to)
    }
}
