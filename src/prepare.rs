//! What a lattice run solves, built once for every runner: the scene's
//! lattice, its loading (checked against the output lines), the partition
//! and the springs (calibrated if the scene asks), in a [`Setup`]. Above
//! `calibrate` (which it calls) and below the runners.

use crate::bc;
use crate::comm::agree;
use crate::error::{Error, Result};
use crate::lattice::OwnedStats;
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

    // Lattice: every rank builds the same lattice (deterministic for a
    // seed), or, in the distributed layout, its part of it.
    let (lattice, mesh, split, local_map) = build_lattice(world, &scene, &mut times)?;
    scene.take_mesh_spacing(&lattice);
    let t = crate::stages::Stage::start("loading")?;
    // Timed with the loading (a few ms at 1e6 particles).
    let distributed = local_map.as_ref().map(|m| m.owned(rank));
    let owns = |p: u32| match (&distributed, &local_map) {
        (Some(own), Some(m)) => own.contains(&m.new_of_old[p as usize]),
        _ => true,
    };
    let fingerprint = if distributed.is_some() {
        let (mine, mut all) = (lattice.fingerprint_owned(&owns), 0u64);
        world.all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::bitwise_xor());
        all
    } else {
        lattice.fingerprint()
    };
    let (stats, stats_n_points) = if distributed.is_some() {
        let s = reduce_stats(world, lattice.owned_stats(&owns));
        (s.finish(), s.n_points as usize)
    } else {
        (lattice.stats(), lattice.points.len())
    };
    let lattice_info = serde_json::json!({
        "triangulation_split": split,
        "lattice_fingerprint": format!("{fingerprint:016x}"),
        "lattice_layout": crate::partition::Layout::get().name(),
    });
    // The pieces of a distributed lattice (the whole lattice's are checked
    // as it is built): one, and each held against rigid motion.
    let n_particles = if distributed.is_some() {
        stats_n_points
    } else {
        lattice.points.len()
    };
    let pieces = match (&distributed, &local_map) {
        (Some(_), Some(m)) => Some(crate::problem::piece_labels(world, &lattice, m)),
        _ => None,
    };
    if let Some(p) = &pieces {
        let mut roots = p.sizes.keys();
        if let (Some(a), Some(b)) = (roots.next(), roots.next()) {
            return Err(Error::Input(format!(
                "{}: lattice: the lattice falls into {} pieces that share no bond (particles {a} and {b} are in different pieces)",
                scene.source.display(),
                p.sizes.len()
            )));
        }
    }
    let loading = agree(
        world,
        bc::loading(&lattice, &scene.bcs, scene.h, pieces.as_ref()).map_err(|e| in_file(&scene, e)),
    )?;
    drop(pieces);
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

    // Partition on rank 0, broadcast (the distributed layout's parts are
    // the lattice's own).
    let replicated_map = match local_map {
        Some(_) => None,
        None => {
            let t = crate::stages::Stage::start("partition")?;
            let m = distribute(world, &lattice, rank, ranks)?;
            times.end(t);
            Some(m)
        }
    };
    let map = local_map
        .as_ref()
        .or(replicated_map.as_ref())
        .expect("one of the two");
    // The edge cut: in the distributed layout, each rank counts the bonds
    // it owns (first end its own) whose other end is not.
    let cut = if distributed.is_some() {
        let own = map.owned(rank);
        let mine = lattice
            .bonds
            .iter()
            .filter(|b| {
                own.contains(&map.new_of_old[b.i as usize]) && !own.contains(&map.new_of_old[b.j as usize])
            })
            .count() as u64;
        let mut all = 0u64;
        world.all_reduce_into(&mine, &mut all, mpi::collective::SystemOperation::sum());
        all as usize
    } else {
        let parts: Vec<i32> = (0..lattice.points.len())
            .map(|p| map.owner(map.new_of_old[p]) as i32)
            .collect();
        crate::partition::edge_cut(&parts, &lattice.bonds)
    };
    let partition_info = serde_json::json!({
        "partitioner": if ranks > 1 { crate::partition::Partitioner::get().name() } else { "none (1 rank)" },
        "edge_cut": cut,
        "largest_part": (0..ranks).map(|r| map.owned(r).len()).max(),
    });

    // Springs from the lattice (Eq. 29 alpha, Eq. 27/28), per bond under
    // the scene's rule, calibrated if asked.
    let chosen = crate::calibrate::choose(
        world,
        &scene,
        &lattice,
        distributed.is_some().then_some(&owns as &dyn Fn(u32) -> bool),
        rank,
        ranks,
        &mut times,
    )?;
    let own = map.owned(rank);
    // Own particles in the order of their new ids (a rank's part keeps no
    // map from new ids back: its own are found from its particles').
    let owned_old: Vec<u32> = if map.old_of_new.is_empty() {
        let mut o: Vec<u32> = (0..lattice.points.len() as u32)
            .filter(|&p| own.contains(&map.new_of_old[p as usize]))
            .collect();
        o.sort_unstable_by_key(|&p| map.new_of_old[p as usize]);
        o
    } else {
        own.clone().map(|p| map.old_of_new[p as usize]).collect()
    };
    // A part's particles.csv is streamed to rank 0 in runs of consecutive
    // ids, each from the rank that owns it; planned before anything is
    // solved, the same on every rank.
    let row_stream = match &local_map {
        Some(_) if ranks > 1 && crate::io::Formats::get().for_particles(n_particles).0 => Some(
            crate::problem::row_stream(world, &lattice, owned_old.iter().copied(), n_particles).ok_or_else(|| {
                Error::Internal(format!(
                    "{}: the distributed parts' interior ids do not cover the lattice once, or the parts count their boundary particles differently, so particles.csv cannot be streamed",
                    scene.source.display()
                ))
            })?,
        ),
        _ => None,
    };
    let map = local_map.or(replicated_map).expect("one of the two");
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
        stats,
        distributed: distributed.is_some(),
        n_particles,
        row_stream,
    };
    Ok(setup)
}

/// [`OwnedStats`] added over the ranks (every rank gets the sums).
fn reduce_stats(world: &mpi::topology::SimpleCommunicator, s: OwnedStats) -> OwnedStats {
    use mpi::collective::SystemOperation;
    let counts = [
        s.n_bonds,
        s.n_type2,
        s.n_mls_fallback,
        s.n_triangles,
        s.n_sliver_triangles,
        s.n_points,
    ];
    let mut c = [0u64; 6];
    world.all_reduce_into(&counts[..], &mut c[..], SystemOperation::sum());
    let (mut angle, mut nn) = (0.0f64, 0.0f64);
    world.all_reduce_into(&s.min_angle_deg, &mut angle, SystemOperation::min());
    world.all_reduce_into(&s.nn_sum, &mut nn, SystemOperation::sum());
    OwnedStats {
        n_bonds: c[0],
        n_type2: c[1],
        n_mls_fallback: c[2],
        n_triangles: c[3],
        n_sliver_triangles: c[4],
        min_angle_deg: angle,
        nn_sum: nn,
        n_points: c[5],
    }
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
            let need = crate::resources::need_in(
                d.area(),
                scene.h,
                scene.structure,
                ranks,
                direct,
                fracture,
                crate::partition::Layout::get() == crate::partition::Layout::Distributed,
            );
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
