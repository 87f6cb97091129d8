//! The crack on a rank's part of the lattice (`-lattice_layout
//! distributed`), free of PETSc and MPI: the ranks talk through a
//! [`Team`]. What it adds to [`Crack`]:
//! - the whole lattice's id of each own bond (the one the replicated layout
//!   numbers it with), so that breaks, ties and records match;
//! - a break replayed on every part that holds the broken edge's
//!   triangles, whether or not it holds the edge's bond;
//! - the bodies of [`Crack::stabilise`] found over the parts: each part's
//!   triangles joined through its intact bonds, labelled with the smallest
//!   triangle (its three ids) of the body over all parts, and decided from
//!   what each owner knows of its own particles.
//!
//! A particle's owner holds every triangle and bond around it, and a
//! triangle's owner (that of its smallest id) every triangle sharing an
//! edge with it, so what an owner finds about its own items is what the
//! whole lattice says.

use super::crack::{find, Change, Crack, Event, EventKind};
use crate::bc::{free_rigid_mode, Constraint};
use crate::fracture::spec::StencilUpdate;
use crate::lattice::generate::Team;
use crate::lattice::{Lattice, NONE};
use crate::physics::Model;
use std::collections::BTreeMap;

/// A body's label: the ids of its smallest triangle.
type Label = [u32; 3];
const NO_LABEL: Label = [NONE; 3];

/// A rank's part among the others'.
pub struct Part<'a> {
    team: &'a dyn Team,
    /// The rank owning each of the part's particles.
    owner: Vec<u32>,
    /// Triangles around each particle, in triangle order (CSR).
    vt_start: Vec<u32>,
    vt: Vec<u32>,
    /// The part's triangles owned elsewhere, by owner; and, by asking
    /// rank, the owned triangles it holds too.
    tri_out: Vec<Vec<u32>>,
    tri_in: Vec<Vec<u32>>,
    /// The part's particles owned elsewhere, by owner; and, by asking
    /// rank, the own particles it holds too.
    ghost_out: Vec<Vec<u32>>,
    ghost_in: Vec<Vec<u32>>,
}

fn to_f64(v: impl IntoIterator<Item = u32>) -> impl Iterator<Item = f64> {
    v.into_iter().map(f64::from)
}

