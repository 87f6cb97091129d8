//! Distributed vectors (`Vec`) and scatters (`VecScatter`).
use super::{check, comm, sys, to_petsc_int, Result};

/// A PETSc `Vec` on `PETSC_COMM_WORLD` (or `PETSC_COMM_SELF`, made inside
/// [`super::on_this_rank`]).
pub struct PVec {
    pub(crate) raw: sys::Vec,
}

impl PVec {
    /// A distributed vector with `local` entries on this rank.
    pub fn mpi(local: usize, block_size: usize) -> Result<PVec> {
        let mut raw: sys::Vec = std::ptr::null_mut();
        // SAFETY: out-pointer to a local; comm() is a valid communicator.
        let rc = unsafe { sys::VecCreateMPI(comm(), to_petsc_int(local)?, sys::PETSC_DETERMINE, &mut raw) };
        check(rc, "VecCreateMPI")?;
        let v = PVec { raw };
        // SAFETY: raw is a valid Vec.
        check(
            unsafe { sys::VecSetBlockSize(v.raw, to_petsc_int(block_size)?) },
            "VecSetBlockSize",
        )?;
        Ok(v)
    }

    /// A new vector with the same layout, entries zero.
    pub fn duplicate(&self) -> Result<PVec> {
        let mut raw: sys::Vec = std::ptr::null_mut();
        // SAFETY: self.raw is valid; out-pointer to a local.
        check(unsafe { sys::VecDuplicate(self.raw, &mut raw) }, "VecDuplicate")?;
        let v = PVec { raw };
        v.set(0.0)?;
        Ok(v)
    }

    /// Sets every entry to `a`.
    pub fn set(&self, a: f64) -> Result<()> {
        // SAFETY: valid Vec.
        check(unsafe { sys::VecSet(self.raw, a) }, "VecSet")
    }

    /// Copies `other` into `self` (same layout).
    pub fn copy_from(&self, other: &PVec) -> Result<()> {
        // SAFETY: both valid.
        check(unsafe { sys::VecCopy(other.raw, self.raw) }, "VecCopy")
    }

    /// `self *= a`.
    pub fn scale(&self, a: f64) -> Result<()> {
        // SAFETY: valid Vec.
        check(unsafe { sys::VecScale(self.raw, a) }, "VecScale")
    }

    /// `self += a * x`.
    pub fn axpy(&self, a: f64, x: &PVec) -> Result<()> {
        // SAFETY: both valid.
        check(unsafe { sys::VecAXPY(self.raw, a, x.raw) }, "VecAXPY")
    }

    /// Adds `values` at global `indices` (any rank's entries); call
    /// [`PVec::assemble`] afterwards.
    pub fn add_values(&self, indices: &[i32], values: &[f64]) -> Result<()> {
        assert_eq!(indices.len(), values.len(), "add_values: length mismatch");
        // SAFETY: slices are valid for their lengths.
        let rc = unsafe {
            sys::VecSetValues(
                self.raw,
                to_petsc_int(indices.len())?,
                indices.as_ptr(),
                values.as_ptr(),
                sys::ADD_VALUES,
            )
        };
        check(rc, "VecSetValues")
    }

    /// Finishes `add_values` (communicates off-rank entries).
    pub fn assemble(&self) -> Result<()> {
        // SAFETY: valid Vec.
        check(unsafe { sys::VecAssemblyBegin(self.raw) }, "VecAssemblyBegin")?;
        check(unsafe { sys::VecAssemblyEnd(self.raw) }, "VecAssemblyEnd")
    }

    /// Number of entries on this rank.
    pub fn local_size(&self) -> Result<usize> {
        let mut n: sys::PetscInt = 0;
        // SAFETY: out-pointer to a local.
        check(
            unsafe { sys::VecGetLocalSize(self.raw, &mut n) },
            "VecGetLocalSize",
        )?;
        Ok(usize::try_from(n).unwrap_or(0))
    }

    /// Global number of entries.
    pub fn size(&self) -> Result<usize> {
        let mut n: sys::PetscInt = 0;
        // SAFETY: out-pointer to a local.
        check(unsafe { sys::VecGetSize(self.raw, &mut n) }, "VecGetSize")?;
        Ok(usize::try_from(n).unwrap_or(0))
    }

    /// Reads this rank's entries.
    pub fn read<T>(&self, f: impl FnOnce(&[f64]) -> T) -> Result<T> {
        let n = self.local_size()?;
        let mut p: *const f64 = std::ptr::null();
        // SAFETY: PETSc hands out n readable entries until the restore call.
        check(
            unsafe { sys::VecGetArrayRead(self.raw, &mut p) },
            "VecGetArrayRead",
        )?;
        let slice = if n == 0 {
            &[][..]
        } else {
            unsafe { std::slice::from_raw_parts(p, n) }
        };
        let out = f(slice);
        check(
            unsafe { sys::VecRestoreArrayRead(self.raw, &mut p) },
            "VecRestoreArrayRead",
        )?;
        Ok(out)
    }

    /// Writes this rank's entries.
    pub fn write<T>(&self, f: impl FnOnce(&mut [f64]) -> T) -> Result<T> {
        let n = self.local_size()?;
        let mut p: *mut f64 = std::ptr::null_mut();
        // SAFETY: PETSc hands out n writable entries until the restore call.
        check(unsafe { sys::VecGetArray(self.raw, &mut p) }, "VecGetArray")?;
        let slice = if n == 0 {
            &mut [][..]
        } else {
            unsafe { std::slice::from_raw_parts_mut(p, n) }
        };
        let out = f(slice);
        check(
            unsafe { sys::VecRestoreArray(self.raw, &mut p) },
            "VecRestoreArray",
        )?;
        Ok(out)
    }

