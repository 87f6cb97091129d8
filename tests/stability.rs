//! Hard cases (issue "Hard cases stay numerically stable"): each either
//! works or stops with a diagnosis; one test per case.
mod common;
use common::*;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let d = out_dir(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// nu = 0.4 in plane stress: k_s < 0, yet the matrix stays positive
/// definite; the LDL^T inertia says so (0 negative eigenvalues).
#[test]
fn negative_shear_spring_definite_case_solves() {
    let d = out_dir("stab_nu04_stress");
    run_ok(
        2,
        &[
            "-case",
            "square_hole",
            "-nu",
            "0.4",
            "-bulk",
            "false",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    let s = summary(&d);
    assert!(s["k_s"].as_f64().unwrap() < 0.0);
    assert_eq!(s["negative_eigenvalues"], 0);
    assert_eq!(s["zero_eigenvalues"], 0);
}

/// nu = 0.4 in plane strain (k_s strongly negative): the matrix of this
/// lattice is indefinite; the run says so, exit 3, and writes nothing.
#[test]
fn indefinite_lattice_is_refused_with_a_diagnosis() {
    let d = out_dir("stab_nu04_strain");
    let o = run(
        2,
        &[
            "-case",
            "square_hole",
            "-nu",
            "0.4",
            "-plane",
            "strain",
            "-bulk",
            "false",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    for w in [
        "not positive definite",
        "negative",
        "nu = 0.4",
        "plane strain",
        "structure c",
    ] {
        assert!(e.contains(w), "message lacks '{w}': {e}");
    }
    assert!(!d.join("particles.csv").exists() && !d.join("summary.json").exists());
}

/// The default springs hold nu = 0.49 in plane stress and in plane strain
/// on every structure (no negative spring: a triangle bulk term), and the
/// certificate is independent of the springs' construction: MUMPS LDL^T
/// finds no negative or zero eigenvalue after the boundary conditions.
#[test]
fn default_springs_hold_nu_049_in_both_planes() {
    for plane in ["stress", "strain"] {
        for st in ["a", "b", "c", "d"] {
            let d = out_dir(&format!("stab_049_{plane}_{st}"));
            run_ok(
                1,
                &[
                    "-case",
                    "square_hole",
                    "-nu",
                    "0.49",
                    "-plane",
                    plane,
                    "-structure",
                    st,
                    "-ksp_type",
                    "preonly",
                    "-pc_type",
                    "cholesky",
                    "-pc_factor_mat_solver_type",
                    "mumps",
                    "-out",
                    d.to_str().unwrap(),
                ],
            );
            let s = summary(&d);
            assert!(
                s["k_s"].as_f64().unwrap() >= 0.0,
                "{plane} {st}: k_s = {}",
                s["k_s"]
            );
            assert_eq!(s["negative_eigenvalues"], 0, "{plane} {st}");
            assert_eq!(s["zero_eigenvalues"], 0, "{plane} {st}");
            let nu = s["springs"]["calibration"]["nu_after"].as_f64().unwrap();
            assert!((nu - 0.49).abs() < 1e-3, "{plane} {st}: calibrated nu = {nu}");
        }
    }
}

/// When CG + GAMG fails (here: capped at 2 iterations), the solve is
/// retried with MUMPS, the summary records why, and the answer is the
/// one a normal solve gives.
#[test]
fn failed_iterative_solve_falls_back_to_mumps() {
    let good = out_dir("stab_fb_ref");
    run_ok(
        1,
        &[
            "-case",
            "beam_bending",
            "-out",
            good.to_str().unwrap(),
            "-ksp_rtol",
            "1e-10",
        ],
    );
    let d = out_dir("stab_fb");
    run_ok(
        1,
        &[
            "-case",
            "beam_bending",
            "-ksp_max_it",
            "2",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    let s = summary(&d);
    assert!(
        s["fallback"].as_str().unwrap().contains("DIVERGED_ITS"),
        "{}",
        s["fallback"]
    );
    assert_eq!(s["factor_solver"], "mumps");
    assert!(max_rel_diff(&displacements(&d), &displacements(&good)) < 1e-7);
}

/// If the fallback also fails (the matrix is indefinite), the run exits
/// with both reasons and writes nothing.
#[test]
fn fallback_that_fails_too_stops() {
    let d = out_dir("stab_fb_fail");
    let o = run(
        1,
        &[
            "-case",
            "square_hole",
            "-nu",
            "0.45",
            "-plane",
            "strain",
            "-ksp_type",
            "cg",
            "-pc_type",
            "gamg",
            "-bulk",
            "false",
            "-solver_fallback",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("not positive definite"));
    assert!(!d.join("summary.json").exists());
}

/// A solver the user chose that fails is an error (exit 3, nothing
/// written) that says how to allow the fallback; with -solver_fallback
/// the direct solve takes over; on 1 and 3 ranks.
#[test]
fn a_chosen_solver_that_fails_is_not_replaced_silently() {
    for np in [1, 3] {
        let d = out_dir(&format!("stab_chosen_{np}"));
        let args = [
            "-case",
            "beam_bending",
            "-ksp_type",
            "cg",
            "-pc_type",
            "jacobi",
            "-ksp_max_it",
            "3",
        ];
        let mut a: Vec<&str> = args.to_vec();
        a.extend(["-out", d.to_str().unwrap()]);
        let o = run(np, &a);
        assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
        assert!(
            stderr(&o).contains("DIVERGED_ITS") && stderr(&o).contains("-solver_fallback"),
            "{}",
            stderr(&o)
        );
        assert!(!d.exists(), "a failed run left {}", d.display());
        a.push("-solver_fallback");
        run_ok(np, &a);
        let s = summary(&d);
        assert!(
            s["fallback"].as_str().unwrap().contains("DIVERGED_ITS"),
            "{}",
            s["fallback"]
        );
        assert_eq!(s["factor_solver"], "mumps");
    }
}

/// Perturbations up to 0.45 h (structures c and d) give valid lattices
/// (no coincident particles, no needles: min angle reported) that solve.
#[test]
fn large_perturbations_solve() {
    for s in ["c", "d"] {
        let d = run_case(
            1,
            &format!("stab_p045_{s}"),
            "square_hole",
            &["-structure", s, "-perturbation", "0.45"],
        );
        let j = summary(&d);
        assert_eq!(j["perturbation"], 0.45);
        assert!(
            j["min_angle_deg"].as_f64().unwrap() > 1.0,
            "{s}: {}",
            j["min_angle_deg"]
        );
        assert!(j["true_relative_residual"].as_f64().unwrap() < 1e-7);
        let o = run(
            1,
            &[
                "-case",
                "square_hole",
                "-structure",
                s,
                "-perturbation",
                "0.5",
                "-out",
                d.to_str().unwrap(),
            ],
        );
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("lattice.perturbation"));
    }
}

fn msh(nodes: &[(i64, f64, f64)], tris: &[[i64; 3]], left: &[[i64; 2]]) -> String {
    let mut s = String::from(
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n1 1 \"left\"\n$EndPhysicalNames\n",
    );
    s += "$Entities\n0 1 1 0\n1 0 0 0 0 1 0 1 1 0\n1 0 0 0 1 1 0 0 0\n$EndEntities\n";
    s += &format!("$Nodes\n1 {n} 1 {n}\n2 1 0 {n}\n", n = nodes.len());
    for (t, _, _) in nodes {
        s += &format!("{t}\n");
    }
    for (_, x, y) in nodes {
        s += &format!("{x} {y} 0\n");
    }
    s += &format!(
        "$EndNodes\n$Elements\n2 {} 1 {}\n",
        tris.len() + left.len(),
        tris.len() + left.len()
    );
    s += &format!("1 1 1 {}\n", left.len());
    let mut e = 1;
    for l in left {
        s += &format!("{e} {} {}\n", l[0], l[1]);
        e += 1;
    }
    s += &format!("2 1 2 {}\n", tris.len());
    for t in tris {
        s += &format!("{e} {} {} {}\n", t[0], t[1], t[2]);
        e += 1;
    }
    s + "$EndElements\n"
}

fn run_mesh(dir: &Path, mesh: &str) -> std::process::Output {
    std::fs::write(dir.join("m.msh"), mesh).unwrap();
    std::fs::write(
        dir.join("s.toml"),
        "name = \"m\"\n[material]\nE = 1.0\nnu = 0.2\n[lattice]\nh = 1.0\n[geometry]\nmesh = \"m.msh\"\n[[bc]]\non = \"left\"\nux = 0.0\nuy = 0.0\n",
    )
    .unwrap();
    run(
        1,
        &[
            "-case",
            dir.join("s.toml").to_str().unwrap(),
            "-out",
            dir.join("o").to_str().unwrap(),
        ],
    )
}

const SQ: [(i64, f64, f64); 4] = [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (4, 0.0, 1.0)];

#[test]
fn coincident_particles_are_named() {
    let d = scratch("stab_dup");
    let mut nodes = SQ.to_vec();
    nodes.push((5, 1.0, 1.0));
    let o = run_mesh(&d, &msh(&nodes, &[[1, 2, 3], [1, 5, 4]], &[[4, 1]]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("coincide") && stderr(&o).contains("(1, 1)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn zero_area_triangle_is_named() {
    let d = scratch("stab_zero_area");
    let mut nodes = SQ.to_vec();
    nodes.push((5, 2.0, 0.0));
    // 1-2-5 are collinear.
    let o = run_mesh(&d, &msh(&nodes, &[[1, 2, 3], [1, 3, 4], [1, 2, 5]], &[[4, 1]]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("zero area"), "{}", stderr(&o));
}

#[test]
fn isolated_particle_is_named() {
    let d = scratch("stab_isolated");
    let mut nodes = SQ.to_vec();
    nodes.push((9, 5.0, 5.0));
    let o = run_mesh(&d, &msh(&nodes, &[[1, 2, 3], [1, 3, 4]], &[[4, 1]]));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("no triangle") && stderr(&o).contains('9'),
        "{}",
        stderr(&o)
    );
}

/// Two squares that share nothing: the supported one is fine, the other
/// floats; the run stops before assembly naming the piece.
#[test]
fn lattice_in_pieces_is_refused() {
    let d = scratch("stab_pieces");
    let mut nodes = SQ.to_vec();
    nodes.extend([(5, 3.0, 0.0), (6, 4.0, 0.0), (7, 4.0, 1.0), (8, 3.0, 1.0)]);
    let o = run_mesh(
        &d,
        &msh(&nodes, &[[1, 2, 3], [1, 3, 4], [5, 6, 7], [5, 7, 8]], &[[4, 1]]),
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    // The lattice's topology check finds the pieces before the supports
    // are looked at.
    assert!(e.contains("2 pieces") && e.contains("share no edge"), "{e}");
}

#[test]
fn fracture_limit_must_be_positive() {
    let d = out_dir("stab_gamma");
    let o = run(
        1,
        &[
            "-case",
            "notched_tension",
            "-gamma_t",
            "-1e-4",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("fracture.gamma_t"), "{}", stderr(&o));
}

#[test]
fn near_coincident_particles_are_named() {
    let d = scratch("stab_near_dup");
    let mut nodes = SQ.to_vec();
    // Inside the square: just outside, its slivers would fold the mesh.
    nodes.push((5, 1.0 - 1e-9, 1.0 - 1e-9));
    let o = run_mesh(
        &d,
        &msh(&nodes, &[[1, 2, 5], [2, 3, 5], [1, 5, 4], [5, 3, 4]], &[[4, 1]]),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("near-coincident") && stderr(&o).contains("nodes 3 and 5"),
        "{}",
        stderr(&o)
    );
}
