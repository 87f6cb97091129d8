//! The fracture runner, under one of two load controls.
//! - Steps: ramp the prescribed loads in equal steps; at each step solve,
//!   break what the criterion says, update the matrix in place, take
//!   floating fragments out, and solve the same step again until no bond
//!   breaks. Then record the step (load.csv), and now and then a frame, a
//!   stage picture and a checkpoint.
//! - Events (sequentially linear): solve at the full load, scale it so
//!   that the most critical bond just reaches its limit, record that point,
//!   break the bond, and go on with the damaged lattice; the load path may
//!   snap back. Ends when the next break needs more than the full load.

use super::crack::{Change, Checkpoint, Crack, EventKind};
use super::part::Part;
use crate::assembly::{self, add_kernel};
use crate::comm::agree;
use crate::error::{Error, Result};
use crate::io::plot::{crack_picture, damage, line_plot, ColourBy, CrackPicture, Format, Series};
use crate::io::vtk::{write_grid, write_pvd, Compression};
use crate::io::{fnv1a, Staged, FNV1A_START};
use crate::lattice::NONE;
use crate::petsc::Mat;
use crate::problem::{mean_diagonal, PetscSink, Setup};
use crate::report::{material_text, solve_line, summary_json, BondCells, LatticeArrays};
use crate::scene::{BreakPolicy, Control, Criterion, FractureSolver, FractureSpec, StencilUpdate};
use crate::solver::{LinearSolver, SolveInfo, Strategy};
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::time::Instant;

/// Checkpoint format version.
const CHECKPOINT_VERSION: u32 = 5;
/// Loading stages with crack pictures: percent of the final displacement
/// (steps), of the breaks (events).
const STAGES: [u32; 4] = [25, 50, 75, 100];

/// Counters of the run, for summary.json and the closing line.
#[derive(Debug, Default)]
struct Costs {
    solves: usize,
    iterations: usize,
    pc_builds: usize,
    t_solve: f64,
    t_update: f64,
    t_system: f64,
    t_steps: f64,
    updates: usize,
}

/// What a restart must share with the run it continues: a hash of the whole
/// resolved scene (geometry, material, loads and supports, springs and
/// calibration, lattice, fracture settings; the scene file's path and the
/// settings that only change how often files are written or how the solver
/// gets there are left out), the content of a mesh file, the lattice's size,
/// and the PETSc options that change the solution. The readable part names
/// the main values, so that a refusal shows what differs.
fn fingerprint(setup: &Setup, spec: &FractureSpec) -> String {
    let s = &setup.scene;
    let mut resolved = s.clone();
    resolved.source = std::path::PathBuf::new();
    if let Some(f) = resolved.fracture.as_mut() {
        f.checkpoint_every = 0;
        f.frames = 0;
        f.pc_reuse = 0;
        f.full_reassembly = false;
        // Direct and iterative solves break the same bonds (tested).
        f.solver = FractureSolver::Iterative;
        if f.control == Control::Events {
            // Events do not read the step count.
            f.steps = 0;
        }
    }
    let mut text = format!("{resolved:?}");
    // The main solve's, and the toughness patch's, whose factor sets every
    // bond's strength (a restart measures it again).
    for prefix in ["", "toughness_"] {
        for name in [
            "ksp_type",
            "pc_type",
            "ksp_rtol",
            "ksp_atol",
            "pc_factor_mat_solver_type",
        ] {
            let name = format!("-{prefix}{name}");
            if let Ok(Some(v)) = crate::petsc::Options::string(&name) {
                text.push_str(&format!(" {name}={v}"));
            }
        }
    }
    format!(
        "case={} model={} particles={} bonds={} E={:e} nu={} plane={} h={} structure={} seed={} criterion={:?} control={} steps={} scene-hash={:016x}",
        s.name,
        s.model.name(),
        setup.n_particles,
        setup.stats.n_bonds,
        s.e,
        s.nu,
        s.plane.name(),
        s.h,
        s.structure.name(),
        s.seed,
        spec.criterion,
        control_unit(spec.control),
        match spec.control {
            Control::Steps => spec.steps,
            Control::Events => 0,
        },
        {
            let h = fnv1a(FNV1A_START, text.as_bytes());
            match &s.geometry {
                crate::scene::Geometry::Mesh(p) => fnv1a(h, &std::fs::read(p).unwrap_or_default()),
                _ => h,
            }
        }
    )
}

fn read_checkpoint(dir: &Path) -> Result<Checkpoint> {
    let p = dir.join("checkpoint.json");
    let text = std::fs::read_to_string(&p).map_err(|e| {
        Error::Input(format!(
            "-restart {}: cannot read {}: {e}",
            dir.display(),
            p.display()
        ))
    })?;
    let cp: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| Error::Input(format!("{}: not a dlsm-petsc checkpoint: {e}", p.display())))?;
    if cp.version != CHECKPOINT_VERSION {
        return Err(Error::Input(format!(
            "{}: checkpoint version {} (need {CHECKPOINT_VERSION})",
            p.display(),
            cp.version
        )));
    }
    Ok(cp)
}

/// The steps at which each stage is recorded.
fn stage_steps(steps: usize) -> Vec<(u32, usize)> {
    STAGES
        .iter()
        .map(|&p| (p, ((p as usize * steps).div_ceil(100)).max(1)))
        .collect()
}

/// The assembled operator, the solver and its reuse state: what both load
/// controls solve with.
struct Engine {
    /// Unconstrained stiffness K (kept; each solve copies it).
    k: Mat,
    /// The constrained system matrix.
    a: Mat,
    b: crate::petsc::PVec,
    x: crate::petsc::PVec,
    ky: crate::petsc::PVec,
    coords: crate::petsc::PVec,
    diag: f64,
    strategy: Strategy,
    /// Some bond has k_s < 0 (the direct solve is the springs' choice).
    negative_shear: bool,
    solver: LinearSolver,
    iterative: bool,
    since_build: usize,
    fresh_its: usize,
    last: Option<SolveInfo>,
    costs: Costs,
    /// The load part's particles.
    part: Vec<u32>,
    /// A rank's part of the lattice (distributed layout, several ranks):
    /// the scatter of its particles' dofs from the solution.
    scatter: Option<crate::petsc::Scatter>,
    mallocs: f64,
    nonzeros: f64,
    t_assembly: f64,
}

impl Engine {
    fn new(
        world: &mpi::topology::SimpleCommunicator,
        setup: &Setup,
        crack: &Crack,
        spec: &FractureSpec,
    ) -> Result<Engine> {
        let t = Instant::now();
        let log = crate::petsc::LogStage::push("assembly")?;
        let k = setup.stiffness(Some(&crack.broken))?;
        let (mallocs, nonzeros) = k.assembly_info()?;
        let a = k.duplicate()?;
        let b = setup.vector()?;
        let x = setup.vector()?;
        let ky = setup.vector()?;
        let coords = setup.coordinates()?;
        let diag = mean_diagonal(&k, &b)?;
        drop(log);
        let t_assembly = t.elapsed().as_secs_f64();
        // `-fracture_solver direct` factors the matrix after every break
        // instead of following it with CG (FractureSolver).
        let natural = Strategy::for_springs(setup.weakest_springs_over(world));
        let negative_shear = natural == Strategy::MumpsCholesky;
        let strategy = match natural {
            Strategy::CgGamg if spec.solver == FractureSolver::Direct => Strategy::MumpsCholesky,
            s => s,
        };
        let solver = LinearSolver::new(&a, &coords, strategy, setup.scene.rtol)?;
        let iterative = solver.is_iterative()?;
        // Each solve starts from the last one: after a break the field
        // changes near the crack only, and at a new step, loaded in
        // proportion, the last field scaled to the new load already solves
        // it unless fragments are held.
        if iterative {
            solver.initial_guess_nonzero(true)?;
        }
        let scatter = if setup.distributed && setup.ranks > 1 {
            Some(setup.part_scatter(&x)?)
        } else {
            None
        };
        Ok(Engine {
            k,
            a,
            b,
            x,
            ky,
            coords,
            diag,
            strategy,
            negative_shear,
            solver,
            iterative,
            since_build: usize::MAX,
            fresh_its: 0,
            last: None,
            costs: Costs::default(),
            part: setup.lattice.parts[&spec.load_part].nodes.clone(),
            scatter,
            mallocs,
            nonzeros,
            t_assembly,
        })
    }

    /// Solves at load factor `lambda` with the crack's held dofs; returns
    /// the displacement of every particle.
    fn solve(&mut self, setup: &Setup, crack: &Crack, lambda: f64, pc_reuse: usize) -> Result<Vec<[f64; 2]>> {
        let held = crack.held_dofs();
        let t = Instant::now();
        setup.system(&self.k, &self.a, &self.b, lambda, &held, self.diag)?;
        self.costs.t_system += t.elapsed().as_secs_f64();
        // Preconditioner reuse: keep it for at most pc_reuse solves, and
        // rebuild as soon as the iterations grow past twice a fresh build's.
        let reuse = self.iterative
            && self.since_build < pc_reuse
            && self
                .last
                .as_ref()
                .is_none_or(|l| (l.iterations as usize) <= 2 * self.fresh_its.max(1));
        self.solver.reuse_preconditioner(reuse)?;
        let t = Instant::now();
        let info = match self.solver.solve(&self.a, &self.b, &self.x) {
            Ok(i) => i,
            Err(Error::Numerical(_)) if reuse => {
                // A stale preconditioner may fail where a fresh one works.
                self.solver.reuse_preconditioner(false)?;
                self.since_build = 0;
                self.solver.solve(&self.a, &self.b, &self.x)?
            }
            Err(e) => return Err(e),
        };
        self.costs.t_solve += t.elapsed().as_secs_f64();
        crate::solver::check_definite(&info, &material_text(setup), self.negative_shear)?;
        if reuse {
            self.since_build += 1;
        } else {
            self.since_build = 1;
            self.fresh_its = info.iterations as usize;
            self.costs.pc_builds += 1;
        }
        self.costs.solves += 1;
        self.costs.iterations += info.iterations.max(0) as usize;
        self.last = Some(info);
        match &self.scatter {
            Some(s) => {
                s.run(&self.x)?;
                Ok(s.target
                    .read(|v| v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())?)
            }
            None => Ok(setup.to_particles(&self.x.gather_to_all()?)),
        }
    }

