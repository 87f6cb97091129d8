//! The collective error boundary: how the ranks of a run agree that a step
//! succeeded, and how a run ends on every rank with one message and one exit
//! code, whatever failed where.
//!
//! Two rules keep a run from hanging:
//! - every step that one rank does alone (rank 0's files, a rank's own piece
//!   of the output, a rank's share of the set-up) ends in [`agree`] before
//!   anyone enters the next collective: if it failed anywhere, every rank
//!   leaves with the error of the lowest failing rank;
//! - every rank ends the run in [`Exit::finish`], on a communicator of its
//!   own, with a non-blocking reduction. A rank that failed waits there a
//!   bounded time for the others; if they do not come (they are blocked in a
//!   collective the failed rank will never enter: a bug, or a failure that
//!   was not agreed), it prints its own error and aborts the whole job with
//!   its exit code instead of letting the job hang.

use crate::error::{Error, Result};
use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::time::{Duration, Instant};

static THREADS_MULTIPLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

/// Records whether MPI gave MPI_THREAD_MULTIPLE (the first call wins).
pub fn set_threads_multiple(yes: bool) {
    let _ = THREADS_MULTIPLE.set(yes);
}

/// Whether PT-Scotch may run on several ranks: MPI gave
/// MPI_THREAD_MULTIPLE, or `SCOTCH_PTHREAD_NUMBER=1` keeps PT-Scotch to one
/// thread per rank; otherwise the error to give, the same on every rank.
pub fn ptscotch_allowed() -> Result<()> {
    let one_thread = std::env::var("SCOTCH_PTHREAD_NUMBER").is_ok_and(|v| v.trim() == "1");
    if THREADS_MULTIPLE.get().copied().unwrap_or(false) || one_thread {
        Ok(())
    } else {
        Err(Error::Input(
            "-partitioner ptscotch: this MPI did not provide MPI_THREAD_MULTIPLE, which Debian's threaded PT-Scotch needs on several ranks (it can hang without it); set SCOTCH_PTHREAD_NUMBER=1 for PT-Scotch on one thread per rank, or choose -partitioner hilbert or metis".into(),
        ))
    }
}

/// How long a failed rank waits in [`Exit::finish`] for the others before it
/// aborts the job (seconds; `DLSM_EXIT_TIMEOUT` overrides).
pub const EXIT_TIMEOUT_SECONDS: f64 = 30.0;

/// Collective: if `r` failed on any rank, every rank returns the error of
/// the lowest failing rank (its exit code and message broadcast from it, the
/// message prefixed with `rank N:` for N > 0), so that rank 0 reports it
/// and all ranks stop together. Every rank must call it at the same point.
pub fn agree<T>(world: &SimpleCommunicator, r: Result<T>) -> Result<T> {
    let rank = world.rank();
    let ranks = world.size();
    let me = if r.is_err() { rank } else { ranks };
    let mut first = 0i32;
    world.all_reduce_into(&me, &mut first, SystemOperation::min());
    if first == ranks {
        return r;
    }
    let (code, msg) = match &r {
        Err(e) if rank == first => (e.exit_code(), tagged(first, &e.to_string())),
        _ => (0, String::new()),
    };
    let (code, msg) = broadcast_error(world, first, code, msg);
    Err(Error::from_code(code, msg))
}

/// `msg` as rank `rank` reports it.
fn tagged(rank: i32, msg: &str) -> String {
    if rank == 0 || msg.starts_with("rank ") {
        msg.to_string()
    } else {
        format!("rank {rank}: {msg}")
    }
}

/// Collective: rank `root`'s `(code, msg)` on every rank.
fn broadcast_error(world: &SimpleCommunicator, root: i32, mut code: i32, msg: String) -> (i32, String) {
    world.process_at_rank(root).broadcast_into(&mut code);
    let bytes = broadcast_bytes(world, root, msg.into_bytes());
    (code, String::from_utf8_lossy(&bytes).into_owned())
}

/// Collective: rank `root`'s `bytes` on every rank (the others' are
/// ignored).
pub fn broadcast_bytes(world: &SimpleCommunicator, root: i32, mut bytes: Vec<u8>) -> Vec<u8> {
    let root = world.process_at_rank(root);
    let mut len = bytes.len() as u64;
    root.broadcast_into(&mut len);
    bytes.resize(len as usize, 0);
    root.broadcast_into(&mut bytes[..]);
    bytes
}

/// The end of a run on every rank (see the module's documentation).
pub struct Exit {
    comm: SimpleCommunicator,
    timeout: Duration,
}

