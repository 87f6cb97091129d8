//! Krylov solvers and preconditioners (`KSP`, `PC`).
use super::{check, comm, cstring, from_cstr, sys, Mat, PVec, Result};

/// A PETSc `KSP` with its `PC`.
pub struct Ksp {
    raw: sys::KSP,
}

/// What a solve did.
#[derive(Debug, Clone)]
pub struct SolveReport {
    /// KSPConvergedReason as an integer (negative: diverged).
    pub reason: i32,
    /// Its name, e.g. `CONVERGED_RTOL`.
    pub reason_name: String,
    /// Iterations taken.
    pub iterations: i32,
    /// The residual norm the KSP monitored.
    pub residual_norm: f64,
}

impl Ksp {
    /// A solver for `A x = b` with `A` also the preconditioning matrix.
    pub fn new(a: &Mat) -> Result<Ksp> {
        let mut raw: sys::KSP = std::ptr::null_mut();
        // SAFETY: out-pointer to a local; valid Mat.
        check(unsafe { sys::KSPCreate(comm(), &mut raw) }, "KSPCreate")?;
        let k = Ksp { raw };
        check(
            unsafe { sys::KSPSetOperators(k.raw, a.raw, a.raw) },
            "KSPSetOperators",
        )?;
        Ok(k)
    }

    fn pc(&self) -> Result<sys::PC> {
        let mut pc: sys::PC = std::ptr::null_mut();
        // SAFETY: valid KSP, out-pointer to a local (borrowed reference).
        check(unsafe { sys::KSPGetPC(self.raw, &mut pc) }, "KSPGetPC")?;
        Ok(pc)
    }

    /// Keeps the current preconditioner when the matrix values change
    /// (`true`), or rebuilds it at the next solve (`false`).
    pub fn set_reuse_preconditioner(&self, reuse: bool) -> Result<()> {
        let flag = if reuse { sys::PETSC_TRUE } else { sys::PETSC_FALSE };
        // SAFETY: valid KSP.
        check(
            unsafe { sys::KSPSetReusePreconditioner(self.raw, flag) },
            "KSPSetReusePreconditioner",
        )
    }

    /// Starts each solve from the contents of `x` (`true`) instead of zero.
    pub fn set_initial_guess_nonzero(&self, on: bool) -> Result<()> {
        let flag = if on { sys::PETSC_TRUE } else { sys::PETSC_FALSE };
        // SAFETY: valid KSP.
        check(
            unsafe { sys::KSPSetInitialGuessNonzero(self.raw, flag) },
            "KSPSetInitialGuessNonzero",
        )
    }

    /// Asks the Krylov method to estimate the extreme singular values (CG
    /// and GMRES do, from their Lanczos/Arnoldi coefficients).
    pub fn set_compute_singular_values(&self, on: bool) -> Result<()> {
        let flag = if on { sys::PETSC_TRUE } else { sys::PETSC_FALSE };
        // SAFETY: valid KSP.
        check(
            unsafe { sys::KSPSetComputeSingularValues(self.raw, flag) },
            "KSPSetComputeSingularValues",
        )
    }

    /// The estimated (largest, smallest) singular values of the
    /// preconditioned operator after a solve.
    pub fn extreme_singular_values(&self) -> Result<(f64, f64)> {
        let (mut emax, mut emin) = (0.0, 0.0);
        // SAFETY: out-pointers to locals.
        check(
            unsafe { sys::KSPComputeExtremeSingularValues(self.raw, &mut emax, &mut emin) },
            "KSPComputeExtremeSingularValues",
        )?;
        Ok((emax, emin))
    }

    /// Inertia (negative, zero, positive eigenvalue counts) of the factored
    /// matrix of a Cholesky PC (MUMPS needs -mat_mumps_icntl_24 1, and
    /// -mat_mumps_icntl_13 1 in parallel, set before the factorization).
    pub fn factor_inertia(&self) -> Result<(i32, i32, i32)> {
        let pc = self.pc()?;
        let mut f: sys::Mat = std::ptr::null_mut();
        // SAFETY: valid factor PC after set-up; F is a borrowed reference.
        check(unsafe { sys::PCFactorGetMatrix(pc, &mut f) }, "PCFactorGetMatrix")?;
        let (mut neg, mut zero, mut pos) = (0, 0, 0);
        // SAFETY: valid factored Mat; out-pointers to locals.
        check(
            unsafe { sys::MatGetInertia(f, &mut neg, &mut zero, &mut pos) },
            "MatGetInertia",
        )?;
        Ok((neg, zero, pos))
    }

    /// Sets the Krylov method (`cg`, `preonly`, ...).
    pub fn set_type(&self, t: &str) -> Result<()> {
        let t = cstring(t, "KSPSetType")?;
        // SAFETY: valid KSP and string.
        check(unsafe { sys::KSPSetType(self.raw, t.as_ptr()) }, "KSPSetType")
    }

    /// Sets the preconditioner (`gamg`, `cholesky`, `lu`, ...).
    pub fn set_pc_type(&self, t: &str) -> Result<()> {
        let t = cstring(t, "PCSetType")?;
        // SAFETY: valid PC and string.
        check(unsafe { sys::PCSetType(self.pc()?, t.as_ptr()) }, "PCSetType")
    }

    /// Sets the factorization package of a factor PC (`mumps`).
    pub fn set_factor_solver(&self, t: &str) -> Result<()> {
        let t = cstring(t, "PCFactorSetMatSolverType")?;
        // SAFETY: valid PC and string.
        check(
            unsafe { sys::PCFactorSetMatSolverType(self.pc()?, t.as_ptr()) },
            "PCFactorSetMatSolverType",
        )
    }

