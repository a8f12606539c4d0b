//! No import cycle between modules: in each crate of the workspace, the top-level
//! modules (`src/<module>.rs` or `src/<module>/`) and, inside each folder module, its
//! submodules form a graph with an edge for every `crate::…` (or `super::…`) path
//! outside comments and `#[cfg(test)]` code; the test fails naming any cycle. (Cargo
//! itself keeps the crates acyclic: the engine cannot name the app.)

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Cycles known today and not a change's to break: (crate, modules of the cycle). None
/// now; an entry makes this test fail once its cycle is gone, so the list stays true.
const KNOWN_CYCLES: [(&str, &[&str]); 0] = [];

const CRATES: [&str; 3] = [".", "crates/motion-engine", "crates/motion-app"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The source less comments and everything from the first `#[cfg(test)]` on (test
/// modules sit at the end of a file here), and nothing for a `tests.rs` file.
fn code(path: &Path) -> String {
    if path.file_name().is_some_and(|n| n == "tests.rs") {
        return String::new();
    }
    let text = std::fs::read_to_string(path).unwrap();
    let text = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => &text[..],
    };
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The names a path `prefix::…` reaches: `prefix::a::…` gives `a`, `prefix::{a, b::c}`
/// gives `a` and `b`.
fn targets(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices(prefix) {
        let before = code[..i].chars().last();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let rest = &code[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            for part in group.split(',') {
                let name = ident(part.trim());
                if !name.is_empty() && name != "self" {
                    out.insert(name);
                }
            }
        } else {
            let name = ident(rest);
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

type Graph = BTreeMap<String, BTreeSet<String>>;

/// The strongly connected components of more than one node (Tarjan).
fn cycles(graph: &Graph) -> Vec<Vec<String>> {
    struct State<'a> {
        graph: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a str) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        for w in s.graph.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !s.graph.contains_key(w) {
                continue;
            }
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.stack.contains(&w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                component.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.out.push(component);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

/// The graphs of one crate: ("<crate>", top-level modules) and ("<crate>/<folder>",
/// that folder's submodules).
fn graphs(krate: &Path) -> BTreeMap<String, Graph> {
    let src = krate.join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut out: BTreeMap<String, Graph> = BTreeMap::new();
    let name = krate.display().to_string();
    for file in &files {
        let rel: Vec<String> = file
            .strip_prefix(&src)
            .unwrap()
            .iter()
            .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
            .collect();
        if rel.len() == 1 && matches!(rel[0].as_str(), "lib" | "main") {
            continue;
        }
        let code = code(file);
        let top = rel[0].clone();
        let top_graph = out.entry(name.clone()).or_default();
        let edges = top_graph.entry(top.clone()).or_default();
        edges.extend(targets(&code, "crate::").into_iter().filter(|t| *t != top));
        // Inside a folder module: its submodules, reached as crate::top::x or super::x.
        if rel.len() >= 2 && rel[1] != "mod" {
            let sub = rel[1].clone();
            let mut reached = targets(&code, &format!("crate::{top}::"));
            if rel.len() == 2 {
                reached.extend(targets(&code, "super::"));
            }
            let folder = out.entry(format!("{name}/{top}")).or_default();
            folder
                .entry(sub.clone())
                .or_default()
                .extend(reached.into_iter().filter(|t| *t != sub));
        }
    }
    // Only edges between modules of the same graph count.
    for graph in out.values_mut() {
        let nodes: BTreeSet<String> = graph.keys().cloned().collect();
        for edges in graph.values_mut() {
            edges.retain(|e| nodes.contains(e));
        }
    }
    out
}

#[test]
fn no_module_imports_in_a_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut found = Vec::new();
    for krate in CRATES {
        let krate_path = root.join(krate);
        for (name, graph) in graphs(&krate_path) {
            let label = name
                .strip_prefix(&format!("{}/", root.display()))
                .unwrap_or(&name)
                .to_string();
            let label = label.trim_start_matches("./").to_string();
            for cycle in cycles(&graph) {
                found.push((label.clone(), cycle));
            }
        }
    }
    let known = |(krate, cycle): &(String, Vec<String>)| {
        KNOWN_CYCLES
            .iter()
            .any(|(k, c)| krate == k && cycle.iter().map(String::as_str).eq(c.iter().copied()))
    };
    let new: Vec<_> = found.iter().filter(|c| !known(c)).collect();
    assert!(
        new.is_empty(),
        "modules that import each other (in a cycle): {new:?}; move the shared part down"
    );
    for (krate, cycle) in KNOWN_CYCLES {
        assert!(
            found
                .iter()
                .any(|(k, c)| k == krate && c.iter().map(String::as_str).eq(cycle.iter().copied())),
            "the cycle {cycle:?} in {krate} is gone: remove it from KNOWN_CYCLES"
        );
    }
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let mut g = Graph::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    g.entry("c".into()).or_default().insert("a".into());
    g.entry("d".into()).or_default().insert("a".into());
    assert_eq!(cycles(&g), vec![vec!["a", "b", "c"]]);
    assert_eq!(
        targets(
            "use crate::{app::App, ui};\nlet x = crate::render::f();",
            "crate::"
        ),
        ["app", "render", "ui"]
            .into_iter()
            .map(String::from)
            .collect()
    );
}
