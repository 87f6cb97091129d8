//! What a run reports: summary.json (with provenance), the particle and
//! line files, the result pieces, and the errors against a reference.

use crate::assembly;
use crate::error::{Error, Result};
use crate::io::Staged;
use crate::lattice::{Lattice, LatticeStats};
use crate::problem::Setup;
use crate::scene::{effect_names, plan, Scene};
use crate::solver::SolveInfo;
use mpi::traits::*;
use std::path::PathBuf;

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
pub(crate) fn mpi_version() -> Option<String> {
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
        "metis": env!("DLSM_METIS_VERSION"),
        "options": options_database(),
        "scene_file_fnv1a64": scene_hash,
        "resolved_scene": format!("{scene:?}"),
    })
}

/// The units of every number in the outputs: the scene's own, which are
/// consistent when lengths are in m and E in MPa (as every scene here is).
pub const UNITS: &str = "lengths and displacements m; E, stresses and tractions MPa; forces (reactions, spring forces) MN; energies and work MJ (MN m); fracture energy MN/m (MPa m); spring constants MN/m; times s; memory bytes";

/// PETSc's options database as PetscInitialize left it (before the program
/// set its own defaults), taken by [`take_initial_options`].
static INITIAL_OPTIONS: std::sync::OnceLock<String> = std::sync::OnceLock::new();

/// Records the options database as PETSc read it at initialisation (call
/// right after PetscInitialize), so that summary.json can tell the user's
/// options from the defaults dlsm-petsc sets later.
pub fn take_initial_options() {
    let _ = INITIAL_OPTIONS.set(crate::petsc::Options::all().unwrap_or_default());
}

/// Every option in PETSc's database (ours and PETSc's) with its value and
/// where it came from: `command line`, `PETSC_OPTIONS`, `options file`
/// (an `-options_file` or .petscrc), or `program` (set by dlsm-petsc: its
/// solver defaults, `-no_signal_handler`).
fn options_database() -> serde_json::Value {
    let all = crate::petsc::Options::all().unwrap_or_default();
    let initial: Vec<String> = split_options(INITIAL_OPTIONS.get().map_or("", |s| s.as_str()))
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    let argv: Vec<String> = std::env::args().collect();
    let env = std::env::var("PETSC_OPTIONS").unwrap_or_default();
    let env: Vec<&str> = env.split_whitespace().collect();
    let mut map = serde_json::Map::new();
    for (name, value) in split_options(&all) {
        let from = if argv.iter().skip(1).any(|a| *a == name) {
            "command line"
        } else if env.contains(&name.as_str()) {
            "PETSC_OPTIONS"
        } else if !initial.contains(&name) || ["-no_signal_handler", "-help"].contains(&name.as_str()) {
            "program"
        } else {
            "options file"
        };
        map.insert(name, serde_json::json!({"value": value, "from": from}));
    }
    serde_json::Value::Object(map)
}

/// `-a 1 -b -c -2.5` as `[(-a, 1), (-b, None), (-c, -2.5)]`: a token that
/// starts with `-` is a name unless a digit or a point follows the dash.
pub fn split_options(s: &str) -> Vec<(String, Option<String>)> {
    let is_name =
        |t: &str| t.starts_with('-') && !t[1..].starts_with(|c: char| c.is_ascii_digit() || c == '.');
    let mut out: Vec<(String, Option<String>)> = Vec::new();
    for t in s.split_whitespace() {
        match out.last_mut() {
            Some((_, v @ None)) if !is_name(t) => *v = Some(t.to_string()),
            _ if is_name(t) => out.push((t.to_string(), None)),
            // A second value word: part of the last value.
            Some((_, Some(v))) => {
                v.push(' ');
                v.push_str(t);
            }
            _ => {}
        }
    }
    out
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

/// The P2 reference that `make study` cached for this scene and these
/// material values in `cache` (`-reference_cache out/refs`:
/// CACHE/CASE_nuNU/reference.json names the field), if there is one and it
/// was made with the same E, nu, plane and supports; with the file read.
pub(crate) fn cached_reference(
    scene: &Scene,
    cache: &std::path::Path,
) -> Option<(crate::fem::mesh::FemField, PathBuf)> {
    if scene.exact.is_some() || scene.fem.is_some() {
        return None;
    }
    let dir = cache.join(format!("{}_nu{}", scene.name, fmt_g(scene.nu)));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("reference.json")).ok()?).ok()?;
    // The field's path is relative to reference.json's directory (what
    // scripts/study.py writes), or absolute.
    let named = PathBuf::from(meta["file"].as_str()?);
    let file = dir.join(&named);
    if !file.is_file() {
        return None;
    }
    let field = load_reference(&file).ok()?;
    let want = format!(
        "E={} nu={} plane={} supports={:?}",
        scene.e,
        scene.nu,
        scene.plane.name(),
        scene.supports
    );
    field.about.ends_with(&want).then_some((field, file))
}

