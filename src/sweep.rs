//! The Monte-Carlo sweep (engine.md §5): sweep files, grid expansion into cells, units of work
//! (unit u = cell·R + replicate), common-random-number seeding, and the parallel runner. This is
//! the only user of rayon. It reads no files: the CLI hands it file texts through a resolver.
//!
//! Determinism: episode seeds derive from (master seed, replicate) only, results are collected
//! in unit order whatever the thread count, and every reduction runs serially in unit order.

use crate::episode::{self, Episode, EpisodeConfig, EpisodeSeed, PlanningMode};
use crate::failure::FailureRule;
use crate::metrics::{episode_metrics, lyapunov, EpisodeMetrics, Lyapunov, LyapunovSettings};
use crate::profile::Profile;
use crate::road::Road;
use crate::scene::Scene;
use crate::sensors::{Estimator, SensorModel};
use rayon::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

/// Largest number of units a sweep may have without `--force`.
pub const MAX_UNITS_WITHOUT_FORCE: u64 = 10_000_000;

/// A sensor-error parameter that a sweep can vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    SpeedOffset,
    SpeedSigma,
    YawRateOffset,
    YawRateSigma,
    SpeedDriftQ,
    YawRateDriftQ,
    SpeedScaleError,
    YawRateScaleError,
}

impl AxisKind {
    pub const ALL: [AxisKind; 8] = [
        AxisKind::SpeedOffset,
        AxisKind::SpeedSigma,
        AxisKind::YawRateOffset,
        AxisKind::YawRateSigma,
        AxisKind::SpeedDriftQ,
        AxisKind::YawRateDriftQ,
        AxisKind::SpeedScaleError,
        AxisKind::YawRateScaleError,
    ];

    /// The key in sweep files and the column name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            AxisKind::SpeedOffset => "speed_offset",
            AxisKind::SpeedSigma => "speed_sigma",
            AxisKind::YawRateOffset => "yaw_rate_offset",
            AxisKind::YawRateSigma => "yaw_rate_sigma",
            AxisKind::SpeedDriftQ => "speed_drift_q",
            AxisKind::YawRateDriftQ => "yaw_rate_drift_q",
            AxisKind::SpeedScaleError => "speed_scale_error",
            AxisKind::YawRateScaleError => "yaw_rate_scale_error",
        }
    }

    /// Unit of the values, for labels.
    pub fn unit(self) -> &'static str {
        match self {
            AxisKind::SpeedOffset | AxisKind::SpeedSigma => "m/s",
            AxisKind::YawRateOffset | AxisKind::YawRateSigma => "rad/s",
            AxisKind::SpeedDriftQ => "m/s/√s",
            AxisKind::YawRateDriftQ => "rad/s/√s",
            AxisKind::SpeedScaleError | AxisKind::YawRateScaleError => "1",
        }
    }

    /// True for yaw-rate axes (reports show deg/s too).
    pub fn is_yaw_rate(self) -> bool {
        matches!(
            self,
            AxisKind::YawRateOffset | AxisKind::YawRateSigma | AxisKind::YawRateDriftQ
        )
    }

    /// Accepted range (inclusive) and its description: of the sweep-file key, of `run`'s flag of
    /// the same name and of a spec's bound.
    pub fn range(self) -> (f64, f64, &'static str) {
        let (lo, hi, text) =
            crate::sensors::parameter_range(self.name()).unwrap_or((0.0, 0.0, "not a sensor parameter"));
        (lo, hi, text.strip_prefix("in ").unwrap_or(text))
    }

    fn from_name(name: &str) -> Option<AxisKind> {
        AxisKind::ALL.into_iter().find(|a| a.name() == name)
    }

    fn apply(self, model: &mut SensorModel, value: f64) {
        match self {
            AxisKind::SpeedOffset => model.speed.offset = value,
            AxisKind::SpeedSigma => model.speed.sigma = value,
            AxisKind::YawRateOffset => model.yaw_rate.offset = value,
            AxisKind::YawRateSigma => model.yaw_rate.sigma = value,
            AxisKind::SpeedDriftQ => model.speed.drift_q = value,
            AxisKind::YawRateDriftQ => model.yaw_rate.drift_q = value,
            AxisKind::SpeedScaleError => model.speed.scale_error = value,
            AxisKind::YawRateScaleError => model.yaw_rate.scale_error = value,
        }
    }
}

/// One swept axis and its values, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub kind: AxisKind,
    pub values: Vec<f64>,
}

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
    pub scene: Scene,
    road: Road,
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

/// Files a sweep refers to, resolved by the caller (relative to the sweep file).
pub trait Resolver {
    /// The text of the file `path` as written in the sweep file, or an error message.
    fn read(&self, path: &str) -> Result<String, String>;
}

