//! Particle generators for the four lattice structures of docs/SCENES.md:
//! a (unstructured Poisson-disc point set), b (regular triangular lattice),
//! c (a perturbed), d (b perturbed). Boundary particles are placed on the
//! boundary edges at spacing close to h and never move.

use super::geometry::{Domain, Edge};
use super::rng::Rng;
use serde::{Deserialize, Serialize};

/// Lattice structure (paper Table 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Structure {
    /// Slightly irregular: a Poisson-disc point set of spacing h.
    A,
    /// Regular: equilateral triangular lattice of spacing h.
    B,
    /// Structure a with interior particles moved by up to 0.2 h.
    C,
    /// Structure b with interior particles moved by up to 0.2 h.
    D,
}

impl Structure {
    /// Parses `a|b|c|d`.
    pub fn parse(s: &str) -> Option<Structure> {
        match s {
            "a" => Some(Structure::A),
            "b" => Some(Structure::B),
            "c" => Some(Structure::C),
            "d" => Some(Structure::D),
            _ => None,
        }
    }
    /// The letter.
    pub fn name(self) -> &'static str {
        match self {
            Structure::A => "a",
            Structure::B => "b",
            Structure::C => "c",
            Structure::D => "d",
        }
    }
}

/// Radius of the random offset of structures c and d, in units of h.
pub const PERTURBATION: f64 = 0.2;
/// Poisson-disc radius of structure a in units of h. With 0.8 the particle
/// count matches the regular lattice of spacing h to within ~10 % (the beam
/// at h = 4 has 1000-1250 particles, as docs/SCENES.md says); the mean
/// nearest-neighbour distance then comes out near 0.9 h (reported as
/// `h_mean_nn` in summary.json).
pub const POISSON_RADIUS: f64 = 0.8;

/// Laplacian smoothing sweeps applied to structure a, as a mesh generator
/// does to its nodes: raw Poisson-disc sets make a lattice about 14 % too
/// soft, smoothed ones behave like the mesh-generator point sets docs/SCENES.md
/// has in mind.
pub const SMOOTHING_SWEEPS: usize = 4;

/// Generated particles: boundary particles first, then interior ones, and
/// the boundary segments between consecutive boundary particles with the
/// part each belongs to.
#[derive(Debug, Clone)]
pub struct Particles {
    /// Coordinates.
    pub points: Vec<[f64; 2]>,
    /// How many of `points` (the first ones) lie on the boundary.
    pub n_boundary: usize,
    /// Boundary segments `(i, j, part index)`.
    pub segments: Vec<(u32, u32, usize)>,
    /// Part names indexed by the segments' part index.
    pub part_names: Vec<String>,
}

/// Places particles of `structure` and spacing `h` in `domain`.
pub fn generate(domain: &Domain, h: f64, structure: Structure, seed: u64) -> Particles {
    generate_with(domain, h, structure, seed, PERTURBATION)
}

/// The processes that generate one lattice together: the Poisson-disc
/// sampling of structures a and c is shared tile by tile (the new particles
/// gathered after each colour of tiles), and the neighbour search of the
/// Laplacian smoothing is split into vertical slabs, one per member, with
/// the moved particles summed over the team. The result is bit-identical
/// for any team size (tiles have their own random streams; each particle
/// moved is checked to have its whole-set Delaunay neighbours). The driver
/// implements it over MPI; [`Alone`] is a team of one. Keeps this module
/// free of MPI.
pub trait Team {
    /// This member's index, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of members.
    fn size(&self) -> usize;
    /// Replaces `v` by its element-wise sum over the team.
    fn sum(&self, v: &mut [f64]);
    /// Whether `ok` holds on every member (the same answer on all).
    fn all(&self, ok: bool) -> bool;
    /// Every member's `mine`, concatenated in member order (the same on all).
    fn gather(&self, mine: &[f64]) -> Vec<f64>;
}

/// A team of one process.
pub struct Alone;

