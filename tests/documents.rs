//! The documents run. Every `sh`, `python` and `sql` block of the README, the user guide, the
//! analysis reports and the schemas is executed in order, as a reader would type it, in a
//! scratch folder laid out like the checkout (the README's quickstart first, so the examples
//! find `out/quickstart/`): `cargo run --release --` and `mfea-rl` are the binary under test,
//! `python3` the test venv's, SQL runs in Python's duckdb. A block after
//! `<!-- doc-test: parse only (why) -->` takes minutes or needs a cluster: it is only parsed.
//! A `text` block after `<!-- doc-test: prints -->` holds lines the block before must print.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common;

/// The documents, in the order they are run.
fn documents() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut docs = vec![root.join("README.md"), root.join("docs/guide.md")];
    for folder in ["analysis", "schemas", "docs"] {
        let mut more: Vec<PathBuf> = std::fs::read_dir(root.join(folder))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "md") && !docs.contains(p))
            .collect();
        more.sort();
        docs.extend(more);
    }
    docs
}

#[derive(Debug)]
struct Block {
    /// `doc:line` of its opening fence.
    place: String,
    lang: String,
    text: String,
    parse_only: bool,
    prints: Option<String>,
}

/// The runnable blocks of a Markdown document.
fn blocks(path: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let name = path.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap_or(path).display().to_string();
    let mut blocks: Vec<Block> = Vec::new();
    let mut i = 0;
    let marker_before =
        |i: usize| lines[..i].iter().rev().find(|l| !l.trim().is_empty()).copied().unwrap_or("");
    while i < lines.len() {
        let Some(lang) = lines[i].strip_prefix("```") else {
            i += 1;
            continue;
        };
        let close = (i + 1..lines.len()).find(|&j| lines[j].starts_with("```")).expect("a closed fence");
        let body = lines[i + 1..close].join("\n") + "\n";
        let marker = marker_before(i);
        if lang == "text" && marker == "<!-- doc-test: prints -->" {
            let last = blocks.last_mut().unwrap_or_else(|| panic!("{name}:{}: prints after no block", i + 1));
            last.prints = Some(body);
        } else if ["sh", "python", "sql"].contains(&lang) {
            blocks.push(Block {
                place: format!("{name}:{}", i + 1),
                lang: lang.to_string(),
                text: body,
                parse_only: marker.starts_with("<!-- doc-test: parse only"),
                prints: None,
            });
        }
        i = close + 1;
    }
    blocks
}

/// A scratch folder laid out like the checkout, with `mfea-rl` first on the PATH.
struct Scratch {
    dir: tempfile::TempDir,
    path_var: std::ffi::OsString,
}

impl Scratch {
    fn new() -> Self {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = tempfile::tempdir().unwrap();
        for shared in ["pipelines", "analysis", "schemas", "docs"] {
            std::os::unix::fs::symlink(root.join(shared), dir.path().join(shared)).unwrap();
        }
        let bin = dir.path().join(".bin");
        std::fs::create_dir(&bin).unwrap();
        std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_mfea-rl"), bin.join("mfea-rl")).unwrap();
        // The venv's own folder: a link to its python would not find the venv.
        let python = common::outside_python();
        let mut paths = vec![bin, python.parent().unwrap().to_path_buf()];
        paths.extend(std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()));
        Self { dir, path_var: std::env::join_paths(paths).unwrap() }
    }

    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command
            .current_dir(self.dir.path())
            .env("PATH", &self.path_var)
            .env("MFEA_RL_PYTHON", common::outside_python());
        command
    }

    /// Runs (or parses) a block: its output, or why it failed.
    fn run(&self, block: &Block, n: usize) -> Result<String, String> {
        let text = block.text.replace("cargo run --release -- ", "mfea-rl ");
        let file = self.dir.path().join(format!(".block-{n}.{}", block.lang));
        std::fs::write(&file, &text).unwrap();
        let file = file.to_str().unwrap();
        let mut command = match (block.lang.as_str(), block.parse_only) {
            ("sh", true) => {
                let mut c = self.command("bash");
                c.args(["-n", file]);
                c
            }
            ("sh", false) => {
                let mut c = self.command("bash");
                c.args(["-e", "-o", "pipefail", file]);
                c
            }
            ("python", true) => {
                let mut c = self.command("python3");
                c.args(["-c", "import ast, sys; ast.parse(open(sys.argv[1]).read())", file]);
                c
            }
            ("python", false) => {
                let mut c = self.command("python3");
                c.arg(file);
                c
            }
            ("sql", _) => {
                let mut c = self.command("python3");
                let how = if block.parse_only {
                    "duckdb.sql('EXPLAIN ' + sql)"
                } else {
                    "print(duckdb.sql(sql).fetchall())"
                };
                c.args(["-c", &format!("import duckdb, sys; sql = open(sys.argv[1]).read(); {how}"), file]);
                c
            }
            (other, _) => unreachable!("a block of {other}"),
        };
        let output = command.output().unwrap();
        let said =
            format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
        if !output.status.success() {
            return Err(format!("exit {:?}\n{text}\n--- said:\n{said}", output.status.code()));
        }
        if let Some(expected) = &block.prints {
            let stdout = String::from_utf8_lossy(&output.stdout);
            let printed: Vec<&str> = stdout.lines().map(str::trim_end).collect();
            for line in expected.lines().filter(|l| !l.trim().is_empty()) {
                if !printed.contains(&line.trim_end()) {
                    return Err(format!(
                        "the document says it prints {line:?}\n{text}\n--- printed:\n{stdout}"
                    ));
                }
            }
        }
        Ok(said)
    }
}

