//! METIS behind one function: the particle graph (particles as vertices,
//! bonds as edges) cut into one part per rank, and the dof map that follows
//! from it.

use crate::error::{Error, Result};
use crate::lattice::Bond;

/// Which partitioner cuts the particle graph (`-partitioner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Partitioner {
    /// METIS k-way on rank 0, the parts broadcast.
    Metis,
    /// PT-Scotch through PETSc's MatPartitioning, in parallel: each rank
    /// gives its block of particle ids (neighbours in space, the ids
    /// following a Hilbert curve) and the parts are gathered.
    PtScotch,
    /// Equal counts of particles along a Hilbert curve over the lattice's
    /// bounding box, computed by every rank alike (no communication, no
    /// graph): near-free, with a larger edge cut than METIS.
    Hilbert,
}

static CHOSEN: std::sync::OnceLock<Partitioner> = std::sync::OnceLock::new();

impl Partitioner {
    /// Sets the run's choice (the first call wins).
    pub fn choose(p: Partitioner) {
        let _ = CHOSEN.set(p);
    }
    /// The run's choice (METIS unless chosen).
    pub fn get() -> Partitioner {
        CHOSEN.get().copied().unwrap_or(Partitioner::Metis)
    }
    /// The option's value.
    pub fn name(self) -> &'static str {
        match self {
            Partitioner::Metis => "metis",
            Partitioner::PtScotch => "ptscotch",
            Partitioner::Hilbert => "hilbert",
        }
    }
}

/// How the lattice is held (`-lattice_layout`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Every rank builds the whole lattice.
    Replicated,
    /// Each rank places only its own particles and builds only its part:
    /// the triangles around its own particles and their neighbours, the
    /// bonds whose stencils reach its particles (`lattice::local`).
    Distributed,
    /// Distributed where it applies and pays ([`AUTO_DISTRIBUTED_MIN`]),
    /// replicated otherwise; resolved once the scene is read.
    Auto,
}

/// The estimated lattice size from which `-lattice_layout auto` chooses
/// the distributed layout: below it a run's lattice stages take seconds on
/// one node, and METIS's smaller edge cut is kept; above it the whole
/// lattice on every rank is what limits the size a node can run
/// (docs/PERFORMANCE.md, "The distributed layout").
pub const AUTO_DISTRIBUTED_MIN: f64 = 1e6;

static LAYOUT: std::sync::OnceLock<Layout> = std::sync::OnceLock::new();

impl Layout {
    /// Sets the run's choice (the first call wins).
    pub fn choose(l: Layout) {
        let _ = LAYOUT.set(l);
    }
    /// The run's choice (replicated unless chosen).
    pub fn get() -> Layout {
        LAYOUT.get().copied().unwrap_or(Layout::Replicated)
    }
    /// The option's value.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Replicated => "replicated",
            Layout::Distributed => "distributed",
            Layout::Auto => "auto",
        }
    }
}

/// The CSR adjacency (`xadj`, `adjncy`) of particles `rows` (all `n` of
/// them joined by `bonds`), global ids.
pub fn adjacency(n: usize, bonds: &[Bond], rows: std::ops::Range<usize>) -> (Vec<i32>, Vec<i32>) {
    let mut deg = vec![0i32; n + 1];
    for b in bonds {
        deg[b.i as usize + 1] += 1;
        deg[b.j as usize + 1] += 1;
    }
    for k in 0..n {
        deg[k + 1] += deg[k];
    }
    let mut fill = deg.clone();
    let mut adjncy = vec![0i32; deg[n] as usize];
    for b in bonds {
        adjncy[fill[b.i as usize] as usize] = b.j as i32;
        fill[b.i as usize] += 1;
        adjncy[fill[b.j as usize] as usize] = b.i as i32;
        fill[b.j as usize] += 1;
    }
    let base = deg[rows.start];
    let xadj = deg[rows.start..=rows.end].iter().map(|d| d - base).collect();
    let adj = adjncy[deg[rows.start] as usize..deg[rows.end] as usize].to_vec();
    (xadj, adj)
}

