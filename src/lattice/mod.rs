//! The lattice: particles, the triangles of their constrained Delaunay
//! triangulation, the bonds (triangle edges) classified type-I (one
//! triangle, CST stencil) or type-II (two triangles, 4-node MLS stencil),
//! and the named boundary parts that boundary conditions refer to.

pub mod generate;
pub mod geometry;
pub mod gmsh;
pub mod local;
pub mod rng;
pub mod split;
#[cfg(test)]
pub(crate) mod test_support;

use crate::physics::{cst_gradients, mls_gradients};
use geometry::Domain;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};
use std::collections::BTreeMap;

pub use generate::Structure;

/// Triangles whose smallest angle is below this (degrees) are counted as
/// slivers in summary.json.
pub const SLIVER_ANGLE_DEG: f64 = 5.0;

/// "No triangle" marker in [`Bond::opposite`].
pub const NONE: u32 = u32::MAX;

/// A bond between particles `i < j`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bond {
    /// First particle (the smaller id).
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// The vertex opposite the bond in each of its triangles; `opposite[1]`
    /// is [`NONE`] for a type-I bond.
    pub opposite: [u32; 2],
    /// The triangles the bond lies on (`triangles[1]` is [`NONE`] for type-I).
    pub triangles: [u32; 2],
}

impl Bond {
    /// Type-II: shared by two triangles.
    pub fn is_type2(&self) -> bool {
        self.opposite[1] != NONE
    }
}

/// How a bond's local strain is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StencilKind {
    /// Type-I: constant-strain triangle `(i, j, k)`.
    Triangle,
    /// Type-II: MLS over `(i, j, k1, k2)`.
    Mls,
    /// Type-II whose MLS denominator vanished (nearly collinear 4 nodes):
    /// falls back to the CST of its larger triangle.
    MlsFallback,
}

/// Counts and quality figures of a lattice, taken before
/// [`Lattice::retain_bonds`] drops what they are computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatticeStats {
    /// Bonds.
    pub n_bonds: usize,
    /// Type-I bonds (on one triangle).
    pub n_type1: usize,
    /// Type-II bonds (shared by two triangles).
    pub n_type2: usize,
    /// Type-II bonds whose MLS stencil fell back to a triangle.
    pub n_mls_fallback: usize,
    /// The smallest triangle angle, degrees.
    pub min_angle_deg: f64,
    /// Triangles whose smallest angle is below [`SLIVER_ANGLE_DEG`].
    pub n_sliver_triangles: usize,
    /// Triangles.
    pub n_triangles: usize,
    /// Mean distance from a particle to its nearest bonded neighbour.
    pub h_mean_nn: f64,
}

/// [`LatticeStats`]' counts and sums over one rank's items, to be added
/// over the ranks ([`Lattice::owned_stats`], `prepare::reduce_stats`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OwnedStats {
    /// Bonds.
    pub n_bonds: u64,
    /// Type-II bonds.
    pub n_type2: u64,
    /// Type-II bonds whose MLS stencil fell back to a triangle.
    pub n_mls_fallback: u64,
    /// Triangles.
    pub n_triangles: u64,
    /// Sliver triangles.
    pub n_sliver_triangles: u64,
    /// The smallest triangle angle, degrees.
    pub min_angle_deg: f64,
    /// Sum over the particles of the distance to the nearest bonded neighbour.
    pub nn_sum: f64,
    /// Particles.
    pub n_points: u64,
}

impl OwnedStats {
    /// As [`LatticeStats`].
    pub fn finish(self) -> LatticeStats {
        LatticeStats {
            n_bonds: self.n_bonds as usize,
            n_type1: (self.n_bonds - self.n_type2) as usize,
            n_type2: self.n_type2 as usize,
            n_mls_fallback: self.n_mls_fallback as usize,
            min_angle_deg: self.min_angle_deg,
            n_sliver_triangles: self.n_sliver_triangles as usize,
            n_triangles: self.n_triangles as usize,
            h_mean_nn: self.nn_sum / self.n_points.max(1) as f64,
        }
    }
}

/// The smallest angle of a triangle, degrees.
fn min_angle_deg(p: [[f64; 2]; 3]) -> f64 {
    let mut tmin = 180.0f64;
    for i in 0..3 {
        let (a, b, c) = (p[i], p[(i + 1) % 3], p[(i + 2) % 3]);
        let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
        let cos = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
        tmin = tmin.min(cos.clamp(-1.0, 1.0).acos().to_degrees());
    }
    tmin
}

/// The particles whose displacements a bond's strain depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stencil {
    /// Particle ids; the first two are the bond's ends, the last is
    /// [`NONE`] for a three-node stencil.
    pub nodes: [u32; 4],
    /// How the strain is computed (and so how many nodes it uses).
    pub kind: StencilKind,
}

// 16 bytes of ids and a one-byte kind (see `Stencil::node_count`).
const _: () = assert!(std::mem::size_of::<Stencil>() == 20);

impl Stencil {
    /// How many of `nodes` are used: 4 for an MLS stencil, 3 for a
    /// triangle. Derived from the kind rather than stored, which keeps a
    /// stencil at 20 bytes instead of 32 (about 3 per particle: 36 bytes
    /// per particle less on every rank).
    pub fn node_count(&self) -> usize {
        match self.kind {
            StencilKind::Mls => 4,
            StencilKind::Triangle | StencilKind::MlsFallback => 3,
        }
    }

    /// The used node ids.
    pub fn ids(&self) -> &[u32] {
        &self.nodes[..self.node_count()]
    }
}

/// A named piece of boundary: its particles, and its segments (pairs of
/// consecutive particles) for tractions.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BoundaryPart {
    /// Particle ids (sorted, unique).
    pub nodes: Vec<u32>,
    /// Boundary segments lying on the part.
    pub segments: Vec<[u32; 2]>,
}

/// Problems found while building a lattice, naming the particles involved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LatticeError {
    /// Two particles at the same position.
    #[error("particles {0} and {1} coincide at ({2}, {3})")]
    Duplicate(u32, u32, f64, f64),
    /// Two particles joined by a bond far shorter than the others.
    #[error("particles {0} and {1} near ({3}, {4}) are only {2:e} apart (near-coincident)")]
    NearCoincident(u32, u32, f64, f64, f64),
    /// A triangle of (numerically) zero area.
    #[error("triangle {0} (particles {1}, {2}, {3}) has zero area")]
    Degenerate(u32, u32, u32, u32),
    /// Particles that belong to no triangle.
    #[error("particles without any bond: {0:?}")]
    Isolated(Vec<u32>),
    /// Fewer than three particles or no triangle.
    #[error("the lattice is empty: {0}")]
    Empty(String),
    /// A triangulation failure.
    #[error("triangulation failed: {0}")]
    Triangulation(String),
    /// Two triangles with the same three particles.
    #[error("triangles {0} and {1} are the same triangle (particles {2}, {3}, {4}) given twice")]
    DuplicateTriangle(u32, u32, u32, u32, u32),
    /// An edge of more than two triangles.
    #[error("the edge between particles {0} and {1} belongs to {2} triangles ({3:?}); an edge may belong to at most two (non-manifold mesh)")]
    NonManifold(u32, u32, usize, Vec<u32>),
    /// Two triangles on the same side of their shared edge.
    #[error("triangles {0} and {1} lie on the same side of their shared edge (particles {2}, {3}): the mesh is folded there (overlapping triangles)")]
    Folded(u32, u32, u32, u32),
    /// A particle whose triangles form several fans touching only at it.
    #[error("particle {0} joins {1} pieces of the mesh that share no edge there (a hinge: the pieces could turn about it)")]
    Hinge(u32, usize),
    /// A particle whose triangles wind around it more than once, or whose
    /// triangles overlap.
    #[error("the triangles around particle {0} overlap: they wind around it more than once, or several fans of them meet only there (the mesh is folded or pinched at that particle; {1} turns counted)")]
    FoldedNode(u32, usize),
    /// The lattice is not sound on another member of the team (that
    /// member reports why).
    #[error("the lattice is not sound on another rank")]
    Elsewhere,
    /// Pieces that share no edge.
    #[error(
        "the mesh falls into {0} pieces that share no edge (triangles {1} and {2} are in different pieces)"
    )]
    Pieces(usize, u32, u32),
}

