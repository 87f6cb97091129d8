//! Output: a run writes every file into a work directory of its own beside
//! the result directory (`DIR.partial`), and only when the whole run has
//! succeeded on every rank does rank 0 swap it in for `DIR` whole. A result
//! directory therefore always holds exactly one run's files, and a failed or
//! interrupted run leaves the previous result untouched (see [`Staged`]).

pub mod plot;
pub mod vtk;

use crate::comm::agree;
use crate::error::{Error, Result};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The FNV-1a offset basis: the hash of no bytes.
pub const FNV1A_START: u64 = 0xcbf2_9ce4_8422_2325;

/// The 64-bit FNV-1a hash of `bytes` continued from `h` (stable across
/// builds and platforms, unlike std's hasher): the checkpoint fingerprint
/// and the scene file's hash in summary.json.
pub fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// Writes `line_NAME.csv` (`x,y,ux,uy`) for the points `nodes` of a
/// boundary part, ordered along its longer extent.
pub fn write_line(
    staged: &mut Staged,
    name: &str,
    nodes: &[u32],
    points: &[[f64; 2]],
    u: &[[f64; 2]],
) -> Result<()> {
    let mut nodes = nodes.to_vec();
    let span = |axis: usize| {
        let v = nodes.iter().map(|&k| points[k as usize][axis]);
        v.clone().fold(f64::NEG_INFINITY, f64::max) - v.fold(f64::INFINITY, f64::min)
    };
    let axis = if span(0) >= span(1) { 0 } else { 1 };
    nodes.sort_by(|&a, &b| points[a as usize][axis].total_cmp(&points[b as usize][axis]));
    staged.write(&format!("line_{name}.csv"), |w| {
        writeln!(w, "x,y,ux,uy")?;
        for &k in &nodes {
            let (p, d) = (points[k as usize], u[k as usize]);
            writeln!(w, "{},{},{},{}", p[0], p[1], d[0], d[1])?;
        }
        Ok(())
    })
}

/// The file that marks a directory as a dlsm-petsc result (written last,
/// into every result), so that a later run may replace it whole.
pub const MARKER: &str = ".dlsm-petsc-result";

/// The fracture checkpoint's file name.
pub const CHECKPOINT: &str = "checkpoint.json";

/// The work directory of a run whose result goes to `dir`: `DIR.partial`
/// beside it (same file system, so the final swap is a rename).
pub fn work_dir(dir: &Path) -> PathBuf {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.with_file_name(format!("{name}.partial"))
}

/// Checks an output directory's path: not empty, not `.`, `..` or a root.
pub fn check_out_path(dir: &Path) -> Result<()> {
    let bad = |why: &str| Err(Error::Input(format!("-out '{}': {why}", dir.display())));
    if dir.as_os_str().is_empty() {
        return bad("the output directory needs a name");
    }
    match dir.components().next_back() {
        Some(std::path::Component::Normal(_)) => Ok(()),
        _ => bad("must name a directory of its own (not '.', '..' or '/'): the run replaces it whole"),
    }
}

/// Why `dir` may not be replaced by a run's result, if it may not: it is a
/// file, or a non-empty directory that is not a dlsm-petsc result.
fn replaceable(dir: &Path) -> std::result::Result<(), String> {
    let meta = match std::fs::symlink_metadata(dir) {
        Err(_) => return Ok(()),
        Ok(m) => m,
    };
    if !meta.is_dir() {
        return Err("exists and is not a directory".into());
    }
    let mut entries = std::fs::read_dir(dir).map_err(|e| format!("cannot be read: {e}"))?;
    if entries.next().is_none() || dir.join(MARKER).is_file() || dir.join("summary.json").is_file() {
        return Ok(());
    }
    Err(format!(
        "is a non-empty directory that is not a dlsm-petsc result (no {MARKER} or summary.json): a run replaces its output directory whole, so give a new or empty directory"
    ))
}

