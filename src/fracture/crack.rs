//! The fracture state and its rules, free of PETSc and MPI: which bonds are
//! broken, the strength of each, which triangles are still material, how a
//! break changes the neighbouring stencils, which bonds break next, and
//! which particles have lost every path to a support.

use crate::assembly::{bond_kernel, BondKernel};
use crate::bc::{free_rigid_mode, Constraint};
use crate::fracture::spec::{BreakPolicy, Criterion, FractureSpec, StencilUpdate};
use crate::lattice::rng::Rng;
use crate::lattice::{stencil_with_intact, Lattice, NONE};
use crate::physics::fracture::{breaks, energy_limit, overload, weibull_strength};
use crate::physics::Model;
use crate::physics::Springs;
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
    pub(crate) tri_bonds: Vec<[u32; 3]>,
    /// Bonds in the order they broke, with the load step (their ids in the
    /// whole lattice).
    pub order: Vec<(usize, u32)>,
    /// Bonds detached because no intact triangle was left around them.
    pub detached: Vec<(usize, u32)>,
    /// Dofs taken out of the solve, `(particle, component) -> value`: whole
    /// fragments that lost every support, and single dofs pinning a rigid
    /// mode a crack set free.
    pub held: BTreeMap<(u32, usize), f64>,
    pub(crate) mode: StencilUpdate,
    pub(crate) model: Model,
}

/// Every bond's limit normal deformation under `criterion`: gamma_t for
/// all, or from the fracture energy, the bond's length, area share and
/// normal spring ([`energy_limit`]).
pub fn limits(lattice: &Lattice, criterion: Criterion, springs: &[Springs], thickness: f64) -> Vec<f64> {
    match criterion {
        Criterion::Stretch(g) => vec![g; lattice.bonds.len()],
        Criterion::Energy(g_f) => {
            let shares = lattice.bond_areas();
            lattice
                .bonds
                .iter()
                .zip(shares)
                .zip(springs)
                .map(|((b, share), s)| {
                    let (p, q) = (lattice.points[b.i as usize], lattice.points[b.j as usize]);
                    let l = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                    energy_limit(g_f, thickness, share, l, s.k_n)
                })
                .collect()
        }
    }
}

/// The work done by the load part and the energy dissipated, from the
/// load steps `(step, displacement, reaction, broken)`: between two steps
/// the lattice is linear with the damage of the earlier one and the load is
/// proportional, so the reaction grows along the secant F_{k-1} / u_{k-1};
/// the breaks at a step then drop it at fixed displacement. Dissipated:
/// the work less the energy still stored at the last step, F u / 2.
pub fn energy_balance(rows: &[(usize, f64, f64, usize)]) -> (f64, f64) {
    let mut work = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for &(_, u, f, _) in rows {
        work += match prev {
            None => 0.5 * f * u,
            Some((u0, f0)) if u0 != 0.0 => 0.5 * f0 / u0 * (u * u - u0 * u0),
            Some(_) => 0.5 * f * u,
        };
        prev = Some((u, f));
    }
    let stored = prev.map_or(0.0, |(u, f)| 0.5 * f * u);
    (work, work - stored)
}

