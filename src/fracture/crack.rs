//! The fracture state and its rules, free of PETSc and MPI: which bonds are
//! broken, the strength of each, which triangles are still material, how a
//! break changes the neighbouring stencils, which bonds break next, and
//! which particles have lost every path to a support.

use crate::assembly::{bond_kernel, BondKernel};
use crate::bc::{free_rigid_mode, Constraint};
use crate::lattice::rng::Rng;
use crate::lattice::{stencil_with_intact, Lattice, NONE};
use crate::physics::fracture::{breaks, overload, weibull_strength};
use crate::scene::{BreakPolicy, FractureSpec, Model, StencilUpdate};
use serde::{Deserialize, Serialize};

/// A change of one bond's contribution to the stiffness matrix.
#[derive(Debug, Clone, Copy)]
pub struct Change {
    /// The bond.
    pub bond: usize,
    /// Its contribution before (to subtract).
    pub old: BondKernel,
    /// Its contribution after (to add), `None` if it broke.
    pub new: Option<BondKernel>,
}

/// Broken bonds, strengths and intact triangles.
#[derive(Debug, Clone)]
pub struct Crack {
    /// Per bond: broken.
    pub broken: Vec<bool>,
    /// Per bond: limit normal deformation.
    pub strength: Vec<f64>,
    /// Per triangle: none of its edges is broken.
    pub triangle_intact: Vec<bool>,
    tri_bonds: Vec<[u32; 3]>,
    /// Bonds in the order they broke, with the load step.
    pub order: Vec<(usize, u32)>,
    /// Bonds detached because no intact triangle was left around them.
    pub detached: Vec<(usize, u32)>,
    /// Per particle: taken out of the solve (held at `frozen_at`).
    pub frozen: Vec<bool>,
    /// Displacement a frozen particle is held at.
    pub frozen_at: Vec<[f64; 2]>,
    mode: StencilUpdate,
    model: Model,
}

impl Crack {
    /// Nothing broken; strengths gamma_t or Weibull draws (one per bond in
    /// bond order, so the same on any number of ranks).
    pub fn new(lattice: &Lattice, spec: &FractureSpec, model: Model) -> Crack {
        let nb = lattice.bonds.len();
        let strength = match spec.weibull {
            None => vec![spec.gamma_t; nb],
            Some(w) => {
                let mut r = Rng::new(w.seed ^ 0xB0_4D5);
                (0..nb)
                    .map(|_| weibull_strength(spec.gamma_t, w.modulus, r.uniform()))
                    .collect()
            }
        };
        Crack {
            broken: vec![false; nb],
            strength,
            triangle_intact: vec![true; lattice.triangles.len()],
            tri_bonds: lattice.triangle_bonds(),
            order: Vec::new(),
            detached: Vec::new(),
            frozen: vec![false; lattice.points.len()],
            frozen_at: vec![[0.0; 2]; lattice.points.len()],
            mode: spec.stencils,
            model,
        }
    }

    /// Number of broken bonds.
    pub fn n_broken(&self) -> usize {
        self.order.len()
    }

    /// Normal deformation u_n of every intact bond (NaN for broken ones).
    pub fn normal_deformations(&self, lattice: &Lattice, u: &[[f64; 2]]) -> Vec<f64> {
        let mut us = [[0.0; 2]; 4];
        (0..lattice.bonds.len())
            .map(|b| {
                if self.broken[b] {
                    return f64::NAN;
                }
                let k = bond_kernel(lattice, b, self.model);
                for (a, &p) in k.nodes[..k.len].iter().enumerate() {
                    us[a] = u[p as usize];
                }
                k.op.deformation(&us[..k.len])[0]
            })
            .collect()
    }

    /// The bonds to break now under `policy`: those with u_n above their
    /// strength; the most overloaded one only (ties: lowest bond id) or all.
    pub fn select(&self, u_n: &[f64], policy: BreakPolicy) -> Vec<usize> {
        let over = (0..u_n.len()).filter(|&b| !self.broken[b] && breaks(u_n[b], self.strength[b]));
        match policy {
            BreakPolicy::All => over.collect(),
            BreakPolicy::MostOverloaded => {
                let mut best: Option<(f64, usize)> = None;
                for b in over {
                    let r = overload(u_n[b], self.strength[b]);
                    if best.is_none_or(|(br, _)| r > br) {
                        best = Some((r, b));
                    }
                }
                best.map(|(_, b)| vec![b]).unwrap_or_default()
            }
        }
    }

