//! Our command-line options, read from PETSc's options database so that
//! they share one command line (and `-options_file`) with PETSc's own.
//! Raw option values become typed [`Settings`] here, once.

use crate::error::{Error, Result};
use crate::petsc::{Options, PetscError};
use crate::scene::{FractureOverrides, Overrides};
use std::path::PathBuf;

/// What an option's value is (how it is parsed and checked).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A word or name, checked where it is used (the scene's keys).
    Text,
    /// A real number.
    Real,
    /// An integer.
    Integer,
    /// A boolean: true/false, 1/0, yes/no, on/off; alone, true.
    Flag,
    /// A directory of its own (not `.`, `..` or `/`).
    Directory,
    /// A file path (non-empty).
    File,
}

impl Kind {
    /// How `-help` names it.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Text => "text",
            Kind::Real => "real",
            Kind::Integer => "integer",
            Kind::Flag => "bool",
            Kind::Directory => "dir",
            Kind::File => "file",
        }
    }
}

/// Which runs read an option.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Used {
    /// Every run.
    Run,
    /// Lattice runs (DLSM, CLSM).
    Lattice,
    /// The FEM models.
    Fem,
    /// Scenes with the effect `fracture` (given elsewhere: refused).
    Fracture,
    /// The `-plot_load` utility.
    Utility,
}

impl Used {
    /// How `-help` names it.
    pub fn name(self) -> &'static str {
        match self {
            Used::Run => "all runs",
            Used::Lattice => "lattice runs",
            Used::Fem => "FEM runs",
            Used::Fracture => "fracture",
            Used::Utility => "the -plot_load utility",
        }
    }
}

/// One of our options: the one table that parsing, `-help`, README's list
/// and the per-effect check are built from.
#[derive(Debug, Clone, Copy)]
pub struct OptionSpec {
    /// `-name`.
    pub name: &'static str,
    /// How the value is parsed.
    pub kind: Kind,
    /// The default, as `-help` shows it.
    pub default: &'static str,
    /// Which runs read it.
    pub used: Used,
    /// What it does.
    pub help: &'static str,
}

const fn spec(
    name: &'static str,
    kind: Kind,
    default: &'static str,
    used: Used,
    help: &'static str,
) -> OptionSpec {
    OptionSpec {
        name,
        kind,
        default,
        used,
        help,
    }
}

use Kind::{Directory, File, Flag, Integer, Real, Text};
use Used::{Fem, Fracture, Lattice, Run, Utility};