/// A 2D lattice of particles and bonds.
#[derive(Debug, Clone)]
pub struct Lattice {
    /// Particle coordinates.
    pub points: Vec<[f64; 2]>,
    /// Counter-clockwise triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Bonds sorted by `(i, j)`.
    pub bonds: Vec<Bond>,
    /// Strain stencil of each bond (same order as `bonds`).
    pub stencils: Vec<Stencil>,
    /// Named boundary parts.
    pub parts: BTreeMap<String, BoundaryPart>,
    /// Material area (sum of triangle areas).
    pub area: f64,
    /// The lattice's own id of each particle where this is a rank's part
    /// of it with its own numbering ([`Lattice::localize`]); empty where the
    /// particles are the whole lattice's (the id is the index).
    pub gid: Vec<u32>,
}

impl Lattice {
    /// Generates particles of `structure` in `domain` and triangulates them
    /// (constrained Delaunay, boundary edges as constraints, triangles in
    /// holes and notches removed).
    pub fn generate(
        domain: &Domain,
        h: f64,
        structure: Structure,
        seed: u64,
    ) -> Result<Lattice, LatticeError> {
        Self::generate_with(domain, h, structure, seed, generate::PERTURBATION)
    }

    /// As [`Lattice::generate`], with the perturbation radius of structures
    /// c and d as a fraction of h.
    pub fn generate_with(
        domain: &Domain,
        h: f64,
        structure: Structure,
        seed: u64,
        perturbation: f64,
    ) -> Result<Lattice, LatticeError> {
        let g = generate::generate_with(domain, h, structure, seed, perturbation);
        Self::from_particles(domain, g)
    }

    /// Triangulates generated particles (constrained Delaunay, boundary
    /// segments as constraints, triangles in holes and notches removed) and
    /// builds bonds, stencils and boundary parts.
    pub fn from_particles(domain: &Domain, g: generate::Particles) -> Result<Lattice, LatticeError> {
        Ok(Self::from_particles_in_team(domain, g, 1.0, &generate::Alone)?.0)
    }

    /// As [`Lattice::from_particles`], with the triangulation shared by
    /// `team` ([`split::triangulate_in_team`], `h` the lattice spacing);
    /// the same lattice on every member and for any team size. Also
    /// returns whether the triangulation was split.
    pub fn from_particles_in_team(
        domain: &Domain,
        g: generate::Particles,
        h: f64,
        team: &dyn generate::Team,
    ) -> Result<(Lattice, bool), LatticeError> {
        let edges = constraint_edges(&g);
        let (triangles, split) = split::triangulate_in_team(
            &g.points,
            g.n_boundary,
            edges,
            |c| domain.contains(c),
            h,
            team,
            split::TRIANGULATION_HALO,
        )?;
        let parts = boundary_parts(&g);
        Ok((
            Lattice::from_triangles_in_team(g.points, triangles, parts, team)?,
            split,
        ))
    }

    /// This rank's part of the lattice of generated particles, for the
    /// distributed layout ([`local`]): the whole set's particles and
    /// boundary parts, but only the triangles with a vertex that is an own
    /// particle (`own`) or a neighbour of one, the bonds whose ends or
    /// opposite vertices include an own particle (sorted by `(i, j)`,
    /// numbered as the whole lattice numbers them), their stencils, and the
    /// whole lattice's area (summed over `team`). The triangles come from a
    /// triangulation of the own particles with a band around them; where a
    /// check fails on any member, from the whole set (the flag is then
    /// false). Collective over `team`.
    pub fn from_particles_local(
        domain: &Domain,
        g: generate::Particles,
        h: f64,
        own: &dyn Fn(u32) -> bool,
        team: &dyn generate::Team,
    ) -> Result<(Lattice, bool), LatticeError> {
        Ok(Lattice::part_of(domain, g, h, own, team, true)?.expect("the whole set is triangulated"))
    }

