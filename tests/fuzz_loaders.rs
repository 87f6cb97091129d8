//! Property test: the scene and mesh loaders never panic, whatever bytes
//! they are given. Inputs are the real scene files, a small Gmsh file and
//! the files Gmsh wrote in tests/data/gmsh (MSH 4.1 and 2.2, ASCII and
//! binary, second order), mutated at random (seeded, so a failure reproduces): bytes deleted,
//! duplicated or replaced, lines dropped or swapped, numbers replaced by
//! extreme or malformed values, truncation. Each loader must return Ok or
//! Err, never unwind.
use dlsm_petsc::lattice::gmsh;
use dlsm_petsc::lattice::rng::Rng;
use dlsm_petsc::scene::{parse, Overrides};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

const MESH: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$PhysicalNames\n2\n1 1 \"left\"\n0 2 \"origin\"\n$EndPhysicalNames\n\
$Entities\n1 1 1 0\n1 0 0 0 1 2\n1 0 0 0 0 1 0 1 1 2 1 -4\n1 0 0 0 1 1 0 0 0\n$EndEntities\n\
$Nodes\n1 4 1 4\n2 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n$EndNodes\n\
$Elements\n3 4 1 4\n2 1 2 2\n1 1 2 3\n2 1 3 4\n1 1 1 1\n3 4 1\n0 1 15 1\n4 1\n$EndElements\n";

const TOKENS: &[&str] = &[
    "NaN",
    "inf",
    "-1",
    "0",
    "1e308",
    "-1e308",
    "99999999999",
    "\"x\"",
    "[]",
    "{}",
    "=",
    "[[",
    "$",
    "$End",
    "\n",
    "4.1",
    "-0.0",
];

fn mutate(text: &str, rng: &mut Rng) -> String {
    String::from_utf8_lossy(&mutate_bytes(text.as_bytes(), rng)).into_owned()
}

fn mutate_bytes(bytes: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut s: Vec<u8> = bytes.to_vec();
    let n_ops = 1 + (rng.next_u64() % 6) as usize;
    for _ in 0..n_ops {
        if s.is_empty() {
            break;
        }
        let at = (rng.next_u64() % s.len() as u64) as usize;
        match rng.next_u64() % 7 {
            0 => {
                let len = ((rng.next_u64() % 20) as usize).min(s.len() - at);
                s.drain(at..at + len);
            }
            1 => {
                let len = ((rng.next_u64() % 40) as usize).min(s.len() - at);
                let chunk: Vec<u8> = s[at..at + len].to_vec();
                s.splice(at..at, chunk);
            }
            2 => s[at] = (rng.next_u64() % 128) as u8,
            3 => {
                let t = TOKENS[(rng.next_u64() % TOKENS.len() as u64) as usize];
                s.splice(at..at, t.bytes());
            }
            4 => s.truncate(at),
            5 => {
                // Replace the number that starts at or after `at`.
                if let Some(p) = s[at..].iter().position(|c| c.is_ascii_digit()) {
                    let start = at + p;
                    let end = start
                        + s[start..]
                            .iter()
                            .take_while(|c| c.is_ascii_digit() || **c == b'.' || **c == b'e')
                            .count();
                    let t = TOKENS[(rng.next_u64() % TOKENS.len() as u64) as usize];
                    s.splice(start..end, t.bytes());
                }
            }
            _ => {
                let mut lines: Vec<Vec<u8>> = s.split(|&c| c == b'\n').map(|l| l.to_vec()).collect();
                if lines.len() > 2 {
                    let i = (rng.next_u64() % lines.len() as u64) as usize;
                    let j = (rng.next_u64() % lines.len() as u64) as usize;
                    lines.swap(i, j);
                }
                s = lines.join(&b'\n');
            }
        }
    }
    s
}

#[test]
fn scene_loader_never_panics() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes");
    let mut rng = Rng::new(20261213);
    let mut ok = 0;
    for name in [
        "square_hole",
        "beam_bending",
        "notched_tension",
        "cantilever_exact",
        "plate_tension",
    ] {
        let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        for case in 0..600 {
            let m = mutate(&text, &mut rng);
            let r = catch_unwind(AssertUnwindSafe(|| {
                parse(&m, &dir.join("fuzz.toml"), &Overrides::default())
            }));
            match r {
                Ok(Ok(_)) => ok += 1,
                Ok(Err(e)) => assert!(
                    e.to_string().contains("fuzz.toml"),
                    "error must name the file: {e}"
                ),
                Err(_) => panic!("scene loader panicked on case {case} of {name}:\n{m}"),
            }
        }
    }
    // Some mutations (in comments, say) keep the scene valid.
    assert!(ok > 0);
}

#[test]
fn mesh_loader_never_panics() {
    let mut rng = Rng::new(7);
    assert!(gmsh::parse(MESH.as_bytes()).is_ok());
    for case in 0..5000 {
        let m = mutate(MESH, &mut rng);
        if catch_unwind(AssertUnwindSafe(|| gmsh::parse(m.as_bytes()))).is_err() {
            panic!("mesh loader panicked on case {case}:\n{m}");
        }
    }
}

/// Files Gmsh wrote, every format the reader reads, mutated as bytes (a
/// binary file's counts and tags become any value).
#[test]
fn mesh_loader_never_panics_on_gmsh_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gmsh");
    let mut rng = Rng::new(41);
    for name in [
        "plate_41.msh",
        "plate_41b.msh",
        "plate_22.msh",
        "plate_22b.msh",
        "plate_o2_22b.msh",
    ] {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        assert!(gmsh::parse(&bytes).is_ok(), "{name}");
        let mut refused = 0;
        for case in 0..1500 {
            let m = mutate_bytes(&bytes, &mut rng);
            match catch_unwind(AssertUnwindSafe(|| gmsh::parse(&m))) {
                Ok(Err(_)) => refused += 1,
                Ok(Ok(_)) => {}
                Err(_) => {
                    let path = std::env::temp_dir().join(format!("fuzz_{name}_{case}"));
                    std::fs::write(&path, &m).unwrap();
                    panic!(
                        "mesh loader panicked on case {case} of {name} (written to {})",
                        path.display()
                    );
                }
            }
        }
        // Most mutations must be caught (a changed coordinate digit may not be).
        assert!(refused > 500, "{name}: only {refused} of 1500 mutations refused");
    }
}
