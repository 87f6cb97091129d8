//! The stability certificate for k_s < 0 (issue "Negative shear springs at
//! scale"): LOBPCG + GAMG either certifies the matrix (then CG + GAMG
//! solves it) or proves it indefinite; held against MUMPS's LDL^T inertia,
//! an independent factorization, on matrices built to be definite and
//! indefinite, on 1, 2 and 3 ranks.
mod common;
use common::*;

const PAPER: [&str; 6] = ["-springs", "paper", "-calibrate", "0", "-bulk", "0"];

fn args<'a>(extra: &[&'a str], out: &'a str) -> Vec<&'a str> {
    let mut a = vec!["-case", "square_hole"];
    a.extend_from_slice(&PAPER);
    a.extend_from_slice(extra);
    a.extend_from_slice(&["-out", out]);
    a
}

/// A definite matrix with k_s < 0 (paper springs, nu = 0.4, plane stress):
/// the certificate accepts it, CG + GAMG solves it, and the displacements
/// equal MUMPS's to 1e-6 (CG's rtol is 1e-8; the field is smooth); MUMPS's
/// inertia agrees that it is definite; the bound is positive and the same
/// on 1, 2 and 3 ranks to the certificate's 1 % tolerance.
#[test]
fn definite_matrix_is_certified_and_solved_iteratively() {
    let direct = out_dir("cert_definite_inertia");
    run_ok(
        2,
        &args(
            &["-nu", "0.4", "-stability_check", "inertia"],
            direct.to_str().unwrap(),
        ),
    );
    let sd = summary(&direct);
    assert_eq!(sd["negative_eigenvalues"], 0);
    assert_eq!(sd["stability_check"]["solver"], "mumps ldl^t");
    let reference = displacements(&direct);
    let mut lambdas = Vec::new();
    for np in [1, 2, 3] {
        let d = out_dir(&format!("cert_definite_{np}"));
        run_ok(
            np,
            &args(
                &["-nu", "0.4", "-stability_check", "certificate"],
                d.to_str().unwrap(),
            ),
        );
        let s = summary(&d);
        let c = &s["stability_check"];
        assert_eq!(c["verdict"], "definite", "{c}");
        assert_eq!(c["solver"], "cg + gamg");
        assert_eq!(s["ksp_type"], "cg", "{s}");
        let (lam, res, lb) = (
            c["lambda_min"].as_f64().unwrap(),
            c["residual"].as_f64().unwrap(),
            c["lower_bound"].as_f64().unwrap(),
        );
        assert!(
            lb > 0.0 && res <= 1e-2 * lam && (lb - (lam - res)).abs() < 1e-12 * lam,
            "{c}"
        );
        lambdas.push(lam);
        let diff = max_rel_diff(&displacements(&d), &reference);
        assert!(diff < 1e-6, "{np} ranks: CG vs MUMPS {diff:e}");
    }
    for l in &lambdas {
        assert!((l / lambdas[0] - 1.0).abs() < 1e-2, "{lambdas:?}");
    }
}

/// Matrices built to be indefinite: the certificate refuses each (exit 3,
/// nothing written, the count and where the mode lives), and so does
/// MUMPS's inertia; the certificate's count never exceeds the inertia's
/// (its Ritz values bound the negative eigenvalues from below in number).
#[test]
fn indefinite_matrices_are_refused_as_the_inertia_refuses_them() {
    let cases: [(&str, &[&str], usize); 3] = [
        // CLSM with k_s < 0 (nu = 0.4, plane stress).
        ("clsm", &["-model", "clsm", "-nu", "0.4"], 1),
        // Plane strain nu = 0.45 with the paper's springs.
        ("strain045", &["-plane", "strain", "-nu", "0.45"], 2),
        // One isolated negative mode among 3.4e4 particles (structure c,
        // h = 0.5, nu = 0.4: the fine-h case).
        ("fine", &["-nu", "0.4", "-h", "0.5"], 3),
    ];
    for (tag, extra, np) in cases {
        let mut counts = Vec::new();
        for check in ["certificate", "inertia"] {
            let d = out_dir(&format!("cert_indef_{tag}_{check}"));
            let mut e: Vec<&str> = extra.to_vec();
            e.extend_from_slice(&["-stability_check", check]);
            let o = run(np, &args(&e, d.to_str().unwrap()));
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(3), "{tag} {check}: {err}");
            assert!(err.contains("not positive definite"), "{tag} {check}: {err}");
            assert!(!d.exists(), "{tag} {check}: an output directory was left");
            let n: usize = if check == "certificate" {
                assert!(
                    err.contains("negative Ritz value") && err.contains("largest at particle"),
                    "{err}"
                );
                let at = err.find("found ").unwrap() + 6;
                err[at..].split_whitespace().next().unwrap().parse().unwrap()
            } else {
                let at = err.find("definite (").unwrap() + 10;
                err[at..].split_whitespace().next().unwrap().parse().unwrap()
            };
            counts.push(n);
        }
        assert!(
            counts[0] >= 1 && counts[0] <= counts[1],
            "{tag}: certificate {} vs inertia {}",
            counts[0],
            counts[1]
        );
    }
}

