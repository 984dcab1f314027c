//! Sensor-spec files (`sweeps/specs/*.toml`): parsed and range-checked once into a [`Spec`],
//! with command-line overrides going through the same checks as the keys they replace. Reads
//! no files: scene paths are joined to the spec's folder and read later through a resolver.

use crate::sweep::{AxisKind, AxisSpec, AxisValues, SweepSpec};
use std::path::{Path, PathBuf};

/// A bad spec file or override. Each names the file and the key (or the flag) and the range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    #[error("spec file {file}: {message}")]
    Parse { file: String, message: String },
    #[error("spec file {file}: key `{key}`: {problem}")]
    Key { file: String, key: String, problem: String },
    #[error("--{flag} (overrides key `{key}` of spec file {file}): {problem}")]
    Flag {
        file: String,
        flag: String,
        key: String,
        problem: String,
    },
    #[error("spec file {file}: {problem}")]
    Referenced { file: String, problem: String },
}

/// Bad input: a spec file or a flag overriding one of its keys.
impl crate::error::Classify for SpecError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// What the requirement is about.
#[derive(Debug, Clone, PartialEq)]
pub enum SpecMode {
    /// Every point of the box meets p_max (intersection–union test over the tested points).
    WorstCase,
    /// The pooled failure rate of a fleet whose cars draw their errors from a distribution
    /// over the box meets p_max (one sequential test).
    Fleet(FleetDistribution),
}

/// How a fleet's cars draw their sensor errors.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetDistribution {
    /// Uniform in the box (signed axes in [−B, B], the others in [0, B]).
    Uniform,
    /// Normal with mean 0 and 3σ = `three_sigma` per axis (in the box's axis order; |·| for
    /// the non-negative axes), clipped to the box.
    Normal { three_sigma: Vec<f64> },
}

impl FleetDistribution {
    /// A short description for reports.
    pub fn describe(&self) -> String {
        match self {
            FleetDistribution::Uniform => "uniform in the box".to_string(),
            FleetDistribution::Normal { three_sigma } => {
                let s: Vec<String> = three_sigma.iter().map(|x| format!("{x}")).collect();
                format!("normal, 3σ = [{}], clipped to the box", s.join(", "))
            }
        }
    }
}

/// Search settings of the worst-point search (see `search.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SearchSettings {
    /// Cross-entropy generations after the corners and the centre (0: no search).
    pub generations: u64,
    /// Points per generation.
    pub population: u64,
    /// Common-random-number replicates per searched point.
    pub replicates: u64,
}

/// Sampling budget of a validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    pub interior_points: u64,
    /// Episodes per point per look of the sequential tests.
    pub batch: u64,
    /// Most episodes in all (search included); None: the default of [`Spec::default_max_episodes`].
    pub max_episodes: Option<u64>,
    /// Most wall-clock minutes (checked by the caller between batches); None: no limit.
    pub max_minutes: Option<f64>,
}

/// A validated sensor spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    pub name: String,
    pub file: String,
    /// Scene files, joined to the spec's folder.
    pub scenes: Vec<String>,
    /// The sweep settings shared by every test point (profile, estimator, planning mode, frame
    /// limit), validated by the sweep's checks when the points are built.
    pub sweep: SweepSpec,
    pub master_seed: u64,
    pub mode: SpecMode,
    /// The box: per axis its bound B (signed axes span [−B, B], the others [0, B]).
    pub bounds: Vec<(AxisKind, f64)>,
    pub p_max: f64,
    /// The indifference zone's lower end: the rate the PASS test must tell from p_max.
    pub p_indifferent: f64,
    /// 1 − confidence.
    pub alpha: f64,
    pub budget: Budget,
    pub search: SearchSettings,
    /// What counts as a failure (the spec's `[failure]` table), carried into every point sweep.
    pub failure: crate::failure::FailureRule,
}

/// Values given on the command line for spec keys: (key as `table.key`, flag name, value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides(pub Vec<(String, String, toml::Value)>);

