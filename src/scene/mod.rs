//! Scene files: the one place where text becomes meaning. A TOML file is
//! read into raw serde structs (unknown keys rejected), command-line
//! overrides are applied, and every value is checked, with errors naming the
//! file and the key. Downstream code takes a validated [`Scene`].

use crate::error::{Error, Result};
use crate::lattice::geometry::{Cutout, Domain, Rect};
use crate::lattice::Structure;
use crate::physics::Plane;

pub use crate::bc::{BoundaryCondition, Profile, Selector};
pub use crate::fracture::spec::{
    BreakPolicy, Control, Criterion, FractureSolver, FractureSpec, StencilUpdate, Weibull,
};
pub use crate::physics::Model;
use std::path::{Path, PathBuf};

mod file;
mod validate;
pub use validate::parse;

/// A physical effect a scene asks for. Elasticity is always on; the driver
/// builds only what the listed effects need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Effect {
    /// Quasi-static bond breaking under a ramped load.
    Fracture,
}

impl Effect {
    /// Every known effect.
    pub const ALL: [Effect; 1] = [Effect::Fracture];
    /// The name in scene files and summary.json.
    pub fn name(self) -> &'static str {
        match self {
            Effect::Fracture => "fracture",
        }
    }
    /// Parses a name.
    pub fn parse(s: &str) -> Option<Effect> {
        Effect::ALL.into_iter().find(|e| e.name() == s)
    }
}

/// The plan for a scene: which runner the effects need. An elastic scene
/// never builds fracture state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Plan {
    /// One linear solve.
    Elastic,
    /// Load stepping with bond breaking.
    Fracture,
}

/// Chooses the runner from the scene's effects.
pub fn plan(scene: &Scene) -> Plan {
    if scene.effects.contains(&Effect::Fracture) {
        Plan::Fracture
    } else {
        Plan::Elastic
    }
}

/// Names of the effects that run for a plan (summary.json `effects`).
pub fn effect_names(plan: Plan) -> Vec<&'static str> {
    match plan {
        Plan::Elastic => vec!["elasticity"],
        Plan::Fracture => vec!["elasticity", Effect::Fracture.name()],
    }
}

/// A closed-form displacement field a scene is measured against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Exact {
    /// Timoshenko and Goodier's cantilever: length `l`, depth `d`, end load
    /// `p` (docs/SCENES.md cantilever_exact), with the scene's E and nu (plane stress).
    TimoshenkoCantilever {
        /// End load (resultant of the parabolic shear traction).
        p: f64,
        /// Length.
        l: f64,
        /// Depth.
        d: f64,
    },
}

impl Exact {
    /// The displacement at `x` for Young's modulus `e` and Poisson's ratio `nu`.
    pub fn eval(&self, x: [f64; 2], e: f64, nu: f64) -> [f64; 2] {
        match *self {
            Exact::TimoshenkoCantilever { p, l, d } => {
                let i = d * d * d / 12.0;
                let (x, y) = (x[0], x[1]);
                [
                    -p * y / (6.0 * e * i) * ((6.0 * l - 3.0 * x) * x + (2.0 + nu) * (y * y - d * d / 4.0)),
                    p / (6.0 * e * i)
                        * (3.0 * nu * y * y * (l - x)
                            + (4.0 + 5.0 * nu) * d * d * x / 4.0
                            + (3.0 * l - x) * x * x),
                ]
            }
        }
    }
    /// A name for summaries.
    pub fn name(&self) -> String {
        match self {
            Exact::TimoshenkoCantilever { p, l, d } => {
                format!("exact: Timoshenko-Goodier cantilever (P = {p}, L = {l}, D = {d})")
            }
        }
    }
}

