//! The run, in order: set-up, lattice, partition, assembly, solve, output.

use crate::assembly::{self, bond_kernel, MatrixSink};
use crate::bc;
use crate::error::{Error, Result};
use crate::io::vtk::{write_vtu, VtuData};
use crate::io::Staged;
use crate::lattice::{gmsh, Lattice};
use crate::options::{self, Settings};
use crate::partition::{self, DofMap};
use crate::petsc::{self, Mat, Options, PVec, Petsc};
use crate::physics::{springs, Springs};
use crate::scene::{self, Geometry, Scene};
use crate::solver::{self, SolveInfo, Strategy};
use mpi::traits::*;
use std::path::PathBuf;
use std::time::Instant;

/// Everything one run knows about itself: the inputs and where each stage
/// got to. Collected into summary.json.
struct Run {
    rank: usize,
    ranks: usize,
    times: Vec<(&'static str, f64)>,
}

impl Run {
    fn say(&self, msg: &str) {
        if self.rank == 0 {
            println!("{msg}");
        }
    }
}

/// PETSc's Mat as an assembly target.
struct PetscSink<'a>(&'a Mat);

impl MatrixSink for PetscSink<'_> {
    type Error = petsc::PetscError;
    fn add_block(&mut self, dofs: &[i32], values: &[f64]) -> std::result::Result<(), Self::Error> {
        self.0.add_values(dofs, dofs, values)
    }
}

/// Runs the program on `args` (argv); returns the exit code. Only rank 0
/// prints.
pub fn main_with_args(args: Vec<String>) -> i32 {
    let Some(universe) = mpi::initialize() else {
        eprintln!("dlsm-petsc: error: MPI was already initialised");
        return 4;
    };
    let world = universe.world();
    let rank = world.rank() as usize;
    let ranks = world.size() as usize;
    let code = match Petsc::init(&args, &options::help_text()) {
        Err(e) => {
            eprintln!("dlsm-petsc: error: {e}");
            4
        }
        Ok(petsc) => {
            let r = run(&world, rank, ranks);
            let code = match r {
                Ok(()) => 0,
                Err(e) => {
                    if rank == 0 {
                        eprintln!("dlsm-petsc: error: {e}");
                    }
                    e.exit_code()
                }
            };
            drop(petsc);
            code
        }
    };
    drop(universe);
    code
}

