//! The FEM runner (`-model fem1|fem2`): the scene's domain meshed with
//! spacing `-fem_h`, P1 or P2 elements, the scene's boundary conditions,
//! the same PETSc assembly and solvers as the lattice. Writes nodes.csv,
//! line files, summary.json and fem_solution.json (the field, usable as a
//! `-reference` for lattice runs).

use super::element::{d_matrix, edge_forces, stiffness};
use super::mesh::{FemField, FemMesh};
use crate::assembly::MatrixSink;
use crate::bc::free_rigid_mode;
use crate::error::{Error, Result};
use crate::io::Staged;
use crate::lattice::{gmsh, Lattice, Structure};
use crate::partition::DofMap;
use crate::petsc::{Mat, PVec};
use crate::problem::{eliminate, mean_diagonal, PetscSink};
use crate::report::solve_line;
use crate::scene::{Geometry, Scene, Selector};
use crate::solver::{self, Strategy};
use mpi::traits::*;
use std::time::Instant;

/// Runs a FEM solve of `scene` with elements of `order` and mesh spacing `h`.
pub(crate) fn run(
    world: &mpi::topology::SimpleCommunicator,
    scene: &Scene,
    order: u8,
    h: f64,
    staged: Staged,
    out_dir: &std::path::Path,
    reference: Option<(FemField, std::path::PathBuf)>,
) -> Result<()> {
    let t_total = Instant::now();
    let rank = world.rank() as usize;
    let ranks = world.size() as usize;
    let mut times = crate::stages::Stages::new();
    let t = crate::stages::Stage::start("mesh")?;
    let tri = match &scene.geometry {
        // Structure a (smoothed Poisson-disc nodes) is a mesh generator's
        // point set; its constrained Delaunay triangulation is the mesh.
        Geometry::Generated(d) => Lattice::generate(d, h, Structure::A, scene.seed)
            .map_err(|e| Error::Input(format!("{}: FEM mesh: {e}", scene.source.display())))?,
        Geometry::Mesh(p) => gmsh::read(p)?,
    };
    // A mesh without lattice.h (or -fem_h) looks points up at its own spacing.
    let h = if h.is_finite() {
        h
    } else {
        tri.mean_nearest_neighbour()
    };
    let mesh = FemMesh::from_triangulation(&tri, order);
    let nn = mesh.nodes.len();
    times.end(t);

    // Loads and constraints on the mesh nodes.
    let mut forces = vec![[0.0f64; 2]; nn];
    let mut cons: std::collections::BTreeMap<(u32, usize), f64> = Default::default();
    for bc in &scene.bcs {
        let nodes: Vec<u32> = match &bc.on {
            Selector::Part(name) => mesh.parts.get(name).map(|p| p.0.clone()).ok_or_else(|| {
                Error::Input(format!("{}: no boundary part '{name}'", scene.source.display()))
            })?,
            Selector::Point(_) => crate::bc::select(&tri, &bc.on, h).map_err(|e| match e {
                Error::Input(m) => Error::Input(format!("{}: {m}", scene.source.display())),
                o => o,
            })?,
        };
        for (c, prof) in [(0usize, &bc.ux), (1, &bc.uy)] {
            if let Some(p) = prof {
                for &k in &nodes {
                    cons.insert((k, c), p.eval(mesh.nodes[k as usize]));
                }
            }
        }
        if let Selector::Part(name) = &bc.on {
            for (c, prof) in [(0usize, &bc.tx), (1, &bc.ty)] {
                let Some(p) = prof else { continue };
                for &[a, b, m] in &mesh.parts[name].1 {
                    let (pa, pb) = (mesh.nodes[a as usize], mesh.nodes[b as usize]);
                    let len = (pb[0] - pa[0]).hypot(pb[1] - pa[1]);
                    let f = edge_forces(order, len, |s| {
                        p.eval([pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1])])
                    });
                    forces[a as usize][c] += f[0];
                    forces[b as usize][c] += f[1];
                    if order == 2 {
                        forces[m as usize][c] += f[2];
                    }
                }
            }
        }
    }
    let dofs: Vec<([f64; 2], usize)> = cons.keys().map(|&(k, c)| (mesh.nodes[k as usize], c)).collect();
    if let Some(m) = free_rigid_mode(&dofs) {
        return Err(Error::Input(format!(
            "{}: insufficient supports: the rigid-body {m} is free",
            scene.source.display()
        )));
    }

    // Partition the vertices with METIS; an edge node goes with its edge's
    // first vertex.
    let t = crate::stages::Stage::start("partition")?;
    let vparts = crate::problem::parts(world, &tri, rank, ranks)?;
    let mut parts = vparts.clone();
    if order == 2 {
        parts.extend(tri.bonds.iter().map(|b| vparts[b.i as usize]));
    }
    let map = DofMap::from_parts(&parts, ranks);
    times.end(t);

    // Assembly with exact preallocation.
    let t = crate::stages::Stage::start("assembly")?;
    let own = map.owned(rank);
    let n_own = (own.end - own.start) as usize;
    let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n_own];
    for e in &mesh.elements {
        let ids: Vec<u32> = e.iter().map(|&k| map.new_of_old[k as usize]).collect();
        for &p in &ids {
            if own.contains(&p) {
                cols[(p - own.start) as usize].extend_from_slice(&ids);
            }
        }
    }
    let (mut dn, mut on) = (vec![0i32; n_own], vec![0i32; n_own]);
    for (k, c) in cols.iter_mut().enumerate() {
        c.sort_unstable();
        c.dedup();
        let inside = c.iter().filter(|q| own.contains(q)).count();
        dn[k] = inside as i32;
        on[k] = (c.len() - inside) as i32;
    }
    drop(cols);
    let k = Mat::aij_preallocated(2 * n_own, 2, &dn, &on)?;
    let d = d_matrix(scene.e, scene.nu, scene.plane);
    {
        let mut sink = PetscSink(&k);
        let mut dofs = Vec::with_capacity(12);
        for (ei, e) in mesh.elements.iter().enumerate() {
            if map.owner(map.new_of_old[e[0] as usize]) != rank {
                continue;
            }
            let p = [
                mesh.nodes[e[0] as usize],
                mesh.nodes[e[1] as usize],
                mesh.nodes[e[2] as usize],
            ];
            let ke = stiffness(order, &p, &d, scene.thickness)
                .ok_or_else(|| Error::Input(format!("FEM element {ei} is degenerate")))?;
            dofs.clear();
            for &v in e {
                let nv = map.new_of_old[v as usize] as i32;
                dofs.push(2 * nv);
                dofs.push(2 * nv + 1);
            }
            sink.add_block(&dofs, &ke)?;
        }
    }
    k.assemble()?;
    let (mallocs, nonzeros) = k.assembly_info()?;
    let owned_old: Vec<u32> = own.clone().map(|p| map.old_of_new[p as usize]).collect();
    let b = PVec::mpi(2 * n_own, 2)?;
    let coords = b.duplicate()?;
    coords.write(|s| {
        for (i, &p) in owned_old.iter().enumerate() {
            s[2 * i] = mesh.nodes[p as usize][0];
            s[2 * i + 1] = mesh.nodes[p as usize][1];
        }
    })?;
    b.write(|s| {
        for (i, &p) in owned_old.iter().enumerate() {
            s[2 * i] = forces[p as usize][0];
            s[2 * i + 1] = forces[p as usize][1];
        }
    })?;
    let a = k.duplicate()?;
    let diag = mean_diagonal(&k, &b)?;
    eliminate(
        &a,
        &b,
        &map,
        own,
        cons.iter().map(|(&(p, c), &v)| (p, c, v)),
        diag,
    )?;
    times.end(t);

    let t = crate::stages::Stage::start("solve")?;
    let x = b.duplicate()?;
    let info = solver::solve(&a, &b, &x, &coords, Strategy::CgGamg, scene.rtol)?;
    times.end(t);
    if rank == 0 {
        println!("{}", solve_line(&info));
    }
    // Strain energy u.K u / 2 with the unconstrained K.
    let kx = b.duplicate()?;
    k.mult(&x, &kx)?;
    let energy = 0.5 * x.dot(&kx)?;
    let t = crate::stages::Stage::start("output")?;
    let xs = x.gather_to_zero()?;
    if rank != 0 {
        staged.release();
        return Ok(());
    }
    let mut staged = staged;
    let u: Vec<[f64; 2]> = (0..nn)
        .map(|old| {
            let new = map.new_of_old[old] as usize;
            [xs[2 * new], xs[2 * new + 1]]
        })
        .collect();
    crate::io::write_points_csv(&mut staged, "nodes.csv", &mesh.nodes, &u, None)?;
    staged.write("result.vtu", |w| write_fem_vtu(w, &mesh, &u, scene))?;
    for line in &scene.lines {
        if let Some(part) = mesh.parts.get(&line.on) {
            crate::io::write_line(&mut staged, &line.name, &part.0, &mesh.nodes, &u)?;
        }
    }
    let about = format!(
        "{} fem{} h={} nodes={} E={} nu={} plane={} supports={:?}",
        scene.name,
        order,
        h,
        nn,
        scene.e,
        scene.nu,
        scene.plane.name(),
        scene.supports
    );
    let field = FemField::new(mesh.clone(), u.clone(), about.clone());
    staged.write("fem_solution.json", |w| {
        serde_json::to_writer(&mut *w, &field).map_err(std::io::Error::other)
    })?;
    times.end(t);
    times.push(("total", t_total.elapsed().as_secs_f64()));
    let reference_file = reference.as_ref().map(|(_, p)| p.display().to_string());
    let exact_err = match (reference.map(|(r, _)| r), scene.exact) {
        (Some(mut r), _) => {
            let (e, rms) = super::mesh::errors(&mesh.nodes, &u, |p| r.eval(p).0);
            Some((e, rms, r.about.clone()))
        }
        (None, Some(x)) => {
            let (e, rms) = super::mesh::errors(&mesh.nodes, &u, |p| x.eval(p, scene.e, scene.nu));
            Some((e, rms, x.name()))
        }
        (None, None) => None,
    };
    let mut summary = crate::report::common_json(
        scene,
        ranks,
        &format!("fem{order}"),
        &info,
        energy,
        &u,
        [mallocs, nonzeros],
        &times,
    );
    crate::report::merge(
        &mut summary,
        serde_json::json!({
            "fem_h": h,
            "n_nodes": nn,
            "n_vertices": tri.points.len(),
            "n_elements": mesh.elements.len(),
            "about": about,
            "err_vs_reference": exact_err.as_ref().map(|x| x.0),
            "err_rms_vs_reference": exact_err.as_ref().map(|x| x.1),
            "reference": exact_err.as_ref().map(|x| x.2.clone()),
            "reference_file": reference_file,
        }),
    );
    staged.write_json("summary.json", &summary)?;
    let files = staged.commit()?;
    println!(
        "dlsm-petsc: FEM P{order}, {nn} nodes, strain energy {energy:.6e}, wrote {} files to {}",
        files.len(),
        out_dir.display()
    );
    Ok(())
}

