//! The run, in order: set-up, lattice, partition, assembly, solve, output.

use crate::assembly::{self, bond_kernel, MatrixSink};
use crate::bc;
use crate::comm::{agree, Exit};
use crate::error::{Error, Result};
use crate::io::vtk::VtuData;
use crate::io::Staged;
use crate::lattice::{generate, gmsh, Lattice, LatticeStats};
use crate::options::{self, Settings};
use crate::partition::{self, DofMap};
use crate::petsc::{self, Mat, Options, PVec, Petsc};
use crate::physics::{springs, Springs};
use crate::scene::{self, Effect, Geometry, Scene};
use crate::solver::{self, SolveInfo, Strategy};
use crate::stages::{peak_rss, Stages};
use mpi::traits::*;
use std::path::PathBuf;
use std::time::Instant;

/// PETSc's Mat as an assembly target.
pub(crate) struct PetscSink<'a>(pub(crate) &'a Mat);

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
    // SIGINT, SIGTERM and SIGHUP are ours (they clean the work directory
    // up); PETSc's handler would abort the job first.
    crate::io::install_signal_cleanup(rank);
    let mut args = args;
    // -version and -help print and end the run: nothing is read or written.
    let version = args.iter().skip(1).any(|a| a == "-version" || a == "--version");
    let help = args.iter().skip(1).any(|a| a == "-help" || a == "--help");
    args.retain(|a| a != "-version" && a != "--version" && a != "--help");
    if help && !args.iter().any(|a| a == "-help") {
        args.push("-help".into());
    }
    args.push("-no_signal_handler".into());
    let exit = Exit::new(&world);
    let code = match Petsc::init(&args, &options::help_text()) {
        Err(e) => exit.finish(Err(options::init_error(e))),
        Ok(petsc) if version || help => {
            let r = if version {
                if rank == 0 {
                    println!("{}", version_text());
                }
                Ok(())
            } else {
                // PETSc printed our table and its own options at
                // initialisation; a solver on a tiny matrix lists the
                // solver's (KSP, PC, GAMG) as a run would set them up.
                crate::solver::describe_options(rank)
            };
            let code = exit.finish(r);
            drop(petsc);
            code
        }
        Ok(petsc) => {
            // A panic is a bug; caught here so that it ends the job on every
            // rank (through the exit agreement) instead of hanging the others.
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&world, rank, ranks)))
                .unwrap_or_else(|p| {
                    let what = p
                        .downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| p.downcast_ref::<String>().cloned())
                        .unwrap_or_else(|| "a panic".into());
                    Err(Error::Internal(format!(
                        "internal error (a bug, please report it): {what}"
                    )))
                });
            let code = exit.finish(r);
            drop(petsc);
            code
        }
    };
    drop(exit);
    drop(universe);
    code
}

/// `dlsm-petsc -version`: the program, its source revision, and the
/// libraries it runs on.
pub fn version_text() -> String {
    format!(
        "dlsm-petsc {} (revision {}), PETSc {}, {}",
        env!("CARGO_PKG_VERSION"),
        env!("DLSM_GIT_REVISION"),
        crate::petsc::version().unwrap_or_else(|_| "unknown".into()),
        mpi_version().unwrap_or_else(|| "MPI unknown".into())
    )
}

/// The first line of the MPI library's version string.
fn mpi_version() -> Option<String> {
    let v = mpi::environment::library_version().ok()?;
    v.lines().next().map(|l| l.trim().to_string())
}

/// How a result was made, for every summary.json: the program and its
/// source revision, the command line (and PETSC_OPTIONS, which PETSc also
/// reads), the date, the host and rank count, the libraries, the scene
/// file's FNV-1a hash and the scene as resolved (after every option).
pub(crate) fn provenance(scene: &Scene, ranks: usize) -> serde_json::Value {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let scene_hash = std::fs::read(&scene.source)
        .ok()
        .map(|bytes| format!("{:016x}", crate::io::fnv1a(crate::io::FNV1A_START, &bytes)));
    serde_json::json!({
        "program": "dlsm-petsc",
        "version": env!("CARGO_PKG_VERSION"),
        "revision": env!("DLSM_GIT_REVISION"),
        "argv": std::env::args().collect::<Vec<_>>(),
        "petsc_options_env": std::env::var("PETSC_OPTIONS").ok(),
        "date_utc": utc_date(secs),
        "host": mpi::environment::processor_name().ok(),
        "ranks": ranks,
        "petsc": crate::petsc::version().ok(),
        "mpi": mpi_version(),
        "scene_file_fnv1a64": scene_hash,
        "resolved_scene": format!("{scene:?}"),
    })
}

