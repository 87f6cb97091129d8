//! A rank's own part of the lattice without the whole triangulation
//! (docs/DISTRIBUTED_PLAN.md, stage 3): the triangles around the rank's
//! particles, found by triangulating them with a band of their
//! neighbours, and the bonds whose stencils reach its particles. Its
//! input is the boundary particles, its own and those in the cells within
//! the band (`Lattice::from_share` receives them from their owners), or
//! the whole set; nothing else global is built.
//!
//! Which triangles. Let O be the rank's own particles, T1 the triangles
//! with a vertex in O and V the vertices of T1 (O and its neighbours). The
//! rank keeps T = every triangle with a vertex in V. Its bonds are the
//! edges of T1: every bond whose stencil (its ends and the vertices
//! opposite it) can hold an own particle. Both triangles of such a bond
//! are in T, because each such bond has an end in V.
//!
//! Why they are the whole set's triangles. The local set L is every
//! boundary particle plus every interior particle in the cells (of side
//! `2 h`) within `reach` cells of a cell holding an own particle; those
//! cells are complete: every particle of the whole set S in them is in L.
//! A triangle of CDT(L, E) whose circumdisk lies in complete cells is a
//! triangle of CDT(S, E), by the lemma of [`super::split`] (the disk holds
//! the same particles of S as of L, and the constraints E are the same).
//! Every in-plate triangle around each vertex of V is checked so; those
//! triangles tile the plate around the vertex, so its local star is its
//! star in the whole set, and T is exactly the whole set's triangles with
//! a vertex in V. Exact cocircular ties are refused as in
//! [`super::split`]: a tie or a failed check returns `None`, and the
//! caller widens the band or falls back to the whole set.

use super::{canonical, Bond, LatticeError, Stencil, NONE};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// The band around a rank's cells, in cells of `2 h`: T's circles lie
/// within about three bonds (each at most 2.4 h) of an own particle.
pub const LOCAL_REACH: usize = 5;

