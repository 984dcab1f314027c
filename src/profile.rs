//! Planner profiles: named compatibility switches (planner-spec Appendix B, engine.md §1) plus the
//! planner hyperparameters (planner-spec 1.3). `reference` copies the published implementation,
//! quirks included; `clean` fixes them. Both ship as TOML files under `sweeps/planners/`.

use crate::road::{LaneMembership, Projection, RoadEnd, WaypointFilter};

/// How the 51 trajectory sample times are built (planner-spec 4.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeGrid {
    /// t_{k+1} = t_k + dt by repeated floating-point addition; "inside" means t_k ≤ T.
    Accumulated,
    /// t_k = k·dt; "inside" means k ≤ round(T/dt).
    IntegerIndex,
}

/// How the carried-over plan is moved into the new (estimated) frame (planner-spec 3.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseUpdate {
    /// (x, y, ψ) − (Δx, Δy, Δψ) component by component, as published.
    ComponentWise,
    /// R(−Δψ)·(p − Δp), ψ − Δψ.
    Se2,
}

/// Which obstacle becomes a lane's leader (planner-spec 6.1, Q3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaderSelection {
    LastInList,
    Nearest,
}

/// Which leader speed the following gaps use (planner-spec 6.2, Q4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeaderSpeed {
    /// The speed at start-up, never updated.
    InitialTwist,
    /// The speed table at the current time.
    TableAtTime,
}

/// How kinematic limits are compared (planner-spec 4.8, Q7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitCompare {
    /// |trunc(value)| > limit, as published.
    IntegerTruncated,
    Real,
}

/// Lateral end offsets of the velocity-keeping family (planner-spec 4.3, Q10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LateralOffsets {
    /// −H + j·d_road_w while ≤ H (asymmetric, no 0).
    FromRightEdge,
    /// ±k·d_road_w within ±H, including 0.
    SymmetricWithZero,
}

/// The ego's start heading inside a lane (planner-spec 7.1, Q21).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialHeading {
    FirstSegmentChord,
    SplineTangent,
}

/// How often obstacles are predicted (planner-spec 5.4, Q14).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstaclePrediction {
    /// Once per lane iteration (1–3 times per frame), as published.
    PerLane,
    OncePerFrame,
}

/// Angle difference used for path curvature (planner-spec 4.6, Q20).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurvatureAngle {
    /// |Δψ| > π/2 folded by π, as published.
    Fold,
    Wrap,
}

/// Heading of path samples that do not move (a following path that stops inside the horizon).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StationaryHeading {
    /// atan2 of the (zero) step, as published: 0 rad, the planning frame's x axis, so the ego
    /// boxes of the stopped tail point along the ego frame's x axis in local mode but along the
    /// scene's x axis in global mode (local and global planning then differ).
    Chord,
    /// Keep the previous sample's heading when a step is shorter than 1 µm.
    HoldPrevious,
}

/// All compatibility switches of a profile.
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// Planner hyperparameters (planner-spec 1.3), SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// A resolved planner profile.
#[derive(Debug, Clone, PartialEq)]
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

/// The shipped `reference` profile text.
pub const REFERENCE_TOML: &str = include_str!("../sweeps/planners/reference.toml");
/// The shipped `clean` profile text.
pub const CLEAN_TOML: &str = include_str!("../sweeps/planners/clean.toml");

mod file {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct ProfileFile {
        pub name: String,
        pub switches: SwitchesFile,
        pub hyper: HyperFile,
    }

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct SwitchesFile {
        pub projection: String,
        pub time_grid: String,
        pub pose_update: String,
        pub leader_selection: String,
        pub leader_speed: String,
        pub limit_compare: String,
        pub yaw_rate_check: bool,
        pub lateral_offsets: String,
        pub initial_heading: String,
        pub obstacle_prediction: String,
        pub road_end: String,
        pub waypoint_filter: String,
        pub lane_membership: String,
        pub curvature_angle: String,
        pub stationary_heading: String,
        pub snap_obstacle_pose: bool,
        pub guard_short_horizons: bool,
    }

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct HyperFile {
        pub max_speed: f64,
        pub max_accel: f64,
        pub max_curvature: f64,
        pub max_yaw_rate: f64,
        pub d_road_w: f64,
        pub dt: f64,
        pub maxt: f64,
        pub mint: f64,
        pub t_sample_step: f64,
        pub v_sample_step: f64,
        pub n_s_sample: f64,
        pub obstacle_clearance: f64,
        pub kd: f64,
        pub k_ed: f64,
        pub k_ev: f64,
        pub k_es: f64,
        pub k_ef: f64,
        pub kv: f64,
        pub ka: f64,
        pub kj: f64,
        pub kt: f64,
        pub ko: f64,
        pub klat: f64,
        pub klon: f64,
        pub klane: f64,
    }
}