/// Our options (PETSc's own are PETSc's: -ksp_type, -pc_type, ...).
pub const OPTIONS: &[OptionSpec] = &[
    spec("-case", Text, "square_hole", Run, "scene: a name (meshes/NAME.toml) or a path to a .toml file"),
    spec("-model", Text, "scene's (dlsm)", Run, "model: dlsm | clsm (lattices) or fem1 | fem2 (P1 / P2 finite elements)"),
    spec("-fem_h", Real, "scene's h", Fem, "FEM: mesh spacing (m), > 0, independent of the lattice's"),
    spec("-reference", File, "none", Run, "a fem_solution.json to measure the result against (Err in summary.json)"),
    spec("-reference_cache", Directory, "none", Run, "where `make study` cached P2 references (out/refs): a matching one is used if -reference is not given"),
    spec("-E", Real, "scene's", Run, "Young's modulus (MPa), 1e-9 to 1e12"),
    spec("-nu", Real, "scene's", Run, "Poisson's ratio, -1 < nu < 0.5"),
    spec("-plane", Text, "scene's (stress)", Run, "stress | strain"),
    spec("-h", Real, "scene's", Run, "nominal lattice spacing (m), > 0; for a mesh, the length scale of point look-ups and calibration windows (default: its mean nearest-neighbour distance)"),
    spec("-structure", Text, "scene's (c)", Lattice, "lattice structure: a | b | c | d (docs/SCENES.md); refused for a mesh"),
    spec("-seed", Integer, "scene's (1)", Run, "seed of the random structures a, c, d (>= 0; FEM: of the mesh's point set); refused for a mesh"),
    spec("-perturbation", Real, "scene's (0.2)", Lattice, "largest random shift of structures c and d, in units of h, in [0, 0.35]; refused for a mesh"),
    spec("-springs", Text, "local (DLSM), paper (CLSM)", Lattice, "bond springs: paper (one alpha, Eq. 29) | local (alpha_b = l_b^2 / A_b per bond)"),
    spec("-calibrate", Flag, "true for DLSM", Lattice, "fit the springs so that windows of the solved lattice (a mesh's too) show the requested E and nu"),
    spec("-bulk", Flag, "true for DLSM elastic runs", Lattice, "where nu needs k_s < 0, keep k_s >= 0 and add a triangle bulk term kappa (tr eps)^2 / 2 instead (positive semi-definite by construction)"),
    spec("-supports", Text, "scene's", Run, "support variant of the scene, one of its support_variants (e.g. clamped | paper for beam_bending)"),
    spec("-out", Directory, "out/NAME", Run, "output directory (not ., .. or /), replaced whole by the run's result"),
    spec("-partitioner", Text, "metis", Run, "metis (k-way on rank 0, broadcast; replicated layout only), ptscotch (PT-Scotch through PETSc's MatPartitioning, in parallel; in the distributed layout it repartitions the Hilbert parts and the particles move to their new owners) or hilbert (equal counts along a Hilbert curve, on every rank: near-free, a larger edge cut; the distributed layout's default)"),
    spec("-lattice_layout", Text, "replicated", Run, "replicated (every rank builds the whole lattice), distributed (each rank places only its own particles and builds only the triangles, bonds, stencils and springs around them; generated lattices, Hilbert parts unless -partitioner ptscotch) or auto (distributed on several ranks for generated lattices of about 1e6 particles or more whose point selectors are boundary corners, without -partitioner metis; replicated otherwise)"),
    spec("-hdf5", Flag, "false", Run, "elastic runs: also write result.h5 (parallel HDF5: coordinates, displacement, ids, bonds) and result.xmf for ParaView"),
    spec("-csv_max_particles", Integer, "10000000", Run, "elastic runs: particles.csv only up to N particles; above, result.h5 + result.xmf instead; distributed fracture runs: particles.csv and the crack pictures only up to N particles (result.pvtu always)"),
    spec("-vtk_compression", Integer, "1", Run, "zlib level of the ParaView files, 1 (fastest) to 9 (smallest); 0: uncompressed"),
    spec("-solver_fallback", Flag, "true, false if -ksp_type or -pc_type is given", Run, "retry a failed iterative solve with MUMPS LDL^T (summary.json fallback says why)"),
    spec("-stability_check", Text, "auto", Run, "elastic runs with k_s < 0: certificate (LOBPCG + GAMG bounds the smallest eigenvalue; definite: CG + GAMG solves, inconclusive: MUMPS), inertia (MUMPS LDL^T's inertia) or auto (inertia below 500000 particles, certificate from there: faster from about 1e6, and half the memory or less)"),
    spec("-memory_check", Flag, "true", Run, "refuse a run whose estimated memory exceeds what the node or ulimit -v allows"),
    spec("-gamma_t", Real, "scene's", Fracture, "limit normal deformation of a bond (m), > 0 (the paper's criterion)"),
    spec("-fracture_energy", Real, "scene's", Fracture, "fracture energy G_f (MPa m), > 0: each bond's limit from its length, area and spring, so that a unit of crack costs G_f at any h"),
    spec("-fracture_calibrate", Flag, "true", Fracture, "with -fracture_energy: scale every bond's limit so that the lattice's toughness, measured on a cracked patch, is sqrt(G_f E')"),
    spec("-fracture_steps", Integer, "scene's (100)", Fracture, "number of load steps (steps control; events do not read it)"),
    spec("-fracture_policy", Text, "scene's (most_overloaded)", Fracture, "most_overloaded | all (steps control)"),
    spec("-fracture_control", Text, "scene's (events with -fracture_energy, steps with -gamma_t)", Fracture, "steps (equal load steps) | events (the load scaled so that one bond at a time reaches its limit; the path may snap back)"),
    spec("-fracture_stencils", Text, "scene's (crack)", Fracture, "crack (stencils stop at the crack) | delete (only the bond goes)"),
    spec("-weibull_modulus", Real, "none", Fracture, "Weibull modulus of per-bond strength (mean: the bond's limit)"),
    spec("-weibull_seed", Integer, "1", Fracture, "seed of the strength draw"),
    spec("-checkpoint_every", Integer, "0", Fracture, "write a checkpoint every N steps or events (0: never)"),
    spec("-fracture_frames", Integer, "50", Fracture, "at most N ParaView frames, spread over the run (0: none)"),
    spec("-fracture_pc_reuse", Integer, "5", Fracture, "reuse the preconditioner for at most N solves (iterative solver)"),
    spec("-fracture_solver", Text, "scene's (iterative)", Fracture, "iterative (CG + GAMG from the last solution; MUMPS where k_s < 0) | direct (MUMPS LDL^T after every break, its analysis kept; as fast or faster from 1e4 particles)"),
    spec("-fracture_full_reassembly", Flag, "false", Fracture, "re-assemble everything after each break (for comparison)"),
    spec("-restart", Directory, "none", Fracture, "continue from the checkpoint in this output directory"),
    spec("-plot_load", Text, "none", Utility, "A/load.csv:label,B/load.csv:label: draw load curves of finished fracture runs (with -plot_out), and run nothing"),
    spec("-plot_out", File, "none", Utility, "the PNG (or .svg) that -plot_load draws"),
];

