//! The Monte-Carlo sweep (engine.md §5): sweep files, grid expansion into cells, units of work
//! (unit u = cell·R + replicate), common-random-number seeding, and the parallel runner. It reads
//! no files: the CLI hands it file texts through a resolver.
//!
//! - `spec.rs`: [`SweepSpec`], the typed sweep file (TOML in, TOML out), shape checks.
//! - `mod.rs` (here): [`Sweep::from_toml`] and [`Sweep::from_spec`] check the values (in
//!   `Sweep::build` and its steps) and read the referenced files; the cell numbering (decoded
//!   in [`Sweep::cell`]).
//! - `axis.rs`: the kinds of axis and the expansion of an axis into values.
//! - `runner.rs`: one unit, batches of units on a rayon pool (the only user of rayon).
//!
//! Determinism: episode seeds derive from (master seed, replicate) only, results are collected
//! in unit order whatever the thread count, and every reduction runs serially in unit order.

mod axis;
mod pipeline;
mod runner;
pub mod scenario_runs;
pub mod spec;

pub use axis::{Axis, AxisKind};
pub use pipeline::{with_pipeline, Pipeline, RunAhead, UnitKey};
pub use runner::*;
pub use spec::{AxisRange, AxisSpec, AxisValues, StatisticsSpec, SweepSpec};

use crate::episode::{self, EpisodeConfig, PlanningMode};
use crate::error::{Classify, ErrorClass};
use crate::failure::FailureRule;
use crate::metrics::LyapunovSettings;
use crate::profile::Profile;
use crate::road::Road;
use crate::scenario::Family;
use crate::scene::Scene;
use crate::sensors::{Estimator, SensorModel};
use scenario_runs::{ControlCache, SceneEntry};
use spec::{ranges, Ctx};

/// Largest number of units a sweep may have without `--force`.
pub const MAX_UNITS_WITHOUT_FORCE: u64 = 10_000_000;

/// Statistics settings of a sweep (engine.md §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatsSettings {
    /// Largest acceptable failure rate (the stability-limit contour).
    pub p_max: f64,
    /// 1 − confidence of the intervals.
    pub alpha: f64,
    pub lyapunov: LyapunovSettings,
}

/// A scene of a sweep with the path it was given as.
#[derive(Debug, Clone)]
pub struct SweepScene {
    pub path: String,
    /// The scene; for a family, the scenario of replicate 0 without scene axes (its name is
    /// the family's; units draw their own, see `scenario_runs::unit_scene`).
    pub scene: Scene,
    road: Road,
    /// The scenario family of a `.toml` entry (None for a scene file).
    pub family: Option<Family>,
}

/// A validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    pub name: String,
    pub scenes: Vec<SweepScene>,
    pub profile: Profile,
    pub estimator: Estimator,
    pub mode: PlanningMode,
    pub replicates: u64,
    pub master_seed: u64,
    pub frame_limit: usize,
    /// The axes in file order; unspecified sensor parameters are 0.
    pub axes: Vec<Axis>,
    pub stats: StatsSettings,
    /// Full traces are kept for failed episodes whose replicate index is below this.
    pub trace_failures_below_replicate: u64,
    /// Units per chunk file (part of the run's identity for resume).
    pub chunk_units: u64,
    /// What counts as a failure (the `[failure]` table; defaults: the rule before it existed).
    pub failure: FailureRule,
    /// Hash of everything that determines the results (hex).
    pub hash: String,
    /// The specification it was built from (as written).
    pub spec: SweepSpec,
    /// Noise-free controls computed so far (sweeps with scenario families).
    pub controls: ControlCache,
    /// `truth`, `vehicle` and `sensors` (issue 13).
    pub truth: crate::vehicle::TruthSettings,
}

/// Errors in a sweep file or the files it references. Each names the file and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    #[error("sweep file {file}: {message}")]
    Parse { file: String, message: String },
    #[error("sweep file {file}: key `{key}`: {problem}")]
    Key { file: String, key: String, problem: String },
    #[error("sweep file {file}: {source_error}")]
    Referenced { file: String, source_error: String },
}

impl Classify for SweepError {
    /// Every sweep error is in a file the user gave (the sweep file or a file it refers to).
    fn class(&self) -> ErrorClass {
        ErrorClass::BadInput
    }
}

