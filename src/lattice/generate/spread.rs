//! The generation of the distributed layout (docs/DISTRIBUTED_PLAN.md,
//! stage 5): no member of the team holds the whole set of particles.
//!
//! Each member places the interior particles of its own tiles (the
//! sampling's tiles, [`Tiles::owner`]; for structures b and d the lattice
//! points in them) and keeps, besides them, its ghosts: the other members'
//! particles within [`GHOST_WIDTH`] h of its tiles, which it receives from
//! their owners as they are placed and again after every move. With them
//! it repeats, for its own particles, every step of [`generate_in_team`]:
//! - the sampling, tile by tile with each tile's own random stream (a tile
//!   grows from the particles within about 3.4 h of it, all of which the
//!   member holds, inserted in each cell in the whole set's order);
//! - the smoothing, whose neighbours come from a triangulation of the
//!   member's particles and ghosts, each of an own particle's triangles
//!   checked to have its circumdisk within the ghost width of the
//!   particle's tile (so it is a triangle of the whole set); if a check
//!   fails on any member, the whole set is gathered for the neighbour
//!   search, as the replicated team does;
//! - the perturbation, whose one random stream is passed from member to
//!   member in the order the whole set draws it (its state and the moved
//!   ghosts broadcast after each member's turn: 4 turns per member for a
//!   and c; for b and d one per run of a lattice row that one member owns,
//!   so at least one per row where the owner changes, O(sqrt N) in all,
//!   and every member walks every lattice point to list them);
//! - the ids: a sample sort of the interior particles by Hilbert key
//!   (ties in the order they were placed), as the whole set sorts them,
//!   and the Hilbert parts ([`crate::partition::hilbert_parts`]) counted
//!   from it, to which the particles are then sent.
//!
//! The result is bit for bit the whole set's particles with the whole
//! set's ids, cut into the Hilbert parts (the module's tests check it for
//! teams of 1 to 4 threads on all four structures). What every member
//! still holds whole: the boundary particles (about 4 sqrt(N)), one count
//! per tile, and the perturbation's turn list. The tiles are fixed by the
//! geometry and h (about 16 along the longer side, so 64 of each colour on
//! a square plate, fewer on a strip): beyond that many members some own no
//! tile, and the generation stops spreading its work and memory.

use super::perturbation::{perturbation_rng, Jitter};
use super::sampling::{sample_tile, tile_rng, Grid, Tiles};
use super::smoothing::{centred, smooth, Indexed};
use super::*;

/// Width of the band of other members' particles a member holds around
/// its tiles, in units of h. The sampling needs 3.4 h (the reach of a tile
/// and the cells its candidates check), the smoothing its particles'
/// Delaunay circles (about h), the perturbation 1.1 h plus twice the
/// distance a particle moved in the smoothing, which is checked.
pub const GHOST_WIDTH: f64 = 6.0;

/// One member's share of a generated lattice: its Hilbert part.
#[derive(Debug, Clone)]
pub struct Share {
    /// Every boundary particle (ids `0..n_boundary`), with the boundary
    /// segments and part names.
    pub boundary: Particles,
    /// Particles of the whole lattice.
    pub n: usize,
    /// This member's particles' ids, ascending (its boundary particles
    /// first, then its interior ones).
    pub ids: Vec<u32>,
    /// Their coordinates.
    pub points: Vec<[f64; 2]>,
    /// The parts' first positions in the numbering by (part, id) of
    /// [`crate::partition::DofMap::from_parts`], one more than members.
    pub starts: Vec<u32>,
    /// Every boundary particle's position in that numbering.
    pub boundary_new: Vec<u32>,
    /// Whether the smoothing's neighbours came from the members' own
    /// triangulations (false: from the gathered whole set, or no
    /// smoothing).
    pub local_smoothing: bool,
}

