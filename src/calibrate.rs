//! Spring constants that fit the lattice.
//!
//! Every bond gets `k_n = K_n / alpha_b`, `k_s = K_s / alpha_b`, with
//! (K_n, K_s) from Eq. 27/28 at alpha = 1 and
//! - `paper` springs: alpha_b = alpha = sum(l^2) / (A Delta) (Eq. 29), the
//!   same for all bonds;
//! - `local` springs: alpha_b = l_b^2 / (A_b Delta), A_b the bond's share of
//!   its triangles' area (a third of each), so that sum(A_b) = A; a bond on
//!   a free boundary has one triangle, so about half an interior bond's
//!   area.
//!
//! Calibration then replaces (K_n, K_s) by the pair for which the lattice
//! that is solved shows the requested E and nu: windows of that lattice
//! (its own particles, bonds and stencils), each held at an affine
//! displacement on a frame 2.5 h wide along its edges, are solved for three
//! strain states; the energy of the bonds in each window's interior (5 h
//! from its edges), divided by their area, against the interior's measured
//! strains gives the full 3x3 effective stiffness, of which the isotropic
//! (rotation-averaged) part is matched. The relaxed response is homogeneous
//! of degree one in the springs, so a secant iteration on K_s / K_n matches
//! nu and a scaling matches E. The windows have a fixed size in units of h
//! (at most 48 h square, four of them), so the cost does not grow with N.

use crate::bc;
use crate::error::{Error, Result};
use crate::lattice::geometry::{Domain, Rect};
use crate::lattice::Lattice;
use crate::physics::{spring_constants, Springs};
use crate::problem::{mean_diagonal, Setup};
use crate::scene::{Geometry, Scene};
use crate::solver::{self, Strategy};
use mpi::traits::*;
use serde::Serialize;

pub use crate::physics::springs::SpringRule;
use std::time::Instant;

/// alpha_b of every bond under `rule`.
pub fn bond_alphas(lattice: &Lattice, rule: SpringRule, thickness: f64) -> Vec<f64> {
    match rule {
        SpringRule::Paper => {
            let a = crate::physics::springs::alpha(lattice.sum_l2(), lattice.area, thickness);
            vec![a; lattice.bonds.len()]
        }
        SpringRule::Local => lattice
            .bonds
            .iter()
            .zip(lattice.bond_areas())
            .map(|(b, share)| {
                let (p, q) = (lattice.points[b.i as usize], lattice.points[b.j as usize]);
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)) / (share * thickness)
            })
            .collect(),
    }
}

/// The springs of every bond for moduli (K_n, K_s).
pub fn table(alphas: &[f64], kn: f64, ks: f64) -> Vec<Springs> {
    alphas
        .iter()
        .map(|a| Springs {
            k_n: kn / a,
            k_s: ks / a,
        })
        .collect()
}

/// The 2D Lame constants (lambda, mu) that E and nu mean in the scene's plane.
pub fn lame(scene: &Scene) -> (f64, f64) {
    crate::physics::strain::lame(scene.e, scene.nu, scene.plane)
}

/// The moduli `(K_n, K_s, kappa)` of the shape parameter `t` at normal
/// modulus `kn`: `t >= 0` (or no bulk term) gives `K_s = t K_n`, no bulk
/// term; `t < 0` with the bulk term gives `K_s = 0` and `kappa = -t K_n /
/// 4`. Affinely lambda / mu = (1 - t) / (1 + t) on one side and 1 - 2 t on
/// the other: continuous with its slope at t = 0.
pub fn moduli(t: f64, kn: f64, bulk: bool) -> (f64, f64, f64) {
    if t >= 0.0 || !bulk {
        (kn, t * kn, 0.0)
    } else {
        (kn, 0.0, -0.25 * t * kn)
    }
}

/// Uncalibrated moduli: Eq. 27/28 at alpha = 1, or, where that gives
/// K_s < 0 and the scene asks for the bulk term, K_s = 0 and the bulk
/// modulus made up by kappa (affinely exact: mu = (K_n + K_s) / 8,
/// lambda = (K_n - K_s) / 8 + kappa for isotropically spread bonds).
pub fn affine_split(scene: &Scene) -> (f64, f64, f64) {
    let base = spring_constants(scene.e, scene.nu, scene.plane, 1.0);
    if base.k_s >= 0.0 || !scene.bulk {
        return (base.k_n, base.k_s, 0.0);
    }
    let (lambda, mu) = lame(scene);
    (8.0 * mu, 0.0, lambda - mu)
}

/// Every triangle's bulk term for `kappa` (none if kappa = 0).
pub fn bulk_terms(lattice: &Lattice, kappa: f64, thickness: f64) -> Vec<crate::assembly::BulkTerm> {
    if kappa == 0.0 {
        return Vec::new();
    }
    lattice
        .triangles
        .iter()
        .enumerate()
        .map(|(k, t)| (*t, kappa * lattice.triangle_area(k) * thickness))
        .collect()
}

/// What calibration measured and chose.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Effective E and nu of the windows with the uncalibrated springs.
    pub e_before: f64,
    /// See `e_before`.
    pub nu_before: f64,
    /// Effective E and nu with the calibrated springs.
    pub e_after: f64,
    /// See `e_after`.
    pub nu_after: f64,
    /// The effective stiffness with the calibrated springs (Voigt, engineering
    /// shear: rows and columns xx, yy, xy), MPa.
    pub stiffness_after: [[f64; 3]; 3],
    /// Its anisotropy: |C - C_iso| / |C| (Frobenius).
    pub anisotropy_after: f64,
    /// The spread of E over the windows (max - min) / mean, calibrated springs.
    pub window_spread_e: f64,
    /// Calibrated moduli (k_b = K / alpha_b).
    pub kn: f64,
    /// See `kn`.
    pub ks: f64,
    /// Calibrated bulk modulus of the triangle term (0: none).
    pub kappa: f64,
    /// Window solves (each of three right-hand sides with one set-up).
    pub solves: usize,
    /// The windows `[x0, y0, x1, y1]`.
    pub windows: Vec<[f64; 4]>,
    /// Particles in all windows.
    pub window_particles: usize,
    /// The solver of each window's last solve (each window is solved by
    /// one rank alone): `mumps`, `petsc` (PETSc's own LDL^T, in a job Open
    /// MPI runs oversubscribed), `cg + gamg` (a failed factorization's
    /// replacement) or `other` (chosen with `-calibration_*` options).
    pub window_solvers: Vec<&'static str>,
    /// Whether the windows are of the solved lattice (else of a generated
    /// patch: no window fits in the scene's material).
    pub windows_of_solved_lattice: bool,
    /// Wall seconds.
    pub seconds: f64,
}