/// A file a sweep refers to that the resolver could not provide; the message names the path
/// and why (it becomes part of a [`SweepError`], so bad input).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ResolveError {
    pub message: String,
}

impl ResolveError {
    pub fn new(message: impl Into<String>) -> Self {
        ResolveError {
            message: message.into(),
        }
    }
}

impl From<String> for ResolveError {
    fn from(message: String) -> Self {
        ResolveError { message }
    }
}

impl From<std::io::Error> for ResolveError {
    fn from(e: std::io::Error) -> Self {
        ResolveError::new(e.to_string())
    }
}

/// Files a sweep refers to, resolved by the caller (relative to the sweep file).
pub trait Resolver {
    /// The text of the file `path` as written in the sweep file.
    fn read(&self, path: &str) -> Result<String, ResolveError>;
}

impl<F, E> Resolver for F
where
    F: Fn(&str) -> Result<String, E>,
    E: Into<ResolveError>,
{
    fn read(&self, path: &str) -> Result<String, ResolveError> {
        self(path).map_err(Into::into)
    }
}

/// FNV-1a over the bytes, two independent 64-bit lanes (a 128-bit content hash, not a
/// cryptographic one).
pub fn content_hash(parts: &[&str]) -> String {
    let mut a: u64 = 0xcbf2_9ce4_8422_2325;
    let mut b: u64 = 0x6c62_272e_07bb_0142;
    for part in parts {
        for &byte in part.as_bytes().iter().chain([0xffu8].iter()) {
            a = (a ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3);
            b = (b ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3).rotate_left(5);
        }
    }
    format!("{a:016x}{b:016x}")
}

impl Sweep {
    /// Parses and validates a sweep file: [`SweepSpec::from_toml`], then the checks of
    /// [`Sweep::from_spec`]. The hash covers the file's text as written.
    pub fn from_toml(text: &str, file: &str, resolver: &dyn Resolver) -> Result<Sweep, SweepError> {
        let spec = SweepSpec::from_toml(text, file)?;
        Self::build(spec, file, text, resolver)
    }

    /// Validates a sweep built in code; `file` names it in messages. The hash covers the spec's
    /// TOML text ([`SweepSpec::to_toml`], what a manifest records as the sweep text).
    /// The text is read back, so the sweep is exactly the one a manifest's text rebuilds.
    pub fn from_spec(spec: &SweepSpec, file: &str, resolver: &dyn Resolver) -> Result<Sweep, SweepError> {
        Self::from_toml(&spec.to_toml()?, file, resolver)
    }