/// Fault injection for the tests (`DLSM_FAIL_WRITE=R:N`: the N-th file that
/// rank R opens for writing fails; `N` alone means rank 0; `R:N:B`: that
/// file fails once B bytes of it are written, in the middle of its writing).
/// Returns the bytes after which the file fails, if it does not at once.
fn injected_failure(path: &Path) -> std::io::Result<Option<u64>> {
    static WRITES: AtomicUsize = AtomicUsize::new(0);
    let n = WRITES.fetch_add(1, Ordering::SeqCst) + 1;
    let Ok(spec) = std::env::var("DLSM_FAIL_WRITE") else {
        return Ok(None);
    };
    let mut fields = spec.split(':').map(str::trim);
    let (rank, at, after) = match (fields.next(), fields.next(), fields.next()) {
        (Some(at), None, _) => ("0", at, None),
        (Some(rank), Some(at), after) => (rank, at, after),
        _ => return Ok(None),
    };
    let my_rank = std::env::var("OMPI_COMM_WORLD_RANK")
        .or_else(|_| std::env::var("PMI_RANK"))
        .unwrap_or_else(|_| "0".into());
    if rank != my_rank || at.parse::<usize>().ok() != Some(n) {
        return Ok(None);
    }
    match after.map(str::parse::<u64>) {
        Some(Ok(bytes)) => Ok(Some(bytes)),
        _ => Err(std::io::Error::other(format!(
            "injected write failure #{n} (DLSM_FAIL_WRITE={spec}) at {}",
            path.display()
        ))),
    }
}

/// A writer that fails once `left` more bytes have gone through it (the
/// mid-write fault of [`injected_failure`]; a file of `left` bytes or fewer
/// is written whole).
struct FailAfter<W> {
    inner: W,
    left: u64,
    what: String,
}

impl<W: Write> Write for FailAfter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            return Err(std::io::Error::other(self.what.clone()));
        }
        let n = buf.len().min(usize::try_from(self.left).unwrap_or(usize::MAX));
        let n = self.inner.write(&buf[..n])?;
        self.left -= n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Creates `path` for writing, fills it with `f`, flushes and syncs it.
fn write_file(path: &Path, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> std::io::Result<()> {
    let fail_after = injected_failure(path)?;
    let file = File::create(path)?;
    let mut w = BufWriter::new(file);
    if let Some(left) = fail_after {
        let what = format!(
            "injected write failure after {left} bytes (DLSM_FAIL_WRITE) at {}",
            path.display()
        );
        f(&mut FailAfter {
            inner: &mut w,
            left,
            what,
        })?;
    } else {
        f(&mut w)?;
    }
    w.flush()?;
    w.into_inner().map_err(|e| e.into_error())?.sync_all()
}

/// Writes one file completely under a temporary name in its directory, then
/// renames it into place (a lone file, such as a plot).
pub fn write_file_atomic(path: &Path, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| Error::Input(format!("{}: not a file name", path.display())))?;
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let err = |e: std::io::Error| Error::Output(format!("{}: {e}", path.display()));
    let r = write_file(&tmp, f).and_then(|()| std::fs::rename(&tmp, path));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r.map_err(err)
}

/// The work directory that a signal must clean up: (path, this process
/// owns it (rank 0), it holds a checkpoint to keep).
static ACTIVE: Mutex<Option<(PathBuf, bool, bool)>> = Mutex::new(None);

fn set_active(v: Option<(PathBuf, bool, bool)>) {
    if let Ok(mut a) = ACTIVE.lock() {
        *a = v;
    }
}

/// On SIGINT, SIGTERM or SIGHUP: remove the run's work directory (or, if it
/// holds a checkpoint, everything in it but the checkpoint and its frames),
/// say so on rank 0, and exit with 128 + the signal number.
///
/// With `launched` (the ranks were started by mpirun, whose process, or
/// orted on another node, is their parent), the same happens when mpirun
/// is gone. Open MPI's mpirun exits at once on a second SIGTERM or SIGINT
/// within 5 s (what `timeout` sends, to mpirun and to its process group,
/// and a user's second Ctrl-C), without signalling its ranks; they end
/// about a second later when its runtime notices, and nothing would remove
/// the work directory. A watchdog thread notices first: this process's
/// parent changes when mpirun exits. (Under srun the parent is slurmstepd,
/// which outlives srun and ends the tasks itself.)
pub fn install_signal_cleanup(rank: usize, launched: bool) {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    if let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        std::thread::spawn(move || {
            if let Some(sig) = signals.forever().next() {
                clean_up_and_exit(rank, &format!("interrupted (signal {sig})"), 128 + sig);
            }
        });
    }
    if launched {
        let parent = std::os::unix::process::parent_id();
        std::thread::spawn(move || loop {
            std::thread::sleep(std::time::Duration::from_millis(50));
            if std::os::unix::process::parent_id() != parent {
                clean_up_and_exit(rank, "the launcher (mpirun) is gone", 128 + SIGHUP);
            }
        });
    }
}

