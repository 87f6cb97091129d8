//! The elastic runner: one linear solve of the scene's loading, its output
//! pieces and summary.

use crate::comm::agree;
use crate::error::Result;
use crate::io::Staged;
use crate::lattice::LatticeStats;
use crate::problem::{mean_diagonal, Setup};
use crate::report::{
    gather_particle_rows, material_text, reference_errors, solve_line, summary_json, write_outputs,
    write_piece,
};
use crate::solver::{self, SolveInfo, Strategy};
use crate::stages::peak_rss;
use mpi::traits::*;
use std::time::Instant;

pub(crate) fn run(
    world: &mpi::topology::SimpleCommunicator,
    mut setup: Setup,
    mut staged: Staged,
) -> Result<()> {
    let t = crate::stages::Stage::start("assembly")?;
    let k = setup.stiffness(None)?;
    let (mallocs, nonzeros) = k.assembly_info()?;
    let b = setup.vector()?;
    let coords = setup.coordinates()?;
    let diag = mean_diagonal(&k, &b)?;
    setup.constrain(&k, &b, 1.0, &[], diag)?;
    let a = k;
    // The strategy depends on every bond's springs: chosen while each rank
    // still holds them all (or, distributed, over the ranks' parts), so
    // that every rank chooses the same.
    let mut strategy = Strategy::for_springs(setup.weakest_springs_over(world));
    let negative_shear = strategy == Strategy::MumpsCholesky;
    let stats = setup.stats;
    let bytes_setup = setup.heap_bytes();
    setup.keep_own_bonds();
    let bytes_kept = setup.heap_bytes();
    setup.times.end(t);

    // k_s < 0: is the matrix definite? The certificate (then CG + GAMG),
    // or MUMPS's inertia; with k_s >= 0 every term is positive
    // semi-definite by construction.
    let stability = stability_check(world, &mut setup, &a, &coords, diag, &mut strategy)?;

    let t = Instant::now();
    let x = b.duplicate()?;
    let log = crate::petsc::LogStage::push("solve")?;
    crate::stages::note(&format!(
        "solving {} unknowns ({})",
        2 * setup.n_particles,
        match strategy {
            Strategy::CgGamg => "CG + GAMG",
            Strategy::MumpsCholesky => "MUMPS LDL^T",
            Strategy::SerialCholesky => "PETSc LDL^T",
        }
    ));
    let info = solver::solve(&a, &b, &x, &coords, strategy, setup.scene.rtol)?;
    if let Some(why) = &info.fallback {
        setup.say(&format!(
            "dlsm-petsc: warning: {why}; solved again with MUMPS LDL^T"
        ));
    }
    solver::check_definite(&info, &material_text(&setup), negative_shear)?;
    setup.times.push_quiet(("solver_setup", info.setup_seconds));
    let t_solve = t.elapsed().as_secs_f64();
    setup.times.push_quiet(("solve", t_solve - info.setup_seconds));
    crate::stages::note(&format!(
        "solve done in {t_solve:.2} s (solver set-up {:.2} s)",
        info.setup_seconds
    ));
    setup.say(&solve_line(&info));
    drop(log);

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
    let t = crate::stages::Stage::start("output")?;
    let u = if setup.distributed && setup.ranks > 1 {
        // A rank's part: only its particles' displacements travel to it.
        let s = setup.part_scatter(&x)?;
        s.run(&x)?;
        s.target
            .read(|v| v.chunks_exact(2).map(|c| [c[0], c[1]]).collect::<Vec<_>>())?
    } else {
        setup.to_particles(&x.gather_to_all()?)
    };
    let piece = agree(world, write_piece(&mut staged, &setup, &u))?;
    let mut energy = 0.0;
    world.all_reduce_into(&piece, &mut energy, mpi::collective::SystemOperation::sum());
    // particles.csv up to -csv_max_particles; result.h5 + result.xmf
    // above, or with -hdf5 (the same choice on every rank: n is global).
    let n = setup.n_particles;
    let (csv, hdf5) = crate::io::Formats::get().for_particles(n);
    if hdf5 {
        crate::report::write_hdf5(world, &mut staged, &setup, &x, &coords)?;
    }
    if !csv {
        setup.say(&format!(
            "dlsm-petsc: {n} particles: more than -csv_max_particles {}, so no particles.csv; the particles are in result.h5 (open result.xmf in ParaView)",
            crate::io::Formats::get().csv_max_particles
        ));
    }
    // The external work f . u: over every particle in id order where each
    // rank holds them all, over the own particles and summed otherwise.
    let fu = |p: usize| {
        let (f, v) = (setup.loading.forces[p], u[p]);
        f[0] * v[0] + f[1] * v[1]
    };
    let work = if setup.distributed {
        let mine: f64 = setup.owned_old.iter().map(|&p| fu(p as usize)).sum();
        let mut all = 0.0;
        world.all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::sum());
        all
    } else {
        (0..u.len()).map(fu).sum()
    };
    // A rank's part of the lattice (distributed layout, more than one
    // rank): particles.csv's rows are formatted by their owners and
    // streamed to rank 0, which writes them in id order; the lines need only the boundary
    // particles, which every part holds; the largest displacement is
    // reduced. Rank 0 gathers the whole lattice's particles and
    // displacements only to measure them against a reference. What rank 0
    // gathers is counted in project_bytes' output entry.
    let part = setup.distributed && setup.ranks > 1;
    let umax = {
        let mine = setup
            .owned_old
            .iter()
            .map(|&p| u[p as usize][0].hypot(u[p as usize][1]))
            .fold(0.0, f64::max);
        let mut all = 0.0;
        world.all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::max());
        all
    };
    // Agreed: only rank 0 reads a reference file.
    let has_reference = || {
        let (mine, mut any) = (
            i32::from(setup.reference.is_some() || setup.scene.exact.is_some()),
            0i32,
        );
        world.all_reduce_into(&mine, &mut any, mpi::collective::SystemOperation::max());
        any == 1
    };
    let whole = if part && has_reference() {
        gather_whole(world, &setup, &u)
    } else {
        None
    };
    let rows = if csv && !part {
        gather_particle_rows(world, &setup.lattice, &u)
    } else {
        None
    };
    let mut rows_bytes = rows.as_ref().map_or(0, |r| r.capacity()) as u64;
    let written = if let Some(s) = &setup.row_stream {
        let (w, held) = crate::report::stream_rows(world, &setup, &u, &mut staged, s);
        rows_bytes += held;
        w.and_then(|()| {
            if setup.rank == 0 {
                write_outputs(&mut staged, &setup.scene, &setup.lattice, &u, None, false)
            } else {
                Ok(())
            }
        })
    } else if setup.rank == 0 {
        write_outputs(&mut staged, &setup.scene, &setup.lattice, &u, rows, csv)
    } else {
        Ok(())
    };
    agree(world, written)?;
    let bytes_output = setup.heap_bytes()
        + rows_bytes
        + whole
            .as_ref()
            .map_or(0, |(l, v)| l.heap_bytes() + (v.capacity() * 16) as u64);
    let (view, u_all) = match &whole {
        Some((l, v)) => (Some(l), &v[..]),
        None => (None, &u[..]),
    };
    setup.times.end(t);
    setup.times.push(("total", setup.t_total.elapsed().as_secs_f64()));
    let (rss_total, rss_max) = peak_rss(world);
    let rss_stages = setup.times.peak_rss_json(world);
    let project = project_bytes(
        world,
        &[
            ("set_up", bytes_setup),
            ("after_assembly", bytes_kept),
            ("output", bytes_output),
        ],
    );
    let committed = if setup.rank == 0 {
        finish_elastic(
            staged,
            &mut setup,
            view,
            &info,
            [energy, work, umax],
            u_all,
            [mallocs, nonzeros, spmv_seconds],
            &stats,
            [rss_total, rss_max],
            [rss_stages, project, stability],
        )
    } else {
        staged.release();
        Ok(())
    };
    agree(world, committed)
}

