//! The complete CSR rows of a rank's particles, from which the stiffness
//! matrix is built, split in place into the rank's own and the other
//! ranks' columns.

use super::*;

/// Whether `rank` assembles bond `b`: the owner of its first particle does.
pub fn is_owned(lattice: &Lattice, map: &DofMap, rank: usize, b: usize) -> bool {
    map.owner(map.new_of_old[lattice.bonds[b].i as usize]) == rank
}

pub(super) fn stencil_nodes(lattice: &Lattice, b: usize, model: Model) -> ([u32; 4], usize) {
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