    /// Breaks bond `b` at load step `step`: removes it and, in crack mode,
    /// moves every bond whose stencil used one of its triangles onto what is
    /// left (`stencil_with_intact`); a bond with no intact triangle left is
    /// detached (removed, listed in `detached`). Returns the matrix changes.
    pub fn break_bond(&mut self, lattice: &mut Lattice, b: usize, step: usize) -> Vec<Change> {
        assert!(!self.broken[b], "bond {b} broken twice");
        let mut changes = vec![Change {
            bond: b,
            old: bond_kernel(lattice, b, self.model),
            new: None,
        }];
        self.broken[b] = true;
        self.order.push((step, b as u32));
        for &t in &lattice.bonds[b].triangles {
            if t == NONE || !self.triangle_intact[t as usize] {
                continue;
            }
            self.triangle_intact[t as usize] = false;
            if self.mode == StencilUpdate::Delete || self.model == Model::Clsm {
                continue;
            }
            for &e in &self.tri_bonds[t as usize] {
                let e = e as usize;
                if e == b || self.broken[e] {
                    continue;
                }
                let bond = lattice.bonds[e];
                let intact = bond
                    .triangles
                    .map(|tt| tt != NONE && self.triangle_intact[tt as usize]);
                match stencil_with_intact(&lattice.points, &bond, intact) {
                    Some(s) if s == lattice.stencils[e] => {}
                    Some(s) => {
                        let old = bond_kernel(lattice, e, self.model);
                        lattice.stencils[e] = s;
                        changes.push(Change {
                            bond: e,
                            old,
                            new: Some(bond_kernel(lattice, e, self.model)),
                        });
                    }
                    None => {
                        changes.push(Change {
                            bond: e,
                            old: bond_kernel(lattice, e, self.model),
                            new: None,
                        });
                        self.broken[e] = true;
                        self.detached.push((step, e as u32));
                    }
                }
            }
        }
        changes
    }

    /// Particles that must leave the solve: every particle of a cluster
    /// whose constraints (scene's and frozen ones) leave a rigid-body mode
    /// free once the broken bonds are gone, and every particle whose own
    /// stiffness block has lost rank (e.g. held by one central spring).
    /// Newly found ones are marked frozen at their displacement in `u`;
    /// returns the clusters found (each a list of particles).
    pub fn freeze_floating(
        &mut self,
        lattice: &Lattice,
        constraints: &[Constraint],
        u: &[[f64; 2]],
    ) -> Vec<Vec<u32>> {
        let n = lattice.points.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        // Connectivity and each particle's 2x2 block (unit springs).
        let mut block = vec![[0.0f64; 3]; n];
        for (b, bond) in lattice.bonds.iter().enumerate() {
            if self.broken[b] {
                continue;
            }
            let k = bond_kernel(lattice, b, self.model);
            for a in 0..k.len {
                let p = k.nodes[a] as usize;
                for r in 0..2 {
                    let (dx, dy) = (k.op.d[r][2 * a], k.op.d[r][2 * a + 1]);
                    block[p][0] += dx * dx;
                    block[p][1] += dx * dy;
                    block[p][2] += dy * dy;
                }
            }
            let (ri, rj) = (find(&mut parent, bond.i), find(&mut parent, bond.j));
            if ri != rj {
                parent[ri.max(rj) as usize] = ri.min(rj);
            }
        }
        let mut comp: Vec<Vec<u32>> = vec![Vec::new(); n];
        for p in 0..n as u32 {
            let r = find(&mut parent, p);
            comp[r as usize].push(p);
        }
        let mut dofs_of: Vec<Vec<([f64; 2], usize)>> = vec![Vec::new(); n];
        for c in constraints {
            let r = find(&mut parent, c.particle);
            dofs_of[r as usize].push((lattice.points[c.particle as usize], c.component));
        }
        for p in 0..n as u32 {
            if self.frozen[p as usize] {
                let r = find(&mut parent, p) as usize;
                dofs_of[r].push((lattice.points[p as usize], 0));
                dofs_of[r].push((lattice.points[p as usize], 1));
            }
        }
        let mut found = Vec::new();
        for r in 0..n {
            if comp[r].is_empty() {
                continue;
            }
            let weak_single = |p: u32| {
                let [a, b, c] = block[p as usize];
                let tr = a + c;
                let det = a * c - b * b;
                // Smallest eigenvalue relative to the trace (~1 for a healthy particle).
                let lmin = 0.5 * (tr - ((a - c).powi(2) + 4.0 * b * b).sqrt());
                tr <= 0.0 || lmin <= 1e-10 * tr || det <= 0.0
            };
            let cluster: Vec<u32> = if free_rigid_mode(&dofs_of[r]).is_some() {
                comp[r]
                    .iter()
                    .copied()
                    .filter(|&p| !self.frozen[p as usize])
                    .collect()
            } else {
                comp[r]
                    .iter()
                    .copied()
                    .filter(|&p| !self.frozen[p as usize] && weak_single(p))
                    .collect()
            };
            if !cluster.is_empty() {
                for &p in &cluster {
                    self.frozen[p as usize] = true;
                    self.frozen_at[p as usize] = u[p as usize];
                }
                found.push(cluster);
            }
        }
        found
    }
}

