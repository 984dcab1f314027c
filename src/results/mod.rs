//! Output files of single episodes: the per-frame trace (CSV) and the summary (JSON). Pure
//! functions from values to text; the CLI writes the files.

use crate::episode::{Episode, EpisodeConfig, EpisodeSeed};
use crate::failure::FailureRule;
use crate::metrics::{EpisodeMetrics, SeriesStats};
use crate::profile::Profile;
use crate::scene::Scene;
use crate::sensors::SensorModel;
use serde_json::{json, Value};

pub mod decimal;
mod error;
pub mod integrity;
pub mod run_dir;
pub mod table;
pub use error::ResultsError;
use std::fmt::Write;

/// The columns of `trace.csv`, in order.
pub const TRACE_COLUMNS: &[&str] = &[
    "frame",
    "t",
    "x",
    "y",
    "yaw",
    "vx",
    "vy",
    "yaw_rate",
    "ax",
    "lane_id",
    "mode",
    "cost",
    "init_x",
    "init_y",
    "init_yaw",
    "init_vx",
    "eps_x",
    "eps_y",
    "eps_yaw",
    "speed_meas",
    "yaw_rate_meas",
    "speed_true",
    "yaw_rate_true",
    "est_dx",
    "est_dy",
    "est_dyaw",
    "true_dx",
    "true_dy",
    "true_dyaw",
    "min_gap",
    "nearest_obstacle",
    "off_road_m",
    "s_ref",
    "d_ref",
    "obstacles_nan",
];

/// Columns appended to `trace.csv` for the tracked truth only (executed traces keep their
/// columns byte for byte): the truth against the planned next state at the step's end
/// (along, lateral [m], heading [rad]) and the actuators' steering angle [rad] and acceleration
/// [m/s²].
pub const TRACKING_COLUMNS: &[&str] = &["track_lon_m", "track_lat_m", "track_yaw_rad", "steer_rad", "accel_m_s2"];

/// The per-frame trace: one row per planning frame (the goal frame is not a row).
pub fn trace_csv(ep: &Episode) -> String {
    let tracked = ep.records.iter().any(|r| r.tracking.is_some());
    let mut out = TRACE_COLUMNS.join(",");
    if tracked {
        out.push(',');
        out.push_str(&TRACKING_COLUMNS.join(","));
    }
    out.push('\n');
    out.reserve(ep.records.len() * 640);
    // Every field is written straight into `out` (a finite number as `{v}` would write it, any
    // other as nothing), without a String per field, a join per row or `core::fmt` (issue 15).
    let put = |out: &mut String, v: f64| {
        out.push(',');
        if v.is_finite() {
            decimal::push_f64(out, v);
        }
    };
    for r in &ep.records {
        let _ = write!(out, "{}", r.frame);
        let truth = &r.truth;
        for v in [
            r.t,
            truth.pose.x,
            truth.pose.y,
            truth.pose.yaw,
            truth.twist.vx,
            truth.twist.vy,
            truth.twist.yaw_rate,
            truth.accel.ax,
        ] {
            put(&mut out, v);
        }
        let _ = write!(out, ",{},{}", r.lane_id, r.mode.label());
        for v in [
            r.cost,
            r.init.pose.x,
            r.init.pose.y,
            r.init.pose.yaw,
            r.init.twist.vx,
            r.eps.x,
            r.eps.y,
            r.eps.yaw,
            r.step.reading.speed_meas,
            r.step.reading.yaw_rate_meas,
            r.step.true_speed,
            r.step.true_yaw_rate,
            r.step.estimate.x,
            r.step.estimate.y,
            r.step.estimate.yaw,
            r.true_change.x,
            r.true_change.y,
            r.true_change.yaw,
            r.min_gap,
        ] {
            put(&mut out, v);
        }
        out.push(',');
        if r.nearest_obstacle != usize::MAX {
            let _ = write!(out, "{}", r.nearest_obstacle);
        }
        for v in [r.off_road_m, r.s_ref, r.d_ref] {
            put(&mut out, v);
        }
        let _ = write!(out, ",{}", r.obstacles_nan);
        if tracked {
            let t = r.tracking.unwrap_or_default();
            for v in [t.lon_m, t.lat_m, t.yaw_rad, t.steer_rad, t.accel_m_s2] {
                put(&mut out, v);
            }
        }
        out.push('\n');
    }
    out
}

fn stats_json(s: &SeriesStats) -> Value {
    json!({ "mean": s.mean, "std": s.std, "max_abs": s.max_abs })
}

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The settings of a run as JSON (scene, profile, sensors, estimator, mode, seed).
pub fn settings_json(
    scene: &Scene,
    profile: &Profile,
    sensors: &SensorModel,
    config: &EpisodeConfig,
    seed: EpisodeSeed,
) -> Value {
    json!({
        "scene": scene.name,
        "profile": profile.to_json(),
        "mode": config.mode.name(),
        "estimator": config.estimator.name(),
        "frame_limit": config.frame_limit,
        "seed": { "master": seed.master, "replicate": seed.replicate },
        "sensors": {
            "speed_offset_mps": sensors.speed.offset,
            "speed_sigma_mps": sensors.speed.sigma,
            "speed_drift_q": sensors.speed.drift_q,
            "speed_scale_error": sensors.speed.scale_error,
            "yaw_rate_offset_radps": sensors.yaw_rate.offset,
            "yaw_rate_offset_degps": sensors.yaw_rate.offset.to_degrees(),
            "yaw_rate_sigma_radps": sensors.yaw_rate.sigma,
            "yaw_rate_sigma_degps": sensors.yaw_rate.sigma.to_degrees(),
            "yaw_rate_drift_q": sensors.yaw_rate.drift_q,
            "yaw_rate_scale_error": sensors.yaw_rate.scale_error,
        },
    })
}

/// The summary of one episode: outcome, metrics and the resolved settings.
pub fn summary_json(ep: &Episode, m: &EpisodeMetrics, rule: &FailureRule, settings: Value) -> Value {
    json!({
        "outcome": m.outcome.name(),
        "failure": m.is_failure(rule),
        "frames": m.frames,
        "end_time": m.end_time,
        "first_collision_time": opt(m.first_collision_time),
        "first_off_road_time": opt(m.first_off_road_time),
        "max_off_road_m": m.max_off_road_m,
        "min_gap_m": finite_or_null(m.min_gap_m),
        "lane_changes": m.lane_changes,
        "divider_crossings_same_lane": m.divider_crossings_same_lane,
        "lane_departures": m.lane_departures,
        "lane_departure_max_m": m.lane_departure_max_m,
        "first_lane_departure_time": opt(m.first_lane_departure_time),
        "lane_departure_time_s": m.lane_departure_time_s,
        "failure_rule": rule.to_json(),
        "eps_x_m": stats_json(&m.eps_x),
        "eps_y_m": stats_json(&m.eps_y),
        "eps_yaw_rad": stats_json(&m.eps_yaw),
        "eps_norm_max": m.eps_norm_max,
        "heading_scale_m_per_rad": m.heading_scale_m_per_rad,
        "final_state": {
            "x": ep.final_truth.pose.x, "y": ep.final_truth.pose.y, "yaw": ep.final_truth.pose.yaw,
            "vx": ep.final_truth.twist.vx,
        },
        "error": ep.error,
        "settings": settings,
    })
}