/// The FEM solution as one ParaView file: P1 or P2 triangles (VTK's linear
/// or 6-node triangle, whose node order is the mesh's), the displacement,
/// and the strain, stress and von Mises stress at the nodes (element
/// values at the node, area-averaged over the elements around it).
fn write_fem_vtu(
    w: &mut dyn std::io::Write,
    mesh: &FemMesh,
    u: &[[f64; 2]],
    scene: &crate::scene::Scene,
) -> std::io::Result<()> {
    use crate::io::vtk::{
        tensor9, write_grid, Array, Compression, Grid, Values, VTK_QUADRATIC_TRIANGLE, VTK_TRIANGLE,
    };
    let strains = crate::post::nodal_strains(mesh, u);
    let (mut strain, mut stress, mut mises) = (Vec::new(), Vec::new(), Vec::new());
    for s in &strains {
        let (sig, [ezz, szz]) = crate::physics::continuum_stress(scene.e, scene.nu, scene.plane, *s);
        strain.extend(tensor9(*s, ezz));
        stress.extend(tensor9(sig, szz));
        mises.push(crate::physics::von_mises(sig, szz));
    }
    let disp: Vec<f64> = u.iter().flat_map(|v| [v[0], v[1], 0.0]).collect();
    let conn: Vec<u32> = mesh.elements.iter().flatten().copied().collect();
    let a = |name, components, values| Array {
        name,
        components,
        values,
    };
    write_grid(
        w,
        &Grid {
            points: &mesh.nodes,
            cell_type: if mesh.order == 2 {
                VTK_QUADRATIC_TRIANGLE
            } else {
                VTK_TRIANGLE
            },
            nodes_per_cell: if mesh.order == 2 { 6 } else { 3 },
            connectivity: &conn,
            point_data: vec![
                a("displacement", 3, Values::F64(&disp)),
                a("strain", 9, Values::F64(&strain)),
                a("stress", 9, Values::F64(&stress)),
                a("von_mises", 1, Values::F64(&mises)),
            ],
            cell_data: vec![],
            field_data: vec![],
        },
        Compression::default(),
    )
}
