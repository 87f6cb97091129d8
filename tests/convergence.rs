//! The default springs converge with h on the exact cantilever.
//!
//! Reference: the Timoshenko-Goodier cantilever (scene cantilever_exact: L =
//! 48, D = 12, E = 3e7, nu = 0.3, plane stress, its exact displacements on
//! x = 0 and its parabolic shear on x = L), so Err = max |u - u_exact| /
//! max |u_exact| needs no numerical reference. Goal: on every structure the
//! error at h = D/64 is below the error at h = D/16 (measured: a 0.74 ->
//! 0.20 %, b 0.17 -> 0.04 %, c 1.37 -> 0.13 %, d 0.66 -> 0.06 %), and at most
//! 0.5 % at D/64.

mod common;
use common::*;

#[test]
fn cantilever_error_falls_with_h_on_every_structure() {
    let d = 12.0f64;
    for st in ["a", "b", "c", "d"] {
        let err = |n: f64| {
            let h = (d / n).to_string();
            let dir = run_case(
                1,
                &format!("conv_cantilever_{st}_{n}"),
                "cantilever_exact",
                &["-structure", st, "-h", &h],
            );
            summary(&dir)["err_vs_reference"].as_f64().unwrap()
        };
        let (coarse, fine) = (err(16.0), err(64.0));
        println!(
            "structure {st}: Err {:.3} % at D/16, {:.3} % at D/64",
            100.0 * coarse,
            100.0 * fine
        );
        assert!(
            fine < coarse,
            "structure {st}: Err {fine} at D/64 not below {coarse} at D/16"
        );
        assert!(fine <= 5e-3, "structure {st}: Err {fine} at D/64 above 0.5 %");
    }
}

/// On 2 ranks MUMPS failed to factor some calibration windows of the
/// regular lattices (b, d at D/64, DIVERGED_PC_FAILED) when every window was
/// solved over all ranks; each is now solved by one rank alone, and the run
/// on 2 ranks keeps the 1-rank accuracy.
#[test]
fn calibration_windows_solve_on_two_ranks() {
    for st in ["b", "d"] {
        let dir = run_case(
            2,
            &format!("conv_two_ranks_{st}"),
            "cantilever_exact",
            &["-structure", st, "-h", "0.1875"],
        );
        let err = summary(&dir)["err_vs_reference"].as_f64().unwrap();
        assert!(err <= 5e-3, "structure {st} on 2 ranks: Err {err}");
    }
}

/// Each calibration window is solved by one rank alone and the responses
/// are combined in window order, and rank 0 alone measures the toughness
/// patch, so neither depends on the number of ranks. With the default
/// local springs (the paper's take sum(l^2) from an all-reduce in the
/// distributed layout, whose round-off depends on the rank count), runs
/// whose windows were solved by the same package (summary.json
/// `window_solvers`) give the same springs bit for bit: over all ranks, as windows were solved
/// before, k_n and k_s moved by 7e-15 and 1.3e-14 between 1 and 2 ranks.
/// MUMPS against PETSc's own LDL^T (Open MPI's oversubscribed jobs, here
/// the 3-rank run on 2 cores) agree to 1e-12: two exact factorizations of
/// the same matrices differ by round-off (measured 3e-15).
#[test]
fn calibrated_springs_do_not_depend_on_the_rank_count() {
    let cases: [(&str, &[&str]); 2] = [
        ("square_hole", &["-h", "1", "-lattice_layout", "distributed"]),
        ("cantilever_exact", &["-structure", "b", "-h", "0.1875"]),
    ];
    for (case, extra) in cases {
        let runs: Vec<(usize, f64, f64, serde_json::Value)> = (1..=3)
            .map(|np| {
                let s = summary(&run_case(np, &format!("calib_ranks_{case}_{np}"), case, extra));
                let c = &s["springs"]["calibration"];
                (
                    np,
                    c["kn"].as_f64().unwrap(),
                    c["ks"].as_f64().unwrap(),
                    c["window_solvers"].clone(),
                )
            })
            .collect();
        let (_, kn1, ks1, solvers1) = &runs[0];
        assert!(
            solvers1.as_array().is_some_and(|a| !a.is_empty()),
            "{case}: no window solvers in summary.json: {solvers1}"
        );
        for (np, kn, ks, solvers) in &runs[1..] {
            if solvers == solvers1 {
                assert_eq!(
                    (kn.to_bits(), ks.to_bits()),
                    (kn1.to_bits(), ks1.to_bits()),
                    "{case}: np {np} (windows by {solvers}): k_n {kn}, k_s {ks} against {kn1}, {ks1} on 1 rank"
                );
            }
            for (a, b) in [(kn, kn1), (ks, ks1)] {
                assert!(
                    ((a - b) / b).abs() <= 1e-12,
                    "{case}: np {np} (windows by {solvers} against {solvers1}): {a} against {b} on 1 rank"
                );
            }
        }
    }
    // The toughness patch: rank 0's measurement on every rank count (CG +
    // GAMG on one process each time: measured equal bit for bit; before,
    // solved over all ranks, it moved by 2e-9 between 1 and 2 ranks).
    let factors: Vec<f64> = (1..=3)
        .map(|np| {
            let d = run_case(
                np,
                &format!("calib_ranks_toughness_{np}"),
                "notched_tension",
                &["-fracture_energy", "0.002"],
            );
            summary(&d)["fracture"]["toughness"]["factor"].as_f64().unwrap()
        })
        .collect();
    assert!(
        factors.iter().all(|f| (f / factors[0] - 1.0).abs() <= 1e-12),
        "toughness factor on 1, 2, 3 ranks: {factors:?}"
    );
}

/// A calibration window whose factorization fails is solved by CG + GAMG
/// instead, on the rank that owns it, and the run goes on: forced here by
/// PETSc's own LDL^T with a zero-pivot tolerance no pivot passes, on 1 and
/// 3 ranks. Every window then reports `cg + gamg`, and the springs equal
/// the direct solve's to 1e-8: CG solves each window to a relative
/// residual of 1e-10, and the springs are ratios of the windows' energies
/// (measured 6e-11 on 1 rank).
#[test]
fn a_failed_window_factorization_falls_back_to_cg() {
    let direct = summary(&run_case(1, "calib_fallback_direct", "square_hole", &["-h", "1"]));
    let spring = |s: &serde_json::Value, k: &str| s["springs"]["calibration"][k].as_f64().unwrap();
    for np in [1, 3] {
        let s = summary(&run_case(
            np,
            &format!("calib_fallback_np{np}"),
            "square_hole",
            &[
                "-h",
                "1",
                "-calibration_pc_factor_mat_solver_type",
                "petsc",
                "-calibration_pc_factor_zeropivot",
                "1e10",
            ],
        ));
        let solvers = &s["springs"]["calibration"]["window_solvers"];
        assert!(
            solvers
                .as_array()
                .is_some_and(|a| !a.is_empty() && a.iter().all(|v| v == "cg + gamg")),
            "np {np}: windows solved by {solvers}"
        );
        for k in ["kn", "ks"] {
            let (a, b) = (spring(&s, k), spring(&direct, k));
            assert!(
                ((a - b) / b).abs() <= 1e-8,
                "np {np}: {k} {a} against {b} by the direct solve"
            );
        }
    }
}
