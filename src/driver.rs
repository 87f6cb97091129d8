//! The application: reads the options, picks the runner the scene's
//! effects need, and turns every failure into one agreed exit code.

use crate::comm::{agree, Exit};
use crate::error::{Error, Result};
use crate::io::Staged;
use crate::options::{self, Settings};
use crate::petsc::{Options, Petsc};
use crate::report::{cached_reference, load_reference, version_text};
use crate::scene::{self, plan, Effect, Geometry, Plan, Scene};
use mpi::traits::*;
use std::path::PathBuf;
use std::time::Instant;

/// Runs the program on `args` (argv); returns the exit code. Only rank 0
/// prints.
pub fn main_with_args(args: Vec<String>) -> i32 {
    // MPI_THREAD_MULTIPLE: Debian's PT-Scotch runs its folds in threads
    // that call MPI at once (built with SCOTCH_PTHREAD_MPI), which hangs or
    // crashes on 4 or more ranks under a lower level (seen here in 3 of 8
    // runs at 4 ranks); the solver is as fast under it (docs/PERFORMANCE.md).
    // (DLSM_MPI_THREADS=single, funneled or serialized asks for less: the
    // tests' stand-in for an MPI that cannot give it; any other value asks
    // for MULTIPLE.)
    let wanted = match std::env::var("DLSM_MPI_THREADS").as_deref() {
        Ok("single") => mpi::Threading::Single,
        Ok("funneled") => mpi::Threading::Funneled,
        Ok("serialized") => mpi::Threading::Serialized,
        _ => mpi::Threading::Multiple,
    };
    let Some((universe, threading)) = mpi::initialize_with_threading(wanted) else {
        eprintln!("dlsm-petsc: error: MPI was already initialised");
        return 4;
    };
    crate::comm::set_threads_multiple(threading == mpi::Threading::Multiple);
    let world = universe.world();
    let rank = world.rank() as usize;
    let ranks = world.size() as usize;
    // SIGINT, SIGTERM and SIGHUP are ours (they clean the work directory
    // up); PETSc's handler would abort the job first. Ranks started by
    // mpirun (more than one, or mpirun's one) also clean up when it is
    // gone.
    let launched = ranks > 1 || std::env::var_os("OMPI_COMM_WORLD_SIZE").is_some();
    crate::io::install_signal_cleanup(rank, launched);
    crate::stages::start_progress(rank);
    let mut args = args;
    // -version and -help print and end the run: nothing is read or written.
    let version = args.iter().skip(1).any(|a| a == "-version" || a == "--version");
    let help = args.iter().skip(1).any(|a| a == "-help" || a == "--help");
    args.retain(|a| a != "-version" && a != "--version" && a != "--help" && a != "-help");
    // PETSc prints -help on the first rank of each object's communicator:
    // the other ranks' sequential blocks would print their lists in the
    // middle of rank 0's. Only rank 0 gets -help.
    if help && rank == 0 {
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
            crate::report::take_initial_options();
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

/// What `-lattice_layout auto` is for `scene` on `ranks` ranks: distributed
/// for a generated lattice (elastic or fracture; not the FEM reference) of at least
/// [`crate::partition::AUTO_DISTRIBUTED_MIN`] particles (estimated from its
/// area and h) on several ranks whose point selectors are corners of the
/// boundary (always boundary particles, which the distributed layout
/// requires); replicated otherwise.
fn auto_layout(scene: &scene::Scene, ranks: usize) -> crate::partition::Layout {
    use crate::partition::Layout;
    let Geometry::Generated(d) = &scene.geometry else {
        return Layout::Replicated;
    };
    if ranks < 2 || scene.fem.is_some() {
        return Layout::Replicated;
    }
    let particles = crate::resources::need(d.area(), scene.h, scene.structure, ranks, false, false).particles;
    let corners: Vec<[f64; 2]> = d.loops().iter().flatten().map(|e| e.a).collect();
    let on_corners = scene.bcs.iter().all(|b| match &b.on {
        crate::bc::Selector::Point(p) => corners.contains(p),
        crate::bc::Selector::Part(_) => true,
    });
    if particles >= crate::partition::AUTO_DISTRIBUTED_MIN && on_corners {
        Layout::Distributed
    } else {
        Layout::Replicated
    }
}

fn run(world: &mpi::topology::SimpleCommunicator, rank: usize, ranks: usize) -> Result<()> {
    let t_total = Instant::now();
    // Fault injection for the tests of the exit agreement: rank R fails
    // alone, before a collective that the others enter (`DLSM_FAIL_LOCAL=R`).
    if std::env::var("DLSM_FAIL_LOCAL").is_ok_and(|r| r.trim().parse() == Ok(rank)) {
        return Err(Error::Output(format!(
            "injected failure on rank {rank} alone (DLSM_FAIL_LOCAL)"
        )));
    }
    let settings: Settings = options::read()?;
    crate::io::vtk::Compression::choose(settings.vtk_compression);
    crate::io::Formats::choose(settings.formats);
    crate::certificate::StabilityCheck::choose(settings.stability_check);
    if let Some((spec, out)) = &settings.plot_load {
        return if rank == 0 {
            plot_load_curves(spec, out.as_deref())
        } else {
            Ok(())
        };
    }
    let path = scene::resolve_case(&settings.case)?;
    let scene = scene::load(&path, &settings.overrides)?;
    let layout = match settings.layout {
        crate::partition::Layout::Auto => auto_layout(&scene, ranks),
        l => l,
    };
    crate::partition::Layout::choose(layout);
    // The distributed layout places its particles in Hilbert parts, which
    // PT-Scotch may repartition; METIS would need the whole graph.
    crate::partition::Partitioner::choose(
        if layout == crate::partition::Layout::Distributed
            && settings.partitioner != crate::partition::Partitioner::PtScotch
        {
            crate::partition::Partitioner::Hilbert
        } else {
            settings.partitioner
        },
    );
    // Refused before anything is built (agreed: every rank stops).
    if crate::partition::Partitioner::get() == crate::partition::Partitioner::PtScotch && ranks > 1 {
        crate::comm::agree(world, crate::comm::ptscotch_allowed())?;
    }
    if rank == 0 {
        let fracture = scene.effects.contains(&Effect::Fracture);
        for (name, by) in settings.ignored(scene.fem.is_some(), fracture) {
            println!("dlsm-petsc: warning: option {name} is read by {by} only: ignored here");
        }
    }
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
    if layout == crate::partition::Layout::Distributed && scene.fem.is_none() {
        if let Geometry::Mesh(m) = &scene.geometry {
            return Err(Error::Input(format!(
                "{}: -lattice_layout distributed builds generated lattices only, and {} is a mesh file: use -lattice_layout replicated",
                scene.source.display(),
                m.display()
            )));
        }
    }
    // Will it fit? Refused before anything is built or written.
    check_memory(world, &scene, ranks, settings.memory_check)?;
    // Check the output directory before any work is done.
    let staged = Staged::open(world, &out_dir, settings.restart.is_some())?;
    // The reference field is only used by rank 0 (it writes summary.json):
    // the file given, or a matching one in the cache directory given.
    let reference = if rank == 0 {
        match (&settings.reference, &settings.reference_cache) {
            (Some(p), _) => load_reference(p).map(|f| Some((f, p.clone()))),
            (None, Some(dir)) => Ok(cached_reference(&scene, dir)),
            (None, None) => Ok(None),
        }
    } else {
        Ok(None)
    };
    let reference = agree(world, reference)?;
    if let (0, None, None, Some(dir)) = (rank, &reference, &settings.reference, &settings.reference_cache) {
        if scene.exact.is_none() && scene.fem.is_none() {
            println!(
                "dlsm-petsc: warning: -reference_cache {}: no reference for {} at nu = {} with these E, plane and supports; Err is not measured",
                dir.display(),
                scene.name,
                scene.nu
            );
        }
    }
    if let Some(order) = scene.fem {
        let h = settings.fem_h.unwrap_or(scene.h);
        crate::fem::run::run(world, &scene, order, h, staged, &out_dir, reference)?;
        report_unused(rank)?;
        return Ok(());
    }

    let setup = crate::prepare::setup(
        world,
        scene,
        out_dir,
        settings.restart.clone(),
        reference,
        t_total,
    )?;
    let (n1, n2) = (setup.stats.n_type1, setup.stats.n_type2);
    setup.say(&format!(
        "dlsm-petsc: case {} ({}), model {}, {} particles, {} bonds ({} type-I, {} type-II), {} ranks",
        setup.scene.name,
        setup.scene.source.display(),
        setup.scene.model.name(),
        setup.n_particles,
        setup.stats.n_bonds,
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
            crate::elastic::run(world, setup, staged)?
        }
        Plan::Fracture => crate::fracture::run::run(world, setup, staged)?,
    }
    report_unused(rank)?;
    Ok(())
}

/// `-plot_load A/load.csv:label,B/load.csv:label -plot_out F.png`: draws
/// the load-displacement curves of finished fracture runs in one picture
/// (SVG if F ends in .svg).
fn plot_load_curves(spec: &str, out: Option<&std::path::Path>) -> Result<()> {
    let out = out.ok_or_else(|| Error::Input("-plot_load needs -plot_out FILE.png (or FILE.svg)".into()))?;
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
    let path = out.to_path_buf();
    let format = crate::io::plot::Format::from_path(&path);
    crate::io::write_file_atomic(&path, |w| {
        crate::io::plot::line_plot(
            w,
            format,
            "Load–displacement",
            "top displacement (m)",
            "reaction (MN)",
            &series,
        )
    })?;
    println!("dlsm-petsc: wrote {}", path.display());
    Ok(())
}

/// The memory the scene's run needs on this rank against what this node
/// and process allow (`-memory_check false` skips it;
/// [`crate::prepare::check_memory`]). Generated lattices only: a mesh
/// file's size bounds its own.
fn check_memory(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    ranks: usize,
    enabled: bool,
) -> Result<()> {
    if !enabled || scene.fem.is_some() {
        return Ok(());
    }
    let Geometry::Generated(d) = &scene.geometry else {
        return Ok(());
    };
    // The direct solver where the springs it will use have k_s < 0 (the
    // bulk term keeps k_s >= 0) and no certificate replaces it (elastic
    // runs from -stability_check's size on); solver options are not looked
    // at. An inconclusive certificate checks the direct solver's need again
    // before it falls back to it.
    let fracture = scene.effects.contains(&Effect::Fracture);
    let particles =
        crate::resources::need(d.area(), scene.h, scene.structure, ranks, false, fracture).particles;
    let certified = !fracture && crate::certificate::StabilityCheck::get().certifies(particles as usize);
    let direct = crate::calibrate::affine_split(scene).1 < 0.0 && !certified;
    crate::prepare::check_memory(world, scene, ranks, direct)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::partition::Layout;

    fn scene(case: &str, h: Option<f64>) -> scene::Scene {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("meshes")
            .join(format!("{case}.toml"));
        scene::load(
            &path,
            &scene::Overrides {
                h,
                ..Default::default()
            },
        )
        .unwrap()
    }

    /// `-lattice_layout auto` is distributed for a generated elastic
    /// lattice of about 1e6 particles or more on several ranks, and
    /// replicated on one rank, below that size, for fracture, and where a
    /// point selector is not a corner of the boundary (which the
    /// distributed layout might refuse).
    #[test]
    fn auto_layout_is_distributed_where_it_applies_and_pays() {
        // square_hole: 8400 m^2 of plate, about 1.3e6 particles at h = 0.08.
        let big = scene("square_hole", Some(0.08));
        assert_eq!(auto_layout(&big, 2), Layout::Distributed);
        assert_eq!(auto_layout(&big, 3), Layout::Distributed);
        assert_eq!(auto_layout(&big, 1), Layout::Replicated);
        assert_eq!(
            auto_layout(&scene("square_hole", Some(0.2)), 2),
            Layout::Replicated
        );
        assert_eq!(auto_layout(&scene("square_hole", None), 2), Layout::Replicated);
        let mut off = big.clone();
        for b in &mut off.bcs {
            if let crate::bc::Selector::Point(p) = &mut b.on {
                *p = [1.0, 0.0];
            }
        }
        assert_eq!(auto_layout(&off, 2), Layout::Replicated);
        // notched_tension fractures, on the parts as elastic runs do: about
        // 1.6e6 particles at h = 0.0008, 1.6e5 at the default's 0.0025.
        assert_eq!(
            auto_layout(&scene("notched_tension", Some(0.0008)), 2),
            Layout::Distributed
        );
        assert_eq!(
            auto_layout(&scene("notched_tension", Some(0.0025)), 2),
            Layout::Replicated
        );
    }
}
