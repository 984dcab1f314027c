//! Planner profiles: named compatibility switches (planner-spec Appendix B, engine.md §1) plus the
//! planner hyperparameters (planner-spec 1.3). `reference` copies the published implementation,
//! quirks included; `clean` fixes them. Both ship as TOML files under `sweeps/planners/`.

use crate::road::{LaneMembership, Projection, RoadEnd, WaypointFilter};
use serde::{Deserialize, Serialize};

mod keyed;

/// How the 51 trajectory sample times are built (planner-spec 4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeGrid {
    /// t_{k+1} = t_k + dt by repeated floating-point addition; "inside" means t_k ≤ T.
    Accumulated,
    /// t_k = k·dt; "inside" means k ≤ round(T/dt).
    IntegerIndex,
}

/// How the carried-over plan is moved into the new (estimated) frame (planner-spec 3.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseUpdate {
    /// (x, y, ψ) − (Δx, Δy, Δψ) component by component, as published.
    ComponentWise,
    /// R(−Δψ)·(p − Δp), ψ − Δψ.
    Se2,
}

/// Which obstacle becomes a lane's leader (planner-spec 6.1, Q3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LeaderSelection {
    LastInList,
    Nearest,
}

/// Which leader speed the following gaps use (planner-spec 6.2, Q4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LeaderSpeed {
    /// The speed at start-up, never updated.
    InitialTwist,
    /// The speed table at the current time.
    TableAtTime,
}

/// How kinematic limits are compared (planner-spec 4.8, Q7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitCompare {
    /// |trunc(value)| > limit, as published.
    IntegerTruncated,
    Real,
}

/// Lateral end offsets of the velocity-keeping family (planner-spec 4.3, Q10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LateralOffsets {
    /// −H + j·d_road_w while ≤ H (asymmetric, no 0).
    FromRightEdge,
    /// ±k·d_road_w within ±H, including 0.
    SymmetricWithZero,
}

/// The ego's start heading inside a lane (planner-spec 7.1, Q21).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialHeading {
    FirstSegmentChord,
    SplineTangent,
}

/// How often obstacles are predicted (planner-spec 5.4, Q14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstaclePrediction {
    /// Once per lane iteration (1–3 times per frame), as published.
    PerLane,
    OncePerFrame,
}

/// Angle difference used for path curvature (planner-spec 4.6, Q20).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CurvatureAngle {
    /// |Δψ| > π/2 folded by π, as published.
    Fold,
    Wrap,
}

/// Heading of path samples that do not move (a following path that stops inside the horizon).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StationaryHeading {
    /// atan2 of the (zero) step, as published: 0 rad, the planning frame's x axis, so the ego
    /// boxes of the stopped tail point along the ego frame's x axis in local mode but along the
    /// scene's x axis in global mode (local and global planning then differ).
    Chord,
    /// Keep the previous sample's heading when a step is shorter than 1 µm.
    HoldPrevious,
}

/// All compatibility switches of a profile: the `[switches]` table of a profile file (a new switch
/// is one field here; its values are its enum's variants in snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Switches {
    pub projection: Projection,
    pub time_grid: TimeGrid,
    pub pose_update: PoseUpdate,
    pub leader_selection: LeaderSelection,
    pub leader_speed: LeaderSpeed,
    pub limit_compare: LimitCompare,
    /// Reject candidates whose yaw rate exceeds `max_yaw_rate` (off in the published code, Q8).
    pub yaw_rate_check: bool,
    pub lateral_offsets: LateralOffsets,
    pub initial_heading: InitialHeading,
    pub obstacle_prediction: ObstaclePrediction,
    pub road_end: RoadEnd,
    pub waypoint_filter: WaypointFilter,
    pub lane_membership: LaneMembership,
    pub curvature_angle: CurvatureAngle,
    pub stationary_heading: StationaryHeading,
    /// Replace an obstacle's pose by its snapped Frenet round trip at every prediction.
    pub snap_obstacle_pose: bool,
    /// Guard against degenerate short paths (issue 10): every candidate has at least two
    /// samples after its start (horizon ≥ 2·dt), longitudinal speed and acceleration limits are
    /// checked analytically between samples, and the next state's heading rate is 0 (not 0/0)
    /// when the path stands still. Off in the published code.
    pub guard_short_horizons: bool,
}