/// The table's entry for `name` (a name not in the table is a bug).
pub fn option_spec(name: &str) -> &'static OptionSpec {
    OPTIONS
        .iter()
        .find(|o| o.name == name)
        .unwrap_or_else(|| panic!("option {name} is not in options::OPTIONS"))
}

/// A parsed option value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// [`Kind::Text`].
    Text(String),
    /// [`Kind::Real`].
    Real(f64),
    /// [`Kind::Integer`].
    Integer(i64),
    /// [`Kind::Flag`].
    Flag(bool),
    /// [`Kind::Directory`] or [`Kind::File`].
    Path(PathBuf),
}

/// The options of the table that were given, each parsed by its kind.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Given(Vec<(&'static str, Value)>);

impl Given {
    /// Reads every option of [`OPTIONS`] from PETSc's database.
    pub fn read() -> Result<Given> {
        let mut v = Vec::new();
        for o in OPTIONS {
            let value = match o.kind {
                Kind::Text => opt(o.name, Options::string(o.name))?.map(Value::Text),
                Kind::Real => number::<f64>(o.name)?.map(Value::Real),
                Kind::Integer => number::<i64>(o.name)?.map(Value::Integer),
                Kind::Flag => flag(o.name)?.map(Value::Flag),
                Kind::Directory => directory(o.name)?.map(Value::Path),
                Kind::File => file(o.name)?.map(Value::Path),
            };
            if let Some(value) = value {
                v.push((o.name, value));
            }
        }
        Ok(Given(v))
    }
    fn get(&self, name: &str, kind: Kind) -> Option<&Value> {
        // A name not in the table, or read as another kind, is a bug: every
        // run reads every option, so any test run finds it.
        assert_eq!(option_spec(name).kind, kind, "option {name} read as {kind:?}");
        self.0.iter().find(|(n, _)| *n == name).map(|(_, v)| v)
    }
    /// A [`Kind::Text`] option.
    pub fn text(&self, name: &str) -> Option<String> {
        match self.get(name, Kind::Text) {
            Some(Value::Text(s)) => Some(s.clone()),
            _ => None,
        }
    }
    /// A [`Kind::Real`] option.
    pub fn real(&self, name: &str) -> Option<f64> {
        match self.get(name, Kind::Real) {
            Some(Value::Real(x)) => Some(*x),
            _ => None,
        }
    }
    /// A [`Kind::Integer`] option.
    pub fn integer(&self, name: &str) -> Option<i64> {
        match self.get(name, Kind::Integer) {
            Some(Value::Integer(x)) => Some(*x),
            _ => None,
        }
    }
    /// A [`Kind::Flag`] option.
    pub fn flag(&self, name: &str) -> Option<bool> {
        match self.get(name, Kind::Flag) {
            Some(Value::Flag(x)) => Some(*x),
            _ => None,
        }
    }
    /// A [`Kind::Directory`] option.
    pub fn directory(&self, name: &str) -> Option<PathBuf> {
        match self.get(name, Kind::Directory) {
            Some(Value::Path(p)) => Some(p.clone()),
            _ => None,
        }
    }
    /// A [`Kind::File`] option.
    pub fn file(&self, name: &str) -> Option<PathBuf> {
        match self.get(name, Kind::File) {
            Some(Value::Path(p)) => Some(p.clone()),
            _ => None,
        }
    }
    /// The names of the given options that `used` runs read.
    pub fn names_used_by(&self, used: Used) -> Vec<String> {
        self.0
            .iter()
            .filter(|(n, _)| option_spec(n).used == used)
            .map(|(n, _)| n.to_string())
            .collect()
    }
}

