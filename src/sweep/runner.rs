//! The parallel runner: one unit (episode + metrics) at a time, batches of units on a rayon
//! pool. This is the only user of rayon. Results come back in unit order whatever the thread
//! count.

use super::Sweep;
use crate::episode::{self, Episode, EpisodeSeed, PlanningMode};
use crate::metrics::{episode_metrics, lyapunov, EpisodeMetrics, Lyapunov};
use rayon::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

/// The result of one unit.
#[derive(Debug, Clone)]
pub struct UnitResult {
    pub unit: u64,
    pub cell: u64,
    pub replicate: u64,
    pub scene: usize,
    pub metrics: EpisodeMetrics,
    pub lyapunov: Lyapunov,
    /// The episode is a failure under the sweep's `[failure]` rule (`EpisodeMetrics::is_failure`).
    pub failure: bool,
    /// Message of an episode that failed with an error or panic.
    pub error: Option<String>,
    /// Wall time of the episode [ms] (never part of a determinism check).
    pub wall_ms: f64,
    /// The full episode, kept for failures with a small replicate index.
    pub episode: Option<Episode>,
}

/// Runs one episode of a sweep (the seed is (master seed, replicate), whatever the cell).
pub fn run_episode(sweep: &Sweep, unit: u64, collect_candidates: bool) -> Result<Episode, String> {
    let (cell, replicate) = sweep.unit(unit);
    let params = sweep.cell(cell);
    let scene = &sweep.scenes[params.scene].scene;
    let seed = EpisodeSeed {
        master: sweep.master_seed,
        replicate,
    };
    let config = sweep.episode_config(collect_candidates);
    match catch_unwind(AssertUnwindSafe(|| {
        episode::run(scene, &sweep.profile, &params.sensors, &config, seed)
    })) {
        Ok(Ok(ep)) => Ok(ep),
        Ok(Err(e)) => Err(e.to_string()),
        Err(panic) => Err(match panic.downcast_ref::<&str>() {
            Some(s) => format!("panic: {s}"),
            None => match panic.downcast_ref::<String>() {
                Some(s) => format!("panic: {s}"),
                None => "panic".to_string(),
            },
        }),
    }
}

/// Runs and measures one unit. An error or panic becomes a row with outcome `error`.
pub fn run_unit(sweep: &Sweep, unit: u64) -> UnitResult {
    let started = Instant::now();
    let (cell, replicate) = sweep.unit(unit);
    let scene_index = sweep.cell(cell).scene;
    let road = sweep.road(scene_index);
    let scene = &sweep.scenes[scene_index].scene;
    let outcome = run_episode(sweep, unit, false);
    let measured = outcome.and_then(|ep| {
        catch_unwind(AssertUnwindSafe(|| {
            let m = episode_metrics(&ep, scene.lane_width, road.left_edge_offset_m, road.lanes.len());
            let l = lyapunov(
                &ep,
                road,
                scene.stop_target,
                sweep.mode == PlanningMode::Local,
                &sweep.stats.lyapunov,
            );
            (ep, m, l)
        }))
        .map_err(|_| "panic while computing metrics".to_string())
    });
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    match measured {
        Ok((ep, metrics, lyapunov)) => {
            let failure = metrics.is_failure(&sweep.failure);
            let keep = failure && replicate < sweep.trace_failures_below_replicate;
            UnitResult {
                failure,
                unit,
                cell,
                replicate,
                scene: scene_index,
                metrics,
                lyapunov,
                error: ep.error.clone(),
                wall_ms,
                episode: keep.then_some(ep),
            }
        }
        Err(message) => UnitResult {
            unit,
            cell,
            replicate,
            scene: scene_index,
            metrics: EpisodeMetrics::error(),
            lyapunov: Lyapunov::empty(),
            failure: false,
            error: Some(message),
            wall_ms,
            episode: None,
        },
    }
}

/// Runs a batch of units in parallel on `pool`; results come back in the order of `units`.
pub fn run_units(sweep: &Sweep, units: &[u64], pool: &rayon::ThreadPool) -> Vec<UnitResult> {
    pool.install(|| units.par_iter().map(|&u| run_unit(sweep, u)).collect())
}

/// Runs unit `u` of each `(sweep, u)` pair in parallel on `pool` (points of a validation that
/// differ in their sensor values); results come back in the order of `jobs`.
pub fn run_jobs(jobs: &[(&Sweep, u64)], pool: &rayon::ThreadPool) -> Vec<UnitResult> {
    pool.install(|| jobs.par_iter().map(|&(s, u)| run_unit(s, u)).collect())
}

/// Most worker threads a run may ask for (issue 10: `--threads 100000` sat for a minute
/// starting threads).
pub const MAX_THREADS: usize = 256;

/// A thread pool with `threads` workers (0 = one per core, at most [`MAX_THREADS`]).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, String> {
    if threads > MAX_THREADS {
        return Err(format!(
            "--threads: must be in [0, {MAX_THREADS}] (0 = one per core), got {threads}"
        ));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())
}
