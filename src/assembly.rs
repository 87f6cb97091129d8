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

/// Where assembled bond blocks go.
pub trait MatrixSink {
    /// The error of a failed insertion.
    type Error;
    /// Adds the square block `values` (row-major) at global dofs `dofs`.
    fn add_block(&mut self, dofs: &[i32], values: &[f64]) -> Result<(), Self::Error>;
}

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

/// Whether `rank` assembles bond `b`: the owner of its first particle does.
pub fn is_owned(lattice: &Lattice, map: &DofMap, rank: usize, b: usize) -> bool {
    map.owner(map.new_of_old[lattice.bonds[b].i as usize]) == rank
}

fn stencil_nodes(lattice: &Lattice, b: usize, model: Model) -> ([u32; 4], usize) {
    match model {
        Model::Clsm => ([lattice.bonds[b].i, lattice.bonds[b].j, 0, 0], 2),
        Model::Dlsm => (lattice.stencils[b].nodes, lattice.stencils[b].node_count()),
    }
}

/// The complete rows of one rank's particles in compressed sparse row form
/// (point rows, block size 2, global columns sorted within each row).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LocalRows {
    /// Start of each local row in `cols` / `vals`, plus the end.
    pub row_ptr: Vec<i32>,
    /// Global column of each entry.
    pub cols: Vec<i32>,
    /// Value of each entry.
    pub vals: Vec<f64>,
}

/// [`LocalRows`] split the way a distributed AIJ matrix stores them: the
/// block of this rank's own columns and the block of the other ranks'.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SplitRows {
    /// Start of each row's own-column entries in `cols` / `vals`, plus the end.
    pub diag_ptr: Vec<i32>,
    /// Start of each row's other-column entries, counted from `diag_ptr`'s
    /// end, plus the end.
    pub off_ptr: Vec<i32>,
    /// Own-column entries of every row first (columns relative to the
    /// first own column), then the other entries (global columns); sorted
    /// within each row of each part.
    pub cols: Vec<i32>,
    /// Values in the order of `cols`.
    pub vals: Vec<f64>,
}

impl LocalRows {
    /// Splits the rows into the entries of columns `first..first + n` (this
    /// rank's) and the rest, in place: the arrays are reused and only the
    /// other ranks' entries are copied aside.
    pub fn split(self, first: i32, n: i32) -> SplitRows {
        let LocalRows {
            mut row_ptr,
            mut cols,
            mut vals,
        } = self;
        let rows = row_ptr.len().saturating_sub(1);
        let mut off_cols = Vec::new();
        let mut off_vals = Vec::new();
        let mut off_ptr = Vec::with_capacity(rows + 1);
        off_ptr.push(0);
        let mut w = 0usize;
        let mut start = 0usize;
        for r in 0..rows {
            let end = row_ptr[r + 1] as usize;
            for k in start..end {
                let (c, v) = (cols[k], vals[k]);
                if c >= first && c < first + n {
                    // w <= k: the write never overtakes the read.
                    cols[w] = c - first;
                    vals[w] = v;
                    w += 1;
                } else {
                    off_cols.push(c);
                    off_vals.push(v);
                }
            }
            start = end;
            row_ptr[r + 1] = w as i32;
            off_ptr.push(off_cols.len() as i32);
        }
        cols.truncate(w);
        vals.truncate(w);
        cols.extend_from_slice(&off_cols);
        vals.extend_from_slice(&off_vals);
        SplitRows {
            diag_ptr: row_ptr,
            off_ptr,
            cols,
            vals,
        }
    }
}