    /// Relative tolerance and iteration cap (others left at PETSc's defaults).
    pub fn set_tolerances(&self, rtol: f64, max_it: i32) -> Result<()> {
        // SAFETY: valid KSP.
        check(
            unsafe {
                sys::KSPSetTolerances(
                    self.raw,
                    rtol,
                    sys::PETSC_DEFAULT as f64,
                    sys::PETSC_DEFAULT as f64,
                    max_it,
                )
            },
            "KSPSetTolerances",
        )
    }

    /// Monitor the true (unpreconditioned) residual, so that rtol means what
    /// it says.
    pub fn set_unpreconditioned_norm(&self) -> Result<()> {
        // SAFETY: valid KSP.
        check(
            unsafe { sys::KSPSetNormType(self.raw, sys::KSP_NORM_UNPRECONDITIONED) },
            "KSPSetNormType",
        )
    }

    /// Prefixes this solver's options (`-PREFIXksp_type`, ...), so that the
    /// plain `-ksp_*` options do not reach it.
    pub fn set_options_prefix(&self, prefix: &str) -> Result<()> {
        let p = cstring(prefix, "KSPSetOptionsPrefix")?;
        // SAFETY: valid KSP and string (PETSc copies it).
        check(
            unsafe { sys::KSPSetOptionsPrefix(self.raw, p.as_ptr()) },
            "KSPSetOptionsPrefix",
        )
    }

    /// Lets `-ksp_*` and `-pc_*` options override everything set so far.
    pub fn set_from_options(&self) -> Result<()> {
        // SAFETY: valid KSP.
        check(unsafe { sys::KSPSetFromOptions(self.raw) }, "KSPSetFromOptions")
    }

    /// Builds the preconditioner (factorization, AMG hierarchy).
    pub fn set_up(&self) -> Result<()> {
        // SAFETY: valid KSP.
        check(unsafe { sys::KSPSetUp(self.raw) }, "KSPSetUp")
    }

    /// Solves `A x = b`. A diverged solve is *not* a PETSc error: check
    /// [`SolveReport::reason`].
    pub fn solve(&self, b: &PVec, x: &PVec) -> Result<SolveReport> {
        // SAFETY: valid objects of matching layout.
        check(unsafe { sys::KSPSolve(self.raw, b.raw, x.raw) }, "KSPSolve")?;
        let mut reason: sys::KSPConvergedReason = 0;
        let mut its: sys::PetscInt = 0;
        let mut rnorm: sys::PetscReal = 0.0;
        // SAFETY: out-pointers to locals.
        unsafe {
            check(
                sys::KSPGetConvergedReason(self.raw, &mut reason),
                "KSPGetConvergedReason",
            )?;
            check(
                sys::KSPGetIterationNumber(self.raw, &mut its),
                "KSPGetIterationNumber",
            )?;
            check(
                sys::KSPGetResidualNorm(self.raw, &mut rnorm),
                "KSPGetResidualNorm",
            )?;
        }
        Ok(SolveReport {
            reason,
            reason_name: reason_name(reason),
            iterations: its,
            residual_norm: rnorm,
        })
    }

    /// The Krylov method in use.
    pub fn ksp_type(&self) -> Result<String> {
        let mut t: sys::KSPType = std::ptr::null();
        // SAFETY: out-pointer to a local.
        check(unsafe { sys::KSPGetType(self.raw, &mut t) }, "KSPGetType")?;
        Ok(from_cstr(t))
    }

    /// The preconditioner in use.
    pub fn pc_type(&self) -> Result<String> {
        let mut t: sys::PCType = std::ptr::null();
        // SAFETY: out-pointer to a local.
        check(unsafe { sys::PCGetType(self.pc()?, &mut t) }, "PCGetType")?;
        Ok(from_cstr(t))
    }

    /// The factorization package of a factor PC, if any.
    pub fn factor_solver(&self) -> Result<Option<String>> {
        let pc = self.pc()?;
        let pc_type = self.pc_type()?;
        if !matches!(pc_type.as_str(), "lu" | "cholesky" | "ilu" | "icc") {
            return Ok(None);
        }
        let mut t: sys::MatSolverType = std::ptr::null();
        // SAFETY: valid factor PC, out-pointer to a local.
        check(
            unsafe { sys::PCFactorGetMatSolverType(pc, &mut t) },
            "PCFactorGetMatSolverType",
        )?;
        Ok(Some(from_cstr(t)))
    }
}

impl Drop for Ksp {
    fn drop(&mut self) {
        // SAFETY: created by PETSc, destroyed once.
        let _ = unsafe { sys::KSPDestroy(&mut self.raw) };
    }
}

/// PETSc's name for a converged reason (without the `KSP_` prefix).
fn reason_name(reason: i32) -> String {
    // In PETSc 3.18 `KSPConvergedReasons` points 11 entries into its table,
    // so it is indexed directly by the reason, from -11 (DIVERGED_PC_FAILED)
    // to 9 (CONVERGED_ATOL_NORMAL).
    if !(-11..=9).contains(&reason) {
        return format!("UNKNOWN({reason})");
    }
    // SAFETY: the index lies inside PETSc's static table (see above).
    let p = unsafe {
        let table = sys::KSPConvergedReasons;
        if table.is_null() {
            return format!("UNKNOWN({reason})");
        }
        *table.offset(reason as isize)
    };
    let name = from_cstr(p);
    if name.is_empty() {
        format!("UNKNOWN({reason})")
    } else {
        name
    }
}