impl Share {
    /// This member's share after a repartition: `own` are the particles it
    /// owns now (lattice id, coordinates, the member that owns it next),
    /// which go to their new owners; the result is numbered as
    /// [`crate::partition::DofMap::from_parts`] numbers the new parts (by
    /// part, then id), the same rule as the Hilbert share's, so
    /// [`crate::lattice::Lattice::from_share`] builds the new part from it.
    /// `boundary`, `n` and `local_smoothing` are the old share's. Fails (on
    /// every member alike) where a member would own no particle, or the
    /// boundary particles' new owners do not name each once. Collective.
    pub fn regroup(
        boundary: Particles,
        n: usize,
        own: &[(u32, [f64; 2], u32)],
        local_smoothing: bool,
        team: &dyn Team,
    ) -> Result<Share, String> {
        let size = team.size();
        let nb = boundary.n_boundary;
        if !team.all(own.iter().all(|o| (o.2 as usize) < size)) {
            return Err(format!("the repartition named a part outside 0..{size}"));
        }
        let mut out: Vec<Vec<f64>> = vec![Vec::new(); size];
        let mut bpart_mine: Vec<u32> = Vec::new();
        for &(id, p, to) in own {
            out[to as usize].extend([f64::from(id), p[0], p[1]]);
            if (id as usize) < nb {
                bpart_mine.extend([id, to]);
            }
        }
        let mut mine = received(team, &out);
        drop(out);
        mine.sort_unstable_by_key(|m| m.0);
        let counts = team.gather_u32(&[mine.len() as u32]);
        let mut starts = vec![0u32; size + 1];
        for (m, &c) in counts.iter().enumerate() {
            starts[m + 1] = starts[m] + c;
        }
        if let Some(m) = counts.iter().position(|&c| c == 0) {
            return Err(format!(
                "the repartition left member {m} of {size} without particles"
            ));
        }
        let mut bpart = vec![u32::MAX; nb];
        let mut twice = None;
        for q in team.gather_u32(&bpart_mine).chunks_exact(2) {
            let (j, to) = (q[0] as usize, q[1]);
            if bpart[j] != u32::MAX {
                twice = Some(j);
            }
            bpart[j] = to;
        }
        if starts[size] as usize != n || twice.is_some() || bpart.contains(&u32::MAX) {
            let boundary = match (twice, bpart.iter().position(|&b| b == u32::MAX)) {
                (Some(j), _) => format!(", boundary particle {j} owned twice"),
                (None, Some(j)) => format!(", boundary particle {j} owned by no member"),
                (None, None) => String::new(),
            };
            return Err(format!(
                "the repartition's owners do not name each of the {n} particles once ({} named{boundary})",
                starts[size]
            ));
        }
        // A part's boundary particles come first in its numbering (their
        // ids are the smallest), in id order.
        let mut seen = vec![0u32; size];
        let boundary_new = bpart
            .iter()
            .map(|&m| {
                seen[m as usize] += 1;
                starts[m as usize] + seen[m as usize] - 1
            })
            .collect();
        let (ids, points) = mine.into_iter().unzip();
        Ok(Share {
            boundary,
            n,
            ids,
            points,
            starts,
            boundary_new,
            local_smoothing,
        })
    }
}

/// Sends `out[m]` (particles as id, x, y) to member m; the particles every
/// member sent to this one.
fn received(team: &dyn Team, out: &[Vec<f64>]) -> Vec<(u32, [f64; 2])> {
    team.exchange(out)
        .concat()
        .chunks_exact(3)
        .map(|q| (q[0] as u32, [q[1], q[2]]))
        .collect()
}

/// A member's particles while they are placed.
struct Placed {
    /// Own interior particles in the order they were placed: (key of that
    /// order, position).
    own: Vec<(u64, [f64; 2])>,
    /// Ghosts (key, position), grouped by their owner, in the order it sent
    /// them.
    ghosts: Vec<(u64, [f64; 2])>,
    /// The ghosts member m owns: `ghosts[from[m].clone()]`.
    from: Vec<std::ops::Range<usize>>,
    /// The own particles (indices into `own`) that are member m's ghosts,
    /// in the order they were sent.
    to: Vec<Vec<u32>>,
}

impl Placed {
    /// Sends every member the current positions of its ghosts that this
    /// member owns, and takes its own ghosts' positions from their owners.
    fn refresh(&mut self, team: &dyn Team) {
        let out: Vec<Vec<f64>> = self
            .to
            .iter()
            .map(|l| l.iter().flat_map(|&i| self.own[i as usize].1).collect())
            .collect();
        for (m, got) in team.exchange(&out).iter().enumerate() {
            for (g, q) in self.ghosts[self.from[m].clone()]
                .iter_mut()
                .zip(got.chunks_exact(2))
            {
                g.1 = [q[0], q[1]];
            }
        }
    }
}

/// The members other than `me` with a tile within `d` of `p`, ascending.
fn targets(tiles: &Tiles, p: [f64; 2], d: f64, me: usize, out: &mut Vec<usize>) {
    out.clear();
    if me != usize::MAX && tiles.deep_inside(p, d) && tiles.owner(tiles.tile_of(p)) == me {
        return;
    }
    for t in tiles.near(p, d) {
        let m = tiles.owner(t);
        if m != me && !out.contains(&m) {
            out.push(m);
        }
    }
    out.sort_unstable();
}