    /// Reaction on the load part, (K u) summed over its particles, and the
    /// part's mean displacement, for the last solution `u`.
    fn reaction(
        &self,
        world: &mpi::topology::SimpleCommunicator,
        setup: &Setup,
        u: &[[f64; 2]],
    ) -> Result<(f64, f64)> {
        self.k.mult(&self.x, &self.ky)?;
        let react: f64 = if setup.distributed {
            // The owners' sums of their part particles, added.
            let (own, map) = (&setup.own, &setup.map);
            let mine: f64 = self.ky.read(|v| {
                self.part
                    .iter()
                    .map(|&p| map.new_of_old[p as usize])
                    .filter(|n| own.contains(n))
                    .map(|n| v[2 * (n - own.start) as usize + 1])
                    .sum()
            })?;
            let mut all = 0.0;
            mpi::traits::CommunicatorCollectives::all_reduce_into(
                world,
                &mine,
                &mut all,
                mpi::collective::SystemOperation::sum(),
            );
            all
        } else {
            let kys = self.ky.gather_to_all()?;
            self.part
                .iter()
                .map(|&p| kys[2 * setup.map.new_of_old[p as usize] as usize + 1])
                .sum()
        };
        let top = self.part.iter().map(|&p| u[p as usize][1]).sum::<f64>() / self.part.len() as f64;
        Ok((top, react))
    }

    /// Breaks `chosen` (at `step`: the load step or event), takes floating
    /// fragments out and updates the matrix (or rebuilds it all with
    /// full_reassembly).
    #[allow(clippy::too_many_arguments)]
    fn break_bonds(
        &mut self,
        setup: &mut Setup,
        crack: &mut Crack,
        spec: &FractureSpec,
        chosen: &[Pick],
        u: &[[f64; 2]],
        step: usize,
        unit: &str,
        mut dist: Option<&mut Dist>,
    ) -> Result<()> {
        let t = Instant::now();
        let mut changes: Vec<Change> = Vec::new();
        for (k, pick) in chosen.iter().enumerate() {
            match dist.as_deref_mut() {
                None => {
                    // An earlier break in this round may have detached it.
                    let bnd = pick.id as usize;
                    if !crack.broken[bnd] {
                        changes.extend(crack.break_bond(&mut setup.lattice, bnd, step));
                    }
                }
                Some(d) => {
                    // The same, known to the part that holds the bond.
                    if k > 0
                        && !d
                            .part
                            .all(!Part::broken_here(crack, &setup.lattice, pick.gi, pick.gj))
                    {
                        continue;
                    }
                    let l = &setup.lattice;
                    if let Some(b) = Part::local(l, pick.gi)
                        .zip(Part::local(l, pick.gj))
                        .and_then(|(a, b)| Part::bond(l, a, b))
                    {
                        d.broken_at[b] = crack.order.len() as u32;
                    }
                    changes.extend(
                        d.part
                            .replay(crack, &mut setup.lattice, pick.gi, pick.gj, pick.id, step),
                    );
                }
            }
        }
        // Keep the system solvable (floating or dangling bodies, free
        // modes); its detachments join the breaks in one matrix update.
        let (events, more) = match dist {
            None => crack.stabilise(&mut setup.lattice, &setup.loading.constraints, u, step),
            Some(d) => d
                .part
                .stabilise(crack, &mut setup.lattice, &setup.loading.constraints, u, step),
        };
        changes.extend(more);
        if spec.full_reassembly {
            // The comparison baseline: build K, the system matrix and the
            // solver from scratch.
            self.k = setup.stiffness(Some(&crack.broken))?;
            self.a = self.k.duplicate()?;
            self.solver = LinearSolver::new(&self.a, &self.coords, self.strategy, setup.scene.rtol)?;
            if self.iterative {
                self.solver.initial_guess_nonzero(true)?;
            }
            self.since_build = usize::MAX;
        } else {
            update_in_place(setup, &self.k, &changes)?;
        }
        self.costs.t_update += t.elapsed().as_secs_f64();
        self.costs.updates += 1;
        for e in events {
            let what = match e.what {
                EventKind::Floating => {
                    "lost every path to a support: taken out of the solve, held at their last displacement"
                }
                EventKind::Dangling => {
                    "hang from the rest by one particle: held, and cut off at that particle"
                }
                EventKind::Pinned => "pinned in one dof: the crack left their body a free rigid-body mode",
            };
            setup.say(&format!(
                "dlsm-petsc: {unit} {step}: {} particle(s) (e.g. {}) {what}",
                e.count, e.first
            ));
        }
        Ok(())
    }
}

/// What [`write_step_files`] writes after step (or event) `step`.
#[derive(Debug, Clone, Copy)]
struct Due {
    step: usize,
    frame: bool,
    checkpoint: bool,
}

/// A bond chosen to break: the whole lattice's ids of its ends and its own.
#[derive(Debug, Clone, Copy)]
struct Pick {
    gi: u32,
    gj: u32,
    id: u32,
}

/// A rank's part of the lattice in the distributed layout: how it stands
/// among the others', the whole lattice's id of each own bond ([`NONE`]
/// for the others), and for each of its bonds the place in the break
/// order at which the criterion broke it ([`NONE`]: not broken so).
struct Dist<'a> {
    part: Part<'a>,
    ids: Vec<u32>,
    broken_at: Vec<u32>,
}

/// A checkpoint's held dofs (the whole lattice's particle ids, in id and
/// component order) and detached bonds (bond ids, in step and id order)
/// from their owners, on rank 0 (empty elsewhere). Collective.
#[allow(clippy::type_complexity)]
fn gather_held_detached(
    world: &mpi::topology::SimpleCommunicator,
    setup: &Setup,
    crack: &Crack,
    d: &Dist,
) -> (Vec<(u32, usize, f64)>, Vec<(usize, u32)>) {
    let l = &setup.lattice;
    let held: Vec<f64> = crack
        .held
        .iter()
        .filter(|&(&(p, _), _)| d.part.owns(p))
        .flat_map(|(&(p, c), &v)| [f64::from(l.global_id(p)), c as f64, v])
        .collect();
    let detached: Vec<f64> = crack
        .detached
        .iter()
        .filter(|&&(_, b)| d.ids[b as usize] != NONE)
        .flat_map(|&(s, b)| [s as f64, f64::from(d.ids[b as usize])])
        .collect();
    let (Some(h), Some(dt)) = (
        crate::comm::gather_to_zero(world, &held),
        crate::comm::gather_to_zero(world, &detached),
    ) else {
        return (Vec::new(), Vec::new());
    };
    let mut held: Vec<(u32, usize, f64)> = h
        .chunks_exact(3)
        .map(|c| (c[0] as u32, c[1] as usize, c[2]))
        .collect();
    held.sort_by_key(|&(p, c, _)| (p, c));
    let mut detached: Vec<(usize, u32)> = dt.chunks_exact(2).map(|c| (c[0] as usize, c[1] as u32)).collect();
    detached.sort_unstable();
    (held, detached)
}

/// Replays checkpoint `cp` on a rank's part (distributed layout): the ends
/// of each broken and detached bond from its owner, then the breaks in
/// order and the detachments, by those ends; the held dofs of the
/// particles the part holds. A bond that an earlier break already took
/// with it is refused (as the whole lattice's dry replay refuses it).
/// Collective.
fn replay_checkpoint(
    world: &mpi::topology::SimpleCommunicator,
    setup: &mut Setup,
    crack: &mut Crack,
    d: &mut Dist,
    cp: &Checkpoint,
) -> std::result::Result<(), String> {
    let ends = |ids: &mut dyn Iterator<Item = u32>, n: usize| -> Vec<(u32, u32)> {
        let l = &setup.lattice;
        let own: Vec<(u32, usize)> = (0..l.bonds.len())
            .filter(|&b| d.ids[b] != NONE)
            .map(|b| (d.ids[b], b))
            .collect();
        let mine: Vec<u32> = ids
            .enumerate()
            .filter_map(|(k, id)| {
                let b = own[own.binary_search_by_key(&id, |o| o.0).ok()?].1;
                let bond = l.bonds[b];
                Some([k as u32, l.global_id(bond.i), l.global_id(bond.j)])
            })
            .flatten()
            .collect();
        let all = crate::comm::all_gather(world, &mine);
        let mut out = vec![(NONE, NONE); n];
        for c in all.chunks_exact(3) {
            if let Some(slot) = out.get_mut(c[0] as usize) {
                *slot = (c[1], c[2]);
            }
        }
        out
    };
    let order = ends(&mut cp.order.iter().map(|o| o.1), cp.order.len());
    let detached = ends(&mut cp.detached.iter().map(|o| o.1), cp.detached.len());
    for (f, list, found) in [
        ("order", &cp.order, &order),
        ("detached", &cp.detached, &detached),
    ] {
        if let Some(k) = found.iter().position(|e| e.0 == NONE) {
            return Err(format!(
                "checkpoint field `{f}` entry {k}: no rank holds bond {} as its own",
                list[k].1
            ));
        }
    }
    for (k, (&(step, id), &(gi, gj))) in cp.order.iter().zip(&order).enumerate() {
        if !d.part.all(!Part::broken_here(crack, &setup.lattice, gi, gj)) {
            return Err(format!(
                "checkpoint field `order` entry {k}: bond {id} cannot break: an earlier break already detached it"
            ));
        }
        let l = &setup.lattice;
        if let Some(b) = Part::local(l, gi)
            .zip(Part::local(l, gj))
            .and_then(|(a, b)| Part::bond(l, a, b))
        {
            d.broken_at[b] = k as u32;
        }
        d.part.replay(crack, &mut setup.lattice, gi, gj, id, step);
    }
    for (&(step, _), &(gi, gj)) in cp.detached.iter().zip(&detached) {
        if !d.part.all(!Part::broken_here(crack, &setup.lattice, gi, gj)) {
            continue;
        }
        d.part.detach(crack, &mut setup.lattice, gi, gj, step);
    }
    for &(p, c, v) in &cp.held {
        if let Some(k) = Part::local(&setup.lattice, p) {
            crack.held.insert((k, c), v);
        }
    }
    Ok(())
}

