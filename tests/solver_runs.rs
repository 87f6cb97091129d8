//! End-to-end runs of the binary on the scenes of docs/SCENES.md.
//!
//! - np = 1 and np = 2 agree to solver tolerance (rank-count invariance);
//! - CG + GAMG and MUMPS agree;
//! - outputs are complete, preallocation exact (no mallocs), and the
//!   solution satisfies Clapeyron's theorem f.u = 2 U (zero prescribed
//!   displacements), an independent check on assembly, loads and energy.
//!
//! Tolerance: runs use -ksp_rtol 1e-10 (true residual, unpreconditioned
//! norm); with condition numbers below ~1e4 at these sizes the displacement
//! error stays below 1e-6 of max |u|.
mod common;
use common::*;

/// The stages every elastic run times (summary.json `wall_seconds`).
const STAGES: [&str; 7] = [
    "lattice",
    "triangulation",
    "partition",
    "assembly",
    "solver_setup",
    "solve",
    "output",
];

fn solve(case: &str, np: usize, tag: &str, extra: &[&str]) -> std::path::PathBuf {
    let dir = out_dir(&format!("{case}_{tag}_np{np}"));
    let mut args = vec!["-case", case, "-out", dir.to_str().unwrap(), "-ksp_rtol", "1e-10"];
    args.extend_from_slice(extra);
    run_ok(np, &args);
    dir
}

#[test]
fn beam_and_square_hole_same_on_one_and_two_ranks() {
    for case in ["beam_bending", "square_hole"] {
        let d1 = solve(case, 1, "ranks", &[]);
        let d2 = solve(case, 2, "ranks", &[]);
        let diff = max_rel_diff(&displacements(&d2), &displacements(&d1));
        assert!(diff < 1e-6, "{case}: np=2 vs np=1 differ by {diff:e}");
        // The lattice itself (smoothing split over the ranks) is bit-identical.
        assert!(
            coordinates(&d1) == coordinates(&d2),
            "{case}: particles differ between np=1 and np=2"
        );
        let (s1, s2) = (summary(&d1), summary(&d2));
        assert_eq!(s1["n_particles"], s2["n_particles"]);
        assert_eq!(s2["ranks"], 2);
        for s in [&s1, &s2] {
            assert_eq!(s["assembly_mallocs"], 0.0, "{case}: preallocation must be exact");
            assert_eq!(s["ksp_type"], "cg");
            assert_eq!(s["pc_type"], "gamg");
            assert!(s["true_relative_residual"].as_f64().unwrap() < 1e-9);
            let e = s["strain_energy"].as_f64().unwrap();
            let w = s["external_work"].as_f64().unwrap();
            assert!(
                (w - 2.0 * e).abs() < 1e-8 * w.abs(),
                "{case}: Clapeyron f.u = {w} vs 2U = {}",
                2.0 * e
            );
            let n = s["n_bonds"].as_u64().unwrap();
            assert_eq!(s["n_type1"].as_u64().unwrap() + s["n_type2"].as_u64().unwrap(), n);
        }
    }
}

