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
use std::collections::BTreeMap;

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
    /// Dofs taken out of the solve, `(particle, component) -> value`: whole
    /// fragments that lost every support, and single dofs pinning a rigid
    /// mode a crack set free.
    pub held: BTreeMap<(u32, usize), f64>,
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
            held: BTreeMap::new(),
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
        self.order.push((step, b as u32));
        self.remove(lattice, b, step)
    }

    /// Detaches bond `b` (not a criterion break): used when replaying a
    /// checkpoint's hinge cuts.
    pub fn detach_only(&mut self, lattice: &mut Lattice, b: usize, step: usize) -> Vec<Change> {
        self.remove(lattice, b, step)
    }

    fn remove(&mut self, lattice: &mut Lattice, b: usize, step: usize) -> Vec<Change> {
        assert!(!self.broken[b], "bond {b} broken twice");
        let mut changes = vec![Change {
            bond: b,
            old: bond_kernel(lattice, b, self.model),
            new: None,
        }];
        self.broken[b] = true;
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

    /// Keeps the system solvable after breaks. The material is the set of
    /// intact triangles; triangles sharing an intact edge form a body.
    /// - A body with no constrained dof that touches no other body has lost
    ///   every path to a support: all its dofs are held (out of the solve).
    /// - A body with no constrained dof hanging from the rest by one particle
    ///   (a hinge) could swing freely: its other particles are held and its
    ///   bonds at the hinge detached, so it neither moves nor anchors the body
    ///   it hangs from.
    /// - A lone body with constraints that leave a rigid mode free (say, the
    ///   top half of a cut plate, held only in y by the grip) gets that mode
    ///   pinned at one dof.
    ///
    /// Particles in no intact triangle are held too. Held values are the
    /// current displacements `u`. With delete-only stencils (or CLSM) the
    /// triangles do not describe the coupling, so only particles with no
    /// bond left are held. Returns what happened and the matrix changes
    /// of detached bonds.
    pub fn stabilise(
        &mut self,
        lattice: &mut Lattice,
        constraints: &[Constraint],
        u: &[[f64; 2]],
        step: usize,
    ) -> (Vec<Event>, Vec<Change>) {
        let mut events = Vec::new();
        let mut changes = Vec::new();
        if self.mode == StencilUpdate::Delete || self.model == Model::Clsm {
            // Stencils (or CLSM's two-particle springs) do not follow the
            // triangles here: only particles left with no bond at all leave.
            let mut has_bond = vec![false; lattice.points.len()];
            for (b, bond) in lattice.bonds.iter().enumerate() {
                if !self.broken[b] {
                    has_bond[bond.i as usize] = true;
                    has_bond[bond.j as usize] = true;
                }
            }
            self.hold_lone(|p| !has_bond[p as usize], u, &mut events);
            return (events, changes);
        }
        let mut fixed: Vec<Vec<usize>> = vec![Vec::new(); lattice.points.len()];
        for c in constraints {
            fixed[c.particle as usize].push(c.component);
        }
        for _round in 0..8 {
            let nt = lattice.triangles.len();
            let mut parent: Vec<u32> = (0..nt as u32).collect();
            for (b, bond) in lattice.bonds.iter().enumerate() {
                let [t0, t1] = bond.triangles;
                if self.broken[b]
                    || t1 == NONE
                    || !self.triangle_intact[t0 as usize]
                    || !self.triangle_intact[t1 as usize]
                {
                    continue;
                }
                let (r0, r1) = (find(&mut parent, t0), find(&mut parent, t1));
                if r0 != r1 {
                    parent[r0.max(r1) as usize] = r0.min(r1);
                }
            }
            // Bodies: their triangles and particles; each particle's bodies.
            let mut body_tris: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
            let mut bodies_of: Vec<Vec<u32>> = vec![Vec::new(); lattice.points.len()];
            for t in 0..nt as u32 {
                if !self.triangle_intact[t as usize] {
                    continue;
                }
                let r = find(&mut parent, t);
                body_tris.entry(r).or_default().push(t);
                for &v in &lattice.triangles[t as usize] {
                    if !bodies_of[v as usize].contains(&r) {
                        bodies_of[v as usize].push(r);
                    }
                }
            }
            let mut detached_any = false;
            // Particles outside every body.
            self.hold_lone(|p| bodies_of[p as usize].is_empty(), u, &mut events);
            for (&r, tris) in &body_tris {
                let mut parts: Vec<u32> = tris.iter().flat_map(|&t| lattice.triangles[t as usize]).collect();
                parts.sort_unstable();
                parts.dedup();
                let shared: Vec<u32> = parts
                    .iter()
                    .copied()
                    .filter(|&p| bodies_of[p as usize].len() > 1)
                    .collect();
                let mut dofs: Vec<([f64; 2], usize)> = Vec::new();
                for &p in &parts {
                    for &c in &fixed[p as usize] {
                        dofs.push((lattice.points[p as usize], c));
                    }
                    for c in 0..2 {
                        if self.held.contains_key(&(p, c)) {
                            dofs.push((lattice.points[p as usize], c));
                        }
                    }
                }
                let _ = r;
                if dofs.is_empty() {
                    if shared.is_empty() {
                        for &p in &parts {
                            self.hold_particle(p, u);
                        }
                        events.push(Event {
                            what: EventKind::Floating,
                            particles: parts,
                        });
                    } else if shared.len() == 1 {
                        let h = shared[0];
                        let rest: Vec<u32> = parts.iter().copied().filter(|&p| p != h).collect();
                        for &p in &rest {
                            self.hold_particle(p, u);
                        }
                        for &t in tris {
                            for &e in &self.tri_bonds[t as usize].clone() {
                                let e = e as usize;
                                let bond = lattice.bonds[e];
                                if !self.broken[e] && (bond.i == h || bond.j == h) {
                                    self.detached.push((step, e as u32));
                                    changes.extend(self.remove(lattice, e, step));
                                    detached_any = true;
                                }
                            }
                        }
                        events.push(Event {
                            what: EventKind::Dangling,
                            particles: rest,
                        });
                    }
                } else if shared.is_empty() {
                    let mut pinned = Vec::new();
                    while let Some(mode) = free_rigid_mode(&dofs) {
                        let (p, c) = match mode {
                            "translation in x" => (parts[0], 0),
                            "translation in y" => (parts[0], 1),
                            _ => {
                                // Farthest particle from the constrained dofs' centroid,
                                // pinned across the line to it.
                                let n = dofs.len() as f64;
                                let cen = dofs
                                    .iter()
                                    .fold([0.0; 2], |a, (q, _)| [a[0] + q[0] / n, a[1] + q[1] / n]);
                                let far = *parts
                                    .iter()
                                    .max_by(|&&a, &&b| {
                                        let d = |k: u32| {
                                            let q = lattice.points[k as usize];
                                            (q[0] - cen[0]).hypot(q[1] - cen[1])
                                        };
                                        d(a).total_cmp(&d(b))
                                    })
                                    .expect("a body has particles");
                                let q = lattice.points[far as usize];
                                let c = if (q[0] - cen[0]).abs() >= (q[1] - cen[1]).abs() {
                                    1
                                } else {
                                    0
                                };
                                (far, c)
                            }
                        };
                        if self.held.contains_key(&(p, c)) {
                            break;
                        }
                        self.held.insert((p, c), u[p as usize][c]);
                        dofs.push((lattice.points[p as usize], c));
                        pinned.push(p);
                    }
                    if !pinned.is_empty() {
                        events.push(Event {
                            what: EventKind::Pinned,
                            particles: pinned,
                        });
                    }
                }
            }
            if !detached_any {
                break;
            }
        }
        (events, changes)
    }

    /// Holds every particle with `lone(p)` not held yet; reports them.
    fn hold_lone(&mut self, lone: impl Fn(u32) -> bool, u: &[[f64; 2]], events: &mut Vec<Event>) {
        let found: Vec<u32> = (0..u.len() as u32)
            .filter(|&p| lone(p) && !self.is_held(p))
            .collect();
        if !found.is_empty() {
            for &p in &found {
                self.hold_particle(p, u);
            }
            events.push(Event {
                what: EventKind::Floating,
                particles: found,
            });
        }
    }

    fn is_held(&self, p: u32) -> bool {
        self.held.contains_key(&(p, 0)) && self.held.contains_key(&(p, 1))
    }

    fn hold_particle(&mut self, p: u32, u: &[[f64; 2]]) {
        for c in 0..2 {
            self.held.entry((p, c)).or_insert(u[p as usize][c]);
        }
    }

    /// Held dofs as `(particle, component, value)`.
    pub fn held_dofs(&self) -> Vec<(u32, usize, f64)> {
        self.held.iter().map(|(&(p, c), &v)| (p, c, v)).collect()
    }

    /// Particles with both dofs held.
    pub fn frozen_particles(&self) -> usize {
        self.held
            .keys()
            .filter(|(p, c)| *c == 0 && self.held.contains_key(&(*p, 1)))
            .count()
    }
}