/// Circumcentre and radius of triangle `a b c` (`None` if degenerate).
pub(crate) fn circumcircle(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<(f64, f64, f64)> {
    let (bx, by, cx, cy) = (b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    if d == 0.0 {
        return None;
    }
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    Some((a[0] + ux, a[1] + uy, ux.hypot(uy)))
}

/// Cells of side `side` over a bounding box, a point's cell clamped to the
/// grid: the grid of [`local_triangles`]' complete cells, and the one
/// [`super::Lattice::from_share`] sends particles by.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CellGrid {
    x0: f64,
    y0: f64,
    side: f64,
    /// Cells along x.
    pub(crate) nx: usize,
    /// Cells along y.
    pub(crate) ny: usize,
}

impl CellGrid {
    /// The cells of side `side` from `lo` that cover the box to `hi`.
    pub(crate) fn over(lo: [f64; 2], hi: [f64; 2], side: f64) -> CellGrid {
        CellGrid {
            x0: lo[0],
            y0: lo[1],
            side,
            nx: (((hi[0] - lo[0]) / side).floor() as usize + 1).max(1),
            ny: (((hi[1] - lo[1]) / side).floor() as usize + 1).max(1),
        }
    }

    /// The cell of `p`.
    pub(crate) fn cell(&self, p: [f64; 2]) -> (usize, usize) {
        let i = ((p[0] - self.x0) / self.side)
            .floor()
            .clamp(0.0, (self.nx - 1) as f64) as usize;
        let j = ((p[1] - self.y0) / self.side)
            .floor()
            .clamp(0.0, (self.ny - 1) as f64) as usize;
        (i, j)
    }
}

/// The cells over the points' bounding box, each marked complete or not.
struct Cells {
    grid: CellGrid,
    complete: Vec<bool>,
}

impl Cells {
    /// Whether every cell meeting the box `[x0, x1] x [y0, y1]` is complete
    /// (outside the grid there are no particles: complete).
    fn box_complete(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> bool {
        let lo = |v: f64, o: f64| ((v - o) / self.grid.side).floor();
        let (i0, i1) = (
            lo(x0, self.grid.x0).max(0.0),
            lo(x1, self.grid.x0).min((self.grid.nx - 1) as f64),
        );
        let (j0, j1) = (
            lo(y0, self.grid.y0).max(0.0),
            lo(y1, self.grid.y0).min((self.grid.ny - 1) as f64),
        );
        if i0 > i1 || j0 > j1 {
            return true;
        }
        for j in j0 as usize..=j1 as usize {
            for i in i0 as usize..=i1 as usize {
                if !self.complete[j * self.grid.nx + i] {
                    return false;
                }
            }
        }
        true
    }
}

/// The cells within `reach` (Chebyshev, in cells) of a cell holding an own
/// particle.
fn complete_cells(points: &[[f64; 2]], own: &dyn Fn(u32) -> bool, side: f64, reach: usize) -> Cells {
    let (lo, hi) = crate::lattice::generate::HilbertFrame::bounds(points);
    let grid = CellGrid::over(lo, hi, side);
    let (nx, ny) = (grid.nx, grid.ny);
    let mut cells = Cells {
        grid,
        complete: vec![false; nx * ny],
    };
    let mut mark = vec![false; nx * ny];
    for (k, p) in points.iter().enumerate() {
        if own(k as u32) {
            let (i, j) = cells.grid.cell(*p);
            mark[j * nx + i] = true;
        }
    }
    // Dilation by `reach`, rows then columns: a cell is within reach along
    // x of a marked cell if the nearest marked cell in its row is.
    let dilate_line = |get: &dyn Fn(usize) -> bool, set: &mut dyn FnMut(usize), n: usize| {
        let mut last: Option<usize> = None;
        let mut near = vec![false; n];
        for k in 0..n {
            if get(k) {
                last = Some(k);
            }
            if last.is_some_and(|l| k - l <= reach) {
                near[k] = true;
            }
        }
        let mut next: Option<usize> = None;
        for k in (0..n).rev() {
            if get(k) {
                next = Some(k);
            }
            if near[k] || next.is_some_and(|l| l - k <= reach) {
                set(k);
            }
        }
    };
    let mut rows = vec![false; nx * ny];
    for j in 0..ny {
        dilate_line(&|i| mark[j * nx + i], &mut |i| rows[j * nx + i] = true, nx);
    }
    for i in 0..nx {
        let complete = &mut cells.complete;
        dilate_line(&|j| rows[j * nx + i], &mut |j| complete[j * nx + i] = true, ny);
    }
    cells
}

/// The triangles T of the whole set's constrained Delaunay triangulation
/// (of `points` with constraints `edges` between boundary particles, the
/// first `nb`; in-plate by `inside` of the centroid) that have a vertex
/// which is an own particle or a neighbour of one, as canonical triples in
/// canonical order; `None` if a check failed (widen `reach` or use the
/// whole set).
pub fn local_triangles(
    points: &[[f64; 2]],
    nb: usize,
    edges: &[[usize; 2]],
    inside: &dyn Fn([f64; 2]) -> bool,
    h: f64,
    own: &dyn Fn(u32) -> bool,
    reach: usize,
) -> Option<Vec<[u32; 3]>> {
    if edges.iter().any(|e| e[0] >= nb || e[1] >= nb) {
        return None;
    }
    let cells = complete_cells(points, own, 2.0 * h, reach);
    let gid: Vec<u32> = (0..nb as u32)
        .chain((nb as u32..points.len() as u32).filter(|&k| {
            let (i, j) = cells.grid.cell(points[k as usize]);
            cells.complete[j * cells.grid.nx + i]
        }))
        .collect();
    let verts: Vec<Point2<f64>> = gid
        .iter()
        .map(|&k| Point2::new(points[k as usize][0], points[k as usize][1]))
        .collect();
    let cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::bulk_load_cdt(verts, edges.to_vec()).ok()?;
    if cdt.num_vertices() != gid.len() {
        return None;
    }
    // V: own particles and the vertices of in-plate faces around them.
    let in_plate = |v: [u32; 3]| {
        let c = v.map(|k| points[k as usize]);
        inside([
            (c[0][0] + c[1][0] + c[2][0]) / 3.0,
            (c[0][1] + c[1][1] + c[2][1]) / 3.0,
        ])
    };
    let mut in_v = vec![false; gid.len()];
    for f in cdt.inner_faces() {
        let u = f.vertices().map(|x| x.fix().index());
        if u.iter().any(|&x| own(gid[x])) && in_plate(u.map(|x| gid[x])) {
            for x in u {
                in_v[x] = true;
            }
        }
    }
    let coord = |p: Point2<f64>| robust::Coord { x: p.x, y: p.y };
    let mut kept = Vec::new();
    for f in cdt.inner_faces() {
        let u = f.vertices().map(|x| x.fix().index());
        if !u.iter().any(|&x| in_v[x]) {
            continue;
        }
        let v = u.map(|x| gid[x]);
        if !in_plate(v) {
            continue;
        }
        let c = v.map(|k| points[k as usize]);
        let (cx, cy, r) = circumcircle(c[0], c[1], c[2])?;
        let tol = 1e-9 * h + 1e-12 * (cx.abs() + cy.abs() + r);
        if !cells.box_complete(cx - r - tol, cy - r - tol, cx + r + tol, cy + r + tol) {
            return None;
        }
        let pos = f.positions();
        for e in f.adjacent_edges() {
            if e.is_constraint_edge() {
                continue;
            }
            let q = e.rev().opposite_vertex()?;
            if robust::incircle(coord(pos[0]), coord(pos[1]), coord(pos[2]), coord(q.position())) == 0.0 {
                return None;
            }
        }
        kept.push(canonical(v));
    }
    kept.sort_unstable();
    Some(kept)
}

/// The bonds of the canonical, sorted triangles `tris` (T of
/// [`local_triangles`]) whose ends or opposite vertices include an own
/// particle, as [`super::Lattice::from_triangles`] numbers them (sorted by
/// `(i, j)`, `opposite[0]` in the earlier triangle), their triangles
/// indexing `tris`; with their stencils.
pub fn row_bonds(
    points: &[[f64; 2]],
    tris: &[[u32; 3]],
    own: &dyn Fn(u32) -> bool,
) -> Result<(Vec<Bond>, Vec<Stencil>), LatticeError> {
    let mut edges: Vec<(u32, u32, u32, u32)> = Vec::with_capacity(3 * tris.len());
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b, o) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
            edges.push((a.min(b), a.max(b), 2 * t as u32 + u32::from(a < b), o));
        }
    }
    edges.sort_unstable();
    let mut bonds = Vec::new();
    let mut k = 0;
    while k < edges.len() {
        let (i, j, t0, o0) = edges[k];
        let run = edges[k..].iter().take_while(|e| e.0 == i && e.1 == j).count();
        if run > 2 {
            let ts: Vec<u32> = edges[k..k + run].iter().map(|e| e.2 >> 1).collect();
            return Err(LatticeError::NonManifold(i, j, run, ts));
        }
        let bond = if run == 2 {
            let (_, _, t1, o1) = edges[k + 1];
            Bond {
                i,
                j,
                opposite: [o0, o1],
                triangles: [t0 >> 1, t1 >> 1],
            }
        } else {
            Bond {
                i,
                j,
                opposite: [o0, NONE],
                triangles: [t0 >> 1, NONE],
            }
        };
        let touches = own(i) || own(j) || bond.opposite.iter().any(|&o| o != NONE && own(o));
        if touches {
            bonds.push(bond);
        }
        k += run;
    }
    let stencils = bonds.iter().map(|b| super::stencil_of(points, b)).collect();
    Ok((bonds, stencils))
}