/// The triangulation shared by the ranks (issue 16, stage 1 of
/// docs/DISTRIBUTED_PLAN.md: each rank triangulates its slab plus a band,
/// keeps the triangles it proves are the whole set's, and the ranks gather
/// them) gives the same lattice as one rank: the fingerprint over
/// particles, triangles and bonds with their stencils, in their global
/// order, is equal on 1, 2 and 3 ranks, and the work was split on 2 and 3.
#[test]
fn triangulation_split_over_ranks_gives_the_same_lattice() {
    for case in ["beam_bending", "square_hole", "notched_tension"] {
        let s = [1, 2, 3].map(|np| summary(&solve(case, np, "split", &[])));
        assert_eq!(
            s[0]["triangulation_split"], false,
            "{case}: one rank has nothing to split"
        );
        let f = s[0]["lattice_fingerprint"].as_str().unwrap().to_string();
        assert_eq!(f.len(), 16, "{case}: {f}");
        // Counted heap bytes of the project's own data (summary.json
        // project_bytes): at least the particles' coordinates (16 B each)
        // on every rank; after assembly a rank keeps only its own bonds, so
        // the largest rank's share falls with the ranks (measured on
        // square_hole at 3.4e4 particles: 270, 155, 113 B per particle on 1,
        // 2, 3 ranks; the set-up itself, 315 B, is still replicated).
        // Elastic runs only (notched_tension is a fracture run).
        if case != "notched_tension" {
            let n = s[0]["n_particles"].as_f64().unwrap();
            let bytes = |k: usize, when: &str| s[k]["project_bytes"][when]["max_rank"].as_f64().unwrap();
            for k in 0..3 {
                assert!(
                    bytes(k, "set_up") >= 16.0 * n,
                    "{case}: {} B counted",
                    bytes(k, "set_up")
                );
            }
            assert!(
                bytes(2, "after_assembly") < 0.6 * bytes(0, "after_assembly"),
                "{case}: after assembly, 3 ranks' largest {} against 1 rank's {}",
                bytes(2, "after_assembly"),
                bytes(0, "after_assembly")
            );
        }
        for (k, np) in [(1, 2), (2, 3)] {
            assert_eq!(s[k]["triangulation_split"], true, "{case}, {np} ranks: not split");
            assert_eq!(
                s[k]["lattice_fingerprint"], s[0]["lattice_fingerprint"],
                "{case}, {np} ranks"
            );
            assert_eq!(s[k]["n_triangles"], s[0]["n_triangles"], "{case}, {np} ranks");
        }
    }
}

#[test]
fn gamg_and_mumps_agree() {
    let d_it = solve("beam_bending", 2, "gamg", &[]);
    let d_lu = solve(
        "beam_bending",
        2,
        "mumps",
        &[
            "-ksp_type",
            "preonly",
            "-pc_type",
            "lu",
            "-pc_factor_mat_solver_type",
            "mumps",
        ],
    );
    let s = summary(&d_lu);
    assert_eq!(s["pc_type"], "lu");
    assert_eq!(s["factor_solver"], "mumps");
    let diff = max_rel_diff(&displacements(&d_it), &displacements(&d_lu));
    assert!(diff < 1e-6, "GAMG vs MUMPS: {diff:e}");
}

/// The default at nu = 0.4 (plane stress, beyond 1/3): no negative spring,
/// a triangle bulk term instead, and CG + GAMG solves it.
#[test]
fn bulk_term_keeps_shear_springs_positive() {
    let d = solve("square_hole", 2, "nu04_bulk", &["-nu", "0.4"]);
    let s = summary(&d);
    assert!(s["k_s"].as_f64().unwrap() >= 0.0, "{}", s["k_s"]);
    assert!(s["springs"]["kappa"].as_f64().unwrap() > 0.0);
    assert_eq!(s["strategy"], "cg_gamg");
    assert_eq!(s["converged_reason"], "CONVERGED_RTOL");
}

#[test]
fn negative_shear_spring_selects_direct_solver() {
    let d = solve("square_hole", 2, "nu04", &["-nu", "0.4", "-bulk", "false"]);
    let s = summary(&d);
    assert!(s["k_s"].as_f64().unwrap() < 0.0);
    assert_eq!(s["strategy"], "mumps_cholesky");
    assert_eq!(s["factor_solver"], "mumps");
    assert!(s["true_relative_residual"].as_f64().unwrap() < 1e-10);
}

