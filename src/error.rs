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
    /// Writing results failed. Exit code 5.
    #[error("{0}")]
    Output(String),
}

impl Error {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Numerical(_) => 3,
            Error::Petsc(_) => 4,
            Error::Output(_) => 5,
        }
    }
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
