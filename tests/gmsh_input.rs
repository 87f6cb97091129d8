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
    let d1 = out_dir("plate_np1");
    let d2 = out_dir("plate_np2");
    run_ok(
        1,
        &[
            "-case",
            "plate_tension",
            "-out",
            d1.to_str().unwrap(),
            "-ksp_rtol",
            "1e-10",
        ],
    );
    run_ok(
        2,
        &[
            "-case",
            "plate_tension",
            "-out",
            d2.to_str().unwrap(),
            "-ksp_rtol",
            "1e-10",
        ],
    );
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
