//! The lattice's own fracture toughness, measured so that the energy
//! criterion reaches K_Ic = sqrt(G_f E').
//!
//! Bonds sized by [`crate::physics::fracture::energy_limit`] hold exactly
//! G_f per unit of straight crack, but a brittle lattice does not break at
//! the Griffith load: the bond at a sharp tip reaches its limit only when the
//! tip's field has stored more than it (lattice trapping; the energy beyond
//! the broken bond's goes into the neighbours that unload with it). That
//! excess does not depend on h (the lattice is self-similar in h), only on
//! the structure and the springs. So it is measured once per run, on a
//! patch of the run's structure, spacing, seed and springs: a straight crack
//! from the patch's left edge to its centre, the patch held on a frame 2.5 h
//! wide at the mode-I tip field of unit K centred at the crack's tip. The
//! field is linear in K, so the K that brings the next bond to its limit is
//! 1 / max(u_n / limit); that bond breaks, the tip moves to it, and so on
//! for BREAKS bonds. The median of those K over K_Ic is the factor by which
//! every bond's limit is divided (the response is linear in the limits: the
//! whole load-displacement curve of the run scales by its inverse).

use super::crack::{limits, Crack};
use crate::bc::Constraint;
use crate::error::{Error, Result};
use crate::lattice::geometry::{Domain, Rect};
use crate::lattice::Lattice;
use crate::physics::fracture::mode_i_displacement;
use crate::physics::Plane;
use crate::problem::{mean_diagonal, Setup};
use crate::scene::{Criterion, FractureSpec};
use crate::solver::{LinearSolver, Strategy};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Side of the patch, width of its frame, in units of h; bonds broken.
const SIDE: f64 = 40.0;
const FRAME: f64 = 2.5;
const BREAKS: usize = 12;

/// What the toughness measurement found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Toughness {
    /// K_Ic = sqrt(G_f E') that the run is scaled to, MPa sqrt(m).
    pub k_ic: f64,
    /// The K that broke each bond in turn with the unscaled limits.
    pub k_needed: Vec<f64>,
    /// Their median over K_Ic: every limit is divided by it.
    pub factor: f64,
    /// Particles of the patch.
    pub particles: usize,
    /// What the patch is: a lattice of the run's structure, spacing, seed
    /// and perturbation (for a mesh lattice: of the scene's structure, not
    /// of the mesh).
    pub patch: String,
    /// Wall seconds.
    pub seconds: f64,
}

/// Measures the toughness of `setup`'s lattice under `spec`'s energy
/// criterion (collective; the result is the same on all ranks). The patch
/// is small: rank 0 solves it alone and broadcasts what it found (or its
/// error), so that the measurement neither waits on messages between ranks
/// nor depends on their number.
pub(crate) fn measure(
    world: &mpi::topology::SimpleCommunicator,
    setup: &Setup,
    spec: &FractureSpec,
) -> Result<Toughness> {
    use mpi::traits::Communicator;
    let found = if world.rank() == 0 {
        crate::petsc::on_this_rank(|| measure_alone(setup, spec))
            .and_then(|t| serde_json::to_vec(&t).map_err(|e| Error::Internal(format!("toughness: {e}"))))
    } else {
        Ok(Vec::new())
    };
    let bytes = crate::comm::broadcast_bytes(world, 0, crate::comm::agree(world, found)?);
    serde_json::from_slice(&bytes).map_err(|e| Error::Internal(format!("toughness: {e}")))
}

