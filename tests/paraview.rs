//! What ParaView gets (issue 17): zlib-compressed pieces with strain,
//! stress and von Mises per particle, the same on 1, 2 and 3 ranks; FEM
//! results as 6-node triangles; fracture frames capped by
//! `-fracture_frames`, with the applied displacement as the .pvd time
//! (steps) and as field data, and the damage of each particle.
//! The files are read by tests/common's reader, written from the VTK XML
//! format description apart from the program's writer (VTK's own reader
//! was run on the same files with scripts/check_vtk.py).
mod common;
use common::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Every owned particle's point arrays, by particle id, over the pieces of
/// result.pvtu.
fn owned_points(d: &Path, ranks: usize) -> BTreeMap<usize, BTreeMap<String, Vec<f64>>> {
    let mut all = BTreeMap::new();
    for r in 0..ranks {
        let p = read_binary_vtu(&d.join(format!("result_{r}.vtu")));
        assert!(p.compressed, "result_{r}.vtu is not zlib-compressed");
        for k in 0..p.n_points {
            if p.arrays["vtkGhostType"][k] != 0.0 {
                continue;
            }
            let mut m = BTreeMap::new();
            for (name, comps) in [
                ("strain", 9),
                ("stress", 9),
                ("von_mises", 1),
                ("displacement", 3),
            ] {
                m.insert(
                    name.to_string(),
                    p.arrays[name][comps * k..comps * (k + 1)].to_vec(),
                );
            }
            all.insert(p.arrays["particle_id"][k] as usize, m);
        }
    }
    all
}