/// As [`generate_in_team`], each member placing and keeping only its own
/// share (see the module's documentation). Collective over `team`.
///
/// Fails (on every member) where a particle moved further in the smoothing
/// than the perturbation's ghosts cover, or the lattice would have more
/// particles than 32-bit ids number.
pub fn generate_share(
    domain: &Domain,
    h: f64,
    structure: Structure,
    seed: u64,
    perturbation: f64,
    team: &dyn Team,
) -> Result<Share, String> {
    let loops = domain.loops();
    let (hx, hy) = spacings(domain, h, structure);
    let bp = boundary_particles(&loops, h, hx, hy);
    let tiles = Tiles::new(domain, h, team.size());
    let own_tiles: Vec<usize> = (0..tiles.len())
        .filter(|&t| tiles.owner(t) == team.rank())
        .collect();
    let perturbed = matches!(structure, Structure::C | Structure::D);
    let mut local_smoothing = false;
    let (mut placed, turns) = match structure {
        Structure::A | Structure::C => {
            let (mut placed, turns) = sample(domain, &loops, &bp.points, h, seed, &tiles, &own_tiles, team);
            let start: Vec<[f64; 2]> = placed.own.iter().map(|o| o.1).collect();
            local_smoothing = smooth_share(domain, &loops, &bp.points, &mut placed, h, &tiles, team);
            // The perturbation's ghosts were chosen where the particles
            // were placed: they cover its checks while no particle moved
            // more than (GHOST_WIDTH - 1.1) / 2 h in the smoothing.
            let far = placed
                .own
                .iter()
                .zip(&start)
                .map(|(o, s)| (o.1[0] - s[0]).hypot(o.1[1] - s[1]))
                .fold(0.0, f64::max);
            if !team.all(!perturbed || far < 0.5 * (GHOST_WIDTH - 1.1) * h) {
                return Err(format!(
                    "the distributed generation's ghosts do not cover the perturbation: a particle moved {:.2} h in the smoothing (at most {:.2} h), here or on another rank; use -lattice_layout replicated",
                    far / h,
                    0.5 * (GHOST_WIDTH - 1.1)
                ));
            }
            (placed, turns)
        }
        Structure::B | Structure::D => rows(domain, &loops, h, &tiles, perturbed, team),
    };
    if perturbed {
        let w = (domain, loops.as_slice(), bp.points.as_slice(), h);
        perturb_share(
            w,
            &mut placed,
            perturbation,
            seed,
            &tiles,
            &own_tiles,
            &turns,
            team,
        );
    }
    Ok(Share {
        local_smoothing,
        ..share_out(bp, placed.own, team)?
    })
}

/// The window of a grid of cells of side `cell` (from the plate's lower
/// left corner, `n` cells along x and y) over `own`'s tiles widened by
/// `margin`.
fn window(tiles: &Tiles, own: &[usize], cell: f64, margin: f64, n: [usize; 2]) -> [usize; 4] {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &t in own {
        let c = tiles.cells(t);
        lo[0] = lo[0].min(c[0] as f64 * tiles.cell);
        hi[0] = hi[0].max(c[1] as f64 * tiles.cell);
        lo[1] = lo[1].min(c[2] as f64 * tiles.cell);
        hi[1] = hi[1].max(c[3] as f64 * tiles.cell);
    }
    if own.is_empty() {
        return [0, 1, 0, 1];
    }
    let a = |v: f64| ((v - margin) / cell).floor().max(0.0) as usize;
    let b = |v: f64, n: usize| (((v + margin) / cell).ceil() as usize + 1).min(n);
    [a(lo[0]), b(hi[0], n[0]), a(lo[1]), b(hi[1], n[1])]
}

