//! The settings of one `driftsweep run` episode (issue 9): the per-frame sensor model and the
//! truth from a datasheet suite, `--paper-baseline` and the error flags (each through the range
//! check of the sweep axis of the same name, [`AxisKind::range`]), the episode configuration
//! (the frame limit checked once, by [`episode::check_frame_limit`]), and the summary line.
//! Values in, values out: the caller reads the files.

use crate::episode::{self, Episode, EpisodeConfig, PlanningMode};
use crate::error::{Classify, ErrorClass};
use crate::metrics::EpisodeMetrics;
use crate::sensors::datasheet::SensorSuite;
use crate::sensors::{Estimator, SensorModel};
use crate::sweep::AxisKind;
use crate::vehicle::tracked::TrackedSetup;
use crate::vehicle::{Truth, Vehicle};

/// The four per-frame error flags of `run` (None: not given; a given 0 still overrides).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SensorFlags {
    /// μ_v [m/s].
    pub speed_offset: Option<f64>,
    /// σ_v [m/s].
    pub speed_sigma: Option<f64>,
    /// μ_ω [rad/s].
    pub yaw_rate_offset: Option<f64>,
    /// σ_ω [rad/s].
    pub yaw_rate_sigma: Option<f64>,
}

/// A bad `run` setting, named by its flag with the accepted range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunSettingsError {
    #[error("--{flag}: must be a finite number in [{lo}, {hi}] {unit}, got {value}")]
    OutOfRange {
        flag: &'static str,
        value: f64,
        lo: f64,
        hi: f64,
        unit: &'static str,
    },
    #[error("--frame-limit: must be in [1, {max}], got {0}", max = episode::MAX_FRAME_LIMIT)]
    FrameLimit(usize),
    #[error("--vehicle: only with --truth tracked (the executed truth has no vehicle)")]
    VehicleNeedsTrackedTruth,
}

impl Classify for RunSettingsError {
    fn class(&self) -> ErrorClass {
        ErrorClass::BadInput
    }
}

/// The per-frame parameters the flags and `--paper-baseline` set, with their flags.
const FRAME_PARAMETERS: [(&str, AxisKind); 4] = [
    ("speed-offset", AxisKind::SpeedOffset),
    ("speed-sigma", AxisKind::SpeedSigma),
    ("yaw-rate-offset", AxisKind::YawRateOffset),
    ("yaw-rate-sigma", AxisKind::YawRateSigma),
];

fn frame_value(m: &SensorModel, kind: AxisKind) -> f64 {
    match kind {
        AxisKind::SpeedOffset => m.speed.offset,
        AxisKind::SpeedSigma => m.speed.sigma,
        AxisKind::YawRateOffset => m.yaw_rate.offset,
        _ => m.yaw_rate.sigma,
    }
}

fn set_frame_value(m: &mut SensorModel, kind: AxisKind, v: f64) {
    match kind {
        AxisKind::SpeedOffset => m.speed.offset = v,
        AxisKind::SpeedSigma => m.speed.sigma = v,
        AxisKind::YawRateOffset => m.yaw_rate.offset = v,
        _ => m.yaw_rate.sigma = v,
    }
}

/// The per-frame sensor model and the datasheet suite of a run: `file_suite` (a datasheet file;
/// the model is its per-frame equivalent), else `paper_baseline`, then each given flag overrides
/// its parameter in both. No file and no flag: ideal sensors. `frame_s` is the profile's dt.
pub fn run_sensors(
    file_suite: Option<SensorSuite>,
    paper_baseline: bool,
    flags: &SensorFlags,
    frame_s: f64,
) -> Result<(SensorModel, SensorSuite), RunSettingsError> {
    let from_file = file_suite.is_some();
    let mut suite = file_suite.unwrap_or_else(SensorSuite::ideal);
    let base = match (from_file, paper_baseline) {
        (true, _) => suite.frame_equivalent(frame_s),
        (false, true) => SensorModel::paper_baseline(),
        (false, false) => SensorModel::default(),
    };
    if !from_file && paper_baseline {
        for (_, kind) in FRAME_PARAMETERS {
            suite.set_frame_parameter(kind.name(), frame_value(&base, kind), frame_s);
        }
    }
    let mut sensors = base;
    let given = [
        flags.speed_offset,
        flags.speed_sigma,
        flags.yaw_rate_offset,
        flags.yaw_rate_sigma,
    ];
    for ((flag, kind), given) in FRAME_PARAMETERS.into_iter().zip(given) {
        if let Some(value) = given {
            let (lo, hi, _) = kind.range();
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(RunSettingsError::OutOfRange {
                    flag,
                    value,
                    lo,
                    hi,
                    unit: kind.unit(),
                });
            }
            set_frame_value(&mut sensors, kind, value);
            suite.set_frame_parameter(kind.name(), value, frame_s);
        }
    }
    Ok((sensors, suite))
}

