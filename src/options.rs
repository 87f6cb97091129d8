//! Our command-line options, read from PETSc's options database so that
//! they share one command line (and `-options_file`) with PETSc's own.
//! Raw option values become typed [`Settings`] here, once.

use crate::error::{Error, Result};
use crate::petsc::Options;
use crate::scene::{FractureOverrides, Overrides};
use std::path::PathBuf;

/// Option name, default shown in -help, and description.
pub const OPTIONS: &[(&str, &str, &str)] = &[
    (
        "-case",
        "square_hole",
        "scene: a name (meshes/NAME.toml) or a path to a .toml file",
    ),
    (
        "-model",
        "scene's (dlsm)",
        "model: dlsm | clsm (lattices) or fem1 | fem2 (P1 / P2 finite elements)",
    ),
    (
        "-fem_h",
        "scene's h",
        "FEM: mesh spacing (independent of the lattice's)",
    ),
    (
        "-reference",
        "none",
        "a fem_solution.json to measure the lattice result against (Err in summary.json)",
    ),
    ("-E", "scene's", "Young's modulus (MPa), > 0"),
    ("-nu", "scene's", "Poisson's ratio, -1 < nu < 0.5"),
    ("-plane", "scene's (stress)", "stress | strain"),
    ("-h", "scene's", "nominal lattice spacing (m), > 0"),
    (
        "-structure",
        "scene's (c)",
        "lattice structure: a | b | c | d (SCENES.md)",
    ),
    (
        "-seed",
        "scene's (1)",
        "seed of the random structures a, c, d (>= 0)",
    ),
    (
        "-supports",
        "scene's",
        "support variant of the scene (e.g. clamped | paper for beam_bending)",
    ),
    ("-out", "out/CASE", "output directory"),
    (
        "-gamma_t",
        "scene's",
        "fracture: limit normal deformation of a bond (m), > 0",
    ),
    (
        "-fracture_steps",
        "scene's (100)",
        "fracture: number of load steps",
    ),
    (
        "-fracture_policy",
        "scene's (most_overloaded)",
        "fracture: most_overloaded | all",
    ),
    (
        "-fracture_stencils",
        "scene's (crack)",
        "fracture: crack (stencils stop at the crack) | delete (only the bond goes)",
    ),
    (
        "-weibull_modulus",
        "none",
        "fracture: Weibull modulus of per-bond strength (mean gamma_t)",
    ),
    ("-weibull_seed", "1", "fracture: seed of the strength draw"),
    (
        "-checkpoint_every",
        "0",
        "fracture: write a checkpoint every N steps (0: never)",
    ),
    (
        "-fracture_pc_reuse",
        "5",
        "fracture: reuse the preconditioner for at most N solves",
    ),
    (
        "-fracture_full_reassembly",
        "false",
        "fracture: re-assemble everything after each break (for comparison)",
    ),
    (
        "-restart",
        "none",
        "fracture: continue from the checkpoint in this output directory",
    ),
];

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

/// Reads our options.
pub fn read() -> Result<Settings> {
    let case = opt("-case", Options::string("-case"))?.unwrap_or_else(|| "square_hole".into());
    let overrides = Overrides {
        model: opt("-model", Options::string("-model"))?,
        e: number::<f64>("-E")?,
        nu: number::<f64>("-nu")?,
        plane: opt("-plane", Options::string("-plane"))?,
        h: number::<f64>("-h")?,
        structure: opt("-structure", Options::string("-structure"))?,
        seed: number::<i64>("-seed")?,
        perturbation: number::<f64>("-perturbation")?,
        springs: opt("-springs", Options::string("-springs"))?,
        calibrate: opt("-calibrate", Options::bool("-calibrate"))?,
        supports: opt("-supports", Options::string("-supports"))?,
        fracture: FractureOverrides {
            gamma_t: number::<f64>("-gamma_t")?,
            steps: number::<i64>("-fracture_steps")?,
            policy: opt("-fracture_policy", Options::string("-fracture_policy"))?,
            stencils: opt("-fracture_stencils", Options::string("-fracture_stencils"))?,
            weibull_modulus: number::<f64>("-weibull_modulus")?,
            weibull_seed: number::<i64>("-weibull_seed")?,
            checkpoint_every: number::<i64>("-checkpoint_every")?,
            pc_reuse: number::<i64>("-fracture_pc_reuse")?,
            full_reassembly: opt(
                "-fracture_full_reassembly",
                Options::bool("-fracture_full_reassembly"),
            )?,
            given: Vec::new(),
        },
    };
    let restart = opt("-restart", Options::string("-restart"))?.map(PathBuf::from);
    let mut overrides = overrides;
    for name in [
        "-gamma_t",
        "-fracture_steps",
        "-fracture_policy",
        "-fracture_stencils",
        "-weibull_modulus",
        "-weibull_seed",
        "-checkpoint_every",
        "-fracture_pc_reuse",
        "-fracture_full_reassembly",
        "-restart",
    ] {
        if Options::has(name)? {
            overrides.fracture.given.push(name.to_string());
        }
    }
    let out = opt("-out", Options::string("-out"))?.map(PathBuf::from);
    if case.is_empty() {
        return Err(Error::Input("option -case needs a value".into()));
    }
    Ok(Settings {
        case,
        overrides,
        out,
        restart,
    })
}

/// Our part of `-help`, in PETSc's layout.
pub fn help_text() -> String {
    let mut s = String::from("dlsm-petsc options (values override the scene file's):\n");
    for (name, default, text) in OPTIONS {
        s.push_str(&format!("  {name} <{default}>: {text}\n"));
    }
    s.push_str("Solver options are PETSc's: -ksp_type, -pc_type, -pc_factor_mat_solver_type, -ksp_rtol,\n");
    s.push_str("-ksp_monitor, -ksp_view, -log_view, -options_file FILE, ... (listed below by PETSc).\n");
    s
}