/// How the run knows its matrix is definite, for summary.json, deciding
/// `strategy` on the way (see [`crate::certificate`]):
/// - k_s >= 0 everywhere: nothing to check (every bond's and triangle's
///   term is positive semi-definite, and the supports fix the rigid modes);
/// - k_s < 0 and `-stability_check` takes the certificate: LOBPCG + GAMG.
///   Definite: CG + GAMG solves. Indefinite: refused here, with the Ritz
///   value, the count and where the mode lives. Inconclusive: MUMPS, whose
///   inertia decides (`solver::check_definite`);
/// - otherwise MUMPS and its inertia.
fn stability_check(
    world: &mpi::topology::SimpleCommunicator,
    setup: &mut Setup,
    a: &crate::petsc::Mat,
    coords: &crate::petsc::PVec,
    diag: f64,
    strategy: &mut Strategy,
) -> Result<serde_json::Value> {
    use crate::certificate::{certify, StabilityCheck, Verdict};
    let n = setup.n_particles;
    let choice = StabilityCheck::get();
    if *strategy != Strategy::MumpsCholesky {
        return Ok(serde_json::json!({
            "option": choice.name(),
            "method": "none: k_s >= 0 on every bond, every term positive semi-definite by construction",
            "solver": "cg + gamg",
        }));
    }
    if !choice.certifies(n) {
        setup.say(&format!(
            "dlsm-petsc: k_s < 0: MUMPS LDL^T, whose inertia decides whether the matrix is definite (-stability_check {}{})",
            choice.name(),
            if choice == StabilityCheck::Auto {
                format!(": below {} particles", crate::certificate::AUTO_FROM)
            } else {
                String::new()
            }
        ));
        return Ok(serde_json::json!({
            "option": choice.name(),
            "method": "inertia of the MUMPS LDL^T factorization",
            "why": if choice == StabilityCheck::Auto { "auto: fewer particles than the certificate pays for" } else { "chosen" },
            "solver": "mumps ldl^t",
        }));
    }
    let t = crate::stages::Stage::start("certificate")?;
    // Start keys: 2 particle + component of each local row (the rows are
    // the partition's numbering), so the start is the same on any ranks.
    let (start, end) = a.ownership_range()?;
    let keys: Vec<u64> = (start..end)
        .map(|row| {
            let row = row as usize;
            let own = setup.owned_old[row / 2 - setup.own.start as usize];
            2 * u64::from(setup.lattice.global_id(own)) + (row % 2) as u64
        })
        .collect();
    let out = certify(a, coords, diag, &keys)?;
    let c = &out.certificate;
    let json = |solver: &str| {
        let mut v = serde_json::to_value(c).expect("a certificate serialises");
        v["option"] = serde_json::json!(choice.name());
        v["solver"] = serde_json::json!(solver);
        v
    };
    let record = match c.verdict {
        Verdict::Definite => {
            setup.say(&format!(
                "dlsm-petsc: k_s < 0: LOBPCG + GAMG: smallest Ritz value {:.4e}, residual {:.2e} (the eigenvalue it converged to is >= {:.4e}; {} iterations, {:.2} s): taken as positive definite, solved with CG + GAMG",
                c.lambda_min, c.residual, c.lower_bound, c.iterations, c.seconds
            ));
            *strategy = Strategy::CgGamg;
            json("cg + gamg")
        }
        Verdict::Inconclusive => {
            // The start-up check counted CG for this run; MUMPS may not fit.
            let fits = if crate::petsc::Options::bool("-memory_check")?.unwrap_or(true) {
                crate::prepare::check_memory(world, &setup.scene, setup.ranks, true)
            } else {
                Ok(())
            };
            if let Err(m) = fits {
                return Err(crate::error::Error::Numerical(format!(
                    "k_s < 0: the LOBPCG + GAMG certificate was inconclusive ({}), and the MUMPS LDL^T whose inertia would decide does not fit: {m}; use the default springs (-springs local with -bulk: k_s >= 0, no check needed), fewer particles or more nodes; no result was written",
                    c.note.as_deref().unwrap_or("?")
                )));
            }
            setup.say(&format!(
                "dlsm-petsc: k_s < 0: the LOBPCG + GAMG certificate was inconclusive ({}); MUMPS LDL^T's inertia decides",
                c.note.as_deref().unwrap_or("?")
            ));
            json("mumps ldl^t")
        }
        Verdict::Indefinite => {
            let mode = out.mode.as_ref().expect("an indefinite outcome has its mode");
            let u = setup.to_particles(&mode.gather_to_all()?);
            // The five own particles where the mode is largest on each
            // rank, gathered: the same five on every rank, by lattice id.
            let mut at: Vec<(f64, u32)> = setup
                .owned_old
                .iter()
                .map(|&p| (u[p as usize][0].powi(2) + u[p as usize][1].powi(2), p))
                .collect();
            at.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
            let mine: Vec<f64> = at
                .iter()
                .take(5)
                .flat_map(|&(v, p)| {
                    let x = setup.lattice.points[p as usize];
                    [v, f64::from(setup.lattice.global_id(p)), x[0], x[1]]
                })
                .collect();
            let mut all: Vec<[f64; 4]> = crate::comm::all_gather(world, &mine)
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect();
            all.sort_by(|x, y| y[0].total_cmp(&x[0]).then(x[1].total_cmp(&y[1])));
            let places: Vec<String> = all
                .iter()
                .take(5)
                .map(|c| format!("particle {} ({:.4}, {:.4})", c[1] as u32, c[2], c[3]))
                .collect();
            return Err(crate::error::Error::Numerical(format!(
                "the stiffness matrix is not positive definite: LOBPCG + GAMG found {} negative Ritz value(s), the smallest {:.4e} (mean diagonal {:.4e}), which proves at least {} negative eigenvalue(s); the mode is largest at {}: this lattice cannot represent {} stably with k_s < 0; use the default springs (-springs local with -bulk, positive semi-definite by construction), a smaller nu, or a regular lattice (structure b); no result was written",
                c.negative_ritz_values,
                c.lambda_min,
                c.diagonal_scale,
                c.negative_ritz_values,
                places.join(", "),
                material_text(setup)
            )));
        }
    };
    setup.times.end(t);
    Ok(record)
}

