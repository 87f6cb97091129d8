//! FEM P1 / P2 (the references the lattice is measured against).
mod common;
use common::*;
use std::path::Path;

fn nodes(dir: &Path) -> Vec<[f64; 4]> {
    let (h, rows) = read_csv(&dir.join("nodes.csv"));
    assert_eq!(h, ["id", "x", "y", "ux", "uy"]);
    rows.iter().map(|r| [r[1], r[2], r[3], r[4]]).collect()
}

/// Patch test: uniform tension (tests/scenes/tension.toml) has the linear
/// exact solution u_x = x / E, u_y = -nu y / E; P1 and P2 reproduce it to
/// solver tolerance (rtol 1e-12 here) at every node.
#[test]
fn p1_and_p2_pass_the_patch_test() {
    for order in ["fem1", "fem2"] {
        let d = out_dir(&format!("fem_patch_{order}"));
        run_ok(
            1,
            &[
                "-case",
                "tests/scenes/tension.toml",
                "-model",
                order,
                "-fem_h",
                "2",
                "-out",
                d.to_str().unwrap(),
                "-ksp_rtol",
                "1e-12",
            ],
        );
        for n in nodes(&d) {
            let (ex, ey) = (n[0] / 1000.0, -0.2 * n[1] / 1000.0);
            assert!(
                (n[2] - ex).abs() < 1e-9 * 0.04 && (n[3] - ey).abs() < 1e-9 * 0.04,
                "{order} at {:?}",
                n
            );
        }
    }
}

/// Convergence on the Timoshenko-Goodier cantilever (cantilever_exact,
/// exact field from docs/SCENES.md): Err at the nodes for h = 3 and 1.5. The
/// exact field is cubic, so P2 is not exact; expected orders: 2 for P1 and
/// at least 3 for P2 in the max norm at nodes (measured: P1 ratio 4.07,
/// P2 ratio 13.0). Bands: P1 ratio in [3.2, 5], P2 ratio > 6.
#[test]
fn fem_converges_on_the_exact_cantilever() {
    let exact = |x: f64, y: f64| {
        let (p, e, nu, l, dd) = (-1000.0, 3e7, 0.3, 48.0, 12.0);
        let i = dd * dd * dd / 12.0;
        [
            -p * y / (6.0 * e * i) * ((6.0 * l - 3.0 * x) * x + (2.0 + nu) * (y * y - dd * dd / 4.0)),
            p / (6.0 * e * i)
                * (3.0 * nu * y * y * (l - x) + (4.0 + 5.0 * nu) * dd * dd * x / 4.0 + (3.0 * l - x) * x * x),
        ]
    };
    let err = |order: &str, h: &str| {
        let d = out_dir(&format!("fem_cant_{order}_{h}"));
        run_ok(
            1,
            &[
                "-case",
                "cantilever_exact",
                "-model",
                order,
                "-fem_h",
                h,
                "-out",
                d.to_str().unwrap(),
                "-ksp_rtol",
                "1e-12",
            ],
        );
        let ns = nodes(&d);
        let pts: Vec<[f64; 2]> = ns.iter().map(|n| [n[0], n[1]]).collect();
        let u: Vec<[f64; 2]> = ns.iter().map(|n| [n[2], n[3]]).collect();
        let r: Vec<[f64; 2]> = pts.iter().map(|p| exact(p[0], p[1])).collect();
        max_rel_diff(&u, &r)
    };
    let (p1a, p1b) = (err("fem1", "3"), err("fem1", "1.5"));
    let (p2a, p2b) = (err("fem2", "3"), err("fem2", "1.5"));
    println!(
        "P1: {p1a:.3e} -> {p1b:.3e} (ratio {:.2}); P2: {p2a:.3e} -> {p2b:.3e} (ratio {:.2})",
        p1a / p1b,
        p2a / p2b
    );
    assert!((3.2..=5.0).contains(&(p1a / p1b)), "P1 ratio {}", p1a / p1b);
    assert!(p2a / p2b > 6.0, "P2 ratio {}", p2a / p2b);
    assert!(p2b < 2e-5, "P2 at h = 1.5: {p2b}");
}

/// A lattice run measured against a P2 reference (square_hole, h = 2,
/// structure c, paper springs): Err lands where an independent
/// implementation measured it (about 5.6 %); band [3 %, 8 %]. The errors
/// along the output lines are reported too.
#[test]
fn lattice_error_against_fem_reference() {
    let r = out_dir("fem_ref_square_hole");
    run_ok(
        2,
        &[
            "-case",
            "square_hole",
            "-model",
            "fem2",
            "-fem_h",
            "1",
            "-out",
            r.to_str().unwrap(),
        ],
    );
    let d = out_dir("dlsm_vs_ref");
    let refp = r.join("fem_solution.json");
    run_ok(
        1,
        &[
            "-case",
            "square_hole",
            "-springs",
            "paper",
            "-calibrate",
            "0",
            "-reference",
            refp.to_str().unwrap(),
            "-out",
            d.to_str().unwrap(),
        ],
    );
    let s = summary(&d);
    let e = s["err_vs_reference"].as_f64().unwrap();
    assert!((0.03..=0.08).contains(&e), "Err = {e}");
    assert!(s["err_rms_vs_reference"].as_f64().unwrap() < e);
    assert!(s["err_lines_vs_reference"]["hole_top"]["err"].as_f64().is_some());
    assert_eq!(s["reference_points_outside_mesh"], 0);
    assert!(s["reference"].as_str().unwrap().contains("fem2"));
}

/// The P2 tip deflection of the cantilever against the closed form
/// u_y(L, 0) = P L (D^2 (4 + 5 nu) + 8 L^2) / (2 D^3 E) = -0.0089 (docs/SCENES.md);
/// tolerance 1e-4 relative (P2 at h = 1.5 is at 5e-6 in the max norm).
#[test]
fn p2_tip_deflection_matches_closed_form() {
    let d = out_dir("fem_tip");
    run_ok(
        1,
        &[
            "-case",
            "cantilever_exact",
            "-model",
            "fem2",
            "-fem_h",
            "1.5",
            "-out",
            d.to_str().unwrap(),
            "-ksp_rtol",
            "1e-12",
        ],
    );
    let tip = nodes(&d)
        .into_iter()
        .find(|n| n[0] == 48.0 && n[1].abs() < 1e-12)
        .expect("a node at (48, 0)");
    let (p, e, nu, l, dd) = (-1000.0f64, 3e7f64, 0.3f64, 48.0f64, 12.0f64);
    let exact = p * l * (dd * dd * (4.0 + 5.0 * nu) + 8.0 * l * l) / (2.0 * dd.powi(3) * e);
    assert!((exact + 0.0089).abs() < 1e-6, "closed form {exact}");
    assert!(
        (tip[3] / exact - 1.0).abs() < 1e-4,
        "tip u_y {} vs {exact}",
        tip[3]
    );
}
