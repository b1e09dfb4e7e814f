//! One direction of dependency between the workspace's crates: each
//! crate's `[dependencies]` on other workspace crates must be among those
//! this test allows it. What matters most: `sim` knows no network, `agent`
//! runs no benchmark, and `harness` (the benchmark runs) and the Python
//! package do not need libtorch — so `samdrive` installs and benchmarks
//! Python policies without it.

use std::collections::BTreeSet;
use std::path::Path;

/// Workspace crates a crate may depend on (normal dependencies).
const ALLOWED: &[(&str, &[&str])] = &[
    ("meter", &[]),
    ("machine", &[]),
    ("fuzz", &[]),
    ("torch-link", &[]),
    ("sim", &["meter"]),
    ("agent", &["sim", "meter", "machine"]),
    ("harness", &["sim", "meter", "machine"]),
    ("bench", &["sim", "harness", "agent"]),
    ("python", &["sim", "harness"]),
    ("tests", &["sim"]),
];

/// Names of the workspace crates, as the manifests spell them.
const WORKSPACE: &[&str] = &[
    "meter",
    "machine",
    "fuzz",
    "torch-link",
    "sim",
    "agent",
    "harness",
    "bench",
    "python",
    "tests",
];

/// The workspace crates among the `[dependencies]` of a manifest's text.
fn internal_deps(manifest: &str) -> BTreeSet<String> {
    let mut in_deps = false;
    let mut out = BTreeSet::new();
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
            continue;
        }
        if !in_deps {
            continue;
        }
        let name = line
            .split(['=', '.', ' '])
            .next()
            .unwrap_or("")
            .trim_matches('"');
        if WORKSPACE.contains(&name) {
            out.insert(name.to_string());
        }
    }
    out
}

#[test]
fn workspace_crates_depend_one_way() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut wrong = Vec::new();
    for (krate, allowed) in ALLOWED {
        let path = root.join(krate).join("Cargo.toml");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for dep in internal_deps(&text) {
            if !allowed.contains(&dep.as_str()) {
                wrong.push(format!("{krate} → {dep}"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "dependencies against the layers: {}",
        wrong.join(", ")
    );
}

#[test]
fn every_member_has_its_layer() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("members"))
        .expect("a members line");
    let members: BTreeSet<&str> = line.split('"').skip(1).step_by(2).collect();
    let listed: BTreeSet<&str> = ALLOWED.iter().map(|(k, _)| *k).collect();
    assert_eq!(members, listed);
    assert_eq!(listed, WORKSPACE.iter().copied().collect());
}

#[test]
fn the_reader_sees_dependencies_and_nothing_else() {
    let m = "[package]\nname = \"x\"\n[dependencies]\nsim.workspace = true\nagent = { path = \"../agent\" }\nserde = \"1\"\n[dev-dependencies]\nbench.workspace = true\n";
    let got: Vec<String> = internal_deps(m).into_iter().collect();
    assert_eq!(got, ["agent", "sim"]);
}
