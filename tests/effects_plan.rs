//! The driver's plan follows the scene's effects: every elastic scene in
//! meshes/ plans an elastic run (no fracture state is ever built for it),
//! the fracture scene a fracture run.
use dlsm_petsc::scene::{effect_names, plan, Plan};
use dlsm_petsc::scene::{load, Overrides};
use std::path::Path;

#[test]
fn plans_follow_effects() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes");
    for name in ["square_hole", "beam_bending", "cantilever_exact", "plate_tension"] {
        let s = load(&dir.join(format!("{name}.toml")), &Overrides::default()).unwrap();
        assert_eq!(plan(&s), Plan::Elastic, "{name}");
        assert!(s.fracture.is_none());
        assert_eq!(effect_names(plan(&s)), ["elasticity"]);
    }
    let s = load(&dir.join("notched_tension.toml"), &Overrides::default()).unwrap();
    assert_eq!(plan(&s), Plan::Fracture);
    assert_eq!(
        s.fracture.as_ref().unwrap().criterion,
        dlsm_petsc::scene::Criterion::Stretch(3e-4)
    );
}
