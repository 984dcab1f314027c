//! The typed sweep specification: [`SweepSpec`] is the one description of a sweep file, plain
//! data as written (paths as given, names as strings, optional keys as `None`). Reading a TOML
//! file checks the shape of every key (types, unknown and missing keys); the values are checked
//! when the sweep is built ([`crate::sweep::Sweep::from_spec`] writes the spec as TOML and reads
//! it back), so a spec built in code (validate, limit, bench) passes the same checks as a file
//! and its text in a manifest rebuilds the same sweep.
//!
//! Adding a key: one field here (with its serde attributes), one line in `SweepSpec::read` and
//! its value check in `Sweep::build` (sweep/mod.rs). The accepted key list is taken from the serialized
//! field names (a test pins that the two stay in step).

use super::SweepError;
use serde::{Deserialize, Serialize};

/// A sweep file as written. Deserializing goes through [`SweepSpec::from_toml`]'s reader (one
/// definition of the keys, their shapes and the axis order).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SweepSpec {
    pub name: String,
    /// Scene files as written (relative to the sweep file).
    pub scenes: Vec<String>,
    /// A preset name (`reference`, `clean`) or a profile file; default
    /// [`crate::profile::DEFAULT_PROFILE`] (`reference`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    /// Estimator name; default `planned_plus_noise`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<String>,
    /// Planning-mode name; default `local`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    pub replicates: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub master_seed: Option<u64>,
    /// Frames per episode; default `episode::DEFAULT_FRAME_LIMIT`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_limit: Option<u64>,
    /// The swept axes in file order.
    #[serde(skip_serializing_if = "Vec::is_empty", serialize_with = "axes_table::serialize")]
    pub axes: Vec<AxisSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub statistics: Option<StatisticsSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace_failures_below_replicate: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chunk_units: Option<u64>,
    /// `executed` (default) or `tracked` (issue 13).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<String>,
    /// Vehicle file of the tracked truth (relative to the sweep file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<String>,
    /// Datasheet sensor file (relative to the sweep file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<String>,
    /// The `[failure]` table as written (checked by `failure::FailureRule::from_toml` when the
    /// sweep is built).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<toml::Table>,
}

/// One `[axes]` entry: the key as written (`speed_offset`, later dotted overrides) and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSpec {
    pub key: String,
    pub values: AxisValues,
}

/// The values of an axis as written: a list, or a range with `step` or `n`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisValues {
    List(Vec<f64>),
    Range(AxisRange),
}

/// `{start, stop, step}` or `{start, stop, n}` (exactly one of the two is checked later).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisRange {
    pub start: f64,
    pub stop: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n: Option<u64>,
}

/// The `[statistics]` table (engine.md §6); every key optional.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatisticsSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p_max: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_scale: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_lane_keeping_s: Option<f64>,
}

impl<'de> Deserialize<'de> for SweepSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<SweepSpec, D::Error> {
        let table = toml::Table::deserialize(d)?;
        SweepSpec::read(&Ctx { file: "(sweep spec)" }, &table).map_err(serde::de::Error::custom)
    }
}

/// `[axes]` as a table in the order of the axes (the order is the cell numbering).
mod axes_table {
    use super::AxisSpec;
    use serde::{Serialize, Serializer};

    pub fn serialize<S: Serializer>(axes: &[AxisSpec], s: S) -> Result<S::Ok, S::Error> {
        let map: toml::map::Map<String, toml::Value> = axes
            .iter()
            .map(|a| {
                Ok((
                    a.key.clone(),
                    toml::Value::try_from(&a.values).map_err(serde::ser::Error::custom)?,
                ))
            })
            .collect::<Result<_, S::Error>>()?;
        map.serialize(s)
    }
}

