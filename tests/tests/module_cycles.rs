//! One direction of dependency inside each library crate: the top-level
//! modules of `sim`, `agent`, `harness`, `bench` and `meter`, with an edge from a
//! module to every module its code names through `crate::…`, must form no
//! cycle. Comments (doc links included) and `#[cfg(test)]` code do not
//! count: a link in a doc comment is not a dependency, and a test may
//! reach anywhere.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level module → the top-level modules it uses.
type Graph = BTreeMap<String, BTreeSet<String>>;

/// The Rust files under `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    samdrive_tests::files_under(dir, &|p| p.extension().is_some_and(|e| e == "rs"))
}

/// The code of a file without comments and without what follows its first
/// `#[cfg(test)]`.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Identifiers that follow `crate::` in `code`, with `crate::{a, b::c}`
/// giving `a` and `b`.
fn crate_paths(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.insert(ident(item.trim()));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 || c != '{' {
                    item.push(c);
                }
            }
            out.insert(ident(item.trim()));
        } else {
            out.insert(ident(rest));
        }
    }
    out.remove("");
    out
}

/// The module graph of the library crate in `src`.
fn graph(src: &Path) -> Graph {
    let files = rust_files(src);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| top_module(src, f)).collect();
    let mut g = Graph::new();
    for f in &files {
        let Some(top) = top_module(src, f) else {
            continue;
        };
        let used = crate_paths(&code(&std::fs::read_to_string(f).unwrap()));
        let edges = g.entry(top.clone()).or_default();
        for m in used {
            if m != top && modules.contains(&m) {
                edges.insert(m);
            }
        }
    }
    g
}

/// `foo` for `src/foo.rs` and `src/foo/…`; `None` for the crate root and
/// binaries (`lib.rs`, `main.rs`, `bin/`).
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    if matches!(first.as_str(), "lib.rs" | "main.rs" | "bin") {
        return None;
    }
    Some(first.trim_end_matches(".rs").to_string())
}

/// The cycles of `g`: its strongly connected components of more than one
/// module (Tarjan's algorithm).
fn cycles(g: &Graph) -> Vec<Vec<String>> {
    struct State<'a> {
        g: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a str) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        for w in s.g.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = State {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in g.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out
}

#[test]
fn no_library_crate_has_a_module_cycle() {
    let root = samdrive_tests::workspace_root();
    let mut found = Vec::new();
    for krate in ["sim", "agent", "harness", "bench", "meter"] {
        let g = graph(&root.join(krate).join("src"));
        assert!(
            !g.is_empty() || krate == "meter",
            "{krate}: no modules found"
        );
        for c in cycles(&g) {
            let edges: Vec<String> = c
                .iter()
                .flat_map(|a| {
                    g[a].iter()
                        .filter(|b| c.contains(b))
                        .map(move |b| format!("{a} → {b}"))
                })
                .collect();
            found.push(format!("{krate}: {}", edges.join(", ")));
        }
    }
    assert!(found.is_empty(), "module cycles:\n{}", found.join("\n"));
}

#[test]
fn the_checker_sees_uses_and_cycles() {
    let code = code(
        "use crate::{a, b::{c, d}};\n// crate::z\nfn f() { crate::e::g(); }\n#[cfg(test)]\nuse crate::t;",
    );
    let used = crate_paths(&code);
    assert_eq!(
        used.into_iter().collect::<Vec<_>>(),
        vec!["a".to_string(), "b".into(), "e".into()]
    );
    let mut g = Graph::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    g.entry("c".into()).or_default().insert("a".into());
    g.entry("d".into()).or_default().insert("a".into());
    assert_eq!(
        cycles(&g),
        vec![vec!["a".to_string(), "b".into(), "c".into()]]
    );
    g.get_mut("c").unwrap().clear();
    assert!(cycles(&g).is_empty());
}
