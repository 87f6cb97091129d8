//! The distributed layout (`-lattice_layout distributed`, stage 3 of
//! docs/DISTRIBUTED_PLAN.md: each rank builds only the triangles, bonds,
//! stencils and springs around its own particles) against the replicated
//! layout, on 1, 2 and 3 ranks, with the same (Hilbert) partition.
//!
//! Tolerances: the lattice is the same bit for bit (fingerprint, counts,
//! particles.csv's coordinates); the matrix rows are the same bit for bit
//! (the unit test in lattice/local.rs), but the whole-lattice sums that
//! set the springs (sum of l^2, the area) are added in another order over
//! the ranks, so springs agree to 1e-12 and displacements to 1e-6 of
//! max |u| at -ksp_rtol 1e-10 (the solver tolerance of tests/solver_runs.rs).
mod common;
use common::*;

fn run_layout(case: &str, np: usize, layout: &str, extra: &[&str]) -> std::path::PathBuf {
    let dir = out_dir(&format!("layout_{case}_{layout}_np{np}{}", extra.join("")));
    let mut args = vec![
        "-case",
        case,
        "-out",
        dir.to_str().unwrap(),
        "-ksp_rtol",
        "1e-10",
        "-partitioner",
        "hilbert",
        "-lattice_layout",
        layout,
    ];
    args.extend_from_slice(extra);
    run_ok(np, &args);
    dir
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

#[test]
fn distributed_layout_gives_the_replicated_result() {
    let cases: [(&str, &[&str]); 4] = [
        ("square_hole", &[]),
        ("beam_bending", &[]),
        (
            "square_hole",
            &["-springs", "paper", "-calibrate", "false", "-nu", "0.25"],
        ),
        ("cantilever_exact", &[]),
    ];
    for (case, extra) in cases {
        let mut first: Option<std::path::PathBuf> = None;
        for np in [1, 2, 3] {
            let r = run_layout(case, np, "replicated", extra);
            let d = run_layout(case, np, "distributed", extra);
            let at = format!("{case} {extra:?} np {np}");
            let (sr, sd) = (summary(&r), summary(&d));
            assert_eq!(sd["lattice_layout"], "distributed", "{at}");
            assert_eq!(sr["lattice_layout"], "replicated", "{at}");
            for key in [
                "lattice_fingerprint",
                "n_particles",
                "n_bonds",
                "n_type1",
                "n_type2",
                "n_mls_fallback",
                "n_triangles",
                "n_sliver_triangles",
                "min_angle_deg",
            ] {
                assert_eq!(sd[key], sr[key], "{at}: {key}");
            }
            assert_eq!(sd["partition"]["edge_cut"], sr["partition"]["edge_cut"], "{at}");
            if np > 1 {
                assert_eq!(
                    sd["triangulation_split"], true,
                    "{at}: the triangulation was not split"
                );
            }
            assert!(coordinates(&r) == coordinates(&d), "{at}: particles differ");
            // The files of the whole lattice: the same rows and columns,
            // values to 1e-6 of each column's largest (the window solves of
            // the calibration go through MUMPS, whose parallel scheduling
            // can change the last bits from run to run on a loaded machine).
            for f in std::fs::read_dir(&r).unwrap() {
                let name = f.unwrap().file_name().into_string().unwrap();
                if name.ends_with(".csv") {
                    let ((ha, a), (hb, b)) = (read_csv(&r.join(&name)), read_csv(&d.join(&name)));
                    assert_eq!(ha, hb, "{at}: {name}");
                    assert_eq!(a.len(), b.len(), "{at}: {name}");
                    for c in 0..ha.len() {
                        let top = a.iter().map(|row| row[c].abs()).fold(0.0, f64::max);
                        for (x, y) in a.iter().zip(&b) {
                            assert!(
                                (x[c] - y[c]).abs() <= 1e-6 * top,
                                "{at}: {name}, {}: {} vs {}",
                                ha[c],
                                x[c],
                                y[c]
                            );
                        }
                    }
                }
            }
            // The .vtu pieces hold every particle once as an own point, by
            // its lattice id, with the replicated layout's displacement.
            let n = sd["n_particles"].as_u64().unwrap() as usize;
            let u = displacements(&r);
            let umax = u.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
            let mut seen = vec![false; n];
            for k in 0..np {
                let piece = read_binary_vtu(&d.join(format!("result_{k}.vtu")));
                let (ids, ghost, disp) = (
                    &piece.arrays["particle_id"],
                    &piece.arrays["vtkGhostType"],
                    &piece.arrays["displacement"],
                );
                for (j, (&id, &g)) in ids.iter().zip(ghost).enumerate() {
                    let id = id as usize;
                    if g == 0.0 {
                        assert!(!seen[id], "{at}: particle {id} owned twice");
                        seen[id] = true;
                    }
                    assert!(
                        (disp[3 * j] - u[id][0]).abs() <= 1e-6 * umax,
                        "{at}: piece {k}, particle {id}"
                    );
                }
            }
            assert!(seen.iter().all(|&s| s), "{at}: a particle is in no piece");
            for key in ["external_work", "max_displacement"] {
                let (a, b) = (sd[key].as_f64().unwrap(), sr[key].as_f64().unwrap());
                assert!(rel(a, b) < 1e-9, "{at}: {key} {a} vs {b}");
            }
            let diff = max_rel_diff(&displacements(&d), &displacements(&r));
            assert!(diff < 1e-6, "{at}: displacements differ by {diff:e}");
            for key in ["k_n", "k_s", "area", "alpha", "h_mean_nn"] {
                let (a, b) = (sd[key].as_f64().unwrap(), sr[key].as_f64().unwrap());
                assert!(rel(a, b) < 1e-12, "{at}: {key} {a} vs {b}");
            }
            let (ed, er) = (
                sd["strain_energy"].as_f64().unwrap(),
                sr["strain_energy"].as_f64().unwrap(),
            );
            assert!(rel(ed, er) < 1e-6, "{at}: strain energy {ed} vs {er}");
            assert_eq!(sd["assembly_mallocs"], 0.0, "{at}");
            if let Some(e) = sr["err_vs_reference"].as_f64() {
                let f = sd["err_vs_reference"].as_f64().unwrap();
                assert!(rel(e, f) < 1e-6, "{at}: Err {f} vs {e}");
            }
            // The same lattice on any rank count.
            match &first {
                None => first = Some(d),
                Some(f) => {
                    assert_eq!(
                        summary(f)["lattice_fingerprint"],
                        sd["lattice_fingerprint"],
                        "{at}"
                    );
                    let diff = max_rel_diff(&displacements(&d), &displacements(f));
                    assert!(diff < 1e-6, "{at}: against 1 rank {diff:e}");
                }
            }
        }
    }
}

/// The fracture scene of the tests below: structure c, energy criterion.
const NOTCHED_C: [&str; 6] = [
    "-case",
    "notched_tension",
    "-structure",
    "c",
    "-fracture_energy",
    "0.002",
];

/// `-partitioner ptscotch` in the distributed layout: the Hilbert parts
/// repartitioned by PT-Scotch on the ranks' rows of the particle graph,
/// the particles sent to their new owners and each part built again. On
/// 2 and 3 ranks against the replicated layout on 1: the same lattice
/// (fingerprint, counts, particles.csv's ids and coordinates bit for bit,
/// the ids streamed in more runs than the Hilbert parts'),
/// displacements and strain energy to 1e-6 (`-ksp_rtol 1e-10`; PT-Scotch
/// cuts differently from run to run here, so only to solver tolerance),
/// every particle owned once over the .vtu pieces, parts within PT-Scotch's
/// balance (5 %), and on 3 ranks an edge cut below 0.8x the Hilbert parts'
/// (PT-Scotch's varies from run to run: 89-98 bonds in 12 runs here,
/// against 157 for the Hilbert parts).
/// Then fracture on 3 ranks: the same breaks in the same order, events,
/// held dofs and crack picture as the replicated run.
#[test]
fn ptscotch_repartitions_the_distributed_layout() {
    let run_with = |np: usize, layout: &str, partitioner: &str, case: &[&str]| {
        let dir = out_dir(&format!(
            "ptscotch_{}_{layout}_{partitioner}_np{np}",
            case[1].replace(['/', '.'], "_")
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let mut args = vec![
            "-out",
            dir.to_str().unwrap(),
            "-ksp_rtol",
            "1e-10",
            "-lattice_layout",
            layout,
        ];
        if np > 1 {
            args.extend_from_slice(&["-partitioner", partitioner]);
        }
        args.extend_from_slice(case);
        let o = run_ok(np, &args);
        (dir, String::from_utf8_lossy(&o.stdout).to_string())
    };
    let case = ["-case", "square_hole"];
    let (r, _) = run_with(1, "replicated", "metis", &case);
    let sr = summary(&r);
    let n = sr["n_particles"].as_u64().unwrap() as usize;
    let (h3, _) = run_with(3, "distributed", "hilbert", &case);
    let hilbert_cut = summary(&h3)["partition"]["edge_cut"].as_u64().unwrap();
    // Runs of consecutive ids over the ranks' own particles (the pieces'
    // non-ghost points): particles.csv comes to rank 0 run by run.
    let runs = |d: &std::path::Path, np: usize| -> usize {
        (0..np)
            .map(|k| {
                let piece = read_binary_vtu(&d.join(format!("result_{k}.vtu")));
                let mut ids: Vec<u64> = piece.arrays["particle_id"]
                    .iter()
                    .zip(&piece.arrays["vtkGhostType"])
                    .filter(|(_, &g)| g == 0.0)
                    .map(|(&id, _)| id as u64)
                    .collect();
                ids.sort_unstable();
                1 + ids.windows(2).filter(|w| w[1] != w[0] + 1).count()
            })
            .sum()
    };
    let hilbert_runs = runs(&h3, 3);
    for np in [2, 3] {
        let at = format!("square_hole np {np}");
        let (d, _) = run_with(np, "distributed", "ptscotch", &case);
        let sd = summary(&d);
        assert_eq!(sd["lattice_layout"], "distributed", "{at}");
        assert_eq!(sd["partition"]["partitioner"], "ptscotch", "{at}");
        for key in [
            "lattice_fingerprint",
            "n_particles",
            "n_bonds",
            "n_triangles",
            "n_mls_fallback",
        ] {
            assert_eq!(sd[key], sr[key], "{at}: {key}");
        }
        assert!(coordinates(&r) == coordinates(&d), "{at}: particles differ");
        let ids = |d: &std::path::Path| {
            read_csv(&d.join("particles.csv"))
                .1
                .iter()
                .map(|row| row[0])
                .collect::<Vec<f64>>()
        };
        assert!(ids(&r) == ids(&d), "{at}: particles.csv's ids differ");
        if np == 3 {
            let (pt, hb) = (runs(&d, np), hilbert_runs);
            assert!(
                pt > hb,
                "{at}: PT-Scotch's parts own {pt} runs of ids, the Hilbert parts {hb}"
            );
        }
        let diff = max_rel_diff(&displacements(&d), &displacements(&r));
        assert!(diff < 1e-6, "{at}: displacements differ by {diff:e}");
        let (ed, er) = (
            sd["strain_energy"].as_f64().unwrap(),
            sr["strain_energy"].as_f64().unwrap(),
        );
        assert!(rel(ed, er) < 1e-6, "{at}: strain energy {ed} vs {er}");
        let largest = sd["partition"]["largest_part"].as_u64().unwrap() as f64;
        assert!(
            largest <= 1.05 * n as f64 / np as f64,
            "{at}: largest part {largest} of {n}"
        );
        let cut = sd["partition"]["edge_cut"].as_u64().unwrap();
        if np == 3 {
            assert!(
                (cut as f64) < 0.8 * hilbert_cut as f64,
                "{at}: edge cut {cut}, Hilbert parts' {hilbert_cut}"
            );
        }
        let mut seen = vec![false; n];
        for k in 0..np {
            let piece = read_binary_vtu(&d.join(format!("result_{k}.vtu")));
            for (&id, &g) in piece.arrays["particle_id"]
                .iter()
                .zip(&piece.arrays["vtkGhostType"])
            {
                if g == 0.0 {
                    assert!(!seen[id as usize], "{at}: particle {id} owned twice");
                    seen[id as usize] = true;
                }
            }
        }
        assert!(seen.iter().all(|&s| s), "{at}: a particle is in no piece");
    }
    let case = NOTCHED_C;
    let (r, said_r) = run_with(1, "replicated", "metis", &case);
    let (d, said_d) = run_with(3, "distributed", "ptscotch", &case);
    let (fr, fd) = (&summary(&r)["fracture"], &summary(&d)["fracture"]);
    assert!(
        fr["broken_bonds"].as_u64().unwrap() > 20,
        "{}",
        fr["broken_bonds"]
    );
    for key in ["broken_order", "detached_bonds", "held_dofs", "events", "steps"] {
        assert_eq!(fd[key], fr[key], "fracture np 3: {key}");
    }
    let said = |s: &str| -> Vec<String> {
        s.lines()
            .filter(|l| l.contains("particle(s)"))
            .map(String::from)
            .collect()
    };
    assert_eq!(said(&said_d), said(&said_r), "fracture np 3: messages");
    let peak = fr["peak_reaction"].as_f64().unwrap();
    assert!(
        (fd["peak_reaction"].as_f64().unwrap() - peak).abs() <= 1e-6 * peak,
        "fracture np 3: peak {} vs {peak}",
        fd["peak_reaction"]
    );
    assert!(
        std::fs::read(r.join("crack_100.png")).unwrap() == std::fs::read(d.join("crack_100.png")).unwrap(),
        "fracture np 3: crack_100.png differs"
    );
}

/// Fracture on distributed data (stage 7): on 1, 2 and 3 ranks the
/// distributed layout breaks the same bonds in the same order as the
/// replicated layout on the same (Hilbert) parts, with the same
/// detachments, held dofs and messages about floating, dangling and
/// pinned bodies; the load path to 1e-6 of its largest reaction and
/// particles.csv to 1e-6 of each column's largest (the solves differ in
/// their sums' order: `-ksp_rtol 1e-10`); the crack pictures byte for
/// byte (they depend on the breaks only). Three runs: the energy criterion
/// event by event (with the toughness patch), a bar whose pieces float
/// and dangle in load steps breaking every bond over its limit, and
/// Weibull strengths (drawn per bond id).
#[test]
fn fracture_on_distributed_data_breaks_the_same_bonds() {
    let cases: [(&str, &[&str]); 4] = [
        (
            "notched_tension",
            &["-structure", "c", "-fracture_energy", "0.002"],
        ),
        ("tests/scenes/bar_fracture.toml", &[]),
        (
            "notched_tension",
            &["-weibull_modulus", "6", "-fracture_steps", "40"],
        ),
        (
            "tests/scenes/bar_fracture.toml",
            &["-fracture_stencils", "delete"],
        ),
    ];
    for (c, (case, extra)) in cases.into_iter().enumerate() {
        let mut one: Option<(serde_json::Value, String)> = None;
        for np in [1, 2, 3] {
            let at = format!("{case} {extra:?} np {np}");
            let mut out = Vec::new();
            for layout in ["replicated", "distributed"] {
                let dir = out_dir(&format!("fracture_layout_{c}_{layout}_np{np}"));
                let _ = std::fs::remove_dir_all(&dir);
                let mut args = vec![
                    "-case",
                    case,
                    "-out",
                    dir.to_str().unwrap(),
                    "-ksp_rtol",
                    "1e-10",
                    "-partitioner",
                    "hilbert",
                    "-lattice_layout",
                    layout,
                ];
                args.extend_from_slice(extra);
                let o = run_ok(np, &args);
                let said: String = String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .filter(|l| l.contains("particle(s)"))
                    .map(|l| format!("{l}\n"))
                    .collect();
                out.push((dir, said));
            }
            let ((r, said_r), (d, said_d)) = (&out[0], &out[1]);
            let (fr, fd) = (&summary(r)["fracture"], &summary(d)["fracture"]);
            assert!(
                fr["broken_bonds"].as_u64().unwrap() > 20,
                "{at}: {}",
                fr["broken_bonds"]
            );
            for key in [
                "broken_order",
                "detached_bonds",
                "frozen_particles",
                "held_dofs",
                "events",
                "steps",
            ] {
                assert_eq!(fd[key], fr[key], "{at}: {key}");
            }
            assert_eq!(said_d, said_r, "{at}: messages");
            // Totals over the ranks' own items.
            let (sr, sd) = (summary(r), summary(d));
            for (key, tol) in [
                ("limit_min", 1e-12),
                ("limit_max", 1e-12),
                ("broken_bond_energy", 1e-9),
                ("dissipated_energy", 1e-6),
            ] {
                let (a, b) = (fr[key].as_f64().unwrap(), fd[key].as_f64().unwrap());
                assert!(rel(a, b) <= tol, "{at}: {key} {b} vs {a}");
            }
            for key in ["max_displacement", "n_mls_fallback", "n_bonds"] {
                let (a, b) = (sr[key].as_f64().unwrap(), sd[key].as_f64().unwrap());
                assert!(rel(a, b) <= 1e-6, "{at}: {key} {b} vs {a}");
            }
            let peak = fr["peak_reaction"].as_f64().unwrap();
            assert!(
                (fd["peak_reaction"].as_f64().unwrap() - peak).abs() <= 1e-6 * peak,
                "{at}: peak {} vs {peak}",
                fd["peak_reaction"]
            );
            for name in ["load.csv", "particles.csv"] {
                let ((ha, a), (hb, b)) = (read_csv(&r.join(name)), read_csv(&d.join(name)));
                assert_eq!(ha, hb, "{at}: {name}");
                assert_eq!(a.len(), b.len(), "{at}: {name}");
                for c in 0..ha.len() {
                    let top = a.iter().map(|row| row[c].abs()).fold(0.0, f64::max);
                    for (x, y) in a.iter().zip(&b) {
                        assert!(
                            (x[c] - y[c]).abs() <= 1e-6 * top,
                            "{at}: {name}, {}: {} vs {}",
                            ha[c],
                            x[c],
                            y[c]
                        );
                    }
                }
            }
            for pct in ["025", "100"] {
                let name = format!("crack_{pct}.png");
                assert!(
                    std::fs::read(r.join(&name)).unwrap() == std::fs::read(d.join(&name)).unwrap(),
                    "{at}: {name} differs"
                );
            }
            assert_eq!(summary(d)["lattice_layout"], "distributed", "{at}");
            {
                // result.pvtu's pieces hold every particle once as its own,
                // with the replicated result.vtu's displacement and damage,
                // and every bond once. (The reader keeps the point array of
                // the two named damage.)
                let whole = read_binary_vtu(&r.join("result.vtu"));
                let wid = &whole.arrays["particle_id"];
                let wu = &whole.arrays["displacement"];
                let wd = &whole.arrays["damage"];
                assert_eq!(wd.len(), wid.len(), "{at}: damage per particle");
                let umax = wu.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let mut at_id = vec![usize::MAX; wid.len()];
                for (k, &id) in wid.iter().enumerate() {
                    at_id[id as usize] = k;
                }
                let (mut own, mut bonds) = (0, 0);
                for k in 0..np {
                    let piece = read_binary_vtu(&d.join(format!("result_{k}.vtu")));
                    for (key, v) in &whole.field_data {
                        let got = piece.field_data[key];
                        assert!(
                            (got - v).abs() <= 1e-6 * v.abs().max(peak),
                            "{at}: piece {k}, {key} {got} vs {v}"
                        );
                    }
                    let (ids, ghost, u) = (
                        &piece.arrays["particle_id"],
                        &piece.arrays["vtkGhostType"],
                        &piece.arrays["displacement"],
                    );
                    let dmg = &piece.arrays["damage"];
                    for (j, &id) in ids.iter().enumerate() {
                        own += usize::from(ghost[j] == 0.0);
                        let w = at_id[id as usize];
                        if ghost[j] == 0.0 {
                            assert_eq!(dmg[j], wd[w], "{at}: piece {k}, damage of particle {id}");
                        }
                        for c in 0..3 {
                            assert!(
                                (u[3 * j + c] - wu[3 * w + c]).abs() <= 1e-6 * umax,
                                "{at}: piece {k}, particle {id}"
                            );
                        }
                    }
                    bonds += piece.arrays["bond_type"].len();
                }
                assert_eq!(own, wid.len(), "{at}: own particles over the pieces");
                assert_eq!(
                    bonds,
                    whole.arrays["bond_type"].len(),
                    "{at}: bonds over the pieces"
                );

                // The frames: one .pvtu per frame of the replicated run, with
                // its ranks' pieces beside it.
                let list = |dir: &std::path::Path| -> Vec<String> {
                    let mut v: Vec<String> = std::fs::read_dir(dir.join("frames"))
                        .unwrap()
                        .map(|e| e.unwrap().file_name().into_string().unwrap())
                        .collect();
                    v.sort();
                    v
                };
                let mut expect: Vec<String> = list(r)
                    .iter()
                    .flat_map(|f| {
                        let stem = f.trim_end_matches(".vtu").to_string();
                        std::iter::once(format!("{stem}.pvtu"))
                            .chain((0..np).map(move |k| format!("{stem}_{k}.vtu")))
                    })
                    .collect();
                expect.sort();
                assert_eq!(list(d), expect, "{at}: frames");
            }
            // The same breaks on any number of ranks.
            match &one {
                None => one = Some((fd.clone(), said_d.clone())),
                Some((f1, s1)) => {
                    assert_eq!(fd["broken_order"], f1["broken_order"], "{at}: against 1 rank");
                    assert_eq!(said_d, s1, "{at}: messages against 1 rank");
                }
            }
        }
    }
}

/// The frame files a run's fracture.pvd lists, in its order.
fn pvd_frames(dir: &std::path::Path) -> Vec<String> {
    let pvd = std::fs::read_to_string(dir.join("fracture.pvd")).unwrap();
    pvd.split("file=\"")
        .skip(1)
        .map(|r| r[..r.find('"').unwrap()].to_string())
        .collect()
}

/// A stopped run's directory as `-restart` finds it: the finished run
/// `from` copied to `to`.partial (its files and frames, its last
/// checkpoint), without the mark of a complete result.
fn as_stopped(from: &std::path::Path, to: &std::path::Path) {
    let work = std::path::PathBuf::from(format!("{}.partial", to.display()));
    let _ = std::fs::remove_dir_all(to);
    let _ = std::fs::remove_dir_all(&work);
    for sub in ["", "frames"] {
        std::fs::create_dir_all(work.join(sub)).unwrap();
        for e in std::fs::read_dir(from.join(sub)).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().into_string().unwrap();
            if e.file_type().unwrap().is_file() && name != ".dlsm-petsc-result" && name != ".lock" {
                std::fs::copy(e.path(), work.join(sub).join(&name)).unwrap();
            }
        }
    }
}

/// Checkpoints are the same in both layouts: a run's checkpoint (taken
/// from its finished directory, at event 40 of 55) continued in the other
/// layout on another number of ranks breaks the same bonds in the same
/// order as the uninterrupted run, with its load path to 1e-6 of the
/// largest reaction; replicated on 1 rank to distributed on 3,
/// distributed on 3 to replicated on 2, and distributed on 3 in
/// PT-Scotch's parts to distributed on 2 in the Hilbert parts.
#[test]
fn a_checkpoint_continues_in_either_layout() {
    let base = [&NOTCHED_C[..], &["-checkpoint_every", "20", "-ksp_rtol", "1e-10"]].concat();
    for (first, then) in [
        (("replicated", 1, "hilbert"), ("distributed", 3, "hilbert")),
        (("distributed", 3, "hilbert"), ("replicated", 2, "hilbert")),
        (("distributed", 3, "ptscotch"), ("distributed", 2, "hilbert")),
    ] {
        let at = format!("{first:?} then {then:?}");
        let full = out_dir(&format!("restart_layout_full_{}_{}", first.0, first.2));
        let mut args = base.to_vec();
        args.extend([
            "-lattice_layout",
            first.0,
            "-partitioner",
            first.2,
            "-out",
            full.to_str().unwrap(),
        ]);
        run_ok(first.1, &args);
        let cp: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(full.join("checkpoint.json")).unwrap()).unwrap();
        assert_eq!(cp["step"], 40, "{at}");
        assert_eq!(cp["version"], 5, "{at}");
        let cont = out_dir(&format!("restart_layout_cont_{}_{}", then.0, first.2));
        as_stopped(&full, &cont);
        let mut args = base.to_vec();
        args.extend([
            "-lattice_layout",
            then.0,
            "-partitioner",
            then.2,
            "-restart",
            cont.to_str().unwrap(),
        ]);
        let o = run_ok(then.1, &args);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("restart from"),
            "{at}: not a restart"
        );
        let (a, b) = (summary(&full), summary(&cont));
        assert_eq!(b["lattice_layout"], then.0, "{at}");
        assert_eq!(b["fracture"]["first_step"], 41, "{at}");
        for key in ["broken_order", "detached_bonds", "held_dofs", "events"] {
            assert_eq!(b["fracture"][key], a["fracture"][key], "{at}: {key}");
        }
        // The frames: as many as the uninterrupted run's, those before
        // the checkpoint in the first layout's form (a .vtu, or a .pvtu
        // with its pieces), every file listed there.
        let (fa, fb) = (pvd_frames(&full), pvd_frames(&cont));
        assert_eq!(fa.len(), fb.len(), "{at}: frames {fa:?} vs {fb:?}");
        for f in &fb {
            assert!(cont.join(f).is_file(), "{at}: {f} listed but missing");
            if f.ends_with(".pvtu") {
                let text = std::fs::read_to_string(cont.join(f)).unwrap();
                for piece in text.split("Source=\"").skip(1) {
                    let piece = &piece[..piece.find('"').unwrap()];
                    assert!(
                        cont.join("frames").join(piece).is_file(),
                        "{at}: {piece} of {f} missing"
                    );
                }
            }
        }
        let before: Vec<&String> = fb
            .iter()
            .filter(|f| f.contains("_0000") && f.as_str() < "frames/event_000041")
            .collect();
        assert!(!before.is_empty(), "{at}: no frame before the checkpoint kept");
        let ext = if first.0 == "distributed" { ".pvtu" } else { ".vtu" };
        assert!(before.iter().all(|f| f.ends_with(ext)), "{at}: {before:?}");
        let ((ha, ra), (hb, rb)) = (read_csv(&full.join("load.csv")), read_csv(&cont.join("load.csv")));
        assert_eq!((ha, ra.len()), (hb, rb.len()), "{at}: load.csv");
        let top = ra.iter().map(|r| r[2].abs()).fold(0.0, f64::max);
        for (x, y) in ra.iter().zip(&rb) {
            assert!(
                (x[2] - y[2]).abs() <= 1e-6 * top,
                "{at}: event {}: {} vs {}",
                x[0],
                x[2],
                y[2]
            );
        }
    }
}