/// Uniform tension sigma_xx = 1 MPa (tests/scenes/tension.toml, structure
/// b, E = 1e3, nu = 0.2, plane stress): inside the plate (2 h from every
/// edge) the particles' mean stress is (1, 0, 0) MPa. Tolerance 2 %: the
/// calibrated lattice's E is held to 1 % (tests/uniform_tension.rs) and
/// the stress is the scene's E times the lattice's strain. Every particle's
/// tensor has eps_zz = -nu / (1 - nu) (eps_xx + eps_yy) and the same values
/// on 1, 2 and 3 ranks (to the solver tolerance, 1e-10 here).
#[test]
fn particle_stress_of_uniform_tension_on_1_2_3_ranks() {
    let mut runs = Vec::new();
    for ranks in [1, 2, 3] {
        let d = run_case(
            ranks,
            &format!("paraview_tension_np{ranks}"),
            "tests/scenes/tension.toml",
            &["-ksp_rtol", "1e-10"],
        );
        let pvtu = std::fs::read_to_string(d.join("result.pvtu")).unwrap();
        for a in ["strain", "stress", "von_mises"] {
            assert!(pvtu.contains(&format!("Name=\"{a}\"")), "{a} not in result.pvtu");
        }
        assert!(pvtu.contains("compressor=\"vtkZLibDataCompressor\""));
        runs.push((d.clone(), owned_points(&d, ranks)));
    }
    let (d1, one) = &runs[0];
    let (_, rows) = read_csv(&d1.join("particles.csv"));
    assert_eq!(one.len(), rows.len(), "every particle owned once");
    let (mut n, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for (id, m) in one {
        let (x, y) = (rows[*id][1], rows[*id][2]);
        let (e, s) = (&m["strain"], &m["stress"]);
        let want_ezz = -0.2 / 0.8 * (e[0] + e[4]);
        assert!(
            (e[8] - want_ezz).abs() < 1e-12,
            "particle {id}: eps_zz {} vs {want_ezz}",
            e[8]
        );
        assert!(
            s[8] == 0.0 && e[1] == e[3] && s[1] == s[3],
            "particle {id}: plane stress, symmetric"
        );
        if (2.0..=38.0).contains(&x) && (2.0..=18.0).contains(&y) {
            n += 1.0;
            (sxx, syy, sxy) = (sxx + s[0], syy + s[4], sxy + s[1]);
        }
    }
    let (sxx, syy, sxy) = (sxx / n, syy / n, sxy / n);
    assert!(n > 400.0, "{n} interior particles");
    assert!((sxx - 1.0).abs() < 0.02, "mean sigma_xx {sxx}");
    assert!(
        syy.abs() < 0.02 && sxy.abs() < 0.02,
        "mean sigma_yy {syy}, sigma_xy {sxy}"
    );
    for (_, other) in &runs[1..] {
        assert_eq!(other.len(), one.len());
        for (id, m) in one {
            let (a, b) = (&m["stress"], &other[id]["stress"]);
            for k in 0..9 {
                assert!((a[k] - b[k]).abs() < 1e-6, "particle {id}: stress {a:?} vs {b:?}");
            }
        }
    }
}

/// FEM (P2, h = 2) on the same tension: result.vtu holds 6-node triangles
/// (VTK type 22) on the nodes of nodes.csv with their displacement; P2 is
/// exact for the linear field, so the stress at every node is (1, 0, 0)
/// MPa to solver tolerance (1e-6 relative here).
#[test]
fn fem_result_vtu_has_quadratic_triangles_and_exact_stress() {
    let d = run_case(
        2,
        "paraview_fem2",
        "tests/scenes/tension.toml",
        &["-model", "fem2", "-fem_h", "2", "-ksp_rtol", "1e-12"],
    );
    let p = read_binary_vtu(&d.join("result.vtu"));
    let (_, nodes) = read_csv(&d.join("nodes.csv"));
    assert_eq!(p.n_points, nodes.len());
    assert!(p.arrays["types"].iter().all(|&t| t == 22.0));
    assert_eq!(p.arrays["connectivity"].len(), 6 * p.n_cells);
    for (k, n) in nodes.iter().enumerate() {
        let u = &p.arrays["displacement"][3 * k..3 * k + 2];
        assert_eq!(u, &n[3..5], "node {k}");
        let s = &p.arrays["stress"][9 * k..9 * k + 9];
        assert!(
            (s[0] - 1.0).abs() < 1e-6 && s[4].abs() < 1e-6 && s[1].abs() < 1e-6,
            "node {k} at ({}, {}): stress {s:?}",
            n[1],
            n[2]
        );
    }
}

/// The frames of a fracture run: `(number, file)` from fracture.pvd with
/// its times.
fn pvd(d: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(d.join("fracture.pvd")).unwrap();
    text.lines()
        .filter(|l| l.starts_with("<DataSet"))
        .map(|l| {
            let get = |k: &str| {
                let a = l.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
                l[a..a + l[a..].find('"').unwrap()].to_string()
            };
            (get("timestep").parse().unwrap(), get("file"))
        })
        .collect()
}

/// Steps: 100 steps under a cap of 7 frames give every 15th step and the
/// last (7 frames), no other frame file; the .pvd time of each is its
/// applied displacement (load.csv's top displacement, to 12 digits), which
/// is also in its field data with its reaction. The bonds marked damaged
/// are the broken and the detached ones; a particle's damage is the
/// fraction of its bonds marked.
#[test]
fn step_frames_capped_with_displacement_times_and_damage() {
    let d = run_case(2, "paraview_steps", "notched_tension", &["-fracture_frames", "7"]);
    let frames = pvd(&d);
    let steps: Vec<usize> = frames
        .iter()
        .map(|(_, f)| f["frames/step_".len()..f.len() - 4].parse().unwrap())
        .collect();
    assert_eq!(steps, [15, 30, 45, 60, 75, 90, 100]);
    assert_eq!(std::fs::read_dir(d.join("frames")).unwrap().count(), 7);
    let (_, load) = read_csv(&d.join("load.csv"));
    assert_eq!(summary(&d)["fracture"]["pvd_time"], "applied displacement (m)");
    for ((t, f), s) in frames.iter().zip(&steps) {
        let row = load.iter().find(|r| r[0] as usize == *s).unwrap();
        assert!(
            (t - row[1]).abs() < 1e-11 * row[1],
            "step {s}: time {t} vs {}",
            row[1]
        );
        let p = read_binary_vtu(&d.join(f));
        assert_eq!(p.field_data["step"], *s as f64);
        assert_eq!(p.field_data["applied_displacement"], row[1]);
        assert_eq!(p.field_data["reaction_force"], row[2]);
        assert_eq!(p.field_data["broken_bonds"], row[3]);
        let (conn, broken) = (&p.arrays["connectivity"], &p.arrays["damage@cell"]);
        assert_eq!(
            broken.iter().sum::<f64>(),
            row[3] + p.field_data["detached_bonds"],
            "step {s}: broken and detached bonds"
        );
        let (mut all, mut gone) = (vec![0.0; p.n_points], vec![0.0; p.n_points]);
        for (b, &x) in broken.iter().enumerate() {
            for e in [conn[2 * b], conn[2 * b + 1]] {
                all[e as usize] += 1.0;
                gone[e as usize] += x;
            }
        }
        for k in 0..p.n_points {
            assert_eq!(p.arrays["damage"][k], gone[k] / all[k], "step {s}: particle {k}");
        }
    }
}

/// Events: with a cap of 6 frames, the run's frames are spread over it
/// (every 2^k-th event, k growing as the run goes on, and the last at the
/// full load), at most 6, the thinned-out ones removed; the time is the
/// event number and each frame's field data holds its load point. With
/// `-fracture_frames 0` no frame is written and the .pvd is empty.
#[test]
fn event_frames_capped_and_thinned() {
    let args = ["-fracture_energy", "0.003", "-E", "1500"];
    let mut a = args.to_vec();
    a.extend(["-fracture_frames", "6"]);
    let d = run_case(1, "paraview_events", "notched_tension", &a);
    let s = summary(&d);
    let events = s["fracture"]["events"].as_u64().unwrap() as usize;
    assert!(events > 20, "{events} events");
    let frames = pvd(&d);
    let nums: Vec<usize> = frames
        .iter()
        .map(|(_, f)| f["frames/event_".len()..f.len() - 4].parse().unwrap())
        .collect();
    assert!(nums.len() <= 6 && nums.len() >= 3, "{nums:?}");
    assert_eq!(
        *nums.last().unwrap(),
        events + 1,
        "the last frame is at the full load"
    );
    let every = nums[0];
    assert!(
        every.is_power_of_two()
            && nums[..nums.len() - 1]
                .iter()
                .enumerate()
                .all(|(k, &n)| n == every * (k + 1))
    );
    assert!(
        events + 1 - nums[nums.len() - 2] <= 2 * every,
        "frames spread to the end: {nums:?}"
    );
    assert_eq!(std::fs::read_dir(d.join("frames")).unwrap().count(), nums.len());
    assert_eq!(s["fracture"]["pvd_time"], "event number");
    let (_, load) = read_csv(&d.join("load.csv"));
    for ((t, f), n) in frames.iter().zip(&nums) {
        assert_eq!(*t, *n as f64);
        let p = read_binary_vtu(&d.join(f));
        let row = load.iter().find(|r| r[0] as usize == *n).unwrap();
        assert_eq!(p.field_data["event"], *n as f64);
        assert_eq!(p.field_data["applied_displacement"], row[1]);
    }
    let mut a = args.to_vec();
    a.extend(["-fracture_frames", "0"]);
    let d = run_case(1, "paraview_no_frames", "notched_tension", &a);
    assert!(pvd(&d).is_empty() && !d.join("frames").exists());
    assert!(d.join("result.vtu").is_file());
}

/// `-vtk_compression 0` writes raw pieces (the same values); a level past
/// 9 is refused naming the option, exit code 2, nothing written.
#[test]
fn vtk_compression_levels() {
    let z = run_case(1, "paraview_z1", "tests/scenes/tension.toml", &[]);
    let raw = run_case(
        1,
        "paraview_z0",
        "tests/scenes/tension.toml",
        &["-vtk_compression", "0"],
    );
    let (a, b) = (
        read_binary_vtu(&z.join("result_0.vtu")),
        read_binary_vtu(&raw.join("result_0.vtu")),
    );
    assert!(a.compressed && !b.compressed);
    assert_eq!(a.arrays, b.arrays);
    let d = out_dir("paraview_z12");
    let o = run(
        1,
        &[
            "-case",
            "tests/scenes/tension.toml",
            "-vtk_compression",
            "12",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("-vtk_compression 12")
            || stderr(&o).contains("-vtk_compression 12")
    );
    assert!(!d.exists());
}