/// `secs` after the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ` (proleptic
/// Gregorian calendar, days to civil date after Howard Hinnant's algorithm).
pub fn utc_date(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// What every effect's run shares: the scene, its lattice and loading, the
/// partition, the springs, and this rank's place in it.
pub(crate) struct Setup {
    pub scene: Scene,
    pub lattice: Lattice,
    pub loading: bc::Loading,
    pub map: DofMap,
    /// Nominal springs (Eq. 27/28 with the lattice's alpha, or calibrated).
    pub sp: Springs,
    /// The springs of every bond.
    pub springs: Vec<Springs>,
    /// The triangle bulk terms (empty unless `scene.bulk` and nu needs
    /// them); after assembly in an elastic run, this rank's own.
    pub bulk: Vec<assembly::BulkTerm>,
    /// How the springs were chosen, and what calibration measured.
    pub springs_info: serde_json::Value,
    pub alpha: f64,
    pub rank: usize,
    pub ranks: usize,
    pub own: std::ops::Range<u32>,
    /// Original id of each owned particle, in local order.
    pub owned_old: Vec<u32>,
    pub out_dir: PathBuf,
    pub restart: Option<PathBuf>,
    pub times: Stages,
    pub t_total: Instant,
    /// A FEM field to measure the result against (`-reference FILE`).
    pub reference: Option<crate::fem::FemField>,
}

impl Setup {
    pub(crate) fn say(&self, msg: &str) {
        if self.rank == 0 {
            println!("{msg}");
        }
    }

    /// The stiffness of every bond not in `broken`, with exact preallocation
    /// (from the stencils the lattice has now).
    pub(crate) fn stiffness(&self, broken: Option<&[bool]>) -> Result<Mat> {
        // Each rank computes its rows complete (bonds on the partition
        // boundary on both sides), splits them into its own and the other
        // ranks' columns in place, and PETSc adopts the arrays as they are
        // (at 1e6 particles on 2 ranks 2.1 s against 3.6 s for a
        // MatSetValues per bond; handing PETSc a copy was another 0.57 s at
        // 1e6 and 5.7 s at 4e6, and a second copy of the matrix in memory).
        let rows = assembly::local_rows(
            &self.lattice,
            &self.map,
            self.rank,
            self.scene.model,
            &self.springs,
            broken,
            &self.bulk,
        );
        let n = (self.own.end - self.own.start) as i32;
        let s = rows.split(2 * self.own.start as i32, 2 * n);
        let k = Mat::aij_adopting(2, s.diag_ptr, s.off_ptr, s.cols, s.vals)?;
        let (mallocs, _) = k.assembly_info()?;
        if mallocs > 0.0 {
            return Err(Error::Numerical(format!(
                "assembly needed {mallocs} mallocs: the preallocation is wrong (a bug)"
            )));
        }
        Ok(k)
    }

    /// Once the matrix is assembled, an elastic run needs of the bonds only
    /// this rank's own (for its output piece and strain energy): the other
    /// ranks' bonds, their stencils and springs, and the triangles are
    /// freed before the solver set-up, where the peak memory is: on 2
    /// ranks about 0.11 KB per particle and rank (3 bonds per particle of
    /// 60 bytes with stencil and springs, half of them another rank's, and
    /// 2 triangles of 12 bytes).
    pub(crate) fn keep_own_bonds(&mut self) {
        let keep: Vec<bool> = (0..self.lattice.bonds.len())
            .map(|b| assembly::is_owned(&self.lattice, &self.map, self.rank, b))
            .collect();
        crate::lattice::retain_marked(&mut self.springs, &keep);
        self.lattice.retain_bonds(&keep);
        let (map, rank) = (&self.map, self.rank);
        self.bulk
            .retain(|t| map.owner(map.new_of_old[t.0[0] as usize]) == rank);
    }

    /// The springs with the smallest k_s (the solver strategy follows it).
    pub(crate) fn weakest_springs(&self) -> Springs {
        self.springs
            .iter()
            .copied()
            .fold(self.sp, |m, s| if s.k_s < m.k_s { s } else { m })
    }

    /// A distributed vector with 2 entries per owned particle.
    pub(crate) fn vector(&self) -> Result<PVec> {
        Ok(PVec::mpi(2 * (self.own.end - self.own.start) as usize, 2)?)
    }

    /// The particle coordinates (for GAMG's rigid-body modes).
    pub(crate) fn coordinates(&self) -> Result<PVec> {
        let c = self.vector()?;
        c.write(|s| {
            for (k, &p) in self.owned_old.iter().enumerate() {
                s[2 * k] = self.lattice.points[p as usize][0];
                s[2 * k + 1] = self.lattice.points[p as usize][1];
            }
        })?;
        Ok(c)
    }

    /// The linear system at load factor `lambda`: `a = k` with the `held`
    /// dofs `(particle, component, value)` and the scene's prescribed
    /// displacements (times lambda, which win over held values) eliminated
    /// symmetrically, `b` = lambda times the nodal forces.
    pub(crate) fn system(
        &self,
        k: &Mat,
        a: &Mat,
        b: &PVec,
        lambda: f64,
        held: &[(u32, usize, f64)],
        diag: f64,
    ) -> Result<()> {
        a.copy_from(k)?;
        self.constrain(a, b, lambda, held, diag)
    }

    /// As [`Setup::system`] on `a` in place (`a` holds K on entry): the
    /// elastic run needs no unconstrained copy of K.
    pub(crate) fn constrain(
        &self,
        a: &Mat,
        b: &PVec,
        lambda: f64,
        held: &[(u32, usize, f64)],
        diag: f64,
    ) -> Result<()> {
        let x0 = b.duplicate()?;
        let own = self.own.clone();
        b.write(|s| {
            for (k, &p) in self.owned_old.iter().enumerate() {
                s[2 * k] = lambda * self.loading.forces[p as usize][0];
                s[2 * k + 1] = lambda * self.loading.forces[p as usize][1];
            }
        })?;
        let mut rows = Vec::new();
        x0.write(|s| {
            let mut put = |particle: u32, comp: usize, value: f64| {
                let new = self.map.new_of_old[particle as usize];
                if own.contains(&new) {
                    let dof = 2 * new as usize + comp;
                    s[dof - 2 * own.start as usize] = value;
                    rows.push(dof as i32);
                }
            };
            for &(p, c, v) in held {
                put(p, c, v);
            }
            for c in &self.loading.constraints {
                put(c.particle, c.component, lambda * c.value);
            }
        })?;
        rows.sort_unstable();
        rows.dedup();
        a.zero_rows_columns(&rows, diag, &x0, b)?;
        Ok(())
    }

    /// Displacements per original particle from a gathered solution (new numbering).
    pub(crate) fn to_particles(&self, xs: &[f64]) -> Vec<[f64; 2]> {
        (0..self.lattice.points.len())
            .map(|old| {
                let new = self.map.new_of_old[old] as usize;
                [xs[2 * new], xs[2 * new + 1]]
            })
            .collect()
    }
}

/// The plan for a scene: which runner the effects need. An elastic scene
/// never builds fracture state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// One linear solve.
    Elastic,
    /// Load stepping with bond breaking.
    Fracture,
}