const TOP_KEYS: &[&str] = &[
    "name",
    "scenes",
    "profile",
    "estimator",
    "planning_mode",
    "mode",
    "master_seed",
    "frame_limit",
    "box",
    "requirement",
    "budget",
    "search",
    "fleet",
    "truth",
    "vehicle",
    "sensors",
    "failure",
];
const REQUIREMENT_KEYS: &[&str] = &["p_max", "confidence", "indifference"];
const BUDGET_KEYS: &[&str] = &["interior_points", "batch", "max_episodes", "max_minutes"];
const SEARCH_KEYS: &[&str] = &["generations", "population", "replicates"];
const FLEET_KEYS: &[&str] = &["distribution", "three_sigma"];

/// True for the axes whose box is [−B, B] (offsets and scale errors); the others are [0, B].
pub fn is_signed(kind: AxisKind) -> bool {
    if let AxisKind::Sensor(i) = kind {
        use crate::sensors::datasheet::{Field, PARAMETERS};
        return PARAMETERS
            .get(i as usize)
            .is_some_and(|p| matches!(p.field, Field::Bias | Field::ScaleError));
    }
    matches!(
        kind,
        AxisKind::SpeedOffset | AxisKind::YawRateOffset | AxisKind::SpeedScaleError | AxisKind::YawRateScaleError
    )
}

/// The range [lo, hi] of an axis of the box with bound `b`.
pub fn axis_range(kind: AxisKind, b: f64) -> (f64, f64) {
    if is_signed(kind) {
        (-b, b)
    } else {
        (0.0, b)
    }
}

struct Ctx<'a> {
    file: &'a str,
    overrides: &'a Overrides,
}

impl Ctx<'_> {
    fn key_err(&self, key: &str, problem: impl Into<String>) -> SpecError {
        let problem = problem.into();
        match self.overrides.0.iter().find(|(k, _, _)| k == key) {
            Some((_, flag, _)) => SpecError::Flag {
                file: self.file.to_string(),
                flag: flag.clone(),
                key: key.to_string(),
                problem,
            },
            None => SpecError::Key {
                file: self.file.to_string(),
                key: key.to_string(),
                problem,
            },
        }
    }

    /// The value of `section.key` (or a top-level `key`), the override winning.
    fn get<'t>(&'t self, table: Option<&'t toml::Table>, key: &str, full: &str) -> Option<&'t toml::Value> {
        self.overrides
            .0
            .iter()
            .find(|(k, _, _)| k == full)
            .map(|(_, _, v)| v)
            .or_else(|| table.and_then(|t| t.get(key)))
    }

    fn number(&self, full: &str, v: &toml::Value, lo: f64, hi: f64, open: bool) -> Result<f64, SpecError> {
        let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let ok = |x: f64| x.is_finite() && if open { x > lo && x < hi } else { (lo..=hi).contains(&x) };
        let range = if open {
            format!("({lo}, {hi})")
        } else {
            format!("[{lo}, {hi}]")
        };
        match x {
            Some(x) if ok(x) => Ok(x),
            Some(x) => Err(self.key_err(full, format!("must be a number in {range}, got {x}"))),
            None => Err(self.key_err(full, format!("must be a number in {range}, got {}", v.type_str()))),
        }
    }

    fn integer(&self, full: &str, v: &toml::Value, lo: i64, hi: i64) -> Result<u64, SpecError> {
        match v.as_integer() {
            Some(i) if (lo..=hi).contains(&i) => Ok(i as u64),
            Some(i) => Err(self.key_err(full, format!("must be an integer in [{lo}, {hi}], got {i}"))),
            None => Err(self.key_err(
                full,
                format!("must be an integer in [{lo}, {hi}], got {}", v.type_str()),
            )),
        }
    }

    fn table<'t>(
        &self,
        top: &'t toml::Table,
        key: &str,
        accepted: &[&str],
    ) -> Result<Option<&'t toml::Table>, SpecError> {
        let Some(v) = top.get(key) else { return Ok(None) };
        let t = v.as_table().ok_or_else(|| self.key_err(key, "must be a table"))?;
        for k in t.keys() {
            if !accepted.contains(&k.as_str()) {
                return Err(self.key_err(
                    &format!("{key}.{k}"),
                    format!("unknown key; accepted: {}", accepted.join(", ")),
                ));
            }
        }
        Ok(Some(t))
    }
}

