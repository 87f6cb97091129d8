//! Bad input: a clear message naming the problem, exit status 2, and no
//! output files.
mod common;
use common::*;

fn fails(args: &[&str], code: i32, words: &[&str]) {
    fails_np(1, args, code, words);
}

/// Runs on `np` ranks (60 s at most: a hang fails) and checks the exit
/// code, that the message has every one of `words`, and that it is our
/// message: no PETSc traceback, no Rust panic.
fn fails_np(np: usize, args: &[&str], code: i32, words: &[&str]) {
    let o = run_within(60, np, args);
    let e = stderr(&o);
    assert_ne!(
        o.status.code(),
        Some(124),
        "{args:?} on {np} ranks timed out: stderr {e}"
    );
    assert_eq!(o.status.code(), Some(code), "{args:?} on {np} ranks: stderr {e}");
    for w in words {
        assert!(e.contains(w), "{args:?} on {np} ranks: message lacks '{w}': {e}");
    }
    assert!(
        !e.contains("PETSC ERROR"),
        "{args:?} on {np} ranks: PETSc traceback: {e}"
    );
    assert!(!e.contains("panicked"), "{args:?} on {np} ranks: panic: {e}");
}

/// A copy of a scene file of meshes/ with `edit` applied, in `dir`.
fn edited_scene(dir: &std::path::Path, scene: &str, edit: impl Fn(&str) -> String) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let text =
        std::fs::read_to_string(format!("{}/meshes/{scene}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit of {scene}.toml changed nothing");
    let f = dir.join(format!("{scene}_edited.toml"));
    std::fs::write(&f, edited).unwrap();
    f.to_str().unwrap().to_string()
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

#[test]
fn boolean_options_check_their_values() {
    let d = out_dir("bad_bool");
    let out = d.to_str().unwrap();
    fails(
        &["-case", "square_hole", "-calibrate", "maybe", "-out", out],
        2,
        &["option -calibrate: 'maybe' is not a boolean (use true or false)"],
    );
    fails(
        &[
            "-case",
            "notched_tension",
            "-fracture_full_reassembly",
            "2",
            "-out",
            out,
        ],
        2,
        &["option -fracture_full_reassembly: '2' is not a boolean"],
    );
    assert!(!d.exists(), "nothing may be written");
}

/// PETSc rejects these; the message names the option, on any rank count.
#[test]
fn petsc_option_errors_name_the_option() {
    let d = out_dir("bad_petsc_opt");
    let out = d.to_str().unwrap();
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["-ksp_type", "bogus"],
            &["option -ksp_type: PETSc: ", "KSP type bogus"],
        ),
        (
            &["-pc_type", "bogus"],
            &["option -pc_type: PETSc: ", "PC type bogus"],
        ),
        (
            &["-pc_type", "lu", "-pc_factor_mat_solver_type", "bogus"],
            &["option -pc_factor_mat_solver_type: PETSc: ", "bogus"],
        ),
        (
            &["-options_file", "/nonexistent/dlsm.opts"],
            &["option -options_file: cannot read /nonexistent/dlsm.opts"],
        ),
        (&["-options_file"], &["option -options_file needs a file name"]),
    ];
    for np in 1..=3 {
        for (extra, words) in cases {
            let mut args = vec!["-case", "square_hole", "-out", out];
            args.extend_from_slice(extra);
            fails_np(np, &args, 2, words);
        }
    }
    assert!(!d.join("summary.json").exists(), "nothing may be written");
}

#[test]
fn command_line_tolerances_are_checked_like_the_scene() {
    let d = out_dir("bad_tolerance");
    let out = d.to_str().unwrap();
    for (opt, value, words) in [
        ("-ksp_rtol", "-1", &["option -ksp_rtol", "(0, 1)", "'-1'"][..]),
        ("-ksp_rtol", "1", &["option -ksp_rtol", "(0, 1)"][..]),
        ("-ksp_rtol", "tight", &["option -ksp_rtol", "'tight'"][..]),
        (
            "-fallback_ksp_rtol",
            "2",
            &["option -fallback_ksp_rtol", "(0, 1)"][..],
        ),
        ("-ksp_atol", "-1", &["option -ksp_atol", ">= 0"][..]),
        ("-ksp_max_it", "abc", &["option -ksp_max_it", "integer >= 0"][..]),
        ("-ksp_max_it", "-5", &["option -ksp_max_it", "integer >= 0"][..]),
    ] {
        fails(&["-case", "square_hole", opt, value, "-out", out], 2, words);
    }
    fails_np(
        2,
        &["-case", "square_hole", "-ksp_rtol", "-1", "-out", out],
        2,
        &["option -ksp_rtol"],
    );
    assert!(!d.exists(), "nothing may be written");
}