fn run(world: &mpi::topology::SimpleCommunicator, rank: usize, ranks: usize) -> Result<()> {
    let t_total = Instant::now();
    let mut run = Run {
        rank,
        ranks,
        times: Vec::new(),
    };
    // -help: PETSc prints our help text (given to PetscInitialize) and then
    // each object's options as they are set from the database.
    let settings: Settings = options::read()?;
    let path = scene::resolve_case(&settings.case)?;
    let scene = scene::load(&path, &settings.overrides)?;
    let out_dir = settings
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    // Check the output directory before any work is done.
    let staged = if rank == 0 {
        Some(Staged::new(&out_dir)?)
    } else {
        None
    };

    // Lattice: every rank builds the same lattice (deterministic for a seed).
    let t = Instant::now();
    let lattice = build_lattice(&scene)?;
    let loading = bc::loading(&lattice, &scene.bcs, scene.h).map_err(|e| in_file(&scene, e))?;
    for l in &scene.lines {
        if !lattice.parts.contains_key(&l.on) {
            return Err(Error::Input(format!(
                "{}: output line '{}': no boundary part '{}'",
                scene.source.display(),
                l.name,
                l.on
            )));
        }
    }
    run.times.push(("lattice", t.elapsed().as_secs_f64()));
    let (n1, n2) = lattice.bond_type_counts();
    run.say(&format!(
        "dlsm-petsc: case {} ({}), model {}, {} particles, {} bonds ({} type-I, {} type-II), {} ranks",
        scene.name,
        scene.source.display(),
        scene.model.name(),
        lattice.points.len(),
        lattice.bonds.len(),
        n1,
        n2,
        ranks
    ));

    // Partition on rank 0, broadcast.
    let t = Instant::now();
    let mut parts = if rank == 0 {
        partition::partition(lattice.points.len(), &lattice.bonds, ranks)?
    } else {
        vec![0i32; lattice.points.len()]
    };
    world.process_at_rank(0).broadcast_into(&mut parts[..]);
    let map = DofMap::from_parts(&parts, ranks);
    run.times.push(("partition", t.elapsed().as_secs_f64()));

    // Springs from the lattice (Eq. 29 alpha, Eq. 27/28).
    let alpha = springs::alpha(lattice.sum_l2(), lattice.area, scene.thickness);
    let sp = springs::spring_constants(scene.e, scene.nu, scene.plane, alpha);

    // Assembly.
    let t = Instant::now();
    let own = map.owned(rank);
    let n_own = (own.end - own.start) as usize;
    let (d_nnz, o_nnz) = assembly::preallocation(&lattice, &map, rank, scene.model);
    let a = Mat::aij_preallocated(2 * n_own, 2, &d_nnz, &o_nnz)?;
    assembly::assemble(&lattice, &map, rank, scene.model, sp, &mut PetscSink(&a))?;
    a.assemble()?;
    let (mallocs, nonzeros) = a.assembly_info()?;
    if mallocs > 0.0 {
        return Err(Error::Numerical(format!(
            "assembly needed {mallocs} mallocs: the preallocation is wrong (a bug)"
        )));
    }
    let b = PVec::mpi(2 * n_own, 2)?;
    let x0 = b.duplicate()?;
    let coords = b.duplicate()?;
    let owned_old: Vec<u32> = own.clone().map(|p| map.old_of_new[p as usize]).collect();
    b.write(|s| {
        for (k, &p) in owned_old.iter().enumerate() {
            s[2 * k] = loading.forces[p as usize][0];
            s[2 * k + 1] = loading.forces[p as usize][1];
        }
    })?;
    coords.write(|s| {
        for (k, &p) in owned_old.iter().enumerate() {
            s[2 * k] = lattice.points[p as usize][0];
            s[2 * k + 1] = lattice.points[p as usize][1];
        }
    })?;
    // Dirichlet dofs owned here, eliminated symmetrically.
    let mut rows = Vec::new();
    x0.write(|s| {
        for c in &loading.constraints {
            let new = map.new_of_old[c.particle as usize];
            if own.contains(&new) {
                let dof = 2 * new as usize + c.component;
                s[dof - 2 * own.start as usize] = c.value;
                rows.push(dof as i32);
            }
        }
    })?;
    let diag = mean_diagonal(&a, &b)?;
    a.zero_rows_columns(&rows, diag, &x0, &b)?;
    run.times.push(("assembly", t.elapsed().as_secs_f64()));

    // Solve.
    let t = Instant::now();
    let x = b.duplicate()?;
    let strategy = Strategy::for_springs(sp);
    let info = solver::solve(&a, &b, &x, &coords, strategy, scene.rtol)?;
    run.times.push(("solve", t.elapsed().as_secs_f64()));
    run.say(&format!(
        "dlsm-petsc: {} + {}{}: {} after {} iterations, true relative residual {:.2e}",
        info.ksp_type,
        info.pc_type,
        info.factor_solver
            .as_ref()
            .map(|s| format!(" ({s})"))
            .unwrap_or_default(),
        info.converged_reason,
        info.iterations,
        info.true_relative_residual
    ));

    // Output (rank 0 gathers and writes).
    let t = Instant::now();
    let xs = x.gather_to_zero()?;
    let unused = Options::unused_count()?;
    if let Some(mut staged) = staged {
        let mut u = vec![[0.0; 2]; lattice.points.len()];
        for (old, uu) in u.iter_mut().enumerate() {
            let new = map.new_of_old[old] as usize;
            *uu = [xs[2 * new], xs[2 * new + 1]];
        }
        let energy = assembly::strain_energy(&lattice, scene.model, sp, &u);
        let work: f64 = loading
            .forces
            .iter()
            .zip(&u)
            .map(|(f, u)| f[0] * u[0] + f[1] * u[1])
            .sum();
        write_outputs(&mut staged, &scene, &lattice, sp, &u)?;
        let t_out = t.elapsed().as_secs_f64();
        run.times.push(("output", t_out));
        run.times.push(("total", t_total.elapsed().as_secs_f64()));
        let summary = summary_json(
            &scene, &lattice, &run, alpha, sp, &info, energy, work, &u, mallocs, nonzeros,
        );
        staged.write("summary.json", |w| {
            serde_json::to_writer_pretty(&mut *w, &summary)?;
            writeln!(w)
        })?;
        let files = staged.commit()?;
        println!(
            "dlsm-petsc: strain energy {energy:.6e}, wrote {} files to {}",
            files.len(),
            out_dir.display()
        );
    }
    if unused > 0 && rank == 0 {
        println!("dlsm-petsc: warning: {unused} option(s) were given but never used (misspelt?):");
        Options::report_unused()?;
    }
    Ok(())
}

fn in_file(scene: &Scene, e: Error) -> Error {
    match e {
        Error::Input(m) => Error::Input(format!("{}: {m}", scene.source.display())),
        other => other,
    }
}

fn build_lattice(scene: &Scene) -> Result<Lattice> {
    match &scene.geometry {
        Geometry::Generated(d) => Lattice::generate(d, scene.h, scene.structure, scene.seed)
            .map_err(|e| Error::Input(format!("{}: lattice: {e}", scene.source.display()))),
        Geometry::Mesh(p) => gmsh::read(p),
    }
}

/// The mean of the diagonal, used on eliminated rows so that they do not
/// change the matrix's scale.
fn mean_diagonal(a: &Mat, like: &PVec) -> Result<f64> {
    let d = like.duplicate()?;
    a.diagonal(&d)?;
    let ones = like.duplicate()?;
    ones.set(1.0)?;
    let sum = d.dot(&ones)?;
    let n = d.size()? as f64;
    let m = sum / n;
    if !(m.is_finite() && m > 0.0) {
        return Err(Error::Numerical(format!(
            "the stiffness matrix has a non-positive mean diagonal ({m})"
        )));
    }
    Ok(m)
}