    /// Checks every value of `spec` (in file order of the keys) and reads the referenced files
    /// through `resolver`; `text` is the sweep text the hash covers.
    fn build(spec: SweepSpec, file: &str, text: &str, resolver: &dyn Resolver) -> Result<Sweep, SweepError> {
        let ctx = Ctx { file };
        check_name(&ctx, &spec.name)?;
        let mut hashed: Vec<String> = vec![text.to_string()];
        let scenes = read_scenes(&ctx, &spec.scenes, resolver, &mut hashed)?;
        let profile = read_profile(
            &ctx,
            spec.profile.as_deref().unwrap_or(crate::profile::DEFAULT_PROFILE),
            resolver,
        )?;
        hashed.push(profile.to_toml());
        let estimator = named(
            &ctx,
            "estimator",
            &spec.estimator,
            Estimator::PlannedPlusNoise,
            &Estimator::ALL,
            |e| e.name(),
        )?;
        let mode = named(&ctx, "mode", &spec.mode, PlanningMode::Local, &PlanningMode::ALL, |m| {
            m.name()
        })?;
        let int = |key: &str, given: Option<u64>, range, default: u64| match given {
            Some(i) => ctx.in_range(key, i64::try_from(i).unwrap_or(i64::MAX), range),
            None => Ok(default),
        };
        let replicates = int("replicates", Some(spec.replicates), ranges::REPLICATES, 0)?;
        let master_seed = int("master_seed", spec.master_seed, ranges::MASTER_SEED, 0)?;
        let frame_limit = int(
            "frame_limit",
            spec.frame_limit,
            ranges::FRAME_LIMIT,
            episode::DEFAULT_FRAME_LIMIT as u64,
        )? as usize;
        let trace_failures_below_replicate = int(
            "trace_failures_below_replicate",
            spec.trace_failures_below_replicate,
            ranges::TRACE_FAILURES_BELOW_REPLICATE,
            1,
        )?;
        let chunk_units = int("chunk_units", spec.chunk_units, ranges::CHUNK_UNITS, 64)?;
        let axes = spec
            .axes
            .iter()
            .map(|a| Axis::from_spec(&ctx, &a.key, &a.values))
            .collect::<Result<Vec<_>, _>>()?;
        let families: Vec<&Family> = scenes.iter().filter_map(|(_, e)| e.family()).collect();
        scenario_runs::check_axes(&families, &axes).map_err(|e| match e {
            scenario_runs::AxisCheckError::NoFamily { key, problem } => ctx.key(&format!("axes.{key}"), problem),
            scenario_runs::AxisCheckError::Family(e) => ctx.referenced(e.to_string()),
        })?;
        let stats = check_statistics(&ctx, spec.statistics.as_ref(), profile.hyper.dt)?;
        let read = |path: &str| resolver.read(path).map_err(|e| e.message);
        let (truth, texts) = crate::vehicle::TruthSettings::from_keys(
            spec.truth.as_deref(),
            spec.vehicle.as_deref(),
            spec.sensors.as_deref(),
            &read,
            profile.hyper.dt,
        )
        .map_err(|(key, problem)| ctx.key(&key, problem))?;
        if estimator == Estimator::Accelerometer && !truth.tracked {
            return Err(ctx.key(
                "estimator",
                "accelerometer runs on sensor samples: it needs truth = \"tracked\"",
            ));
        }
        hashed.extend(texts);
        let scenes = build_roads(&ctx, scenes, &profile, master_seed)?;
        let failure = FailureRule::from_toml(spec.failure.clone().map(toml::Value::Table).as_ref())
            .map_err(|e| ctx.key(&format!("failure.{}", e.key), e.problem))?;
        let refs: Vec<&str> = hashed.iter().map(String::as_str).collect();
        let hash = content_hash(&refs);
        Ok(Sweep {
            name: spec.name.clone(),
            scenes,
            profile,
            estimator,
            mode,
            replicates,
            master_seed,
            frame_limit,
            axes,
            stats,
            trace_failures_below_replicate,
            chunk_units,
            failure,
            hash,
            spec,
            controls: ControlCache::default(),
            truth,
        })
    }
}

fn check_name(ctx: &Ctx<'_>, name: &str) -> Result<(), SweepError> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(ctx.key(
            "name",
            format!("must be non-empty letters, digits, '_' or '-', got \"{name}\""),
        ));
    }
    Ok(())
}

/// Reads and parses the scene files and scenario families (`.toml`); their texts go into the
/// hash.
fn read_scenes(
    ctx: &Ctx<'_>,
    paths: &[String],
    resolver: &dyn Resolver,
    hashed: &mut Vec<String>,
) -> Result<Vec<(String, SceneEntry)>, SweepError> {
    if paths.is_empty() {
        return Err(ctx.key("scenes", "give at least one scene file"));
    }
    let mut scenes = Vec::new();
    for (i, path) in paths.iter().enumerate() {
        let scene_text = resolver
            .read(path)
            .map_err(|e| ctx.key(&format!("scenes[{i}]"), e.message))?;
        let scene = scenario_runs::load_entry(&scene_text, path).map_err(|e| ctx.referenced(e.to_string()))?;
        hashed.push(scene_text);
        scenes.push((path.clone(), scene));
    }
    Ok(scenes)
}

/// A preset name or a profile file read through the resolver.
fn read_profile(ctx: &Ctx<'_>, name: &str, resolver: &dyn Resolver) -> Result<Profile, SweepError> {
    if let Some(p) = Profile::preset(name) {
        return Ok(p);
    }
    let text = resolver.read(name).map_err(|e| {
        ctx.key(
            "profile",
            format!("neither a preset (reference, clean) nor a readable file: {e}"),
        )
    })?;
    Profile::from_toml(&text, name).map_err(|e| ctx.referenced(e.to_string()))
}

