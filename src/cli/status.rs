//! The life of a results folder as the manifest tells it (issue 10): its lock, the check of its
//! output paths before the first episode, its run segments (a resume adds one and never
//! overwrites `started`), and a status that moves only forward with what is on disk:
//! `running` (chunks being written; `units_done` counts them) → `finalizing` (every chunk is
//! done; the tables are being built) → `complete` (tables and report written), or `failed`
//! (finalisation or the report failed; the error is recorded, the chunks are kept, and rerunning
//! the same sweep rebuilds the tables).

use super::sweep::{manifest, write_json, LoadedSweep};
use super::{bad, host_name, now_rfc3339, runtime, Failure};
use anyhow::anyhow;
use driftsweep::results::integrity::{check_output_paths, RunLock};
use driftsweep::results::run_dir::{Shard, MANIFEST, OUTPUT_PATHS};
use serde_json::{json, Value};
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
    path: PathBuf,
    runs: Vec<Value>,
    segment_started: String,
    clock: Instant,
    units_at_start: u64,
    last_write: Instant,
    extra: serde_json::Map<String, Value>,
}

impl<'a> RunStatus<'a> {
    /// `previous` is the manifest already in the folder (a resume or a rebuild), if any.
    pub fn new(
        loaded: &'a LoadedSweep,
        shard: Shard,
        threads: usize,
        out: &Path,
        previous: Option<&Value>,
        units_at_start: u64,
    ) -> Self {
        let runs = previous.map(previous_runs).unwrap_or_default();
        RunStatus {
            loaded,
            shard,
            threads,
            path: out.join(MANIFEST),
            runs,
            segment_started: now_rfc3339(),
            clock: Instant::now(),
            units_at_start,
            last_write: Instant::now(),
            extra: serde_json::Map::new(),
        }
    }

    /// Seconds since this segment started.
    pub fn elapsed_s(&self) -> f64 {
        self.clock.elapsed().as_secs_f64()
    }

    /// Sets a field that the next writes carry (failures, errors, peak memory).
    pub fn set(&mut self, key: &str, value: Value) {
        self.extra.insert(key.to_string(), value);
    }

    /// Writes the manifest with `status` and `units_done`.
    pub fn write(&mut self, status: &str, units_done: u64) -> Result<(), Failure> {
        let segment = json!({
            "started": self.segment_started,
            "updated": now_rfc3339(),
            "host": host_name(),
            "threads": self.threads,
            "units_run": units_done.saturating_sub(self.units_at_start),
            "wall_s": self.elapsed_s(),
        });
        let mut runs = self.runs.clone();
        runs.push(segment);
        let started = runs
            .first()
            .and_then(|r| r["started"].as_str())
            .unwrap_or(&self.segment_started)
            .to_string();
        let wall_s: f64 = runs.iter().filter_map(|r| r["wall_s"].as_f64()).sum();
        let mut m = manifest(self.loaded, self.shard, self.threads, &started, status, units_done);
        m["runs"] = json!(runs);
        m["wall_s"] = json!(wall_s);
        if status == "complete" {
            m["finished"] = json!(now_rfc3339());
        }
        for (k, v) in &self.extra {
            m[k.as_str()] = v.clone();
        }
        self.last_write = Instant::now();
        write_json(&self.path, &m)
    }

    /// Writes `running` with the units done so far, at most once per second.
    pub fn progress(&mut self, units_done: u64) -> Result<(), Failure> {
        if self.last_write.elapsed() >= PROGRESS_WRITE_INTERVAL {
            self.write("running", units_done)?;
        }
        Ok(())
    }

    /// Records a failure of finalisation or the report (status `failed`) and returns it.
    pub fn fail(&mut self, units_done: u64, error: Failure) -> Failure {
        let message = error.message();
        self.set("error", json!(message));
        match self.write("failed", units_done) {
            Ok(()) => error,
            Err(write_error) => runtime(anyhow!(
                "{message}; and the manifest could not record it: {}",
                write_error.message()
            )),
        }
    }
}

/// The run segments of an earlier manifest (one made before segments existed counts as one).
fn previous_runs(old: &Value) -> Vec<Value> {
    match old["runs"].as_array() {
        Some(runs) => runs.clone(),
        None => vec![json!({
            "started": old["started"],
            "updated": old["updated"],
            "host": old["host"],
            "threads": old["threads"],
            "units_run": old["units_done"],
            "wall_s": old["wall_s"].as_f64().unwrap_or(0.0),
        })],
    }
}
