//! Smoothing of the Poisson-disc set (structures a, c): particles move
//! towards the centres of their Delaunay neighbourhoods, one slab per rank.

use super::*;

/// A particle with its index, for triangulations that reorder their input.
#[derive(Debug, Clone, Copy)]
pub(super) struct Indexed {
    pub(super) p: spade::Point2<f64>,
    pub(super) k: u32,
}

impl spade::HasPosition for Indexed {
    type Scalar = f64;
    fn position(&self) -> spade::Point2<f64> {
        self.p
    }
}

/// Laplacian smoothing on fixed connectivity, as a mesh generator smooths
/// its nodes: the interior particles' Delaunay neighbours are found once,
/// then `sweeps` Jacobi sweeps move each interior particle to the mean of
/// its neighbours (boundary particles stay; the sum runs in neighbour id
/// order) if the new position keeps the clearance of `0.4 h` from the
/// boundary. (The particles are triangulated afresh afterwards; one
/// triangulation instead of one per sweep: 4x less work, and the lattice
/// behaves the same, see tests/uniform_tension.rs.)
///
/// In a team, member r triangulates only the particles of its slab of the
/// plate plus a band of [`SMOOTHING_HALO`] h, and moves the interior
/// particles of its slab. A particle's neighbours are its Delaunay
/// neighbours in the whole set if its star is closed and every circle of
/// its triangles lies inside the band (no particle outside the band can be
/// in them), which is checked for every particle of the slab; if any check
/// fails on any member, the neighbours are found on the whole set by
/// everyone. Either way the result is bit-identical to a team of one.
/// Returns whether the neighbour search was split.
#[allow(clippy::too_many_arguments)]
pub(super) fn smooth(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    interior: &mut [[f64; 2]],
    h: f64,
    sweeps: usize,
    team: &dyn Team,
    halo: f64,
) -> bool {
    use spade::{DelaunayTriangulation, Triangulation};
    let nb = boundary.len();
    let o = domain.outer;
    let at = |j: usize, interior: &[[f64; 2]]| if j < nb { boundary[j] } else { interior[j - nb] };
    // The slab [lo, hi) of this member (the whole plate for a team of one).
    let (lo, hi) = if team.size() == 1 {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        let w = o.width() / team.size() as f64;
        let r = team.rank() as f64;
        let lo = if team.rank() == 0 {
            f64::NEG_INFINITY
        } else {
            o.x0 + r * w
        };
        let hi = if team.rank() + 1 == team.size() {
            f64::INFINITY
        } else {
            o.x0 + (r + 1.0) * w
        };
        (lo, hi)
    };
    let (blo, bhi) = (lo - halo * h, hi + halo * h);
    // The interior particles this member moves, with their neighbours in
    // CSR form (`None` if a check fails).
    let neighbours = |global: bool| -> Option<(Vec<u32>, Vec<usize>, Vec<u32>)> {
        let keep = |p: [f64; 2]| global || (p[0] >= blo && p[0] < bhi);
        let all: Vec<Indexed> = (0..nb + interior.len())
            .map(|k| (k, at(k, interior)))
            .filter(|&(_, p)| keep(p))
            .map(|(k, p)| Indexed {
                p: spade::Point2::new(p[0], p[1]),
                k: k as u32,
            })
            .collect();
        let n_local = all.len();
        let dt = DelaunayTriangulation::<Indexed>::bulk_load(all).ok()?;
        if dt.num_vertices() != n_local {
            return None;
        }
        let (mut movers, mut ptr, mut nbrs) = (Vec::new(), vec![0usize], Vec::new());
        for v in dt.vertices() {
            let k = v.data().k as usize;
            let p = at(k, interior);
            if k < nb || !(global || (p[0] >= lo && p[0] < hi)) {
                continue;
            }
            let first = nbrs.len();
            for e in v.out_edges() {
                nbrs.push(e.to().data().k);
                if !global {
                    // The star must be closed and each circle inside the band.
                    let f = e.face().as_inner()?;
                    let c = f.vertices().map(|u| u.position());
                    let [a, b, cc] = c.map(|q| [q.x, q.y]);
                    let (cx, r) = circumcircle_x(a, b, cc)?;
                    if cx - r <= blo || cx + r >= bhi {
                        return None;
                    }
                }
            }
            nbrs[first..].sort_unstable();
            movers.push((k - nb) as u32);
            ptr.push(nbrs.len());
        }
        Some((movers, ptr, nbrs))
    };
    let mine = if team.size() > 1 { neighbours(false) } else { None };
    let split = team.size() > 1 && team.all(mine.is_some());
    let (movers, ptr, nbrs) = match if split { mine } else { neighbours(true) } {
        Some(n) => n,
        None => return split,
    };
    for _ in 0..sweeps {
        let mut moved = vec![0.0; 2 * interior.len()];
        for (m, &k) in movers.iter().enumerate() {
            let around = nbrs[ptr[m]..ptr[m + 1]].iter().map(|&j| at(j as usize, interior));
            let q = centred(domain, loops, h, interior[k as usize], around);
            moved[2 * k as usize] = q[0];
            moved[2 * k as usize + 1] = q[1];
        }
        if split {
            team.sum(&mut moved);
        }
        for (k, p) in interior.iter_mut().enumerate() {
            *p = [moved[2 * k], moved[2 * k + 1]];
        }
    }
    split
}

/// Where one sweep of the smoothing puts a particle at `old` with its
/// neighbours at `around` (in the order of their ids): their mean, if
/// that keeps the clearance of 0.4 h from the boundary.
pub(super) fn centred(
    domain: &Domain,
    loops: &[Vec<Edge>],
    h: f64,
    old: [f64; 2],
    around: impl Iterator<Item = [f64; 2]>,
) -> [f64; 2] {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for q in around {
        sx += q[0];
        sy += q[1];
        n += 1;
    }
    if n > 0 {
        let c = [sx / n as f64, sy / n as f64];
        if domain.contains(c) && domain.clear_of_boundary(c, loops, 0.4 * h) {
            return c;
        }
    }
    old
}

/// The x coordinate of the circumcentre of triangle `a b c` and the
/// circumradius; `None` for a degenerate triangle.
pub(crate) fn circumcircle_x(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<(f64, f64)> {
    crate::lattice::local::circumcircle(a, b, c).map(|(x, _, r)| (x, r))
}