/// The Poisson-disc sampling of structures a and c, each member sampling
/// its own tiles (the tiles, streams and colours of `poisson_disc`); the
/// particles within the ghost width of another member's tiles are sent to
/// it after each colour. Also returns the perturbation's turns.
#[allow(clippy::too_many_arguments)]
fn sample(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    h: f64,
    seed: u64,
    tiles: &Tiles,
    own_tiles: &[usize],
    team: &dyn Team,
) -> (Placed, Vec<(usize, u64, u64)>) {
    let (me, size) = (team.rank(), team.size());
    let reach = GHOST_WIDTH * h;
    let win = window(
        tiles,
        own_tiles,
        tiles.cell,
        reach + tiles.cell,
        [tiles.gw, tiles.gh],
    );
    let mut g = Grid::new(tiles, win);
    for &p in boundary {
        if g.holds_point(p) {
            g.insert(p);
        }
    }
    let mut in_tile: Vec<Vec<[f64; 2]>> = vec![Vec::new(); tiles.len()];
    // (owner, tile, index in the tile, position) of each ghost; (tile,
    // index) of each own particle sent to member m.
    let mut ghosts: Vec<(usize, usize, u64, [f64; 2])> = Vec::new();
    let mut sent: Vec<Vec<(usize, u64)>> = vec![Vec::new(); size];
    let mut to = Vec::new();
    for colour in 0..4 {
        let mut out = vec![Vec::new(); size];
        for &t in own_tiles.iter().filter(|&&t| tiles.colour(t) == colour) {
            let before = g.pts.len();
            sample_tile(domain, loops, &mut g, tiles.cells(t), tiles.r, tile_rng(seed, t));
            in_tile[t] = g.pts[before..].to_vec();
            for (k, &p) in in_tile[t].iter().enumerate() {
                targets(tiles, p, reach, me, &mut to);
                for &m in &to {
                    out[m].extend([t as f64, k as f64, p[0], p[1]]);
                    sent[m].push((t, k as u64));
                }
            }
        }
        // A cell belongs to one tile, so its particles are inserted in the
        // whole set's order (boundary ones, then its tile's in turn).
        for (m, got) in team.exchange(&out).iter().enumerate() {
            for q in got.chunks_exact(4) {
                let p = [q[2], q[3]];
                if g.holds_point(p) {
                    g.insert(p);
                }
                ghosts.push((m, q[0] as usize, q[1] as u64, p));
            }
        }
    }
    // Positions in the whole set's order: colour by colour, tile by tile.
    let mut count = vec![0.0; tiles.len()];
    for &t in own_tiles {
        count[t] = in_tile[t].len() as f64;
    }
    team.sum(&mut count);
    let mut first = vec![0u64; tiles.len()];
    let mut at = 0u64;
    let mut turns = Vec::new();
    for colour in 0..4 {
        let mut run: Option<(usize, u64, u64)> = None;
        for t in tiles.of_colour(colour) {
            first[t] = at;
            at += count[t] as u64;
            let m = tiles.owner(t);
            match &mut run {
                Some(r) if r.0 == m => r.2 = at,
                _ => {
                    turns.extend(run.take());
                    run = Some((m, first[t], at));
                }
            }
        }
        turns.extend(run);
    }
    let mut own = Vec::new();
    let mut own_at = vec![0u32; tiles.len()];
    for colour in 0..4 {
        for &t in own_tiles.iter().filter(|&&t| tiles.colour(t) == colour) {
            own_at[t] = own.len() as u32;
            own.extend(
                in_tile[t]
                    .iter()
                    .enumerate()
                    .map(|(k, &p)| (first[t] + k as u64, p)),
            );
        }
    }
    let to: Vec<Vec<u32>> = sent
        .iter()
        .map(|l| l.iter().map(|&(t, k)| own_at[t] + k as u32).collect())
        .collect();
    ghosts.sort_by_key(|g| g.0);
    let mut from = vec![0..0; size];
    for m in 0..size {
        let a = ghosts.partition_point(|g| g.0 < m);
        let b = ghosts.partition_point(|g| g.0 <= m);
        from[m] = a..b;
    }
    let ghosts = ghosts.into_iter().map(|(_, t, k, p)| (first[t] + k, p)).collect();
    (
        Placed {
            own,
            ghosts,
            from,
            to,
        },
        turns,
    )
}

/// The regular rows of structures b and d, each member keeping the lattice
/// points in its tiles (keyed by row and column, the whole set's order);
/// the ghosts are sent once, if the points are to be perturbed (d). Also
/// returns the perturbation's turns: the runs of points, row by row, that
/// one member owns.
fn rows(
    domain: &Domain,
    loops: &[Vec<Edge>],
    h: f64,
    tiles: &Tiles,
    ghosts_too: bool,
    team: &dyn Team,
) -> (Placed, Vec<(usize, u64, u64)>) {
    let (me, size) = (team.rank(), team.size());
    let o = domain.outer;
    let (nx, ny, dx, dy) = row_layout(domain, h);
    let clearance = 0.45 * h;
    let mut own = Vec::new();
    let mut turns: Vec<(usize, u64, u64)> = Vec::new();
    for r in 0..=ny {
        let y = o.y0 + r as f64 * dy;
        let shift = if r % 2 == 1 { 0.5 * dx } else { 0.0 };
        for c in 0..=nx {
            let q = [o.x0 + shift + c as f64 * dx, y];
            let key = (r * (nx + 1) + c) as u64;
            let m = tiles.owner(tiles.tile_of(q));
            match turns.last_mut() {
                Some(t) if t.0 == m => t.2 = key + 1,
                _ => turns.push((m, key, key + 1)),
            }
            if m == me && domain.contains(q) && domain.clear_of_boundary(q, loops, clearance) {
                own.push((key, q));
            }
        }
    }
    let reach = GHOST_WIDTH * h;
    let mut out = vec![Vec::new(); size];
    let mut to = vec![Vec::new(); size];
    if !ghosts_too {
        let alone = Placed {
            own,
            ghosts: Vec::new(),
            from: vec![0..0; size],
            to,
        };
        return (alone, turns);
    }
    let mut near = Vec::new();
    for (i, &(key, p)) in own.iter().enumerate() {
        targets(tiles, p, reach, me, &mut near);
        for &m in &near {
            out[m].extend([key as f64, p[0], p[1]]);
            to[m].push(i as u32);
        }
    }
    let (mut ghosts, mut from) = (Vec::new(), Vec::new());
    for got in team.exchange(&out) {
        let a = ghosts.len();
        ghosts.extend(got.chunks_exact(3).map(|q| (q[0] as u64, [q[1], q[2]])));
        from.push(a..ghosts.len());
    }
    (
        Placed {
            own,
            ghosts,
            from,
            to,
        },
        turns,
    )
}

