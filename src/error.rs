//! The application's error type and its exit codes.

use crate::petsc::PetscError;

/// Everything that stops a run. Each variant maps to an exit code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: scene file, mesh file, option value, output directory.
    /// Exit code 2.
    #[error("{0}")]
    Input(String),
    /// The numerics failed: diverged solve, NaN, singular or indefinite
    /// system. Nothing is written. Exit code 3.
    #[error("{0}")]
    Numerical(String),
    /// A PETSc call failed. Exit code 4.
    #[error(transparent)]
    Petsc(#[from] PetscError),
    /// A PETSc call failed on another rank (its message, as that rank
    /// reported it). Exit code 4.
    #[error("{0}")]
    PetscElsewhere(String),
    /// Writing results failed. Exit code 5.
    #[error("{0}")]
    Output(String),
    /// A bug: a panic caught at the top of the run. Exit code 6.
    #[error("{0}")]
    Internal(String),
}

impl Error {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Numerical(_) => 3,
            Error::Petsc(_) | Error::PetscElsewhere(_) => 4,
            Error::Output(_) => 5,
            Error::Internal(_) => 6,
        }
    }

    /// The error that another rank reported with exit code `code` and
    /// message `msg` (see `comm::agree`): the same kind, so the same code.
    pub fn from_code(code: i32, msg: String) -> Error {
        match code {
            2 => Error::Input(msg),
            3 => Error::Numerical(msg),
            4 => Error::PetscElsewhere(msg),
            6 => Error::Internal(msg),
            _ => Error::Output(msg),
        }
    }
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// A PETSc error raised while it read its options (`KSPSetFromOptions`,
/// a type set from `-ksp_type` ...) as bad input naming the option, where
/// PETSc's message says which one (`prefix` is the solver's options prefix).
pub fn petsc_option_error(e: PetscError, prefix: &str) -> Error {
    let m = e.message.as_str();
    let named = [
        ("requested KSP type", "ksp_type"),
        ("requested PC type", "pc_type"),
        ("Unknown Mat type", "mat_type"),
        ("Could not locate solver type", "pc_factor_mat_solver_type"),
        ("Could not locate a solver type", "pc_factor_mat_solver_type"),
        ("requested KSPGuess type", "ksp_guess_type"),
    ];
    for (pattern, option) in named {
        if m.contains(pattern) {
            return Error::Input(format!("option -{prefix}{option}: PETSc: {m}"));
        }
    }
    if e.function.ends_with("SetFromOptions") {
        return Error::Input(format!(
            "a PETSc option (-{prefix}ksp_*, -{prefix}pc_*, ...): PETSc: {m}"
        ));
    }
    Error::Petsc(e)
}
