//! Rigid rotation (docs/SCENES.md rigid_rotation, paper Appendix A): under the
//! infinitesimal rotation u = theta (-(y - y0), x - x0) the DLSM strain
//! energy is zero to round-off for theta = 1e-3, 0.1 and 1 on every
//! structure; the CLSM energy is not (its shear springs see theta * l).
//! Tolerance: DLSM energy below 1e-24 of the CLSM energy scale
//! k_s theta^2 sum(l^2) / 2, i.e. round-off of the squared deformations.
use dlsm_petsc::assembly::strain_energy;
use dlsm_petsc::lattice::geometry::{Cutout, Domain, Rect};
use dlsm_petsc::lattice::{Lattice, Structure};
use dlsm_petsc::physics::Model;
use dlsm_petsc::physics::{spring_constants, springs::alpha, Plane};

#[test]
fn dlsm_is_rotation_invariant_clsm_is_not() {
    let dom = Domain {
        outer: Rect::from_array([0.0, 0.0, 100.0, 100.0]),
        holes: vec![Cutout {
            name: "hole".into(),
            rect: Rect::from_array([30.0, 30.0, 70.0, 70.0]),
        }],
        notches: vec![],
    };
    for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
        let l = Lattice::generate(&dom, 4.0, s, 2).unwrap();
        let sp = spring_constants(1e3, 0.2, Plane::Stress, alpha(l.sum_l2(), l.area, 1.0));
        for theta in [1e-3, 0.1, 1.0] {
            let x0 = [13.0, -7.0];
            let u: Vec<[f64; 2]> = l
                .points
                .iter()
                .map(|p| [-theta * (p[1] - x0[1]), theta * (p[0] - x0[0])])
                .collect();
            let scale = 0.5 * sp.k_s * theta * theta * l.sum_l2();
            let ed = strain_energy(&l, Model::Dlsm, &sp, &u);
            let ec = strain_energy(&l, Model::Clsm, &sp, &u);
            assert!(
                ed.abs() <= 1e-24 * scale.max(1.0) + 1e-22,
                "{s:?} theta={theta}: DLSM energy {ed}"
            );
            // CLSM: each bond's shear deformation is theta * l exactly, so its
            // energy is exactly k_s theta^2 sum(l^2) / 2.
            assert!(
                (ec - scale).abs() <= 1e-10 * scale,
                "{s:?} theta={theta}: CLSM energy {ec} vs {scale}"
            );
        }
    }
}