/// The smoothing of `smooth` on a member's share: its own particles move,
/// their ghosts follow after every sweep. Returns whether the neighbours
/// came from the members' own triangulations.
fn smooth_share(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    pl: &mut Placed,
    h: f64,
    tiles: &Tiles,
    team: &dyn Team,
) -> bool {
    use spade::{DelaunayTriangulation, Triangulation};
    let me = team.rank();
    let nb = boundary.len() as u64;
    let reach = GHOST_WIDTH * h;
    // The local set: boundary particles near an own tile, own particles,
    // ghosts; with their ids in the whole set (boundary j, interior nb +
    // position).
    let mut near = Vec::new();
    let mut ids: Vec<u64> = Vec::new();
    let mut pos: Vec<[f64; 2]> = Vec::new();
    for (j, &p) in boundary.iter().enumerate() {
        targets(tiles, p, reach, usize::MAX, &mut near);
        if near.contains(&me) {
            ids.push(j as u64);
            pos.push(p);
        }
    }
    let first_own = pos.len();
    for &(k, p) in pl.own.iter().chain(&pl.ghosts) {
        ids.push(nb + k);
        pos.push(p);
    }
    let n_own = pl.own.len();
    // Each own particle's neighbours (local indices, in id order), or None
    // where a check fails.
    let neighbours = || -> Option<(Vec<usize>, Vec<u32>)> {
        let verts: Vec<Indexed> = pos
            .iter()
            .enumerate()
            .map(|(k, p)| Indexed {
                p: spade::Point2::new(p[0], p[1]),
                k: k as u32,
            })
            .collect();
        let dt = DelaunayTriangulation::<Indexed>::bulk_load(verts).ok()?;
        if dt.num_vertices() != pos.len() {
            return None;
        }
        let own = |k: usize| k >= first_own && k < first_own + n_own;
        // Every triangle at an own particle must have its circle within
        // reach of that particle's tile (else None), so that no particle
        // this member lacks can be in it: one circle per triangle, checked
        // against each own corner.
        for f in dt.inner_faces() {
            let vs = f.vertices();
            if !vs.iter().any(|v| own(v.data().k as usize)) {
                continue;
            }
            let [a, b, c] = vs.map(|u| [u.position().x, u.position().y]);
            let (cx, cy, r) = crate::lattice::local::circumcircle(a, b, c)?;
            for v in vs {
                let k = v.data().k as usize;
                if own(k) && tiles.distance(tiles.tile_of(pos[k]), [cx, cy]) + r >= reach {
                    return None;
                }
            }
        }
        // Degrees first, then the lists in place (CSR by own index); an own
        // particle's star must be closed (no edge on the hull).
        let mut ptr = vec![0usize; n_own + 1];
        for v in dt.vertices() {
            let k = v.data().k as usize;
            if own(k) {
                ptr[k - first_own + 1] = v.out_edges().count();
            }
        }
        for m in 0..n_own {
            ptr[m + 1] += ptr[m];
        }
        let mut flat = vec![0u32; ptr[n_own]];
        for v in dt.vertices() {
            let k = v.data().k as usize;
            if !own(k) {
                continue;
            }
            let list = &mut flat[ptr[k - first_own]..ptr[k - first_own + 1]];
            for (slot, e) in list.iter_mut().zip(v.out_edges()) {
                e.face().as_inner()?;
                *slot = e.to().data().k;
            }
            list.sort_unstable_by_key(|&l| ids[l as usize]);
        }
        Some((ptr, flat))
    };
    let found = neighbours();
    if !team.all(found.is_some()) {
        // The whole set's neighbour search, as the replicated team does.
        let mine: Vec<f64> = pl.own.iter().flat_map(|&(k, p)| [k as f64, p[0], p[1]]).collect();
        let mut all: Vec<(u64, [f64; 2])> = team
            .gather(&mine)
            .chunks_exact(3)
            .map(|q| (q[0] as u64, [q[1], q[2]]))
            .collect();
        all.sort_by_key(|a| a.0);
        let mut interior: Vec<[f64; 2]> = all.into_iter().map(|a| a.1).collect();
        smooth(
            domain,
            loops,
            boundary,
            &mut interior,
            h,
            SMOOTHING_SWEEPS,
            &Alone,
            0.0,
        );
        for (k, p) in pl.own.iter_mut().chain(pl.ghosts.iter_mut()) {
            *p = interior[*k as usize];
        }
        return false;
    }
    let (ptr, nbrs) = found.expect("agreed");
    for _ in 0..SMOOTHING_SWEEPS {
        let moved: Vec<[f64; 2]> = (0..n_own)
            .map(|m| {
                let around = nbrs[ptr[m]..ptr[m + 1]].iter().map(|&l| pos[l as usize]);
                centred(domain, loops, h, pos[first_own + m], around)
            })
            .collect();
        for (o, q) in pl.own.iter_mut().zip(moved) {
            o.1 = q;
        }
        pl.refresh(team);
        for (k, &(_, p)) in pl.own.iter().chain(&pl.ghosts).enumerate() {
            pos[first_own + k] = p;
        }
    }
    true
}

