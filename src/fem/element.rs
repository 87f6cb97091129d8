//! Linear (P1) and quadratic (P2) triangle elements for plane elasticity:
//! pure kernels, no PETSc.

use crate::physics::{cst_gradients, Plane};
use nalgebra::{Matrix3, SMatrix};

/// The elasticity matrix D (engineering shear strain): plane stress or
/// plane strain.
pub fn d_matrix(e: f64, nu: f64, plane: Plane) -> [[f64; 3]; 3] {
    match plane {
        Plane::Stress => {
            let c = e / (1.0 - nu * nu);
            [
                [c, c * nu, 0.0],
                [c * nu, c, 0.0],
                [0.0, 0.0, c * (1.0 - nu) / 2.0],
            ]
        }
        Plane::Strain => {
            let c = e / ((1.0 + nu) * (1.0 - 2.0 * nu));
            [
                [c * (1.0 - nu), c * nu, 0.0],
                [c * nu, c * (1.0 - nu), 0.0],
                [0.0, 0.0, c * (1.0 - 2.0 * nu) / 2.0],
            ]
        }
    }
}

/// Shape functions and their gradients of a P1 (3 nodes) or P2 (6 nodes:
/// vertices, then the midpoints of edges 01, 12, 20) triangle at the
/// barycentric point `l`, given the vertex gradients `g` of the barycentric
/// coordinates. Returns the number of nodes used.
pub fn shape(order: u8, l: [f64; 3], g: &[[f64; 2]; 3], n: &mut [f64; 6], dn: &mut [[f64; 2]; 6]) -> usize {
    if order == 1 {
        n[..3].copy_from_slice(&l);
        dn[..3].copy_from_slice(g);
        return 3;
    }
    for i in 0..3 {
        n[i] = l[i] * (2.0 * l[i] - 1.0);
        dn[i] = [(4.0 * l[i] - 1.0) * g[i][0], (4.0 * l[i] - 1.0) * g[i][1]];
    }
    for (k, (i, j)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
        n[3 + k] = 4.0 * l[i] * l[j];
        dn[3 + k] = [
            4.0 * (l[j] * g[i][0] + l[i] * g[j][0]),
            4.0 * (l[j] * g[i][1] + l[i] * g[j][1]),
        ];
    }
    6
}

/// Degree-2 exact quadrature on a triangle: barycentric points and weights
/// (weights sum to 1; multiply by the area).
pub const QUAD3: [([f64; 3], f64); 3] = [
    ([2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0], 1.0 / 3.0),
    ([1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0], 1.0 / 3.0),
    ([1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0], 1.0 / 3.0),
];

/// Element stiffness (row-major, 2 dofs per node: 6x6 for P1, 12x12 for
/// P2) of the triangle with vertices `p`, thickness `t`; `None` for a
/// degenerate triangle.
pub fn stiffness(order: u8, p: &[[f64; 2]; 3], d: &[[f64; 3]; 3], t: f64) -> Option<Vec<f64>> {
    let g = cst_gradients(p)?;
    let area =
        0.5 * ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1])).abs();
    let nn = if order == 1 { 3 } else { 6 };
    let m = 2 * nn;
    let pts: &[([f64; 3], f64)] = if order == 1 { &QUAD3[..1] } else { &QUAD3 };
    let wsum: f64 = pts.iter().map(|q| q.1).sum();
    let dm = Matrix3::from_fn(|i, j| d[i][j]);
    let (mut n, mut dn) = ([0.0; 6], [[0.0; 2]; 6]);
    let mut ke = SMatrix::<f64, 12, 12>::zeros();
    for (l, w) in pts {
        shape(order, *l, &g, &mut n, &mut dn);
        // B (3 x 2 nn, zero past it; engineering shear): K += B^T D B dA.
        let mut b = SMatrix::<f64, 3, 12>::zeros();
        for a in 0..nn {
            b[(0, 2 * a)] = dn[a][0];
            b[(2, 2 * a)] = dn[a][1];
            b[(1, 2 * a + 1)] = dn[a][1];
            b[(2, 2 * a + 1)] = dn[a][0];
        }
        ke += b.transpose() * (dm * b) * (area * t * w / wsum);
    }
    let k: Vec<f64> = (0..m)
        .flat_map(|r| (0..m).map(move |c| (r, c)))
        .map(|(r, c)| ke[(r, c)])
        .collect();
    Some(k)
}

