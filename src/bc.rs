//! Boundary conditions as in FEM: tractions become consistent nodal forces
//! on the boundary segments, prescribed displacements become a list of
//! constrained dofs (eliminated symmetrically by the solver layer).

use crate::error::{Error, Result};
use crate::lattice::Lattice;
use serde::Deserialize;

/// A value that may vary along a boundary part: a constant, or a polynomial
/// `sum c x^px y^py` given as `{ poly = [[c, px, py], ...] }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum Profile {
    /// The same value everywhere.
    Const(f64),
    /// A polynomial in x and y.
    Poly {
        /// Terms `[coefficient, power of x, power of y]`.
        poly: Vec<[f64; 3]>,
    },
}

impl Profile {
    /// The value at `p`.
    pub fn eval(&self, p: [f64; 2]) -> f64 {
        match self {
            Profile::Const(v) => *v,
            Profile::Poly { poly } => poly
                .iter()
                .map(|t| t[0] * p[0].powi(t[1] as i32) * p[1].powi(t[2] as i32))
                .sum(),
        }
    }
    /// Highest total degree (0 for a constant).
    pub fn degree(&self) -> u32 {
        match self {
            Profile::Const(_) => 0,
            Profile::Poly { poly } => poly.iter().map(|t| (t[1] + t[2]) as u32).max().unwrap_or(0),
        }
    }
}

/// Where a boundary condition applies.
#[derive(Debug, Clone, PartialEq)]
pub enum Selector {
    /// A named boundary part (`left`, `hole.top`, a Gmsh physical group).
    Part(String),
    /// The particle at this position (a corner, typically).
    Point([f64; 2]),
}

/// Prescribed displacement components and/or tractions on one selector.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryCondition {
    /// Where.
    pub on: Selector,
    /// Prescribed u_x.
    pub ux: Option<Profile>,
    /// Prescribed u_y.
    pub uy: Option<Profile>,
    /// Traction t_x (MPa), as consistent nodal forces.
    pub tx: Option<Profile>,
    /// Traction t_y (MPa).
    pub ty: Option<Profile>,
}

/// A prescribed displacement component: particle (original id), component
/// (0 = x, 1 = y), value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraint {
    /// Particle.
    pub particle: u32,
    /// 0 for u_x, 1 for u_y.
    pub component: usize,
    /// Prescribed value.
    pub value: f64,
}

/// Loads and constraints of a scene on a lattice.
#[derive(Debug, Clone, PartialEq)]
pub struct Loading {
    /// Nodal force per particle (original ids).
    pub forces: Vec<[f64; 2]>,
    /// Constraints, sorted by (particle, component), unique.
    pub constraints: Vec<Constraint>,
}

/// 4-point Gauss-Legendre on [0, 1]: exact for polynomials of degree 7, so
/// nodal forces of tractions up to degree 6 are exact.
const GAUSS: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

/// Particles a selector names; a point selects the particle at that spot
/// (within 1e-6 of the lattice spacing `h`).
pub fn select(lattice: &Lattice, on: &Selector, h: f64) -> Result<Vec<u32>> {
    match on {
        Selector::Part(name) => lattice.parts.get(name).map(|p| p.nodes.clone()).ok_or_else(|| {
            Error::Input(format!(
                "no boundary part '{name}' (parts: {})",
                part_list(lattice)
            ))
        }),
        Selector::Point(x) => {
            // A rank's part of the lattice (distributed layout) holds every
            // boundary particle but not every interior one: only boundary
            // particles are searched there, the same on every rank.
            let part = !lattice.gid.is_empty();
            let boundary: std::collections::BTreeSet<u32> = if part {
                lattice
                    .parts
                    .values()
                    .flat_map(|p| p.nodes.iter().copied())
                    .collect()
            } else {
                Default::default()
            };
            let (best, d) = lattice
                .points
                .iter()
                .enumerate()
                .filter(|(k, _)| !part || boundary.contains(&(*k as u32)))
                .map(|(k, p)| (k, (p[0] - x[0]).hypot(p[1] - x[1])))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .ok_or_else(|| Error::Input("empty lattice".into()))?;
            if d > 1e-6 * h {
                return Err(Error::Input(if part {
                    format!(
                        "no boundary particle at ({}, {}): the nearest is particle {} at distance {d:.3e}; -lattice_layout distributed selects boundary particles only (use -lattice_layout replicated for an interior one)",
                        x[0],
                        x[1],
                        lattice.global_id(best as u32)
                    )
                } else {
                    format!(
                        "no particle at ({}, {}): the nearest is particle {best} at distance {d:.3e}",
                        x[0], x[1]
                    )
                }));
            }
            Ok(vec![best as u32])
        }
    }
}