/// A distributed run killed after a checkpoint keeps its frames (each a
/// .pvtu with its pieces) in the work directory, and its restart lists as
/// many frames as the uninterrupted run, every one of them on disk, after
/// the same breaks. (One rank: the run is killed as a batch system would,
/// by a signal to the process.)
#[test]
fn a_killed_distributed_run_keeps_its_frames() {
    let base = [
        &NOTCHED_C[..],
        &[
            "-h",
            "0.01",
            "-checkpoint_every",
            "10",
            "-lattice_layout",
            "distributed",
        ],
    ]
    .concat();
    let full = out_dir("killed_distributed_full");
    let mut args = base.to_vec();
    args.extend(["-out", full.to_str().unwrap()]);
    run_ok(1, &args);
    let part = out_dir("killed_distributed_part");
    let _ = std::fs::remove_dir_all(&part);
    let _ = std::fs::remove_dir_all(format!("{}.partial", part.display()));
    let killed_at = kill_after_checkpoint(&base, &part, 20, 300);
    let work = std::path::PathBuf::from(format!("{}.partial", part.display()));
    let kept: Vec<String> = std::fs::read_dir(work.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(
        kept.iter().any(|f| f.ends_with(".pvtu")),
        "no frame kept: {kept:?}"
    );
    let mut args = base.to_vec();
    args.extend(["-restart", part.to_str().unwrap()]);
    run_ok(1, &args);
    assert_eq!(broken_order(&full), broken_order(&part));
    assert_eq!(
        summary(&part)["fracture"]["first_step"].as_u64().unwrap(),
        killed_at + 1
    );
    let (a, b) = (pvd_frames(&full), pvd_frames(&part));
    assert_eq!(a, b, "frames listed");
    for f in &b {
        assert!(part.join(f).is_file(), "{f} listed but missing");
        let piece = f.replace(".pvtu", "_0.vtu");
        assert!(part.join(&piece).is_file(), "{piece} missing");
    }
}

/// Each rank holds its part of the lattice: the counted bytes of the
/// largest rank at the end of the set-up fall with the ranks, where in the
/// replicated layout they stay (the bound leaves room for the band of
/// neighbours' particles each part holds and the boundary particles every
/// part holds).
#[test]
fn distributed_layout_holds_a_part_on_each_rank() {
    let bytes = |d: &std::path::Path| {
        summary(d)["project_bytes"]["set_up"]["max_rank"]
            .as_f64()
            .unwrap()
    };
    let extra: &[&str] = &["-h", "0.5"];
    let r1 = bytes(&run_layout("square_hole", 1, "replicated", extra));
    let r3 = bytes(&run_layout("square_hole", 3, "replicated", extra));
    let d3 = bytes(&run_layout("square_hole", 3, "distributed", extra));
    assert!(r3 > 0.95 * r1, "replicated: 3 ranks {r3} against 1 rank {r1}");
    assert!(
        d3 < 0.5 * r1,
        "distributed: 3 ranks' largest {d3} against 1 rank {r1}"
    );
}

/// What the distributed layout cannot do yet is refused before anything is
/// built or written, naming the option, on 2 and 3 ranks alike.
#[test]
fn distributed_layout_refusals_are_clear() {
    for np in [2, 3] {
        let cases: [(&[&str], &str); 3] = [
            (&["-case", "plate_tension"], "generated lattices only"),
            (
                &["-case", "square_hole", "-partitioner", "metis"],
                "leave -partitioner out, or give hilbert",
            ),
            (
                &["-case", "square_hole", "-lattice_layout", "sideways"],
                "must be replicated, distributed or auto",
            ),
        ];
        for (args, message) in cases {
            let dir = out_dir(&format!("layout_refused_{np}_{}", args[1]));
            let _ = std::fs::remove_dir_all(&dir);
            let mut a: Vec<&str> = args.to_vec();
            if !a.contains(&"-lattice_layout") {
                a.extend_from_slice(&["-lattice_layout", "distributed"]);
            }
            a.extend_from_slice(&["-out", dir.to_str().unwrap()]);
            let o = run(np, &a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{args:?} np {np}: {err}");
            assert!(err.contains(message), "{args:?} np {np}: {err}");
            assert!(!dir.exists(), "{args:?} np {np}: output written");
        }
    }
}

/// Failure paths in the distributed layout, on 2 and 3 ranks under a
/// timeout (a hang fails): supports that leave a rigid mode free are
/// refused with the replicated layout's message (the pieces found over the
/// ranks), and a point selector on an interior particle is refused (every
/// part holds every boundary particle, not every interior one); nothing is
/// written.
#[test]
fn distributed_layout_failures_stop_every_rank() {
    let dir = out_dir("layout_failures");
    std::fs::create_dir_all(&dir).unwrap();
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/meshes/square_hole.toml")).unwrap();
    let free = dir.join("free.toml");
    std::fs::write(&free, text.replace("[[bc]]\nat = [0.0, 0.0]\nux = 0.0\n", "")).unwrap();
    // square_hole at h = 1 (a 100 x 100 plate with the hole [30, 70]^2):
    // the particle nearest (20, 20) is far from the boundary.
    let interior = dir.join("interior.toml");
    let first = run_layout("square_hole", 1, "replicated", &["-h", "1"]);
    let (_, rows) = read_csv(&first.join("particles.csv"));
    let p = rows
        .iter()
        .min_by(|a, b| ((a[1] - 20.0).hypot(a[2] - 20.0)).total_cmp(&(b[1] - 20.0).hypot(b[2] - 20.0)))
        .unwrap();
    std::fs::write(
        &interior,
        text.replace(
            "[[bc]]\nat = [0.0, 0.0]\nux = 0.0\n",
            &format!("[[bc]]\nat = [{:?}, {:?}]\nux = 0.0\n", p[1], p[2]),
        ),
    )
    .unwrap();
    for np in [2, 3] {
        for (scene, words) in [
            (&free, vec!["insufficient supports", "translation in x"]),
            (
                &interior,
                vec!["no boundary particle at", "boundary particles only"],
            ),
        ] {
            let out = dir.join(format!("o{np}"));
            let o = run_within(
                60,
                np,
                &[
                    "-case",
                    scene.to_str().unwrap(),
                    "-h",
                    "1",
                    "-lattice_layout",
                    "distributed",
                    "-out",
                    out.to_str().unwrap(),
                ],
            );
            let e = stderr(&o);
            assert_ne!(
                o.status.code(),
                Some(124),
                "{} on {np} ranks hung: {e}",
                scene.display()
            );
            assert_eq!(o.status.code(), Some(2), "{} on {np} ranks: {e}", scene.display());
            for w in &words {
                assert!(
                    e.contains(w),
                    "{} on {np} ranks lacks '{w}': {e}",
                    scene.display()
                );
            }
            assert!(!out.exists(), "{}: output written", scene.display());
        }
    }
}

/// The largest rank's counted bytes (project_bytes: the lattice, dof
/// map, loading, springs and bulk terms; PETSc's matrix and preconditioner
/// apart) in the distributed layout at the end of the set-up and after
/// assembly, for square_hole at spacing `h` on `np` ranks, and the
/// particle count.
fn part_bytes(np: usize, h: f64) -> (f64, f64, f64) {
    let d = run_layout("square_hole", np, "distributed", &["-h", &h.to_string()]);
    let s = summary(&d);
    let pb = &s["project_bytes"];
    (
        pb["set_up"]["max_rank"].as_f64().unwrap(),
        pb["after_assembly"]["max_rank"].as_f64().unwrap(),
        s["n_particles"].as_f64().unwrap(),
    )
}

/// Memory scaling at fixed N (about 8e4 particles) on 1, 2, 4 and 8 ranks
/// (oversubscribed): the largest rank's bytes fall like N / p, within the
/// halo each part holds (its two rings of neighbours and every boundary
/// particle): p times the largest rank's bytes stays within 1.2x of one
/// rank's (measured when written: 1.01, 1.03, 1.08 at 2, 4, 8 ranks). The
/// replicated layout's set-up bytes would give p x (8 at 8 ranks).
#[test]
fn memory_falls_like_n_over_p_at_fixed_n() {
    let h = 0.324;
    let (one, one_kept, _) = part_bytes(1, h);
    for np in [2, 4, 8] {
        let (b, kept, _) = part_bytes(np, h);
        let (r, rk) = (np as f64 * b / one, np as f64 * kept / one_kept);
        assert!(
            r < 1.2,
            "set-up on {np} ranks: {b} bytes, {r:.2} x one rank's / {np}"
        );
        assert!(
            rk < 1.2,
            "after assembly on {np} ranks: {kept} bytes, {rk:.2} x one rank's / {np}"
        );
    }
}

/// Weak scaling of the memory: about 1e4 particles per rank on 1, 2, 4 and
/// 8 ranks (oversubscribed): the largest rank's bytes per own particle
/// stay within 1.2x of one rank's (the halo and the boundary particles
/// grow slowly with N; measured when written: 250, 256, 261, 271 bytes per
/// own particle on 1, 2, 4, 8 ranks).
#[test]
fn memory_per_rank_stays_flat_at_fixed_particles_per_rank() {
    let per_rank = 1e4;
    let h_of = |np: usize| (8400.0 / (np as f64 * per_rank)).sqrt();
    let (one, _, n1) = part_bytes(1, h_of(1));
    for np in [2, 4, 8] {
        let (b, _, n) = part_bytes(np, h_of(np));
        let r = (b / (n / np as f64)) / (one / n1);
        assert!(
            r < 1.2,
            "{np} ranks ({n} particles): {b} bytes on the largest, {r:.2} x one rank's per own particle"
        );
    }
}

/// A run that failed writing, as every writing failure must end: exit 5
/// on every rank (no hang), and no result left.
fn failed_whole(o: &std::process::Output, dir: &std::path::Path, np: &str, spec: &str) {
    let e = stderr(o);
    assert_ne!(o.status.code(), Some(124), "np {np}, {spec}: hung: {e}");
    assert_eq!(o.status.code(), Some(5), "np {np}, {spec}: {e}");
    let work = std::path::PathBuf::from(format!("{}.partial", dir.display()));
    assert!(
        !dir.join("summary.json").exists() && !work.exists(),
        "np {np}, {spec}: a result or its work directory was left"
    );
}

/// particles.csv streamed to rank 0 (the distributed layout): when rank 0
/// cannot write it, every rank still ends (rank 0 receives every other
/// rank's rows before it reports), with exit code 5, the file's name in
/// the message and no result left; on 2 and 3 ranks under a 60 s timeout.
/// Each file rank 0 opens is failed in turn until particles.csv's; then
/// particles.csv fails in the middle, after 30 % and 70 % of its bytes
/// (`DLSM_FAIL_WRITE=0:N:B`), while other ranks' rows are still arriving.
/// With the Hilbert parts (one run of ids per rank) and with PT-Scotch's
/// (many runs per rank, received by count).
#[test]
fn a_failed_particles_csv_stream_stops_every_rank() {
    let dir = out_dir("stream_failure");
    let ds = dir.to_str().unwrap();
    let args = |partitioner| {
        [
            "-case",
            "square_hole",
            "-h",
            "1",
            "-lattice_layout",
            "distributed",
            "-partitioner",
            partitioner,
            "-out",
            ds,
        ]
    };
    let failing = |np, partitioner, spec: &str| {
        command_within(60, np, &[("DLSM_FAIL_WRITE", spec)])
            .args(args(partitioner))
            .output()
            .expect("cannot start dlsm-petsc")
    };
    run_ok(2, &args("hilbert"));
    let bytes = std::fs::metadata(dir.join("particles.csv")).unwrap().len();
    std::fs::remove_dir_all(&dir).unwrap();
    for (np, partitioner) in [
        (2usize, "hilbert"),
        (3, "hilbert"),
        (2, "ptscotch"),
        (3, "ptscotch"),
    ] {
        let np_at = format!("{np} {partitioner}");
        let mut hit = None;
        for n in 1..=12 {
            let spec = format!("0:{n}");
            let o = failing(np, partitioner, &spec);
            if o.status.code() == Some(0) {
                break;
            }
            failed_whole(&o, &dir, &np_at, &spec);
            if stderr(&o).contains("particles.csv") {
                hit = Some(n);
                break;
            }
        }
        let n = hit.unwrap_or_else(|| panic!("np {np_at}: no injected failure reached particles.csv"));
        for part in [3, 7] {
            let spec = format!("0:{n}:{}", bytes * part / 10);
            let o = failing(np, partitioner, &spec);
            failed_whole(&o, &dir, &np_at, &spec);
            let e = stderr(&o);
            assert!(
                e.contains("particles.csv") && e.contains("after"),
                "np {np_at}, {spec}: not the mid-write failure: {e}"
            );
        }
    }
}

/// `-lattice_layout auto` below its size (square_hole's 2215 particles, 2
/// ranks) runs the replicated layout, and summary.json says so (the rule
/// itself: driver.rs's unit test).
#[test]
fn auto_layout_below_its_size_is_replicated() {
    let d = run_layout("square_hole", 2, "auto", &[]);
    assert_eq!(summary(&d)["lattice_layout"], "replicated");
}