/// Chooses the runner from the scene's effects.
pub fn plan(scene: &Scene) -> Plan {
    if scene.effects.contains(&Effect::Fracture) {
        Plan::Fracture
    } else {
        Plan::Elastic
    }
}

/// Names of the effects that run for a plan (summary.json `effects`).
pub fn effect_names(plan: Plan) -> Vec<&'static str> {
    match plan {
        Plan::Elastic => vec!["elasticity"],
        Plan::Fracture => vec!["elasticity", Effect::Fracture.name()],
    }
}

fn run(world: &mpi::topology::SimpleCommunicator, rank: usize, ranks: usize) -> Result<()> {
    let t_total = Instant::now();
    if let Some(spec) = Options::string("-plot_load")? {
        return if rank == 0 {
            plot_load_curves(&spec)
        } else {
            Ok(())
        };
    }
    // Fault injection for the tests of the exit agreement: rank R fails
    // alone, before a collective that the others enter (`DLSM_FAIL_LOCAL=R`).
    if std::env::var("DLSM_FAIL_LOCAL").is_ok_and(|r| r.trim().parse() == Ok(rank)) {
        return Err(Error::Output(format!(
            "injected failure on rank {rank} alone (DLSM_FAIL_LOCAL)"
        )));
    }
    let settings: Settings = options::read()?;
    let path = scene::resolve_case(&settings.case)?;
    let scene = scene::load(&path, &settings.overrides)?;
    if let (Some(o), Some(r)) = (&settings.out, &settings.restart) {
        if o != r {
            return Err(Error::Input(format!(
                "-restart {} continues that run in its own directory: -out {} must be the same or left out",
                r.display(),
                o.display()
            )));
        }
    }
    let out_dir = settings
        .out
        .clone()
        .or_else(|| settings.restart.clone())
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    // Will it fit? Refused before anything is built or written.
    agree(world, check_memory(world, &scene, ranks, settings.memory_check))?;
    // Check the output directory before any work is done.
    let staged = Staged::open(world, &out_dir, settings.restart.is_some())?;
    // The reference field is only used by rank 0 (it writes summary.json).
    let reference_file = Options::string("-reference")?;
    let reference = if rank == 0 {
        match reference_file {
            Some(p) => load_reference(std::path::Path::new(&p)).map(Some),
            None => Ok(cached_reference(&scene)),
        }
    } else {
        Ok(None)
    };
    let reference = agree(world, reference)?;
    if let Some(order) = scene.fem {
        let h = match Options::string("-fem_h")? {
            Some(v) => v
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|h| *h > 0.0)
                .ok_or_else(|| Error::Input(format!("option -fem_h: '{v}' is not a positive number")))?,
            None => scene.h,
        };
        crate::fem::run::run(world, &scene, order, h, staged, &out_dir, reference)?;
        report_unused(rank)?;
        return Ok(());
    }

    let mut times = Stages::new();

    // Lattice: every rank builds the same lattice (deterministic for a seed).
    let lattice = build_lattice(world, &scene, &mut times)?;
    let t = Instant::now();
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
    times.push(("loading", t.elapsed().as_secs_f64()));

    // Partition on rank 0, broadcast.
    let t = Instant::now();
    let map = distribute(world, &lattice, rank, ranks)?;
    times.push(("partition", t.elapsed().as_secs_f64()));

    // Springs from the lattice (Eq. 29 alpha, Eq. 27/28), per bond under
    // the scene's rule, calibrated if asked.
    let alpha = springs::alpha(lattice.sum_l2(), lattice.area, scene.thickness);
    let mut sp = springs::spring_constants(scene.e, scene.nu, scene.plane, alpha);
    let alphas = crate::calibrate::bond_alphas(&lattice, scene.springs, scene.thickness);
    let (bond_springs, springs_info, kappa) = if scene.calibrate {
        let t = Instant::now();
        let c = crate::calibrate::calibrate(world, &scene, &lattice, scene.springs, rank, ranks)?;
        times.push(("calibration", t.elapsed().as_secs_f64()));
        sp = Springs {
            k_n: c.kn / alpha,
            k_s: c.ks / alpha,
        };
        let info = serde_json::json!({"rule": scene.springs.name(), "calibrated": true, "bulk": scene.bulk, "kappa": c.kappa, "calibration": c});
        (crate::calibrate::table(&alphas, c.kn, c.ks), info, c.kappa)
    } else {
        let (kn, ks, kappa) = crate::calibrate::affine_split(&scene);
        let info = serde_json::json!({"rule": scene.springs.name(), "calibrated": false, "bulk": scene.bulk, "kappa": kappa});
        (crate::calibrate::table(&alphas, kn, ks), info, kappa)
    };
    let bulk = crate::calibrate::bulk_terms(&lattice, kappa, scene.thickness);
    // The local condition (ARCHITECTURE.md, "Springs"): every bond's and
    // every triangle's form positive semi-definite, so K is, whatever the
    // lattice. O(N), recorded; without it the LDL^T inertia decides.
    let mut springs_info = springs_info;
    springs_info["psd_by_construction"] = serde_json::json!(
        bond_springs.iter().all(|s| s.k_n >= 0.0 && s.k_s >= 0.0) && bulk.iter().all(|t| t.1 >= 0.0)
    );
    let own = map.owned(rank);
    let owned_old: Vec<u32> = own.clone().map(|p| map.old_of_new[p as usize]).collect();
    let setup = Setup {
        scene,
        lattice,
        loading,
        map,
        sp,
        springs: bond_springs,
        bulk,
        springs_info,
        alpha,
        rank,
        ranks,
        own,
        owned_old,
        out_dir,
        restart: settings.restart.clone(),
        times,
        t_total,
        reference,
    };
    let (n1, n2) = setup.lattice.bond_type_counts();
    setup.say(&format!(
        "dlsm-petsc: case {} ({}), model {}, {} particles, {} bonds ({} type-I, {} type-II), {} ranks",
        setup.scene.name,
        setup.scene.source.display(),
        setup.scene.model.name(),
        setup.lattice.points.len(),
        setup.lattice.bonds.len(),
        n1,
        n2,
        ranks
    ));
    match plan(&setup.scene) {
        Plan::Elastic => {
            if setup.restart.is_some() {
                return Err(Error::Input(
                    "-restart needs a scene with the effect 'fracture'".into(),
                ));
            }
            run_elastic(world, setup, staged)?
        }
        Plan::Fracture => crate::fracture::run::run(world, setup, staged)?,
    }
    report_unused(rank)?;
    Ok(())
}