/// The truth of a run: `tracked` with the vehicle (`vehicle` reads the given vehicle file, and
/// is called only for the tracked truth; None: the mid-size car) and the suite, else the executed
/// truth, which has no vehicle.
pub fn run_truth<E: From<RunSettingsError>>(
    tracked: bool,
    vehicle: Option<impl FnOnce() -> Result<Vehicle, E>>,
    suite: SensorSuite,
) -> Result<Truth, E> {
    match (tracked, vehicle) {
        (true, vehicle) => Ok(Truth::Tracked(TrackedSetup {
            vehicle: match vehicle {
                Some(read) => read()?,
                None => Vehicle::midsize(),
            },
            sensors: suite,
        })),
        (false, Some(_)) => Err(RunSettingsError::VehicleNeedsTrackedTruth.into()),
        (false, None) => Ok(Truth::Executed),
    }
}

/// The episode configuration of a run, the frame limit checked.
pub fn episode_config(
    mode: PlanningMode,
    estimator: Estimator,
    frame_limit: usize,
    collect_candidates: bool,
) -> Result<EpisodeConfig, RunSettingsError> {
    episode::check_frame_limit(frame_limit).map_err(|_| RunSettingsError::FrameLimit(frame_limit))?;
    Ok(EpisodeConfig {
        mode,
        estimator,
        frame_limit,
        collect_candidates,
        off_road: Default::default(),
    })
}

/// `run`'s own entries of the summary's settings: the truth and the sensor and vehicle files.
pub fn add_run_settings(
    settings: &mut serde_json::Value,
    truth: &Truth,
    sensors_file: Option<&str>,
    vehicle_file: Option<&str>,
) {
    if let Some(map) = settings.as_object_mut() {
        map.insert("truth".into(), truth.name().into());
        if let Some(path) = sensors_file {
            map.insert("sensors_file".into(), path.into());
        }
        if let Some(path) = vehicle_file {
            map.insert("vehicle_file".into(), path.into());
        }
    }
}

/// The first plan (mode and lane) and every later change of mode or lane, for the summary line.
fn plan_changes(ep: &Episode) -> (String, Vec<String>) {
    let changes: Vec<String> = ep
        .records
        .windows(2)
        .filter(|w| w[0].lane_id != w[1].lane_id || w[0].mode != w[1].mode)
        .map(|w| format!("{} lane {} at {:.1} s", w[1].mode.label(), w[1].lane_id, w[1].t))
        .collect();
    let first = ep
        .records
        .first()
        .map(|r| format!("{} lane {}", r.mode.label(), r.lane_id))
        .unwrap_or_else(|| "no plan".into());
    (first, changes)
}

/// ", max tracking error ..." for a tracked episode, empty otherwise.
fn tracking_text(ep: &Episode) -> String {
    let (mut lon, mut lat) = (0.0f64, 0.0f64);
    let mut any = false;
    for t in ep.records.iter().filter_map(|r| r.tracking) {
        any = true;
        lon = lon.max(t.lon_m.abs());
        lat = lat.max(t.lat_m.abs());
    }
    if any {
        format!(", max tracking error {lon:.4} m along, {lat:.4} m lateral")
    } else {
        String::new()
    }
}

/// What a run was (for its summary line).
pub struct RunDescription<'a> {
    pub scene: &'a str,
    pub profile: &'a str,
    pub truth: &'a Truth,
    pub config: &'a EpisodeConfig,
    pub sensors: &'a SensorModel,
    pub seed: u64,
}

/// The summary line of a run: settings, outcome, plan changes, gaps and ε, and the files written.
pub fn summary_line(d: &RunDescription<'_>, ep: &Episode, metrics: &EpisodeMetrics, written: [&str; 2]) -> String {
    let (first, changes) = plan_changes(ep);
    format!(
        "{} ({} profile, {} truth, {} planning, {} estimator; speed offset {} m/s, σ {} m/s; yaw-rate offset {} rad/s = {:.3} deg/s, σ {} rad/s; seed {}): \
         outcome {} after {} frames ({:.1} s). Started {}{}{}. Min gap {} m, max road departure {:.3} m, \
         max |ε| = ({:.4} m, {:.4} m, {:.5} rad){}. Wrote {} and {}.",
        d.scene,
        d.profile,
        d.truth.name(),
        d.config.mode.name(),
        d.config.estimator.name(),
        d.sensors.speed.offset,
        d.sensors.speed.sigma,
        d.sensors.yaw_rate.offset,
        d.sensors.yaw_rate.offset.to_degrees(),
        d.sensors.yaw_rate.sigma,
        d.seed,
        ep.outcome.name(),
        ep.frames,
        ep.end_time,
        first,
        if changes.is_empty() { "" } else { ", then " },
        changes.join(", "),
        if metrics.min_gap_m.is_finite() { format!("{:.3}", metrics.min_gap_m) } else { "n/a".into() },
        metrics.max_off_road_m,
        metrics.eps_x.max_abs,
        metrics.eps_y.max_abs,
        metrics.eps_yaw.max_abs,
        tracking_text(ep),
        written[0],
        written[1],
    )
}