/// Width of the frame held at the affine displacement, and the margin of
/// the measured interior, in units of h.
const FRAME: f64 = 2.5;
const MARGIN: f64 = 5.0;
/// Largest window side and most windows.
const WINDOW_MAX: f64 = 48.0;
const WINDOWS: usize = 4;

/// Rectangles of material (inside the plate, clear of every cut-out) where
/// the windows go: the largest that fit (each side at most 48 h, at least
/// 2 (FRAME + MARGIN) + 4 h), up to four, spread over the plate.
pub fn windows(d: &Domain, h: f64) -> Vec<Rect> {
    let o = d.outer;
    let cuts: Vec<Rect> = d.holes.iter().chain(&d.notches).map(|c| c.rect).collect();
    let clear = |r: &Rect| {
        r.x0 >= o.x0
            && r.y0 >= o.y0
            && r.x1 <= o.x1
            && r.y1 <= o.y1
            && cuts
                .iter()
                .all(|c| r.x1 <= c.x0 || r.x0 >= c.x1 || r.y1 <= c.y0 || r.y0 >= c.y1)
    };
    windows_in(o, h, &clear)
}

/// The side below which a window has no room for its frame and interior.
pub fn min_window_side(h: f64) -> f64 {
    (2.0 * (FRAME + MARGIN) + 4.0) * h
}

/// Rectangles of a mesh lattice's material where the windows go, as
/// [`windows`] chooses them in a domain: in the mesh's bounding box, each
/// wholly inside the material (no edge of the mesh's boundary, outer or of
/// a hole, crosses its interior, and its centre is inside the boundary).
pub fn mesh_windows(lattice: &Lattice, h: f64) -> Vec<Rect> {
    let Some(o) = bounding_box(&lattice.points) else {
        return Vec::new();
    };
    // The boundary: the edges of one triangle (type-I bonds).
    let segs: Vec<[[f64; 2]; 2]> = lattice
        .bonds
        .iter()
        .filter(|b| !b.is_type2())
        .map(|b| [lattice.points[b.i as usize], lattice.points[b.j as usize]])
        .collect();
    let eps = 1e-9 * h;
    let clear = |r: &Rect| {
        // Shrunk a little: boundary edges along the rectangle's own sides
        // (a plate's edges) do not cross it.
        let inner = Rect::from_array([r.x0 + eps, r.y0 + eps, r.x1 - eps, r.y1 - eps]);
        if segs.iter().any(|s| segment_meets(s, &inner)) {
            return false;
        }
        // No boundary inside: all material or none. Even-odd rule on a ray
        // from the centre towards +x.
        let (cx, cy) = (0.5 * (r.x0 + r.x1), 0.5 * (r.y0 + r.y1));
        let crossings = segs
            .iter()
            .filter(|[a, b]| {
                (a[1] > cy) != (b[1] > cy) && a[0] + (cy - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) > cx
            })
            .count();
        crossings % 2 == 1
    };
    windows_in(o, h, &clear)
}

/// The smallest rectangle holding `points`.
fn bounding_box(points: &[[f64; 2]]) -> Option<Rect> {
    let first = points.first()?;
    let mut r = Rect::from_array([first[0], first[1], first[0], first[1]]);
    for p in points {
        r.x0 = r.x0.min(p[0]);
        r.y0 = r.y0.min(p[1]);
        r.x1 = r.x1.max(p[0]);
        r.y1 = r.y1.max(p[1]);
    }
    Some(r)
}

/// Whether segment `s` has a point in the closed rectangle `r`.
fn segment_meets(s: &[[f64; 2]; 2], r: &Rect) -> bool {
    crate::io::plot::segment_meets_rect(s[0], s[1], [r.x0, r.y0, r.x1, r.y1])
}

/// The windows in `o` where `clear` holds: the largest that fit (each side
/// at most 48 h, at least [`min_window_side`]), up to four, the first found
/// scanning a grid of a quarter window from the lower left.
fn windows_in(o: Rect, h: f64, clear: &dyn Fn(&Rect) -> bool) -> Vec<Rect> {
    let min_side = min_window_side(h);
    let sizes = |extent: f64| -> Vec<f64> {
        let mut v = Vec::new();
        let mut l = (WINDOW_MAX * h).min(0.98 * extent);
        while l >= min_side {
            v.push(l);
            l *= 0.85;
        }
        v
    };
    let mut best: Vec<Rect> = Vec::new();
    let mut best_area = 0.0;
    for lx in sizes(o.x1 - o.x0) {
        for ly in sizes(o.y1 - o.y0) {
            // Candidate positions on a grid of a quarter window.
            let mut found = Vec::new();
            let (sx, sy) = (0.25 * lx, 0.25 * ly);
            let mut y = o.y0 + 0.01 * h;
            // Only the first WINDOWS found are kept: stop there.
            while y + ly <= o.y1 && found.len() < WINDOWS {
                let mut x = o.x0 + 0.01 * h;
                while x + lx <= o.x1 && found.len() < WINDOWS {
                    let r = Rect::from_array([x, y, x + lx, y + ly]);
                    if clear(&r)
                        && found
                            .iter()
                            .all(|f: &Rect| r.x1 <= f.x0 || r.x0 >= f.x1 || r.y1 <= f.y0 || r.y0 >= f.y1)
                    {
                        found.push(r);
                    }
                    x += sx;
                }
                y += sy;
            }
            found.truncate(WINDOWS);
            let area = found.len() as f64 * lx * ly;
            if area > best_area * 1.0001 {
                best_area = area;
                best = found;
            }
        }
    }
    best
}

/// The part of `lattice` inside `r`: its triangles with all three vertices
/// in `r` (so every interior bond keeps its stencil), renumbered; returns
/// the sub-lattice and the original id of each of its particles.
pub fn sub_lattice(lattice: &Lattice, r: &Rect) -> Result<(Lattice, Vec<u32>)> {
    let (points, triangles) = (&lattice.points, &lattice.triangles);
    let inside = |p: [f64; 2]| p[0] >= r.x0 && p[0] <= r.x1 && p[1] >= r.y0 && p[1] <= r.y1;
    let mut new_id = vec![u32::MAX; points.len()];
    let mut old = Vec::new();
    let mut tris = Vec::new();
    for t in triangles {
        if t.iter().all(|&k| inside(points[k as usize])) {
            tris.push(t.map(|k| {
                if new_id[k as usize] == u32::MAX {
                    new_id[k as usize] = old.len() as u32;
                    old.push(k);
                }
                new_id[k as usize]
            }));
        }
    }
    let points: Vec<[f64; 2]> = old.iter().map(|&k| points[k as usize]).collect();
    let l = Lattice::from_triangles(points, tris, Default::default())
        .map_err(|e| Error::Numerical(format!("calibration window {r:?}: {e}")))?;
    Ok((l, old))
}