    /// As [`Lattice::from_particles_local`]; `g` is the whole set if
    /// `whole`, otherwise a part of it (every boundary particle and every
    /// particle in the cells within `2 LOCAL_REACH` cells of an own one),
    /// and then `None` where a check fails on any member.
    fn part_of(
        domain: &Domain,
        g: generate::Particles,
        h: f64,
        own: &dyn Fn(u32) -> bool,
        team: &dyn generate::Team,
        whole: bool,
    ) -> Result<Option<(Lattice, bool)>, LatticeError> {
        let edges = constraint_edges(&g);
        let inside = |c: [f64; 2]| domain.contains(c);
        let mut found = None;
        for reach in [local::LOCAL_REACH, 2 * local::LOCAL_REACH] {
            let mine = local::local_triangles(&g.points, g.n_boundary, &edges, &inside, h, own, reach);
            if team.all(mine.is_some()) {
                found = mine;
                break;
            }
        }
        let split = found.is_some();
        if !split && !whole {
            return Ok(None);
        }
        let triangles = match found {
            Some(t) => t,
            None => {
                // The whole set, then this rank's part of it.
                let all = triangulate(&g.points, edges, inside)?;
                let mut in_v = vec![false; g.points.len()];
                for t in all.iter().filter(|t| t.iter().any(|&p| own(p))) {
                    for &p in t {
                        in_v[p as usize] = true;
                    }
                }
                all.into_iter()
                    .filter(|t| t.iter().any(|&p| in_v[p as usize]))
                    .collect()
            }
        };
        let mut parts = boundary_parts(&g);
        let points = g.points;
        let mut area = [0.0];
        let mut used = vec![false; points.len()];
        // A rank's own error is agreed before the team's next step: no
        // member may wait alone in a collective the others left.
        let mut bad = None;
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|k| points[k as usize]);
            let twice = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            if twice <= 0.0 || cst_gradients(&[a, b, c]).is_none() {
                bad.get_or_insert(LatticeError::Degenerate(t as u32, tri[0], tri[1], tri[2]));
            }
            if own(tri[0]) {
                area[0] += 0.5 * twice;
            }
            for &p in tri {
                used[p as usize] = true;
            }
        }
        let isolated: Vec<u32> = (0..points.len() as u32)
            .filter(|&p| own(p) && !used[p as usize])
            .collect();
        drop(used);
        if !isolated.is_empty() {
            bad.get_or_insert(LatticeError::Isolated(isolated));
        }
        let rows = if bad.is_none() {
            local::row_bonds(&points, &triangles, own)
                .map_err(|e| bad = Some(e))
                .ok()
        } else {
            None
        };
        if !team.all(bad.is_none()) {
            return Err(bad.unwrap_or(LatticeError::Elsewhere));
        }
        team.sum(&mut area);
        let (bonds, stencils) = rows.expect("no error on any member");
        let len = |b: &Bond| {
            let (p, q) = (points[b.i as usize], points[b.j as usize]);
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            (dx * dx + dy * dy).sqrt()
        };
        // The whole lattice's mean bond length (each bond counted by the
        // owner of its first end), as the replicated layout measures it.
        let mut sums = [0.0, 0.0];
        for b in bonds.iter().filter(|b| own(b.i)) {
            sums[0] += len(b);
            sums[1] += 1.0;
        }
        team.sum(&mut sums);
        let mean = sums[0] / sums[1].max(1.0);
        let near = bonds.iter().find(|b| len(b) < 1e-6 * mean);
        if !team.all(near.is_none()) {
            return Err(match near {
                Some(b) => {
                    let p = points[b.i as usize];
                    LatticeError::NearCoincident(b.i, b.j, len(b), p[0], p[1])
                }
                None => LatticeError::Elsewhere,
            });
        }
        for p in parts.values_mut() {
            p.nodes.sort_unstable();
            p.nodes.dedup();
        }
        Ok(Some((
            Lattice {
                points,
                triangles,
                bonds,
                stencils,
                parts,
                area: area[0],
                gid: Vec::new(),
            },
            split,
        )))
    }

    /// This member's part of the lattice of a distributed generation
    /// ([`generate::generate_share`]), in its own numbering as
    /// [`Lattice::localize`] gives it (with [`Lattice::gid`] the lattice's
    /// ids), and each of its particles' position in the numbering by part
    /// ([`crate::partition::DofMap::from_parts`]). The particles within
    /// `2 LOCAL_REACH` cells of `2 h` of its own come from their owners
    /// (sent to the members whose own particles lie in the 3 x 3 blocks of
    /// that many cells around theirs); where the band is not enough, the
    /// whole set is gathered, as the replicated team's fallback does. The
    /// lattice is the one [`Lattice::from_particles_local`] builds from the
    /// whole set. Collective over `team`.
    pub fn from_share(
        domain: &Domain,
        share: generate::Share,
        h: f64,
        team: &dyn generate::Team,
    ) -> Result<(Lattice, bool, Vec<u32>), LatticeError> {
        let (me, size) = (team.rank(), team.size());
        let nb = share.boundary.n_boundary;
        let first_new = share.starts[me];
        let (lo, hi) = generate::HilbertFrame::bounds(&share.boundary.points);
        // The cell of local_triangles (side 2 h, from the lower left corner
        // of every particle's box, which the boundary's box is; checked
        // below), then its block of 2 LOCAL_REACH cells a side in integers,
        // so that a cell within 2 LOCAL_REACH cells of another is in one of
        // the 3 x 3 blocks around that one's.
        let grid = local::CellGrid::over(lo, hi, 2.0 * h);
        let span = 2 * local::LOCAL_REACH;
        let nbx = grid.nx.div_ceil(span);
        let block = |p: [f64; 2]| {
            let (cx, cy) = grid.cell(p);
            (cx / span, cy / span)
        };
        let mut mine: Vec<u32> = share
            .points
            .iter()
            .map(|&p| {
                let (bx, by) = block(p);
                (by * nbx + bx) as u32
            })
            .collect();
        mine.sort_unstable();
        mine.dedup();
        let lens = team.gather_u32(&[mine.len() as u32]);
        let all = team.gather_u32(&mine);
        let mut holders: std::collections::HashMap<u32, Vec<usize>> = std::collections::HashMap::new();
        let mut at = 0;
        for (m, &l) in lens.iter().enumerate() {
            for &b in &all[at..at + l as usize] {
                if m != me {
                    holders.entry(b).or_default().push(m);
                }
            }
            at += l as usize;
        }
        drop(all);
        let mut out: Vec<Vec<f64>> = vec![Vec::new(); size];
        let mut to: Vec<usize> = Vec::new();
        for (k, (&id, &p)) in share.ids.iter().zip(&share.points).enumerate() {
            if (id as usize) < nb {
                continue;
            }
            let (bx, by) = block(p);
            to.clear();
            for y in by.saturating_sub(1)..=by + 1 {
                for x in bx.saturating_sub(1)..=(bx + 1).min(nbx - 1) {
                    if let Some(ms) = holders.get(&((y * nbx + x) as u32)) {
                        to.extend(ms);
                    }
                }
            }
            to.sort_unstable();
            to.dedup();
            for &m in &to {
                out[m].extend([f64::from(id), p[0], p[1], f64::from(first_new + k as u32)]);
            }
        }
        drop(holders);
        let own_items: Vec<(u32, [f64; 2], u32)> = share
            .ids
            .iter()
            .zip(&share.points)
            .enumerate()
            .filter(|(_, (&id, _))| id as usize >= nb)
            .map(|(k, (&id, &p))| (id, p, first_new + k as u32))
            .collect();
        let mut band: Vec<(u32, [f64; 2], u32, bool)> = team
            .exchange(&out)
            .concat()
            .chunks_exact(4)
            .map(|q| (q[0] as u32, [q[1], q[2]], q[3] as u32, false))
            .collect();
        drop(out);
        band.extend(own_items.iter().map(|&(id, p, n)| (id, p, n, true)));
        band.sort_unstable_by_key(|b| b.0);
        // The part: every boundary particle, then the interior ones in id
        // order (a numbering that keeps the order of the ids).
        let mut own_flags = vec![false; nb];
        for &id in share.ids.iter().filter(|&&id| (id as usize) < nb) {
            own_flags[id as usize] = true;
        }
        let ids: Vec<u32> = (0..nb as u32).chain(band.iter().map(|b| b.0)).collect();
        let mut new: Vec<u32> = share.boundary_new.clone();
        new.extend(band.iter().map(|b| b.2));
        own_flags.extend(band.iter().map(|b| b.3));
        let boundary = share.boundary.clone();
        let mut g = share.boundary;
        g.points.extend(band.iter().map(|b| b.1));
        drop(band);
        let same_box = generate::HilbertFrame::bounds(&g.points) == (lo, hi);
        let done = |l: Lattice, split: bool, ids: &[u32], new: &[u32]| {
            let l = l.localize(nb);
            let new_of = l.gid.iter().map(|&k| new[k as usize]).collect::<Vec<u32>>();
            let gid = l.gid.iter().map(|&k| ids[k as usize]).collect();
            (Lattice { gid, ..l }, split, new_of)
        };
        if team.all(same_box) {
            let own = |k: u32| own_flags[k as usize];
            if let Some((l, split)) =
                Lattice::part_of(domain, g, h, &own, team, false).map_err(|e| remap(e, &ids))?
            {
                return Ok(done(l, split, &ids, &new));
            }
        }
        // The band was not enough: the whole set, gathered (ids,
        // coordinates, numbers), as the replicated team triangulates it.
        let flat: Vec<f64> = own_items
            .iter()
            .flat_map(|&(id, p, n)| [f64::from(id), p[0], p[1], f64::from(n)])
            .collect();
        let mut all: Vec<(u32, [f64; 2], u32)> = team
            .gather(&flat)
            .chunks_exact(4)
            .map(|q| (q[0] as u32, [q[1], q[2]], q[3] as u32))
            .collect();
        all.sort_unstable_by_key(|a| a.0);
        let mut whole = boundary;
        whole.points.extend(all.iter().map(|a| a.1));
        let mut new: Vec<u32> = share.boundary_new;
        new.extend(all.iter().map(|a| a.2));
        let ids: Vec<u32> = (0..whole.points.len() as u32).collect();
        let (lo_new, hi_new) = (first_new, share.starts[me + 1]);
        let own = |k: u32| (lo_new..hi_new).contains(&new[k as usize]);
        let (l, _) = Lattice::from_particles_local(domain, whole, h, &own, team)?;
        Ok(done(l, false, &ids, &new))
    }

    /// The lattice's own id of particle `k` of this lattice.
    pub fn global_id(&self, k: u32) -> u32 {
        if self.gid.is_empty() {
            k
        } else {
            self.gid[k as usize]
        }
    }

    /// This rank's part ([`Lattice::from_particles_local`]) with its own
    /// numbering: only the particles its triangles use and every boundary
    /// particle (the boundary particles are the lattice's first ids, so
    /// they keep their ids and the boundary parts need no renumbering), in
    /// the order of their ids, which keeps the order of the triangles and
    /// bonds and so every sum over them; `gid` maps back. `n_boundary` is
    /// the number of boundary particles.
    pub fn localize(self, n_boundary: usize) -> Lattice {
        let n = self.points.len();
        let mut local = vec![NONE; n];
        for k in 0..n_boundary {
            local[k] = 0;
        }
        for t in &self.triangles {
            for &p in t {
                local[p as usize] = 0;
            }
        }
        let mut gid = Vec::new();
        for (k, l) in local.iter_mut().enumerate() {
            if *l != NONE {
                *l = gid.len() as u32;
                gid.push(k as u32);
            }
        }
        let m = |p: u32| if p == NONE { NONE } else { local[p as usize] };
        let points = gid.iter().map(|&g| self.points[g as usize]).collect();
        drop(self.points);
        let triangles = self.triangles.iter().map(|t| t.map(m)).collect();
        let bonds = self
            .bonds
            .iter()
            .map(|b| Bond {
                i: m(b.i),
                j: m(b.j),
                opposite: b.opposite.map(m),
                triangles: b.triangles,
            })
            .collect();
        let stencils = self
            .stencils
            .iter()
            .map(|s| Stencil {
                nodes: s.nodes.map(m),
                kind: s.kind,
            })
            .collect();
        Lattice {
            points,
            triangles,
            bonds,
            stencils,
            parts: self.parts,
            area: self.area,
            gid,
        }
    }

    /// The counts and quality figures over the items `own` holds (the
    /// particles it holds, the triangles whose smallest id it holds, the
    /// bonds whose first end it holds); summed over the ranks (the smallest
    /// angle: its minimum), [`OwnedStats::finish`] gives [`Lattice::stats`].
    pub fn owned_stats(&self, own: &dyn Fn(u32) -> bool) -> OwnedStats {
        let mut s = OwnedStats {
            min_angle_deg: 180.0,
            ..Default::default()
        };
        for (b, st) in self.bonds.iter().zip(&self.stencils).filter(|(b, _)| own(b.i)) {
            s.n_bonds += 1;
            if b.is_type2() {
                s.n_type2 += 1;
            }
            if st.kind == StencilKind::MlsFallback {
                s.n_mls_fallback += 1;
            }
        }
        for t in self.triangles.iter().filter(|t| own(t[0])) {
            let tmin = min_angle_deg(t.map(|k| self.points[k as usize]));
            s.min_angle_deg = s.min_angle_deg.min(tmin);
            s.n_triangles += 1;
            if tmin < SLIVER_ANGLE_DEG {
                s.n_sliver_triangles += 1;
            }
        }
        let nn = self.nearest_bonded();
        // Every bond of an own particle is here (an own particle without a
        // bond is refused as isolated).
        for p in (0..self.points.len() as u32).filter(|&p| own(p)) {
            s.n_points += 1;
            s.nn_sum += nn[p as usize];
        }
        s
    }

    /// Builds bonds and stencils from given particles and triangles
    /// (generated, or read from a mesh file).
    pub fn from_triangles(
        points: Vec<[f64; 2]>,
        triangles: Vec<[u32; 3]>,
        parts: BTreeMap<String, BoundaryPart>,
    ) -> Result<Lattice, LatticeError> {
        Self::from_triangles_in_team(points, triangles, parts, &generate::Alone)
    }

    /// As [`Lattice::from_triangles`], the bonds' stencils computed in
    /// shares by the members of `team` and gathered (the same lattice on
    /// every member).
    pub fn from_triangles_in_team(
        points: Vec<[f64; 2]>,
        mut triangles: Vec<[u32; 3]>,
        mut parts: BTreeMap<String, BoundaryPart>,
        team: &dyn generate::Team,
    ) -> Result<Lattice, LatticeError> {
        check_duplicates(&points)?;
        if points.len() < 3 || triangles.is_empty() {
            return Err(LatticeError::Empty(format!(
                "{} particles, {} triangles",
                points.len(),
                triangles.len()
            )));
        }
        let mut area = 0.0;
        for (t, tri) in triangles.iter_mut().enumerate() {
            let [a, b, c] = tri.map(|k| points[k as usize]);
            let mut twice = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            if twice < 0.0 {
                tri.swap(1, 2);
                twice = -twice;
            }
            if cst_gradients(&[a, b, c]).is_none() {
                return Err(LatticeError::Degenerate(t as u32, tri[0], tri[1], tri[2]));
            }
            area += 0.5 * twice;
        }
        // Edges as (i, j, 2 triangle + [the triangle runs i -> j], opposite
        // vertex), grouped by sorting (in triangle order within a group).
        if triangles.len() >= 1 << 31 {
            return Err(LatticeError::Empty(format!(
                "{} triangles is more than this program can number",
                triangles.len()
            )));
        }
        // Placed straight into buckets by i (a counting sort: O(edges), and
        // no second copy of the largest array of the set-up), each bucket
        // (a few edges) then sorted.
        let mut start = vec![0usize; points.len() + 1];
        for tri in &triangles {
            for k in 0..3 {
                start[tri[k].min(tri[(k + 1) % 3]) as usize + 1] += 1;
            }
        }
        for k in 0..points.len() {
            start[k + 1] += start[k];
        }
        let mut edges: Vec<(u32, u32, u32, u32)> = vec![(0, 0, 0, 0); 3 * triangles.len()];
        let mut next = start.clone();
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b, o) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                let slot = &mut next[a.min(b) as usize];
                edges[*slot] = (a.min(b), a.max(b), 2 * t as u32 + u32::from(a < b), o);
                *slot += 1;
            }
        }
        drop(next);
        for w in start.windows(2) {
            edges[w[0]..w[1]].sort_unstable();
        }
        drop(start);
        let mut bonds = Vec::with_capacity(edges.len() / 2 + 1);
        // Per bond: it runs i -> j in its first triangle.
        let mut forward = Vec::with_capacity(edges.len() / 2 + 1);
        let mut k = 0;
        while k < edges.len() {
            let (i, j, t0, o0) = edges[k];
            let (t0, fwd0) = (t0 >> 1, t0 & 1 == 1);
            let run = edges[k..].iter().take_while(|e| e.0 == i && e.1 == j).count();
            let group = &edges[k..k + run];
            // The same triangle twice: its edges repeat with the same
            // opposite vertex (found before the non-manifold edge it makes).
            for (x, a) in group.iter().enumerate() {
                if let Some(b) = group[x + 1..].iter().find(|b| b.3 == a.3) {
                    return Err(LatticeError::DuplicateTriangle(a.2 >> 1, b.2 >> 1, i, j, a.3));
                }
            }
            if run > 2 {
                let ts: Vec<u32> = group.iter().map(|e| e.2 >> 1).collect();
                return Err(LatticeError::NonManifold(i, j, run, ts));
            }
            if run == 2 {
                let (_, _, t1, o1) = edges[k + 1];
                let (t1, fwd1) = (t1 >> 1, t1 & 1 == 1);
                // Counter-clockwise triangles on the two sides of an edge
                // run along it in opposite directions.
                if fwd0 == fwd1 {
                    return Err(LatticeError::Folded(t0, t1, i, j));
                }
                bonds.push(Bond {
                    i,
                    j,
                    opposite: [o0, o1],
                    triangles: [t0, t1],
                });
            } else {
                bonds.push(Bond {
                    i,
                    j,
                    opposite: [o0, NONE],
                    triangles: [t0, NONE],
                });
            }
            forward.push(fwd0);
            k += run;
        }
        drop(edges);
        let mut used = vec![false; points.len()];
        for tri in &triangles {
            for &v in tri {
                used[v as usize] = true;
            }
        }
        let isolated: Vec<u32> = (0..points.len() as u32).filter(|&p| !used[p as usize]).collect();
        if !isolated.is_empty() {
            return Err(LatticeError::Isolated(isolated));
        }
        check_topology(&points, &triangles, &bonds, &forward)?;
        // Near-coincident particles (closer than 1e-6 of the mean bond
        // length) make needle triangles whose strain operators blow up.
        let len = |b: &Bond| {
            let (p, q) = (points[b.i as usize], points[b.j as usize]);
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            // Lattice coordinates are far from overflow: no hypot needed.
            (dx * dx + dy * dy).sqrt()
        };
        let mean = bonds.iter().map(len).sum::<f64>() / bonds.len().max(1) as f64;
        if let Some(b) = bonds.iter().find(|b| len(b) < 1e-6 * mean) {
            let p = points[b.i as usize];
            return Err(LatticeError::NearCoincident(b.i, b.j, len(b), p[0], p[1]));
        }
        let stencils = stencils_in_team(&points, &bonds, team);
        for p in parts.values_mut() {
            p.nodes.sort_unstable();
            p.nodes.dedup();
        }
        Ok(Lattice {
            points,
            triangles,
            bonds,
            stencils,
            parts,
            area,
            gid: Vec::new(),
        })
    }

    /// A fingerprint of the lattice: the XOR over particles (with their
    /// ids), triangles and bonds (with their stencils) of a hash of each
    /// item's kind and content (coordinates by their bits). Triangles and
    /// bonds are hashed by content alone: their canonical order follows
    /// from it, and a rank that holds only its part of them can hash its
    /// own and XOR the ranks' (see [`Lattice::fingerprint_owned`]). Equal
    /// lattices give equal fingerprints on any number of ranks and in
    /// either layout; summary.json records it. Word by word (FNV-1a's
    /// multiply on 64-bit words, then a final mix): the loading stage,
    /// which times it, took 0.044 s at 1e6 particles against 0.042 s
    /// without it.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint_owned(&|_| true)
    }

    /// The XOR of [`Lattice::fingerprint`]'s item hashes over the items a
    /// rank owns: the particles `own` holds, the triangles whose smallest
    /// id it holds, the bonds whose first end it holds. The ranks' values
    /// XORed give the whole lattice's fingerprint.
    pub fn fingerprint_owned(&self, own: &dyn Fn(u32) -> bool) -> u64 {
        fn fnv(words: &[u64]) -> u64 {
            let mut h = 0xcbf2_9ce4_8422_2325u64;
            for &w in words {
                h = (h ^ w).wrapping_mul(0x0000_0100_0000_01b3);
                h ^= h >> 29;
            }
            // splitmix64's finaliser, so that every input bit reaches every
            // output bit before the XOR over items.
            h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            h ^ (h >> 31)
        }
        let mut x = 0u64;
        let g = |k: u32| u64::from(if k == NONE { NONE } else { self.global_id(k) });
        for (k, p) in self.points.iter().enumerate() {
            if own(k as u32) {
                x ^= fnv(&[1, g(k as u32), p[0].to_bits(), p[1].to_bits()]);
            }
        }
        for t in self.triangles.iter().filter(|t| own(t[0])) {
            x ^= fnv(&[2, g(t[0]), g(t[1]), g(t[2])]);
        }
        for (b, s) in self.bonds.iter().zip(&self.stencils).filter(|(b, _)| own(b.i)) {
            let n = s.nodes.map(g);
            x ^= fnv(&[
                3,
                g(b.i),
                g(b.j),
                g(b.opposite[0]),
                g(b.opposite[1]),
                n[0],
                n[1],
                n[2],
                n[3],
            ]);
        }
        x
    }

    /// Bytes this lattice holds on the heap (its vectors' capacities times
    /// their element sizes): the counted memory of summary.json's
    /// `project_bytes`, independent of the allocator and the machine.
    pub fn heap_bytes(&self) -> u64 {
        use std::mem::size_of;
        let parts: usize = self
            .parts
            .iter()
            .map(|(name, p)| name.capacity() + p.nodes.capacity() * 4 + p.segments.capacity() * 8)
            .sum();
        (self.points.capacity() * size_of::<[f64; 2]>()
            + self.triangles.capacity() * size_of::<[u32; 3]>()
            + self.bonds.capacity() * size_of::<Bond>()
            + self.stencils.capacity() * size_of::<Stencil>()
            + self.gid.capacity() * size_of::<u32>()
            + parts) as u64
    }

    /// The area of triangle `t`.
    pub fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangles[t].map(|k| self.points[k as usize]);
        0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
    }

    /// Each bond's share of the area: a third of each of its triangles (the
    /// shares sum to the lattice's area).
    pub fn bond_areas(&self) -> Vec<f64> {
        let tri: Vec<f64> = (0..self.triangles.len()).map(|t| self.triangle_area(t)).collect();
        self.bonds
            .iter()
            .map(|b| {
                b.triangles
                    .iter()
                    .filter(|&&t| t != NONE)
                    .map(|&t| tri[t as usize] / 3.0)
                    .sum()
            })
            .collect()
    }

    /// The lattice's counts and quality figures (for summary.json).
    pub fn stats(&self) -> LatticeStats {
        let (n_type1, n_type2) = self.bond_type_counts();
        let (min_angle_deg, n_sliver_triangles) = self.quality();
        LatticeStats {
            n_bonds: self.bonds.len(),
            n_type1,
            n_type2,
            n_mls_fallback: self.mls_fallbacks(),
            min_angle_deg,
            n_sliver_triangles,
            n_triangles: self.triangles.len(),
            h_mean_nn: self.mean_nearest_neighbour(),
        }
    }

    /// Keeps the bonds (and their stencils) marked in `keep` and drops the
    /// triangles: what a rank still needs once its rows of the matrix are
    /// assembled, to evaluate its own bonds' forces and energy from the
    /// displacements. The particles and boundary parts stay whole. Kept
    /// bonds keep their ends and opposite vertices (so their type), but
    /// their `triangles` become [`NONE`], since no triangles are left.
    pub fn retain_bonds(&mut self, keep: &[bool]) {
        retain_marked(&mut self.bonds, keep);
        retain_marked(&mut self.stencils, keep);
        for b in &mut self.bonds {
            b.triangles = [NONE, NONE];
        }
        self.triangles = Vec::new();
    }

    /// Number of type-I and type-II bonds.
    pub fn bond_type_counts(&self) -> (usize, usize) {
        let n2 = self.bonds.iter().filter(|b| b.is_type2()).count();
        (self.bonds.len() - n2, n2)
    }

    /// The smallest angle of any triangle (degrees) and the number of
    /// sliver triangles (smallest angle below [`SLIVER_ANGLE_DEG`]).
    pub fn quality(&self) -> (f64, usize) {
        let mut worst = 180.0f64;
        let mut slivers = 0;
        for t in &self.triangles {
            let tmin = min_angle_deg(t.map(|k| self.points[k as usize]));
            worst = worst.min(tmin);
            if tmin < SLIVER_ANGLE_DEG {
                slivers += 1;
            }
        }
        (worst, slivers)
    }

    /// The three bonds (edges) of every triangle.
    pub fn triangle_bonds(&self) -> Vec<[u32; 3]> {
        let mut tb = vec![[NONE; 3]; self.triangles.len()];
        let mut fill = vec![0usize; self.triangles.len()];
        for (k, b) in self.bonds.iter().enumerate() {
            for &t in &b.triangles {
                if t != NONE {
                    tb[t as usize][fill[t as usize]] = k as u32;
                    fill[t as usize] += 1;
                }
            }
        }
        tb
    }

    /// Type-II bonds whose MLS stencil was degenerate and fell back to a triangle.
    pub fn mls_fallbacks(&self) -> usize {
        self.stencils
            .iter()
            .filter(|s| s.kind == StencilKind::MlsFallback)
            .count()
    }

    /// sum of l^2 over all bonds (numerator of Eq. 29).
    pub fn sum_l2(&self) -> f64 {
        self.bonds
            .iter()
            .map(|b| {
                let (p, q) = (self.points[b.i as usize], self.points[b.j as usize]);
                (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
            })
            .sum()
    }

    /// Each particle's distance to its nearest bonded neighbour (infinite
    /// for a particle without a bond).
    fn nearest_bonded(&self) -> Vec<f64> {
        let mut nn = vec![f64::INFINITY; self.points.len()];
        for b in &self.bonds {
            let (p, q) = (self.points[b.i as usize], self.points[b.j as usize]);
            let l = (p[0] - q[0]).hypot(p[1] - q[1]);
            nn[b.i as usize] = nn[b.i as usize].min(l);
            nn[b.j as usize] = nn[b.j as usize].min(l);
        }
        nn
    }

    /// Mean nearest-neighbour distance (the Delaunay graph contains each
    /// particle's nearest neighbour): the lattice spacing h as docs/SCENES.md
    /// defines it, measured.
    pub fn mean_nearest_neighbour(&self) -> f64 {
        let nn = self.nearest_bonded();
        nn.iter().sum::<f64>() / nn.len() as f64
    }
}

