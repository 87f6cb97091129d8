//! FEM meshes (P1 or P2 over a triangulation), boundary parts with their
//! edge nodes, and evaluation of a nodal field at arbitrary points.

use super::element::{barycentric, shape};
use crate::lattice::Lattice;
use crate::physics::cst_gradients;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A P1 or P2 mesh: vertices first, then (P2) one node per edge.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FemMesh {
    /// 1 or 2.
    pub order: u8,
    /// Node coordinates.
    pub nodes: Vec<[f64; 2]>,
    /// Per element: 3 (P1) or 6 (P2: vertices, then midpoints of 01, 12, 20) nodes.
    pub elements: Vec<Vec<u32>>,
    /// Boundary parts: their nodes, and their edges as (a, b, midpoint or u32::MAX).
    #[serde(skip)]
    pub parts: BTreeMap<String, (Vec<u32>, Vec<[u32; 3]>)>,
}

impl FemMesh {
    /// Builds the mesh of `order` on the triangles of `t` (a lattice used as
    /// a triangulation).
    pub fn from_triangulation(t: &Lattice, order: u8) -> FemMesh {
        let nv = t.points.len() as u32;
        let mut nodes = t.points.clone();
        let edge_node = |a: u32, b: u32| -> u32 {
            let key = (a.min(b), a.max(b));
            let k = t.bonds.partition_point(|bd| (bd.i, bd.j) < key);
            debug_assert!(k < t.bonds.len() && (t.bonds[k].i, t.bonds[k].j) == key);
            nv + k as u32
        };
        if order == 2 {
            for b in &t.bonds {
                let (p, q) = (t.points[b.i as usize], t.points[b.j as usize]);
                nodes.push([0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]);
            }
        }
        let elements = t
            .triangles
            .iter()
            .map(|tr| {
                let mut e = tr.to_vec();
                if order == 2 {
                    e.push(edge_node(tr[0], tr[1]));
                    e.push(edge_node(tr[1], tr[2]));
                    e.push(edge_node(tr[2], tr[0]));
                }
                e
            })
            .collect();
        let mut parts = BTreeMap::new();
        for (name, p) in &t.parts {
            let mut ns = p.nodes.clone();
            let mut segs = Vec::new();
            for &[a, b] in &p.segments {
                let m = if order == 2 { edge_node(a, b) } else { u32::MAX };
                if order == 2 {
                    ns.push(m);
                }
                segs.push([a, b, m]);
            }
            ns.sort_unstable();
            ns.dedup();
            parts.insert(name.clone(), (ns, segs));
        }
        FemMesh {
            order,
            nodes,
            elements,
            parts,
        }
    }
}

/// A FEM solution that can be evaluated anywhere in its mesh.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FemField {
    /// The mesh.
    pub mesh: FemMesh,
    /// Nodal displacements.
    pub u: Vec<[f64; 2]>,
    /// What made it (scene, model, h, ...), for the record.
    pub about: String,
    #[serde(skip)]
    grid: Option<Grid>,
}

#[derive(Debug, Clone)]
struct Grid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl FemField {
    /// A field on `mesh`.
    pub fn new(mesh: FemMesh, u: Vec<[f64; 2]>, about: String) -> FemField {
        FemField {
            mesh,
            u,
            about,
            grid: None,
        }
    }