#[test]
fn outputs_are_complete() {
    let d = solve("square_hole", 2, "outputs", &[]);
    let s = summary(&d);
    for key in [
        "case",
        "model",
        "plane",
        "E",
        "nu",
        "h",
        "structure",
        "seed",
        "n_particles",
        "n_bonds",
        "n_type1",
        "n_type2",
        "alpha",
        "k_n",
        "k_s",
        "ranks",
        "ksp_type",
        "pc_type",
        "iterations",
        "residual_norm",
        "converged_reason",
        "strain_energy",
    ] {
        assert!(!s[key].is_null(), "summary.json lacks {key}");
    }
    for stage in STAGES {
        assert!(
            s["wall_seconds"][stage].as_f64().unwrap() >= 0.0,
            "no time for {stage}"
        );
    }
    let n = s["n_particles"].as_u64().unwrap() as usize;
    assert_eq!(displacements(&d).len(), n);
    // Output lines are ordered along the part and lie on it.
    let (h, rows) = read_csv(&d.join("line_hole_top.csv"));
    assert_eq!(h, ["x", "y", "ux", "uy"]);
    assert!(rows.len() >= 10);
    assert!(rows.windows(2).all(|w| w[0][0] < w[1][0]));
    assert!(rows.iter().all(|r| r[1] == 70.0 && (30.0..=70.0).contains(&r[0])));
    // Compression: the top of the hole moves down.
    assert!(rows.iter().all(|r| r[3] < 0.0));
    check_pieces(&d, 2, n, s["n_bonds"].as_u64().unwrap() as usize);
    // No temporary files left behind.
    assert!(std::fs::read_dir(&d).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .ends_with(".tmp")));
}

/// The paper's supports variant and CLSM run; CLSM differs from DLSM by far
/// more than solver tolerance (the paper's point: Table 1).
#[test]
fn paper_supports_and_clsm_run() {
    let d = solve("beam_bending", 1, "paper", &["-supports", "paper", "-nu", "0.1"]);
    assert_eq!(summary(&d)["supports"], "paper");
    let c = solve(
        "beam_bending",
        1,
        "paper_clsm",
        &["-supports", "paper", "-nu", "0.1", "-model", "clsm"],
    );
    assert_eq!(summary(&c)["model"], "clsm");
    let diff = max_rel_diff(&displacements(&c), &displacements(&d));
    assert!(diff > 0.3, "CLSM vs DLSM at nu = 0.1 differ by only {diff}");
}

/// result.pvtu names one piece per rank; the pieces' owned (non-ghost)
/// points are every particle once, their bonds every bond once, and each
/// point's displacement is the one in particles.csv.
fn check_pieces(d: &std::path::Path, ranks: usize, n: usize, n_bonds: usize) {
    let pvtu = std::fs::read_to_string(d.join("result.pvtu")).unwrap();
    assert!(pvtu.contains("normal_force") && pvtu.contains("bond_type"));
    let u = displacements(d);
    let mut seen = vec![0usize; n];
    let mut bonds = 0;
    for r in 0..ranks {
        let name = format!("result_{r}.vtu");
        assert!(
            pvtu.contains(&format!("<Piece Source=\"{name}\"/>")),
            "{name} not in result.pvtu"
        );
        let p = read_binary_vtu(&d.join(&name));
        let (ids, ghost, disp) = (
            &p.arrays["particle_id"],
            &p.arrays["vtkGhostType"],
            &p.arrays["displacement"],
        );
        assert_eq!(ids.len(), p.n_points);
        assert_eq!(p.arrays["Points"].len(), 3 * p.n_points);
        assert_eq!(p.arrays["normal_force"].len(), p.n_cells);
        for k in 0..p.n_points {
            let id = ids[k] as usize;
            if ghost[k] == 0.0 {
                seen[id] += 1;
            }
            assert_eq!([disp[3 * k], disp[3 * k + 1]], u[id], "{name}: particle {id}");
        }
        bonds += p.n_cells;
    }
    assert!(!pvtu.contains(&format!("result_{ranks}.vtu")));
    assert!(
        seen.iter().all(|&c| c == 1),
        "every particle is owned by exactly one piece"
    );
    assert_eq!(bonds, n_bonds);
}