/// The part of a distributed lattice inside `r`, as [`sub_lattice`] cuts
/// it from the whole lattice: the triangles with all three vertices in
/// `r` are gathered, with their vertices' ids and coordinates, from the
/// ranks that own them (the owner of the smallest id), put in canonical
/// order and renumbered by first appearance. Collective.
fn window_lattice(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    owns: &dyn Fn(u32) -> bool,
    r: &Rect,
) -> Result<Lattice> {
    let inside = |p: [f64; 2]| p[0] >= r.x0 && p[0] <= r.x1 && p[1] >= r.y0 && p[1] <= r.y1;
    // Per triangle: three ids (exact in f64), then their coordinates.
    let mut mine = Vec::new();
    for t in lattice.triangles.iter().filter(|t| owns(t[0])) {
        let p = t.map(|k| lattice.points[k as usize]);
        if p.iter().all(|&q| inside(q)) {
            mine.extend(t.map(|k| f64::from(lattice.global_id(k))));
            mine.extend(p.iter().flatten());
        }
    }
    let all = crate::comm::all_gather(world, &mine);
    let mut coords = std::collections::HashMap::new();
    let mut tris: Vec<[u32; 3]> = Vec::with_capacity(all.len() / 9);
    for w in all.chunks_exact(9) {
        let t = [w[0] as u32, w[1] as u32, w[2] as u32];
        for k in 0..3 {
            coords.insert(t[k], [w[3 + 2 * k], w[4 + 2 * k]]);
        }
        tris.push(t);
    }
    tris.sort_unstable();
    let mut new_id = std::collections::HashMap::new();
    let mut points = Vec::new();
    let tris: Vec<[u32; 3]> = tris
        .iter()
        .map(|t| {
            t.map(|g| {
                *new_id.entry(g).or_insert_with(|| {
                    points.push(coords[&g]);
                    points.len() as u32 - 1
                })
            })
        })
        .collect();
    Lattice::from_triangles(points, tris, Default::default())
        .map_err(|e| Error::Numerical(format!("calibration window {r:?}: {e}")))
}

/// Sum of l^2 over the whole lattice's bonds: over every rank's own bonds
/// (first end its own) in the distributed layout (collective), the
/// lattice's otherwise.
fn sum_l2_over(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    owns: Option<&dyn Fn(u32) -> bool>,
) -> f64 {
    let Some(owns) = owns else {
        return lattice.sum_l2();
    };
    let mine: f64 = lattice
        .bonds
        .iter()
        .filter(|b| owns(b.i))
        .map(|b| {
            let (p, q) = (lattice.points[b.i as usize], lattice.points[b.j as usize]);
            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
        })
        .sum();
    let mut all = 0.0;
    world.all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::sum());
    all
}

/// The measurements of one window for three strain states at given
/// springs: the interior's energy as a bilinear form W[a][b] per unit
/// volume, and its measured strains (Voigt, engineering shear).
struct WindowResponse {
    w: [[f64; 3]; 3],
    strains: [[f64; 3]; 3],
    volume: f64,
    /// Which solver solved it (an index into [`WINDOW_SOLVERS`]).
    solver: usize,
}

/// The solvers a window's states can be solved with, as summary.json names
/// them (`springs.calibration.window_solvers`).
const WINDOW_SOLVERS: [&str; 4] = ["mumps", "petsc", "cg + gamg", "other"];

/// The [`WINDOW_SOLVERS`] entry of a solve.
fn window_solver(info: &solver::SolveInfo) -> usize {
    match (
        info.ksp_type.as_str(),
        info.pc_type.as_str(),
        info.factor_solver.as_deref(),
    ) {
        ("preonly", "cholesky", Some("mumps")) => 0,
        ("preonly", "cholesky", Some("petsc")) => 1,
        ("cg", "gamg", _) => 2,
        _ => 3,
    }
}

/// Applied strain states (Voigt, engineering shear).
const STATES: [[f64; 3]; 3] = [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]];

/// One window of the solved lattice, ready to solve on the rank that owns
/// it.
struct Window {
    setup: Setup,
    /// alpha_b of the window's bonds (set once the window is kept).
    alphas: Vec<f64>,
    /// The window's system and solver, kept between evaluations.
    held: Option<Held>,
    rect: Rect,
    /// Bonds measured (on a measured triangle), and the part of their energy
    /// that falls in the measured triangles.
    inner_bonds: Vec<(usize, f64)>,
    inner_particles: Vec<u32>,
    volume: f64,
    /// Triangles measured (centroid in the interior), and their volume.
    inner_triangles: Vec<usize>,
    triangle_volume: f64,
}

/// A window's constrained matrix, its vectors and its solver (on this
/// rank alone), and the stiffness's nonzeros they were made for.
struct Held {
    a: crate::petsc::Mat,
    b: crate::petsc::PVec,
    x: crate::petsc::PVec,
    coords: crate::petsc::PVec,
    solver: Option<solver::LinearSolver>,
    /// CG + GAMG replaced the factorization (it failed on this window).
    iterative: bool,
    nonzeros: f64,
}