/// Bonds detached over the ranks' parts (each counts its own). Collective.
fn detached_over(world: &mpi::topology::SimpleCommunicator, crack: &Crack, d: &Dist) -> usize {
    let mine = crack
        .detached
        .iter()
        .filter(|&&(_, b)| d.ids[b as usize] != NONE)
        .count() as u64;
    let mut all = 0u64;
    mpi::traits::CommunicatorCollectives::all_reduce_into(
        world,
        &mine,
        &mut all,
        mpi::collective::SystemOperation::sum(),
    );
    all as usize
}

fn pick_of(setup: &Setup, dist: Option<&Dist>, b: usize) -> Pick {
    let bond = setup.lattice.bonds[b];
    Pick {
        gi: setup.lattice.global_id(bond.i),
        gj: setup.lattice.global_id(bond.j),
        id: dist.map_or(b as u32, |d| d.ids[b]),
    }
}

/// [`Crack::critical`] over the ranks' own bonds in the distributed layout
/// (the smallest factor, ties: the smallest bond id, as on the whole
/// lattice). Collective there.
fn critical(
    world: &mpi::topology::SimpleCommunicator,
    setup: &Setup,
    crack: &Crack,
    dist: Option<&Dist>,
    un: &[f64],
) -> Option<(Pick, f64)> {
    let Some(d) = dist else {
        return crack
            .critical(&setup.lattice, un)
            .map(|(b, l)| (pick_of(setup, None, b), l));
    };
    let mine: Vec<f64> = crack
        .critical_among(&setup.lattice, un, &|b| d.ids[b] != NONE)
        .map_or_else(Vec::new, |(b, l)| {
            let p = pick_of(setup, dist, b);
            vec![l, f64::from(p.id), f64::from(p.gi), f64::from(p.gj)]
        });
    crate::comm::all_gather(world, &mine)
        .chunks_exact(4)
        .min_by(|a, b| (a[0], a[1]).partial_cmp(&(b[0], b[1])).expect("finite factors"))
        .map(|c| {
            (
                Pick {
                    gi: c[2] as u32,
                    gj: c[3] as u32,
                    id: c[1] as u32,
                },
                c[0],
            )
        })
}

/// [`Crack::select`] over the ranks' own bonds in the distributed layout
/// (in bond id order; the most overloaded: ties to the smallest id).
/// Collective there.
fn select(
    world: &mpi::topology::SimpleCommunicator,
    setup: &Setup,
    crack: &Crack,
    dist: Option<&Dist>,
    un: &[f64],
    policy: BreakPolicy,
) -> Vec<Pick> {
    let Some(d) = dist else {
        return crack
            .select(un, policy)
            .into_iter()
            .map(|b| pick_of(setup, None, b))
            .collect();
    };
    let mine: Vec<f64> = crack
        .select_among(un, BreakPolicy::All, &|b| d.ids[b] != NONE)
        .into_iter()
        .flat_map(|b| {
            let p = pick_of(setup, dist, b);
            [
                crate::physics::fracture::overload(un[b], crack.strength[b]),
                f64::from(p.id),
                f64::from(p.gi),
                f64::from(p.gj),
            ]
        })
        .collect();
    let mut all: Vec<[f64; 4]> = crate::comm::all_gather(world, &mine)
        .chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect();
    all.sort_by(|a, b| a[1].total_cmp(&b[1]));
    let picks = all.iter().map(|c| Pick {
        gi: c[2] as u32,
        gj: c[3] as u32,
        id: c[1] as u32,
    });
    match policy {
        BreakPolicy::All => picks.collect(),
        BreakPolicy::MostOverloaded => {
            let mut best: Option<(f64, Pick)> = None;
            for (c, p) in all.iter().zip(picks) {
                if best.is_none_or(|(r, _)| c[0] > r) {
                    best = Some((c[0], p));
                }
            }
            best.map(|(_, p)| vec![p]).unwrap_or_default()
        }
    }
}

/// Where a run stands: what load.csv, the stages and a checkpoint hold.
struct History {
    /// load.csv rows: step (or event), top displacement, reaction, broken bonds.
    load_rows: Vec<(usize, f64, f64, usize)>,
    /// Broken-bond sets at the recorded stages.
    stages: Vec<(u32, Vec<u32>)>,
    /// The first step (or event) this run computes.
    first: usize,
    /// Which steps or events have a ParaView frame.
    frames: Frames,
}

/// The checkpoint after `step` with these held dofs and detached bonds.
fn checkpoint_of(
    setup: &Setup,
    fp: &str,
    step: usize,
    crack: &Crack,
    history: &History,
    held: Vec<(u32, usize, f64)>,
    detached: Vec<(usize, u32)>,
) -> Checkpoint {
    Checkpoint {
        version: CHECKPOINT_VERSION,
        case: setup.scene.name.clone(),
        fingerprint: fp.to_string(),
        step,
        order: crack.order.clone(),
        held,
        detached,
        load: history.load_rows.clone(),
        stages: history.stages.clone(),
    }
}

/// Rank 0 writes a frame and/or a checkpoint after `step` and removes the
/// frames thinned out since the last call (in the distributed layout every
/// rank writes and removes its pieces of the frames, and the checkpoint's
/// held dofs and detached bonds are gathered to rank 0); every rank agrees
/// on the outcome before the next collective. A frame carries its load
/// point (the last row of load.csv) as field data.
#[allow(clippy::too_many_arguments)]
fn write_step_files(
    world: &mpi::topology::SimpleCommunicator,
    staged: &mut Staged,
    setup: &Setup,
    crack: &Crack,
    u: &[[f64; 2]],
    history: &mut History,
    fp: &str,
    due: Due,
    dist: Option<&Dist>,
) -> Result<()> {
    let Due {
        step,
        frame,
        checkpoint,
    } = due;
    let control = setup
        .scene
        .fracture
        .as_ref()
        .map_or(Control::Steps, |f| f.control);
    let dropped = std::mem::take(&mut history.frames.dropped);
    if !(frame || checkpoint || !dropped.is_empty()) {
        return Ok(());
    }
    if let Some(d) = dist {
        // A rank's part: each rank writes (and thins out) its piece of a
        // frame, rank 0 the frame's .pvtu; the held dofs and detached bonds
        // of a checkpoint are gathered from their owners.
        let held_detached = checkpoint.then(|| gather_held_detached(world, setup, crack, d));
        let mut r = Ok(());
        for &i in &dropped {
            r = r.and_then(|()| staged.remove(&frame_piece(control, i, setup.rank)));
            if setup.rank == 0 {
                r = r.and_then(|()| staged.remove(&frame_name(control, i, true)));
            }
        }
        if frame {
            let fields = frame_fields(control, history.load_rows.last(), detached_over(world, crack, d));
            let pieces: Vec<String> = (0..setup.ranks)
                .map(|k| {
                    frame_piece(control, step, k)
                        .trim_start_matches("frames/")
                        .to_string()
                })
                .collect();
            r = r.and_then(|()| {
                write_fracture_piece(
                    staged,
                    setup,
                    crack,
                    u,
                    &fields,
                    d,
                    &frame_piece(control, step, setup.rank),
                    (&frame_name(control, step, true), &pieces),
                )
            });
        }
        if let Some((held, detached)) = held_detached.filter(|_| setup.rank == 0) {
            let cp = checkpoint_of(setup, fp, step, crack, history, held, detached);
            r = r.and_then(|()| staged.write_checkpoint(&cp));
        }
        return agree(world, r);
    }
    let written = if setup.rank != 0 {
        Ok(())
    } else {
        let mut r = Ok(());
        for &i in &dropped {
            r = r.and_then(|()| staged.remove(&frame_name(control, i, false)));
        }
        if frame {
            let fields = frame_fields(control, history.load_rows.last(), crack.detached.len());
            r = r.and_then(|()| {
                staged.write(&frame_name(control, step, false), |w| {
                    write_frame(w, setup, crack, u, &fields)
                })
            });
        }
        r.and_then(|()| {
            if !checkpoint {
                return Ok(());
            }
            let cp = checkpoint_of(
                setup,
                fp,
                step,
                crack,
                history,
                crack.held_dofs(),
                crack.detached.clone(),
            );
            staged.write_checkpoint(&cp)
        })
    };
    agree(world, written)
}