/// The end of a run cut off from outside (a signal, or its launcher gone):
/// cleans the work directory up once (a second caller waits for the exit)
/// and exits with `code`. Rank 0 says what was kept, if its stderr is
/// still there to say it on.
fn clean_up_and_exit(rank: usize, why: &str, code: i32) -> ! {
    static STARTED: AtomicBool = AtomicBool::new(false);
    if STARTED.swap(true, Ordering::SeqCst) {
        loop {
            std::thread::park();
        }
    }
    // Every rank cleans (mpirun kills the others as soon as one exits, so
    // rank 0 may not get the time); what is kept is the checkpoint, if one
    // was written. ACTIVE stays locked until the exit: rank 0's commit
    // takes it for its swap, so the swap is done whole or not begun. Once
    // rank 0 has marked the work directory complete (its commit's first
    // step), the other ranks leave it to rank 0.
    let active = ACTIVE.lock().unwrap_or_else(|e| e.into_inner());
    let work = active
        .as_ref()
        .filter(|(w, owner, _)| *owner || !w.join(MARKER).is_file())
        .map(|(w, _, _)| w.clone());
    if let Some(work) = work {
        let keep = work.join(CHECKPOINT).is_file();
        abandon(&work, keep);
        if rank == 0 {
            // Not eprintln!: a launcher that is gone took our stderr with it,
            // and a panic here would leave the process running.
            let dir = work.to_string_lossy();
            let _ = if keep {
                writeln!(
                    std::io::stderr(),
                    "dlsm-petsc: {why}; the checkpoint is kept in {}: continue with -restart {}",
                    work.display(),
                    dir.strip_suffix(".partial").unwrap_or(&dir)
                )
            } else {
                writeln!(std::io::stderr(), "dlsm-petsc: {why}; no result was written")
            };
        }
    }
    // mpirun kills the other ranks as soon as one exits: rank 0, which owns
    // the work directory, should be the one that exits first, after its
    // clean-up.
    if rank != 0 {
        std::thread::sleep(std::time::Duration::from_secs(2));
    }
    drop(active);
    signal_hook::low_level::exit(code);
}

