//! Wall time and peak resident memory of each stage of a run, for
//! summary.json (`wall_seconds`, `peak_rss_bytes_after_stage`).

use mpi::collective::SystemOperation;
use mpi::traits::*;

/// This process's peak resident memory so far (VmHWM of /proc/self/status)
/// in bytes; 0 where /proc is not available.
pub fn local_peak_rss() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<u64>().ok()))
        })
        .unwrap_or(0)
        * 1024
}

/// When the run started and whether this process prints progress (rank
/// 0 only), set once by [`start_progress`].
static PROGRESS: std::sync::OnceLock<(std::time::Instant, bool)> = std::sync::OnceLock::new();

/// Starts the progress lines of this process: rank 0 prints a line on
/// stderr as each stage ends (its name, its time and the time since the
/// start), the other ranks print nothing.
pub fn start_progress(rank: usize) {
    let _ = PROGRESS.set((std::time::Instant::now(), rank == 0));
}

/// Prints `text` as a progress line, after the time since the start
/// (rank 0; nothing before [`start_progress`]).
pub fn note(text: &str) {
    if let Some((t0, true)) = PROGRESS.get() {
        eprintln!("dlsm-petsc: [{:8.2} s] {text}", t0.elapsed().as_secs_f64());
    }
}

/// A stage that is running: its start and its PETSc log stage (popped when
/// it ends).
pub struct Stage {
    name: &'static str,
    start: std::time::Instant,
    _log: crate::petsc::LogStage,
}

impl Stage {
    /// Starts the stage `name`, under the same name in PETSc's log.
    pub fn start(name: &'static str) -> crate::petsc::Result<Stage> {
        Ok(Stage {
            name,
            start: std::time::Instant::now(),
            _log: crate::petsc::LogStage::push(name)?,
        })
    }
    /// Seconds since the stage started.
    pub fn seconds(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}

/// Stages in the order they ran: name, seconds, and this rank's peak
/// resident memory when the stage ended.
#[derive(Debug, Clone, Default)]
pub struct Stages {
    entries: Vec<(&'static str, f64, u64)>,
}

impl Stages {
    /// No stage yet.
    pub fn new() -> Stages {
        Stages::default()
    }

    /// Records a finished stage `(name, seconds)`.
    pub fn push(&mut self, (name, seconds): (&'static str, f64)) {
        if name != "total" {
            note(&format!("{name} done in {seconds:.2} s"));
        }
        self.entries.push((name, seconds, local_peak_rss()));
    }

    /// Records a finished stage without a progress line (a part of a
    /// stage whose line comes later).
    pub fn push_quiet(&mut self, (name, seconds): (&'static str, f64)) {
        self.entries.push((name, seconds, local_peak_rss()));
    }

    /// Ends `stage` (its PETSc log stage is popped) and records it.
    pub fn end(&mut self, stage: Stage) {
        let seconds = stage.seconds();
        let name = stage.name;
        drop(stage);
        self.push((name, seconds));
    }

    /// `{stage: seconds}`.
    pub fn seconds_json(&self) -> serde_json::Value {
        serde_json::Value::Object(
            self.entries
                .iter()
                .map(|(k, v, _)| (k.to_string(), serde_json::json!(v)))
                .collect(),
        )
    }

    /// `{stage: {"total": bytes, "max_rank": bytes}}`: the peak resident
    /// memory reached by the end of each stage, summed over ranks and the
    /// largest rank's. Collective: every rank must call it.
    pub fn peak_rss_json<C: Communicator>(&self, world: &C) -> serde_json::Value {
        let mine: Vec<u64> = self.entries.iter().map(|e| e.2).collect();
        let mut total = vec![0u64; mine.len()];
        let mut max = vec![0u64; mine.len()];
        world.all_reduce_into(&mine[..], &mut total[..], SystemOperation::sum());
        world.all_reduce_into(&mine[..], &mut max[..], SystemOperation::max());
        serde_json::Value::Object(
            self.entries
                .iter()
                .enumerate()
                .map(|(k, e)| {
                    (
                        e.0.to_string(),
                        serde_json::json!({"total": total[k], "max_rank": max[k]}),
                    )
                })
                .collect(),
        )
    }
}

/// Peak resident memory now, summed over ranks and the largest rank's, in
/// bytes. Collective.
pub fn peak_rss<C: Communicator>(world: &C) -> (u64, u64) {
    let mine = local_peak_rss();
    let (mut total, mut max) = (0u64, 0u64);
    world.all_reduce_into(&mine, &mut total, SystemOperation::sum());
    world.all_reduce_into(&mine, &mut max, SystemOperation::max());
    (total, max)
}