/// Runs the fracture effect (every rank; rank 0 writes).
pub(crate) fn run(
    world: &mpi::topology::SimpleCommunicator,
    mut setup: Setup,
    mut staged: Staged,
) -> Result<()> {
    let spec = setup
        .scene
        .fracture
        .clone()
        .expect("the plan runs fracture only when the scene lists it");
    let model = setup.scene.model;
    let fp = fingerprint(&setup, &spec);
    let bytes_setup = setup.heap_bytes();
    // A rank's part of the lattice: the crack on it, Weibull strengths
    // drawn by the whole lattice's bond ids.
    let team = crate::problem::MpiTeam(world);
    let mut plain = spec.clone();
    if setup.distributed {
        plain.weibull = None;
    }
    let mut crack = Crack::new(
        &setup.lattice,
        &plain,
        model,
        &setup.springs,
        setup.scene.thickness,
    );
    let mut dist = if setup.distributed {
        let owner: Vec<u32> = setup
            .map
            .new_of_old
            .iter()
            .map(|&n| setup.map.owner(n) as u32)
            .collect();
        let part = Part::new(&team, &setup.lattice, owner);
        let ids = part.bond_ids(&setup.lattice);
        if let Some(w) = spec.weibull {
            crack.weibull_by_id(&ids, w);
        }
        Some(Dist {
            part,
            broken_at: vec![NONE; setup.lattice.bonds.len()],
            ids,
        })
    } else {
        None
    };
    let toughness = match spec.criterion {
        Criterion::Energy(_) if spec.calibrate => {
            let t = crate::stages::Stage::start("toughness")?;
            let tough = super::toughness::measure(world, &setup, &spec)?;
            for s in crack.strength.iter_mut() {
                *s /= tough.factor;
            }
            setup.times.end(t);
            Some(tough)
        }
        _ => None,
    };
    if spec.control == Control::Events {
        displacement_controlled(&setup, &spec)?;
    }
    // Events are at most one per bond; steps are the scene's.
    let last_index = match spec.control {
        Control::Steps => spec.steps,
        Control::Events => setup.stats.n_bonds,
    };
    let stage_at = match spec.control {
        Control::Steps => stage_steps(spec.steps),
        // Recorded at the end, from the breaks' order.
        Control::Events => Vec::new(),
    };
    let mut history = History {
        load_rows: Vec::new(),
        stages: Vec::new(),
        first: 1,
        frames: Frames::new(spec.control, spec.frames, spec.steps),
    };
    if let Some(dir) = setup.restart.clone() {
        let cp = crate::comm::agree(world, read_checkpoint(staged.work_dir()))?;
        if cp.fingerprint != fp {
            return Err(Error::Input(format!(
                "{}: the checkpoint was written by a different run:\n  checkpoint: {}\n  this run:   {fp}",
                staged.work_dir().join(crate::io::CHECKPOINT).display(),
                cp.fingerprint
            )));
        }
        let in_file = |m: String| Error::Input(format!("{}: {m}", dir.join("checkpoint.json").display()));
        cp.validate(
            dist.is_none().then_some((&crack, &setup.lattice)),
            setup.n_particles,
            setup.stats.n_bonds,
            last_index,
            &stage_at,
            match spec.control {
                Control::Steps => 1,
                Control::Events => 2,
            },
        )
        .map_err(in_file)?;
        match dist.as_mut() {
            None => {
                for &(step, b) in &cp.order {
                    crack.break_bond(&mut setup.lattice, b as usize, step);
                }
                // Then the bonds stabilise() cut at hinges, and the held dofs.
                for &(step, b) in &cp.detached {
                    if !crack.broken[b as usize] {
                        crack.detached.push((step, b));
                        crack.detach_only(&mut setup.lattice, b as usize, step);
                    }
                }
                for &(p, c, v) in &cp.held {
                    crack.held.insert((p, c), v);
                }
            }
            Some(d) => replay_checkpoint(world, &mut setup, &mut crack, d, &cp).map_err(in_file)?,
        }
        history.load_rows = cp.load.clone();
        history.stages = cp.stages.clone();
        history.first = cp.step + 1;
        // The frames the stopped run kept (so the spacing goes on as in an
        // uninterrupted run).
        for i in 1..history.first {
            history.frames.take(i);
        }
        setup.say(&format!(
            "dlsm-petsc: restart from {} after {} {} ({} broken bonds)",
            dir.display(),
            control_unit(spec.control),
            cp.step,
            cp.order.len()
        ));
    }

    let mut engine = Engine::new(world, &setup, &crack, &spec)?;
    setup.times.push_quiet(("assembly", engine.t_assembly));
    if setup.rank == 0 {
        // Frames after the checkpoint that a stopped run wrote are its, not ours.
        if let Ok(rd) = std::fs::read_dir(staged.work_dir().join("frames")) {
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                // step_000012.vtu, or in the distributed layout
                // step_000012.pvtu and its pieces step_000012_3.vtu.
                let n = name
                    .strip_prefix("step_")
                    .or_else(|| name.strip_prefix("event_"))
                    .filter(|r| r.ends_with(".vtu") || r.ends_with(".pvtu"))
                    .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
                    .and_then(|r| r.parse::<usize>().ok());
                if n.is_some_and(|n| n >= history.first) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
    let t_loop = Instant::now();
    let log = crate::petsc::LogStage::push("solve")?;
    let control_loop = match spec.control {
        Control::Steps => step_loop,
        Control::Events => event_loop,
    };
    let (u, done) = control_loop(
        world,
        &mut setup,
        &mut staged,
        &spec,
        &mut crack,
        &mut engine,
        &mut history,
        &fp,
        &mut dist,
    )?;
    drop(log);
    let mut costs = std::mem::take(&mut engine.costs);
    costs.t_steps = t_loop.elapsed().as_secs_f64();
    setup.times.push(("solve", costs.t_steps));
    let info = engine
        .last
        .clone()
        .ok_or_else(|| Error::Input("nothing to do: the checkpoint is already at the last step".into()))?;
    setup.say(&solve_line(&info));
    if spec.control == Control::Events {
        // Stages at a quarter, half, three quarters and all of the breaks.
        let n = crack.order.len();
        history.stages = STAGES
            .iter()
            .map(|&p| {
                (
                    p,
                    crack.order[..(p as usize * n).div_ceil(100)]
                        .iter()
                        .map(|&(_, b)| b)
                        .collect(),
                )
            })
            .collect();
    }

    // The whole lattice's totals: this rank's where it holds it all, the
    // own items' added over the ranks in the distributed layout.
    let totals = Totals::of(world, &setup, &crack, &u, dist.as_ref());
    // Memory: the resident peak, and the project's own data at the start
    // and at the end (the lattice and set-up, the crack's state, a part's
    // tables).
    let bytes_end = setup.heap_bytes()
        + crack.heap_bytes()
        + dist
            .as_ref()
            .map_or(0, |d| d.part.heap_bytes() + 8 * d.ids.capacity() as u64);
    let (rss_total, rss_max) = crate::stages::peak_rss(world);
    let project = crate::elastic::project_bytes(world, &[("set_up", bytes_setup), ("fracture", bytes_end)]);
    let t = Instant::now();
    let gathered = match &dist {
        Some(d) => {
            let fields = frame_fields(spec.control, history.load_rows.last(), totals.detached);
            part_outputs(
                world,
                &mut staged,
                &setup,
                &crack,
                &u,
                &history.stages,
                d,
                &fields,
            )?
        }
        _ => None,
    };
    if setup.rank != 0 {
        staged.release();
        return Ok(());
    }
    let History {
        load_rows,
        stages,
        first,
        frames,
    } = history;
    let pvd_time = write_results(
        &mut staged,
        &setup,
        &spec,
        &crack,
        &u,
        &load_rows,
        &stages,
        &frames,
        done,
        gathered.as_ref(),
    )?;
    setup.times.push(("output", t.elapsed().as_secs_f64()));
    setup.times.push(("total", setup.t_total.elapsed().as_secs_f64()));
    let energy = totals.energy;
    // The lattice as built (counts, quality, MLS fallbacks before any
    // break), the same in both layouts.
    let stats = setup.stats;
    let umax = [[totals.umax, 0.0]];
    let mut summary = summary_json(
        &setup,
        &info,
        energy,
        if setup.distributed { &umax[..] } else { &u[..] },
        engine.mallocs,
        engine.nonzeros,
        &stats,
    );
    let (peak_i, peak) = load_rows
        .iter()
        .enumerate()
        .map(|(i, r)| (i, r.2))
        .fold((0, f64::NEG_INFINITY), |m, v| if v.1 > m.1 { v } else { m });
    let steps_run = done + 1 - first;
    let resolves = match spec.control {
        Control::Steps => costs.solves.saturating_sub(steps_run),
        // One solve per event, and one at the full load to end.
        Control::Events => 0,
    };
    let (criterion, gamma_t, g_f) = match spec.criterion {
        Criterion::Stretch(g) => ("stretch", Some(g), None),
        Criterion::Energy(g) => ("energy", None, Some(g)),
    };
    let (work, dissipated) = super::crack::energy_balance(&load_rows);
    let (broken_energy, lim_min, lim_max) = (totals.broken_energy, totals.lim_min, totals.lim_max);
    let stage_rows: Vec<serde_json::Value> = stages
        .iter()
        .map(|(p, bonds)| {
            let at = match spec.control {
                Control::Steps => stage_at.iter().find(|s| s.0 == *p).map(|s| s.1).unwrap_or(0),
                Control::Events => bonds.len(),
            };
            serde_json::json!({"percent": p, control_unit(spec.control): at, "broken_bonds": bonds.len()})
        })
        .collect();
    summary["fracture"] = serde_json::json!({
        "criterion": criterion,
        "gamma_t": gamma_t,
        "fracture_energy": g_f,
        "toughness": toughness,
        "limit_min": lim_min,
        "limit_max": lim_max,
        "external_work": work,
        "dissipated_energy": dissipated,
        "broken_bond_energy": broken_energy,
        "control": match spec.control { Control::Steps => "steps", Control::Events => "events" },
        "steps": match spec.control { Control::Steps => Some(spec.steps), Control::Events => None },
        "events": match spec.control { Control::Steps => None, Control::Events => Some(crack.order.len()) },
        "first_step": first,
        "policy": match spec.policy { BreakPolicy::MostOverloaded => "most_overloaded", BreakPolicy::All => "all" },
        "stencils": match spec.stencils { StencilUpdate::Crack => "crack", StencilUpdate::Delete => "delete" },
        "weibull_modulus": spec.weibull.map(|w| w.modulus),
        "weibull_seed": spec.weibull.map(|w| w.seed),
        "load_part": spec.load_part,
        "frames_cap": spec.frames,
        "pvd_time": pvd_time,
        "broken_bonds": crack.n_broken(),
        "detached_bonds": totals.detached,
        "broken_order": crack.order.iter().map(|&(s, b)| [s as u64, b as u64]).collect::<Vec<_>>(),
        "frozen_particles": totals.frozen,
        "held_dofs": totals.held,
        "peak_reaction": peak,
        "displacement_at_peak": load_rows.get(peak_i).map(|r| r.1),
        "final_reaction": load_rows.last().map(|r| r.2),
        "final_displacement": load_rows.last().map(|r| r.1),
        "stages": stage_rows,
        "solves": costs.solves,
        "resolves": resolves,
        "iterations_total": costs.iterations,
        "pc_builds": costs.pc_builds,
        "solver": spec.solver.name(),
        "solver_used": if engine.iterative { "iterative" } else { "direct" },
        "full_reassembly": spec.full_reassembly,
        "seconds_initial_assembly": engine.t_assembly,
        "seconds_per_step": match spec.control {
            Control::Steps => Some(costs.t_steps / steps_run.max(1) as f64),
            Control::Events => None,
        },
        "seconds_per_event": match spec.control {
            Control::Steps => None,
            Control::Events => Some(costs.t_steps / steps_run.max(1) as f64),
        },
        "seconds_per_solve": costs.t_solve / costs.solves.max(1) as f64,
        "seconds_per_system_copy": costs.t_system / costs.solves.max(1) as f64,
        "seconds_per_update": if costs.updates > 0 { costs.t_update / costs.updates as f64 } else { 0.0 },
        "seconds_per_resolve": if costs.updates > 0 {
            (costs.t_update + costs.t_solve * resolves as f64 / costs.solves.max(1) as f64) / costs.updates as f64
        } else { 0.0 },
    });
    summary["peak_rss_bytes_total"] = serde_json::json!(rss_total);
    summary["peak_rss_bytes_max_rank"] = serde_json::json!(rss_max);
    summary["project_bytes"] = project;
    staged.write_json("summary.json", &summary)?;
    let files = staged.commit()?;
    println!(
        "dlsm-petsc: {} broken bonds, peak reaction {peak:.6e} at top displacement {:.6e}; {} solves ({resolves} re-solves); wrote {} files to {}",
        crack.n_broken(),
        load_rows.get(peak_i).map(|r| r.1).unwrap_or(0.0),
        costs.solves,
        files.len(),
        setup.out_dir.display()
    );
    Ok(())
}

/// Events need the load part held at a prescribed, non-zero displacement
/// (y): the two rows of an event are then at one displacement, the load
/// factor of a row is its displacement over the full one, and the work
/// less the stored energy is the saw tooth's area. Under a traction the
/// displacement would change across a break.
fn displacement_controlled(setup: &Setup, spec: &FractureSpec) -> Result<()> {
    let part = &setup.lattice.parts[&spec.load_part].nodes;
    let mut prescribed = vec![None; setup.lattice.points.len()];
    for c in &setup.loading.constraints {
        if c.component == 1 {
            prescribed[c.particle as usize] = Some(c.value);
        }
    }
    let moved = part
        .iter()
        .any(|&p| prescribed[p as usize].is_some_and(|v| v != 0.0));
    let bad = part
        .iter()
        .find(|&&p| prescribed[p as usize].is_none())
        .or(if moved { None } else { part.first() });
    if let Some(&p) = bad {
        return Err(Error::Input(format!(
            "{}: fracture.control = events needs the load part '{}' held at a prescribed, non-zero displacement u_y (particle {p} is {}); use control = steps for loads given as tractions",
            setup.scene.source.display(),
            spec.load_part,
            if prescribed[p as usize].is_none() { "not held in y" } else { "held at 0" }
        )));
    }
    Ok(())
}

/// "step" or "event".
/// The frames of fracture.pvd, `(time, file)`, for a run of `done` steps
/// (events), and what the time is. Steps: the applied displacement of the
/// step (load.csv's top displacement: what a user plots against), or the
/// load fraction should it not grow from frame to frame (a traction-loaded
/// part that no longer stiffens). Events: the event number, since the
/// displacement snaps back between events and ParaView orders frames by
/// time; each frame carries its displacement and reaction as field data.
fn pvd_frames(
    control: Control,
    frames: &Frames,
    load_rows: &[(usize, f64, f64, usize)],
    done: usize,
    part: bool,
    exists: impl Fn(&str) -> bool,
) -> (Vec<(f64, String)>, &'static str) {
    let last = match control {
        Control::Steps => done,
        // The last frame, at the full load, is numbered N + 1.
        Control::Events => done + 1,
    };
    // A frame in this layout's form, or in the other's (written before
    // the checkpoint a run continues in the other layout).
    let file = |i: usize| {
        [frame_name(control, i, part), frame_name(control, i, !part)]
            .into_iter()
            .find(|f| exists(f))
    };
    let kept: Vec<(usize, String)> = (1..=last)
        .filter(|&i| frames.keeps_at_end(i, done))
        .filter_map(|i| file(i).map(|f| (i, f)))
        .collect();
    let named = |t: Vec<f64>| kept.iter().zip(t).map(|((_, f), t)| (t, f.clone())).collect();
    let kept: Vec<usize> = kept.iter().map(|k| k.0).collect();
    match control {
        Control::Events => (named(kept.iter().map(|&i| i as f64).collect()), "event number"),
        Control::Steps => {
            let top = |i: usize| load_rows.iter().rev().find(|r| r.0 == i).map(|r| r.1.abs());
            let t: Option<Vec<f64>> = kept.iter().map(|&i| top(i)).collect();
            match t.filter(|t| t.windows(2).all(|w| w[1] > w[0]) && t.first().is_none_or(|&v| v > 0.0)) {
                Some(t) => (named(t), "applied displacement (m)"),
                None => (
                    named(kept.iter().map(|&i| i as f64 / frames.steps as f64).collect()),
                    "load fraction",
                ),
            }
        }
    }
}

/// The field data of a frame at the load point `row` of load.csv, with
/// the number of bonds detached (not broken by the criterion: no intact
/// triangle left around them, or cut at a hinge; marked damaged too).
fn frame_fields(
    control: Control,
    row: Option<&(usize, f64, f64, usize)>,
    detached: usize,
) -> Vec<(&'static str, f64)> {
    row.map_or_else(Vec::new, |&(i, top, react, broken)| {
        vec![
            (control_unit(control), i as f64),
            ("applied_displacement", top),
            ("reaction_force", react),
            ("broken_bonds", broken as f64),
            ("detached_bonds", detached as f64),
        ]
    })
}

fn control_unit(c: Control) -> &'static str {
    match c {
        Control::Steps => "step",
        Control::Events => "event",
    }
}

/// Equal load steps: at each, solve, break what the criterion says and
/// solve the same step again until nothing breaks. Returns the last
/// displacement and the last step.
#[allow(clippy::too_many_arguments)]
fn step_loop(
    world: &mpi::topology::SimpleCommunicator,
    setup: &mut Setup,
    staged: &mut Staged,
    spec: &FractureSpec,
    crack: &mut Crack,
    engine: &mut Engine,
    history: &mut History,
    fp: &str,
    dist: &mut Option<Dist>,
) -> Result<(Vec<[f64; 2]>, usize)> {
    let stage_at = stage_steps(spec.steps);
    let progress = Progress::new(setup.rank == 0, spec.steps, history.first);
    let mut u = vec![[0.0; 2]; setup.lattice.points.len()];
    let first = history.first;
    for step in first..=spec.steps {
        let lambda = step as f64 / spec.steps as f64;
        if step > first {
            engine.x.scale(step as f64 / (step - 1) as f64)?;
        }
        loop {
            u = engine.solve(setup, crack, lambda, spec.pc_reuse)?;
            let un = crack.normal_deformations(&setup.lattice, &u);
            let chosen = select(world, setup, crack, dist.as_ref(), &un, spec.policy);
            if chosen.is_empty() {
                break;
            }
            engine.break_bonds(setup, crack, spec, &chosen, &u, step, "step", dist.as_mut())?;
        }
        let (top, react) = engine.reaction(world, setup, &u)?;
        history.load_rows.push((step, top, react, crack.n_broken()));
        for &(pct, at) in &stage_at {
            if at == step {
                history
                    .stages
                    .push((pct, crack.order.iter().map(|&(_, b)| b).collect()));
            }
        }
        let frame = history.frames.take(step);
        let checkpoint = spec.checkpoint_every > 0 && step % spec.checkpoint_every == 0;
        let due = Due {
            step,
            frame,
            checkpoint,
        };
        write_step_files(world, staged, setup, crack, &u, history, fp, due, dist.as_ref())?;
        progress.update(step, crack.n_broken());
    }
    progress.finish();
    Ok((u, spec.steps))
}

/// Event by event (sequentially linear analysis): solve at the scene's
/// full load; the bond with the smallest ratio of limit to normal
/// deformation sets the load factor at which it, and nothing else, reaches
/// its limit; record the load point there, break it, and go on with the
/// damaged lattice. A factor above 1 (the next break needs more than the
/// scene's load) ends the run, with a last point at the full load. Each
/// event gives two load.csv rows at its displacement: the reaction before
/// and after the break (the saw tooth), so that the work done along the
/// path less the energy stored is what the breaks released. The solution
/// is linear in the load between breaks, so one solve per event serves:
/// everything is solved at the full load and scaled. Held dofs of floating
/// fragments are held in that unit field (they carry no load).
#[allow(clippy::too_many_arguments)]
fn event_loop(
    world: &mpi::topology::SimpleCommunicator,
    setup: &mut Setup,
    staged: &mut Staged,
    spec: &FractureSpec,
    crack: &mut Crack,
    engine: &mut Engine,
    history: &mut History,
    fp: &str,
    dist: &mut Option<Dist>,
) -> Result<(Vec<[f64; 2]>, usize)> {
    let most = if setup.distributed {
        setup.stats.n_bonds
    } else {
        setup.lattice.bonds.len()
    };
    let progress = EventProgress::new(setup.rank == 0, history.first);
    let mut event = history.first;
    let mut pending: Option<f64> = None;
    // After a restart, the last event's point after its break is still to
    // come (a checkpoint is written right after the break): its load
    // factor is that of the event's row.
    let mut resumed = history.first > 1 && history.load_rows.last().is_some();
    loop {
        let u1 = engine.solve(setup, crack, 1.0, spec.pc_reuse)?;
        let (top1, react1) = engine.reaction(world, setup, &u1)?;
        if std::mem::take(&mut resumed) {
            let r = history.load_rows[history.load_rows.len() - 1];
            pending = Some(if top1 != 0.0 { r.1 / top1 } else { 1.0 });
        }
        if let Some(l) = pending.take() {
            // The same displacement just after the last break.
            history
                .load_rows
                .push((event - 1, l * top1, l * react1, crack.n_broken()));
        }
        let un = crack.normal_deformations(&setup.lattice, &u1);
        let next = critical(world, setup, crack, dist.as_ref(), &un).filter(|&(_, l)| l <= 1.0);
        let Some((bond, l)) = next.filter(|_| event <= most) else {
            // Nothing breaks up to the full load: the last point is there,
            // numbered as the event that does not happen (N + 1 after N
            // events), and so is the last frame.
            history.load_rows.push((event, top1, react1, crack.n_broken()));
            let frame = spec.frames > 0;
            let due = Due {
                step: event,
                frame,
                checkpoint: false,
            };
            write_step_files(world, staged, setup, crack, &u1, history, fp, due, dist.as_ref())?;
            progress.finish(event - 1, crack.n_broken());
            return Ok((u1, event - 1));
        };
        history
            .load_rows
            .push((event, l * top1, l * react1, crack.n_broken()));
        engine.break_bonds(setup, crack, spec, &[bond], &u1, event, "event", dist.as_mut())?;
        pending = Some(l);
        let u: Vec<[f64; 2]> = u1.iter().map(|v| [l * v[0], l * v[1]]).collect();
        let frame = history.frames.take(event);
        let checkpoint = spec.checkpoint_every > 0 && event.is_multiple_of(spec.checkpoint_every);
        let due = Due {
            step: event,
            frame,
            checkpoint,
        };
        write_step_files(world, staged, setup, crack, &u, history, fp, due, dist.as_ref())?;
        progress.update(event, crack.n_broken(), l);
        event += 1;
    }
}

/// Which steps or events get a ParaView frame: at most `cap` of them,
/// spread evenly over the run.
/// - Steps: every `ceil(steps / cap)`-th step, and the last.
/// - Events, whose number is not known in advance: every `every`-th event,
///   `every` doubling whenever the next frame would pass the cap (the
///   frames at its odd multiples are then dropped); one place is kept for
///   the last frame, at the full load (event N + 1).
#[derive(Debug, Clone)]
struct Frames {
    control: Control,
    cap: usize,
    every: usize,
    /// The last step (steps).
    steps: usize,
    /// Frames at multiples of `every` so far (events).
    taken: usize,
    /// Frames written earlier and dropped since, to be removed.
    dropped: Vec<usize>,
}

impl Frames {
    fn new(control: Control, cap: usize, steps: usize) -> Frames {
        Frames {
            control,
            cap,
            every: match control {
                Control::Steps => steps.div_ceil(cap.max(1)).max(1),
                Control::Events => 1,
            },
            steps,
            taken: 0,
            dropped: Vec::new(),
        }
    }
    /// Whether step (or event) `i` gets a frame, computed in order.
    fn take(&mut self, i: usize) -> bool {
        match self.control {
            Control::Steps => self.keeps(i),
            Control::Events => {
                if self.cap < 2 || !i.is_multiple_of(self.every) {
                    return false;
                }
                self.taken += 1;
                if self.taken > self.cap - 1 {
                    let old = self.every;
                    self.every *= 2;
                    self.dropped.extend((1..=i / old).step_by(2).map(|k| k * old));
                    self.taken = i / self.every;
                }
                i.is_multiple_of(self.every)
            }
        }
    }
    /// Whether step (or event) `i` has a frame at the end of a run of
    /// `done` steps (events; the last frame is event `done + 1`).
    fn keeps_at_end(&self, i: usize, done: usize) -> bool {
        match self.control {
            Control::Steps => self.keeps(i),
            Control::Events => {
                self.cap >= 1
                    && (i == done + 1 || (self.cap >= 2 && i <= done && i.is_multiple_of(self.every)))
            }
        }
    }
    fn keeps(&self, i: usize) -> bool {
        self.cap > 0 && (i.is_multiple_of(self.every) || i == self.steps)
    }
}

/// Progress over the events on rank 0's stderr, with the elapsed time
/// and the rate: redrawn in place on a terminal, a line every 50 events
/// otherwise. (The number of events is not known in advance, so there is
/// no time left to show.)
struct EventProgress {
    on: bool,
    tty: bool,
    start: Instant,
    /// The first event this run computes (after a restart, not 1).
    first: usize,
}

impl EventProgress {
    fn new(on: bool, first: usize) -> EventProgress {
        EventProgress {
            on,
            tty: std::io::stderr().is_terminal(),
            start: Instant::now(),
            first,
        }
    }
    fn update(&self, event: usize, broken: usize, load: f64) {
        if !self.on {
            return;
        }
        let t = self.start.elapsed().as_secs_f64();
        let line = format!(
            "event {event}: load {:.1} % of the scene's, broken bonds {broken}, {:.2} events/s, elapsed {}",
            100.0 * load,
            (event + 1 - self.first) as f64 / t.max(1e-9),
            clock(t)
        );
        if self.tty {
            eprint!("\r{line}   ");
        } else if event.is_multiple_of(50) {
            eprintln!("{line}");
        }
    }
    fn finish(&self, events: usize, broken: usize) {
        if !self.on {
            return;
        }
        if self.tty {
            eprintln!();
        }
        eprintln!(
            "{events} events in {}, broken bonds {broken}: nothing more breaks up to the scene's full load",
            clock(self.start.elapsed().as_secs_f64())
        );
    }
}

/// Seconds as `12.3 s`, `4 min 05 s` or `2 h 03 min`.
fn clock(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, s as u64 % 60)
    } else {
        format!("{} h {:02} min", (s / 3600.0) as u64, (s as u64 % 3600) / 60)
    }
}

