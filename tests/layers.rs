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
        &[
            "physics",
            "lattice",
            "fem::element",
            "fem::mesh",
            "post",
            "resources",
        ],
    ),
    (
        "discretisation",
        &["bc", "partition", "assembly", "fracture::spec"],
    ),
    ("configuration", &["scene", "fracture::crack", "fracture::part"]),
    ("problem", &["problem"]),
    ("solver", &["solver", "certificate", "calibrate"]),
    ("set-up", &["prepare"]),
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

/// `text` with comments removed and string and char literals blanked
/// (so neither can hide or fake a path or an attribute).
fn code_only(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut k = 0;
    while k < b.len() {
        let c = b[k];
        let next = b.get(k + 1).copied();
        if c == '/' && next == Some('/') {
            while k < b.len() && b[k] != '\n' {
                k += 1;
            }
        } else if c == '/' && next == Some('*') {
            k += 2;
            while k + 1 < b.len() && !(b[k] == '*' && b[k + 1] == '/') {
                k += 1;
            }
            k += 2;
        } else if c == 'r'
            && (next == Some('"') || next == Some('#'))
            && !out
                .chars()
                .last()
                .is_some_and(|p| p.is_alphanumeric() || p == '_')
        {
            // A raw string r"..." or r#"..."#: blanked to its closing quote
            // and hashes.
            let mut j = k + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                k += 1;
                continue;
            }
            j += 1;
            while j < b.len() && !(b[j] == '"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&'#'))) {
                j += 1;
            }
            out.push_str("\"\"");
            k = j + 1 + hashes;
        } else if c == '"' {
            out.push('"');
            k += 1;
            while k < b.len() && b[k] != '"' {
                if b[k] == '\\' {
                    k += 1;
                }
                k += 1;
            }
            out.push('"');
            k += 1;
        } else if c == '\'' && b.get(k + 2) == Some(&'\'') {
            out.push_str("' '");
            k += 3;
        } else {
            out.push(c);
            k += 1;
        }
    }
    out
}

