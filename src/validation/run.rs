//! Driving a validation (issue 9): the spec's points loaded as sweeps through the caller's
//! [`Resolver`], the run under the spec's wall-clock budget, and the worst point's replay. The
//! clock and the progress output are parameters (`elapsed_s`, `progress`), so this stays sans-IO.

use super::report::WorstReplay;
use super::{Spec, Validation};
use crate::error::{Classify, ErrorClass};
use crate::sweep::{Resolver, RunAhead, Sweep, SweepError, SweepSpec};

/// Seconds between two progress lines.
const PROGRESS_EVERY_S: f64 = 5.0;

/// A point of a spec that cannot be built as a sweep.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PointError {
    /// The point sweep is invalid (a bad scene, profile or setting of the spec).
    #[error("spec file {file}: {error}")]
    Invalid { file: String, error: SweepError },
    /// The point sweep built in code cannot be written as sweep text (a bug, not the input).
    #[error("{0}")]
    Text(SweepError),
}

impl Classify for PointError {
    fn class(&self) -> ErrorClass {
        match self {
            PointError::Invalid { .. } => ErrorClass::BadInput,
            PointError::Text(_) => ErrorClass::Runtime,
        }
    }
}

/// The name a point sweep has in messages and manifests.
pub fn point_file_name(spec: &Spec) -> String {
    format!("{} (point sweep)", spec.file)
}

/// The sweep of one point (`replicates` episodes at `values` in scene `scene`), its referenced
/// files read through `resolver`. Returns the sweep and its text (what a manifest records).
pub fn load_point(
    spec: &Spec,
    scene: &str,
    values: &[f64],
    replicates: u64,
    resolver: &dyn Resolver,
) -> Result<(Sweep, String), PointError> {
    let point: SweepSpec = spec.point_sweep(scene, values, replicates, spec.master_seed);
    let text = point.to_toml().map_err(PointError::Text)?;
    let sweep = Sweep::from_toml(&text, &point_file_name(spec), resolver).map_err(|error| PointError::Invalid {
        file: spec.file.clone(),
        error,
    })?;
    Ok((sweep, text))
}

/// One sweep per spec scene (the box's origin, one replicate): what [`super::validate`] takes.
pub fn scene_sweeps(spec: &Spec, resolver: &dyn Resolver) -> Result<Vec<Sweep>, PointError> {
    let zeros = vec![0.0; spec.bounds.len()];
    spec.scenes
        .iter()
        .map(|s| load_point(spec, s, &zeros, 1, resolver).map(|(sweep, _)| sweep))
        .collect()
}

/// Keeps only the scene whose file stem is `stem`; false when the spec has no such scene.
pub fn retain_scene(spec: &mut Spec, stem: &str) -> bool {
    spec.scenes
        .retain(|s| std::path::Path::new(s).file_stem().is_some_and(|f| f == stem));
    !spec.scenes.is_empty()
}

/// Runs [`super::validate`] under the spec's `budget.max_minutes`: `elapsed_s()` is the caller's
/// clock (seconds since the start), asked before every round; `progress` gets a line at most
/// every 5 s. Returns the validation, the wall time [s] and the episodes run ahead.
pub fn validate_with_budget(
    spec: &Spec,
    scene_sweeps: &[Sweep],
    pool: &rayon::ThreadPool,
    elapsed_s: &dyn Fn() -> f64,
    progress: &mut dyn FnMut(&str),
) -> (Validation, f64, RunAhead) {
    let mut last_line_s = elapsed_s();
    let deadline_s = spec.budget.max_minutes.map(|m| m * 60.0);
    let (v, ahead) = super::validate(spec, scene_sweeps, pool, |episodes| {
        let elapsed = elapsed_s();
        if elapsed - last_line_s >= PROGRESS_EVERY_S {
            last_line_s = elapsed;
            progress(&format!(
                "progress: {episodes} episodes in {elapsed:.0} s ({:.1} episodes/s)",
                episodes as f64 / elapsed.max(1e-9)
            ));
        }
        deadline_s.is_none_or(|d| elapsed < d)
    });
    (v, elapsed_s(), ahead)
}

/// The episode to replay for the worst point: its first failure (unit and the car's values), or
/// unit 0 at the point itself. `results_dir` is the folder of its manifest, `replay_dir` where
/// the replay would write.
pub fn worst_replay(v: &Validation, results_dir: &str, replay_dir: &str) -> WorstReplay {
    let worst = &v.points[v.worst];
    let (unit, values) = worst.first_failure.clone().unwrap_or_else(|| (0, worst.values.clone()));
    WorstReplay {
        unit,
        values,
        command: format!("driftsweep replay {results_dir} --unit {unit} --render --out {replay_dir}"),
    }
}
