//! The architecture document's promises, checked against the code: the layers of `src/` as
//! `docs/architecture.md` declares them, and no `crate::` path that points up that order. A new
//! top-level module must take its place in the document before this passes. Also the rules the
//! document states for the code as a whole: no catch-all over events, no circle of files in a
//! folder, no public function whose error is a `String`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The line before the layer list in the architecture document.
const MARKER: &str = "<!-- layers, highest first: checked by tests/architecture.rs -->";

/// The declared layers, highest first: each line of the fenced block after [`MARKER`], its
/// module names before any `#` comment.
fn declared_layers(doc: &str) -> Vec<Vec<String>> {
    let after = doc.split_once(MARKER).expect("docs/architecture.md has the layer list's marker").1;
    let block = after.trim_start().strip_prefix("```text\n").expect("a ```text block follows the marker");
    let block = &block[..block.find("```").expect("the layer block ends")];
    block
        .lines()
        .map(|line| line.split('#').next().unwrap().split_whitespace().map(str::to_string).collect())
        .filter(|names: &Vec<String>| !names.is_empty())
        .collect()
}

/// The source with comments, string literals and char literals blanked out, so that only code
/// is searched for paths.
fn code_only(source: &str) -> String {
    let chars: Vec<char> = source.chars().collect();
    let mut out = String::with_capacity(source.len());
    let mut i = 0;
    while i < chars.len() {
        match chars[i] {
            '/' if chars.get(i + 1).copied() == Some('/') => {
                while i < chars.len() && chars[i] != '\n' {
                    i += 1;
                }
            }
            '/' if chars.get(i + 1).copied() == Some('*') => {
                let mut depth = 0;
                loop {
                    if chars[i] == '/' && chars.get(i + 1).copied() == Some('*') {
                        depth += 1;
                        i += 2;
                    } else if chars[i] == '*' && chars.get(i + 1).copied() == Some('/') {
                        depth -= 1;
                        i += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        i += 1;
                    }
                }
                out.push(' ');
            }
            'r' if (chars.get(i + 1).copied() == Some('"') || chars.get(i + 1).copied() == Some('#'))
                && !chars[..i].last().is_some_and(|c| c.is_alphanumeric() || *c == '_') =>
            {
                // A raw string: r"..." or r#"..."#.
                let mut hashes = 0;
                i += 1;
                while chars[i] == '#' {
                    hashes += 1;
                    i += 1;
                }
                if chars[i] != '"' {
                    out.push('r');
                    continue;
                }
                i += 1;
                loop {
                    if chars[i] == '"' && (0..hashes).all(|k| chars.get(i + 1 + k) == Some(&'#')) {
                        i += 1 + hashes;
                        break;
                    }
                    i += 1;
                }
                out.push_str("\"\"");
            }
            '"' => {
                i += 1;
                while chars[i] != '"' {
                    i += if chars[i] == '\\' { 2 } else { 1 };
                }
                i += 1;
                out.push_str("\"\"");
            }
            '\'' => {
                // A char literal ('x', '\n', '\u{..}') or a lifetime ('a): only the former closes.
                let close = if chars.get(i + 1).copied() == Some('\\') {
                    (i + 2..chars.len()).find(|&k| chars[k] == '\'')
                } else if chars.get(i + 2).copied() == Some('\'') {
                    Some(i + 2)
                } else {
                    None
                };
                match close {
                    Some(end) => {
                        i = end + 1;
                        out.push_str("' '");
                    }
                    None => {
                        out.push('\'');
                        i += 1;
                    }
                }
            }
            c => {
                out.push(c);
                i += 1;
            }
        }
    }
    out
}

