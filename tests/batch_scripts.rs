//! The batch scripts of scripts/slurm/ run here without Slurm (they fall
//! back to mpirun): a small strong- and weak-scaling pass must produce its
//! CSV with one row per rank count and the same lattice size across ranks
//! (strong) or twice the particles on twice the ranks (weak, within 10 %).
use std::process::Command;

fn script(name: &str, env: &[(&str, &str)]) -> Vec<Vec<f64>> {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = format!("{}/{name}", env!("CARGO_TARGET_TMPDIR"));
    let _ = std::fs::remove_dir_all(&out);
    let mut c = Command::new("bash");
    c.arg(format!("{root}/scripts/slurm/{name}.sbatch"))
        .env("OUT", &out)
        .env("BIN", env!("CARGO_BIN_EXE_dlsm-petsc"));
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.output().expect("bash");
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(format!("{out}/{}.csv", name.split('_').next().unwrap())).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn strong_and_weak_scaling_scripts_run_without_slurm() {
    let strong = script("strong_scaling", &[("N", "2e4"), ("MAX_RANKS", "2")]);
    assert_eq!(strong.len(), 2);
    assert_eq!(strong[0][1], strong[1][1], "same lattice on 1 and 2 ranks");
    let weak = script("weak_scaling", &[("N_PER_RANK", "1e4"), ("MAX_RANKS", "2")]);
    assert_eq!(weak.len(), 2);
    let ratio = weak[1][1] / weak[0][1];
    assert!((ratio - 2.0).abs() < 0.2, "particles on 2 ranks / on 1: {ratio}");
    // Every row has its 16 columns, the counted bytes of the largest rank
    // among them (at least the particles' coordinates, 16 B each), and the
    // edge cut last (none on 1 rank, some on 2).
    for row in strong.iter().chain(&weak) {
        assert_eq!(row.len(), 16, "{row:?}");
        assert_eq!(row[15] > 0.0, row[0] > 1.0, "{row:?}");
        assert!(row[13] >= 16.0 * row[1] && row[14] > 0.0, "{row:?}");
    }
    // LAYOUT=distributed: the same lattice, and on 2 ranks the largest
    // rank's set-up bytes below 0.6x of the replicated layout's.
    let dist = script(
        "strong_scaling",
        &[("N", "2e4"), ("MAX_RANKS", "2"), ("LAYOUT", "distributed")],
    );
    assert_eq!(dist.len(), 2);
    assert_eq!(dist[1][1], strong[1][1], "the same lattice in both layouts");
    assert!(
        dist[1][13] < 0.6 * strong[1][13],
        "set-up bytes {} against {}",
        dist[1][13],
        strong[1][13]
    );
}

/// As sbatch runs them: a copy of the script in a spool directory of its
/// own, run from another directory, stdin not a terminal. Without a way to
/// find the project it stops at once, naming DLSM_ROOT (exit 2, no CSV);
/// with SLURM_SUBMIT_DIR (what sbatch sets) or DLSM_ROOT it runs; a run that
/// fails stops the job with its log named (exit 1), not with an empty CSV.
#[test]
fn a_spooled_copy_finds_the_project_or_fails_loudly() {
    let root = env!("CARGO_MANIFEST_DIR");
    let tmp = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("spool");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let copy = tmp.join("slurm_script");
    std::fs::copy(format!("{root}/scripts/slurm/strong_scaling.sbatch"), &copy).unwrap();
    let out = tmp.join("out");
    let run = |env: &[(&str, &str)]| {
        let mut c = Command::new("bash");
        c.arg(&copy)
            .current_dir(&tmp)
            .stdin(std::process::Stdio::null())
            .env_remove("DLSM_ROOT")
            .env_remove("SLURM_SUBMIT_DIR")
            .env("OUT", &out)
            .env("N", "2e4")
            .env("MAX_RANKS", "1");
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().expect("bash")
    };
    let err = |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).into_owned();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", err(&o));
    assert!(err(&o).contains("DLSM_ROOT"), "{}", err(&o));
    assert!(!out.join("strong.csv").exists(), "nothing may run");
    let bin = env!("CARGO_BIN_EXE_dlsm-petsc");
    for var in ["SLURM_SUBMIT_DIR", "DLSM_ROOT"] {
        let _ = std::fs::remove_dir_all(&out);
        let o = run(&[(var, root), ("BIN", bin)]);
        assert!(o.status.success(), "{var}: {}", err(&o));
        let csv = std::fs::read_to_string(out.join("strong.csv")).unwrap();
        assert_eq!(csv.lines().count(), 2, "{var}: {csv}");
    }
    let _ = std::fs::remove_dir_all(&out);
    let o = run(&[("DLSM_ROOT", root), ("BIN", "/bin/false")]);
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert!(
        err(&o).contains("failed") && err(&o).contains("np1.log"),
        "{}",
        err(&o)
    );
}