#[test]
fn physical_magnitudes_out_of_range_name_the_key() {
    let d = out_dir("bad_magnitude");
    let out = d.to_str().unwrap();
    for e in ["1e-300", "1e300", "1e-50", "1e200"] {
        fails(
            &["-case", "square_hole", "-E", e, "-out", out],
            2,
            &["material.E", "option -E", "[1e-9, 1e12] MPa", "double precision"],
        );
    }
    fails(
        &["-case", "square_hole", "-h", "1e-300", "-out", out],
        2,
        &["lattice.h", "h = 1e-300", "5e8 particles"],
    );
    assert!(!d.exists(), "nothing may be written");
}

#[test]
fn mat_type_is_refused() {
    let d = out_dir("bad_mat_type");
    let out = d.to_str().unwrap();
    fails(
        &["-case", "square_hole", "-mat_type", "baij", "-out", out],
        2,
        &["option -mat_type: 'baij' is not supported", "always AIJ"],
    );
    fails(
        &[
            "-case",
            "square_hole",
            "-model",
            "fem1",
            "-mat_type",
            "sbaij",
            "-out",
            out,
        ],
        2,
        &["option -mat_type: 'sbaij'"],
    );
    assert!(!d.exists(), "nothing may be written");
}

/// k_s < 0 is solved by MUMPS LDL^T; the run says what the inertia showed
/// (or that nothing was checked when the options replaced the solver).
#[test]
fn negative_shear_spring_states_the_inertia() {
    let d = out_dir("ks_negative");
    let out = d.to_str().unwrap();
    for model in [
        &["-model", "clsm"][..],
        &["-springs", "paper", "-calibrate", "0"][..],
    ] {
        let mut args = vec!["-case", "square_hole", "-nu", "0.34", "-out", out];
        args.extend_from_slice(model);
        let o = run_within(120, 1, &args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let s = String::from_utf8_lossy(&o.stdout);
        assert!(
            s.contains("dlsm-petsc: k_s < 0 for a material with nu = 0.34 (plane stress")
                && s.contains("MUMPS LDL^T inertia 0 negative, 0 zero")
                && s.contains("the stiffness matrix is positive definite"),
            "{args:?}: {s}"
        );
    }
    let o = run_within(
        120,
        1,
        &[
            "-case",
            "square_hole",
            "-nu",
            "0.34",
            "-model",
            "clsm",
            "-ksp_type",
            "cg",
            "-pc_type",
            "jacobi",
            "-out",
            out,
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("warning: k_s < 0")
            && s.contains("(cg + jacobi) reports no inertia")
            && s.contains("not checked"),
        "{s}"
    );
}

#[test]
fn misspelt_support_variants_are_errors() {
    let d = out_dir("bad_supports");
    let out = d.join("o");
    let out = out.to_str().unwrap();
    fails(
        &["-case", "beam_bending", "-supports", "papr", "-out", out],
        2,
        &[
            "key 'supports'",
            "'papr' (option -supports) is not one of clamped, paper",
        ],
    );
    let f = edited_scene(&d, "beam_bending", |t| {
        t.replacen("supports = \"clamped\"\n", "supports = \"papr\"\n", 1)
    });
    fails(
        &["-case", &f, "-out", out],
        2,
        &["key 'supports'", "'papr' is not one of clamped, paper"],
    );
    let f = edited_scene(&d, "beam_bending", |t| {
        t.replace(
            "supports = \"paper\"\nat = [0.0, 0.0]",
            "supports = \"papr\"\nat = [0.0, 0.0]",
        )
    });
    fails(
        &["-case", &f, "-out", out],
        2,
        &[
            "key 'bc[2].supports'",
            "'papr' is not a declared support variant (support_variants: clamped, paper)",
        ],
    );
    let f = edited_scene(&d, "beam_bending", |t| {
        t.replace("support_variants = [\"clamped\", \"paper\"]\n", "")
    });
    fails(
        &["-case", &f, "-out", out],
        2,
        &["key 'bc[0].supports'", "support_variants"],
    );
    let f = edited_scene(&d, "beam_bending", |t| {
        t.replace("[\"clamped\", \"paper\"]", "[\"clamped\", \"paper\", \"pinned\"]")
    });
    fails(
        &["-case", &f, "-out", out],
        2,
        &["key 'support_variants[2]'", "'pinned'"],
    );
    assert!(!d.join("o").exists(), "nothing may be written");
}

#[test]
fn ignored_fracture_settings_are_errors() {
    let d = out_dir("bad_fracture_settings");
    let out = d.join("o");
    let out = out.to_str().unwrap();
    fails(
        &["-case", "notched_tension", "-weibull_seed", "3", "-out", out],
        2,
        &["option -weibull_seed needs -weibull_modulus"],
    );
    let f = edited_scene(&d, "notched_tension", |t| {
        t.replacen("[fracture]\n", "[fracture]\nweibull_seed = 3\n", 1)
    });
    fails(
        &["-case", &f, "-out", out],
        2,
        &["key 'fracture.weibull_seed'", "weibull_modulus"],
    );
    for fem in ["fem1", "fem2"] {
        fails(
            &["-case", "notched_tension", "-model", fem, "-out", out],
            2,
            &[
                "key 'model'",
                &format!("'{fem}' (option -model) solves elasticity only"),
                "'fracture'",
            ],
        );
    }
    assert!(!d.join("o").exists(), "nothing may be written");
}

/// Results never land in the current directory or outside out/.
#[test]
fn output_paths_are_checked() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for value in ["", ".", "./", "..", "/"] {
        fails(&["-case", "square_hole", "-out", value], 2, &["option -out"]);
    }
    fails(
        &["-case", "square_hole", "-out"],
        2,
        &["option -out needs a directory name"],
    );
    fails(
        &["-case", "notched_tension", "-restart", ""],
        2,
        &["option -restart needs a directory name"],
    );
    assert!(!root.join("summary.json").exists() && !root.join("particles.csv").exists());
    let d = out_dir("bad_scene_name");
    for name in [
        "../escaped_scene",
        "/tmp/dlsm_abs_scene",
        "sub/dir",
        ".hidden",
        "",
    ] {
        let f = edited_scene(&d, "square_hole", |t| {
            t.replacen("name = \"square_hole\"", &format!("name = {name:?}"), 1)
        });
        fails(&["-case", &f], 2, &["key 'name'", "plain file name"]);
    }
    assert!(!root.join("escaped_scene").exists());
    assert!(!std::path::Path::new("/tmp/dlsm_abs_scene").exists());
}

/// `-help` and `-version` print and end the run on 1-3 ranks: exit 0,
/// nothing read or written (no out/ in the working directory), and
/// `-version` names the program, its revision and PETSc.
#[test]
fn help_and_version_print_and_exit() {
    for np in [1, 2, 3] {
        for (flag, want) in [("-help", "-fracture_energy"), ("-version", "revision")] {
            let dir = out_dir(&format!("help_{np}{flag}"));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            let o = command(np, &[]).arg(flag).current_dir(&dir).output().unwrap();
            let text = String::from_utf8_lossy(&o.stdout).to_string() + &stderr(&o);
            assert_eq!(o.status.code(), Some(0), "{flag} on {np}: {text}");
            assert!(text.contains(want), "{flag} on {np}: {text}");
            if flag == "-version" {
                assert!(
                    text.contains("PETSc") && text.matches("dlsm-petsc ").count() == 1,
                    "{text}"
                );
            } else {
                // -help is the options table, every entry of it, once.
                for o in dlsm_petsc::options::OPTIONS {
                    let line = format!("  {} <{}> (", o.name, o.default);
                    assert_eq!(
                        text.matches(&line).count(),
                        1,
                        "{} in -help on {np}: {text}",
                        o.name
                    );
                }
            }
            let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
            assert!(left.is_empty(), "{flag} on {np} wrote {left:?}");
        }
    }
}

/// README's option list and the table that parses them name the same
/// options (each table entry is in README; README lists no option of ours
/// that the table lacks).
#[test]
fn readme_lists_exactly_the_options_table() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let start = readme.find("## Options").expect("README has an Options section");
    let section = &readme[start..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let table: Vec<&str> = dlsm_petsc::options::OPTIONS.iter().map(|o| o.name).collect();
    for name in &table {
        assert!(
            section.contains(&format!("`{name} ")) || section.contains(&format!("`{name}`")),
            "README's options lack {name}"
        );
    }
    // Rows of README's table: `| `-name ...` |`; each first name must be ours
    // (or -help / -version, which end the run before options are read).
    for line in section.lines().filter(|l| l.starts_with("| `-")) {
        for cell_name in line
            .split('`')
            .skip(1)
            .step_by(2)
            .take_while(|s| s.starts_with('-'))
        {
            let name = cell_name.split_whitespace().next().unwrap();
            assert!(
                table.contains(&name) || name == "-help" || name == "-version",
                "README lists {name}, which options::OPTIONS does not have"
            );
        }
    }
}
