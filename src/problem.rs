//! What a run solves, shared by every runner: the scene's lattice, its
//! loading and partition, the springs of every bond, and this rank's part,
//! with the stiffness matrix, the constrained system and the vectors built
//! from them.

use crate::assembly::{self, MatrixSink};
use crate::bc;
use crate::comm::agree;
use crate::error::{Error, Result};
use crate::lattice::{generate, gmsh, Lattice};
use crate::partition::{self, DofMap};
use crate::petsc::{self, Mat, PVec};
use crate::physics::Springs;
use crate::scene::{Geometry, Scene};
use crate::stages::Stages;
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
    pub reference: Option<(crate::fem::mesh::FemField, PathBuf)>,
    /// After [`Setup::keep_own_bonds`]: the triangles around this rank's
    /// piece of the result (its particles and the other ends of its bonds),
    /// for the particles' strain.
    pub piece_triangles: Vec<[u32; 3]>,
    /// The partitioner and the edge cut it left, for summary.json.
    pub partition_info: serde_json::Value,
    /// How the lattice was built, for summary.json: whether the ranks split
    /// the triangulation, and the lattice's fingerprint.
    pub lattice_info: serde_json::Value,
    /// What the mesh file was, for a lattice read from one.
    pub mesh: Option<crate::lattice::gmsh::MeshInfo>,
    /// The whole lattice's counts and quality figures (summed over the
    /// ranks in the distributed layout).
    pub stats: crate::lattice::LatticeStats,
    /// Whether the lattice is this rank's part only (`-lattice_layout
    /// distributed`): its triangles, bonds, stencils and springs are those
    /// around its own particles.
    pub distributed: bool,
    /// Particles in the whole lattice (`lattice.points` holds only this
    /// rank's part of them in the distributed layout).
    pub n_particles: usize,
    /// How particles.csv reaches rank 0 from a rank's part (distributed
    /// layout, several ranks, particles.csv written).
    pub(crate) row_stream: Option<RowStream>,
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
        // ranks' columns in place, and PETSc adopts the arrays as they are:
        // no insertion per bond, no copy (ARCHITECTURE.md, "Assembly").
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

    /// Bytes of the project's own data this rank holds on the heap (the
    /// lattice, the dof map, the loading, the springs, the bulk terms and
    /// the piece's triangles; vectors' capacities times element sizes).
    /// PETSc's matrix, vectors and preconditioner are not counted: they
    /// are in the resident memory summary.json reports beside it.
    pub(crate) fn heap_bytes(&self) -> u64 {
        use std::mem::size_of;
        let m = &self.map;
        (self.lattice.heap_bytes() as usize
            + 4 * (m.new_of_old.capacity() + m.old_of_new.capacity() + m.starts.capacity())
            + self.loading.forces.capacity() * size_of::<[f64; 2]>()
            + self.loading.constraints.capacity() * size_of::<bc::Constraint>()
            + self.springs.capacity() * size_of::<Springs>()
            + self.bulk.capacity() * size_of::<assembly::BulkTerm>()
            + 4 * self.owned_old.capacity()
            + self.piece_triangles.capacity() * size_of::<[u32; 3]>()) as u64
    }

    /// Once the matrix is assembled, an elastic run needs of the bonds only
    /// this rank's own (for its output piece and strain energy): the other
    /// ranks' bonds, their stencils and springs, and the triangles are
    /// freed before the solver set-up, where the peak memory is
    /// (ARCHITECTURE.md, "Assembly", says how much that saves).
    pub(crate) fn keep_own_bonds(&mut self) {
        let keep: Vec<bool> = (0..self.lattice.bonds.len())
            .map(|b| assembly::is_owned(&self.lattice, &self.map, self.rank, b))
            .collect();
        crate::lattice::retain_marked(&mut self.springs, &keep);
        let mut in_piece = vec![false; self.lattice.points.len()];
        for &p in &self.owned_old {
            in_piece[p as usize] = true;
        }
        for (b, bond) in self.lattice.bonds.iter().enumerate() {
            if keep[b] {
                in_piece[bond.i as usize] = true;
                in_piece[bond.j as usize] = true;
            }
        }
        self.piece_triangles = self
            .lattice
            .triangles
            .iter()
            .filter(|t| t.iter().any(|&p| in_piece[p as usize]))
            .copied()
            .collect();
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

    /// [`Setup::weakest_springs`] over every rank's bonds in the
    /// distributed layout (collective there), this rank's otherwise.
    pub(crate) fn weakest_springs_over(&self, world: &mpi::topology::SimpleCommunicator) -> Springs {
        let mine = self.weakest_springs();
        if !self.distributed {
            return mine;
        }
        // The pair with the smallest k_s over the ranks (ties: the smaller k_n).
        let all = crate::comm::all_gather(world, &[mine.k_s, mine.k_n]);
        all.chunks_exact(2)
            .map(|c| Springs { k_n: c[1], k_s: c[0] })
            .reduce(|m, s| if (s.k_s, s.k_n) < (m.k_s, m.k_n) { s } else { m })
            .unwrap_or(mine)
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
        b.write(|s| {
            for (k, &p) in self.owned_old.iter().enumerate() {
                s[2 * k] = lambda * self.loading.forces[p as usize][0];
                s[2 * k + 1] = lambda * self.loading.forces[p as usize][1];
            }
        })?;
        let scene_values = self
            .loading
            .constraints
            .iter()
            .map(|c| (c.particle, c.component, lambda * c.value));
        eliminate(
            a,
            b,
            &self.map,
            self.own.clone(),
            held.iter().copied().chain(scene_values),
            diag,
        )
    }

    /// The scatter of the dofs of this rank's particles (its own and the
    /// ghosts of its part) from a solution vector like `x`, in its
    /// particles' order.
    pub(crate) fn part_scatter(&self, x: &PVec) -> Result<petsc::Scatter> {
        let dofs: Vec<i32> = self
            .map
            .new_of_old
            .iter()
            .flat_map(|&n| [2 * n as i32, 2 * n as i32 + 1])
            .collect();
        Ok(petsc::Scatter::to_local(x, &dofs)?)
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

/// The parts of the lattice's particles: METIS on rank 0 (its failure
/// agreed by every rank) and broadcast, PT-Scotch in parallel
/// (`-partitioner ptscotch`: each rank its block of ids, the parts
/// gathered to every rank), or the Hilbert curve on every rank alike
/// (`-partitioner hilbert`).
pub(crate) fn parts(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    rank: usize,
    ranks: usize,
) -> Result<Vec<i32>> {
    let n = lattice.points.len();
    if partition::Partitioner::get() == partition::Partitioner::Hilbert && ranks > 1 {
        // The same on every rank; a failure (too few particles) too.
        return partition::hilbert_parts(&lattice.points, ranks);
    }
    if partition::Partitioner::get() == partition::Partitioner::PtScotch && ranks > 1 {
        if n < ranks {
            return Err(Error::Input(format!(
                "{n} particles cannot be split over {ranks} ranks"
            )));
        }
        let rows = n * rank / ranks..n * (rank + 1) / ranks;
        let (xadj, adjncy) = partition::adjacency(n, &lattice.bonds, rows.clone());
        // Agreed before the gather: a rank whose PETSc call failed must not
        // leave the others waiting in it.
        let mine = agree(
            world,
            crate::petsc::ptscotch(rows.start, &xadj, &adjncy, ranks).map_err(Error::from),
        )?;
        let all = crate::comm::all_gather(world, &mine);
        if all.len() != n
            || all.iter().any(|&p| p < 0 || p as usize >= ranks)
            || (0..ranks as i32).any(|r| !all.contains(&r))
        {
            return Err(Error::Numerical(format!(
                "PT-Scotch returned parts outside 0..{ranks}, not one per particle, or left a rank without particles"
            )));
        }
        return Ok(all);
    }
    let mut parts = agree(
        world,
        if rank == 0 {
            partition::partition(lattice.points.len(), &lattice.bonds, ranks)
        } else {
            Ok(vec![0i32; lattice.points.len()])
        },
    )?;
    world.process_at_rank(0).broadcast_into(&mut parts[..]);
    Ok(parts)
}

/// METIS on rank 0, the parts broadcast, the dof map built on every rank.
pub(crate) fn distribute(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    rank: usize,
    ranks: usize,
) -> Result<DofMap> {
    Ok(DofMap::from_parts(&parts(world, lattice, rank, ranks)?, ranks))
}

/// Eliminates prescribed dofs symmetrically (MatZeroRowsColumns): each
/// `(point, component, value)` of `prescribed` (original ids; a later
/// entry for the same dof wins) that this rank owns gets `diag` on the
/// diagonal of `a`, and `b` is lifted by the prescribed values. Shared by
/// the lattice runners and the FEM runner.
pub(crate) fn eliminate(
    a: &Mat,
    b: &PVec,
    map: &DofMap,
    own: std::ops::Range<u32>,
    prescribed: impl IntoIterator<Item = (u32, usize, f64)>,
    diag: f64,
) -> Result<()> {
    let x0 = b.duplicate()?;
    let mut rows = Vec::new();
    x0.write(|s| {
        for (p, comp, value) in prescribed {
            let new = map.new_of_old[p as usize];
            if own.contains(&new) {
                let dof = 2 * new as usize + comp;
                s[dof - 2 * own.start as usize] = value;
                rows.push(dof as i32);
            }
        }
    })?;
    rows.sort_unstable();
    rows.dedup();
    a.zero_rows_columns(&rows, diag, &x0, b)?;
    Ok(())
}

pub(crate) fn in_file(scene: &Scene, e: Error) -> Error {
    match e {
        Error::Input(m) => Error::Input(format!("{}: {m}", scene.source.display())),
        other => other,
    }
}

/// The ranks of the run as a lattice-generation team.
pub(crate) struct MpiTeam<'a>(pub(crate) &'a mpi::topology::SimpleCommunicator);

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
        crate::comm::all_gather(self.0, mine)
    }
    fn gather_u32(&self, mine: &[u32]) -> Vec<u32> {
        crate::comm::all_gather(self.0, mine)
    }
    fn exchange(&self, out: &[Vec<f64>]) -> Vec<Vec<f64>> {
        crate::comm::all_to_all(self.0, out)
    }
}