/// Rank 0's view of the whole lattice from the ranks' parts: the
/// particles (with the boundary parts) and their displacements, in the
/// lattice's id order, gathered from each particle's owner; `None` on the
/// other ranks. Collective.
fn gather_whole(
    world: &mpi::topology::SimpleCommunicator,
    setup: &Setup,
    u: &[[f64; 2]],
) -> Option<(crate::lattice::Lattice, Vec<[f64; 2]>)> {
    let l = &setup.lattice;
    let mine: Vec<f64> = setup
        .owned_old
        .iter()
        .flat_map(|&p| {
            let (x, v) = (l.points[p as usize], u[p as usize]);
            [f64::from(l.global_id(p)), x[0], x[1], v[0], v[1]]
        })
        .collect();
    let all = crate::comm::gather_to_zero(world, &mine)?;
    let n = setup.n_particles;
    let (mut points, mut disp) = (vec![[f64::NAN; 2]; n], vec![[f64::NAN; 2]; n]);
    for c in all.chunks_exact(5) {
        let g = c[0] as usize;
        points[g] = [c[1], c[2]];
        disp[g] = [c[3], c[4]];
    }
    let view = crate::lattice::Lattice {
        points,
        triangles: Vec::new(),
        bonds: Vec::new(),
        stencils: Vec::new(),
        parts: l.parts.clone(),
        area: l.area,
        gid: Vec::new(),
    };
    Some((view, disp))
}

