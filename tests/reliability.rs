//! Any rank count, any fault: no hang, no mixed or partial output.
//!
//! Every run here is under a timeout (tests/common: exit code 124 is a
//! hang, and fails the test). Write failures are injected with
//! `DLSM_FAIL_WRITE=R:N` (the N-th file rank R opens for writing fails), a
//! failure that one rank meets alone with `DLSM_FAIL_LOCAL=R`.

mod common;
use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every file under `dir` with its bytes (relative paths).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Whether `ok` holds within 10 s (mpirun may return while its ranks
/// still clean up).
fn settled(ok: impl Fn() -> bool) -> bool {
    let t = std::time::Instant::now();
    while !ok() && t.elapsed().as_secs() < 10 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    ok()
}

fn partial(dir: &Path) -> PathBuf {
    PathBuf::from(format!("{}.partial", dir.display()))
}

fn text(o: &std::process::Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs that once deadlocked about every other time on 3 ranks (ranks
/// racing for one probe file) finish, on 3 and 4 ranks, repeatedly.
/// (`scripts/rank_stress.sh` runs 50 of each.)
#[test]
fn many_ranks_never_hang() {
    for np in [3, 4] {
        let d = out_dir(&format!("stress_np{np}"));
        for _ in 0..4 {
            let o = run(np, &["-case", "square_hole", "-out", d.to_str().unwrap()]);
            assert_eq!(o.status.code(), Some(0), "np {np}: {}", text(&o));
        }
    }
}

/// A write that fails anywhere, on any rank, on 1, 2 and 3 ranks: exit 5,
/// the message names the file (and the rank), and the previous result is
/// left byte for byte as it was, with no work directory left behind.
#[test]
fn a_failed_write_leaves_the_previous_result_untouched() {
    let d = out_dir("fail_write");
    run_ok(2, &["-case", "square_hole", "-out", d.to_str().unwrap()]);
    let before = snapshot(&d);
    // Rank 0 opens for writing: its piece, result.pvtu, particles.csv, two
    // line files, summary.json, the result marker. Other ranks: their piece.
    for np in [1usize, 2, 3] {
        let mut cases: Vec<(usize, usize)> = (1..=7).map(|n| (0, n)).collect();
        cases.extend((1..np).map(|r| (r, 1)));
        for (rank, n) in cases {
            let spec = format!("{rank}:{n}");
            let o = run_env(
                np,
                &["-case", "square_hole", "-out", d.to_str().unwrap()],
                &[("DLSM_FAIL_WRITE", &spec)],
            );
            assert_eq!(o.status.code(), Some(5), "np {np}, {spec}: {}", text(&o));
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                err.contains("injected write failure"),
                "np {np}, {spec}: {}",
                text(&o)
            );
            if rank > 0 {
                assert!(
                    err.contains(&format!("rank {rank}:")),
                    "np {np}, {spec}: {}",
                    text(&o)
                );
            }
            assert_eq!(
                err.matches("dlsm-petsc: error:").count(),
                1,
                "one message, from rank 0: {}",
                text(&o)
            );
            assert!(
                snapshot(&d) == before,
                "np {np}, {spec}: the previous result changed"
            );
            assert!(
                !partial(&d).exists(),
                "np {np}, {spec}: the work directory was left behind"
            );
        }
    }
}

/// A result directory holds exactly one run's files: a 1-rank run after a
/// 2-rank run leaves no result_1.vtu, another scene's run no line file of
/// the first.
#[test]
fn a_new_result_replaces_the_old_one_whole() {
    let d = out_dir("replace_whole");
    let ds = d.to_str().unwrap();
    run_ok(2, &["-case", "square_hole", "-out", ds]);
    assert!(d.join("result_1.vtu").is_file() && d.join("line_hole_top.csv").is_file());
    run_ok(1, &["-case", "beam_bending", "-out", ds]);
    assert!(!d.join("result_1.vtu").exists(), "stale piece of the 2-rank run");
    assert!(
        !d.join("line_hole_top.csv").exists(),
        "stale line of the other scene"
    );
    assert_eq!(summary(&d)["case"], "beam_bending");
    assert_eq!(summary(&d)["ranks"], 1);
}

/// Output paths that are not a directory of the run's own are refused
/// (exit 2) on every rank count, without a hang and without touching them.
#[test]
fn bad_output_directories_are_refused() {
    let base = out_dir("bad_out");
    std::fs::create_dir_all(&base).unwrap();
    let file = base.join("a_file");
    std::fs::write(&file, "not a directory").unwrap();
    let foreign = base.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.tex"), "precious").unwrap();
    let under_file = file.join("sub");
    for np in [1, 2, 3] {
        for (dir, want) in [
            (file.clone(), "not a directory"),
            (under_file.clone(), "a_file"),
            (foreign.clone(), "not a dlsm-petsc result"),
        ] {
            let o = run(np, &["-case", "square_hole", "-out", dir.to_str().unwrap()]);
            assert_eq!(
                o.status.code(),
                Some(2),
                "np {np}, {}: {}",
                dir.display(),
                text(&o)
            );
            assert!(String::from_utf8_lossy(&o.stderr).contains(want), "{}", text(&o));
        }
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a directory");
        assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
    }
}

/// Rank R failing alone before a collective the others enter (a failure
/// that was not agreed): the job ends with R's message and exit code within
/// the exit timeout instead of hanging.
#[test]
fn a_lone_failure_ends_the_job() {
    let d = out_dir("lone_failure");
    for np in [2usize, 3] {
        for rank in 0..np {
            let r = rank.to_string();
            let t0 = std::time::Instant::now();
            let o = run_env(
                np,
                &["-case", "square_hole", "-out", d.to_str().unwrap()],
                &[("DLSM_FAIL_LOCAL", &r), ("DLSM_EXIT_TIMEOUT", "2")],
            );
            assert_eq!(o.status.code(), Some(5), "np {np}, rank {rank}: {}", text(&o));
            assert!(
                String::from_utf8_lossy(&o.stderr).contains("injected failure on rank"),
                "{}",
                text(&o)
            );
            assert!(t0.elapsed().as_secs() < 60, "np {np}, rank {rank}: too slow");
            assert!(!d.exists());
        }
    }
}

/// Fracture: a run that fails part-way (a frame or a checkpoint that cannot
/// be written) leaves no frames or work directory (or, once it wrote a
/// checkpoint, only that and its frames), and the previous result unchanged.
#[test]
fn fracture_failures_leave_nothing_behind() {
    let d = out_dir("fracture_fail");
    let ds = d.to_str().unwrap();
    run_ok(
        2,
        &["-case", "notched_tension", "-fracture_steps", "6", "-out", ds],
    );
    let before = snapshot(&d);
    for np in [1, 2, 3] {
        // The 2nd file rank 0 writes is the second frame; the 4th the third
        // frame after two checkpoints.
        for (spec, extra) in [("0:2", "0"), ("0:4", "1")] {
            let o = run_env(
                np,
                &[
                    "-case",
                    "notched_tension",
                    "-fracture_steps",
                    "60",
                    "-checkpoint_every",
                    extra,
                    "-out",
                    ds,
                ],
                &[("DLSM_FAIL_WRITE", spec)],
            );
            assert_eq!(o.status.code(), Some(5), "np {np}: {}", text(&o));
            assert!(snapshot(&d) == before, "np {np}: the previous result changed");
            let w = partial(&d);
            if extra == "0" {
                assert!(!w.exists(), "np {np}: work directory left without a checkpoint");
            } else {
                // With a checkpoint the work directory keeps it and the frames, nothing else.
                let left = snapshot(&w);
                assert!(left.contains_key(Path::new("checkpoint.json")), "{left:?}");
                for f in left.keys() {
                    let s = f.to_string_lossy();
                    assert!(
                        s == "checkpoint.json"
                            || s == ".lock"
                            || (s.starts_with("frames/") && s.ends_with(".vtu")),
                        "np {np}: {s} left in the work directory"
                    );
                }
                std::fs::remove_dir_all(&w).unwrap();
            }
        }
    }
}

/// SIGTERM (what mpirun forwards on Ctrl-C, and what a batch system sends
/// at the end of the wall time) removes the work directory, or keeps just
/// the checkpoint and frames of a checkpointing run; the previous result
/// stays as it was.
#[test]
fn a_signal_removes_the_work_directory() {
    /// The files under `dir` (relative), ignoring entries that disappear
    /// while it looks.
    fn names(dir: &Path) -> Vec<PathBuf> {
        fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
            let Ok(entries) = std::fs::read_dir(dir) else {
                return;
            };
            for e in entries.flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(root, &p, out);
                } else if let Ok(r) = p.strip_prefix(root) {
                    out.push(r.to_path_buf());
                }
            }
        }
        let mut out = Vec::new();
        walk(dir, dir, &mut out);
        out
    }
    let d = out_dir("signal");
    let ds = d.to_str().unwrap();
    run_ok(1, &["-case", "square_hole", "-out", ds]);
    let before = snapshot(&d);
    for (np, every) in [(1usize, "0"), (2, "0"), (2, "2")] {
        let mut child = command(np, &[])
            // 1000 steps: the steps before the crack starts converge at
            // once from the scaled last solution, and with 100 of them a
            // run could finish before the signal had reached every rank.
            .args([
                "-case",
                "notched_tension",
                "-fracture_steps",
                "1000",
                "-checkpoint_every",
                every,
                "-out",
                ds,
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let w = partial(&d);
        let t0 = std::time::Instant::now();
        // Until the run is stepping (frames appear in its work directory).
        // (With 1000 steps a frame is written every 20 steps.)
        while !w.join("frames").join("step_000020.vtu").exists() {
            assert!(t0.elapsed().as_secs() < 120, "no frame appeared");
            assert!(child.try_wait().unwrap().is_none(), "finished before the signal");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        // timeout passes SIGTERM on to mpirun or the program, and then to
        // its process group, mpirun included: mpirun either forwards one
        // SIGTERM to the ranks or, seeing the second, exits at once and
        // leaves them to the watchdog (a_lost_launcher_... tests that path
        // alone). This test once failed in CI that way, before the watchdog.
        std::process::Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap();
        let o = child.wait_with_output().unwrap();
        assert_ne!(o.status.code(), Some(0), "np {np}: {}", text(&o));
        assert!(snapshot(&d) == before, "np {np}: the previous result changed");
        if every == "0" {
            assert!(
                settled(|| !w.exists()),
                "np {np}: the work directory was left behind"
            );
        } else {
            // The ranks may still be removing files: list names only, and
            // skip what vanished between listing and looking.
            settled(|| {
                names(&w).iter().all(|f| {
                    let s = f.to_string_lossy();
                    s == "checkpoint.json" || s == ".lock" || s.starts_with("frames/step_")
                })
            });
            assert!(
                w.join("checkpoint.json").is_file(),
                "np {np}: the checkpoint was lost"
            );
            assert!(
                snapshot(&w).keys().all(|f| {
                    let s = f.to_string_lossy();
                    s == "checkpoint.json" || s == ".lock" || s.starts_with("frames/step_")
                }),
                "np {np}: {:?}",
                snapshot(&w).keys().collect::<Vec<_>>()
            );
            // A rank that mpirun no longer waits for may still be closing a
            // frame it was writing when the signal came (seen: a file created
            // during the removal): wait until the listing holds still.
            let mut last = names(&w);
            let t = std::time::Instant::now();
            loop {
                std::thread::sleep(std::time::Duration::from_millis(500));
                let now = names(&w);
                if now == last || t.elapsed().as_secs() > 10 {
                    break;
                }
                last = now;
            }
            std::fs::remove_dir_all(&w).unwrap();
        }
    }
}

/// The fields of /proc/PID/stat after the command name (state, ppid, ...;
/// the name is skipped as it may hold spaces).
fn stat_fields(pid: &str) -> Option<Vec<String>> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let (_, rest) = stat.rsplit_once(')')?;
    Some(rest.split_whitespace().map(str::to_string).collect())
}

/// The processes whose parent is `pid` (from /proc: procps may be absent).
fn children(pid: u32) -> Vec<u32> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|p| stat_fields(&p.to_string()).is_some_and(|f| f.get(1) == Some(&pid.to_string())))
        .collect()
}