impl Exit {
    /// Collective: a communicator of its own for the final agreement, so
    /// that it never matches a collective of the run that a rank is still
    /// blocked in.
    pub fn new(world: &SimpleCommunicator) -> Exit {
        let timeout = std::env::var("DLSM_EXIT_TIMEOUT")
            .ok()
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|t| *t > 0.0 && t.is_finite())
            .unwrap_or(EXIT_TIMEOUT_SECONDS);
        Exit {
            comm: world.duplicate(),
            timeout: Duration::from_secs_f64(timeout),
        }
    }

    /// Every rank ends here with its outcome; returns the exit code (the
    /// same on every rank) after rank 0 printed the error of the lowest
    /// failing rank. A failed rank whose peers do not arrive within the
    /// timeout prints its own error and aborts the job with its code.
    pub fn finish(&self, outcome: Result<()>) -> i32 {
        let rank = self.comm.rank();
        let ranks = self.comm.size();
        let me = if outcome.is_err() { rank } else { ranks };
        let mut first = ranks;
        mpi::request::scope(|scope| {
            let mut req = self
                .comm
                .immediate_all_reduce_into(scope, &me, &mut first, SystemOperation::min());
            let t0 = Instant::now();
            loop {
                match req.test() {
                    Ok(_) => return,
                    Err(r) => req = r,
                }
                if let Err(e) = &outcome {
                    if t0.elapsed() > self.timeout {
                        eprintln!(
                            "dlsm-petsc: error: {}\ndlsm-petsc: the other ranks did not reach the end of the run within {:.0} s (see DLSM_EXIT_TIMEOUT): aborting the job",
                            tagged(rank, &e.to_string()),
                            self.timeout.as_secs_f64()
                        );
                        // The request stays pending: the job ends here.
                        self.comm.abort(e.exit_code());
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        if first == ranks {
            return 0;
        }
        let (code, msg) = match &outcome {
            Err(e) if rank == first => (e.exit_code(), tagged(first, &e.to_string())),
            _ => (0, String::new()),
        };
        let (code, msg) = broadcast_error(&self.comm, first, code, msg);
        if rank == 0 {
            eprintln!("dlsm-petsc: error: {msg}");
        }
        code
    }
}

/// Every rank's `mine`, concatenated in rank order, on every rank (the
/// counts gathered first, then one varcount all-gather). Collective.
pub fn all_gather<T: Equivalence + Copy + Default>(world: &SimpleCommunicator, mine: &[T]) -> Vec<T> {
    let mut counts = vec![0i32; world.size() as usize];
    world.all_gather_into(&(mine.len() as i32), &mut counts[..]);
    let displs = offsets(&counts);
    let mut all = vec![T::default(); counts.iter().map(|&c| c as usize).sum()];
    let mut part = mpi::datatype::PartitionMut::new(&mut all[..], counts, displs);
    world.all_gather_varcount_into(mine, &mut part);
    all
}

/// Sends `out[r]` to rank r and returns what every rank sent to this one,
/// in rank order (counts exchanged first, then one varcount all-to-all).
/// Collective.
pub fn all_to_all<T: Equivalence + Copy + Default>(
    world: &SimpleCommunicator,
    out: &[Vec<T>],
) -> Vec<Vec<T>> {
    let size = world.size() as usize;
    assert_eq!(out.len(), size, "all_to_all: one message per rank");
    let send_counts: Vec<i32> = out
        .iter()
        .map(|v| i32::try_from(v.len()).expect("all_to_all: a message of more than 2^31 - 1 items"))
        .collect();
    let mut recv_counts = vec![0i32; size];
    world.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
    let send: Vec<T> = out.concat();
    let mut recv = vec![T::default(); recv_counts.iter().map(|&c| c as usize).sum()];
    {
        let sp = mpi::datatype::Partition::new(&send[..], send_counts.clone(), offsets(&send_counts));
        let rd = offsets(&recv_counts);
        let mut rp = mpi::datatype::PartitionMut::new(&mut recv[..], recv_counts.clone(), rd);
        world.all_to_all_varcount_into(&sp, &mut rp);
    }
    let mut got = Vec::with_capacity(size);
    let mut at = 0;
    for &c in &recv_counts {
        got.push(recv[at..at + c as usize].to_vec());
        at += c as usize;
    }
    got
}

/// Exclusive prefix sums of `counts` (displacements of a varcount gather).
pub fn offsets(counts: &[i32]) -> Vec<i32> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let d = *acc;
            *acc += c;
            Some(d)
        })
        .collect()
}

/// Every rank's `mine`, concatenated in rank order, on rank 0 (`None` on
/// the others). Collective.
pub fn gather_to_zero<T: Equivalence + Copy + Default>(
    world: &SimpleCommunicator,
    mine: &[T],
) -> Option<Vec<T>> {
    let root = world.process_at_rank(0);
    let len = mine.len() as i32;
    if world.rank() != 0 {
        root.gather_into(&len);
        root.gather_varcount_into(mine);
        return None;
    }
    let mut counts = vec![0i32; world.size() as usize];
    root.gather_into_root(&len, &mut counts[..]);
    let displs = offsets(&counts);
    let mut all = vec![T::default(); counts.iter().map(|&c| c as usize).sum()];
    let mut part = mpi::datatype::PartitionMut::new(&mut all[..], counts, displs);
    root.gather_varcount_into_root(mine, &mut part);
    Some(all)
}
