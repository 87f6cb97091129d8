//! Distributed sparse matrices (`Mat`) and near-null spaces.
use super::{check, comm, sys, to_petsc_int, PVec, Result};

/// A PETSc `Mat` on `PETSC_COMM_WORLD` (or `PETSC_COMM_SELF`, made inside
/// [`super::on_this_rank`]).
pub struct Mat {
    pub(crate) raw: sys::Mat,
}

impl Mat {
    /// A square AIJ matrix with `local_rows` rows on this rank and block
    /// size `bs`, type and options set, not yet preallocated.
    fn aij_shell(local_rows: usize, bs: usize) -> Result<Mat> {
        let mut raw: sys::Mat = std::ptr::null_mut();
        // SAFETY: out-pointer to a local.
        check(unsafe { sys::MatCreate(comm(), &mut raw) }, "MatCreate")?;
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
    /// `-mat_type` from the options database is read here, but the program
    /// refuses any type other than AIJ beforehand (`options::check_matrix_type`).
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

    /// An assembled AIJ matrix (block size `bs`) that adopts this rank's
    /// rows without copying them, in the split form MPIAIJ stores: the
    /// diagonal block (`diag_ptr`, local rows + 1 offsets; its entries first
    /// in `cols`/`vals`, with column numbers local to this rank's columns)
    /// and the off-diagonal block (`off_ptr`, offsets counted from the end of
    /// the diagonal entries; global column numbers). Columns are sorted
    /// within each row of each block. The arrays live as long as the matrix
    /// (PETSc holds them in a container composed with it, so a solver that
    /// keeps a reference keeps them too); the sparsity is fixed (a new
    /// nonzero later is an error). On one rank the off-diagonal block must
    /// be empty and the matrix is SeqAIJ.
    pub fn aij_adopting(
        bs: usize,
        diag_ptr: Vec<i32>,
        off_ptr: Vec<i32>,
        cols: Vec<i32>,
        vals: Vec<f64>,
    ) -> Result<Mat> {
        let m = diag_ptr.len().saturating_sub(1);
        assert!(
            !diag_ptr.is_empty() && off_ptr.len() == m + 1 && m.is_multiple_of(bs),
            "aij_adopting: rows not in blocks"
        );
        let (nd, no) = (diag_ptr[m] as usize, off_ptr[m] as usize);
        assert!(
            cols.len() == nd + no && vals.len() == nd + no,
            "aij_adopting: array lengths"
        );
        let mut size: std::os::raw::c_int = 0;
        // SAFETY: valid communicator, out-pointer to a local.
        unsafe { mpi::ffi::MPI_Comm_size(comm(), &mut size) };
        let mut arrays = Box::new(Adopted {
            diag_ptr,
            off_ptr,
            cols,
            vals,
        });
        let n = to_petsc_int(m)?;
        let mut raw: sys::Mat = std::ptr::null_mut();
        let a = &mut *arrays;
        let (dc, dv) = (a.cols.as_mut_ptr(), a.vals.as_mut_ptr());
        // SAFETY: the pointers address the boxed vectors' buffers, as long
        // as PETSc reads (checked above); the buffers never move or change
        // length while the matrix lives (the box is handed to PETSc below).
        // If a call fails the arrays are leaked rather than freed under a
        // half-built matrix.
        let created = unsafe {
            if size == 1 {
                assert!(no == 0, "aij_adopting: off-diagonal entries on one rank");
                sys::MatCreateSeqAIJWithArrays(comm(), n, n, a.diag_ptr.as_mut_ptr(), dc, dv, &mut raw)
            } else {
                sys::MatCreateMPIAIJWithSplitArrays(
                    comm(),
                    n,
                    n,
                    sys::PETSC_DETERMINE,
                    sys::PETSC_DETERMINE,
                    a.diag_ptr.as_mut_ptr(),
                    dc,
                    dv,
                    a.off_ptr.as_mut_ptr(),
                    dc.add(nd),
                    dv.add(nd),
                    &mut raw,
                )
            }
        };
        if let Err(e) = check(created, "MatCreate(MPI|Seq)AIJWith(Split)Arrays") {
            std::mem::forget(arrays);
            return Err(e);
        }
        let mat = Mat { raw };
        let mut container: sys::PetscContainer = std::ptr::null_mut();
        let ptr = Box::into_raw(arrays);
        // SAFETY: valid Mat and container; the container owns `ptr` from
        // here on and frees it through `free_adopted` when the last
        // reference to the matrix is destroyed.
        unsafe {
            check(
                sys::PetscContainerCreate(comm(), &mut container),
                "PetscContainerCreate",
            )?;
            check(
                sys::PetscContainerSetPointer(container, ptr.cast()),
                "PetscContainerSetPointer",
            )?;
            check(
                sys::PetscContainerSetUserDestroy(container, Some(free_adopted)),
                "PetscContainerSetUserDestroy",
            )?;
            let composed = sys::PetscObjectCompose(
                mat.raw as sys::PetscObject,
                c"dlsm_adopted_arrays".as_ptr(),
                container as sys::PetscObject,
            );
            check(
                sys::PetscContainerDestroy(&mut container),
                "PetscContainerDestroy",
            )?;
            check(composed, "PetscObjectCompose")?;
            let b = to_petsc_int(bs)?;
            check(sys::MatSetBlockSizes(mat.raw, b, b), "MatSetBlockSizes")?;
            check(
                sys::MatSetOption(mat.raw, sys::MAT_NEW_NONZERO_ALLOCATION_ERR, sys::PETSC_TRUE),
                "MatSetOption",
            )?;
        }
        Ok(mat)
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

    /// The global rows `[first, end)` this rank owns.
    pub fn ownership_range(&self) -> Result<(i32, i32)> {
        let (mut lo, mut hi) = (0, 0);
        // SAFETY: valid Mat; out-pointers to locals.
        check(
            unsafe { sys::MatGetOwnershipRange(self.raw, &mut lo, &mut hi) },
            "MatGetOwnershipRange",
        )?;
        Ok((lo, hi))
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

/// The arrays a matrix made by [`Mat::aij_adopting`] stores its entries in.
struct Adopted {
    diag_ptr: Vec<i32>,
    off_ptr: Vec<i32>,
    cols: Vec<i32>,
    vals: Vec<f64>,
}

/// The container's destructor: frees the adopted arrays.
unsafe extern "C" fn free_adopted(p: *mut std::os::raw::c_void) -> sys::PetscErrorCode {
    if !p.is_null() {
        // SAFETY: `p` came from `Box::into_raw` in `aij_adopting` and PETSc
        // calls this once.
        drop(unsafe { Box::from_raw(p.cast::<Adopted>()) });
    }
    0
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
