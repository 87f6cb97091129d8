//! Safe wrappers over the PETSc C API: the only module of the crate that
//! contains `unsafe`.
//!
//! One type per PETSc object ([`PVec`], [`Mat`], [`Ksp`], [`NullSpace`],
//! [`Scatter`]); `Drop` calls the matching `XxxDestroy`. Every C call's error
//! code becomes a [`PetscError`] that names the function. Objects live on
//! `PETSC_COMM_WORLD`, which PETSc takes from `MPI_COMM_WORLD` of the rsmpi
//! universe initialised before [`Petsc::init`], except those created inside
//! [`on_this_rank`], which live on `PETSC_COMM_SELF` (a small problem one
//! rank solves alone).
#![allow(unsafe_code)]

pub mod sys {
    //! The bindgen output (see build.rs for the allowlist).
    #![allow(
        non_upper_case_globals,
        non_camel_case_types,
        non_snake_case,
        dead_code,
        missing_docs,
        rustdoc::all,
        clippy::all
    )]
    pub use mpi::ffi::MPI_Comm;
    include!(concat!(env!("OUT_DIR"), "/petsc_bindings.rs"));
}

mod ksp;
mod mat;
mod options;
mod partition;
mod vec;
mod viewer;

pub use ksp::{Ksp, SolveReport};
pub use mat::{Mat, NullSpace};
pub use options::Options;
pub use partition::ptscotch;
pub use vec::{PVec, Scatter};
pub use viewer::Hdf5;

use std::ffi::{CStr, CString};
use std::os::raw::{c_char, c_int, c_void};
use std::sync::Mutex;

// The code assumes Debian's configuration; build.rs checks petscconf.h, and
// these assertions check what bindgen produced from it.
const _: () = assert!(std::mem::size_of::<sys::PetscInt>() == 4);
const _: () = assert!(std::mem::size_of::<sys::PetscScalar>() == 8);

/// A failed PETSc call: the function, its error code and PETSc's message.
#[derive(Debug, Clone, thiserror::Error)]
#[error("PETSc error {code} in {function}{}: {message}", origin_text(.function, .origin))]
pub struct PetscError {
    /// PETSc's error code (`PetscErrorCode`).
    pub code: i32,
    /// The C function that returned it.
    pub function: &'static str,
    /// The PETSc function that detected the error (may be `function`
    /// itself or one it called; empty if unknown).
    pub origin: String,
    /// PETSc's message: the text the detecting function gave (e.g. "Unable
    /// to find requested KSP type bogus"), or the code's generic text.
    pub message: String,
}

fn origin_text(function: &str, origin: &str) -> String {
    if origin.is_empty() || origin == function {
        String::new()
    } else {
        format!(" (from {origin})")
    }
}

/// Result of a PETSc call.
pub type Result<T> = std::result::Result<T, PetscError>;

/// The message and function of the last error PETSc detected (its
/// `PETSC_ERROR_INITIAL` call of the error handler), taken by [`check`].
static LAST_ERROR: Mutex<Option<(String, String)>> = Mutex::new(None);

/// Our PETSc error handler: records the first message of an error (the one
/// that says what went wrong, e.g. "Unable to find requested KSP type
/// bogus") instead of printing PETSc's traceback, and returns the code so
/// that the error propagates to [`check`], which puts the message into the
/// [`PetscError`]. It must not unwind into C: nothing here panics (a
/// poisoned lock is skipped).
unsafe extern "C" fn record_error(
    _comm: sys::MPI_Comm,
    _line: c_int,
    func: *const c_char,
    _file: *const c_char,
    code: sys::PetscErrorCode,
    kind: sys::PetscErrorType,
    message: *const c_char,
    _ctx: *mut c_void,
) -> sys::PetscErrorCode {
    if kind == sys::PETSC_ERROR_INITIAL {
        // One line: PETSc's multi-line messages become "first; second".
        let text = from_cstr(message)
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join("; ");
        let func = from_cstr(func);
        if let Ok(mut last) = LAST_ERROR.lock() {
            *last = Some((func, text));
        }
    }
    code
}

/// Installs [`record_error`] as PETSc's error handler. Called before
/// `PetscInitialize` so that errors inside it (an unreadable
/// `-options_file`) are recorded too.
fn install_error_handler() -> Result<()> {
    // SAFETY: the handler has PETSc's signature and lives for the whole
    // program; PETSc copies the pointer into its handler stack.
    let rc = unsafe { sys::PetscPushErrorHandler(Some(record_error), std::ptr::null_mut()) };
    if rc != 0 {
        return Err(PetscError {
            code: rc,
            function: "PetscPushErrorHandler",
            origin: String::new(),
            message: "cannot install the error handler".into(),
        });
    }
    Ok(())
}

