//! The fracture runner: ramp the prescribed loads in equal steps; at each
//! step solve, break what the criterion says, update the matrix in place,
//! take floating fragments out, and solve the same step again until no bond
//! breaks. Then record the step (load.csv), and now and then a frame, a
//! stage picture and a checkpoint.

use super::crack::{Change, Checkpoint, Crack, EventKind};
use crate::assembly::{self, add_kernel};
use crate::comm::agree;
use crate::error::{Error, Result};
use crate::io::plot::{crack_picture, line_plot, Series};
use crate::io::vtk::{write_pvd, write_vtu, VtuData};
use crate::io::{fnv1a, Staged, FNV1A_START};
use crate::petsc::Mat;
use crate::problem::{mean_diagonal, PetscSink, Setup};
use crate::report::{material_text, solve_line, summary_json};
use crate::scene::{BreakPolicy, Criterion, FractureSpec, StencilUpdate};
use crate::solver::{LinearSolver, SolveInfo, Strategy};
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::time::Instant;

/// Checkpoint format version.
const CHECKPOINT_VERSION: u32 = 3;
/// Loading stages (percent of the final displacement) with crack pictures.
const STAGES: [u32; 4] = [25, 50, 75, 100];
/// At most this many ParaView frames per run.
const MAX_FRAMES: usize = 50;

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
        f.pc_reuse = 0;
        f.full_reassembly = false;
    }
    let mut text = format!("{resolved:?}");
    for name in [
        "-ksp_type",
        "-pc_type",
        "-ksp_rtol",
        "-ksp_atol",
        "-pc_factor_mat_solver_type",
    ] {
        if let Ok(Some(v)) = crate::petsc::Options::string(name) {
            text.push_str(&format!(" {name}={v}"));
        }
    }
    format!(
        "case={} model={} particles={} bonds={} E={:e} nu={} plane={} h={} structure={} seed={} criterion={:?} steps={} scene-hash={:016x}",
        s.name,
        s.model.name(),
        setup.lattice.points.len(),
        setup.lattice.bonds.len(),
        s.e,
        s.nu,
        s.plane.name(),
        s.h,
        s.structure.name(),
        s.seed,
        spec.criterion,
        spec.steps,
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
    let mut crack = Crack::new(
        &setup.lattice,
        &spec,
        model,
        &setup.springs,
        setup.scene.thickness,
    );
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
    let mut load_rows: Vec<(usize, f64, f64, usize)> = Vec::new();
    let mut stages: Vec<(u32, Vec<u32>)> = Vec::new();
    let mut first = 1;
    if let Some(dir) = setup.restart.clone() {
        let cp = crate::comm::agree(world, read_checkpoint(staged.work_dir()))?;
        if cp.fingerprint != fp {
            return Err(Error::Input(format!(
                "{}: the checkpoint was written by a different run:\n  checkpoint: {}\n  this run:   {fp}",
                staged.work_dir().join(crate::io::CHECKPOINT).display(),
                cp.fingerprint
            )));
        }
        cp.validate(&crack, &setup.lattice, spec.steps, &stage_steps(spec.steps))
            .map_err(|m| Error::Input(format!("{}: {m}", dir.join("checkpoint.json").display())))?;
        crack.strength = cp.strength.clone();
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
        load_rows = cp.load.clone();
        stages = cp.stages.clone();
        first = cp.step + 1;
        setup.say(&format!(
            "dlsm-petsc: restart from {} after step {} ({} broken bonds)",
            dir.display(),
            cp.step,
            cp.order.len()
        ));
    }

    // Assembly of the unconstrained stiffness K (kept; each solve copies it).
    let t = Instant::now();
    let log = crate::petsc::LogStage::push("assembly")?;
    let mut k = setup.stiffness(Some(&crack.broken))?;
    let (mallocs, nonzeros) = k.assembly_info()?;
    let mut a = k.duplicate()?;
    let b = setup.vector()?;
    let x = setup.vector()?;
    let ky = setup.vector()?;
    let coords = setup.coordinates()?;
    let diag = mean_diagonal(&k, &b)?;
    drop(log);
    let t_assembly = t.elapsed().as_secs_f64();
    setup.times.push(("assembly", t_assembly));

    let strategy = Strategy::for_springs(setup.weakest_springs());
    let mut solver = LinearSolver::new(&a, &coords, strategy, setup.scene.rtol)?;
    let iterative = solver.is_iterative()?;
    // Each solve starts from the last one: after a break the field changes
    // near the crack only, and at a new step, loaded in proportion, the
    // last field scaled to the new load (below) already solves it unless
    // fragments are held.
    if iterative {
        solver.initial_guess_nonzero(true)?;
    }
    let part = setup.lattice.parts[&spec.load_part].nodes.clone();
    let frame_every = spec.steps.div_ceil(MAX_FRAMES).max(1);
    let stage_at = stage_steps(spec.steps);
    if setup.rank == 0 {
        // Frames after the checkpoint that a stopped run wrote are its, not ours.
        for step in first..=spec.steps {
            let _ = std::fs::remove_file(staged.work_dir().join(frame_name(step)));
        }
    }
    let mut costs = Costs::default();
    let mut since_build = usize::MAX;
    let mut fresh_its = 0usize;
    let mut last: Option<SolveInfo> = None;
    let mut u = vec![[0.0; 2]; setup.lattice.points.len()];
    let progress = Progress::new(setup.rank == 0, spec.steps);
    let t_loop = Instant::now();
    let log = crate::petsc::LogStage::push("solve")?;

    for step in first..=spec.steps {
        let lambda = step as f64 / spec.steps as f64;
        if step > first {
            x.scale(step as f64 / (step - 1) as f64)?;
        }
        loop {
            let held = crack.held_dofs();
            let t = Instant::now();
            setup.system(&k, &a, &b, lambda, &held, diag)?;
            costs.t_system += t.elapsed().as_secs_f64();
            // Preconditioner reuse: keep it for at most pc_reuse solves, and
            // rebuild as soon as the iterations grow past twice a fresh build's.
            let reuse = iterative
                && since_build < spec.pc_reuse
                && last
                    .as_ref()
                    .is_none_or(|l| (l.iterations as usize) <= 2 * fresh_its.max(1));
            solver.reuse_preconditioner(reuse)?;
            let t = Instant::now();
            let info = match solver.solve(&a, &b, &x) {
                Ok(i) => i,
                Err(Error::Numerical(_)) if reuse => {
                    // A stale preconditioner may fail where a fresh one works.
                    solver.reuse_preconditioner(false)?;
                    since_build = 0;
                    solver.solve(&a, &b, &x)?
                }
                Err(e) => return Err(e),
            };
            costs.t_solve += t.elapsed().as_secs_f64();
            crate::solver::check_definite(&info, &material_text(&setup))?;
            if reuse {
                since_build += 1;
            } else {
                since_build = 1;
                fresh_its = info.iterations as usize;
                costs.pc_builds += 1;
            }
            costs.solves += 1;
            costs.iterations += info.iterations.max(0) as usize;
            last = Some(info);
            u = setup.to_particles(&x.gather_to_all()?);
            let un = crack.normal_deformations(&setup.lattice, &u);
            let chosen = crack.select(&un, spec.policy);
            if chosen.is_empty() {
                break;
            }
            let t = Instant::now();
            let mut changes: Vec<Change> = Vec::new();
            for bnd in chosen {
                // An earlier break in this round may have detached it.
                if !crack.broken[bnd] {
                    changes.extend(crack.break_bond(&mut setup.lattice, bnd, step));
                }
            }
            // Keep the system solvable (floating or dangling bodies, free
            // modes); its detachments join the breaks in one matrix update.
            let (events, more) = crack.stabilise(&mut setup.lattice, &setup.loading.constraints, &u, step);
            changes.extend(more);
            if spec.full_reassembly {
                // The comparison baseline: build K, the system matrix and the
                // solver from scratch.
                k = setup.stiffness(Some(&crack.broken))?;
                a = k.duplicate()?;
                solver = LinearSolver::new(&a, &coords, strategy, setup.scene.rtol)?;
                if iterative {
                    solver.initial_guess_nonzero(true)?;
                }
                since_build = usize::MAX;
            } else {
                update_in_place(&setup, &k, &changes)?;
            }
            costs.t_update += t.elapsed().as_secs_f64();
            costs.updates += 1;
            for e in events {
                let what = match e.what {
                    EventKind::Floating => {
                        "lost every path to a support: taken out of the solve, held at their last displacement"
                    }
                    EventKind::Dangling => "hang from the rest by one particle: held, and cut off at that particle",
                    EventKind::Pinned => "pinned in one dof: the crack left their body a free rigid-body mode",
                };
                setup.say(&format!(
                    "dlsm-petsc: step {step}: {} particle(s) (e.g. {}) {what}",
                    e.particles.len(),
                    e.particles[0]
                ));
            }
        }
        // Reaction on the load part: (K u) summed over its particles.
        k.mult(&x, &ky)?;
        let kys = ky.gather_to_all()?;
        let react: f64 = part
            .iter()
            .map(|&p| kys[2 * setup.map.new_of_old[p as usize] as usize + 1])
            .sum();
        let top = part.iter().map(|&p| u[p as usize][1]).sum::<f64>() / part.len() as f64;
        load_rows.push((step, top, react, crack.n_broken()));
        for &(pct, at) in &stage_at {
            if at == step {
                stages.push((pct, crack.order.iter().map(|&(_, b)| b).collect()));
            }
        }
        // Rank 0's files of this step (a frame, a checkpoint), agreed before
        // the next step's collectives.
        let frame = step % frame_every == 0 || step == spec.steps;
        let checkpoint = spec.checkpoint_every > 0 && step % spec.checkpoint_every == 0;
        if frame || checkpoint {
            let written = if setup.rank != 0 {
                Ok(())
            } else {
                let r = if frame {
                    staged.write(&frame_name(step), |w| write_frame(w, &setup, &crack, &u))
                } else {
                    Ok(())
                };
                r.and_then(|()| {
                    if !checkpoint {
                        return Ok(());
                    }
                    staged.write_checkpoint(&Checkpoint {
                        version: CHECKPOINT_VERSION,
                        case: setup.scene.name.clone(),
                        fingerprint: fp.clone(),
                        step,
                        order: crack.order.clone(),
                        strength: crack.strength.clone(),
                        held: crack.held_dofs(),
                        detached: crack.detached.clone(),
                        load: load_rows.clone(),
                        stages: stages.clone(),
                    })
                })
            };
            agree(world, written)?;
        }
        progress.update(step, crack.n_broken());
    }
    drop(log);
    costs.t_steps = t_loop.elapsed().as_secs_f64();
    progress.finish();
    setup.times.push(("solve", costs.t_steps));
    let info = last
        .clone()
        .ok_or_else(|| Error::Input("nothing to do: the checkpoint is already at the last step".into()))?;
    setup.say(&solve_line(&info));

    if setup.rank != 0 {
        staged.release();
        return Ok(());
    }
    let t = Instant::now();
    write_results(&mut staged, &setup, &spec, &crack, &u, &load_rows, &stages)?;
    setup.times.push(("output", t.elapsed().as_secs_f64()));
    setup.times.push(("total", setup.t_total.elapsed().as_secs_f64()));
    let energy = crack_energy(&setup, &crack, &u);
    let stats = setup.lattice.stats();
    let mut summary = summary_json(&setup, &info, energy, &u, mallocs, nonzeros, &stats);
    let (peak_i, peak) = load_rows
        .iter()
        .enumerate()
        .map(|(i, r)| (i, r.2))
        .fold((0, f64::NEG_INFINITY), |m, v| if v.1 > m.1 { v } else { m });
    let steps_run = spec.steps + 1 - first;
    let resolves = costs.solves.saturating_sub(steps_run);
    let (criterion, gamma_t, g_f) = match spec.criterion {
        Criterion::Stretch(g) => ("stretch", Some(g), None),
        Criterion::Energy(g) => ("energy", None, Some(g)),
    };
    let (work, dissipated) = super::crack::energy_balance(&load_rows);
    let broken_energy: f64 = crack
        .order
        .iter()
        .map(|&(_, b)| 0.5 * setup.springs[b as usize].k_n * crack.strength[b as usize].powi(2))
        .sum();
    let (lim_min, lim_max) = crack
        .strength
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |m, &g| {
            (m.0.min(g), m.1.max(g))
        });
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
        "steps": spec.steps,
        "first_step": first,
        "policy": match spec.policy { BreakPolicy::MostOverloaded => "most_overloaded", BreakPolicy::All => "all" },
        "stencils": match spec.stencils { StencilUpdate::Crack => "crack", StencilUpdate::Delete => "delete" },
        "weibull_modulus": spec.weibull.map(|w| w.modulus),
        "weibull_seed": spec.weibull.map(|w| w.seed),
        "load_part": spec.load_part,
        "broken_bonds": crack.n_broken(),
        "detached_bonds": crack.detached.len(),
        "broken_order": crack.order.iter().map(|&(s, b)| [s as u64, b as u64]).collect::<Vec<_>>(),
        "frozen_particles": crack.frozen_particles(),
        "held_dofs": crack.held.len(),
        "peak_reaction": peak,
        "displacement_at_peak": load_rows.get(peak_i).map(|r| r.1),
        "final_reaction": load_rows.last().map(|r| r.2),
        "stages": stages.iter().map(|(p, bonds)| {
            let at = stage_at.iter().find(|s| s.0 == *p).map(|s| s.1).unwrap_or(0);
            serde_json::json!({"percent": p, "step": at, "broken_bonds": bonds.len()})
        }).collect::<Vec<_>>(),
        "solves": costs.solves,
        "resolves": resolves,
        "iterations_total": costs.iterations,
        "pc_builds": costs.pc_builds,
        "full_reassembly": spec.full_reassembly,
        "seconds_initial_assembly": t_assembly,
        "seconds_per_step": costs.t_steps / steps_run.max(1) as f64,
        "seconds_per_solve": costs.t_solve / costs.solves.max(1) as f64,
        "seconds_per_system_copy": costs.t_system / costs.solves.max(1) as f64,
        "seconds_per_update": if costs.updates > 0 { costs.t_update / costs.updates as f64 } else { 0.0 },
        "seconds_per_resolve": if costs.updates > 0 {
            (costs.t_update + costs.t_solve * resolves as f64 / costs.solves.max(1) as f64) / costs.updates as f64
        } else { 0.0 },
    });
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

