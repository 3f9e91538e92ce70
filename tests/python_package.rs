//! The Python package's build (`pyproject.toml`, the `python/` member) as the crate's own tests
//! can check it without Python: its tests proper are `tests/python/test_package.py`.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// Every crate of a package's dependency graph with the feature sets its builds turn on (a
/// crate built for build scripts and for the target may have two).
fn features_of(package: &str) -> BTreeMap<String, BTreeSet<String>> {
    let ran = Command::new(env!("CARGO"))
        .args(["tree", "--locked", "-p", package, "-e", "normal,build", "--prefix", "none", "-f", "{p}|{f}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(ran.status.success(), "{}", String::from_utf8_lossy(&ran.stderr));
    let mut crates: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let text = String::from_utf8(ran.stdout).unwrap();
    for (crate_, features) in text.lines().filter_map(|line| line.trim_end_matches(" (*)").split_once('|')) {
        crates.entry(crate_.to_string()).or_default().insert(features.to_string());
    }
    crates
}

/// Otherwise `pip install .` after the release build compiles arrow, parquet and this crate
/// again (about two minutes on two cores), and `.ci/run` gets that much slower.
#[test]
fn the_python_package_builds_every_crate_it_shares_with_the_crate_as_the_crate_does() {
    let ours = features_of("mfea-rl");
    let package = features_of("mfea-rl-python");
    let differing: Vec<String> = package
        .iter()
        .filter_map(|(crate_, features)| match ours.get(crate_) {
            Some(own) if own != features => {
                Some(format!("{crate_}: the package's {features:?}, ours {own:?}"))
            }
            _ => None,
        })
        .collect();
    assert!(
        differing.is_empty(),
        "turn these features on in Cargo.toml's list for the Python package:\n{}",
        differing.join("\n")
    );
    assert!(package.keys().any(|c| c.starts_with("pyo3 ")), "{package:?}");
    assert!(package.keys().any(|c| c.starts_with("mfea-rl ")), "{package:?}");
}
