//! The linear solve: a strategy chosen from the springs (CG + GAMG with the
//! rigid-body near-null space when k_s >= 0; a direct MUMPS LDL^T
//! factorization when k_s < 0), then overridden by whatever the user put in
//! the PETSc options database. A diverged solve or a NaN is an error.

use crate::error::{Error, Result};
use crate::petsc::{Ksp, Mat, NullSpace, Options, PVec};
use crate::physics::Springs;
use serde::Serialize;

/// The default solver for a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// CG preconditioned by smoothed-aggregation AMG (GAMG).
    CgGamg,
    /// Direct sparse LDL^T (MUMPS), for indefinite-capable solves.
    MumpsCholesky,
    /// PETSc's own sparse LDL^T, for a small problem one rank solves alone
    /// in an oversubscribed job (see [`Strategy::direct_on_one_rank`]). It
    /// does not pivot: the inertia is the signs of its pivots (exact when
    /// the factorization exists, by Sylvester's law; the same counts as
    /// MUMPS's on the indefinite cases tried), and a pivot below 2.2e-14 of
    /// its row's absolute sum (PETSc's zero-pivot test) fails the
    /// factorization, which is an error, where MUMPS would count a zero
    /// eigenvalue.
    SerialCholesky,
}

impl Strategy {
    /// The direct solver of a small problem one rank solves alone (a
    /// calibration window, the toughness patch): MUMPS, which factors such
    /// a problem about 3x faster than PETSc's own LDL^T, unless Open MPI
    /// runs this job oversubscribed (more ranks than cores, which it tells
    /// its ranks by `OMPI_MCA_mpi_oversubscribe=1`). Then every MPI poll
    /// yields the core, and MUMPS polls for messages all through its
    /// factorization even on one process: beside another busy job that
    /// made the calibration of a 3-rank run on 2 cores take 15 s against
    /// 0.7 s with PETSc's own factorization, which makes no MPI call.
    pub fn direct_on_one_rank() -> Strategy {
        if std::env::var("OMPI_MCA_mpi_oversubscribe").as_deref() == Ok("1") {
            Strategy::SerialCholesky
        } else {
            Strategy::MumpsCholesky
        }
    }

    /// CG + GAMG needs a positive definite matrix, which k_s < 0 can break.
    pub fn for_springs(s: Springs) -> Strategy {
        if s.k_s < 0.0 {
            Strategy::MumpsCholesky
        } else {
            Strategy::CgGamg
        }
    }
}

/// What the solve did.
#[derive(Debug, Clone, Serialize)]
pub struct SolveInfo {
    /// The default strategy for the case (before option overrides).
    pub strategy: Strategy,
    /// KSP type actually used.
    pub ksp_type: String,
    /// PC type actually used.
    pub pc_type: String,
    /// Factorization package, for a factor PC.
    pub factor_solver: Option<String>,
    /// Iterations.
    pub iterations: i32,
    /// Residual norm monitored by the KSP.
    pub residual_norm: f64,
    /// ||b - A x|| / ||b||, computed afterwards.
    pub true_relative_residual: f64,
    /// PETSc's converged reason.
    pub converged_reason: String,
    /// Estimated condition number of the preconditioned operator
    /// (largest / smallest singular value from the Krylov iteration);
    /// `None` for a direct solve.
    pub condition_estimate: Option<f64>,
    /// Inertia (negative, zero, positive eigenvalue counts) of the matrix
    /// from its LDL^T factorization; `None` unless a MUMPS Cholesky ran.
    pub inertia: Option<(i32, i32, i32)>,
    /// Why the default solver was replaced by the direct one, if it was.
    pub fallback: Option<String>,
    /// Wall time of the solver set-up (preconditioner or factorization) of
    /// the solve that produced this result.
    pub setup_seconds: f64,
}

/// The GAMG options every CG + GAMG solve starts from (see docs/GAMG.md).
pub const GAMG_DEFAULTS: [(&str, &str); 7] = [
    ("pc_gamg_threshold", "-1"),
    ("pc_gamg_square_graph", "1"),
    ("pc_gamg_agg_nsmooths", "1"),
    ("pc_gamg_coarse_eq_limit", "1000"),
    ("mg_levels_ksp_type", "chebyshev"),
    ("mg_levels_pc_type", "jacobi"),
    ("mg_levels_ksp_max_it", "2"),
];

/// A configured KSP for one matrix, reusable across solves (load steps).
pub struct LinearSolver {
    ksp: Ksp,
    strategy: Strategy,
    // The options prefix, for naming an option in errors.
    prefix: String,
    // Held so that the near-null space outlives the solves that use it.
    _null_space: Option<NullSpace>,
}