/// Strain energy of the intact bonds.
fn crack_energy(setup: &Setup, crack: &Crack, u: &[[f64; 2]]) -> f64 {
    (0..setup.lattice.bonds.len())
        .filter(|&b| !crack.broken[b])
        .map(|b| assembly::bond_state(&setup.lattice, b, setup.scene.model, setup.springs[b], u).energy)
        .sum()
}

fn write_frame(w: &mut dyn Write, setup: &Setup, crack: &Crack, u: &[[f64; 2]]) -> std::io::Result<()> {
    let l = &setup.lattice;
    let nb = l.bonds.len();
    let (mut normal, mut shear, mut damage) = (
        Vec::with_capacity(nb),
        Vec::with_capacity(nb),
        Vec::with_capacity(nb),
    );
    for bnd in 0..nb {
        if crack.broken[bnd] {
            normal.push(0.0);
            shear.push(0.0);
            damage.push(1.0);
            continue;
        }
        let s = assembly::bond_state(l, bnd, setup.scene.model, setup.springs[bnd], u);
        normal.push(s.normal_force);
        shear.push(s.shear_force);
        damage.push(0.0);
    }
    let pairs: Vec<[u32; 2]> = l.bonds.iter().map(|b| [b.i, b.j]).collect();
    let types: Vec<u8> = l.bonds.iter().map(|b| if b.is_type2() { 2 } else { 1 }).collect();
    write_vtu(
        w,
        &VtuData {
            points: &l.points,
            displacement: u,
            bonds: &pairs,
            bond_type: &types,
            normal_force: &normal,
            shear_force: &shear,
            damage: Some(&damage),
        },
    )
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
) -> Result<()> {
    staged.write("load.csv", |w| {
        writeln!(w, "step,top_displacement,reaction_force,broken_bonds")?;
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
            "LOAD - DISPLACEMENT",
            "TOP DISPLACEMENT (M)",
            "REACTION (MN)",
            &[Series { label, xy: &xy }],
        )
    })?;
    let l = &setup.lattice;
    for (pct, bonds) in stages {
        let segs: Vec<([f64; 2], [f64; 2])> = bonds
            .iter()
            .map(|&b| {
                (
                    l.points[l.bonds[b as usize].i as usize],
                    l.points[l.bonds[b as usize].j as usize],
                )
            })
            .collect();
        let title = format!("{pct}% OF FINAL DISPLACEMENT: {} BROKEN BONDS", bonds.len());
        staged.write(&format!("crack_{pct:03}.png"), |w| {
            crack_picture(w, &title, &l.points, &segs)
        })?;
    }
    // The ParaView series lists every frame written (by this run or, after
    // a restart, by the run that was stopped).
    let mut frames: Vec<(f64, String)> = Vec::new();
    for step in 1..=spec.steps {
        let name = frame_name(step);
        if staged.work_dir().join(&name).is_file() {
            frames.push((step as f64 / spec.steps as f64, name));
        }
    }
    staged.write("fracture.pvd", |w| write_pvd(w, &frames))?;
    staged.write("result.vtu", |w| write_frame(w, setup, crack, u))?;
    crate::io::write_points_csv(staged, "particles.csv", &l.points, u, None)?;
    Ok(())
}

/// Progress over the load steps on rank 0's stderr: a bar redrawn in place
/// on a terminal, a line every 10 % otherwise.
struct Progress {
    on: bool,
    tty: bool,
    steps: usize,
}

impl Progress {
    fn new(on: bool, steps: usize) -> Progress {
        Progress {
            on,
            tty: std::io::stderr().is_terminal(),
            steps,
        }
    }
    fn update(&self, step: usize, broken: usize) {
        if !self.on {
            return;
        }
        let width = 40;
        let done = step * width / self.steps;
        let bar: String = (0..width).map(|i| if i < done { '#' } else { '.' }).collect();
        if self.tty {
            eprint!("\r[{bar}] step {step}/{} broken bonds {broken}", self.steps);
        } else if (step * 10) % self.steps < 10 || step == self.steps {
            eprintln!("[{bar}] step {step}/{} broken bonds {broken}", self.steps);
        }
    }
    fn finish(&self) {
        if self.on && self.tty {
            eprintln!();
        }
    }
}

/// The ParaView frame of load step `step`, relative to the result directory.
fn frame_name(step: usize) -> String {
    format!("frames/step_{step:06}.vtu")
}
