//! A seeded, bounded mutation harness. A small valid study (an MFEA, an A-MFEA, a DQN and a CEC
//! 2017 run, evolved, replayed and analysed) is copied once per case and damaged at random: a
//! file truncated, bits flipped, a run of bytes overwritten, a JSON field given a hostile value
//! (a path, a negative or huge number, a null, a long string), a finished log turned back into a
//! partial one, a symbolic link loop added. Then every stage runs on the copy, and none may panic
//! (exit 101), hang (a timeout), write outside the case's folder or change a user's file beside
//! the study. Whether an accepted result equals the undamaged one is not judged here (the damaged
//! input tests check that for logs); this harness looks for the crashes and escapes.
//!
//! `MFEA_RL_MUTATION_CASES=N` runs more cases (the default keeps the suite fast); a seed that
//! found a defect goes into `FIXED` so that it runs every time.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::write_pipeline;
use rand::{RngExt, SeedableRng};

const STUDY: &str = r#"
name = "mutated"
seed = 21
[defaults]
population = 8
generations = 3
episodes = 2
max_steps = 40
test_episodes = 2
runs = 1
[[experiment]]
name = "mfea"
tasks = ["cartpole:A", "acrobot:A"]
[[experiment]]
name = "amfea"
tasks = ["cartpole:A", "pendulum:A"]
algorithm = "amfea"
[[experiment]]
name = "dqn"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 300
eval_every = 150
[[experiment]]
name = "cec"
tasks = ["cec17:PI-LS"]
"#;

/// Cases run by default: each is one copy of the study and about ten commands.
const CASES: u64 = 40;

/// Seeds that found a defect, run every time (none yet: those found while writing this were
/// fixed with tests of their own).
const FIXED: &[u64] = &[];

/// The longest any command may take on a damaged study.
const TIMEOUT: Duration = Duration::from_secs(30);

