//! The results-folder API (issue 9): open a folder for a sweep (a new run, a resume or a shard),
//! verify its chunks and rerun the bad ones, run the remaining chunks with a progress callback,
//! finalise; merge shard folders. The manifest's status moves only forward with the disk
//! (issue 10): `running` (chunks being written; `units_done` counts them) → `finalizing` (every
//! chunk is done; the tables are being built) → `complete`, or `failed` with the error (the
//! chunks are kept, and rerunning the same sweep rebuilds the tables). A resume appends a run
//! segment and never overwrites `started`.
//!
//! File IO happens here; the clock, the host name and the process id come from a [`RunEnv`]
//! the caller passes in, and what the caller prints comes back as [`Notice`]s and progress
//! callbacks.

use super::chunks::{
    chunk_count, chunk_rows_path, chunk_units, create_run_dir_guard, remove_chunk, scan_chunks, write_chunk, Shard,
    MANIFEST, OUTPUT_PATHS,
};
use super::finalize::{finalize, FinalSummary};
use super::manifest::{Manifest, RunContext, RunSegment, RunState};
use super::readers::sweep_from_manifest;
use crate::error::Classify;
use crate::results::integrity::{check_output_paths, ChunkProblem, RunLock};
use crate::results::ResultsError;
use crate::sweep::{run_units, ResolveError, Sweep, SweepError, SweepSpec, UnitResult};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// How often `units_done` is written while chunks finish [s].
const PROGRESS_WRITE_INTERVAL_S: f64 = 1.0;

/// What a run needs from the world: the clock and who is running. The CLI implements it with
/// the system clock; tests with a fixed one.
pub trait RunEnv {
    /// UTC now as RFC 3339 (seconds).
    fn now_rfc3339(&self) -> String;
    /// The machine's host name.
    fn host(&self) -> String;
    /// This process's id (recorded in the folder's lock).
    fn pid(&self) -> u32;
    /// Seconds of a monotonic clock (wall time of run segments, the progress write interval).
    fn monotonic_s(&self) -> f64;
}

/// A sweep with the texts it was read from (all of them go into the manifest).
pub struct LoadedSweep {
    pub sweep: Sweep,
    pub file: String,
    pub text: String,
    /// Referenced files (scenes, profile) as (path as written, text).
    pub files: Vec<(String, String)>,
}

impl LoadedSweep {
    /// Parses sweep `text` (named `file`), reading each file it refers to through `read` and
    /// recording its text.
    pub fn from_text(
        text: &str,
        file: &str,
        read: &dyn Fn(&str) -> Result<String, ResolveError>,
    ) -> Result<LoadedSweep, SweepError> {
        let files: RefCell<Vec<(String, String)>> = RefCell::new(Vec::new());
        let resolver = |p: &str| -> Result<String, ResolveError> {
            let t = read(p)?;
            files.borrow_mut().push((p.to_string(), t.clone()));
            Ok(t)
        };
        let sweep = Sweep::from_toml(text, file, &resolver)?;
        Ok(LoadedSweep {
            sweep,
            file: file.to_string(),
            text: text.to_string(),
            files: files.into_inner(),
        })
    }

    /// Parses sweep `text` (named `file`) whose referenced files are read from disk relative to
    /// `base`.
    pub fn from_text_in(text: &str, file: &str, base: &Path) -> Result<LoadedSweep, SweepError> {
        let read = |p: &str| {
            let path = base.join(p);
            std::fs::read_to_string(&path).map_err(|e| ResolveError::new(format!("reading {}: {e}", path.display())))
        };
        LoadedSweep::from_text(text, file, &read)
    }

    /// Reads the sweep file `path`, its referenced files relative to it.
    pub fn read(path: &Path) -> Result<LoadedSweep, ResultsError> {
        let text = std::fs::read_to_string(path).map_err(|error| ResultsError::Read {
            what: format!("reading sweep file {}", path.display()),
            error,
        })?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(LoadedSweep::from_text_in(&text, &path.display().to_string(), &base)?)
    }

    /// A sweep built in code (its TOML text is what the manifest records), referenced files
    /// relative to `base`.
    pub fn from_spec(spec: &SweepSpec, file: &str, base: &Path) -> Result<LoadedSweep, ResultsError> {
        let text = spec.to_toml().map_err(|e| ResultsError::Encode(e.to_string()))?;
        Ok(LoadedSweep::from_text_in(&text, file, base)?)
    }

