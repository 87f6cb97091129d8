//! PETSc's HDF5 viewer: distributed vectors and integer arrays written
//! collectively into one HDF5 file (parallel HDF5 underneath), each rank
//! its own rows, in the global order of the vector.
use super::{check, comm, cstring, sys, to_petsc_int, PVec, Result};
use std::path::Path;

/// An HDF5 file open for writing on `PETSC_COMM_WORLD` (or `PETSC_COMM_SELF`,
/// made inside [`super::on_this_rank`]).
pub struct Hdf5 {
    raw: sys::PetscViewer,
}

impl Hdf5 {
    /// Creates (or truncates) `path`. Collective.
    pub fn create(path: &Path) -> Result<Hdf5> {
        let name = cstring(&path.to_string_lossy(), "PetscViewerFileSetName")?;
        let mut raw: sys::PetscViewer = std::ptr::null_mut();
        // SAFETY: out-pointer to a local; comm() is a valid communicator.
        check(
            unsafe { sys::PetscViewerCreate(comm(), &mut raw) },
            "PetscViewerCreate",
        )?;
        let v = Hdf5 { raw };
        // SAFETY: v.raw is a valid viewer; the type name is PETSc's own
        // NUL-terminated constant; `name` outlives the calls.
        check(
            unsafe { sys::PetscViewerSetType(v.raw, sys::PETSCVIEWERHDF5.as_ptr().cast()) },
            "PetscViewerSetType",
        )?;
        check(
            unsafe { sys::PetscViewerFileSetMode(v.raw, sys::FILE_MODE_WRITE) },
            "PetscViewerFileSetMode",
        )?;
        check(
            unsafe { sys::PetscViewerFileSetName(v.raw, name.as_ptr()) },
            "PetscViewerFileSetName",
        )?;
        Ok(v)
    }

    /// Writes `v` as the dataset `/name` (N / bs rows of its block size
    /// bs). Collective.
    pub fn write_vec(&self, v: &PVec, name: &str) -> Result<()> {
        let n = cstring(name, "PetscObjectSetName")?;
        // SAFETY: v.raw is a valid Vec (a PetscObject); `n` is copied.
        check(
            unsafe { sys::PetscObjectSetName(v.raw as sys::PetscObject, n.as_ptr()) },
            "PetscObjectSetName",
        )?;
        // SAFETY: valid Vec and viewer.
        check(unsafe { sys::VecView(v.raw, self.raw) }, "VecView")
    }

    /// Writes this rank's `local` integers, `block` per row, as its rows
    /// of the dataset `/name` (rank order). Collective.
    pub fn write_ints(&self, local: &[i32], block: usize, name: &str) -> Result<()> {
        let n = cstring(name, "PetscObjectSetName")?;
        let (len, block) = (to_petsc_int(local.len())?, to_petsc_int(block)?);
        let mut is: sys::IS = std::ptr::null_mut();
        // SAFETY: PETSc copies `local` (PETSC_COPY_VALUES); out-pointer to a
        // local.
        check(
            unsafe { sys::ISCreateGeneral(comm(), len, local.as_ptr(), sys::PETSC_COPY_VALUES, &mut is) },
            "ISCreateGeneral",
        )?;
        // SAFETY: `is` is valid until ISDestroy below.
        let r = check(unsafe { sys::ISSetBlockSize(is, block) }, "ISSetBlockSize")
            .and_then(|()| {
                check(
                    unsafe { sys::PetscObjectSetName(is as sys::PetscObject, n.as_ptr()) },
                    "PetscObjectSetName",
                )
            })
            .and_then(|()| check(unsafe { sys::ISView(is, self.raw) }, "ISView"));
        // SAFETY: destroys the IS made above.
        let d = check(unsafe { sys::ISDestroy(&mut is) }, "ISDestroy");
        r.and(d)
    }
}

impl Drop for Hdf5 {
    fn drop(&mut self) {
        // SAFETY: the viewer is valid and destroyed once (closes the file).
        let _ = unsafe { sys::PetscViewerDestroy(&mut self.raw) };
    }
}
