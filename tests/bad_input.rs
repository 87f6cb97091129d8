//! Bad input: a clear message naming the problem, exit status 2, and no
//! output files.
mod common;
use common::*;

fn fails(args: &[&str], code: i32, words: &[&str]) {
    let o = run(1, args);
    assert_eq!(o.status.code(), Some(code), "{args:?}: stderr {}", stderr(&o));
    let e = stderr(&o);
    for w in words {
        assert!(e.contains(w), "{args:?}: message lacks '{w}': {e}");
    }
}

#[test]
fn unknown_case_lists_known_scenes() {
    let d = out_dir("bad_case");
    fails(
        &["-case", "no_such_scene", "-out", d.to_str().unwrap()],
        2,
        &["no_such_scene", "square_hole"],
    );
    assert!(!d.exists(), "nothing may be written");
}

#[test]
fn out_of_range_values_name_the_key() {
    let d = out_dir("bad_values");
    let out = d.to_str().unwrap();
    fails(
        &["-case", "square_hole", "-nu", "0.5", "-out", out],
        2,
        &["material.nu", "0.5"],
    );
    fails(
        &["-case", "square_hole", "-E", "0", "-out", out],
        2,
        &["material.E"],
    );
    fails(
        &["-case", "square_hole", "-h", "-1", "-out", out],
        2,
        &["lattice.h"],
    );
    fails(
        &["-case", "square_hole", "-h", "45", "-out", out],
        2,
        &["lattice.h", "smallest feature"],
    );
    fails(
        &["-case", "square_hole", "-structure", "e", "-out", out],
        2,
        &["structure", "'e'"],
    );
    fails(
        &["-case", "square_hole", "-model", "fem9", "-out", out],
        2,
        &["model", "fem9"],
    );
    fails(
        &["-case", "beam_bending", "-supports", "glued", "-out", out],
        2,
        &["supports", "clamped, paper"],
    );
    assert!(!d.exists(), "nothing may be written");
}

#[test]
fn unwritable_output_directory() {
    let blocker = out_dir("blocker_file");
    std::fs::create_dir_all(blocker.parent().unwrap()).unwrap();
    std::fs::write(&blocker, "a file, not a directory").unwrap();
    let sub = blocker.join("out");
    fails(
        &["-case", "square_hole", "-out", sub.to_str().unwrap()],
        2,
        &["-out", "cannot create"],
    );
}

#[test]
fn broken_scene_file_names_file_and_key() {
    let dir = out_dir("bad_scene");
    std::fs::create_dir_all(&dir).unwrap();
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/meshes/square_hole.toml")).unwrap();
    let f = dir.join("typo.toml");
    std::fs::write(&f, text.replace("[lattice]", "[lattice]\nspacing = 3")).unwrap();
    fails(
        &[
            "-case",
            f.to_str().unwrap(),
            "-out",
            dir.join("o").to_str().unwrap(),
        ],
        2,
        &["typo.toml", "spacing"],
    );
    std::fs::write(&f, text.replace("on = \"top\"\nty", "on = \"lid\"\nty")).unwrap();
    fails(
        &[
            "-case",
            f.to_str().unwrap(),
            "-out",
            dir.join("o").to_str().unwrap(),
        ],
        2,
        &["typo.toml", "lid"],
    );
    // Supports that leave a rigid mode free: only the bottom's u_y is held.
    let free = text.replace("[[bc]]\nat = [0.0, 0.0]\nux = 0.0\n", "");
    std::fs::write(&f, free).unwrap();
    fails(
        &[
            "-case",
            f.to_str().unwrap(),
            "-out",
            dir.join("o").to_str().unwrap(),
        ],
        2,
        &["insufficient supports", "translation in x"],
    );
    assert!(!dir.join("o").join("particles.csv").exists());
}

#[test]
fn bad_option_value_is_an_input_error() {
    let d = out_dir("bad_opt");
    fails(
        &["-case", "square_hole", "-E", "soft", "-out", d.to_str().unwrap()],
        2,
        &["-E"],
    );
}

/// A reference file that only rank 0 reads is missing: every rank stops
/// with the same error (no rank left waiting in a collective), exit 2.
#[test]
fn missing_reference_stops_every_rank() {
    let d = out_dir("bad_reference");
    let o = run(
        2,
        &[
            "-case",
            "square_hole",
            "-out",
            d.to_str().unwrap(),
            "-reference",
            "no/such/reference.json",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "stderr {}", stderr(&o));
    assert!(stderr(&o).contains("no/such/reference.json"));
    assert!(!d.join("summary.json").exists());
}