/// Parts of equal count (to one particle) along the Hilbert curve through
/// the square on `points`' bounding box (2^16 cells a side; ties in a cell
/// by id), so
/// that each part is a compact region. The same on every rank.
pub fn hilbert_parts(points: &[[f64; 2]], nparts: usize) -> Result<Vec<i32>> {
    let n = points.len();
    if n < nparts {
        return Err(Error::Input(format!(
            "{n} particles cannot be split over {nparts} ranks"
        )));
    }
    let frame = crate::lattice::generate::HilbertFrame::of(points);
    let mut order: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(k, p)| (frame.key(*p), k as u32))
        .collect();
    order.sort_unstable();
    let mut parts = vec![0i32; n];
    for (rank, &(_, k)) in order.iter().enumerate() {
        parts[k as usize] = (rank * nparts / n) as i32;
    }
    Ok(parts)
}

/// Bonds whose ends lie in different parts (the edge cut).
pub fn edge_cut(parts: &[i32], bonds: &[Bond]) -> usize {
    bonds
        .iter()
        .filter(|b| parts[b.i as usize] != parts[b.j as usize])
        .count()
}

/// Partitions `n` particles joined by `bonds` into `nparts` parts with METIS
/// k-way (fixed seed, so the result is reproducible). One part needs no METIS.
pub fn partition(n: usize, bonds: &[Bond], nparts: usize) -> Result<Vec<i32>> {
    if nparts <= 1 {
        return Ok(vec![0; n]);
    }
    if n < nparts {
        return Err(Error::Input(format!(
            "{n} particles cannot be split over {nparts} ranks"
        )));
    }
    let (xadj, adjncy) = adjacency(n, bonds, 0..n);
    let mut part = vec![0i32; n];
    let np = i32::try_from(nparts).map_err(|_| Error::Input(format!("{nparts} ranks is too many")))?;
    metis::Graph::new(1, np, &xadj, &adjncy)
        .map_err(|e| Error::Input(format!("METIS rejected the particle graph: {e:?}")))?
        .set_option(metis::option::Seed(1))
        .part_kway(&mut part)
        .map_err(|e| Error::Numerical(format!("METIS partitioning failed: {e}")))?;
    Ok(part)
}

/// Renumbering after partitioning: rank r owns the contiguous block of
/// particles `starts[r] .. starts[r + 1]` (new ids), hence dofs
/// `2 starts[r] .. 2 starts[r + 1]`. Within a rank, particles keep their
/// original order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DofMap {
    /// New id of each original particle.
    pub new_of_old: Vec<u32>,
    /// Original id of each new particle.
    pub old_of_new: Vec<u32>,
    /// First new id of each rank, plus the total at the end.
    pub starts: Vec<u32>,
}

impl DofMap {
    /// From a part per particle.
    pub fn from_parts(parts: &[i32], nparts: usize) -> DofMap {
        let mut old_of_new: Vec<u32> = (0..parts.len() as u32).collect();
        old_of_new.sort_by_key(|&p| (parts[p as usize], p));
        let mut new_of_old = vec![0u32; parts.len()];
        for (new, &old) in old_of_new.iter().enumerate() {
            new_of_old[old as usize] = new as u32;
        }
        let mut starts = vec![0u32; nparts + 1];
        for &p in parts {
            starts[p as usize + 1] += 1;
        }
        for r in 0..nparts {
            starts[r + 1] += starts[r];
        }
        DofMap {
            new_of_old,
            old_of_new,
            starts,
        }
    }

    /// The rank that owns new particle `p`.
    pub fn owner(&self, p: u32) -> usize {
        self.starts.partition_point(|&s| s <= p) - 1
    }

    /// New ids owned by `rank`.
    pub fn owned(&self, rank: usize) -> std::ops::Range<u32> {
        self.starts[rank]..self.starts[rank + 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dof_map_is_a_permutation_with_contiguous_blocks() {
        let parts = [1, 0, 1, 0, 0, 1];
        let m = DofMap::from_parts(&parts, 2);
        assert_eq!(m.old_of_new, vec![1, 3, 4, 0, 2, 5]);
        assert_eq!(m.starts, vec![0, 3, 6]);
        for old in 0..6u32 {
            let new = m.new_of_old[old as usize];
            assert_eq!(m.old_of_new[new as usize], old);
            assert_eq!(m.owner(new) as i32, parts[old as usize]);
        }
    }
}
