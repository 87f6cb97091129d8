//! Particle placement: boundary particles at spacing close to h on every
//! boundary edge, the regular triangular rows (structures b, d) and the
//! Poisson-disc sampling tile by tile (structures a, c).

use super::*;

pub(super) fn boundary_particles(loops: &[Vec<Edge>], h: f64, hx: f64, hy: f64) -> Particles {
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

/// Rows and columns of the regular lattice fitted to the plate:
/// `(nx, ny, dx, dy)`; odd rows are shifted by half a spacing.
pub(crate) fn row_layout(domain: &Domain, h: f64) -> (usize, usize, f64, f64) {
    let o = domain.outer;
    // An even number of row spacings: the boundary particles of the top
    // edge sit at the bottom edge's x positions, so the row below the top
    // must be shifted as the row above the bottom is. With an odd count it
    // is not, and the top layer is right triangles, a boundary layer of a
    // different stiffness (a cantilever at D/32 came out 0.5 % too soft on
    // structure b, against 0.1 % at the even counts either side).
    let ideal = o.height() / (h * 3f64.sqrt() / 2.0);
    let ny = (2 * ((o.height() / (h * 3f64.sqrt())).round() as usize)).max(2);
    if (ny as f64 / ideal - 1.0).abs() > 0.25 {
        // A strip a few rows high, where the nearest even count would
        // change the spacing by more than a quarter (and the columns with
        // it, without bound as the strip thins): the nearest count, and
        // columns of spacing h.
        let ny = (ideal.round() as usize).max(1);
        let nx = ((o.width() / h).round() as usize).max(1);
        return (nx, ny, o.width() / nx as f64, o.height() / ny as f64);
    }
    // Columns from the rows' spacing, so that the triangles stay as close
    // to equilateral as the width allows (a stretched lattice is
    // anisotropic, which calibration's isotropic fit cannot remove).
    let dy = o.height() / ny as f64;
    let nx = ((o.width() / (2.0 * dy / 3f64.sqrt())).round() as usize).max(1);
    (nx, ny, o.width() / nx as f64, o.height() / ny as f64)
}

pub(super) fn triangular(domain: &Domain, loops: &[Vec<Edge>], h: f64) -> Vec<[f64; 2]> {
    let o = domain.outer;
    let (nx, ny, dx, dy) = row_layout(domain, h);
    let clearance = 0.45 * h;
    let mut out = Vec::new();
    for r in 0..=ny {
        let y = o.y0 + r as f64 * dy;
        let shift = if r % 2 == 1 { 0.5 * dx } else { 0.0 };
        for c in 0..=nx {
            let q = [o.x0 + shift + c as f64 * dx, y];
            if domain.contains(q) && domain.clear_of_boundary(q, loops, clearance) {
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
pub(super) fn poisson_disc(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    h: f64,
    seed: u64,
    team: &dyn Team,
) -> Vec<[f64; 2]> {
    let tiles = Tiles::new(domain, h, team.size());
    let r = tiles.r;
    let mut g = Grid::new(&tiles, [0, tiles.gw, 0, tiles.gh]);
    for &p in boundary {
        g.insert(p);
    }
    let tile_cells = |t: usize| tiles.cells(t);
    for colour in 0..4 {
        let mine: Vec<usize> = tiles
            .of_colour(colour)
            .filter(|&t| tiles.owner(t) == team.rank())
            .collect();
        let before = g.pts.len();
        for &t in &mine {
            sample_tile(domain, loops, &mut g, tile_cells(t), r, tile_rng(seed, t));
        }
        let new: Vec<f64> = g.pts[before..].iter().flat_map(|p| [p[0], p[1]]).collect();
        // Take this member's particles out again and insert everyone's in
        // tile order, so that every member holds them in the same order.
        for &t in &mine {
            let [x0, x1, y0, y1] = tile_cells(t);
            for cy in y0..y1 {
                for cx in x0..x1 {
                    let s = g.slot((cx, cy));
                    let c = &mut g.head[s];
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

/// Each tile's own random stream of the sampling.
pub(super) fn tile_rng(seed: u64, t: usize) -> Rng {
    Rng::new(seed ^ 0xA5A5_0001 ^ (t as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The tiles of the Poisson-disc sampling: square blocks of at least 8 r
/// (about 16 along the plate's longer side) of the cells of side
/// `r / sqrt 2`, fixed by the geometry and h alone; coloured in a 2 x 2
/// pattern, and the tiles of each colour shared out to the members of a
/// team in equal runs in tile order.
pub(super) struct Tiles {
    /// The Poisson-disc radius.
    pub(super) r: f64,
    /// The cell side.
    pub(super) cell: f64,
    /// The cells along x and y.
    pub(super) gw: usize,
    pub(super) gh: usize,
    /// Tile side in cells.
    pub(super) tc: usize,
    /// Tiles along x and y.
    pub(super) ntx: usize,
    pub(super) nty: usize,
    /// The grid's origin (the plate's lower left corner).
    pub(super) x0: f64,
    pub(super) y0: f64,
    /// The member of the team that samples each tile.
    owners: Vec<usize>,
}

impl Tiles {
    /// The tiles of `domain` at spacing `h`, shared out to a team of
    /// `size`: each colour's tiles, in tile order, are cut into `size` runs
    /// of about equal material (the share of each tile inside the plate,
    /// from 8 x 8 probes), so that no member waits long for the others at
    /// the end of a colour. Which member samples a tile changes nothing in
    /// the particles.
    pub(super) fn new(domain: &Domain, h: f64, size: usize) -> Tiles {
        let r = POISSON_RADIUS * h;
        let o = domain.outer;
        let cell = r / 2f64.sqrt();
        let gw = (o.width() / cell).ceil() as usize + 1;
        let gh = (o.height() / cell).ceil() as usize + 1;
        let tc = ((8.0 * r / cell).ceil() as usize).max(gw.max(gh).div_ceil(16));
        Tiles {
            r,
            cell,
            gw,
            gh,
            tc,
            ntx: gw.div_ceil(tc),
            nty: gh.div_ceil(tc),
            x0: o.x0,
            y0: o.y0,
            owners: Vec::new(),
        }
        .shared(domain, size)
    }
    /// `self` with each tile's member of a team of `size` (see [`Tiles::new`]).
    fn shared(mut self, domain: &Domain, size: usize) -> Tiles {
        let weight = |t: usize| {
            let [ax, bx, ay, by] = self.rect(t);
            let probe = |k: usize, a: f64, b: f64| a + (k as f64 + 0.5) / 8.0 * (b - a);
            (0..64)
                .filter(|&k| domain.contains([probe(k % 8, ax, bx), probe(k / 8, ay, by)]))
                .count() as f64
        };
        let mut owners = vec![0; self.len()];
        for colour in 0..4 {
            let tiles: Vec<usize> = self.of_colour(colour).collect();
            let w: Vec<f64> = tiles.iter().map(|&t| weight(t)).collect();
            let total: f64 = w.iter().sum();
            let mut before = 0.0;
            for (k, &t) in tiles.iter().enumerate() {
                // The member whose share holds the tile's middle (equal
                // counts where the colour holds no material).
                let at = if total > 0.0 {
                    (before + 0.5 * w[k]) / total
                } else {
                    (k as f64 + 0.5) / tiles.len() as f64
                };
                owners[t] = ((at * size as f64) as usize).min(size - 1);
                before += w[k];
            }
        }
        self.owners = owners;
        self
    }
    /// The cells `[x0, x1) x [y0, y1)` of tile t.
    pub(super) fn cells(&self, t: usize) -> [usize; 4] {
        let (tx, ty) = (t % self.ntx, t / self.ntx);
        let tc = self.tc;
        [
            tx * tc,
            ((tx + 1) * tc).min(self.gw),
            ty * tc,
            ((ty + 1) * tc).min(self.gh),
        ]
    }
    /// The number of tiles.
    pub(super) fn len(&self) -> usize {
        self.ntx * self.nty
    }
    /// Tile t's colour, 0..4.
    pub(super) fn colour(&self, t: usize) -> usize {
        (t % self.ntx) % 2 + 2 * ((t / self.ntx) % 2)
    }
    /// The tiles of `colour` in tile order.
    pub(super) fn of_colour(&self, colour: usize) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).filter(move |&t| self.colour(t) == colour)
    }
    /// The member that samples tile t.
    pub(super) fn owner(&self, t: usize) -> usize {
        self.owners[t]
    }
    /// The tile of the cell holding `p` (clamped to the grid).
    pub(super) fn tile_of(&self, p: [f64; 2]) -> usize {
        let cx = ((((p[0] - self.x0) / self.cell).max(0.0)) as usize).min(self.gw - 1);
        let cy = ((((p[1] - self.y0) / self.cell).max(0.0)) as usize).min(self.gh - 1);
        (cy / self.tc) * self.ntx + cx / self.tc
    }
    /// The distance from `p` to tile t's square (0 inside).
    pub(super) fn distance(&self, t: usize, p: [f64; 2]) -> f64 {
        let [ax, bx, ay, by] = self.rect(t);
        let dx = (ax - p[0]).max(p[0] - bx).max(0.0);
        let dy = (ay - p[1]).max(p[1] - by).max(0.0);
        // hypot(x, 0) is |x| exactly: most tiles share a row or a column
        // with p's, and the library call is the costly part here.
        if dy == 0.0 {
            dx
        } else if dx == 0.0 {
            dy
        } else {
            dx.hypot(dy)
        }
    }
    /// Tile t's square, `[x0, x1, y0, y1]` in coordinates.
    fn rect(&self, t: usize) -> [f64; 4] {
        let [x0, x1, y0, y1] = self.cells(t);
        let at = |c: usize, o: f64| o + c as f64 * self.cell;
        [at(x0, self.x0), at(x1, self.x0), at(y0, self.y0), at(y1, self.y0)]
    }
    /// Whether `p` lies deeper than `d` inside its tile (no other tile is
    /// within `d` of it).
    pub(super) fn deep_inside(&self, p: [f64; 2], d: f64) -> bool {
        let [ax, bx, ay, by] = self.rect(self.tile_of(p));
        (p[0] - ax).min(bx - p[0]).min(p[1] - ay).min(by - p[1]) > d
    }
    /// The tiles within `d` of `p` (a square of tiles around p's).
    pub(super) fn near(&self, p: [f64; 2], d: f64) -> impl Iterator<Item = usize> + '_ {
        let t = self.tile_of(p);
        let k = (d / (self.tc as f64 * self.cell)).ceil() as usize + 1;
        let (tx, ty) = (t % self.ntx, t / self.ntx);
        let xs = tx.saturating_sub(k)..(tx + k + 1).min(self.ntx);
        let ys = ty.saturating_sub(k)..(ty + k + 1).min(self.nty);
        ys.flat_map(move |y| xs.clone().map(move |x| y * self.ntx + x))
            .filter(move |&u| self.distance(u, p) < d)
    }
}

/// Cell lists of the particles placed so far (head per cell, next per
/// particle): boundary particles may sit closer than r, so a cell can hold
/// more than one. The grid may be a window `[wx0, wx1) x [wy0, wy1)` of the
/// plate's cells (a member's tiles and their surroundings): it then holds
/// only the particles in it.
pub(super) struct Grid {
    head: Vec<u32>,
    next: Vec<u32>,
    pub(super) pts: Vec<[f64; 2]>,
    gw: usize,
    gh: usize,
    cell: f64,
    x0: f64,
    y0: f64,
    window: [usize; 4],
}

impl Grid {
    pub(super) fn new(tiles: &Tiles, window: [usize; 4]) -> Grid {
        let [wx0, wx1, wy0, wy1] = window;
        Grid {
            head: vec![u32::MAX; (wx1 - wx0) * (wy1 - wy0)],
            next: Vec::new(),
            pts: Vec::new(),
            gw: tiles.gw,
            gh: tiles.gh,
            cell: tiles.cell,
            x0: tiles.x0,
            y0: tiles.y0,
            window,
        }
    }
    fn cell_of(&self, p: [f64; 2]) -> (usize, usize) {
        let cx = ((((p[0] - self.x0) / self.cell).max(0.0)) as usize).min(self.gw - 1);
        let cy = ((((p[1] - self.y0) / self.cell).max(0.0)) as usize).min(self.gh - 1);
        (cx, cy)
    }
    /// Whether cell `(cx, cy)` is in the window.
    pub(super) fn holds(&self, (cx, cy): (usize, usize)) -> bool {
        let [wx0, wx1, wy0, wy1] = self.window;
        cx >= wx0 && cx < wx1 && cy >= wy0 && cy < wy1
    }
    /// Whether `p`'s cell is in the window.
    pub(super) fn holds_point(&self, p: [f64; 2]) -> bool {
        self.holds(self.cell_of(p))
    }
    fn slot(&self, (cx, cy): (usize, usize)) -> usize {
        let [wx0, wx1, wy0, _] = self.window;
        (cy - wy0) * (wx1 - wx0) + (cx - wx0)
    }
    pub(super) fn insert(&mut self, p: [f64; 2]) -> u32 {
        let c = self.cell_of(p);
        let s = self.slot(c);
        let id = self.pts.len() as u32;
        self.pts.push(p);
        self.next.push(self.head[s]);
        self.head[s] = id;
        id
    }
    /// The first particle of cell `(cx, cy)`'s list (`u32::MAX` if none or
    /// outside the window).
    fn first(&self, c: (usize, usize)) -> u32 {
        if self.holds(c) {
            self.head[self.slot(c)]
        } else {
            u32::MAX
        }
    }
    /// Whether no particle lies within `r` of `q` (in cell `(cx, cy)`).
    /// The 5 x 5 cells around q's are scanned nearest first ([`NEAR_FIRST`]):
    /// a candidate that fails is usually stopped by a particle next to it,
    /// and the answer does not depend on the order.
    fn free(&self, q: [f64; 2], (cx, cy): (usize, usize), r: f64) -> bool {
        let r2 = r * r;
        // Cells outside the window hold nothing of it.
        let [wx0, wx1, wy0, wy1] = self.window;
        let (xe, ye) = (self.gw.min(wx1), self.gh.min(wy1));
        for &(dx, dy) in &NEAR_FIRST {
            let (xx, yy) = (cx as isize + dx, cy as isize + dy);
            if xx < wx0 as isize || yy < wy0 as isize || xx >= xe as isize || yy >= ye as isize {
                continue;
            }
            let mut id = self.head[(yy as usize - wy0) * (wx1 - wx0) + xx as usize - wx0];
            while id != u32::MAX {
                let s = self.pts[id as usize];
                if (s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2) < r2 {
                    return false;
                }
                id = self.next[id as usize];
            }
        }
        true
    }
}

/// The offsets of the 5 x 5 cells around a cell, by distance: the cell,
/// its 8 neighbours, the 12 of the outer ring's edges, the 4 corners.
const NEAR_FIRST: [(isize, isize); 25] = [
    (0, 0),
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (1, -1),
    (-1, 1),
    (1, 1),
    (-2, 0),
    (2, 0),
    (0, -2),
    (0, 2),
    (-2, -1),
    (2, -1),
    (-2, 1),
    (2, 1),
    (-1, -2),
    (1, -2),
    (-1, 2),
    (1, 2),
    (-2, -2),
    (2, -2),
    (-2, 2),
    (2, 2),
];

/// Bridson's sampling inside the tile of cells `[x0, x1) x [y0, y1)`.
pub(super) fn sample_tile(
    domain: &Domain,
    loops: &[Vec<Edge>],
    g: &mut Grid,
    cells: [usize; 4],
    r: f64,
    mut rng: Rng,
) {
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
        in_tile(c) && g.free(q, c, r) && domain.contains(q) && domain.clear_of_boundary(q, loops, clearance)
    };
    // Everything within 2 r of the tile can grow into it.
    let reach = (2.0 * r / g.cell).ceil() as usize + 1;
    let mut active: Vec<u32> = Vec::new();
    for cy in y0.saturating_sub(reach)..(y1 + reach).min(g.gh) {
        for cx in x0.saturating_sub(reach)..(x1 + reach).min(g.gw) {
            let mut id = g.first((cx, cy));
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