fn pick<T: Copy>(file: &str, key: &str, value: &str, options: &[(&str, T)]) -> Result<T, ProfileError> {
    options
        .iter()
        .find(|(name, _)| *name == value)
        .map(|(_, v)| *v)
        .ok_or_else(|| ProfileError::Key {
            file: file.to_string(),
            key: format!("switches.{key}"),
            problem: format!(
                "unknown value \"{value}\"; accepted: {}",
                options
                    .iter()
                    .map(|(n, _)| format!("\"{n}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })
}

fn name_of<T: Copy + PartialEq>(value: T, options: &[(&'static str, T)]) -> &'static str {
    options
        .iter()
        .find(|(_, v)| *v == value)
        .map(|(n, _)| *n)
        .unwrap_or("?")
}

const PROJECTION: &[(&str, Projection)] = &[("grid", Projection::Grid), ("exact", Projection::Exact)];
const TIME_GRID: &[(&str, TimeGrid)] = &[
    ("accumulated", TimeGrid::Accumulated),
    ("integer_index", TimeGrid::IntegerIndex),
];
const POSE_UPDATE: &[(&str, PoseUpdate)] = &[("component_wise", PoseUpdate::ComponentWise), ("se2", PoseUpdate::Se2)];
const LEADER_SELECTION: &[(&str, LeaderSelection)] = &[
    ("last_in_list", LeaderSelection::LastInList),
    ("nearest", LeaderSelection::Nearest),
];
const LEADER_SPEED: &[(&str, LeaderSpeed)] = &[
    ("initial_twist", LeaderSpeed::InitialTwist),
    ("table_at_time", LeaderSpeed::TableAtTime),
];
const LIMIT_COMPARE: &[(&str, LimitCompare)] = &[
    ("integer_truncated", LimitCompare::IntegerTruncated),
    ("real", LimitCompare::Real),
];
const LATERAL_OFFSETS: &[(&str, LateralOffsets)] = &[
    ("from_right_edge", LateralOffsets::FromRightEdge),
    ("symmetric_with_zero", LateralOffsets::SymmetricWithZero),
];
const INITIAL_HEADING: &[(&str, InitialHeading)] = &[
    ("first_segment_chord", InitialHeading::FirstSegmentChord),
    ("spline_tangent", InitialHeading::SplineTangent),
];
const OBSTACLE_PREDICTION: &[(&str, ObstaclePrediction)] = &[
    ("per_lane", ObstaclePrediction::PerLane),
    ("once_per_frame", ObstaclePrediction::OncePerFrame),
];
const ROAD_END: &[(&str, RoadEnd)] = &[
    ("nan_ignored", RoadEnd::NanIgnored),
    ("drop", RoadEnd::Drop),
    ("extend", RoadEnd::Extend),
];
const WAYPOINT_FILTER: &[(&str, WaypointFilter)] = &[
    ("collinear_reference", WaypointFilter::CollinearReference),
    ("dedupe_only", WaypointFilter::DedupeOnly),
];
const LANE_MEMBERSHIP: &[(&str, LaneMembership)] = &[
    ("boundary_foot_box", LaneMembership::BoundaryFootBox),
    ("frenet", LaneMembership::Frenet),
];
const STATIONARY_HEADING: &[(&str, StationaryHeading)] = &[
    ("chord", StationaryHeading::Chord),
    ("hold_previous", StationaryHeading::HoldPrevious),
];
const CURVATURE_ANGLE: &[(&str, CurvatureAngle)] = &[("fold", CurvatureAngle::Fold), ("wrap", CurvatureAngle::Wrap)];

impl Profile {
    /// The shipped `reference` preset.
    pub fn reference() -> Profile {
        Profile::from_toml(REFERENCE_TOML, "sweeps/planners/reference.toml").expect("the shipped preset is valid")
    }

    /// The shipped `clean` preset.
    pub fn clean() -> Profile {
        Profile::from_toml(CLEAN_TOML, "sweeps/planners/clean.toml").expect("the shipped preset is valid")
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
        let raw: file::ProfileFile = crate::scene::parse_toml(text).map_err(|message| ProfileError::Parse {
            file: file.to_string(),
            message,
        })?;
        let s = &raw.switches;
        let switches = Switches {
            projection: pick(file, "projection", &s.projection, PROJECTION)?,
            time_grid: pick(file, "time_grid", &s.time_grid, TIME_GRID)?,
            pose_update: pick(file, "pose_update", &s.pose_update, POSE_UPDATE)?,
            leader_selection: pick(file, "leader_selection", &s.leader_selection, LEADER_SELECTION)?,
            leader_speed: pick(file, "leader_speed", &s.leader_speed, LEADER_SPEED)?,
            limit_compare: pick(file, "limit_compare", &s.limit_compare, LIMIT_COMPARE)?,
            yaw_rate_check: s.yaw_rate_check,
            lateral_offsets: pick(file, "lateral_offsets", &s.lateral_offsets, LATERAL_OFFSETS)?,
            initial_heading: pick(file, "initial_heading", &s.initial_heading, INITIAL_HEADING)?,
            obstacle_prediction: pick(file, "obstacle_prediction", &s.obstacle_prediction, OBSTACLE_PREDICTION)?,
            road_end: pick(file, "road_end", &s.road_end, ROAD_END)?,
            waypoint_filter: pick(file, "waypoint_filter", &s.waypoint_filter, WAYPOINT_FILTER)?,
            lane_membership: pick(file, "lane_membership", &s.lane_membership, LANE_MEMBERSHIP)?,
            curvature_angle: pick(file, "curvature_angle", &s.curvature_angle, CURVATURE_ANGLE)?,
            stationary_heading: pick(file, "stationary_heading", &s.stationary_heading, STATIONARY_HEADING)?,
            snap_obstacle_pose: s.snap_obstacle_pose,
            guard_short_horizons: s.guard_short_horizons,
        };
        let h = &raw.hyper;
        let key = |k: &str, v: f64, lo: f64, hi: f64, lo_open: bool| -> Result<f64, ProfileError> {
            let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
            if ok {
                Ok(v)
            } else {
                Err(ProfileError::Key {
                    file: file.to_string(),
                    key: format!("hyper.{k}"),
                    problem: format!("must be in {}{lo}, {hi}], got {v}", if lo_open { "(" } else { "[" }),
                })
            }
        };
        let weight = |k: &str, v: f64| key(k, v, 0.0, 1e6, false);
        let hyper = Hyper {
            max_speed: key("max_speed", h.max_speed, 0.0, 100.0, true)?,
            max_accel: key("max_accel", h.max_accel, 0.0, 100.0, true)?,
            max_curvature: key("max_curvature", h.max_curvature, 0.0, 1000.0, true)?,
            max_yaw_rate: key("max_yaw_rate", h.max_yaw_rate, 0.0, 100.0, true)?,
            d_road_w: key("d_road_w", h.d_road_w, 0.01, 10.0, false)?,
            dt: key("dt", h.dt, 0.01, 0.5, false)?,
            maxt: key("maxt", h.maxt, 0.1, 5.0, false)?,
            mint: key("mint", h.mint, 0.1, 5.0, false)?,
            t_sample_step: key("t_sample_step", h.t_sample_step, 0.01, 5.0, false)?,
            v_sample_step: key("v_sample_step", h.v_sample_step, 0.01, 10.0, false)?,
            n_s_sample: key("n_s_sample", h.n_s_sample, 0.0, 20.0, false)?,
            obstacle_clearance: key("obstacle_clearance", h.obstacle_clearance, 0.0, 5.0, false)?,
            kd: weight("kd", h.kd)?,
            k_ed: weight("k_ed", h.k_ed)?,
            k_ev: weight("k_ev", h.k_ev)?,
            k_es: weight("k_es", h.k_es)?,
            k_ef: weight("k_ef", h.k_ef)?,
            kv: weight("kv", h.kv)?,
            ka: weight("ka", h.ka)?,
            kj: weight("kj", h.kj)?,
            kt: weight("kt", h.kt)?,
            ko: weight("ko", h.ko)?,
            klat: weight("klat", h.klat)?,
            klon: weight("klon", h.klon)?,
            klane: weight("klane", h.klane)?,
        };
        if hyper.mint > hyper.maxt {
            return Err(ProfileError::Key {
                file: file.to_string(),
                key: "hyper.mint".to_string(),
                problem: format!("must be <= hyper.maxt ({}), got {}", hyper.maxt, hyper.mint),
            });
        }
        Ok(Profile {
            name: raw.name,
            switches,
            hyper,
        })
    }

    /// The profile as TOML text in the file format (for manifests and summaries).
    pub fn to_toml(&self) -> String {
        let s = &self.switches;
        let h = &self.hyper;
        let f = file::ProfileFile {
            name: self.name.clone(),
            switches: file::SwitchesFile {
                projection: name_of(s.projection, PROJECTION).into(),
                time_grid: name_of(s.time_grid, TIME_GRID).into(),
                pose_update: name_of(s.pose_update, POSE_UPDATE).into(),
                leader_selection: name_of(s.leader_selection, LEADER_SELECTION).into(),
                leader_speed: name_of(s.leader_speed, LEADER_SPEED).into(),
                limit_compare: name_of(s.limit_compare, LIMIT_COMPARE).into(),
                yaw_rate_check: s.yaw_rate_check,
                lateral_offsets: name_of(s.lateral_offsets, LATERAL_OFFSETS).into(),
                initial_heading: name_of(s.initial_heading, INITIAL_HEADING).into(),
                obstacle_prediction: name_of(s.obstacle_prediction, OBSTACLE_PREDICTION).into(),
                road_end: name_of(s.road_end, ROAD_END).into(),
                waypoint_filter: name_of(s.waypoint_filter, WAYPOINT_FILTER).into(),
                lane_membership: name_of(s.lane_membership, LANE_MEMBERSHIP).into(),
                curvature_angle: name_of(s.curvature_angle, CURVATURE_ANGLE).into(),
                stationary_heading: name_of(s.stationary_heading, STATIONARY_HEADING).into(),
                snap_obstacle_pose: s.snap_obstacle_pose,
                guard_short_horizons: s.guard_short_horizons,
            },
            hyper: file::HyperFile {
                max_speed: h.max_speed,
                max_accel: h.max_accel,
                max_curvature: h.max_curvature,
                max_yaw_rate: h.max_yaw_rate,
                d_road_w: h.d_road_w,
                dt: h.dt,
                maxt: h.maxt,
                mint: h.mint,
                t_sample_step: h.t_sample_step,
                v_sample_step: h.v_sample_step,
                n_s_sample: h.n_s_sample,
                obstacle_clearance: h.obstacle_clearance,
                kd: h.kd,
                k_ed: h.k_ed,
                k_ev: h.k_ev,
                k_es: h.k_es,
                k_ef: h.k_ef,
                kv: h.kv,
                ka: h.ka,
                kj: h.kj,
                kt: h.kt,
                ko: h.ko,
                klat: h.klat,
                klon: h.klon,
                klane: h.klane,
            },
        };
        toml::to_string(&f).expect("a profile always serialises")
    }

    /// The profile as a JSON value (same content as [`Profile::to_toml`]).
    pub fn to_json(&self) -> serde_json::Value {
        let v: toml::Value = toml::from_str(&self.to_toml()).expect("own output parses");
        serde_json::to_value(v).expect("TOML values convert to JSON")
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
