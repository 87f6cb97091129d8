//! The fracture effect end to end (issue "Quasi-static fracture").
//!
//! Scenes: meshes/notched_tension.toml (docs/SCENES.md: h = 0.02, structure c,
//! gamma_t = 3e-4, 100 steps to 0.01 m) and tests/scenes/bar_fracture.toml.
mod common;
use common::*;
use std::path::Path;

fn load(dir: &Path) -> Vec<Vec<f64>> {
    let (h, rows) = read_csv(&dir.join("load.csv"));
    assert_eq!(h, ["step", "top_displacement", "reaction_force", "broken_bonds"]);
    rows
}

/// Once the crack has crossed the whole width the top is free: the
/// reaction falls below 1 % of its peak (it is zero up to solver
/// tolerance once the halves separate). Also checks the outputs.
#[test]
fn notched_plate_separates_and_reaction_vanishes() {
    let d = out_dir("notched_np1");
    run_ok(1, &["-case", "notched_tension", "-out", d.to_str().unwrap()]);
    let rows = load(&d);
    assert_eq!(rows.len(), 100);
    let peak = rows.iter().map(|r| r[2]).fold(f64::NEG_INFINITY, f64::max);
    let last = rows.last().unwrap();
    assert!(peak > 0.0);
    assert!(
        last[2].abs() < 0.01 * peak,
        "final reaction {} vs peak {peak}",
        last[2]
    );
    assert!(
        (last[1] - 0.01).abs() < 1e-9,
        "top displacement reaches 0.01 m: {}",
        last[1]
    );
    // Broken bonds never decrease; the first steps are elastic: the
    // reaction is proportional to the displacement there.
    assert!(rows.windows(2).all(|w| w[1][3] >= w[0][3]));
    let k0 = rows[0][2] / rows[0][1];
    assert!((rows[9][2] / rows[9][1] / k0 - 1.0).abs() < 1e-8);
    let s = summary(&d);
    assert_eq!(s["effects"], serde_json::json!(["elasticity", "fracture"]));
    for f in [
        "crack_025.png",
        "crack_050.png",
        "crack_075.png",
        "crack_100.png",
        "load_displacement.png",
        "fracture.pvd",
        "result.vtu",
    ] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let pvd = std::fs::read_to_string(d.join("fracture.pvd")).unwrap();
    assert!(pvd.matches("<DataSet").count() >= 50);
    let frame =
        String::from_utf8_lossy(&std::fs::read(d.join("frames/step_000100.vtu")).unwrap()).into_owned();
    assert!(frame.contains("Name=\"damage\""));
}

/// The same sequence of broken bonds on 1 and 2 ranks.
#[test]
fn notched_plate_same_cracks_on_two_ranks() {
    let d1 = run_case(
        1,
        "notched_order_np1",
        "notched_tension",
        &["-fracture_steps", "60"],
    );
    let d2 = run_case(
        2,
        "notched_order_np2",
        "notched_tension",
        &["-fracture_steps", "60"],
    );
    let (a, b) = (broken_order(&d1), broken_order(&d2));
    assert!(a.len() > 10, "the crack must grow: {} bonds", a.len());
    assert_eq!(a, b);
}

/// A bar in uniform tension first breaks where the criterion predicts:
/// delta* = gamma_t H / dy = 0.02 (see the scene file). Tolerance 2 %: the
/// load step is 0.5 % of delta*, and the free edges of the regular lattice
/// carry about 1 % more strain than the uniform field (measured).
#[test]
fn bar_breaks_at_the_predicted_load() {
    let d = out_dir("bar_fracture");
    run_ok(
        1,
        &[
            "-case",
            "tests/scenes/bar_fracture.toml",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    let rows = load(&d);
    let first = rows.iter().find(|r| r[3] > 0.0).expect("the bar must break");
    let delta_star = 1e-3 * 17.320508075688775 / (3f64.sqrt() / 2.0);
    assert!(
        (first[1] / delta_star - 1.0).abs() < 0.02,
        "first break at top displacement {} (predicted {delta_star})",
        first[1]
    );
    // Before it, the bar is elastic and nothing breaks.
    let before: Vec<&Vec<f64>> = rows.iter().filter(|r| r[1] < 0.97 * delta_star).collect();
    assert!(before.iter().all(|r| r[3] == 0.0));
    // After the break the bar is cut through: no load is carried.
    assert!(rows.last().unwrap()[2].abs() < 1e-6 * rows.iter().map(|r| r[2]).fold(0.0, f64::max));
}

/// A run killed part-way and continued with -restart ends with the same
/// load curve and cracks as an uninterrupted run.
#[test]
fn killed_run_restarts_to_the_same_result() {
    let full = out_dir("restart_full");
    run_ok(
        1,
        &[
            "-case",
            "notched_tension",
            "-out",
            full.to_str().unwrap(),
            "-checkpoint_every",
            "10",
        ],
    );
    let part = out_dir("restart_part");
    let killed_at = kill_after_checkpoint(
        &["-case", "notched_tension", "-checkpoint_every", "10"],
        &part,
        20,
        120,
    );
    assert!(killed_at < 100);
    run_ok(
        1,
        &[
            "-case",
            "notched_tension",
            "-restart",
            part.to_str().unwrap(),
            "-checkpoint_every",
            "10",
        ],
    );
    let (a, b) = (load(&full), load(&part));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x[0], x[3]), (y[0], y[3]), "step and broken count");
        assert!(
            (x[2] - y[2]).abs() <= 1e-6 * x[2].abs().max(1e-3),
            "reaction at step {}: {} vs {}",
            x[0],
            x[2],
            y[2]
        );
    }
    assert_eq!(broken_order(&full), broken_order(&part));
    assert_eq!(
        summary(&part)["fracture"]["first_step"].as_u64().unwrap(),
        killed_at + 1
    );
}