fn run_elastic(
    world: &mpi::topology::SimpleCommunicator,
    mut setup: Setup,
    mut staged: Staged,
) -> Result<()> {
    let t = Instant::now();
    let k = setup.stiffness(None)?;
    let (mallocs, nonzeros) = k.assembly_info()?;
    let b = setup.vector()?;
    let coords = setup.coordinates()?;
    let diag = mean_diagonal(&k, &b)?;
    setup.constrain(&k, &b, 1.0, &[], diag)?;
    let a = k;
    // The strategy depends on every bond's springs: chosen while each rank
    // still holds them all, so that every rank chooses the same.
    let strategy = Strategy::for_springs(setup.weakest_springs());
    let stats = setup.lattice.stats();
    setup.keep_own_bonds();
    setup.times.push(("assembly", t.elapsed().as_secs_f64()));

    let t = Instant::now();
    let x = b.duplicate()?;
    let info = solver::solve(&a, &b, &x, &coords, strategy, setup.scene.rtol)?;
    if let Some(why) = &info.fallback {
        setup.say(&format!(
            "dlsm-petsc: warning: {why}; solved again with MUMPS LDL^T"
        ));
    }
    solver::check_definite(&info, &material_text(&setup))?;
    setup.times.push(("solver_setup", info.setup_seconds));
    setup
        .times
        .push(("solve", t.elapsed().as_secs_f64() - info.setup_seconds));
    setup.say(&solve_line(&info));

    // SpMV rate on the assembled matrix (for the benchmarks): 10 products,
    // 3 for matrices above 5e7 nonzeros (0.2 s each on this machine). The
    // count depends only on the global nonzeros: every rank does the same.
    let y = x.duplicate()?;
    let products = if nonzeros > 5e7 { 3 } else { 10 };
    let t_mv = Instant::now();
    for _ in 0..products {
        a.mult(&x, &y)?;
    }
    let spmv_seconds = t_mv.elapsed().as_secs_f64() / products as f64;
    setup.times.push(("spmv_benchmark", t_mv.elapsed().as_secs_f64()));
    drop(y);

    // Output: every rank writes its piece of result.pvtu and sums the
    // strain energy of its bonds; rank 0 writes the rest. Each step that a
    // rank does alone is agreed before the next collective.
    let t = Instant::now();
    let u = setup.to_particles(&x.gather_to_all()?);
    let piece = agree(world, write_piece(&mut staged, &setup, &u))?;
    let mut energy = 0.0;
    world.all_reduce_into(&piece, &mut energy, mpi::collective::SystemOperation::sum());
    let rows = gather_particle_rows(world, &setup.lattice, &u);
    let written = if setup.rank == 0 {
        let names: Vec<String> = (0..setup.ranks).map(piece_name).collect();
        staged
            .write("result.pvtu", |w| crate::io::vtk::write_pvtu(w, &names, false))
            .and_then(|()| write_outputs(&mut staged, &setup.scene, &setup.lattice, &u, rows))
    } else {
        Ok(())
    };
    agree(world, written)?;
    setup.times.push(("output", t.elapsed().as_secs_f64()));
    setup.times.push(("total", setup.t_total.elapsed().as_secs_f64()));
    let (rss_total, rss_max) = peak_rss(world);
    let rss_stages = setup.times.peak_rss_json(world);
    let committed = if setup.rank == 0 {
        finish_elastic(
            staged,
            &mut setup,
            &info,
            energy,
            &u,
            [mallocs, nonzeros, spmv_seconds],
            &stats,
            [rss_total, rss_max],
            rss_stages,
        )
    } else {
        staged.release();
        Ok(())
    };
    agree(world, committed)
}