/// `code` without the items that follow `#[cfg(test)]` (to their
/// matching closing brace).
fn without_tests(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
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

/// The paths of a use tree starting at `s` (after `crate::`): segments,
/// then `::{a, b::{c, d}}` groups expanded, each with its prefix.
fn use_tree(s: &str, prefix: &[String], out: &mut Vec<Vec<String>>) -> usize {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut p = prefix.to_vec();
    let mut k = 0;
    let bytes: Vec<char> = s.chars().collect();
    loop {
        while k < bytes.len() && bytes[k].is_whitespace() {
            k += 1;
        }
        if k < bytes.len() && bytes[k] == '{' {
            k += 1;
            loop {
                let rest: String = bytes[k..].iter().collect();
                k += use_tree(&rest, &p, out);
                while k < bytes.len() && bytes[k].is_whitespace() {
                    k += 1;
                }
                match bytes.get(k) {
                    Some(',') => k += 1,
                    Some('}') => {
                        return k + 1;
                    }
                    _ => return k,
                }
                while k < bytes.len() && bytes[k].is_whitespace() {
                    k += 1;
                }
                if bytes.get(k) == Some(&'}') {
                    return k + 1;
                }
            }
        }
        let start = k;
        while k < bytes.len() && ident(bytes[k]) {
            k += 1;
        }
        if k == start {
            break;
        }
        p.push(bytes[start..k].iter().collect());
        if bytes.get(k) == Some(&':') && bytes.get(k + 1) == Some(&':') {
            k += 2;
        } else {
            break;
        }
    }
    if p.len() > prefix.len() {
        out.push(p);
    }
    k
}

/// `crate::a::b` paths in the code of `text` (comments, strings and the
/// `#[cfg(test)]` items left out), with `super::` resolved from `module`
/// and `use crate::{a, b::{c, d}}` groups expanded.
fn crate_paths(text: &str, module: &str) -> Vec<Vec<String>> {
    let code = without_tests(&code_only(text));
    // `super::` chains: each `super` drops one segment of `module` (the
    // module of a file `a/b.rs` is `a::b`, of `a/mod.rs` `a`).
    let mut resolved = String::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("super::") {
        let before = rest[..i].chars().last();
        resolved.push_str(&rest[..i]);
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            resolved.push_str("super::");
            rest = &rest[i + 7..];
            continue;
        }
        let mut segs: Vec<&str> = module.split("::").filter(|s| !s.is_empty()).collect();
        let mut r = &rest[i..];
        while let Some(t) = r.strip_prefix("super::") {
            segs.pop();
            r = t;
        }
        resolved.push_str("crate::");
        for s in &segs {
            resolved.push_str(s);
            resolved.push_str("::");
        }
        rest = r;
    }
    resolved.push_str(rest);
    let mut out = Vec::new();
    let mut rest = resolved.as_str();
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `dlsm_crate::` or the like
        }
        use_tree(rest, &[], &mut out);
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
            // A container only declares and re-exports its submodules.
            let text = std::fs::read_to_string(f).unwrap();
            for line in code_only(&text).lines().map(str::trim).filter(|l| !l.is_empty()) {
                let ok = ["pub mod ", "mod ", "pub(crate) mod ", "pub use "]
                    .iter()
                    .any(|p| line.starts_with(p));
                if !ok {
                    problems.push(format!("{}: a container holds code: {line}", f.display()));
                }
            }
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
    let text = "use crate::{driver::run, physics::Springs};\nfn f() { crate::report::say(); super::crack::go(); }\n// crate::options in a comment, #[cfg(test)]\nfn h() { let s = \"#[cfg(test)] crate::io\"; let r = r#\"crate::petsc \"x\"\"#; super::super::driver::x(); }\nuse crate::{fem::{mesh::A, element::B}, bc::C};\n#[cfg(test)]\nmod tests { use crate::driver; }\nfn g() { crate::scene::x(); }\n";
    let paths = crate_paths(text, "fracture::run");
    let names: Vec<String> = paths.iter().map(|p| p.join("::")).collect();
    assert_eq!(
        names,
        [
            "driver::run",
            "physics::Springs",
            "report::say",
            "fracture::crack::go",
            "driver::x",
            "fem::mesh::A",
            "fem::element::B",
            "bc::C",
            "scene::x"
        ]
    );
    // In a mod.rs, `super` is the module's parent.
    let names: Vec<String> = crate_paths("use super::bc::X;", "fem")
        .iter()
        .map(|p| p.join("::"))
        .collect();
    assert_eq!(names, ["bc::X"]);
    assert_eq!(target(&["fem", "mesh", "FemField"]), "fem::mesh");
    assert_eq!(target(&["fem", "FemField"]), "fem");
    assert!(layer_of("driver").unwrap() > layer_of("physics").unwrap());
}

/// ARCHITECTURE.md's Layers table lists the same layers, top first, with
/// the same modules as [`LAYERS`].
#[test]
fn architecture_shows_these_layers() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("ARCHITECTURE.md")).unwrap();
    let start = doc
        .find("## Layers")
        .expect("ARCHITECTURE.md has a Layers section");
    let section = &doc[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let rows: Vec<(String, Vec<String>)> = section
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| layer") && !l.starts_with("| ---"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let mods = cells[2].split('`').skip(1).step_by(2).map(String::from).collect();
            (cells[1].to_string(), mods)
        })
        .collect();
    let want: Vec<(String, Vec<String>)> = LAYERS
        .iter()
        .rev()
        .map(|(n, ms)| (n.to_string(), ms.iter().map(|m| m.to_string()).collect()))
        .collect();
    assert_eq!(
        rows, want,
        "ARCHITECTURE.md's Layers table differs from tests/layers.rs"
    );
}