/// The scene's lattice (with what its mesh file was, if read from one,
/// whether the ranks shared its triangulation, and, in the distributed
/// layout, the dof map of its parts, which the distributed lattice is
/// built from: the Hilbert parts, or PT-Scotch's with `-partitioner
/// ptscotch`); the particle placement and the triangulation (with bonds
/// and stencils) are timed as the stages `lattice` and `triangulation` (a
/// mesh file is read in `lattice`), the distributed layout's repartition
/// (PT-Scotch, the particles' move and the second part build) as
/// `partition`, which takes no time for the Hilbert parts.
pub(crate) fn build_lattice(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    times: &mut Stages,
) -> Result<(Lattice, Option<gmsh::MeshInfo>, bool, Option<DofMap>)> {
    let t = crate::stages::Stage::start("lattice")?;
    let lattice = match &scene.geometry {
        Geometry::Generated(d) => {
            let team = MpiTeam(world);
            let lattice_error = |e| Error::Input(format!("{}: lattice: {e}", scene.source.display()));
            if partition::Layout::get() == partition::Layout::Distributed {
                // Each rank places its own particles and receives its
                // Hilbert part of them, cut in the generation's sort of the
                // ids; then each rank's part of the lattice, and with
                // PT-Scotch the repartition below.
                let share = generate::generate_share(
                    d,
                    scene.h,
                    scene.structure,
                    scene.seed,
                    scene.perturbation,
                    &team,
                )
                .map_err(|e| Error::Input(format!("{}: lattice: {e}", scene.source.display())))?;
                times.end(t);
                let ptscotch =
                    partition::Partitioner::get() == partition::Partitioner::PtScotch && world.size() > 1;
                if !ptscotch {
                    times.push(("partition", 0.0));
                }
                let t = crate::stages::Stage::start("triangulation")?;
                if share.n < world.size() as usize {
                    return Err(Error::Input(format!(
                        "{} particles cannot be split over {} ranks",
                        share.n,
                        world.size()
                    )));
                }
                // A member that saw no fault of its own (Elsewhere) lets
                // the agreement carry the failing rank's own error.
                let build = |share: generate::Share| {
                    let starts = share.starts.clone();
                    let built = match Lattice::from_share(d, share, scene.h, &team) {
                        Ok(b) => Ok(Some(b)),
                        Err(crate::lattice::LatticeError::Elsewhere) => Ok(None),
                        Err(e) => Err(lattice_error(e)),
                    };
                    let (l, split, new_of_old) =
                        crate::comm::agree(world, built)?.expect("agreed: every rank built its part");
                    Ok::<_, Error>((l, split, new_of_old, starts))
                };
                let again = ptscotch.then(|| (share.boundary.clone(), share.n, share.local_smoothing));
                let (mut l, mut split, mut new_of_old, mut starts) = build(share)?;
                times.end(t);
                if let Some((boundary, n, local_smoothing)) = again {
                    // PT-Scotch on the Hilbert parts' rows of the particle
                    // graph, the particles sent to their new owners and
                    // each rank's part built again from its new share.
                    let t = crate::stages::Stage::start("partition")?;
                    let own = starts[world.rank() as usize]..starts[world.rank() as usize + 1];
                    let (xadj, adjncy, order) =
                        crate::lattice::local::own_rows(&l.bonds, &new_of_old, own.clone());
                    let to = crate::comm::agree(
                        world,
                        crate::petsc::ptscotch(own.start as usize, &xadj, &adjncy, world.size() as usize)
                            .map_err(Error::from),
                    )?;
                    drop((xadj, adjncy));
                    let mine: Vec<(u32, [f64; 2], u32)> = order
                        .iter()
                        .zip(&to)
                        .map(|(&k, &m)| (l.global_id(k), l.points[k as usize], m as u32))
                        .collect();
                    drop(l);
                    let share = generate::Share::regroup(boundary, n, &mine, local_smoothing, &team)
                        .map_err(|e| Error::Numerical(format!("PT-Scotch: {e}")))?;
                    drop(mine);
                    (l, split, new_of_old, starts) = build(share)?;
                    times.end(t);
                }
                let local = DofMap {
                    new_of_old,
                    old_of_new: Vec::new(),
                    starts,
                };
                return Ok((l, None, split, Some(local)));
            }
            let g = generate::generate_in_team(
                d,
                scene.h,
                scene.structure,
                scene.seed,
                scene.perturbation,
                &team,
            );
            times.end(t);
            let t = crate::stages::Stage::start("triangulation")?;
            let (l, split) = Lattice::from_particles_in_team(d, g, scene.h, &team).map_err(lattice_error)?;
            times.end(t);
            (l, None, split, None)
        }
        Geometry::Mesh(p) => {
            let (l, info) = gmsh::read_mesh(p)?;
            times.end(t);
            times.push(("triangulation", 0.0));
            (l, Some(info), false, None)
        }
    };
    Ok(lattice)
}

