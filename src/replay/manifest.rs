//! `replay.json`: the record that a run's replay outputs form one complete set, naming the log
//! (by fingerprint and by the SHA-256 of its bytes), the replay's settings and each member's size. A replay writes its members
//! under temporary names first (the old set stays whole meanwhile), removes the old manifest,
//! moves `trajectories.parquet`, `episodes.parquet` and `policies.json` into place and writes the
//! manifest last. A folder whose members are there without it, or whose members are missing or
//! of other sizes, holds an interrupted replay; one whose settings differ from what is asked, or
//! that was made from other log bytes than the log now beside it (a log evolved again), is
//! stale: `replay` and `pipeline` make it again, readers refuse it ([`check_made_from`]).
//!
//! Not here: the members' own formats (`tables`, `policies`).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::fsutil::{AtomicFile, Overwrite, occupied};
use crate::log::{RunHeader, file_sha256};
use crate::run_folder::{EPISODES, MANIFEST, POLICIES, TRAJECTORIES};
use crate::{Error, Result};

pub const MANIFEST_FORMAT: &str = "mfea-rl/replay/1";

/// What a set of replay outputs was made from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReplaySettings {
    /// The fingerprint of the log replayed (its `/run` message's).
    pub log_fingerprint: String,
    /// The SHA-256 of the log replayed (empty in manifests written before it was recorded,
    /// which therefore never match a log).
    #[serde(default)]
    pub log_sha256: String,
    /// Test episodes per policy.
    pub test_episodes: u32,
    /// The genome replayed instead of the best per task, if any.
    pub genome: Option<u64>,
    /// The generation whose best per task were replayed instead of the final one, if any.
    pub generation: Option<u32>,
}

impl ReplaySettings {
    /// A replay of the log whose header is `header` and whose SHA-256 is `log_sha256`; `genome`
    /// and `generation` are the selection (`None` for each task's final best).
    pub fn new(
        header: &RunHeader,
        log_sha256: String,
        test_episodes: u32,
        genome: Option<u64>,
        generation: Option<u32>,
    ) -> Result<Self> {
        Ok(Self {
            log_fingerprint: header.to_proto()?.fingerprint,
            log_sha256,
            test_episodes,
            genome,
            generation,
        })
    }
}

/// Refuses the replay outputs in `dir` if they were made from another log than the one beside
/// them. Outputs without their log (copied elsewhere) or without a manifest are not judged here.
pub fn check_current(dir: &Path) -> Result<()> {
    let log = dir.join(crate::run_folder::LOG);
    match outputs_state(dir) {
        OutputsState::Complete(settings) if log.exists() => check_made_from(&log, &settings),
        _ => Ok(()),
    }
}

/// Refuses replay outputs beside `log` made (as their `settings` say) from other bytes than it.
pub fn check_made_from(log: &Path, settings: &ReplaySettings) -> Result<()> {
    let (log_sha256, _) = file_sha256(log)?;
    if settings.log_sha256 != log_sha256 {
        return Err(Error::StaleReplay { path: crate::run_folder::folder_of(log).to_path_buf() });
    }
    Ok(())
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct Manifest {
    format: String,
    #[serde(flatten)]
    settings: ReplaySettings,
    /// Each member's size in bytes.
    files: BTreeMap<String, u64>,
}

/// The replay outputs found in a run folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OutputsState {
    /// None of them.
    Absent,
    /// A whole set, made with these settings.
    Complete(ReplaySettings),
    /// Part of a set (an interrupted replay, or files of an older version): why.
    Incomplete(String),
}

const MEMBERS: [&str; 3] = [TRAJECTORIES, EPISODES, POLICIES];

fn size(path: &Path) -> Option<u64> {
    std::fs::symlink_metadata(path).ok().filter(|m| m.is_file()).map(|m| m.len())
}

/// Reads the state of the replay outputs in `dir`.
pub fn outputs_state(dir: &Path) -> OutputsState {
    let manifest_path = dir.join(MANIFEST);
    let present: Vec<&str> = MEMBERS.into_iter().filter(|m| occupied(&dir.join(m))).collect();
    if !occupied(&manifest_path) {
        return match present.len() {
            0 => OutputsState::Absent,
            _ => OutputsState::Incomplete(format!(
                "incomplete ({} present without {MANIFEST}: an interrupted replay, or one of an older version)",
                present.join(", ")
            )),
        };
    }
    let manifest: Option<Manifest> = std::fs::read_to_string(&manifest_path)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .filter(|m: &Manifest| m.format == MANIFEST_FORMAT);
    let Some(manifest) = manifest else {
        return OutputsState::Incomplete(format!("incomplete ({MANIFEST} cannot be read)"));
    };
    for member in MEMBERS {
        let recorded = manifest.files.get(member).copied();
        let found = size(&dir.join(member));
        if found.is_none() {
            return OutputsState::Incomplete(format!("incomplete ({member} is missing)"));
        }
        if recorded != found {
            return OutputsState::Incomplete(format!(
                "incomplete ({member} has {} bytes, {MANIFEST} says {})",
                found.unwrap_or(0),
                recorded.map_or("nothing".to_string(), |r| r.to_string())
            ));
        }
    }
    OutputsState::Complete(manifest.settings)
}

/// Writes the manifest of the set now in `dir`: the last step of a replay.
pub(crate) fn write_manifest(dir: &Path, settings: &ReplaySettings) -> Result<()> {
    let files = MEMBERS
        .into_iter()
        .map(|m| {
            let path = dir.join(m);
            size(&path).map(|s| (m.to_string(), s)).ok_or_else(|| Error::Io {
                what: "cannot read",
                path,
                cause: std::io::Error::from(std::io::ErrorKind::NotFound),
            })
        })
        .collect::<Result<BTreeMap<_, _>>>()?;
    let manifest = Manifest { format: MANIFEST_FORMAT.into(), settings: settings.clone(), files };
    let text = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
    let path = dir.join(MANIFEST);
    let mut file = AtomicFile::create(&path, Overwrite::Replace)?;
    file.write_all(text.as_bytes()).map_err(|cause| Error::Io { what: "cannot write", path, cause })?;
    file.commit()
}
