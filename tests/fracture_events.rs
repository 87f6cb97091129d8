//! Event-by-event load control (`-fracture_control events`, the default
//! with `-fracture_energy`): the load is scaled so that exactly one bond
//! reaches its limit, it breaks, and the next event follows from the
//! damaged lattice (sequentially linear analysis).
//!
//! What is checked:
//! - each event is two rows at one displacement, the reaction not higher
//!   after the break, and one more row at the full load; the dissipated
//!   energy in summary.json (the work along the path less the energy
//!   stored, by secants between rows) equals the sum of the saw tooth's
//!   triangles u (F_before - F_after) / 2 computed here from load.csv (the
//!   same quantity by another formula: to 1e-9);
//! - the bar's first event is at the analytic load of its first break
//!   (within 2 %, as the stepped test: its free edges carry about 1 % more
//!   strain), and a stepped run breaks first in the step that holds it;
//! - a traction-loaded part is refused (the rows assume a prescribed
//!   displacement);
//! - the same breaks, in the same order, on 1 and 3 ranks, and with the
//!   direct and the iterative fracture solver; a killed run continued with
//!   -restart ends as an uninterrupted one.
mod common;
use common::*;
use std::path::Path;

fn load(dir: &Path, unit: &str) -> Vec<Vec<f64>> {
    let (h, rows) = read_csv(&dir.join("load.csv"));
    assert_eq!(h, [unit, "top_displacement", "reaction_force", "broken_bonds"]);
    rows
}

/// G_f and E not those of the scene or the study.
const MATERIAL: [&str; 4] = ["-fracture_energy", "0.003", "-E", "1500"];

#[test]
fn events_trace_a_saw_tooth_whose_area_is_the_dissipated_energy() {
    let d = out_dir("events_saw_tooth");
    let mut args = vec!["-case", "notched_tension", "-out", d.to_str().unwrap()];
    args.extend(MATERIAL);
    run_ok(2, &args);
    let rows = load(&d, "event");
    let s = summary(&d);
    let f = &s["fracture"];
    assert_eq!(f["control"], "events");
    let events = f["events"].as_u64().unwrap() as usize;
    assert!(events > 20, "the crack must grow: {events} events");
    // Two rows per event and a last one at the full load.
    assert_eq!(rows.len(), 2 * events + 1);
    let mut dissipated = 0.0;
    for e in 0..events {
        let (before, after) = (&rows[2 * e], &rows[2 * e + 1]);
        assert_eq!(before[0] as usize, e + 1);
        assert_eq!(after[0] as usize, e + 1);
        assert_eq!(after[3], before[3] + 1.0, "one break per event");
        // The load part's mean displacement (its particles' y is
        // prescribed; the scaled solves agree to round-off).
        assert!(
            (before[1] - after[1]).abs() <= 1e-9 * before[1].abs(),
            "{} vs {}",
            before[1],
            after[1]
        );
        assert!(
            after[2] <= before[2] * (1.0 + 1e-9),
            "event {}: the reaction rose across a break",
            e + 1
        );
        dissipated += 0.5 * before[1] * (before[2] - after[2]);
    }
    let last = rows.last().unwrap();
    assert_eq!(last[0] as usize, events + 1, "the last row is numbered N + 1");
    assert!(
        (last[1] - 0.01).abs() < 1e-9,
        "ends at the full load: {}",
        last[1]
    );
    let peak = f["peak_reaction"].as_f64().unwrap();
    assert!(
        last[2].abs() < 0.01 * peak,
        "not cracked through: {} vs {peak}",
        last[2]
    );
    let reported = f["dissipated_energy"].as_f64().unwrap();
    assert!(
        (reported / dissipated - 1.0).abs() < 1e-9,
        "summary {reported} vs the saw tooth {dissipated}"
    );
    // The snap-back is traced: some event needs less load than the one
    // before it.
    assert!(
        (1..events).any(|e| rows[2 * e][1] < rows[2 * e - 2][1]),
        "the load path never snaps back"
    );
    for name in ["crack_050.png", "fracture.pvd", "result.vtu", "particles.csv"] {
        assert!(d.join(name).is_file(), "{name} missing");
    }
    let pvd = std::fs::read_to_string(d.join("fracture.pvd")).unwrap();
    assert!(
        pvd.contains(&format!("frames/event_{:06}.vtu", events + 1)),
        "{pvd}"
    );
}