/// The top-level modules a file's code names through `crate::`, including inside groups
/// (`crate::{a::X, b}`).
fn imported_modules(code: &str) -> Vec<String> {
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut found = Vec::new();
    for (at, _) in code.match_indices("crate::") {
        if at > 0 && code[..at].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
            continue; // `mfea_rl::` or another crate's path
        }
        let after = &code[at + "crate::".len()..];
        if let Some(group) = after.strip_prefix('{') {
            // The top-level items of the group: split at commas outside nested braces.
            let mut depth = 0;
            let mut item_start = true;
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => item_start = true,
                    c if item_start && !c.is_whitespace() => {
                        item_start = false;
                        found.push(ident(&group[k..]));
                    }
                    _ => {}
                }
            }
        } else {
            found.push(ident(after));
        }
    }
    found.retain(|m| m.starts_with(|c: char| c.is_lowercase()));
    found
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The library's top-level module a file of `src/` belongs to; `None` for the crate roots and
/// the binary (`main.rs`, `cli/`), which sit above every layer.
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let relative = file.strip_prefix(src).unwrap();
    let first = relative.components().next().unwrap().as_os_str().to_str().unwrap();
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "lib" | "main" | "cli")).then(|| name.to_string())
}

#[test]
fn no_module_imports_a_module_of_a_higher_layer_than_its_own() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/architecture.md")).unwrap();
    let layers = declared_layers(&doc);
    let mut level: BTreeMap<String, usize> = BTreeMap::new();
    for (height, names) in layers.iter().enumerate() {
        for name in names {
            // Lower in the list is lower in the order: a bigger number.
            assert!(level.insert(name.clone(), height).is_none(), "{name} is declared twice");
        }
    }
    let src = root.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut modules: Vec<String> = files.iter().filter_map(|f| top_module(&src, f)).collect();
    modules.dedup();
    let undeclared: Vec<&String> = modules.iter().filter(|m| !level.contains_key(*m)).collect();
    assert!(undeclared.is_empty(), "modules of src/ missing from the layer list: {undeclared:?}");
    let gone: Vec<&String> = level.keys().filter(|m| !modules.contains(m)).collect();
    assert!(gone.is_empty(), "the layer list names modules src/ does not have: {gone:?}");

    let mut violations = Vec::new();
    for file in &files {
        let Some(module) = top_module(&src, file) else { continue };
        let code = code_only(&std::fs::read_to_string(file).unwrap());
        for imported in imported_modules(&code) {
            if imported == module {
                continue;
            }
            let Some(&to) = level.get(&imported) else { continue };
            if to <= level[&module] {
                let relative = file.strip_prefix(root).unwrap().display();
                violations.push(format!("{relative}: {module} uses crate::{imported}"));
            }
        }
    }
    violations.sort();
    violations.dedup();
    assert!(
        violations.is_empty(),
        "imports that point up (or across) the layers of docs/architecture.md:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_import_scanner_sees_groups_and_ignores_comments_and_strings() {
    let code = code_only(
        "use crate::{env::Env, policy::{Mlp, Kernel}, Result};\n\
         // use crate::analyse;\n\
         let s = \"crate::replay\"; let c = '\"'; let r = r#\"crate::log\"#;\n\
         fn f<'a>(x: &'a str) -> crate::eval::Evaluation { crate::rng::rng_for(1) }\n\
         /* crate::bench */ mfea_rl::evolve::run();",
    );
    assert_eq!(imported_modules(&code), ["env", "policy", "eval", "rng"]);
}

#[test]
fn the_pure_layers_touch_no_file_process_or_socket() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    // The layers docs/architecture.md calls pure: their results depend on their inputs alone.
    let pure = ["detmath", "rng", "vecmath", "env", "vector", "policy", "eval", "engine", "learn", "mfea"];
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut found = Vec::new();
    for file in files.iter().filter(|f| top_module(&src, f).is_some_and(|m| pure.contains(&m.as_str()))) {
        let code = code_only(&std::fs::read_to_string(file).unwrap());
        for io in ["std::fs", "std::process", "std::net", "File::", "OpenOptions"] {
            if code.contains(io) {
                found.push(format!("{}: {io}", file.strip_prefix(root).unwrap().display()));
            }
        }
    }
    assert!(found.is_empty(), "I/O in a pure layer:\n{}", found.join("\n"));
}