/// The key names a field list serializes to, for "unknown key; accepted: ..." messages.
fn field_names<T: Serialize>(full: &T) -> Vec<String> {
    match toml::Value::try_from(full) {
        Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// Accepted top-level keys, in documentation order.
pub fn top_keys() -> Vec<String> {
    field_names(&SweepSpec {
        profile: Some(String::new()),
        estimator: Some(String::new()),
        mode: Some(String::new()),
        master_seed: Some(0),
        frame_limit: Some(0),
        trace_failures_below_replicate: Some(0),
        chunk_units: Some(0),
        truth: Some(String::new()),
        vehicle: Some(String::new()),
        sensors: Some(String::new()),
        axes: vec![AxisSpec {
            key: "x".into(),
            values: AxisValues::List(vec![0.0]),
        }],
        statistics: Some(StatisticsSpec::default()),
        failure: Some(toml::Table::new()),
        ..SweepSpec::default()
    })
}

/// Accepted `[statistics]` keys.
pub fn statistics_keys() -> Vec<String> {
    field_names(&StatisticsSpec {
        p_max: Some(0.0),
        confidence: Some(0.0),
        heading_scale: Some(0.0),
        hold_s: Some(0.0),
        min_lane_keeping_s: Some(0.0),
    })
}

/// Accepted integer ranges of the integer keys (shared by the reader's type message and the
/// value check).
pub mod ranges {
    pub const REPLICATES: (i64, i64) = (1, 1_000_000);
    pub const MASTER_SEED: (i64, i64) = (0, i64::MAX);
    pub const FRAME_LIMIT: (i64, i64) = (1, crate::episode::MAX_FRAME_LIMIT as i64);
    pub const TRACE_FAILURES_BELOW_REPLICATE: (i64, i64) = (0, 1_000_000);
    pub const CHUNK_UNITS: (i64, i64) = (1, 1_000_000);
    /// Most values one axis may have.
    pub const AXIS_VALUES: (i64, i64) = (1, 100_000);
}

/// Names the file and key of an error.
pub(super) struct Ctx<'a> {
    pub file: &'a str,
}

impl Ctx<'_> {
    pub fn key(&self, key: &str, problem: impl Into<String>) -> SweepError {
        SweepError::Key {
            file: self.file.to_string(),
            key: key.to_string(),
            problem: problem.into(),
        }
    }

    /// An error in a file the sweep refers to.
    pub fn referenced(&self, source_error: String) -> SweepError {
        SweepError::Referenced {
            file: self.file.to_string(),
            source_error,
        }
    }

    /// A number as written (integers are accepted; finiteness is a value check).
    fn number(&self, key: &str, v: &toml::Value) -> Result<f64, SweepError> {
        match v {
            toml::Value::Float(f) => Ok(*f),
            toml::Value::Integer(i) => Ok(*i as f64),
            other => Err(self.key(key, format!("must be a number, got {}", other.type_str()))),
        }
    }

    /// An integer in `[lo, hi]` (the range is part of the type message).
    pub fn integer(&self, key: &str, v: &toml::Value, (lo, hi): (i64, i64)) -> Result<u64, SweepError> {
        match v {
            toml::Value::Integer(i) => self.in_range(key, *i, (lo, hi)),
            other => Err(self.key(
                key,
                format!("must be an integer in [{lo}, {hi}], got {}", other.type_str()),
            )),
        }
    }

    /// The range check of an integer key.
    pub fn in_range(&self, key: &str, i: i64, (lo, hi): (i64, i64)) -> Result<u64, SweepError> {
        if (lo..=hi).contains(&i) {
            Ok(i as u64)
        } else {
            Err(self.key(key, format!("must be an integer in [{lo}, {hi}], got {i}")))
        }
    }

    fn string(&self, key: &str, v: &toml::Value) -> Result<String, SweepError> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| self.key(key, format!("must be a string, got {}", v.type_str())))
    }
}

/// The keys of a table, each accepted or an "unknown key" error naming the accepted ones.
fn known_keys(ctx: &Ctx<'_>, table: &toml::Table, prefix: &str, accepted: &[String]) -> Result<(), SweepError> {
    match table.keys().find(|k| !accepted.contains(k)) {
        Some(k) => Err(ctx.key(
            &format!("{prefix}{k}"),
            format!("unknown key; accepted: {}", accepted.join(", ")),
        )),
        None => Ok(()),
    }
}

