//! Our command-line options, read from PETSc's options database so that
//! they share one command line (and `-options_file`) with PETSc's own.
//! Raw option values become typed [`Settings`] here, once.

use crate::error::{Error, Result};
use crate::petsc::{Options, PetscError};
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
    ("-E", "scene's", "Young's modulus (MPa), 1e-9 to 1e12"),
    ("-nu", "scene's", "Poisson's ratio, -1 < nu < 0.5"),
    ("-plane", "scene's (stress)", "stress | strain"),
    ("-h", "scene's", "nominal lattice spacing (m), > 0"),
    (
        "-structure",
        "scene's (c)",
        "lattice structure: a | b | c | d (docs/SCENES.md)",
    ),
    (
        "-seed",
        "scene's (1)",
        "seed of the random structures a, c, d (>= 0)",
    ),
    (
        "-supports",
        "scene's",
        "support variant of the scene, one of its support_variants (e.g. clamped | paper for beam_bending)",
    ),
    (
        "-out",
        "out/NAME",
        "output directory (not ., .. or /), replaced whole by the run's result",
    ),
    (
        "-bulk",
        "true for DLSM elastic runs",
        "where nu needs k_s < 0, keep k_s >= 0 and add a triangle bulk term kappa (tr eps)^2 / 2 instead (positive semi-definite by construction)",
    ),
    (
        "-memory_check",
        "true",
        "refuse a run whose estimated memory exceeds what the node or ulimit -v allows",
    ),
    (
        "-gamma_t",
        "scene's",
        "fracture: limit normal deformation of a bond (m), > 0 (the paper's criterion)",
    ),
    (
        "-fracture_energy",
        "scene's",
        "fracture: fracture energy G_f (MPa m), > 0: each bond's limit from its length, area and spring, so that a unit of crack costs G_f at any h",
    ),
    (
        "-fracture_calibrate",
        "true",
        "fracture, with -fracture_energy: scale every bond's limit so that the lattice's toughness, measured on a cracked patch, is sqrt(G_f E')",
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
        "fracture: Weibull modulus of per-bond strength (mean: the bond's limit)",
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
    /// `-memory_check` (default true).
    pub memory_check: bool,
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

/// PETSc's special values for a real option (left to PETSc).
fn petsc_keyword(v: &str) -> bool {
    matches!(
        v.trim().to_ascii_uppercase().as_str(),
        "DEFAULT" | "PETSC_DEFAULT" | "DECIDE" | "PETSC_DECIDE" | "DETERMINE" | "PETSC_DETERMINE"
    )
}

/// The option prefixes our solvers read PETSc's options under: the first
/// solver's (none) and the direct fallback's.
pub const SOLVER_PREFIXES: [&str; 2] = ["", "fallback_"];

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

/// A PETSc error raised while it read its options (`KSPSetFromOptions`,
/// a type set from `-ksp_type` ...) as bad input naming the option, where
/// PETSc's message says which one (`prefix` is the solver's options prefix).
pub fn petsc_option_error(e: PetscError, prefix: &str) -> Error {
    let m = e.message.as_str();
    let named = [
        ("requested KSP type", "ksp_type"),
        ("requested PC type", "pc_type"),
        ("Unknown Mat type", "mat_type"),
        ("Could not locate solver type", "pc_factor_mat_solver_type"),
        ("Could not locate a solver type", "pc_factor_mat_solver_type"),
        ("requested KSPGuess type", "ksp_guess_type"),
    ];
    for (pattern, option) in named {
        if m.contains(pattern) {
            return Error::Input(format!("option -{prefix}{option}: PETSc: {m}"));
        }
    }
    if e.function.ends_with("SetFromOptions") {
        return Error::Input(format!(
            "a PETSc option (-{prefix}ksp_*, -{prefix}pc_*, ...): PETSc: {m}"
        ));
    }
    Error::Petsc(e)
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
        calibrate: flag("-calibrate")?,
        bulk: flag("-bulk")?,
        supports: opt("-supports", Options::string("-supports"))?,
        fracture: FractureOverrides {
            gamma_t: number::<f64>("-gamma_t")?,
            fracture_energy: number::<f64>("-fracture_energy")?,
            calibrate: flag("-fracture_calibrate")?,
            steps: number::<i64>("-fracture_steps")?,
            policy: opt("-fracture_policy", Options::string("-fracture_policy"))?,
            stencils: opt("-fracture_stencils", Options::string("-fracture_stencils"))?,
            weibull_modulus: number::<f64>("-weibull_modulus")?,
            weibull_seed: number::<i64>("-weibull_seed")?,
            checkpoint_every: number::<i64>("-checkpoint_every")?,
            pc_reuse: number::<i64>("-fracture_pc_reuse")?,
            full_reassembly: flag("-fracture_full_reassembly")?,
            given: Vec::new(),
        },
    };
    let restart = directory("-restart")?;
    let mut overrides = overrides;
    for name in [
        "-gamma_t",
        "-fracture_energy",
        "-fracture_calibrate",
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
    let out = directory("-out")?;
    check_solver_options()?;
    check_matrix_type()?;
    if case.is_empty() {
        return Err(Error::Input("option -case needs a value".into()));
    }
    Ok(Settings {
        case,
        overrides,
        out,
        restart,
        memory_check: flag("-memory_check")?.unwrap_or(true),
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