/// What the command line asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// `-case`.
    pub case: String,
    /// Scene overrides.
    pub overrides: Overrides,
    /// `-out`.
    pub out: Option<PathBuf>,
    /// `-restart`.
    pub restart: Option<PathBuf>,
    /// `-memory_check` (default true).
    pub memory_check: bool,
    /// `-reference`.
    pub reference: Option<PathBuf>,
    /// `-reference_cache`.
    pub reference_cache: Option<PathBuf>,
    /// `-fem_h`.
    pub fem_h: Option<f64>,
    /// `-plot_load` and `-plot_out`.
    pub plot_load: Option<(String, Option<PathBuf>)>,
    /// `-hdf5` and `-csv_max_particles`.
    pub formats: crate::io::Formats,
    /// `-partitioner`.
    pub partitioner: crate::partition::Partitioner,
    /// `-lattice_layout`.
    pub layout: crate::partition::Layout,
    /// `-stability_check`.
    pub stability_check: crate::certificate::StabilityCheck,
    /// `-vtk_compression` (checked: 0 to 9).
    pub vtk_compression: crate::io::vtk::Compression,
    /// Every option of the table that was given.
    pub given: Given,
}

impl Settings {
    /// The given options that a run of this kind does not read (FEM-only
    /// options on a lattice run and the reverse, `-plot_out` without
    /// `-plot_load`), each with the runs that do read it. Fracture options
    /// on a scene without fracture are refused by the scene instead.
    pub fn ignored(&self, fem: bool, fracture: bool) -> Vec<(String, &'static str)> {
        self.given
            .0
            .iter()
            .filter_map(|(n, _)| {
                let used = option_spec(n).used;
                // Options of every run that some runs still do not read.
                let exception = match *n {
                    "-reference_cache" | "-memory_check" | "-lattice_layout" if fem => Some("lattice runs"),
                    "-solver_fallback" if fracture => Some("elastic and FEM runs"),
                    "-hdf5" | "-stability_check" if fracture || fem => Some("elastic runs"),
                    "-csv_max_particles" if fem => Some("lattice runs"),
                    "-csv_max_particles"
                        if fracture
                            && crate::partition::Layout::get() != crate::partition::Layout::Distributed =>
                    {
                        Some("elastic runs and distributed fracture runs")
                    }
                    _ => None,
                };
                if let Some(by) = exception {
                    return Some((n.to_string(), by));
                }
                let ignored = match used {
                    Used::Fem => !fem,
                    Used::Lattice => fem,
                    Used::Utility => self.plot_load.is_none(),
                    Used::Run | Used::Fracture => false,
                };
                ignored.then(|| (n.to_string(), used.name()))
            })
            .collect()
    }
}

fn opt<T>(name: &str, r: crate::petsc::Result<Option<T>>) -> Result<Option<T>> {
    r.map_err(|e| Error::Input(format!("option {name}: {}", e.message)))
}

/// A numeric option, parsed here (not by PETSc) so that a bad value gets
/// our message instead of a PETSc traceback.
fn number<T: std::str::FromStr>(name: &str) -> Result<Option<T>> {
    match opt(name, Options::string(name))? {
        None => Ok(None),
        Some(v) => v.trim().parse::<T>().map(Some).map_err(|_| {
            Error::Input(format!(
                "option {name}: '{v}' is not a valid {}",
                std::any::type_name::<T>()
            ))
        }),
    }
}