/// Whether process `pid` runs this build's program (the pid not reused by
/// another process, and not a zombie).
fn runs_the_program(pid: u32) -> bool {
    let ours = std::fs::read(format!("/proc/{pid}/cmdline"))
        .is_ok_and(|c| c.split(|&b| b == 0).next() == Some(BIN.as_bytes()));
    ours && stat_fields(&pid.to_string()).is_some_and(|f| f.first().is_some_and(|s| s != "Z" && s != "X"))
}

/// Ranks that a failed assertion would leave running: killed on the way out.
struct Orphans(Vec<u32>);

impl Drop for Orphans {
    fn drop(&mut self) {
        for &p in self.0.iter().filter(|&&p| runs_the_program(p)) {
            let _ = std::process::Command::new("kill")
                .args(["-KILL", &p.to_string()])
                .status();
        }
    }
}

/// mpirun killed outright (or gone at a second SIGTERM within 5 s, which
/// is what `timeout` sends it): its ranks get no signal, and Open MPI ends
/// them about a second later. They remove the work directory first (their
/// parent changed), even in the middle of a solve, when rank 0 prints
/// nothing for seconds; none of them is left running.
#[test]
fn a_lost_launcher_removes_the_work_directory() {
    if std::env::var_os("SLURM_JOB_ID").is_some() {
        // scripts/launch runs srun there, whose tasks are slurmstepd's.
        eprintln!("skipped under Slurm: the launcher is srun, not mpirun");
        return;
    }
    let d = out_dir("lost_launcher");
    let ds = d.to_str().unwrap();
    run_ok(1, &["-case", "square_hole", "-out", ds]);
    let before = snapshot(&d);
    let w = partial(&d);
    for np in [2usize, 3] {
        // About 3.7e5 particles: the solve takes seconds, without a line.
        let mut child = command(np, &[])
            .args(["-case", "square_hole", "-h", "0.15", "-out", ds])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
        let mut seen = String::new();
        loop {
            let mut line = String::new();
            let n = std::io::BufRead::read_line(&mut err, &mut line).unwrap();
            assert!(n > 0, "np {np}: the run ended before its solve:\n{seen}");
            seen.push_str(&line);
            if line.contains("solving") {
                break;
            }
        }
        // timeout's child is mpirun (scripts/launch execs it).
        let launcher = children(child.id());
        assert_eq!(launcher.len(), 1, "np {np}: timeout's children {launcher:?}");
        // The ranks (mpirun may have a helper child of its own as well).
        let ranks: Vec<u32> = children(launcher[0])
            .into_iter()
            .filter(|&p| runs_the_program(p))
            .collect();
        let ranks = Orphans(ranks);
        assert_eq!(ranks.0.len(), np, "np {np}: mpirun's ranks {:?}", ranks.0);
        std::process::Command::new("kill")
            .args(["-KILL", &launcher[0].to_string()])
            .status()
            .unwrap();
        drop(err);
        let o = child.wait_with_output().unwrap();
        assert_ne!(o.status.code(), Some(0), "np {np}");
        assert!(
            settled(|| !w.exists()),
            "np {np}: the work directory was left behind"
        );
        assert!(
            settled(|| !ranks.0.iter().any(|&p| runs_the_program(p))),
            "np {np}: ranks still running: {:?}",
            ranks
                .0
                .iter()
                .filter(|&&p| runs_the_program(p))
                .collect::<Vec<_>>()
        );
        // Nor the directory a clean-up moves aside before it removes it.
        let trash = format!(".{}.removing-", w.file_name().unwrap().to_string_lossy());
        let aside = || {
            std::fs::read_dir(w.parent().unwrap())
                .unwrap()
                .flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(&trash))
                .map(|e| e.path())
                .collect::<Vec<_>>()
        };
        assert!(
            settled(|| aside().is_empty()),
            "np {np}: left aside: {:?}",
            aside()
        );
        assert!(snapshot(&d) == before, "np {np}: the previous result changed");
    }
}

