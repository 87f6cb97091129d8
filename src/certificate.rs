//! Is the constrained stiffness matrix positive definite? A certificate
//! whose cost grows like an iterative solve's, for springs with k_s < 0
//! (issue "Negative shear springs at scale").
//!
//! LOBPCG (Knyazev 2001) for the smallest eigenvalue(s) of the symmetric
//! matrix A, preconditioned by one GAMG V-cycle on A (with the rigid-body
//! near-null space, the preconditioner of the solve itself). Each
//! iteration does a Rayleigh-Ritz step on the span of the block X, the
//! preconditioned residuals W = T (A X - X Theta) and the previous search
//! directions P, so each costs a few matrix products and V-cycles, and
//! the iteration count does not grow with N when T is a good
//! preconditioner.
//!
//! What the outcome means:
//! - **Indefinite** is a proof: a Ritz value is a Rayleigh quotient
//!   x^T A x / x^T x, and lambda_min is at most every Rayleigh quotient
//!   (Courant-Fischer), so a Ritz value below zero shows a negative
//!   eigenvalue. The number of negative Ritz values is a lower bound on
//!   the number of negative eigenvalues.
//! - **Definite** is numerical, not a proof: the smallest Ritz value theta
//!   with a residual ||A x - theta x|| <= tol theta (x of unit norm) has
//!   an eigenvalue within that residual of it (for symmetric matrices), so
//!   theta - residual > 0 bounds *that* eigenvalue from below. That it is
//!   the smallest rests on LOBPCG converging to the bottom of the spectrum
//!   from a random start, which is what it does in practice; the tests
//!   hold it against MUMPS's inertia on matrices built to be indefinite.
//! - Both are checked on fresh products A x (the iteration's A X and A P
//!   are recurrences), and nothing within a round-off floor of 1e3 eps
//!   times the mean diagonal counts as a sign.
//! - **Inconclusive**: not converged within the iteration cap, or the
//!   preconditioner failed: the caller falls back to the inertia of a
//!   MUMPS LDL^T factorization.

use crate::error::{Error, Result};
use crate::petsc::{Mat, PVec};
use crate::solver::Preconditioner;
use nalgebra::{DMatrix, SymmetricEigen};
use serde::Serialize;
use std::time::Instant;

/// How a run with k_s < 0 establishes that its matrix is definite
/// (`-stability_check`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StabilityCheck {
    /// The inertia of a MUMPS LDL^T below [`AUTO_FROM`] particles (cheaper
    /// there), the certificate from there on.
    Auto,
    /// Always the certificate (then CG + GAMG, or the inertia if it is
    /// inconclusive).
    Certificate,
    /// Always the MUMPS LDL^T, whose inertia decides.
    Inertia,
}

/// Particles from which `auto` takes the certificate (below, a MUMPS
/// LDL^T factorization is cheaper than LOBPCG: docs/PERFORMANCE.md).
pub const AUTO_FROM: usize = 500_000;

static CHOSEN: std::sync::OnceLock<StabilityCheck> = std::sync::OnceLock::new();

impl StabilityCheck {
    /// Parses the option's value.
    pub fn parse(s: &str) -> Option<StabilityCheck> {
        match s {
            "auto" => Some(StabilityCheck::Auto),
            "certificate" => Some(StabilityCheck::Certificate),
            "inertia" => Some(StabilityCheck::Inertia),
            _ => None,
        }
    }
    /// Sets the run's choice (the first call wins).
    pub fn choose(c: StabilityCheck) {
        let _ = CHOSEN.set(c);
    }
    /// The run's choice (`auto` unless chosen).
    pub fn get() -> StabilityCheck {
        CHOSEN.get().copied().unwrap_or(StabilityCheck::Auto)
    }
    /// The option's value.
    pub fn name(self) -> &'static str {
        match self {
            StabilityCheck::Auto => "auto",
            StabilityCheck::Certificate => "certificate",
            StabilityCheck::Inertia => "inertia",
        }
    }
    /// Whether a run of `particles` takes the certificate.
    pub fn certifies(self, particles: usize) -> bool {
        match self {
            StabilityCheck::Auto => particles >= AUTO_FROM,
            StabilityCheck::Certificate => true,
            StabilityCheck::Inertia => false,
        }
    }
}