impl Crack {
    /// Nothing broken; strengths from the criterion ([`limits`]), or
    /// Weibull draws with those means (one per bond in bond order, so the
    /// same on any number of ranks).
    pub fn new(
        lattice: &Lattice,
        spec: &FractureSpec,
        model: Model,
        springs: &[Springs],
        thickness: f64,
    ) -> Crack {
        let nb = lattice.bonds.len();
        let base = limits(lattice, spec.criterion, springs, thickness);
        let strength = match spec.weibull {
            None => base,
            Some(w) => {
                let mut r = Rng::new(w.seed ^ 0xB0_4D5);
                base.iter()
                    .map(|&g| weibull_strength(g, w.modulus, r.uniform()))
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

    /// Draws Weibull strengths as [`Crack::new`] does, for the bonds of a
    /// rank's part whose id in the whole lattice `ids` gives ([`NONE`]:
    /// not this rank's, left as they are): one draw per bond of the whole
    /// lattice in id order, so the same as on the whole lattice.
    pub fn weibull_by_id(&mut self, ids: &[u32], w: crate::fracture::spec::Weibull) {
        let mut own: Vec<(u32, usize)> = ids
            .iter()
            .enumerate()
            .filter(|&(_, &id)| id != NONE)
            .map(|(b, &id)| (id, b))
            .collect();
        own.sort_unstable();
        let mut r = Rng::new(w.seed ^ 0xB0_4D5);
        let mut at = 0u32;
        for (id, b) in own {
            while at < id {
                r.uniform();
                at += 1;
            }
            self.strength[b] = weibull_strength(self.strength[b], w.modulus, r.uniform());
            at += 1;
        }
    }

    /// Bytes of the crack's state on the heap (capacities times element
    /// sizes; the held dofs at 40 bytes each, a B-tree's entry and share
    /// of its nodes).
    pub fn heap_bytes(&self) -> u64 {
        (self.broken.capacity()
            + 8 * self.strength.capacity()
            + self.triangle_intact.capacity()
            + 12 * self.tri_bonds.capacity()
            + 16 * (self.order.capacity() + self.detached.capacity())
            + 40 * self.held.len()) as u64
    }

    /// Number of broken bonds.
    pub fn n_broken(&self) -> usize {
        self.order.len()
    }

    /// Normal deformation u_n of every intact bond (NaN for broken ones).
    pub fn normal_deformations(&self, lattice: &Lattice, u: &[[f64; 2]]) -> Vec<f64> {
        (0..lattice.bonds.len())
            .map(|b| {
                if self.broken[b] {
                    return f64::NAN;
                }
                bond_kernel(lattice, b, self.model).deformation(u)[0]
            })
            .collect()
    }

    /// The bonds to break now under `policy`: those with u_n above their
    /// strength; the most overloaded one only (ties: lowest bond id) or all.
    pub fn select(&self, u_n: &[f64], policy: BreakPolicy) -> Vec<usize> {
        self.select_among(u_n, policy, &|_| true)
    }

    /// [`Crack::select`] among the bonds `keep` accepts (a rank's own).
    pub fn select_among(&self, u_n: &[f64], policy: BreakPolicy, keep: &dyn Fn(usize) -> bool) -> Vec<usize> {
        let over = (0..u_n.len()).filter(|&b| keep(b) && !self.broken[b] && breaks(u_n[b], self.strength[b]));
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

    /// The most critical intact bond under normal deformations `u_n` and
    /// the factor on them at which it reaches its limit: the smallest
    /// strength / u_n over the bonds in tension (ties: the lowest bond id).
    /// Bonds with both ends held (inside a fragment taken out of the solve)
    /// carry no load and are left out: their deformation is frozen, not
    /// proportional to the load. None if no other intact bond is stretched.
    pub fn critical(&self, lattice: &Lattice, u_n: &[f64]) -> Option<(usize, f64)> {
        self.critical_among(lattice, u_n, &|_| true)
    }

    /// [`Crack::critical`] among the bonds `keep` accepts (a rank's own).
    pub fn critical_among(
        &self,
        lattice: &Lattice,
        u_n: &[f64],
        keep: &dyn Fn(usize) -> bool,
    ) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (b, &d) in u_n.iter().enumerate() {
            if !keep(b) || self.broken[b] || !(d > 0.0) {
                continue;
            }
            let bond = &lattice.bonds[b];
            if !self.held.is_empty() && self.is_held(bond.i) && self.is_held(bond.j) {
                continue;
            }
            let f = self.strength[b] / d;
            if best.is_none_or(|(_, bf)| f < bf) {
                best = Some((b, f));
            }
        }
        best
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
        let tris = lattice.bonds[b].triangles;
        self.remove_at(lattice, Some(b), tris, step)
    }

    /// Removes the edge on triangles `tris` ([`NONE`] where there is none),
    /// which is bond `b` where this lattice holds it: what [`Crack::remove`]
    /// does, also for a rank's part of the lattice, which may hold the
    /// triangles of an edge (and bonds on them) but not the edge's bond.
    pub(crate) fn remove_at(
        &mut self,
        lattice: &mut Lattice,
        b: Option<usize>,
        tris: [u32; 2],
        step: usize,
    ) -> Vec<Change> {
        let mut changes = Vec::new();
        if let Some(b) = b {
            assert!(!self.broken[b], "bond {b} broken twice");
            changes.push(Change {
                bond: b,
                old: bond_kernel(lattice, b, self.model),
                new: None,
            });
            self.broken[b] = true;
        }
        for t in tris {
            if t == NONE || !self.triangle_intact[t as usize] {
                continue;
            }
            self.triangle_intact[t as usize] = false;
            if self.mode == StencilUpdate::Delete || self.model == Model::Clsm {
                continue;
            }
            for &e in &self.tri_bonds[t as usize] {
                // A part's triangle may lack some of its edges' bonds.
                if e == NONE {
                    continue;
                }
                let e = e as usize;
                if Some(e) == b || self.broken[e] {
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

    /// What [`Crack::remove`] does to the broken flags and the intact
    /// triangles, on copies and without touching stencils or kernels: for
    /// checking a checkpoint before it is replayed. A bond left with no
    /// intact triangle is detached exactly when `stencil_with_intact` (the
    /// rule `remove` applies) gives it no stencil.
    fn remove_on_triangles(&self, lattice: &Lattice, broken: &mut [bool], intact: &mut [bool], b: usize) {
        broken[b] = true;
        for &t in &lattice.bonds[b].triangles {
            if t == NONE || !intact[t as usize] {
                continue;
            }
            intact[t as usize] = false;
            if self.mode == StencilUpdate::Delete || self.model == Model::Clsm {
                continue;
            }
            for &e in &self.tri_bonds[t as usize] {
                let e = e as usize;
                if e == b || broken[e] {
                    continue;
                }
                let bond = lattice.bonds[e];
                let keep = bond.triangles.map(|tt| tt != NONE && intact[tt as usize]);
                if stencil_with_intact(&lattice.points, &bond, keep).is_none() {
                    broken[e] = true;
                }
            }
        }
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
                            count: parts.len(),
                            first: parts[0],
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
                            count: rest.len(),
                            first: rest[0],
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
                            count: pinned.len(),
                            first: pinned[0],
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
                count: found.len(),
                first: found[0],
            });
        }
    }

    pub(crate) fn is_held(&self, p: u32) -> bool {
        self.held.contains_key(&(p, 0)) && self.held.contains_key(&(p, 1))
    }

    pub(crate) fn hold_particle(&mut self, p: u32, u: &[[f64; 2]]) {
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

pub(crate) fn find(p: &mut [u32], mut x: u32) -> u32 {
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
    /// How many particles.
    pub count: usize,
    /// The first of them (the whole lattice's id): the smallest, or for
    /// a pinned body the first pinned.
    pub first: u32,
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
    /// Bonds in the order they broke, with their step (the whole lattice's
    /// bond ids). The strengths are not kept: a restart draws them again
    /// from the same inputs (the fingerprint), as the run did.
    pub order: Vec<(usize, u32)>,
    /// Held dofs `(particle, component, value)`.
    pub held: Vec<(u32, usize, f64)>,
    /// Bonds detached (no material left, or cut at a hinge), with their step.
    pub detached: Vec<(usize, u32)>,
    /// load.csv rows so far: step, top displacement, reaction, broken bonds.
    pub load: Vec<(usize, f64, f64, usize)>,
    /// Broken-bond sets at the recorded stages: (stage percent, bonds).
    pub stages: Vec<(u32, Vec<u32>)>,
}

impl Checkpoint {
    /// Whether this checkpoint can be replayed onto `whole`'s crack (as
    /// [`Crack::new`] made it for this run: nothing broken) over its
    /// lattice of `n_particles` and `n_bonds` (where a rank holds only its
    /// part of the lattice, `whole` is `None`: the ranges are checked here,
    /// and the replay itself checks that no bond breaks twice)
    /// in a run of `steps` load steps (or events) whose stages are recorded
    /// at `stage_steps` (percent, step), with at most `rows_per_step` load
    /// rows per step (1; 2 for events: before and after the break). Checks every index against the
    /// lattice, every step against the run, every value for finiteness, and
    /// replays the breaks and detachments on the triangles alone (no
    /// stencil or matrix work), so that the replay cannot meet a bond
    /// broken twice. The message names the field and entry, e.g. "field
    /// `order` entry 3: bond 999999 is out of range (the lattice has 5432
    /// bonds)".
    #[allow(clippy::too_many_arguments)]
    pub fn validate(
        &self,
        whole: Option<(&Crack, &Lattice)>,
        n_particles: usize,
        n_bonds: usize,
        steps: usize,
        stage_steps: &[(u32, usize)],
        rows_per_step: usize,
    ) -> Result<(), String> {
        let (np, nb) = (n_particles, n_bonds);
        let field = |f: &str, k: usize, m: String| format!("checkpoint field `{f}` entry {k}: {m}");
        if self.step == 0 || self.step > steps {
            return Err(format!(
                "checkpoint field `step`: {} is not a load step of this run (1 to {steps})",
                self.step
            ));
        }
        let bond = |f: &str, k: usize, b: u32| {
            if b as usize >= nb {
                Err(field(
                    f,
                    k,
                    format!("bond {b} is out of range (the lattice has {nb} bonds)"),
                ))
            } else {
                Ok(b as usize)
            }
        };
        let step_in = |f: &str, k: usize, s: usize| {
            if s == 0 || s > self.step {
                Err(field(
                    f,
                    k,
                    format!("step {s} is not a completed load step (1 to {})", self.step),
                ))
            } else {
                Ok(())
            }
        };
        // Replay on the triangles: which bonds each break takes with it.
        let mut dry = match whole {
            Some((crack, lattice)) => {
                let (broken, intact) = (crack.broken.clone(), crack.triangle_intact.clone());
                if broken.len() != nb || intact.len() != lattice.triangles.len() || broken.iter().any(|&b| b)
                {
                    return Err("checkpoint: the fracture state to replay onto is not a fresh one".into());
                }
                Some((crack, lattice, broken, intact))
            }
            None => None,
        };
        // The first entry of each bond (as many as the entries, not a slot
        // per bond of the whole lattice).
        let mut first: std::collections::HashMap<usize, (&str, usize)> = std::collections::HashMap::new();
        for (k, &(s, b)) in self.order.iter().enumerate() {
            let b = bond("order", k, b)?;
            step_in("order", k, s)?;
            if let Some(&(f, j)) = first.get(&b) {
                return Err(field(
                    "order",
                    k,
                    format!("bond {b} breaks again (already in `{f}` entry {j})"),
                ));
            }
            first.insert(b, ("order", k));
            if let Some((crack, lattice, broken, intact)) = dry.as_mut() {
                if broken[b] {
                    return Err(field(
                        "order",
                        k,
                        format!("bond {b} cannot break: an earlier break already detached it"),
                    ));
                }
                crack.remove_on_triangles(lattice, broken, intact, b);
            }
        }
        for (k, &(s, b)) in self.detached.iter().enumerate() {
            let b = bond("detached", k, b)?;
            step_in("detached", k, s)?;
            if let Some(&(f, j)) = first.get(&b) {
                return Err(field(
                    "detached",
                    k,
                    format!("bond {b} is detached again (already in `{f}` entry {j})"),
                ));
            }
            first.insert(b, ("detached", k));
            if let Some((crack, lattice, broken, intact)) = dry.as_mut() {
                if !broken[b] {
                    crack.remove_on_triangles(lattice, broken, intact, b);
                }
            }
        }
        let mut seen = BTreeMap::new();
        for (k, &(p, c, v)) in self.held.iter().enumerate() {
            if p as usize >= np {
                return Err(field(
                    "held",
                    k,
                    format!("particle {p} is out of range (the lattice has {np} particles)"),
                ));
            }
            if c > 1 {
                return Err(field(
                    "held",
                    k,
                    format!("component {c} is neither 0 (x) nor 1 (y)"),
                ));
            }
            if !v.is_finite() {
                return Err(field("held", k, format!("value {v} is not finite")));
            }
            if let Some(j) = seen.insert((p, c), k) {
                return Err(field(
                    "held",
                    k,
                    format!("particle {p} component {c} is held twice (also entry {j})"),
                ));
            }
        }
        let (mut last, mut repeats) = (0, 0);
        for (k, &(s, top, react, n)) in self.load.iter().enumerate() {
            step_in("load", k, s)?;
            if s != last {
                // Events: every event but the last has its two rows (before
                // and after its break); the checkpoint is written after the
                // last event's break, before its second row.
                if rows_per_step == 2 && last != 0 && repeats != 2 {
                    return Err(field(
                        "load",
                        k,
                        format!("event {last} has {repeats} rows (each event before the last has two)"),
                    ));
                }
                repeats = 0;
            }
            repeats += 1;
            if s < last || repeats > rows_per_step {
                return Err(field("load", k, format!("step {s} does not follow step {last}")));
            }
            last = s;
            if !(top.is_finite() && react.is_finite()) {
                return Err(field(
                    "load",
                    k,
                    format!("displacement {top} or reaction {react} is not finite"),
                ));
            }
            if n > nb {
                return Err(field(
                    "load",
                    k,
                    format!("{n} broken bonds is more than the lattice has ({nb})"),
                ));
            }
        }
        if rows_per_step == 2 {
            // One break per event, numbered 1, 2, ..., the last the
            // checkpoint's, whose one row (before its break) is the last.
            if let Some(k) = self.order.iter().enumerate().position(|(k, o)| o.0 != k + 1) {
                return Err(field(
                    "order",
                    k,
                    format!(
                        "event {} where event {} breaks (one bond per event)",
                        self.order[k].0,
                        k + 1
                    ),
                ));
            }
            if self.order.len() != self.step {
                return Err(format!(
                    "checkpoint field `order`: {} breaks for {} events",
                    self.order.len(),
                    self.step
                ));
            }
            let last_rows = self.load.iter().filter(|r| r.0 == self.step).count();
            if self.load.last().map(|r| r.0) != Some(self.step) || last_rows != 1 {
                return Err(format!(
                    "checkpoint field `load`: the last event ({}) must end it with one row (before its break), found {last_rows}",
                    self.step
                ));
            }
        }
        // The stages recorded so far: exactly those due by `step`, in order.
        let due: Vec<u32> = stage_steps
            .iter()
            .filter(|&&(_, at)| at <= self.step)
            .map(|&(p, _)| p)
            .collect();
        for (k, (pct, bonds)) in self.stages.iter().enumerate() {
            if due.get(k) != Some(pct) {
                return Err(field(
                    "stages",
                    k,
                    format!(
                        "stage {pct} % is not the stage due there (this run records {due:?} % by step {})",
                        self.step
                    ),
                ));
            }
            if let Some(&b) = bonds.iter().find(|&&b| b as usize >= nb) {
                return Err(field(
                    "stages",
                    k,
                    format!("bond {b} is out of range (the lattice has {nb} bonds)"),
                ));
            }
        }
        if self.stages.len() != due.len() {
            return Err(format!(
                "checkpoint field `stages`: {} stages recorded, but {} are due by step {} ({due:?} %)",
                self.stages.len(),
                due.len(),
                self.step
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::lattice::geometry::{Domain, Rect};
    use crate::lattice::{StencilKind, Structure};

    /// Loaded in proportion without damage nothing is dissipated; a break
    /// at fixed displacement dissipates the drop of stored energy (by hand:
    /// K = 2 to u = 2, then K = 1: 1/2 (2 - 1) 2^2 = 2).
    #[test]
    fn energy_balance_of_a_saw_tooth() {
        let rows: Vec<(usize, f64, f64, usize)> =
            (1..=10).map(|k| (k, 0.1 * k as f64, 0.2 * k as f64, 0)).collect();
        let (w, d) = energy_balance(&rows);
        assert!((w - 1.0).abs() < 1e-12 && d.abs() < 1e-12, "{w} {d}");
        let rows = [(1, 1.0, 2.0, 0), (2, 2.0, 2.0, 1), (3, 3.0, 3.0, 1)];
        let (w, d) = energy_balance(&rows);
        assert!((w - 6.5).abs() < 1e-12 && (d - 2.0).abs() < 1e-12, "{w} {d}");
    }

    fn unit_springs(l: &Lattice) -> Vec<Springs> {
        vec![Springs { k_n: 1.0, k_s: 0.5 }; l.bonds.len()]
    }

    /// The fracture settings of the unit tests (gamma_t 1e-3, steps, all
    /// overloaded bonds, crack stencils).
    pub(crate) fn spec() -> FractureSpec {
        FractureSpec {
            criterion: Criterion::Stretch(1e-3),
            calibrate: false,
            control: crate::scene::Control::Steps,
            steps: 10,
            policy: BreakPolicy::All,
            stencils: StencilUpdate::Crack,
            weibull: None,
            checkpoint_every: 0,
            frames: 50,
            load_part: "top".into(),
            pc_reuse: 5,
            solver: crate::fracture::spec::FractureSolver::Iterative,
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
        let mut c = Crack::new(&l, &spec(), Model::Dlsm, &unit_springs(&l), 1.0);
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
        let mut c = Crack::new(&l, &sp, Model::Dlsm, &unit_springs(&l), 1.0);
        let b = (0..l.bonds.len()).find(|&b| l.bonds[b].is_type2()).unwrap();
        assert_eq!(c.break_bond(&mut l, b, 1).len(), 1);
    }

    #[test]
    fn most_overloaded_first_ties_by_id() {
        let l = lattice();
        let c = Crack::new(&l, &spec(), Model::Dlsm, &unit_springs(&l), 1.0);
        let mut un = vec![0.0; l.bonds.len()];
        un[7] = 2e-3;
        un[3] = 2e-3;
        un[5] = 1.5e-3;
        un[9] = 1e-3; // at the threshold: holds
        assert_eq!(c.select(&un, BreakPolicy::MostOverloaded), vec![3]);
        assert_eq!(c.select(&un, BreakPolicy::All), vec![3, 5, 7]);
    }

    /// A checkpoint of a real state after some breaks (with detachments),
    /// in a run of 10 steps at step 4, stages due by then: 25 % (step 3).
    fn checkpoint() -> (Lattice, Crack, Checkpoint) {
        let mut l = lattice();
        let fresh = Crack::new(&l, &spec(), Model::Dlsm, &unit_springs(&l), 1.0);
        let mut c = fresh.clone();
        // Break every bond of one particle's star, in two steps.
        let p = (0..l.points.len() as u32)
            .find(|&p| l.points[p as usize][0] > 4.0 && l.points[p as usize][1] > 2.0)
            .unwrap();
        let around: Vec<usize> = (0..l.bonds.len())
            .filter(|&b| l.bonds[b].i == p || l.bonds[b].j == p)
            .collect();
        for (k, &b) in around.iter().enumerate() {
            if !c.broken[b] {
                c.break_bond(&mut l, b, 1 + k % 2 * 2);
            }
        }
        assert!(!c.detached.is_empty(), "the test wants detachments");
        c.held.insert((p, 0), 0.5);
        c.held.insert((p, 1), -0.5);
        let cp = Checkpoint {
            version: 1,
            case: "t".into(),
            fingerprint: "f".into(),
            step: 4,
            order: c.order.clone(),
            held: c.held_dofs(),
            detached: c.detached.clone(),
            load: (1..=4).map(|s| (s, 0.1 * s as f64, 1.0, 0)).collect(),
            stages: vec![(25, c.order.iter().map(|&(_, b)| b).collect())],
        };
        (lattice(), fresh, cp)
    }

    const STAGE_STEPS: [(u32, usize); 4] = [(25, 3), (50, 5), (75, 8), (100, 10)];

    #[test]
    fn a_real_checkpoint_validates_and_replays_like_the_run() {
        let (l, fresh, cp) = checkpoint();
        assert_eq!(
            cp.validate(
                Some((&fresh, &l)),
                l.points.len(),
                l.bonds.len(),
                10,
                &STAGE_STEPS,
                1
            ),
            Ok(())
        );
        // The dry replay on the triangles detaches what the real one does.
        let (mut broken, mut intact) = (fresh.broken.clone(), fresh.triangle_intact.clone());
        for &(_, b) in &cp.order {
            fresh.remove_on_triangles(&l, &mut broken, &mut intact, b as usize);
        }
        let mut real = fresh.clone();
        let mut l2 = l.clone();
        for &(s, b) in &cp.order {
            real.break_bond(&mut l2, b as usize, s);
        }
        assert_eq!(broken, real.broken);
        assert_eq!(intact, real.triangle_intact);
    }

    #[test]
    fn bad_checkpoint_fields_are_named() {
        let (l, fresh, good) = checkpoint();
        let nb = l.bonds.len();
        let np = l.points.len() as u32;
        let check = |f: &dyn Fn(&mut Checkpoint), words: &[&str]| {
            let mut cp = good.clone();
            f(&mut cp);
            let e = cp
                .validate(
                    Some((&fresh, &l)),
                    l.points.len(),
                    l.bonds.len(),
                    10,
                    &STAGE_STEPS,
                    1,
                )
                .unwrap_err();
            for w in words {
                assert!(e.contains(w), "'{w}' not in: {e}");
            }
        };
        let far = format!("bond 999999 is out of range (the lattice has {nb} bonds)");
        check(&|c| c.order[1].1 = 999999, &["field `order` entry 1", &far]);
        check(&|c| c.detached[0].1 = 999999, &["field `detached` entry 0", &far]);
        check(&|c| c.stages[0].1.push(999999), &["field `stages` entry 0", &far]);
        check(
            &|c| c.order[0].0 = 0,
            &["`order` entry 0", "step 0 is not a completed load step"],
        );
        check(&|c| c.detached[0].0 = 5, &["`detached` entry 0", "step 5"]);
        check(
            &|c| c.step = 0,
            &["field `step`: 0 is not a load step of this run (1 to 10)"],
        );
        check(&|c| c.step = 11, &["field `step`: 11"]);
        check(
            &|c| c.order.push(c.order[0]),
            &["breaks again (already in `order` entry 0)"],
        );
        check(
            &|c| c.detached.push(c.order[0]),
            &["`detached`", "detached again (already in `order` entry 0)"],
        );
        check(
            &|c| c.held[0].0 = np,
            &["field `held` entry 0", &format!("particle {np} is out of range")],
        );
        check(
            &|c| c.held[1].1 = 2,
            &["field `held` entry 1", "component 2 is neither 0 (x) nor 1 (y)"],
        );
        check(
            &|c| c.held[0].2 = f64::INFINITY,
            &["`held` entry 0", "inf is not finite"],
        );
        check(&|c| c.held.push(c.held[0]), &["held twice"]);
        check(&|c| c.load[2].2 = f64::NAN, &["`load` entry 2", "not finite"]);
        check(
            &|c| c.load[3].0 = 2,
            &["`load` entry 3", "step 2 does not follow step 3"],
        );
        check(&|c| c.stages[0].0 = 30, &["`stages` entry 0", "stage 30 %"]);
        check(
            &|c| c.stages.push((50, vec![])),
            &["`stages` entry 1", "stage 50 %"],
        );
        check(
            &|c| c.stages.clear(),
            &["0 stages recorded, but 1 are due by step 4"],
        );
        // A break that an earlier one already detached (the replay would
        // panic with "broken twice"): a detached bond moved into `order`.
        check(
            &|c| {
                let d = c.detached.remove(0);
                c.order.push(d);
            },
            &["`order` entry", "an earlier break already detached it"],
        );
    }

    /// Cutting every bond around one particle isolates it: it is frozen;
    /// the rest, supported, is not.
    #[test]
    fn isolated_particle_is_frozen() {
        let mut l = lattice();
        let mut c = Crack::new(&l, &spec(), Model::Dlsm, &unit_springs(&l), 1.0);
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
                .any(|e| e.what == EventKind::Floating && e.first <= p),
            "{found:?}"
        );
        assert!(c.held.contains_key(&(p, 0)) && c.held.contains_key(&(p, 1)));
        // Every frozen particle is in a floating event's count.
        let floating: usize = found
            .iter()
            .filter(|e| e.what == EventKind::Floating)
            .map(|e| e.count)
            .sum();
        assert_eq!(floating, c.frozen_particles(), "{found:?}");
        assert!(
            c.frozen_particles() < 5,
            "only the isolated particle and its debris: {}",
            c.frozen_particles()
        );
    }
}
