//! Particle generators for the four lattice structures of SCENES.md:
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
/// at h = 4 has 1000-1250 particles, as SCENES.md says); the mean
/// nearest-neighbour distance then comes out near 0.9 h (reported as
/// `h_mean_nn` in summary.json).
pub const POISSON_RADIUS: f64 = 0.8;

/// Laplacian smoothing sweeps applied to structure a, as a mesh generator
/// does to its nodes: raw Poisson-disc sets make a lattice about 14 % too
/// soft, smoothed ones behave like the mesh-generator point sets SCENES.md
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

/// As [`generate`] with the random offset of structures c and d of radius
/// `perturbation * h` (0 < perturbation <= 0.45).
pub fn generate_with(
    domain: &Domain,
    h: f64,
    structure: Structure,
    seed: u64,
    perturbation: f64,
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
            let mut q = poisson_disc(domain, &loops, &p.points, h, seed);
            smooth(domain, &loops, &p.points, &mut q, h, SMOOTHING_SWEEPS);
            q
        }
        Structure::B | Structure::D => triangular(domain, &loops, h),
    };
    let mut interior = interior;
    if matches!(structure, Structure::C | Structure::D) {
        perturb(domain, &loops, &p.points, &mut interior, h, perturbation, seed);
    }
    p.points.extend(interior);
    p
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

/// Bridson's Poisson-disc sampling, grown from the boundary particles, with
/// minimum spacing `POISSON_RADIUS * h` and a clearance of half of it from
/// the boundary edges.
fn poisson_disc(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    h: f64,
    seed: u64,
) -> Vec<[f64; 2]> {
    let r = POISSON_RADIUS * h;
    let clearance = 0.5 * r;
    let o = domain.outer;
    let cell = r / 2f64.sqrt();
    let gw = (o.width() / cell).ceil() as usize + 1;
    let gh = (o.height() / cell).ceil() as usize + 1;
    // Cell lists (head per cell, next per point): boundary particles may sit
    // closer than r, so a cell can hold more than one point.
    let mut head: Vec<u32> = vec![u32::MAX; gw * gh];
    let mut next: Vec<u32> = Vec::new();
    let mut pts: Vec<[f64; 2]> = boundary.to_vec();
    let cell_of = |p: [f64; 2]| {
        let cx = (((p[0] - o.x0) / cell) as usize).min(gw - 1);
        let cy = (((p[1] - o.y0) / cell) as usize).min(gh - 1);
        (cx, cy)
    };
    for (i, &p) in pts.iter().enumerate() {
        let (cx, cy) = cell_of(p);
        next.push(head[cy * gw + cx]);
        head[cy * gw + cx] = i as u32;
    }
    let mut rng = Rng::new(seed ^ 0xA5A5_0001);
    let mut active: Vec<u32> = (0..pts.len() as u32).collect();
    let r2 = r * r;
    while !active.is_empty() {
        let k = (rng.next_u64() % active.len() as u64) as usize;
        let base = pts[active[k] as usize];
        let mut found = false;
        for _ in 0..30 {
            let rad = r * (1.0 + rng.uniform());
            let ang = std::f64::consts::TAU * rng.uniform();
            let q = [base[0] + rad * ang.cos(), base[1] + rad * ang.sin()];
            if !domain.contains(q) || domain.distance_to_boundary(q, loops) < clearance {
                continue;
            }
            let (cx, cy) = cell_of(q);
            let mut ok = true;
            'n: for yy in cy.saturating_sub(2)..(cy + 3).min(gh) {
                for xx in cx.saturating_sub(2)..(cx + 3).min(gw) {
                    let mut id = head[yy * gw + xx];
                    while id != u32::MAX {
                        let s = pts[id as usize];
                        if (s[0] - q[0]).powi(2) + (s[1] - q[1]).powi(2) < r2 {
                            ok = false;
                            break 'n;
                        }
                        id = next[id as usize];
                    }
                }
            }
            if ok {
                let id = pts.len() as u32;
                pts.push(q);
                next.push(head[cy * gw + cx]);
                head[cy * gw + cx] = id;
                active.push(id);
                found = true;
                break;
            }
        }
        if !found {
            active.swap_remove(k);
        }
    }
    pts.split_off(boundary.len())
}

/// Laplacian smoothing: each interior particle moves to the mean of its
/// Delaunay neighbours (boundary particles stay), if the new position keeps
/// the clearance of `0.4 h` from the boundary.
fn smooth(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    interior: &mut [[f64; 2]],
    h: f64,
    sweeps: usize,
) {
    use spade::{DelaunayTriangulation, Point2, Triangulation};
    let nb = boundary.len();
    for _ in 0..sweeps {
        let all: Vec<Point2<f64>> = boundary
            .iter()
            .chain(interior.iter())
            .map(|p| Point2::new(p[0], p[1]))
            .collect();
        let Ok(dt) = DelaunayTriangulation::<Point2<f64>>::bulk_load_stable(all) else {
            return;
        };
        if dt.num_vertices() != nb + interior.len() {
            return;
        }
        let mut moved = interior.to_vec();
        for v in dt.vertices() {
            let k = v.fix().index();
            if k < nb {
                continue;
            }
            let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
            for e in v.out_edges() {
                let q = e.to().position();
                sx += q.x;
                sy += q.y;
                n += 1.0;
            }
            if n > 0.0 {
                let q = [sx / n, sy / n];
                if domain.contains(q) && domain.distance_to_boundary(q, loops) >= 0.4 * h {
                    moved[k - nb] = q;
                }
            }
        }
        interior.copy_from_slice(&moved);
    }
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
