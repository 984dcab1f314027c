//! The worst-case validation of a spec (statistics.md "Worst case"): per scene a worst-point
//! search on common random numbers, then the confirmation tests at the box's pre-specified
//! points (corners, centre, interior points) and the worst point found.
//!
//! The search runs its episodes on the confirmation's own seeding: replicate r of a point is
//! the same episode in the search and in that point's test. At the pre-specified points,
//! which are tested whatever the search finds, the search's replicates 0..R are therefore the
//! first R episodes of each test: reused, not run twice. They are i.i.d. draws of the point's
//! failure indicator in a fixed order, so the anytime-valid tests keep their level. The worst
//! point found is chosen from those replicates, so its test starts at replicate R (fresh), and
//! Holm holds its place at α/m ([`verdict::holm_holding`]): the verdict's PASS (intersection–
//! union) and FAIL (family-wise error ≤ α) hold as before.

use super::search;
use super::verdict::{self, BatchRequest, ConfirmSettings, ConfirmStart};
use super::{counts_as_failure, point_sweep, severity, SceneSearch, Spec, Validation};
use crate::sweep::{map_concurrently, run_jobs, with_pipeline, Pipeline, RunAhead, Sweep};

/// Offset of the search's own sampler (the cross-entropy draws) from the spec's master seed.
const SEARCH_SEED_OFFSET: u64 = 0x5ea6_c4b1;

/// Episodes of one scene's search: the pre-specified points (corners, centre, interior
/// points), then every generation, each point on `search.replicates` replicates.
pub fn planned_search_episodes(spec: &Spec) -> u64 {
    let s = &spec.search;
    if s.generations == 0 {
        return 0;
    }
    (spec.box_points().len() as u64 + s.generations * s.population) * s.replicates
}

/// One tested point: its scene, kind and values, the episodes reused from the search, and
/// the replicate its own episode 0 is.
struct Planned {
    scene: usize,
    kind: String,
    values: Vec<f64>,
    prior: Vec<bool>,
    first_replicate: u64,
    held: bool,
}

/// Runs the worst-case validation (see [`super::validate`]); also returns what the
/// confirmation rounds ran ahead.
pub fn validate_worst_case(
    spec: &Spec,
    scene_sweeps: &[Sweep],
    pool: &rayon::ThreadPool,
    mut keep_going: impl FnMut(u64) -> bool,
) -> (Validation, RunAhead) {
    // The search may take at most half of an explicit episode budget.
    let planned = planned_search_episodes(spec) * scene_sweeps.len() as u64;
    let search_skipped = match spec.budget.max_episodes {
        Some(m) if planned > 0 && 2 * planned > m => Some(format!(
            "the search would take {planned} episodes, more than half the budget of {m}"
        )),
        _ if planned == 0 => Some("search.generations = 0".to_string()),
        _ => None,
    };
    let box_points = spec.box_points();
    let scene_indices: Vec<usize> = (0..scene_sweeps.len()).collect();
    // The scenes' searches run side by side, so that the cores stay busy at the end of each
    // generation; each is deterministic on its own.
    let searched: Vec<(SceneSearch, Vec<Vec<bool>>)> = if search_skipped.is_none() && keep_going(0) {
        map_concurrently(&scene_indices, pool, |&i| search_scene(spec, &scene_sweeps[i], i, pool))
    } else {
        Vec::new()
    };
    let search_episodes: u64 = searched.iter().map(|(s, _)| s.episodes).sum();
    let mut points: Vec<Planned> = Vec::new();
    let mut reserved = 0;
    for (i, _) in scene_sweeps.iter().enumerate() {
        let found = searched.iter().find(|(s, _)| s.scene == i);
        for (j, p) in box_points.iter().enumerate() {
            points.push(Planned {
                scene: i,
                kind: p.kind.clone(),
                values: p.values.clone(),
                prior: found.map(|(_, prior)| prior[j].clone()).unwrap_or_default(),
                first_replicate: 0,
                held: false,
            });
        }
        if let Some((s, _)) = found {
            if box_points.iter().any(|p| p.values == s.worst) {
                reserved += 1;
            } else {
                points.push(Planned {
                    scene: i,
                    kind: "worst found".into(),
                    values: s.worst.clone(),
                    prior: Vec::new(),
                    first_replicate: spec.search.replicates,
                    held: true,
                });
            }
        }
    }
    let max_episodes = spec
        .budget
        .max_episodes
        .unwrap_or_else(|| super::default_max_episodes(spec, points.len(), search_episodes));
    let sweeps: Vec<Sweep> = points
        .iter()
        .map(|p| point_sweep(&scene_sweeps[p.scene], spec, &p.values, spec.master_seed))
        .collect();
    let settings = ConfirmSettings {
        p_max: spec.p_max,
        p_indifferent: spec.p_indifferent,
        alpha: spec.alpha,
        batch: spec.budget.batch,
        max_episodes: max_episodes.saturating_sub(search_episodes),
    };
    let start = ConfirmStart {
        prior: points.iter().map(|p| p.prior.clone()).collect(),
        held: points.iter().map(|p| p.held).collect(),
        reserved,
    };
    // The rounds run through a pipeline: while a round's last episodes run, the idle workers
    // run the next look of the points still open (the same episodes the next round asks for,
    // so the results and every decision are those of rounds run one after the other).
    let (c, ahead) = with_pipeline(pool, |pipeline| {
        verdict::confirm(
            points.len(),
            &settings,
            &start,
            |reqs: &[BatchRequest]| sample_round(pipeline, reqs, &points, &sweeps),
            |spent| keep_going(search_episodes + spent),
        )
    });
    let outcomes = points
        .into_iter()
        .enumerate()
        .map(|(j, p)| {
            let first = c.tests[j]
                .first_failure
                .map(|u| (p.first_replicate + u, p.values.clone()));
            super::outcome(spec, p.scene, p.kind, p.values, &c, j, first)
        })
        .collect();
    let searches = searched.into_iter().map(|(s, _)| s).collect();
    let mut v = super::finish(outcomes, searches, search_episodes, max_episodes, c);
    v.search_skipped = search_skipped;
    (v, ahead)
}