/// A nearly singular definite case (paper springs, nu = 0.4, 1.0e5
/// particles, h = 0.28682: smallest eigenvalue near 8e-4 against a mean
/// diagonal of 2.4e3): the certificate converges and agrees with MUMPS's inertia (0 negative, 0 zero). At h =
/// 0.287 the lattice has one negative mode: both refuse it.
#[test]
fn nearly_singular_cases_agree_with_the_inertia() {
    let d = out_dir("cert_near_singular");
    run_ok(
        2,
        &args(
            &["-nu", "0.4", "-h", "0.28682", "-stability_check", "certificate"],
            d.to_str().unwrap(),
        ),
    );
    let c = &summary(&d)["stability_check"];
    assert_eq!(c["verdict"], "definite", "{c}");
    let lam = c["lambda_min"].as_f64().unwrap();
    assert!(lam > 0.0 && lam < 1e-2, "{c}");
    let d = out_dir("cert_near_singular_inertia");
    run_ok(
        2,
        &args(
            &["-nu", "0.4", "-h", "0.28682", "-stability_check", "inertia"],
            d.to_str().unwrap(),
        ),
    );
    let s = summary(&d);
    assert_eq!(s["negative_eigenvalues"], 0);
    assert_eq!(s["zero_eigenvalues"], 0);
    for check in ["certificate", "inertia"] {
        let d = out_dir(&format!("cert_one_negative_{check}"));
        let o = run(
            2,
            &args(
                &["-nu", "0.4", "-h", "0.287", "-stability_check", check],
                d.to_str().unwrap(),
            ),
        );
        assert_eq!(o.status.code(), Some(3), "{check}: {}", stderr(&o));
        assert!(stderr(&o).contains("not positive definite") && !d.exists());
    }
}

/// A certificate that cannot converge (no preconditioner,
/// `-certificate_pc_type none`, 100 iterations): inconclusive, so MUMPS
/// LDL^T solves and its inertia decides; summary.json and the terminal say
/// so.
#[test]
fn inconclusive_certificate_falls_back_to_the_inertia() {
    let d = out_dir("cert_inconclusive");
    let o = run_ok(
        2,
        &args(
            &[
                "-nu",
                "0.4",
                "-stability_check",
                "certificate",
                "-certificate_pc_type",
                "none",
            ],
            d.to_str().unwrap(),
        ),
    );
    let s = summary(&d);
    let c = &s["stability_check"];
    assert_eq!(c["verdict"], "inconclusive", "{c}");
    assert_eq!(c["solver"], "mumps ldl^t");
    assert_eq!(s["negative_eigenvalues"], 0);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("inconclusive") && out.contains("inertia"), "{out}");
    assert!(!out.contains("never used"), "{out}");
}

/// `auto` takes the inertia below 500000 particles and says why; with
/// k_s >= 0 (the default springs) nothing needs checking; a bad value is
/// refused before anything runs.
#[test]
fn auto_choice_and_bad_value() {
    let d = out_dir("cert_auto_small");
    run_ok(2, &args(&["-nu", "0.4"], d.to_str().unwrap()));
    let c = &summary(&d)["stability_check"];
    assert_eq!(c["option"], "auto");
    assert_eq!(c["solver"], "mumps ldl^t", "{c}");
    let d = out_dir("cert_default_springs");
    run_ok(
        2,
        &["-case", "square_hole", "-nu", "0.4", "-out", d.to_str().unwrap()],
    );
    let c = &summary(&d)["stability_check"];
    assert!(c["method"].as_str().unwrap().starts_with("none: k_s >= 0"), "{c}");
    let d = out_dir("cert_bad");
    let o = run(1, &args(&["-stability_check", "maybe"], d.to_str().unwrap()));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("-stability_check maybe"), "{}", stderr(&o));
    assert!(!d.exists());
}