/// The root of `x` in the union-find forest `p` (each entry its parent, a
/// root its own), halving the path on the way.
pub fn find_root(p: &mut [u32], mut x: u32) -> u32 {
    while p[x as usize] != x {
        p[x as usize] = p[p[x as usize] as usize];
        x = p[x as usize];
    }
    x
}

/// `e` with the particles of a part (numbered `0..`) given their ids in
/// the whole lattice.
fn remap(e: LatticeError, ids: &[u32]) -> LatticeError {
    let m = |k: u32| ids.get(k as usize).copied().unwrap_or(k);
    use LatticeError as E;
    match e {
        E::Duplicate(a, b, x, y) => E::Duplicate(m(a), m(b), x, y),
        E::NearCoincident(a, b, d, x, y) => E::NearCoincident(m(a), m(b), d, x, y),
        E::Degenerate(t, a, b, c) => E::Degenerate(t, m(a), m(b), m(c)),
        E::Isolated(v) => E::Isolated(v.into_iter().map(m).collect()),
        E::DuplicateTriangle(s, t, a, b, c) => E::DuplicateTriangle(s, t, m(a), m(b), m(c)),
        E::NonManifold(a, b, n, t) => E::NonManifold(m(a), m(b), n, t),
        E::Folded(s, t, a, b) => E::Folded(s, t, m(a), m(b)),
        E::Hinge(a, n) => E::Hinge(m(a), n),
        E::FoldedNode(a, n) => E::FoldedNode(m(a), n),
        other => other,
    }
}