/// The perturbation of `perturb` on a member's share: the one random
/// stream is drawn by the members in `turns` (owner, first key, end key)
/// in the whole set's order, the state and the moved ghosts broadcast
/// after each turn.
#[allow(clippy::too_many_arguments)]
fn perturb_share(
    (domain, loops, boundary, h): (&Domain, &[Vec<Edge>], &[[f64; 2]], f64),
    pl: &mut Placed,
    amplitude: f64,
    seed: u64,
    tiles: &Tiles,
    own_tiles: &[usize],
    turns: &[(usize, u64, u64)],
    team: &dyn Team,
) {
    let me = team.rank();
    let o = domain.outer;
    let n = [
        (o.width() / h).ceil() as usize + 1,
        (o.height() / h).ceil() as usize + 1,
    ];
    let win = window(tiles, own_tiles, h, (GHOST_WIDTH + 2.0) * h, n);
    let mut j = Jitter::new(domain, loops, h, amplitude, Some(win));
    let inside = |p: [f64; 2]| {
        let (cx, cy) = (
            ((p[0] - o.x0) / h).max(0.0) as usize,
            ((p[1] - o.y0) / h).max(0.0) as usize,
        );
        cx >= win[0] && cx < win[1] && cy >= win[2] && cy < win[3]
    };
    for &p in boundary.iter().filter(|&&p| inside(p)) {
        j.add(p);
    }
    let own_at: Vec<u32> = pl.own.iter().map(|o| j.add(o.1)).collect();
    let ghost_at: std::collections::HashMap<u64, u32> = pl.ghosts.iter().map(|g| (g.0, j.add(g.1))).collect();
    let mut shared = vec![false; pl.own.len()];
    for l in &pl.to {
        for &i in l {
            shared[i as usize] = true;
        }
    }
    let mut rng = perturbation_rng(seed);
    for &(owner, lo, hi) in turns {
        let mut msg = Vec::new();
        if owner == me {
            let a = pl.own.partition_point(|o| o.0 < lo);
            let b = pl.own.partition_point(|o| o.0 < hi);
            for i in a..b {
                let old = pl.own[i].1;
                let q = j.shift(own_at[i], &mut rng);
                pl.own[i].1 = q;
                if shared[i] && q != old {
                    msg.extend([pl.own[i].0 as f64, q[0], q[1]]);
                }
            }
            let state = rng.state().map(f64::from_bits);
            msg.splice(0..0, state);
        }
        let got = team.gather(&msg);
        let state: [u64; 4] = std::array::from_fn(|k| got[k].to_bits());
        rng = Rng::from_state(state);
        for q in got[4..].chunks_exact(3) {
            if let Some(&k) = ghost_at.get(&(q[0] as u64)) {
                j.set(k, [q[1], q[2]]);
            }
        }
    }
}