/// An elastic scene runs no fracture code: its summary lists only
/// elasticity and has no fracture record or load curve; fracture options on
/// it, or an unknown effect, are errors that name them.
#[test]
fn elastic_scene_never_enters_fracture() {
    let d = out_dir("elastic_effects");
    run_ok(1, &["-case", "square_hole", "-out", d.to_str().unwrap()]);
    let s = summary(&d);
    assert_eq!(s["effects"], serde_json::json!(["elasticity"]));
    assert!(s["fracture"].is_null());
    assert!(!d.join("load.csv").exists() && !d.join("frames").exists());
    let o = run(
        1,
        &[
            "-case",
            "square_hole",
            "-gamma_t",
            "1e-3",
            "-out",
            out_dir("elastic_bad").to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("-gamma_t") && stderr(&o).contains("fracture"),
        "{}",
        stderr(&o)
    );
    let dir = out_dir("bad_effect");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/meshes/notched_tension.toml"
    ))
    .unwrap();
    std::fs::write(
        dir.join("s.toml"),
        text.replace(
            "effects = [\"fracture\"]",
            "effects = [\"fracture\", \"plasticity\"]",
        ),
    )
    .unwrap();
    let o = run(
        1,
        &[
            "-case",
            dir.join("s.toml").to_str().unwrap(),
            "-out",
            dir.join("o").to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("plasticity") && stderr(&o).contains("effects[1]"),
        "{}",
        stderr(&o)
    );
}

/// Weibull strengths: the same seed gives the same cracks; another seed
/// another crack (strengths are drawn per bond in bond order, so the draw
/// does not depend on the rank count).
#[test]
fn weibull_strength_is_seeded() {
    let args = |d: &Path, seed: &str| {
        vec![
            "-case".to_string(),
            "notched_tension".into(),
            "-out".into(),
            d.to_str().unwrap().into(),
            "-fracture_steps".into(),
            "60".into(),
            "-weibull_modulus".into(),
            "6".into(),
            "-weibull_seed".into(),
            seed.into(),
        ]
    };
    let (a, b, c) = (out_dir("weibull_a"), out_dir("weibull_b"), out_dir("weibull_c"));
    let r = |d: &Path, s: &str, np: usize| {
        let v = args(d, s);
        let refs: Vec<&str> = v.iter().map(|x| x.as_str()).collect();
        run_ok(np, &refs);
    };
    r(&a, "3", 1);
    r(&b, "3", 2);
    r(&c, "4", 1);
    assert_eq!(broken_order(&a), broken_order(&b));
    assert_ne!(broken_order(&a), broken_order(&c));
    assert_eq!(summary(&a)["fracture"]["weibull_modulus"], 6.0);
}

/// A checkpoint with a bad entry is refused before anything is replayed:
/// exit code 2, the file, the field, the entry and the value named, no
/// panic.
#[test]
fn corrupt_checkpoint_is_refused_naming_the_field() {
    let dir = out_dir("corrupt_checkpoint");
    run_ok(
        1,
        &[
            "-case",
            "notched_tension",
            "-out",
            dir.to_str().unwrap(),
            "-checkpoint_every",
            "50",
        ],
    );
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint.json")).unwrap()).unwrap();
    // A restart continues a stopped run from DIR.partial (this one finished:
    // its checkpoint is put there as a stopped run would have left it).
    let partial = Path::new(&format!("{}.partial", dir.display())).to_path_buf();
    std::fs::create_dir_all(&partial).unwrap();
    let path = partial.join("checkpoint.json");
    assert!(!good["order"].as_array().unwrap().is_empty());
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 4] = [
        (
            "order",
            |v| v["order"][0][1] = 999999.into(),
            "field `order` entry 0: bond 999999 is out of range",
        ),
        (
            "held",
            |v| v["held"] = serde_json::json!([[0, 5, 0.0]]),
            "field `held` entry 0: component 5",
        ),
        (
            "version",
            |v| v["version"] = 4.into(),
            "checkpoint version 4 (need 5)",
        ),
        (
            "repeat",
            |v| {
                let first = v["order"][0].clone();
                v["order"].as_array_mut().unwrap().push(first);
            },
            "breaks again",
        ),
    ];
    for (name, edit, words) in cases {
        let mut v = good.clone();
        edit(&mut v);
        std::fs::write(&path, v.to_string()).unwrap();
        let o = run(
            1,
            &["-case", "notched_tension", "-restart", dir.to_str().unwrap()],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains("checkpoint.json") && e.contains(words), "{name}: {e}");
        assert!(!e.contains("panicked"), "{name}: {e}");
    }
}