/// Planner hyperparameters (planner-spec 1.3), SI units: the `[hyper]` table of a profile file
/// (a new one is a field here and its range in [`HYPER_RANGES`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Hyper {
    /// Limit on |ṡ| [m/s].
    pub max_speed: f64,
    /// Limit on |s̈| [m/s²].
    pub max_accel: f64,
    /// Limit on path curvature [1/m].
    pub max_curvature: f64,
    /// Yaw-rate limit [rad/s] (used only with `yaw_rate_check`).
    pub max_yaw_rate: f64,
    /// Lateral end-offset step [m].
    pub d_road_w: f64,
    /// Sample, frame and prediction step [s].
    pub dt: f64,
    /// Largest horizon and prediction horizon [s].
    pub maxt: f64,
    /// Smallest horizon [s].
    pub mint: f64,
    /// Horizon step of velocity keeping [s].
    pub t_sample_step: f64,
    /// End-speed step [m/s].
    pub v_sample_step: f64,
    /// Number of speed steps on each side of the target.
    pub n_s_sample: f64,
    /// Inflation of obstacle boxes on every side [m].
    pub obstacle_clearance: f64,
    pub kd: f64,
    pub k_ed: f64,
    pub k_ev: f64,
    pub k_es: f64,
    pub k_ef: f64,
    pub kv: f64,
    pub ka: f64,
    pub kj: f64,
    /// Weight on the horizon [1/s].
    pub kt: f64,
    /// Weight on Σ 1/distance [m].
    pub ko: f64,
    pub klat: f64,
    pub klon: f64,
    pub klane: f64,
}

/// A resolved planner profile, in the file format's shape.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    pub name: String,
    pub switches: Switches,
    pub hyper: Hyper,
}

/// Errors in a profile file, naming the file and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    #[error("profile file {file}: {message}")]
    Parse { file: String, message: String },
    #[error("profile file {file}: key `{key}`: {problem}")]
    Key { file: String, key: String, problem: String },
}

/// Bad input: a profile file.
impl crate::error::Classify for ProfileError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// The profile of every command whose file or flags do not name one (`run`, `sweep`, `limit`,
/// `validate`): `reference`, the published behaviour (issue 9).
pub const DEFAULT_PROFILE: &str = "reference";

/// The shipped `reference` profile text.
pub const REFERENCE_TOML: &str = include_str!("../sweeps/planners/reference.toml");
/// The shipped `clean` profile text.
pub const CLEAN_TOML: &str = include_str!("../sweeps/planners/clean.toml");

/// The accepted range of each hyperparameter: (key, lo, hi, lo excluded); hi is included.
pub const HYPER_RANGES: &[(&str, f64, f64, bool)] = &[
    ("max_speed", 0.0, 100.0, true),
    ("max_accel", 0.0, 100.0, true),
    ("max_curvature", 0.0, 1000.0, true),
    ("max_yaw_rate", 0.0, 100.0, true),
    ("d_road_w", 0.01, 10.0, false),
    ("dt", 0.01, 0.5, false),
    ("maxt", 0.1, 5.0, false),
    ("mint", 0.1, 5.0, false),
    ("t_sample_step", 0.01, 5.0, false),
    ("v_sample_step", 0.01, 10.0, false),
    ("n_s_sample", 0.0, 20.0, false),
    ("obstacle_clearance", 0.0, 5.0, false),
    ("kd", 0.0, 1e6, false),
    ("k_ed", 0.0, 1e6, false),
    ("k_ev", 0.0, 1e6, false),
    ("k_es", 0.0, 1e6, false),
    ("k_ef", 0.0, 1e6, false),
    ("kv", 0.0, 1e6, false),
    ("ka", 0.0, 1e6, false),
    ("kj", 0.0, 1e6, false),
    ("kt", 0.0, 1e6, false),
    ("ko", 0.0, 1e6, false),
    ("klat", 0.0, 1e6, false),
    ("klon", 0.0, 1e6, false),
    ("klane", 0.0, 1e6, false),
];

impl Hyper {
    /// The hyperparameters as (key, value), in the file's order.
    fn entries(&self) -> Vec<(String, f64)> {
        match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t
                .into_iter()
                .filter_map(|(k, v)| v.as_float().map(|x| (k, x)))
                .collect(),
            _ => Vec::new(),
        }
    }

    /// Every value within its [`HYPER_RANGES`] entry, and `mint` ≤ `maxt`.
    fn check(&self, file: &str) -> Result<(), ProfileError> {
        let key_error = |key: &str, problem: String| ProfileError::Key {
            file: file.to_string(),
            key: format!("hyper.{key}"),
            problem,
        };
        for (key, v) in self.entries() {
            let &(_, lo, hi, lo_open) = HYPER_RANGES
                .iter()
                .find(|r| r.0 == key)
                .ok_or_else(|| key_error(&key, "has no accepted range (add it to HYPER_RANGES)".into()))?;
            let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
            if !ok {
                let open = if lo_open { "(" } else { "[" };
                return Err(key_error(&key, format!("must be in {open}{lo}, {hi}], got {v}")));
            }
        }
        if self.mint > self.maxt {
            return Err(key_error(
                "mint",
                format!("must be <= hyper.maxt ({}), got {}", self.maxt, self.mint),
            ));
        }
        Ok(())
    }
}

