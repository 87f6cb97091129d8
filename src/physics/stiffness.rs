//! Bond deformation operators and bond stiffness matrices: DLSM (Eq. 17,
//! 6x6 on a triangle, 8x8 on an MLS stencil) and CLSM (Eqs. 18-19, 4x4).

use super::springs::Springs;
use super::strain::t_matrix;
use nalgebra::{Matrix2, SMatrix, SVector};

/// Largest stencil: a type-II bond's 4 particles (8 dofs).
pub const MAX_DOFS: usize = 8;

/// A bond's deformation operator `D` (2 x 8, zero past its stencil's dofs;
/// stack-allocated).
pub type Operator = SMatrix<f64, 2, MAX_DOFS>;

/// A bond's stiffness `D^T diag(k_n, k_s) D` (8 x 8, zero past its
/// stencil's dofs).
pub type BondMatrix = SMatrix<f64, MAX_DOFS, MAX_DOFS>;

/// The linear map from a bond's stencil displacements
/// `(u_1, v_1, ..., u_m, v_m)` to its `(u_n, u_s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondOperator {
    /// Number of stencil particles (2 for CLSM, 3 for type-I, 4 for type-II).
    pub nodes: usize,
    /// Rows: normal and shear deformation; only the first `2 * nodes`
    /// columns are non-zero.
    pub d: Operator,
}

impl BondOperator {
    /// Number of stencil dofs.
    pub fn dofs(&self) -> usize {
        2 * self.nodes
    }

    /// `(u_n, u_s)` for the stencil displacements `u`.
    pub fn deformation(&self, u: &[[f64; 2]]) -> [f64; 2] {
        debug_assert_eq!(u.len(), self.nodes);
        // Every operator annihilates rigid translations, so the stencil's
        // mean displacement is subtracted first (exact, and it keeps the
        // digits that a large translation would cancel).
        let n = u.len() as f64;
        let m = u.iter().fold([0.0; 2], |a, v| [a[0] + v[0] / n, a[1] + v[1] / n]);
        let mut x = SVector::<f64, MAX_DOFS>::zeros();
        for (a, ua) in u.iter().enumerate() {
            x[2 * a] = ua[0] - m[0];
            x[2 * a + 1] = ua[1] - m[1];
        }
        let y = self.d * x;
        [y[0], y[1]]
    }

    /// Strain energy of the bond (Eq. 16).
    pub fn energy(&self, u: &[[f64; 2]], s: Springs) -> f64 {
        let [un, us] = self.deformation(u);
        0.5 * (s.k_n * un * un + s.k_s * us * us)
    }
}

/// Unit direction and length of the bond from `a` to `b`.
pub fn direction(a: [f64; 2], b: [f64; 2]) -> ([f64; 2], f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l = dx.hypot(dy);
    ([dx / l, dy / l], l)
}

/// DLSM operator `T B` for the bond `a -> b` whose local strain comes from the
/// stencil gradients `grads` (3 from [`super::cst_gradients`] or 4 from
/// [`super::mls_gradients`]).
pub fn dlsm_operator(a: [f64; 2], b: [f64; 2], grads: &[[f64; 2]]) -> BondOperator {
    debug_assert!(grads.len() <= MAX_DOFS / 2);
    let (n, l) = direction(a, b);
    let t = t_matrix(n, l);
    // B (3 x 8, Eq. 10): node k's columns are (N_x, 0, N_y / 2) and
    // (0, N_y, N_x / 2) for strain (eps_xx, eps_yy, eps_xy); D = T B.
    let mut bm = SMatrix::<f64, 3, MAX_DOFS>::zeros();
    for (k, g) in grads.iter().enumerate() {
        bm[(0, 2 * k)] = g[0];
        bm[(2, 2 * k)] = 0.5 * g[1];
        bm[(1, 2 * k + 1)] = g[1];
        bm[(2, 2 * k + 1)] = 0.5 * g[0];
    }
    BondOperator {
        nodes: grads.len(),
        d: t * bm,
    }
}

/// CLSM operator on the bond's two particles: `u_n = n . (u_b - u_a)`,
/// `u_s = n' . (u_b - u_a)`. This is Eq. 19 with the opposite sign (stretch
/// positive), which leaves the stiffness of Eq. 18 unchanged.
pub fn clsm_operator(a: [f64; 2], b: [f64; 2]) -> BondOperator {
    let ([nx, ny], _) = direction(a, b);
    let mut d = Operator::zeros();
    d.fixed_view_mut::<2, 4>(0, 0)
        .copy_from(&SMatrix::<f64, 2, 4>::new(-nx, -ny, nx, ny, ny, -nx, -ny, nx));
    BondOperator { nodes: 2, d }
}

