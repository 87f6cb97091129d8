//! The triangulation shared by a team: each member triangulates the
//! particles of its own slab of the plate plus a band around it, keeps the
//! triangles it can prove are those of the whole set, and the members
//! gather them. The result equals [`triangulate`] on the whole set, bit for
//! bit, for any team size (docs/DISTRIBUTED_PLAN.md, stage 1).
//!
//! Why it is the same set of triangles. Let S be all particles, E the
//! boundary segments (constraints) and L the member's local set: every
//! boundary particle and every interior particle whose x lies in the band
//! `[lo - H, hi + H)` around its slab `[lo, hi)`. Take a triangle t of
//! CDT(L, E) whose open circumdisk D lies inside the band. Then D holds
//! the same particles of S as of L, and visibility inside the plate
//! depends only on E, which is the same in both; so no particle of S
//! visible from t lies in D, and t (crossing no constraint) is
//! constrained-Delaunay in S. In general position CDT(S, E) is exactly the
//! set of constrained-Delaunay triangles, so t is one of its triangles.
//! The member checks this for every in-plate triangle of its local CDT
//! that touches one of its own particles; those triangles then tile the
//! plate around each own particle, so each own particle's triangles are
//! its triangles in the whole set, and every triangle of the whole set is
//! kept by the member that owns its smallest id. Triangles in holes and
//! notches need no check: every edge of a cut-out is a constraint, so no
//! triangle lies partly inside one.
//!
//! Only the particles across t's free edges need testing for lying on
//! its circle: walking from t towards a visible particle on the circle,
//! the first triangle entered has its far vertex on or inside the circle,
//! and inside is excluded, so a particle across one of t's edges is on it.
//!
//! General position fails where four or more particles lie on one empty
//! circle (a regular grid's squares): the diagonal is then a free choice,
//! which spade makes by its insertion order and need not make the same
//! way on a subset. Each kept triangle's free edges are tested with the
//! exact `incircle` predicate against the particle across them, and a
//! zero (an exact tie) anywhere, like a failed circle check, sends every
//! member back to the whole-set triangulation. Correctness therefore never
//! depends on the band's width, only the speed does.

use super::generate::Team;
use super::{triangulate, LatticeError};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// Width of the band around a member's slab, in units of h: every circle
/// of a triangle with an own particle must fit inside it (the largest
/// circumradius of the generated lattices is about 1.2 h).
pub const TRIANGULATION_HALO: f64 = 4.0;

/// As [`triangulate`] (constrained Delaunay of `points` with constraint
/// `edges`, the triangles whose centroid satisfies `inside`, canonical
/// order), shared by `team`: the first `nb` points are the boundary
/// particles, to which every constraint belongs; `h` is the length scale
/// of `halo`. Returns the triangles, the same on every member, and whether
/// the work was split (false for a team of one, or where a check failed on
/// some member and the whole set was triangulated by each).
pub fn triangulate_in_team(
    points: &[[f64; 2]],
    nb: usize,
    edges: Vec<[usize; 2]>,
    inside: impl Fn([f64; 2]) -> bool,
    h: f64,
    team: &dyn Team,
    halo: f64,
) -> Result<(Vec<[u32; 3]>, bool), LatticeError> {
    // A planar triangulation has fewer than 2n triangles: the gather's
    // count (3 ids each) must fit MPI's 32-bit counts.
    let fits = 6 * points.len() <= i32::MAX as usize;
    if team.size() == 1 || !fits || points.len() <= nb || edges.iter().any(|e| e[0] >= nb || e[1] >= nb) {
        return Ok((triangulate(points, edges, inside)?, false));
    }
    let mine = local_triangles(points, nb, &edges, &inside, h, team, halo);
    if team.all(mine.is_some()) {
        let flat: Vec<u32> = mine
            .expect("checked on every member")
            .into_iter()
            .flatten()
            .collect();
        let mut all: Vec<[u32; 3]> = team
            .gather_u32(&flat)
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        super::canonicalize(points.len(), &mut all);
        return Ok((all, true));
    }
    Ok((triangulate(points, edges, inside)?, false))
}