/// A boolean value as PETSc spells them: true/false, 1/0, yes/no, on/off
/// (any case); an empty value (a bare `-name`) is true.
pub fn parse_bool(v: &str) -> Option<bool> {
    match v.trim().to_ascii_lowercase().as_str() {
        "" | "true" | "1" | "yes" | "on" => Some(true),
        "false" | "0" | "no" | "off" => Some(false),
        _ => None,
    }
}

/// A boolean option, parsed here with PETSc's spellings ([`parse_bool`]).
fn flag(name: &str) -> Result<Option<bool>> {
    match opt(name, Options::string(name))? {
        None => Ok(None),
        Some(v) => parse_bool(&v).map(Some).ok_or_else(|| {
            Error::Input(format!(
                "option {name}: '{v}' is not a boolean (use true or false)"
            ))
        }),
    }
}

/// A directory option (`-out`, `-restart`): a value is required, and it
/// must name a directory of its own, not `.`, `..` or `/` (which would put
/// the results among whatever is there).
fn directory(name: &str) -> Result<Option<PathBuf>> {
    let Some(v) = opt(name, Options::string(name))? else {
        return Ok(None);
    };
    if v.trim().is_empty() {
        return Err(Error::Input(format!(
            "option {name} needs a directory name (got an empty value)"
        )));
    }
    let p = PathBuf::from(&v);
    if !p
        .components()
        .any(|c| matches!(c, std::path::Component::Normal(_)))
    {
        return Err(Error::Input(format!(
            "option {name}: '{v}' is not a directory of its own: give a new or existing subdirectory such as out/run1"
        )));
    }
    Ok(Some(p))
}

/// A file option: a value is required.
fn file(name: &str) -> Result<Option<PathBuf>> {
    match opt(name, Options::string(name))? {
        None => Ok(None),
        Some(v) if v.trim().is_empty() => Err(Error::Input(format!("option {name} needs a file name"))),
        Some(v) => Ok(Some(PathBuf::from(v))),
    }
}

/// PETSc's special values for a real option (left to PETSc).
fn petsc_keyword(v: &str) -> bool {
    matches!(
        v.trim().to_ascii_uppercase().as_str(),
        "DEFAULT" | "PETSC_DEFAULT" | "DECIDE" | "PETSC_DECIDE" | "DETERMINE" | "PETSC_DETERMINE"
    )
}

/// The option prefixes our solvers read PETSc's options under: the run's
/// solver (none), the direct fallback, the calibration's window solves
/// and the fracture toughness patch.
pub const SOLVER_PREFIXES: [&str; 4] = ["", "fallback_", "calibration_", "toughness_"];

/// Checks the KSP tolerances of the options database the way the scene file
/// checks `solver.rtol`, before PETSc sees them: `-ksp_rtol` in (0, 1),
/// `-ksp_atol` >= 0, `-ksp_max_it` >= 0 (also under the `fallback_` prefix).
pub fn check_solver_options() -> Result<()> {
    for prefix in SOLVER_PREFIXES {
        let name = format!("-{prefix}ksp_rtol");
        if let Some(v) = opt(&name, Options::string(&name))? {
            if !petsc_keyword(&v) {
                match v.trim().parse::<f64>() {
                    Ok(r) if r > 0.0 && r < 1.0 => {}
                    _ => {
                        return Err(Error::Input(format!(
                            "option {name}: the relative tolerance must be in (0, 1) (as the scene's solver.rtol), got '{v}'"
                        )))
                    }
                }
            }
        }
        let name = format!("-{prefix}ksp_atol");
        if let Some(v) = opt(&name, Options::string(&name))? {
            if !petsc_keyword(&v) {
                match v.trim().parse::<f64>() {
                    Ok(a) if a.is_finite() && a >= 0.0 => {}
                    _ => {
                        return Err(Error::Input(format!(
                            "option {name}: the absolute tolerance must be a finite number >= 0, got '{v}'"
                        )))
                    }
                }
            }
        }
        let name = format!("-{prefix}ksp_max_it");
        if let Some(v) = opt(&name, Options::string(&name))? {
            if !petsc_keyword(&v) {
                match v.trim().parse::<i32>() {
                    Ok(n) if n >= 0 => {}
                    _ => {
                        return Err(Error::Input(format!(
                            "option {name}: the iteration cap must be an integer >= 0, got '{v}'"
                        )))
                    }
                }
            }
        }
    }
    Ok(())
}