impl LinearSolver {
    /// Sets up the solver for `a`: the strategy's defaults, then the
    /// options database. `coords` (block size 2) gives GAMG its rigid-body
    /// modes.
    pub fn new(a: &Mat, coords: &PVec, strategy: Strategy, rtol: f64) -> Result<LinearSolver> {
        Self::with_prefix(a, coords, strategy, rtol, "")
    }

    /// As [`LinearSolver::new`], reading options under `prefix` (the
    /// fallback solver uses `fallback_` so the user's `-ksp_type` does not
    /// turn it back into the solver that failed).
    pub fn with_prefix(
        a: &Mat,
        coords: &PVec,
        strategy: Strategy,
        rtol: f64,
        prefix: &str,
    ) -> Result<LinearSolver> {
        // Every matrix solved here is symmetric (stiffness with symmetric
        // elimination of the prescribed dofs).
        a.set_symmetric()?;
        let ksp = Ksp::new(a)?;
        if !prefix.is_empty() {
            ksp.set_options_prefix(prefix)?;
        }
        let mut null_space = None;
        match strategy {
            Strategy::CgGamg => {
                let ns = NullSpace::rigid_body(coords)?;
                a.set_near_null_space(&ns)?;
                null_space = Some(ns);
                ksp.set_type("cg")?;
                ksp.set_pc_type("gamg")?;
            }
            Strategy::MumpsCholesky | Strategy::SerialCholesky => {
                ksp.set_type("preonly")?;
                ksp.set_pc_type("cholesky")?;
                ksp.set_factor_solver(if strategy == Strategy::MumpsCholesky {
                    "mumps"
                } else {
                    "petsc"
                })?;
            }
        }
        // The unpreconditioned norm makes rtol bound the true residual (CG's
        // default preconditioned norm left 1e-5 true residual at rtol 1e-8).
        ksp.set_unpreconditioned_norm()?;
        ksp.set_tolerances(rtol, 10_000)?;
        // A bad -ksp_type, -pc_type ... fails here: bad input naming the option.
        let from_options = |ksp: &Ksp| {
            ksp.set_from_options()
                .map_err(|e| crate::error::petsc_option_error(e, prefix))
        };
        from_options(&ksp)?;
        if ksp.pc_type()? == "gamg" {
            // GAMG as tuned on this matrix (docs/GAMG.md): PETSc 3.18's
            // defaults held up against every change tried, except a coarse
            // grid of up to 1000 equations (2 fewer iterations at 1e6
            // particles); spelled out so that they do not drift with the
            // PETSc version. The options database still wins; they are set
            // only once GAMG is known to be used (no "unused option" notes).
            for (k, v) in GAMG_DEFAULTS {
                Options::set_default(&format!("-{prefix}{k}"), v)?;
            }
            from_options(&ksp)?;
        }
        let iterative = ksp.ksp_type()? != "preonly";
        if iterative {
            ksp.set_compute_singular_values(true)?;
        }
        // A MUMPS LDL^T gives the inertia if asked before it factors:
        // ICNTL(24) (null pivots) and, in parallel, ICNTL(13) = 1.
        if ksp.pc_type()? == "cholesky" && ksp.factor_solver()?.as_deref() == Some("mumps") {
            Options::set_default(&format!("-{prefix}mat_mumps_icntl_24"), "1")?;
            Options::set_default(&format!("-{prefix}mat_mumps_icntl_13"), "1")?;
        }
        Ok(LinearSolver {
            ksp,
            strategy,
            prefix: prefix.to_string(),
            _null_space: null_space,
        })
    }

    /// Whether the method in use is iterative (a reused preconditioner then
    /// only costs iterations; with `preonly` it would give a wrong answer).
    pub fn is_iterative(&self) -> Result<bool> {
        Ok(self.ksp.ksp_type()? != "preonly")
    }

    /// Keep (or rebuild at the next solve) the preconditioner.
    pub fn reuse_preconditioner(&self, reuse: bool) -> Result<()> {
        Ok(self.ksp.set_reuse_preconditioner(reuse)?)
    }

    /// Starts each solve from the `x` it is given instead of zero (a
    /// direct solve ignores it).
    pub fn initial_guess_nonzero(&self, on: bool) -> Result<()> {
        Ok(self.ksp.set_initial_guess_nonzero(on)?)
    }

