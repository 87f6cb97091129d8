//! PETSc's options database: our own options (`-case`, `-E`, ...) are read
//! from the same database as PETSc's, so one command line serves both.
use super::{check, cstring, sys, Result};
use std::os::raw::c_char;

/// Access to the global options database.
#[derive(Debug, Clone, Copy)]
pub struct Options;

impl Options {
    /// The value of `-name` as a string, if it was given.
    pub fn string(name: &str) -> Result<Option<String>> {
        let key = cstring(name, "PetscOptionsGetString")?;
        let mut buf = vec![0 as c_char; 4096];
        let mut set: sys::PetscBool = sys::PETSC_FALSE;
        // SAFETY: the buffer is writable for buf.len() bytes.
        let rc = unsafe {
            sys::PetscOptionsGetString(
                std::ptr::null_mut(),
                std::ptr::null(),
                key.as_ptr(),
                buf.as_mut_ptr(),
                buf.len(),
                &mut set,
            )
        };
        check(rc, "PetscOptionsGetString")?;
        if set == sys::PETSC_FALSE {
            return Ok(None);
        }
        Ok(Some(super::from_cstr(buf.as_ptr())))
    }

    /// The value of `-name` as a real, if given (PETSc checks the syntax).
    pub fn real(name: &str) -> Result<Option<f64>> {
        let key = cstring(name, "PetscOptionsGetReal")?;
        let mut v: sys::PetscReal = 0.0;
        let mut set: sys::PetscBool = sys::PETSC_FALSE;
        // SAFETY: pointers to locals.
        let rc = unsafe {
            sys::PetscOptionsGetReal(
                std::ptr::null_mut(),
                std::ptr::null(),
                key.as_ptr(),
                &mut v,
                &mut set,
            )
        };
        check(rc, "PetscOptionsGetReal")?;
        Ok((set != sys::PETSC_FALSE).then_some(v))
    }

    /// The value of `-name` as an integer, if given.
    pub fn int(name: &str) -> Result<Option<i64>> {
        let key = cstring(name, "PetscOptionsGetInt")?;
        let mut v: sys::PetscInt = 0;
        let mut set: sys::PetscBool = sys::PETSC_FALSE;
        // SAFETY: pointers to locals.
        let rc = unsafe {
            sys::PetscOptionsGetInt(
                std::ptr::null_mut(),
                std::ptr::null(),
                key.as_ptr(),
                &mut v,
                &mut set,
            )
        };
        check(rc, "PetscOptionsGetInt")?;
        Ok((set != sys::PETSC_FALSE).then_some(i64::from(v)))
    }

    /// The value of `-name` as a boolean (`-name` alone means true).
    pub fn bool(name: &str) -> Result<Option<bool>> {
        let key = cstring(name, "PetscOptionsGetBool")?;
        let mut v: sys::PetscBool = sys::PETSC_FALSE;
        let mut set: sys::PetscBool = sys::PETSC_FALSE;
        // SAFETY: pointers to locals.
        let rc = unsafe {
            sys::PetscOptionsGetBool(
                std::ptr::null_mut(),
                std::ptr::null(),
                key.as_ptr(),
                &mut v,
                &mut set,
            )
        };
        check(rc, "PetscOptionsGetBool")?;
        Ok((set != sys::PETSC_FALSE).then_some(v != sys::PETSC_FALSE))
    }

    /// Whether `-name` appears at all (and marks it used).
    pub fn has(name: &str) -> Result<bool> {
        let key = cstring(name, "PetscOptionsHasName")?;
        let mut set: sys::PetscBool = sys::PETSC_FALSE;
        // SAFETY: pointers to locals.
        let rc = unsafe {
            sys::PetscOptionsHasName(std::ptr::null_mut(), std::ptr::null(), key.as_ptr(), &mut set)
        };
        check(rc, "PetscOptionsHasName")?;
        Ok(set != sys::PETSC_FALSE)
    }

    /// Every option in the database as PETSc lists it (`-name value ...`):
    /// the command line, PETSC_OPTIONS and `-options_file` files together.
    pub fn all() -> Result<String> {
        let mut s: *mut c_char = std::ptr::null_mut();
        // SAFETY: PETSc allocates the string and writes its pointer to `s`.
        let rc = unsafe { sys::PetscOptionsGetAll(std::ptr::null_mut(), &mut s) };
        check(rc, "PetscOptionsGetAll")?;
        if s.is_null() {
            return Ok(String::new());
        }
        // The string (one per summary.json) is left to PETSc's allocator:
        // PetscFree is a macro over a function pointer, not a symbol.
        Ok(super::from_cstr(s))
    }

    /// Whether `-help` was given.
    pub fn help() -> Result<bool> {
        let mut set: sys::PetscBool = sys::PETSC_FALSE;
        // SAFETY: pointer to a local.
        let rc = unsafe { sys::PetscOptionsHasHelp(std::ptr::null_mut(), &mut set) };
        check(rc, "PetscOptionsHasHelp")?;
        Ok(set != sys::PETSC_FALSE)
    }

    /// Sets `-name value` unless the user already gave `-name` (a default
    /// that the command line overrides).
    pub fn set_default(name: &str, value: &str) -> Result<()> {
        if Self::has(name)? {
            return Ok(());
        }
        let key = cstring(name, "PetscOptionsSetValue")?;
        let val = cstring(value, "PetscOptionsSetValue")?;
        // SAFETY: both strings live across the call; PETSc copies them.
        let rc = unsafe { sys::PetscOptionsSetValue(std::ptr::null_mut(), key.as_ptr(), val.as_ptr()) };
        check(rc, "PetscOptionsSetValue")
    }

    /// How many options were set but never queried.
    pub fn unused_count() -> Result<i32> {
        let mut n: sys::PetscInt = 0;
        // SAFETY: pointer to a local.
        let rc = unsafe { sys::PetscOptionsAllUsed(std::ptr::null_mut(), &mut n) };
        check(rc, "PetscOptionsAllUsed")?;
        Ok(n)
    }

    /// Prints the options nobody used, as `-options_left` does (rank 0).
    pub fn report_unused() -> Result<()> {
        // SAFETY: no pointers besides the global database.
        let rc = unsafe { sys::PetscOptionsLeft(std::ptr::null_mut()) };
        check(rc, "PetscOptionsLeft")
    }
}
