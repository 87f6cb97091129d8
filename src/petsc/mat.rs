//! Distributed sparse matrices (`Mat`) and near-null spaces.
use super::{check, sys, to_petsc_int, world, PVec, Result};

/// A PETSc `Mat` on `PETSC_COMM_WORLD`.
pub struct Mat {
    pub(crate) raw: sys::Mat,
}

impl Mat {
    /// A square AIJ matrix with `local_rows` rows on this rank and block
    /// size `bs`, type and options set, not yet preallocated.
    fn aij_shell(local_rows: usize, bs: usize) -> Result<Mat> {
        let mut raw: sys::Mat = std::ptr::null_mut();
        // SAFETY: out-pointer to a local.
        check(unsafe { sys::MatCreate(world(), &mut raw) }, "MatCreate")?;
        let m = Mat { raw };
        let n = to_petsc_int(local_rows)?;
        // SAFETY: m.raw is a valid Mat for all calls below.
        unsafe {
            check(
                sys::MatSetSizes(m.raw, n, n, sys::PETSC_DETERMINE, sys::PETSC_DETERMINE),
                "MatSetSizes",
            )?;
            check(sys::MatSetBlockSize(m.raw, to_petsc_int(bs)?), "MatSetBlockSize")?;
            check(sys::MatSetType(m.raw, sys::MATAIJ.as_ptr().cast()), "MatSetType")?;
            check(sys::MatSetFromOptions(m.raw), "MatSetFromOptions")?;
        }
        Ok(m)
    }

    /// An AIJ matrix (MPIAIJ on several ranks, SeqAIJ on one) with `local_rows`
    /// rows on this rank, block size `bs`, and exact preallocation given per
    /// block row as the number of block columns in the diagonal (`d_nnz`) and
    /// off-diagonal (`o_nnz`) parts. A nonzero outside that pattern is an error.
    /// `-mat_type` from the options database can change the format.
    pub fn aij_preallocated(local_rows: usize, bs: usize, d_nnz: &[i32], o_nnz: &[i32]) -> Result<Mat> {
        assert_eq!(
            d_nnz.len() * bs,
            local_rows,
            "d_nnz must have one entry per block row"
        );
        assert_eq!(
            o_nnz.len(),
            d_nnz.len(),
            "o_nnz must have one entry per block row"
        );
        let m = Mat::aij_shell(local_rows, bs)?;
        // SAFETY: m.raw is a valid Mat; the slices are d_nnz.len() long as
        // PETSc expects (one per local block row).
        unsafe {
            check(
                sys::MatXAIJSetPreallocation(
                    m.raw,
                    to_petsc_int(bs)?,
                    d_nnz.as_ptr(),
                    o_nnz.as_ptr(),
                    std::ptr::null(),
                    std::ptr::null(),
                ),
                "MatXAIJSetPreallocation",
            )?;
            check(
                sys::MatSetOption(m.raw, sys::MAT_NEW_NONZERO_ALLOCATION_ERR, sys::PETSC_TRUE),
                "MatSetOption",
            )?;
        }
        Ok(m)
    }

    /// An assembled AIJ matrix (block size `bs`) whose local rows are given
    /// complete in CSR form: `row_ptr` (local rows + 1 offsets), sorted
    /// global `cols` per row and their `vals`. PETSc copies the arrays and
    /// fixes the sparsity (a new nonzero later is an error).
    pub fn aij_from_csr(bs: usize, row_ptr: &[i32], cols: &[i32], vals: &[f64]) -> Result<Mat> {
        assert!(
            !row_ptr.is_empty() && (row_ptr.len() - 1).is_multiple_of(bs),
            "aij_from_csr: rows not in blocks"
        );
        let n_last = *row_ptr.last().expect("non-empty") as usize;
        assert!(
            cols.len() == n_last && vals.len() == n_last,
            "aij_from_csr: array lengths"
        );
        let m = Mat::aij_shell(row_ptr.len() - 1, bs)?;
        // SAFETY: m.raw is valid; the arrays are as long as PETSc reads
        // (checked above) and PETSc copies them before returning. Each of
        // the two CSR set-ups is a no-op unless the type matches.
        unsafe {
            check(
                sys::MatSeqAIJSetPreallocationCSR(m.raw, row_ptr.as_ptr(), cols.as_ptr(), vals.as_ptr()),
                "MatSeqAIJSetPreallocationCSR",
            )?;
            check(
                sys::MatMPIAIJSetPreallocationCSR(m.raw, row_ptr.as_ptr(), cols.as_ptr(), vals.as_ptr()),
                "MatMPIAIJSetPreallocationCSR",
            )?;
            check(
                sys::MatSetOption(m.raw, sys::MAT_NEW_NONZERO_ALLOCATION_ERR, sys::PETSC_TRUE),
                "MatSetOption",
            )?;
        }
        Ok(m)
    }

    /// Adds a dense `rows x cols` block (row-major) at global indices.
    pub fn add_values(&self, rows: &[i32], cols: &[i32], values: &[f64]) -> Result<()> {
        assert_eq!(
            rows.len() * cols.len(),
            values.len(),
            "add_values: block size mismatch"
        );
        // SAFETY: slices valid for the lengths passed.
        let rc = unsafe {
            sys::MatSetValues(
                self.raw,
                to_petsc_int(rows.len())?,
                rows.as_ptr(),
                to_petsc_int(cols.len())?,
                cols.as_ptr(),
                values.as_ptr(),
                sys::ADD_VALUES,
            )
        };
        check(rc, "MatSetValues")
    }