    /// Solves `A x = b` for the matrix given at construction (whose values
    /// may have changed). A diverged solve or a NaN is an error.
    pub fn solve(&self, a: &Mat, b: &PVec, x: &PVec) -> Result<SolveInfo> {
        // Set-up (GAMG hierarchy, or the factorization) timed on its own.
        let t = std::time::Instant::now();
        // A factorization package that does not exist fails here.
        self.ksp
            .set_up()
            .map_err(|e| crate::error::petsc_option_error(e, &self.prefix))?;
        let setup_seconds = t.elapsed().as_secs_f64();
        let rep = self.ksp.solve(b, x)?;
        let ksp_type = self.ksp.ksp_type()?;
        let pc_type = self.ksp.pc_type()?;
        let factor_solver = self.ksp.factor_solver()?;
        if rep.reason < 0 {
            return Err(Error::Numerical(format!(
                "the linear solve failed: {} after {} iterations ({ksp_type} + {pc_type}); no result was written",
                rep.reason_name, rep.iterations
            )));
        }
        let xn = x.norm2()?;
        if !xn.is_finite() {
            return Err(Error::Numerical(format!(
                "the solution contains NaN or Inf ({ksp_type} + {pc_type}, {}); no result was written",
                rep.reason_name
            )));
        }
        let r = b.duplicate()?;
        a.mult(x, &r)?;
        r.axpy(-1.0, b)?;
        let bn = b.norm2()?;
        let rn = r.norm2()?;
        let true_relative_residual = if bn > 0.0 { rn / bn } else { rn };
        let condition_estimate = if ksp_type != "preonly" && rep.iterations > 0 {
            let (emax, emin) = self.ksp.extreme_singular_values()?;
            (emin > 0.0).then(|| emax / emin)
        } else {
            None
        };
        let inertia = if pc_type == "cholesky" && matches!(factor_solver.as_deref(), Some("mumps" | "petsc"))
        {
            Some(self.ksp.factor_inertia()?)
        } else {
            None
        };
        Ok(SolveInfo {
            strategy: self.strategy,
            ksp_type,
            pc_type,
            factor_solver,
            iterations: rep.iterations,
            residual_norm: rep.residual_norm,
            true_relative_residual,
            converged_reason: rep.reason_name,
            condition_estimate,
            inertia,
            fallback: None,
            setup_seconds,
        })
    }
}

/// One GAMG V-cycle on a matrix as an operator (`z = T r`), set up as the
/// solve's own preconditioner (rigid-body near-null space, the tuned
/// defaults, options under `certificate_`): the preconditioner of the
/// stability certificate.
pub struct Preconditioner {
    ksp: Ksp,
    _null_space: NullSpace,
}

impl Preconditioner {
    /// GAMG on `a` (`coords`: block size 2). A set-up that fails
    /// numerically (say, on an indefinite matrix) is `Error::Numerical`.
    pub fn gamg(a: &Mat, coords: &PVec) -> Result<Preconditioner> {
        a.set_symmetric()?;
        let ns = NullSpace::rigid_body(coords)?;
        a.set_near_null_space(&ns)?;
        let ksp = Ksp::new(a)?;
        ksp.set_options_prefix("certificate_")?;
        ksp.set_type("preonly")?;
        ksp.set_pc_type("gamg")?;
        let from_options = |ksp: &Ksp| {
            ksp.set_from_options()
                .map_err(|e| crate::error::petsc_option_error(e, "certificate_"))
        };
        from_options(&ksp)?;
        // The tuned GAMG defaults, once GAMG is known to be the PC (as for
        // the solve: no "unused option" notes under -certificate_pc_type).
        if ksp.pc_type()? == "gamg" {
            for (k, v) in GAMG_DEFAULTS {
                Options::set_default(&format!("-certificate_{k}"), v)?;
            }
            from_options(&ksp)?;
        }
        ksp.set_up()
            .map_err(|e| Error::Numerical(format!("GAMG set-up failed: {e}")))?;
        Ok(Preconditioner { ksp, _null_space: ns })
    }

    /// `z = T r`.
    pub fn apply(&self, r: &PVec, z: &PVec) -> Result<()> {
        let rep = self.ksp.solve(r, z)?;
        if rep.reason < 0 {
            return Err(Error::Numerical(format!(
                "the preconditioner failed: {}",
                rep.reason_name
            )));
        }
        Ok(())
    }
}