/// The bar of tests/fracture.rs (paper criterion, first break predicted at
/// delta* = gamma_t H / dy = 0.02): the first event is there, and a stepped
/// run (199 steps, so that no step ends at delta*) breaks first in the step
/// that holds it.
#[test]
fn first_event_lies_in_the_step_of_the_first_break() {
    let ds = out_dir("events_bar_steps");
    run_ok(
        1,
        &[
            "-case",
            "tests/scenes/bar_fracture.toml",
            "-fracture_steps",
            "199",
            "-out",
            ds.to_str().unwrap(),
        ],
    );
    let de = out_dir("events_bar_events");
    run_ok(
        1,
        &[
            "-case",
            "tests/scenes/bar_fracture.toml",
            "-fracture_control",
            "events",
            "-fracture_policy",
            "most_overloaded",
            "-out",
            de.to_str().unwrap(),
        ],
    );
    let steps = load(&ds, "step");
    let events = load(&de, "event");
    let k = steps.iter().position(|r| r[3] > 0.0).expect("the bar must break");
    let u_event = events[0][1];
    let delta_star = 1e-3 * 17.320508075688775 / (3f64.sqrt() / 2.0);
    assert!(
        (u_event / delta_star - 1.0).abs() < 0.02,
        "first event at {u_event}, predicted {delta_star}"
    );
    let lower = if k == 0 { 0.0 } else { steps[k - 1][1] };
    assert!(
        u_event > lower && u_event <= steps[k][1] * (1.0 + 1e-9),
        "first event at {u_event}, first break in the step ({lower}, {}]",
        steps[k][1]
    );
}

#[test]
fn events_same_on_one_and_three_ranks() {
    let mut args: Vec<&str> = MATERIAL.to_vec();
    args.extend(["-structure", "a"]);
    let d1 = run_case(1, "events_np1", "notched_tension", &args);
    let d3 = run_case(3, "events_np3", "notched_tension", &args);
    let (a, b) = (broken_order(&d1), broken_order(&d3));
    assert!(a.len() > 20, "the crack must grow: {} bonds", a.len());
    assert_eq!(a, b);
    let p = |d: &Path| summary(d)["fracture"]["peak_reaction"].as_f64().unwrap();
    assert!((p(&d1) / p(&d3) - 1.0).abs() < 1e-6, "{} vs {}", p(&d1), p(&d3));
}

/// The two fracture solvers (CG + GAMG from the last solution, the
/// default, and MUMPS after every break) break the same bonds in the same
/// order, on different rank counts; their peaks agree to the solver
/// tolerance (rtol 1e-10 on the residual: 1e-6 on the peak leaves room for
/// the condition number). summary.json says which ran, and the direct
/// one does not claim a k_s < 0 check.
#[test]
fn direct_and_iterative_solves_break_the_same_bonds() {
    let mut args: Vec<&str> = MATERIAL.to_vec();
    args.extend(["-structure", "c"]);
    let mut direct = args.clone();
    direct.extend(["-fracture_solver", "direct"]);
    let mut iterative = args.clone();
    iterative.extend(["-fracture_solver", "iterative"]);
    let dd = run_case(2, "solver_default", "notched_tension", &args);
    // The direct run by hand, for its messages: MUMPS chosen by the option
    // on a material with k_s > 0 must not be reported as a k_s < 0 check.
    let dm = out_dir("solver_direct");
    let mut a = vec!["-case", "notched_tension"];
    a.extend_from_slice(&direct);
    a.extend(["-out", dm.to_str().unwrap()]);
    let o = run_ok(3, &a);
    // Rank 0's notes go to stdout, warnings and progress to stderr.
    let said = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert!(!said.contains("k_s < 0"), "{said}");
    let di = run_case(1, "solver_iterative", "notched_tension", &iterative);
    let f = |d: &Path| summary(d)["fracture"].clone();
    assert_eq!(f(&dd)["solver"], "iterative");
    assert_eq!(f(&dd)["solver_used"], "iterative");
    assert_eq!(f(&dm)["solver"], "direct");
    assert_eq!(f(&dm)["solver_used"], "direct");
    assert_eq!(f(&di)["solver_used"], "iterative");
    // CG takes iterations on every solve; a direct solve counts one.
    let its = |d: &Path| f(d)["iterations_total"].as_u64().unwrap();
    let solves = |d: &Path| f(d)["solves"].as_u64().unwrap();
    assert!(its(&dd) > 2 * solves(&dd), "{} for {}", its(&dd), solves(&dd));
    assert_eq!(its(&dm), solves(&dm));
    let (a, b, c) = (broken_order(&dd), broken_order(&dm), broken_order(&di));
    assert!(a.len() > 20, "the crack must grow: {} bonds", a.len());
    assert_eq!(a, b);
    assert_eq!(a, c);
    let p = |d: &Path| f(d)["peak_reaction"].as_f64().unwrap();
    assert!((p(&dd) / p(&dm) - 1.0).abs() < 1e-6, "{} vs {}", p(&dd), p(&dm));
}