/// Removes a failed run's work directory; with `keep` (it holds a
/// checkpoint), only what a restart cannot use: everything but the
/// checkpoint, the frames and the lock, and any temporary file.
fn abandon(work: &Path, keep: bool) {
    if !keep {
        // Moved aside first, so that a file this process is still creating
        // under the old path (a signal arrived mid-write) cannot keep the
        // directory alive; removal retried for a file opened just before.
        let trash = work.with_file_name(format!(
            ".{}.removing-{}",
            work.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
            std::process::id()
        ));
        let target = if std::fs::rename(work, &trash).is_ok() {
            trash
        } else {
            work.to_path_buf()
        };
        for _ in 0..5 {
            if std::fs::remove_dir_all(&target).is_ok() || !target.exists() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        return;
    }
    let Ok(entries) = std::fs::read_dir(work) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let p = e.path();
        if name == "frames" {
            if let Ok(frames) = std::fs::read_dir(&p) {
                for f in frames.flatten() {
                    // Frames: one .vtu each, or (distributed layout) a
                    // .pvtu with its ranks' .vtu pieces.
                    let n = f.file_name().to_string_lossy().into_owned();
                    if !(n.ends_with(".vtu") || n.ends_with(".pvtu")) {
                        let _ = std::fs::remove_file(f.path());
                    }
                }
            }
        } else if name != CHECKPOINT && name != ".lock" {
            if p.is_dir() {
                let _ = std::fs::remove_dir_all(&p);
            } else {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
}

/// Which whole-lattice files a run writes (`-hdf5`, `-csv_max_particles`),
/// set once by the driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Formats {
    /// result.h5 and result.xmf asked for.
    pub hdf5: bool,
    /// particles.csv only up to this many particles (HDF5 above).
    pub csv_max_particles: u64,
}

static FORMATS: std::sync::OnceLock<Formats> = std::sync::OnceLock::new();

impl Formats {
    /// The default: no HDF5 unless a lattice has more than 1e7 particles.
    pub const DEFAULT: Formats = Formats {
        hdf5: false,
        csv_max_particles: 10_000_000,
    };
    /// Sets the run's choice (the first call wins).
    pub fn choose(f: Formats) {
        let _ = FORMATS.set(f);
    }
    /// The run's choice.
    pub fn get() -> Formats {
        FORMATS.get().copied().unwrap_or(Formats::DEFAULT)
    }
    /// For a lattice of `n` particles: (particles.csv, result.h5).
    pub fn for_particles(&self, n: usize) -> (bool, bool) {
        let csv = n as u64 <= self.csv_max_particles;
        (csv, self.hdf5 || !csv)
    }
}

/// A run's output, written into its work directory `DIR.partial` and
/// swapped in for `DIR` whole by [`Staged::commit`].
///
/// Rank 0 owns the work directory: it checks that `DIR` may be replaced
/// (absent, empty, or a dlsm-petsc result), takes a lock in the work
/// directory (two runs cannot write the same result at once), clears what a
/// stopped run left there (unless this run restarts from its checkpoint),
/// and on failure or a signal removes it again. Every rank writes its own
/// files into it. A directory that holds a checkpoint survives a failure or
/// a signal with just the checkpoint and its frames, for `-restart`.
#[derive(Debug)]
pub struct Staged {
    dir: PathBuf,
    work: PathBuf,
    owner: bool,
    lock: Option<File>,
    written: Vec<PathBuf>,
    keep: bool,
    committed: bool,
}

impl Staged {
    /// Collective: prepares the output of a run into `dir` (see [`Staged`]).
    /// With `restart`, the work directory must hold a stopped run's
    /// checkpoint, and it and the frames are kept.
    pub fn open(world: &SimpleCommunicator, dir: &Path, restart: bool) -> Result<Staged> {
        let rank = world.rank() as usize;
        let work = work_dir(dir);
        let mut staged = Staged {
            dir: dir.to_path_buf(),
            work: work.clone(),
            owner: rank == 0,
            lock: None,
            written: Vec::new(),
            keep: restart,
            committed: false,
        };
        let prepared = if rank == 0 {
            staged.prepare(restart)
        } else {
            Ok(())
        };
        agree(world, prepared)?;
        // Every rank writes into it: check that each can (a probe of its own).
        let probe = work.join(format!(".probe-{rank}"));
        let probed = File::create(&probe)
            .and_then(|_| std::fs::remove_file(&probe))
            .map_err(|e| {
                Error::Input(format!(
                    "-out {}: the output directory is not writable: {e}",
                    dir.display()
                ))
            });
        agree(world, probed)?;
        set_active(Some((work, staged.owner, restart)));
        Ok(staged)
    }

    /// Rank 0's part of [`Staged::open`].
    fn prepare(&mut self, restart: bool) -> Result<()> {
        check_out_path(&self.dir)?;
        let (dir, work) = (&self.dir, &self.work);
        let input = |m: String| Error::Input(format!("-out {}: {m}", dir.display()));
        if std::fs::symlink_metadata(work).is_ok_and(|m| !m.is_dir()) {
            return Err(input(format!(
                "{} exists and is not a directory (the work directory must be a run's own)",
                work.display()
            )));
        }
        // A commit cut off between its two renames (the machine went down):
        // the complete new result is in the work directory, the old one
        // aside. Finish it before anything else.
        if !dir.exists() && work.join(MARKER).is_file() {
            std::fs::rename(work, dir).map_err(|e| {
                input(format!(
                    "a complete result waits in {} but cannot be moved into place: {e}",
                    work.display()
                ))
            })?;
            let _ = std::fs::remove_file(dir.join(".lock"));
            let _ = std::fs::remove_dir_all(replaced_name(dir));
        }
        replaceable(dir).map_err(input)?;
        if !restart && work.join(CHECKPOINT).is_file() {
            return Err(input(format!(
                "a stopped run's checkpoint is in {}: continue it with -restart {}, or remove {} to start afresh",
                work.join(CHECKPOINT).display(),
                dir.display(),
                work.display()
            )));
        }
        if restart && !work.join(CHECKPOINT).is_file() {
            return Err(Error::Input(if dir.join(CHECKPOINT).is_file() {
                format!(
                    "-restart {}: that run finished (its result is complete); there is nothing to continue",
                    dir.display()
                )
            } else {
                format!(
                    "-restart {}: no stopped run to continue (no {})",
                    dir.display(),
                    work.join(CHECKPOINT).display()
                )
            }));
        }
        std::fs::create_dir_all(work).map_err(|e| {
            input(format!(
                "cannot create the work directory {}: {e}",
                work.display()
            ))
        })?;
        let lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(work.join(".lock"))
            .map_err(|e| input(format!("the output directory is not writable: {e}")))?;
        if lock.try_lock().is_err() {
            return Err(input(format!(
                "another dlsm-petsc run is writing this result (its work directory {} is locked)",
                work.display()
            )));
        }
        self.lock = Some(lock);
        // What a stopped run left behind (its checkpoint and frames only if
        // this run continues it), and work directories a killed clean-up
        // had moved aside.
        abandon(work, true);
        if let (Some(parent), Some(name)) = (work.parent(), work.file_name()) {
            let prefix = format!(".{}.removing-", name.to_string_lossy());
            let parent = if parent.as_os_str().is_empty() {
                Path::new(".")
            } else {
                parent
            };
            for e in std::fs::read_dir(parent).into_iter().flatten().flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        if !restart {
            let _ = std::fs::remove_dir_all(work.join("frames"));
        }
        set_active(Some((work.clone(), true, restart)));
        Ok(())
    }

    /// The work directory (where a restart finds its checkpoint).
    pub fn work_dir(&self) -> &Path {
        &self.work
    }

    /// The result directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Writes `name` (a path relative to the result directory; its parent
    /// directories are created) with `f`.
    pub fn write(&mut self, name: &str, f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
        let path = self.work.join(name);
        let shown = self.dir.join(name);
        let err = |e: std::io::Error| Error::Output(format!("{}: {e}", shown.display()));
        // Subdirectories only: a work directory removed by a signal is
        // not made again.
        if let Some(parent) = path.parent().filter(|p| *p != self.work) {
            if let Err(e) = std::fs::create_dir(parent) {
                if e.kind() != std::io::ErrorKind::AlreadyExists {
                    return Err(err(e));
                }
            }
        }
        self.written.push(path.clone());
        write_file(&path, f).map_err(err)
    }

    /// Removes `name` (relative to the result directory) from the work
    /// directory, if it is there.
    pub fn remove(&mut self, name: &str) -> Result<()> {
        let path = self.work.join(name);
        self.written.retain(|p| *p != path);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::Output(format!(
                "{}: cannot remove a stale or thinned-out file: {e}",
                self.dir.join(name).display()
            ))),
            _ => Ok(()),
        }
    }

    /// Writes `name` as pretty-printed JSON.
    pub fn write_json(&mut self, name: &str, value: &serde_json::Value) -> Result<()> {
        self.write(name, |w| {
            serde_json::to_writer_pretty(&mut *w, value)?;
            writeln!(w)
        })
    }

    /// Writes the checkpoint: a new file renamed over the old one, so that a
    /// run killed at any moment leaves a complete checkpoint. From now on a
    /// failure or a signal keeps it (and the frames) in the work directory.
    pub fn write_checkpoint(&mut self, value: &impl serde::Serialize) -> Result<()> {
        let fin = self.work.join(CHECKPOINT);
        let tmp = self.work.join(format!(".{CHECKPOINT}.tmp"));
        let err = |e: std::io::Error| Error::Output(format!("{}: {e}", fin.display()));
        let r = write_file(&tmp, |w| {
            serde_json::to_writer(&mut *w, value).map_err(std::io::Error::from)
        })
        .and_then(|()| std::fs::rename(&tmp, &fin));
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        r.map_err(err)?;
        self.keep = true;
        set_active(Some((self.work.clone(), self.owner, true)));
        Ok(())
    }

    /// This rank's files are done and complete: rank 0 commits them with
    /// its own (call after every rank agreed that its files were written).
    pub fn release(mut self) {
        self.committed = true;
        set_active(None);
    }

    /// Rank 0, after every rank agreed that its files were written: marks
    /// the work directory as a complete result and swaps it in for the
    /// result directory (the old result, if any, removed). Returns the
    /// files of the result.
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        let out = |m: String| Error::Output(format!("{}: {m}", self.dir.display()));
        write_file(&self.work.join(MARKER), |w| {
            writeln!(
                w,
                "a dlsm-petsc result: the next run into this directory replaces it whole"
            )
        })
        .map_err(|e| out(e.to_string()))?;
        let _ = std::fs::remove_file(self.work.join(format!(".{CHECKPOINT}.tmp")));
        let old = replaced_name(&self.dir);
        // The signal handler waits on ACTIVE while the result moves: the
        // swap is not cut in half by Ctrl-C, and once done there is nothing
        // left for the handler to clean. The lock file moves with the
        // directory (and stays locked), so no other run can take the work
        // directory over in between.
        let _ = std::fs::remove_dir_all(&old);
        let mut active = ACTIVE.lock().unwrap_or_else(|e| e.into_inner());
        let had_old = self.dir.exists();
        let swapped = if had_old {
            std::fs::rename(&self.dir, &old).map_err(|e| format!("cannot move the old result aside ({e})"))
        } else {
            Ok(())
        }
        .and_then(|()| {
            std::fs::rename(&self.work, &self.dir).map_err(|e| {
                if had_old {
                    let _ = std::fs::rename(&old, &self.dir);
                }
                format!("cannot move the new result into place ({e})")
            })
        });
        if let Err(why) = swapped {
            // The result is complete: keep it where it is, and say so.
            *active = None;
            self.committed = true;
            return Err(out(format!(
                "{why}; the complete result is kept in {}",
                self.work.display()
            )));
        }
        *active = None;
        drop(active);
        self.committed = true;
        let _ = std::fs::remove_file(self.dir.join(".lock"));
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        let mut files = Vec::new();
        list_files(&self.dir, &mut files);
        files.retain(|f| f.file_name().is_some_and(|n| n != MARKER));
        Ok(files)
    }
}