/// The `_ =>` arms of `code` whose match is over events: an arm beside it, at its indentation
/// and before the match ends, starts with `Event::` or `LogEvent::`.
fn catch_alls_over_events(code: &str) -> Vec<usize> {
    let lines: Vec<&str> = code.lines().collect();
    let indent = |line: &str| line.len() - line.trim_start().len();
    let mut found = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if !line.trim_start().starts_with("_ =>") {
            continue;
        }
        let depth = indent(line);
        let siblings = lines[..i].iter().rev().take_while(|l| l.trim().is_empty() || indent(l) >= depth);
        if siblings.filter(|l| indent(l) == depth).any(|l| {
            let arm = l.trim_start();
            arm.starts_with("Event::") || arm.starts_with("LogEvent::")
        }) {
            found.push(i + 1);
        }
    }
    found
}

/// Every place that must handle each kind of event is generated from the one list in
/// `engine/observer.rs`; an observer that reacts to some kinds names them (`if let`), so no
/// hand-written match over events hides a kind behind `_ =>`.
#[test]
fn no_match_over_events_hides_a_kind_behind_a_catch_all_arm() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    rust_files(&root.join("tests"), &mut files);
    rust_files(&root.join("examples"), &mut files);
    let found: Vec<String> = files
        .iter()
        .flat_map(|file| {
            let code = code_only(&std::fs::read_to_string(file).unwrap());
            let shown = file.strip_prefix(root).unwrap().display().to_string();
            catch_alls_over_events(&code).into_iter().map(move |line| format!("{shown}:{line}"))
        })
        .collect();
    assert!(found.is_empty(), "a `_ =>` arm over events:\n{}", found.join("\n"));
    let sample = "match event {\n    Event::Genome(g) => {}\n    Event::Mating(m) => {\n        x\n    }\n    _ => {}\n}\nmatch kind {\n    Kind::A => {}\n    _ => {}\n}\n";
    assert_eq!(catch_alls_over_events(sample), [6]);
}

/// The sibling files of `dir` (its `.rs` files but `mod.rs`, by stem) each file refers to, as
/// `super::name` or `crate::<folder>::name`.
fn sibling_references(src: &Path, dir: &Path) -> BTreeMap<String, Vec<String>> {
    let stems: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "rs") && !p.ends_with("mod.rs"))
        .map(|p| p.file_stem().unwrap().to_str().unwrap().to_string())
        .collect();
    let folder = dir.strip_prefix(src).unwrap().to_str().unwrap().replace('/', "::");
    let mut graph = BTreeMap::new();
    for stem in &stems {
        let code = code_only(&std::fs::read_to_string(dir.join(format!("{stem}.rs"))).unwrap());
        let refers = |other: &String| {
            let by = |prefix: String| {
                code.match_indices(&prefix).any(|(at, _)| {
                    !code[..at].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ':')
                        && !code[at + prefix.len()..].starts_with(|c: char| c.is_alphanumeric() || c == '_')
                })
            };
            by(format!("super::{other}")) || by(format!("crate::{folder}::{other}"))
        };
        let uses = stems.iter().filter(|other| *other != stem && refers(other)).cloned().collect();
        graph.insert(stem.clone(), uses);
    }
    graph
}

/// A cycle in `graph`, if it has one, as the files around it.
fn a_cycle(graph: &BTreeMap<String, Vec<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, Vec<String>>,
        path: &mut Vec<String>,
        done: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|n| n == node) {
            return Some(path[at..].to_vec());
        }
        if done.iter().any(|n| n == node) {
            return None;
        }
        path.push(node.to_string());
        for next in &graph[node] {
            if let Some(cycle) = visit(next, graph, path, done) {
                return Some(cycle);
            }
        }
        path.pop();
        done.push(node.to_string());
        None
    }
    let mut done = Vec::new();
    graph.keys().find_map(|node| visit(node, graph, &mut Vec::new(), &mut done))
}