/// One of a list of named values (estimator, planning mode), or the default when not given.
fn named<T: Copy>(
    ctx: &Ctx<'_>,
    key: &str,
    given: &Option<String>,
    default: T,
    all: &[T],
    name: impl Fn(T) -> &'static str,
) -> Result<T, SweepError> {
    let Some(given) = given else { return Ok(default) };
    all.iter().copied().find(|&x| name(x) == given).ok_or_else(|| {
        let accepted: Vec<&str> = all.iter().map(|&x| name(x)).collect();
        ctx.key(key, format!("unknown \"{given}\"; accepted: {}", accepted.join(", ")))
    })
}

/// The `[statistics]` values (durations in frames of the profile's `dt` [s]).
fn check_statistics(ctx: &Ctx<'_>, spec: Option<&StatisticsSpec>, dt_s: f64) -> Result<StatsSettings, SweepError> {
    let mut stats = StatsSettings {
        p_max: 0.05,
        alpha: 0.05,
        lyapunov: LyapunovSettings::default(),
    };
    let Some(spec) = spec else { return Ok(stats) };
    let check = |k: &str, x: Option<f64>, ok: &dyn Fn(f64) -> bool, range: &str| -> Result<Option<f64>, SweepError> {
        let key = format!("statistics.{k}");
        match x {
            Some(x) if !x.is_finite() => Err(ctx.key(&key, format!("must be a finite number, got {x}"))),
            Some(x) if !ok(x) => Err(ctx.key(&key, format!("must be in {range}, got {x}"))),
            other => Ok(other),
        }
    };
    if let Some(x) = check("p_max", spec.p_max, &|x| x > 0.0 && x < 1.0, "(0, 1)")? {
        stats.p_max = x;
    }
    if let Some(x) = check("confidence", spec.confidence, &|x| x > 0.5 && x < 1.0, "(0.5, 1)")? {
        stats.alpha = 1.0 - x;
    }
    let heading = check(
        "heading_scale",
        spec.heading_scale,
        &|x| x > 0.0 && x <= 100.0,
        "(0, 100] m/rad",
    )?;
    if let Some(x) = heading {
        stats.lyapunov.heading_scale = x;
    }
    if let Some(x) = check("hold_s", spec.hold_s, &|x| x > 0.0 && x <= 1000.0, "(0, 1000] s")? {
        stats.lyapunov.hold_frames = (x / dt_s).round() as usize;
    }
    let keeping = check(
        "min_lane_keeping_s",
        spec.min_lane_keeping_s,
        &|x| (0.0..=1000.0).contains(&x),
        "[0, 1000] s",
    )?;
    if let Some(x) = keeping {
        stats.lyapunov.min_lane_keeping_frames = (x / dt_s).round() as usize;
    }
    Ok(stats)
}

/// Builds each scene's road with the profile's projection and waypoint filter (for a family,
/// the road of replicate 0's scenario).
fn build_roads(
    ctx: &Ctx<'_>,
    scenes: Vec<(String, SceneEntry)>,
    profile: &Profile,
    master_seed: u64,
) -> Result<Vec<SweepScene>, SweepError> {
    let sw = &profile.switches;
    scenes
        .into_iter()
        .enumerate()
        .map(|(i, (path, entry))| {
            let referenced = |e: String| ctx.referenced(format!("scene {path}: {e}"));
            let (scene, family) = entry
                .nominal(master_seed, i, profile.hyper.maxt)
                .map_err(|e| referenced(e.to_string()))?;
            let road = scene
                .road(sw.projection, sw.waypoint_filter)
                .map_err(|e| referenced(e.to_string()))?;
            Ok(SweepScene {
                path,
                scene,
                road,
                family,
            })
        })
        .collect()
}

impl Sweep {
    /// Number of cells: scenes × the product of the axis lengths.
    pub fn cells(&self) -> u64 {
        self.axes
            .iter()
            .fold(self.scenes.len() as u64, |n, a| n.saturating_mul(a.values.len() as u64))
    }

    /// Number of units: cells × replicates.
    pub fn units(&self) -> u64 {
        self.cells().saturating_mul(self.replicates)
    }

