//! `driftsweep run`: one episode, its trace and summary.

use super::{bad, check_flag, prepare_out_dir, write_atomic, Failure};
use anyhow::{anyhow, Context};
use driftsweep::episode::{self, EpisodeConfig, EpisodeSeed, PlanningMode};
use driftsweep::metrics::episode_metrics;
use driftsweep::profile::Profile;
use driftsweep::results::{settings_json, summary_json, trace_csv};
use driftsweep::scene::Scene;
use driftsweep::sensors::datasheet::{parse_sensor_file, SensorSuite};
use driftsweep::sensors::{Estimator, SensorModel};
use driftsweep::sweep::AxisKind;
use driftsweep::vehicle::tracked::TrackedSetup;
use driftsweep::vehicle::{parse_vehicle_file, Truth, Vehicle};
use std::path::Path;

/// Reads a scene file, naming it in every error.
fn load_scene(path: &Path) -> Result<Scene, Failure> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading scene file {}", path.display()))
        .map_err(bad)?;
    Scene::from_json(&text, &path.display().to_string()).map_err(bad)
}

/// Resolves `reference`, `clean` or a profile file.
pub fn load_profile(spec: &str) -> Result<Profile, Failure> {
    if let Some(p) = Profile::preset(spec) {
        return Ok(p);
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(bad(anyhow!(
            "--profile: `{spec}` is neither a preset (reference, clean) nor an existing file"
        )));
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading profile file {spec}"))
        .map_err(bad)?;
    Profile::from_toml(&text, spec).map_err(bad)
}

pub fn run(args: crate::RunArgs) -> Result<(), Failure> {
    let scene = load_scene(&args.scene)?;
    let profile = load_profile(&args.profile)?;
    let (sensors, truth) = sensors_and_truth(&args, &profile)?;
    let config = episode_config(&args)?;
    let seed = EpisodeSeed {
        master: args.seed,
        replicate: args.replicate,
    };
    prepare_out_dir(&args.out)?;

    let ep = episode::run_with_truth(&scene, &profile, &sensors, &config, seed, &truth)
        .with_context(|| format!("scene file {}", args.scene.display()))
        .map_err(bad)?;
    let road = scene
        .road(profile.switches.projection, profile.switches.waypoint_filter)
        .map_err(|e| bad(anyhow!(e)))?;
    let metrics = episode_metrics(&ep, scene.lane_width, road.left_edge_offset_m, road.lanes.len());
    let mut settings = settings_json(&scene, &profile, &sensors, &config, seed);
    add_run_settings(&mut settings, &args, &truth);
    let summary = summary_json(&ep, &metrics, &driftsweep::failure::FailureRule::default(), settings);
    let trace_path = args.out.join("trace.csv");
    let summary_path = args.out.join("summary.json");
    write_atomic(&trace_path, trace_csv(&ep).as_bytes()).map_err(Failure::Runtime)?;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Failure::Runtime(e.into()))? + "\n";
    write_atomic(&summary_path, text.as_bytes()).map_err(Failure::Runtime)?;

    let (first, changes) = plan_changes(&ep);
    crate::outln!(
        "{} ({} profile, {} truth, {} planning, {} estimator; speed offset {} m/s, σ {} m/s; yaw-rate offset {} rad/s = {:.3} deg/s, σ {} rad/s; seed {}): \
         outcome {} after {} frames ({:.1} s). Started {}{}{}. Min gap {} m, max road departure {:.3} m, \
         max |ε| = ({:.4} m, {:.4} m, {:.5} rad){}. Wrote {} and {}.",
        scene.name,
        profile.name,
        truth.name(),
        config.mode.name(),
        config.estimator.name(),
        sensors.speed.offset,
        sensors.speed.sigma,
        sensors.yaw_rate.offset,
        sensors.yaw_rate.offset.to_degrees(),
        sensors.yaw_rate.sigma,
        args.seed,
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
        tracking_text(&ep),
        trace_path.display(),
        summary_path.display(),
    );
    if args.render {
        super::render(&args.out, &ep, &road, config.mode, &scene.name)?;
    }
    Ok(())
}

