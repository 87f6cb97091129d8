//! A user-brought lattice from a Gmsh .msh file (meshes/plate_tension, and
//! the files Gmsh itself wrote in tests/data/gmsh by
//! scripts/gmsh_fixtures.py): it runs on 1 and 2 ranks with its physical
//! groups as boundary parts; MSH 4.1 and 2.2, ASCII and binary, give the
//! same run; a truncated, malformed or unsupported file is rejected naming
//! the file, the line or byte offset, and what to do in Gmsh.
//! Reference: uniform tension sigma = 1 MPa on a 40 x 20 plate, E = 1e3: the
//! exact u_x at x = 40 is 0.04. meshes/plate_tension is an unstructured
//! Gmsh mesh (scripts/plate_msh.py, element size 1, 992 nodes); its mean
//! u_x along x = 40 is 0.43 % short (the free edges' boundary layer), held
//! to 1 %; the corner (40, 20) to 2 % (1.1 % short); the two rank counts to
//! solver tolerance. (The structured right-triangle mesh it replaces was
//! 9.6 % anisotropic under the local springs, 8 % off, and no isotropic
//! calibration can remove that.)
mod common;
use common::*;
use std::path::{Path, PathBuf};

/// A file of tests/data/gmsh.
fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/gmsh")
        .join(name)
}

/// The plate scene of meshes/plate_tension (which has no `[lattice]`
/// table: a mesh brings its own spacing) on mesh file `mesh` (absolute),
/// written in `dir`.
fn plate_scene(dir: &Path, mesh: &Path) -> PathBuf {
    let root = env!("CARGO_MANIFEST_DIR");
    let scene = std::fs::read_to_string(format!("{root}/meshes/plate_tension.toml")).unwrap();
    assert!(!scene.contains("[lattice]"));
    let old = "mesh = \"plate_tension.msh\"";
    assert!(scene.contains(old), "the edit would not apply");
    let scene = scene.replace(old, &format!("mesh = {:?}", mesh.to_str().unwrap()));
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("plate.toml");
    std::fs::write(&path, scene).unwrap();
    path
}

fn run_plate(name: &str, mesh: &Path, args: &[&str]) -> PathBuf {
    let d = out_dir(name);
    let scene = plate_scene(&d.with_file_name(format!("{name}_scene")), mesh);
    let mut a = vec!["-case", scene.to_str().unwrap(), "-out", d.to_str().unwrap()];
    a.extend_from_slice(args);
    run_ok(1, &a);
    d
}

/// The one Gmsh mesh saved as 4.1 and 2.2, ASCII and binary: the same
/// particles, bonds and boundary parts, and displacements equal to solver
/// tolerance (rtol 1e-10; ASCII coordinates carry 16 digits); summary.json
/// names the file and its format and claims no structure, seed or
/// perturbation. The second-order mesh runs on its vertices: the same
/// lattice and displacements as the first-order one.
#[test]
fn every_gmsh_format_gives_the_same_run() {
    let args = ["-ksp_rtol", "1e-10"];
    let base = run_plate("gmsh_41", &fixture("plate_41.msh"), &args);
    let (u0, x0, s0) = (displacements(&base), coordinates(&base), summary(&base));
    assert_eq!(s0["source"]["format"], "MSH 4.1 ASCII");
    assert_eq!(s0["h_from"], "the mesh's mean nearest-neighbour distance");
    assert!((s0["h"].as_f64().unwrap() - s0["h_mean_nn"].as_f64().unwrap()).abs() < 1e-12);
    for key in ["structure", "seed", "perturbation"] {
        assert!(s0.get(key).is_none(), "summary.json claims a {key}: {}", s0[key]);
    }
    assert!(!s0["provenance"]["resolved_scene"]
        .as_str()
        .unwrap()
        .contains("structure"));
    // Exact: u_x = x / E at sigma = 1; this unstructured mesh is close to
    // isotropic (measured 0.4 % at the loaded edge), held to 2 %.
    let (_, top) = read_csv(&base.join("line_top.csv"));
    let right = top.last().unwrap();
    assert_eq!(right[0], 40.0);
    assert!((right[2] - 0.04).abs() < 0.0008, "u_x(40, 20) = {}", right[2]);
    for (name, format, triangles) in [
        ("plate_41b.msh", "MSH 4.1 binary", 2),
        ("plate_22.msh", "MSH 2.2 ASCII", 2),
        ("plate_22b.msh", "MSH 2.2 binary", 2),
        ("plate_o2_41.msh", "MSH 4.1 ASCII", 9),
        ("plate_o2_22b.msh", "MSH 2.2 binary", 9),
    ] {
        let d = run_plate(&format!("gmsh_{name}"), &fixture(name), &args);
        let s = summary(&d);
        assert_eq!(s["source"]["format"], format, "{name}");
        assert_eq!(
            s["source"]["triangle_types"],
            serde_json::json!([triangles]),
            "{name}"
        );
        for key in ["n_particles", "n_bonds", "n_type1", "n_triangles"] {
            assert_eq!(s[key], s0[key], "{name}: {key}");
        }
        assert!(max_rel_diff(&coordinates(&d), &x0) < 1e-15, "{name}: coordinates");
        let du = max_rel_diff(&displacements(&d), &u0);
        assert!(du < 1e-8, "{name}: displacements differ by {du:e}");
    }
}