/// The particle graph's rows of a part's own particles (those whose
/// number in the numbering by part, `new_of`, lies in `own`), in the order
/// of their numbers: `xadj` and `adjncy` of a CSR block, the neighbours by
/// their numbers, ascending. A part holds every bond of its own particles
/// (the edges of their triangles), so the rows are those of the whole
/// lattice's graph. Returns the own particles (indices into `new_of`) in
/// that order as well.
pub fn own_rows(bonds: &[Bond], new_of: &[u32], own: std::ops::Range<u32>) -> (Vec<i32>, Vec<i32>, Vec<u32>) {
    let rows = own.len();
    let row = |p: u32| {
        let q = new_of[p as usize];
        own.contains(&q).then(|| (q - own.start) as usize)
    };
    let mut xadj = vec![0i32; rows + 1];
    for b in bonds {
        for p in [b.i, b.j] {
            if let Some(r) = row(p) {
                xadj[r + 1] += 1;
            }
        }
    }
    for r in 0..rows {
        xadj[r + 1] += xadj[r];
    }
    let mut fill: Vec<i32> = xadj[..rows].to_vec();
    let mut adjncy = vec![0i32; xadj[rows] as usize];
    for b in bonds {
        for (p, q) in [(b.i, b.j), (b.j, b.i)] {
            if let Some(r) = row(p) {
                adjncy[fill[r] as usize] = new_of[q as usize] as i32;
                fill[r] += 1;
            }
        }
    }
    for r in 0..rows {
        adjncy[xadj[r] as usize..xadj[r + 1] as usize].sort_unstable();
    }
    let mut order = vec![NONE; rows];
    for p in 0..new_of.len() as u32 {
        if let Some(r) = row(p) {
            order[r] = p;
        }
    }
    (xadj, adjncy, order)
}