impl<'a> Part<'a> {
    /// The part of `lattice` (its own numbering, `gid` the whole
    /// lattice's ids) with the owner of each of its particles. Collective.
    pub fn new(team: &'a dyn Team, lattice: &Lattice, owner: Vec<u32>) -> Part<'a> {
        let n = lattice.points.len();
        let size = team.size();
        let me = team.rank() as u32;
        let mut vt_start = vec![0u32; n + 1];
        for t in &lattice.triangles {
            for &v in t {
                vt_start[v as usize + 1] += 1;
            }
        }
        for k in 0..n {
            vt_start[k + 1] += vt_start[k];
        }
        let mut fill = vt_start.clone();
        let mut vt = vec![0u32; vt_start[n] as usize];
        for (t, tri) in lattice.triangles.iter().enumerate() {
            for &v in tri {
                vt[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        let mut part = Part {
            team,
            owner,
            vt_start,
            vt,
            tri_out: vec![Vec::new(); size],
            tri_in: Vec::new(),
            ghost_out: vec![Vec::new(); size],
            ghost_in: Vec::new(),
        };
        for (t, tri) in lattice.triangles.iter().enumerate() {
            let o = part.owner[tri[0] as usize];
            if o != me {
                part.tri_out[o as usize].push(t as u32);
            }
        }
        for p in 0..n as u32 {
            let o = part.owner[p as usize];
            if o != me {
                part.ghost_out[o as usize].push(p);
            }
        }
        let keys: Vec<Vec<f64>> = part
            .tri_out
            .iter()
            .map(|ts| {
                ts.iter()
                    .flat_map(|&t| to_f64(lattice.triangles[t as usize].map(|p| lattice.global_id(p))))
                    .collect()
            })
            .collect();
        let asked = team.exchange(&keys);
        let local = |g: f64| {
            lattice
                .gid
                .binary_search(&(g as u32))
                .expect("a triangle's owner holds its particles") as u32
        };
        part.tri_in = asked
            .iter()
            .map(|v| {
                v.chunks_exact(3)
                    .map(|c| {
                        let tri = [local(c[0]), local(c[1]), local(c[2])];
                        part.triangles_of(tri[0])
                            .iter()
                            .copied()
                            .find(|&t| lattice.triangles[t as usize] == tri)
                            .expect("a triangle's owner holds it")
                    })
                    .collect()
            })
            .collect();
        let ghosts: Vec<Vec<f64>> = part
            .ghost_out
            .iter()
            .map(|ps| to_f64(ps.iter().map(|&p| lattice.global_id(p))).collect())
            .collect();
        part.ghost_in = team
            .exchange(&ghosts)
            .iter()
            .map(|v| v.iter().map(|&g| local(g)).collect())
            .collect();
        part
    }

    /// Bytes of the part's tables on the heap.
    pub fn heap_bytes(&self) -> u64 {
        let lists = |v: &[Vec<u32>]| v.iter().map(|l| 4 * l.capacity()).sum::<usize>();
        (4 * (self.owner.capacity() + self.vt_start.capacity() + self.vt.capacity())
            + lists(&self.tri_out)
            + lists(&self.tri_in)
            + lists(&self.ghost_out)
            + lists(&self.ghost_in)) as u64
    }

    /// Whether `ok` holds on every rank. Collective.
    pub fn all(&self, ok: bool) -> bool {
        self.team.all(ok)
    }

    fn me(&self) -> u32 {
        self.team.rank() as u32
    }

    /// Whether this rank owns particle `p` of its part.
    pub fn owns(&self, p: u32) -> bool {
        self.owner[p as usize] == self.me()
    }

    fn triangles_of(&self, p: u32) -> &[u32] {
        &self.vt[self.vt_start[p as usize] as usize..self.vt_start[p as usize + 1] as usize]
    }

    /// The triangles (up to two, [`NONE`] for none) with edge `(a, b)`.
    fn edge_triangles(&self, lattice: &Lattice, a: u32, b: u32) -> [u32; 2] {
        let mut out = [NONE; 2];
        let mut k = 0;
        for &t in self.triangles_of(a) {
            if lattice.triangles[t as usize].contains(&b) && k < 2 {
                out[k] = t;
                k += 1;
            }
        }
        out
    }

    /// The part's bond `(a, b)` (its own numbering, either order).
    pub fn bond(lattice: &Lattice, a: u32, b: u32) -> Option<usize> {
        let key = (a.min(b), a.max(b));
        lattice.bonds.binary_search_by(|x| (x.i, x.j).cmp(&key)).ok()
    }

    /// The part's particle with the whole lattice's id `g`.
    pub fn local(lattice: &Lattice, g: u32) -> Option<u32> {
        lattice.gid.binary_search(&g).ok().map(|k| k as u32)
    }

    /// The whole lattice's id of each of the part's bonds whose first end
    /// it owns ([`NONE`] for the others). The whole lattice's bonds are
    /// sorted by `(i, j)`, so a bond's id is the number of bonds whose first
    /// end has a smaller id plus its place among its first end's bonds:
    /// each rank counts its own particles' bonds in runs of consecutive
    /// ids, and the runs' totals, gathered, give each run's first id.
    /// Collective.
    pub fn bond_ids(&self, lattice: &Lattice) -> Vec<u32> {
        let nb = lattice.bonds.len();
        let mut first = vec![NONE; lattice.points.len() + 1];
        let mut count = vec![0u32; lattice.points.len()];
        for (b, bond) in lattice.bonds.iter().enumerate().rev() {
            first[bond.i as usize] = b as u32;
            count[bond.i as usize] += 1;
        }
        // Own particles' runs of consecutive ids: (first id, length, bonds).
        let mut runs: Vec<[u32; 3]> = Vec::new();
        for p in (0..lattice.points.len() as u32).filter(|&p| self.owns(p)) {
            let g = lattice.global_id(p);
            match runs.last_mut() {
                Some(r) if r[0] + r[1] == g => {
                    r[1] += 1;
                    r[2] += count[p as usize];
                }
                _ => runs.push([g, 1, count[p as usize]]),
            }
        }
        let mut all: Vec<[f64; 3]> = self
            .team
            .gather(&runs.iter().flat_map(|r| to_f64(*r)).collect::<Vec<_>>())
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        all.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let mut base = BTreeMap::new();
        let mut sum = 0u64;
        for r in &all {
            base.insert(r[0] as u32, sum);
            sum += r[2] as u64;
        }
        let mut ids = vec![NONE; nb];
        let mut next = 0u64;
        let mut prev: Option<u32> = None;
        for p in (0..lattice.points.len() as u32).filter(|&p| self.owns(p)) {
            let g = lattice.global_id(p);
            if prev.is_none_or(|q| q + 1 != g) {
                next = base[&g];
            }
            prev = Some(g);
            let f = first[p as usize];
            if f == NONE {
                continue;
            }
            for id in &mut ids[f as usize..f as usize + count[p as usize] as usize] {
                *id = next as u32;
                next += 1;
            }
        }
        ids
    }

    /// Breaks the edge `(gi, gj)` (the whole lattice's ids; bond `id` of
    /// the whole lattice) at `step` on this part: the bond if the part
    /// holds it, and the triangles on the edge that it holds, with what
    /// that does to the bonds on them ([`Crack::remove_at`]). Every rank
    /// records the break. Returns the matrix changes.
    pub fn replay(
        &self,
        crack: &mut Crack,
        lattice: &mut Lattice,
        gi: u32,
        gj: u32,
        id: u32,
        step: usize,
    ) -> Vec<Change> {
        crack.order.push((step, id));
        let (Some(a), Some(b)) = (Part::local(lattice, gi), Part::local(lattice, gj)) else {
            return Vec::new();
        };
        let bond = Part::bond(lattice, a, b);
        let tris = match bond {
            Some(k) => lattice.bonds[k].triangles,
            None => self.edge_triangles(lattice, a, b),
        };
        crack.remove_at(lattice, bond, tris, step)
    }

    /// Detaches the edge `(gi, gj)` at `step` (not a criterion break: a
    /// checkpoint's detached bond), as [`Part::replay`] removes it, without
    /// recording a break; the part's bond, if it holds it, is listed as
    /// detached.
    pub fn detach(
        &self,
        crack: &mut Crack,
        lattice: &mut Lattice,
        gi: u32,
        gj: u32,
        step: usize,
    ) -> Vec<Change> {
        let (Some(a), Some(b)) = (Part::local(lattice, gi), Part::local(lattice, gj)) else {
            return Vec::new();
        };
        let bond = Part::bond(lattice, a, b);
        let tris = match bond {
            Some(k) => {
                crack.detached.push((step, k as u32));
                lattice.bonds[k].triangles
            }
            None => self.edge_triangles(lattice, a, b),
        };
        crack.remove_at(lattice, bond, tris, step)
    }

    /// Whether this part holds edge `(gi, gj)`'s bond, broken already (an
    /// earlier break of the round detached it).
    pub fn broken_here(crack: &Crack, lattice: &Lattice, gi: u32, gj: u32) -> bool {
        match (Part::local(lattice, gi), Part::local(lattice, gj)) {
            (Some(a), Some(b)) => Part::bond(lattice, a, b).is_some_and(|k| crack.broken[k]),
            _ => false,
        }
    }

    /// Each intact triangle's body label over all parts ([`NO_LABEL`] for
    /// the others): the part's triangles joined through its intact bonds,
    /// each component labelled with its smallest label; every rank sends
    /// the labels of the triangles it holds but does not own to their
    /// owners, which keep the smallest and answer it; until no label
    /// changes anywhere. Collective.
    fn labels(&self, crack: &Crack, lattice: &Lattice) -> Vec<Label> {
        let nt = lattice.triangles.len();
        let intact = &crack.triangle_intact;
        let mut parent: Vec<u32> = (0..nt as u32).collect();
        for (b, bond) in lattice.bonds.iter().enumerate() {
            let [t0, t1] = bond.triangles;
            if crack.broken[b] || t1 == NONE || !intact[t0 as usize] || !intact[t1 as usize] {
                continue;
            }
            let (r0, r1) = (find(&mut parent, t0), find(&mut parent, t1));
            if r0 != r1 {
                parent[r0.max(r1) as usize] = r0.min(r1);
            }
        }
        let root: Vec<u32> = (0..nt as u32).map(|t| find(&mut parent, t)).collect();
        drop(parent);
        let mut label: Vec<Label> = (0..nt)
            .map(|t| {
                if intact[t] {
                    lattice.triangles[t].map(|p| lattice.global_id(p))
                } else {
                    NO_LABEL
                }
            })
            .collect();
        let pack = |ts: &[u32], l: &[Label]| -> Vec<f64> {
            ts.iter().flat_map(|&t| to_f64(l[t as usize])).collect()
        };
        let unpack = |c: &[f64]| -> Label { [c[0] as u32, c[1] as u32, c[2] as u32] };
        loop {
            let mut least = vec![NO_LABEL; nt];
            for t in 0..nt {
                let r = root[t] as usize;
                least[r] = least[r].min(label[t]);
            }
            let mut next: Vec<Label> = (0..nt)
                .map(|t| {
                    if intact[t] {
                        least[root[t] as usize]
                    } else {
                        NO_LABEL
                    }
                })
                .collect();
            drop(least);
            let out: Vec<Vec<f64>> = self.tri_out.iter().map(|ts| pack(ts, &next)).collect();
            for (r, v) in self.team.exchange(&out).iter().enumerate() {
                for (k, c) in v.chunks_exact(3).enumerate() {
                    let t = self.tri_in[r][k] as usize;
                    next[t] = next[t].min(unpack(c));
                }
            }
            let answers: Vec<Vec<f64>> = self.tri_in.iter().map(|ts| pack(ts, &next)).collect();
            for (o, v) in self.team.exchange(&answers).iter().enumerate() {
                for (k, c) in v.chunks_exact(3).enumerate() {
                    next[self.tri_out[o][k] as usize] = unpack(c);
                }
            }
            let same = next == label;
            label = next;
            if self.team.all(same) {
                return label;
            }
        }
    }

    /// Sets the held dofs of the part's particles owned elsewhere to their
    /// owners' (held dofs are only ever added). Collective.
    pub fn sync_held(&self, crack: &mut Crack) {
        let held = &crack.held;
        let answers: Vec<Vec<f64>> = self
            .ghost_in
            .iter()
            .map(|ps| {
                ps.iter()
                    .flat_map(|&p| {
                        (0..2).flat_map(move |c| match held.get(&(p, c)) {
                            Some(&v) => [1.0, v],
                            None => [0.0, 0.0],
                        })
                    })
                    .collect()
            })
            .collect();
        for (o, v) in self.team.exchange(&answers).iter().enumerate() {
            for (k, q) in v.chunks_exact(4).enumerate() {
                let p = self.ghost_out[o][k];
                for c in 0..2 {
                    if q[2 * c] == 1.0 {
                        crack.held.insert((p, c), q[2 * c + 1]);
                    }
                }
            }
        }
    }

    /// How many particles every rank's `mine` (own particles of this
    /// part, in id order) holds, and the smallest's id ([`NONE`] for
    /// none): what an event reports, without gathering a fragment's
    /// particles anywhere. Collective.
    fn count_ids(&self, lattice: &Lattice, mine: &[u32]) -> (usize, u32) {
        let head = mine.first().map_or(NONE, |&p| lattice.global_id(p));
        let all = self.team.gather_u32(&[mine.len() as u32, head]);
        all.chunks_exact(2)
            .fold((0, NONE), |(n, f), c| (n + c[0] as usize, f.min(c[1])))
    }

    /// An event of `what` over every rank's `mine`. Collective.
    fn event(&self, lattice: &Lattice, what: EventKind, mine: &[u32]) -> Event {
        let (count, first) = self.count_ids(lattice, mine);
        Event { what, count, first }
    }

    /// [`Crack::stabilise`] over the parts, with the same events (particles
    /// by the whole lattice's ids) and the same held dofs on their owners
    /// (and on the parts that hold them too); `u` holds the part's
    /// displacements. Returns the events and the matrix changes of this
    /// part's detached bonds. Collective.
    pub fn stabilise(
        &self,
        crack: &mut Crack,
        lattice: &mut Lattice,
        constraints: &[Constraint],
        u: &[[f64; 2]],
        step: usize,
    ) -> (Vec<Event>, Vec<Change>) {
        let mut events = Vec::new();
        let mut changes = Vec::new();
        let n = lattice.points.len();
        if crack.mode == StencilUpdate::Delete || crack.model == Model::Clsm {
            let mut has_bond = vec![false; n];
            for (b, bond) in lattice.bonds.iter().enumerate() {
                if !crack.broken[b] {
                    has_bond[bond.i as usize] = true;
                    has_bond[bond.j as usize] = true;
                }
            }
            self.hold_lone(crack, lattice, |p| !has_bond[p as usize], u, &mut events);
            self.sync_held(crack);
            return (events, changes);
        }
        let mut fixed: Vec<Vec<usize>> = vec![Vec::new(); n];
        for c in constraints {
            fixed[c.particle as usize].push(c.component);
        }
        for _round in 0..8 {
            let label = self.labels(crack, lattice);
            // Own particles' bodies (an owner holds all its triangles).
            let mut bodies_of: Vec<Vec<Label>> = vec![Vec::new(); n];
            for (t, tri) in lattice.triangles.iter().enumerate() {
                if label[t] == NO_LABEL {
                    continue;
                }
                for &v in tri {
                    if self.owns(v) && !bodies_of[v as usize].contains(&label[t]) {
                        bodies_of[v as usize].push(label[t]);
                    }
                }
            }
            self.hold_lone(
                crack,
                lattice,
                |p| bodies_of[p as usize].is_empty(),
                u,
                &mut events,
            );
            let mut parts_of: BTreeMap<Label, Vec<u32>> = BTreeMap::new();
            for p in 0..n as u32 {
                for l in &bodies_of[p as usize] {
                    parts_of.entry(*l).or_default().push(p);
                }
            }
            let held_dofs =
                |crack: &Crack, p: u32| (0..2).filter(|&c| crack.held.contains_key(&(p, c))).count();
            // Per body: own particles, the smallest with its position and
            // held flags, dofs, own particles shared with other bodies.
            let mut mine: Vec<f64> = Vec::new();
            for (l, parts) in &parts_of {
                let p0 = parts[0];
                let q = lattice.points[p0 as usize];
                let dofs: usize = parts
                    .iter()
                    .map(|&p| fixed[p as usize].len() + held_dofs(crack, p))
                    .sum();
                let shared: Vec<u32> = parts
                    .iter()
                    .filter(|&&p| bodies_of[p as usize].len() > 1)
                    .map(|&p| lattice.global_id(p))
                    .collect();
                mine.extend(to_f64(*l));
                mine.extend([
                    parts.len() as f64,
                    f64::from(lattice.global_id(p0)),
                    q[0],
                    q[1],
                    f64::from(u8::from(crack.held.contains_key(&(p0, 0)))),
                    f64::from(u8::from(crack.held.contains_key(&(p0, 1)))),
                    dofs as f64,
                    shared.len() as f64,
                ]);
                mine.extend(to_f64(shared));
            }
            let mut bodies: BTreeMap<Label, Body> = BTreeMap::new();
            let all = self.team.gather(&mine);
            let mut k = 0;
            while k < all.len() {
                let c = &all[k..];
                let l: Label = [c[0] as u32, c[1] as u32, c[2] as u32];
                let ns = c[10] as usize;
                let b = bodies.entry(l).or_insert(Body {
                    first: u32::MAX,
                    at: [0.0; 2],
                    held: [false; 2],
                    dofs: 0,
                    shared: Vec::new(),
                });
                let g = c[4] as u32;
                if g < b.first {
                    b.first = g;
                    b.at = [c[5], c[6]];
                    b.held = [c[7] == 1.0, c[8] == 1.0];
                }
                b.dofs += c[9] as usize;
                b.shared.extend(c[11..11 + ns].iter().map(|&s| s as u32));
                k += 11 + ns;
            }
            let mut detached_here = false;
            for (l, body) in &mut bodies {
                body.shared.sort_unstable();
                let parts: &[u32] = parts_of.get(l).map_or(&[], |v| &v[..]);
                if body.dofs == 0 {
                    if body.shared.is_empty() {
                        for &p in parts {
                            crack.hold_particle(p, u);
                        }
                        events.push(self.event(lattice, EventKind::Floating, parts));
                    } else if body.shared.len() == 1 {
                        let h = body.shared[0];
                        let rest: Vec<u32> = parts
                            .iter()
                            .copied()
                            .filter(|&p| lattice.global_id(p) != h)
                            .collect();
                        for &p in &rest {
                            crack.hold_particle(p, u);
                        }
                        if let Some(hl) = Part::local(lattice, h) {
                            let around: Vec<u32> = self
                                .triangles_of(hl)
                                .iter()
                                .copied()
                                .filter(|&t| label[t as usize] == *l)
                                .collect();
                            for t in around {
                                for x in lattice.triangles[t as usize] {
                                    if x == hl {
                                        continue;
                                    }
                                    let bond = Part::bond(lattice, hl, x);
                                    let tris = match bond {
                                        Some(k) => lattice.bonds[k].triangles,
                                        None => self.edge_triangles(lattice, hl, x),
                                    };
                                    let gone = match bond {
                                        Some(k) => crack.broken[k],
                                        None => tris
                                            .iter()
                                            .all(|&t| t == NONE || !crack.triangle_intact[t as usize]),
                                    };
                                    if gone {
                                        continue;
                                    }
                                    if let Some(k) = bond {
                                        crack.detached.push((step, k as u32));
                                    }
                                    changes.extend(crack.remove_at(lattice, bond, tris, step));
                                    detached_here = true;
                                }
                            }
                        }
                        events.push(self.event(lattice, EventKind::Dangling, &rest));
                    }
                } else if body.shared.is_empty() {
                    let pinned = self.pin(crack, lattice, parts, body, &fixed, u);
                    if !pinned.is_empty() {
                        events.push(Event {
                            what: EventKind::Pinned,
                            count: pinned.len(),
                            first: pinned[0],
                        });
                    }
                }
            }
            if self.team.all(!detached_here) {
                break;
            }
        }
        self.sync_held(crack);
        (events, changes)
    }

    /// Pins the rigid modes the dofs of a lone body leave free, as
    /// [`Crack::stabilise`] does: its dofs gathered in particle order, the
    /// pinned particle chosen over the ranks. Returns the pinned
    /// particles (the whole lattice's ids). Collective.
    fn pin(
        &self,
        crack: &mut Crack,
        lattice: &Lattice,
        parts: &[u32],
        body: &Body,
        fixed: &[Vec<usize>],
        u: &[[f64; 2]],
    ) -> Vec<u32> {
        // (id, order within the particle, x, y, component)
        let mut mine: Vec<f64> = Vec::new();
        for &p in parts {
            let q = lattice.points[p as usize];
            let g = f64::from(lattice.global_id(p));
            let comps = fixed[p as usize]
                .iter()
                .copied()
                .chain((0..2).filter(|&c| crack.held.contains_key(&(p, c))));
            for (s, c) in comps.enumerate() {
                mine.extend([g, s as f64, q[0], q[1], c as f64]);
            }
        }
        let mut rows: Vec<[f64; 5]> = self
            .team
            .gather(&mine)
            .chunks_exact(5)
            .map(|c| [c[0], c[1], c[2], c[3], c[4]])
            .collect();
        rows.sort_by(|a, b| (a[0], a[1]).partial_cmp(&(b[0], b[1])).expect("finite ids"));
        let mut dofs: Vec<([f64; 2], usize)> = rows.iter().map(|r| ([r[2], r[3]], r[4] as usize)).collect();
        let mut pinned = Vec::new();
        let mut held_now: Vec<(u32, usize)> = Vec::new();
        while let Some(mode) = free_rigid_mode(&dofs) {
            let (g, at, was_held, c) = match mode {
                "translation in x" => (body.first, body.at, body.held[0], 0),
                "translation in y" => (body.first, body.at, body.held[1], 1),
                _ => {
                    let n = dofs.len() as f64;
                    let cen = dofs
                        .iter()
                        .fold([0.0; 2], |a, (q, _)| [a[0] + q[0] / n, a[1] + q[1] / n]);
                    // The farthest own particle (ties: the largest id).
                    let mut best: Option<(f64, u32)> = None;
                    for &p in parts {
                        let q = lattice.points[p as usize];
                        let d = (q[0] - cen[0]).hypot(q[1] - cen[1]);
                        if best.is_none_or(|(bd, _)| d >= bd) {
                            best = Some((d, p));
                        }
                    }
                    let mine: Vec<f64> = best.map_or_else(Vec::new, |(d, p)| {
                        let q = lattice.points[p as usize];
                        vec![
                            d,
                            f64::from(lattice.global_id(p)),
                            q[0],
                            q[1],
                            f64::from(u8::from(crack.held.contains_key(&(p, 0)))),
                            f64::from(u8::from(crack.held.contains_key(&(p, 1)))),
                        ]
                    });
                    let all = self.team.gather(&mine);
                    let far = all
                        .chunks_exact(6)
                        .max_by(|a, b| (a[0], a[1]).partial_cmp(&(b[0], b[1])).expect("finite distances"))
                        .expect("a body has particles");
                    let q = [far[2], far[3]];
                    let c = if (q[0] - cen[0]).abs() >= (q[1] - cen[1]).abs() {
                        1
                    } else {
                        0
                    };
                    (far[1] as u32, q, far[4 + c] == 1.0, c)
                }
            };
            if was_held || held_now.contains(&(g, c)) {
                break;
            }
            if let Some(p) = Part::local(lattice, g).filter(|&p| self.owns(p)) {
                crack.held.insert((p, c), u[p as usize][c]);
            }
            held_now.push((g, c));
            dofs.push((at, c));
            pinned.push(g);
        }
        pinned
    }

    /// Holds every own particle with `lone(p)` not held yet; reports them
    /// (gathered over the ranks). Collective.
    fn hold_lone(
        &self,
        crack: &mut Crack,
        lattice: &Lattice,
        lone: impl Fn(u32) -> bool,
        u: &[[f64; 2]],
        events: &mut Vec<Event>,
    ) {
        let found: Vec<u32> = (0..lattice.points.len() as u32)
            .filter(|&p| self.owns(p) && lone(p) && !crack.is_held(p))
            .collect();
        for &p in &found {
            crack.hold_particle(p, u);
        }
        let e = self.event(lattice, EventKind::Floating, &found);
        if e.count > 0 {
            events.push(e);
        }
    }
}

/// What the ranks found about one body.
struct Body {
    /// Its smallest particle, where that is, and whether its dofs are held.
    first: u32,
    at: [f64; 2],
    held: [bool; 2],
    /// Constrained and held dofs.
    dofs: usize,
    /// Particles also in other bodies, sorted.
    shared: Vec<u32>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bc::Constraint;
    use crate::fracture::crack::tests::spec;
    use crate::lattice::generate::{self, Structure, PERTURBATION};
    use crate::lattice::geometry::{Domain, Rect};
    use crate::lattice::test_support::Threads;
    use crate::partition::{hilbert_parts, DofMap};
    use crate::physics::Springs;

    fn plate() -> Domain {
        Domain {
            outer: Rect::from_array([0.0, 0.0, 40.0, 20.0]),
            holes: vec![],
            notches: vec![],
        }
    }

    /// Bottom row held in x and y, top row in y only.
    fn constraints(l: &Lattice) -> Vec<Constraint> {
        let top = l.points.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        let mut cs = Vec::new();
        for (k, p) in l.points.iter().enumerate() {
            let comps: &[usize] = if p[1] < 0.5 {
                &[0, 1]
            } else if p[1] > top - 0.5 {
                &[1]
            } else {
                &[]
            };
            for &component in comps {
                cs.push(Constraint {
                    particle: k as u32,
                    component,
                    value: 0.0,
                });
            }
        }
        cs
    }

    /// The bonds to break: every bond across y = 10.3 (the top half then
    /// hangs on y-constraints only: pinned), every bond of the particle
    /// nearest (30, 15) (alone: floating), and every bond across the
    /// circle of radius 2.5 about (10, 5) except those of one particle
    /// just outside it (the disc hangs from it: dangling).
    fn cuts(l: &Lattice) -> Vec<usize> {
        let p = |k: u32| l.points[k as usize];
        let near = |c: [f64; 2]| {
            (0..l.points.len() as u32)
                .min_by(|&a, &b| {
                    let d = |k: u32| (p(k)[0] - c[0]).hypot(p(k)[1] - c[1]);
                    d(a).total_cmp(&d(b))
                })
                .unwrap()
        };
        let lone = near([30.0, 15.0]);
        let inside = |k: u32| (p(k)[0] - 10.0).hypot(p(k)[1] - 5.0) < 2.5;
        let hinge = (0..l.points.len() as u32)
            .filter(|&k| !inside(k))
            .min_by(|&a, &b| {
                let d = |k: u32| (p(k)[0] - 12.6).hypot(p(k)[1] - 5.0);
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        (0..l.bonds.len())
            .filter(|&b| {
                let (i, j) = (l.bonds[b].i, l.bonds[b].j);
                let across = (p(i)[1] - 10.3) * (p(j)[1] - 10.3) < 0.0;
                let circle = inside(i) != inside(j) && i != hinge && j != hinge;
                across || circle || i == lone || j == lone
            })
            .collect()
    }

    /// On teams of 2 and 3 threads, each member's part of a cut plate
    /// (structure c) gives what the whole lattice gives:
    /// - its own bonds' ids are their indices in the whole lattice;
    /// - after the same breaks, replayed by their ends' ids, and
    ///   [`Part::stabilise`], the same events as [`Crack::stabilise`] on
    ///   the whole lattice (a floating particle, a dangling disc, a pinned
    ///   half: each kind at least once), the same held dofs and values on
    ///   every particle the part holds, and for every bond and triangle
    ///   of the part the whole lattice's broken and intact flags and
    ///   stencils.
    #[test]
    fn parts_stabilise_as_the_whole_lattice() {
        let d = plate();
        let whole = Lattice::generate_with(&d, 1.0, Structure::C, 3, PERTURBATION).unwrap();
        let springs = vec![Springs { k_n: 1.0, k_s: 0.5 }; whole.bonds.len()];
        let u: Vec<[f64; 2]> = whole
            .points
            .iter()
            .map(|p| [0.01 * p[0], 0.02 * p[1] - 0.001 * p[0]])
            .collect();
        let mut serial_l = whole.clone();
        let mut serial = Crack::new(&whole, &spec(), Model::Dlsm, &springs, 1.0);
        for b in cuts(&whole) {
            if !serial.broken[b] {
                serial.break_bond(&mut serial_l, b, 1);
            }
        }
        let (events, _) = serial.stabilise(&mut serial_l, &constraints(&whole), &u, 1);
        for kind in [EventKind::Floating, EventKind::Dangling, EventKind::Pinned] {
            assert!(events.iter().any(|e| e.what == kind), "no {kind:?} in {events:?}");
        }
        for size in [2, 3] {
            let parts = hilbert_parts(&whole.points, size).unwrap();
            let map = DofMap::from_parts(&parts, size);
            let handles: Vec<_> = Threads::team(size)
                .into_iter()
                .map(|t| {
                    let (d, map, order) = (d.clone(), map.clone(), serial.order.clone());
                    let whole = whole.clone();
                    let u = u.clone();
                    std::thread::spawn(move || {
                        let own = map.owned(t.rank());
                        let mine = |p: u32| own.contains(&map.new_of_old[p as usize]);
                        let g = generate::generate_with(&d, 1.0, Structure::C, 3, PERTURBATION);
                        let nb = g.n_boundary;
                        let (l, _) = Lattice::from_particles_local(&d, g, 1.0, &mine, &t).unwrap();
                        let mut l = l.localize(nb);
                        let owner: Vec<u32> = l
                            .gid
                            .iter()
                            .map(|&g| map.owner(map.new_of_old[g as usize]) as u32)
                            .collect();
                        let part = Part::new(&t, &l, owner);
                        let ids = part.bond_ids(&l);
                        let springs = vec![Springs { k_n: 1.0, k_s: 0.5 }; l.bonds.len()];
                        let mut crack = Crack::new(&l, &spec(), Model::Dlsm, &springs, 1.0);
                        for &(step, b) in &order {
                            let wb = whole.bonds[b as usize];
                            part.replay(&mut crack, &mut l, wb.i, wb.j, b, step);
                        }
                        let ul: Vec<[f64; 2]> = l.gid.iter().map(|&g| u[g as usize]).collect();
                        let cs = constraints(&l);
                        let (events, _) = part.stabilise(&mut crack, &mut l, &cs, &ul, 1);
                        (l, ids, crack, events, t.rank())
                    })
                })
                .collect();
            for h in handles {
                let (l, ids, crack, found, r) = h.join().unwrap();
                let at = format!("member {r} of {size}");
                let whole_bond = |b: &crate::lattice::Bond| {
                    Part::bond(&whole, l.gid[b.i as usize], l.gid[b.j as usize]).unwrap()
                };
                for (b, bond) in l.bonds.iter().enumerate() {
                    let w = whole_bond(bond);
                    if ids[b] != NONE {
                        assert_eq!(ids[b] as usize, w, "{at}: id of bond {b}");
                    }
                    assert_eq!(crack.broken[b], serial.broken[w], "{at}: bond {b} broken");
                    if !crack.broken[b] {
                        let s = l.stencils[b];
                        let back: Vec<u32> = s.ids().iter().map(|&k| l.gid[k as usize]).collect();
                        assert_eq!(back, serial_l.stencils[w].ids(), "{at}: stencil of bond {b}");
                        assert_eq!(s.kind, serial_l.stencils[w].kind, "{at}: stencil of bond {b}");
                    }
                }
                let owned = (0..l.bonds.len()).filter(|&b| ids[b] != NONE).count();
                assert!(owned > 0 && owned < whole.bonds.len(), "{at}: {owned} own bonds");
                for (t, tri) in l.triangles.iter().enumerate() {
                    let g = tri.map(|k| l.gid[k as usize]);
                    let w = whole.triangles.binary_search(&g).unwrap();
                    assert_eq!(
                        crack.triangle_intact[t], serial.triangle_intact[w],
                        "{at}: triangle {t}"
                    );
                }
                assert_eq!(found, events, "{at}: events");
                for (k, &g) in l.gid.iter().enumerate() {
                    for c in 0..2 {
                        assert_eq!(
                            crack.held.get(&(k as u32, c)),
                            serial.held.get(&(g, c)),
                            "{at}: particle {g} dof {c}"
                        );
                    }
                }
            }
        }
    }
}