/// The boundary segments of generated particles, as the triangulation's
/// constraint edges.
fn constraint_edges(g: &generate::Particles) -> Vec<[usize; 2]> {
    g.segments
        .iter()
        .map(|&(a, b, _)| [a as usize, b as usize])
        .collect()
}

/// The named boundary parts of generated particles: each part's segments
/// and their ends (not yet sorted).
fn boundary_parts(g: &generate::Particles) -> BTreeMap<String, BoundaryPart> {
    let mut parts: BTreeMap<String, BoundaryPart> = BTreeMap::new();
    for name in &g.part_names {
        parts.insert(name.clone(), BoundaryPart::default());
    }
    for &(a, b, k) in &g.segments {
        let p = parts.get_mut(&g.part_names[k]).expect("part registered");
        p.segments.push([a, b]);
        p.nodes.push(a);
        p.nodes.push(b);
    }
    parts
}

/// Keeps the items of `v` marked in `keep` (one flag per item), in order,
/// and releases the freed capacity.
pub fn retain_marked<T>(v: &mut Vec<T>, keep: &[bool]) {
    assert_eq!(keep.len(), v.len(), "one flag per item");
    let mut flags = keep.iter();
    v.retain(|_| *flags.next().expect("one flag per item"));
    v.shrink_to_fit();
}

