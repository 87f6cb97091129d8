//! Global assembly: the bond operator of each bond for the chosen model,
//! the complete CSR rows of a rank's particles ([`local_rows`], how the
//! stiffness matrix is built), and one bond's 6x6 / 8x8 (DLSM) or 4x4
//! (CLSM) block written through a [`MatrixSink`] ([`add_kernel`]: in-place
//! fracture updates, and the tests' in-memory matrix).

use crate::lattice::{Lattice, StencilKind};
use crate::partition::DofMap;
use crate::physics::Model;
use crate::physics::{
    bond_stiffness, clsm_operator, cst_gradients, dlsm_operator, mls_gradients, volumetric_operator,
    BondOperator, Springs,
};

mod kernel;
mod rows;
mod sink;

pub use kernel::*;
pub use rows::*;
pub use sink::*;

/// The springs of each bond: one pair for all (the paper's Eq. 27), or one
/// per bond (local springs, calibration).
pub trait BondSprings {
    /// The springs of bond `b`.
    fn of(&self, b: usize) -> Springs;
}

impl BondSprings for Springs {
    fn of(&self, _b: usize) -> Springs {
        *self
    }
}

impl BondSprings for [Springs] {
    fn of(&self, b: usize) -> Springs {
        self[b]
    }
}

impl BondSprings for Vec<Springs> {
    fn of(&self, b: usize) -> Springs {
        self[b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::geometry::{Domain, Rect};
    use crate::lattice::Structure;

    /// Test oracle, counted independently of [`local_rows`]: exact
    /// preallocation for `rank`'s block rows: the number of distinct
    /// particles coupled to each owned particle that are owned by the same rank
    /// (`d_nnz`) and by other ranks (`o_nnz`), counting every bond of any rank.
    fn preallocation(lattice: &Lattice, map: &DofMap, rank: usize, model: Model) -> (Vec<i32>, Vec<i32>) {
        let own = map.owned(rank);
        let n_own = (own.end - own.start) as usize;
        let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n_own];
        for b in 0..lattice.bonds.len() {
            let (nodes, len) = stencil_nodes(lattice, b, model);
            let ids: [u32; 4] = nodes.map(|k| {
                if (k as usize) < lattice.points.len() {
                    map.new_of_old[k as usize]
                } else {
                    0
                }
            });
            for &p in &ids[..len] {
                if own.contains(&p) {
                    cols[(p - own.start) as usize].extend_from_slice(&ids[..len]);
                }
            }
        }
        let mut d = vec![0i32; n_own];
        let mut o = vec![0i32; n_own];
        for (k, c) in cols.iter_mut().enumerate() {
            c.sort_unstable();
            c.dedup();
            let inside = c.iter().filter(|q| own.contains(q)).count();
            d[k] = inside as i32;
            o[k] = (c.len() - inside) as i32;
        }
        (d, o)
    }

    /// Test oracle, the bond-by-bond assembly: adds the stiffness of every
    /// bond `rank` owns to `sink` (global dofs in
    /// the new numbering), skipping bonds marked in `broken`. Returns the
    /// number of bonds assembled.
    fn assemble<S: MatrixSink, B: BondSprings + ?Sized>(
        lattice: &Lattice,
        map: &DofMap,
        rank: usize,
        model: Model,
        springs: &B,
        broken: Option<&[bool]>,
        sink: &mut S,
    ) -> Result<usize, S::Error> {
        let mut count = 0;
        for b in 0..lattice.bonds.len() {
            if !is_owned(lattice, map, rank, b) || broken.is_some_and(|br| br[b]) {
                continue;
            }
            add_kernel(&bond_kernel(lattice, b, model), map, springs.of(b), 1.0, sink)?;
            count += 1;
        }
        Ok(count)
    }

    const S: Springs = Springs {
        k_n: 6859.2,
        k_s: 2286.4,
    };

    fn lattice(s: Structure) -> Lattice {
        let d = Domain {
            outer: Rect::from_array([0.0, 0.0, 20.0, 8.0]),
            holes: vec![],
            notches: vec![],
        };
        Lattice::generate(&d, 1.0, s, 5).unwrap()
    }

    fn global(l: &Lattice, model: Model, map: &DofMap, ranks: usize) -> TripletMatrix {
        let mut m = TripletMatrix::default();
        for r in 0..ranks {
            assemble(l, map, r, model, &S, None, &mut m).unwrap();
        }
        m.compress();
        m
    }

    /// The complete local rows of 1 and of 3 "ranks" hold exactly the
    /// entries of the bond-by-bond assembly (to round-off: the sums run in
    /// another order), for DLSM and CLSM, with and without broken bonds.
    #[test]
    fn local_rows_equal_bond_assembly() {
        let l = lattice(Structure::C);
        for model in [Model::Dlsm, Model::Clsm] {
            for ranks in [1, 3] {
                let parts: Vec<i32> = (0..l.points.len())
                    .map(|k| ((k * ranks) / l.points.len()) as i32)
                    .collect();
                let map = DofMap::from_parts(&parts, ranks);
                let broken: Vec<bool> = (0..l.bonds.len()).map(|b| b % 7 == 3).collect();
                for br in [None, Some(&broken[..])] {
                    let mut want = TripletMatrix::default();
                    let mut got = TripletMatrix::default();
                    for r in 0..ranks {
                        assemble(&l, &map, r, model, &S, br, &mut want).unwrap();
                        let rows = local_rows(&l, &map, r, model, &S, br, &[]);
                        let first = 2 * map.owned(r).start as i32;
                        for k in 0..rows.row_ptr.len() - 1 {
                            for e in rows.row_ptr[k] as usize..rows.row_ptr[k + 1] as usize {
                                got.entries.push((first + k as i32, rows.cols[e], rows.vals[e]));
                            }
                        }
                        assert!(rows
                            .row_ptr
                            .windows(2)
                            .all(|w| rows.cols[w[0] as usize..w[1] as usize]
                                .windows(2)
                                .all(|c| c[0] < c[1])));
                        // The sparsity is the one the preallocation counts.
                        let (d, o) = preallocation(&l, &map, r, model);
                        let own = 2 * map.owned(r).start as i32..2 * map.owned(r).end as i32;
                        for k in 0..rows.row_ptr.len() - 1 {
                            let row = &rows.cols[rows.row_ptr[k] as usize..rows.row_ptr[k + 1] as usize];
                            let inside = row.iter().filter(|c| own.contains(c)).count() as i32;
                            assert_eq!((inside, row.len() as i32 - inside), (2 * d[k / 2], 2 * o[k / 2]));
                        }
                    }
                    want.compress();
                    got.compress();
                    // Structure: every assembled entry is present (local rows
                    // may hold explicit zeros where broken bonds were).
                    let scale = want.entries.iter().map(|e| e.2.abs()).fold(0.0, f64::max);
                    let mut w = want.entries.iter().peekable();
                    for g in &got.entries {
                        match w.peek() {
                            Some(x) if (x.0, x.1) == (g.0, g.1) => {
                                assert!(
                                    (x.2 - g.2).abs() <= 1e-12 * scale,
                                    "{model:?} {ranks}: {x:?} vs {g:?}"
                                );
                                w.next();
                            }
                            _ => assert!(g.2.abs() <= 1e-12 * scale, "{model:?} {ranks}: extra {g:?}"),
                        }
                    }
                    assert!(w.next().is_none(), "{model:?} {ranks}: entries missing");
                }
            }
        }
    }

    /// The split keeps every entry of every row once: own columns (shifted)
    /// first, the others after, both sorted, checked against a plain filter
    /// of the unsplit rows.
    #[test]
    fn split_rows_partition_each_row() {
        let l = lattice(Structure::C);
        let ranks = 3;
        let parts: Vec<i32> = (0..l.points.len())
            .map(|k| ((k * ranks) / l.points.len()) as i32)
            .collect();
        let map = DofMap::from_parts(&parts, ranks);
        for r in 0..ranks {
            let rows = local_rows(&l, &map, r, Model::Dlsm, &S, None, &[]);
            let own = map.owned(r);
            let (first, n) = (2 * own.start as i32, 2 * (own.end - own.start) as i32);
            let s = rows.clone().split(first, n);
            let nd = *s.diag_ptr.last().unwrap() as usize;
            assert_eq!(s.cols.len(), rows.cols.len());
            let mut off_seen = 0;
            for k in 0..rows.row_ptr.len() - 1 {
                let all = rows.row_ptr[k] as usize..rows.row_ptr[k + 1] as usize;
                let want_d: Vec<(i32, f64)> = all
                    .clone()
                    .filter(|&e| (first..first + n).contains(&rows.cols[e]))
                    .map(|e| (rows.cols[e] - first, rows.vals[e]))
                    .collect();
                let want_o: Vec<(i32, f64)> = all
                    .filter(|&e| !(first..first + n).contains(&rows.cols[e]))
                    .map(|e| (rows.cols[e], rows.vals[e]))
                    .collect();
                let d = s.diag_ptr[k] as usize..s.diag_ptr[k + 1] as usize;
                let o = nd + s.off_ptr[k] as usize..nd + s.off_ptr[k + 1] as usize;
                let got_d: Vec<(i32, f64)> = d.map(|e| (s.cols[e], s.vals[e])).collect();
                let got_o: Vec<(i32, f64)> = o.map(|e| (s.cols[e], s.vals[e])).collect();
                assert_eq!(got_d, want_d, "rank {r} row {k}");
                assert_eq!(got_o, want_o, "rank {r} row {k}");
                off_seen += want_o.len();
            }
            // The middle rank of three has neighbours on both sides.
            if r == 1 {
                assert!(off_seen > 0);
            }
        }
    }

    /// Assembling on 1 "rank" and on 3 "ranks" (a split by particle id)
    /// gives the same matrix entry by entry, every bond is assembled once,
    /// and the preallocation matches the pattern exactly.
    #[test]
    fn split_assembly_equals_serial_and_preallocation_is_exact() {
        let l = lattice(Structure::C);
        let n = l.points.len();
        for model in [Model::Dlsm, Model::Clsm] {
            let serial = global(&l, model, &DofMap::from_parts(&vec![0; n], 1), 1);
            let parts: Vec<i32> = (0..n).map(|p| (p * 3 / n) as i32).collect();
            let map = DofMap::from_parts(&parts, 3);
            let split = global(&l, model, &map, 3);
            // Map split (new numbering) back to original dofs and compare.
            let mut back: Vec<(i32, i32, f64)> = split
                .entries
                .iter()
                .map(|&(r, c, v)| {
                    let ro = 2 * map.old_of_new[(r / 2) as usize] as i32 + r % 2;
                    let co = 2 * map.old_of_new[(c / 2) as usize] as i32 + c % 2;
                    (ro, co, v)
                })
                .collect();
            back.sort_by_key(|e| (e.0, e.1));
            assert_eq!(back.len(), serial.entries.len());
            for (a, b) in back.iter().zip(&serial.entries) {
                assert_eq!((a.0, a.1), (b.0, b.1));
                assert!((a.2 - b.2).abs() <= 1e-12 * S.k_n);
            }
            let owned: usize = (0..3)
                .map(|r| (0..l.bonds.len()).filter(|&b| is_owned(&l, &map, r, b)).count())
                .sum();
            assert_eq!(owned, l.bonds.len());
            for r in 0..3 {
                let (d, o) = preallocation(&l, &map, r, model);
                let own = map.owned(r);
                for (k, p) in own.clone().enumerate() {
                    let cols: Vec<i32> = split
                        .entries
                        .iter()
                        .filter(|e| e.0 == 2 * p as i32)
                        .map(|e| e.1 / 2)
                        .collect();
                    let mut blocks = cols.clone();
                    blocks.dedup();
                    let inside = blocks.iter().filter(|&&q| own.contains(&(q as u32))).count();
                    assert_eq!(d[k] as usize, inside, "{model:?} rank {r} row {p}");
                    assert_eq!(o[k] as usize, blocks.len() - inside);
                }
            }
        }
    }

    /// The global DLSM matrix is symmetric and annihilates the three rigid
    /// modes; the CLSM matrix resists the rotation (docs/SCENES.md rigid_rotation).
    #[test]
    fn global_matrix_symmetric_with_rigid_null_space() {
        for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
            let l = lattice(s);
            let n = l.points.len();
            let map = DofMap::from_parts(&vec![0; n], 1);
            let k = global(&l, Model::Dlsm, &map, 1);
            let mut t = k.entries.clone();
            t.iter_mut().for_each(|e| std::mem::swap(&mut e.0, &mut e.1));
            t.sort_by_key(|e| (e.0, e.1));
            for (a, b) in t.iter().zip(&k.entries) {
                assert!((a.2 - b.2).abs() <= 1e-10 * S.k_n);
            }
            for theta in [1e-3, 0.1, 1.0] {
                let x0 = [7.0, 3.0];
                let u: Vec<f64> = l
                    .points
                    .iter()
                    .flat_map(|p| [-theta * (p[1] - x0[1]), theta * (p[0] - x0[0])])
                    .collect();
                let ku = k.mult(&u);
                let scale = S.k_n * theta;
                assert!(
                    ku.iter().all(|v| v.abs() < 1e-9 * scale),
                    "{s:?}: DLSM rotation theta={theta}"
                );
                let uu: Vec<[f64; 2]> = u.chunks(2).map(|c| [c[0], c[1]]).collect();
                let e_dlsm = strain_energy(&l, Model::Dlsm, &S, &uu);
                let e_clsm = strain_energy(&l, Model::Clsm, &S, &uu);
                // Zero to round-off for DLSM; CLSM's shear springs see theta * l,
                // so its energy is of order k_s (theta l)^2 per bond.
                let e_ref = 0.5 * S.k_s * theta * theta * l.sum_l2();
                assert!(
                    e_dlsm.abs() < 1e-20 * e_ref.max(1.0) + 1e-24,
                    "{s:?} E_dlsm = {e_dlsm}"
                );
                assert!(e_clsm > 0.5 * e_ref, "{s:?} E_clsm = {e_clsm} vs {e_ref}");
            }
        }
    }
}