/// The ids and the Hilbert parts of the placed particles (`own`: this
/// member's, keyed in the whole set's order), and each member's part sent
/// to it.
fn share_out(boundary: Particles, own: Vec<(u64, [f64; 2])>, team: &dyn Team) -> Result<Share, String> {
    let (me, size) = (team.rank(), team.size());
    let nb = boundary.n_boundary;
    // The frame of every particle (the boundary's box holds the interior,
    // but the whole set's frame is taken, as hilbert_parts takes it).
    let (mut lo, mut hi) = HilbertFrame::bounds(&boundary.points);
    let (ilo, ihi) = HilbertFrame::bounds(&own.iter().map(|o| o.1).collect::<Vec<_>>());
    let boxes = team.gather(&[
        ilo[0].min(lo[0]),
        ilo[1].min(lo[1]),
        ihi[0].max(hi[0]),
        ihi[1].max(hi[1]),
    ]);
    for b in boxes.chunks_exact(4) {
        lo = [lo[0].min(b[0]), lo[1].min(b[1])];
        hi = [hi[0].max(b[2]), hi[1].max(b[3])];
    }
    let frame = HilbertFrame::new(lo, hi);
    // Sample sort by (Hilbert key, placement order).
    let mut items: Vec<(u64, u64, [f64; 2])> = own.into_iter().map(|(k, p)| (frame.key(p), k, p)).collect();
    items.sort_unstable_by_key(|i| (i.0, i.1));
    if size > 1 {
        let samples: Vec<f64> = (1..size)
            .filter(|_| !items.is_empty())
            .flat_map(|s| {
                let i = &items[s * items.len() / size];
                [i.0 as f64, i.1 as f64]
            })
            .collect();
        let mut all: Vec<(u64, u64)> = team
            .gather(&samples)
            .chunks_exact(2)
            .map(|q| (q[0] as u64, q[1] as u64))
            .collect();
        all.sort_unstable();
        let splitters: Vec<(u64, u64)> = (1..size)
            .filter(|_| !all.is_empty())
            .map(|s| all[s * all.len() / size])
            .collect();
        let mut out = vec![Vec::new(); size];
        for i in &items {
            let b = splitters.partition_point(|&s| s <= (i.0, i.1));
            out[b].extend([i.0 as f64, i.1 as f64, i.2[0], i.2[1]]);
        }
        items = team
            .exchange(&out)
            .concat()
            .chunks_exact(4)
            .map(|q| (q[0] as u64, q[1] as u64, [q[2], q[3]]))
            .collect();
        items.sort_unstable_by_key(|i| (i.0, i.1));
    }
    let counts = team.gather(&[items.len() as f64]);
    let before: u64 = counts[..me].iter().map(|&c| c as u64).sum();
    let n_interior: u64 = counts.iter().map(|&c| c as u64).sum();
    let n = nb as u64 + n_interior;
    if n >= u64::from(u32::MAX) {
        return Err(format!("{n} particles: more than 32-bit ids number"));
    }
    // Positions along the curve of every particle (ties: boundary first,
    // then by id), and the parts cut from them as hilbert_parts cuts.
    let mut bkeys: Vec<(u64, u32)> = boundary
        .points
        .iter()
        .enumerate()
        .map(|(j, &p)| (frame.key(p), j as u32))
        .collect();
    bkeys.sort_unstable();
    let part = |m: u64| ((m as u128 * size as u128) / n as u128) as usize;
    let mut below = vec![0.0; nb];
    for &(k, j) in &bkeys {
        below[j as usize] = items.partition_point(|i| i.0 < k) as f64;
    }
    team.sum(&mut below);
    let mut bpart = vec![0usize; nb];
    for (r, &(_, j)) in bkeys.iter().enumerate() {
        bpart[j as usize] = part(below[j as usize] as u64 + r as u64);
    }
    let mut out = vec![Vec::new(); size];
    for (r, i) in items.iter().enumerate() {
        let id = nb as u64 + before + r as u64;
        let m = before + r as u64 + bkeys.partition_point(|b| b.0 <= i.0) as u64;
        out[part(m)].extend([id as f64, i.2[0], i.2[1]]);
    }
    drop(items);
    let mut mine = received(team, &out);
    mine.sort_unstable_by_key(|m| m.0);
    let starts: Vec<u32> = (0..=size)
        .map(|r| ((r as u128 * n as u128).div_ceil(size as u128)) as u32)
        .collect();
    let mut seen = vec![0u32; size];
    let mut boundary_new = vec![0u32; nb];
    for j in 0..nb {
        boundary_new[j] = starts[bpart[j]] + seen[bpart[j]];
        seen[bpart[j]] += 1;
    }
    let (mut ids, mut points): (Vec<u32>, Vec<[f64; 2]>) = (0..nb)
        .filter(|&j| bpart[j] == me)
        .map(|j| (j as u32, boundary.points[j]))
        .unzip();
    ids.extend(mine.iter().map(|m| m.0));
    points.extend(mine.iter().map(|m| m.1));
    Ok(Share {
        boundary,
        n: n as usize,
        ids,
        points,
        starts,
        boundary_new,
        local_smoothing: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::test_support::{notched, plate_with_hole, Threads};
    use crate::partition::{hilbert_parts, DofMap};

    /// `Share::regroup` refuses, on every member alike, new owners outside
    /// the team, a member left without particles and a boundary particle
    /// that two members own; a valid regroup (every particle to member 0
    /// but the last) is numbered as `DofMap::from_parts` numbers it.
    #[test]
    fn regroup_refuses_bad_owners_on_every_member() {
        let d = plate_with_hole();
        let g = generate_with(&d, 2.0, Structure::A, 3, PERTURBATION);
        let nb = g.n_boundary;
        let n = g.points.len();
        let last = n as u32 - 1;
        let boundary = Particles {
            points: g.points[..nb].to_vec(),
            n_boundary: nb,
            segments: g.segments.clone(),
            part_names: g.part_names.clone(),
        };
        // Member 0 owns every particle and sends particle k to `to(k)`;
        // with `twice`, member 1 owns boundary particle 0 as well.
        let run = |to: fn(u32, u32) -> u32, twice: bool| -> Vec<Result<Share, String>> {
            let handles: Vec<_> = Threads::team(2)
                .into_iter()
                .map(|t| {
                    let (b, pts) = (boundary.clone(), g.points.clone());
                    std::thread::spawn(move || {
                        let own: Vec<(u32, [f64; 2], u32)> = match t.rank() {
                            0 => (0..n as u32).map(|k| (k, pts[k as usize], to(k, last))).collect(),
                            _ if twice => vec![(0, pts[0], 1)],
                            _ => Vec::new(),
                        };
                        Share::regroup(b, n, &own, false, &t)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        };
        let split: fn(u32, u32) -> u32 = |k, last| u32::from(k == last);
        type Owners = fn(u32, u32) -> u32;
        let cases: [(&str, Owners, bool, &str); 3] = [
            (
                "outside",
                |k, _| if k == 5 { 2 } else { 0 },
                false,
                "outside 0..2",
            ),
            ("empty", |_, _| 0, false, "member 1 of 2 without particles"),
            ("twice", split, true, "boundary particle 0 owned twice"),
        ];
        for (what, to, twice, message) in cases {
            for (m, r) in run(to, twice).into_iter().enumerate() {
                let e = r
                    .err()
                    .unwrap_or_else(|| panic!("{what}: member {m} accepted it"));
                assert!(e.contains(message), "{what}: member {m}: {e}");
            }
        }
        let parts: Vec<i32> = (0..n as u32).map(|k| split(k, last) as i32).collect();
        let map = DofMap::from_parts(&parts, 2);
        for (m, r) in run(split, false).into_iter().enumerate() {
            let sh = r.unwrap();
            assert_eq!(sh.starts, map.starts, "member {m}");
            assert_eq!(sh.boundary_new, map.new_of_old[..nb].to_vec(), "member {m}");
            let want: Vec<u32> = map.owned(m).map(|q| map.old_of_new[q as usize]).collect();
            assert_eq!(sh.ids, want, "member {m}: ids");
            assert!(
                sh.ids
                    .iter()
                    .zip(&sh.points)
                    .all(|(&k, p)| p[0].to_bits() == g.points[k as usize][0].to_bits()
                        && p[1].to_bits() == g.points[k as usize][1].to_bits()),
                "member {m}: coordinates"
            );
        }
    }

    /// Each member's share is its Hilbert part of the whole set bit for
    /// bit: the same ids, coordinates and numbering as `generate_with`,
    /// `hilbert_parts` and `DofMap::from_parts` on the whole set, for
    /// teams of 1 to 4 threads on every structure.
    #[test]
    fn shares_are_the_whole_sets_parts() {
        for (domain, h) in [(plate_with_hole(), 2.0), (notched(), 0.02)] {
            for s in [Structure::A, Structure::B, Structure::C, Structure::D] {
                let whole = generate_with(&domain, h, s, 7, PERTURBATION);
                for size in 1..=4 {
                    let map = DofMap::from_parts(&hilbert_parts(&whole.points, size).unwrap(), size);
                    let handles: Vec<_> = Threads::team(size)
                        .into_iter()
                        .map(|t| {
                            let d = domain.clone();
                            std::thread::spawn(move || generate_share(&d, h, s, 7, PERTURBATION, &t).unwrap())
                        })
                        .collect();
                    for (r, sh) in handles.into_iter().map(|t| t.join().unwrap()).enumerate() {
                        assert_eq!(sh.n, whole.points.len(), "{s:?} {size} {r}");
                        assert_eq!(sh.boundary.points, whole.points[..whole.n_boundary].to_vec());
                        assert_eq!(sh.starts, map.starts, "{s:?} {size} {r}");
                        assert_eq!(sh.local_smoothing, matches!(s, Structure::A | Structure::C));
                        let want: Vec<u32> = map.owned(r).map(|k| map.old_of_new[k as usize]).collect();
                        assert_eq!(sh.ids, want, "{s:?}, member {r} of {size}");
                        for (&id, p) in sh.ids.iter().zip(&sh.points) {
                            let q = whole.points[id as usize];
                            assert!(
                                p[0].to_bits() == q[0].to_bits() && p[1].to_bits() == q[1].to_bits(),
                                "{s:?}, member {r} of {size}, particle {id}"
                            );
                        }
                        for j in 0..whole.n_boundary {
                            assert_eq!(sh.boundary_new[j], map.new_of_old[j]);
                        }
                    }
                }
            }
        }
    }
}
