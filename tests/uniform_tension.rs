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

/// Least-squares displacement gradient G[i][j] = du_i/dx_j of the
/// particles in [20, 40]^2 (20 h from every edge of the 60 x 60 plates).
fn interior_gradient(dir: &std::path::Path) -> [[f64; 2]; 2] {
    let x = coordinates(dir);
    let u = displacements(dir);
    let keep: Vec<usize> = (0..x.len())
        .filter(|&k| (20.0..40.0).contains(&x[k][0]) && (20.0..40.0).contains(&x[k][1]))
        .collect();
    let n = keep.len() as f64;
    let (mx, my) = (
        keep.iter().map(|&k| x[k][0]).sum::<f64>() / n,
        keep.iter().map(|&k| x[k][1]).sum::<f64>() / n,
    );
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    let mut r = [[0.0; 2]; 2];
    for &k in &keep {
        let (dx, dy) = (x[k][0] - mx, x[k][1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
        for i in 0..2 {
            r[i][0] += u[k][i] * dx;
            r[i][1] += u[k][i] * dy;
        }
    }
    let det = sxx * syy - sxy * sxy;
    let mut g = [[0.0; 2]; 2];
    for i in 0..2 {
        g[i][0] = (r[i][0] * syy - r[i][1] * sxy) / det;
        g[i][1] = (r[i][1] * sxx - r[i][0] * sxy) / det;
    }
    g
}

/// Local, calibrated springs (the default) recover E, nu and G in all three
/// strain states. The calibration holds windows of the solved lattice at
/// affine displacements and measures their energy; here the same lattice
/// is loaded by tractions (uniaxial in x, uniaxial in y, pure shear) and the
/// strains are read off the displacements, so the check is independent of
/// the calibration's own measurement (and bounds the stiffness from the
/// other side). Checked:
/// - the isotropic part: the mean of E_x and E_y within 1 % of E, the mean
///   of nu_x and nu_y within 0.01 of nu, G within 1.5 % of G_0 (the
///   calibration fits the rotation average; its windows and this plate's
///   interior are different samples of the lattice, about 0.5 % apart);
/// - the anisotropy E_y / E_x within 3 % of 1. On d it has two parts that
///   two scalar springs cannot remove: the regular rows fitted to this
///   plate (70 x 61, triangles 0.6 % taller than equilateral: about +0.8 %
///   in C_yy / C_xx, 1.3 times the shape error as measured on b) and the
///   realization's own scatter (the windows' tensor `stiffness_after`, d
///   seeds 1-5: C_yy / C_xx = 1.020, 1.005, 1.013, 1.007, 1.005); on the
///   Poisson-disc sets the regions the windows and this plate sample differ
///   by about 1 % (structure a: windows 0.991 / 0.998, plate 1.004 / 0.988
///   for E_x / E_y).
#[test]
fn calibrated_lattices_recover_e_nu_and_g_in_three_states() {
    let (e, nu) = (1000.0, 0.3);
    let g0 = e / (2.0 * (1.0 + nu));
    for s in ["a", "c", "d"] {
        let solve = |scene: &str| {
            let dir = out_dir(&format!("plate_{scene}_{s}"));
            run_ok(
                1,
                &[
                    "-case",
                    &format!("tests/scenes/{scene}.toml"),
                    "-structure",
                    s,
                    "-ksp_rtol",
                    "1e-12",
                    "-out",
                    dir.to_str().unwrap(),
                ],
            );
            (interior_gradient(&dir), summary(&dir))
        };
        let (gx, sx) = solve("plate_x");
        let (gy, _) = solve("plate_y");
        let (gs, _) = solve("plate_shear");
        let (ex, nux) = (1.0 / gx[0][0] / e, -gx[1][1] / gx[0][0]);
        let (ey, nuy) = (1.0 / gy[1][1] / e, -gy[0][0] / gy[1][1]);
        let g = 1.0 / (gs[0][1] + gs[1][0]) / g0;
        println!(
            "structure {s}: E_x / E = {ex:.4}, nu_x = {nux:.4}, E_y / E = {ey:.4}, nu_y = {nuy:.4}, G / G0 = {g:.4}, windows' C_yy / C_xx {:.4}",
            sx["springs"]["calibration"]["stiffness_after"][1][1].as_f64().unwrap()
                / sx["springs"]["calibration"]["stiffness_after"][0][0].as_f64().unwrap()
        );
        let e_mean = 0.5 * (ex + ey);
        assert!(
            (e_mean - 1.0).abs() < 0.01,
            "structure {s}: (E_x + E_y) / 2E = {e_mean}"
        );
        let nu_mean = 0.5 * (nux + nuy);
        assert!(
            (nu_mean - nu).abs() < 0.01,
            "structure {s}: (nu_x + nu_y) / 2 = {nu_mean}"
        );
        assert!((g - 1.0).abs() < 0.015, "structure {s}: G / G0 = {g}");
        let ratio = ey / ex;
        assert!((ratio - 1.0).abs() < 0.03, "structure {s}: E_y / E_x = {ratio}");
    }
}