/// The stencil of bond `b` when only its triangles marked in `intact` may be
/// used (fracture: a triangle with a broken edge is no longer material):
/// both intact gives the normal stencil, one gives that triangle's CST.
/// With none left the bond has no material around it (it stands for a share
/// of its triangles' area) and its ends may lie on the two faces of the
/// crack: `None`, the bond is detached.
pub fn stencil_with_intact(points: &[[f64; 2]], b: &Bond, intact: [bool; 2]) -> Option<Stencil> {
    let has = [
        b.opposite[0] != NONE && intact[0],
        b.opposite[1] != NONE && intact[1],
    ];
    match has {
        [true, true] => Some(stencil_of(points, b)),
        [true, false] | [false, true] => {
            let k = if has[0] { b.opposite[0] } else { b.opposite[1] };
            Some(Stencil {
                nodes: [b.i, b.j, k, NONE],
                kind: StencilKind::Triangle,
            })
        }
        [false, false] => None,
    }
}

/// The stencils of `bonds`: member r of `team` computes the r-th share
/// (by bond index) and the shares are gathered, so every member gets the
/// whole list (each stencil depends only on its bond and the points). Each
/// member computes all of them where the gather's count (5 per bond) would
/// not fit MPI's 32-bit counts.
fn stencils_in_team(points: &[[f64; 2]], bonds: &[Bond], team: &dyn generate::Team) -> Vec<Stencil> {
    let (r, p) = (team.rank(), team.size());
    if p == 1 || 5 * bonds.len() > i32::MAX as usize {
        return bonds.iter().map(|b| stencil_of(points, b)).collect();
    }
    let share = &bonds[bonds.len() * r / p..bonds.len() * (r + 1) / p];
    let mut mine = Vec::with_capacity(5 * share.len());
    for b in share {
        let s = stencil_of(points, b);
        mine.extend_from_slice(&s.nodes);
        mine.push(match s.kind {
            StencilKind::Triangle => 0,
            StencilKind::Mls => 1,
            StencilKind::MlsFallback => 2,
        });
    }
    let kinds = [StencilKind::Triangle, StencilKind::Mls, StencilKind::MlsFallback];
    team.gather_u32(&mine)
        .chunks_exact(5)
        .map(|w| Stencil {
            nodes: [w[0], w[1], w[2], w[3]],
            kind: kinds[w[4] as usize],
        })
        .collect()
}

/// The strain stencil of a bond: its triangle for type-I; its two ends and
/// the two opposite vertices for type-II, unless those four are (nearly)
/// collinear, in which case the larger of its two triangles is used.
fn stencil_of(points: &[[f64; 2]], b: &Bond) -> Stencil {
    let (i, j) = (b.i, b.j);
    if !b.is_type2() {
        return Stencil {
            nodes: [i, j, b.opposite[0], NONE],
            kind: StencilKind::Triangle,
        };
    }
    let ids = [i, j, b.opposite[0], b.opposite[1]];
    let p = ids.map(|k| points[k as usize]);
    let xm = [0.5 * (p[0][0] + p[1][0]), 0.5 * (p[0][1] + p[1][1])];
    if mls_gradients(&p, xm).is_some() {
        return Stencil {
            nodes: ids,
            kind: StencilKind::Mls,
        };
    }
    let area =
        |o: [f64; 2]| ((p[1][0] - p[0][0]) * (o[1] - p[0][1]) - (o[0] - p[0][0]) * (p[1][1] - p[0][1])).abs();
    let k = if area(p[2]) >= area(p[3]) { ids[2] } else { ids[3] };
    Stencil {
        nodes: [i, j, k, NONE],
        kind: StencilKind::MlsFallback,
    }
}

/// Constrained Delaunay triangulation of `points` with constraint `edges`;
/// keeps the triangles whose centroid satisfies `inside`.
pub fn triangulate(
    points: &[[f64; 2]],
    edges: Vec<[usize; 2]>,
    inside: impl Fn([f64; 2]) -> bool,
) -> Result<Vec<[u32; 3]>, LatticeError> {
    check_duplicates(points)?;
    let verts: Vec<Point2<f64>> = points.iter().map(|p| Point2::new(p[0], p[1])).collect();
    let cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::bulk_load_cdt(verts, edges)
        .map_err(|e| LatticeError::Triangulation(format!("{e:?}")))?;
    if cdt.num_vertices() != points.len() {
        return Err(LatticeError::Triangulation(format!(
            "{} of {} particles were merged as duplicates",
            points.len() - cdt.num_vertices(),
            points.len()
        )));
    }
    let mut tris = Vec::with_capacity(cdt.num_inner_faces());
    for f in cdt.inner_faces() {
        let v = f.vertices().map(|v| v.fix().index() as u32);
        let c = v.map(|k| points[k as usize]);
        let centroid = [
            (c[0][0] + c[1][0] + c[2][0]) / 3.0,
            (c[0][1] + c[1][1] + c[2][1]) / 3.0,
        ];
        if inside(centroid) {
            tris.push(v);
        }
    }
    canonicalize(points.len(), &mut tris);
    Ok(tris)
}

/// Triangle `t` (counter-clockwise) turned so that its smallest id comes
/// first, keeping the orientation.
pub fn canonical(t: [u32; 3]) -> [u32; 3] {
    if t[1] < t[0] && t[1] < t[2] {
        [t[1], t[2], t[0]]
    } else if t[2] < t[0] && t[2] < t[1] {
        [t[2], t[0], t[1]]
    } else {
        t
    }
}

/// Puts triangles in the canonical order that any way of computing them
/// reproduces: each [`canonical`], then sorted by `(t[0], t[1], t[2])`
/// (a counting sort by `t[0]`, then each small bucket sorted: O(n + T)).
/// The generated lattices' triangles are numbered in this order, so that
/// a team triangulating in pieces (see [`split`]) numbers them the same.
pub fn canonicalize(n_points: usize, tris: &mut Vec<[u32; 3]>) {
    let mut start = vec![0u32; n_points + 1];
    for t in tris.iter_mut() {
        *t = canonical(*t);
        start[t[0] as usize + 1] += 1;
    }
    for k in 0..n_points {
        start[k + 1] += start[k];
    }
    let mut sorted = vec![[0u32; 3]; tris.len()];
    let mut next = start.clone();
    for t in tris.iter() {
        let slot = &mut next[t[0] as usize];
        sorted[*slot as usize] = *t;
        *slot += 1;
    }
    for w in start.windows(2) {
        sorted[w[0] as usize..w[1] as usize].sort_unstable();
    }
    *tris = sorted;
}

