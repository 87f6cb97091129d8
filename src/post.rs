//! Per-particle fields of a solution, for ParaView: the strain of each
//! particle (the area-weighted mean of the constant strains of the
//! triangles around it, as finite-element codes average element strains
//! at a node), the continuum stress of that strain under the scene's E and
//! nu (the stress the calibrated springs are made to carry), its von Mises
//! value, and in fracture runs the damage (the fraction of a particle's
//! bonds that are broken). Pure: no MPI, PETSc or I/O.

use crate::physics::{continuum_stress, cst_gradients, strain_from_gradients, von_mises, Plane};

/// Fields per particle.
#[derive(Debug, Clone, Default)]
pub struct ParticleFields {
    /// Strain as VTK's 3 x 3 tensor (eps_zz from the plane condition).
    pub strain: Vec<[f64; 9]>,
    /// Stress as VTK's 3 x 3 tensor (sigma_zz from the plane condition).
    pub stress: Vec<[f64; 9]>,
    /// Von Mises stress.
    pub von_mises: Vec<f64>,
}

/// The fields of the particles `ids` (of `points`): their strain from the
/// triangles around them that `intact` accepts (by index in `triangles`) (a particle with none keeps
/// zero strain and stress), stress from `e`, `nu` in `plane`.
#[allow(clippy::too_many_arguments)]
pub fn particle_fields(
    points: &[[f64; 2]],
    triangles: &[[u32; 3]],
    u: &[[f64; 2]],
    ids: &[u32],
    e: f64,
    nu: f64,
    plane: Plane,
    intact: impl Fn(usize) -> bool,
) -> ParticleFields {
    // Slot of each particle of `ids` (u32::MAX: not asked for).
    let mut slot = vec![u32::MAX; points.len()];
    for (k, &p) in ids.iter().enumerate() {
        slot[p as usize] = k as u32;
    }
    let mut sum = vec![[0.0f64; 3]; ids.len()];
    let mut weight = vec![0.0f64; ids.len()];
    for (k, t) in triangles.iter().enumerate() {
        if t.iter().all(|&p| slot[p as usize] == u32::MAX) || !intact(k) {
            continue;
        }
        let p = t.map(|k| points[k as usize]);
        let Some(g) = cst_gradients(&p) else { continue };
        let area = 0.5
            * ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1])).abs();
        let s = strain_from_gradients(&g, &t.map(|k| u[k as usize]));
        for &v in t {
            let k = slot[v as usize];
            if k != u32::MAX {
                let k = k as usize;
                for c in 0..3 {
                    sum[k][c] += area * s[c];
                }
                weight[k] += area;
            }
        }
    }
    let mut f = ParticleFields::default();
    for (s, w) in sum.iter().zip(&weight) {
        let eps = if *w > 0.0 { s.map(|v| v / w) } else { [0.0; 3] };
        let (sig, [ezz, szz]) = continuum_stress(e, nu, plane, eps);
        let (sig, ezz, szz) = if *w > 0.0 {
            (sig, ezz, szz)
        } else {
            ([0.0; 3], 0.0, 0.0)
        };
        f.strain.push(crate::io::vtk::tensor9(eps, ezz));
        f.stress.push(crate::io::vtk::tensor9(sig, szz));
        f.von_mises.push(von_mises(sig, szz));
    }
    f
}

/// The fraction of each particle's bonds `pairs` that `broken` marks (0
/// for a particle without bonds).
pub fn particle_damage(n_points: usize, pairs: &[[u32; 2]], broken: &[bool]) -> Vec<f64> {
    let (mut all, mut gone) = (vec![0u32; n_points], vec![0u32; n_points]);
    for (b, &[i, j]) in pairs.iter().enumerate() {
        for p in [i, j] {
            all[p as usize] += 1;
            gone[p as usize] += u32::from(broken[b]);
        }
    }
    all.iter()
        .zip(&gone)
        .map(|(&a, &g)| if a == 0 { 0.0 } else { f64::from(g) / f64::from(a) })
        .collect()
}

