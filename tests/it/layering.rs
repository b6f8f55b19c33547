//! The module layering, read off the `use` lines and paths of `src/`: no cycle between
//! the crate's top-level modules, none between the files of one module, and the solver
//! file a leaf. Also: no function over 80 lines in `src/`, `tests/`, `examples/` or
//! `python/src/`, and no unsafe code outside the GEMM kernel.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The identifier at the start of `s` (after spaces).
fn ident(s: &str) -> &str {
    let s = s.trim_start();
    let end = s
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The comma-separated items of the brace group at the start of `s` (depth 1).
fn brace_items(s: &str) -> Vec<&str> {
    let Some(inner) = s.strip_prefix('{') else {
        return vec![s];
    };
    let mut items = Vec::new();
    let (mut depth, mut start) = (1, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    items.push(&inner[start..i]);
                    break;
                }
            }
            ',' if depth == 1 => {
                items.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items
}

/// For every `prefix::` in `code`, the first two segments of the paths that follow:
/// `a::b` → ["a", "b"]; brace groups at either place expand (`{a::x, b}` → ["a", "x"],
/// ["b"]; `a::{x, y}` → ["a", "x"], ["a", "y"]).
fn paths_after(code: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let pat = format!("{prefix}::");
    let mut rest = code;
    while let Some(k) = rest.find(&pat) {
        let before = rest[..k].chars().last();
        rest = &rest[k + pat.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        for it in brace_items(rest) {
            let it = it.trim_start();
            let a = ident(it);
            if a.is_empty() {
                continue;
            }
            let tail = it[a.len()..].trim_start();
            let Some(t) = tail.strip_prefix("::") else {
                out.push(vec![a.to_string()]);
                continue;
            };
            let seconds: Vec<&str> = brace_items(t.trim_start())
                .into_iter()
                .map(ident)
                .filter(|b| !b.is_empty())
                .collect();
            if seconds.is_empty() {
                out.push(vec![a.to_string()]);
            }
            for b in seconds {
                out.push(vec![a.to_string(), b.to_string()]);
            }
        }
    }
    out
}

fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|x| x == m).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// (top-level module, file stem) of a source file; `mod.rs` and a top-level file are the
/// module itself ("").
fn place(src: &Path, f: &Path) -> (String, String) {
    let rel: Vec<String> = f
        .strip_prefix(src)
        .unwrap()
        .with_extension("")
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    match rel.as_slice() {
        [one] => (one.clone(), String::new()),
        [m, file, ..] if file == "mod" => (m.clone(), String::new()),
        [m, file, ..] => (m.clone(), file.clone()),
        [] => unreachable!(),
    }
}

/// Code with line comments dropped (doc comments mention paths that are not uses).
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

struct Graphs {
    top: BTreeMap<String, BTreeSet<String>>,
    files: BTreeMap<String, BTreeMap<String, BTreeSet<String>>>,
}

fn graphs() -> Graphs {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let tops: BTreeSet<String> = files.iter().map(|f| place(&src, f).0).collect();
    let mut stems: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let (m, s) = place(&src, f);
        if !s.is_empty() {
            stems.entry(m).or_default().insert(s);
        }
    }
    let mut g = Graphs {
        top: BTreeMap::new(),
        files: BTreeMap::new(),
    };
    for f in &files {
        let (m, stem) = place(&src, f);
        if m == "bin" || m == "lib" {
            continue;
        }
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        let siblings = stems.get(&m).cloned().unwrap_or_default();
        let mut add_file_edge = |to: &str| {
            if !stem.is_empty() && siblings.contains(to) && to != stem {
                g.files
                    .entry(m.clone())
                    .or_default()
                    .entry(stem.clone())
                    .or_default()
                    .insert(to.to_string());
            }
        };
        for p in paths_after(&code, "crate") {
            let top = &p[0];
            if tops.contains(top) && top != &m && top != "lib" {
                g.top.entry(m.clone()).or_default().insert(top.clone());
            }
            if top == &m {
                if let Some(s) = p.get(1) {
                    add_file_edge(s);
                }
            }
        }
        if !stem.is_empty() {
            for p in paths_after(&code, "super") {
                add_file_edge(&p[0]);
            }
        }
    }
    g
}

#[test]
fn no_cycle_between_modules_or_between_the_files_of_one() {
    let g = graphs();
    assert!(
        g.top.contains_key("rl") && g.top["rl"].contains("sim"),
        "the scan must see rl's use of sim: {:?}",
        g.top
    );
    if let Some(c) = find_cycle(&g.top) {
        panic!("cycle between top-level modules: {}", c.join(" -> "));
    }
    for (m, edges) in &g.files {
        if let Some(c) = find_cycle(edges) {
            panic!("cycle between the files of {m}: {}", c.join(" -> "));
        }
    }
    // The scan sees edges between sibling files (plan calls the solver).
    assert!(
        g.files["optimize"]["plan"].contains("milp"),
        "{:?}",
        g.files
    );
    // The solver is a leaf of optimize: it solves a plain column model.
    let milp = g
        .files
        .get("optimize")
        .and_then(|e| e.get("milp"))
        .cloned()
        .unwrap_or_default();
    assert!(milp.is_empty(), "optimize/milp.rs uses {milp:?}");
    // The documented layering: optimize and sim never use each other; sim does not use rl.
    for (a, b) in [("optimize", "sim"), ("sim", "optimize"), ("sim", "rl")] {
        assert!(!g.top.get(a).is_some_and(|s| s.contains(b)), "{a} uses {b}");
    }
}

