//! Scenario families in a sweep (issue 12): the scene of each unit, the paired noise-free
//! control of each (family, replicate, scene-axis values), and the `scenario_*`, control and
//! sensor-attributable columns. Everything here is added only when a sweep has a family, so
//! sweeps of published scenes keep their tables byte for byte.
//!
//! Seeding: the scenario of replicate r of the scene at index i is drawn from
//! `scenario::scenario_rng(master seed, r, i)`, whatever the cell; scene axes (`road.radius`)
//! override the drawn values after every draw, so the other parameters stay the same.
//!
//! Controls: the episode of the same scene with every sensor error zero (same profile,
//! estimator, mode, frame limit). A control that fails makes that replicate
//! `infeasible_scenario` in every cell of the same scene-axis values. Each process computes
//! each control once, on first use (a shard recomputes the controls of the replicates it runs:
//! at most one extra episode per (family, replicate, scene-axis values)).

use crate::episode::{self, EpisodeConfig, EpisodeSeed, Outcome};
use crate::error::{Classify, ErrorClass};
use crate::failure::FailureRule;
use crate::road::Road;
use crate::scenario::{column_name, scenario_rng, Family, Generated, ScenarioAxis, ScenarioError};
use crate::scene::{Scene, SceneError};
use crate::sweep::{AxisKind, CellParams, Sweep};
use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// The scene a unit drives: the sweep's own for a scene file, a drawn one for a family.
#[derive(Debug, Clone)]
pub struct UnitScene<'a> {
    pub scene: Cow<'a, Scene>,
    pub road: Cow<'a, Road>,
    /// The drawn scenario (None for a scene file).
    pub generated: Option<Generated>,
}

/// The scene-axis values of a cell, in the sweep's axis order.
pub fn overrides(sweep: &Sweep, params: &CellParams) -> Vec<(ScenarioAxis, f64)> {
    sweep
        .axes
        .iter()
        .zip(&params.values)
        .filter_map(|(a, &v)| match a.kind {
            AxisKind::Scenario(s) => Some((s, v)),
            _ => None,
        })
        .collect()
}

/// The scene of replicate `replicate` in the cell `params`.
pub fn unit_scene<'a>(
    sweep: &'a Sweep,
    params: &CellParams,
    replicate: u64,
) -> Result<UnitScene<'a>, ScenarioRunError> {
    let entry = &sweep.scenes[params.scene];
    let Some(family) = &entry.family else {
        return Ok(UnitScene {
            scene: Cow::Borrowed(&entry.scene),
            road: Cow::Borrowed(sweep.road(params.scene)),
            generated: None,
        });
    };
    let mut rng = scenario_rng(sweep.master_seed, replicate, params.scene);
    let generated = family.generate(&mut rng, &overrides(sweep, params), sweep.profile.hyper.maxt)?;
    let sw = &sweep.profile.switches;
    let road = generated
        .scene
        .road(sw.projection, sw.waypoint_filter)
        .map_err(|error| ScenarioRunError::Road {
            family: family.name.clone(),
            error,
        })?;
    Ok(UnitScene {
        scene: Cow::Owned(generated.scene.clone()),
        road: Cow::Owned(road),
        generated: Some(generated),
    })
}

/// True when the sweep has at least one family (the scenario columns and controls exist).
pub fn has_families(sweep: &Sweep) -> bool {
    sweep.scenes.iter().any(|s| s.family.is_some())
}

/// Identity of a control: scene index, replicate (0 for a scene file: it never changes) and
/// the bits of the cell's scene-axis values.
type ControlKey = (usize, u64, Vec<u64>);

/// The controls computed so far in this process, each once (shared by clones of the sweep).
#[derive(Debug, Clone, Default)]
pub struct ControlCache(Arc<Mutex<HashMap<ControlKey, Arc<OnceLock<Outcome>>>>>);

/// The outcome of the noise-free control of replicate `replicate` in the cell `params`.
pub fn control_outcome(sweep: &Sweep, params: &CellParams, replicate: u64) -> Outcome {
    let is_family = sweep.scenes[params.scene].family.is_some();
    let key: ControlKey = (
        params.scene,
        if is_family { replicate } else { 0 },
        overrides(sweep, params).iter().map(|(_, v)| v.to_bits()).collect(),
    );
    let slot = {
        let mut map = match sweep.controls.0.lock() {
            Ok(m) => m,
            Err(poisoned) => poisoned.into_inner(),
        };
        map.entry(key).or_default().clone()
    };
    *slot.get_or_init(|| run_control(sweep, params, replicate))
}

fn run_control(sweep: &Sweep, params: &CellParams, replicate: u64) -> Outcome {
    let Ok(unit) = unit_scene(sweep, params, replicate) else {
        return Outcome::Error;
    };
    let config = EpisodeConfig {
        collect_candidates: false,
        ..sweep.episode_config(false)
    };
    let seed = EpisodeSeed {
        master: sweep.master_seed,
        replicate,
    };
    // The sweep's truth model with ideal sensors: the same vehicle and controller, zero error.
    let ideal = crate::vehicle::TruthSettings {
        sensors: None,
        ..sweep.truth
    };
    let (sensors, truth) = ideal.cell(&[], &[], sweep.profile.hyper.dt);
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        episode::run_with_truth(&unit.scene, &sweep.profile, &sensors, &config, seed, &truth)
    }));
    match run {
        Ok(Ok(ep)) => ep.outcome,
        _ => Outcome::Error,
    }
}