/// Where the commit moves the old result while the new one moves in.
fn replaced_name(dir: &Path) -> PathBuf {
    dir.with_file_name(format!(
        "{}.replaced",
        dir.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()
    ))
}

/// Every regular file under `dir`, recursively.
fn list_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            list_files(&p, out);
        } else {
            out.push(p);
        }
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        if self.owner {
            // Only the run that holds the lock cleans the work directory.
            if self.lock.is_some() {
                set_active(None);
                abandon(&self.work, self.keep);
            }
        } else {
            set_active(None);
            // A stopped run with a checkpoint keeps its frames, this
            // rank's pieces of them too.
            let keep = self.keep || self.work.join(CHECKPOINT).is_file();
            let frames = self.work.join("frames");
            for p in &self.written {
                if !(keep && p.starts_with(&frames)) {
                    let _ = std::fs::remove_file(p);
                }
            }
        }
    }
}

/// Most particles for which the ranks format particles.csv's rows in
/// parallel (each a contiguous share of the ids, gathered on rank 0 with
/// 32-bit MPI counts); above it rank 0 formats them all.
pub const PARALLEL_CSV_MAX: usize = 10_000_000;

/// Rows `id,x,y,ux,uy` of the points `range`, formatted (the ranks format
/// their shares of a large file in parallel).
pub fn point_rows(points: &[[f64; 2]], u: &[[f64; 2]], range: std::ops::Range<usize>) -> Vec<u8> {
    let mut s = String::with_capacity(90 * range.len());
    for k in range {
        point_row(&mut s, k as u32, points[k], u[k]);
    }
    s.into_bytes()
}

/// Appends one row of particles.csv (id, position, displacement) to `s`.
pub fn point_row(s: &mut String, id: u32, p: [f64; 2], d: [f64; 2]) {
    use std::fmt::Write as _;
    writeln!(s, "{id},{},{},{},{}", p[0], p[1], d[0], d[1]).expect("formatting into a String");
}

/// Stages `name` (particles.csv, nodes.csv): one row per point with its
/// id, position and displacement, from `rows` if they were formatted
/// already (by [`point_rows`] over all points, in order).
pub fn write_points_csv(
    staged: &mut Staged,
    name: &str,
    points: &[[f64; 2]],
    u: &[[f64; 2]],
    rows: Option<Vec<u8>>,
) -> Result<()> {
    let rows = rows.unwrap_or_else(|| point_rows(points, u, 0..points.len()));
    staged.write(name, |w| {
        writeln!(w, "id,x,y,ux,uy")?;
        w.write_all(&rows)?;
        Ok(())
    })
}
