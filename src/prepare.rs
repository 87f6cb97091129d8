//! What a lattice run solves, built once for every runner: the scene's
//! lattice, its loading (checked against the output lines), the partition
//! and the springs (calibrated if the scene asks), in a [`Setup`]. Above
//! `calibrate` (which it calls) and below the runners.

use crate::bc;
use crate::error::{Error, Result};
use crate::problem::{build_lattice, distribute, in_file, Setup};
use crate::scene::Scene;
use crate::stages::Stages;
use mpi::traits::*;
use std::path::PathBuf;
use std::time::Instant;

/// Builds the [`Setup`] of `scene` on every rank of `world` (stages
/// lattice, triangulation, loading, partition and calibration timed).
pub(crate) fn setup(
    world: &mpi::topology::SimpleCommunicator,
    mut scene: Scene,
    out_dir: PathBuf,
    restart: Option<PathBuf>,
    reference: Option<(crate::fem::mesh::FemField, PathBuf)>,
    t_total: Instant,
) -> Result<Setup> {
    let mut times = Stages::new();
    let rank = world.rank() as usize;
    let ranks = world.size() as usize;

    // Lattice: every rank builds the same lattice (deterministic for a seed).
    let (lattice, mesh, split) = build_lattice(world, &scene, &mut times)?;
    scene.take_mesh_spacing(&lattice);
    let t = crate::stages::Stage::start("loading")?;
    // Timed with the loading (a few ms at 1e6 particles).
    let lattice_info = serde_json::json!({
        "triangulation_split": split,
        "lattice_fingerprint": format!("{:016x}", lattice.fingerprint()),
    });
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
    times.end(t);

    // Partition on rank 0, broadcast.
    let t = crate::stages::Stage::start("partition")?;
    let map = distribute(world, &lattice, rank, ranks)?;
    times.end(t);
    let parts: Vec<i32> = (0..lattice.points.len())
        .map(|p| map.owner(map.new_of_old[p]) as i32)
        .collect();
    let partition_info = serde_json::json!({
        "partitioner": if ranks > 1 { crate::partition::Partitioner::get().name() } else { "none (1 rank)" },
        "edge_cut": crate::partition::edge_cut(&parts, &lattice.bonds),
        "largest_part": (0..ranks).map(|r| map.owned(r).len()).max(),
    });

    // Springs from the lattice (Eq. 29 alpha, Eq. 27/28), per bond under
    // the scene's rule, calibrated if asked.
    let chosen = crate::calibrate::choose(world, &scene, &lattice, rank, ranks, &mut times)?;
    let own = map.owned(rank);
    let owned_old: Vec<u32> = own.clone().map(|p| map.old_of_new[p as usize]).collect();
    let setup = Setup {
        scene,
        lattice,
        loading,
        map,
        sp: chosen.sp,
        springs: chosen.springs,
        bulk: chosen.bulk,
        springs_info: chosen.info,
        alpha: chosen.alpha,
        rank,
        ranks,
        own,
        owned_old,
        out_dir,
        restart,
        times,
        t_total,
        reference,
        piece_triangles: Vec::new(),
        partition_info,
        lattice_info,
        mesh,
    };
    Ok(setup)
}

/// The memory a generated lattice's run needs on this rank (estimated from
/// its area and h, with the direct solver or CG + GAMG) against what this
/// node and process allow: an input error naming the scene file if it does
/// not fit, agreed over the ranks. Mesh lattices pass (a mesh file's size
/// bounds its own), and so does a node whose memory is unknown.
/// Collective.
pub fn check_memory(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    ranks: usize,
    direct: bool,
) -> Result<()> {
    let on_node = world.split_shared(world.rank()).size() as usize;
    let fits = match &scene.geometry {
        crate::scene::Geometry::Generated(d) => {
            let fracture = scene.effects.contains(&crate::scene::Effect::Fracture);
            let need = crate::resources::need(d.area(), scene.h, scene.structure, ranks, direct, fracture);
            match crate::resources::available(on_node) {
                Some(avail) => crate::resources::check(&need, &avail, scene.h, ranks)
                    .map_err(|m| Error::Input(format!("{}: {m}", scene.source.display()))),
                None => Ok(()),
            }
        }
        _ => Ok(()),
    };
    crate::comm::agree(world, fits)
}