impl SweepSpec {
    /// Reads a sweep file's text: TOML syntax and the shape of every key, with messages naming
    /// the file and the key. Values are checked by `Sweep::from_spec`.
    pub fn from_toml(text: &str, file: &str) -> Result<SweepSpec, SweepError> {
        let table: toml::Table = crate::input_text::parse_toml(text).map_err(|message| SweepError::Parse {
            file: file.to_string(),
            message,
        })?;
        Self::read(&Ctx { file }, &table)
    }

    fn read(ctx: &Ctx<'_>, table: &toml::Table) -> Result<SweepSpec, SweepError> {
        known_keys(ctx, table, "", &top_keys())?;
        let need = |k: &str| table.get(k).ok_or_else(|| ctx.key(k, "missing"));
        let string = |k: &str| table.get(k).map(|v| ctx.string(k, v)).transpose();
        let integer = |k: &str, range| table.get(k).map(|v| ctx.integer(k, v, range)).transpose();
        Ok(SweepSpec {
            name: ctx.string("name", need("name")?)?,
            scenes: read_scenes(ctx, need("scenes")?)?,
            profile: string("profile")?,
            estimator: string("estimator")?,
            mode: string("mode")?,
            replicates: ctx.integer("replicates", need("replicates")?, ranges::REPLICATES)?,
            master_seed: integer("master_seed", ranges::MASTER_SEED)?,
            frame_limit: integer("frame_limit", ranges::FRAME_LIMIT)?,
            trace_failures_below_replicate: integer(
                "trace_failures_below_replicate",
                ranges::TRACE_FAILURES_BELOW_REPLICATE,
            )?,
            chunk_units: integer("chunk_units", ranges::CHUNK_UNITS)?,
            axes: table
                .get("axes")
                .map(|a| read_axes(ctx, a))
                .transpose()?
                .unwrap_or_default(),
            statistics: table.get("statistics").map(|s| read_statistics(ctx, s)).transpose()?,
            truth: string("truth")?,
            vehicle: string("vehicle")?,
            sensors: string("sensors")?,
            failure: table
                .get("failure")
                .map(|f| {
                    f.as_table()
                        .cloned()
                        .ok_or_else(|| ctx.key("failure", "must be a table ([failure])"))
                })
                .transpose()?,
        })
    }

    /// The spec as sweep-file text (what a manifest records for a sweep built in code). The
    /// axes are written inline, one line each in their order, so reading the text back gives
    /// the same cell numbering.
    pub fn to_toml(&self) -> Result<String, SweepError> {
        let error = |e: &dyn std::fmt::Display| SweepError::Parse {
            file: self.name.clone(),
            message: format!("cannot be written as TOML: {e}"),
        };
        let scalars = SweepSpec {
            axes: Vec::new(),
            statistics: None,
            failure: None,
            ..self.clone()
        };
        let mut text = toml::to_string(&scalars).map_err(|e| error(&e))?;
        if !self.axes.is_empty() {
            text.push_str("\n[axes]\n");
            for axis in &self.axes {
                let value = toml::Value::try_from(&axis.values).map_err(|e| error(&e))?;
                text.push_str(&format!("{} = {value}\n", toml_key(&axis.key)));
            }
        }
        if let Some(stats) = &self.statistics {
            text.push_str("\n[statistics]\n");
            text.push_str(&toml::to_string(stats).map_err(|e| error(&e))?);
        }
        if let Some(failure) = &self.failure {
            text.push_str("\n[failure]\n");
            text.push_str(&toml::to_string(failure).map_err(|e| error(&e))?);
        }
        Ok(text)
    }
}

/// A key as TOML writes it: bare when it can be, quoted otherwise (a dotted axis name is one key).
fn toml_key(key: &str) -> String {
    if !key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        key.to_string()
    } else {
        toml::Value::String(key.to_string()).to_string()
    }
}

