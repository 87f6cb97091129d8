//! From a scene file's raw contents and the command line's overrides to a
//! validated [`Scene`]: every value checked, every error naming the file
//! and the key.

use super::file::*;
use super::*;

/// Parses and validates scene text (`path` names it in messages and anchors
/// relative mesh paths).
pub fn parse(text: &str, path: &Path, ov: &Overrides) -> Result<Scene> {
    let file = path.display().to_string();
    let raw: RawScene =
        toml::from_str(text).map_err(|e| Error::Input(format!("{file}: {}", e.to_string().trim_end())))?;
    let bad = |key: &str, msg: String| Error::Input(format!("{file}: key '{key}': {msg}"));

    let model_s = ov
        .model
        .clone()
        .or(raw.model.clone())
        .unwrap_or_else(|| "dlsm".into());
    let (model, fem) = match model_s.as_str() {
        "fem1" => (Model::Dlsm, Some(1)),
        "fem2" => (Model::Dlsm, Some(2)),
        m => (
            Model::parse(m)
                .ok_or_else(|| bad("model", format!("'{m}' is not one of dlsm, clsm, fem1, fem2")))?,
            None,
        ),
    };

    if !is_file_name(&raw.name) {
        return Err(bad(
            "name",
            format!(
                "{:?} must be a plain file name (letters, digits, '_', '-', '.', not starting with '.'): the default output directory is out/NAME",
                raw.name
            ),
        ));
    }

    let e = ov.e.unwrap_or(raw.material.e);
    let e_from = if ov.e.is_some() { " (option -E)" } else { "" };
    if !(e.is_finite() && e > 0.0) {
        return Err(bad(
            "material.E",
            format!("Young's modulus{e_from} must be > 0, got {e}"),
        ));
    }
    if !(E_RANGE.0..=E_RANGE.1).contains(&e) {
        return Err(bad(
            "material.E",
            format!(
                "Young's modulus{e_from} must be in [{:e}, {:e}] MPa, got {e:e}: the stiffness scales with E and the displacements with 1/E, and far outside this range the solve breaks down in double precision (E = 1e-50 gives a NaN stiffness matrix, 1e-300 underflows GAMG's eigenvalue estimate, 1e200 stalls CG)",
                E_RANGE.0, E_RANGE.1
            ),
        ));
    }
    let nu = ov.nu.unwrap_or(raw.material.nu);
    if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
        return Err(bad(
            "material.nu",
            format!("Poisson's ratio must satisfy -1 < nu < 0.5, got {nu}"),
        ));
    }
    let plane_s = ov
        .plane
        .clone()
        .or(raw.material.plane.clone())
        .unwrap_or_else(|| "stress".into());
    let plane = match plane_s.as_str() {
        "stress" => Plane::Stress,
        "strain" => Plane::Strain,
        other => {
            return Err(bad(
                "material.plane",
                format!("'{other}' is not one of stress, strain"),
            ))
        }
    };
    let thickness = raw.material.thickness.unwrap_or(1.0);
    if !(thickness.is_finite() && thickness > 0.0) {
        return Err(bad("material.thickness", format!("must be > 0, got {thickness}")));
    }
    // A generated lattice needs its spacing; a mesh brings its own (its
    // mean nearest-neighbour distance, measured when it is read), which a
    // given h replaces as the length scale of point look-ups and of the
    // calibration windows.
    let from_mesh = raw.geometry.mesh.is_some();
    let (h, h_from_mesh) = match ov.h.or(raw.lattice.h) {
        Some(h) if !(h.is_finite() && h > 0.0) => {
            return Err(bad("lattice.h", format!("lattice spacing must be > 0, got {h}")))
        }
        Some(h) => (h, false),
        None if from_mesh => (f64::NAN, true),
        None => {
            return Err(bad(
                "lattice.h",
                "missing: a generated lattice needs its spacing h (e.g. [lattice] h = 1.0)".into(),
            ))
        }
    };
    // A mesh's nodes are the particles: no structure, seed or perturbation
    // applies to them, and none is accepted as if it did.
    if from_mesh {
        for (key, option, file_has, option_has) in [
            (
                "lattice.structure",
                "-structure",
                raw.lattice.structure.is_some(),
                ov.structure.is_some(),
            ),
            (
                "lattice.seed",
                "-seed",
                raw.lattice.seed.is_some(),
                ov.seed.is_some(),
            ),
            (
                "lattice.perturbation",
                "-perturbation",
                raw.lattice.perturbation.is_some(),
                ov.perturbation.is_some(),
            ),
        ] {
            if file_has || option_has {
                return Err(bad(
                    key,
                    format!(
                        "{}the lattice is read from geometry.mesh, whose nodes are the particles: a structure, seed or perturbation does not apply to it; remove it",
                        if option_has { format!("option {option}: ") } else { String::new() }
                    ),
                ));
            }
        }
    }
    let st_s = ov
        .structure
        .clone()
        .or(raw.lattice.structure.clone())
        .unwrap_or_else(|| "c".into());
    let structure = Structure::parse(&st_s)
        .ok_or_else(|| bad("lattice.structure", format!("'{st_s}' is not one of a, b, c, d")))?;
    let seed_i = ov.seed.or(raw.lattice.seed).unwrap_or(1);
    let seed =
        u64::try_from(seed_i).map_err(|_| bad("lattice.seed", format!("must be >= 0, got {seed_i}")))?;
    // Defaults from the measurements in docs/ACCURACY.md: DLSM with local,
    // calibrated springs; CLSM (the paper's comparison model) with Eq. 27.
    let (springs_default, calibrate_default) = match model {
        Model::Dlsm => ("local", true),
        Model::Clsm => ("paper", false),
    };
    let springs_s = ov
        .springs
        .clone()
        .or(raw.lattice.springs.clone())
        .unwrap_or_else(|| springs_default.into());
    let springs = crate::physics::springs::SpringRule::parse(&springs_s).ok_or_else(|| {
        bad(
            "lattice.springs",
            format!("'{springs_s}' is not one of paper, local"),
        )
    })?;
    // Calibration measures windows of the lattice that is solved, a mesh's
    // too. Asked for, it must find one; by default, a mesh too small for a
    // window runs with uncalibrated springs (and says so).
    let calibrate_asked = ov.calibrate.or(raw.lattice.calibrate);
    let calibrate = calibrate_asked.unwrap_or(calibrate_default);
    // The bulk term replaces negative shear springs for DLSM; fracture keeps
    // the paper's bond-only model (a break would have to remove triangle
    // terms too).
    let fracture_scene = raw.effects.iter().any(|e| e == "fracture");
    let bulk = ov
        .bulk
        .or(raw.lattice.bulk)
        .unwrap_or(model == Model::Dlsm && !fracture_scene);
    if bulk && (model != Model::Dlsm || fracture_scene) {
        return Err(bad(
            "lattice.bulk",
            "the triangle bulk term (option -bulk) is for DLSM elastic runs; fracture and CLSM runs use negative shear springs where nu needs them".into(),
        ));
    }
    let perturbation = ov
        .perturbation
        .or(raw.lattice.perturbation)
        .unwrap_or(crate::lattice::generate::PERTURBATION);
    if !(perturbation > 0.0 && perturbation <= 0.45) {
        return Err(bad(
            "lattice.perturbation",
            format!("the offset radius of structures c and d must be in (0, 0.45] h, got {perturbation}"),
        ));
    }

    let geometry = match (&raw.geometry.domain, &raw.geometry.mesh) {
        (Some(_), Some(_)) => return Err(bad("geometry", "give either 'domain' or 'mesh', not both".into())),
        (None, None) => {
            return Err(bad(
                "geometry",
                "missing 'domain' (a rectangle [x0, y0, x1, y1]) or 'mesh'".into(),
            ))
        }
        (None, Some(m)) => {
            if !raw.geometry.holes.is_empty() || !raw.geometry.notches.is_empty() {
                return Err(bad(
                    "geometry",
                    "'holes' and 'notches' only apply to a generated 'domain'".into(),
                ));
            }
            let base = path.parent().unwrap_or(Path::new("."));
            Geometry::Mesh(base.join(m))
        }
        (Some(d), None) => {
            let cut = |c: &RawCutout| Cutout {
                name: c.name.clone(),
                rect: Rect::from_array(c.rect),
            };
            let dom = Domain {
                outer: Rect::from_array(*d),
                holes: raw.geometry.holes.iter().map(cut).collect(),
                notches: raw.geometry.notches.iter().map(cut).collect(),
            };
            dom.validate().map_err(|m| bad("geometry", m))?;
            let feature = dom.smallest_feature();
            if h > feature * (1.0 + 1e-9) {
                return Err(bad(
                    "lattice.h",
                    format!("h = {h:?} is larger than the smallest feature of the geometry ({feature}); the lattice could not resolve it"),
                ));
            }
            if dom.area() / (h * h) > 5e8 {
                return Err(bad(
                    "lattice.h",
                    format!("h = {h:?} would need more than 5e8 particles"),
                ));
            }
            Geometry::Generated(dom)
        }
    };

    // Support variants: the scene declares them once (`support_variants`);
    // bcs tagged `supports = "NAME"` apply only when that variant is
    // selected, untagged bcs always. A tag or a selection that names no
    // declared variant is an error, so a misspelling cannot become a new,
    // silently empty variant.
    let variants: Vec<String> = raw.support_variants.clone().unwrap_or_default();
    for (k, v) in variants.iter().enumerate() {
        if !is_plain_name(v) {
            return Err(bad(
                &format!("support_variants[{k}]"),
                format!("'{v}' must be letters, digits, '_' or '-'"),
            ));
        }
        if variants[..k].contains(v) {
            return Err(bad(
                &format!("support_variants[{k}]"),
                format!("'{v}' listed twice"),
            ));
        }
    }
    for (k, b) in raw.bc.iter().enumerate() {
        let Some(tag) = &b.supports else { continue };
        if variants.is_empty() {
            return Err(bad(
                &format!("bc[{k}].supports"),
                format!("tag '{tag}', but the scene declares no support_variants: list every variant at the top level, e.g. support_variants = [\"{tag}\", ...]"),
            ));
        }
        if !variants.contains(tag) {
            return Err(bad(
                &format!("bc[{k}].supports"),
                format!(
                    "'{tag}' is not a declared support variant (support_variants: {})",
                    variants.join(", ")
                ),
            ));
        }
    }
    for (k, v) in variants.iter().enumerate() {
        if !raw.bc.iter().any(|b| b.supports.as_ref() == Some(v)) {
            return Err(bad(
                &format!("support_variants[{k}]"),
                format!("variant '{v}' is declared, but no [[bc]] is tagged supports = \"{v}\""),
            ));
        }
    }
    let (chosen, from) = match (&ov.supports, &raw.supports) {
        (Some(s), _) => (Some(s.clone()), " (option -supports)"),
        (None, Some(s)) => (Some(s.clone()), ""),
        (None, None) => (None, ""),
    };
    let supports = match chosen {
        Some(s) if variants.contains(&s) => Some(s),
        Some(s) => {
            return Err(bad(
                "supports",
                if variants.is_empty() {
                    format!("'{s}'{from} given, but the scene defines no support variants")
                } else {
                    format!("'{s}'{from} is not one of {}", variants.join(", "))
                },
            ))
        }
        None if variants.is_empty() => None,
        None => {
            return Err(bad(
                "supports",
                format!("the scene has variants {}; choose one", variants.join(", ")),
            ))
        }
    };
    let part_names = match &geometry {
        Geometry::Generated(d) => Some(d.part_names()),
        Geometry::Mesh(_) => None,
    };
    let mut bcs = Vec::new();
    for (k, b) in raw.bc.iter().enumerate() {
        let key = format!("bc[{k}]");
        if b.supports.is_some() && b.supports != supports {
            continue;
        }
        let on = match (&b.on, b.at) {
            (Some(_), Some(_)) => return Err(bad(&key, "give either 'on' or 'at', not both".into())),
            (None, None) => {
                return Err(bad(
                    &key,
                    "missing 'on' (a boundary part) or 'at' (a point)".into(),
                ))
            }
            (Some(p), None) => {
                if let Some(names) = &part_names {
                    if !names.contains(p) {
                        return Err(bad(
                            &format!("{key}.on"),
                            format!("no boundary part '{p}' (parts: {})", names.join(", ")),
                        ));
                    }
                }
                Selector::Part(p.clone())
            }
            (None, Some(a)) => Selector::Point(a),
        };
        if b.ux.is_none() && b.uy.is_none() && b.tx.is_none() && b.ty.is_none() {
            return Err(bad(&key, "prescribes nothing: give ux, uy, tx or ty".into()));
        }
        if (b.ux.is_some() && b.tx.is_some()) || (b.uy.is_some() && b.ty.is_some()) {
            return Err(bad(
                &key,
                "a component cannot have both a displacement and a traction".into(),
            ));
        }
        if matches!(on, Selector::Point(_)) && (b.tx.is_some() || b.ty.is_some()) {
            return Err(bad(
                &key,
                "a traction needs a boundary part ('on'), not a point".into(),
            ));
        }
        for (c, p) in [("ux", &b.ux), ("uy", &b.uy), ("tx", &b.tx), ("ty", &b.ty)] {
            if let Some(p) = p {
                check_profile(p).map_err(|m| bad(&format!("{key}.{c}"), m))?;
            }
        }
        bcs.push(BoundaryCondition {
            on,
            ux: b.ux.clone(),
            uy: b.uy.clone(),
            tx: b.tx.clone(),
            ty: b.ty.clone(),
        });
    }
    if bcs.iter().all(|b| b.ux.is_none() && b.uy.is_none()) {
        return Err(bad(
            "bc",
            "no displacement is prescribed anywhere: the body would be free to move".into(),
        ));
    }
    let mut lines = Vec::new();
    for (k, l) in raw.line.iter().enumerate() {
        if let Some(names) = &part_names {
            if !names.contains(&l.on) {
                return Err(bad(
                    &format!("line[{k}].on"),
                    format!("no boundary part '{}'", l.on),
                ));
            }
        }
        if !is_plain_name(&l.name) {
            return Err(bad(
                &format!("line[{k}].name"),
                format!("'{}' must be letters, digits, '_' or '-'", l.name),
            ));
        }
        if let Some(j) = raw.line[..k].iter().position(|m| m.name == l.name) {
            return Err(bad(
                &format!("line[{k}].name"),
                format!(
                    "'{}' is also the name of line[{j}]: both would write line_{}.csv",
                    l.name, l.name
                ),
            ));
        }
        lines.push(OutputLine {
            name: l.name.clone(),
            on: l.on.clone(),
        });
    }
    let mut effects = Vec::new();
    for (k, e) in raw.effects.iter().enumerate() {
        let eff = Effect::parse(e).ok_or_else(|| {
            let known: Vec<&str> = Effect::ALL.iter().map(|e| e.name()).collect();
            bad(
                &format!("effects[{k}]"),
                format!(
                    "unknown effect '{e}' (known: elasticity is always on; {})",
                    known.join(", ")
                ),
            )
        })?;
        if effects.contains(&eff) {
            return Err(bad(
                &format!("effects[{k}]"),
                format!("effect '{e}' listed twice"),
            ));
        }
        effects.push(eff);
    }
    if let (Some(order), true) = (fem, effects.contains(&Effect::Fracture)) {
        let from = if ov.model.is_some() {
            " (option -model)"
        } else {
            ""
        };
        return Err(bad(
            "model",
            format!(
                "'fem{order}'{from} solves elasticity only, but the scene lists the effect 'fracture': use dlsm or clsm"
            ),
        ));
    }
    let fracture = if effects.contains(&Effect::Fracture) {
        let rf = raw.fracture.as_ref().ok_or_else(|| {
            bad(
                "fracture",
                "the scene lists the effect 'fracture' but has no [fracture] table (gamma_t or fracture_energy is required)"
                    .into(),
            )
        })?;
        Some(fracture_spec(rf, &ov.fracture, &bad, part_names.as_deref())?)
    } else {
        if raw.fracture.is_some() {
            return Err(bad(
                "fracture",
                "a [fracture] table, but the scene does not list the effect 'fracture' in 'effects'".into(),
            ));
        }
        if let Some(o) = ov.fracture.given.first() {
            return Err(Error::Input(format!(
                "option {o} belongs to the effect 'fracture', which scene {file} does not list in 'effects'"
            )));
        }
        None
    };
    let exact = match &raw.exact {
        None => None,
        Some(x) if x.solution == "timoshenko_cantilever" => {
            if plane != Plane::Stress {
                return Err(bad(
                    "exact.solution",
                    "the Timoshenko-Goodier solution is for plane stress".into(),
                ));
            }
            Some(Exact::TimoshenkoCantilever {
                p: x.p,
                l: x.l,
                d: x.d,
            })
        }
        Some(x) => {
            return Err(bad(
                "exact.solution",
                format!("'{}' is not one of timoshenko_cantilever", x.solution),
            ))
        }
    };
    let rtol_default = if fracture.is_some() { 1e-10 } else { 1e-8 };
    let rtol = raw.solver.as_ref().and_then(|s| s.rtol).unwrap_or(rtol_default);
    if !(rtol > 0.0 && rtol < 1.0) {
        return Err(bad("solver.rtol", format!("must be in (0, 1), got {rtol}")));
    }
    let _ = raw.description;
    Ok(Scene {
        name: raw.name,
        source: path.to_path_buf(),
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
        calibrate_asked: calibrate_asked.is_some(),
        bulk,
        geometry,
        supports,
        bcs,
        lines,
        rtol,
        effects,
        fracture,
        exact,
    })
}

