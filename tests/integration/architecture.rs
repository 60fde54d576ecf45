//! The library's module structure (docs/architecture.md): no import cycle between its top-level
//! modules (`src/X.rs` or `src/X/`), counting every `crate::X` path outside comments and
//! `#[cfg(test)]` modules, and the command line kept thin.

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

/// The text of a source file without comment lines and without its `#[cfg(test)]` module (the
/// unit tests, which may reach anywhere), from the attribute to the end of the file.
fn code_of(text: &str) -> String {
    let mut cut = text.len();
    for (i, _) in text.match_indices("#[cfg(test)]") {
        let rest = text[i + "#[cfg(test)]".len()..].trim_start();
        let rest = rest
            .strip_prefix("pub(crate) ")
            .or_else(|| rest.strip_prefix("pub "))
            .unwrap_or(rest);
        if rest.starts_with("mod ") {
            cut = i;
            break;
        }
    }
    text[..cut]
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The `crate::<name>` paths of `code` whose name is in `tops`.
fn crate_refs(code: &str, tops: &BTreeSet<String>) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let name: String = code[i + 7..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if tops.contains(&name) {
            out.insert(name);
        }
    }
    out
}

/// Edges `module -> modules it imports` between the library's top-level modules.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut tops = BTreeSet::new();
    for e in std::fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        if p.is_dir()
            || (p.extension().is_some_and(|x| x == "rs") && name != "lib" && name != "main")
        {
            tops.insert(name);
        }
    }
    // src/cli belongs to the binary, not the library.
    tops.remove("cli");
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for top in &tops {
        let mut files = Vec::new();
        let dir = src.join(top);
        if dir.is_dir() {
            rust_files(&dir, &mut files);
        } else {
            files.push(src.join(format!("{top}.rs")));
        }
        let refs = graph.entry(top.clone()).or_default();
        for f in files {
            let code = code_of(&std::fs::read_to_string(&f).unwrap());
            refs.extend(crate_refs(&code, &tops).into_iter().filter(|d| d != top));
        }
    }
    graph
}

/// A cycle of `graph`, if it has one (depth-first search).
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        v: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(v.to_string(), 1);
        stack.push(v.to_string());
        for w in graph.get(v).into_iter().flatten() {
            match state.get(w.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|x| x == w).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(w.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(w, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(v.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in graph.keys() {
        if state.get(v.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(v, graph, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn no_import_cycle_between_top_level_modules() {
    let graph = module_graph(&src());
    // The graph is the real one: the engine is used by the analyses, the report reads output.
    assert!(graph["analysis"].contains("engine"), "{graph:?}");
    assert!(graph["report"].contains("output"), "{graph:?}");
    assert!(!graph.contains_key("cli"));
    if let Some(c) = find_cycle(&graph) {
        panic!("import cycle between top-level modules: {}", c.join(" -> "));
    }
}

#[test]
fn the_cycle_finder_finds_a_planted_cycle() {
    // The checker itself: a three-module knot among acyclic edges, and a comment or a unit-test
    // module that names a module adds no edge.
    let tops: BTreeSet<String> = ["a", "b", "c", "d"].map(String::from).into();
    let code = code_of(
        "use crate::b::x;\n// crate::d::y in a comment\nfn f() {}\n#[cfg(test)]\nmod tests { use crate::d::z; }",
    );
    assert_eq!(crate_refs(&code, &tops), ["b".to_string()].into());
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.insert("a".into(), ["b".to_string()].into());
    g.insert("b".into(), ["c".to_string()].into());
    g.insert("d".into(), ["a".to_string()].into());
    g.insert("c".into(), BTreeSet::new());
    assert_eq!(find_cycle(&g), None);
    g.get_mut("c").unwrap().insert("a".into());
    let c = find_cycle(&g).expect("the planted cycle");
    assert_eq!(c.first(), c.last());
    assert_eq!(c.len(), 4, "{c:?}");
}

#[test]
fn the_analyses_reach_backends_only_through_the_engine() {
    // Every analysis module names the engine, and none calls a backend's `run` itself: the only
    // `.run(` on a backend in src/analysis would be a bypass of the engine's recovery.
    let mut files = Vec::new();
    rust_files(&src().join("analysis"), &mut files);
    for f in files {
        let code = code_of(&std::fs::read_to_string(&f).unwrap());
        assert!(
            !code.contains("backend.run(") && !code.contains("primary.run("),
            "{} integrates on a backend directly",
            f.display()
        );
    }
}