impl Window {
    /// The window `r`, cut from the solved lattice as `sub`, set up to be
    /// solved on this rank alone.
    fn new(scene: &Scene, sub: Lattice, r: Rect) -> Result<Window> {
        let h = scene.h;
        let frame = FRAME * h;
        let near_edge = |p: [f64; 2]| {
            p[0] - r.x0 < frame || r.x1 - p[0] < frame || p[1] - r.y0 < frame || r.y1 - p[1] < frame
        };
        let mut constraints = Vec::new();
        for (k, &p) in sub.points.iter().enumerate() {
            if near_edge(p) {
                for component in 0..2 {
                    constraints.push(bc::Constraint {
                        particle: k as u32,
                        component,
                        value: 0.0,
                    });
                }
            }
        }
        let m = MARGIN * h;
        let interior = |p: [f64; 2]| p[0] > r.x0 + m && p[0] < r.x1 - m && p[1] > r.y0 + m && p[1] < r.y1 - m;
        // The measured region is a set of whole triangles (centroid in the
        // interior); each bond's energy is split among its triangles by
        // area, as its area share is. A triangle holds a third of each of
        // its bonds' area whatever their directions, so a straight cut
        // through a regular lattice takes no direction more than another
        // (a cut by bond midpoints does: on structure b it showed 1.6 %
        // anisotropy that is not in the lattice).
        let inner = |t: usize| {
            let [a, b, c] = sub.triangles[t].map(|k| sub.points[k as usize]);
            interior([(a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0])
        };
        let inner_triangles: Vec<usize> = (0..sub.triangles.len()).filter(|&t| inner(t)).collect();
        let triangle_volume: f64 =
            inner_triangles.iter().map(|&t| sub.triangle_area(t)).sum::<f64>() * scene.thickness;
        let volume = triangle_volume;
        let shares = sub.bond_areas();
        let inner_bonds: Vec<(usize, f64)> = sub
            .bonds
            .iter()
            .enumerate()
            .filter_map(|(b, bond)| {
                let part: f64 = bond
                    .triangles
                    .iter()
                    .filter(|&&t| t != crate::lattice::NONE && inner(t as usize))
                    .map(|&t| sub.triangle_area(t as usize) / 3.0)
                    .sum();
                (part > 0.0).then(|| (b, part / shares[b]))
            })
            .collect();
        let inner_particles: Vec<u32> = (0..sub.points.len() as u32)
            .filter(|&k| interior(sub.points[k as usize]))
            .collect();
        if inner_bonds.is_empty() || inner_particles.len() < 3 {
            return Err(Error::Numerical(format!(
                "calibration window {r:?} has no interior"
            )));
        }
        let setup = window_setup(scene, sub, constraints)?;
        Ok(Window {
            alphas: Vec::new(),
            held: None,
            setup,
            rect: r,
            inner_bonds,
            inner_particles,
            volume,
            inner_triangles,
            triangle_volume,
        })
    }

    /// Solves the three strain states with `springs` and the bulk modulus
    /// `kappa` (one solver set-up), on this rank alone.
    fn respond(&mut self, springs: Vec<Springs>, kappa: f64) -> Result<WindowResponse> {
        crate::petsc::on_this_rank(|| self.respond_here(springs, kappa))
    }

    fn respond_here(&mut self, springs: Vec<Springs>, kappa: f64) -> Result<WindowResponse> {
        let setup = &mut self.setup;
        setup.springs = springs;
        setup.bulk = bulk_terms(&setup.lattice, kappa, setup.scene.thickness);
        let k = setup.stiffness(None)?;
        // The matrix, vectors and solver persist over the calibration's
        // evaluations: the springs change the stiffness's values, not its
        // pattern, so the factorization's ordering and symbolic analysis
        // are done once per window (a new pattern starts afresh).
        // A window's lattice never changes (no bond breaks in it), so its
        // pattern is fixed; the count is a guard, should that change.
        let nonzeros = k.assembly_info()?.1;
        let held = match self.held.take() {
            Some(h) if h.nonzeros == nonzeros => self.held.insert(h),
            _ => self.held.insert(Held {
                a: k.duplicate()?,
                b: setup.vector()?,
                x: setup.vector()?,
                coords: setup.coordinates()?,
                solver: None,
                iterative: false,
                nonzeros,
            }),
        };
        let (a, b, x, coords) = (&held.a, &held.b, &held.x, &held.coords);
        let diag = mean_diagonal(&k, b)?;
        let c = [
            0.5 * (self.rect.x0 + self.rect.x1),
            0.5 * (self.rect.y0 + self.rect.y1),
        ];
        let mut fields: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut used = WINDOW_SOLVERS.len() - 1;
        for (state, e) in STATES.iter().enumerate() {
            let pts = &setup.lattice.points;
            for con in setup.loading.constraints.iter_mut() {
                let p = pts[con.particle as usize];
                let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
                con.value = if con.component == 0 {
                    e[0] * dx + 0.5 * e[2] * dy
                } else {
                    0.5 * e[2] * dx + e[1] * dy
                };
            }
            setup.system(&k, a, b, 1.0, &[], diag)?;
            // A window is small (at most a few thousand particles) and
            // solved on its rank alone: one LDL^T factorization (MUMPS, or
            // PETSc's own in an oversubscribed job) serves its three
            // right-hand sides and reports the inertia. The first state of
            // each evaluation factors anew (new springs); should that fail
            // (MUMPS did over 2 ranks for some windows of the regular
            // lattices, when windows were solved over all ranks), CG + GAMG
            // solves the window instead, from then on.
            let fresh = state == 0;
            let mut s = match held.solver.take() {
                Some(s) => {
                    s.reuse_preconditioner(state > 0)?;
                    s
                }
                None => {
                    let strategy = if held.iterative {
                        Strategy::CgGamg
                    } else {
                        Strategy::direct_on_one_rank()
                    };
                    solver::LinearSolver::with_prefix(a, coords, strategy, 1e-10, "calibration_")?
                }
            };
            let info = match s.solve(a, b, x) {
                Ok(i) => i,
                // Ours to replace only if the user did not choose the
                // calibration's solver (-calibration_ksp_type, _pc_type).
                Err(Error::Numerical(_))
                    if fresh
                        && !held.iterative
                        && setup.weakest_springs().k_s >= 0.0
                        && !crate::petsc::Options::has("-calibration_ksp_type")?
                        && !crate::petsc::Options::has("-calibration_pc_type")? =>
                {
                    held.iterative = true;
                    x.set(0.0)?;
                    s = solver::LinearSolver::with_prefix(
                        a,
                        coords,
                        Strategy::CgGamg,
                        1e-10,
                        "calibration_",
                    )?;
                    s.solve(a, b, x)?
                }
                Err(e) => return Err(e),
            };
            if let Some((neg, zero, _)) = info.inertia {
                if neg > 0 || zero > 0 {
                    return Err(Error::Numerical(format!(
                        "calibration window: the stiffness matrix is not positive definite ({neg} negative and {zero} zero eigenvalues): this lattice cannot represent {} stably",
                        material(&setup.scene)
                    )));
                }
            }
            used = window_solver(&info);
            held.solver = Some(s);
            fields.push(setup.to_particles(&x.gather_to_all()?));
        }
        // Interior energy as a bilinear form, and the interior's strains.
        let model = setup.scene.model;
        let mut w = [[0.0; 3]; 3];
        for &(bd, part) in &self.inner_bonds {
            let kern = crate::assembly::bond_kernel(&setup.lattice, bd, model);
            let sp = setup.springs[bd];
            let d: Vec<[f64; 2]> = fields.iter().map(|u| kern.deformation(u)).collect();
            for i in 0..d.len() {
                for j in 0..d.len() {
                    w[i][j] += part * (sp.k_n * d[i][0] * d[j][0] + sp.k_s * d[i][1] * d[j][1]);
                }
            }
        }
        for row in w.iter_mut() {
            for v in row.iter_mut() {
                *v /= self.volume;
            }
        }
        if !setup.bulk.is_empty() {
            for &t in &self.inner_triangles {
                let term = setup.bulk[t];
                let kern = crate::assembly::bulk_kernel(&setup.lattice.points, &term.0);
                let d: Vec<f64> = fields
                    .iter()
                    .map(|u| {
                        let us: Vec<[f64; 2]> = term.0.iter().map(|&p| u[p as usize]).collect();
                        kern.op.deformation(&us)[0]
                    })
                    .collect();
                for i in 0..d.len() {
                    for j in 0..d.len() {
                        w[i][j] += term.1 * d[i] * d[j] / self.triangle_volume;
                    }
                }
            }
        }
        let mut strains = [[0.0; 3]; 3];
        for (a, u) in fields.iter().enumerate() {
            let g = gradient_fit(&setup.lattice.points, u, &self.inner_particles);
            strains[a] = [g[0][0], g[1][1], g[0][1] + g[1][0]];
        }
        Ok(WindowResponse {
            w,
            strains,
            volume: self.volume,
            solver: used,
        })
    }
}

/// The set-up of a small auxiliary problem on `sub` (a calibration window,
/// the toughness patch) that one rank solves alone: all of it on this
/// rank, no loads but `constraints`, the scene's material and model
/// without its lines or effects; springs are set by the caller. Its PETSc
/// objects must be created inside [`crate::petsc::on_this_rank`].
pub(crate) fn window_setup(scene: &Scene, sub: Lattice, constraints: Vec<bc::Constraint>) -> Result<Setup> {
    let (rank, ranks) = (0, 1);
    let loading = bc::Loading {
        forces: vec![[0.0; 2]; sub.points.len()],
        constraints,
    };
    let map = crate::problem::distribute(&mpi::topology::SimpleCommunicator::self_comm(), &sub, rank, ranks)?;
    let own = map.owned(rank);
    let owned_old: Vec<u32> = own.clone().map(|p| map.old_of_new[p as usize]).collect();
    let stats = sub.stats();
    let n_particles = sub.points.len();
    let mut win_scene = scene.clone();
    win_scene.lines.clear();
    win_scene.fracture = None;
    win_scene.effects.clear();
    Ok(Setup {
        scene: win_scene,
        lattice: sub,
        loading,
        map,
        sp: spring_constants(scene.e, scene.nu, scene.plane, 1.0),
        springs: Vec::new(),
        bulk: Vec::new(),
        springs_info: serde_json::Value::Null,
        alpha: 1.0,
        rank,
        ranks,
        own,
        owned_old,
        out_dir: std::path::PathBuf::new(),
        restart: None,
        times: crate::stages::Stages::new(),
        t_total: Instant::now(),
        reference: None,
        piece_triangles: Vec::new(),
        partition_info: serde_json::Value::Null,
        lattice_info: serde_json::Value::Null,
        mesh: None,
        n_particles,
        row_stream: None,
        stats,
        distributed: false,
    })
}

/// Least-squares displacement gradient G[i][j] = du_i/dx_j over `nodes`.
fn gradient_fit(points: &[[f64; 2]], u: &[[f64; 2]], nodes: &[u32]) -> [[f64; 2]; 2] {
    let n = nodes.len() as f64;
    let mean = |f: &dyn Fn(u32) -> f64| nodes.iter().map(|&k| f(k)).sum::<f64>() / n;
    let (mx, my) = (mean(&|k| points[k as usize][0]), mean(&|k| points[k as usize][1]));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    let mut rhs = [[0.0; 2]; 2];
    for &k in nodes {
        let (dx, dy) = (points[k as usize][0] - mx, points[k as usize][1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
        for i in 0..2 {
            rhs[i][0] += u[k as usize][i] * dx;
            rhs[i][1] += u[k as usize][i] * dy;
        }
    }
    // g = R S^-1 with S the points' second moments (symmetric 2 x 2).
    let s = nalgebra::Matrix2::new(sxx, sxy, sxy, syy);
    let r = nalgebra::Matrix2::new(rhs[0][0], rhs[0][1], rhs[1][0], rhs[1][1]);
    let g = r * s
        .try_inverse()
        .unwrap_or_else(|| nalgebra::Matrix2::from_element(f64::NAN));
    [[g[(0, 0)], g[(0, 1)]], [g[(1, 0)], g[(1, 1)]]]
}

/// The inverse of a 3x3 matrix (LU; zeros if singular).
fn inv3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let inv = nalgebra::Matrix3::from_fn(|i, j| m[i][j])
        .try_inverse()
        .unwrap_or_else(nalgebra::Matrix3::zeros);
    std::array::from_fn(|i| std::array::from_fn(|j| inv[(i, j)]))
}

/// The effective stiffness of a window: C = E^-T W E^-1, E the measured
/// strains as columns.
fn stiffness(r: &WindowResponse) -> [[f64; 3]; 3] {
    let mut e = [[0.0; 3]; 3];
    for a in 0..3 {
        for i in 0..3 {
            e[i][a] = r.strains[a][i];
        }
    }
    let ei = inv3(&e);
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let mut s = 0.0;
            for a in 0..3 {
                for b in 0..3 {
                    s += ei[a][i] * r.w[a][b] * ei[b][j];
                }
            }
            c[i][j] = s;
        }
    }
    c
}