    /// The cell numbering, decoded: the cell's scene and the index of its value on each axis
    /// (mixed radix: scene outermost, then the axes in file order, the last axis fastest).
    pub fn cell_indices(&self, cell: u64) -> (usize, Vec<usize>) {
        let mut rest = cell;
        let mut idx = vec![0; self.axes.len()];
        for (i, axis) in self.axes.iter().enumerate().rev() {
            let n = axis.values.len() as u64;
            idx[i] = (rest % n) as usize;
            rest /= n;
        }
        (rest as usize, idx)
    }

    /// The cell numbering, encoded: the cell of `scene` with axis value indices `idx` (the
    /// inverse of [`Sweep::cell_indices`]).
    pub fn cell_number(&self, scene: usize, idx: &[usize]) -> u64 {
        self.axes
            .iter()
            .zip(idx)
            .fold(scene as u64, |c, (a, &i)| c * a.values.len() as u64 + i as u64)
    }

    /// The cell's scene index, axis values and sensor model.
    pub fn cell(&self, cell: u64) -> CellParams {
        let (scene, idx) = self.cell_indices(cell);
        let values: Vec<f64> = self.axes.iter().zip(&idx).map(|(a, &i)| a.values[i]).collect();
        let (sensors, truth) = if self.truth == crate::vehicle::TruthSettings::executed()
            && !self.axes.iter().any(|a| matches!(a.kind, AxisKind::Sensor(_)))
        {
            // Today's path, bit for bit: the per-frame model from zero.
            let mut sensors = SensorModel::default();
            for (axis, &v) in self.axes.iter().zip(&values) {
                axis.kind.apply(&mut sensors, v);
            }
            (sensors, crate::vehicle::Truth::Executed)
        } else {
            let mut dotted = Vec::new();
            let mut frame = Vec::new();
            for (axis, &v) in self.axes.iter().zip(&values) {
                match axis.kind {
                    AxisKind::Sensor(i) => dotted.push((i as usize, v)),
                    AxisKind::Scenario(_) => {}
                    kind => frame.push((kind.name(), v)),
                }
            }
            self.truth.cell(&dotted, &frame, self.profile.hyper.dt)
        };
        CellParams {
            cell,
            scene,
            values,
            sensors,
            truth,
        }
    }

    /// The cell and replicate of unit `u`.
    pub fn unit(&self, unit: u64) -> (u64, u64) {
        (unit / self.replicates, unit % self.replicates)
    }

    /// The episode settings of the sweep.
    pub fn episode_config(&self, collect_candidates: bool) -> EpisodeConfig {
        EpisodeConfig {
            mode: self.mode,
            estimator: self.estimator,
            frame_limit: self.frame_limit,
            collect_candidates,
            off_road: self.failure.off_road,
        }
    }

    /// The road of scene `i` (built with the profile's projection and filter).
    pub fn road(&self, scene: usize) -> &Road {
        &self.scenes[scene].road
    }
}

/// The parameters of one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellParams {
    pub cell: u64,
    pub scene: usize,
    /// Axis values in the sweep's axis order.
    pub values: Vec<f64>,
    pub sensors: SensorModel,
    /// The cell's truth (its datasheet sensors after the axes, under the tracked truth).
    pub truth: crate::vehicle::Truth,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolver(path: &str) -> Result<String, std::io::Error> {
        std::fs::read_to_string(format!("{}/sweeps/{path}", env!("CARGO_MANIFEST_DIR")))
    }

    const BASE: &str = r#"