/// Command-line values for the fracture effect.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FractureOverrides {
    /// `-gamma_t`.
    pub gamma_t: Option<f64>,
    /// `-fracture_energy`.
    pub fracture_energy: Option<f64>,
    /// `-fracture_calibrate`.
    pub calibrate: Option<bool>,
    /// `-fracture_steps`.
    pub steps: Option<i64>,
    /// `-fracture_policy`.
    pub policy: Option<String>,
    /// `-fracture_control`.
    pub control: Option<String>,
    /// `-fracture_stencils`.
    pub stencils: Option<String>,
    /// `-weibull_modulus`.
    pub weibull_modulus: Option<f64>,
    /// `-weibull_seed`.
    pub weibull_seed: Option<i64>,
    /// `-checkpoint_every`.
    pub checkpoint_every: Option<i64>,
    /// `-fracture_frames`.
    pub frames: Option<i64>,
    /// `-fracture_pc_reuse`.
    pub pc_reuse: Option<i64>,
    /// `-fracture_solver`.
    pub solver: Option<String>,
    /// `-fracture_full_reassembly`.
    pub full_reassembly: Option<bool>,
    /// Names of the options above that were given (for error messages).
    pub given: Vec<String>,
}

/// An output line: the particles of a boundary part, ordered along it.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputLine {
    /// File name stem: `line_NAME.csv`.
    pub name: String,
    /// The boundary part.
    pub on: String,
}

/// Where the particles come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// Generated in a rectangle with holes and notches.
    Generated(Domain),
    /// Read from a Gmsh .msh file (MSH 4.1 or 2.2, ASCII or binary).
    Mesh(PathBuf),
}

/// Every field, as derived, but a mesh scene's without the structure,
/// seed and perturbation that do not apply to it (summary.json's
/// `resolved_scene` is this text).
impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Destructured, so that a new field cannot be left out unseen.
        let Scene {
            name,
            source,
            model,
            fem,
            e,
            nu,
            plane,
            thickness,
            h,
            h_from_mesh,
            structure,
            seed,
            perturbation,
            springs,
            calibrate,
            calibrate_asked,
            bulk,
            geometry,
            supports,
            bcs,
            lines,
            rtol,
            effects,
            exact,
            fracture,
        } = self;
        let mut d = f.debug_struct("Scene");
        d.field("name", name)
            .field("source", source)
            .field("model", model)
            .field("fem", fem)
            .field("e", e)
            .field("nu", nu)
            .field("plane", plane)
            .field("thickness", thickness)
            .field("h", h)
            .field("h_from_mesh", h_from_mesh);
        if let Geometry::Generated(_) = geometry {
            d.field("structure", structure)
                .field("seed", seed)
                .field("perturbation", perturbation);
        }
        d.field("springs", springs)
            .field("calibrate", calibrate)
            .field("calibrate_asked", calibrate_asked)
            .field("bulk", bulk)
            .field("geometry", geometry)
            .field("supports", supports)
            .field("bcs", bcs)
            .field("lines", lines)
            .field("rtol", rtol)
            .field("effects", effects)
            .field("exact", exact)
            .field("fracture", fracture)
            .finish()
    }
}

impl Scene {
    /// "lattice structure c", or "the lattice of mesh FILE" (for messages).
    pub fn lattice_name(&self) -> String {
        match &self.geometry {
            Geometry::Generated(_) => format!("lattice structure {}", self.structure.name()),
            Geometry::Mesh(p) => format!("the lattice of mesh {}", p.display()),
        }
    }

    /// For a mesh without `lattice.h`: takes the lattice's mean
    /// nearest-neighbour distance as `h` (once the mesh is read).
    pub fn take_mesh_spacing(&mut self, lattice: &crate::lattice::Lattice) {
        if self.h_from_mesh {
            self.h = lattice.mean_nearest_neighbour();
        }
    }
}