impl Team for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn sum(&self, _: &mut [f64]) {}
    fn all(&self, ok: bool) -> bool {
        ok
    }
    fn gather(&self, mine: &[f64]) -> Vec<f64> {
        mine.to_vec()
    }
}

/// Width of the band of particles beyond its slab that a team member
/// triangulates with its own, in units of h (every Delaunay circle of the
/// smoothed lattices is far smaller; each one used is checked).
pub const SMOOTHING_HALO: f64 = 4.0;

/// As [`generate`] with the random offset of structures c and d of radius
/// `perturbation * h` (0 < perturbation <= 0.45).
pub fn generate_with(
    domain: &Domain,
    h: f64,
    structure: Structure,
    seed: u64,
    perturbation: f64,
) -> Particles {
    generate_in_team(domain, h, structure, seed, perturbation, &Alone)
}

/// As [`generate_with`], sharing the smoothing with `team` (every member
/// gets the same particles).
pub fn generate_in_team(
    domain: &Domain,
    h: f64,
    structure: Structure,
    seed: u64,
    perturbation: f64,
    team: &dyn Team,
) -> Particles {
    let loops = domain.loops();
    // The regular lattice fits its rows and columns to the plate; its
    // boundary particles on horizontal and vertical edges follow the same
    // spacings, so that the plate's sides are lattice rows and columns.
    let (hx, hy) = match structure {
        Structure::B | Structure::D => {
            let (_, _, dx, dy) = row_layout(domain, h);
            (dx, dy)
        }
        Structure::A | Structure::C => (h, h),
    };
    let mut p = boundary_particles(&loops, h, hx, hy);
    let interior = match structure {
        Structure::A | Structure::C => {
            let mut q = poisson_disc(domain, &loops, &p.points, h, seed, team);
            smooth(
                domain,
                &loops,
                &p.points,
                &mut q,
                h,
                SMOOTHING_SWEEPS,
                team,
                SMOOTHING_HALO,
            );
            q
        }
        Structure::B | Structure::D => triangular(domain, &loops, h),
    };
    let mut interior = interior;
    if matches!(structure, Structure::C | Structure::D) {
        perturb(domain, &loops, &p.points, &mut interior, h, perturbation, seed);
    }
    // Interior particles in Hilbert-curve order: particles near in space
    // get near ids, so the assembly's row writes, the matrix rows of a rank
    // and the vectors are walked with cache locality (placement is done;
    // this only renumbers).
    let o = domain.outer;
    let side = ((1u32 << HILBERT_BITS) - 1) as f64;
    let key = |q: &[f64; 2]| {
        let ix = (((q[0] - o.x0) / o.width()).clamp(0.0, 1.0) * side) as u32;
        let iy = (((q[1] - o.y0) / o.height()).clamp(0.0, 1.0) * side) as u32;
        hilbert_index(ix, iy)
    };
    interior.sort_by_cached_key(key);
    p.points.extend(interior);
    p
}

/// Resolution of the Hilbert ordering: 2^16 cells per side of the plate.
const HILBERT_BITS: u32 = 16;

