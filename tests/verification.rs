//! Verification cases (`tests/verification/<case>/case.toml`): each names a
//! scene, the ranks and options it runs with, the quantity it measures, the
//! independent reference it is compared against and the tolerance with its
//! reason. One comparer runs them all and prints a table (`make verify`).
//! See tests/verification/README.md for the format.

mod common;
use common::*;
use std::path::Path;

struct Case {
    name: String,
    description: String,
    scene: String,
    ranks: usize,
    args: Vec<String>,
    quantity: toml::Value,
    check: Check,
    reference_source: String,
    why: String,
}

enum Check {
    /// The quantity must not exceed this.
    Max(f64),
    /// The quantity must equal `reference` within `rel_tol`.
    Value { reference: f64, rel_tol: f64 },
}

fn load(dir: &Path) -> Case {
    let file = dir.join("case.toml");
    let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let t: toml::Table = text.parse().unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let s = |k: &str| -> String {
        t.get(k)
            .and_then(|v| v.as_str())
            .unwrap_or_else(|| panic!("{}: key {k} (a string) missing", file.display()))
            .to_string()
    };
    let f = |k: &str| {
        t.get(k)
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
    };
    let check = match (f("max"), f("reference"), f("rel_tol")) {
        (Some(m), None, None) => Check::Max(m),
        (None, Some(reference), Some(rel_tol)) => Check::Value { reference, rel_tol },
        _ => panic!("{}: give either max, or reference and rel_tol", file.display()),
    };
    for k in t.keys() {
        assert!(
            [
                "description",
                "scene",
                "ranks",
                "args",
                "quantity",
                "max",
                "reference",
                "rel_tol",
                "reference_source",
                "why"
            ]
            .contains(&k.as_str()),
            "{}: unknown key {k}",
            file.display()
        );
    }
    Case {
        name: dir.file_name().unwrap().to_string_lossy().into_owned(),
        description: s("description"),
        scene: s("scene"),
        ranks: t.get("ranks").and_then(|v| v.as_integer()).unwrap_or(1) as usize,
        args: t
            .get("args")
            .and_then(|v| v.as_array())
            .map(|a| {
                a.iter()
                    .map(|v| v.as_str().expect("args are strings").to_string())
                    .collect()
            })
            .unwrap_or_default(),
        quantity: t.get("quantity").cloned().expect("quantity"),
        check,
        reference_source: s("reference_source"),
        why: s("why"),
    }
}

/// The measured quantity of a finished run in `out`: a dotted key of
/// summary.json, or one displacement component of the particle nearest a
/// point (from particles.csv).
fn measure(q: &toml::Value, out: &Path) -> f64 {
    if let Some(key) = q.get("summary").and_then(|v| v.as_str()) {
        let s = summary(out);
        let mut v = &s;
        for part in key.split('.') {
            v = &v[part];
        }
        return v
            .as_f64()
            .unwrap_or_else(|| panic!("summary.json has no number at {key}"));
    }
    if let Some(kind) = q.get("field").and_then(|v| v.as_str()) {
        assert_eq!(kind, "timoshenko_cantilever", "the only closed-form field here");
        let g = |k: &str| {
            q.get(k)
                .and_then(|v| v.as_float())
                .unwrap_or_else(|| panic!("field needs {k}"))
        };
        let (p, l, d, e, nu) = (g("P"), g("L"), g("D"), g("E"), g("nu"));
        // Timoshenko and Goodier, section 21 (plane stress), written here
        // apart from the program's own copy.
        let i = d * d * d / 12.0;
        let exact = |x: f64, y: f64| {
            [
                -p * y / (6.0 * e * i) * ((6.0 * l - 3.0 * x) * x + (2.0 + nu) * (y * y - d * d / 4.0)),
                p / (6.0 * e * i)
                    * (3.0 * nu * y * y * (l - x)
                        + (4.0 + 5.0 * nu) * d * d * x / 4.0
                        + (3.0 * l - x) * x * x),
            ]
        };
        let (mut worst, mut umax) = (0.0f64, 0.0f64);
        for f in points(out) {
            let ue = exact(f[1], f[2]);
            worst = worst.max((f[3] - ue[0]).hypot(f[4] - ue[1]));
            umax = umax.max(ue[0].hypot(ue[1]));
        }
        return worst / umax;
    }
    if let Some(p) = q.get("particle").and_then(|v| v.as_array()) {
        let p: Vec<f64> = p
            .iter()
            .map(|v| v.as_float().expect("particle = [x, y]"))
            .collect();
        let comp = match q.get("component").and_then(|v| v.as_str()) {
            Some("ux") => 3,
            Some("uy") => 4,
            other => panic!("component must be ux or uy, got {other:?}"),
        };
        let mut best = (f64::INFINITY, f64::NAN);
        for f in points(out) {
            let d = (f[1] - p[0]).hypot(f[2] - p[1]);
            if d < best.0 {
                best = (d, f[comp]);
            }
        }
        return best.1;
    }
    panic!("quantity must be {{ summary = KEY }} or {{ particle = [x, y], component = ux|uy }}");
}

