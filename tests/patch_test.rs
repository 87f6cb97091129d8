//! Patch test (docs/SCENES.md "patch"): every particle displaced by a linear
//! field u = A x + b; every bond's local strain must equal sym(A) to 1e-12
//! relative, for type-I (CST) and type-II (4-node MLS) bonds alike, on the
//! four structures of the beam and of the notched plate. Also: the DLSM bond
//! deformation is then exactly T sym(A) (Eqs. 4-6).
use dlsm_petsc::assembly::bond_kernel;
use dlsm_petsc::lattice::geometry::{Cutout, Domain, Rect};
use dlsm_petsc::lattice::{Lattice, StencilKind, Structure};
use dlsm_petsc::physics::Model;
use dlsm_petsc::physics::{cst_gradients, mls_gradients, strain_from_gradients, t_matrix};

const A: [[f64; 2]; 2] = [[2.0e-3, -7.0e-4], [1.1e-3, -5.0e-4]];
/// Translation per unit of domain size: b is of the order of the strain
/// displacements (a b much larger than |A| L would cost digits in the data
/// u itself, before any kernel runs).
const B: [f64; 2] = [1.5e-3, -1.0e-3];

fn field(p: [f64; 2], size: f64) -> [f64; 2] {
    [
        A[0][0] * p[0] + A[0][1] * p[1] + B[0] * size,
        A[1][0] * p[0] + A[1][1] * p[1] + B[1] * size,
    ]
}

fn domains() -> Vec<(Domain, f64)> {
    vec![
        (
            Domain {
                outer: Rect::from_array([0.0, 0.0, 200.0, 80.0]),
                holes: vec![],
                notches: vec![],
            },
            4.0,
        ),
        (
            Domain {
                outer: Rect::from_array([0.0, 0.0, 1.0, 1.0]),
                holes: vec![],
                notches: vec![Cutout {
                    name: "notch".into(),
                    rect: Rect::from_array([0.0, 0.49, 0.2, 0.51]),
                }],
            },
            0.02,
        ),
    ]
}

#[test]
fn linear_field_gives_exact_strain_in_every_bond() {
    let exact = [A[0][0], A[1][1], 0.5 * (A[0][1] + A[1][0])];
    let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (dom, h) in domains() {
        for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
            let l = Lattice::generate(&dom, h, s, 11).unwrap();
            let u: Vec<[f64; 2]> = l.points.iter().map(|&p| field(p, dom.scale())).collect();
            let (mut n1, mut n2) = (0, 0);
            for (b, st) in l.stencils.iter().enumerate() {
                let p: Vec<[f64; 2]> = st.ids().iter().map(|&k| l.points[k as usize]).collect();
                let us: Vec<[f64; 2]> = st.ids().iter().map(|&k| u[k as usize]).collect();
                let g: Vec<[f64; 2]> = match st.kind {
                    StencilKind::Mls => {
                        n2 += 1;
                        let xm = [0.5 * (p[0][0] + p[1][0]), 0.5 * (p[0][1] + p[1][1])];
                        mls_gradients(&[p[0], p[1], p[2], p[3]], xm).unwrap().to_vec()
                    }
                    _ => {
                        n1 += 1;
                        cst_gradients(&[p[0], p[1], p[2]]).unwrap().to_vec()
                    }
                };
                let eps = strain_from_gradients(&g, &us);
                for c in 0..3 {
                    assert!(
                        (eps[c] - exact[c]).abs() <= 1e-12 * scale,
                        "{s:?} bond {b} ({:?}): strain {eps:?} vs {exact:?}",
                        st.kind
                    );
                }
                // The operator used in assembly gives u = T s for the same field.
                let k = bond_kernel(&l, b, Model::Dlsm);
                let d = k.op.deformation(&us);
                let (pi, pj) = (l.points[l.bonds[b].i as usize], l.points[l.bonds[b].j as usize]);
                let len = (pj[0] - pi[0]).hypot(pj[1] - pi[1]);
                let t = t_matrix([(pj[0] - pi[0]) / len, (pj[1] - pi[1]) / len], len);
                for r in 0..2 {
                    let want: f64 = (0..3).map(|c| t[(r, c)] * exact[c]).sum();
                    assert!((d[r] - want).abs() <= 1e-12 * scale * len);
                }
            }
            assert!(n1 > 0 && n2 > 0, "{s:?}: both bond types must occur");
        }
    }
}
