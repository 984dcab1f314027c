//! The parallel runner: one unit (episode + metrics) at a time, batches of units on a rayon
//! pool. This is the only user of rayon. Results come back in unit order whatever the thread
//! count.

use super::scenario_runs::{self, ScenarioRunError};
use super::{CellParams, Sweep};
use crate::episode::{self, Episode, EpisodeError, EpisodeSeed, Outcome, PlanningMode};
use crate::error::{Classify, ErrorClass};
use crate::metrics::{episode_metrics, lyapunov, EpisodeMetrics, Lyapunov};
use crate::scene::Scene;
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
    /// Values of the `scenario_*` columns (empty without scenario families).
    pub scenario: Vec<f64>,
    /// Outcome of the paired noise-free control (None without scenario families).
    pub control: Option<Outcome>,
}

/// Why a unit has no episode: its scene could not be built, the episode failed with an error,
/// or it panicked. The message is what the row's `error` column records. Runtime: the sweep
/// was valid, this unit could not be run.
#[derive(Debug, thiserror::Error)]
pub enum UnitError {
    #[error(transparent)]
    Scene(#[from] ScenarioRunError),
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// A panic, with its message when it had one.
    #[error("{}", match .0 { Some(m) => format!("panic: {m}"), None => "panic".to_string() })]
    Panic(Option<String>),
    #[error("panic while computing metrics")]
    MetricsPanic,
}

impl Classify for UnitError {
    fn class(&self) -> ErrorClass {
        ErrorClass::Runtime
    }
}

/// Runs one episode of a sweep (the seed is (master seed, replicate), whatever the cell).
pub fn run_episode(sweep: &Sweep, unit: u64, collect_candidates: bool) -> Result<Episode, UnitError> {
    let (cell, replicate) = sweep.unit(unit);
    let params = sweep.cell(cell);
    let scene = scenario_runs::unit_scene(sweep, &params, replicate)?;
    run_episode_on(sweep, &scene.scene, &params, replicate, collect_candidates)
}

/// Runs the episode of `replicate` in the cell `params` on `scene`.
fn run_episode_on(
    sweep: &Sweep,
    scene: &Scene,
    params: &CellParams,
    replicate: u64,
    collect_candidates: bool,
) -> Result<Episode, UnitError> {
    let seed = EpisodeSeed {
        master: sweep.master_seed,
        replicate,
    };
    let config = sweep.episode_config(collect_candidates);
    match catch_unwind(AssertUnwindSafe(|| {
        episode::run_with_truth(scene, &sweep.profile, &params.sensors, &config, seed, &params.truth)
    })) {
        Ok(Ok(ep)) => Ok(ep),
        Ok(Err(e)) => Err(UnitError::Episode(e)),
        Err(panic) => Err(UnitError::Panic(match panic.downcast_ref::<&str>() {
            Some(s) => Some(s.to_string()),
            None => panic.downcast_ref::<String>().cloned(),
        })),
    }
}

/// Runs and measures one unit: the episode, its metrics and Lyapunov quantities, the scenario
/// columns and the paired control, as the row of `episodes.csv` records them. The one
/// measurement of a unit, shared by the sweep runner ([`run_unit`]) and `replay`. An error or
/// panic becomes a result with outcome `error` and no episode; otherwise the episode is handed
/// back (the result's `episode` is left `None`).
pub fn measure_unit(sweep: &Sweep, unit: u64, collect_candidates: bool) -> (UnitResult, Option<Episode>) {
    let started = Instant::now();
    let (cell, replicate) = sweep.unit(unit);
    let params = sweep.cell(cell);
    let scene_index = params.scene;
    let families = scenario_runs::has_families(sweep);
    let unit_scene = scenario_runs::unit_scene(sweep, &params, replicate);
    let scenario = match (&unit_scene, families) {
        (_, false) => Vec::new(),
        (Ok(u), true) => scenario_runs::scenario_values(
            &scenario_runs::scenario_columns(sweep),
            sweep.scenes[scene_index].family.as_ref(),
            u.generated.as_ref(),
        ),
        (Err(_), true) => vec![f64::NAN; scenario_runs::scenario_columns(sweep).len()],
    };
    let control = families.then(|| scenario_runs::control_outcome(sweep, &params, replicate));
    let measured = unit_scene.map_err(UnitError::from).and_then(|u| {
        let ep = run_episode_on(sweep, &u.scene, &params, replicate, collect_candidates)?;
        catch_unwind(AssertUnwindSafe(|| {
            let (scene, road) = (&*u.scene, &*u.road);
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
        .map_err(|_| UnitError::MetricsPanic)
    });
    let wall_ms = started.elapsed().as_secs_f64() * 1e3;
    let result = |metrics, lyapunov, failure, error| UnitResult {
        failure,
        unit,
        cell,
        replicate,
        scene: scene_index,
        metrics,
        lyapunov,
        error,
        wall_ms,
        episode: None,
        scenario,
        control,
    };
    match measured {
        Ok((ep, metrics, lyapunov)) => {
            let failure = metrics.is_failure(&sweep.failure);
            (result(metrics, lyapunov, failure, ep.error.clone()), Some(ep))
        }
        Err(error) => (
            result(
                EpisodeMetrics::error(),
                Lyapunov::empty(),
                false,
                Some(error.to_string()),
            ),
            None,
        ),
    }
}

/// Runs and measures one unit of a sweep run, keeping the episode of a failure whose replicate
/// is below the sweep's `trace_failures_below_replicate`.
pub fn run_unit(sweep: &Sweep, unit: u64) -> UnitResult {
    let (mut result, episode) = measure_unit(sweep, unit, false);
    let keep = result.failure && result.replicate < sweep.trace_failures_below_replicate;
    if keep {
        result.episode = episode;
    }
    result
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

/// Applies `f` to every item in parallel on `pool` (tasks that themselves run episodes with
/// [`run_jobs`] on the same pool, such as the worst-point searches of a validation's scenes,
/// so that one task's end of a batch leaves no core idle); results come back in item order.
pub fn map_concurrently<I: Sync, T: Send>(
    items: &[I],
    pool: &rayon::ThreadPool,
    f: impl Fn(&I) -> T + Sync + Send,
) -> Vec<T> {
    pool.install(|| items.par_iter().map(f).collect())
}

/// Most worker threads a run may ask for (issue 10: `--threads 100000` sat for a minute
/// starting threads).
pub const MAX_THREADS: usize = 256;

/// A thread pool with `threads` workers (0 = one per core, at most [`MAX_THREADS`]).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, PoolError> {
    if threads > MAX_THREADS {
        return Err(PoolError::TooManyThreads { threads });
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PoolError::Build(e.to_string()))
}

/// Why a worker pool could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoolError {
    /// More threads than [`MAX_THREADS`]: bad input.
    #[error("--threads: must be in [0, {MAX_THREADS}] (0 = one per core), got {threads}")]
    TooManyThreads { threads: usize },
    /// The operating system refused the threads: runtime.
    #[error("{0}")]
    Build(String),
}

impl Classify for PoolError {
    fn class(&self) -> ErrorClass {
        match self {
            PoolError::TooManyThreads { .. } => ErrorClass::BadInput,
            PoolError::Build(_) => ErrorClass::Runtime,
        }
    }
}
