//! `driftsweep run`: one episode, its trace and summary.

use super::{bad, check_flag, prepare_out_dir, write_atomic, Failure};
use anyhow::{anyhow, Context};
use driftsweep::episode::{self, EpisodeConfig, EpisodeSeed, PlanningMode};
use driftsweep::metrics::episode_metrics;
use driftsweep::profile::Profile;
use driftsweep::results::{settings_json, summary_json, trace_csv};
use driftsweep::scene::Scene;
use driftsweep::sensors::{Estimator, SensorError, SensorModel};
use driftsweep::sweep::AxisKind;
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
    let base = if args.paper_baseline {
        SensorModel::paper_baseline()
    } else {
        SensorModel::default()
    };
    // A flag that is given wins over --paper-baseline, even when it is 0; each goes through the
    // same range check as the sweep-file axis of the same name.
    let flag = |name: &str, given: Option<f64>, baseline: f64, kind: AxisKind| -> Result<f64, Failure> {
        let (lo, hi, _) = kind.range();
        check_flag(name, given.unwrap_or(baseline), lo, hi, kind.unit())
    };
    let sensors = SensorModel {
        speed: SensorError {
            offset: flag(
                "speed-offset",
                args.speed_offset,
                base.speed.offset,
                AxisKind::SpeedOffset,
            )?,
            sigma: flag("speed-sigma", args.speed_sigma, base.speed.sigma, AxisKind::SpeedSigma)?,
            ..Default::default()
        },
        yaw_rate: SensorError {
            offset: flag(
                "yaw-rate-offset",
                args.yaw_rate_offset,
                base.yaw_rate.offset,
                AxisKind::YawRateOffset,
            )?,
            sigma: flag(
                "yaw-rate-sigma",
                args.yaw_rate_sigma,
                base.yaw_rate.sigma,
                AxisKind::YawRateSigma,
            )?,
            ..Default::default()
        },
    };
    if episode::check_frame_limit(args.frame_limit).is_err() {
        return Err(bad(anyhow!(
            "--frame-limit: must be in [1, {}], got {}",
            episode::MAX_FRAME_LIMIT,
            args.frame_limit
        )));
    }
    let config = EpisodeConfig {
        mode: match args.mode {
            crate::ModeArg::Local => PlanningMode::Local,
            crate::ModeArg::Global => PlanningMode::Global,
        },
        estimator: match args.estimator {
            crate::EstimatorArg::PlannedPlusNoise => Estimator::PlannedPlusNoise,
            crate::EstimatorArg::DeadReckoning => Estimator::DeadReckoningArc,
            crate::EstimatorArg::DeadReckoningEuler => Estimator::DeadReckoningEuler,
        },
        frame_limit: args.frame_limit,
        collect_candidates: args.render,
        off_road: Default::default(),
    };
    let seed = EpisodeSeed {
        master: args.seed,
        replicate: args.replicate,
    };
    prepare_out_dir(&args.out)?;

    let ep = episode::run(&scene, &profile, &sensors, &config, seed)
        .with_context(|| format!("scene file {}", args.scene.display()))
        .map_err(bad)?;
    let road = scene
        .road(profile.switches.projection, profile.switches.waypoint_filter)
        .map_err(|e| bad(anyhow!(e)))?;
    let metrics = episode_metrics(&ep, scene.lane_width, road.left_edge_offset_m, road.lanes.len());
    let summary = summary_json(
        &ep,
        &metrics,
        &driftsweep::failure::FailureRule::default(),
        settings_json(&scene, &profile, &sensors, &config, seed),
    );
    let trace_path = args.out.join("trace.csv");
    let summary_path = args.out.join("summary.json");
    write_atomic(&trace_path, trace_csv(&ep).as_bytes()).map_err(Failure::Runtime)?;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Failure::Runtime(e.into()))? + "\n";
    write_atomic(&summary_path, text.as_bytes()).map_err(Failure::Runtime)?;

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
    crate::outln!(
        "{} ({} profile, {} planning, {} estimator; speed offset {} m/s, σ {} m/s; yaw-rate offset {} rad/s = {:.3} deg/s, σ {} rad/s; seed {}): \
         outcome {} after {} frames ({:.1} s). Started {}{}{}. Min gap {} m, max road departure {:.3} m, \
         max |ε| = ({:.4} m, {:.4} m, {:.5} rad). Wrote {} and {}.",
        scene.name,
        profile.name,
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
        trace_path.display(),
        summary_path.display(),
    );
    if args.render {
        super::render(&args.out, &ep, &road, config.mode, &scene.name)?;
    }
    Ok(())
}