    /// The manifest of this sweep in `run` at `status`.
    pub fn manifest(&self, run: &RunContext<'_>, status: RunState, units_done: u64) -> Manifest {
        Manifest::of_run(
            &self.sweep,
            &self.file,
            &self.text,
            &self.files,
            run,
            status,
            units_done,
        )
    }
}

/// Something a caller may want to say while a folder is opened.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// The folder holds this sweep, complete: its tables and report are rebuilt.
    Rebuilding { out: PathBuf },
    /// A chunk that cannot be trusted was removed, to be run again.
    BadChunk { rows: PathBuf, problem: ChunkProblem },
    /// A resume: `done` of `chunks` chunks are already done.
    Resuming { out: PathBuf, done: usize, chunks: u64 },
}

/// Takes the folder's lock (a second run into it is a runtime failure) and checks every output
/// path before any work (bad input).
pub fn lock_and_check(out: &Path, env: &dyn RunEnv) -> Result<RunLock, ResultsError> {
    let holder = format!("pid {} on host {}, since {}", env.pid(), env.host(), env.now_rfc3339());
    let lock = RunLock::acquire(out, &holder)?;
    check_output_paths(out, OUTPUT_PATHS)?;
    Ok(lock)
}

/// The manifest already in `out`, checked: the same sweep and shard, and `resume` unless the
/// run there is complete (then its tables and report are rebuilt). None for a new folder.
fn previous_manifest(
    out: &Path,
    sweep: &Sweep,
    shard: Shard,
    resume: bool,
    notice: &mut dyn FnMut(Notice),
) -> Result<Option<Manifest>, ResultsError> {
    if !out.join(MANIFEST).exists() {
        return Ok(None);
    }
    let old = Manifest::read(out)?;
    let same_sweep = old.is_run_of(sweep);
    let same_shard = old.is_shard(shard);
    // Rerunning a finished run of the same sweep only rebuilds its tables and report; an
    // unfinished one is continued only when asked (resume).
    if same_sweep && same_shard && old.status == RunState::Complete && !resume {
        notice(Notice::Rebuilding { out: out.to_path_buf() });
    } else if !resume {
        return Err(ResultsError::Refused(format!(
            "{} already holds a run of `{}` (status \"{}\"); pass --resume to continue it, or choose another --out",
            out.display(),
            old.sweep_name,
            old.status.name()
        )));
    }
    if !same_sweep {
        return Err(ResultsError::Refused(format!(
            "refusing to resume {}: it was made by a different sweep (hash {} there, {} now: the sweep file, a scene or the profile changed)",
            out.display(),
            old.sweep_hash,
            sweep.hash
        )));
    }
    if !same_shard {
        return Err(ResultsError::Refused(format!(
            "refusing to resume {}: it holds shard {}/{}",
            out.display(),
            old.shard.index,
            old.shard.count
        )));
    }
    Ok(Some(old))
}

/// The chunks of `out` that pass their checksum. Bad ones (a run killed while writing them, or
/// files changed or truncated since) are removed, to be run again, and said so.
fn verified_chunks(out: &Path, notice: &mut dyn FnMut(Notice)) -> Result<BTreeSet<u64>, ResultsError> {
    let scan = scan_chunks(out)?;
    for (k, problem) in scan.bad {
        notice(Notice::BadChunk {
            rows: chunk_rows_path(out, k),
            problem,
        });
        remove_chunk(out, k)?;
    }
    Ok(scan.good)
}

/// Records `error` in the manifest `write` writes (status `failed`) and hands it back; when the
/// manifest cannot be written either, the error says both (runtime).
fn record_failure<E: Classify>(
    error: E,
    write: impl FnOnce(String) -> Result<(), ResultsError>,
) -> Result<E, ResultsError> {
    let message = error.to_string();
    match write(message.clone()) {
        Ok(()) => Ok(error),
        Err(write_error) => Err(ResultsError::Unrecorded {
            message,
            write_error: Box::new(write_error),
        }),
    }
}