/// What a checkpoint holds: enough to rebuild the state after `step`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Checkpoint {
    /// Format version.
    pub version: u32,
    /// Scene name.
    pub case: String,
    /// Fingerprint of the run's inputs (lattice size, springs, fracture settings).
    pub fingerprint: String,
    /// Last completed load step.
    pub step: usize,
    /// Bonds in the order they broke, with their step.
    pub order: Vec<(usize, u32)>,
    /// Per-bond strengths.
    pub strength: Vec<f64>,
    /// Frozen particles and their held displacement.
    pub frozen: Vec<(u32, [f64; 2])>,
    /// load.csv rows so far: step, top displacement, reaction, broken bonds.
    pub load: Vec<(usize, f64, f64, usize)>,
    /// Broken-bond sets at the recorded stages: (stage percent, bonds).
    pub stages: Vec<(u32, Vec<u32>)>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::geometry::{Domain, Rect};
    use crate::lattice::{StencilKind, Structure};

    fn spec() -> FractureSpec {
        FractureSpec {
            gamma_t: 1e-3,
            steps: 10,
            policy: BreakPolicy::All,
            stencils: StencilUpdate::Crack,
            weibull: None,
            checkpoint_every: 0,
            load_part: "top".into(),
            pc_reuse: 5,
            full_reassembly: false,
        }
    }

    fn lattice() -> Lattice {
        let d = Domain {
            outer: Rect::from_array([0.0, 0.0, 10.0, 5.0]),
            holes: vec![],
            notches: vec![],
        };
        Lattice::generate(&d, 1.0, Structure::C, 4).unwrap()
    }

    /// After breaking a type-II bond, no intact bond's stencil contains a
    /// triangle with a broken edge: its neighbours become type-I.
    #[test]
    fn crack_stencils_do_not_reach_across() {
        let mut l = lattice();
        let mut c = Crack::new(&l, &spec(), Model::Dlsm);
        let b = (0..l.bonds.len()).find(|&b| l.bonds[b].is_type2()).unwrap();
        let changes = c.break_bond(&mut l, b, 1);
        assert!(
            changes.len() >= 3,
            "the bond and its 4 triangle neighbours change"
        );
        for e in 0..l.bonds.len() {
            if c.broken[e] {
                continue;
            }
            let s = l.stencils[e];
            let bond = l.bonds[e];
            for (k, &t) in bond.triangles.iter().enumerate() {
                if t != NONE && !c.triangle_intact[t as usize] {
                    // That triangle's opposite vertex is not in the stencil.
                    let o = bond.opposite[k];
                    let other = bond.opposite[1 - k];
                    assert!(
                        !s.ids()[2..].contains(&o) || o == other,
                        "bond {e} still uses broken triangle {t}"
                    );
                    assert_ne!(s.kind, StencilKind::Mls);
                }
            }
        }
    }

    #[test]
    fn delete_mode_changes_only_the_bond() {
        let mut l = lattice();
        let mut sp = spec();
        sp.stencils = StencilUpdate::Delete;
        let mut c = Crack::new(&l, &sp, Model::Dlsm);
        let b = (0..l.bonds.len()).find(|&b| l.bonds[b].is_type2()).unwrap();
        assert_eq!(c.break_bond(&mut l, b, 1).len(), 1);
    }

    #[test]
    fn most_overloaded_first_ties_by_id() {
        let l = lattice();
        let c = Crack::new(&l, &spec(), Model::Dlsm);
        let mut un = vec![0.0; l.bonds.len()];
        un[7] = 2e-3;
        un[3] = 2e-3;
        un[5] = 1.5e-3;
        un[9] = 1e-3; // at the threshold: holds
        assert_eq!(c.select(&un, BreakPolicy::MostOverloaded), vec![3]);
        assert_eq!(c.select(&un, BreakPolicy::All), vec![3, 5, 7]);
    }

    /// Cutting every bond around one particle isolates it: it is frozen;
    /// the rest, supported, is not.
    #[test]
    fn isolated_particle_is_frozen() {
        let mut l = lattice();
        let mut c = Crack::new(&l, &spec(), Model::Dlsm);
        let p = (0..l.points.len() as u32)
            .find(|&p| l.points[p as usize][0] > 4.0 && l.points[p as usize][1] > 2.0)
            .unwrap();
        let around: Vec<usize> = (0..l.bonds.len())
            .filter(|&b| l.bonds[b].i == p || l.bonds[b].j == p)
            .collect();
        for b in around {
            // Earlier breaks may already have detached it.
            if !c.broken[b] {
                c.break_bond(&mut l, b, 1);
            }
        }
        let cs: Vec<Constraint> = (0..l.points.len() as u32)
            .filter(|&q| l.points[q as usize][0] == 0.0)
            .flat_map(|q| {
                [
                    Constraint {
                        particle: q,
                        component: 0,
                        value: 0.0,
                    },
                    Constraint {
                        particle: q,
                        component: 1,
                        value: 0.0,
                    },
                ]
            })
            .collect();
        let u = vec![[0.0; 2]; l.points.len()];
        let found = c.freeze_floating(&l, &cs, &u);
        assert!(found.iter().any(|cl| cl.contains(&p)), "{found:?}");
        assert!(c.frozen[p as usize]);
        assert_eq!(
            c.frozen.iter().filter(|f| **f).count(),
            found.iter().map(|c| c.len()).sum::<usize>()
        );
        assert!(c.frozen.iter().filter(|f| **f).count() < 5);
    }
}