fn fracture_spec(
    rf: &RawFracture,
    ov: &FractureOverrides,
    bad: &dyn Fn(&str, String) -> Error,
    part_names: Option<&[String]>,
) -> Result<FractureSpec> {
    // The criterion: the command line's choice wins over the scene's; each
    // of them names one.
    if ov.gamma_t.is_some() && ov.fracture_energy.is_some() {
        return Err(Error::Input(
            "options -gamma_t and -fracture_energy name two fracture criteria: give one".into(),
        ));
    }
    if ov.gamma_t.is_none() && ov.fracture_energy.is_none() {
        match (rf.gamma_t, rf.fracture_energy) {
            (Some(_), Some(_)) => {
                return Err(bad(
                    "fracture.fracture_energy",
                    "given with fracture.gamma_t: they are two criteria, give one".into(),
                ))
            }
            (None, None) => {
                return Err(bad(
                    "fracture",
                    "needs gamma_t (limit normal deformation, m) or fracture_energy (G_f, MPa m)".into(),
                ))
            }
            _ => {}
        }
    }
    let fracture_energy = if ov.gamma_t.is_some() {
        None
    } else {
        ov.fracture_energy.or(rf.fracture_energy)
    };
    if let Some(g) = fracture_energy {
        if !(g.is_finite() && g > 0.0) {
            return Err(bad(
                "fracture.fracture_energy",
                format!("the fracture energy must be > 0 (MPa m), got {g}"),
            ));
        }
    }
    let criterion = match fracture_energy {
        Some(g) => Criterion::Energy(g),
        None => {
            let gamma_t = ov.gamma_t.or(rf.gamma_t).unwrap_or(f64::NAN);
            if !(gamma_t.is_finite() && gamma_t > 0.0) {
                return Err(bad(
                    "fracture.gamma_t",
                    format!("the limit stretch must be > 0, got {gamma_t}"),
                ));
            }
            Criterion::Stretch(gamma_t)
        }
    };
    let steps = ov.steps.or(rf.steps).unwrap_or(100);
    if !(1..=1_000_000).contains(&steps) {
        return Err(bad(
            "fracture.steps",
            format!("must be between 1 and 1e6, got {steps}"),
        ));
    }
    let policy = pick(
        bad,
        "fracture.policy",
        ov.policy
            .as_deref()
            .or(rf.policy.as_deref())
            .unwrap_or("most_overloaded"),
        &[
            (&["most_overloaded", "one"], BreakPolicy::MostOverloaded),
            (&["all"], BreakPolicy::All),
        ],
    )?;
    // Events for the fracture energy (each break at criticality releases
    // what it dissipates); the paper's criterion keeps the paper's steps.
    let control = pick(
        bad,
        "fracture.control",
        ov.control
            .as_deref()
            .or(rf.control.as_deref())
            .unwrap_or(match criterion {
                Criterion::Energy(_) => "events",
                Criterion::Stretch(_) => "steps",
            }),
        &[(&["steps"], Control::Steps), (&["events"], Control::Events)],
    )?;
    if control == Control::Events && policy == BreakPolicy::All {
        return Err(bad(
            "fracture.policy",
            "'all' breaks every overloaded bond of a load step; with control = events one bond breaks per event: use most_overloaded or control = steps".into(),
        ));
    }
    let stencils = pick(
        bad,
        "fracture.stencils",
        ov.stencils
            .as_deref()
            .or(rf.stencils.as_deref())
            .unwrap_or("crack"),
        &[
            (&["crack"], StencilUpdate::Crack),
            (&["delete"], StencilUpdate::Delete),
        ],
    )?;
    let weibull = match ov.weibull_modulus.or(rf.weibull_modulus) {
        None if ov.weibull_seed.is_some() => {
            return Err(Error::Input(
                "option -weibull_seed needs -weibull_modulus (or fracture.weibull_modulus in the scene): the seed only draws Weibull strengths".into(),
            ))
        }
        None if rf.weibull_seed.is_some() => {
            return Err(bad(
                "fracture.weibull_seed",
                "given without fracture.weibull_modulus: the seed only draws Weibull strengths".into(),
            ))
        }
        None => None,
        Some(m) if m.is_finite() && m > 0.0 => {
            let seed = ov.weibull_seed.or(rf.weibull_seed).unwrap_or(1);
            let seed = u64::try_from(seed)
                .map_err(|_| bad("fracture.weibull_seed", format!("must be >= 0, got {seed}")))?;
            Some(Weibull { modulus: m, seed })
        }
        Some(m) => return Err(bad("fracture.weibull_modulus", format!("must be > 0, got {m}"))),
    };
    let checkpoint_every = ov.checkpoint_every.or(rf.checkpoint_every).unwrap_or(0);
    let checkpoint_every = usize::try_from(checkpoint_every).map_err(|_| {
        bad(
            "fracture.checkpoint_every",
            format!("must be >= 0, got {checkpoint_every}"),
        )
    })?;
    let frames = ov.frames.or(rf.frames).unwrap_or(50);
    let frames =
        usize::try_from(frames).map_err(|_| bad("fracture.frames", format!("must be >= 0, got {frames}")))?;
    let pc_reuse = ov.pc_reuse.or(rf.pc_reuse).unwrap_or(5);
    let pc_reuse = usize::try_from(pc_reuse)
        .ok()
        .filter(|&n| n >= 1)
        .ok_or_else(|| bad("fracture.pc_reuse", format!("must be >= 1, got {pc_reuse}")))?;
    let solver = pick(
        bad,
        "fracture.solver",
        ov.solver
            .as_deref()
            .or(rf.solver.as_deref())
            .unwrap_or("iterative"),
        &[
            (&["iterative"], FractureSolver::Iterative),
            (&["direct"], FractureSolver::Direct),
        ],
    )?;
    let load_part = rf.load_part.clone().unwrap_or_else(|| "top".into());
    if let Some(names) = part_names {
        if !names.contains(&load_part) {
            return Err(bad(
                "fracture.load_part",
                format!("no boundary part '{load_part}'"),
            ));
        }
    }
    Ok(FractureSpec {
        criterion,
        calibrate: ov.calibrate.or(rf.calibrate).unwrap_or(true),
        control,
        steps: steps as usize,
        policy,
        stencils,
        weibull,
        checkpoint_every,
        frames,
        load_part,
        pc_reuse,
        solver,
        full_reassembly: ov.full_reassembly.unwrap_or(false),
    })
}