/// `-mat_type` other than AIJ is refused: the lattice's stiffness rows are
/// handed to PETSc as AIJ arrays (MatCreateMPIAIJWithSplitArrays, no
/// conversion), and the FEM matrix, though it reads `-mat_type`, fails as
/// BAIJ (no graph for GAMG) and as SBAIJ (it sets both triangles).
pub fn check_matrix_type() -> Result<()> {
    if let Some(t) = opt("-mat_type", Options::string("-mat_type"))? {
        if !matches!(
            t.trim().to_ascii_lowercase().as_str(),
            "aij" | "mpiaij" | "seqaij"
        ) {
            return Err(Error::Input(format!(
                "option -mat_type: '{t}' is not supported: the stiffness matrix is always AIJ (the lattice's rows are handed to PETSc as AIJ arrays; BAIJ has no graph for GAMG, SBAIJ keeps one triangle)"
            )));
        }
    }
    Ok(())
}

/// What a failed `PetscInitialize` means for the user: an unreadable
/// `-options_file` is bad input (exit 2), anything else a PETSc error.
pub fn init_error(e: PetscError) -> Error {
    if let Some(file) = e.message.strip_prefix("Unable to open options file ") {
        return Error::Input(format!("option -options_file: cannot read {}", file.trim()));
    }
    if e.message.starts_with("Missing filename for -options_file") {
        return Error::Input("option -options_file needs a file name".into());
    }
    Error::Petsc(e)
}

pub use crate::error::petsc_option_error;