/// Turns a PETSc error code into a `Result`, with PETSc's own message for
/// it (recorded by our error handler) or, failing that, the code's text.
pub(crate) fn check(code: sys::PetscErrorCode, function: &'static str) -> Result<()> {
    if code == 0 {
        return Ok(());
    }
    let recorded = LAST_ERROR.lock().ok().and_then(|mut l| l.take());
    let (origin, message) = match recorded {
        Some((origin, text)) if !text.is_empty() => (origin, text),
        other => {
            let origin = other.map(|(o, _)| o).unwrap_or_default();
            let mut text: *const c_char = std::ptr::null();
            // SAFETY: PetscErrorMessage only writes a pointer to a static string.
            let rc = unsafe { sys::PetscErrorMessage(code, &mut text, std::ptr::null_mut()) };
            let message = if rc == 0 && !text.is_null() {
                // SAFETY: PETSc returned a NUL-terminated static string.
                unsafe { CStr::from_ptr(text) }.to_string_lossy().into_owned()
            } else {
                format!("error code {code}")
            };
            (origin, message)
        }
    };
    Err(PetscError {
        code,
        function,
        origin,
        message,
    })
}

/// Converts a Rust string to a C string for PETSc; interior NULs are an error.
pub(crate) fn cstring(s: &str, function: &'static str) -> Result<CString> {
    CString::new(s).map_err(|_| PetscError {
        code: 62,
        function,
        origin: String::new(),
        message: format!("argument {s:?} contains a NUL byte"),
    })
}

