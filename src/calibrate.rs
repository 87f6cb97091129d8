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
//! Calibration then replaces (K_n, K_s) by the pair for which a patch of the
//! same lattice (same structure, spacing, seed and perturbation) in uniaxial
//! tension shows the requested E and nu: nu_eff depends only on the ratio
//! K_s / K_n (the relaxed response is homogeneous of degree one in the
//! springs), so a secant iteration on that ratio matches nu, and a scaling
//! matches E.

use crate::bc;
use crate::driver::{mean_diagonal, Setup};
use crate::error::{Error, Result};
use crate::lattice::geometry::{Domain, Rect};
use crate::lattice::Lattice;
use crate::physics::{spring_constants, Springs};
use crate::scene::{BoundaryCondition, Geometry, Profile, Scene, Selector};
use crate::solver::{self, Strategy};
use serde::Serialize;
use std::time::Instant;

/// How bond springs follow the lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpringRule {
    /// One alpha for all bonds (Eq. 29).
    Paper,
    /// alpha_b = l_b^2 / A_b per bond.
    Local,
}

impl SpringRule {
    /// Parses `paper|local`.
    pub fn parse(s: &str) -> Option<SpringRule> {
        match s {
            "paper" => Some(SpringRule::Paper),
            "local" => Some(SpringRule::Local),
            _ => None,
        }
    }
    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            SpringRule::Paper => "paper",
            SpringRule::Local => "local",
        }
    }
}

/// alpha_b of every bond under `rule`.
pub fn bond_alphas(lattice: &Lattice, rule: SpringRule, thickness: f64) -> Vec<f64> {
    match rule {
        SpringRule::Paper => {
            let a = crate::physics::springs::alpha(lattice.sum_l2(), lattice.area, thickness);
            vec![a; lattice.bonds.len()]
        }
        SpringRule::Local => {
            let tri_area: Vec<f64> = lattice
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|k| lattice.points[k as usize]);
                    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
                })
                .collect();
            lattice
                .bonds
                .iter()
                .map(|b| {
                    let share: f64 = b
                        .triangles
                        .iter()
                        .filter(|&&t| t != crate::lattice::NONE)
                        .map(|&t| tri_area[t as usize] / 3.0)
                        .sum();
                    let (p, q) = (lattice.points[b.i as usize], lattice.points[b.j as usize]);
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)) / (share * thickness)
                })
                .collect()
        }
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

/// What calibration measured and chose.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Effective E and nu of the patch with the uncalibrated springs.
    pub e_before: f64,
    /// See `e_before`.
    pub nu_before: f64,
    /// Effective E and nu with the calibrated springs.
    pub e_after: f64,
    /// See `e_after`.
    pub nu_after: f64,
    /// Calibrated moduli (k_b = K / alpha_b).
    pub kn: f64,
    /// See `kn`.
    pub ks: f64,
    /// Patch solves.
    pub solves: usize,
    /// Patch particles.
    pub patch_particles: usize,
    /// Wall seconds.
    pub seconds: f64,
}

/// Effective (E, nu) of `setup`'s patch with the springs `springs`: the
/// patch [0, 32h] x [0, 16h] pulled by sigma_xx = s on its right edge
/// (rollers on the left, the origin pinned); strains from least-squares
/// slopes of u_x(x) and u_y(y) over the particles at least 4h inside.
fn effective(setup: &mut Setup, springs: Vec<Springs>, sigma: f64) -> Result<(f64, f64)> {
    setup.springs = springs;
    let k = setup.stiffness(None)?;
    let a = k.duplicate()?;
    let b = setup.vector()?;
    let coords = setup.coordinates()?;
    let diag = mean_diagonal(&k, &b)?;
    setup.system(&k, &a, &b, 1.0, &[], diag)?;
    let x = b.duplicate()?;
    let strategy = Strategy::for_springs(setup.weakest_springs());
    let info = solver::solve(&a, &b, &x, &coords, strategy, 1e-12)?;
    solver::check_definite(&info, &format!("(calibration patch) {}", material(&setup.scene)))?;
    let u = setup.to_particles(&x.gather_to_all()?);
    let h = setup.scene.h;
    let (mut xs, mut ux, mut ys, mut uy) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (p, d) in setup.lattice.points.iter().zip(&u) {
        if p[0] > 4.0 * h && p[0] < 28.0 * h && p[1] > 4.0 * h && p[1] < 12.0 * h {
            xs.push(p[0]);
            ux.push(d[0]);
            ys.push(p[1]);
            uy.push(d[1]);
        }
    }
    let slope = |t: &[f64], v: &[f64]| {
        let n = t.len() as f64;
        let (mt, mv) = (t.iter().sum::<f64>() / n, v.iter().sum::<f64>() / n);
        let num: f64 = t.iter().zip(v).map(|(a, b)| (a - mt) * (b - mv)).sum();
        let den: f64 = t.iter().map(|a| (a - mt).powi(2)).sum();
        num / den
    };
    let (exx, eyy) = (slope(&xs, &ux), slope(&ys, &uy));
    // Uniaxial stress: plane stress E = s / exx, nu = -eyy / exx. In plane
    // strain these are E / (1 - nu^2) and nu / (1 - nu); invert.
    let (e1, n1) = (sigma / exx, -eyy / exx);
    Ok(match setup.scene.plane {
        crate::physics::Plane::Stress => (e1, n1),
        crate::physics::Plane::Strain => {
            let nu = n1 / (1.0 + n1);
            (e1 * (1.0 - nu * nu), nu)
        }
    })
}