    fn build_grid(&mut self) {
        let m = &self.mesh;
        let (mut x0, mut y0, mut x1, mut y1) =
            (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &m.nodes {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        let n = (m.elements.len() as f64).sqrt().max(1.0);
        let cell = ((x1 - x0).max(y1 - y0) / n).max(f64::MIN_POSITIVE);
        let nx = ((x1 - x0) / cell) as usize + 1;
        let ny = ((y1 - y0) / cell) as usize + 1;
        let mut cells = vec![Vec::new(); nx * ny];
        for (k, e) in m.elements.iter().enumerate() {
            let p: Vec<[f64; 2]> = e[..3].iter().map(|&v| m.nodes[v as usize]).collect();
            let (ax, bx) = (
                p.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min),
                p.iter().map(|q| q[0]).fold(f64::NEG_INFINITY, f64::max),
            );
            let (ay, by) = (
                p.iter().map(|q| q[1]).fold(f64::INFINITY, f64::min),
                p.iter().map(|q| q[1]).fold(f64::NEG_INFINITY, f64::max),
            );
            let (i0, i1) = (
                ((ax - x0) / cell) as usize,
                (((bx - x0) / cell) as usize).min(nx - 1),
            );
            let (j0, j1) = (
                ((ay - y0) / cell) as usize,
                (((by - y0) / cell) as usize).min(ny - 1),
            );
            for j in j0..=j1 {
                for i in i0..=i1 {
                    cells[j * nx + i].push(k as u32);
                }
            }
        }
        self.grid = Some(Grid {
            x0,
            y0,
            cell,
            nx,
            ny,
            cells,
        });
    }

    /// The displacement at `x`: point location (grid of element boxes, then
    /// barycentric coordinates), then the element's shape functions. A point
    /// outside every element by more than 1e-9 of the element size gets the
    /// nearest element's extrapolation and is reported as `false`.
    pub fn eval(&mut self, x: [f64; 2]) -> ([f64; 2], bool) {
        if self.grid.is_none() {
            self.build_grid();
        }
        let g = self.grid.as_ref().expect("built above");
        let i = (((x[0] - g.x0) / g.cell).max(0.0) as usize).min(g.nx - 1);
        let j = (((x[1] - g.y0) / g.cell).max(0.0) as usize).min(g.ny - 1);
        let m = &self.mesh;
        let mut best: Option<(f64, u32, [f64; 3])> = None;
        for &k in &g.cells[j * g.nx + i] {
            let e = &m.elements[k as usize];
            let p = [
                m.nodes[e[0] as usize],
                m.nodes[e[1] as usize],
                m.nodes[e[2] as usize],
            ];
            let l = barycentric(&p, x);
            let worst = l.iter().copied().fold(f64::INFINITY, f64::min);
            if best.is_none_or(|b| worst > b.0) {
                best = Some((worst, k, l));
            }
            if worst >= 0.0 {
                break;
            }
        }
        let Some((worst, k, l)) = best else {
            return ([f64::NAN; 2], false);
        };
        let e = &m.elements[k as usize];
        let p = [
            m.nodes[e[0] as usize],
            m.nodes[e[1] as usize],
            m.nodes[e[2] as usize],
        ];
        let grads = cst_gradients(&p).unwrap_or([[0.0; 2]; 3]);
        let (mut n, mut dn) = ([0.0; 6], [[0.0; 2]; 6]);
        let nn = shape(m.order, l, &grads, &mut n, &mut dn);
        let mut u = [0.0; 2];
        for a in 0..nn {
            let ua = self.u[e[a] as usize];
            u[0] += n[a] * ua[0];
            u[1] += n[a] * ua[1];
        }
        (u, worst >= -1e-9)
    }
}

/// Errors of `u` at `points` against a reference `r(x)`: the paper's
/// Err = max |u - r| / max |r| and the RMS version (vector norms).
pub fn errors(points: &[[f64; 2]], u: &[[f64; 2]], mut r: impl FnMut([f64; 2]) -> [f64; 2]) -> (f64, f64) {
    let (mut num, mut den, mut s_num, mut s_den) = (0.0f64, 0.0f64, 0.0, 0.0);
    for (p, v) in points.iter().zip(u) {
        let w = r(*p);
        let d = (v[0] - w[0]).hypot(v[1] - w[1]);
        let m = w[0].hypot(w[1]);
        num = num.max(d);
        den = den.max(m);
        s_num += d * d;
        s_den += m * m;
    }
    (num / den, (s_num / s_den).sqrt())
}