/// Python's "%.6g" for the cache key.
pub(crate) fn fmt_g(v: f64) -> String {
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
pub(crate) fn reference_errors(
    lattice: &Lattice,
    scene: &Scene,
    u: &[[f64; 2]],
    mut reference: impl FnMut([f64; 2]) -> [f64; 2],
    summary: &mut serde_json::Value,
) -> (f64, f64) {
    let (err, rms) = crate::fem::mesh::errors(&lattice.points, u, &mut reference);
    let mut lines = serde_json::Map::new();
    for l in &scene.lines {
        let nodes = &lattice.parts[&l.on].nodes;
        let pts: Vec<[f64; 2]> = nodes.iter().map(|&k| lattice.points[k as usize]).collect();
        let uu: Vec<[f64; 2]> = nodes.iter().map(|&k| u[k as usize]).collect();
        let (le, lq) = crate::fem::mesh::errors(&pts, &uu, &mut reference);
        lines.insert(l.name.clone(), serde_json::json!({"err": le, "err_rms": lq}));
    }
    summary["err_vs_reference"] = serde_json::json!(err);
    summary["err_rms_vs_reference"] = serde_json::json!(rms);
    summary["err_lines_vs_reference"] = serde_json::Value::Object(lines);
    (err, rms)
}

/// Reads a FEM field written by a `-model fem1|fem2` run.
pub(crate) fn load_reference(path: &std::path::Path) -> Result<crate::fem::mesh::FemField> {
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
        "a material with nu = {} (plane {}, k_n = {:.6e}, k_s = {:.6e}) on {}, h = {} ({} particles)",
        s.nu,
        s.plane.name(),
        setup.sp.k_n,
        setup.sp.k_s,
        s.lattice_name(),
        s.h,
        setup.n_particles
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

pub(crate) use crate::io::PARALLEL_CSV_MAX;

/// Every rank formats its share of particles.csv's rows and rank 0
/// receives them all, in id order (`None` elsewhere, and on rank 0 when it
/// is to format them itself). The same decision on every rank: it depends
/// only on the particle count and the rank count.
pub(crate) fn gather_particle_rows(
    world: &mpi::topology::SimpleCommunicator,
    lattice: &Lattice,
    u: &[[f64; 2]],
) -> Option<Vec<u8>> {
    let (n, ranks, rank) = (lattice.points.len(), world.size() as usize, world.rank() as usize);
    if ranks == 1 || n > PARALLEL_CSV_MAX {
        return None;
    }
    let mine = crate::io::point_rows(&lattice.points, u, n * rank / ranks..n * (rank + 1) / ranks);
    crate::comm::gather_to_zero(world, &mine)
}

/// Bytes of rows per message of the stream.
const STREAM_CHUNK: usize = 1 << 22;

/// Writes particles.csv through `stream` (see [`crate::problem::RowStream`]): every rank
/// formats its own interior rows, rank 0 writes the boundary rows, then
/// the interior runs in id order: its own from memory, each other rank's
/// as it arrives, in messages of whole rows of one run, at most
/// [`STREAM_CHUNK`] bytes each (rank 0 counts a run's rows to know where
/// it ends). Rank 0 receives every message even if writing fails, so no
/// rank waits for it. Returns rank 0's write (`Ok` on the others) and the
/// bytes of rows this rank held. Collective.
pub(crate) fn stream_rows(
    world: &mpi::topology::SimpleCommunicator,
    setup: &Setup,
    u: &[[f64; 2]],
    staged: &mut Staged,
    stream: &crate::problem::RowStream,
) -> (Result<()>, u64) {
    let l = &setup.lattice;
    let nb = stream.n_boundary;
    // The own rows in id order (as `row_stream` counted the runs), and
    // where each of its runs of consecutive ids starts in them.
    let mut order: Vec<(u32, u32)> = setup
        .owned_old
        .iter()
        .map(|&p| (l.global_id(p), p))
        .filter(|q| q.0 >= nb)
        .collect();
    order.sort_unstable();
    let mut own = String::with_capacity(90 * order.len());
    let mut run_at: Vec<usize> = Vec::new();
    let mut last = None;
    for (g, p) in order {
        if last.is_none_or(|q: u32| g != q + 1) {
            run_at.push(own.len());
        }
        last = Some(g);
        crate::io::point_row(&mut own, g, l.points[p as usize], u[p as usize]);
    }
    run_at.push(own.len());
    let mut held = own.capacity() as u64;
    if world.rank() != 0 {
        let root = world.process_at_rank(0);
        for run in run_at.windows(2) {
            let mut at = run[0];
            while at < run[1] {
                // Whole rows per message (a row ends with its newline).
                let mut end = (at + STREAM_CHUNK).min(run[1]);
                while end < run[1] && own.as_bytes()[end - 1] != b'\n' {
                    end += 1;
                }
                root.send(&own.as_bytes()[at..end]);
                at = end;
            }
        }
        return (Ok(()), held);
    }
    // Receives rank r's next run of `rows` rows, handing each message to
    // `sink`; returns the largest message's capacity.
    let receive_run = |r: u32, rows: u32, sink: &mut dyn FnMut(&[u8])| {
        let (mut got, mut largest) = (0usize, 0usize);
        while got < rows as usize {
            let (v, _) = world.process_at_rank(r as i32).receive_vec::<u8>();
            got += v.iter().filter(|&&c| c == b'\n').count();
            largest = largest.max(v.capacity());
            sink(&v);
        }
        largest
    };
    let mut drained = false;
    let written = staged.write("particles.csv", |w| {
        writeln!(w, "id,x,y,ux,uy")?;
        let mut rows = String::with_capacity(90 * nb as usize);
        for k in 0..nb {
            crate::io::point_row(&mut rows, k, l.points[k as usize], u[k as usize]);
        }
        held += rows.capacity() as u64;
        w.write_all(rows.as_bytes())?;
        drop(rows);
        let mut failed = None;
        let mut largest = 0;
        let mut mine = run_at.windows(2);
        for &(r, n_rows) in &stream.runs {
            if r == 0 {
                let run = mine.next().expect("rank 0's runs are in the list");
                if failed.is_none() {
                    failed = w.write_all(&own.as_bytes()[run[0]..run[1]]).err();
                }
            } else {
                let mut sink = |v: &[u8]| {
                    if failed.is_none() {
                        failed = w.write_all(v).err();
                    }
                };
                largest = largest.max(receive_run(r, n_rows, &mut sink));
            }
        }
        held += largest as u64;
        drained = true;
        failed.map_or(Ok(()), Err)
    });
    if !drained {
        for &(r, n_rows) in stream.runs.iter().filter(|q| q.0 != 0) {
            receive_run(r, n_rows, &mut |_| {});
        }
    }
    (written, held)
}

/// Rank 0's files of the whole lattice; `rows` are particles.csv's rows if
/// the ranks formatted them.
pub(crate) fn write_outputs(
    staged: &mut Staged,
    scene: &Scene,
    lattice: &Lattice,
    u: &[[f64; 2]],
    rows: Option<Vec<u8>>,
    csv: bool,
) -> Result<()> {
    if csv {
        crate::io::write_points_csv(staged, "particles.csv", &lattice.points, u, rows)?;
    }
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

/// Collective: writes result.h5 through PETSc's parallel HDF5 viewer, each
/// rank its own rows in the partition's order (the order of the solution
/// vector): `/coordinates` (N x 2, m) and `/displacement` (N x 3, m, z =
/// 0, as ParaView warps by 3-component vectors), `/particle_id`
/// (N, the lattice's ids, as in particles.csv) and `/bonds` (the bonds'
/// two particles as rows of this file, rank by rank); rank 0 writes
/// result.xmf, the XDMF description ParaView opens. Nothing is gathered.
pub(crate) fn write_hdf5(
    world: &mpi::topology::SimpleCommunicator,
    staged: &mut Staged,
    setup: &Setup,
    x: &crate::petsc::PVec,
    coords: &crate::petsc::PVec,
) -> Result<()> {
    let l = &setup.lattice;
    let ids: Vec<i32> = setup
        .owned_old
        .iter()
        .map(|&p| setup.lattice.global_id(p) as i32)
        .collect();
    let bonds: Vec<i32> = (0..l.bonds.len())
        .filter(|&b| assembly::is_owned(l, &setup.map, setup.rank, b))
        .map(|b| &l.bonds[b])
        .flat_map(|b| {
            [
                setup.map.new_of_old[b.i as usize] as i32,
                setup.map.new_of_old[b.j as usize] as i32,
            ]
        })
        .collect();
    let path = staged.work_dir().join("result.h5");
    // The displacement with z = 0 (ParaView warps by 3-component vectors).
    let u3 = crate::petsc::PVec::mpi(3 * ids.len(), 3)?;
    x.read(|xs| {
        u3.write(|d| {
            for k in 0..ids.len() {
                d[3 * k..3 * k + 3].copy_from_slice(&[xs[2 * k], xs[2 * k + 1], 0.0]);
            }
        })
    })??;
    // Every call is collective: a failure (PETSc's, on every rank alike
    // for a file that cannot be created) is agreed before the next one.
    // A failure inside HDF5 on one rank alone, in the middle of PETSc's
    // own collective writes, cannot be recovered from here.
    let written = (|| -> Result<()> {
        let h5 = crate::petsc::Hdf5::create(&path)?;
        h5.write_vec(coords, "coordinates")?;
        h5.write_vec(&u3, "displacement")?;
        h5.write_ints(&ids, 1, "particle_id")?;
        h5.write_ints(&bonds, 2, "bonds")?;
        Ok(())
    })();
    crate::comm::agree(world, written)?;
    let mut nb = 0u64;
    world.all_reduce_into(
        &((bonds.len() / 2) as u64),
        &mut nb,
        mpi::collective::SystemOperation::sum(),
    );
    let n = setup.n_particles;
    let written = if setup.rank == 0 {
        staged.write("result.xmf", |w| write_xdmf(w, n, nb as usize))
    } else {
        Ok(())
    };
    crate::comm::agree(world, written)
}

/// The XDMF (3) description of result.h5: the bonds as 2-point polylines
/// on the particles, with the displacement and the particle ids.
fn write_xdmf(w: &mut dyn std::io::Write, n: usize, nb: usize) -> std::io::Result<()> {
    let item = |dims: &str, ty: &str, prec: u8, set: &str| {
        format!("<DataItem Dimensions=\"{dims}\" NumberType=\"{ty}\" Precision=\"{prec}\" Format=\"HDF\">result.h5:/{set}</DataItem>")
    };
    writeln!(w, "<?xml version=\"1.0\" ?>")?;
    writeln!(w, "<Xdmf Version=\"3.0\">")?;
    writeln!(w, "<Domain>")?;
    writeln!(w, "<Grid Name=\"lattice\" GridType=\"Uniform\">")?;
    writeln!(
        w,
        "<Topology TopologyType=\"Polyline\" NodesPerElement=\"2\" NumberOfElements=\"{nb}\">"
    )?;
    writeln!(w, "{}", item(&format!("{nb} 2"), "Int", 4, "bonds"))?;
    writeln!(w, "</Topology>")?;
    writeln!(w, "<Geometry GeometryType=\"XY\">")?;
    writeln!(w, "{}", item(&format!("{n} 2"), "Float", 8, "coordinates"))?;
    writeln!(w, "</Geometry>")?;
    writeln!(
        w,
        "<Attribute Name=\"displacement\" AttributeType=\"Vector\" Center=\"Node\">"
    )?;
    writeln!(w, "{}", item(&format!("{n} 3"), "Float", 8, "displacement"))?;
    writeln!(w, "</Attribute>")?;
    writeln!(
        w,
        "<Attribute Name=\"particle_id\" AttributeType=\"Scalar\" Center=\"Node\">"
    )?;
    writeln!(w, "{}", item(&format!("{n} 1"), "Int", 4, "particle_id"))?;
    writeln!(w, "</Attribute>")?;
    writeln!(w, "</Grid>")?;
    writeln!(w, "</Domain>")?;
    writeln!(w, "</Xdmf>")
}

/// The file name of rank `r`'s piece of result.pvtu.
pub(crate) fn piece_name(r: usize) -> String {
    format!("result_{r}.vtu")
}

/// The arrays of a lattice grid (one rank's piece of result.pvtu, or a
/// whole fracture frame): per point the displacement, the particle's id,
/// its ghost flag, strain, stress and von Mises stress (and damage in
/// fracture runs); per bond (a line cell) its type, spring forces (and
/// damage).
pub(crate) struct LatticeArrays {
    /// Points of the grid.
    pub points: Vec<[f64; 2]>,
    displacement: Vec<f64>,
    ids: Vec<u32>,
    ghost: Vec<u8>,
    fields: crate::post::ParticleFields,
    pub(crate) particle_damage: Option<Vec<f64>>,
    connectivity: Vec<u32>,
    bond_type: Vec<u8>,
    normal_force: Vec<f64>,
    shear_force: Vec<f64>,
    bond_damage: Option<Vec<f64>>,
    /// Field data: one value per grid.
    pub field_data: Vec<(&'static str, f64)>,
}

/// Per bond of a lattice grid: its two ends (in the grid's numbering),
/// type, spring forces and (fracture) whether it is broken.
pub(crate) struct BondCells {
    pub pairs: Vec<[u32; 2]>,
    pub bond_type: Vec<u8>,
    pub normal_force: Vec<f64>,
    pub shear_force: Vec<f64>,
    pub broken: Option<Vec<bool>>,
}

impl LatticeArrays {
    /// The grid of the particles `ids` (owned first, then `ghosts` more)
    /// of `setup`'s lattice under `u` (every particle's displacement), and
    /// `cells` on them. Strain and stress come from the triangles still
    /// material (`triangle_intact`, the crack's per triangle, in fracture).
    pub(crate) fn new(
        setup: &Setup,
        u: &[[f64; 2]],
        ids: Vec<u32>,
        ghosts: usize,
        cells: BondCells,
        triangle_intact: Option<&[bool]>,
    ) -> LatticeArrays {
        let l = &setup.lattice;
        let s = &setup.scene;
        let intact = |t: usize| triangle_intact.is_none_or(|i| i[t]);
        // The whole triangulation, or (once each rank keeps only its own
        // bonds) the triangles around this rank's piece.
        let triangles = if l.triangles.is_empty() {
            &setup.piece_triangles
        } else {
            &l.triangles
        };
        let fields = crate::post::particle_fields(&l.points, triangles, u, &ids, s.e, s.nu, s.plane, intact);
        let particle_damage = cells
            .broken
            .as_ref()
            .map(|b| crate::post::particle_damage(ids.len(), &cells.pairs, b));
        let bond_damage = cells
            .broken
            .as_ref()
            .map(|b| b.iter().map(|&x| f64::from(u8::from(x))).collect());
        let n_owned = ids.len() - ghosts;
        LatticeArrays {
            points: ids.iter().map(|&p| l.points[p as usize]).collect(),
            displacement: ids
                .iter()
                .flat_map(|&p| [u[p as usize][0], u[p as usize][1], 0.0])
                .collect(),
            ghost: (0..ids.len()).map(|k| u8::from(k >= n_owned)).collect(),
            // The lattice's own ids (a rank's part numbers its particles).
            ids: ids.iter().map(|&p| l.global_id(p)).collect(),
            fields,
            particle_damage,
            connectivity: cells.pairs.iter().flatten().copied().collect(),
            bond_type: cells.bond_type,
            normal_force: cells.normal_force,
            shear_force: cells.shear_force,
            bond_damage,
            field_data: Vec::new(),
        }
    }

    /// The VTK grid of these arrays.
    pub(crate) fn grid(&self) -> crate::io::vtk::Grid<'_> {
        use crate::io::vtk::{Array, Grid, Values, VTK_LINE};
        fn flat9(v: &[[f64; 9]]) -> &[f64] {
            v.as_flattened()
        }
        let a = |name, components, values| Array {
            name,
            components,
            values,
        };
        let mut point_data = vec![
            a("displacement", 3, Values::F64(&self.displacement)),
            a("particle_id", 1, Values::U32(&self.ids)),
            a("vtkGhostType", 1, Values::U8(&self.ghost)),
            a("strain", 9, Values::F64(flat9(&self.fields.strain))),
            a("stress", 9, Values::F64(flat9(&self.fields.stress))),
            a("von_mises", 1, Values::F64(&self.fields.von_mises)),
        ];
        if let Some(d) = &self.particle_damage {
            point_data.push(a("damage", 1, Values::F64(d)));
        }
        let mut cell_data = vec![
            a("bond_type", 1, Values::U8(&self.bond_type)),
            a("normal_force", 1, Values::F64(&self.normal_force)),
            a("shear_force", 1, Values::F64(&self.shear_force)),
        ];
        if let Some(d) = &self.bond_damage {
            cell_data.push(a("damage", 1, Values::F64(d)));
        }
        Grid {
            points: &self.points,
            cell_type: VTK_LINE,
            nodes_per_cell: 2,
            connectivity: &self.connectivity,
            point_data,
            cell_data,
            field_data: self.field_data.clone(),
        }
    }
}

/// Stages this rank's piece of result.pvtu: the bonds it assembles, with
/// their type and spring forces, its particles and the ghost particles
/// those bonds reach; rank 0 also stages result.pvtu. Returns the strain
/// energy of its bonds.
pub(crate) fn write_piece(staged: &mut Staged, setup: &Setup, u: &[[f64; 2]]) -> Result<f64> {
    let (lattice, model) = (&setup.lattice, setup.scene.model);
    let mut energy = 0.0;
    let own = (0..lattice.bonds.len()).filter(|&b| assembly::is_owned(lattice, &setup.map, setup.rank, b));
    let (ids, ghosts, cells) = piece_cells(setup, own, None, |b| {
        let s = assembly::bond_state(lattice, b, model, setup.springs[b], u);
        energy += s.energy;
        (s.normal_force, s.shear_force)
    });
    energy += setup
        .bulk
        .iter()
        .map(|t| assembly::bulk_energy(&lattice.points, t, u))
        .sum::<f64>();
    let arrays = LatticeArrays::new(setup, u, ids, ghosts, cells, None);
    let grid = arrays.grid();
    let z = crate::io::vtk::Compression::default();
    staged.write(&piece_name(setup.rank), |w| {
        crate::io::vtk::write_grid(w, &grid, z)
    })?;
    if setup.rank == 0 {
        let names: Vec<String> = (0..setup.ranks).map(piece_name).collect();
        staged.write("result.pvtu", |w| crate::io::vtk::write_pvtu(w, &names, &grid, z))?;
    }
    Ok(energy)
}

/// A rank's piece of the lattice for ParaView: its own particles, then the
/// other ends of `bonds` (ghosts), and a cell per bond with `forces(b)`
/// (normal, shear) and, with `broken`, its flag. Returns the particles
/// (this lattice's numbering), how many are ghosts, and the cells.
pub(crate) fn piece_cells(
    setup: &Setup,
    bonds: impl Iterator<Item = usize>,
    broken: Option<&[bool]>,
    mut forces: impl FnMut(usize) -> (f64, f64),
) -> (Vec<u32>, usize, BondCells) {
    let lattice = &setup.lattice;
    let mut local = vec![u32::MAX; lattice.points.len()];
    let mut ids: Vec<u32> = setup.owned_old.clone();
    for (k, &p) in ids.iter().enumerate() {
        local[p as usize] = k as u32;
    }
    let n_owned = ids.len();
    let mut cells = BondCells {
        pairs: Vec::new(),
        bond_type: Vec::new(),
        normal_force: Vec::new(),
        shear_force: Vec::new(),
        broken: broken.map(|_| Vec::new()),
    };
    for b in bonds {
        let (n, s) = forces(b);
        cells.normal_force.push(n);
        cells.shear_force.push(s);
        if let (Some(v), Some(f)) = (cells.broken.as_mut(), broken) {
            v.push(f[b]);
        }
        let bond = &lattice.bonds[b];
        let mut end = |p: u32| {
            if local[p as usize] == u32::MAX {
                local[p as usize] = ids.len() as u32;
                ids.push(p);
            }
            local[p as usize]
        };
        cells.pairs.push([end(bond.i), end(bond.j)]);
        cells.bond_type.push(if bond.is_type2() { 2u8 } else { 1 });
    }
    let ghosts = ids.len() - n_owned;
    (ids, ghosts, cells)
}

/// The part of summary.json that every runner writes (lattice, fracture
/// and FEM): provenance, the scene and material, the solve and its cost.
#[allow(clippy::too_many_arguments)]
pub(crate) fn common_json(
    scene: &Scene,
    ranks: usize,
    model: &str,
    info: &SolveInfo,
    energy: f64,
    u: &[[f64; 2]],
    [mallocs, nonzeros]: [f64; 2],
    times: &crate::stages::Stages,
) -> serde_json::Value {
    let umax = u.iter().map(|d| d[0].hypot(d[1])).fold(0.0, f64::max);
    serde_json::json!({
        "provenance": provenance(scene, ranks),
        "units": UNITS,
        "case": scene.name,
        "scene_file": scene.source.display().to_string(),
        "model": model,
        "plane": scene.plane.name(),
        "E": scene.e,
        "nu": scene.nu,
        "thickness": scene.thickness,
        "supports": scene.supports,
        "ranks": ranks,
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
        "wall_seconds": times.seconds_json(),
    })
}

/// summary.json of a lattice run: [`common_json`] and the lattice, its
/// statistics and springs.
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
    let mut s = common_json(
        scene,
        setup.ranks,
        scene.model.name(),
        info,
        energy,
        u,
        [mallocs, nonzeros],
        &setup.times,
    );
    // Where the particles came from: a generated lattice's structure, seed
    // and perturbation, or the mesh file (a mesh has none of the three).
    let source = match (&scene.geometry, &setup.mesh) {
        (crate::scene::Geometry::Mesh(p), Some(m)) => serde_json::json!({
            "source": {
                "mesh": p.display().to_string(),
                "format": m.format.to_string(),
                "triangle_types": m.triangle_types,
                "higher_order_vertices_only": m.triangle_types.iter().any(|&t| t != 2),
            },
            "h_from": if scene.h_from_mesh { "the mesh's mean nearest-neighbour distance" } else { "lattice.h" },
        }),
        _ => serde_json::json!({
            "source": "generated",
            "structure": scene.structure.name(),
            "seed": scene.seed,
            "perturbation": scene.perturbation,
        }),
    };
    merge(&mut s, source);
    let lattice_part = serde_json::json!({
        "h": scene.h,
        "h_mean_nn": stats.h_mean_nn,
        "n_particles": setup.n_particles,
        "n_bonds": stats.n_bonds,
        "n_type1": stats.n_type1,
        "n_type2": stats.n_type2,
        "n_mls_fallback": stats.n_mls_fallback,
        "min_angle_deg": stats.min_angle_deg,
        "n_sliver_triangles": stats.n_sliver_triangles,
        "n_triangles": stats.n_triangles,
        "area": lattice.area,
        "alpha": alpha,
        "k_n": sp.k_n,
        "k_s": sp.k_s,
        "springs": setup.springs_info,
        "partition": setup.partition_info,
    });
    merge(&mut s, setup.lattice_info.clone());
    merge(&mut s, lattice_part);
    s
}

/// Adds `more`'s keys to the object `into`.
pub(crate) fn merge(into: &mut serde_json::Value, more: serde_json::Value) {
    if let (Some(a), serde_json::Value::Object(b)) = (into.as_object_mut(), more) {
        a.extend(b);
    }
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

    #[test]
    fn options_split_into_names_and_values() {
        let v = super::split_options("-ksp_rtol 1e-3 -ksp_monitor -shift -2.5 -x .5 -pc_type gamg");
        let s = |a: &str| Some(a.to_string());
        assert_eq!(
            v,
            vec![
                ("-ksp_rtol".into(), s("1e-3")),
                ("-ksp_monitor".into(), None),
                ("-shift".into(), s("-2.5")),
                ("-x".into(), s(".5")),
                ("-pc_type".into(), s("gamg")),
            ]
        );
    }
}
