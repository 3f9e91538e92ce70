//! A fuzz run over the log reader: mutations of a real log (truncations, bit flips, random
//! overwrites, inserted and deleted bytes, spliced chunks, pure noise) read with panics caught.
//! Bounded in time; not part of the test suite (ignored), run it like a benchmark:
//!
//! `FUZZ_SECONDS=120 cargo test --release --test tests fuzz_log_reader -- --ignored --nocapture`

use crate::common;

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use common::write_pipeline;
use mfea_rl::log::read_log;
use mfea_rl::rng::{rng_for, unit_f64};

const PIPELINE: &str = r#"
name = "fuzz"
seed = 4
[defaults]
population = 8
generations = 3
episodes = 2
max_steps = 40
runs = 1
[[experiment]]
name = "pair"
tasks = ["cartpole:A", "acrobot:A"]
# A-MFEA: its log has every record type, the /rmp channel and donor layers included.
algorithm = "amfea"
"#;

#[test]
#[ignore = "a bounded fuzz run, not a test: run it with --ignored"]
fn fuzz_the_log_reader() {
    let seconds: u64 = std::env::var("FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(30);
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", PIPELINE);
    let out = dir.path().join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(status.success());
    let seed_log = std::fs::read(out.join("pair/run-0/evolve.mcap")).unwrap();
    // Everything a log says, as text (generations hold NaN, which never equals itself).
    let content = |log: &mfea_rl::log::RunLog| {
        format!(
            "{:?}{:?}{:?}{:?}{:?}{:?}{:?}",
            log.header, log.genomes, log.evaluations, log.matings, log.generations, log.finished, log.rmp
        )
    };
    let original = content(&read_log(out.join("pair/run-0/evolve.mcap")).unwrap());
    let path = dir.path().join("mutant.mcap");
    let mut rng = rng_for(seconds);
    let mut below = |n: usize| ((unit_f64(&mut rng) * n as f64) as usize).min(n.saturating_sub(1));
    let (mut outcomes, mut panics, mut silent, mut iterations) =
        (BTreeMap::<String, u64>::new(), Vec::new(), 0u64, 0u64);
    let deadline = Instant::now() + Duration::from_secs(seconds);
    while Instant::now() < deadline {
        iterations += 1;
        let mut bytes = seed_log.clone();
        let kind = below(7);
        for _ in 0..=below(4) {
            let n = bytes.len().max(1);
            match kind {
                0 => bytes.truncate(below(n)),
                1 => {
                    let i = below(n);
                    if i < bytes.len() {
                        bytes[i] ^= 1 << below(8);
                    }
                }
                2 => {
                    let i = below(n);
                    let end = (i + 1 + below(64)).min(bytes.len());
                    for b in &mut bytes[i.min(end)..end] {
                        *b = below(256) as u8;
                    }
                }
                3 => {
                    let i = below(n);
                    let fill: Vec<u8> = (0..1 + below(32)).map(|_| below(256) as u8).collect();
                    bytes.splice(i.min(bytes.len())..i.min(bytes.len()), fill);
                }
                4 => {
                    let i = below(n);
                    let end = (i + 1 + below(256)).min(bytes.len());
                    bytes.drain(i.min(end)..end);
                }
                5 => {
                    // Splice a slice of the file elsewhere (chunks out of place).
                    let (a, b) = (below(seed_log.len()), below(seed_log.len()));
                    let piece: Vec<u8> =
                        seed_log[a.min(b)..a.max(b).min(seed_log.len())].iter().copied().take(4096).collect();
                    let at = below(bytes.len().max(1)).min(bytes.len());
                    bytes.splice(at..at, piece);
                }
                _ => bytes = (0..below(4096)).map(|_| below(256) as u8).collect(),
            }
        }
        std::fs::write(&path, &bytes).unwrap();
        match catch_unwind(AssertUnwindSafe(|| read_log(&path))) {
            Err(p) => panics.push((
                kind,
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())),
            )),
            Ok(Err(e)) => {
                let message = e.to_string();
                let class = [
                    "truncated or damaged MCAP data",
                    "a damaged record",
                    "a damaged",
                    "no /run channel",
                    "its /run message",
                    "cannot read",
                ]
                .iter()
                .find(|c| message.contains(*c))
                .map_or("other error".to_string(), |c| c.to_string());
                *outcomes.entry(class).or_default() += 1;
            }
            Ok(Ok(log)) => {
                if content(&log) == original {
                    *outcomes.entry("read, content unchanged".into()).or_default() += 1;
                } else {
                    silent += 1;
                    *outcomes.entry("read, content CHANGED".into()).or_default() += 1;
                }
            }
        }
    }
    println!("{iterations} mutants in {seconds} s; panics: {}; silently changed: {silent}", panics.len());
    for (outcome, count) in &outcomes {
        println!("  {count:>8}  {outcome}");
    }
    for (kind, message) in panics.iter().take(10) {
        println!("  PANIC (mutation {kind}): {message:?}");
    }
    assert!(panics.is_empty(), "{} panics", panics.len());
}