fn write_outputs(
    staged: &mut Staged,
    scene: &Scene,
    lattice: &Lattice,
    sp: Springs,
    u: &[[f64; 2]],
) -> Result<()> {
    staged.write("particles.csv", |w| {
        writeln!(w, "id,x,y,ux,uy")?;
        for (k, (p, d)) in lattice.points.iter().zip(u).enumerate() {
            writeln!(w, "{k},{},{},{},{}", p[0], p[1], d[0], d[1])?;
        }
        Ok(())
    })?;
    for line in &scene.lines {
        let part = &lattice.parts[&line.on];
        let mut nodes = part.nodes.clone();
        let xs: Vec<f64> = nodes.iter().map(|&k| lattice.points[k as usize][0]).collect();
        let ys: Vec<f64> = nodes.iter().map(|&k| lattice.points[k as usize][1]).collect();
        let span = |v: &[f64]| {
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - v.iter().cloned().fold(f64::INFINITY, f64::min)
        };
        let axis = if span(&xs) >= span(&ys) { 0 } else { 1 };
        nodes.sort_by(|&a, &b| lattice.points[a as usize][axis].total_cmp(&lattice.points[b as usize][axis]));
        staged.write(&format!("line_{}.csv", line.name), |w| {
            writeln!(w, "x,y,ux,uy")?;
            for &k in &nodes {
                let (p, d) = (lattice.points[k as usize], u[k as usize]);
                writeln!(w, "{},{},{},{}", p[0], p[1], d[0], d[1])?;
            }
            Ok(())
        })?;
    }
    let nb = lattice.bonds.len();
    let mut normal = Vec::with_capacity(nb);
    let mut shear = Vec::with_capacity(nb);
    for b in 0..nb {
        let k = bond_kernel(lattice, b, scene.model);
        let us: Vec<[f64; 2]> = k.nodes[..k.len].iter().map(|&p| u[p as usize]).collect();
        let [un, us] = k.op.deformation(&us);
        normal.push(sp.k_n * un);
        shear.push(sp.k_s * us);
    }
    let pairs: Vec<[u32; 2]> = lattice.bonds.iter().map(|b| [b.i, b.j]).collect();
    let types: Vec<u8> = lattice
        .bonds
        .iter()
        .map(|b| if b.is_type2() { 2 } else { 1 })
        .collect();
    staged.write("result.vtu", |w| {
        write_vtu(
            w,
            &VtuData {
                points: &lattice.points,
                displacement: u,
                bonds: &pairs,
                bond_type: &types,
                normal_force: &normal,
                shear_force: &shear,
            },
        )
    })
}

#[allow(clippy::too_many_arguments)]
fn summary_json(
    scene: &Scene,
    lattice: &Lattice,
    run: &Run,
    alpha: f64,
    sp: Springs,
    info: &SolveInfo,
    energy: f64,
    work: f64,
    u: &[[f64; 2]],
    mallocs: f64,
    nonzeros: f64,
) -> serde_json::Value {
    let (n1, n2) = lattice.bond_type_counts();
    let umax = u.iter().map(|d| d[0].hypot(d[1])).fold(0.0, f64::max);
    let times: serde_json::Map<String, serde_json::Value> = run
        .times
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
        .collect();
    serde_json::json!({
        "case": scene.name,
        "scene_file": scene.source.display().to_string(),
        "model": scene.model.name(),
        "plane": scene.plane.name(),
        "E": scene.e,
        "nu": scene.nu,
        "thickness": scene.thickness,
        "h": scene.h,
        "h_mean_nn": lattice.mean_nearest_neighbour(),
        "structure": scene.structure.name(),
        "seed": scene.seed,
        "supports": scene.supports,
        "n_particles": lattice.points.len(),
        "n_bonds": lattice.bonds.len(),
        "n_type1": n1,
        "n_type2": n2,
        "n_mls_fallback": lattice.mls_fallbacks(),
        "n_triangles": lattice.triangles.len(),
        "area": lattice.area,
        "alpha": alpha,
        "k_n": sp.k_n,
        "k_s": sp.k_s,
        "ranks": run.ranks,
        "strategy": info.strategy,
        "ksp_type": info.ksp_type,
        "pc_type": info.pc_type,
        "factor_solver": info.factor_solver,
        "rtol": scene.rtol,
        "iterations": info.iterations,
        "residual_norm": info.residual_norm,
        "true_relative_residual": info.true_relative_residual,
        "converged_reason": info.converged_reason,
        "strain_energy": energy,
        "external_work": work,
        "max_displacement": umax,
        "assembly_mallocs": mallocs,
        "matrix_nonzeros": nonzeros,
        "wall_seconds": times,
    })
}