/// Rank 0's end of an elastic run: summary.json (with the errors against
/// the reference) and the commit of the result directory.
#[allow(clippy::too_many_arguments)]
fn finish_elastic(
    mut staged: Staged,
    setup: &mut Setup,
    info: &SolveInfo,
    energy: f64,
    u: &[[f64; 2]],
    [mallocs, nonzeros, spmv_seconds]: [f64; 3],
    stats: &LatticeStats,
    [rss_total, rss_max]: [u64; 2],
    rss_stages: serde_json::Value,
) -> Result<()> {
    let work: f64 = setup
        .loading
        .forces
        .iter()
        .zip(u)
        .map(|(f, u)| f[0] * u[0] + f[1] * u[1])
        .sum();
    let mut summary = summary_json(setup, info, energy, u, mallocs, nonzeros, stats);
    summary["external_work"] = serde_json::json!(work);
    summary["peak_rss_bytes_total"] = serde_json::json!(rss_total);
    summary["peak_rss_bytes_max_rank"] = serde_json::json!(rss_max);
    summary["peak_rss_bytes_after_stage"] = rss_stages;
    summary["spmv_seconds"] = serde_json::json!(spmv_seconds);
    // Bytes one AIJ SpMV must move at least: values and column indices,
    // row pointers, x read once, y written once.
    let n = 2.0 * setup.lattice.points.len() as f64;
    let bytes = nonzeros * (8.0 + 4.0) + n * (4.0 + 8.0 + 8.0);
    summary["spmv_gbytes_per_second"] = serde_json::json!(bytes / spmv_seconds / 1e9);
    // Errors against the reference (a FEM field, else the exact solution).
    let exact = setup.scene.exact;
    let (e, nu) = (setup.scene.e, setup.scene.nu);
    let mut outside = 0;
    let measured = match setup.reference.as_mut() {
        Some(r) => {
            let about = r.about.clone();
            let eval = |x: [f64; 2]| {
                let (v, inside) = r.eval(x);
                outside += usize::from(!inside);
                v
            };
            Some((
                reference_errors(&setup.lattice, &setup.scene, u, eval, &mut summary),
                about,
            ))
        }
        None => exact.map(|x| {
            (
                reference_errors(
                    &setup.lattice,
                    &setup.scene,
                    u,
                    |p| x.eval(p, e, nu),
                    &mut summary,
                ),
                x.name(),
            )
        }),
    };
    if let Some(((err, rms), name)) = measured {
        summary["reference"] = serde_json::json!(name);
        if setup.reference.is_some() {
            summary["reference_points_outside_mesh"] = serde_json::json!(outside);
        }
        println!("dlsm-petsc: Err vs reference {err:.4e} (RMS {rms:.4e}); reference: {name}");
    }
    staged.write_json("summary.json", &summary)?;
    let files = staged.commit()?;
    println!(
        "dlsm-petsc: strain energy {energy:.6e}, wrote {} files to {}",
        files.len(),
        setup.out_dir.display()
    );
    Ok(())
}

/// `-plot_load A/load.csv:label,B/load.csv:label -plot_out F.png`: draws
/// the load-displacement curves of finished fracture runs in one picture.
fn plot_load_curves(spec: &str) -> Result<()> {
    let out = Options::string("-plot_out")?
        .ok_or_else(|| Error::Input("-plot_load needs -plot_out FILE.png".into()))?;
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for item in spec.split(',') {
        let (file, label) = item.split_once(':').unwrap_or((item, item));
        let text =
            std::fs::read_to_string(file).map_err(|e| Error::Input(format!("-plot_load {file}: {e}")))?;
        let mut xy = vec![(0.0, 0.0)];
        for (k, line) in text.lines().enumerate().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let num = |i: usize| -> Result<f64> {
                f.get(i)
                    .and_then(|v| v.parse::<f64>().ok())
                    .ok_or_else(|| Error::Input(format!("{file}: line {}: not a load.csv row", k + 1)))
            };
            xy.push((num(1)?, num(2)?));
        }
        curves.push((label.to_string(), xy));
    }
    let series: Vec<crate::io::plot::Series> = curves
        .iter()
        .map(|(l, xy)| crate::io::plot::Series { label: l, xy })
        .collect();
    let path = PathBuf::from(&out);
    crate::io::write_file_atomic(&path, |w| {
        crate::io::plot::line_plot(
            w,
            "LOAD - DISPLACEMENT",
            "TOP DISPLACEMENT (M)",
            "REACTION (MN)",
            &series,
        )
    })?;
    println!("dlsm-petsc: wrote {}", path.display());
    Ok(())
}

/// The memory the scene's run needs on this rank (estimated from its area
/// and h) against what this node and process allow (`-memory_check false`
/// skips it). Generated lattices only: a mesh file's size bounds its own.
fn check_memory(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    ranks: usize,
    enabled: bool,
) -> Result<()> {
    let on_node = world.split_shared(world.rank()).size() as usize;
    if !enabled || scene.fem.is_some() {
        return Ok(());
    }
    let Geometry::Generated(d) = &scene.geometry else {
        return Ok(());
    };
    // The direct solver where the springs it will use have k_s < 0 (the
    // bulk term keeps k_s >= 0); solver options are not looked at.
    let direct = crate::calibrate::affine_split(scene).1 < 0.0;
    let need = crate::resources::need(
        d.area(),
        scene.h,
        scene.structure,
        ranks,
        direct,
        scene.effects.contains(&Effect::Fracture),
    );
    match crate::resources::available(on_node) {
        Some(avail) => crate::resources::check(&need, &avail, scene.h, ranks)
            .map_err(|m| Error::Input(format!("{}: {m}", scene.source.display()))),
        None => Ok(()),
    }
}