/// Rank 0's end of an elastic run: summary.json (with the errors against
/// the reference) and the commit of the result directory.
#[allow(clippy::too_many_arguments)]
fn finish_elastic(
    mut staged: Staged,
    setup: &mut Setup,
    whole: Option<&crate::lattice::Lattice>,
    info: &SolveInfo,
    [energy, work, umax]: [f64; 3],
    u: &[[f64; 2]],
    [mallocs, nonzeros, spmv_seconds]: [f64; 3],
    stats: &LatticeStats,
    [rss_total, rss_max]: [u64; 2],
    [rss_stages, project, stability]: [serde_json::Value; 3],
) -> Result<()> {
    let whole = whole.unwrap_or(&setup.lattice);
    let mut summary = summary_json(setup, info, energy, u, mallocs, nonzeros, stats);
    // Over every rank's own particles (rank 0 may hold only its part).
    summary["max_displacement"] = serde_json::json!(umax);
    summary["external_work"] = serde_json::json!(work);
    summary["peak_rss_bytes_total"] = serde_json::json!(rss_total);
    summary["peak_rss_bytes_max_rank"] = serde_json::json!(rss_max);
    summary["peak_rss_bytes_after_stage"] = rss_stages;
    summary["project_bytes"] = project;
    summary["stability_check"] = stability;
    summary["spmv_seconds"] = serde_json::json!(spmv_seconds);
    // Bytes one AIJ SpMV must move at least: values and column indices,
    // row pointers, x read once, y written once.
    let n = 2.0 * setup.n_particles as f64;
    let bytes = nonzeros * (8.0 + 4.0) + n * (4.0 + 8.0 + 8.0);
    summary["spmv_gbytes_per_second"] = serde_json::json!(bytes / spmv_seconds / 1e9);
    // Errors against the reference (a FEM field, else the exact solution).
    let exact = setup.scene.exact;
    let (e, nu) = (setup.scene.e, setup.scene.nu);
    let mut outside = 0;
    let measured = match setup.reference.as_mut().map(|(r, _)| r) {
        Some(r) => {
            let about = r.about.clone();
            let eval = |x: [f64; 2]| {
                let (v, inside) = r.eval(x);
                outside += usize::from(!inside);
                v
            };
            Some((
                reference_errors(whole, &setup.scene, u, eval, &mut summary),
                about,
            ))
        }
        None => exact.map(|x| {
            (
                reference_errors(whole, &setup.scene, u, |p| x.eval(p, e, nu), &mut summary),
                x.name(),
            )
        }),
    };
    if let Some(((err, rms), name)) = measured {
        summary["reference"] = serde_json::json!(name);
        if let Some((_, file)) = &setup.reference {
            summary["reference_points_outside_mesh"] = serde_json::json!(outside);
            summary["reference_file"] = serde_json::json!(file.display().to_string());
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

/// `{when: {"max_rank": bytes, "total": bytes}}` of the counted heap bytes
/// of the project's own data ([`Setup::heap_bytes`]) at each point of the
/// run: the largest rank's and the sum over ranks. Collective.
pub(crate) fn project_bytes(
    world: &mpi::topology::SimpleCommunicator,
    at: &[(&str, u64)],
) -> serde_json::Value {
    let mine: Vec<u64> = at.iter().map(|a| a.1).collect();
    let (mut total, mut max) = (vec![0u64; mine.len()], vec![0u64; mine.len()]);
    world.all_reduce_into(&mine[..], &mut total[..], mpi::collective::SystemOperation::sum());
    world.all_reduce_into(&mine[..], &mut max[..], mpi::collective::SystemOperation::max());
    serde_json::Value::Object(
        at.iter()
            .enumerate()
            .map(|(k, a)| {
                (
                    a.0.to_string(),
                    serde_json::json!({"max_rank": max[k], "total": total[k]}),
                )
            })
            .collect(),
    )
}