/// A control that failed under the sweep's failure rule (`rule`; its lane-departure setting
/// is not applied to controls): the replicate's scenario is infeasible without any sensor error.
pub fn is_infeasible(rule: &FailureRule, control: Outcome) -> bool {
    control.is_failure(rule)
}

/// The `scenario_*` column names of a sweep: every drawn parameter of every family, in scene
/// order then parameter order, each name once.
pub fn scenario_columns(sweep: &Sweep) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for f in sweep.scenes.iter().filter_map(|s| s.family.as_ref()) {
        for p in f.params.iter().filter(|p| p.param.is_random()) {
            let c = column_name(&p.path);
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

/// The values of the `scenario_*` columns for one unit (NaN where its scene has no such
/// parameter).
pub fn scenario_values(columns: &[String], family: Option<&Family>, generated: Option<&Generated>) -> Vec<f64> {
    let mut out = vec![f64::NAN; columns.len()];
    if let (Some(f), Some(g)) = (family, generated) {
        for (p, &v) in f.params.iter().zip(&g.values) {
            if let Some(i) = columns.iter().position(|c| *c == column_name(&p.path)) {
                out[i] = v;
            }
        }
    }
    out
}

/// The control counts of one cell.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControlTally {
    /// Replicates whose control failed.
    pub infeasible: u64,
    /// Replicates whose control succeeded.
    pub feasible: u64,
    /// Failures of the cell among the feasible replicates (sensor-attributable).
    pub sensor_failures: u64,
    /// `[failure] infeasible_scenario = true`: an infeasible replicate counts as a failure of
    /// the sensor-attributable rate too (default false: it is left out of that rate).
    pub infeasible_counts: bool,
}

impl ControlTally {
    pub fn add(&mut self, failure: bool, infeasible: bool) {
        if infeasible {
            self.infeasible += 1;
        } else {
            self.feasible += 1;
            self.sensor_failures += failure as u64;
        }
    }
}

/// One entry of a sweep's `scenes` list: a scene file (`.json`) or a family (`.toml`).
/// Why the scene of a sweep entry or of a unit cannot be built. Bad input: the scene or
/// family file (or its ranges) is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioRunError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The road of a drawn scenario does not build.
    #[error("scenario {family}: {error}")]
    Road {
        family: String,
        error: crate::road::RoadError,
    },
}

impl Classify for ScenarioRunError {
    fn class(&self) -> ErrorClass {
        ErrorClass::BadInput
    }
}

/// A scene axis of a sweep that no family can take ([`check_axes`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AxisCheckError {
    /// The sweep's key `axes.<key>` sets a parameter no family of the sweep has.
    #[error("key `axes.{key}`: {problem}")]
    NoFamily { key: String, problem: &'static str },
    /// A value the family file itself refuses.
    #[error(transparent)]
    Family(ScenarioError),
}

impl Classify for AxisCheckError {
    fn class(&self) -> ErrorClass {
        ErrorClass::BadInput
    }
}

#[derive(Debug, Clone)]
pub enum SceneEntry {
    Fixed(Scene),
    Family(Family),
}

/// Reads an entry of `scenes` by its extension: `.toml` is a scenario family, anything else a
/// scene file. The error is the file's own message (naming it and the key).
pub fn load_entry(text: &str, path: &str) -> Result<SceneEntry, ScenarioRunError> {
    if path.ends_with(".toml") {
        Ok(SceneEntry::Family(Family::from_toml(text, path)?))
    } else {
        Ok(SceneEntry::Fixed(Scene::from_json(text, path)?))
    }
}

impl SceneEntry {
    pub fn family(&self) -> Option<&Family> {
        match self {
            SceneEntry::Family(f) => Some(f),
            SceneEntry::Fixed(_) => None,
        }
    }

    /// The sweep's scene of this entry (for a family: replicate 0's scenario, no scene axes)
    /// and its family.
    pub fn nominal(
        self,
        master_seed: u64,
        index: usize,
        horizon_s: f64,
    ) -> Result<(Scene, Option<Family>), ScenarioError> {
        match self {
            SceneEntry::Fixed(scene) => Ok((scene, None)),
            SceneEntry::Family(f) => {
                let g = f.generate(&mut scenario_rng(master_seed, 0, index), &[], horizon_s)?;
                Ok((g.scene, Some(f)))
            }
        }
    }
}

/// Checks the scene axes of a sweep against its families: each must set a parameter of at
/// least one family, and every value must be valid there.
pub fn check_axes(families: &[&Family], axes: &[crate::sweep::Axis]) -> Result<(), AxisCheckError> {
    for a in axes {
        let AxisKind::Scenario(s) = a.kind else { continue };
        let users: Vec<&&Family> = families.iter().filter(|f| f.has_parameter(s)).collect();
        if users.is_empty() {
            return Err(AxisCheckError::NoFamily {
                key: s.name().to_string(),
                problem: if families.is_empty() {
                    "a scene parameter needs a scenario family (`scenarios/*.toml`) in `scenes`"
                } else {
                    "no scenario family of this sweep has this parameter"
                },
            });
        }
        for f in users {
            for &v in &a.values {
                f.with_override(s, v).map_err(AxisCheckError::Family)?;
            }
        }
    }
    Ok(())
}