/// Files the reader refuses, as Gmsh wrote them: exit code 2, the file,
/// the place and what to do in Gmsh named, nothing written.
#[test]
fn refused_gmsh_files_say_what_to_do_in_gmsh() {
    for (name, words) in [
        (
            "plate_40.msh",
            &["line 2", "format 4 is not read", "Mesh.MshFileVersion = 4.1"][..],
        ),
        (
            "plate_quad.msh",
            &["element type 3 is a quadrangle", "Mesh.RecombineAll = 0", "line "],
        ),
        (
            "plate_nosurf.msh",
            &["no triangles", "Physical Surface", "Mesh.SaveAll = 1"],
        ),
    ] {
        let d = out_dir(&format!("refused_{name}"));
        let scene = plate_scene(&d.with_file_name(format!("refused_{name}_scene")), &fixture(name));
        let o = run(
            1,
            &["-case", scene.to_str().unwrap(), "-out", d.to_str().unwrap()],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains(name), "{name}: the file is not named: {e}");
        for w in words {
            assert!(e.contains(w), "{name}: '{w}' not in: {e}");
        }
        assert!(!d.exists(), "{name}: an output directory was written");
    }
}

/// Calibration measures windows of the mesh lattice itself. On
/// meshes/plate_tension the local springs are already close (the window's
/// E 999.92, nu 0.2002 before); calibrated, the window's E is within 1e-4
/// and nu within 1e-4 of the targets, and the mean u_x along x = 40 stays
/// within 1 % of the exact 0.04 with or without it (measured -0.43 % both).
/// A mesh too small for a window: an error naming the fix when calibration
/// is asked for, a warning and `calibration_skipped` when it is only the
/// default. A structure for a mesh is refused.
#[test]
fn mesh_lattices_are_calibrated_on_their_own_windows() {
    let d = run_case(
        1,
        "plate_cal",
        "plate_tension",
        &["-ksp_rtol", "1e-10", "-calibrate", "true"],
    );
    let s = summary(&d);
    let c = &s["springs"]["calibration"];
    assert_eq!(s["springs"]["calibrated"], true);
    assert_eq!(c["windows_of_solved_lattice"], true);
    // One window of the mesh's material: its bounding box less 0.01 h at
    // the lower left, 0.98 of the plate's height (the largest that fits);
    // h is the mesh's mean nearest-neighbour distance (no h in the scene).
    let h = s["h"].as_f64().unwrap();
    assert!((h - 0.96).abs() < 0.05, "h = {h}");
    let w: Vec<Vec<f64>> = serde_json::from_value(c["windows"].clone()).unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    for (got, want) in w[0]
        .iter()
        .zip([0.01 * h, 0.01 * h, 0.01 * h + 39.2, 0.01 * h + 19.6])
    {
        assert!((got - want).abs() < 1e-9, "{w:?}");
    }
    assert!((c["e_before"].as_f64().unwrap() - 1000.0).abs() < 5.0, "{c}");
    assert!((c["e_after"].as_f64().unwrap() - 1000.0).abs() < 0.1, "{c}");
    assert!((c["nu_after"].as_f64().unwrap() - 0.2).abs() < 1e-4, "{c}");
    let d0 = run_case(
        1,
        "plate_nocal",
        "plate_tension",
        &["-ksp_rtol", "1e-10", "-calibrate", "false"],
    );
    for dir in [&d, &d0] {
        let m = mean_ux_right(dir);
        assert!(
            (m / 0.04 - 1.0).abs() < 0.01,
            "{}: mean u_x(40) = {m}",
            dir.display()
        );
    }

    // The 179-node Gmsh plate (h = 2.4) has no room for a 19 h window.
    let dir = out_dir("plate_cal_small");
    let scene = plate_scene(
        &dir.with_file_name("plate_cal_small_scene"),
        &fixture("plate_41b.msh"),
    );
    let o = run(
        1,
        &[
            "-case",
            scene.to_str().unwrap(),
            "-out",
            dir.to_str().unwrap(),
            "-calibrate",
            "true",
        ],
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("no window") && e.contains("refine the mesh") && e.contains("lattice.calibrate = false"),
        "{e}"
    );
    assert!(!dir.exists());
    let o = run_ok(
        1,
        &["-case", scene.to_str().unwrap(), "-out", dir.to_str().unwrap()],
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("warning"),
        "no warning"
    );
    let s = summary(&dir);
    assert_eq!(s["springs"]["calibrated"], false);
    assert!(s["springs"]["calibration_skipped"]
        .as_str()
        .unwrap()
        .contains("no window"));

    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("[geometry]", "[lattice]\nstructure = \"b\"\n[geometry]");
    std::fs::write(&scene, text).unwrap();
    let refused = out_dir("plate_structure_refused");
    let o = run(
        1,
        &[
            "-case",
            scene.to_str().unwrap(),
            "-out",
            refused.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(!refused.exists(), "a refused run wrote its output directory");
    assert!(
        stderr(&o).contains("lattice.structure") && stderr(&o).contains("remove it"),
        "{}",
        stderr(&o)
    );
}

/// The mean u_x of the particles on x = 40.
fn mean_ux_right(d: &Path) -> f64 {
    let (_, rows) = read_csv(&d.join("particles.csv"));
    let right: Vec<f64> = rows.iter().filter(|r| r[1] == 40.0).map(|r| r[3]).collect();
    assert!(right.len() > 10);
    right.iter().sum::<f64>() / right.len() as f64
}

#[test]
fn gmsh_lattice_runs_on_one_and_two_ranks() {
    let d1 = run_case(1, "plate_np1", "plate_tension", &["-ksp_rtol", "1e-10"]);
    let d2 = run_case(2, "plate_np2", "plate_tension", &["-ksp_rtol", "1e-10"]);
    let (u1, u2) = (displacements(&d1), displacements(&d2));
    assert!(max_rel_diff(&u2, &u1) < 1e-6);
    let s = summary(&d1);
    assert_eq!(s["n_particles"], 992);
    assert_eq!(s["n_type1"], 120);
    let m = mean_ux_right(&d1);
    assert!((m / 0.04 - 1.0).abs() < 0.01, "mean u_x(40) = {m}");
    let (_, top) = read_csv(&d1.join("line_top.csv"));
    let right = top.last().unwrap();
    assert_eq!(right[0], 40.0);
    assert!((right[2] - 0.04).abs() < 0.0008, "u_x(40, 20) = {}", right[2]);
}

#[test]
fn malformed_mesh_files_name_file_and_line() {
    let dir = out_dir("bad_mesh");
    std::fs::create_dir_all(&dir).unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let scene = std::fs::read_to_string(format!("{root}/meshes/plate_tension.toml")).unwrap();
    let mesh = std::fs::read_to_string(format!("{root}/meshes/plate_tension.msh")).unwrap();
    std::fs::write(dir.join("s.toml"), &scene).unwrap();
    let cases = [
        (
            "truncated",
            mesh[..=mesh[..mesh.len() / 2].rfind('\n').unwrap()].to_string(),
            "end of file",
        ),
        (
            "version",
            mesh.replace("4.1 0 8", "3 0 8"),
            "Mesh.MshFileVersion = 4.1",
        ),
        (
            "number",
            mesh.replacen("\n0 0 0\n", "\n0 zero 0\n", 1),
            "not a valid number",
        ),
    ];
    for (name, text, words) in cases {
        std::fs::write(dir.join("plate_tension.msh"), text).unwrap();
        let o = run(
            1,
            &[
                "-case",
                dir.join("s.toml").to_str().unwrap(),
                "-out",
                dir.join("o").to_str().unwrap(),
            ],
        );
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("plate_tension.msh") && e.contains(words),
            "{name}: {e}"
        );
        assert!(!dir.join("o").join("particles.csv").exists());
    }
    // A boundary condition on a group the mesh does not have.
    std::fs::write(dir.join("plate_tension.msh"), &mesh).unwrap();
    std::fs::write(
        dir.join("s.toml"),
        scene.replace("on = \"right\"", "on = \"east\""),
    )
    .unwrap();
    let o = run(
        1,
        &[
            "-case",
            dir.join("s.toml").to_str().unwrap(),
            "-out",
            dir.join("o").to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("east") && stderr(&o).contains("right"),
        "{}",
        stderr(&o)
    );
}

/// A .msh text of nodes (tag, x, y) and triangle elements (tag, nodes).
fn msh(nodes: &[(i64, f64, f64)], tris: &[(i64, [i64; 3])]) -> String {
    let mut s = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n");
    s += &format!("1 {0} 1 {0}\n2 1 0 {0}\n", nodes.len());
    for n in nodes {
        s += &format!("{}\n", n.0);
    }
    for n in nodes {
        s += &format!("{} {} 0\n", n.1, n.2);
    }
    s += "$EndNodes\n";
    s += &format!("$Elements\n1 {0} 1 {0}\n2 1 2 {0}\n", tris.len());
    for (tag, v) in tris {
        s += &format!("{tag} {} {} {}\n", v[0], v[1], v[2]);
    }
    s + "$EndElements\n"
}

/// Meshes that would give a singular system or a silently wrong lattice
/// are refused before solving: exit code 2, the file and the node or
/// element tags named, no panic.
#[test]
fn unsound_meshes_name_the_nodes_and_elements() {
    let dir = out_dir("unsound_mesh");
    std::fs::create_dir_all(&dir).unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let scene = std::fs::read_to_string(format!("{root}/meshes/plate_tension.toml")).unwrap();
    std::fs::write(dir.join("s.toml"), &scene).unwrap();
    let square = [(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (4, 0.0, 1.0)];
    let fan = [
        (10, 0.0, 0.0),
        (11, 1.0, 0.0),
        (12, 0.0, 1.0),
        (13, -1.0, 0.0),
        (14, 0.0, -1.0),
        (15, 0.5, 2.0),
    ];
    let plate = std::fs::read_to_string(format!("{root}/meshes/plate_tension.msh")).unwrap();
    let cases = [
        (
            "hinge",
            msh(
                &fan,
                &[(100, [10, 11, 12]), (101, [10, 13, 14]), (102, [11, 15, 12])],
            ),
            "node 10 joins 2 pieces".to_string(),
        ),
        (
            "non-manifold",
            msh(
                &[
                    (1, 0.0, 0.0),
                    (2, 1.0, 0.0),
                    (3, 0.5, 1.0),
                    (4, 0.5, -1.0),
                    (5, 0.5, 2.0),
                ],
                &[(7, [1, 2, 3]), (8, [1, 2, 4]), (9, [1, 2, 5])],
            ),
            "edge between nodes 1 and 2 belongs to 3 triangle elements (7, 8, 9)".into(),
        ),
        (
            "fold",
            msh(
                &[(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 0.5, 1.0), (4, 0.5, 0.5)],
                &[(7, [1, 2, 3]), (9, [2, 1, 4])],
            ),
            "triangle elements 7 and 9 lie on the same side of their shared edge (nodes 1, 2)".into(),
        ),
        (
            "duplicate triangle",
            msh(&square, &[(5, [1, 2, 3]), (6, [1, 3, 4]), (8, [2, 3, 1])]),
            "triangle elements 5 and 8 have the same nodes 1, 2, 3".into(),
        ),
        (
            "pieces",
            msh(
                &[
                    (1, 0.0, 0.0),
                    (2, 1.0, 0.0),
                    (3, 0.0, 1.0),
                    (4, 3.0, 0.0),
                    (5, 4.0, 0.0),
                    (6, 3.0, 1.0),
                ],
                &[(7, [1, 2, 3]), (8, [4, 5, 6])],
            ),
            "falls into 2 pieces that share no edge (triangle elements 7 and 8".into(),
        ),
        (
            "duplicate node tag",
            msh(
                &[(1, 0.0, 0.0), (2, 1.0, 0.0), (3, 1.0, 1.0), (2, 0.0, 1.0)],
                &[(5, [1, 2, 3])],
            ),
            "node tag 2 is defined twice".into(),
        ),
        (
            "huge node count",
            plate.replacen("\n2 1 0 872\n", "\n2 1 0 4611686018427387904\n", 1),
            "nodes in block: 4611686018427387904 declared".into(),
        ),
        (
            "huge element count",
            plate.replacen("$Elements\n", "$Elements\n100000000000000 ", 1),
            "element blocks: 100000000000000 declared".into(),
        ),
    ];
    for (name, text, words) in cases {
        assert_ne!(text, plate, "{name}: the edit did not apply");
        std::fs::write(dir.join("plate_tension.msh"), text).unwrap();
        let o = run(
            1,
            &[
                "-case",
                dir.join("s.toml").to_str().unwrap(),
                "-out",
                dir.join("o").to_str().unwrap(),
            ],
        );
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(
            e.contains("plate_tension.msh") && e.contains(&words),
            "{name}: {e}"
        );
        assert!(!e.contains("panicked"), "{name}: {e}");
        assert!(!dir.join("o").join("particles.csv").exists());
    }
}
