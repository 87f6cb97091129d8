//! Uniform tension of a rectangle recovers the target E and nu on the
//! regular lattice (structure b).
//!
//! Reference: the exact solution u_x = sigma x / E, u_y = -nu sigma y / E.
//! Goal: the lattice's effective E and nu, from a least-squares fit of the
//! displacements to that linear field. Scene: tests/scenes/tension.toml,
//! 40 x 20, h = 1, E = 1e3, nu = 0.2, sigma = 1, plane stress.
//! Tolerance (issue 2): E within 1 %, nu within 0.01 on structure b (an
//! independent implementation measured 1.002 E and 0.198). On the perturbed
//! structures the paper's springs are known to be too soft with nu ~0.16
//! (a property of Eq. 27, not a bug); those are reported and held to a band.
mod common;
use common::*;

/// The paper's springs: Eq. 27 with one alpha, no calibration.
const PAPER: &[&str] = &["-springs", "paper", "-calibrate", "0"];

/// Least-squares slope of v against t.
fn slope(t: &[f64], v: &[f64]) -> f64 {
    let n = t.len() as f64;
    let (mt, mv) = (t.iter().sum::<f64>() / n, v.iter().sum::<f64>() / n);
    let num: f64 = t.iter().zip(v).map(|(a, b)| (a - mt) * (b - mv)).sum();
    let den: f64 = t.iter().map(|a| (a - mt).powi(2)).sum();
    num / den
}

fn effective(structure: &str, springs: &[&str]) -> (f64, f64) {
    let dir = out_dir(&format!("tension_{structure}_{}", springs.join("_")));
    let mut args = vec![
        "-case",
        "tests/scenes/tension.toml",
        "-structure",
        structure,
        "-out",
        dir.to_str().unwrap(),
        "-ksp_rtol",
        "1e-12",
    ];
    args.extend_from_slice(springs);
    run_ok(1, &args);
    let x = coordinates(&dir);
    let u = displacements(&dir);
    // Particles at least 4 h from the edges, away from boundary layers.
    let keep: Vec<usize> = (0..x.len())
        .filter(|&k| x[k][0] > 4.0 && x[k][0] < 36.0 && x[k][1] > 4.0 && x[k][1] < 16.0)
        .collect();
    let xs: Vec<f64> = keep.iter().map(|&k| x[k][0]).collect();
    let ys: Vec<f64> = keep.iter().map(|&k| x[k][1]).collect();
    let ux: Vec<f64> = keep.iter().map(|&k| u[k][0]).collect();
    let uy: Vec<f64> = keep.iter().map(|&k| u[k][1]).collect();
    let exx = slope(&xs, &ux);
    let eyy = slope(&ys, &uy);
    (1.0 / exx / 1000.0, -eyy / exx)
}

#[test]
fn regular_lattice_recovers_e_and_nu() {
    let (e, nu) = effective("b", PAPER);
    println!("structure b: E_eff / E = {e:.4}, nu_eff = {nu:.4}");
    assert!((e - 1.0).abs() < 0.01, "E_eff / E = {e}");
    assert!((nu - 0.2).abs() < 0.01, "nu_eff = {nu}");
}

#[test]
fn perturbed_and_irregular_lattices_report_their_bias() {
    for s in ["a", "c", "d"] {
        let (e, nu) = effective(s, PAPER);
        println!("structure {s}: E_eff / E = {e:.4}, nu_eff = {nu:.4}");
        // Measured here: a 0.979 E / 0.201, c 0.919 E / 0.169, d 0.936 E /
        // 0.167 (independent implementation: c, d at 0.93-0.94 E, nu 0.16).
        // The bands hold each within a few percent of those values, and
        // c, d clearly below the target: the bias is real and must show.
        let (lo, hi, nlo, nhi) = if s == "a" {
            (0.95, 1.02, 0.18, 0.22)
        } else {
            (0.88, 0.97, 0.14, 0.19)
        };
        assert!((lo..=hi).contains(&e), "structure {s}: E_eff / E = {e}");
        assert!((nlo..=nhi).contains(&nu), "structure {s}: nu_eff = {nu}");
    }
}

/// Local, calibrated springs (the default): the calibration patch is
/// 32h x 16h; this 40 x 20 rectangle at h = 1 is another piece of lattice, so
/// the check is independent of the calibration's own measurement. Tolerance:
/// E within 1.5 %, nu within 0.01.
#[test]
fn calibrated_lattices_recover_e_and_nu() {
    for s in ["a", "c", "d"] {
        let (e, nu) = effective(s, &[]);
        println!("structure {s}, local calibrated springs: E_eff / E = {e:.4}, nu_eff = {nu:.4}");
        assert!((e - 1.0).abs() < 0.015, "structure {s}: E_eff / E = {e}");
        assert!((nu - 0.2).abs() < 0.01, "structure {s}: nu_eff = {nu}");
    }
}