fn read_scenes(ctx: &Ctx<'_>, v: &toml::Value) -> Result<Vec<String>, SweepError> {
    let list = v
        .as_array()
        .ok_or_else(|| ctx.key("scenes", "must be a list of scene file paths"))?;
    list.iter()
        .enumerate()
        .map(|(i, v)| ctx.string(&format!("scenes[{i}]"), v))
        .collect()
}

/// The `[axes]` table in file order. A dotted key (`road.radius = [...]`, which TOML reads as
/// a nested table) is one axis named `road.radius`: a table without any of the range keys
/// `start`, `stop`, `step`, `n` is a group of dotted axes.
fn read_axes(ctx: &Ctx<'_>, v: &toml::Value) -> Result<Vec<AxisSpec>, SweepError> {
    let table = v
        .as_table()
        .ok_or_else(|| ctx.key("axes", "must be a table of axis = values"))?;
    let mut axes = Vec::new();
    read_axis_group(ctx, "", table, &mut axes)?;
    Ok(axes)
}

fn read_axis_group(
    ctx: &Ctx<'_>,
    prefix: &str,
    table: &toml::Table,
    axes: &mut Vec<AxisSpec>,
) -> Result<(), SweepError> {
    for (k, v) in table {
        let key = format!("{prefix}{k}");
        match v.as_table() {
            Some(group) if !RANGE_KEYS.iter().any(|r| group.contains_key(*r)) && !group.is_empty() => {
                read_axis_group(ctx, &format!("{key}."), group, axes)?
            }
            _ => axes.push(AxisSpec {
                values: read_axis_values(ctx, &format!("axes.{key}"), v)?,
                key,
            }),
        }
    }
    Ok(())
}

const RANGE_KEYS: [&str; 4] = ["start", "stop", "step", "n"];

/// One axis: a list of numbers or `{start, stop, step|n}`.
fn read_axis_values(ctx: &Ctx<'_>, key: &str, v: &toml::Value) -> Result<AxisValues, SweepError> {
    match v {
        toml::Value::Array(items) => Ok(AxisValues::List(
            items
                .iter()
                .enumerate()
                .map(|(i, x)| ctx.number(&format!("{key}[{i}]"), x))
                .collect::<Result<_, _>>()?,
        )),
        toml::Value::Table(t) => {
            for k in t.keys() {
                if !RANGE_KEYS.contains(&k.as_str()) {
                    return Err(ctx.key(&format!("{key}.{k}"), "unknown key; accepted: start, stop, step, n"));
                }
            }
            let get = |k: &str| t.get(k).ok_or_else(|| ctx.key(&format!("{key}.{k}"), "missing"));
            Ok(AxisValues::Range(AxisRange {
                start: ctx.number(&format!("{key}.start"), get("start")?)?,
                stop: ctx.number(&format!("{key}.stop"), get("stop")?)?,
                step: t
                    .get("step")
                    .map(|s| ctx.number(&format!("{key}.step"), s))
                    .transpose()?,
                n: t.get("n")
                    .map(|n| ctx.integer(&format!("{key}.n"), n, ranges::AXIS_VALUES))
                    .transpose()?,
            }))
        }
        other => Err(ctx.key(
            key,
            format!(
                "must be a list of numbers or {{start, stop, step|n}}, got {}",
                other.type_str()
            ),
        )),
    }
}

fn read_statistics(ctx: &Ctx<'_>, v: &toml::Value) -> Result<StatisticsSpec, SweepError> {
    let table = v.as_table().ok_or_else(|| ctx.key("statistics", "must be a table"))?;
    known_keys(ctx, table, "statistics.", &statistics_keys())?;
    let number = |k: &str| {
        table
            .get(k)
            .map(|v| ctx.number(&format!("statistics.{k}"), v))
            .transpose()
    };
    Ok(StatisticsSpec {
        p_max: number("p_max")?,
        confidence: number("confidence")?,
        heading_scale: number("heading_scale")?,
        hold_s: number("hold_s")?,
        min_lane_keeping_s: number("min_lane_keeping_s")?,
    })
}