/// The isotropic (rotation-averaged) part of C: 2D Lame constants
/// (lambda, mu), and the relative size of the rest.
pub fn isotropic_part(c: &[[f64; 3]; 3]) -> (f64, f64, f64) {
    let cs = |i: usize, j: usize| 0.5 * (c[i][j] + c[j][i]);
    let a = cs(0, 0) + cs(1, 1) + 2.0 * cs(0, 1);
    let b = cs(0, 0) + cs(1, 1) + 2.0 * cs(2, 2);
    let mu = (b - 0.5 * a) / 4.0;
    let lambda = a / 4.0 - mu;
    let iso = [
        [lambda + 2.0 * mu, lambda, 0.0],
        [lambda, lambda + 2.0 * mu, 0.0],
        [0.0, 0.0, mu],
    ];
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..3 {
        for j in 0..3 {
            num += (cs(i, j) - iso[i][j]).powi(2);
            den += cs(i, j).powi(2);
        }
    }
    (lambda, mu, (num / den).sqrt())
}

/// E and nu from the 2D Lame constants in the scene's plane.
fn e_nu(lambda: f64, mu: f64, plane: crate::physics::Plane) -> (f64, f64) {
    match plane {
        crate::physics::Plane::Stress => {
            let nu = lambda / (lambda + 2.0 * mu);
            (2.0 * mu * (1.0 + nu), nu)
        }
        crate::physics::Plane::Strain => {
            let nu = lambda / (2.0 * (lambda + mu));
            (2.0 * mu * (1.0 + nu), nu)
        }
    }
}

