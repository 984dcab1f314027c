//! Sensor-spec validation (statistics.md): a spec file ([`spec`]) names a box of sensor errors
//! and a requirement "failure rate ≤ p_max at confidence 1 − α". Worst case
//! (`worst_case.rs`): a worst-point search ([`search`]) on common random numbers, then
//! anytime-valid tests ([`sequential`]) at the corners, the centre, quasi-random interior
//! points (whose search episodes are their tests' first episodes) and the worst point found,
//! decided by the intersection–union / Holm rule ([`verdict`]). Fleet: one pooled test per
//! scene, each episode drawing its car's errors from the spec's distribution ([`fleet`]).
//! Episodes run through the sweep runner with its seeding, so every result is byte-identical
//! for any thread count. Reads no files and no clock: the caller builds the scene sweeps and
//! decides, through `keep_going`, when a time budget is spent.

pub mod fleet;
pub mod limit;
pub mod report;
pub mod run;
pub mod search;
pub mod sequential;
pub mod spec;
pub mod verdict;
mod worst_case;

pub use spec::{parse, Overrides, Spec, SpecError, SpecMode};
pub use verdict::{PointStatus, Verdict};
pub use worst_case::planned_search_episodes;

use crate::sweep::{Axis, RunAhead, Sweep, UnitResult};
use sequential::PointTest;

/// Replicates of a point sweep: large enough never to wrap (unit u = replicate u).
const POINT_REPLICATES: u64 = 1 << 40;

/// A sweep of one point of the box in one scene: the scene's sweep with one value per axis.
pub fn point_sweep(scene_sweep: &Sweep, spec: &Spec, values: &[f64], master_seed: u64) -> Sweep {
    let mut s = scene_sweep.clone();
    s.axes = spec
        .bounds
        .iter()
        .zip(values)
        .map(|(&(kind, _), &v)| Axis { kind, values: vec![v] })
        .collect();
    s.replicates = POINT_REPLICATES;
    s.master_seed = master_seed;
    s
}

/// True when an episode counts against the requirement: a failure, or an episode that could
/// not run (an error is never evidence of safety).
pub fn counts_as_failure(r: &UnitResult) -> bool {
    r.failure || r.metrics.outcome == crate::episode::Outcome::Error
}

/// Severity of one episode for the search: 1 for a failure, else 0.5·exp(−gap / 0.5 m) from
/// the smallest true gap to an obstacle (0 without obstacles), so that near misses steer the
/// search where no replicate fails yet.
pub fn severity(r: &UnitResult) -> f64 {
    if counts_as_failure(r) {
        1.0
    } else if r.metrics.min_gap_m.is_finite() {
        0.5 * (-r.metrics.min_gap_m.max(0.0) / 0.5).exp()
    } else {
        0.0
    }
}

/// One tested point (worst case) or one scene's fleet (fleet mode) at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct PointOutcome {
    pub scene: usize,
    /// "corner", "centre", "interior", "worst found" or "fleet".
    pub kind: String,
    /// Values in the box's axis order (empty for a fleet).
    pub values: Vec<f64>,
    pub test: PointTest,
    pub status: PointStatus,
    /// Anytime-valid one-sided bounds at level α each.
    pub interval: (f64, f64),
    /// For an undecided point: estimated further episodes to decide.
    pub still_needed: Option<u64>,
    /// The first failing episode: its unit in the point's sweep and the car's sensor values.
    pub first_failure: Option<(u64, Vec<f64>)>,
}

/// The worst-point search of one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSearch {
    pub scene: usize,
    /// The worst point found, in box values, and its score.
    pub worst: Vec<f64>,
    pub score: f64,
    pub points_scored: usize,
    pub episodes: u64,
}

/// The result of a validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    pub verdict: Verdict,
    pub points: Vec<PointOutcome>,
    pub searches: Vec<SceneSearch>,
    pub search_episodes: u64,
    pub confirm_episodes: u64,
    pub max_episodes: u64,
    /// True when the caller's `keep_going` (a time budget) ended the run.
    pub stopped_by_caller: bool,
    /// Index into `points` of the worst point (the basis of the replay command).
    pub worst: usize,
    /// Why there was no worst-point search, if there was none.
    pub search_skipped: Option<String>,
}

/// The default total budget: the search plus `default_episodes_per_point` per tested point.
pub fn default_max_episodes(spec: &Spec, points: usize, search_episodes: u64) -> u64 {
    search_episodes + points as u64 * verdict::default_episodes_per_point(spec.p_max, spec.p_indifferent, spec.alpha)
}

/// Runs the validation of `spec` on `scene_sweeps` (one per spec scene, in order, as built
/// from `Spec::point_sweep`). `keep_going(episodes so far)` is asked before every round.
/// Also returns the episodes run ahead of a round (scheduling, not part of the result).
pub fn validate(
    spec: &Spec,
    scene_sweeps: &[Sweep],
    pool: &rayon::ThreadPool,
    keep_going: impl FnMut(u64) -> bool,
) -> (Validation, RunAhead) {
    match &spec.mode {
        SpecMode::Fleet(dist) => (
            fleet::validate_fleet(spec, dist, scene_sweeps, pool, keep_going),
            RunAhead::default(),
        ),
        SpecMode::WorstCase => worst_case::validate_worst_case(spec, scene_sweeps, pool, keep_going),
    }
}

fn outcome(
    spec: &Spec,
    scene: usize,
    kind: String,
    values: Vec<f64>,
    c: &verdict::Confirmation,
    j: usize,
    first_failure: Option<(u64, Vec<f64>)>,
) -> PointOutcome {
    let test = c.tests[j].clone();
    let status = c.status[j];
    let m = c.tests.len() as f64;
    PointOutcome {
        scene,
        kind,
        values,
        interval: test.interval(spec.alpha),
        still_needed: (status == PointStatus::Undecided)
            .then(|| test.episodes_still_needed(spec.alpha, spec.alpha / m, spec.p_indifferent)),
        test,
        status,
        first_failure,
    }
}

fn finish(
    points: Vec<PointOutcome>,
    searches: Vec<SceneSearch>,
    search_episodes: u64,
    max_episodes: u64,
    c: verdict::Confirmation,
) -> Validation {
    // The worst point: a failed one before any other, then the highest estimated rate, then
    // the search's find; the first listed among equals.
    let rate = |p: &PointOutcome| (p.test.failures as f64 + 0.5) / (p.test.n as f64 + 1.0);
    let rank = |p: &PointOutcome| (p.status == PointStatus::Fail, rate(p), p.kind == "worst found");
    let mut worst = 0;
    for (i, p) in points.iter().enumerate() {
        if rank(p).partial_cmp(&rank(&points[worst])) == Some(std::cmp::Ordering::Greater) {
            worst = i;
        }
    }
    Validation {
        verdict: c.verdict,
        points,
        searches,
        search_episodes,
        confirm_episodes: c.episodes,
        max_episodes,
        stopped_by_caller: c.stopped_by_caller,
        worst,
        search_skipped: None,
    }
}
