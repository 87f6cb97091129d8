//! The fracture-energy criterion (issue "Fracture that converges with h").
//!
//! - Cutting a straight line through a lattice costs G_f per unit length:
//!   the bonds the line crosses hold sum e_b = G_f t L (docs/FRACTURE_ENERGY.md
//!   derives e_b). The expected values are from the geometry alone: 1 for
//!   bonds spread evenly over directions, and for the regular lattice b
//!   (pi / 2)(sqrt 3 / 3) = 0.9069 along its rows and (pi / 2)(2 / 3) =
//!   1.0472 across them.
//! - The peak load of notched_tension with -fracture_energy does not depend
//!   on h and meets the LEFM estimate of the same plate, whose energy release
//!   rate comes from independent P2 FEM solutions (compliance method).
mod common;
use common::*;
use dlsm_petsc::lattice::geometry::{Domain, Rect};
use dlsm_petsc::lattice::{Lattice, Structure};
use dlsm_petsc::physics::fracture::bond_fracture_energy;

/// sum e_b / (G_f t L) over the bonds crossing the segment from `a` to `b`
/// (G_f = t = 1).
fn strip(l: &Lattice, shares: &[f64], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    let side = |p: [f64; 2]| dx * (p[1] - a[1]) - dy * (p[0] - a[0]);
    let mut sum = 0.0;
    for (k, bond) in l.bonds.iter().enumerate() {
        let (p, q) = (l.points[bond.i as usize], l.points[bond.j as usize]);
        let (sp, sq) = (side(p), side(q));
        // Half-open: a particle on the line counts as on its positive side.
        if (sp < 0.0) == (sq < 0.0) {
            continue;
        }
        // Where along the segment the bond crosses its line.
        let t = sp / (sp - sq);
        let x = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
        let s = ((x[0] - a[0]) * dx + (x[1] - a[1]) * dy) / (len * len);
        if (0.0..1.0).contains(&s) {
            let lb = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            sum += bond_fracture_energy(1.0, 1.0, shares[k], lb);
        }
    }
    sum / len
}

/// Straight cuts through the middle of a plate of 120 h (away from its
/// edges), averaged over 9 parallel lines 4.37 h apart, in three directions.
/// The lines start 0.31 h off 40 h so that none runs along a row of the
/// regular lattices (rows 120 / 138 h apart: row 46 is at y = 40): a line
/// through a row of perturbed particles (d) crosses that row's own bonds at
/// random, which is not the crossing of a crack between rows.
#[test]
fn a_straight_cut_costs_the_fracture_energy() {
    let h = 1.0;
    let side = 120.0;
    let dom = Domain {
        outer: Rect::from_array([0.0, 0.0, side, side]),
        holes: vec![],
        notches: vec![],
    };
    for st in [Structure::A, Structure::B, Structure::C, Structure::D] {
        let l = Lattice::generate_with(&dom, h, st, 1, 0.2).unwrap();
        let shares = l.bond_areas();
        let mean = |f: &dyn Fn(f64) -> ([f64; 2], [f64; 2])| -> f64 {
            (0..9)
                .map(|k| {
                    let (a, b) = f(40.31 + 4.37 * k as f64);
                    strip(&l, &shares, a, b)
                })
                .sum::<f64>()
                / 9.0
        };
        let horizontal = mean(&|c| ([20.0, c], [100.0, c]));
        let vertical = mean(&|c| ([c, 20.0], [c, 100.0]));
        let diagonal = mean(&|c| ([c - 20.0, c - 40.0], [c + 30.0, c + 10.0]));
        println!("{st:?}: horizontal {horizontal:.4} vertical {vertical:.4} diagonal {diagonal:.4}");
        // The three directions of the regular lattice, crossed along a row
        // (two of them, at 30 degrees to the normal) and across the rows.
        let along = std::f64::consts::FRAC_PI_2 * 3f64.sqrt() / 3.0;
        let across = std::f64::consts::FRAC_PI_2 * 2.0 / 3.0;
        let (want_h, want_v, tol) = match st {
            // Regular: exact values of the three bond directions, to the
            // lattice's shape (rows and columns fitted to the plate: its
            // triangles are 0.4 % taller than equilateral here).
            Structure::B => (along, across, 0.005),
            // Perturbed regular: the same bonds (topology) as b, so the same
            // crossings, to the perturbation's scatter.
            Structure::D => (along, across, 0.02),
            // Poisson-disc sets: isotropic to their sampling scatter.
            _ => (1.0, 1.0, 0.03),
        };
        for (what, got, want) in [("horizontal", horizontal, want_h), ("vertical", vertical, want_v)] {
            assert!(
                (got / want - 1.0).abs() < tol,
                "{st:?} {what} cut: sum e_b / (G_f L) = {got}, expected {want} within {tol}"
            );
        }
        if matches!(st, Structure::A | Structure::C) {
            assert!((diagonal - 1.0).abs() < tol, "{st:?} diagonal cut: {diagonal}");
        }
    }
}