/// Block size (`-certificate_block`), relative residual tolerance
/// (`-certificate_rtol`) and iteration cap. One vector: at 1.2e6 particles
/// it took 13.4 s against 21.3 s for a block of 2 and 31.0 s for 3, with
/// the same smallest eigenvalue, and it found every negative mode of the
/// tests (a larger block reports more of them).
pub const BLOCK: usize = 1;
/// See [`BLOCK`].
pub const TOLERANCE: f64 = 1e-2;
/// See [`BLOCK`].
pub const MAX_ITERATIONS: usize = 100;
/// Iterations after the first negative Ritz value (a proof already) spent
/// sharpening the mode's picture.
pub const AFTER_NEGATIVE: usize = 20;

/// What the certificate concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Converged smallest Ritz value > 0 (bounded below by
    /// `lower_bound`).
    Definite,
    /// A Ritz value < 0: a proof of a negative eigenvalue.
    Indefinite,
    /// Neither within the iteration cap (or the preconditioner failed).
    Inconclusive,
}

/// The certificate's record (in summary.json `stability_check`).
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    /// "lobpcg + gamg".
    pub method: &'static str,
    /// The outcome.
    pub verdict: Verdict,
    /// The smallest Ritz value (an upper bound on lambda_min).
    pub lambda_min: f64,
    /// Its residual norm ||A x - theta x|| (x of unit norm).
    pub residual: f64,
    /// theta - residual: with `Definite`, a lower bound on the eigenvalue
    /// theta approximates.
    pub lower_bound: f64,
    /// The relative residual required: residual <= tolerance |theta|.
    pub tolerance: f64,
    /// The mean diagonal of A (the scale of its eigenvalues; the
    /// prescribed dofs' rows hold it).
    pub diagonal_scale: f64,
    /// Ritz values below zero at the end (a lower bound on the negative
    /// eigenvalues).
    pub negative_ritz_values: usize,
    /// All Ritz values at the end, ascending.
    pub ritz_values: Vec<f64>,
    /// Block size.
    pub block: usize,
    /// LOBPCG iterations.
    pub iterations: usize,
    /// Why it is inconclusive, if it is.
    pub note: Option<String>,
    /// Wall seconds (preconditioner set-up included).
    pub seconds: f64,
}

/// The certificate and, when indefinite, the Ritz vector of the most
/// negative Ritz value (where the mode lives).
pub struct Outcome {
    /// The record.
    pub certificate: Certificate,
    /// The mode, if indefinite.
    pub mode: Option<PVec>,
}