/// A restart continues only the run that wrote the checkpoint: changing a
/// boundary value (top u_y 0.01 -> 0.05) in the scene is refused.
#[test]
fn restart_refuses_a_different_problem() {
    let base = out_dir("restart_other");
    std::fs::create_dir_all(&base).unwrap();
    let scene = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/meshes/notched_tension.toml"
    ))
    .unwrap();
    assert!(scene.contains("uy = 0.01"), "the test edits the top displacement");
    let same = base.join("same.toml");
    let other = base.join("other.toml");
    std::fs::write(&same, &scene).unwrap();
    std::fs::write(&other, scene.replace("uy = 0.01", "uy = 0.05")).unwrap();
    let d = base.join("run");
    let ds = d.to_str().unwrap();
    // A run stopped after its checkpoint at step 2 (its 4th frame fails).
    let o = run_env(
        1,
        &[
            "-case",
            same.to_str().unwrap(),
            "-fracture_steps",
            "20",
            "-checkpoint_every",
            "2",
            "-out",
            ds,
        ],
        &[("DLSM_FAIL_WRITE", "0:4")],
    );
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    assert!(partial(&d).join("checkpoint.json").is_file());
    let o = run(
        1,
        &[
            "-case",
            other.to_str().unwrap(),
            "-fracture_steps",
            "20",
            "-checkpoint_every",
            "2",
            "-restart",
            ds,
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("different run"),
        "{}",
        text(&o)
    );
    // The same problem continues.
    run_ok(
        1,
        &[
            "-case",
            same.to_str().unwrap(),
            "-fracture_steps",
            "20",
            "-checkpoint_every",
            "2",
            "-restart",
            ds,
        ],
    );
    assert_eq!(summary(&d)["fracture"]["first_step"], 3);
}