/// The plate's LEFM peak load for G_f (MN): from the energy release rate of
/// the scene's own geometry (clamped grips, a notch 0.02 wide), by P2 FEM
/// strain energies at fixed top displacement for notches 0.19, 0.20, 0.21
/// long (G = -dU/da / t, central difference; U and G grow with u^2 and the
/// reaction is 2 U / u, so the load at G = G_f is (2 U / u) sqrt(G_f / G)).
fn lefm_peak(g_f: f64, e: f64) -> f64 {
    let scene = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/meshes/notched_tension.toml"
    ))
    .unwrap();
    let start = scene.find("[fracture]").unwrap();
    let end = scene.find("[material]").unwrap();
    let elastic = format!("{}{}", &scene[..start], &scene[end..]).replace("effects = [\"fracture\"]\n", "");
    let energy = |a: f64| -> f64 {
        let d = out_dir(&format!("lefm_{a}"));
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join("scene.toml");
        std::fs::write(
            &path,
            elastic.replace(
                "rect = [0.0, 0.49, 0.2, 0.51]",
                &format!("rect = [0.0, 0.49, {a}, 0.51]"),
            ),
        )
        .unwrap();
        let out = d.join("out");
        let e = e.to_string();
        run_ok(
            2,
            &[
                "-case",
                path.to_str().unwrap(),
                "-model",
                "fem2",
                "-fem_h",
                "0.01",
                "-E",
                &e,
                "-ksp_rtol",
                "1e-11",
                "-out",
                out.to_str().unwrap(),
            ],
        );
        summary(&out)["strain_energy"].as_f64().unwrap()
    };
    let (um, uc, up) = (energy(0.19), energy(0.2), energy(0.21));
    let g = -(up - um) / 0.02;
    2.0 * uc / 0.01 * (g_f / g).sqrt()
}

/// G_f = 0.004 MPa m, E = 2e3 MPa (not the values the study uses): the
/// peak at h = 0.02 and 0.01 within 5 % of each other (the gamma_t criterion
/// gives 4.8 and 6.9 MN, docs/FRACTURE_ENERGY.md) and within 10 % of the
/// LEFM load (the lattice's toughness factor is measured on a patch, not on
/// this plate: the agreement is a prediction). The plate cracks through.
#[test]
fn peak_load_converges_to_lefm() {
    let (g_f, e) = (0.004, 2.0e3);
    let f_lefm = lefm_peak(g_f, e);
    let mut peaks = Vec::new();
    for h in ["0.02", "0.01"] {
        let d = out_dir(&format!("gf_peak_{h}"));
        run_ok(
            2,
            &[
                "-case",
                "notched_tension",
                "-fracture_energy",
                &g_f.to_string(),
                "-E",
                &e.to_string(),
                "-h",
                h,
                "-out",
                d.to_str().unwrap(),
            ],
        );
        let f = &summary(&d)["fracture"];
        let peak = f["peak_reaction"].as_f64().unwrap();
        let last = f["final_reaction"].as_f64().unwrap();
        assert!(
            last.abs() < 0.01 * peak,
            "h = {h}: final reaction {last} vs peak {peak}: not cracked through"
        );
        assert_eq!(f["criterion"], "energy");
        let factor = f["toughness"]["factor"].as_f64().unwrap();
        assert!(factor > 1.0 && factor < 4.0, "toughness factor {factor}");
        println!("h = {h}: peak {peak} MN, LEFM {f_lefm} MN, toughness factor {factor}");
        assert!(
            (peak / f_lefm - 1.0).abs() < 0.10,
            "h = {h}: peak {peak} MN against LEFM {f_lefm} MN"
        );
        peaks.push(peak);
    }
    assert!(
        (peaks[1] / peaks[0] - 1.0).abs() < 0.05,
        "peaks {peaks:?} differ by more than 5 %"
    );
}

/// One criterion at a time: both options, or both scene keys, are refused
/// with the names, before anything runs.
#[test]
fn two_criteria_are_refused() {
    let d = out_dir("gf_both");
    let o = run(
        1,
        &[
            "-case",
            "notched_tension",
            "-gamma_t",
            "3e-4",
            "-fracture_energy",
            "0.002",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("-gamma_t") && stderr(&o).contains("-fracture_energy"),
        "{}",
        stderr(&o)
    );
    assert!(!d.exists(), "nothing may be written");
    let scene = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/meshes/notched_tension.toml"
    ))
    .unwrap();
    let dir = out_dir("gf_both_scene");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(
        &path,
        scene.replace("gamma_t = 0.0003", "gamma_t = 0.0003\nfracture_energy = 0.002"),
    )
    .unwrap();
    let o = run(
        1,
        &[
            "-case",
            path.to_str().unwrap(),
            "-out",
            dir.join("out").to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("fracture.fracture_energy"), "{}", stderr(&o));
    // -gamma_t on the command line picks the paper's criterion over the
    // scene's energy.
    let energy_scene = dir.join("energy.toml");
    std::fs::write(
        &energy_scene,
        scene.replace("gamma_t = 0.0003", "fracture_energy = 0.002"),
    )
    .unwrap();
    let out = dir.join("paper");
    run_ok(
        1,
        &[
            "-case",
            energy_scene.to_str().unwrap(),
            "-gamma_t",
            "3e-4",
            "-fracture_steps",
            "5",
            "-out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(summary(&out)["fracture"]["criterion"], "stretch");
}

/// The energy criterion's run (toughness patch included) breaks the same
/// bonds in the same order on 1 and 3 ranks; the peak agrees to solver
/// tolerance (the patch's solves stop at rtol 1e-10, the run's at 1e-10).
#[test]
fn same_cracks_on_one_and_three_ranks() {
    let mut runs = Vec::new();
    for np in [1, 3] {
        let d = out_dir(&format!("gf_ranks_{np}"));
        run_ok(
            np,
            &[
                "-case",
                "notched_tension",
                "-fracture_energy",
                "0.002",
                "-out",
                d.to_str().unwrap(),
            ],
        );
        runs.push(summary(&d)["fracture"].clone());
    }
    assert_eq!(runs[0]["broken_order"], runs[1]["broken_order"]);
    let (a, b) = (
        runs[0]["peak_reaction"].as_f64().unwrap(),
        runs[1]["peak_reaction"].as_f64().unwrap(),
    );
    assert!((a / b - 1.0).abs() < 1e-6, "peak {a} on 1 rank, {b} on 3");
}