/// This member's slab `[lo, hi)`: the interior particles split into equal
/// counts by x (the same bounds on every member; the first slab starts at
/// -inf and the last ends at +inf, so every particle has one).
fn slab(points: &[[f64; 2]], nb: usize, team: &dyn Team) -> (f64, f64) {
    let mut xs: Vec<f64> = points[nb..].iter().map(|p| p[0]).collect();
    let (r, p) = (team.rank(), team.size());
    let mut cut = |k: usize| -> f64 {
        let at = (k * xs.len() / p).min(xs.len() - 1);
        *xs.select_nth_unstable_by(at, f64::total_cmp).1
    };
    let lo = if r == 0 { f64::NEG_INFINITY } else { cut(r) };
    let hi = if r + 1 == p { f64::INFINITY } else { cut(r + 1) };
    (lo, hi)
}

/// The triangles of this member (those whose smallest id is its own, as
/// canonical triples of global ids), or `None` if one of the checks fails.
fn local_triangles(
    points: &[[f64; 2]],
    nb: usize,
    edges: &[[usize; 2]],
    inside: &impl Fn([f64; 2]) -> bool,
    h: f64,
    team: &dyn Team,
    halo: f64,
) -> Option<Vec<[u32; 3]>> {
    let (lo, hi) = slab(points, nb, team);
    let (blo, bhi) = (lo - halo * h, hi + halo * h);
    // Boundary particles keep their ids (so the constraints need no
    // renumbering), then the band's interior particles in id order.
    let gid: Vec<u32> = (0..nb as u32)
        .chain((nb as u32..points.len() as u32).filter(|&k| {
            let x = points[k as usize][0];
            x >= blo && x < bhi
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
    let own = |k: u32| {
        let x = points[k as usize][0];
        x >= lo && x < hi
    };
    // A circle must clear the band's edges by more than the rounding of
    // its centre and radius (which grows with the coordinates' size).
    let coord = |p: Point2<f64>| robust::Coord { x: p.x, y: p.y };
    let mut kept = Vec::new();
    for f in cdt.inner_faces() {
        let v = f.vertices().map(|u| gid[u.fix().index()]);
        if !v.iter().any(|&k| own(k)) {
            continue;
        }
        let c = v.map(|k| points[k as usize]);
        let centroid = [
            (c[0][0] + c[1][0] + c[2][0]) / 3.0,
            (c[0][1] + c[1][1] + c[2][1]) / 3.0,
        ];
        if !inside(centroid) {
            continue;
        }
        let (cx, r) = super::generate::circumcircle_x(c[0], c[1], c[2])?;
        let tol = 1e-9 * h + 1e-12 * (cx.abs() + r);
        if !(cx - r > blo + tol && cx + r < bhi - tol) {
            return None;
        }
        let pos = f.positions();
        for e in f.adjacent_edges() {
            if e.is_constraint_edge() {
                continue;
            }
            // A free edge on the local hull cannot be checked: give up.
            let q = e.rev().opposite_vertex()?;
            let d = robust::incircle(coord(pos[0]), coord(pos[1]), coord(pos[2]), coord(q.position()));
            if d == 0.0 {
                return None;
            }
        }
        let m = v.iter().min().copied().expect("three vertices");
        if own(m) {
            kept.push(super::canonical(v));
        }
    }
    Some(kept)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::generate::{self, Structure, PERTURBATION};
    use crate::lattice::geometry::Domain;
    use crate::lattice::test_support::{notched, plate_with_hole, Threads};

    /// Each member's triangles and split flag for a team of `size`.
    fn shared(
        points: &[[f64; 2]],
        nb: usize,
        edges: &[[usize; 2]],
        d: &Domain,
        h: f64,
        size: usize,
        halo: f64,
    ) -> Vec<(Vec<[u32; 3]>, bool)> {
        let handles: Vec<_> = Threads::team(size)
            .into_iter()
            .map(|t| {
                let (p, e, d) = (points.to_vec(), edges.to_vec(), d.clone());
                std::thread::spawn(move || {
                    triangulate_in_team(&p, nb, e, |c| d.contains(c), h, &t, halo).unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|t| t.join().unwrap()).collect()
    }

    fn edges_of(g: &generate::Particles) -> Vec<[usize; 2]> {
        g.segments
            .iter()
            .map(|&(a, b, _)| [a as usize, b as usize])
            .collect()
    }

    /// The union of the members' triangles is the whole-set triangulation,
    /// in the same order, for every structure, on plates with a hole and a
    /// thin notch, for teams of 2-4, and the work was split on every one
    /// (the regular lattice b has no exactly cocircular empty quads here).
    #[test]
    fn split_triangulation_equals_serial() {
        let cases = [
            (crate::lattice::tests::beam(), 4.0),
            (plate_with_hole(), 1.0),
            (notched(), 0.02),
        ];
        for (d, h) in &cases {
            for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
                for seed in [1, 2] {
                    let g = generate::generate_with(d, *h, s, seed, PERTURBATION);
                    let edges = edges_of(&g);
                    let serial = triangulate(&g.points, edges.clone(), |c| d.contains(c)).unwrap();
                    for size in [2, 3, 4] {
                        for (r, (tris, split)) in
                            shared(&g.points, g.n_boundary, &edges, d, *h, size, TRIANGULATION_HALO)
                                .iter()
                                .enumerate()
                        {
                            assert_eq!(tris, &serial, "{s:?}, h {h}, seed {seed}, member {r} of {size}");
                            assert!(
                                split,
                                "{s:?}, h {h}, seed {seed}, member {r} of {size}: not split"
                            );
                        }
                    }
                }
            }
        }
    }

    /// The whole lattice built by a team (shared triangulation, stencils
    /// computed in shares) equals the one built alone: particles,
    /// triangles, bonds and stencils, on every member.
    #[test]
    fn lattice_built_in_a_team_equals_the_lattice_built_alone() {
        use crate::lattice::Lattice;
        let d = notched();
        for s in [Structure::B, Structure::C] {
            let alone = Lattice::generate(&d, 0.02, s, 4).unwrap();
            let handles: Vec<_> = Threads::team(3)
                .into_iter()
                .map(|t| {
                    let d = d.clone();
                    std::thread::spawn(move || {
                        let g = generate::generate_in_team(&d, 0.02, s, 4, PERTURBATION, &t);
                        Lattice::from_particles_in_team(&d, g, 0.02, &t).unwrap()
                    })
                })
                .collect();
            for (r, h) in handles.into_iter().enumerate() {
                let (l, split) = h.join().unwrap();
                assert!(split, "{s:?}, member {r}");
                assert_eq!(l.points, alone.points, "{s:?}, member {r}");
                assert_eq!(l.triangles, alone.triangles, "{s:?}, member {r}");
                assert_eq!(l.bonds, alone.bonds, "{s:?}, member {r}");
                assert_eq!(l.stencils, alone.stencils, "{s:?}, member {r}");
                assert_eq!(l.fingerprint(), alone.fingerprint(), "{s:?}, member {r}");
            }
        }
    }

    /// A band too narrow for the circles makes every member fall back to
    /// the whole set, with the same result (fails if the circle check is
    /// skipped: the local triangles near the band's edge are wrong).
    #[test]
    fn narrow_halo_falls_back() {
        let d = plate_with_hole();
        let g = generate::generate_with(&d, 1.0, Structure::C, 1, PERTURBATION);
        let edges = edges_of(&g);
        let serial = triangulate(&g.points, edges.clone(), |c| d.contains(c)).unwrap();
        for (tris, split) in shared(&g.points, g.n_boundary, &edges, &d, 1.0, 2, 0.3) {
            assert!(!split);
            assert_eq!(tris, serial);
        }
    }

    /// Exactly cocircular particles (a square grid) are a tie that the
    /// members would not break alike: it is detected and the whole set is
    /// triangulated (fails without the incircle test).
    #[test]
    fn cocircular_ties_are_detected() {
        let (points, nb, d) = crate::lattice::test_support::square_grid(12);
        let edges: Vec<[usize; 2]> = (0..nb).map(|k| [k, (k + 1) % nb]).collect();
        let serial = triangulate(&points, edges.clone(), |c| d.contains(c)).unwrap();
        for (tris, split) in shared(&points, nb, &edges, &d, 1.0, 2, TRIANGULATION_HALO) {
            assert!(!split, "a tie was not seen");
            assert_eq!(tris, serial);
        }
    }
}