/// Whether the triangles around each particle and the mesh as a whole are
/// what the model needs: one piece of plane, nowhere folded. Called by
/// [`Lattice::from_triangles`] with counter-clockwise, non-degenerate
/// triangles and bonds in which no edge has more than two triangles, no
/// triangle repeats and the two triangles of every edge lie on either side
/// of it (those are refused while the bonds are grouped); `forward[b]` says
/// whether bond `b` runs `i -> j` in its first triangle. Refuses, naming
/// the particles and triangles:
/// - a particle where several fans of triangles meet sharing no edge (more
///   than two boundary edges: a hinge, about which the pieces could turn;
///   the stiffness matrix is then singular, which CG need not notice);
/// - a particle around which its triangles turn more than once or, on the
///   boundary, by a full turn or more, and a particle with a closed fan
///   besides its own (a folded or pinched node);
/// - a mesh in several pieces that share no edge.
///
/// O(particles + triangles), no sorting: 0.09-0.12 s for 8.2e5 particles
/// (1.6e6 triangles). What it does not see: two
/// parts of the mesh overlapping away from any shared particle (a boundary
/// that crosses itself).
pub fn check_topology(
    points: &[[f64; 2]],
    triangles: &[[u32; 3]],
    bonds: &[Bond],
    forward: &[bool],
) -> Result<(), LatticeError> {
    let n = points.len();
    // Boundary edges at each particle, and the far end of the one leaving
    // it counter-clockwise (where the fan around a boundary particle starts).
    let mut n_boundary = vec![0u32; n];
    let mut start = vec![NONE; n];
    for (b, &fwd) in bonds.iter().zip(forward) {
        if b.triangles[1] == NONE {
            n_boundary[b.i as usize] += 1;
            n_boundary[b.j as usize] += 1;
            if fwd {
                start[b.i as usize] = b.j;
            } else {
                start[b.j as usize] = b.i;
            }
        }
    }
    if let Some(v) = (0..n).find(|&v| n_boundary[v] > 2) {
        return Err(LatticeError::Hinge(v as u32, n_boundary[v] as usize / 2));
    }
    drop(n_boundary);
    // Turns of each particle's fan: corner by corner, the sweep from the
    // edge to the next vertex to the edge to the previous one (less than a
    // half turn, counter-clockwise) crosses the reference ray when it goes
    // from the lower half-plane to the upper one. The reference is +x for
    // an interior particle (so the classes are exact: signs of coordinate
    // differences) and the fan's first edge for a boundary particle (whose
    // own direction counts as upper). One closed fan turning once crosses
    // once; an open fan of less than a full turn starting on the ray never.
    let mut turns = vec![0u32; n];
    let upper = |w: [f64; 2]| w[1] > 0.0 || (w[1] == 0.0 && w[0] > 0.0);
    for tri in triangles {
        let p = tri.map(|v| points[v as usize]);
        // Edge vectors p[k+1] - p[k]; the way back is their exact negative.
        let e: [[f64; 2]; 3] =
            std::array::from_fn(|k| [p[(k + 1) % 3][0] - p[k][0], p[(k + 1) % 3][1] - p[k][1]]);
        for k in 0..3 {
            let v = tri[k] as usize;
            let prev = e[(k + 2) % 3];
            let (mut a, mut b) = (e[k], [-prev[0], -prev[1]]);
            if start[v] != NONE {
                let q = points[start[v] as usize];
                let r = [q[0] - p[k][0], q[1] - p[k][1]];
                let turn = |w: [f64; 2]| [r[0] * w[0] + r[1] * w[1], r[0] * w[1] - r[1] * w[0]];
                a = turn(a);
                b = turn(b);
            }
            if !upper(a) && upper(b) {
                turns[v] += 1;
            }
        }
    }
    for v in 0..n {
        let expected = u32::from(start[v] == NONE);
        if turns[v] != expected {
            return Err(LatticeError::FoldedNode(v as u32, turns[v] as usize));
        }
    }
    drop((turns, start));
    // Pieces: triangles joined through shared edges.
    let mut parent: Vec<u32> = (0..triangles.len() as u32).collect();
    let mut pieces = triangles.len();
    for b in bonds {
        let [t0, t1] = b.triangles;
        if t1 != NONE {
            let (r0, r1) = (find_root(&mut parent, t0), find_root(&mut parent, t1));
            if r0 != r1 {
                parent[r0.max(r1) as usize] = r0.min(r1);
                pieces -= 1;
            }
        }
    }
    if pieces > 1 {
        let other = (0..triangles.len() as u32)
            .find(|&t| find_root(&mut parent, t) != 0)
            .expect("more than one piece");
        return Err(LatticeError::Pieces(pieces, 0, other));
    }
    Ok(())
}

