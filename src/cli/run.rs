//! `driftsweep run`: one episode, its trace and summary. The settings are built by
//! `driftsweep::run_settings` (range checks, sensor model, truth, summary line); this file reads
//! the files, writes the outputs and maps errors to exit codes.

use super::{bad, classified, prepare_out_dir, Failure};
use anyhow::{anyhow, Context};
use clap::ValueEnum;
use driftsweep::episode::{self, EpisodeSeed, PlanningMode};
use driftsweep::metrics::episode_metrics;
use driftsweep::profile::Profile;
use driftsweep::results::run_dir::write_atomic;
use driftsweep::results::{settings_json, summary_json, trace_csv};
use driftsweep::run_settings::{self as settings, RunDescription, RunSettingsError, SensorFlags};
use driftsweep::scene::Scene;
use driftsweep::sensors::datasheet::parse_sensor_file;
use driftsweep::sensors::Estimator;
use driftsweep::vehicle::parse_vehicle_file;
use std::path::Path;

impl From<RunSettingsError> for Failure {
    fn from(e: RunSettingsError) -> Self {
        classified(e)
    }
}

/// Reads a scene file, naming it in every error.
fn load_scene(path: &Path) -> Result<Scene, Failure> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading scene file {}", path.display()))
        .map_err(bad)?;
    Scene::from_json(&text, &path.display().to_string()).map_err(classified)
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
    Profile::from_toml(&text, spec).map_err(classified)
}

/// The library value of a clap value: looked up by the one name the library spells.
fn by_name<T>(value: impl ValueEnum, from_name: fn(&str) -> Option<T>, flag: &str) -> Result<T, Failure> {
    let name = value
        .to_possible_value()
        .map(|v| v.get_name().to_string())
        .unwrap_or_default();
    from_name(&name).ok_or_else(|| bad(anyhow!("--{flag}: unknown `{name}`")))
}

fn read(path: &Path, what: &str) -> Result<String, Failure> {
    std::fs::read_to_string(path)
        .with_context(|| format!("--{what}: reading {}", path.display()))
        .map_err(bad)
}

pub fn run(args: crate::RunArgs) -> Result<(), Failure> {
    let scene = load_scene(&args.scene)?;
    let profile = load_profile(&args.profile)?;
    let frame_s = profile.hyper.dt;
    let file_suite = match &args.sensors {
        Some(path) => {
            Some(parse_sensor_file(&read(path, "sensors")?, &path.display().to_string(), frame_s).map_err(classified)?)
        }
        None => None,
    };
    let flags = SensorFlags {
        speed_offset: args.speed_offset,
        speed_sigma: args.speed_sigma,
        yaw_rate_offset: args.yaw_rate_offset,
        yaw_rate_sigma: args.yaw_rate_sigma,
    };
    let (sensors, suite) = settings::run_sensors(file_suite, args.paper_baseline, &flags, frame_s)?;
    let vehicle = args.vehicle.as_ref().map(|path| {
        move || parse_vehicle_file(&read(path, "vehicle")?, &path.display().to_string(), frame_s).map_err(classified)
    });
    let truth = settings::run_truth(matches!(args.truth, crate::TruthArg::Tracked), vehicle, suite)?;
    let mode = by_name(args.mode, PlanningMode::from_name, "mode")?;
    let estimator = by_name(args.estimator, Estimator::from_name, "estimator")?;
    let config = settings::episode_config(mode, estimator, args.frame_limit, args.render)?;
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
        .map_err(classified)?;
    let metrics = episode_metrics(&ep, scene.lane_width, road.left_edge_offset_m, road.lanes.len());
    let mut run_settings = settings_json(&scene, &profile, &sensors, &config, seed);
    let file_name = |p: &Option<std::path::PathBuf>| p.as_ref().map(|p| p.display().to_string());
    let (sensors_file, vehicle_file) = (file_name(&args.sensors), file_name(&args.vehicle));
    settings::add_run_settings(
        &mut run_settings,
        &truth,
        sensors_file.as_deref(),
        vehicle_file.as_deref(),
    );
    let summary = summary_json(
        &ep,
        &metrics,
        &driftsweep::failure::FailureRule::default(),
        run_settings,
    );
    let trace_path = args.out.join("trace.csv");
    let summary_path = args.out.join("summary.json");
    write_atomic(&trace_path, trace_csv(&ep).as_bytes()).map_err(classified)?;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| Failure::Runtime(e.into()))? + "\n";
    write_atomic(&summary_path, text.as_bytes()).map_err(classified)?;
    let d = RunDescription {
        scene: &scene.name,
        profile: &profile.name,
        truth: &truth,
        config: &config,
        sensors: &sensors,
        seed: args.seed,
    };
    let written = [trace_path.display().to_string(), summary_path.display().to_string()];
    crate::outln!(
        "{}",
        settings::summary_line(&d, &ep, &metrics, [&written[0], &written[1]])
    );
    if args.render {
        super::render(&args.out, &ep, &road, config.mode, &scene.name)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_and_estimator_flag_value_names_a_library_value_issue9() {
        for m in crate::ModeArg::value_variants() {
            assert!(by_name(*m, PlanningMode::from_name, "mode").is_ok(), "{m:?}");
        }
        for e in crate::EstimatorArg::value_variants() {
            assert!(by_name(*e, Estimator::from_name, "estimator").is_ok(), "{e:?}");
        }
    }
}