fn part_list(lattice: &Lattice) -> String {
    lattice.parts.keys().cloned().collect::<Vec<_>>().join(", ")
}

/// Builds nodal forces and constraints. Two conditions prescribing
/// different values on the same dof are an error naming the particle.
/// `pieces` gives, where the lattice is a rank's part of the whole, each
/// of its particles' piece (the smallest lattice id in it) and every
/// piece's size; `None` finds them from the bonds.
pub fn loading(
    lattice: &Lattice,
    bcs: &[BoundaryCondition],
    h: f64,
    pieces: Option<&Pieces>,
) -> Result<Loading> {
    let n = lattice.points.len();
    let mut forces = vec![[0.0; 2]; n];
    let mut constraints: Vec<Constraint> = Vec::new();
    for bc in bcs {
        let nodes = select(lattice, &bc.on, h)?;
        for (c, prof) in [(0usize, &bc.ux), (1, &bc.uy)] {
            if let Some(p) = prof {
                for &k in &nodes {
                    constraints.push(Constraint {
                        particle: k,
                        component: c,
                        value: p.eval(lattice.points[k as usize]),
                    });
                }
            }
        }
        if bc.tx.is_some() || bc.ty.is_some() {
            let Selector::Part(name) = &bc.on else {
                return Err(Error::Input("a traction needs a boundary part".into()));
            };
            let part = &lattice.parts[name];
            for (c, prof) in [(0usize, &bc.tx), (1, &bc.ty)] {
                let Some(p) = prof else { continue };
                if p.degree() > 6 {
                    return Err(Error::Input(format!(
                        "traction on '{name}': polynomial degree above 6"
                    )));
                }
                for &[a, b] in &part.segments {
                    let (fa, fb) = segment_forces(lattice.points[a as usize], lattice.points[b as usize], p);
                    forces[a as usize][c] += fa;
                    forces[b as usize][c] += fb;
                }
            }
        }
    }
    constraints.sort_by_key(|c| (c.particle, c.component));
    let mut unique: Vec<Constraint> = Vec::with_capacity(constraints.len());
    for c in constraints {
        match unique.last() {
            Some(l) if l.particle == c.particle && l.component == c.component => {
                let scale = l.value.abs().max(c.value.abs()).max(f64::MIN_POSITIVE);
                if (l.value - c.value).abs() > 1e-12 * scale {
                    return Err(Error::Input(format!(
                        "particle {} at ({}, {}): u_{} prescribed twice with different values ({} and {})",
                        lattice.global_id(c.particle),
                        lattice.points[c.particle as usize][0],
                        lattice.points[c.particle as usize][1],
                        ["x", "y"][c.component],
                        l.value,
                        c.value
                    )));
                }
            }
            _ => unique.push(c),
        }
    }
    check_rigid_modes(lattice, &unique, pieces)?;
    Ok(Loading {
        forces,
        constraints: unique,
    })
}

/// Consistent nodal forces `(f_a, f_b)` of traction `t` on segment `a b`
/// with linear shape functions (per unit thickness).
pub fn segment_forces(a: [f64; 2], b: [f64; 2], t: &Profile) -> (f64, f64) {
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    let (mut fa, mut fb) = (0.0, 0.0);
    for (s, w) in GAUSS {
        let x = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
        let tv = t.eval(x);
        fa += w * (1.0 - s) * tv * len;
        fb += w * s * tv * len;
    }
    (fa, fb)
}

/// The pieces of a lattice that a rank holds only a part of: the piece
/// (its smallest lattice id) of each of the part's particles, and every
/// piece's size.
#[derive(Debug, Clone, Default)]
pub struct Pieces {
    /// The piece of each particle of the part.
    pub label: Vec<u32>,
    /// Particles in each piece, by piece.
    pub sizes: std::collections::BTreeMap<u32, usize>,
}