#[test]
fn the_scanner_finds_a_cycle_it_is_shown() {
    let code = "use super::{plan::PlanProblem, milp};\nuse crate::db::{Map, graph::TerrainGraph};";
    assert_eq!(
        paths_after(code, "super"),
        [
            vec!["plan".to_string(), "PlanProblem".to_string()],
            vec!["milp".to_string()]
        ]
    );
    assert_eq!(
        paths_after(code, "crate"),
        [
            vec!["db".to_string(), "Map".to_string()],
            vec!["db".to_string(), "graph".to_string()]
        ]
    );
    let mut e: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    e.entry("plan".into()).or_default().insert("milp".into());
    assert!(find_cycle(&e).is_none());
    e.entry("milp".into()).or_default().insert("plan".into());
    assert_eq!(find_cycle(&e).unwrap(), ["milp", "plan", "milp"]);
}

/// Lengths of the functions in `text` (from the `fn` line to the closing brace at its
/// indentation), by name.
fn function_lengths(text: &str) -> Vec<(String, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i];
        let t = l.trim_start();
        let indent = l.len() - t.len();
        let t = t
            .strip_prefix("pub(crate) ")
            .or_else(|| t.strip_prefix("pub "))
            .unwrap_or(t);
        if let Some(rest) = t.strip_prefix("fn ") {
            let name = ident(rest).to_string();
            let close = format!("{}}}", " ".repeat(indent));
            let mut j = i + 1;
            while j < lines.len()
                && !(lines[j].starts_with(&close)
                    && lines[j].len() - lines[j].trim_start().len() == indent)
            {
                j += 1;
            }
            out.push((name, j - i + 1));
            i = j;
        }
        i += 1;
    }
    out
}

/// The directories whose Rust functions are held to 80 lines, each with a floor on the
/// functions its scan must find (so a moved or emptied directory cannot pass unseen).
const LENGTH_CHECKED: [(&str, usize); 4] = [
    ("src", 500),
    ("tests", 150),
    ("examples", 5),
    ("python/src", 20),
];

#[test]
fn no_function_in_src_tests_or_examples_is_over_80_lines() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut long = Vec::new();
    for (dir, floor) in LENGTH_CHECKED {
        let mut files = Vec::new();
        rust_files(&root.join(dir), &mut files);
        let mut seen = 0;
        for f in files {
            for (name, n) in function_lengths(&std::fs::read_to_string(&f).unwrap()) {
                seen += 1;
                if n > 80 {
                    let rel = f.strip_prefix(root).unwrap().display().to_string();
                    long.push(format!("{rel}: {name}: {n} lines"));
                }
            }
        }
        assert!(
            seen > floor,
            "the scan found only {seen} functions in {dir}/"
        );
    }
    assert!(long.is_empty(), "{}", long.join("\n"));
    let sample =
        "fn a() {\n    x();\n}\n\npub(crate) fn b(\n    y: u8,\n) {\n    if y {\n    }\n}\n";
    assert_eq!(
        function_lengths(sample),
        [("a".to_string(), 3), ("b".to_string(), 6)]
    );
}

#[test]
fn unsafe_code_is_forbidden_everywhere_but_the_gemm_kernel() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let exempt = ["lib.rs", "rl/mod.rs", "rl/kernel.rs"];
    let mut checked = 0;
    for f in &files {
        let rel = f
            .strip_prefix(&src)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let text = std::fs::read_to_string(f).unwrap();
        let code = code_of(&text);
        if rel == "rl/kernel.rs" {
            // gemm's call and the AVX2 build of the one-row layer.
            assert_eq!(code.matches("unsafe {").count(), 2, "two unsafe blocks");
            assert_eq!(
                text.matches("// SAFETY:").count(),
                2,
                "each block states its safety argument"
            );
            continue;
        }
        assert!(!code.contains("unsafe {"), "{rel} has an unsafe block");
        if !exempt.contains(&rel.as_str()) {
            assert!(
                text.contains("#![forbid(unsafe_code)]"),
                "{rel} does not forbid unsafe code"
            );
            checked += 1;
        }
    }
    assert!(checked > 40, "only {checked} files checked");
    // lib.rs denies it for the whole crate (the kernel alone allows it).
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    assert!(lib.contains("#![deny(unsafe_code)]"));
}

#[test]
fn no_cli_module_uses_another_ones_code() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/cli");
    let mut files = Vec::new();
    rust_files(&dir, &mut files);
    let mut seen = 0;
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        if name == "mod.rs" || name == "common.rs" {
            continue;
        }
        seen += 1;
        let code = code_of(&std::fs::read_to_string(&f).unwrap());
        for p in paths_after(&code, "super") {
            assert!(
                ["common", "Outcome", "*"].contains(&p[0].as_str()) || p[0].is_empty(),
                "{name} uses super::{} (shared helpers belong in cli/common.rs, logic in the library)",
                p.join("::")
            );
        }
    }
    assert!(seen >= 10, "only {seen} cli files");
}