/// Parses and validates spec text. `file` names it in errors; scene paths are joined to `base`
/// (the spec's folder). `overrides` replace keys and are checked against the same ranges.
pub fn parse(text: &str, file: &str, base: &Path, overrides: &Overrides) -> Result<Spec, SpecError> {
    let ctx = Ctx { file, overrides };
    let top: toml::Table = crate::input_text::parse_toml(text).map_err(|message| SpecError::Parse {
        file: file.to_string(),
        message,
    })?;
    for k in top.keys() {
        if !TOP_KEYS.contains(&k.as_str()) {
            return Err(ctx.key_err(k, format!("unknown key; accepted: {}", TOP_KEYS.join(", "))));
        }
    }
    let (name, scenes) = parse_name_and_scenes(&ctx, &top, base)?;
    let mut sweep = parse_sweep_keys(&ctx, &top, base)?;
    let master_seed = match top.get("master_seed") {
        Some(v) => ctx.integer("master_seed", v, 0, i64::MAX)?,
        None => 0,
    };
    let failure = crate::failure::FailureRule::from_toml(top.get("failure"))
        .map_err(|e| ctx.key_err(&format!("failure.{}", e.key), e.problem))?;
    if failure != crate::failure::FailureRule::default() {
        sweep.failure = Some(failure.to_table());
    }
    let bounds = parse_box(&ctx, &top)?;
    let (p_max, confidence, p_indifferent) = parse_requirement(&ctx, &top)?;
    let budget = parse_budget(&ctx, &top)?;
    let search = parse_search(&ctx, &top)?;
    let mode = parse_mode(&ctx, &top, &bounds)?;
    Ok(Spec {
        name,
        file: file.to_string(),
        scenes,
        sweep,
        failure,
        master_seed,
        mode,
        bounds,
        p_max,
        p_indifferent,
        alpha: 1.0 - confidence,
        budget,
        search,
    })
}

