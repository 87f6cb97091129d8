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
}
