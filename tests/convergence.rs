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
/// regular lattices (b, d at D/64, DIVERGED_PC_FAILED); those windows are
/// solved with CG + GAMG instead and the run gives the 1-rank accuracy.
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