impl<F: Fn(&str) -> Result<String, String>> Resolver for F {
    fn read(&self, path: &str) -> Result<String, String> {
        self(path)
    }
}

const TOP_KEYS: &[&str] = &[
    "name",
    "scenes",
    "profile",
    "estimator",
    "mode",
    "replicates",
    "master_seed",
    "frame_limit",
    "axes",
    "statistics",
    "failure",
    "trace_failures_below_replicate",
    "chunk_units",
];
const STATS_KEYS: &[&str] = &["p_max", "confidence", "heading_scale", "hold_s", "min_lane_keeping_s"];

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

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn key(&self, key: &str, problem: impl Into<String>) -> SweepError {
        SweepError::Key {
            file: self.file.to_string(),
            key: key.to_string(),
            problem: problem.into(),
        }
    }

    fn number(&self, key: &str, v: &toml::Value) -> Result<f64, SweepError> {
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(self.key(key, format!("must be a number, got {}", other.type_str()))),
        };
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.key(key, format!("must be a finite number, got {x}")))
        }
    }

    fn integer(&self, key: &str, v: &toml::Value, lo: i64, hi: i64) -> Result<i64, SweepError> {
        match v {
            toml::Value::Integer(i) if (lo..=hi).contains(i) => Ok(*i),
            toml::Value::Integer(i) => Err(self.key(key, format!("must be an integer in [{lo}, {hi}], got {i}"))),
            other => Err(self.key(
                key,
                format!("must be an integer in [{lo}, {hi}], got {}", other.type_str()),
            )),
        }
    }

    fn string<'v>(&self, key: &str, v: &'v toml::Value) -> Result<&'v str, SweepError> {
        v.as_str()
            .ok_or_else(|| self.key(key, format!("must be a string, got {}", v.type_str())))
    }
}

/// Expands one axis specification: a list, `{start, stop, step}` or `{start, stop, n}`.
fn axis_values(ctx: &Ctx<'_>, key: &str, v: &toml::Value) -> Result<Vec<f64>, SweepError> {
    const MAX_VALUES: usize = 100_000;
    let values = match v {
        toml::Value::Array(items) => items
            .iter()
            .enumerate()
            .map(|(i, x)| ctx.number(&format!("{key}[{i}]"), x))
            .collect::<Result<Vec<_>, _>>()?,
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !["start", "stop", "step", "n"].contains(&k.as_str()) {
                    return Err(ctx.key(&format!("{key}.{k}"), "unknown key; accepted: start, stop, step, n"));
                }
            }
            let get = |k: &str| t.get(k).ok_or_else(|| ctx.key(&format!("{key}.{k}"), "missing"));
            let start = ctx.number(&format!("{key}.start"), get("start")?)?;
            let stop = ctx.number(&format!("{key}.stop"), get("stop")?)?;
            match (t.get("step"), t.get("n")) {
                (Some(step), None) => {
                    let step = ctx.number(&format!("{key}.step"), step)?;
                    if step == 0.0 || (stop - start) * step < 0.0 {
                        return Err(ctx.key(
                            &format!("{key}.step"),
                            format!("must be non-zero and point from start ({start}) to stop ({stop}), got {step}"),
                        ));
                    }
                    let count = ((stop - start) / step + 1e-9).floor() as usize + 1;
                    if count > MAX_VALUES {
                        return Err(ctx.key(key, format!("at most {MAX_VALUES} values, this range gives {count}")));
                    }
                    (0..count).map(|i| start + i as f64 * step).collect()
                }
                (None, Some(n)) => {
                    let n = ctx.integer(&format!("{key}.n"), n, 1, MAX_VALUES as i64)? as usize;
                    if n == 1 {
                        vec![start]
                    } else {
                        (0..n)
                            .map(|i| start + (stop - start) * i as f64 / (n - 1) as f64)
                            .collect()
                    }
                }
                _ => return Err(ctx.key(key, "give exactly one of `step` or `n` with `start` and `stop`")),
            }
        }
        other => {
            return Err(ctx.key(
                key,
                format!(
                    "must be a list of numbers or {{start, stop, step|n}}, got {}",
                    other.type_str()
                ),
            ))
        }
    };
    if values.is_empty() {
        return Err(ctx.key(key, "the axis is empty: give at least one value"));
    }
    // Generated grids are snapped to 12 significant digits, so that 0.1·3/4 is the double
    // nearest 0.075 (clean labels, and the same value a list would give).
    let values: Vec<f64> = values
        .into_iter()
        .map(|v| format!("{v:.11e}").parse().unwrap_or(v))
        .collect();
    // A value twice would make two cells of one setting (and compare by axis values ambiguous).
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]).then(a.cmp(&b)));
    for w in order.windows(2) {
        if values[w[0]] == values[w[1]] {
            return Err(ctx.key(
                key,
                format!(
                    "duplicate value {} (positions {} and {}); every value of an axis must be distinct",
                    values[w[0]], w[0], w[1]
                ),
            ));
        }
    }
    Ok(values)
}