/// Barycentric coordinates of `x` in the triangle `p`.
pub fn barycentric(p: &[[f64; 2]; 3], x: [f64; 2]) -> [f64; 3] {
    let det = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
    let l1 = ((x[0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (x[1] - p[0][1])) / det;
    let l2 = ((p[1][0] - p[0][0]) * (x[1] - p[0][1]) - (x[0] - p[0][0]) * (p[1][1] - p[0][1])) / det;
    [1.0 - l1 - l2, l1, l2]
}

/// Consistent nodal forces of traction values `t(s)` (s in [0, 1] along
/// the edge a -> b of length `len`) on a P1 (2 nodes) or P2 (a, b, midpoint)
/// edge, 4-point Gauss (exact for tractions up to degree 5 on P2).
pub fn edge_forces(order: u8, len: f64, t: impl Fn(f64) -> f64) -> [f64; 3] {
    const G: [(f64, f64); 4] = [
        (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
        (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
        (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
        (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
    ];
    let mut f = [0.0; 3];
    for (s, w) in G {
        let tv = t(s) * w * len;
        if order == 1 {
            f[0] += (1.0 - s) * tv;
            f[1] += s * tv;
        } else {
            f[0] += (1.0 - s) * (1.0 - 2.0 * s) * tv;
            f[1] += s * (2.0 * s - 1.0) * tv;
            f[2] += 4.0 * s * (1.0 - s) * tv;
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: [[f64; 2]; 3] = [[0.3, 0.1], [2.1, 0.4], [0.9, 1.7]];

    fn nodes(order: u8) -> Vec<[f64; 2]> {
        let mut v = P.to_vec();
        if order == 2 {
            for (i, j) in [(0, 1), (1, 2), (2, 0)] {
                v.push([(P[i][0] + P[j][0]) / 2.0, (P[i][1] + P[j][1]) / 2.0]);
            }
        }
        v
    }

    /// The matrix form K = sum B^T D B w (nalgebra) equals the entrywise
    /// sums it replaced (written out here) to 1e-14 relative, P1 and P2,
    /// both planes.
    #[test]
    fn matrix_form_equals_the_entrywise_sums() {
        for plane in [Plane::Stress, Plane::Strain] {
            let d = d_matrix(2e4, 0.27, plane);
            for order in [1u8, 2] {
                let k = stiffness(order, &P, &d, 0.7).unwrap();
                let g = cst_gradients(&P).unwrap();
                let area = 0.5
                    * ((P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (P[1][1] - P[0][1]))
                        .abs();
                let nn = if order == 1 { 3 } else { 6 };
                let m = 2 * nn;
                let pts: &[([f64; 3], f64)] = if order == 1 { &QUAD3[..1] } else { &QUAD3 };
                let wsum: f64 = pts.iter().map(|q| q.1).sum();
                let mut want = vec![0.0; m * m];
                let (mut n, mut dn) = ([0.0; 6], [[0.0; 2]; 6]);
                for (l, w) in pts {
                    shape(order, *l, &g, &mut n, &mut dn);
                    let mut b = vec![[0.0; 3]; m];
                    for a in 0..nn {
                        b[2 * a] = [dn[a][0], 0.0, dn[a][1]];
                        b[2 * a + 1] = [0.0, dn[a][1], dn[a][0]];
                    }
                    for r in 0..m {
                        for c in 0..m {
                            let mut s = 0.0;
                            for i in 0..3 {
                                for j in 0..3 {
                                    s += b[r][i] * d[i][j] * b[c][j];
                                }
                            }
                            want[r * m + c] += area * 0.7 * w / wsum * s;
                        }
                    }
                }
                let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let worst = k
                    .iter()
                    .zip(&want)
                    .fold(0.0f64, |a, (x, y)| a.max((x - y).abs() / scale));
                assert!(worst <= 1e-14, "order {order}: {worst:e}");
            }
        }
    }

    /// Symmetric, rigid modes in the null space, and the energy of a
    /// uniform strain equals area * eps . D eps / 2 (patch test at the
    /// element level) for P1 and P2.
    #[test]
    fn element_patch_and_rigid_modes() {
        let d = d_matrix(1e3, 0.3, Plane::Strain);
        for order in [1u8, 2] {
            let k = stiffness(order, &P, &d, 1.0).unwrap();
            let x = nodes(order);
            let m = 2 * x.len();
            for r in 0..m {
                for c in 0..m {
                    assert!((k[r * m + c] - k[c * m + r]).abs() < 1e-9);
                }
            }
            let apply = |u: &[f64]| -> Vec<f64> {
                (0..m)
                    .map(|r| (0..m).map(|c| k[r * m + c] * u[c]).sum())
                    .collect()
            };
            for mode in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                let u: Vec<f64> = x
                    .iter()
                    .flat_map(|p| [mode[0] - mode[2] * p[1], mode[1] + mode[2] * p[0]])
                    .collect();
                assert!(apply(&u).iter().all(|v| v.abs() < 1e-9), "order {order}");
            }
            let (exx, eyy, gxy) = (1e-3, -4e-4, 6e-4);
            let u: Vec<f64> = x
                .iter()
                .flat_map(|p| [exx * p[0] + 0.5 * gxy * p[1], 0.5 * gxy * p[0] + eyy * p[1]])
                .collect();
            let ku = apply(&u);
            let energy: f64 = 0.5 * u.iter().zip(&ku).map(|(a, b)| a * b).sum::<f64>();
            let e = [exx, eyy, gxy];
            let de: Vec<f64> = (0..3).map(|i| (0..3).map(|j| d[i][j] * e[j]).sum()).collect();
            let area =
                0.5 * ((P[1][0] - P[0][0]) * (P[2][1] - P[0][1]) - (P[2][0] - P[0][0]) * (P[1][1] - P[0][1]));
            let exact = 0.5 * area * (e[0] * de[0] + e[1] * de[1] + e[2] * de[2]);
            assert!(
                (energy - exact).abs() < 1e-12 * exact.abs(),
                "order {order}: {energy} vs {exact}"
            );
        }
    }

    #[test]
    fn p2_shape_functions_interpolate_quadratics() {
        let g = cst_gradients(&P).unwrap();
        let x = nodes(2);
        let f =
            |p: [f64; 2]| 1.0 + 2.0 * p[0] - p[1] + 0.5 * p[0] * p[0] + 0.3 * p[0] * p[1] - 0.7 * p[1] * p[1];
        let (mut n, mut dn) = ([0.0; 6], [[0.0; 2]; 6]);
        let l = [0.2, 0.5, 0.3];
        shape(2, l, &g, &mut n, &mut dn);
        let pt = [
            l[0] * P[0][0] + l[1] * P[1][0] + l[2] * P[2][0],
            l[0] * P[0][1] + l[1] * P[1][1] + l[2] * P[2][1],
        ];
        let v: f64 = (0..6).map(|a| n[a] * f(x[a])).sum();
        assert!((v - f(pt)).abs() < 1e-12);
        let gx: f64 = (0..6).map(|a| dn[a][0] * f(x[a])).sum();
        assert!((gx - (2.0 + pt[0] + 0.3 * pt[1])).abs() < 1e-12);
        let b = barycentric(&P, pt);
        for i in 0..3 {
            assert!((b[i] - l[i]).abs() < 1e-14);
        }
    }
}