fn material(s: &Scene) -> String {
    format!(
        "a material with nu = {} (plane {}) on {}, h = {}",
        s.nu,
        s.plane.name(),
        s.lattice_name(),
        s.h
    )
}

/// What [`measure`] finds: the effective stiffness, the spread of E over
/// the windows, and each window's solver.
type Measured = ([[f64; 3]; 3], f64, Vec<&'static str>);

/// Numbers per window in the exchange of [`measure`]: its index, then
/// W, the strains, the volume and the solver.
const RESPONSE_LEN: usize = 1 + 9 + 9 + 1 + 1;

/// The area-weighted effective stiffness over the `n` windows, the spread
/// of E among them, and the solver of each (collective). Each rank solves the windows it
/// owns (`mine`, with their indices) on its own; a failure anywhere is
/// every rank's error, and the responses are then combined in window
/// order on every rank, so the result does not depend on the number of
/// ranks.
fn measure(
    world: &mpi::topology::SimpleCommunicator,
    mine: &mut [(usize, Window)],
    n: usize,
    (kn, ks, kappa): (f64, f64, f64),
    plane: crate::physics::Plane,
) -> Result<Measured> {
    let solved = mine
        .iter_mut()
        .map(|(i, w)| {
            let r = w.respond(table(&w.alphas, kn, ks), kappa)?;
            let mut v = vec![*i as f64];
            v.extend(r.w.iter().flatten());
            v.extend(r.strains.iter().flatten());
            v.push(r.volume);
            v.push(r.solver as f64);
            Ok(v)
        })
        .collect::<Result<Vec<Vec<f64>>>>()
        .map(|v| v.concat());
    let flat = crate::comm::agree(world, solved)?;
    debug_assert_eq!(flat.len() % RESPONSE_LEN, 0);
    let mut responses: Vec<Option<WindowResponse>> = (0..n).map(|_| None).collect();
    for v in crate::comm::all_gather(world, &flat).chunks_exact(RESPONSE_LEN) {
        let at = |k: usize| [v[k], v[k + 1], v[k + 2]];
        responses[v[0] as usize] = Some(WindowResponse {
            w: [at(1), at(4), at(7)],
            strains: [at(10), at(13), at(16)],
            volume: v[19],
            solver: v[20] as usize,
        });
    }
    let mut c = [[0.0; 3]; 3];
    let mut vol = 0.0;
    let mut es = Vec::new();
    let mut solvers = Vec::new();
    for r in responses {
        let r = r.ok_or_else(|| Error::Internal("calibration: a window's response is missing".into()))?;
        solvers.push(WINDOW_SOLVERS[r.solver.min(WINDOW_SOLVERS.len() - 1)]);
        let cw = stiffness(&r);
        let (l, m, _) = isotropic_part(&cw);
        es.push(e_nu(l, m, plane).0);
        for i in 0..3 {
            for j in 0..3 {
                c[i][j] += r.volume * cw[i][j];
            }
        }
        vol += r.volume;
    }
    for row in c.iter_mut() {
        for v in row.iter_mut() {
            *v /= vol;
        }
    }
    let mean = es.iter().sum::<f64>() / es.len() as f64;
    let spread = (es.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - es.iter().cloned().fold(f64::INFINITY, f64::min))
        / mean;
    Ok((c, spread, solvers))
}

/// The springs a run uses and how they were chosen.
pub struct Chosen {
    /// Nominal springs (Eq. 27/28 with the lattice's alpha, or calibrated).
    pub sp: Springs,
    /// The lattice's alpha (Eq. 29).
    pub alpha: f64,
    /// The springs of every bond.
    pub springs: Vec<Springs>,
    /// The triangle bulk terms (empty unless the scene's bulk term is on
    /// and nu needs it).
    pub bulk: Vec<crate::assembly::BulkTerm>,
    /// summary.json `springs`: the rule, what calibration measured, and
    /// whether the local condition holds.
    pub info: serde_json::Value,
}

/// Springs from the lattice (Eq. 29 alpha, Eq. 27/28), per bond under the
/// scene's rule, calibrated on the lattice if the scene asks (every rank
/// takes part; the result is the same on all).
pub fn choose(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    lattice: &Lattice,
    owns: Option<&dyn Fn(u32) -> bool>,
    rank: usize,
    ranks: usize,
    times: &mut crate::stages::Stages,
) -> Result<Chosen> {
    let sum_l2 = sum_l2_over(world, lattice, owns);
    let alpha = crate::physics::springs::alpha(sum_l2, lattice.area, scene.thickness);
    let mut sp = crate::physics::springs::spring_constants(scene.e, scene.nu, scene.plane, alpha);
    let alphas = match scene.springs {
        SpringRule::Paper => vec![alpha; lattice.bonds.len()],
        SpringRule::Local => bond_alphas(lattice, scene.springs, scene.thickness),
    };
    // A mesh lattice is calibrated on windows of itself; one with no room
    // for a window is an error if calibration was asked for, else it runs
    // with the uncalibrated springs and summary.json says why.
    let mut skipped = None;
    let rects = match &scene.geometry {
        Geometry::Mesh(_) if scene.calibrate => {
            let r = mesh_windows(lattice, scene.h);
            if r.is_empty() {
                let why = format!(
                    "{}: calibration: no window of material {:.4} x {:.4} ({} h, h = {:.4}{}) fits in the mesh: refine the mesh until its material is that wide, or set lattice.calibrate = false",
                    scene.source.display(),
                    min_window_side(scene.h),
                    min_window_side(scene.h),
                    min_window_side(1.0),
                    scene.h,
                    if scene.h_from_mesh {
                        ", its mean nearest-neighbour distance"
                    } else {
                        ", lattice.h"
                    }
                );
                if scene.calibrate_asked {
                    return Err(Error::Input(why));
                }
                if rank == 0 {
                    println!("dlsm-petsc: warning: {why}; the springs are not calibrated");
                }
                skipped = Some(why);
            }
            Some(r)
        }
        _ => None,
    };
    let (springs, mut info, kappa) = if scene.calibrate && skipped.is_none() {
        let t = crate::stages::Stage::start("calibration")?;
        let c = calibrate(world, scene, lattice, owns, rects, scene.springs, rank, ranks)?;
        times.end(t);
        sp = Springs {
            k_n: c.kn / alpha,
            k_s: c.ks / alpha,
        };
        let info = serde_json::json!({"rule": scene.springs.name(), "calibrated": true, "bulk": scene.bulk, "kappa": c.kappa, "calibration": c});
        (table(&alphas, c.kn, c.ks), info, c.kappa)
    } else {
        let (kn, ks, kappa) = affine_split(scene);
        let mut info = serde_json::json!({"rule": scene.springs.name(), "calibrated": false, "bulk": scene.bulk, "kappa": kappa});
        if let Some(why) = skipped {
            info["calibration_skipped"] = serde_json::json!(why);
        }
        (table(&alphas, kn, ks), info, kappa)
    };
    let bulk = bulk_terms(lattice, kappa, scene.thickness);
    // The local condition (ARCHITECTURE.md, "Springs"): every bond's and
    // every triangle's form positive semi-definite, so K is, whatever the
    // lattice. O(N), recorded; without it the LDL^T inertia decides.
    let psd = springs.iter().all(|s| s.k_n >= 0.0 && s.k_s >= 0.0) && bulk.iter().all(|t| t.1 >= 0.0);
    let psd = if owns.is_some() {
        let (mine, mut all) = (i32::from(psd), 0i32);
        world.all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::min());
        all == 1
    } else {
        psd
    };
    info["psd_by_construction"] = serde_json::json!(psd);
    Ok(Chosen {
        sp,
        alpha,
        springs,
        bulk,
        info,
    })
}