impl Sweep {
    /// Parses and validates a sweep file. Scenes and profile files are read through `resolver`.
    pub fn from_toml(text: &str, file: &str, resolver: &dyn Resolver) -> Result<Sweep, SweepError> {
        let ctx = Ctx { file };
        if let Some(problem) = crate::scene::byte_order_mark_problem(text) {
            return Err(SweepError::Parse {
                file: file.to_string(),
                message: problem.to_string(),
            });
        }
        let table: toml::Table = toml::from_str(text).map_err(|e| SweepError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        for k in table.keys() {
            if !TOP_KEYS.contains(&k.as_str()) {
                return Err(ctx.key(k, format!("unknown key; accepted: {}", TOP_KEYS.join(", "))));
            }
        }
        let need = |k: &str| table.get(k).ok_or_else(|| ctx.key(k, "missing"));
        let name = ctx.string("name", need("name")?)?.to_string();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(ctx.key(
                "name",
                format!("must be non-empty letters, digits, '_' or '-', got \"{name}\""),
            ));
        }
        let scene_list = need("scenes")?
            .as_array()
            .ok_or_else(|| ctx.key("scenes", "must be a list of scene file paths"))?;
        if scene_list.is_empty() {
            return Err(ctx.key("scenes", "give at least one scene file"));
        }
        let mut scenes = Vec::new();
        let mut hashed: Vec<String> = vec![text.to_string()];
        for (i, v) in scene_list.iter().enumerate() {
            let path = ctx.string(&format!("scenes[{i}]"), v)?.to_string();
            let scene_text = resolver.read(&path).map_err(|e| ctx.key(&format!("scenes[{i}]"), e))?;
            let scene = Scene::from_json(&scene_text, &path).map_err(|e| SweepError::Referenced {
                file: file.to_string(),
                source_error: e.to_string(),
            })?;
            hashed.push(scene_text);
            scenes.push((path, scene));
        }
        let profile_name = table
            .get("profile")
            .map(|v| ctx.string("profile", v))
            .transpose()?
            .unwrap_or("clean");
        let profile = match Profile::preset(profile_name) {
            Some(p) => p,
            None => {
                let t = resolver.read(profile_name).map_err(|e| {
                    ctx.key(
                        "profile",
                        format!("neither a preset (reference, clean) nor a readable file: {e}"),
                    )
                })?;
                Profile::from_toml(&t, profile_name).map_err(|e| SweepError::Referenced {
                    file: file.to_string(),
                    source_error: e.to_string(),
                })?
            }
        };
        hashed.push(profile.to_toml());
        let estimator_name = table
            .get("estimator")
            .map(|v| ctx.string("estimator", v))
            .transpose()?
            .unwrap_or(Estimator::PlannedPlusNoise.name());
        let estimator = Estimator::from_name(estimator_name).ok_or_else(|| {
            let accepted: Vec<&str> = Estimator::ALL.iter().map(|e| e.name()).collect();
            ctx.key(
                "estimator",
                format!("unknown \"{estimator_name}\"; accepted: {}", accepted.join(", ")),
            )
        })?;
        let mode_name = table
            .get("mode")
            .map(|v| ctx.string("mode", v))
            .transpose()?
            .unwrap_or(PlanningMode::Local.name());
        let mode = PlanningMode::from_name(mode_name).ok_or_else(|| {
            let accepted: Vec<&str> = PlanningMode::ALL.iter().map(|m| m.name()).collect();
            ctx.key(
                "mode",
                format!("unknown \"{mode_name}\"; accepted: {}", accepted.join(", ")),
            )
        })?;
        let replicates = ctx.integer("replicates", need("replicates")?, 1, 1_000_000)? as u64;
        let master_seed = match table.get("master_seed") {
            Some(v) => ctx.integer("master_seed", v, 0, i64::MAX)? as u64,
            None => 0,
        };
        let frame_limit = match table.get("frame_limit") {
            Some(v) => ctx.integer("frame_limit", v, 1, episode::MAX_FRAME_LIMIT as i64)? as usize,
            None => episode::DEFAULT_FRAME_LIMIT,
        };
        let trace_failures_below_replicate = match table.get("trace_failures_below_replicate") {
            Some(v) => ctx.integer("trace_failures_below_replicate", v, 0, 1_000_000)? as u64,
            None => 1,
        };
        let chunk_units = match table.get("chunk_units") {
            Some(v) => ctx.integer("chunk_units", v, 1, 1_000_000)? as u64,
            None => 64,
        };
        let mut axes: Vec<Axis> = Vec::new();
        if let Some(a) = table.get("axes") {
            let a = a
                .as_table()
                .ok_or_else(|| ctx.key("axes", "must be a table of axis = values"))?;
            for (k, v) in a {
                let key = format!("axes.{k}");
                let kind = AxisKind::from_name(k).ok_or_else(|| {
                    ctx.key(
                        &key,
                        format!("unknown axis; accepted: {}", AxisKind::ALL.map(|a| a.name()).join(", ")),
                    )
                })?;
                let values = axis_values(&ctx, &key, v)?;
                let (lo, hi, range) = kind.range();
                if let Some(bad) = values.iter().find(|x| !(lo..=hi).contains(*x)) {
                    return Err(ctx.key(&key, format!("values must be in {range}, got {bad}")));
                }
                axes.push(Axis { kind, values });
            }
        }
        let mut stats = StatsSettings {
            p_max: 0.05,
            alpha: 0.05,
            lyapunov: LyapunovSettings::default(),
        };
        if let Some(s) = table.get("statistics") {
            let s = s.as_table().ok_or_else(|| ctx.key("statistics", "must be a table"))?;
            for (k, v) in s {
                let key = format!("statistics.{k}");
                let x = match k.as_str() {
                    known if STATS_KEYS.contains(&known) => ctx.number(&key, v)?,
                    _ => return Err(ctx.key(&key, format!("unknown key; accepted: {}", STATS_KEYS.join(", ")))),
                };
                let bad = |range: &str| ctx.key(&key, format!("must be in {range}, got {x}"));
                match k.as_str() {
                    "p_max" if x > 0.0 && x < 1.0 => stats.p_max = x,
                    "p_max" => return Err(bad("(0, 1)")),
                    "confidence" if x > 0.5 && x < 1.0 => stats.alpha = 1.0 - x,
                    "confidence" => return Err(bad("(0.5, 1)")),
                    "heading_scale" if x > 0.0 && x <= 100.0 => stats.lyapunov.heading_scale = x,
                    "heading_scale" => return Err(bad("(0, 100] m/rad")),
                    "hold_s" if x > 0.0 && x <= 1000.0 => {
                        stats.lyapunov.hold_frames = (x / profile.hyper.dt).round() as usize
                    }
                    "hold_s" => return Err(bad("(0, 1000] s")),
                    "min_lane_keeping_s" if (0.0..=1000.0).contains(&x) => {
                        stats.lyapunov.min_lane_keeping_frames = (x / profile.hyper.dt).round() as usize
                    }
                    _ => return Err(bad("[0, 1000] s")),
                }
            }
        }
        let scenes = scenes
            .into_iter()
            .map(|(path, scene)| {
                let sw = &profile.switches;
                let road = scene
                    .road(sw.projection, sw.waypoint_filter)
                    .map_err(|e| SweepError::Referenced {
                        file: file.to_string(),
                        source_error: format!("scene {path}: {e}"),
                    })?;
                Ok(SweepScene { path, scene, road })
            })
            .collect::<Result<Vec<_>, SweepError>>()?;
        let failure = FailureRule::from_toml(table.get("failure"))
            .map_err(|e| ctx.key(&format!("failure.{}", e.key), e.problem))?;
        let refs: Vec<&str> = hashed.iter().map(String::as_str).collect();
        let hash = content_hash(&refs);
        Ok(Sweep {
            name,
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
        })
    }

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

