//! One bond's (or one triangle bulk term's) operator for the chosen model,
//! and the one evaluator of its state (u_n, u_s, forces, energy).

use super::*;

/// A bond's stencil (original particle ids) and deformation operator.
#[derive(Debug, Clone, Copy)]
pub struct BondKernel {
    /// Stencil particles (original ids); `len` of them are used.
    pub nodes: [u32; 4],
    /// How many stencil particles.
    pub len: usize,
    /// `(u_n, u_s) = op * u_stencil`.
    pub op: BondOperator,
}

/// What a bond carries under a displacement field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondState {
    /// Normal deformation u_n (positive in tension).
    pub u_n: f64,
    /// Shear deformation u_s.
    pub u_s: f64,
    /// Normal spring force k_n u_n.
    pub normal_force: f64,
    /// Shear spring force k_s u_s.
    pub shear_force: f64,
    /// Strain energy (k_n u_n^2 + k_s u_s^2) / 2.
    pub energy: f64,
}

impl BondKernel {
    /// `(u_n, u_s)` under `u` (displacements per original particle id);
    /// no allocation.
    pub fn deformation(&self, u: &[[f64; 2]]) -> [f64; 2] {
        let mut us = [[0.0; 2]; 4];
        for (a, &p) in self.nodes[..self.len].iter().enumerate() {
            us[a] = u[p as usize];
        }
        self.op.deformation(&us[..self.len])
    }

    /// The bond's deformation, forces and energy under `u` with springs `s`.
    pub fn state(&self, u: &[[f64; 2]], s: Springs) -> BondState {
        let [u_n, u_s] = self.deformation(u);
        BondState {
            u_n,
            u_s,
            normal_force: s.k_n * u_n,
            shear_force: s.k_s * u_s,
            energy: 0.5 * (s.k_n * u_n * u_n + s.k_s * u_s * u_s),
        }
    }
}

/// The state of bond `b` of `lattice` under `u` (the one evaluator that the
/// energy sums, the output pieces, the fracture checks and the calibration
/// use).
pub fn bond_state(lattice: &Lattice, b: usize, model: Model, s: Springs, u: &[[f64; 2]]) -> BondState {
    bond_kernel(lattice, b, model).state(u, s)
}

/// The operator of bond `b` for `model`.
pub fn bond_kernel(lattice: &Lattice, b: usize, model: Model) -> BondKernel {
    let bond = &lattice.bonds[b];
    let pt = |k: u32| lattice.points[k as usize];
    let (pi, pj) = (pt(bond.i), pt(bond.j));
    match model {
        Model::Clsm => BondKernel {
            nodes: [bond.i, bond.j, 0, 0],
            len: 2,
            op: clsm_operator(pi, pj),
        },
        Model::Dlsm => {
            let s = lattice.stencils[b];
            let op = match s.kind {
                StencilKind::Mls => {
                    let p = [pt(s.nodes[0]), pt(s.nodes[1]), pt(s.nodes[2]), pt(s.nodes[3])];
                    let xm = [0.5 * (pi[0] + pj[0]), 0.5 * (pi[1] + pj[1])];
                    // The stencil was built only where the MLS denominator is
                    // safe (Lattice::from_triangles), so this cannot fail.
                    let g = mls_gradients(&p, xm).expect("MLS stencil checked at lattice construction");
                    dlsm_operator(pi, pj, &g)
                }
                StencilKind::Triangle | StencilKind::MlsFallback => {
                    let p = [pt(s.nodes[0]), pt(s.nodes[1]), pt(s.nodes[2])];
                    let g = cst_gradients(&p).expect("triangles checked at lattice construction");
                    dlsm_operator(pi, pj, &g)
                }
            };
            BondKernel {
                nodes: s.nodes,
                len: s.node_count(),
                op,
            }
        }
    }
}

/// A triangle's bulk term: its vertices and `c = kappa A_t Delta`, the
/// coefficient of `(tr eps)^2 / 2` (see [`volumetric_operator`]).
pub type BulkTerm = ([u32; 3], f64);

/// The kernel of a bulk term (its operator on the triangle's vertices).
pub fn bulk_kernel(points: &[[f64; 2]], t: &[u32; 3]) -> BondKernel {
    let p = t.map(|k| points[k as usize]);
    let g = cst_gradients(&p).expect("triangles checked at lattice construction");
    BondKernel {
        nodes: [t[0], t[1], t[2], 0],
        len: 3,
        op: volumetric_operator(&g),
    }
}

/// The energy of a bulk term for displacements `u` (original ids).
pub fn bulk_energy(points: &[[f64; 2]], term: &BulkTerm, u: &[[f64; 2]]) -> f64 {
    let k = bulk_kernel(points, &term.0);
    let us: Vec<[f64; 2]> = term.0.iter().map(|&p| u[p as usize]).collect();
    k.op.energy(
        &us,
        Springs {
            k_n: term.1,
            k_s: 0.0,
        },
    )
}

/// Strain energy of the whole lattice for displacements `u` (original ids).
pub fn strain_energy<B: BondSprings + ?Sized>(
    lattice: &Lattice,
    model: Model,
    springs: &B,
    u: &[[f64; 2]],
) -> f64 {
    (0..lattice.bonds.len())
        .map(|b| bond_state(lattice, b, model, springs.of(b), u).energy)
        .sum()
}
