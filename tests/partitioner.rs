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