impl Profile {
    /// The shipped `reference` preset.
    pub fn reference() -> Profile {
        Self::shipped(REFERENCE_TOML, "sweeps/planners/reference.toml")
    }

    /// The shipped `clean` preset.
    pub fn clean() -> Profile {
        Self::shipped(CLEAN_TOML, "sweeps/planners/clean.toml")
    }

    fn shipped(text: &str, file: &str) -> Profile {
        // The shipped files are compiled in and parsed by `presets_round_trip_through_their_text`
        // in every test run, so this cannot fail in a released binary.
        Profile::from_toml(text, file).expect("the shipped preset is valid")
    }

    /// A preset by name (`reference` or `clean`).
    pub fn preset(name: &str) -> Option<Profile> {
        match name {
            "reference" => Some(Profile::reference()),
            "clean" => Some(Profile::clean()),
            _ => None,
        }
    }

    /// Parses and validates a profile file. `file` names the source in messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Profile, ProfileError> {
        let table: toml::Table = crate::input_text::parse_toml(text).map_err(|message| ProfileError::Parse {
            file: file.to_string(),
            message,
        })?;
        let profile: Profile = keyed::from_table(&table).map_err(|e| match e.key {
            Some(key) => ProfileError::Key {
                file: file.to_string(),
                key,
                problem: e.problem,
            },
            None => ProfileError::Parse {
                file: file.to_string(),
                message: e.problem,
            },
        })?;
        profile.hyper.check(file)?;
        Ok(profile)
    }

    /// The profile as TOML text in the file format (for manifests and summaries).
    pub fn to_toml(&self) -> String {
        // Strings, booleans and finite floats in tables: TOML can always write them.
        toml::to_string(self).expect("a profile always serialises")
    }

    /// The profile as a JSON value (same content as [`Profile::to_toml`]).
    pub fn to_json(&self) -> serde_json::Value {
        // JSON can hold every value of a profile (strings, booleans, finite floats).
        serde_json::to_value(self).expect("a profile converts to JSON")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_through_their_text() {
        for p in [Profile::reference(), Profile::clean()] {
            let again = Profile::from_toml(&p.to_toml(), "again.toml").expect("round trip");
            assert_eq!(p, again);
        }
        assert_ne!(Profile::reference().switches, Profile::clean().switches);
    }

    #[test]
    fn every_hyperparameter_has_one_range_issue9() {
        let keys: Vec<String> = Profile::reference()
            .hyper
            .entries()
            .into_iter()
            .map(|(k, _)| k)
            .collect();
        let ranged: Vec<String> = HYPER_RANGES.iter().map(|r| r.0.to_string()).collect();
        assert_eq!(keys, ranged);
    }

    #[test]
    fn unknown_and_missing_keys_name_the_key_issue9() {
        let bad = REFERENCE_TOML.replace("yaw_rate_check = false", "yaw_rate_check = \"no\"");
        let e = Profile::from_toml(&bad, "p.toml").unwrap_err().to_string();
        assert!(
            e.contains("p.toml") && e.contains("switches.yaw_rate_check") && e.contains("boolean"),
            "{e}"
        );
        let bad = REFERENCE_TOML.replace("[hyper]", "[hyper]\nspeed = 3.0");
        let e = Profile::from_toml(&bad, "p.toml").unwrap_err().to_string();
        assert!(e.contains("hyper.speed") && e.contains("max_speed"), "{e}");
    }

    #[test]
    fn bad_values_name_the_key_and_the_accepted_values() {
        let bad = REFERENCE_TOML.replace("projection = \"grid\"", "projection = \"fast\"");
        let e = Profile::from_toml(&bad, "p.toml").unwrap_err().to_string();
        assert!(
            e.contains("p.toml") && e.contains("switches.projection") && e.contains("\"exact\""),
            "{e}"
        );
        let bad = REFERENCE_TOML.replace("dt = 0.1", "dt = -0.1");
        let e = Profile::from_toml(&bad, "p.toml").unwrap_err().to_string();
        assert!(e.contains("hyper.dt") && e.contains("[0.01, 0.5]"), "{e}");
    }
}
