//! dlsm-petsc: the 2D Distinct Lattice Spring Model of Zhao, Fang and Zhao
//! on PETSc, MPI and METIS. See ARCHITECTURE.md for the code map.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod assembly;
pub mod bc;
pub mod driver;
pub mod error;
pub mod io;
pub mod lattice;
pub mod options;
pub mod partition;
pub mod petsc;
pub mod physics;
pub mod scene;
pub mod solver;