/// Solves `A x = b` once (see [`LinearSolver`]). If the iterative solver
/// fails (indefinite matrix or preconditioner, breakdown, iteration cap),
/// the solve is retried with MUMPS LDL^T and the returned info says why,
/// unless `-solver_fallback false`, or the user chose the solver
/// (`-ksp_type`, `-pc_type`) without `-solver_fallback`.
pub fn solve(a: &Mat, b: &PVec, x: &PVec, coords: &PVec, strategy: Strategy, rtol: f64) -> Result<SolveInfo> {
    let first = LinearSolver::new(a, coords, strategy, rtol)?;
    // A solver the user chose (-ksp_type, -pc_type) that fails is an error
    // unless they asked for the fallback; ours falls back unless told not to.
    let chose = Options::has("-ksp_type")? || Options::has("-pc_type")?;
    let fallback = Options::bool("-solver_fallback")?.unwrap_or(!chose);
    match first.solve(a, b, x) {
        Ok(info) => Ok(info),
        Err(Error::Numerical(why)) if first.is_iterative()? && !fallback => Err(Error::Numerical(if chose {
            format!("{why}; the solver was chosen on the command line, so it is not replaced by MUMPS LDL^T (add -solver_fallback to allow it)")
        } else {
            format!("{why}; -solver_fallback false: not retried with MUMPS LDL^T")
        })),
        Err(Error::Numerical(why)) if first.is_iterative()? => {
            drop(first);
            x.set(0.0)?;
            let direct = LinearSolver::with_prefix(a, coords, Strategy::MumpsCholesky, rtol, "fallback_")?;
            let mut info = direct.solve(a, b, x).map_err(|e| match e {
                Error::Numerical(m) => {
                    Error::Numerical(format!("{why}; the direct fallback failed too: {m}"))
                }
                other => other,
            })?;
            info.fallback = Some(why.trim_end_matches("; no result was written").to_string());
            Ok(info)
        }
        Err(e) => Err(e),
    }
}

/// Refuses an indefinite or singular matrix: its LDL^T inertia must have
/// no negative and no zero eigenvalue. `what` names the material and
/// lattice in the message.
///
/// When the springs have k_s < 0 (`negative_shear`: the strategy is the
/// direct solver because of them) the outcome is stated on rank 0, once per
/// `what`: the inertia found, or that the solver options in use gave none,
/// so definiteness was not checked. A direct solve chosen for another
/// reason (`-fracture_solver direct`) is checked the same way but says
/// nothing when it passes.
pub fn check_definite(info: &SolveInfo, what: &str, negative_shear: bool) -> Result<()> {
    if let Some((neg, zero, _)) = info.inertia {
        if neg > 0 || zero > 0 {
            return Err(Error::Numerical(format!(
                "the stiffness matrix is not positive definite ({neg} negative and {zero} zero eigenvalues after the boundary conditions): this lattice cannot represent {what} stably; no result was written"
            )));
        }
    }
    if info.strategy == Strategy::MumpsCholesky && (negative_shear || info.fallback.is_some()) {
        if let Some(note) = definiteness_note(info, what) {
            say_once(&note);
        }
    }
    Ok(())
}

/// The statement [`check_definite`] prints for a k_s < 0 solve that passed.
pub fn definiteness_note(info: &SolveInfo, what: &str) -> Option<String> {
    if info.strategy != Strategy::MumpsCholesky {
        return None;
    }
    if info.fallback.is_some() {
        let (neg, zero, pos) = info.inertia?;
        return Some(format!(
            "dlsm-petsc: the direct fallback's MUMPS LDL^T inertia: {neg} negative, {zero} zero, {pos} positive eigenvalues: the stiffness matrix is positive definite"
        ));
    }
    Some(match info.inertia {
        Some((neg, zero, pos)) => format!(
            "dlsm-petsc: k_s < 0 for {what}: MUMPS LDL^T inertia {neg} negative, {zero} zero, {pos} positive eigenvalues: the stiffness matrix is positive definite"
        ),
        None => format!(
            "dlsm-petsc: warning: k_s < 0 for {what}, but the solver in use ({} + {}) reports no inertia: whether the stiffness matrix is positive definite was not checked",
            info.ksp_type, info.pc_type
        ),
    })
}

/// Prints `line` on rank 0 unless it was printed before (a fracture run
/// checks every step).
fn say_once(line: &str) {
    use mpi::traits::Communicator;
    static SAID: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    if mpi::topology::SimpleCommunicator::world().rank() != 0 {
        return;
    }
    if let Ok(mut said) = SAID.lock() {
        if said.iter().any(|s| s == line) {
            return;
        }
        said.push(line.to_string());
    }
    println!("{line}");
}

/// Lists the solver's options as PETSc prints them under `-help`: a CG +
/// GAMG solver is set up on a tiny matrix (three particles per rank) and
/// reads the options database, as a run's would.
pub fn describe_options(_rank: usize) -> Result<()> {
    let n = 6;
    let a = Mat::aij_preallocated(n, 2, &[3, 3, 3], &[0, 0, 0])?;
    let (lo, _) = a.ownership_range()?;
    for r in lo..lo + n as i32 {
        a.add_values(&[r], &[r], &[1.0])?;
    }
    a.assemble()?;
    let coords = PVec::mpi(n, 2)?;
    coords.write(|c| c.copy_from_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]))?;
    let _ = LinearSolver::new(&a, &coords, Strategy::CgGamg, 1e-8)?;
    Ok(())
}