name = "t"
scenes = ["scenes/two_lanes.json"]
replicates = 3
[axes]
yaw_rate_offset = { start = 0.0, stop = 0.1, step = 0.05 }
speed_offset = [-1.0, -0.1]
"#;

    #[test]
    fn cells_follow_the_file_order_and_units_the_replicates() {
        let s = Sweep::from_toml(BASE, "t.toml", &resolver).expect("valid");
        assert_eq!((s.cells(), s.units()), (6, 18));
        assert_eq!(s.axes[0].kind, AxisKind::YawRateOffset);
        assert_eq!(s.axes[0].values.len(), 3);
        let c = s.cell(1);
        assert_eq!(c.values, vec![0.0, -0.1]);
        assert_eq!(c.sensors.speed.offset, -0.1);
        assert_eq!(s.unit(7), (2, 1));
        let n = Sweep::from_toml(&BASE.replace("step = 0.05", "n = 5"), "t.toml", &resolver).expect("valid");
        assert_eq!(n.axes[0].values, vec![0.0, 0.025, 0.05, 0.075, 0.1]);
    }

    #[test]
    fn bad_sweep_files_name_the_key_and_the_range() {
        let cases = [
            (BASE.replace("replicates = 3", "replicates = 3\ncolour = 1"), "`colour`"),
            (
                BASE.replace("speed_offset = [-1.0, -0.1]", "speed_offset = []"),
                "empty",
            ),
            (
                BASE.replace("speed_offset = [-1.0, -0.1]", "speed_sigma = [-0.1]"),
                "[0, 50] m/s",
            ),
            (BASE.replace("step = 0.05", "step = 0"), "non-zero"),
            (BASE.replace("speed_offset", "speed_offst"), "unknown axis"),
            (BASE.replace("replicates = 3", "replicates = 0"), "[1, 1000000]"),
            (BASE.replace("two_lanes", "nope"), "scenes[0]"),
        ];
        for (text, needle) in cases {
            let e = Sweep::from_toml(&text, "t.toml", &resolver)
                .expect_err("invalid")
                .to_string();
            assert!(e.contains("t.toml") && e.contains(needle), "{needle}: {e}");
        }
    }

    #[test]
    fn truth_vehicle_sensors_and_dotted_axes_issue13() {
        let text = "name = \"t\"\nscenes = [\"scenes/two_lanes.json\"]\nreplicates = 3\ntruth = \"tracked\"\n\
                    vehicle = \"vehicles/midsize.toml\"\nsensors = \"sensors/automotive_esc.toml\"\n\
                    [axes]\nspeed_offset = [-1.0, -0.1]\n\"gyro.turn_on_bias_deg_s\" = [0.5, 5.0]\n";
        let s = Sweep::from_toml(text, "t.toml", &resolver).expect("valid");
        assert_eq!(s.cells(), 4);
        let c = s.cell(3);
        let crate::vehicle::Truth::Tracked(setup) = c.truth else {
            panic!("tracked")
        };
        assert!((setup.sensors.gyro.bias - 5.0_f64.to_radians()).abs() < 1e-15);
        assert_eq!(setup.sensors.wheel_speed.bias, -0.1, "speed_offset = -0.1 of this cell");
        let cases = [
            (
                BASE.replace("replicates = 3", "replicates = 3\ntruth = \"sideways\""),
                "`truth`",
            ),
            (
                BASE.replace("replicates = 3", "replicates = 3\nvehicle = \"vehicles/midsize.toml\""),
                "`vehicle`",
            ),
            (
                BASE.replace("replicates = 3", "replicates = 3\nsensors = \"nope.toml\""),
                "`sensors`",
            ),
            (BASE.replace("speed_offset", "\"gyro.colour\""), "unknown axis"),
            (
                BASE.replace(
                    "speed_offset = [-1.0, -0.1]",
                    "\"gyro.noise_density_deg_s_rthz\" = [-1.0]",
                ),
                "[0.0, 286.0]",
            ),
            (
                BASE.replace("replicates = 3", "replicates = 3\nestimator = \"accelerometer\""),
                "tracked",
            ),
        ];
        for (text, needle) in cases {
            let e = Sweep::from_toml(&text, "t.toml", &resolver)
                .expect_err(needle)
                .to_string();
            assert!(e.contains("t.toml") && e.contains(needle), "{needle}: {e}");
        }
    }

    #[test]
    fn unknown_mode_or_estimator_names_every_accepted_one() {
        for (key, all) in [
            ("mode", PlanningMode::ALL.map(PlanningMode::name).to_vec()),
            ("estimator", Estimator::ALL.map(Estimator::name).to_vec()),
        ] {
            let text = BASE.replace("replicates = 3", &format!("replicates = 3\n{key} = \"sideways\""));
            let e = Sweep::from_toml(&text, "t.toml", &resolver)
                .expect_err("unknown name")
                .to_string();
            assert!(e.contains(&format!("accepted: {}", all.join(", "))), "{key}: {e}");
            for name in all {
                // The accelerometer estimator runs on sensor samples: it needs the tracked truth.
                let truth = if name == "accelerometer" {
                    "\ntruth = \"tracked\""
                } else {
                    ""
                };
                let text = BASE.replace("replicates = 3", &format!("replicates = 3\n{key} = \"{name}\"{truth}"));
                assert!(Sweep::from_toml(&text, "t.toml", &resolver).is_ok(), "{key} = {name}");
            }
        }
    }

    #[test]
    fn the_reader_and_serde_agree_and_the_spec_round_trips_through_toml() {
        for file in ["smoke.toml", "paper.toml", "paper_clean.toml", "nightly.toml"] {
            let text = resolver(file).expect("bundled sweep");
            let spec = SweepSpec::from_toml(&text, file).expect("valid");
            let by_serde: SweepSpec = toml::from_str(&text).expect("serde reads it too");
            assert_eq!(spec, by_serde, "{file}");
            let written = spec.to_toml().expect("toml");
            let again = SweepSpec::from_toml(&written, file).expect("re-read");
            assert_eq!(again, spec, "{file}: {written}");
        }
        let built = Sweep::from_toml(BASE, "t.toml", &resolver).expect("valid");
        let from_spec = Sweep::from_spec(&built.spec, "t.toml", &resolver).expect("valid");
        assert_eq!((from_spec.cells(), &from_spec.axes), (built.cells(), &built.axes));
    }

    #[test]
    fn the_accepted_keys_are_the_spec_fields_in_documentation_order() {
        assert_eq!(
            spec::top_keys().join(", "),
            "name, scenes, profile, estimator, mode, replicates, master_seed, frame_limit, axes, \
             statistics, trace_failures_below_replicate, chunk_units, truth, vehicle, sensors, failure"
        );
        assert_eq!(
            spec::statistics_keys().join(", "),
            "p_max, confidence, heading_scale, hold_s, min_lane_keeping_s"
        );
    }

    #[test]
    fn a_spec_built_in_code_gets_the_same_value_checks_as_a_file() {
        let mut spec = SweepSpec::from_toml(BASE, "t.toml").expect("valid");
        spec.replicates = 0;
        let e = Sweep::from_spec(&spec, "t", &resolver)
            .expect_err("0 replicates")
            .to_string();
        assert!(
            e.contains("`replicates`: must be an integer in [1, 1000000], got 0"),
            "{e}"
        );
        spec.replicates = 1;
        spec.axes[1].values = AxisValues::List(vec![f64::NAN]);
        let e = Sweep::from_spec(&spec, "t", &resolver).expect_err("NaN").to_string();
        assert!(
            e.contains("`axes.speed_offset[0]`: must be a finite number, got NaN"),
            "{e}"
        );
    }

    #[test]
    fn a_dotted_axis_is_one_key_and_survives_the_round_trip() {
        let text = BASE.replace("[axes]\n", "[axes]\nroad.radius_m = [100.0, 200.0]\n");
        let spec = SweepSpec::from_toml(&text, "t.toml").expect("shape is fine");
        assert_eq!(spec.axes[0].key, "road.radius_m");
        let again = SweepSpec::from_toml(&spec.to_toml().expect("toml"), "t.toml").expect("re-read");
        assert_eq!(again, spec);
        let e = Sweep::from_spec(&spec, "t.toml", &resolver)
            .expect_err("no such axis yet")
            .to_string();
        assert!(
            e.contains("`axes.road.radius_m`: unknown axis; accepted: speed_offset"),
            "{e}"
        );
    }

    #[test]
    fn the_cell_numbering_encodes_and_decodes_in_one_place() {
        let s = Sweep::from_toml(BASE, "t.toml", &resolver).expect("valid");
        for cell in 0..s.cells() {
            let (scene, idx) = s.cell_indices(cell);
            assert_eq!(s.cell_number(scene, &idx), cell);
        }
        assert_eq!(s.cell_indices(5), (0, vec![2, 1]));
    }

    #[test]
    fn the_hash_changes_with_any_input() {
        assert_ne!(content_hash(&["a", "b"]), content_hash(&["ab"]));
        assert_eq!(content_hash(&["x"]), content_hash(&["x"]));
    }
}