/// The stiffness rows of `rank`'s particles, complete: every intact bond
/// whose stencil touches one of them adds its blocks to those rows (a bond
/// next to the partition boundary is evaluated by each rank that owns one
/// of its particles), so no entry has to travel between ranks. Each entry
/// is summed over its bonds in bond order, so the values do not depend on
/// the partition. The sparsity is fixed by the stencils of all bonds,
/// broken ones included (fracture updates then need no new nonzero).
pub fn local_rows<B: BondSprings + ?Sized>(
    lattice: &Lattice,
    map: &DofMap,
    rank: usize,
    model: Model,
    springs: &B,
    broken: Option<&[bool]>,
    bulk: &[BulkTerm],
) -> LocalRows {
    let own = map.owned(rank);
    let n_own = (own.end - own.start) as usize;
    let mine = |p: u32| own.contains(&p);
    let new_ids = |b: usize| {
        let (nodes, len) = stencil_nodes(lattice, b, model);
        let mut ids = [0u32; 4];
        for a in 0..len {
            ids[a] = map.new_of_old[nodes[a] as usize];
        }
        (ids, len)
    };
    // The bonds that touch this rank's rows, and an upper bound of each
    // row's block count (the stencil sizes of its bonds).
    let mut bonds: Vec<u32> = Vec::new();
    let mut bound = vec![0usize; n_own + 1];
    for b in 0..lattice.bonds.len() {
        let (ids, len) = new_ids(b);
        let mut touched = false;
        for &p in ids[..len].iter().filter(|&&p| mine(p)) {
            bound[(p - own.start) as usize + 1] += len;
            touched = true;
        }
        if touched {
            bonds.push(b as u32);
        }
    }
    for k in 0..n_own {
        bound[k + 1] += bound[k];
    }
    // Block structure in one flat array: fill, then sort and dedup each
    // row's segment and compact.
    let mut flat = vec![0u32; bound[n_own]];
    let mut fill = bound[..n_own].to_vec();
    for &b in &bonds {
        let (ids, len) = new_ids(b as usize);
        for &p in ids[..len].iter().filter(|&&p| mine(p)) {
            let r = (p - own.start) as usize;
            flat[fill[r]..fill[r] + len].copy_from_slice(&ids[..len]);
            fill[r] += len;
        }
    }
    let mut bptr = vec![0usize; n_own + 1];
    let mut w = 0;
    for r in 0..n_own {
        let seg = &mut flat[bound[r]..fill[r]];
        seg.sort_unstable();
        let mut last = u32::MAX;
        for k in bound[r]..fill[r] {
            let q = flat[k];
            if q != last {
                flat[w] = q;
                w += 1;
                last = q;
            }
        }
        bptr[r + 1] = w;
    }
    flat.truncate(w);
    // Point rows 2p and 2p+1 both hold columns 2q, 2q+1 for every coupled q.
    let mut rows = LocalRows {
        row_ptr: Vec::with_capacity(2 * n_own + 1),
        cols: Vec::with_capacity(4 * w),
        vals: Vec::new(),
    };
    rows.row_ptr.push(0);
    for r in 0..n_own {
        for _ in 0..2 {
            for &q in &flat[bptr[r]..bptr[r + 1]] {
                rows.cols.push(2 * q as i32);
                rows.cols.push(2 * q as i32 + 1);
            }
            rows.row_ptr.push(rows.cols.len() as i32);
        }
    }
    rows.vals = vec![0.0; rows.cols.len()];
    // Adds a stencil's block to the rows this rank owns.
    let mut scatter = |ids: &[u32], ke: &crate::physics::stiffness::BondMatrix| {
        for (a, &p) in ids.iter().enumerate().filter(|(_, &p)| mine(p)) {
            let r = (p - own.start) as usize;
            let c = &flat[bptr[r]..bptr[r + 1]];
            let (base, width) = (4 * bptr[r], 2 * c.len());
            for (e, &q) in ids.iter().enumerate() {
                let pos = c
                    .binary_search(&q)
                    .expect("coupled particle in the row's structure");
                for i in 0..2 {
                    for j in 0..2 {
                        rows.vals[base + i * width + 2 * pos + j] += ke[(2 * a + i, 2 * e + j)];
                    }
                }
            }
        }
    };
    for &b in &bonds {
        let b = b as usize;
        if broken.is_some_and(|br| br[b]) {
            continue;
        }
        let k = bond_kernel(lattice, b, model);
        let (ids, len) = new_ids(b);
        scatter(&ids[..len], &bond_stiffness(&k.op, springs.of(b)));
    }
    // Bulk terms: a triangle's vertices are pairwise joined by its edges'
    // bonds, so every coupling is already in the structure.
    for term in bulk {
        let ids = term.0.map(|p| map.new_of_old[p as usize]);
        if ids.iter().any(|&p| mine(p)) {
            let k = bulk_kernel(&lattice.points, &term.0);
            scatter(
                &ids,
                &bond_stiffness(
                    &k.op,
                    Springs {
                        k_n: term.1,
                        k_s: 0.0,
                    },
                ),
            );
        }
    }
    rows
}

/// Adds `sign` times one bond's stiffness to `sink` (sign -1 removes it).
pub fn add_kernel<S: MatrixSink>(
    k: &BondKernel,
    map: &DofMap,
    springs: Springs,
    sign: f64,
    sink: &mut S,
) -> Result<(), S::Error> {
    let mut dofs = [0i32; 8];
    let mut vals = [0.0f64; 64];
    let m = 2 * k.len;
    for (a, &p) in k.nodes[..k.len].iter().enumerate() {
        let new = map.new_of_old[p as usize] as i32;
        dofs[2 * a] = 2 * new;
        dofs[2 * a + 1] = 2 * new + 1;
    }
    let ke = bond_stiffness(&k.op, springs);
    for r in 0..m {
        for c in 0..m {
            vals[r * m + c] = sign * ke[(r, c)];
        }
    }
    sink.add_block(&dofs[..m], &vals[..m * m])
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

/// An in-memory sparse matrix (sorted triplets), for tests and small checks.
#[derive(Debug, Clone, Default)]
pub struct TripletMatrix {
    /// `(row, col, value)` entries, possibly repeated.
    pub entries: Vec<(i32, i32, f64)>,
}

impl MatrixSink for TripletMatrix {
    type Error = std::convert::Infallible;
    fn add_block(&mut self, dofs: &[i32], values: &[f64]) -> Result<(), Self::Error> {
        let m = dofs.len();
        for r in 0..m {
            for c in 0..m {
                self.entries.push((dofs[r], dofs[c], values[r * m + c]));
            }
        }
        Ok(())
    }
}

impl TripletMatrix {
    /// Sums duplicates and sorts by (row, col).
    pub fn compress(&mut self) {
        self.entries.sort_by_key(|e| (e.0, e.1));
        let mut out: Vec<(i32, i32, f64)> = Vec::with_capacity(self.entries.len());
        for &(r, c, v) in &self.entries {
            match out.last_mut() {
                Some(l) if l.0 == r && l.1 == c => l.2 += v,
                _ => out.push((r, c, v)),
            }
        }
        self.entries = out;
    }

    /// `y = A x`.
    pub fn mult(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; x.len()];
        for &(r, c, v) in &self.entries {
            y[r as usize] += v * x[c as usize];
        }
        y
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