/// A stopped run's checkpoint is never thrown away by a run that forgot
/// -restart, and -restart continues a run only in its own directory.
#[test]
fn a_stopped_run_is_not_discarded_by_accident() {
    let d = out_dir("stopped_kept");
    let ds = d.to_str().unwrap();
    let args = [
        "-case",
        "notched_tension",
        "-fracture_steps",
        "20",
        "-checkpoint_every",
        "2",
        "-out",
        ds,
    ];
    let o = run_env(1, &args, &[("DLSM_FAIL_WRITE", "0:4")]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let cp = partial(&d).join("checkpoint.json");
    let before = std::fs::read(&cp).unwrap();
    let o = run(1, &args);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("-restart"),
        "{}",
        text(&o)
    );
    assert_eq!(std::fs::read(&cp).unwrap(), before, "the checkpoint changed");
    let other = out_dir("stopped_other");
    let o = run(
        1,
        &[
            "-case",
            "notched_tension",
            "-fracture_steps",
            "20",
            "-restart",
            ds,
            "-out",
            other.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("must be the same"),
        "{}",
        text(&o)
    );
    run_ok(
        1,
        &[
            "-case",
            "notched_tension",
            "-fracture_steps",
            "20",
            "-checkpoint_every",
            "2",
            "-restart",
            ds,
        ],
    );
    assert!(!partial(&d).exists());
}

/// A run too big for the machine (square_hole at h = 0.005: about 3.5e8
/// particles, some 800 GB per rank by the estimate; a node with that much
/// free memory would run it) is refused before anything is built, on every
/// rank count, with the estimate and the largest h that fits; nothing is
/// written.
#[test]
fn a_run_that_cannot_fit_is_refused_up_front() {
    let d = out_dir("too_big");
    for np in [1, 2, 3] {
        let t0 = std::time::Instant::now();
        let o = run(
            np,
            &["-case", "square_hole", "-h", "0.005", "-out", d.to_str().unwrap()],
        );
        assert_eq!(o.status.code(), Some(2), "np {np}: {}", text(&o));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains("not enough memory") && e.contains("largest h that fits"),
            "np {np}: {e}"
        );
        assert!(t0.elapsed().as_secs() < 60, "np {np}: the refusal took too long");
        assert!(
            !d.exists() && !partial(&d).exists(),
            "np {np}: something was written"
        );
    }
}