fn material(s: &Scene) -> String {
    format!(
        "a material with nu = {} (plane {}) on lattice structure {}, h = {}",
        s.nu,
        s.plane.name(),
        s.structure.name(),
        s.h
    )
}

/// Calibrates (K_n, K_s) for `scene` with bond rule `rule` (every rank
/// takes part; the result is the same on all).
pub(crate) fn calibrate(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    rule: SpringRule,
    rank: usize,
    ranks: usize,
) -> Result<Calibration> {
    let t0 = Instant::now();
    let h = scene.h;
    let dom = Domain {
        outer: Rect::from_array([0.0, 0.0, 32.0 * h, 16.0 * h]),
        holes: vec![],
        notches: vec![],
    };
    let lattice = Lattice::generate_with(&dom, h, scene.structure, scene.seed, scene.perturbation)
        .map_err(|e| Error::Input(format!("calibration patch: {e}")))?;
    let sigma = 1e-3 * scene.e;
    let bcs = vec![
        BoundaryCondition {
            on: Selector::Part("left".into()),
            ux: Some(Profile::Const(0.0)),
            uy: None,
            tx: None,
            ty: None,
        },
        BoundaryCondition {
            on: Selector::Point([0.0, 0.0]),
            ux: None,
            uy: Some(Profile::Const(0.0)),
            tx: None,
            ty: None,
        },
        BoundaryCondition {
            on: Selector::Part("right".into()),
            ux: None,
            uy: None,
            tx: Some(Profile::Const(sigma)),
            ty: None,
        },
    ];
    let loading = bc::loading(&lattice, &bcs, h)?;
    let map = crate::driver::distribute(world, &lattice, rank, ranks)?;
    let alphas = bond_alphas(&lattice, rule, scene.thickness);
    let base = spring_constants(scene.e, scene.nu, scene.plane, 1.0);
    let mut patch_scene = scene.clone();
    patch_scene.geometry = Geometry::Generated(dom);
    patch_scene.bcs = bcs;
    patch_scene.lines.clear();
    patch_scene.fracture = None;
    patch_scene.effects.clear();
    let own = map.owned(rank);
    let owned_old: Vec<u32> = own.clone().map(|p| map.old_of_new[p as usize]).collect();
    let n = lattice.points.len();
    let mut setup = Setup {
        scene: patch_scene,
        lattice,
        loading,
        map,
        sp: base,
        springs: Vec::new(),
        springs_info: serde_json::Value::Null,
        alpha: 1.0,
        rank,
        ranks,
        own,
        owned_old,
        out_dir: std::path::PathBuf::new(),
        restart: None,
        times: crate::stages::Stages::new(),
        t_total: t0,
        reference: None,
    };
    let mut solves = 0;
    let mut eval = |setup: &mut Setup, kn: f64, ks: f64| -> Result<(f64, f64)> {
        solves += 1;
        effective(setup, table(&alphas, kn, ks), sigma)
    };
    let (e0, nu0) = eval(&mut setup, base.k_n, base.k_s)?;
    // Secant on rho = K_s / K_n for nu (K_n fixed), then scale for E.
    let kn = base.k_n;
    let target = scene.nu;
    let (mut r0, mut f0) = (base.k_s / base.k_n, nu0 - target);
    let mut r1 = r0 + if f0 < 0.0 { -0.1 } else { 0.1 };
    let (mut e1, nu1) = eval(&mut setup, kn, r1 * kn)?;
    let mut f1 = nu1 - target;
    for _ in 0..12 {
        if f1.abs() < 1e-4 || (f1 - f0).abs() < 1e-14 {
            break;
        }
        let r2 = r1 - f1 * (r1 - r0) / (f1 - f0);
        r0 = r1;
        f0 = f1;
        r1 = r2;
        let (e, nu) = eval(&mut setup, kn, r1 * kn)?;
        e1 = e;
        f1 = nu - target;
    }
    if f1.abs() >= 1e-3 {
        return Err(Error::Numerical(format!(
            "calibration did not reach nu = {target}: the lattice gives nu = {} at best",
            f1 + target
        )));
    }
    let s = scene.e / e1;
    let (kn, ks) = (s * kn, s * r1 * kn);
    let (e_after, nu_after) = eval(&mut setup, kn, ks)?;
    Ok(Calibration {
        e_before: e0,
        nu_before: nu0,
        e_after,
        nu_after,
        kn,
        ks,
        solves,
        patch_particles: n,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