    /// The cell's scene index and axis values (scene outermost, then axes in file order, the last
    /// axis varying fastest).
    pub fn cell(&self, cell: u64) -> CellParams {
        let mut rest = cell;
        let mut values = vec![0.0; self.axes.len()];
        for (i, axis) in self.axes.iter().enumerate().rev() {
            let n = axis.values.len() as u64;
            values[i] = axis.values[(rest % n) as usize];
            rest /= n;
        }
        let mut sensors = SensorModel::default();
        for (axis, &v) in self.axes.iter().zip(&values) {
            axis.kind.apply(&mut sensors, v);
        }
        CellParams {
            cell,
            scene: rest as usize,
            values,
            sensors,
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
}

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

#[cfg(test)]
mod tests {
    use super::*;

    fn resolver(path: &str) -> Result<String, String> {
        std::fs::read_to_string(format!("{}/sweeps/{path}", env!("CARGO_MANIFEST_DIR"))).map_err(|e| e.to_string())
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
                let text = BASE.replace("replicates = 3", &format!("replicates = 3\n{key} = \"{name}\""));
                assert!(Sweep::from_toml(&text, "t.toml", &resolver).is_ok(), "{key} = {name}");
            }
        }
    }

    #[test]
    fn the_hash_changes_with_any_input() {
        assert_ne!(content_hash(&["a", "b"]), content_hash(&["ab"]));
        assert_eq!(content_hash(&["x"]), content_hash(&["x"]));
    }
}
