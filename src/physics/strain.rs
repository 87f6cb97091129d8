//! Local strain of a bond: the T matrix (Eq. 6), the constant-strain
//! triangle operator (Eq. 9) and the explicit 4-node moving-least-squares
//! gradient (Eqs. 13-15).

/// Strain `(eps_xx, eps_yy, eps_xy)` with `eps_xy` the tensor (half the
/// engineering) shear strain, as the paper's `s` (Eq. 7).
pub type Strain = [f64; 3];

/// The paper's T (Eq. 6): `(u_n, u_s) = T s` for a bond of length `l` and
/// unit direction `n`.
pub fn t_matrix(n: [f64; 2], l: f64) -> nalgebra::Matrix2x3<f64> {
    let (nx, ny) = (n[0], n[1]);
    nalgebra::Matrix2x3::new(
        l * nx * nx,
        l * ny * ny,
        2.0 * l * nx * ny,
        -l * nx * ny,
        l * nx * ny,
        l * (nx * nx - ny * ny),
    )
}

/// Shape-function gradients `[dN/dx, dN/dy]` of the linear triangle `p`
/// (Eq. 9), or `None` when the triangle is degenerate (|area| below 1e-12 of
/// the square of its longest edge).
pub fn cst_gradients(p: &[[f64; 2]; 3]) -> Option<[[f64; 2]; 3]> {
    let [a, b, c] = *p;
    let twice_area = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    let longest = [dist2(a, b), dist2(b, c), dist2(c, a)]
        .into_iter()
        .fold(0.0, f64::max);
    if !(twice_area.abs() > 1e-12 * longest) {
        return None;
    }
    let inv = 1.0 / twice_area;
    Some([
        [(b[1] - c[1]) * inv, (c[0] - b[0]) * inv],
        [(c[1] - a[1]) * inv, (a[0] - c[0]) * inv],
        [(a[1] - b[1]) * inv, (b[0] - a[0]) * inv],
    ])
}