/// Subtracts the old and adds the new contribution of every changed bond
/// (on the rank that owns it), then re-assembles: same nonzero pattern, no
/// allocation.
fn update_in_place(setup: &Setup, k: &Mat, changes: &[Change]) -> Result<()> {
    let mut sink = PetscSink(k);
    for c in changes {
        if !assembly::is_owned(&setup.lattice, &setup.map, setup.rank, c.bond) {
            continue;
        }
        add_kernel(&c.old, &setup.map, setup.springs[c.bond], -1.0, &mut sink)?;
        if let Some(n) = &c.new {
            add_kernel(n, &setup.map, setup.springs[c.bond], 1.0, &mut sink)?;
        }
    }
    k.assemble()?;
    let (mallocs, _) = k.assembly_info()?;
    if mallocs > 0.0 {
        return Err(Error::Numerical(format!(
            "an in-place update needed {mallocs} mallocs (a bug)"
        )));
    }
    Ok(())
}

/// What the crack pictures of a distributed run are drawn from, gathered
/// to rank 0 (none above -csv_max_particles): every particle in id order
/// with its damage at each stage, and the broken bonds in break order.
struct Gathered {
    pictures: Option<Pictures>,
}

struct Pictures {
    points: Vec<[f64; 2]>,
    damage: Vec<Vec<f64>>,
    segments: Vec<([f64; 2], [f64; 2])>,
}