fn find(p: &mut [u32], mut x: u32) -> u32 {
    while p[x as usize] != x {
        p[x as usize] = p[p[x as usize] as usize];
        x = p[x as usize];
    }
    x
}

/// What [`Crack::stabilise`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EventKind {
    /// A fragment lost every support: held.
    Floating,
    /// A fragment hanging by one particle: held and cut off at the hinge.
    Dangling,
    /// A rigid mode pinned at one dof of these particles.
    Pinned,
}

/// One thing [`Crack::stabilise`] did, and to which particles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// What.
    pub what: EventKind,
    /// The particles.
    pub particles: Vec<u32>,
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
    /// Held dofs `(particle, component, value)`.
    pub held: Vec<(u32, usize, f64)>,
    /// Bonds detached (no material left, or cut at a hinge), with their step.
    pub detached: Vec<(usize, u32)>,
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
        let (found, _) = c.stabilise(&mut l, &cs, &u, 1);
        assert!(
            found
                .iter()
                .any(|e| e.what == EventKind::Floating && e.particles.contains(&p)),
            "{found:?}"
        );
        assert!(c.held.contains_key(&(p, 0)) && c.held.contains_key(&(p, 1)));
        assert!(
            c.frozen_particles() < 5,
            "only the isolated particle and its debris: {}",
            c.frozen_particles()
        );
    }
}