/// One rank writes one piece; memory is reported after every stage.
#[test]
fn one_rank_writes_one_piece() {
    let d = solve("beam_bending", 1, "pieces", &[]);
    let s = summary(&d);
    let n = s["n_particles"].as_u64().unwrap() as usize;
    check_pieces(&d, 1, n, s["n_bonds"].as_u64().unwrap() as usize);
    for stage in STAGES {
        let m = &s["peak_rss_bytes_after_stage"][stage];
        assert!(
            m["total"].as_u64().unwrap() >= m["max_rank"].as_u64().unwrap(),
            "{stage}: {m}"
        );
        assert!(m["max_rank"].as_u64().unwrap() > 0, "{stage}");
    }
}

/// summary.json says how it was made: program, revision, argv, date, host,
/// ranks, libraries, the scene file's hash and the resolved scene; the rtol
/// the solver ran with (-ksp_rtol over the scene's); counts as integers;
/// every option with where it came from (command line, PETSC_OPTIONS, an
/// options file, the program's own solver defaults); METIS's version (that
/// of Debian's libmetis-dev header, read here apart); the units.
#[test]
fn summary_records_provenance_and_what_was_used() {
    let d = out_dir("provenance");
    let file = d.with_file_name("provenance_options.txt");
    std::fs::write(&file, "-ksp_converged_reason\n").unwrap();
    let o = command(2, &[])
        .args([
            "-case",
            "square_hole",
            "-ksp_rtol",
            "1e-3",
            "-options_file",
            file.to_str().unwrap(),
            "-out",
            d.to_str().unwrap(),
        ])
        .env("PETSC_OPTIONS", "-ksp_monitor_short")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&d);
    let p = &s["provenance"];
    assert_eq!(p["program"], "dlsm-petsc");
    assert_eq!(p["version"], env!("CARGO_PKG_VERSION"));
    assert!(p["revision"].as_str().is_some_and(|r| !r.is_empty()), "{p}");
    assert!(
        p["argv"].as_array().unwrap().iter().any(|a| a == "-ksp_rtol"),
        "{p}"
    );
    assert!(p["date_utc"].as_str().unwrap().ends_with('Z'), "{p}");
    assert_eq!(p["ranks"], 2);
    assert!(p["petsc"].as_str().unwrap().contains("3.18"), "{p}");
    assert_eq!(p["scene_file_fnv1a64"].as_str().unwrap().len(), 16);
    assert!(p["resolved_scene"].as_str().unwrap().contains("square_hole"));
    assert_eq!(s["rtol"], 1e-3);
    assert!(
        s["matrix_nonzeros"].is_u64() && s["assembly_mallocs"].is_u64(),
        "{s}"
    );
    let opts = &p["options"];
    for (name, value, from) in [
        ("-ksp_rtol", Some("1e-3"), "command line"),
        ("-ksp_monitor_short", None, "PETSC_OPTIONS"),
        ("-ksp_converged_reason", None, "options file"),
        ("-mg_levels_ksp_type", Some("chebyshev"), "program"),
    ] {
        assert_eq!(opts[name]["from"], from, "{name}: {opts}");
        assert_eq!(opts[name]["value"].as_str(), value, "{name}: {opts}");
    }
    let header = std::fs::read_to_string("/usr/include/metis.h").unwrap();
    let field = |n: &str| {
        header
            .lines()
            .find(|l| l.starts_with(&format!("#define {n} ")))
            .unwrap()
            .split_whitespace()
            .nth(2)
            .unwrap()
            .to_string()
    };
    let metis = format!(
        "{}.{}.{}",
        field("METIS_VER_MAJOR"),
        field("METIS_VER_MINOR"),
        field("METIS_VER_SUBMINOR")
    );
    assert_eq!(p["metis"], metis.as_str());
    assert!(s["units"].as_str().unwrap().contains("MPa"));
}