/// [`measure`] on this rank alone (its PETSc objects created inside
/// [`crate::petsc::on_this_rank`]).
fn measure_alone(setup: &Setup, spec: &FractureSpec) -> Result<Toughness> {
    let t0 = Instant::now();
    let Criterion::Energy(g_f) = spec.criterion else {
        return Err(Error::Internal("toughness needs the energy criterion".into()));
    };
    let scene = &setup.scene;
    let h = scene.h;
    let side = SIDE * h;
    let dom = Domain {
        outer: Rect::from_array([0.0, 0.0, side, side]),
        holes: vec![],
        notches: vec![],
    };
    let mut patch = Lattice::generate_with(&dom, h, scene.structure, scene.seed, scene.perturbation)
        .map_err(|e| Error::Input(format!("fracture toughness patch: {e}")))?;
    // The run's springs on the patch: the same rule and moduli.
    let (kn, ks) = (setup.sp.k_n * setup.alpha, setup.sp.k_s * setup.alpha);
    let alphas = crate::calibrate::bond_alphas(&patch, scene.springs, scene.thickness);
    let springs = crate::calibrate::table(&alphas, kn, ks);
    let limit = limits(&patch, spec.criterion, &springs, scene.thickness);
    let mut plain = spec.clone();
    plain.weibull = None;
    let mut crack = Crack::new(&patch, &plain, scene.model, &springs, scene.thickness);
    // The initial crack: every bond crossing y = side / 2 left of the centre.
    let (xc, yc) = (0.5 * side, 0.5 * side);
    let cut: Vec<usize> = (0..patch.bonds.len())
        .filter(|&b| {
            let (p, q) = (
                patch.points[patch.bonds[b].i as usize],
                patch.points[patch.bonds[b].j as usize],
            );
            if (p[1] - yc) * (q[1] - yc) >= 0.0 {
                return false;
            }
            let x = p[0] + (yc - p[1]) / (q[1] - p[1]) * (q[0] - p[0]);
            x < xc
        })
        .collect();
    for b in cut {
        if !crack.broken[b] {
            crack.break_bond(&mut patch, b, 0);
        }
    }
    let frame = FRAME * h;
    let fixed: Vec<u32> = (0..patch.points.len() as u32)
        .filter(|&k| {
            let p = patch.points[k as usize];
            p[0] < frame || p[1] < frame || side - p[0] < frame || side - p[1] < frame
        })
        .collect();
    let constraints: Vec<Constraint> = fixed
        .iter()
        .flat_map(|&k| {
            (0..2).map(move |component| Constraint {
                particle: k,
                component,
                value: 0.0,
            })
        })
        .collect();
    let inner: Vec<bool> = patch
        .bonds
        .iter()
        .map(|b| {
            let (p, q) = (patch.points[b.i as usize], patch.points[b.j as usize]);
            [p, q].iter().all(|p| {
                p[0] >= 2.0 * frame
                    && p[1] >= 2.0 * frame
                    && side - p[0] >= 2.0 * frame
                    && side - p[1] >= 2.0 * frame
            })
        })
        .collect();
    let particles = patch.points.len();
    let mut ws = crate::calibrate::window_setup(scene, patch, constraints)?;
    ws.springs = springs;
    let (_, mu) = crate::calibrate::lame(scene);
    let (kappa, e_prime) = match scene.plane {
        Plane::Stress => ((3.0 - scene.nu) / (1.0 + scene.nu), scene.e),
        Plane::Strain => (3.0 - 4.0 * scene.nu, scene.e / (1.0 - scene.nu * scene.nu)),
    };
    let k_ic = (g_f * e_prime).sqrt();
    let mut tip = [xc, yc];
    let mut k_needed = Vec::new();
    for _ in 0..BREAKS {
        for c in ws.loading.constraints.iter_mut() {
            let p = ws.lattice.points[c.particle as usize];
            c.value = mode_i_displacement(1.0, mu, kappa, p[0] - tip[0], p[1] - tip[1])[c.component];
        }
        let k = ws.stiffness(Some(&crack.broken))?;
        let a = k.duplicate()?;
        let b = ws.vector()?;
        let x = ws.vector()?;
        let coords = ws.coordinates()?;
        let diag = mean_diagonal(&k, &b)?;
        ws.system(&k, &a, &b, 1.0, &[], diag)?;
        // On this rank alone; where k_s < 0, the calibration windows' direct
        // solver.
        let strategy = match Strategy::for_springs(ws.weakest_springs()) {
            Strategy::MumpsCholesky => Strategy::direct_on_one_rank(),
            s => s,
        };
        let solver = LinearSolver::with_prefix(&a, &coords, strategy, 1e-10, "toughness_")?;
        solver.solve(&a, &b, &x)?;
        let u = ws.to_particles(&x.gather_to_all()?);
        let un = crack.normal_deformations(&ws.lattice, &u);
        let (best, ratio) = (0..un.len())
            .filter(|&b| !crack.broken[b] && inner[b] && un[b] > 0.0)
            .map(|b| (b, un[b] / limit[b]))
            .fold((usize::MAX, 0.0), |m, v| if v.1 > m.1 { v } else { m });
        if best == usize::MAX {
            break;
        }
        k_needed.push(1.0 / ratio);
        let bond = ws.lattice.bonds[best];
        let (p, q) = (
            ws.lattice.points[bond.i as usize],
            ws.lattice.points[bond.j as usize],
        );
        let mid = [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])];
        crack.break_bond(&mut ws.lattice, best, 0);
        if mid[0] > tip[0] {
            tip = mid;
        }
    }
    if k_needed.is_empty() {
        return Err(Error::Numerical(
            "fracture toughness patch: no bond of the patch opened under the tip field".into(),
        ));
    }
    let mut sorted = k_needed.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let median = sorted[sorted.len() / 2];
    if !(median.is_finite() && median > 0.0) {
        return Err(Error::Numerical(format!(
            "fracture toughness patch: the stress intensity that breaks a bond is {median}"
        )));
    }
    Ok(Toughness {
        k_ic,
        k_needed,
        factor: median / k_ic,
        particles,
        patch: format!(
            "{SIDE} h square of structure {}, h = {h}, seed {}{}",
            scene.structure.name(),
            scene.seed,
            if matches!(scene.geometry, crate::scene::Geometry::Mesh(_)) {
                " (the run's lattice is a mesh: its own toughness is not measured)"
            } else {
                ""
            }
        ),
        seconds: t0.elapsed().as_secs_f64(),
    })
}