#[cfg(test)]
mod tests {
    use super::own_rows;
    use crate::assembly::local_rows;
    use crate::lattice::generate::{self, Structure, PERTURBATION};
    use crate::lattice::test_support::{notched, plate_with_hole, Threads};
    use crate::lattice::{Lattice, NONE};
    use crate::partition::{hilbert_parts, DofMap};
    use crate::physics::Model;
    use crate::physics::Springs;

    /// Springs that differ from bond to bond, by the lattice's ids of the
    /// bond's ends (the same in any list that holds the bond, in any
    /// numbering of its particles).
    fn springs_of(l: &Lattice) -> Vec<Springs> {
        l.bonds
            .iter()
            .map(|b| {
                let (i, j) = (l.global_id(b.i), l.global_id(b.j));
                Springs {
                    k_n: 1.0 + f64::from((7 * i + 3 * j) % 11),
                    k_s: 0.1 * f64::from((i + 5 * j) % 7),
                }
            })
            .collect()
    }

    /// Each member of a team of 2-4, owning its Hilbert part, builds its
    /// part of the lattice; against the whole lattice built alone:
    /// - its triangles are exactly the whole set's triangles with a vertex
    ///   that is its own or a neighbour of one, in canonical order, and the
    ///   members' own triangles (smallest id own) together are the whole
    ///   list;
    /// - its bonds are exactly the whole set's bonds that touch an own
    ///   particle (ends or opposite vertices), with the same ends, opposite
    ///   vertices (so the same order), stencils and triangles;
    /// - its rows of the stiffness matrix (springs varying per bond, a bulk
    ///   term per triangle) equal, bit for bit, the rows computed from the
    ///   whole lattice under the same dof map;
    /// - the area and the fingerprint (its owned items' XORed over the
    ///   members) equal the whole lattice's, and the work was split.
    ///
    /// For structures a-d on a beam, a plate with a hole and the notched
    /// plate.
    #[test]
    fn local_parts_equal_the_whole_lattice() {
        let cases = [
            (crate::lattice::tests::beam(), 4.0),
            (plate_with_hole(), 1.0),
            (notched(), 0.02),
        ];
        for (d, h) in &cases {
            for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
                let whole = Lattice::generate(d, *h, s, 3).unwrap();
                let sp_whole = springs_of(&whole);
                let bulk_whole = crate::calibrate::bulk_terms(&whole, 0.7, 1.0);
                for size in [2, 3, 4] {
                    let parts = hilbert_parts(&whole.points, size).unwrap();
                    let map = DofMap::from_parts(&parts, size);
                    let handles: Vec<_> = Threads::team(size)
                        .into_iter()
                        .map(|t| {
                            let (d, h, map) = (d.clone(), *h, map.clone());
                            std::thread::spawn(move || {
                                use crate::lattice::generate::Team;
                                let r = t.rank();
                                let own = map.owned(r);
                                let g = generate::generate_with(&d, h, s, 3, PERTURBATION);
                                let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
                                let nb = g.n_boundary;
                                let (l, split) = Lattice::from_particles_local(&d, g, h, &mine, &t).unwrap();
                                let fp = l.fingerprint_owned(&mine);
                                (l, split, fp, nb)
                            })
                        })
                        .collect();
                    let mut owned_tris = Vec::new();
                    let mut fp = 0u64;
                    for (r, hd) in handles.into_iter().enumerate() {
                        let (l, split, f, nb) = hd.join().unwrap();
                        let at = format!("{s:?}, h {h}, member {r} of {size}");
                        let own = map.owned(r);
                        let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
                        assert!(split, "{at}: not split");
                        fp ^= f;
                        // Triangles.
                        let mut in_v = vec![false; whole.points.len()];
                        for t in whole.triangles.iter().filter(|t| t.iter().any(|&p| mine(p))) {
                            for &p in t {
                                in_v[p as usize] = true;
                            }
                        }
                        let expect: Vec<[u32; 3]> = whole
                            .triangles
                            .iter()
                            .filter(|t| t.iter().any(|&p| in_v[p as usize]))
                            .copied()
                            .collect();
                        assert_eq!(l.triangles, expect, "{at}");
                        owned_tris.extend(l.triangles.iter().filter(|t| mine(t[0])).copied());
                        // Bonds.
                        let touches = |b: &crate::lattice::Bond| {
                            mine(b.i) || mine(b.j) || b.opposite.iter().any(|&o| o != NONE && mine(o))
                        };
                        let keep: Vec<usize> = (0..whole.bonds.len())
                            .filter(|&b| touches(&whole.bonds[b]))
                            .collect();
                        assert_eq!(l.bonds.len(), keep.len(), "{at}");
                        for (k, &b) in keep.iter().enumerate() {
                            let (w, m) = (whole.bonds[b], l.bonds[k]);
                            assert_eq!((w.i, w.j, w.opposite), (m.i, m.j, m.opposite), "{at}, bond {k}");
                            assert_eq!(whole.stencils[b], l.stencils[k], "{at}, bond {k}");
                            for side in 0..2 {
                                let (tw, tm) = (w.triangles[side], m.triangles[side]);
                                assert_eq!(tw == NONE, tm == NONE, "{at}, bond {k}");
                                if tw != NONE {
                                    assert_eq!(
                                        whole.triangles[tw as usize], l.triangles[tm as usize],
                                        "{at}, bond {k}"
                                    );
                                }
                            }
                        }
                        // Rows of the matrix, bit for bit.
                        let sp = springs_of(&l);
                        let bulk = crate::calibrate::bulk_terms(&l, 0.7, 1.0);
                        for model in [Model::Dlsm, Model::Clsm] {
                            let a = local_rows(&whole, &map, r, model, &sp_whole[..], None, &bulk_whole);
                            let b = local_rows(&l, &map, r, model, &sp[..], None, &bulk);
                            assert_eq!(a, b, "{at}, {model:?}");
                        }
                        assert!((l.area - whole.area).abs() <= 1e-12 * whole.area, "{at}: area");
                        assert_eq!(l.points, whole.points, "{at}");
                        // Its own numbering: every boundary particle with its
                        // id, the rest in id order; the same items by id, the
                        // same fingerprint and the same rows under the part's
                        // dof map, bit for bit.
                        let (tris, nbonds) = (l.triangles.clone(), l.bonds.clone());
                        let loc = l.localize(nb);
                        assert!(loc.gid.windows(2).all(|w| w[0] < w[1]), "{at}");
                        assert!((0..nb).all(|k| loc.gid[k] == k as u32), "{at}");
                        for (k, &g) in loc.gid.iter().enumerate() {
                            assert_eq!(loc.points[k], whole.points[g as usize], "{at}");
                        }
                        let back = |k: u32| if k == NONE { NONE } else { loc.gid[k as usize] };
                        let tback: Vec<[u32; 3]> = loc.triangles.iter().map(|t| t.map(back)).collect();
                        assert_eq!(tback, tris, "{at}");
                        for (b, m) in loc.bonds.iter().zip(&nbonds) {
                            assert_eq!(
                                (back(b.i), back(b.j), b.opposite.map(back)),
                                (m.i, m.j, m.opposite),
                                "{at}"
                            );
                        }
                        let lmap = DofMap {
                            new_of_old: loc.gid.iter().map(|&g| map.new_of_old[g as usize]).collect(),
                            old_of_new: Vec::new(),
                            starts: map.starts.clone(),
                        };
                        let lown = lmap.owned(r);
                        let lmine = |p: u32| lown.contains(&lmap.new_of_old[p as usize]);
                        assert_eq!(loc.fingerprint_owned(&lmine), f, "{at}: fingerprint");
                        let sp = springs_of(&loc);
                        let bulk = crate::calibrate::bulk_terms(&loc, 0.7, 1.0);
                        let a = local_rows(&whole, &map, r, Model::Dlsm, &sp_whole[..], None, &bulk_whole);
                        let b = local_rows(&loc, &lmap, r, Model::Dlsm, &sp[..], None, &bulk);
                        assert_eq!(a, b, "{at}: rows of the part in its own numbering");
                    }
                    assert_eq!(owned_tris.len(), whole.triangles.len(), "{s:?}, {size}");
                    owned_tris.sort_unstable();
                    assert_eq!(owned_tris, whole.triangles, "{s:?}, {size}");
                    assert_eq!(fp, whole.fingerprint(), "{s:?}, {size}");
                }
            }
        }
    }

    /// A band too narrow for the circles makes every member fall back to
    /// the whole set, with the same part (fails without the circle check).
    #[test]
    fn narrow_band_falls_back_to_the_whole_set() {
        let d = plate_with_hole();
        let whole = Lattice::generate(&d, 1.0, Structure::C, 1).unwrap();
        let parts = hilbert_parts(&whole.points, 2).unwrap();
        let map = DofMap::from_parts(&parts, 2);
        let g = generate::generate_with(&d, 1.0, Structure::C, 1, PERTURBATION);
        let edges: Vec<[usize; 2]> = g
            .segments
            .iter()
            .map(|&(a, b, _)| [a as usize, b as usize])
            .collect();
        let own = map.owned(0);
        let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
        assert!(
            super::local_triangles(&g.points, g.n_boundary, &edges, &|c| d.contains(c), 1.0, &mine, 0)
                .is_none()
        );
        assert!(
            super::local_triangles(&g.points, g.n_boundary, &edges, &|c| d.contains(c), 1.0, &mine, 5)
                .is_some()
        );
    }

    /// Exactly cocircular particles (a square grid) are a tie a part need
    /// not break as the whole set does: every member sees it, builds its
    /// part from the whole set's triangulation instead (the flag is false),
    /// and the part still equals the whole lattice's (fails without the
    /// incircle test or without the fallback).
    #[test]
    fn cocircular_ties_fall_back_to_the_whole_set() {
        let (points, nb, d) = crate::lattice::test_support::square_grid(12);
        let nb = nb as u32;
        let segments: Vec<(u32, u32, usize)> = (0..nb).map(|k| (k, (k + 1) % nb, 0)).collect();
        let g = generate::Particles {
            points: points.clone(),
            n_boundary: nb as usize,
            segments: segments.clone(),
            part_names: vec!["edge".into()],
        };
        let whole = Lattice::from_particles(&d, g.clone()).unwrap();
        let parts = hilbert_parts(&whole.points, 2).unwrap();
        let map = DofMap::from_parts(&parts, 2);
        let handles: Vec<_> = Threads::team(2)
            .into_iter()
            .map(|t| {
                let (d, g, map) = (d.clone(), g.clone(), map.clone());
                std::thread::spawn(move || {
                    use crate::lattice::generate::Team;
                    let own = map.owned(t.rank());
                    let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
                    Lattice::from_particles_local(&d, g, 1.0, &mine, &t).unwrap()
                })
            })
            .collect();
        for (r, hd) in handles.into_iter().enumerate() {
            let (l, split) = hd.join().unwrap();
            assert!(!split, "member {r}: a tie was not seen");
            let own = map.owned(r);
            let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
            let keep: Vec<_> = whole
                .bonds
                .iter()
                .filter(|b| mine(b.i) || mine(b.j) || b.opposite.iter().any(|&o| o != NONE && mine(o)))
                .map(|b| (b.i, b.j, b.opposite))
                .collect();
            let got: Vec<_> = l.bonds.iter().map(|b| (b.i, b.j, b.opposite)).collect();
            assert_eq!(got, keep, "member {r}");
        }
    }

    /// The part of member `r` of the whole lattice `whole`'s particles
    /// `g` in Hilbert parts, built alone from the whole set and numbered
    /// as `localize` numbers it.
    fn whole_part(
        d: &crate::lattice::geometry::Domain,
        g: &generate::Particles,
        map: &DofMap,
        size: usize,
    ) -> Vec<Lattice> {
        let handles: Vec<_> = Threads::team(size)
            .into_iter()
            .map(|t| {
                let (d, g, map) = (d.clone(), g.clone(), map.clone());
                std::thread::spawn(move || {
                    use crate::lattice::generate::Team;
                    let own = map.owned(t.rank());
                    let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
                    let nb = g.n_boundary;
                    Lattice::from_particles_local(&d, g, h_of(&d), &mine, &t)
                        .unwrap()
                        .0
                        .localize(nb)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    }

    /// The spacing the tests below use on each plate.
    fn h_of(d: &crate::lattice::geometry::Domain) -> f64 {
        if d.outer.width() > 10.0 {
            2.0
        } else {
            0.02
        }
    }

    /// Two parts built from different inputs are the same part: the same
    /// particles (ids and coordinates bit for bit), triangles, bonds and
    /// stencils in the same local numbering.
    fn assert_same_part(a: &Lattice, b: &Lattice, what: &str) {
        assert_eq!(a.gid, b.gid, "{what}: particles");
        assert!(
            a.points
                .iter()
                .zip(&b.points)
                .all(|(p, q)| p[0].to_bits() == q[0].to_bits() && p[1].to_bits() == q[1].to_bits()),
            "{what}: coordinates"
        );
        assert_eq!(a.triangles, b.triangles, "{what}: triangles");
        let bonds = |l: &Lattice| {
            l.bonds
                .iter()
                .map(|b| (b.i, b.j, b.opposite, b.triangles))
                .collect::<Vec<_>>()
        };
        assert_eq!(bonds(a), bonds(b), "{what}: bonds");
        assert_eq!(a.stencils, b.stencils, "{what}: stencils");
        // The area is summed over the team, in the order the threads come.
        assert!(
            (a.area - b.area).abs() <= 1e-13 * b.area,
            "{what}: area {} against {}",
            a.area,
            b.area
        );
    }

    /// A member's part built from its share of a distributed generation
    /// (its own particles, the band received from their owners) is the part
    /// built from the whole set, with each particle's number in the
    /// numbering by part; for teams of 2 and 3 on structures a-d and two
    /// plates, without the whole-set fallback.
    #[test]
    fn parts_from_shares_are_the_whole_sets_parts() {
        for d in [plate_with_hole(), notched()] {
            let h = h_of(&d);
            for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
                let g = generate::generate_with(&d, h, s, 3, PERTURBATION);
                for size in [2, 3] {
                    let map = DofMap::from_parts(&hilbert_parts(&g.points, size).unwrap(), size);
                    let want = whole_part(&d, &g, &map, size);
                    let handles: Vec<_> = Threads::team(size)
                        .into_iter()
                        .map(|t| {
                            let d = d.clone();
                            std::thread::spawn(move || {
                                let share = generate::generate_share(&d, h, s, 3, PERTURBATION, &t).unwrap();
                                Lattice::from_share(&d, share, h, &t).unwrap()
                            })
                        })
                        .collect();
                    for (r, hd) in handles.into_iter().enumerate() {
                        let (l, split, new_of) = hd.join().unwrap();
                        let what = format!("{s:?}, member {r} of {size}");
                        assert!(split, "{what}: fell back to the whole set");
                        assert_same_part(&l, &want[r], &what);
                        let expect: Vec<u32> = l.gid.iter().map(|&k| map.new_of_old[k as usize]).collect();
                        assert_eq!(new_of, expect, "{what}: numbers");
                    }
                }
            }
        }
    }

    /// A repartition of the distributed layout: each member's rows of the
    /// particle graph from its Hilbert part (`own_rows`) are the whole
    /// lattice's rows (`partition::adjacency`, an independent count over
    /// the whole set's bonds) in the numbering by part; its particles sent
    /// to other parts (bands across y here, which cut the Hilbert parts)
    /// and the part built again from the regrouped share is the part the
    /// whole set gives for those parts, with their numbers; teams of 2 and
    /// 3, structures a and b, two plates.
    #[test]
    fn regrouped_shares_build_the_whole_sets_parts() {
        for d in [plate_with_hole(), notched()] {
            let h = h_of(&d);
            for s in [Structure::A, Structure::B] {
                let g = generate::generate_with(&d, h, s, 3, PERTURBATION);
                let (ylo, yhi) = g
                    .points
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
                for size in [2, 3] {
                    let band = move |p: [f64; 2]| {
                        (((p[1] - ylo) / (yhi - ylo) * size as f64) as u32).min(size as u32 - 1)
                    };
                    let parts: Vec<i32> = g.points.iter().map(|&p| band(p) as i32).collect();
                    let map = DofMap::from_parts(&parts, size);
                    let want = whole_part(&d, &g, &map, size);
                    let hilbert = DofMap::from_parts(&hilbert_parts(&g.points, size).unwrap(), size);
                    let n = g.points.len();
                    let whole = Lattice::from_particles(&d, g.clone()).unwrap();
                    let (xadj, adjncy) = crate::partition::adjacency(n, &whole.bonds, 0..n);
                    let handles: Vec<_> = Threads::team(size)
                        .into_iter()
                        .map(|t| {
                            let d = d.clone();
                            std::thread::spawn(move || {
                                use crate::lattice::generate::Team;
                                let share = generate::generate_share(&d, h, s, 3, PERTURBATION, &t).unwrap();
                                let (boundary, n, smoothing) =
                                    (share.boundary.clone(), share.n, share.local_smoothing);
                                let starts = share.starts.clone();
                                let (l, _, new_of) = Lattice::from_share(&d, share, h, &t).unwrap();
                                let own = starts[t.rank()]..starts[t.rank() + 1];
                                let rows = own_rows(&l.bonds, &new_of, own);
                                let mine: Vec<(u32, [f64; 2], u32)> = rows
                                    .2
                                    .iter()
                                    .map(|&k| {
                                        (
                                            l.gid[k as usize],
                                            l.points[k as usize],
                                            band(l.points[k as usize]),
                                        )
                                    })
                                    .collect();
                                let share =
                                    generate::Share::regroup(boundary, n, &mine, smoothing, &t).unwrap();
                                let rows = (
                                    rows.0,
                                    rows.1,
                                    rows.2.iter().map(|&k| l.gid[k as usize]).collect::<Vec<u32>>(),
                                );
                                (rows, Lattice::from_share(&d, share, h, &t).unwrap())
                            })
                        })
                        .collect();
                    for (r, hd) in handles.into_iter().enumerate() {
                        let ((x, a, ids), (l, split, new_of)) = hd.join().unwrap();
                        let what = format!("{s:?}, member {r} of {size}");
                        // The rows: own particles in Hilbert numbering order,
                        // each one's neighbours by their Hilbert numbers.
                        for (row, &id) in ids.iter().enumerate() {
                            assert_eq!(
                                hilbert.new_of_old[id as usize],
                                hilbert.starts[r] + row as u32,
                                "{what}: row order"
                            );
                            let mut expect: Vec<i32> = adjncy
                                [xadj[id as usize] as usize..xadj[id as usize + 1] as usize]
                                .iter()
                                .map(|&q| hilbert.new_of_old[q as usize] as i32)
                                .collect();
                            expect.sort_unstable();
                            assert_eq!(
                                &a[x[row] as usize..x[row + 1] as usize],
                                &expect[..],
                                "{what}: row of {id}"
                            );
                        }
                        assert!(split, "{what}: fell back to the whole set");
                        assert_same_part(&l, &want[r], &what);
                        let expect: Vec<u32> = l.gid.iter().map(|&k| map.new_of_old[k as usize]).collect();
                        assert_eq!(new_of, expect, "{what}: numbers");
                    }
                }
            }
        }
    }

    /// Where the band cannot prove its triangles (exact cocircular ties of a
    /// square grid), every member gathers the whole set and still builds
    /// the whole set's part (the flag false).
    #[test]
    fn parts_from_shares_fall_back_to_the_whole_set() {
        let (points, nb, d) = crate::lattice::test_support::square_grid(12);
        let segments: Vec<(u32, u32, usize)> = (0..nb as u32).map(|k| (k, (k + 1) % nb as u32, 0)).collect();
        let g = generate::Particles {
            points,
            n_boundary: nb,
            segments,
            part_names: vec!["edge".into()],
        };
        let size = 2;
        let map = DofMap::from_parts(&hilbert_parts(&g.points, size).unwrap(), size);
        let handles: Vec<_> = Threads::team(size)
            .into_iter()
            .map(|t| {
                let (d, g, map) = (d.clone(), g.clone(), map.clone());
                std::thread::spawn(move || {
                    use crate::lattice::generate::Team;
                    let r = t.rank();
                    let mut ids: Vec<u32> = map.owned(r).map(|k| map.old_of_new[k as usize]).collect();
                    ids.sort_unstable();
                    let share = generate::Share {
                        boundary: generate::Particles {
                            points: g.points[..nb].to_vec(),
                            n_boundary: nb,
                            segments: g.segments.clone(),
                            part_names: g.part_names.clone(),
                        },
                        n: g.points.len(),
                        points: ids.iter().map(|&k| g.points[k as usize]).collect(),
                        ids,
                        starts: map.starts.clone(),
                        boundary_new: map.new_of_old[..nb].to_vec(),
                        local_smoothing: false,
                    };
                    let nbw = g.n_boundary;
                    let own = map.owned(r);
                    let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
                    let whole = Lattice::from_particles_local(&d, g, 1.0, &mine, &t)
                        .unwrap()
                        .0
                        .localize(nbw);
                    (Lattice::from_share(&d, share, 1.0, &t).unwrap(), whole)
                })
            })
            .collect();
        for (r, hd) in handles.into_iter().enumerate() {
            let ((l, split, new_of), want) = hd.join().unwrap();
            assert!(!split, "member {r}: the ties were not seen");
            assert_same_part(&l, &want, &format!("member {r}"));
            let expect: Vec<u32> = l.gid.iter().map(|&k| map.new_of_old[k as usize]).collect();
            assert_eq!(new_of, expect, "member {r}: numbers");
        }
    }
}