/// The strain at each node of a P1 or P2 finite-element mesh: each
/// element's strain evaluated at its own nodes, averaged over the elements
/// around a node with their areas as weights.
pub fn nodal_strains(mesh: &crate::fem::mesh::FemMesh, u: &[[f64; 2]]) -> Vec<crate::physics::Strain> {
    const AT: [[f64; 3]; 6] = [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.5, 0.5, 0.0],
        [0.0, 0.5, 0.5],
        [0.5, 0.0, 0.5],
    ];
    let mut sum = vec![[0.0f64; 3]; mesh.nodes.len()];
    let mut weight = vec![0.0f64; mesh.nodes.len()];
    let (mut n, mut dn) = ([0.0; 6], [[0.0; 2]; 6]);
    for el in &mesh.elements {
        let p = [0, 1, 2].map(|k| mesh.nodes[el[k] as usize]);
        let Some(g) = cst_gradients(&p) else { continue };
        let area = 0.5
            * ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1])).abs();
        for (a, &node) in el.iter().enumerate() {
            let nn = crate::fem::element::shape(mesh.order, AT[a], &g, &mut n, &mut dn);
            let ue: Vec<[f64; 2]> = el[..nn].iter().map(|&k| u[k as usize]).collect();
            let s = strain_from_gradients(&dn[..nn], &ue);
            for c in 0..3 {
                sum[node as usize][c] += area * s[c];
            }
            weight[node as usize] += area;
        }
    }
    sum.iter()
        .zip(&weight)
        .map(|(s, &w)| if w > 0.0 { s.map(|v| v / w) } else { [0.0; 3] })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform strain on a patch of four triangles around a centre
    /// particle is every particle's strain, whatever the triangles' areas
    /// (round-off); a triangle left out changes only its own particles'
    /// weights, not the value of a uniform field.
    #[test]
    fn uniform_strain_is_recovered_at_every_particle() {
        let points = [[0.0, 0.0], [2.0, 0.0], [2.5, 1.5], [0.0, 1.0], [1.1, 0.6]];
        let triangles = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]];
        let eps = [1e-3, -4e-4, 2.5e-4];
        let u: Vec<[f64; 2]> = points
            .iter()
            .map(|p| {
                [
                    eps[0] * p[0] + eps[2] * p[1] + 0.3,
                    eps[2] * p[0] + eps[1] * p[1] - 0.1,
                ]
            })
            .collect();
        let ids: Vec<u32> = (0..5).collect();
        for skip in [None, Some(2usize)] {
            let f = particle_fields(&points, &triangles, &u, &ids, 1e4, 0.25, Plane::Strain, |t| {
                skip != Some(t)
            });
            for s in &f.strain {
                for (a, b) in [(s[0], eps[0]), (s[4], eps[1]), (s[1], eps[2]), (s[3], eps[2])] {
                    assert!((a - b).abs() < 1e-15, "{s:?}");
                }
                assert_eq!(s[8], 0.0, "plane strain: eps_zz = 0");
            }
        }
        // Only particle 4 asked for: the same value, one slot.
        let f = particle_fields(&points, &triangles, &u, &[4], 1e4, 0.25, Plane::Stress, |_| true);
        assert_eq!(f.strain.len(), 1);
        assert!((f.strain[0][0] - eps[0]).abs() < 1e-15);
        assert!((f.strain[0][8] + 0.25 / 0.75 * (eps[0] + eps[1])).abs() < 1e-15);
    }

    #[test]
    fn damage_is_the_broken_fraction() {
        let pairs = [[0, 1], [1, 2], [0, 2], [2, 3]];
        let d = particle_damage(5, &pairs, &[true, false, false, true]);
        assert_eq!(d, vec![0.5, 0.5, 1.0 / 3.0, 1.0, 0.0]);
    }

    /// On a P2 mesh a quadratic displacement is represented exactly, so
    /// the strain at every node (a linear field) is exact whatever the
    /// averaging (round-off); on P1 a linear field is.
    #[test]
    fn fem_nodal_strain_is_exact_for_representable_fields() {
        let t = crate::lattice::Lattice::from_triangles(
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.4, 0.55]],
            vec![[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
            Default::default(),
        )
        .unwrap();
        for order in [1u8, 2] {
            let mesh = crate::fem::mesh::FemMesh::from_triangulation(&t, order);
            let c = if order == 2 { 1.0 } else { 0.0 };
            let u: Vec<[f64; 2]> = mesh
                .nodes
                .iter()
                .map(|p| {
                    [
                        1e-3 * p[0] + c * 2e-3 * p[0] * p[1],
                        -5e-4 * p[1] + c * 1e-3 * p[0] * p[0],
                    ]
                })
                .collect();
            let s = nodal_strains(&mesh, &u);
            for (p, s) in mesh.nodes.iter().zip(&s) {
                let want = [
                    1e-3 + c * 2e-3 * p[1],
                    -5e-4,
                    0.5 * (c * 2e-3 * p[0] + c * 2e-3 * p[0]),
                ];
                for k in 0..3 {
                    assert!(
                        (s[k] - want[k]).abs() < 1e-15,
                        "P{order} at {p:?}: {s:?} vs {want:?}"
                    );
                }
            }
        }
    }
}
