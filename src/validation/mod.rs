//! Sensor-spec validation (statistics.md): a spec file ([`spec`]) names a box of sensor errors
//! and a requirement "failure rate ≤ p_max at confidence 1 − α". Worst case: a worst-point
//! search ([`search`]) on common random numbers, then anytime-valid tests ([`sequential`]) at
//! the corners, the centre, quasi-random interior points and the worst point found, decided by
//! the intersection–union / Holm rule ([`verdict`]). Fleet: one pooled test per scene, each
//! episode drawing its car's errors from the spec's distribution ([`fleet`]). Episodes run
//! through the sweep runner with its seeding, so every result is byte-identical for any
//! thread count. Reads no files and no clock: the caller builds the scene sweeps and decides,
//! through `keep_going`, when a time budget is spent.

pub mod fleet;
pub mod limit;
pub mod report;
pub mod run;
pub mod search;
pub mod sequential;
pub mod spec;
pub mod verdict;

pub use spec::{parse, Overrides, Spec, SpecError, SpecMode};
pub use verdict::{PointStatus, Verdict};

use crate::sweep::{run_jobs, Axis, Sweep, UnitResult};
use sequential::PointTest;
use verdict::{BatchRequest, ConfirmSettings};

/// Replicates of a point sweep: large enough never to wrap (unit u = replicate u).
const POINT_REPLICATES: u64 = 1 << 40;
/// Offset of the search's master seed from the spec's: the search's replicates are never the
/// confirmation's, so choosing the worst point does not bias its test.
const SEARCH_SEED_OFFSET: u64 = 0x5ea6_c4b1;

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
pub fn validate(
    spec: &Spec,
    scene_sweeps: &[Sweep],
    pool: &rayon::ThreadPool,
    mut keep_going: impl FnMut(u64) -> bool,
) -> Validation {
    match &spec.mode {
        SpecMode::Fleet(dist) => fleet::validate_fleet(spec, dist, scene_sweeps, pool, keep_going),
        SpecMode::WorstCase => {
            let mut searches = Vec::new();
            let mut points: Vec<(usize, String, Vec<f64>)> = Vec::new();
            let mut search_episodes = 0;
            // The search may take at most half of an explicit episode budget.
            let planned = planned_search_episodes(spec) * scene_sweeps.len() as u64;
            let search_skipped = match spec.budget.max_episodes {
                Some(m) if planned > 0 && 2 * planned > m => Some(format!(
                    "the search would take {planned} episodes, more than half the budget of {m}"
                )),
                _ if planned == 0 => Some("search.generations = 0".to_string()),
                _ => None,
            };
            for (i, s) in scene_sweeps.iter().enumerate() {
                let mut scene_points: Vec<(usize, String, Vec<f64>)> =
                    spec.box_points().into_iter().map(|p| (i, p.kind, p.values)).collect();
                if search_skipped.is_none() && keep_going(search_episodes) {
                    let found = search_scene(spec, s, i, pool);
                    search_episodes += found.episodes;
                    if !scene_points.iter().any(|p| p.2 == found.worst) {
                        scene_points.push((i, "worst found".into(), found.worst.clone()));
                    }
                    searches.push(found);
                }
                points.extend(scene_points);
            }
            let max_episodes = spec
                .budget
                .max_episodes
                .unwrap_or_else(|| default_max_episodes(spec, points.len(), search_episodes));
            let sweeps: Vec<Sweep> = points
                .iter()
                .map(|(i, _, v)| point_sweep(&scene_sweeps[*i], spec, v, spec.master_seed))
                .collect();
            let settings = ConfirmSettings {
                p_max: spec.p_max,
                p_indifferent: spec.p_indifferent,
                alpha: spec.alpha,
                batch: spec.budget.batch,
                max_episodes: max_episodes.saturating_sub(search_episodes),
            };
            let c = verdict::confirm(
                points.len(),
                &settings,
                |reqs: &[BatchRequest]| {
                    let sweeps = &sweeps;
                    let jobs: Vec<(&Sweep, u64)> = reqs
                        .iter()
                        .flat_map(|r| (r.first..r.first + r.count).map(move |u| (&sweeps[r.point], u)))
                        .collect();
                    let results = run_jobs(&jobs, pool);
                    let mut it = results.iter();
                    reqs.iter()
                        .map(|r| it.by_ref().take(r.count as usize).map(counts_as_failure).collect())
                        .collect()
                },
                |spent| keep_going(search_episodes + spent),
            );
            let outcomes = points
                .into_iter()
                .enumerate()
                .map(|(j, (scene, kind, values))| {
                    let first = c.tests[j].first_failure.map(|u| (u, values.clone()));
                    outcome(spec, scene, kind, values, &c, j, first)
                })
                .collect();
            let mut v = finish(outcomes, searches, search_episodes, max_episodes, c);
            v.search_skipped = search_skipped;
            v
        }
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

/// Episodes of one scene's search: the corners and the centre, then every generation, each
/// point on `search.replicates` replicates.
pub fn planned_search_episodes(spec: &Spec) -> u64 {
    let s = &spec.search;
    if s.generations == 0 {
        return 0;
    }
    ((1u64 << spec.bounds.len()) + 1 + s.generations * s.population) * s.replicates
}

/// The worst-point search of one scene on `spec.search.replicates` common replicates.
fn search_scene(spec: &Spec, scene_sweep: &Sweep, scene: usize, pool: &rayon::ThreadPool) -> SceneSearch {
    let seed = spec.master_seed.wrapping_add(SEARCH_SEED_OFFSET);
    let reps = spec.search.replicates;
    let mut episodes = 0;
    let generations = spec.search.generations;
    let r = search::worst_point_search(spec.bounds.len(), generations, spec.search.population, seed, |units| {
        let sweeps: Vec<Sweep> = units
            .iter()
            .map(|u| point_sweep(scene_sweep, spec, &spec.from_unit(u), seed))
            .collect();
        let jobs: Vec<(&Sweep, u64)> = sweeps.iter().flat_map(|s| (0..reps).map(move |u| (s, u))).collect();
        let results = run_jobs(&jobs, pool);
        episodes += results.len() as u64;
        results
            .chunks(reps as usize)
            .map(|c| c.iter().map(severity).sum::<f64>() / reps as f64)
            .collect()
    });
    SceneSearch {
        scene,
        worst: spec.from_unit(&r.worst.unit),
        score: r.worst.score,
        points_scored: r.scored.len(),
        episodes,
    }
}