/// Converts a NUL-terminated PETSc type name to a `String`.
pub(crate) fn from_cstr(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: PETSc type names are NUL-terminated static strings.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// A PETSc log stage under one of our stage names, pushed while the guard
/// lives: `-log_view` then reports each of our stages (lattice, assembly,
/// solve, ...) as its own section. Registered on first use; every rank
/// pushes the same stages in the same order.
pub struct LogStage(());

impl LogStage {
    /// Pushes the stage `name` (registering it the first time).
    pub fn push(name: &str) -> Result<LogStage> {
        let c = cstring(name, "PetscLogStageGetId")?;
        let mut id: sys::PetscLogStage = -1;
        // SAFETY: c is NUL-terminated; id is written by PETSc (-1: unknown).
        check(
            unsafe { sys::PetscLogStageGetId(c.as_ptr(), &mut id) },
            "PetscLogStageGetId",
        )?;
        if id < 0 {
            // SAFETY: as above; PETSc copies the name.
            check(
                unsafe { sys::PetscLogStageRegister(c.as_ptr(), &mut id) },
                "PetscLogStageRegister",
            )?;
        }
        // SAFETY: id is a registered stage.
        check(unsafe { sys::PetscLogStagePush(id) }, "PetscLogStagePush")?;
        Ok(LogStage(()))
    }
}

impl Drop for LogStage {
    fn drop(&mut self) {
        // SAFETY: pops the stage this guard pushed (guards nest as stages do).
        let _ = unsafe { sys::PetscLogStagePop() };
    }
}

/// PETSc's version string (e.g. "Release Version 3.18.5, Feb 27, 2023").
pub fn version() -> Result<String> {
    let mut buf = vec![0 as c_char; 256];
    // SAFETY: the buffer is 256 chars long, as told.
    check(
        unsafe { sys::PetscGetVersion(buf.as_mut_ptr(), buf.len()) },
        "PetscGetVersion",
    )?;
    // SAFETY: PETSc wrote a NUL-terminated string into the buffer.
    let s = unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_string_lossy()
        .into_owned();
    Ok(s.trim_start_matches("PETSc ")
        .trim_start_matches("Petsc ")
        .trim()
        .to_string())
}

/// Converts a `usize` count or index to `PetscInt`, failing loudly when the
/// problem outgrows 32-bit indices instead of wrapping.
pub fn to_petsc_int(n: usize) -> Result<sys::PetscInt> {
    sys::PetscInt::try_from(n).map_err(|_| PetscError {
        code: 63,
        function: "to_petsc_int",
        origin: String::new(),
        message: format!("{n} does not fit a 32-bit PetscInt"),
    })
}

thread_local! {
    /// Whether objects created now belong to this rank alone.
    static THIS_RANK_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The communicator of every object created now: `PETSC_COMM_WORLD`, or
/// `PETSC_COMM_SELF` inside [`on_this_rank`].
pub(crate) fn comm() -> sys::MPI_Comm {
    if THIS_RANK_ONLY.with(|c| c.get()) {
        // SAFETY: MPI_COMM_SELF is a constant handle of the initialised MPI.
        unsafe { mpi::ffi::RSMPI_COMM_SELF }
    } else {
        // SAFETY: PETSC_COMM_WORLD is set once by PetscInitialize and only read.
        unsafe { sys::PETSC_COMM_WORLD }
    }
}

/// Runs `f` with every PETSc object it creates (matrices, vectors,
/// solvers, scatters) on this rank alone (`PETSC_COMM_SELF`): a problem
/// small enough for one rank is then solved without a message to the
/// others, so no other rank waits on it and its result does not depend on
/// the number of ranks. Such objects keep their communicator after `f`
/// returns; they must not be mixed with objects of the whole run.
pub fn on_this_rank<T>(f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            THIS_RANK_ONLY.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(THIS_RANK_ONLY.with(|c| c.replace(true)));
    f()
}

/// Checks that rank 0 can open every `-options_file` (and
/// `-options_file_yaml`) of the command line, and tells every rank.
///
/// PETSc 3.18 opens the file on rank 0 only and fails there before the
/// broadcast the other ranks wait in, so an unreadable file would leave
/// them hanging inside `PetscInitialize`. Fails on every rank with the
/// message PETSc gives ("Unable to open options file F"). Paths PETSc
/// would expand (`~`, `$`) are left to PETSc.
fn check_options_files(args: &[CString]) -> Result<()> {
    use mpi::traits::{Communicator, Root};
    let world = mpi::topology::SimpleCommunicator::world();
    let root = world.process_at_rank(0);
    let mut missing: Vec<u8> = Vec::new();
    if world.rank() == 0 {
        let args: Vec<String> = args.iter().map(|a| a.to_string_lossy().into_owned()).collect();
        for w in args.windows(2) {
            let (flag, file) = (&w[0], &w[1]);
            if (flag == "-options_file" || flag == "-options_file_yaml")
                && !file.starts_with('-')
                && !file.contains(['~', '$'])
                && std::fs::File::open(file).is_err()
            {
                missing = file.as_bytes().to_vec();
                break;
            }
        }
    }
    let mut len = missing.len() as u64;
    root.broadcast_into(&mut len);
    if len == 0 {
        return Ok(());
    }
    missing.resize(len as usize, 0);
    root.broadcast_into(&mut missing[..]);
    Err(PetscError {
        code: 65,
        function: "PetscInitialize",
        origin: "dlsm-petsc".into(),
        message: format!(
            "Unable to open options file {}",
            String::from_utf8_lossy(&missing)
        ),
    })
}

/// PETSc's lifetime: `PetscInitialize` on creation, `PetscFinalize` on drop.
///
/// Create it after `mpi::initialize()` and drop every PETSc object before it;
/// drop the rsmpi `Universe` after it.
pub struct Petsc {
    // argv must outlive PetscFinalize: PETSc keeps pointers into it.
    _args: Vec<CString>,
    _argv: Vec<*mut c_char>,
}

impl Petsc {
    /// Initialises PETSc with the process's command line, so that PETSc's
    /// options (-ksp_type, -log_view, ...) and ours share one database.
    pub fn init(args: &[String], help: &str) -> Result<Petsc> {
        let args: Vec<CString> = args
            .iter()
            .map(|a| cstring(a, "PetscInitialize"))
            .collect::<Result<_>>()?;
        let mut argv: Vec<*mut c_char> = args.iter().map(|a| a.as_ptr() as *mut c_char).collect();
        argv.push(std::ptr::null_mut());
        let mut argc: c_int = c_int::try_from(args.len()).unwrap_or(c_int::MAX);
        let mut argv_ptr = argv.as_mut_ptr();
        let help = cstring(help, "PetscInitialize")?;
        install_error_handler()?;
        check_options_files(&args)?;
        // SAFETY: argc/argv point to live storage kept in the returned guard.
        let rc = unsafe { sys::PetscInitialize(&mut argc, &mut argv_ptr, std::ptr::null(), help.as_ptr()) };
        // PETSc keeps the help string pointer for -help: leak it deliberately
        // (one small string per process).
        std::mem::forget(help);
        check(rc, "PetscInitialize")?;
        Ok(Petsc {
            _args: args,
            _argv: argv,
        })
    }
}

impl Drop for Petsc {
    fn drop(&mut self) {
        // SAFETY: every PETSc object is dropped before the guard (see type docs).
        let _ = unsafe { sys::PetscFinalize() };
    }
}
