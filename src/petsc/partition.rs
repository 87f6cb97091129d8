//! PETSc's MatPartitioning with PT-Scotch: a graph partitioned in parallel,
//! each rank holding its own rows of the adjacency. Debian's PT-Scotch
//! gives a different partition from run to run of the same graph (edge cut
//! 241-289 at 1.7e4 particles on 2 ranks; seeding and resetting Scotch's
//! generator with SCOTCH_randomSeed / SCOTCH_randomReset did not change
//! that), so results with it agree to solver tolerance, not bit for bit.
use super::{check, comm, sys, Mat, Result};

/// Partitions the graph whose rows `first .. first + rows` this rank holds
/// (`xadj`, `adjncy`: their adjacency in CSR, global vertex ids, no self
/// loops) into `nparts` parts with PT-Scotch; returns the part of each of
/// this rank's rows. Collective.
pub fn ptscotch(first: usize, xadj: &[i32], adjncy: &[i32], nparts: usize) -> Result<Vec<i32>> {
    let rows = xadj.len() - 1;
    let (lo, hi) = (first as i32, (first + rows) as i32);
    let mut d_nnz = vec![0i32; rows];
    let mut o_nnz = vec![0i32; rows];
    for r in 0..rows {
        for &c in &adjncy[xadj[r] as usize..xadj[r + 1] as usize] {
            if (lo..hi).contains(&c) {
                d_nnz[r] += 1;
            } else {
                o_nnz[r] += 1;
            }
        }
    }
    let adj = Mat::aij_preallocated(rows, 1, &d_nnz, &o_nnz)?;
    // A rank whose rows failed still enters the assembly, which the
    // others are in, and reports its error after it.
    let filled = (0..rows).try_for_each(|r| {
        let cols = &adjncy[xadj[r] as usize..xadj[r + 1] as usize];
        if cols.is_empty() {
            Ok(())
        } else {
            adj.add_values(&[lo + r as i32], cols, &vec![1.0; cols.len()])
        }
    });
    let assembled = adj.assemble();
    filled?;
    assembled?;
    let mut part: sys::MatPartitioning = std::ptr::null_mut();
    // SAFETY: out-pointer to a local; comm() is a valid communicator.
    check(
        unsafe { sys::MatPartitioningCreate(comm(), &mut part) },
        "MatPartitioningCreate",
    )?;
    let mut is: sys::IS = std::ptr::null_mut();
    // SAFETY: `part` and `adj` are valid until destroyed below; the type
    // name is PETSc's own NUL-terminated constant.
    let r = check(
        unsafe { sys::MatPartitioningSetAdjacency(part, adj.raw) },
        "MatPartitioningSetAdjacency",
    )
    .and_then(|()| {
        check(
            unsafe { sys::MatPartitioningSetNParts(part, super::to_petsc_int(nparts)?) },
            "MatPartitioningSetNParts",
        )
    })
    .and_then(|()| {
        check(
            unsafe { sys::MatPartitioningSetType(part, sys::MATPARTITIONINGPTSCOTCH.as_ptr().cast()) },
            "MatPartitioningSetType",
        )
    })
    .and_then(|()| {
        check(
            unsafe { sys::MatPartitioningApply(part, &mut is) },
            "MatPartitioningApply",
        )
    })
    .and_then(|()| {
        let mut n: sys::PetscInt = 0;
        check(unsafe { sys::ISGetLocalSize(is, &mut n) }, "ISGetLocalSize")?;
        let mut p: *const sys::PetscInt = std::ptr::null();
        check(unsafe { sys::ISGetIndices(is, &mut p) }, "ISGetIndices")?;
        // SAFETY: PETSc hands out n indices until the restore call.
        let out = if n == 0 {
            Vec::new()
        } else {
            unsafe { std::slice::from_raw_parts(p, n as usize) }.to_vec()
        };
        check(unsafe { sys::ISRestoreIndices(is, &mut p) }, "ISRestoreIndices")?;
        Ok(out)
    });
    // SAFETY: destroys what was created above (a null IS is skipped).
    unsafe {
        if !is.is_null() {
            sys::ISDestroy(&mut is);
        }
        sys::MatPartitioningDestroy(&mut part);
    }
    r
}