/// Reads our options.
pub fn read() -> Result<Settings> {
    let g = Given::read()?;
    let case = g.text("-case").unwrap_or_else(|| "square_hole".into());
    if case.is_empty() {
        return Err(Error::Input("option -case needs a value".into()));
    }
    if let Some(h) = g.real("-fem_h") {
        if !(h > 0.0 && h.is_finite()) {
            return Err(Error::Input(format!(
                "option -fem_h: '{h}' is not a positive number"
            )));
        }
    }
    let overrides = Overrides {
        model: g.text("-model"),
        e: g.real("-E"),
        nu: g.real("-nu"),
        plane: g.text("-plane"),
        h: g.real("-h"),
        structure: g.text("-structure"),
        seed: g.integer("-seed"),
        perturbation: g.real("-perturbation"),
        springs: g.text("-springs"),
        calibrate: g.flag("-calibrate"),
        bulk: g.flag("-bulk"),
        supports: g.text("-supports"),
        fracture: FractureOverrides {
            gamma_t: g.real("-gamma_t"),
            fracture_energy: g.real("-fracture_energy"),
            calibrate: g.flag("-fracture_calibrate"),
            steps: g.integer("-fracture_steps"),
            policy: g.text("-fracture_policy"),
            control: g.text("-fracture_control"),
            stencils: g.text("-fracture_stencils"),
            weibull_modulus: g.real("-weibull_modulus"),
            weibull_seed: g.integer("-weibull_seed"),
            checkpoint_every: g.integer("-checkpoint_every"),
            frames: g.integer("-fracture_frames"),
            pc_reuse: g.integer("-fracture_pc_reuse"),
            solver: g.text("-fracture_solver"),
            full_reassembly: g.flag("-fracture_full_reassembly"),
            // The per-effect check (scene.rs) refuses these on a scene
            // without the effect.
            given: g.names_used_by(Used::Fracture),
        },
    };
    check_solver_options()?;
    check_matrix_type()?;
    let plot_load = g.text("-plot_load").map(|s| (s, g.file("-plot_out")));
    let vtk_compression = match g.integer("-vtk_compression").unwrap_or(1) {
        0 => crate::io::vtk::Compression::None,
        l @ 1..=9 => crate::io::vtk::Compression::Zlib(l as u32),
        l => {
            return Err(Error::Input(format!(
                "-vtk_compression {l}: must be 0 (uncompressed) or a zlib level 1 to 9"
            )))
        }
    };
    let csv_max = g.integer("-csv_max_particles").unwrap_or(10_000_000);
    let formats = crate::io::Formats {
        hdf5: g.flag("-hdf5").unwrap_or(false),
        csv_max_particles: u64::try_from(csv_max)
            .map_err(|_| Error::Input(format!("-csv_max_particles {csv_max}: must be >= 0")))?,
    };
    let partitioner = match g.text("-partitioner").as_deref().unwrap_or("metis") {
        "metis" => crate::partition::Partitioner::Metis,
        "ptscotch" => crate::partition::Partitioner::PtScotch,
        "hilbert" => crate::partition::Partitioner::Hilbert,
        other => {
            return Err(Error::Input(format!(
                "-partitioner {other}: must be metis, ptscotch or hilbert"
            )))
        }
    };
    let layout = match g.text("-lattice_layout").as_deref().unwrap_or("replicated") {
        "replicated" => crate::partition::Layout::Replicated,
        "distributed" => crate::partition::Layout::Distributed,
        // METIS, if the user chose it, is the replicated layout's.
        "auto" if g.text("-partitioner").is_some_and(|p| p == "metis") => {
            crate::partition::Layout::Replicated
        }
        "auto" => crate::partition::Layout::Auto,
        other => {
            return Err(Error::Input(format!(
                "-lattice_layout {other}: must be replicated, distributed or auto"
            )))
        }
    };
    if layout == crate::partition::Layout::Distributed && g.text("-partitioner").is_some_and(|p| p == "metis")
    {
        return Err(Error::Input(
            "-lattice_layout distributed cuts the lattice along the Hilbert curve as it is placed (no rank holds the graph METIS needs): leave -partitioner out, or give hilbert, or ptscotch to repartition the Hilbert parts in parallel".into(),
        ));
    }
    let check = g.text("-stability_check");
    let stability_check = match check.as_deref() {
        None => crate::certificate::StabilityCheck::Auto,
        Some(v) => crate::certificate::StabilityCheck::parse(v).ok_or_else(|| {
            Error::Input(format!(
                "-stability_check {v}: must be auto, certificate or inertia"
            ))
        })?,
    };
    Ok(Settings {
        case,
        overrides,
        out: g.directory("-out"),
        restart: g.directory("-restart"),
        memory_check: g.flag("-memory_check").unwrap_or(true),
        reference: g.file("-reference"),
        reference_cache: g.directory("-reference_cache"),
        fem_h: g.real("-fem_h"),
        plot_load,
        vtk_compression,
        formats,
        partitioner,
        layout,
        stability_check,
        given: g,
    })
}

/// Our part of `-help`, in PETSc's layout, from [`OPTIONS`].
pub fn help_text() -> String {
    let mut s = String::from("dlsm-petsc options (values override the scene file's):\n");
    for o in OPTIONS {
        s.push_str(&format!(
            "  {} <{}> ({}; {}): {}\n",
            o.name,
            o.default,
            o.kind.name(),
            o.used.name(),
            o.help
        ));
    }
    s.push_str("Solver options are PETSc's: -ksp_type, -pc_type, -pc_factor_mat_solver_type, -ksp_rtol,\n");
    s.push_str("-ksp_monitor, -ksp_view, -log_view, -options_file FILE, ... (listed below by PETSc);\n");
    s.push_str("the direct fallback reads them under -fallback_, the calibration's window solves under\n");
    s.push_str("-calibration_ and the fracture toughness patch under -toughness_.\n");
    s
}

#[cfg(test)]
mod tests {
    use super::parse_bool;

    #[test]
    fn booleans_as_petsc_spells_them() {
        for t in ["", "true", "TRUE", "1", "yes", "Yes", "on", "ON"] {
            assert_eq!(parse_bool(t), Some(true), "{t}");
        }
        for f in ["false", "False", "0", "no", "NO", "off", "Off"] {
            assert_eq!(parse_bool(f), Some(false), "{f}");
        }
        for bad in ["maybe", "2", "t", "y", "truee"] {
            assert_eq!(parse_bool(bad), None, "{bad}");
        }
    }
}