/// One confirmation round through `pipeline`: the failure indicators of the episodes `reqs`
/// asks for (per request, in order), with each request's next look queued to run ahead (one
/// episode of each point in turn) while the round's last episodes finish.
fn sample_round<'s>(
    pipeline: &Pipeline<'s>,
    reqs: &[BatchRequest],
    points: &[Planned],
    sweeps: &'s [Sweep],
) -> Vec<Vec<bool>> {
    let unit = |point: usize, index: u64| ((point, points[point].first_replicate + index), &sweeps[point]);
    let required: Vec<_> = reqs
        .iter()
        .flat_map(|r| (r.first..r.first + r.count).map(move |i| unit(r.point, i)))
        .collect();
    let longest = reqs.iter().map(|r| r.next).max().unwrap_or(0);
    let next: Vec<_> = (0..longest)
        .flat_map(|k| {
            reqs.iter()
                .filter(move |r| k < r.next)
                .map(move |r| unit(r.point, r.first + r.count + k))
        })
        .collect();
    let results = pipeline.run(&required, &next);
    let mut it = results.iter();
    reqs.iter()
        .map(|r| it.by_ref().take(r.count as usize).map(counts_as_failure).collect())
        .collect()
}

/// The worst-point search of one scene on replicates 0..`spec.search.replicates` of the
/// spec's seeding, and the failure indicators of those replicates at each pre-specified point
/// (in `Spec::box_points` order).
fn search_scene(
    spec: &Spec,
    scene_sweep: &Sweep,
    scene: usize,
    pool: &rayon::ThreadPool,
) -> (SceneSearch, Vec<Vec<bool>>) {
    let reps = spec.search.replicates;
    let first: Vec<Vec<f64>> = spec.box_points().into_iter().map(|p| p.unit).collect();
    let mut episodes = 0;
    let mut prior: Option<Vec<Vec<bool>>> = None;
    let sampler_seed = spec.master_seed.wrapping_add(SEARCH_SEED_OFFSET);
    let generations = spec.search.generations;
    let r = search::worst_point_search(
        spec.bounds.len(),
        first,
        generations,
        spec.search.population,
        sampler_seed,
        |units| {
            let sweeps: Vec<Sweep> = units
                .iter()
                .map(|u| point_sweep(scene_sweep, spec, &spec.from_unit(u), spec.master_seed))
                .collect();
            let jobs: Vec<(&Sweep, u64)> = sweeps.iter().flat_map(|s| (0..reps).map(move |u| (s, u))).collect();
            let results = run_jobs(&jobs, pool);
            episodes += results.len() as u64;
            if prior.is_none() {
                prior = Some(
                    results
                        .chunks(reps as usize)
                        .map(|c| c.iter().map(counts_as_failure).collect())
                        .collect(),
                );
            }
            results
                .chunks(reps as usize)
                .map(|c| c.iter().map(severity).sum::<f64>() / reps as f64)
                .collect()
        },
    );
    let found = SceneSearch {
        scene,
        worst: spec.from_unit(&r.worst.unit),
        score: r.worst.score,
        points_scored: r.scored.len(),
        episodes,
    };
    (found, prior.unwrap_or_default())
}