/// A deterministic start vector entry for global row `g` and column `j`
/// (splitmix64 of both, in [-1, 1)).
fn start_value(g: u64, j: u64) -> f64 {
    let mut z =
        g.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j.wrapping_add(1)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The Rayleigh-Ritz step on the basis `s` (with `a s`): Ritz values
/// ascending and the coefficients of the Ritz vectors in `s`. The Gram
/// matrix is diagonalised and its near-null directions dropped, so a
/// basis that has become nearly dependent does not break it.
pub fn rayleigh_ritz(gram: &DMatrix<f64>, stiff: &DMatrix<f64>) -> Result<(Vec<f64>, DMatrix<f64>)> {
    let n = gram.nrows();
    let g = SymmetricEigen::new(0.5 * (gram + gram.transpose()));
    let top = g.eigenvalues.iter().cloned().fold(0.0, f64::max);
    let keep: Vec<usize> = (0..n).filter(|&i| g.eigenvalues[i] > 1e-12 * top).collect();
    if keep.is_empty() {
        return Err(Error::Numerical("LOBPCG: the search space collapsed".into()));
    }
    let mut q = DMatrix::zeros(n, keep.len());
    for (c, &i) in keep.iter().enumerate() {
        let s = 1.0 / g.eigenvalues[i].sqrt();
        for r in 0..n {
            q[(r, c)] = g.eigenvectors[(r, i)] * s;
        }
    }
    let h = q.transpose() * (0.5 * (stiff + stiff.transpose())) * &q;
    let e = SymmetricEigen::new(h);
    let mut order: Vec<usize> = (0..keep.len()).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let values = order.iter().map(|&i| e.eigenvalues[i]).collect();
    let mut y = DMatrix::zeros(keep.len(), keep.len());
    for (c, &i) in order.iter().enumerate() {
        y.set_column(c, &e.eigenvectors.column(i));
    }
    Ok((values, q * y))
}

/// `sum_i c[i] v[i]` into a new vector shaped like `like`.
fn combine(like: &PVec, v: &[&PVec], c: &[f64]) -> Result<PVec> {
    let out = like.duplicate()?;
    for (x, &ci) in v.iter().zip(c) {
        if ci != 0.0 {
            out.axpy(ci, x)?;
        }
    }
    Ok(out)
}

/// The fresh Rayleigh quotient and residual of `v` (one new product with
/// `a`, not the iteration's recurrences): `(q, ||A v - q v|| / ||v||)`.
fn fresh(a: &Mat, v: &PVec) -> Result<(f64, f64)> {
    let y = v.duplicate()?;
    a.mult(v, &y)?;
    let vv = v.dot(v)?;
    let q = v.dot(&y)? / vv;
    y.axpy(-q, v)?;
    Ok((q, y.norm2()? / vv.sqrt()))
}

/// Scales `v` and its image `av` to unit norm (LOBPCG's W and P grow or
/// shrink by orders of magnitude; unscaled they would skew the Gram
/// matrix's threshold for dependent directions).
fn normalise(v: &PVec, av: &PVec) -> Result<()> {
    let n = v.norm2()?;
    if n > 0.0 && n.is_finite() {
        v.scale(1.0 / n)?;
        av.scale(1.0 / n)?;
    }
    Ok(())
}

/// Runs the certificate on the constrained matrix `a` (`coords`: the
/// particles' coordinates, block size 2, for GAMG's rigid-body modes;
/// `diagonal_scale`: its mean diagonal; `row_keys`: for each local row, a
/// key of its dof that does not depend on the partition, e.g. 2 particle +
/// component, which seeds the start block, so that the start is the same
/// field on any number of ranks). Collective: every decision is on
/// reduced values (dot products, norms), the same on every rank.
pub fn certify(a: &Mat, coords: &PVec, diagonal_scale: f64, row_keys: &[u64]) -> Result<Outcome> {
    let t0 = Instant::now();
    // PETSc options under the certificate's prefix tune it.
    let block = match crate::petsc::Options::int("-certificate_block")? {
        None => BLOCK,
        Some(b) if (1..=8).contains(&b) => b as usize,
        Some(b) => return Err(Error::Input(format!("-certificate_block {b}: must be 1 to 8"))),
    };
    let tolerance = match crate::petsc::Options::real("-certificate_rtol")? {
        None => TOLERANCE,
        Some(t) if t > 0.0 && t < 1.0 => t,
        Some(t) => return Err(Error::Input(format!("-certificate_rtol {t}: must be in (0, 1)"))),
    };
    // Round-off floor of a quotient of A (its eigenvalues are of the
    // diagonal's order at most a few times): nothing within it is a sign.
    let floor = 1e3 * f64::EPSILON * diagonal_scale;
    let record =
        |verdict, theta: f64, res: f64, ritz: Vec<f64>, negative, its, note: Option<String>| Certificate {
            method: "lobpcg + gamg",
            verdict,
            lambda_min: theta,
            residual: res,
            lower_bound: theta - res,
            tolerance,
            diagonal_scale,
            negative_ritz_values: negative,
            ritz_values: ritz,
            block,
            iterations: its,
            note,
            seconds: t0.elapsed().as_secs_f64(),
        };
    let inconclusive = |theta: f64, res: f64, ritz: Vec<f64>, its, why: String| Outcome {
        certificate: record(Verdict::Inconclusive, theta, res, ritz, 0, its, Some(why)),
        mode: None,
    };
    let pc = match Preconditioner::gamg(a, coords) {
        Ok(pc) => pc,
        Err(Error::Numerical(m)) => return Ok(inconclusive(f64::NAN, f64::NAN, vec![], 0, m)),
        Err(e) => return Err(e),
    };
    let template = coords.duplicate()?;
    let m = block;
    let mut x: Vec<PVec> = Vec::with_capacity(m);
    for j in 0..m {
        let v = template.duplicate()?;
        v.write(|s| {
            for (e, &k) in s.iter_mut().zip(row_keys) {
                *e = start_value(k, j as u64);
            }
        })?;
        x.push(v);
    }
    let apply = |v: &PVec| -> Result<PVec> {
        let y = v.duplicate()?;
        a.mult(v, &y)?;
        Ok(y)
    };
    let mut ax: Vec<PVec> = x.iter().map(apply).collect::<Result<_>>()?;
    let mut w: Vec<PVec> = Vec::new();
    let mut aw: Vec<PVec> = Vec::new();
    let mut p: Vec<PVec> = Vec::new();
    let mut ap: Vec<PVec> = Vec::new();
    let mut theta = vec![0.0; m];
    let mut res = vec![f64::INFINITY; m];
    let mut negative_since: Option<usize> = None;
    for it in 0..=MAX_ITERATIONS {
        // The basis [X, W, P] and its Gram and stiffness matrices.
        let s: Vec<&PVec> = x.iter().chain(w.iter()).chain(p.iter()).collect();
        let as_: Vec<&PVec> = ax.iter().chain(aw.iter()).chain(ap.iter()).collect();
        let n = s.len();
        let mut gram = DMatrix::zeros(n, n);
        let mut stiff = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in i..n {
                let g = s[i].dot(s[j])?;
                let k = s[i].dot(as_[j])?;
                gram[(i, j)] = g;
                gram[(j, i)] = g;
                stiff[(i, j)] = k;
                stiff[(j, i)] = k;
            }
        }
        if !gram.iter().chain(stiff.iter()).all(|v| v.is_finite()) {
            return Ok(inconclusive(
                theta[0],
                res[0],
                theta.clone(),
                it,
                "NaN or Inf in LOBPCG's basis (from the preconditioner?)".into(),
            ));
        }
        let (values, c) = match rayleigh_ritz(&gram, &stiff) {
            Ok(vc) if vc.0.len() >= m => vc,
            Ok(_) => {
                return Ok(inconclusive(
                    theta[0],
                    res[0],
                    theta.clone(),
                    it,
                    "LOBPCG's block lost rank".into(),
                ))
            }
            Err(Error::Numerical(why)) => return Ok(inconclusive(theta[0], res[0], theta.clone(), it, why)),
            Err(e) => return Err(e),
        };
        let nx = x.len();
        let nw = w.len();
        let mut nxs = Vec::with_capacity(m);
        let mut naxs = Vec::with_capacity(m);
        let mut nps = Vec::with_capacity(m);
        let mut naps = Vec::with_capacity(m);
        for j in 0..m {
            let col: Vec<f64> = (0..n).map(|i| c[(i, j)]).collect();
            nxs.push(combine(&template, &s, &col)?);
            naxs.push(combine(&template, &as_, &col)?);
            if nw > 0 {
                // The new directions: the W and P parts of the Ritz vector.
                let mut dir = col.clone();
                dir[..nx].iter_mut().for_each(|v| *v = 0.0);
                let (pj, apj) = (combine(&template, &s, &dir)?, combine(&template, &as_, &dir)?);
                normalise(&pj, &apj)?;
                nps.push(pj);
                naps.push(apj);
            }
        }
        x = nxs;
        ax = naxs;
        p = nps;
        ap = naps;
        theta.copy_from_slice(&values[..m]);
        // Residuals R = A X - X Theta (X has unit norm: C^T G C = I).
        let mut r = Vec::with_capacity(m);
        for j in 0..m {
            let rj = ax[j].duplicate()?;
            rj.copy_from(&ax[j])?;
            rj.axpy(-theta[j], &x[j])?;
            res[j] = rj.norm2()?;
            r.push(rj);
        }
        if !theta.iter().chain(res.iter()).all(|v| v.is_finite()) {
            return Ok(inconclusive(
                theta[0],
                res[0],
                theta.clone(),
                it,
                "NaN in LOBPCG".into(),
            ));
        }
        if theta[0] < -floor && negative_since.is_none() {
            negative_since = Some(it);
        }
        // Candidates for a verdict: the smallest Ritz pair converged, or a
        // negative one sharpened for AFTER_NEGATIVE iterations, or the cap.
        // Each is checked on fresh products, not on the recurrences.
        let converged = res[0] <= tolerance * theta[0].abs();
        let sharp_enough = negative_since.is_some_and(|i| it >= i + AFTER_NEGATIVE);
        if converged || sharp_enough || it == MAX_ITERATIONS {
            let checked: Vec<(f64, f64)> = x.iter().map(|v| fresh(a, v)).collect::<Result<_>>()?;
            let negative = checked.iter().filter(|(q, _)| *q < -floor).count();
            let (q0, r0) = checked[0];
            let ritz: Vec<f64> = checked.iter().map(|c| c.0).collect();
            if negative > 0 {
                // A fresh Rayleigh quotient below zero: a proof.
                let k = (0..m)
                    .min_by(|&i, &j| checked[i].0.total_cmp(&checked[j].0))
                    .unwrap_or(0);
                let v = template.duplicate()?;
                v.copy_from(&x[k])?;
                let c = record(
                    Verdict::Indefinite,
                    checked[k].0,
                    checked[k].1,
                    ritz,
                    negative,
                    it,
                    None,
                );
                return Ok(Outcome {
                    certificate: c,
                    mode: Some(v),
                });
            }
            if q0 - r0 > floor && r0 <= tolerance * q0 {
                let c = record(Verdict::Definite, q0, r0, ritz, 0, it, None);
                return Ok(Outcome {
                    certificate: c,
                    mode: None,
                });
            }
            if it == MAX_ITERATIONS {
                let why = format!(
                    "not converged in {MAX_ITERATIONS} iterations: smallest Ritz value {q0:.3e}, relative residual {:.2e}",
                    r0 / q0.abs()
                );
                return Ok(inconclusive(q0, r0, ritz, it, why));
            }
            // The recurrences drifted from the fresh values: go on.
        }
        // Preconditioned residuals, scaled to unit norm.
        w = Vec::with_capacity(m);
        aw = Vec::with_capacity(m);
        for rj in &r {
            let z = template.duplicate()?;
            if let Err(e) = pc.apply(rj, &z) {
                return Ok(inconclusive(
                    theta[0],
                    res[0],
                    theta.clone(),
                    it,
                    format!("the GAMG preconditioner failed: {e}"),
                ));
            }
            let azj = apply(&z)?;
            normalise(&z, &azj)?;
            aw.push(azj);
            w.push(z);
        }
    }
    unreachable!("the loop returns at its last iteration")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rayleigh-Ritz on a basis of a known symmetric matrix's space gives
    /// its eigenvalues, also when the basis has a dependent column.
    #[test]
    fn rayleigh_ritz_on_a_dependent_basis() {
        // A = diag(-1, 2, 5) in a basis s = [e1, e1 + e2, e3, e1 + e2] (the
        // last column repeats the second).
        let s = DMatrix::from_row_slice(
            3,
            4,
            &[1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0],
        );
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0, 2.0, 5.0]));
        let gram = s.transpose() * &s;
        let stiff = s.transpose() * &a * &s;
        let (v, c) = rayleigh_ritz(&gram, &stiff).unwrap();
        assert_eq!(v.len(), 3);
        for (got, want) in v.iter().zip([-1.0, 2.0, 5.0]) {
            assert!((got - want).abs() < 1e-12, "{v:?}");
        }
        // The Ritz vectors are orthonormal: C^T G C = I.
        let i = c.transpose() * &gram * &c;
        assert!((i - DMatrix::identity(3, 3)).norm() < 1e-10);
    }

    #[test]
    fn start_values_are_spread_and_reproducible() {
        let v: Vec<f64> = (0..1000).map(|g| start_value(g, 0)).collect();
        assert!(v.iter().all(|x| (-1.0..1.0).contains(x)));
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert!(mean.abs() < 0.1, "{mean}");
        assert_eq!(start_value(17, 2), start_value(17, 2));
        assert_ne!(start_value(17, 2), start_value(17, 1));
    }
}