/// Position of cell `(x, y)` (each below 2^HILBERT_BITS) along the Hilbert
/// curve that fills the square of side 2^HILBERT_BITS.
fn hilbert_index(mut x: u32, mut y: u32) -> u64 {
    let n = 1u32 << HILBERT_BITS;
    let mut d = 0u64;
    let mut s = n / 2;
    while s > 0 {
        let rx = u32::from(x & s != 0);
        let ry = u32::from(y & s != 0);
        d += s as u64 * s as u64 * ((3 * rx) ^ ry) as u64;
        // Rotate the quadrant so that the curve continues.
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

fn boundary_particles(loops: &[Vec<Edge>], h: f64, hx: f64, hy: f64) -> Particles {
    let mut points: Vec<[f64; 2]> = Vec::new();
    let mut segments = Vec::new();
    let mut part_names: Vec<String> = Vec::new();
    for lp in loops {
        let first = points.len();
        for e in lp {
            let part = match part_names.iter().position(|n| *n == e.part) {
                Some(i) => i,
                None => {
                    part_names.push(e.part.clone());
                    part_names.len() - 1
                }
            };
            let len = (e.b[0] - e.a[0]).hypot(e.b[1] - e.a[1]);
            let spacing = if e.a[1] == e.b[1] {
                hx
            } else if e.a[0] == e.b[0] {
                hy
            } else {
                h
            };
            let n = ((len / spacing).round() as usize).max(1);
            for k in 0..n {
                let t = k as f64 / n as f64;
                // Exact coordinates on axis-aligned edges: a + (b - a) t keeps
                // the constant coordinate bit-identical.
                let q = [e.a[0] + (e.b[0] - e.a[0]) * t, e.a[1] + (e.b[1] - e.a[1]) * t];
                let i = points.len() as u32;
                points.push(q);
                segments.push((i, i + 1, part));
            }
        }
        // Close the loop: the last segment ends at the loop's first particle.
        if let Some(last) = segments.last_mut() {
            last.1 = first as u32;
        }
    }
    let n_boundary = points.len();
    Particles {
        points,
        n_boundary,
        segments,
        part_names,
    }
}

/// Regular triangular lattice: rows fitted to the plate's height, columns
/// to its width, odd rows shifted by half a spacing.
/// Rows and columns of the regular lattice fitted to the plate:
/// `(nx, ny, dx, dy)`.
fn row_layout(domain: &Domain, h: f64) -> (usize, usize, f64, f64) {
    let o = domain.outer;
    let ny = ((o.height() / (h * 3f64.sqrt() / 2.0)).round() as usize).max(1);
    let nx = ((o.width() / h).round() as usize).max(1);
    (nx, ny, o.width() / nx as f64, o.height() / ny as f64)
}

fn triangular(domain: &Domain, loops: &[Vec<Edge>], h: f64) -> Vec<[f64; 2]> {
    let o = domain.outer;
    let (nx, ny, dx, dy) = row_layout(domain, h);
    let clearance = 0.45 * h;
    let mut out = Vec::new();
    for r in 0..=ny {
        let y = o.y0 + r as f64 * dy;
        let shift = if r % 2 == 1 { 0.5 * dx } else { 0.0 };
        for c in 0..=nx {
            let q = [o.x0 + shift + c as f64 * dx, y];
            if domain.contains(q) && domain.distance_to_boundary(q, loops) >= clearance {
                out.push(q);
            }
        }
    }
    out
}

/// Bridson's Poisson-disc sampling with minimum spacing `POISSON_RADIUS * h`
/// and a clearance of half of it from the boundary edges, done tile by tile
/// so that a team shares it.
///
/// The plate is cut into square tiles of at least 8 r (about 16 per side,
/// fixed by the geometry and h alone) coloured in a 2 x 2 pattern. The four
/// colours are sampled one after the other; a tile accepts candidates only
/// inside itself, grown from every particle already within 2 r of it
/// (boundary particles and the tiles of earlier colours) and, where nothing
/// is left to grow from, from a random point in each of its sub-blocks of
/// 4 x 4 cells that is still free. Tiles of one colour are at least a tile
/// apart, further than the spacing, so they do not see each other: each
/// member of `team` samples a share of them with each tile's own random
/// stream, and the new particles are gathered in tile order after every
/// colour. The result is the same for any team size.
fn poisson_disc(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    h: f64,
    seed: u64,
    team: &dyn Team,
) -> Vec<[f64; 2]> {
    let r = POISSON_RADIUS * h;
    let o = domain.outer;
    let cell = r / 2f64.sqrt();
    let gw = (o.width() / cell).ceil() as usize + 1;
    let gh = (o.height() / cell).ceil() as usize + 1;
    // Tile side in cells: at least 8 r, about 16 tiles along the longer side.
    let tc = ((8.0 * r / cell).ceil() as usize).max(gw.max(gh).div_ceil(16));
    let (ntx, nty) = (gw.div_ceil(tc), gh.div_ceil(tc));
    let mut g = Grid {
        head: vec![u32::MAX; gw * gh],
        next: Vec::new(),
        pts: Vec::new(),
        gw,
        gh,
        cell,
        x0: o.x0,
        y0: o.y0,
    };
    for &p in boundary {
        g.insert(p);
    }
    // The cells `[x0, x1) x [y0, y1)` of tile t.
    let tile_cells = |t: usize| {
        let (tx, ty) = (t % ntx, t / ntx);
        [tx * tc, ((tx + 1) * tc).min(gw), ty * tc, ((ty + 1) * tc).min(gh)]
    };
    for colour in 0..4 {
        let tiles: Vec<usize> = (0..ntx * nty)
            .filter(|t| (t % ntx) % 2 + 2 * ((t / ntx) % 2) == colour)
            .collect();
        let share = |m: usize| tiles.len() * m / team.size();
        let mine = &tiles[share(team.rank())..share(team.rank() + 1)];
        let before = g.pts.len();
        for &t in mine {
            let rng = Rng::new(seed ^ 0xA5A5_0001 ^ (t as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            sample_tile(domain, loops, &mut g, tile_cells(t), r, rng);
        }
        let new: Vec<f64> = g.pts[before..].iter().flat_map(|p| [p[0], p[1]]).collect();
        // Take this member's particles out again and insert everyone's in
        // tile order, so that every member holds them in the same order.
        for &t in mine {
            let [x0, x1, y0, y1] = tile_cells(t);
            for cy in y0..y1 {
                for cx in x0..x1 {
                    let c = &mut g.head[cy * gw + cx];
                    while *c != u32::MAX && *c as usize >= before {
                        *c = g.next[*c as usize];
                    }
                }
            }
        }
        g.pts.truncate(before);
        g.next.truncate(before);
        for q in team.gather(&new).chunks_exact(2) {
            g.insert([q[0], q[1]]);
        }
    }
    g.pts.split_off(boundary.len())
}

/// Cell lists of the particles placed so far (head per cell, next per
/// particle): boundary particles may sit closer than r, so a cell can hold
/// more than one.
struct Grid {
    head: Vec<u32>,
    next: Vec<u32>,
    pts: Vec<[f64; 2]>,
    gw: usize,
    gh: usize,
    cell: f64,
    x0: f64,
    y0: f64,
}

impl Grid {
    fn cell_of(&self, p: [f64; 2]) -> (usize, usize) {
        let cx = ((((p[0] - self.x0) / self.cell).max(0.0)) as usize).min(self.gw - 1);
        let cy = ((((p[1] - self.y0) / self.cell).max(0.0)) as usize).min(self.gh - 1);
        (cx, cy)
    }
    fn insert(&mut self, p: [f64; 2]) -> u32 {
        let (cx, cy) = self.cell_of(p);
        let id = self.pts.len() as u32;
        self.pts.push(p);
        self.next.push(self.head[cy * self.gw + cx]);
        self.head[cy * self.gw + cx] = id;
        id
    }
    /// Whether no particle lies within `r` of `q` (in cell `(cx, cy)`).
    fn free(&self, q: [f64; 2], (cx, cy): (usize, usize), r: f64) -> bool {
        let r2 = r * r;
        for yy in cy.saturating_sub(2)..(cy + 3).min(self.gh) {
            for xx in cx.saturating_sub(2)..(cx + 3).min(self.gw) {
                let mut id = self.head[yy * self.gw + xx];
                while id != u32::MAX {
                    let s = self.pts[id as usize];
                    if (s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2) < r2 {
                        return false;
                    }
                    id = self.next[id as usize];
                }
            }
        }
        true
    }
}

/// Bridson's sampling inside the tile of cells `[x0, x1) x [y0, y1)`.
fn sample_tile(domain: &Domain, loops: &[Vec<Edge>], g: &mut Grid, cells: [usize; 4], r: f64, mut rng: Rng) {
    let [x0, x1, y0, y1] = cells;
    let clearance = 0.5 * r;
    let o = domain.outer;
    let in_tile = |(cx, cy): (usize, usize)| cx >= x0 && cx < x1 && cy >= y0 && cy < y1;
    // Cheap tests first: the plate, the tile, the neighbours, then the
    // distance to the boundary edges (a candidate must pass all).
    let accept = |g: &Grid, q: [f64; 2]| {
        if !o.contains_open(q) {
            return false;
        }
        let c = g.cell_of(q);
        in_tile(c)
            && g.free(q, c, r)
            && domain.contains(q)
            && domain.distance_to_boundary(q, loops) >= clearance
    };
    // Everything within 2 r of the tile can grow into it.
    let reach = (2.0 * r / g.cell).ceil() as usize + 1;
    let mut active: Vec<u32> = Vec::new();
    for cy in y0.saturating_sub(reach)..(y1 + reach).min(g.gh) {
        for cx in x0.saturating_sub(reach)..(x1 + reach).min(g.gw) {
            let mut id = g.head[cy * g.gw + cx];
            while id != u32::MAX {
                active.push(id);
                id = g.next[id as usize];
            }
        }
    }
    // Sub-blocks of 4 x 4 cells, each tried once for a fresh start.
    let mut starts = (y0..y1)
        .step_by(4)
        .flat_map(|cy| (x0..x1).step_by(4).map(move |cx| (cx, cy)));
    loop {
        while !active.is_empty() {
            let k = (rng.next_u64() % active.len() as u64) as usize;
            let base = g.pts[active[k] as usize];
            let mut found = false;
            for _ in 0..30 {
                let rad = r * (1.0 + rng.uniform());
                let ang = std::f64::consts::TAU * rng.uniform();
                let q = [base[0] + rad * ang.cos(), base[1] + rad * ang.sin()];
                if accept(g, q) {
                    active.push(g.insert(q));
                    found = true;
                    break;
                }
            }
            if !found {
                active.swap_remove(k);
            }
        }
        let Some((cx, cy)) = starts.next() else {
            break;
        };
        let w = 4.0 * g.cell;
        let q = [
            g.x0 + cx as f64 * g.cell + w * rng.uniform(),
            g.y0 + cy as f64 * g.cell + w * rng.uniform(),
        ];
        if accept(g, q) {
            active.push(g.insert(q));
        }
    }
}

/// A particle with its index, for triangulations that reorder their input.
#[derive(Debug, Clone, Copy)]
struct Indexed {
    p: spade::Point2<f64>,
    k: u32,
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
fn smooth(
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
            let (mut sx, mut sy) = (0.0, 0.0);
            for &j in &nbrs[ptr[m]..ptr[m + 1]] {
                let q = at(j as usize, interior);
                sx += q[0];
                sy += q[1];
            }
            let n = (ptr[m + 1] - ptr[m]) as f64;
            let mut q = interior[k as usize];
            if n > 0.0 {
                let c = [sx / n, sy / n];
                if domain.contains(c) && domain.distance_to_boundary(c, loops) >= 0.4 * h {
                    q = c;
                }
            }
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

/// The x coordinate of the circumcentre of triangle `a b c` and the
/// circumradius; `None` for a degenerate triangle.
fn circumcircle_x(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<(f64, f64)> {
    let (bx, by, cx, cy) = (b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    if d == 0.0 {
        return None;
    }
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    Some((a[0] + ux, ux.hypot(uy)))
}

/// Closest approach of two particles after perturbation, in units of h.
pub const MIN_SEPARATION: f64 = 0.2;

/// Moves every interior particle by a uniform offset in a disc of radius
/// `amplitude * h`. An offset is redrawn (16 tries, then the particle stays)
/// if it would leave the material, come within 0.1 h of the boundary, or
/// within `MIN_SEPARATION * h` of another particle (boundary particles,
/// moved ones at their new place, the rest at their old one): large
/// amplitudes (up to 0.45 h) then make irregular lattices, not coincident
/// particles or needle triangles.
fn perturb(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    pts: &mut [[f64; 2]],
    h: f64,
    amplitude: f64,
    seed: u64,
) {
    let o = domain.outer;
    let cell = h;
    let gw = (o.width() / cell).ceil() as usize + 1;
    let gh = (o.height() / cell).ceil() as usize + 1;
    let cell_of = |p: [f64; 2]| {
        let cx = (((p[0] - o.x0) / cell).max(0.0) as usize).min(gw - 1);
        let cy = (((p[1] - o.y0) / cell).max(0.0) as usize).min(gh - 1);
        cy * gw + cx
    };
    // Cell lists of all particles: ids < nb are boundary, the rest interior.
    let nb = boundary.len();
    let pos = |k: usize, pts: &[[f64; 2]]| if k < nb { boundary[k] } else { pts[k - nb] };
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); gw * gh];
    for k in 0..nb + pts.len() {
        cells[cell_of(pos(k, pts))].push(k as u32);
    }
    let min2 = (MIN_SEPARATION * h).powi(2);
    let mut rng = Rng::new(seed ^ 0x5EED_0002);
    for i in 0..pts.len() {
        let me = (nb + i) as u32;
        let old = pts[i];
        for _ in 0..16 {
            let d = rng.in_disc(amplitude * h);
            let q = [old[0] + d[0], old[1] + d[1]];
            if !domain.contains(q) || domain.distance_to_boundary(q, loops) < 0.1 * h {
                continue;
            }
            let (cx, cy) = (cell_of(q) % gw, cell_of(q) / gw);
            let mut clear = true;
            'n: for yy in cy.saturating_sub(1)..(cy + 2).min(gh) {
                for xx in cx.saturating_sub(1)..(cx + 2).min(gw) {
                    for &k in &cells[yy * gw + xx] {
                        if k != me {
                            let p = pos(k as usize, pts);
                            if (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) < min2 {
                                clear = false;
                                break 'n;
                            }
                        }
                    }
                }
            }
            if clear {
                let (from, to) = (cell_of(old), cell_of(q));
                if from != to {
                    cells[from].retain(|&k| k != me);
                    cells[to].push(me);
                }
                pts[i] = q;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::geometry::{Cutout, Rect};
    use std::sync::{Arc, Barrier, Mutex};

    /// A team of threads in one process: sums through a shared buffer.
    struct Threads {
        rank: usize,
        size: usize,
        barrier: Arc<Barrier>,
        acc: Arc<Mutex<(Vec<f64>, usize)>>,
        parts: Arc<Mutex<Vec<Vec<f64>>>>,
    }

    impl Threads {
        /// The `size` members of one team.
        fn team(size: usize) -> Vec<Threads> {
            let barrier = Arc::new(Barrier::new(size));
            let acc = Arc::new(Mutex::new((Vec::new(), 0)));
            let parts = Arc::new(Mutex::new(vec![Vec::new(); size]));
            (0..size)
                .map(|rank| Threads {
                    rank,
                    size,
                    barrier: barrier.clone(),
                    acc: acc.clone(),
                    parts: parts.clone(),
                })
                .collect()
        }
    }

    impl Team for Threads {
        fn rank(&self) -> usize {
            self.rank
        }
        fn size(&self) -> usize {
            self.size
        }
        fn sum(&self, v: &mut [f64]) {
            {
                let mut a = self.acc.lock().unwrap();
                if a.0.len() != v.len() {
                    a.0 = vec![0.0; v.len()];
                }
                for (s, x) in a.0.iter_mut().zip(v.iter()) {
                    *s += *x;
                }
            }
            self.barrier.wait();
            v.copy_from_slice(&self.acc.lock().unwrap().0);
            if self.barrier.wait().is_leader() {
                self.acc.lock().unwrap().0.clear();
            }
            self.barrier.wait();
        }
        fn all(&self, ok: bool) -> bool {
            self.acc.lock().unwrap().1 += usize::from(!ok);
            self.barrier.wait();
            let all = self.acc.lock().unwrap().1 == 0;
            if self.barrier.wait().is_leader() {
                self.acc.lock().unwrap().1 = 0;
            }
            self.barrier.wait();
            all
        }
        fn gather(&self, mine: &[f64]) -> Vec<f64> {
            self.parts.lock().unwrap()[self.rank] = mine.to_vec();
            self.barrier.wait();
            let all = self.parts.lock().unwrap().concat();
            self.barrier.wait();
            all
        }
    }

    fn in_team(domain: &Domain, h: f64, s: Structure, size: usize) -> Vec<Vec<[f64; 2]>> {
        let handles: Vec<_> = Threads::team(size)
            .into_iter()
            .map(|t| {
                let d = domain.clone();
                std::thread::spawn(move || generate_in_team(&d, h, s, 7, PERTURBATION, &t).points)
            })
            .collect();
        handles.into_iter().map(|t| t.join().unwrap()).collect()
    }

    /// A 100 x 60 plate with a 20 x 20 hole in the middle.
    fn plate_with_hole() -> Domain {
        Domain {
            outer: Rect::from_array([0.0, 0.0, 100.0, 60.0]),
            holes: vec![Cutout {
                name: "hole".into(),
                rect: Rect::from_array([40.0, 20.0, 60.0, 40.0]),
            }],
            notches: vec![],
        }
    }

    /// Sharing the sampling and the smoothing over 2 or 3 members gives
    /// every member the particles of a team of one, bit for bit (the sums
    /// over the team add zeros to each member's own particles).
    #[test]
    fn smoothing_in_a_team_is_bit_identical() {
        let plate = plate_with_hole();
        for s in [Structure::A, Structure::C] {
            let alone = generate_with(&plate, 2.0, s, 7, PERTURBATION).points;
            for size in [2, 3] {
                for (r, pts) in in_team(&plate, 2.0, s, size).iter().enumerate() {
                    assert_eq!(pts.len(), alone.len());
                    assert!(
                        pts.iter().zip(&alone).all(
                            |(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()
                        ),
                        "{s:?}, member {r} of {size}"
                    );
                }
            }
        }
    }

    /// The Hilbert index is a bijection of a 2^k grid onto 0..4^k whose
    /// consecutive cells are edge neighbours (checked on the 16 x 16 corner
    /// cells, which the curve fills first).
    #[test]
    fn hilbert_order_walks_neighbouring_cells() {
        let side = 16u32;
        let mut at = vec![None; (side * side) as usize];
        for x in 0..side {
            for y in 0..side {
                let d = hilbert_index(x, y) as usize;
                assert!(d < at.len(), "({x}, {y}) -> {d}");
                assert!(at[d].is_none());
                at[d] = Some((x as i64, y as i64));
            }
        }
        for w in at.windows(2) {
            let (a, b) = (w[0].unwrap(), w[1].unwrap());
            assert_eq!((a.0 - b.0).abs() + (a.1 - b.1).abs(), 1, "{a:?} -> {b:?}");
        }
    }

    /// The tiled sampling is a Poisson-disc set of the plate with a hole:
    /// no two particles closer than r, every interior particle at least r/2
    /// from the boundary edges, and no hole in the sampling along the tile
    /// seams or anywhere else: every probe of a fine grid of the material
    /// has a particle within 1.5 r. (A maximal r-disc set has one within r;
    /// Bridson's 30 tries leave it nearly maximal, 1.11 r measured here; a
    /// tile left unsampled puts probes 3.4 r away.) Checked for a team of 1
    /// and of 3.
    #[test]
    fn tiled_sampling_is_a_poisson_disc_set() {
        let plate = plate_with_hole();
        let h = 1.0;
        let r = POISSON_RADIUS * h;
        let loops = plate.loops();
        let b = boundary_particles(&loops, h, h, h).points;
        let alone = poisson_disc(&plate, &loops, &b, h, 11, &Alone);
        let teams: Vec<Vec<[f64; 2]>> = Threads::team(3)
            .into_iter()
            .map(|t| {
                let (d, l, b) = (plate.clone(), loops.clone(), b.clone());
                std::thread::spawn(move || poisson_disc(&d, &l, &b, h, 11, &t))
            })
            .collect::<Vec<_>>()
            .into_iter()
            .map(|t| t.join().unwrap())
            .collect();
        for q in &teams {
            assert_eq!(q, &alone);
        }
        let all: Vec<[f64; 2]> = b.iter().chain(&alone).copied().collect();
        let d = |a: [f64; 2], c: [f64; 2]| (a[0] - c[0]).hypot(a[1] - c[1]);
        // Cell lists of side 2 r for the neighbour queries.
        let side = 2.0 * r;
        let (gw, gh) = ((100.0 / side) as usize + 1, (60.0 / side) as usize + 1);
        let mut cells = vec![Vec::new(); gw * gh];
        let at =
            |p: [f64; 2]| ((p[0] / side) as usize).min(gw - 1) + gw * ((p[1] / side) as usize).min(gh - 1);
        for (k, &p) in all.iter().enumerate() {
            cells[at(p)].push(k);
        }
        let near = |p: [f64; 2]| {
            let (cx, cy) = ((p[0] / side) as usize, (p[1] / side) as usize);
            let mut best = f64::INFINITY;
            for y in cy.saturating_sub(2)..(cy + 3).min(gh) {
                for x in cx.saturating_sub(2)..(cx + 3).min(gw) {
                    for &k in &cells[x + gw * y] {
                        if d(all[k], p) > 0.0 {
                            best = best.min(d(all[k], p));
                        }
                    }
                }
            }
            best
        };
        for &p in &alone {
            assert!(near(p) >= r, "{p:?} has a neighbour closer than r");
            assert!(plate.distance_to_boundary(p, &loops) >= 0.5 * r);
        }
        let mut worst: f64 = 0.0;
        for i in 0..400 {
            for j in 0..240 {
                let p = [0.125 + 0.25 * i as f64, 0.125 + 0.25 * j as f64];
                if plate.contains(p) {
                    worst = worst.max(near(p));
                }
            }
        }
        assert!(
            worst < 1.5 * r,
            "a probe is {worst} from every particle (r = {r})"
        );
        // The tiles of this plate: 8 x 5 (side 8 r rounded up to cells).
        assert!(alone.len() > 5000, "{}", alone.len());
    }

    /// A band too narrow for the lattice's Delaunay circles fails the check
    /// and the neighbours are found on the whole set: still identical; with
    /// the default band the search is split.
    #[test]
    fn narrow_bands_fall_back_to_the_whole_set() {
        let strip = Domain {
            outer: Rect::from_array([0.0, 0.0, 30.0, 20.0]),
            holes: vec![],
            notches: vec![],
        };
        let loops = strip.loops();
        let b = boundary_particles(&loops, 1.0, 1.0, 1.0).points;
        let start = poisson_disc(&strip, &loops, &b, 1.0, 3, &Alone);
        let mut alone = start.clone();
        assert!(!smooth(&strip, &loops, &b, &mut alone, 1.0, 4, &Alone, 4.0));
        for (halo, want) in [(0.2, false), (SMOOTHING_HALO, true)] {
            let handles: Vec<_> = Threads::team(2)
                .into_iter()
                .map(|t| {
                    let (d, l, b, mut q) = (strip.clone(), loops.clone(), b.clone(), start.clone());
                    std::thread::spawn(move || {
                        let split = smooth(&d, &l, &b, &mut q, 1.0, 4, &t, halo);
                        (split, q)
                    })
                })
                .collect();
            for t in handles {
                let (split, q) = t.join().unwrap();
                assert_eq!(split, want, "halo {halo}");
                assert_eq!(q, alone, "halo {halo}");
            }
        }
    }
}