/// The episode configuration of `run`'s flags (`--frame-limit` checked).
fn episode_config(args: &crate::RunArgs) -> Result<EpisodeConfig, Failure> {
    if episode::check_frame_limit(args.frame_limit).is_err() {
        return Err(bad(anyhow!(
            "--frame-limit: must be in [1, {}], got {}",
            episode::MAX_FRAME_LIMIT,
            args.frame_limit
        )));
    }
    Ok(EpisodeConfig {
        mode: match args.mode {
            crate::ModeArg::Local => PlanningMode::Local,
            crate::ModeArg::Global => PlanningMode::Global,
        },
        estimator: match args.estimator {
            crate::EstimatorArg::PlannedPlusNoise => Estimator::PlannedPlusNoise,
            crate::EstimatorArg::DeadReckoning => Estimator::DeadReckoningArc,
            crate::EstimatorArg::DeadReckoningEuler => Estimator::DeadReckoningEuler,
            crate::EstimatorArg::Accelerometer => Estimator::Accelerometer,
        },
        frame_limit: args.frame_limit,
        collect_candidates: args.render,
        off_road: Default::default(),
    })
}

/// `run`'s own entries of the summary's settings: the truth and the sensor and vehicle files.
fn add_run_settings(settings: &mut serde_json::Value, args: &crate::RunArgs, truth: &Truth) {
    if let Some(map) = settings.as_object_mut() {
        map.insert("truth".into(), truth.name().into());
        if let Some(path) = &args.sensors {
            map.insert("sensors_file".into(), path.display().to_string().into());
        }
        if let Some(path) = &args.vehicle {
            map.insert("vehicle_file".into(), path.display().to_string().into());
        }
    }
}

/// The first plan (mode and lane) and every later change of mode or lane, for the summary line.
fn plan_changes(ep: &driftsweep::episode::Episode) -> (String, Vec<String>) {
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

/// The per-frame sensor model and the truth of `run`: `--sensors FILE` (a datasheet file; under
/// the executed truth its per-frame equivalent), `--paper-baseline`, then each error flag that
/// is given overrides its parameter (under the tracked truth as the datasheet equivalent). No
/// file and no flag: ideal sensors.
fn sensors_and_truth(args: &crate::RunArgs, profile: &Profile) -> Result<(SensorModel, Truth), Failure> {
    let frame_s = profile.hyper.dt;
    let read = |path: &Path, what: &str| {
        std::fs::read_to_string(path)
            .with_context(|| format!("--{what}: reading {}", path.display()))
            .map_err(bad)
    };
    let tracked = matches!(args.truth, crate::TruthArg::Tracked);
    let mut suite = match &args.sensors {
        Some(path) => parse_sensor_file(&read(path, "sensors")?, &path.display().to_string(), frame_s).map_err(bad)?,
        None => SensorSuite::ideal(),
    };
    let base = match (&args.sensors, args.paper_baseline) {
        (Some(_), _) => suite.frame_equivalent(frame_s),
        (None, true) => SensorModel::paper_baseline(),
        (None, false) => SensorModel::default(),
    };
    if args.sensors.is_none() && args.paper_baseline {
        for kind in [
            AxisKind::SpeedOffset,
            AxisKind::SpeedSigma,
            AxisKind::YawRateOffset,
            AxisKind::YawRateSigma,
        ] {
            suite.set_frame_parameter(kind.name(), frame_value(&base, kind), frame_s);
        }
    }
    // A flag that is given wins over the file and --paper-baseline, even when it is 0; each goes
    // through the same range check as the sweep-file axis of the same name.
    let mut sensors = base;
    for (flag, given, kind) in [
        ("speed-offset", args.speed_offset, AxisKind::SpeedOffset),
        ("speed-sigma", args.speed_sigma, AxisKind::SpeedSigma),
        ("yaw-rate-offset", args.yaw_rate_offset, AxisKind::YawRateOffset),
        ("yaw-rate-sigma", args.yaw_rate_sigma, AxisKind::YawRateSigma),
    ] {
        if let Some(v) = given {
            let (lo, hi, _) = kind.range();
            let v = check_flag(flag, v, lo, hi, kind.unit())?;
            set_frame_value(&mut sensors, kind, v);
            suite.set_frame_parameter(kind.name(), v, frame_s);
        }
    }
    let truth = if tracked {
        let vehicle = match &args.vehicle {
            Some(path) => {
                parse_vehicle_file(&read(path, "vehicle")?, &path.display().to_string(), frame_s).map_err(bad)?
            }
            None => Vehicle::midsize(),
        };
        Truth::Tracked(TrackedSetup {
            vehicle,
            sensors: suite,
        })
    } else {
        if args.vehicle.is_some() {
            return Err(bad(anyhow!(
                "--vehicle: only with --truth tracked (the executed truth has no vehicle)"
            )));
        }
        Truth::Executed
    };
    Ok((sensors, truth))
}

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

/// ", max tracking error ..." for a tracked episode, empty otherwise.
fn tracking_text(ep: &driftsweep::episode::Episode) -> String {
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