    /// The 2-norm.
    pub fn norm2(&self) -> Result<f64> {
        let mut r = 0.0;
        // SAFETY: out-pointer to a local.
        check(unsafe { sys::VecNorm(self.raw, sys::NORM_2, &mut r) }, "VecNorm")?;
        Ok(r)
    }

    /// The inner product with `other`.
    pub fn dot(&self, other: &PVec) -> Result<f64> {
        let mut r = 0.0;
        // SAFETY: both valid; out-pointer to a local.
        check(unsafe { sys::VecDot(self.raw, other.raw, &mut r) }, "VecDot")?;
        Ok(r)
    }

    /// The whole vector on rank 0 (an empty vector on the other ranks).
    pub fn gather_to_zero(&self) -> Result<Vec<f64>> {
        let sc = Scatter::to_zero(self)?;
        sc.run(self)?;
        sc.target.read(|s| s.to_vec())
    }

    /// The whole vector on every rank.
    pub fn gather_to_all(&self) -> Result<Vec<f64>> {
        let sc = Scatter::to_all(self)?;
        sc.run(self)?;
        sc.target.read(|s| s.to_vec())
    }
}

impl Drop for PVec {
    fn drop(&mut self) {
        // SAFETY: raw was created by PETSc and is destroyed once.
        let _ = unsafe { sys::VecDestroy(&mut self.raw) };
    }
}

/// A `VecScatter` from a distributed vector into a sequential one.
pub struct Scatter {
    raw: sys::VecScatter,
    /// The vector the scatter fills.
    pub target: PVec,
}

impl Scatter {
    /// Everything to rank 0.
    pub fn to_zero(v: &PVec) -> Result<Scatter> {
        let mut raw: sys::VecScatter = std::ptr::null_mut();
        let mut t: sys::Vec = std::ptr::null_mut();
        // SAFETY: out-pointers to locals.
        check(
            unsafe { sys::VecScatterCreateToZero(v.raw, &mut raw, &mut t) },
            "VecScatterCreateToZero",
        )?;
        Ok(Scatter {
            raw,
            target: PVec { raw: t },
        })
    }

    /// Everything to every rank.
    pub fn to_all(v: &PVec) -> Result<Scatter> {
        let mut raw: sys::VecScatter = std::ptr::null_mut();
        let mut t: sys::Vec = std::ptr::null_mut();
        // SAFETY: out-pointers to locals.
        check(
            unsafe { sys::VecScatterCreateToAll(v.raw, &mut raw, &mut t) },
            "VecScatterCreateToAll",
        )?;
        Ok(Scatter {
            raw,
            target: PVec { raw: t },
        })
    }

    /// The entries `dofs` of `v` (global indices, owned by any rank) into
    /// a distributed vector whose local part on this rank holds them, in
    /// the order of `dofs`: each rank gets what it names, and nothing else
    /// travels. Collective.
    pub fn to_local(v: &PVec, dofs: &[i32]) -> Result<Scatter> {
        let target = PVec::mpi(dofs.len(), 1)?;
        let (mut lo, mut hi) = (0, 0);
        // SAFETY: valid Vec; out-pointers to locals.
        check(
            unsafe { sys::VecGetOwnershipRange(target.raw, &mut lo, &mut hi) },
            "VecGetOwnershipRange",
        )?;
        let mine: Vec<i32> = (lo..hi).collect();
        let n = to_petsc_int(dofs.len())?;
        let index_set = |ids: &[i32]| -> Result<sys::IS> {
            let mut is: sys::IS = std::ptr::null_mut();
            // SAFETY: PETSc copies `ids` (PETSC_COPY_VALUES); out-pointer
            // to a local.
            check(
                unsafe { sys::ISCreateGeneral(comm(), n, ids.as_ptr(), sys::PETSC_COPY_VALUES, &mut is) },
                "ISCreateGeneral",
            )?;
            Ok(is)
        };
        let mut ix = index_set(dofs)?;
        let mut iy = match index_set(&mine) {
            Ok(is) => is,
            Err(e) => {
                // SAFETY: destroys the IS made above.
                let _ = unsafe { sys::ISDestroy(&mut ix) };
                return Err(e);
            }
        };
        let mut raw: sys::VecScatter = std::ptr::null_mut();
        // SAFETY: valid Vecs and index sets of equal local lengths;
        // out-pointer to a local.
        let r = check(
            unsafe { sys::VecScatterCreate(v.raw, ix, target.raw, iy, &mut raw) },
            "VecScatterCreate",
        );
        // SAFETY: destroys the two index sets made above (the scatter keeps
        // what it needs).
        unsafe {
            let _ = sys::ISDestroy(&mut ix);
            let _ = sys::ISDestroy(&mut iy);
        }
        r?;
        Ok(Scatter { raw, target })
    }

    /// Copies `source` into `self.target`.
    pub fn run(&self, source: &PVec) -> Result<()> {
        // SAFETY: the scatter was made for this layout.
        check(
            unsafe {
                sys::VecScatterBegin(
                    self.raw,
                    source.raw,
                    self.target.raw,
                    sys::INSERT_VALUES,
                    sys::SCATTER_FORWARD,
                )
            },
            "VecScatterBegin",
        )?;
        check(
            unsafe {
                sys::VecScatterEnd(
                    self.raw,
                    source.raw,
                    self.target.raw,
                    sys::INSERT_VALUES,
                    sys::SCATTER_FORWARD,
                )
            },
            "VecScatterEnd",
        )
    }
}

impl Drop for Scatter {
    fn drop(&mut self) {
        // SAFETY: created by PETSc, destroyed once.
        let _ = unsafe { sys::VecScatterDestroy(&mut self.raw) };
    }
}
