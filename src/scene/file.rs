//! The scene file's format: what a TOML scene may contain, read by serde
//! with unknown keys rejected. Nothing here is checked beyond its type;
//! `validate` turns it into a [`super::Scene`].

use crate::bc::Profile;
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScene {
    pub(super) name: String,
    #[serde(default)]
    pub(super) description: Option<String>,
    #[serde(default)]
    pub(super) model: Option<String>,
    #[serde(default)]
    pub(super) supports: Option<String>,
    #[serde(default)]
    pub(super) support_variants: Option<Vec<String>>,
    pub(super) material: RawMaterial,
    #[serde(default)]
    pub(super) lattice: RawLattice,
    pub(super) geometry: RawGeometry,
    #[serde(default)]
    pub(super) bc: Vec<RawBc>,
    #[serde(default)]
    pub(super) line: Vec<RawLine>,
    #[serde(default)]
    pub(super) solver: Option<RawSolver>,
    #[serde(default)]
    pub(super) effects: Vec<String>,
    #[serde(default)]
    pub(super) exact: Option<RawExact>,
    #[serde(default)]
    pub(super) fracture: Option<RawFracture>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawExact {
    pub(super) solution: String,
    #[serde(rename = "P")]
    pub(super) p: f64,
    #[serde(rename = "L")]
    pub(super) l: f64,
    #[serde(rename = "D")]
    pub(super) d: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFracture {
    #[serde(default)]
    pub(super) gamma_t: Option<f64>,
    #[serde(default)]
    pub(super) fracture_energy: Option<f64>,
    #[serde(default)]
    pub(super) calibrate: Option<bool>,
    #[serde(default)]
    pub(super) steps: Option<i64>,
    #[serde(default)]
    pub(super) policy: Option<String>,
    #[serde(default)]
    pub(super) control: Option<String>,
    #[serde(default)]
    pub(super) stencils: Option<String>,
    #[serde(default)]
    pub(super) weibull_modulus: Option<f64>,
    #[serde(default)]
    pub(super) weibull_seed: Option<i64>,
    #[serde(default)]
    pub(super) checkpoint_every: Option<i64>,
    #[serde(default)]
    pub(super) frames: Option<i64>,
    #[serde(default)]
    pub(super) load_part: Option<String>,
    #[serde(default)]
    pub(super) pc_reuse: Option<i64>,
    #[serde(default)]
    pub(super) solver: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMaterial {
    #[serde(rename = "E")]
    pub(super) e: f64,
    pub(super) nu: f64,
    #[serde(default)]
    pub(super) plane: Option<String>,
    #[serde(default)]
    pub(super) thickness: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLattice {
    #[serde(default)]
    pub(super) h: Option<f64>,
    #[serde(default)]
    pub(super) structure: Option<String>,
    #[serde(default)]
    pub(super) seed: Option<i64>,
    #[serde(default)]
    pub(super) perturbation: Option<f64>,
    #[serde(default)]
    pub(super) springs: Option<String>,
    #[serde(default)]
    pub(super) calibrate: Option<bool>,
    #[serde(default)]
    pub(super) bulk: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCutout {
    pub(super) name: String,
    pub(super) rect: [f64; 4],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGeometry {
    #[serde(default)]
    pub(super) domain: Option<[f64; 4]>,
    #[serde(default)]
    pub(super) holes: Vec<RawCutout>,
    #[serde(default)]
    pub(super) notches: Vec<RawCutout>,
    #[serde(default)]
    pub(super) mesh: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBc {
    #[serde(default)]
    pub(super) on: Option<String>,
    #[serde(default)]
    pub(super) at: Option<[f64; 2]>,
    #[serde(default)]
    pub(super) supports: Option<String>,
    #[serde(default)]
    pub(super) ux: Option<Profile>,
    #[serde(default)]
    pub(super) uy: Option<Profile>,
    #[serde(default)]
    pub(super) tx: Option<Profile>,
    #[serde(default)]
    pub(super) ty: Option<Profile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawLine {
    pub(super) name: String,
    pub(super) on: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSolver {
    #[serde(default)]
    pub(super) rtol: Option<f64>,
}
