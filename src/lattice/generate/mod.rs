//! Particle generators for the four lattice structures of docs/SCENES.md:
//! a (unstructured Poisson-disc point set), b (regular triangular lattice),
//! c (a perturbed), d (b perturbed). Boundary particles are placed on the
//! boundary edges at spacing close to h and never move.

use super::geometry::{Domain, Edge};
use super::rng::Rng;
use serde::{Deserialize, Serialize};

mod ordering;
mod perturbation;
mod sampling;
mod smoothing;
mod spread;

#[cfg(test)]
use ordering::hilbert_index;
pub(crate) use ordering::HilbertFrame;
use perturbation::*;
pub(crate) use sampling::row_layout;
use sampling::*;
pub(crate) use smoothing::circumcircle_x;
use smoothing::*;
pub use spread::{generate_share, Share, GHOST_WIDTH};

/// Lattice structure (paper Table 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Structure {
    /// Slightly irregular: a Poisson-disc point set of spacing h.
    A,
    /// Regular: a triangular lattice of spacing close to h, an even number of
    /// rows fitted to the plate (docs/SCENES.md).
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

/// Poisson-disc radius of structure a in units of h. With 0.8 the beam at
/// h = 4 has about 1050 particles (the regular lattice, whose even row count
/// puts its spacing at 3.85 there, 1337; docs/SCENES.md); the mean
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
    /// As [`Team::gather`] for ids.
    fn gather_u32(&self, mine: &[u32]) -> Vec<u32>;
    /// Sends `out[m]` to member m and returns what every member sent to
    /// this one, in member order (an all-to-all).
    fn exchange(&self, out: &[Vec<f64>]) -> Vec<Vec<f64>>;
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
    fn gather_u32(&self, mine: &[u32]) -> Vec<u32> {
        mine.to_vec()
    }
    fn exchange(&self, out: &[Vec<f64>]) -> Vec<Vec<f64>> {
        out.to_vec()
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

/// The spacing of the boundary particles on horizontal and vertical
/// edges: the regular lattice fits its rows and columns to the plate, and
/// its boundary particles follow the same spacings, so that the plate's
/// sides are lattice rows and columns.
fn spacings(domain: &Domain, h: f64, structure: Structure) -> (f64, f64) {
    match structure {
        Structure::B | Structure::D => {
            let (_, _, dx, dy) = row_layout(domain, h);
            (dx, dy)
        }
        Structure::A | Structure::C => (h, h),
    }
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
    let (hx, hy) = spacings(domain, h, structure);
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
    // this only renumbers). The frame is the Hilbert parts' (the bounding
    // box of every particle), so a part's interior ids are contiguous.
    let (lo, hi) = HilbertFrame::bounds(&p.points);
    let (ilo, ihi) = HilbertFrame::bounds(&interior);
    let frame = HilbertFrame::new(
        [lo[0].min(ilo[0]), lo[1].min(ilo[1])],
        [hi[0].max(ihi[0]), hi[1].max(ihi[1])],
    );
    interior.sort_by_cached_key(|q| frame.key(*q));
    p.points.extend(interior);
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::geometry::Rect;
    use crate::lattice::test_support::{plate_with_hole, Threads};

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