/// A sweep run into a results folder, from [`SweepRun::open`] to [`SweepRun::complete`].
pub struct SweepRun<'a> {
    loaded: &'a LoadedSweep,
    env: &'a dyn RunEnv,
    shard: Shard,
    threads: usize,
    out: PathBuf,
    _lock: RunLock,
    done: BTreeSet<u64>,
    /// Run segments before this one.
    runs: Vec<RunSegment>,
    segment_started: String,
    segment_clock_s: f64,
    last_write_s: f64,
    units_at_start: u64,
    units_done: u64,
    failures: Option<u64>,
    errors: Option<u64>,
    peak_rss_mib: Option<f64>,
    error: Option<String>,
}

impl<'a> SweepRun<'a> {
    /// Opens `out` for `shard` of a sweep on `threads` threads: creates the folders, takes the
    /// lock, checks the output paths, checks the manifest already there (the same sweep and
    /// shard; `resume` unless it is complete), verifies the chunks (removing bad ones) and
    /// writes the manifest as `running`.
    pub fn open(
        loaded: &'a LoadedSweep,
        out: &Path,
        shard: Shard,
        threads: usize,
        resume: bool,
        env: &'a dyn RunEnv,
        notice: &mut dyn FnMut(Notice),
    ) -> Result<SweepRun<'a>, ResultsError> {
        let sweep = &loaded.sweep;
        create_run_dir_guard(out)?;
        let lock = lock_and_check(out, env)?;
        let previous = previous_manifest(out, sweep, shard, resume, notice)?;
        let done = verified_chunks(out, notice)?;
        let units_at_start: u64 = done.iter().map(|&k| chunk_units(sweep, shard, k).len() as u64).sum();
        let now_s = env.monotonic_s();
        let mut run = SweepRun {
            loaded,
            env,
            shard,
            threads,
            out: out.to_path_buf(),
            _lock: lock,
            done,
            runs: previous.as_ref().map(Manifest::segments).unwrap_or_default(),
            segment_started: env.now_rfc3339(),
            segment_clock_s: now_s,
            last_write_s: now_s,
            units_at_start,
            units_done: units_at_start,
            failures: None,
            errors: None,
            peak_rss_mib: None,
            error: None,
        };
        run.write(RunState::Running)?;
        if !run.done.is_empty() {
            notice(Notice::Resuming {
                out: out.to_path_buf(),
                done: run.done.len(),
                chunks: run.chunks(),
            });
        }
        Ok(run)
    }

    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Chunks of this shard.
    pub fn chunks(&self) -> u64 {
        chunk_count(&self.loaded.sweep, self.shard)
    }

    /// Units of this shard.
    pub fn units_in_shard(&self) -> u64 {
        self.shard.units(self.loaded.sweep.units())
    }

    /// Units already done when the folder was opened.
    pub fn units_at_start(&self) -> u64 {
        self.units_at_start
    }

    /// Units done so far.
    pub fn units_done(&self) -> u64 {
        self.units_done
    }

    /// Seconds since this run segment started.
    pub fn elapsed_s(&self) -> f64 {
        self.env.monotonic_s() - self.segment_clock_s
    }

    /// The line a finished shard ends with (`elapsed_s`: the seconds its episodes took).
    pub fn shard_done_line(&self, elapsed_s: f64) -> String {
        let name = &self.loaded.sweep.name;
        format!(
            "{name}: shard {}/{} done ({} units in {elapsed_s:.1} s). Merge all shards with: driftsweep merge <shard folders> --out results/{name}",
            self.shard.index,
            self.shard.count,
            self.units_in_shard()
        )
    }

    /// The line a finished run ends with: its counts, the speed of the episodes it ran
    /// (`elapsed_s`), its peak memory and the files written.
    pub fn done_line(
        &self,
        summary: &FinalSummary,
        elapsed_s: f64,
        heatmaps: usize,
        peak_rss_mib: Option<f64>,
    ) -> String {
        let ran = self.units_done - self.units_at_start;
        let timing = if ran == 0 {
            "no episode needed running".to_string()
        } else {
            format!(
                "{ran} episodes in {elapsed_s:.1} s on {} threads ({:.1} episodes/s)",
                self.threads,
                ran as f64 / elapsed_s.max(1e-9)
            )
        };
        let timing = match peak_rss_mib {
            Some(mib) => format!("{timing}, peak memory {mib:.1} MiB"),
            None => timing,
        };
        format!(
            "{}: {} units in {} cells, {} failures ({:.1}%), {} errors; {timing}. Wrote {}/episodes.{{csv,parquet}}, cells.{{csv,parquet}}, manifest.json, report.md, report.html, limits.json and {heatmaps} heatmaps.",
            self.loaded.sweep.name,
            summary.units,
            summary.cells,
            summary.failures,
            100.0 * summary.failures as f64 / summary.units.max(1) as f64,
            summary.errors,
            self.out.display(),
        )
    }

    /// Runs every chunk not yet done on `pool`, in chunk order, writing each as it finishes and
    /// `units_done` at most once a second; `progress` sees each chunk's results and may stop
    /// the run after any chunk (`ControlFlow::Break`: the folder is left as a killed run
    /// leaves it, to be resumed). True when every chunk is done.
    pub fn run_remaining(
        &mut self,
        pool: &rayon::ThreadPool,
        progress: &mut dyn FnMut(&[UnitResult]) -> ControlFlow<()>,
    ) -> Result<bool, ResultsError> {
        let sweep = &self.loaded.sweep;
        for k in 0..self.chunks() {
            if self.done.contains(&k) {
                continue;
            }
            let results = run_units(sweep, &chunk_units(sweep, self.shard, k), pool);
            write_chunk(&self.out, k, sweep, &results)?;
            self.done.insert(k);
            self.units_done += results.len() as u64;
            let flow = progress(&results);
            if flow.is_break() || self.env.monotonic_s() - self.last_write_s >= PROGRESS_WRITE_INTERVAL_S {
                self.write(RunState::Running)?;
            }
            if flow.is_break() {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Marks a shard's folder complete (its chunks are merged later, with [`ShardMerge`]).
    pub fn complete_shard(&mut self) -> Result<(), ResultsError> {
        self.write(RunState::Complete)
    }

    /// Builds the tables from the chunks (status `finalizing`; `failed` with the error when
    /// that fails).
    pub fn finalize_tables(&mut self) -> Result<FinalSummary, ResultsError> {
        self.write(RunState::Finalizing)?;
        let out = std::slice::from_ref(&self.out);
        match finalize(&self.out, out, &self.loaded.sweep) {
            Ok(summary) => {
                self.failures = Some(summary.failures);
                self.errors = Some(summary.errors);
                Ok(summary)
            }
            Err(e) => Err(self.fail(e).unwrap_or_else(|unrecorded| unrecorded)),
        }
    }

    /// Records `error` (status `failed`) and hands it back, or the error of writing the
    /// manifest as well.
    pub fn fail<E: Classify>(&mut self, error: E) -> Result<E, ResultsError> {
        record_failure(error, |message| {
            self.error = Some(message);
            self.write(RunState::Failed)
        })
    }

    /// Marks the run complete, with the process's peak memory [MiB] when known.
    pub fn complete(&mut self, peak_rss_mib: Option<f64>) -> Result<(), ResultsError> {
        self.peak_rss_mib = peak_rss_mib;
        self.write(RunState::Complete)
    }

    /// Writes the manifest with `status` and the units done.
    fn write(&mut self, status: RunState) -> Result<(), ResultsError> {
        let (host, now) = (self.env.host(), self.env.now_rfc3339());
        let mut runs = self.runs.clone();
        runs.push(RunSegment {
            started: self.segment_started.clone(),
            updated: now.clone(),
            host: host.clone(),
            threads: self.threads as u64,
            units_run: self.units_done.saturating_sub(self.units_at_start),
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
        let mut m = self.loaded.manifest(&run, status, self.units_done);
        m.wall_s = Some(runs.iter().map(|r| r.wall_s).sum());
        m.runs = Some(runs);
        if status == RunState::Complete {
            m.finished = Some(self.env.now_rfc3339());
        }
        m.failures = self.failures;
        m.errors = self.errors;
        m.peak_rss_mib = self.peak_rss_mib;
        m.error = self.error.clone();
        self.last_write_s = self.env.monotonic_s();
        m.write(&self.out)
    }
}

/// Shard folders checked to be one complete sweep, ready to merge ([`MergePlan::check`]).
pub struct MergePlan {
    pub sweep: Sweep,
    /// The first folder's manifest (the merged one starts from it).
    first: Manifest,
    dirs: Vec<PathBuf>,
}

impl MergePlan {
    /// Checks that `dirs` are every shard of one sweep, once each, all complete.
    pub fn check(dirs: &[PathBuf]) -> Result<MergePlan, ResultsError> {
        let refused = |m: String| Err(ResultsError::Refused(m));
        let first_dir = dirs
            .first()
            .ok_or_else(|| ResultsError::Refused("no shard folders given".into()))?;
        let (sweep, first) = sweep_from_manifest(first_dir)?;
        let count = first.shard.count.max(1);
        let mut seen = vec![false; count as usize];
        for d in dirs {
            let m = Manifest::read(d)?;
            if m.sweep_hash != first.sweep_hash {
                return refused(format!(
                    "{} belongs to another sweep (hash \"{}\" vs \"{}\" in {})",
                    d.display(),
                    m.sweep_hash,
                    first.sweep_hash,
                    first_dir.display()
                ));
            }
            if m.shard.count != count {
                return refused(format!(
                    "{} is shard {}/{}, the others are of {count}",
                    d.display(),
                    m.shard.index,
                    m.shard.count
                ));
            }
            let i = m.shard.index as usize;
            if i >= seen.len() || seen[i] {
                return refused(format!("{}: shard {i} given twice or out of range", d.display()));
            }
            seen[i] = true;
            if m.status != RunState::Complete {
                return refused(format!(
                    "{} is not complete (status \"{}\"); resume it first",
                    d.display(),
                    m.status.name()
                ));
            }
        }
        if let Some(missing) = seen.iter().position(|s| !s) {
            return refused(format!("shard {missing} of {count} is missing"));
        }
        Ok(MergePlan {
            sweep,
            first,
            dirs: dirs.to_vec(),
        })
    }

    /// Number of shards.
    pub fn shards(&self) -> u64 {
        self.first.shard.count.max(1)
    }

    /// Opens `out` for the merged run: creates it, takes the lock, checks the output paths and
    /// writes the manifest as `finalizing`.
    pub fn open<'a>(self, out: &Path, env: &'a dyn RunEnv) -> Result<ShardMerge<'a>, ResultsError> {
        create_run_dir_guard(out)?;
        let lock = lock_and_check(out, env)?;
        let mut m = self.first.clone();
        m.shard = Shard::WHOLE.into();
        m.merged_from = Some(self.dirs.iter().map(|d| d.display().to_string()).collect());
        m.units_done = self.sweep.units();
        m.updated = env.now_rfc3339();
        m.status = RunState::Finalizing;
        m.write(out)?;
        Ok(ShardMerge {
            plan: self,
            manifest: m,
            out: out.to_path_buf(),
            env,
            _lock: lock,
        })
    }
}

/// A merge of shard folders into one results folder, from [`MergePlan::open`] to
/// [`ShardMerge::complete`].
pub struct ShardMerge<'a> {
    plan: MergePlan,
    manifest: Manifest,
    out: PathBuf,
    env: &'a dyn RunEnv,
    _lock: RunLock,
}

impl ShardMerge<'_> {
    pub fn sweep(&self) -> &Sweep {
        &self.plan.sweep
    }

    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Builds the tables from the chunks of every shard (the manifest records a failure).
    pub fn finalize_tables(&mut self) -> Result<FinalSummary, ResultsError> {
        let finalized = finalize(&self.out, &self.plan.dirs, &self.plan.sweep);
        finalized.map_err(|e| self.fail(e).unwrap_or_else(|unrecorded| unrecorded))
    }

    /// Records `error` (status `failed`) and hands it back, or the error of writing the
    /// manifest as well.
    pub fn fail<E: Classify>(&mut self, error: E) -> Result<E, ResultsError> {
        let (manifest, out) = (&mut self.manifest, &self.out);
        record_failure(error, |message| {
            manifest.status = RunState::Failed;
            manifest.error = Some(message);
            manifest.write(out)
        })
    }

    /// Marks the merged run complete, with the failures and errors of `summary`.
    pub fn complete(&mut self, summary: &FinalSummary) -> Result<(), ResultsError> {
        self.manifest.status = RunState::Complete;
        self.manifest.failures = Some(summary.failures);
        self.manifest.errors = Some(summary.errors);
        self.manifest.finished = Some(self.env.now_rfc3339());
        self.manifest.write(&self.out)
    }
}