/// The spec's `name` and its `scenes` (joined to `base`).
fn parse_name_and_scenes(ctx: &Ctx<'_>, top: &toml::Table, base: &Path) -> Result<(String, Vec<String>), SpecError> {
    let name = top
        .get("name")
        .and_then(|v| v.as_str())
        .ok_or_else(|| ctx.key_err("name", "missing or not a string"))?
        .to_string();
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(ctx.key_err("name", "must be non-empty letters, digits, '_' or '-'"));
    }
    let scene_list = top
        .get("scenes")
        .and_then(|v| v.as_array())
        .ok_or_else(|| ctx.key_err("scenes", "missing or not a list of scene files"))?;
    if scene_list.is_empty() {
        return Err(ctx.key_err("scenes", "give at least one scene file"));
    }
    let scenes = scene_list
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_str()
                .map(|s| join(base, s))
                .ok_or_else(|| ctx.key_err(&format!("scenes[{i}]"), "must be a string"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((name, scenes))
}

/// The sweep-file keys a spec shares with a sweep (`profile`, `estimator`, `planning_mode`,
/// `truth`, `vehicle`, `sensors`, `frame_limit`); `.toml` file paths are joined to `base`.
fn parse_sweep_keys(ctx: &Ctx<'_>, top: &toml::Table, base: &Path) -> Result<SweepSpec, SpecError> {
    let mut sweep = SweepSpec::default();
    for (key, field) in [
        ("profile", &mut sweep.profile),
        ("estimator", &mut sweep.estimator),
        ("planning_mode", &mut sweep.mode),
        ("truth", &mut sweep.truth),
        ("vehicle", &mut sweep.vehicle),
        ("sensors", &mut sweep.sensors),
    ] {
        if let Some(v) = top.get(key) {
            let s = v
                .as_str()
                .ok_or_else(|| ctx.key_err(key, format!("must be a string, got {}", v.type_str())))?;
            *field = Some(
                if (key == "profile" || key == "vehicle" || key == "sensors") && s.ends_with(".toml") {
                    join(base, s)
                } else {
                    s.to_string()
                },
            );
        }
    }
    if let Some(v) = top.get("frame_limit") {
        sweep.frame_limit = Some(ctx.integer("frame_limit", v, 1, crate::episode::MAX_FRAME_LIMIT as i64)?);
    }
    Ok(sweep)
}

/// The `[requirement]` table: (p_max, confidence, indifference probability).
fn parse_requirement(ctx: &Ctx<'_>, top: &toml::Table) -> Result<(f64, f64, f64), SpecError> {
    let req = ctx.table(top, "requirement", REQUIREMENT_KEYS)?;
    if req.is_none() && ctx.get(None, "p_max", "requirement.p_max").is_none() {
        return Err(ctx.key_err("requirement", "missing table (give p_max and confidence)"));
    }
    let p_max = match ctx.get(req, "p_max", "requirement.p_max") {
        Some(v) => ctx.number("requirement.p_max", v, 0.0, 0.5, true)?,
        None => return Err(ctx.key_err("requirement.p_max", "missing")),
    };
    let confidence = match ctx.get(req, "confidence", "requirement.confidence") {
        Some(v) => ctx.number("requirement.confidence", v, 0.5, 1.0 - 1e-9, true)?,
        None => 0.95,
    };
    let p_indifferent = match ctx.get(req, "indifference", "requirement.indifference") {
        Some(v) => ctx.number("requirement.indifference", v, 0.0, p_max, true)?,
        None => p_max / 2.0,
    };
    Ok((p_max, confidence, p_indifferent))
}

/// The `[budget]` table.
fn parse_budget(ctx: &Ctx<'_>, top: &toml::Table) -> Result<Budget, SpecError> {
    let budget_t = ctx.table(top, "budget", BUDGET_KEYS)?;
    let int = |key: &str, default: u64, lo: i64, hi: i64| -> Result<u64, SpecError> {
        let full = format!("budget.{key}");
        match ctx.get(budget_t, key, &full) {
            Some(v) => ctx.integer(&full, v, lo, hi),
            None => Ok(default),
        }
    };
    let interior_points = int("interior_points", 4, 0, 1000)?;
    let batch = int("batch", 20, 1, 100_000)?;
    let max_episodes = match ctx.get(budget_t, "max_episodes", "budget.max_episodes") {
        Some(v) => Some(ctx.integer("budget.max_episodes", v, 1, 100_000_000)?),
        None => None,
    };
    let max_minutes = match ctx.get(budget_t, "max_minutes", "budget.max_minutes") {
        Some(v) => {
            let range = "must be a number in (0, 100000]";
            let m = ctx
                .number("budget.max_minutes", v, 0.0, 100_000.0, false)
                .map_err(|_| ctx.key_err("budget.max_minutes", format!("{range}, got {v}")))?;
            if m == 0.0 {
                return Err(ctx.key_err("budget.max_minutes", format!("{range}, got 0")));
            }
            Some(m)
        }
        None => None,
    };
    Ok(Budget {
        interior_points,
        batch,
        max_episodes,
        max_minutes,
    })
}

/// The `[search]` table.
fn parse_search(ctx: &Ctx<'_>, top: &toml::Table) -> Result<SearchSettings, SpecError> {
    let search_t = ctx.table(top, "search", SEARCH_KEYS)?;
    let sint = |key: &str, default: u64, lo: i64, hi: i64| -> Result<u64, SpecError> {
        let full = format!("search.{key}");
        match ctx.get(search_t, key, &full) {
            Some(v) => ctx.integer(&full, v, lo, hi),
            None => Ok(default),
        }
    };
    Ok(SearchSettings {
        generations: sint("generations", 3, 0, 100)?,
        population: sint("population", 8, 1, 1000)?,
        replicates: sint("replicates", 8, 1, 10_000)?,
    })
}

fn join(base: &Path, p: &str) -> String {
    if base.as_os_str().is_empty() || Path::new(p).is_absolute() {
        p.to_string()
    } else {
        PathBuf::from(base).join(p).display().to_string()
    }
}

fn parse_box(ctx: &Ctx<'_>, top: &toml::Table) -> Result<Vec<(AxisKind, f64)>, SpecError> {
    let bx = top
        .get("box")
        .and_then(|v| v.as_table())
        .ok_or_else(|| ctx.key_err("box", "missing table of bounds (e.g. yaw_rate_offset = 0.01)"))?;
    let mut bounds = Vec::new();
    for (k, v) in bx {
        let key = format!("box.{k}");
        let datasheet = crate::sensors::datasheet::Parameter::index_of(k).map(|i| AxisKind::Sensor(i as u16));
        let kind = AxisKind::ALL
            .into_iter()
            .find(|a| a.name() == k)
            .or(datasheet)
            .ok_or_else(|| {
                ctx.key_err(
                    &key,
                    format!(
                    "unknown parameter; accepted: {}, or a datasheet sensor parameter such as gyro.turn_on_bias_deg_s",
                    AxisKind::ALL.map(|a| a.name()).join(", ")
                ),
                )
            })?;
        let hi = match kind {
            AxisKind::Sensor(_) => kind.range().1,
            _ if kind.is_yaw_rate() => 5.0,
            _ => 10.0,
        };
        let hi = if matches!(kind, AxisKind::SpeedScaleError | AxisKind::YawRateScaleError) {
            0.99
        } else {
            hi
        };
        bounds.push((kind, ctx.number(&key, v, 0.0, hi, false)?));
    }
    if bounds.len() > 8 {
        return Err(ctx.key_err("box", "at most 8 parameters"));
    }
    if bounds.iter().all(|(_, b)| *b == 0.0) {
        return Err(ctx.key_err("box", "the box is empty: give at least one parameter with a bound > 0"));
    }
    Ok(bounds)
}

fn parse_mode(ctx: &Ctx<'_>, top: &toml::Table, bounds: &[(AxisKind, f64)]) -> Result<SpecMode, SpecError> {
    let mode = match ctx.get(Some(top), "mode", "mode") {
        None => "worst_case",
        Some(v) => v
            .as_str()
            .ok_or_else(|| ctx.key_err("mode", format!("must be a string, got {}", v.type_str())))?,
    };
    let fleet = ctx.table(top, "fleet", FLEET_KEYS)?;
    match mode {
        "worst_case" => {
            if fleet.is_some() {
                return Err(ctx.key_err("fleet", "only with mode = \"fleet\""));
            }
            Ok(SpecMode::WorstCase)
        }
        "fleet" => {
            let dist = match fleet.and_then(|t| t.get("distribution")) {
                None => "uniform",
                Some(v) => v
                    .as_str()
                    .ok_or_else(|| ctx.key_err("fleet.distribution", "must be a string"))?,
            };
            let sigma_t = match fleet.and_then(|t| t.get("three_sigma")) {
                None => None,
                Some(v) => Some(
                    v.as_table()
                        .ok_or_else(|| ctx.key_err("fleet.three_sigma", "must be a table axis = 3σ"))?,
                ),
            };
            match dist {
                "uniform" if sigma_t.is_some() => {
                    Err(ctx.key_err("fleet.three_sigma", "only with distribution = \"normal\""))
                }
                "uniform" => Ok(SpecMode::Fleet(FleetDistribution::Uniform)),
                "normal" => {
                    let empty = toml::Table::new();
                    let sigma_t = sigma_t.unwrap_or(&empty);
                    for k in sigma_t.keys() {
                        if !bounds.iter().any(|(a, _)| a.name() == k) {
                            return Err(ctx.key_err(&format!("fleet.three_sigma.{k}"), "not a parameter of the box"));
                        }
                    }
                    let mut three_sigma = Vec::new();
                    for (kind, b) in bounds {
                        let key = format!("fleet.three_sigma.{}", kind.name());
                        three_sigma.push(match sigma_t.get(kind.name()) {
                            None => *b,
                            Some(v) => {
                                let s = ctx.number(&key, v, 0.0, f64::MAX, false)?;
                                if s > *b {
                                    return Err(ctx.key_err(
                                        &key,
                                        format!("the distribution is wider than the box: 3σ = {s} exceeds the bound {b}; accepted [0, {b}]"),
                                    ));
                                }
                                s
                            }
                        });
                    }
                    Ok(SpecMode::Fleet(FleetDistribution::Normal { three_sigma }))
                }
                other => Err(ctx.key_err(
                    "fleet.distribution",
                    format!("unknown \"{other}\"; accepted: uniform, normal"),
                )),
            }
        }
        other => {
            let hint = if other == "local" || other == "global" {
                " (the planner's mode is the key `planning_mode`)"
            } else {
                ""
            };
            Err(ctx.key_err(
                "mode",
                format!("unknown \"{other}\"; accepted: worst_case, fleet{hint}"),
            ))
        }
    }
}

/// A tested point of the box, in the box's axis order.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxPoint {
    /// "corner", "centre", "interior" or "worst found".
    pub kind: String,
    pub values: Vec<f64>,
    /// The point in unit-cube coordinates (`values` is `Spec::from_unit` of it).
    pub unit: Vec<f64>,
}