/// A validated scene.
#[derive(Clone, PartialEq)]
pub struct Scene {
    /// Case name.
    pub name: String,
    /// The file it came from.
    pub source: PathBuf,
    /// Lattice model.
    pub model: Model,
    /// `Some(1)` or `Some(2)`: solve with P1 or P2 finite elements instead
    /// of a lattice (`-model fem1|fem2`).
    pub fem: Option<u8>,
    /// Young's modulus (MPa).
    pub e: f64,
    /// Poisson's ratio.
    pub nu: f64,
    /// Plane stress or strain.
    pub plane: Plane,
    /// Thickness Delta (m).
    pub thickness: f64,
    /// Nominal lattice spacing (m) of a generated lattice; for a mesh, the
    /// length scale of point look-ups and calibration windows: `lattice.h`
    /// if given, else the mesh's mean nearest-neighbour distance, set by
    /// [`Scene::take_mesh_spacing`] when the mesh is read (NaN before).
    pub h: f64,
    /// `h` is the mesh's own spacing (no `lattice.h` for a mesh).
    pub h_from_mesh: bool,
    /// Lattice structure.
    pub structure: Structure,
    /// Seed of the random structures.
    pub seed: u64,
    /// Radius of the random offset of structures c and d, in units of h.
    pub perturbation: f64,
    /// How bond springs follow the lattice.
    pub springs: crate::physics::springs::SpringRule,
    /// Calibrate the springs on windows of the lattice.
    pub calibrate: bool,
    /// Calibration was asked for (`lattice.calibrate`, `-calibrate`), not
    /// only the default: then a lattice without room for a window is an
    /// error rather than a run with uncalibrated springs.
    pub calibrate_asked: bool,
    /// Where nu needs it, a triangle bulk term instead of k_s < 0 (the
    /// shear springs stay >= 0): `-bulk`, `lattice.bulk`.
    pub bulk: bool,
    /// The geometry.
    pub geometry: Geometry,
    /// The support variant in use, if the scene has several.
    pub supports: Option<String>,
    /// Boundary conditions of that variant.
    pub bcs: Vec<BoundaryCondition>,
    /// Output lines.
    pub lines: Vec<OutputLine>,
    /// Default relative tolerance of the iterative solver.
    pub rtol: f64,
    /// Effects beyond elasticity, in the order listed.
    pub effects: Vec<Effect>,
    /// The exact solution, if the scene has one.
    pub exact: Option<Exact>,
    /// Fracture settings, present iff `effects` lists fracture.
    pub fracture: Option<FractureSpec>,
}

/// Values from the command line that override the file's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `-model`.
    pub model: Option<String>,
    /// `-E`.
    pub e: Option<f64>,
    /// `-nu`.
    pub nu: Option<f64>,
    /// `-plane`.
    pub plane: Option<String>,
    /// `-h`.
    pub h: Option<f64>,
    /// `-structure`.
    pub structure: Option<String>,
    /// `-seed`.
    pub seed: Option<i64>,
    /// `-perturbation`.
    pub perturbation: Option<f64>,
    /// `-springs`.
    pub springs: Option<String>,
    /// `-calibrate`.
    pub calibrate: Option<bool>,
    /// `-bulk`.
    pub bulk: Option<bool>,
    /// `-supports`.
    pub supports: Option<String>,
    /// Options of the fracture effect.
    pub fracture: FractureOverrides,
}

/// Accepted Young's modulus (MPa): measured on square_hole, E from 1e-10
/// to 1e100 solves as at 1e3 (same iterations), 1e-15 needs 7x the
/// iterations, 1e-50 gives a NaN stiffness matrix and 1e200 stalls CG; the
/// range keeps a wide margin and covers real solids in MPa (and in GPa).
pub const E_RANGE: (f64, f64) = (1e-9, 1e12);

/// Directories searched for `-case NAME`: `$DLSM_MESHES`, `./meshes`, and
/// the source tree's `meshes/`.
pub fn scene_dirs() -> Vec<PathBuf> {
    let mut v = Vec::new();
    if let Ok(d) = std::env::var("DLSM_MESHES") {
        v.push(PathBuf::from(d));
    }
    v.push(PathBuf::from("meshes"));
    v.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes"));
    v
}

/// Resolves `-case`: a path (contains `/` or ends in `.toml`) or a name
/// looked up as `NAME.toml` in [`scene_dirs`].
pub fn resolve_case(case: &str) -> Result<PathBuf> {
    if case.contains('/') || case.ends_with(".toml") {
        let p = PathBuf::from(case);
        if !p.is_file() {
            return Err(Error::Input(format!("-case {case}: no such scene file")));
        }
        return Ok(p);
    }
    for d in scene_dirs() {
        let p = d.join(format!("{case}.toml"));
        if p.is_file() {
            return Ok(p);
        }
    }
    let mut known: Vec<String> = scene_dirs()
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flatten()
        .filter_map(|e| {
            let p = e.ok()?.path();
            if p.extension()? != "toml" {
                return None;
            }
            Some(p.file_stem()?.to_string_lossy().into_owned())
        })
        .collect();
    known.sort();
    known.dedup();
    Err(Error::Input(format!(
        "-case {case}: no scene of that name (known scenes: {})",
        known.join(", ")
    )))
}