/// Bond stiffness `D^T diag(k_n, k_s) D` (Eqs. 17, 18); the leading
/// `op.dofs()` square block is meaningful, the rest is zero.
pub fn bond_stiffness(op: &BondOperator, s: Springs) -> BondMatrix {
    op.d.transpose() * (Matrix2::from_diagonal(&nalgebra::Vector2::new(s.k_n, s.k_s)) * op.d)
}

/// The volumetric operator of a triangle with CST gradients `grads`: row 0
/// is the trace of its constant strain, `tr eps = sum_k (N_k,x u_k + N_k,y
/// v_k)`, row 1 is zero. With springs `(c, 0)` its energy is
/// `c (tr eps)^2 / 2`, positive semi-definite for `c >= 0`: a bulk term that
/// raises the bulk modulus without a negative spring.
pub fn volumetric_operator(grads: &[[f64; 2]; 3]) -> BondOperator {
    let mut d = Operator::zeros();
    for (k, g) in grads.iter().enumerate() {
        d[(0, 2 * k)] = g[0];
        d[(0, 2 * k + 1)] = g[1];
    }
    BondOperator { nodes: 3, d }
}

#[cfg(test)]
mod tests {
    use super::super::strain::{cst_gradients, mls_gradients};
    use super::*;

    const S: Springs = Springs {
        k_n: 6859.2398,
        k_s: 2286.4133,
    };

    /// The volumetric operator gives the trace of the strain of a linear
    /// field (exact on a triangle), zero for a rigid rotation.
    #[test]
    fn volumetric_operator_is_the_trace() {
        let p = [[0.0, 0.0], [2.0, 0.1], [0.4, 1.7]];
        let g = cst_gradients(&p).unwrap();
        let op = volumetric_operator(&g);
        let lin = |x: [f64; 2]| [0.3 * x[0] + 0.2 * x[1], -0.1 * x[0] + 0.7 * x[1]];
        let u: Vec<[f64; 2]> = p.iter().map(|&x| lin(x)).collect();
        assert!((op.deformation(&u)[0] - 1.0).abs() < 1e-12);
        let rot: Vec<[f64; 2]> = p.iter().map(|&x| [-0.01 * x[1], 0.01 * x[0]]).collect();
        assert!(op.deformation(&rot)[0].abs() < 1e-14);
    }

    fn stencils() -> Vec<(Vec<[f64; 2]>, BondOperator)> {
        let tri = [[0.0, 0.0], [1.1, 0.2], [0.4, 0.9]];
        let quad = [[0.0, 0.0], [1.1, 0.2], [0.4, 0.9], [0.8, -0.85]];
        let xm = [0.55, 0.1];
        vec![
            (
                tri.to_vec(),
                dlsm_operator(tri[0], tri[1], &cst_gradients(&tri).unwrap()),
            ),
            (
                quad.to_vec(),
                dlsm_operator(quad[0], quad[1], &mls_gradients(&quad, xm).unwrap()),
            ),
            (tri[..2].to_vec(), clsm_operator(tri[0], tri[1])),
        ]
    }

    #[test]
    fn stiffness_is_symmetric() {
        for (_, op) in stencils() {
            let k = bond_stiffness(&op, S);
            for i in 0..op.dofs() {
                for j in 0..op.dofs() {
                    assert!((k[(i, j)] - k[(j, i)]).abs() <= 1e-12 * S.k_n);
                }
            }
        }
    }

    /// Rigid translations are in every bond's null space; the infinitesimal
    /// rotation only in DLSM's (CLSM's shear spring sees theta * l).
    #[test]
    fn rigid_modes_in_null_space() {
        for (idx, (pts, op)) in stencils().into_iter().enumerate() {
            let k = bond_stiffness(&op, S);
            type Mode = Box<dyn Fn([f64; 2]) -> [f64; 2]>;
            let modes: [Mode; 3] = [
                Box::new(|_| [1.0, 0.0]),
                Box::new(|_| [0.0, 1.0]),
                Box::new(|x| [-x[1], x[0]]),
            ];
            for (m, mode) in modes.iter().enumerate() {
                let u: Vec<f64> = pts.iter().flat_map(|&p| mode(p)).collect();
                let ku: f64 = (0..op.dofs())
                    .map(|i| (0..op.dofs()).map(|j| k[(i, j)] * u[j]).sum::<f64>().abs())
                    .fold(0.0, f64::max);
                let is_clsm_rotation = idx == 2 && m == 2;
                if is_clsm_rotation {
                    assert!(ku > 1e-3 * S.k_s, "CLSM must resist rotation");
                } else {
                    assert!(ku < 1e-10 * S.k_n, "stencil {idx} mode {m}: |K u| = {ku}");
                }
            }
        }
    }

