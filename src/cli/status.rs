//! The life of a results folder as the manifest tells it (issue 10): its lock, the check of its
//! output paths before the first episode, its run segments (a resume adds one and never
//! overwrites `started`), and a status that moves only forward with what is on disk:
//! `running` (chunks being written; `units_done` counts them) → `finalizing` (every chunk is
//! done; the tables are being built) → `complete` (tables and report written), or `failed`
//! (finalisation or the report failed; the error is recorded, the chunks are kept, and rerunning
//! the same sweep rebuilds the tables).

use super::sweep::{manifest, LoadedSweep};
use super::{bad, host_name, now_rfc3339, runtime, Failure};
use anyhow::anyhow;
use driftsweep::results::integrity::{check_output_paths, RunLock};
use driftsweep::results::run_dir::{Manifest, RunContext, RunSegment, RunState, Shard, OUTPUT_PATHS};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often `units_done` is written while chunks finish.
const PROGRESS_WRITE_INTERVAL: Duration = Duration::from_secs(1);

/// Takes the folder's lock (a second run into it is a runtime failure, exit 4) and checks every
/// output path before any work (bad input, exit 2).
pub fn lock_and_check(out: &Path) -> Result<RunLock, Failure> {
    let holder = format!(
        "pid {} on host {}, since {}",
        std::process::id(),
        host_name(),
        now_rfc3339()
    );
    let lock = RunLock::acquire(out, &holder).map_err(runtime)?;
    check_output_paths(out, OUTPUT_PATHS).map_err(bad)?;
    Ok(lock)
}

/// The manifest of a run in progress and the run segments before this one.
pub struct RunStatus<'a> {
    loaded: &'a LoadedSweep,
    shard: Shard,
    threads: usize,
    out: PathBuf,
    runs: Vec<RunSegment>,
    segment_started: String,
    clock: Instant,
    units_at_start: u64,
    last_write: Instant,
    /// Fields the next writes carry (failures, errors, peak memory, error).
    pub outcome: Outcome,
}

/// What a finished (or failed) run adds to its manifest.
#[derive(Default)]
pub struct Outcome {
    pub failures: Option<u64>,
    pub errors: Option<u64>,
    pub peak_rss_mib: Option<f64>,
    pub error: Option<String>,
}

impl<'a> RunStatus<'a> {
    /// `previous` is the manifest already in the folder (a resume or a rebuild), if any.
    pub fn new(
        loaded: &'a LoadedSweep,
        shard: Shard,
        threads: usize,
        out: &Path,
        previous: Option<&Manifest>,
        units_at_start: u64,
    ) -> Self {
        RunStatus {
            loaded,
            shard,
            threads,
            out: out.to_path_buf(),
            runs: previous.map(Manifest::segments).unwrap_or_default(),
            segment_started: now_rfc3339(),
            clock: Instant::now(),
            units_at_start,
            last_write: Instant::now(),
            outcome: Outcome::default(),
        }
    }

    /// Seconds since this segment started.
    pub fn elapsed_s(&self) -> f64 {
        self.clock.elapsed().as_secs_f64()
    }

    /// Writes the manifest with `status` and `units_done`.
    pub fn write(&mut self, status: RunState, units_done: u64) -> Result<(), Failure> {
        let (host, now) = (host_name(), now_rfc3339());
        let mut runs = self.runs.clone();
        runs.push(RunSegment {
            started: self.segment_started.clone(),
            updated: now.clone(),
            host: host.clone(),
            threads: self.threads as u64,
            units_run: units_done.saturating_sub(self.units_at_start),
            wall_s: self.elapsed_s(),
        });
        let started = runs.first().map_or(self.segment_started.clone(), |r| r.started.clone());
        let run = RunContext {
            shard: self.shard,
            threads: self.threads,
            host: &host,
            started: &started,
            updated: &now,
        };
        let mut m = manifest(self.loaded, &run, status, units_done);
        m.wall_s = Some(runs.iter().map(|r| r.wall_s).sum());
        m.runs = Some(runs);
        if status == RunState::Complete {
            m.finished = Some(now_rfc3339());
        }
        m.failures = self.outcome.failures;
        m.errors = self.outcome.errors;
        m.peak_rss_mib = self.outcome.peak_rss_mib;
        m.error = self.outcome.error.clone();
        self.last_write = Instant::now();
        m.write(&self.out).map_err(|e| runtime(anyhow!(e)))
    }

    /// Writes `running` with the units done so far, at most once per second.
    pub fn progress(&mut self, units_done: u64) -> Result<(), Failure> {
        if self.last_write.elapsed() >= PROGRESS_WRITE_INTERVAL {
            self.write(RunState::Running, units_done)?;
        }
        Ok(())
    }

    /// Records a failure of finalisation or the report (status `failed`) and returns it.
    pub fn fail(&mut self, units_done: u64, error: Failure) -> Failure {
        let message = error.message();
        self.outcome.error = Some(message.clone());
        match self.write(RunState::Failed, units_done) {
            Ok(()) => error,
            Err(write_error) => runtime(anyhow!(
                "{message}; and the manifest could not record it: {}",
                write_error.message()
            )),
        }
    }
}