/// Inside a folder, the files form layers too: no two of them use each other, directly or
/// round a longer circle (a circle is one file in two pieces, or a missing file below both).
#[test]
fn no_files_of_one_folder_use_each_other_in_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut dirs = vec![src.clone()];
    let mut found = Vec::new();
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            }
        }
        if dir != src
            && let Some(cycle) = a_cycle(&sibling_references(&src, &dir))
        {
            found.push(format!("{}: {}", dir.strip_prefix(&src).unwrap().display(), cycle.join(" -> ")));
        }
    }
    assert!(found.is_empty(), "files that use each other:\n{}", found.join("\n"));
    let graph: BTreeMap<String, Vec<String>> =
        [("a", vec!["b"]), ("b", vec!["c"]), ("c", vec!["a"]), ("d", vec![])]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.into_iter().map(str::to_string).collect()))
            .collect();
    assert_eq!(a_cycle(&graph), Some(vec!["a".to_string(), "b".to_string(), "c".to_string()]));
}

/// `a/{b,c}.rs` as `a/b.rs` and `a/c.rs`.
fn expand_braces(path: &str) -> Vec<String> {
    match (path.find('{'), path.find('}')) {
        (Some(open), Some(close)) if open < close => path[open + 1..close]
            .split(',')
            .flat_map(|part| expand_braces(&format!("{}{part}{}", &path[..open], &path[close + 1..])))
            .collect(),
        _ => vec![path.to_string()],
    }
}

/// The architecture document says where things are; every file and folder it names in code
/// spans (from the repository's root, or below `src/` as the layers write them) exists.
#[test]
fn every_path_the_architecture_document_names_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/architecture.md")).unwrap();
    let tops = ["src/", "tests/", "schemas/", "python/", "examples/", "analysis/", "docs/"];
    let extensions = [".rs", ".py", ".md", ".proto", ".toml"];
    let mut missing = Vec::new();
    let mut checked = 0;
    for (i, span) in doc.split('`').enumerate() {
        let named = span.trim_start_matches("../");
        let is_path = i % 2 == 1
            && named.contains('/')
            && !named.contains(' ')
            && (tops.iter().any(|t| named.starts_with(t)) || extensions.iter().any(|e| named.ends_with(e)));
        if !is_path {
            continue;
        }
        for path in expand_braces(named) {
            checked += 1;
            if !root.join(&path).exists() && !root.join("src").join(&path).exists() {
                missing.push(path);
            }
        }
    }
    assert!(checked > 50, "only {checked} paths found: is the document's format what this test reads?");
    assert!(missing.is_empty(), "docs/architecture.md names what does not exist: {missing:?}");
    assert_eq!(expand_braces("a/{b,c}.rs"), ["a/b.rs", "a/c.rs"]);
}

/// The lines of `code` where a `pub fn` (not `pub(crate)` or narrower) returns an error that
/// is a `String`.
fn public_string_errors(code: &str) -> Vec<usize> {
    let mut found = Vec::new();
    for (at, _) in code.match_indices("pub fn ") {
        if code[..at].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &code[at..];
        let end = rest.find(['{', ';']).unwrap_or(rest.len());
        let signature: String = rest[..end].split_whitespace().collect::<Vec<_>>().join(" ");
        if signature.split_once("->").is_some_and(|(_, returned)| returned.trim_end().ends_with(", String>"))
        {
            found.push(code[..at].matches('\n').count() + 1);
        }
    }
    found
}

#[test]
fn no_public_function_of_the_library_gives_its_error_as_a_string() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let found: Vec<String> = files
        .iter()
        // The binary is the `anyhow` edge, not the library.
        .filter(|file| !file.starts_with(src.join("cli")) && !file.ends_with("main.rs"))
        .flat_map(|file| {
            let code = code_only(&std::fs::read_to_string(file).unwrap());
            let shown = file.strip_prefix(root).unwrap().display().to_string();
            public_string_errors(&code).into_iter().map(move |line| format!("{shown}:{line}"))
        })
        .collect();
    assert!(
        found.is_empty(),
        "a public function whose error is a String (give it a type, or narrow it):\n{}",
        found.join("\n")
    );
    let sample = "pub fn a() -> Result<u8, String> {}\npub(crate) fn b() -> Result<(), String> {}\npub fn c(\n    x: u8,\n) -> std::result::Result<Vec<u8>, String>;\npub fn d() -> Result<String> {}\n";
    assert_eq!(public_string_errors(sample), [1, 3]);
}