    #[test]
    fn clsm_axial_bond_closed_form() {
        // Bond along x of any length: K = k_n on (u1,u2) axial, k_s on (v1,v2).
        let op = clsm_operator([0.0, 0.0], [3.0, 0.0]);
        let k = bond_stiffness(&op, S);
        assert_eq!(k[(0, 0)], S.k_n);
        assert_eq!(k[(0, 2)], -S.k_n);
        assert_eq!(k[(1, 1)], S.k_s);
        assert_eq!(k[(1, 3)], -S.k_s);
        assert_eq!(k[(0, 1)], 0.0);
    }

    /// A type-I bond along x in a uniaxial strain eps_xx: u_n = l eps_xx,
    /// u_s = 0, energy = k_n (l eps)^2 / 2.
    #[test]
    fn dlsm_uniaxial_closed_form() {
        let tri = [[0.0, 0.0], [2.0, 0.0], [0.7, 1.5]];
        let op = dlsm_operator(tri[0], tri[1], &cst_gradients(&tri).unwrap());
        let eps = 1e-3;
        let u: Vec<[f64; 2]> = tri.iter().map(|p| [eps * p[0], 0.0]).collect();
        let [un, us] = op.deformation(&u);
        assert!((un - 2.0 * eps).abs() < 1e-15);
        assert!(us.abs() < 1e-15);
        assert!((op.energy(&u, S) - 0.5 * S.k_n * (2.0 * eps).powi(2)).abs() < 1e-12);
    }

    /// The matrix forms (nalgebra: D = T B, K = D^T diag(k) D) equal the
    /// entrywise formulas they replaced (written out here as loops) to
    /// 1e-14 relative, on perturbed triangles and MLS stencils of several
    /// sizes and orientations.
    #[test]
    fn matrix_forms_equal_the_entrywise_formulas() {
        let entrywise = |a: [f64; 2], b: [f64; 2], g: &[[f64; 2]]| {
            let (n, l) = direction(a, b);
            let (nx, ny) = (n[0], n[1]);
            let t = [
                [l * nx * nx, l * ny * ny, 2.0 * l * nx * ny],
                [-l * nx * ny, l * nx * ny, l * (nx * nx - ny * ny)],
            ];
            let mut d = [[0.0; MAX_DOFS]; 2];
            for (k, g) in g.iter().enumerate() {
                for r in 0..2 {
                    d[r][2 * k] = t[r][0] * g[0] + 0.5 * t[r][2] * g[1];
                    d[r][2 * k + 1] = t[r][1] * g[1] + 0.5 * t[r][2] * g[0];
                }
            }
            d
        };
        let mut worst: f64 = 0.0;
        for case in 0..40 {
            let f = case as f64;
            let (sc, th) = (0.01 * (1.0 + f), 0.37 * f);
            let rot = |p: [f64; 2]| {
                let (c, s) = (th.cos(), th.sin());
                [sc * (c * p[0] - s * p[1]), sc * (s * p[0] + c * p[1])]
            };
            let w = 0.1 * (f * 1.3).sin();
            let quad = [
                rot([0.0, 0.0]),
                rot([1.0 + w, 0.1]),
                rot([0.45, 0.9 - w]),
                rot([0.6 + w, -0.8]),
            ];
            let tri = [quad[0], quad[1], quad[2]];
            let xm = [0.5 * (quad[0][0] + quad[1][0]), 0.5 * (quad[0][1] + quad[1][1])];
            let gq = mls_gradients(&quad, xm).unwrap();
            let gt = cst_gradients(&tri).unwrap();
            for g in [&gq[..], &gt[..]] {
                let op = dlsm_operator(quad[0], quad[1], g);
                let d = entrywise(quad[0], quad[1], g);
                let scale = d.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                let k = bond_stiffness(&op, S);
                for i in 0..MAX_DOFS {
                    for r in 0..2 {
                        worst = worst.max((op.d[(r, i)] - d[r][i]).abs() / scale);
                    }
                    for j in 0..MAX_DOFS {
                        let kij = S.k_n * d[0][i] * d[0][j] + S.k_s * d[1][i] * d[1][j];
                        worst = worst.max((k[(i, j)] - kij).abs() / (S.k_n * scale * scale));
                    }
                }
            }
        }
        assert!(worst <= 1e-14, "largest relative difference {worst:e}");
    }
}
