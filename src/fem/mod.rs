//! Finite elements (P1 and P2 triangles) on the scenes' domains, for
//! references and comparisons. `element` and `mesh` are pure; `run` drives
//! the PETSc solve.

pub mod element;
pub mod mesh;
pub(crate) mod run;

pub use mesh::{errors, FemField, FemMesh};