/// Killed after a checkpoint and continued (with the direct solver where
/// the first part ran iterative): the same rows and breaks.
#[test]
fn killed_event_run_restarts_to_the_same_result() {
    let base: Vec<&str> = [
        "-case",
        "notched_tension",
        "-h",
        "0.01",
        "-checkpoint_every",
        "10",
    ]
    .into_iter()
    .chain(MATERIAL)
    .collect();
    let full = out_dir("events_restart_full");
    let mut args = base.clone();
    args.extend(["-out", full.to_str().unwrap()]);
    run_ok(1, &args);
    let part = out_dir("events_restart_part");
    let killed_at = kill_after_checkpoint(&base, &part, 20, 300);
    // Continued with the other solver: it breaks the same bonds, so the
    // checkpoint's fingerprint leaves the solver out.
    let mut args = base.clone();
    args.extend(["-restart", part.to_str().unwrap(), "-fracture_solver", "direct"]);
    run_ok(1, &args);
    assert_eq!(summary(&part)["fracture"]["solver_used"], "direct");
    let (a, b) = (load(&full, "event"), load(&part, "event"));
    assert_eq!(a.len(), b.len());
    // Displacements and reactions to 1e-6 of their largest (the last
    // reaction is zero to solver tolerance).
    let scale = |i: usize| a.iter().map(|r| r[i].abs()).fold(0.0, f64::max);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x[0], x[3]), (y[0], y[3]), "event and broken count");
        for i in [1, 2] {
            assert!(
                (x[i] - y[i]).abs() <= 1e-6 * scale(i),
                "event {}: column {i}: {} vs {}",
                x[0],
                x[i],
                y[i]
            );
        }
    }
    assert_eq!(broken_order(&full), broken_order(&part));
    let f = &summary(&part)["fracture"];
    assert_eq!(f["first_step"].as_u64().unwrap(), killed_at + 1);
    let e = |d: &Path| summary(d)["fracture"]["dissipated_energy"].as_f64().unwrap();
    assert!((e(&full) / e(&part) - 1.0).abs() < 1e-6);
}

/// A control that is not one, and 'all' with events, are refused naming
/// the option and the key, before anything is written.
#[test]
fn bad_controls_are_refused() {
    let d = out_dir("events_bad");
    // Options, then what the message must name: the key and the value or
    // the control it conflicts with.
    let cases: [(&[&str], [&str; 2]); 3] = [
        (
            &["-fracture_control", "arc_length"],
            ["fracture.control", "arc_length"],
        ),
        (
            &["-fracture_energy", "0.002", "-fracture_policy", "all"],
            ["fracture.policy", "events"],
        ),
        (&["-fracture_solver", "lu"], ["fracture.solver", "lu"]),
    ];
    for (extra, words) in cases {
        let mut args = vec!["-case", "notched_tension"];
        args.extend_from_slice(extra);
        args.extend(["-out", d.to_str().unwrap()]);
        let o = run(1, &args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(
            words.iter().all(|w| stderr(&o).contains(w)),
            "{extra:?}: {}",
            stderr(&o)
        );
        assert!(!d.exists(), "{extra:?}");
    }
    // The load part under a traction: the event rows need a displacement.
    let scene = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/meshes/notched_tension.toml"
    ))
    .unwrap();
    let dir = out_dir("events_traction");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(
        &path,
        scene.replace("on = \"top\"\nuy = 0.01", "on = \"top\"\nty = 1.0"),
    )
    .unwrap();
    let out = dir.join("out");
    let o = run(
        1,
        &[
            "-case",
            path.to_str().unwrap(),
            "-fracture_energy",
            "0.002",
            "-out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("load part 'top'") && stderr(&o).contains("control = steps"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}
