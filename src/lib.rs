//! dlsm-petsc: the 2D Distinct Lattice Spring Model of Zhao, Fang and Zhao
//! on PETSc, MPI and METIS. See ARCHITECTURE.md for the code map.
#![deny(unsafe_code)]
#![recursion_limit = "256"]
#![warn(missing_docs)]
// Numerical kernels index small fixed arrays by dof; iterator rewrites hide
// the formulas. Negated comparisons are deliberate: `!(x > 0.0)` is true for
// NaN, which is what the validity checks need.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod assembly;
pub mod bc;
pub mod calibrate;
pub mod certificate;
pub mod comm;
pub mod driver;
pub mod elastic;
pub mod error;
pub mod fem;
pub mod fracture;
pub mod io;
pub mod lattice;
pub mod options;
pub mod partition;
pub mod petsc;
pub mod physics;
pub mod post;
mod prepare;
pub mod problem;
pub mod report;
pub mod resources;
pub mod scene;
pub mod solver;
pub mod stages;