/// The pieces of a distributed lattice (its particles' owners from
/// `map`, the part's dof map): each of this rank's particles' piece, the
/// smallest particle id joined to it by bonds over all ranks' bonds, and
/// every piece's size. Each round joins the part's own bonds (a union-find
/// over its particles), then every rank sends the labels of the particles
/// it holds but does not own to their owners, which keep the smallest and
/// send it back; until no label changes anywhere. Each round carries a
/// piece's smallest label across at least one boundary between parts, so
/// the rounds grow with how often a piece passes from part to part, not
/// with N. Holds nothing of the whole lattice. Collective.
pub(crate) fn piece_labels(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    map: &DofMap,
) -> bc::Pieces {
    let me = world.rank() as usize;
    let size = world.size() as usize;
    let n = lattice.points.len();
    let owner: Vec<usize> = map.new_of_old.iter().map(|&q| map.owner(q)).collect();
    let mut label: Vec<u32> = (0..n as u32).map(|k| lattice.global_id(k)).collect();
    loop {
        // This part's bonds joined, each component to its smallest label.
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for b in &lattice.bonds {
            let (ra, rb) = (
                crate::lattice::find_root(&mut parent, b.i),
                crate::lattice::find_root(&mut parent, b.j),
            );
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
        let mut least = vec![u32::MAX; n];
        for k in 0..n as u32 {
            let r = crate::lattice::find_root(&mut parent, k) as usize;
            least[r] = least[r].min(label[k as usize]);
        }
        let mut next: Vec<u32> = (0..n as u32)
            .map(|k| least[crate::lattice::find_root(&mut parent, k) as usize])
            .collect();
        drop(parent);
        // The owners take the least label any holder has, and answer it.
        let mut ask: Vec<Vec<u32>> = vec![Vec::new(); size];
        for k in 0..n {
            if owner[k] != me {
                ask[owner[k]].extend([lattice.global_id(k as u32), next[k]]);
            }
        }
        let local_of = |g: u32| {
            lattice
                .gid
                .binary_search(&g)
                .expect("an owner holds its particle")
        };
        let asked = crate::comm::all_to_all(world, &ask);
        for q in asked.iter().flat_map(|v| v.chunks_exact(2)) {
            let k = local_of(q[0]);
            next[k] = next[k].min(q[1]);
        }
        let answers: Vec<Vec<u32>> = asked
            .iter()
            .map(|v| {
                v.chunks_exact(2)
                    .flat_map(|q| [q[0], next[local_of(q[0])]])
                    .collect()
            })
            .collect();
        for q in crate::comm::all_to_all(world, &answers)
            .iter()
            .flat_map(|v| v.chunks_exact(2))
        {
            next[local_of(q[0])] = q[1];
        }
        let same = next == label;
        let (flag, mut all) = (i32::from(same), 0i32);
        world.all_reduce_into(&flag, &mut all, mpi::collective::SystemOperation::min());
        label = next;
        if all == 1 {
            break;
        }
    }
    // Sizes: each rank counts its own particles per piece.
    let mut mine = std::collections::BTreeMap::new();
    for k in (0..n).filter(|&k| owner[k] == me) {
        *mine.entry(label[k]).or_insert(0u32) += 1;
    }
    let flat: Vec<u32> = mine.iter().flat_map(|(&l, &c)| [l, c]).collect();
    let mut sizes = std::collections::BTreeMap::new();
    for q in crate::comm::all_gather(world, &flat).chunks_exact(2) {
        *sizes.entry(q[0]).or_insert(0usize) += q[1] as usize;
    }
    bc::Pieces { label, sizes }
}

/// How a distributed lattice's particles.csv reaches rank 0 without rank 0
/// holding it whole: rank 0 formats the boundary particles' rows (every
/// part holds them, ids `0..n_boundary`), then the interior ids follow in
/// runs of consecutive ids that one rank owns, which rank 0 writes in id
/// order as their owners send them (the Hilbert parts give one run per
/// rank; PT-Scotch's parts one run per stretch of the ids' Hilbert order
/// between two crossings of a part boundary).
pub(crate) struct RowStream {
    /// Boundary particles (ids `0..n_boundary`).
    pub(crate) n_boundary: u32,
    /// Every run of interior ids in id order: (its rank, its particles).
    pub(crate) runs: Vec<(u32, u32)>,
}

/// The stream of particles.csv for a rank's part of the lattice (`own`:
/// its own particles, in its numbering; `n`: particles of the whole
/// lattice), if the ranks' ids allow it (`None`: the runs do not cover the
/// interior ids once, or the parts count their boundary particles
/// differently). The same answer on every rank. Collective.
pub(crate) fn row_stream(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    own: impl Iterator<Item = u32>,
    n: usize,
) -> Option<RowStream> {
    let nb = lattice
        .parts
        .values()
        .flat_map(|p| p.nodes.iter())
        .max()
        .map_or(0, |&m| m + 1);
    let mut ids: Vec<u32> = own.map(|p| lattice.global_id(p)).filter(|&g| g >= nb).collect();
    ids.sort_unstable();
    let me = world.rank() as u32;
    let mut mine: Vec<u32> = Vec::new();
    for (k, &g) in ids.iter().enumerate() {
        if k == 0 || g != ids[k - 1] + 1 {
            mine.extend([g, 0, me]);
        }
        let len = mine.len();
        mine[len - 2] += 1;
    }
    let nbs = crate::comm::all_gather(world, &[nb]);
    let mut all: Vec<[u32; 3]> = crate::comm::all_gather(world, &mine)
        .chunks_exact(3)
        .map(|q| [q[0], q[1], q[2]])
        .collect();
    all.sort_unstable();
    let mut next = u64::from(nb);
    for q in &all {
        if u64::from(q[0]) != next {
            return None;
        }
        next += u64::from(q[1]);
    }
    (nbs.iter().all(|&b| b == nb) && next == n as u64).then(|| RowStream {
        n_boundary: nb,
        runs: all.iter().map(|q| (q[2], q[1])).collect(),
    })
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
