//! Our command-line options, read from PETSc's options database so that
//! they share one command line (and `-options_file`) with PETSc's own.
//! Raw option values become typed [`Settings`] here, once.

use crate::error::{Error, Result};
use crate::petsc::Options;
use crate::scene::Overrides;
use std::path::PathBuf;

/// Option name, default shown in -help, and description.
pub const OPTIONS: &[(&str, &str, &str)] = &[
    (
        "-case",
        "square_hole",
        "scene: a name (meshes/NAME.toml) or a path to a .toml file",
    ),
    ("-model", "scene's (dlsm)", "lattice model: dlsm | clsm"),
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
        supports: opt("-supports", Options::string("-supports"))?,
    };
    let out = opt("-out", Options::string("-out"))?.map(PathBuf::from);
    if case.is_empty() {
        return Err(Error::Input("option -case needs a value".into()));
    }
    Ok(Settings { case, overrides, out })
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