impl Spec {
    /// Every corner of the box, its centre and `interior_points` Halton points; coinciding
    /// points (a bound of 0) once.
    pub fn box_points(&self) -> Vec<BoxPoint> {
        let d = self.bounds.len();
        let to_box = |u: &[f64]| self.from_unit(u);
        let mut points = Vec::new();
        for mask in 0..(1u64 << d) {
            let u: Vec<f64> = (0..d).map(|i| (mask >> i & 1) as f64).collect();
            points.push(BoxPoint {
                kind: "corner".into(),
                values: to_box(&u),
                unit: u,
            });
        }
        points.push(BoxPoint {
            kind: "centre".into(),
            values: to_box(&vec![0.5; d]),
            unit: vec![0.5; d],
        });
        const PRIMES: [u64; 8] = [2, 3, 5, 7, 11, 13, 17, 19];
        for i in 1..=self.budget.interior_points {
            let u: Vec<f64> = (0..d).map(|j| crate::stats::halton(i, PRIMES[j % 8])).collect();
            points.push(BoxPoint {
                kind: "interior".into(),
                values: to_box(&u),
                unit: u,
            });
        }
        let mut unique: Vec<BoxPoint> = Vec::new();
        for p in points {
            if !unique.iter().any(|q| q.values == p.values) {
                unique.push(p);
            }
        }
        unique
    }

    /// Maps unit-cube coordinates (each in [0, 1]) to the box.
    pub fn from_unit(&self, u: &[f64]) -> Vec<f64> {
        self.bounds
            .iter()
            .zip(u)
            .map(|(&(k, b), &x)| {
                let (lo, hi) = axis_range(k, b);
                lo + (hi - lo) * x.clamp(0.0, 1.0)
            })
            .collect()
    }

    /// The sweep of one point (`replicates` episodes in one cell) in scene `scene`.
    pub fn point_sweep(&self, scene: &str, values: &[f64], replicates: u64, master_seed: u64) -> SweepSpec {
        SweepSpec {
            name: format!("{}_point", self.name),
            scenes: vec![scene.to_string()],
            replicates,
            master_seed: Some(master_seed),
            axes: self
                .bounds
                .iter()
                .zip(values)
                .map(|((k, _), &v)| AxisSpec {
                    key: k.name().to_string(),
                    values: AxisValues::List(vec![v]),
                })
                .collect(),
            ..self.sweep.clone()
        }
    }
}