/// METIS on rank 0, the parts broadcast, the dof map built on every rank.
pub(crate) fn distribute(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    rank: usize,
    ranks: usize,
) -> Result<DofMap> {
    let mut parts = agree(
        world,
        if rank == 0 {
            partition::partition(lattice.points.len(), &lattice.bonds, ranks)
        } else {
            Ok(vec![0i32; lattice.points.len()])
        },
    )?;
    world.process_at_rank(0).broadcast_into(&mut parts[..]);
    Ok(DofMap::from_parts(&parts, ranks))
}

/// Reports options that nothing used (rank 0), as -options_left does.
fn report_unused(rank: usize) -> Result<()> {
    let n = Options::unused_count()?;
    if n > 0 && rank == 0 {
        println!("dlsm-petsc: warning: {n} option(s) were given but never used (misspelt?):");
        Options::report_unused()?;
    }
    Ok(())
}

/// The P2 reference that `make study` cached for this scene and these
/// material values (out/refs/CASE_nuNU/), if there is one and it was made
/// with the same E, nu, plane and supports.
fn cached_reference(scene: &Scene) -> Option<crate::fem::FemField> {
    if scene.exact.is_some() || scene.fem.is_some() {
        return None;
    }
    let dir = PathBuf::from("out/refs").join(format!("{}_nu{}", scene.name, fmt_g(scene.nu)));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reference.json")).ok()?).ok()?;
    let field = load_reference(std::path::Path::new(meta["file"].as_str()?)).ok()?;
    let want = format!(
        "E={} nu={} plane={} supports={:?}",
        scene.e,
        scene.nu,
        scene.plane.name(),
        scene.supports
    );
    field.about.ends_with(&want).then_some(field)
}

/// Python's "%.6g" for the cache key.
fn fmt_g(v: f64) -> String {
    let s = format!("{:.6}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s.is_empty() {
        "0".into()
    } else {
        s
    }
}

/// Err and RMS over all particles and along every output line against
/// `reference`, written into `summary`; returns (Err, RMS).
fn reference_errors(
    lattice: &Lattice,
    scene: &Scene,
    u: &[[f64; 2]],
    mut reference: impl FnMut([f64; 2]) -> [f64; 2],
    summary: &mut serde_json::Value,
) -> (f64, f64) {
    let (err, rms) = crate::fem::errors(&lattice.points, u, &mut reference);
    let mut lines = serde_json::Map::new();
    for l in &scene.lines {
        let nodes = &lattice.parts[&l.on].nodes;
        let pts: Vec<[f64; 2]> = nodes.iter().map(|&k| lattice.points[k as usize]).collect();
        let uu: Vec<[f64; 2]> = nodes.iter().map(|&k| u[k as usize]).collect();
        let (le, lq) = crate::fem::errors(&pts, &uu, &mut reference);
        lines.insert(l.name.clone(), serde_json::json!({"err": le, "err_rms": lq}));
    }
    summary["err_vs_reference"] = serde_json::json!(err);
    summary["err_rms_vs_reference"] = serde_json::json!(rms);
    summary["err_lines_vs_reference"] = serde_json::Value::Object(lines);
    (err, rms)
}

/// Reads a FEM field written by a `-model fem1|fem2` run.
fn load_reference(path: &std::path::Path) -> Result<crate::fem::FemField> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Input(format!("-reference {}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::Input(format!(
            "-reference {}: not a fem_solution.json written by dlsm-petsc: {e}",
            path.display()
        ))
    })
}

/// "nu = 0.45 (plane strain, k_s = -12.3) on lattice structure c, h = 2".
pub(crate) fn material_text(setup: &Setup) -> String {
    let s = &setup.scene;
    format!(
        "a material with nu = {} (plane {}, k_n = {:.6e}, k_s = {:.6e}) on lattice structure {}, h = {} ({} particles)",
        s.nu,
        s.plane.name(),
        setup.sp.k_n,
        setup.sp.k_s,
        s.structure.name(),
        s.h,
        setup.lattice.points.len()
    )
}

/// One line about a solve, for rank 0 to print.
pub(crate) fn solve_line(info: &SolveInfo) -> String {
    format!(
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
    )
}

fn in_file(scene: &Scene, e: Error) -> Error {
    match e {
        Error::Input(m) => Error::Input(format!("{}: {m}", scene.source.display())),
        other => other,
    }
}

/// The ranks of the run as a lattice-generation team.
struct MpiTeam<'a>(&'a mpi::topology::SimpleCommunicator);

