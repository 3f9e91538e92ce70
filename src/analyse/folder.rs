//! An analysis folder holds exactly one analysis: `analysis.json` lists the files the last
//! analysis wrote there. A new analysis into the same folder replaces them and removes those it
//! no longer writes, so no table of an earlier analysis lingers beside the new ones. A folder
//! that holds other files and no such list is refused (unless forced): it is not ours to tidy.
//!
//! Not here: the files' contents (see the parent).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fsutil::{Overwrite, remove_if_present, write_whole};
use crate::run_folder::analysis::MANIFEST;
use crate::{Error, Result};

pub const MANIFEST_FORMAT: &str = "mfea-rl/analysis/1";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Manifest {
    format: String,
    /// The paths analysed, as given.
    inputs: Vec<String>,
    runs: usize,
    /// Every file written, by name, in the order written (the manifest itself apart).
    files: Vec<String>,
    /// What the analysis found wrong in its inputs.
    problems: Vec<String>,
}

/// The files an earlier analysis left in the folder (empty for a new folder).
#[derive(Debug, Default)]
pub(crate) struct Earlier {
    files: BTreeSet<String>,
}

/// Checks that `dir` may take an analysis: it is new, empty, or holds an earlier analysis (or
/// `force` says to write beside whatever it holds). Returns the earlier analysis's files.
pub(crate) fn prepare(dir: &Path, force: bool) -> Result<Earlier> {
    if dir.is_file() {
        return Err(Error::NotAnAnalysisFolder { path: dir.to_path_buf(), found: "a file".into() });
    }
    let manifest = dir.join(MANIFEST);
    if manifest.is_file() {
        // Not ours, even with --force: writing our list would replace the user's file.
        let bad = |why: String| Error::BadFile {
            path: manifest.clone(),
            message: format!(
                "it is not the list of an mfea-rl analysis ({why}), so the folder is not ours to write into: choose another --out"
            ),
        };
        let text = std::fs::read_to_string(&manifest).map_err(|e| bad(e.to_string()))?;
        let found: Manifest = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if found.format != MANIFEST_FORMAT {
            return Err(bad(format!("format `{}`, expected `{MANIFEST_FORMAT}`", found.format)));
        }
        // Only plain names: a list that points elsewhere is not ours to follow.
        let files = found.files.into_iter().filter(|f| is_plain_name(f)).collect();
        return Ok(Earlier { files });
    }
    let others: Vec<String> = match std::fs::read_dir(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Earlier::default()),
        Err(cause) => return Err(Error::Io { what: "cannot list", path: dir.to_path_buf(), cause }),
        Ok(entries) => entries
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|name| !crate::fsutil::is_temporary(name))
            .collect(),
    };
    // An analysis of a version before the list: ours, but what it wrote is not known, so
    // nothing is removed.
    let before_the_list = std::fs::read_to_string(dir.join(crate::run_folder::analysis::TABLES))
        .is_ok_and(|t| t.starts_with("# Analysis\n\nInputs: "));
    if others.is_empty() || force || before_the_list {
        return Ok(Earlier::default());
    }
    let mut shown: Vec<&str> = others.iter().map(String::as_str).collect();
    shown.sort_unstable();
    let more = if shown.len() > 3 { format!(" and {} more", shown.len() - 3) } else { String::new() };
    shown.truncate(3);
    Err(Error::NotAnAnalysisFolder {
        path: dir.to_path_buf(),
        found: format!("{}{more}, and no {MANIFEST}", shown.join(", ")),
    })
}

/// Records the analysis just written (`written`, every path in `dir`) and removes the earlier
/// analysis's files it did not write again.
pub fn finish(
    dir: &Path,
    earlier: Earlier,
    inputs: &[PathBuf],
    runs: usize,
    problems: &[String],
    written: &[PathBuf],
) -> Result<()> {
    let files: Vec<String> =
        written.iter().filter_map(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        inputs: inputs.iter().map(|p| p.display().to_string()).collect(),
        runs,
        files: files.clone(),
        problems: problems.to_vec(),
    };
    let text = serde_json::to_string_pretty(&manifest).expect("a manifest serialises") + "\n";
    write_whole(&dir.join(MANIFEST), text.as_bytes(), Overwrite::Replace)?;
    let now: BTreeSet<&str> = files.iter().map(String::as_str).collect();
    for stale in earlier.files.iter().filter(|f| !now.contains(f.as_str())) {
        remove_if_present(&dir.join(stale))?;
    }
    Ok(())
}

fn is_plain_name(name: &str) -> bool {
    let path = Path::new(name);
    path.components().count() == 1 && path.file_name().is_some_and(|n| n == name) && name != MANIFEST
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_plain_file_names_are_taken_from_a_manifest() {
        assert!(is_plain_name("gap.csv"));
        assert!(
            !is_plain_name("../evolve.mcap") && !is_plain_name("/etc/passwd") && !is_plain_name("a/b.csv")
        );
        assert!(!is_plain_name(MANIFEST) && !is_plain_name(".."));
    }
}