    /// Final assembly (communicates entries added for other ranks' rows).
    pub fn assemble(&self) -> Result<()> {
        // SAFETY: valid Mat.
        check(
            unsafe { sys::MatAssemblyBegin(self.raw, sys::MAT_FINAL_ASSEMBLY) },
            "MatAssemblyBegin",
        )?;
        check(
            unsafe { sys::MatAssemblyEnd(self.raw, sys::MAT_FINAL_ASSEMBLY) },
            "MatAssemblyEnd",
        )
    }

    /// A copy with the same values and pattern.
    pub fn duplicate(&self) -> Result<Mat> {
        let mut raw: sys::Mat = std::ptr::null_mut();
        // SAFETY: valid Mat, out-pointer to a local.
        check(
            unsafe { sys::MatDuplicate(self.raw, sys::MAT_COPY_VALUES, &mut raw) },
            "MatDuplicate",
        )?;
        Ok(Mat { raw })
    }

    /// Copies the values of `other` (same nonzero pattern) into `self`.
    pub fn copy_from(&self, other: &Mat) -> Result<()> {
        // SAFETY: both valid, same layout and pattern (checked by PETSc).
        check(
            unsafe { sys::MatCopy(other.raw, self.raw, sys::SAME_NONZERO_PATTERN) },
            "MatCopy",
        )
    }

    /// `y = A x`.
    pub fn mult(&self, x: &PVec, y: &PVec) -> Result<()> {
        // SAFETY: valid objects of matching layout.
        check(unsafe { sys::MatMult(self.raw, x.raw, y.raw) }, "MatMult")
    }

    /// Mallocs during assembly, summed over ranks (0 with exact preallocation),
    /// and the global number of stored nonzeros.
    pub fn assembly_info(&self) -> Result<(f64, f64)> {
        let mut info = sys::MatInfo::default();
        // SAFETY: out-pointer to a local MatInfo.
        check(
            unsafe { sys::MatGetInfo(self.raw, sys::MAT_GLOBAL_SUM, &mut info) },
            "MatGetInfo",
        )?;
        Ok((info.mallocs, info.nz_used))
    }

    /// The diagonal into `d`.
    pub fn diagonal(&self, d: &PVec) -> Result<()> {
        // SAFETY: valid objects.
        check(unsafe { sys::MatGetDiagonal(self.raw, d.raw) }, "MatGetDiagonal")
    }

    /// Symmetric elimination of Dirichlet dofs: zeroes the rows and columns
    /// `rows` (global indices, any rank may pass any), puts `diag` on their
    /// diagonal, sets `b[rows] = diag * x[rows]` and moves the known column
    /// contributions to the right-hand side (`b -= A[:, rows] x[rows]`).
    pub fn zero_rows_columns(&self, rows: &[i32], diag: f64, x: &PVec, b: &PVec) -> Result<()> {
        // SAFETY: slice valid for its length; valid Vecs of the Mat's layout.
        let rc = unsafe {
            sys::MatZeroRowsColumns(
                self.raw,
                to_petsc_int(rows.len())?,
                rows.as_ptr(),
                diag,
                x.raw,
                b.raw,
            )
        };
        check(rc, "MatZeroRowsColumns")
    }

    /// Declares the matrix symmetric for good (`MAT_SYMMETRIC` and
    /// `MAT_SYMMETRY_ETERNAL`): GAMG then builds its graph without forming
    /// A + A^T.
    pub fn set_symmetric(&self) -> Result<()> {
        for opt in [sys::MAT_SYMMETRIC, sys::MAT_SYMMETRY_ETERNAL] {
            // SAFETY: valid Mat; an option constant from PETSc's headers.
            check(
                unsafe { sys::MatSetOption(self.raw, opt, sys::PETSC_TRUE) },
                "MatSetOption",
            )?;
        }
        Ok(())
    }

    /// Attaches a near-null space (used by GAMG).
    pub fn set_near_null_space(&self, ns: &NullSpace) -> Result<()> {
        // SAFETY: both valid; PETSc takes its own reference.
        check(
            unsafe { sys::MatSetNearNullSpace(self.raw, ns.raw) },
            "MatSetNearNullSpace",
        )
    }
}

impl Drop for Mat {
    fn drop(&mut self) {
        // SAFETY: created by PETSc, destroyed once.
        let _ = unsafe { sys::MatDestroy(&mut self.raw) };
    }
}

/// A `MatNullSpace`.
pub struct NullSpace {
    raw: sys::MatNullSpace,
}

impl NullSpace {
    /// The rigid-body modes (2 translations, 1 rotation in 2D) from a
    /// coordinate vector with block size 2.
    pub fn rigid_body(coords: &PVec) -> Result<NullSpace> {
        let mut raw: sys::MatNullSpace = std::ptr::null_mut();
        // SAFETY: valid Vec, out-pointer to a local.
        check(
            unsafe { sys::MatNullSpaceCreateRigidBody(coords.raw, &mut raw) },
            "MatNullSpaceCreateRigidBody",
        )?;
        Ok(NullSpace { raw })
    }
}

impl Drop for NullSpace {
    fn drop(&mut self) {
        // SAFETY: created by PETSc, destroyed once.
        let _ = unsafe { sys::MatNullSpaceDestroy(&mut self.raw) };
    }
}