impl generate::Team for MpiTeam<'_> {
    fn rank(&self) -> usize {
        self.0.rank() as usize
    }
    fn size(&self) -> usize {
        self.0.size() as usize
    }
    fn sum(&self, v: &mut [f64]) {
        let mine = v.to_vec();
        self.0
            .all_reduce_into(&mine[..], v, mpi::collective::SystemOperation::sum());
    }
    fn all(&self, ok: bool) -> bool {
        let (mine, mut all) = (i32::from(ok), 0i32);
        self.0
            .all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::min());
        all == 1
    }
    fn gather(&self, mine: &[f64]) -> Vec<f64> {
        let n = self.0.size() as usize;
        let mut counts = vec![0i32; n];
        self.0.all_gather_into(&(mine.len() as i32), &mut counts[..]);
        let displs = offsets(&counts);
        let mut all = vec![0.0; counts.iter().map(|&c| c as usize).sum()];
        let mut part = mpi::datatype::PartitionMut::new(&mut all[..], counts, displs);
        self.0.all_gather_varcount_into(mine, &mut part);
        all
    }
}

/// The scene's lattice; the particle placement and the triangulation
/// (with bonds and stencils) are timed as the stages `lattice` and
/// `triangulation` (a mesh file is read in `lattice`).
fn build_lattice(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    times: &mut Stages,
) -> Result<Lattice> {
    let t = Instant::now();
    let lattice = match &scene.geometry {
        Geometry::Generated(d) => {
            let team = MpiTeam(world);
            let g = generate::generate_in_team(
                d,
                scene.h,
                scene.structure,
                scene.seed,
                scene.perturbation,
                &team,
            );
            times.push(("lattice", t.elapsed().as_secs_f64()));
            let t = Instant::now();
            let l = Lattice::from_particles(d, g)
                .map_err(|e| Error::Input(format!("{}: lattice: {e}", scene.source.display())))?;
            times.push(("triangulation", t.elapsed().as_secs_f64()));
            l
        }
        Geometry::Mesh(p) => {
            let l = gmsh::read(p)?;
            times.push(("lattice", t.elapsed().as_secs_f64()));
            times.push(("triangulation", 0.0));
            l
        }
    };
    Ok(lattice)
}

/// The mean of the diagonal, used on eliminated rows so that they do not
/// change the matrix's scale.
pub(crate) fn mean_diagonal(a: &Mat, like: &PVec) -> Result<f64> {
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

/// Exclusive prefix sums of `counts` (displacements of a varcount gather).
fn offsets(counts: &[i32]) -> Vec<i32> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let d = *acc;
            *acc += c;
            Some(d)
        })
        .collect()
}

/// The rows of particles.csv for the ids `range`, formatted.
fn particle_rows(lattice: &Lattice, u: &[[f64; 2]], range: std::ops::Range<usize>) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(90 * range.len());
    for k in range {
        let (p, d) = (lattice.points[k], u[k]);
        writeln!(s, "{k},{},{},{},{}", p[0], p[1], d[0], d[1]).expect("formatting into a String");
    }
    s.into_bytes()
}

/// Most particles for which the ranks format particles.csv's rows in
/// parallel (each a contiguous share of the ids, gathered on rank 0 with
/// 32-bit MPI counts); above it rank 0 formats them all.
const PARALLEL_CSV_MAX: usize = 10_000_000;

/// Every rank formats its share of particles.csv's rows and rank 0
/// receives them all, in id order (`None` elsewhere, and on rank 0 when it
/// is to format them itself). The same decision on every rank: it depends
/// only on the particle count and the rank count.
fn gather_particle_rows(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    u: &[[f64; 2]],
) -> Option<Vec<u8>> {
    let (n, ranks, rank) = (lattice.points.len(), world.size() as usize, world.rank() as usize);
    if ranks == 1 || n > PARALLEL_CSV_MAX {
        return None;
    }
    let mine = particle_rows(lattice, u, n * rank / ranks..n * (rank + 1) / ranks);
    let root = world.process_at_rank(0);
    let len = mine.len() as i32;
    if rank != 0 {
        root.gather_into(&len);
        root.gather_varcount_into(&mine[..]);
        return None;
    }
    let mut counts = vec![0i32; ranks];
    root.gather_into_root(&len, &mut counts[..]);
    let displs = offsets(&counts);
    let mut all = vec![0u8; counts.iter().map(|&c| c as usize).sum()];
    let mut part = mpi::datatype::PartitionMut::new(&mut all[..], counts, displs);
    root.gather_varcount_into_root(&mine[..], &mut part);
    Some(all)
}

/// Rank 0's files of the whole lattice; `rows` are particles.csv's rows if
/// the ranks formatted them.
fn write_outputs(
    staged: &mut Staged,
    scene: &Scene,
    lattice: &Lattice,
    u: &[[f64; 2]],
    rows: Option<Vec<u8>>,
) -> Result<()> {
    let rows = rows.unwrap_or_else(|| particle_rows(lattice, u, 0..lattice.points.len()));
    staged.write("particles.csv", |w| {
        writeln!(w, "id,x,y,ux,uy")?;
        w.write_all(&rows)?;
        Ok(())
    })?;
    for line in &scene.lines {
        crate::io::write_line(
            staged,
            &line.name,
            &lattice.parts[&line.on].nodes,
            &lattice.points,
            u,
        )?;
    }
    Ok(())
}

/// The file name of rank `r`'s piece of result.pvtu.
fn piece_name(r: usize) -> String {
    format!("result_{r}.vtu")
}

