//! `-partitioner ptscotch` and `hilbert` (issue 16): PT-Scotch through
//! PETSc's MatPartitioning cuts the particle graph in parallel instead of
//! METIS on rank 0; the Hilbert curve splits the particles into equal
//! counts on every rank alike. The partition changes only who owns what: on
//! 2 and 3 ranks the displacements equal the 1-rank run's to solver
//! tolerance (rtol 1e-10: 1e-6 relative), every rank owns particles, the
//! parts are balanced to 5 % (PT-Scotch's default imbalance is 1 %; the
//! Hilbert parts to one particle) and the edge cut, counted in
//! summary.json, is within 1.5x of METIS's for PT-Scotch and 2.5x for the
//! Hilbert curve (measured 1.1-1.9x at 3, 4 and 8 ranks on square_hole, 2e5
//! particles: a curve knows nothing of the bonds).
mod common;
use common::*;

#[test]
fn ptscotch_and_hilbert_partitions_give_the_same_solution() {
    let one = run_case(1, "part_np1", "square_hole", &["-ksp_rtol", "1e-10"]);
    let u1 = displacements(&one);
    for ranks in [2, 3] {
        let metis = run_case(
            ranks,
            &format!("part_metis_np{ranks}"),
            "square_hole",
            &["-ksp_rtol", "1e-10"],
        );
        let m = summary(&metis);
        assert_eq!(m["partition"]["partitioner"], "metis");
        for (name, cut_factor) in [("ptscotch", 1.5), ("hilbert", 2.5)] {
            let d = run_case(
                ranks,
                &format!("part_{name}_np{ranks}"),
                "square_hole",
                &["-ksp_rtol", "1e-10", "-partitioner", name],
            );
            assert!(
                max_rel_diff(&displacements(&d), &u1) < 1e-6,
                "{name}, {ranks} ranks"
            );
            let s = summary(&d);
            assert_eq!(s["partition"]["partitioner"], name);
            let n = s["n_particles"].as_f64().unwrap();
            let largest = s["partition"]["largest_part"].as_f64().unwrap();
            assert!(
                largest <= 1.05 * n / ranks as f64,
                "{name}, {ranks} ranks: largest part {largest} of {n}"
            );
            let (cut, cut_metis) = (
                s["partition"]["edge_cut"].as_f64().unwrap(),
                m["partition"]["edge_cut"].as_f64().unwrap(),
            );
            assert!(
                cut > 0.0 && cut <= cut_factor * cut_metis,
                "{name}, {ranks} ranks: cut {cut} vs METIS {cut_metis}"
            );
        }
    }
}

#[test]
fn unknown_partitioner_is_refused() {
    let d = out_dir("part_bad");
    let o = run(
        2,
        &[
            "-case",
            "square_hole",
            "-partitioner",
            "parmetis",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &stderr(&o);
    assert!(
        text.contains("-partitioner parmetis: must be metis, ptscotch or hilbert"),
        "{text}"
    );
    assert!(!d.exists());
}

/// square_hole with PT-Scotch's parts in `layout`, into `out`.
fn ptscotch_args<'a>(layout: &'a str, out: &'a str) -> [&'a str; 8] {
    [
        "-case",
        "square_hole",
        "-partitioner",
        "ptscotch",
        "-lattice_layout",
        layout,
        "-out",
        out,
    ]
}

/// An MPI without MPI_THREAD_MULTIPLE (stood in for by
/// `DLSM_MPI_THREADS`): `-partitioner ptscotch` is refused on 2 and 3
/// ranks, in both layouts, before anything is built or written, with the
/// way out named; with `SCOTCH_PTHREAD_NUMBER=1` (PT-Scotch on one thread)
/// the same run is allowed and gives the partitioner's result.
#[test]
fn ptscotch_without_thread_multiple_is_refused_or_single_threaded() {
    for np in [2usize, 3] {
        for (layout, level) in [("distributed", "serialized"), ("replicated", "funneled")] {
            let d = out_dir(&format!("part_threads_{np}_{layout}"));
            let _ = std::fs::remove_dir_all(&d);
            let args = ptscotch_args(layout, d.to_str().unwrap());
            let at = format!("{np} ranks, {layout}, MPI thread level {level}");
            let o = run_env(np, &args, &[("DLSM_MPI_THREADS", level)]);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{at}: {e}");
            assert!(
                e.contains("MPI_THREAD_MULTIPLE") && e.contains("SCOTCH_PTHREAD_NUMBER=1"),
                "{at}: {e}"
            );
            assert_eq!(e.matches("error").count(), 1, "{at}: one message: {e}");
            let work = std::path::PathBuf::from(format!("{}.partial", d.display()));
            assert!(!d.exists() && !work.exists(), "{at}: {} was written", d.display());
            // Local ranks inherit mpirun's environment (scripts/launch
            // passes on DLSM_* only, for other nodes).
            let o = command(np, &[("DLSM_MPI_THREADS", level)])
                .env("SCOTCH_PTHREAD_NUMBER", "1")
                .args(args)
                .output()
                .unwrap();
            assert_eq!(o.status.code(), Some(0), "{at}, one thread: {}", stderr(&o));
            assert_eq!(summary(&d)["partition"]["partitioner"], "ptscotch", "{at}");
        }
    }
}

/// PT-Scotch on 4 and 8 ranks (oversubscribed) ends, in both layouts, and
/// gives the 1-rank solution (rtol 1e-10: 1e-6 relative). Debian's
/// PT-Scotch folds its graph in threads that call MPI at once; under MPI's
/// default thread level 3 of 8 such 4-rank runs hung here, one 8-rank run
/// crashed, and this test (then 6 runs) hung at its fourth, so the program
/// asks MPI for MPI_THREAD_MULTIPLE. Ten runs, each under a 60 s timeout
/// (exit 124 is a hang; a run takes 1-3 s): at a hang rate between 1 in 6
/// and 3 in 8 per run, the old level would pass all ten with a chance of
/// 1-16 %, so the test is a strong check, not a proof.
#[test]
fn ptscotch_on_four_and_eight_ranks_ends() {
    let one = run_case(1, "part_many_np1", "square_hole", &["-ksp_rtol", "1e-10"]);
    let u1 = displacements(&one);
    for (k, (ranks, layout)) in [
        (4, "distributed"),
        (4, "replicated"),
        (4, "distributed"),
        (8, "distributed"),
        (8, "replicated"),
        (4, "distributed"),
        (8, "distributed"),
        (4, "distributed"),
        (8, "distributed"),
        (8, "distributed"),
    ]
    .into_iter()
    .enumerate()
    {
        let d = out_dir(&format!("part_many_{k}"));
        let _ = std::fs::remove_dir_all(&d);
        let o = run_within(
            60,
            ranks,
            &[
                &ptscotch_args(layout, d.to_str().unwrap())[..],
                &["-ksp_rtol", "1e-10"],
            ]
            .concat(),
        );
        let at = format!("run {k}: {ranks} ranks, {layout}");
        assert_ne!(o.status.code(), Some(124), "{at}: hung: {}", stderr(&o));
        assert_eq!(o.status.code(), Some(0), "{at}: {}", stderr(&o));
        assert_eq!(summary(&d)["partition"]["partitioner"], "ptscotch", "{at}");
        let diff = max_rel_diff(&displacements(&d), &u1);
        assert!(diff < 1e-6, "{at}: displacements differ by {diff:e}");
    }
}