/// Rejects coincident particles (within 1e-12 of the lattice extent), naming them.
fn check_duplicates(points: &[[f64; 2]]) -> Result<(), LatticeError> {
    let mut idx: Vec<u32> = (0..points.len() as u32).collect();
    idx.sort_unstable_by(|&a, &b| {
        let (p, q) = (points[a as usize], points[b as usize]);
        p[0].total_cmp(&q[0]).then(p[1].total_cmp(&q[1]))
    });
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for c in 0..2 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    let tol = 1e-12 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(f64::MIN_POSITIVE);
    for w in idx.windows(2) {
        let (p, q) = (points[w[0] as usize], points[w[1] as usize]);
        if (p[0] - q[0]).abs() <= tol && (p[1] - q[1]).abs() <= tol {
            let (a, b) = (w[0].min(w[1]), w[0].max(w[1]));
            return Err(LatticeError::Duplicate(a, b, p[0], p[1]));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::geometry::{Cutout, Rect};
    use super::*;

    pub(crate) fn beam() -> Domain {
        Domain {
            outer: Rect::from_array([0.0, 0.0, 200.0, 80.0]),
            holes: vec![],
            notches: vec![],
        }
    }

    /// A strip too thin for an even row count keeps columns of spacing h
    /// (the even count there would have crowded them without bound), and a
    /// plate of many rows gets an even count with near-equilateral
    /// triangles.
    #[test]
    fn thin_strips_and_even_rows() {
        for (height, rows) in [(0.5, 1), (1.2, 1), (1.8, 2)] {
            let d = Domain {
                outer: Rect::from_array([0.0, 0.0, 100.0, height]),
                holes: vec![],
                notches: vec![],
            };
            let (_, ny, dx, _) = super::generate::row_layout(&d, 1.0);
            assert_eq!(ny, rows, "height {height}");
            // Columns no closer than 0.9 h (1.8: two rows, 0.96 h apart).
            assert!((0.9..=1.1).contains(&dx), "height {height}: dx {dx}");
        }
        let d = Domain {
            outer: Rect::from_array([0.0, 0.0, 60.0, 60.0]),
            holes: vec![],
            notches: vec![],
        };
        let (_, ny, dx, dy) = super::generate::row_layout(&d, 1.0);
        assert_eq!(ny % 2, 0);
        assert!((dy / dx / (3f64.sqrt() / 2.0) - 1.0).abs() < 0.01, "{dx} {dy}");
    }

    #[test]
    fn beam_lattice_sizes_and_spacing() {
        for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
            let l = Lattice::generate(&beam(), 4.0, s, 1).unwrap();
            let n = l.points.len();
            // docs/SCENES.md: about 1050-1340 particles at h = 4 (the
            // regular rows are an even count, 24 here, 3.33 apart).
            assert!((1000..=1350).contains(&n), "structure {s:?}: {n} particles");
            // Irregular sets and perturbation shorten the nearest neighbour:
            // measured 3.3-3.9 for a nominal 4.
            let h = l.mean_nearest_neighbour();
            assert!((3.0..=4.0).contains(&h), "structure {s:?}: mean NN distance {h}");
            assert!((l.area - 16000.0).abs() < 1e-6, "area {}", l.area);
            // Euler: bonds = particles + triangles - 1 for a simply connected region.
            assert_eq!(l.bonds.len(), n + l.triangles.len() - 1);
        }
    }

    #[test]
    fn holes_and_notches_hold_no_triangle() {
        let d = Domain {
            outer: Rect::from_array([0.0, 0.0, 1.0, 1.0]),
            holes: vec![Cutout {
                name: "hole".into(),
                rect: Rect::from_array([0.6, 0.6, 0.8, 0.8]),
            }],
            notches: vec![Cutout {
                name: "notch".into(),
                rect: Rect::from_array([0.0, 0.49, 0.2, 0.51]),
            }],
        };
        for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
            let l = Lattice::generate(&d, 0.02, s, 3).unwrap();
            assert!(
                (l.area - d.area()).abs() < 1e-9,
                "{s:?}: area {} vs {}",
                l.area,
                d.area()
            );
            for t in &l.triangles {
                let c = t.map(|k| l.points[k as usize]);
                let g = [
                    (c[0][0] + c[1][0] + c[2][0]) / 3.0,
                    (c[0][1] + c[1][1] + c[2][1]) / 3.0,
                ];
                assert!(d.contains(g));
            }
            // Every boundary particle stays on its part's line.
            for p in &l.parts["notch.top"].nodes {
                assert_eq!(l.points[*p as usize][1], 0.51);
            }
            for p in &l.parts["hole.left"].nodes {
                assert_eq!(l.points[*p as usize][0], 0.6);
            }
            // Euler characteristic with one hole: B = N + T.
            assert_eq!(l.bonds.len(), l.points.len() + l.triangles.len());
        }
    }

    #[test]
    fn same_seed_same_lattice_other_seed_other_lattice() {
        let a = Lattice::generate(&beam(), 4.0, Structure::C, 7).unwrap();
        let b = Lattice::generate(&beam(), 4.0, Structure::C, 7).unwrap();
        let c = Lattice::generate(&beam(), 4.0, Structure::C, 8).unwrap();
        assert_eq!(a.points, b.points);
        assert_ne!(a.points, c.points);
        assert_eq!(a.fingerprint(), b.fingerprint());
        assert_ne!(a.fingerprint(), c.fingerprint());
        // One particle moved by one unit in the last place, or one
        // stencil's opposite vertices swapped, changes it.
        let mut d = a.clone();
        d.points[100][0] = f64::from_bits(d.points[100][0].to_bits() + 1);
        assert_ne!(a.fingerprint(), d.fingerprint());
        let mut e = a.clone();
        let b = (0..e.bonds.len())
            .find(|&b| e.stencils[b].kind == StencilKind::Mls)
            .unwrap();
        e.stencils[b].nodes.swap(2, 3);
        assert_ne!(a.fingerprint(), e.fingerprint());
        // The owned parts of a split XOR to the whole.
        let (lo, hi) = (
            a.fingerprint_owned(&|p| p % 3 == 0),
            a.fingerprint_owned(&|p| p % 3 != 0),
        );
        assert_eq!(lo ^ hi, a.fingerprint());
    }

    /// Generated triangles are canonical: smallest id first,
    /// counter-clockwise, sorted, each once; as many as spade's in-plate
    /// faces.
    #[test]
    fn triangles_are_canonical() {
        for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
            let l = Lattice::generate(&beam(), 4.0, s, 3).unwrap();
            for t in &l.triangles {
                assert!(t[0] < t[1] && t[0] < t[2], "{s:?}: {t:?}");
                let [a, b, c] = t.map(|k| l.points[k as usize]);
                let twice = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
                assert!(twice > 0.0, "{s:?}: {t:?} is clockwise");
            }
            assert!(
                l.triangles.windows(2).all(|w| w[0] < w[1]),
                "{s:?}: not sorted, or repeated"
            );
            let g = generate::generate(&beam(), 4.0, s, 3);
            let verts: Vec<Point2<f64>> = g.points.iter().map(|p| Point2::new(p[0], p[1])).collect();
            let edges = g
                .segments
                .iter()
                .map(|&(a, b, _)| [a as usize, b as usize])
                .collect();
            let cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::bulk_load_cdt(verts, edges).unwrap();
            assert_eq!(
                l.triangles.len(),
                cdt.num_inner_faces(),
                "{s:?}: the beam has no cut-out"
            );
        }
    }

    #[test]
    fn retained_bonds_keep_their_stencils_and_order() {
        let full = Lattice::generate(&beam(), 4.0, Structure::C, 3).unwrap();
        let keep: Vec<bool> = (0..full.bonds.len()).map(|b| b % 3 != 1).collect();
        let mut l = full.clone();
        l.retain_bonds(&keep);
        let kept: Vec<usize> = (0..full.bonds.len()).filter(|&b| keep[b]).collect();
        assert_eq!(l.bonds.len(), kept.len());
        assert_eq!(l.stencils.len(), kept.len());
        for (k, &b) in kept.iter().enumerate() {
            let (was, is) = (full.bonds[b], l.bonds[k]);
            assert_eq!((is.i, is.j, is.opposite), (was.i, was.j, was.opposite));
            assert_eq!(is.triangles, [NONE, NONE]);
            assert_eq!(l.stencils[k], full.stencils[b]);
        }
        assert!(l.triangles.is_empty());
        assert_eq!(l.points, full.points);
        assert_eq!(l.parts, full.parts);
    }

    #[test]
    fn duplicates_are_named() {
        let pts = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]];
        let e = triangulate(&pts, vec![], |_| true).unwrap_err();
        assert_eq!(e, LatticeError::Duplicate(1, 3, 1.0, 0.0));
    }

    fn mesh(points: &[[f64; 2]], triangles: &[[u32; 3]]) -> Result<Lattice, LatticeError> {
        Lattice::from_triangles(points.to_vec(), triangles.to_vec(), BTreeMap::new())
    }

    #[test]
    fn sound_meshes_pass_the_topology_check() {
        // A square in two triangles, one given clockwise.
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert!(mesh(&sq, &[[0, 1, 2], [0, 3, 2]]).is_ok());
        // An interior node: four triangles around the centre.
        let mut pts = sq.to_vec();
        pts.push([0.5, 0.5]);
        assert!(mesh(&pts, &[[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]).is_ok());
    }

    #[test]
    fn hinge_of_two_triangles_is_refused() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
        let e = mesh(&pts, &[[0, 1, 2], [0, 3, 4]]).unwrap_err();
        assert_eq!(e, LatticeError::Hinge(0, 2));
        assert!(e.to_string().contains("particle 0 joins 2 pieces"), "{e}");
    }

    #[test]
    fn non_manifold_edge_is_refused() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [0.5, 1.0], [0.5, -1.0], [0.5, 2.0]];
        let e = mesh(&pts, &[[0, 1, 2], [0, 1, 3], [0, 1, 4]]).unwrap_err();
        assert_eq!(e, LatticeError::NonManifold(0, 1, 3, vec![0, 1, 2]));
    }

    #[test]
    fn duplicate_triangles_are_refused() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let e = mesh(&sq, &[[0, 1, 2], [0, 2, 3], [2, 1, 0]]).unwrap_err();
        assert_eq!(e, LatticeError::DuplicateTriangle(0, 2, 0, 1, 2));
    }

    #[test]
    fn fold_over_a_shared_edge_is_refused() {
        // Both triangles above edge (0, 1): they overlap.
        let pts = [[0.0, 0.0], [1.0, 0.0], [0.5, 1.0], [0.5, 0.5]];
        let e = mesh(&pts, &[[0, 1, 2], [0, 1, 3]]).unwrap_err();
        assert_eq!(e, LatticeError::Folded(0, 1, 0, 1));
    }

    #[test]
    fn node_wound_twice_is_refused() {
        // Five triangles of 144 degrees each around node 0: every edge has
        // its triangles on opposite sides, but the fan turns twice.
        let mut pts = vec![[0.0, 0.0]];
        for k in 0..5 {
            let a = (144.0 * k as f64).to_radians();
            pts.push([a.cos(), a.sin()]);
        }
        let tris: Vec<[u32; 3]> = (0..5).map(|k| [0, 1 + k, 1 + (k + 1) % 5]).collect();
        let e = mesh(&pts, &tris).unwrap_err();
        assert_eq!(e, LatticeError::FoldedNode(0, 2));
    }

    #[test]
    fn boundary_node_wound_past_a_full_turn_is_refused() {
        // An open fan of three 144-degree triangles at node 0: 432 degrees.
        let mut pts = vec![[0.0, 0.0]];
        for k in 0..4 {
            let a = (144.0 * k as f64).to_radians();
            let r = 1.0 + 0.1 * k as f64;
            pts.push([r * a.cos(), r * a.sin()]);
        }
        let tris: Vec<[u32; 3]> = (0..3).map(|k| [0, 1 + k, 2 + k]).collect();
        assert_eq!(mesh(&pts, &tris).unwrap_err(), LatticeError::FoldedNode(0, 1));
    }

    #[test]
    fn extra_fan_at_a_boundary_node_is_refused() {
        // Node 0 on the boundary of an open fan (upper half), and besides a
        // closed fan around it on other nodes, sharing no edge: two
        // boundary edges only, so no hinge by count, but a turn too many.
        let mut pts = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
        for k in 0..4 {
            let a = (45.0 + 90.0 * k as f64).to_radians();
            pts.push([0.5 * a.cos(), 0.5 * a.sin()]);
        }
        let tris = [[0, 1, 2], [0, 2, 3], [0, 4, 5], [0, 5, 6], [0, 6, 7], [0, 7, 4]];
        assert_eq!(mesh(&pts, &tris).unwrap_err(), LatticeError::FoldedNode(0, 1));
    }

    #[test]
    fn separate_pieces_are_refused() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [3.0, 0.0],
            [4.0, 0.0],
            [3.0, 1.0],
        ];
        let e = mesh(&pts, &[[0, 1, 2], [3, 4, 5]]).unwrap_err();
        assert_eq!(e, LatticeError::Pieces(2, 0, 1));
    }

    #[test]
    fn collinear_mls_stencil_falls_back_to_triangle() {
        // Bond (0,1) with opposite vertices 2 and 3 on the bond's perpendicular
        // bisector... made collinear with the bond is impossible for a valid
        // triangulation, so build the degenerate case directly.
        let pts = vec![[0.0, 0.0], [2.0, 0.0], [1.0, 1e-9], [1.0, -1.0]];
        let b = Bond {
            i: 0,
            j: 1,
            opposite: [2, 3],
            triangles: [0, 1],
        };
        let s = stencil_of(&pts, &b);
        assert!(matches!(s.kind, StencilKind::Mls | StencilKind::MlsFallback));
        let line = vec![[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [3.0, 0.0]];
        let s = stencil_of(&line, &b);
        assert_eq!(s.kind, StencilKind::MlsFallback);
        assert_eq!(s.node_count(), 3);
    }
}