/// Calibrates (K_n, K_s) for `scene` on its own lattice with bond rule
/// `rule` (every rank takes part; the result is the same on all). A mesh
/// lattice's windows (`mesh_rects`, not empty) are chosen by the caller.
#[allow(clippy::too_many_arguments)]
pub(crate) fn calibrate(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    lattice: &Lattice,
    owns: Option<&dyn Fn(u32) -> bool>,
    mesh_rects: Option<Vec<Rect>>,
    rule: SpringRule,
    rank: usize,
    ranks: usize,
) -> Result<Calibration> {
    let t0 = Instant::now();
    let h = scene.h;
    // Windows of the solved lattice; where none fits in a generated domain
    // (a plate thinner than 19 h, or cut-outs everywhere), one window of a
    // patch 48 h square of the same structure, spacing, seed and
    // perturbation. A mesh has no generator for a patch.
    let mut rects = match (&scene.geometry, mesh_rects) {
        (Geometry::Generated(dom), _) => windows(dom, h),
        (Geometry::Mesh(_), Some(r)) if !r.is_empty() => r,
        (Geometry::Mesh(p), _) => {
            return Err(Error::Internal(format!(
                "{}: calibration of a mesh lattice without its windows",
                p.display()
            )))
        }
    };

    let patch;
    let source: &Lattice = if rects.is_empty() {
        let side = WINDOW_MAX * h;
        let pd = Domain {
            outer: Rect::from_array([0.0, 0.0, side, side]),
            holes: vec![],
            notches: vec![],
        };
        patch = Lattice::generate_with(&pd, h, scene.structure, scene.seed, scene.perturbation)
            .map_err(|e| Error::Input(format!("calibration patch: {e}")))?;
        rects = vec![Rect::from_array([
            -1e-9 * side,
            -1e-9 * side,
            side * (1.0 + 1e-9),
            side * (1.0 + 1e-9),
        ])];
        &patch
    } else {
        lattice
    };
    let own_lattice = std::ptr::eq(source, lattice);
    let owns = if own_lattice { owns } else { None };
    // Window i belongs to rank i mod ranks, which solves it alone (no
    // message between ranks inside a window's solve: a small problem over
    // every rank spends its time waiting on messages, the more so on a
    // loaded machine). The cut is collective in the distributed layout.
    // A window whose cut leaves a lattice that is not sound (a hinge at its
    // edge, say) is skipped; every rank learns which were kept.
    let mut mine: Vec<(usize, Window)> = Vec::new();
    let mut kept_particles = vec![0u64; rects.len()];
    for (i, r) in rects.iter().enumerate() {
        let owner = i % ranks == rank;
        let sub = match owns {
            // Collective: every rank takes part in every window's cut.
            Some(owns) => window_lattice(world, source, owns, r),
            None if owner => sub_lattice(source, r).map(|s| s.0),
            None => continue,
        };
        if !owner {
            continue;
        }
        if let Ok(w) = sub.and_then(|sub| crate::petsc::on_this_rank(|| Window::new(scene, sub, *r))) {
            kept_particles[i] = w.setup.lattice.points.len() as u64;
            mine.push((i, w));
        }
    }
    let mut kept = vec![0u64; rects.len()];
    world.all_reduce_into(
        &kept_particles[..],
        &mut kept[..],
        mpi::collective::SystemOperation::sum(),
    );
    if kept.iter().all(|&k| k == 0) {
        return Err(Error::Numerical(format!(
            "{}: calibration: no window of the lattice could be cut out soundly",
            scene.source.display()
        )));
    }
    // Windows renumbered over those kept, in their order.
    let index: Vec<usize> = kept
        .iter()
        .scan(0, |n, &k| {
            let i = *n;
            *n += usize::from(k > 0);
            Some(i)
        })
        .collect();
    for (i, _) in mine.iter_mut() {
        *i = index[*i];
    }
    let rects: Vec<Rect> = rects
        .iter()
        .zip(&kept)
        .filter(|(_, &k)| k > 0)
        .map(|(r, _)| *r)
        .collect();
    let n_windows = rects.len();
    let window_particles = kept.iter().sum::<u64>() as usize;
    let source_sum_l2 = sum_l2_over(world, source, owns);
    for (_, w) in mine.iter_mut() {
        // Paper springs keep the solved lattice's own alpha.
        w.alphas = match rule {
            SpringRule::Paper => {
                vec![
                    crate::physics::springs::alpha(source_sum_l2, source.area, scene.thickness);
                    w.setup.lattice.bonds.len()
                ]
            }
            SpringRule::Local => bond_alphas(&w.setup.lattice, rule, scene.thickness),
        };
    }
    let (lambda_t, mu_t) = lame(scene);
    let target = lambda_t / mu_t;
    let bulk = scene.bulk;
    let mut solves = 0;
    let mut window_solvers = Vec::new();
    let mut eval = |wins: &mut [(usize, Window)], t: f64, kn: f64| -> Result<([[f64; 3]; 3], f64)> {
        solves += n_windows;
        let (c, spread, used) = measure(world, wins, n_windows, moduli(t, kn, bulk), scene.plane)?;
        window_solvers = used;
        Ok((c, spread))
    };
    let ratio = |c: &[[f64; 3]; 3]| {
        let (l, m, _) = isotropic_part(c);
        l / m
    };
    // Start from the affine split (Eq. 27/28, or K_s = 0 and the bulk term).
    let (kn, ks0, kappa0) = affine_split(scene);
    let t_start = if kappa0 > 0.0 {
        -4.0 * kappa0 / kn
    } else {
        ks0 / kn
    };
    let (c0, _) = eval(&mut mine, t_start, kn)?;
    let (l0, m0, _) = isotropic_part(&c0);
    let (e0, nu0) = e_nu(l0, m0, scene.plane);
    // Secant on the shape parameter t for lambda / mu.
    let (mut r0, mut f0) = (t_start, ratio(&c0) - target);
    let mut r1 = r0 + if f0 > 0.0 { 0.05 } else { -0.05 };
    let (mut c1, _) = eval(&mut mine, r1, kn)?;
    let mut f1 = ratio(&c1) - target;
    for _ in 0..12 {
        if f1.abs() < 2e-4 * target.max(0.05) || (f1 - f0).abs() < 1e-14 {
            break;
        }
        let r2 = r1 - f1 * (r1 - r0) / (f1 - f0);
        r0 = r1;
        f0 = f1;
        r1 = r2;
        c1 = eval(&mut mine, r1, kn)?.0;
        f1 = ratio(&c1) - target;
    }
    let (l1, m1, _) = isotropic_part(&c1);
    if (l1 / m1 - target).abs() > 1e-3 * target.max(0.05) {
        return Err(Error::Numerical(format!(
            "calibration did not reach nu = {}: the lattice gives nu = {} at best",
            scene.nu,
            e_nu(l1, m1, scene.plane).1
        )));
    }
    // The response is linear in the moduli: scale for mu.
    let kn = mu_t / m1 * kn;
    let (c, spread) = eval(&mut mine, r1, kn)?;
    let (kn, ks, kappa) = moduli(r1, kn, bulk);
    let (l, m, aniso) = isotropic_part(&c);
    let (e_after, nu_after) = e_nu(l, m, scene.plane);
    Ok(Calibration {
        e_before: e0,
        nu_before: nu0,
        e_after,
        nu_after,
        stiffness_after: c,
        anisotropy_after: aniso,
        window_spread_e: spread,
        kn,
        ks,
        kappa,
        solves,
        windows: rects.iter().map(|r| [r.x0, r.y0, r.x1, r.y1]).collect(),
        window_particles,
        window_solvers,
        windows_of_solved_lattice: own_lattice,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::{gradient_fit, inv3, mesh_windows, segment_meets, windows};
    use crate::lattice::geometry::{Cutout, Domain, Rect};
    use crate::lattice::{Lattice, Structure};

    /// A mesh's windows are found from its boundary alone: on a generated
    /// lattice with a hole and a notch (whose boundary particles lie on the
    /// plate's edges, so its bounding box is the plate) they are the
    /// windows the domain gives, none overlapping a cut-out, and a lattice
    /// too small for one has none.
    #[test]
    fn mesh_windows_avoid_holes_as_the_domain_does() {
        let cut = |name: &str, r: [f64; 4]| Cutout {
            name: name.into(),
            rect: Rect::from_array(r),
        };
        let dom = Domain {
            outer: Rect::from_array([0.0, 0.0, 120.0, 60.0]),
            holes: vec![cut("hole", [50.0, 20.0, 70.0, 40.0])],
            notches: vec![cut("notch", [0.0, 28.0, 30.0, 32.0])],
        };
        let h = 1.0;
        let l = Lattice::generate(&dom, h, Structure::C, 3).unwrap();
        let want = windows(&dom, h);
        let got = mesh_windows(&l, h);
        assert!(want.len() >= 2, "{want:?}");
        assert_eq!(got, want);
        for r in &got {
            for c in dom.holes.iter().chain(&dom.notches) {
                let c = c.rect;
                assert!(
                    r.x1 <= c.x0 || r.x0 >= c.x1 || r.y1 <= c.y0 || r.y0 >= c.y1,
                    "{r:?}"
                );
            }
        }
        let small = Domain {
            outer: Rect::from_array([0.0, 0.0, 30.0, 18.0]),
            holes: vec![],
            notches: vec![],
        };
        let l = Lattice::generate(&small, h, Structure::C, 3).unwrap();
        assert!(mesh_windows(&l, h).is_empty());
        assert!(!mesh_windows(&l, 0.9).is_empty());
    }

    #[test]
    fn segments_meet_rectangles_where_they_cross() {
        let r = Rect::from_array([0.0, 0.0, 1.0, 1.0]);
        assert!(segment_meets(&[[-1.0, 0.5], [2.0, 0.5]], &r));
        assert!(segment_meets(&[[0.5, 0.5], [0.6, 0.6]], &r));
        assert!(!segment_meets(&[[-1.0, 1.5], [2.0, 1.5]], &r));
        assert!(!segment_meets(&[[1.5, -1.0], [3.0, 0.5]], &r));
        assert!(segment_meets(&[[1.5, -1.0], [-1.0, 1.5]], &r));
    }

    /// The nalgebra inverse equals the cofactor formula (written out here)
    /// to 1e-14 relative, and a singular matrix gives zeros.
    #[test]
    fn inverse_equals_the_cofactor_formula() {
        let m = [[4.1, 0.3, -1.2], [0.3, 2.7, 0.45], [-1.2, 0.45, 3.3]];
        let c = |i: usize, j: usize| {
            let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
            let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
            m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
        };
        let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
        let inv = inv3(&m);
        for i in 0..3 {
            for j in 0..3 {
                let want = c(j, i) / det;
                assert!((inv[i][j] - want).abs() <= 1e-14 * want.abs().max(1.0), "{i} {j}");
            }
        }
        assert_eq!(
            inv3(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 1.0]]),
            [[0.0; 3]; 3]
        );
    }

    /// The least-squares gradient of an affine field is its gradient, to
    /// round-off.
    #[test]
    fn gradient_fit_recovers_an_affine_field() {
        let pts = [[0.0, 0.0], [1.3, 0.2], [0.4, 1.1], [2.0, 1.7], [0.9, -0.6]];
        let g = [[0.013, -0.004], [0.007, 0.021]];
        let u: Vec<[f64; 2]> = pts
            .iter()
            .map(|p| {
                [
                    0.5 + g[0][0] * p[0] + g[0][1] * p[1],
                    -0.2 + g[1][0] * p[0] + g[1][1] * p[1],
                ]
            })
            .collect();
        let fit = gradient_fit(&pts, &u, &[0, 1, 2, 3, 4]);
        for i in 0..2 {
            for j in 0..2 {
                assert!((fit[i][j] - g[i][j]).abs() < 1e-15, "{i} {j}: {}", fit[i][j]);
            }
        }
    }
}