/// The constraints must remove every rigid-body mode (two translations and
/// the rotation) of every connected piece of the lattice; otherwise the
/// stiffness matrix is singular. Checked before any assembly.
pub fn check_rigid_modes(lattice: &Lattice, cs: &[Constraint], given: Option<&Pieces>) -> Result<()> {
    // Per piece (by its smallest particle id): its size and its constrained dofs.
    type Piece = (usize, Vec<([f64; 2], usize)>);
    let mut pieces: std::collections::BTreeMap<u32, Piece> = Default::default();
    if let Some(g) = given {
        for (&root, &size) in &g.sizes {
            pieces.insert(root, (size, Vec::new()));
        }
        for c in cs {
            if let Some(piece) = pieces.get_mut(&g.label[c.particle as usize]) {
                piece.1.push((lattice.points[c.particle as usize], c.component));
            }
        }
    } else {
        let n = lattice.points.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for b in &lattice.bonds {
            let (ri, rj) = (
                crate::lattice::find_root(&mut parent, b.i),
                crate::lattice::find_root(&mut parent, b.j),
            );
            if ri != rj {
                parent[ri.max(rj) as usize] = ri.min(rj);
            }
        }
        for p in 0..n as u32 {
            pieces
                .entry(crate::lattice::find_root(&mut parent, p))
                .or_default()
                .0 += 1;
        }
        for c in cs {
            let r = crate::lattice::find_root(&mut parent, c.particle);
            if let Some(piece) = pieces.get_mut(&r) {
                piece.1.push((lattice.points[c.particle as usize], c.component));
            }
        }
    }
    let count = pieces.len();
    for (root, (size, dofs)) in &pieces {
        if let Some(m) = free_rigid_mode(dofs) {
            let where_ = if count == 1 {
                format!(
                    "the prescribed displacements ({} constrained dofs) leave",
                    dofs.len()
                )
            } else {
                format!(
                    "the lattice falls into {count} pieces; the piece of {size} particles containing particle {root} ({} constrained dofs) has",
                    dofs.len()
                )
            };
            return Err(Error::Input(format!(
                "insufficient supports: {where_} the rigid-body {m} free, so the stiffness matrix would be singular"
            )));
        }
    }
    Ok(())
}

/// Which rigid-body mode (if any) constrained dofs `(position, component)`
/// leave free: the modes restricted to those dofs must have rank 3.
pub fn free_rigid_mode(dofs: &[([f64; 2], usize)]) -> Option<&'static str> {
    if !dofs.iter().any(|d| d.1 == 0) {
        return Some("translation in x");
    }
    if !dofs.iter().any(|d| d.1 == 1) {
        return Some("translation in y");
    }
    // Gram matrix of the three modes on the constrained dofs, coordinates
    // centred and scaled for conditioning.
    let n = dofs.len() as f64;
    let c = dofs
        .iter()
        .fold([0.0; 2], |s, (p, _)| [s[0] + p[0] / n, s[1] + p[1] / n]);
    let scale = dofs
        .iter()
        .map(|(p, _)| (p[0] - c[0]).hypot(p[1] - c[1]))
        .fold(0.0, f64::max);
    if scale == 0.0 {
        return Some("rotation");
    }
    let mut g = [[0.0; 3]; 3];
    for (p, comp) in dofs {
        let (x, y) = ((p[0] - c[0]) / scale, (p[1] - c[1]) / scale);
        let row = if *comp == 0 { [1.0, 0.0, -y] } else { [0.0, 1.0, x] };
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] += row[i] * row[j];
            }
        }
    }
    let det = g[0][0] * (g[1][1] * g[2][2] - g[1][2] * g[2][1])
        - g[0][1] * (g[1][0] * g[2][2] - g[1][2] * g[2][0])
        + g[0][2] * (g[1][0] * g[2][1] - g[1][1] * g[2][0]);
    let tr = g[0][0] + g[1][1] + g[2][2];
    (det <= 1e-12 * tr * tr * tr).then_some("rotation")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodal_forces_of_polynomial_traction_are_exact() {
        // t = 1 + 2 y + 3 y^2 on the segment x = 0, y in [0, 2]:
        // f_a = int (1 - y/2) t dy = 2 + 4/3... computed by hand:
        // int_0^2 t dy = 2 + 4 + 8 = 14; int_0^2 (y/2) t dy = 1 + 8/3 + 6 = 29/3.
        let t = Profile::Poly {
            poly: vec![[1.0, 0.0, 0.0], [2.0, 0.0, 1.0], [3.0, 0.0, 2.0]],
        };
        let (fa, fb) = segment_forces([0.0, 0.0], [0.0, 2.0], &t);
        assert!((fb - 29.0 / 3.0).abs() < 1e-12);
        assert!((fa - (14.0 - 29.0 / 3.0)).abs() < 1e-12);
    }
}
