//! The code map's layers (ARCHITECTURE.md, "Layers"): every module imports
//! only from its own layer or the ones below, and the module graph has no
//! cycle. Read from the source itself, so a new `use` that points up fails
//! here with the file and the path it named.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Lowest first. A module may use modules of its own layer (without a
/// cycle) and of lower layers. Must match ARCHITECTURE.md.
const LAYERS: &[(&str, &[&str])] = &[
    ("base", &["petsc", "error", "comm", "stages", "io"]),
    (
        "kernels",
        &["physics", "lattice", "fem::element", "fem::mesh", "resources"],
    ),
    (
        "discretisation",
        &["bc", "partition", "assembly", "fracture::spec"],
    ),
    ("configuration", &["scene", "fracture::crack"]),
    ("problem", &["problem", "solver"]),
    ("calibration", &["calibrate"]),
    ("report", &["report"]),
    (
        "runners",
        &["elastic", "fracture::run", "fracture::toughness", "fem::run"],
    ),
    ("application", &["options", "driver"]),
];

/// Modules whose submodules sit in different layers: they only declare and
/// re-export, and code names the submodule, not the re-export.
const CONTAINERS: &[&str] = &["fem", "fracture"];

fn layer_of(module: &str) -> Option<usize> {
    // The longest listed prefix (`physics::springs` is in `physics`).
    let mut best: Option<(usize, usize)> = None;
    for (k, (_, mods)) in LAYERS.iter().enumerate() {
        for m in *mods {
            let matches = module == *m || module.starts_with(&format!("{m}::"));
            if matches && best.is_none_or(|(len, _)| m.len() > len) {
                best = Some((m.len(), k));
            }
        }
    }
    best.map(|(_, k)| k)
}

/// The listed module a path names (`crate::fem::mesh::FemField` ->
/// `fem::mesh`), or the container it stops at.
fn target(path: &[&str]) -> String {
    let mut best = String::new();
    for n in 1..=path.len() {
        let m = path[..n].join("::");
        if LAYERS.iter().any(|(_, ms)| ms.contains(&m.as_str())) || CONTAINERS.contains(&m.as_str()) {
            best = m;
        }
    }
    best
}

fn module_of(file: &Path, src: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?.with_extension("");
    let parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    if parts[0] == "bin" || parts == ["lib"] || parts == ["main"] {
        return None;
    }
    let mut parts = parts;
    if parts.last().map(String::as_str) == Some("mod") {
        parts.pop();
    }
    Some(parts.join("::"))
}

/// `text` without the items that follow `#[cfg(test)]` (to their
/// matching closing brace).
fn without_tests(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let Some(open) = rest.find('{') else { return out };
        let mut depth = 0usize;
        let mut end = rest.len();
        for (k, c) in rest[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + k + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

/// `crate::a::b` paths in the code of `text` (comments, doc comments and
/// the trailing `#[cfg(test)]` module left out), expanding one level of
/// `use crate::{a, b::c}` groups.
fn crate_paths(text: &str, module: &str) -> Vec<Vec<String>> {
    // `super::x` in `a::b` is `crate::a::x`.
    let parent = module.rsplit_once("::").map_or("", |(p, _)| p);
    let code: String = without_tests(text)
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
        .replace("super::", &format!("crate::{parent}::"));
    let mut out = Vec::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `dlsm_crate::` or the like
        }
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let p: Vec<String> = item
                    .trim()
                    .split("::")
                    .map(|s| {
                        s.trim()
                            .trim_matches(|c: char| !(c.is_alphanumeric() || c == '_'))
                            .to_string()
                    })
                    .filter(|s| !s.is_empty())
                    .collect();
                if !p.is_empty() {
                    out.push(p);
                }
            }
            continue;
        }
        let mut p = Vec::new();
        let mut s = rest;
        loop {
            let n = s
                .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                .unwrap_or(s.len());
            if n == 0 {
                break;
            }
            p.push(s[..n].to_string());
            s = &s[n..];
            match s.strip_prefix("::") {
                Some(t) if t.starts_with(|c: char| c.is_alphanumeric() || c == '_') => s = t,
                _ => break,
            }
        }
        out.push(p);
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn modules_import_only_from_their_layer_or_below_and_without_cycles() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut problems = Vec::new();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut seen = 0;
    for f in &files {
        let Some(module) = module_of(f, &src) else {
            continue;
        };
        if CONTAINERS.contains(&module.as_str()) {
            continue;
        }
        let Some(own) = layer_of(&module) else {
            problems.push(format!(
                "{}: module {module} is in no layer of tests/layers.rs",
                f.display()
            ));
            continue;
        };
        seen += 1;
        let text = std::fs::read_to_string(f).unwrap();
        for path in crate_paths(&text, &module) {
            let p: Vec<&str> = path.iter().map(String::as_str).collect();
            let t = target(&p);
            if t.is_empty() {
                problems.push(format!(
                    "{}: crate::{} names no module of any layer",
                    f.display(),
                    path.join("::")
                ));
                continue;
            }
            if CONTAINERS.contains(&t.as_str()) {
                problems.push(format!(
                    "{}: crate::{} goes through {t}'s re-exports; name the submodule",
                    f.display(),
                    path.join("::")
                ));
                continue;
            }
            let theirs = layer_of(&t).unwrap();
            if theirs > own {
                problems.push(format!(
                    "{}: {module} (layer {}) uses crate::{} (layer {})",
                    f.display(),
                    LAYERS[own].0,
                    path.join("::"),
                    LAYERS[theirs].0
                ));
            }
            // The graph on listed modules (a submodule is its listed parent).
            let from = target(&module.split("::").collect::<Vec<_>>());
            if t != from {
                graph.entry(from).or_default().insert(t);
            }
        }
    }
    assert!(
        seen > 30,
        "only {seen} modules found: is the source tree where the test looks?"
    );
    // Cycles, by depth-first search.
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
        cycles: &mut Vec<String>,
    ) {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            match state.get(m.as_str()) {
                Some(1) => {
                    let from = stack.iter().position(|s| s == m).unwrap();
                    cycles.push(format!("{} -> {m}", stack[from..].join(" -> ")));
                }
                Some(_) => {}
                None => visit(m, g, state, stack, cycles),
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
    }
    let mut state = BTreeMap::new();
    let mut cycles = Vec::new();
    for n in graph.keys() {
        if !state.contains_key(n.as_str()) {
            visit(n, &graph, &mut state, &mut Vec::new(), &mut cycles);
        }
    }
    problems.extend(cycles.into_iter().map(|c| format!("cycle: {c}")));
    assert!(problems.is_empty(), "layering broken:\n{}", problems.join("\n"));
}

/// The checker itself: it sees an upward import and a group import.
#[test]
fn the_checker_finds_paths_in_use_groups_and_expressions() {
    let text = "use crate::{driver::run, physics::Springs};\nfn f() { crate::report::say(); super::crack::go(); }\n// crate::options in a comment\n#[cfg(test)]\nmod tests { use crate::driver; }\nfn g() { crate::scene::x(); }\n";
    let paths = crate_paths(text, "fracture::run");
    let names: Vec<String> = paths.iter().map(|p| p.join("::")).collect();
    assert_eq!(
        names,
        [
            "driver::run",
            "physics::Springs",
            "report::say",
            "fracture::crack::go",
            "scene::x"
        ]
    );
    assert_eq!(target(&["fem", "mesh", "FemField"]), "fem::mesh");
    assert_eq!(target(&["fem", "FemField"]), "fem");
    assert!(layer_of("driver").unwrap() > layer_of("physics").unwrap());
}
