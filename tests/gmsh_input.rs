//! A user-brought lattice from a Gmsh .msh 4.1 file (meshes/plate_tension):
//! it runs on 1 and 2 ranks with its physical groups as boundary parts, and
//! a truncated or malformed file is rejected naming the file and the line.
//! Reference: uniform tension sigma = 1 MPa on a 40 x 20 plate, E = 1e3: the
//! exact u_x at x = 40 is 0.04. The structured right-triangle mesh is not
//! isotropic, so the paper's springs miss it by a few percent; the test
//! holds it to 10 % and the two rank counts to solver tolerance.
mod common;
use common::*;

#[test]
fn gmsh_lattice_runs_on_one_and_two_ranks() {
    let d1 = run_case(1, "plate_np1", "plate_tension", &["-ksp_rtol", "1e-10"]);
    let d2 = run_case(2, "plate_np2", "plate_tension", &["-ksp_rtol", "1e-10"]);
    let (u1, u2) = (displacements(&d1), displacements(&d2));
    assert!(max_rel_diff(&u2, &u1) < 1e-6);
    let s = summary(&d1);
    assert_eq!(s["n_particles"], 861);
    assert_eq!(s["n_type1"], 120);
    let (_, top) = read_csv(&d1.join("line_top.csv"));
    let right = top.last().unwrap();
    assert_eq!(right[0], 40.0);
    assert!((right[2] - 0.04).abs() < 0.004, "u_x(40, 20) = {}", right[2]);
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
        ("version", mesh.replace("4.1 0 8", "2.2 0 8"), "4.1"),
        (
            "number",
            mesh.replacen("\n0.0 0.0 0\n", "\n0.0 zero 0\n", 1),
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
            plate.replacen("\n2 1 0 861\n", "\n2 1 0 4611686018427387904\n", 1),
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