/// Twice the signed area of (i, j, k): the paper's Theta.
fn theta(i: [f64; 2], j: [f64; 2], k: [f64; 2]) -> f64 {
    -j[0] * i[1] + k[0] * i[1] + i[0] * j[1] - k[0] * j[1] - i[0] * k[1] + j[0] * k[1]
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Explicit MLS diffuse derivatives `[N_i,x, N_i,y]` of four nodes under a
/// linear basis (Eqs. 13-14, after Breitkopf et al.), with the Gauss weight
/// `w = exp(-3 (r / r_max)^2)` about the reference point `xm` (Eq. 15; the
/// bond's midpoint). `None` when the four nodes are (nearly) collinear, so
/// that the MLS denominator `d` vanishes.
pub fn mls_gradients(p: &[[f64; 2]; 4], xm: [f64; 2]) -> Option<[[f64; 2]; 4]> {
    // Work relative to xm: Theta is translation invariant and this keeps the
    // products small (round-off of the patch test stays near 1e-15).
    let q: [[f64; 2]; 4] = std::array::from_fn(|i| [p[i][0] - xm[0], p[i][1] - xm[1]]);
    let r2: [f64; 4] = std::array::from_fn(|i| q[i][0] * q[i][0] + q[i][1] * q[i][1]);
    let r2max = r2.iter().copied().fold(0.0, f64::max);
    if !(r2max > 0.0) {
        return None;
    }
    let w: [f64; 4] = std::array::from_fn(|i| (-3.0 * r2[i] / r2max).exp());
    let mut d = 0.0;
    for i in 0..4 {
        for j in i + 1..4 {
            for k in j + 1..4 {
                d += w[i] * w[j] * w[k] * theta(q[i], q[j], q[k]).powi(2);
            }
        }
    }
    // d ~ w^3 L^4 (>= 1e-4 L^4 for a sound stencil, as w >= exp(-3)):
    // below 1e-10 L^4 the four nodes are nearly collinear.
    if !(d > 1e-10 * r2max * r2max) {
        return None;
    }
    let mut g = [[0.0; 2]; 4];
    for i in 0..4 {
        let (mut gx, mut gy) = (0.0, 0.0);
        for j in 0..4 {
            if j == i {
                continue;
            }
            for k in j + 1..4 {
                if k == i {
                    continue;
                }
                let t = theta(q[i], q[j], q[k]) * w[j] * w[k];
                gx += (q[j][1] - q[k][1]) * t;
                gy += (q[k][0] - q[j][0]) * t;
            }
        }
        g[i] = [w[i] * gx / d, w[i] * gy / d];
    }
    Some(g)
}

/// `s = B u` (Eqs. 8, 9, 11) from shape-function gradients and the nodal
/// displacements of the same stencil.
pub fn strain_from_gradients(grads: &[[f64; 2]], u: &[[f64; 2]]) -> Strain {
    debug_assert_eq!(grads.len(), u.len());
    // The gradients sum to zero, so subtracting the stencil's mean
    // displacement changes nothing exactly and removes a rigid translation
    // from the sums (which would otherwise cost digits when |u| >> h |eps|).
    let n = u.len() as f64;
    let m = u.iter().fold([0.0; 2], |a, v| [a[0] + v[0] / n, a[1] + v[1] / n]);
    let mut s = [0.0; 3];
    for (g, u) in grads.iter().zip(u) {
        let (ux, uy) = (u[0] - m[0], u[1] - m[1]);
        s[0] += g[0] * ux;
        s[1] += g[1] * uy;
        s[2] += 0.5 * (g[1] * ux + g[0] * uy);
    }
    s
}

/// The 2D Lame constants `(lambda, mu)` that Young's modulus `e` and
/// Poisson's ratio `nu` mean in `plane` (plane stress: lambda = E nu / (1 -
/// nu^2); plane strain: the 3D lambda).
pub fn lame(e: f64, nu: f64, plane: super::Plane) -> (f64, f64) {
    let mu = e / (2.0 * (1.0 + nu));
    let lambda = match plane {
        super::Plane::Stress => e * nu / (1.0 - nu * nu),
        super::Plane::Strain => e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
    };
    (lambda, mu)
}

/// The continuum stress of the strain `s` (in-plane, tensor shear) for
/// Young's modulus `e` and Poisson's ratio `nu` in `plane`: returns the
/// in-plane stress `(sigma_xx, sigma_yy, sigma_xy)` and the out-of-plane
/// pair `(eps_zz, sigma_zz)`: plane stress has sigma_zz = 0 and eps_zz =
/// -nu / (1 - nu) (eps_xx + eps_yy); plane strain has eps_zz = 0 and
/// sigma_zz = nu (sigma_xx + sigma_yy).
pub fn continuum_stress(e: f64, nu: f64, plane: super::Plane, s: Strain) -> ([f64; 3], [f64; 2]) {
    let (lam, mu) = lame(e, nu, plane);
    let tr = s[0] + s[1];
    let sig = [
        lam * tr + 2.0 * mu * s[0],
        lam * tr + 2.0 * mu * s[1],
        2.0 * mu * s[2],
    ];
    let zz = match plane {
        super::Plane::Stress => [-nu / (1.0 - nu) * tr, 0.0],
        super::Plane::Strain => [0.0, nu * (sig[0] + sig[1])],
    };
    (sig, zz)
}

/// The von Mises equivalent of a stress with in-plane part `s` (tensor
/// shear) and out-of-plane normal stress `szz`.
pub fn von_mises(s: [f64; 3], szz: f64) -> f64 {
    let (a, b, c) = (s[0] - s[1], s[1] - szz, szz - s[0]);
    (0.5 * (a * a + b * b + c * c) + 3.0 * s[2] * s[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linear_field(x: [f64; 2]) -> [f64; 2] {
        // u = A x + b with A = [[1e-3, 4e-4], [-7e-4, 2e-3]]
        [1e-3 * x[0] + 4e-4 * x[1] + 0.3, -7e-4 * x[0] + 2e-3 * x[1] - 0.1]
    }
    const EXACT: Strain = [1e-3, 2e-3, 0.5 * (4e-4 - 7e-4)];

    fn close(a: Strain, b: Strain, tol: f64) -> bool {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol * scale)
    }

    #[test]
    fn cst_reproduces_linear_field() {
        let p = [[10.0, 20.0], [13.0, 20.5], [11.2, 23.1]];
        let g = cst_gradients(&p).unwrap();
        let u = p.map(linear_field);
        assert!(close(strain_from_gradients(&g, &u), EXACT, 1e-12));
    }

    #[test]
    fn mls_reproduces_linear_field() {
        let p = [[10.0, 20.0], [13.0, 20.5], [11.2, 23.1], [12.1, 17.4]];
        let xm = [11.5, 20.25];
        let g = mls_gradients(&p, xm).unwrap();
        let u = p.map(linear_field);
        assert!(close(strain_from_gradients(&g, &u), EXACT, 1e-12));
        // Partition-of-unity derivative: gradients sum to zero.
        let sx: f64 = g.iter().map(|v| v[0]).sum();
        let sy: f64 = g.iter().map(|v| v[1]).sum();
        assert!(sx.abs() < 1e-12 && sy.abs() < 1e-12);
    }

    /// The diffuse derivatives do not depend on where the stencil sits or
    /// on its scale (weights use r / r_max): translating by (1e3, -2e3) and
    /// scaling by 10 scales the gradients by 1/10.
    #[test]
    fn mls_is_translation_and_scale_invariant() {
        let p = [[0.0, 0.0], [1.0, 0.1], [0.4, 0.9], [0.6, -0.8]];
        let xm = [0.5, 0.05];
        let g = mls_gradients(&p, xm).unwrap();
        let moved = p.map(|x| [10.0 * x[0] + 1e3, 10.0 * x[1] - 2e3]);
        let g2 = mls_gradients(&moved, [10.0 * xm[0] + 1e3, 10.0 * xm[1] - 2e3]).unwrap();
        for i in 0..4 {
            for c in 0..2 {
                assert!((g2[i][c] * 10.0 - g[i][c]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn degenerate_stencils_are_rejected() {
        assert!(cst_gradients(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]).is_none());
        let line = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]];
        assert!(mls_gradients(&line, [0.5, 0.0]).is_none());
    }

    #[test]
    fn t_matrix_of_axis_bond() {
        // A bond along x sees u_n = l eps_xx and u_s = l eps_xy.
        let t = t_matrix([1.0, 0.0], 2.0);
        assert_eq!(t, nalgebra::Matrix2x3::new(2.0, 0.0, 0.0, 0.0, 0.0, 2.0));
    }

    /// Hand-worked states from 3D Hooke's law: uniaxial stress s in plane
    /// stress (eps = s/E (1, -nu), eps_zz = -nu s/E); in plane strain the
    /// strain (1 - nu^2, -nu (1 + nu)) s/E with eps_zz = 0 is uniaxial
    /// sigma_xx = s with sigma_zz = nu s. Von Mises: |s| for uniaxial
    /// stress, sqrt(3) tau for pure shear. Round-off tolerance.
    #[test]
    fn continuum_stress_of_hand_worked_states() {
        use crate::physics::Plane;
        let (e, nu, s) = (2.0e4, 0.3, 5.0);
        let (st, zz) = continuum_stress(e, nu, Plane::Stress, [s / e, -nu * s / e, 0.0]);
        for (a, b) in st.iter().zip([s, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-12 * s, "{st:?}");
        }
        assert!((zz[0] + nu * s / e).abs() < 1e-15 && zz[1] == 0.0);
        let eps = [(1.0 - nu * nu) * s / e, -nu * (1.0 + nu) * s / e, 0.0];
        let (st, zz) = continuum_stress(e, nu, Plane::Strain, eps);
        for (a, b) in st.iter().zip([s, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-12 * s, "{st:?}");
        }
        assert!(zz[0] == 0.0 && (zz[1] - nu * s).abs() < 1e-12 * s);
        assert!((von_mises([s, 0.0, 0.0], 0.0) - s).abs() < 1e-12);
        assert!((von_mises([0.0, 0.0, 2.0], 0.0) - 2.0 * 3f64.sqrt()).abs() < 1e-12);
        // Shear: tensor strain g gives sigma_xy = 2 G g.
        let (st, _) = continuum_stress(e, nu, Plane::Stress, [0.0, 0.0, 1e-3]);
        assert!((st[2] - e / (1.0 + nu) * 1e-3).abs() < 1e-12);
    }
}