/// Reads, overrides and validates a scene file.
pub fn load(path: &Path, ov: &Overrides) -> Result<Scene> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::Input(format!("{}: cannot read scene file: {e}", path.display())))?;
    parse(&text, path, ov)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
[material]
E = 1000.0
nu = 0.2
[lattice]
h = 2.0
[geometry]
domain = [0, 0, 100, 100]
holes = [{ name = "hole", rect = [30, 30, 70, 70] }]
[[bc]]
on = "bottom"
uy = 0.0
[[bc]]
at = [0.0, 0.0]
ux = 0.0
[[bc]]
on = "top"
ty = -1.0
[[line]]
name = "hole_top"
on = "hole.top"
"#;

    fn p(text: &str) -> Result<Scene> {
        parse(text, Path::new("test.toml"), &Overrides::default())
    }

    #[test]
    fn good_scene_and_overrides() {
        let s = p(GOOD).unwrap();
        assert_eq!(s.structure, Structure::C);
        assert_eq!(s.bcs.len(), 3);
        let ov = Overrides {
            nu: Some(0.4),
            h: Some(1.0),
            structure: Some("b".into()),
            ..Default::default()
        };
        let s = parse(GOOD, Path::new("t.toml"), &ov).unwrap();
        assert_eq!((s.nu, s.h, s.structure), (0.4, 1.0, Structure::B));
    }

    fn err(text: &str) -> String {
        p(text).unwrap_err().to_string()
    }

    /// Two output lines with one name would write one file twice (and once
    /// made a commit fail half-way): refused at input.
    #[test]
    fn duplicate_line_names_are_refused() {
        let text = format!("{GOOD}[[line]]\nname = \"hole_top\"\non = \"top\"\n");
        let e = err(&text);
        assert!(e.contains("line[1].name") && e.contains("line[0]"), "{e}");
    }

    #[test]
    fn errors_name_file_and_key() {
        let e = err(&GOOD.replace("nu = 0.2", "nu = 0.5"));
        assert!(e.contains("test.toml") && e.contains("material.nu"), "{e}");
        let e = err(&GOOD.replace("E = 1000.0", "E = -1.0"));
        assert!(e.contains("material.E"), "{e}");
        let e = err(&GOOD.replace("h = 2.0", "h = 0.0"));
        assert!(e.contains("lattice.h"), "{e}");
        let e = err(&GOOD.replace("h = 2.0", "h = 50.0"));
        assert!(e.contains("smallest feature"), "{e}");
        let e = err(&GOOD.replace("on = \"top\"", "on = \"roof\""));
        assert!(e.contains("bc[2].on") && e.contains("roof"), "{e}");
        let e = err(&GOOD.replace("[lattice]", "[lattice]\ncolour = 3"));
        assert!(e.contains("colour"), "{e}");
        let e = err(&GOOD.replace("rect = [30, 30, 70, 70]", "rect = [90, 30, 130, 70]"));
        assert!(e.contains("hole 'hole'"), "{e}");
        let e = err(&GOOD.replace("nu = 0.2", "nu = \"x\""));
        assert!(e.contains("nu"), "{e}");
    }

    #[test]
    fn support_variants() {
        let text = GOOD.replace("[[bc]]\nat = [0.0, 0.0]\nux = 0.0", "[[bc]]\nat = [0.0, 0.0]\nux = 0.0\nsupports = \"paper\"\n[[bc]]\non = \"left\"\nux = 0.0\nsupports = \"clamped\"");
        let text = format!("support_variants = [\"clamped\", \"paper\"]\n{text}");
        assert!(err(&text).contains("choose one"));
        let text = format!("supports = \"clamped\"\n{text}");
        let s = p(&text).unwrap();
        assert_eq!(s.supports.as_deref(), Some("clamped"));
        assert_eq!(s.bcs.len(), 3);
    }

    #[test]
    fn misspelt_support_variants_are_errors() {
        let tagged = GOOD.replace(
            "[[bc]]\nat = [0.0, 0.0]\nux = 0.0",
            "[[bc]]\nat = [0.0, 0.0]\nux = 0.0\nsupports = \"paper\"\n[[bc]]\non = \"left\"\nux = 0.0\nsupports = \"clamped\"",
        );
        let declared = format!("supports = \"paper\"\nsupport_variants = [\"clamped\", \"paper\"]\n{tagged}");
        assert!(p(&declared).is_ok());
        // A tag that is no declared variant.
        let e = err(&declared.replacen("supports = \"paper\"\n[[bc]]", "supports = \"papr\"\n[[bc]]", 1));
        assert!(
            e.contains("bc[1].supports") && e.contains("'papr'") && e.contains("clamped, paper"),
            "{e}"
        );
        // Tags without a declaration.
        let e = err(&format!("supports = \"paper\"\n{tagged}"));
        assert!(
            e.contains("bc[1].supports") && e.contains("support_variants"),
            "{e}"
        );
        // A declared variant that no bc carries.
        let e = err(&declared.replace("[\"clamped\", \"paper\"]", "[\"clamped\", \"paper\", \"pinned\"]"));
        assert!(e.contains("support_variants[2]") && e.contains("pinned"), "{e}");
        // A selection that is no variant, from the file or the command line.
        let e = err(&declared.replacen("supports = \"paper\"", "supports = \"papr\"", 1));
        assert!(e.contains("key 'supports'") && e.contains("'papr'"), "{e}");
        let ov = Overrides {
            supports: Some("papr".into()),
            ..Default::default()
        };
        let e = parse(&declared, Path::new("t.toml"), &ov)
            .unwrap_err()
            .to_string();
        assert!(e.contains("-supports") && e.contains("clamped, paper"), "{e}");
    }

    #[test]
    fn scene_name_is_a_plain_file_name() {
        for bad in ["../up", "/abs", "a/b", ".hidden", "", "a\\b", "x y"] {
            let e = err(&GOOD.replace("name = \"t\"", &format!("name = {bad:?}")));
            assert!(e.contains("key 'name'"), "{bad}: {e}");
        }
        for good in ["t", "beam_bending", "run-2.a"] {
            assert!(
                p(&GOOD.replace("name = \"t\"", &format!("name = {good:?}"))).is_ok(),
                "{good}"
            );
        }
    }

    #[test]
    fn young_modulus_range() {
        for e in ["1e-300", "1e-10", "1e13", "1e300"] {
            let m = err(&GOOD.replace("E = 1000.0", &format!("E = {e}")));
            assert!(m.contains("material.E") && m.contains("[1e-9, 1e12]"), "{e}: {m}");
        }
        assert!(p(&GOOD.replace("E = 1000.0", "E = 2e5")).is_ok());
    }

    const FRACTURE: &str = "effects = [\"fracture\"]\n";

    #[test]
    fn fracture_settings_that_would_be_ignored() {
        let text = format!("{FRACTURE}{GOOD}\n[fracture]\ngamma_t = 0.01\nload_part = \"top\"\n");
        assert!(p(&text).is_ok());
        let e = err(&format!("{text}weibull_seed = 4\n"));
        assert!(
            e.contains("fracture.weibull_seed") && e.contains("weibull_modulus"),
            "{e}"
        );
        assert!(p(&format!("{text}weibull_seed = 4\nweibull_modulus = 6.0\n")).is_ok());
        let ov = Overrides {
            fracture: FractureOverrides {
                weibull_seed: Some(4),
                given: vec!["-weibull_seed".into()],
                ..Default::default()
            },
            ..Default::default()
        };
        let e = parse(&text, Path::new("t.toml"), &ov).unwrap_err().to_string();
        assert!(
            e.contains("-weibull_seed") && e.contains("-weibull_modulus"),
            "{e}"
        );
        for fem in ["fem1", "fem2"] {
            let ov = Overrides {
                model: Some(fem.into()),
                ..Default::default()
            };
            let e = parse(&text, Path::new("t.toml"), &ov).unwrap_err().to_string();
            assert!(e.contains("-model") && e.contains("elasticity only"), "{e}");
        }
    }

    #[test]
    fn polynomial_profile() {
        let pr = Profile::Poly {
            poly: vec![[2.0, 1.0, 0.0], [3.0, 0.0, 2.0]],
        };
        assert_eq!(pr.eval([2.0, 3.0]), 4.0 + 27.0);
        assert_eq!(pr.degree(), 2);
    }
}