/// The value `given` names among `choices` (each a list of names, the first
/// the one an error lists, the others aliases), or an error naming `key`.
fn pick<T: Copy>(
    bad: &dyn Fn(&str, String) -> Error,
    key: &str,
    given: &str,
    choices: &[(&[&str], T)],
) -> Result<T> {
    choices
        .iter()
        .find(|(names, _)| names.contains(&given))
        .map(|&(_, v)| v)
        .ok_or_else(|| {
            let names: Vec<&str> = choices.iter().map(|(n, _)| n[0]).collect();
            bad(key, format!("'{given}' is not one of {}", names.join(", ")))
        })
}

/// Letters, digits, '_' or '-', at least one character.
fn is_plain_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// A plain file-name component for the scene name (the default output
/// directory is out/NAME): letters, digits, '_', '-' and '.', not starting
/// with '.' (so no path separator, no `..`, no hidden or absolute path).
fn is_file_name(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('.')
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
}

fn check_profile(p: &Profile) -> std::result::Result<(), String> {
    match p {
        Profile::Const(v) if !v.is_finite() => Err(format!("value {v} is not finite")),
        Profile::Const(_) => Ok(()),
        Profile::Poly { poly } => {
            for t in poly {
                let ok_pow = |x: f64| (0.0..=8.0).contains(&x) && x.fract() == 0.0;
                if !t[0].is_finite() || !ok_pow(t[1]) || !ok_pow(t[2]) {
                    return Err(format!(
                        "term {t:?}: need [coefficient, px, py] with integer powers 0..8"
                    ));
                }
            }
            Ok(())
        }
    }
}