#[test]
fn every_command_query_and_snippet_in_the_documents_runs_as_written() {
    let scratch = Scratch::new();
    let mut failures = Vec::new();
    let (mut ran, mut parsed) = (0, 0);
    for doc in documents() {
        for block in blocks(&doc) {
            match scratch.run(&block, ran + parsed) {
                Ok(_) if block.parse_only => parsed += 1,
                Ok(_) => ran += 1,
                Err(why) => {
                    failures.push(format!("{} ({}): {why}", block.place, block.lang));
                    ran += 1;
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} of {ran} blocks failed:\n\n{}", failures.len(), failures.join("\n\n"));
    assert!(ran >= 14 && parsed >= 10, "ran {ran}, parsed {parsed}: the blocks were not all found");
    // Nothing a document runs writes outside out/ (and the folders it was given).
    let mut left: Vec<String> = std::fs::read_dir(scratch.dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| {
            !n.starts_with('.') && !["out", "pipelines", "analysis", "schemas", "docs"].contains(&n.as_str())
        })
        .collect();
    left.sort();
    assert!(left.is_empty(), "files outside out/: {left:?}");
}

#[test]
fn the_blocks_are_found_with_their_markers() {
    let dir = tempfile::tempdir().unwrap();
    let doc = dir.path().join("doc.md");
    std::fs::write(
        &doc,
        "```sh\necho hi\n```\n\n<!-- doc-test: prints -->\n```text\nhi\n```\n\n<!-- doc-test: parse only (slow) -->\n```sh\nsleep 600\n```\n\n```toml\na = 1\n```\n",
    )
    .unwrap();
    let relative = |b: &Block| (b.lang.clone(), b.parse_only, b.prints.clone());
    let found: Vec<_> = blocks(&doc).iter().map(relative).collect();
    assert_eq!(found, [("sh".into(), false, Some("hi\n".into())), ("sh".into(), true, None)]);
}

#[test]
fn no_table_in_the_documents_is_cut_in_two_by_a_blank_line() {
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for i in 2..lines.len() {
            let (before, blank, row) = (lines[i - 2], lines[i - 1], lines[i]);
            let header =
                lines.get(i + 1).is_some_and(|next| next.starts_with("|-") || next.starts_with("| -"));
            if before.starts_with('|') && blank.trim().is_empty() && row.starts_with('|') && !header {
                panic!(
                    "{}:{}: a table continues after a blank line, so it renders as text",
                    doc.display(),
                    i + 1
                );
            }
        }
    }
}

#[test]
fn the_readmes_first_screen_says_how_to_get_the_mfea_rl_command_and_what_the_tests_need() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let first = &readme[..readme.find("\n## What a run produces").expect("the README's sections")];
    for needed in
        ["cargo install --locked --path .", "~/.cargo/bin", "python3", "minutes", "analysis/requirements.txt"]
    {
        assert!(first.contains(needed), "the README's first screen does not say `{needed}`");
    }
    // The guide writes `mfea-rl`; it says where that comes from before its first command.
    let guide = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/guide.md")).unwrap();
    let install = guide.find("cargo install --locked --path .").expect("the guide says how to install");
    assert!(guide.find("\nmfea-rl ").is_none_or(|first_command| install < first_command));
}

#[test]
fn ci_runs_the_readmes_test_command() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let ci = std::fs::read_to_string(root.join(".ci/run")).unwrap();
    let command = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| l.starts_with("cargo test") && !l.contains("--no-run"))
            .map(str::to_string)
            .collect()
    };
    let (readme, ci) = (command(&readme), command(&ci));
    assert_eq!(readme.len(), 1, "{readme:?}");
    assert_eq!(ci, readme, "the README's test command is the one .ci/run runs");
}

#[test]
fn the_guides_usage_lines_list_exactly_the_flags_of_each_commands_help() {
    let guide = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/guide.md")).unwrap();
    // Usage lines: `text` blocks whose lines start with `mfea-rl COMMAND` (continuations indented).
    let mut usage: std::collections::BTreeMap<String, String> = std::collections::BTreeMap::new();
    let mut in_text = false;
    let mut current: Option<String> = None;
    for line in guide.lines() {
        match (line.starts_with("```"), in_text) {
            (true, _) => {
                in_text = line == "```text";
                current = None;
                continue;
            }
            (false, false) => continue,
            _ => {}
        }
        if let Some(rest) = line.strip_prefix("mfea-rl ") {
            let command = rest.split_whitespace().next().unwrap().to_string();
            usage.entry(command.clone()).or_default().push_str(rest);
            current = Some(command);
        } else if let (Some(command), true) = (&current, line.starts_with(' ')) {
            usage.get_mut(command).unwrap().push_str(line);
        }
    }
    assert!(usage.len() >= 6, "{usage:?}");
    let flags = |text: &str| -> std::collections::BTreeSet<String> {
        text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
            .filter(|w| w.starts_with("--") && w.len() > 2)
            .map(str::to_string)
            .collect()
    };
    for (command, line) in &usage {
        let help = Command::new(env!("CARGO_BIN_EXE_mfea-rl")).args([command, "--help"]).output().unwrap();
        let help = String::from_utf8_lossy(&help.stdout).into_owned();
        let options: std::collections::BTreeSet<String> = help
            .lines()
            .map(str::trim_start)
            .filter_map(|l| {
                l.split_once(", ")
                    .filter(|(short, _)| short.len() == 2)
                    .map_or(Some(l), |(_, long)| Some(long))
            })
            .filter(|l| l.starts_with("--"))
            .filter_map(|l| l.split_whitespace().next().map(str::to_string))
            .filter(|f| f != "--help" && f != "--version")
            .collect();
        assert_eq!(flags(line), options, "the guide's usage of `{command}` against its --help");
    }
}