/// The run's totals over the whole lattice for summary.json.
struct Totals {
    energy: f64,
    umax: f64,
    broken_energy: f64,
    lim_min: f64,
    lim_max: f64,
    detached: usize,
    frozen: usize,
    held: usize,
}

impl Totals {
    /// From the whole lattice (replicated layout: rank 0's; the others'
    /// are not used), or each rank's own bonds and particles added over
    /// the ranks (distributed layout; collective there).
    fn of(
        world: &mpi::topology::SimpleCommunicator,
        setup: &Setup,
        crack: &Crack,
        u: &[[f64; 2]],
        dist: Option<&Dist>,
    ) -> Totals {
        use mpi::collective::SystemOperation;
        use mpi::traits::*;
        let strain =
            |b: usize| assembly::bond_state(&setup.lattice, b, setup.scene.model, setup.springs[b], u).energy;
        let at_limit = |b: usize| 0.5 * setup.springs[b].k_n * crack.strength[b].powi(2);
        let Some(d) = dist else {
            if setup.rank != 0 {
                return Totals {
                    energy: 0.0,
                    umax: 0.0,
                    broken_energy: 0.0,
                    lim_min: 0.0,
                    lim_max: 0.0,
                    detached: 0,
                    frozen: 0,
                    held: 0,
                };
            }
            let (lim_min, lim_max) = crack
                .strength
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |m, &g| {
                    (m.0.min(g), m.1.max(g))
                });
            return Totals {
                energy: crack_energy(setup, crack, u),
                umax: 0.0,
                broken_energy: crack.order.iter().map(|&(_, b)| at_limit(b as usize)).sum(),
                lim_min,
                lim_max,
                detached: crack.detached.len(),
                frozen: crack.frozen_particles(),
                held: crack.held.len(),
            };
        };
        let own: Vec<usize> = (0..setup.lattice.bonds.len())
            .filter(|&b| d.ids[b] != NONE)
            .collect();
        let sums = [
            own.iter()
                .filter(|&&b| !crack.broken[b])
                .map(|&b| strain(b))
                .sum::<f64>(),
            own.iter()
                .filter(|&&b| d.broken_at[b] != NONE)
                .map(|&b| at_limit(b))
                .sum(),
            crack
                .detached
                .iter()
                .filter(|&&(_, b)| d.ids[b as usize] != NONE)
                .count() as f64,
            crack
                .held
                .keys()
                .filter(|&&(p, c)| c == 0 && d.part.owns(p) && crack.held.contains_key(&(p, 1)))
                .count() as f64,
            crack.held.keys().filter(|&&(p, _)| d.part.owns(p)).count() as f64,
        ];
        let mut all = [0.0; 5];
        world.all_reduce_into(&sums[..], &mut all[..], SystemOperation::sum());
        let lim = own.iter().fold([f64::INFINITY, f64::INFINITY], |m, &b| {
            [m[0].min(crack.strength[b]), m[1].min(-crack.strength[b])]
        });
        let mut lim_all = [0.0; 2];
        world.all_reduce_into(&lim[..], &mut lim_all[..], SystemOperation::min());
        let umax = setup
            .owned_old
            .iter()
            .map(|&p| u[p as usize][0].hypot(u[p as usize][1]))
            .fold(0.0, f64::max);
        let mut umax_all = 0.0;
        world.all_reduce_into(&umax, &mut umax_all, SystemOperation::max());
        Totals {
            energy: all[0],
            umax: umax_all,
            broken_energy: all[1],
            lim_min: lim_all[0],
            lim_max: -lim_all[1],
            detached: all[2] as usize,
            frozen: all[3] as usize,
            held: all[4] as usize,
        }
    }
}