/// Every file below `dir`, sorted, as paths relative to it.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(folder) = pending.pop() {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let entry = entry.unwrap();
            let kind = entry.file_type().unwrap();
            if kind.is_dir() {
                pending.push(entry.path());
            } else if kind.is_file() {
                found.push(entry.path().strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    found.sort();
    found
}

/// Runs the binary in `dir` with a timeout; its exit code (`None` if a signal ended it).
fn run(dir: &Path, args: &[&str]) -> Option<i32> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let code = status.code();
            if code == Some(101) {
                let mut said = String::new();
                std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut said).unwrap();
                panic!("`mfea-rl {}` in {} panicked:\n{said}", args.join(" "), dir.display());
            }
            return code;
        }
        if started.elapsed() > TIMEOUT {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("`mfea-rl {}` in {} still ran after {TIMEOUT:?}", args.join(" "), dir.display());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A hostile value for a JSON field.
fn hostile(rng: &mut rand::rngs::ChaCha8Rng) -> serde_json::Value {
    match rng.random_range(0..7) {
        0 => "../../../ESCAPED".into(),
        1 => (-1).into(),
        2 => serde_json::json!(1e308),
        3 => serde_json::Value::Null,
        4 => "x".repeat(10_000).into(),
        5 => serde_json::json!([]),
        _ => "NaN".into(),
    }
}

/// Gives a random leaf of `value` a hostile value; returns whether one was found.
fn poison(value: &mut serde_json::Value, rng: &mut rand::rngs::ChaCha8Rng) -> bool {
    match value {
        serde_json::Value::Object(map) if !map.is_empty() => {
            let k = rng.random_range(0..map.len());
            let key = map.keys().nth(k).unwrap().clone();
            let inner = map.get_mut(&key).unwrap();
            if inner.is_object() || inner.is_array() {
                poison(inner, rng)
            } else {
                *inner = hostile(rng);
                true
            }
        }
        serde_json::Value::Array(items) if !items.is_empty() => {
            let k = rng.random_range(0..items.len());
            let inner = &mut items[k];
            if inner.is_object() || inner.is_array() {
                poison(inner, rng)
            } else {
                *inner = hostile(rng);
                true
            }
        }
        _ => false,
    }
}

/// Damages one file of `study`, chosen and damaged by `rng`; says what it did.
fn damage(study: &Path, rng: &mut rand::rngs::ChaCha8Rng) -> String {
    let candidates = files(study);
    let file = &candidates[rng.random_range(0..candidates.len())];
    let path = study.join(file);
    let mut bytes = std::fs::read(&path).unwrap();
    let kind = rng.random_range(0..6);
    let what = match kind {
        0 if !bytes.is_empty() => {
            let at = rng.random_range(0..bytes.len());
            bytes.truncate(at);
            format!("cut at byte {at}")
        }
        1 if !bytes.is_empty() => {
            for _ in 0..rng.random_range(1..8) {
                let at = rng.random_range(0..bytes.len());
                bytes[at] ^= 1 << rng.random_range(0..8);
            }
            "bits flipped".to_string()
        }
        2 if !bytes.is_empty() => {
            let at = rng.random_range(0..bytes.len());
            let end = (at + rng.random_range(1..64)).min(bytes.len());
            bytes[at..end].iter_mut().for_each(|b| *b = rng.random());
            format!("bytes {at}..{end} overwritten")
        }
        3 if file.extension().is_some_and(|e| e == "json") => {
            let mut value: serde_json::Value = serde_json::from_slice(&bytes).unwrap_or_default();
            if poison(&mut value, rng) {
                bytes = serde_json::to_vec(&value).unwrap();
                "a field given a hostile value".to_string()
            } else {
                "nothing".to_string()
            }
        }
        4 if file.file_name().is_some_and(|n| n == "evolve.mcap") => {
            std::fs::rename(&path, path.with_extension("mcap.partial")).unwrap();
            let cut = bytes.len() * rng.random_range(1..10) / 10;
            std::fs::write(path.with_extension("mcap.partial"), &bytes[..cut]).unwrap();
            return format!("{}: a partial log of {cut} bytes again", file.display());
        }
        _ => {
            std::os::unix::fs::symlink(".", path.parent().unwrap().join("loop")).unwrap();
            return format!("{}: a link loop beside it", file.display());
        }
    };
    std::fs::write(&path, bytes).unwrap();
    format!("{}: {what}", file.display())
}

#[test]
fn no_stage_panics_hangs_or_writes_outside_its_folder_on_a_damaged_study() {
    let root = tempfile::tempdir().unwrap();
    let base = root.path().join("base");
    std::fs::create_dir(&base).unwrap();
    write_pipeline(&base, "study.toml", STUDY);
    assert_eq!(run(&base, &["pipeline", "study.toml", "--out", "study", "--quiet"]), Some(0));
    let base_files: Vec<(PathBuf, Vec<u8>)> =
        files(&base).into_iter().map(|f| (f.clone(), std::fs::read(base.join(&f)).unwrap())).collect();
    let cases: u64 =
        std::env::var("MFEA_RL_MUTATION_CASES").ok().and_then(|n| n.parse().ok()).unwrap_or(CASES);
    let seeds: Vec<u64> = FIXED.iter().copied().chain(0..cases).collect();
    for seed in seeds {
        let case = root.path().join(format!("case-{seed}"));
        common::copy_tree(&base, &case);
        let user = case.join("user.txt");
        std::fs::write(&user, "a user's notes").unwrap();
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(0x6d75_7461_7465 ^ seed);
        let what = damage(&case.join("study"), &mut rng);
        let run_dir = ["mfea", "amfea", "dqn", "cec"][rng.random_range(0..4)];
        let run_dir = format!("study/{run_dir}/run-0");
        let commands: [&[&str]; 10] = [
            &["inspect", &run_dir],
            &["lineage", &run_dir],
            &["digest", "study"],
            &["replay", "study", "--quiet"],
            &["render", &run_dir, "--quiet"],
            &["export", &run_dir, "--out", "exported"],
            &["tensorboard", "study", "--out", "tb", "--quiet"],
            &["analyse", "study", "--out", "analysis", "--quiet"],
            &["evolve", "study.toml", "--out", "study", "--resume", "--quiet"],
            &["pipeline", "study.toml", "--out", "study", "--quiet"],
        ];
        for args in commands {
            let code = run(&case, args);
            assert!(
                matches!(code, Some(0 | 1)),
                "seed {seed} ({what}): `{}` exited {code:?}",
                args.join(" ")
            );
        }
        assert_eq!(std::fs::read_to_string(&user).unwrap(), "a user's notes", "seed {seed} ({what})");
        // Nothing beside the cases and the base, and the base as it was.
        let mut entries: Vec<String> = std::fs::read_dir(root.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        entries.retain(|e| e != "base" && !e.starts_with("case-"));
        assert!(entries.is_empty(), "seed {seed} ({what}): written beside the cases: {entries:?}");
        for (file, bytes) in &base_files {
            assert!(
                std::fs::read(base.join(file)).unwrap() == *bytes,
                "seed {seed} ({what}): the base's {} changed",
                file.display()
            );
        }
        let outside: Vec<PathBuf> = files(&case)
            .into_iter()
            .filter(|f| {
                !["study", "analysis", "tb", "exported", "user.txt", "study.toml"]
                    .iter()
                    .any(|p| f.starts_with(p))
            })
            .collect();
        assert!(outside.is_empty(), "seed {seed} ({what}): written outside the outputs: {outside:?}");
        std::fs::remove_dir_all(&case).unwrap();
    }
}