/// Stages this rank's piece of result.pvtu: the bonds it assembles, with
/// their type and spring forces, its particles and the ghost particles
/// those bonds reach. Returns the strain energy of its bonds.
fn write_piece(staged: &mut Staged, setup: &Setup, u: &[[f64; 2]]) -> Result<f64> {
    let (lattice, model) = (&setup.lattice, setup.scene.model);
    let mut local = vec![u32::MAX; lattice.points.len()];
    let mut ids: Vec<u32> = setup.owned_old.clone();
    for (k, &p) in ids.iter().enumerate() {
        local[p as usize] = k as u32;
    }
    let n_owned = ids.len();
    let (mut pairs, mut types, mut normal, mut shear) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut energy = 0.0;
    for b in 0..lattice.bonds.len() {
        if !assembly::is_owned(lattice, &setup.map, setup.rank, b) {
            continue;
        }
        let k = bond_kernel(lattice, b, model);
        let us: Vec<[f64; 2]> = k.nodes[..k.len].iter().map(|&p| u[p as usize]).collect();
        let [un, ut] = k.op.deformation(&us);
        let sp = setup.springs[b];
        energy += k.op.energy(&us, sp);
        normal.push(sp.k_n * un);
        shear.push(sp.k_s * ut);
        let bond = &lattice.bonds[b];
        let mut end = |p: u32| {
            if local[p as usize] == u32::MAX {
                local[p as usize] = ids.len() as u32;
                ids.push(p);
            }
            local[p as usize]
        };
        pairs.push([end(bond.i), end(bond.j)]);
        types.push(if bond.is_type2() { 2u8 } else { 1 });
    }
    energy += setup
        .bulk
        .iter()
        .map(|t| assembly::bulk_energy(&lattice.points, t, u))
        .sum::<f64>();
    let points: Vec<[f64; 2]> = ids.iter().map(|&p| lattice.points[p as usize]).collect();
    let disp: Vec<[f64; 2]> = ids.iter().map(|&p| u[p as usize]).collect();
    let ghost: Vec<u8> = (0..ids.len()).map(|k| u8::from(k >= n_owned)).collect();
    let piece = crate::io::vtk::Piece {
        data: VtuData {
            points: &points,
            displacement: &disp,
            bonds: &pairs,
            bond_type: &types,
            normal_force: &normal,
            shear_force: &shear,
            damage: None,
        },
        point_ids: &ids,
        ghost: &ghost,
    };
    staged.write(&piece_name(setup.rank), |w| {
        crate::io::vtk::write_piece(w, &piece)
    })?;
    Ok(energy)
}

/// summary.json's common part.
pub(crate) fn summary_json(
    setup: &Setup,
    info: &SolveInfo,
    energy: f64,
    u: &[[f64; 2]],
    mallocs: f64,
    nonzeros: f64,
    stats: &LatticeStats,
) -> serde_json::Value {
    let (scene, lattice, sp, alpha) = (&setup.scene, &setup.lattice, setup.sp, setup.alpha);
    let umax = u.iter().map(|d| d[0].hypot(d[1])).fold(0.0, f64::max);
    let times = setup.times.seconds_json();
    serde_json::json!({
        "provenance": provenance(scene, setup.ranks),
        "case": scene.name,
        "scene_file": scene.source.display().to_string(),
        "model": scene.model.name(),
        "plane": scene.plane.name(),
        "E": scene.e,
        "nu": scene.nu,
        "thickness": scene.thickness,
        "h": scene.h,
        "h_mean_nn": stats.h_mean_nn,
        "structure": scene.structure.name(),
        "seed": scene.seed,
        "supports": scene.supports,
        "n_particles": lattice.points.len(),
        "n_bonds": stats.n_bonds,
        "n_type1": stats.n_type1,
        "n_type2": stats.n_type2,
        "n_mls_fallback": stats.n_mls_fallback,
        "perturbation": scene.perturbation,
        "min_angle_deg": stats.min_angle_deg,
        "n_sliver_triangles": stats.n_sliver_triangles,
        "n_triangles": stats.n_triangles,
        "area": lattice.area,
        "alpha": alpha,
        "k_n": sp.k_n,
        "k_s": sp.k_s,
        "springs": setup.springs_info,
        "ranks": setup.ranks,
        "effects": effect_names(plan(scene)),
        "strategy": info.strategy,
        "ksp_type": info.ksp_type,
        "pc_type": info.pc_type,
        "factor_solver": info.factor_solver,
        // What the solver ran with: -ksp_rtol over the scene's solver.rtol.
        "rtol": crate::petsc::Options::real("-ksp_rtol").ok().flatten().unwrap_or(scene.rtol),
        "iterations": info.iterations,
        "residual_norm": info.residual_norm,
        "true_relative_residual": info.true_relative_residual,
        "converged_reason": info.converged_reason,
        "condition_estimate": info.condition_estimate,
        "negative_eigenvalues": info.inertia.map(|i| i.0),
        "zero_eigenvalues": info.inertia.map(|i| i.1),
        "fallback": info.fallback,
        "strain_energy": energy,
        "max_displacement": umax,
        "assembly_mallocs": mallocs as u64,
        "matrix_nonzeros": nonzeros as u64,
        "wall_seconds": times,
    })
}

#[cfg(test)]
mod tests {
    /// Dates from Python's datetime (an independent calendar).
    #[test]
    fn utc_dates() {
        assert_eq!(super::utc_date(0), "1970-01-01T00:00:00Z");
        assert_eq!(super::utc_date(951_868_799), "2000-02-29T23:59:59Z");
        assert_eq!(super::utc_date(946_641_600), "1999-12-31T12:00:00Z");
        assert_eq!(super::utc_date(1_797_402_907), "2026-12-16T06:35:07Z");
    }
}
