//! Physics kernels: pure functions over fixed-size arrays, with no MPI,
//! PETSc, I/O or allocation.
//!
//! A bond's *deformation operator* `D` (2 x 2m, m = 2, 3 or 4 stencil
//! particles) maps the stencil's displacements to the bond's normal and shear
//! deformation `(u_n, u_s)`; its stiffness is `D^T diag(k_n, k_s) D` (paper
//! Eq. 17 for DLSM with `D = T B`, Eq. 18 for CLSM with `D = T^`).

pub mod fracture;
pub mod springs;
pub mod stiffness;
pub mod strain;

pub use springs::{spring_constants, Plane, Springs};
pub use stiffness::{bond_stiffness, clsm_operator, dlsm_operator, volumetric_operator, BondOperator};
pub use strain::{
    continuum_stress, cst_gradients, mls_gradients, strain_from_gradients, t_matrix, von_mises, Strain,
};

/// The lattice model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    /// Distinct LSM: spring deformation from the local strain.
    Dlsm,
    /// Classical LSM: spring deformation from the two particles' displacements.
    Clsm,
}

impl Model {
    /// Parses `dlsm|clsm`.
    pub fn parse(s: &str) -> Option<Model> {
        match s {
            "dlsm" => Some(Model::Dlsm),
            "clsm" => Some(Model::Clsm),
            _ => None,
        }
    }
    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            Model::Dlsm => "dlsm",
            Model::Clsm => "clsm",
        }
    }
}