/// The rows `id, x, y, ux, uy` of a run's particles.csv (FEM: nodes.csv).
fn points(out: &Path) -> Vec<[f64; 5]> {
    let file = ["particles.csv", "nodes.csv"]
        .iter()
        .map(|f| out.join(f))
        .find(|p| p.is_file());
    let text = std::fs::read_to_string(file.expect("particles.csv or nodes.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|line| {
            let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            [f[0], f[1], f[2], f[3], f[4]]
        })
        .collect()
}

#[test]
fn verification_cases() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/verification");
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("case.toml").is_file())
        .collect();
    dirs.sort();
    assert!(dirs.len() >= 5, "only {} cases in {}", dirs.len(), root.display());
    let mut rows = Vec::new();
    let mut failed = Vec::new();
    for dir in &dirs {
        let c = load(dir);
        let out = out_dir(&format!("verify_{}", c.name));
        let mut args: Vec<&str> = vec!["-case", &c.scene];
        args.extend(c.args.iter().map(String::as_str));
        args.extend(["-out", out.to_str().unwrap()]);
        let t = std::time::Instant::now();
        let o = run(c.ranks, &args);
        let secs = t.elapsed().as_secs_f64();
        if !o.status.success() {
            failed.push(format!("{}: the run failed: {}", c.name, stderr(&o)));
            rows.push(format!(
                "| {} | {} | {} | - | - | - | {} | RUN FAILED | {secs:.1} |",
                c.name, c.description, c.ranks, c.reference_source
            ));
            continue;
        }
        let got = measure(&c.quantity, &out);
        let (pass, target, off) = match c.check {
            Check::Max(m) => (got <= m, format!("<= {m:e}"), format!("{:.3}", got / m)),
            Check::Value { reference, rel_tol } => {
                let rel = (got - reference).abs() / reference.abs();
                (
                    rel <= rel_tol,
                    format!("{reference:e} +- {:.2} %", 100.0 * rel_tol),
                    format!("{:.3} %", 100.0 * rel),
                )
            }
        };
        if !pass {
            failed.push(format!("{}: {got:e}, wanted {target} ({})", c.name, c.why));
        }
        rows.push(format!(
            "| {} | {} | {} | {got:.6e} | {target} | {off} | {} | {} | {secs:.1} |",
            c.name,
            c.description,
            c.ranks,
            c.reference_source,
            if pass { "pass" } else { "FAIL" }
        ));
    }
    println!(
        "\n| case | what | ranks | measured | target | measured / max, or off by | reference | result | s |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in &rows {
        println!("{r}");
    }
    assert!(failed.is_empty(), "verification failed:\n{}", failed.join("\n"));
}