/// The outputs every rank of a distributed run writes or sends: its piece
/// of result.pvtu (its own bonds, broken ones marked, and particles), its
/// rows of particles.csv (streamed to rank 0), and, up to
/// -csv_max_particles, its particles' damage and its broken bonds for
/// rank 0's crack pictures. Returns what rank 0 draws them from.
/// Collective.
#[allow(clippy::too_many_arguments)]
fn part_outputs(
    world: &mpi::topology::SimpleCommunicator,
    staged: &mut Staged,
    setup: &Setup,
    crack: &Crack,
    u: &[[f64; 2]],
    stages: &[(u32, Vec<u32>)],
    d: &Dist,
    fields: &[(&'static str, f64)],
) -> Result<Option<Gathered>> {
    let names: Vec<String> = (0..setup.ranks).map(crate::report::piece_name).collect();
    let piece = crate::report::piece_name(setup.rank);
    agree(
        world,
        write_fracture_piece(
            staged,
            setup,
            crack,
            u,
            fields,
            d,
            &piece,
            ("result.pvtu", &names),
        ),
    )?;
    let n = setup.n_particles;
    let (csv, _) = crate::io::Formats::get().for_particles(n);
    if let Some(s) = &setup.row_stream {
        let (written, _) = crate::report::stream_rows(world, setup, u, staged, s);
        agree(world, written)?;
    } else if csv && setup.ranks == 1 {
        // One rank's part is the whole lattice.
        crate::io::write_points_csv(staged, "particles.csv", &setup.lattice.points, u, None)?;
    }
    if !csv {
        setup.say(&format!(
            "dlsm-petsc: {n} particles: more than -csv_max_particles {}, so no crack pictures (rank 0 would hold every particle for them)",
            crate::io::Formats::get().csv_max_particles
        ));
        return Ok((setup.rank == 0).then_some(Gathered { pictures: None }));
    }
    let l = &setup.lattice;
    let counts: Vec<u32> = stages.iter().map(|(_, b)| b.len() as u32).collect();
    let np = l.points.len();
    let mut all = vec![0u32; np];
    let mut cut = vec![vec![0u32; np]; counts.len()];
    for (b, bond) in l.bonds.iter().enumerate() {
        for p in [bond.i as usize, bond.j as usize] {
            all[p] += 1;
            for (k, &c) in counts.iter().enumerate() {
                if d.broken_at[b] < c {
                    cut[k][p] += 1;
                }
            }
        }
    }
    let width = 3 + counts.len();
    let mut mine: Vec<f64> = Vec::with_capacity(width * setup.owned_old.len());
    for &p in &setup.owned_old {
        let q = l.points[p as usize];
        mine.extend([f64::from(l.global_id(p)), q[0], q[1]]);
        for c in &cut {
            let a = all[p as usize];
            mine.push(if a == 0 {
                0.0
            } else {
                f64::from(c[p as usize]) / f64::from(a)
            });
        }
    }
    let mut broken: Vec<f64> = Vec::new();
    for (b, bond) in l.bonds.iter().enumerate() {
        if d.ids[b] != NONE && d.broken_at[b] != NONE {
            let (p, q) = (l.points[bond.i as usize], l.points[bond.j as usize]);
            broken.extend([f64::from(d.broken_at[b]), p[0], p[1], q[0], q[1]]);
        }
    }
    let rows = crate::comm::gather_to_zero(world, &mine);
    let segs = crate::comm::gather_to_zero(world, &broken);
    let (Some(rows), Some(segs)) = (rows, segs) else {
        return Ok(None);
    };
    let mut rows: Vec<&[f64]> = rows.chunks_exact(width).collect();
    rows.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut segs: Vec<&[f64]> = segs.chunks_exact(5).collect();
    segs.sort_by(|a, b| a[0].total_cmp(&b[0]));
    Ok(Some(Gathered {
        pictures: Some(Pictures {
            points: rows.iter().map(|r| [r[1], r[2]]).collect(),
            damage: (0..counts.len())
                .map(|k| rows.iter().map(|r| r[3 + k]).collect())
                .collect(),
            segments: segs.iter().map(|s| ([s[1], s[2]], [s[3], s[4]])).collect(),
        }),
    }))
}

/// This rank's piece `piece` of a distributed fracture run's result or
/// frame: its own bonds (broken ones marked, with no force) and their
/// particles (the own ones' damage over all their bonds), with the load
/// point `fields` as field data; rank 0 writes the .pvtu `pvtu` naming
/// `pieces`.
#[allow(clippy::too_many_arguments)]
fn write_fracture_piece(
    staged: &mut Staged,
    setup: &Setup,
    crack: &Crack,
    u: &[[f64; 2]],
    fields: &[(&'static str, f64)],
    d: &Dist,
    piece: &str,
    (pvtu, pieces): (&str, &[String]),
) -> Result<()> {
    let l = &setup.lattice;
    let own = (0..l.bonds.len()).filter(|&b| d.ids[b] != NONE);
    let (ids, ghosts, cells) = crate::report::piece_cells(setup, own, Some(&crack.broken), |b| {
        if crack.broken[b] {
            (0.0, 0.0)
        } else {
            let s = assembly::bond_state(l, b, setup.scene.model, setup.springs[b], u);
            (s.normal_force, s.shear_force)
        }
    });
    // A particle's damage over all its bonds (its owner holds them all;
    // the piece holds only the own ones).
    let pairs: Vec<[u32; 2]> = l.bonds.iter().map(|b| [b.i, b.j]).collect();
    let all = crate::post::particle_damage(l.points.len(), &pairs, &crack.broken);
    let damage: Vec<f64> = ids.iter().map(|&p| all[p as usize]).collect();
    let mut arrays = LatticeArrays::new(setup, u, ids, ghosts, cells, Some(&crack.triangle_intact));
    arrays.particle_damage = Some(damage);
    arrays.field_data = fields.to_vec();
    let grid = arrays.grid();
    let z = Compression::default();
    staged.write(piece, |w| write_grid(w, &grid, z))?;
    if setup.rank == 0 {
        staged.write(pvtu, |w| crate::io::vtk::write_pvtu(w, pieces, &grid, z))?;
    }
    Ok(())
}

/// Strain energy of the intact bonds.
fn crack_energy(setup: &Setup, crack: &Crack, u: &[[f64; 2]]) -> f64 {
    (0..setup.lattice.bonds.len())
        .filter(|&b| !crack.broken[b])
        .map(|b| assembly::bond_state(&setup.lattice, b, setup.scene.model, setup.springs[b], u).energy)
        .sum()
}

/// Writes the whole lattice under `u` as one ParaView frame (zlib
/// compressed), with `fields` (the load point) as field data: bonds with
/// their damage (0 intact, 1 broken) and forces, particles with their
/// damage (fraction of their bonds broken), strain and stress.
fn write_frame(
    w: &mut dyn Write,
    setup: &Setup,
    crack: &Crack,
    u: &[[f64; 2]],
    fields: &[(&'static str, f64)],
) -> std::io::Result<()> {
    let l = &setup.lattice;
    let nb = l.bonds.len();
    let (mut normal, mut shear) = (Vec::with_capacity(nb), Vec::with_capacity(nb));
    for bnd in 0..nb {
        if crack.broken[bnd] {
            normal.push(0.0);
            shear.push(0.0);
            continue;
        }
        let s = assembly::bond_state(l, bnd, setup.scene.model, setup.springs[bnd], u);
        normal.push(s.normal_force);
        shear.push(s.shear_force);
    }
    let cells = BondCells {
        pairs: l.bonds.iter().map(|b| [b.i, b.j]).collect(),
        bond_type: l.bonds.iter().map(|b| if b.is_type2() { 2 } else { 1 }).collect(),
        normal_force: normal,
        shear_force: shear,
        broken: Some(crack.broken.clone()),
    };
    let ids: Vec<u32> = (0..l.points.len() as u32).collect();
    let mut arrays = LatticeArrays::new(setup, u, ids, 0, cells, Some(&crack.triangle_intact));
    arrays.field_data = fields.to_vec();
    write_grid(w, &arrays.grid(), Compression::default())
}

#[allow(clippy::too_many_arguments)]
fn write_results(
    staged: &mut Staged,
    setup: &Setup,
    spec: &FractureSpec,
    crack: &Crack,
    u: &[[f64; 2]],
    load_rows: &[(usize, f64, f64, usize)],
    stages: &[(u32, Vec<u32>)],
    frames: &Frames,
    done: usize,
    part: Option<&Gathered>,
) -> Result<&'static str> {
    staged.write("load.csv", |w| {
        writeln!(
            w,
            "{},top_displacement,reaction_force,broken_bonds",
            control_unit(spec.control)
        )?;
        for r in load_rows {
            writeln!(w, "{},{},{},{}", r.0, r.1, r.2, r.3)?;
        }
        Ok(())
    })?;
    let xy: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
        .chain(load_rows.iter().map(|r| (r.1, r.2)))
        .collect();
    let label = match spec.stencils {
        StencilUpdate::Crack => "crack stencils",
        StencilUpdate::Delete => "delete bond only",
    };
    staged.write("load_displacement.png", |w| {
        line_plot(
            w,
            Format::Png,
            "Load–displacement",
            "top displacement (m)",
            "reaction (MN)",
            &[Series { label, xy: &xy }],
        )
    })?;
    let l = &setup.lattice;
    let pairs: Vec<[u32; 2]> = if part.is_some() {
        Vec::new()
    } else {
        l.bonds.iter().map(|b| [b.i, b.j]).collect()
    };
    let outline = match &setup.scene.geometry {
        crate::scene::Geometry::Generated(d) => Some(d.outline()),
        crate::scene::Geometry::Mesh(_) => None,
    };
    let pictures = part.map_or(Some(()), |g| g.pictures.as_ref().map(|_| ()));
    for (k, (pct, bonds)) in stages.iter().enumerate().filter(|_| pictures.is_some()) {
        let segs: Vec<([f64; 2], [f64; 2])> = match part.and_then(|g| g.pictures.as_ref()) {
            Some(g) => g.segments[..bonds.len()].to_vec(),
            None => bonds
                .iter()
                .map(|&b| {
                    (
                        l.points[l.bonds[b as usize].i as usize],
                        l.points[l.bonds[b as usize].j as usize],
                    )
                })
                .collect(),
        };
        // The load row of the stage: its step, or the event of its last break.
        let at = match spec.control {
            Control::Steps => (*pct as usize * spec.steps).div_ceil(100).max(1),
            Control::Events => bonds
                .last()
                .and_then(|&b| crack.order.iter().find(|o| o.1 == b))
                .map_or(0, |o| o.0),
        };
        let top = load_rows.iter().find(|r| r.0 == at).map_or(String::new(), |r| {
            format!("top displacement {} m, ", crate::io::plot::short_number(r.1))
        });
        let title = match spec.control {
            Control::Steps => format!("{pct} % of the load: {top}{} broken bonds", bonds.len()),
            Control::Events => format!(
                "{pct} % of the breaks (event {at}): {top}{} broken bonds",
                bonds.len()
            ),
        };
        let (points, dmg) = match part.and_then(|g| g.pictures.as_ref()) {
            Some(g) => (&g.points[..], g.damage[k].clone()),
            None => (&l.points[..], damage(l.points.len(), &pairs, bonds)),
        };
        let picture = CrackPicture {
            title: &title,
            points,
            colour: ColourBy::Damage(&dmg),
            broken: &segs,
            outline: outline.as_ref(),
        };
        staged.write(&format!("crack_{pct:03}.png"), |w| {
            crack_picture(w, Format::Png, &picture)
        })?;
    }
    // The ParaView series lists the frames kept (written by this run or,
    // after a restart, by the run that was stopped); a frame the thinning
    // dropped but a stopped run left behind is removed (in the distributed
    // layout, a frame is a .pvtu with its ranks' pieces beside it).
    let (listed, time_is) = pvd_frames(spec.control, frames, load_rows, done, part.is_some(), |name| {
        staged.work_dir().join(name).is_file()
    });
    if let Ok(rd) = std::fs::read_dir(staged.work_dir().join("frames")) {
        for e in rd.flatten() {
            let name = format!("frames/{}", e.file_name().to_string_lossy());
            let frame_of_piece = name
                .rsplit_once('_')
                .map(|(stem, _)| format!("{stem}.pvtu"))
                .unwrap_or_default();
            if !listed.iter().any(|(_, f)| *f == name || *f == frame_of_piece) {
                staged.remove(&name)?;
            }
        }
    }
    staged.write("fracture.pvd", |w| write_pvd(w, &listed))?;
    if part.is_some() {
        // A rank's part: result.pvtu and particles.csv are written by
        // every rank (part_outputs).
        return Ok(time_is);
    }
    let fields = frame_fields(spec.control, load_rows.last(), crack.detached.len());
    staged.write("result.vtu", |w| write_frame(w, setup, crack, u, &fields))?;
    crate::io::write_points_csv(staged, "particles.csv", &l.points, u, None)?;
    Ok(time_is)
}

/// Progress over the load steps on rank 0's stderr: a bar with the rate,
/// the elapsed time and the time left (from the rate of the steps this
/// run computed), redrawn in place on a terminal, a line every 10 %
/// otherwise.
struct Progress {
    on: bool,
    tty: bool,
    steps: usize,
    first: usize,
    start: Instant,
}

impl Progress {
    fn new(on: bool, steps: usize, first: usize) -> Progress {
        Progress {
            on,
            tty: std::io::stderr().is_terminal(),
            steps,
            first,
            start: Instant::now(),
        }
    }
    fn update(&self, step: usize, broken: usize) {
        if !self.on {
            return;
        }
        let width = 30;
        let done = step * width / self.steps;
        let bar: String = (0..width).map(|i| if i < done { '#' } else { '.' }).collect();
        let t = self.start.elapsed().as_secs_f64();
        let rate = (step + 1 - self.first) as f64 / t.max(1e-9);
        let line = format!(
            "[{bar}] step {step}/{} broken bonds {broken}, {rate:.2} steps/s, elapsed {}, left {}",
            self.steps,
            clock(t),
            clock((self.steps - step) as f64 / rate)
        );
        if self.tty {
            eprint!("\r{line}   ");
        } else if (step * 10) % self.steps < 10 || step == self.steps {
            eprintln!("{line}");
        }
    }
    fn finish(&self) {
        if self.on && self.tty {
            eprintln!();
        }
    }
}

/// The ParaView frame of load step (or event) `i`, relative to the
/// result directory.
fn frame_name(control: Control, i: usize, part: bool) -> String {
    let ext = if part { "pvtu" } else { "vtu" };
    format!("frames/{}_{i:06}.{ext}", control_unit(control))
}

/// Rank `r`'s piece of a frame's .pvtu in the distributed layout.
fn frame_piece(control: Control, i: usize, r: usize) -> String {
    format!("frames/{}_{i:06}_{r}.vtu", control_unit(control))
}
