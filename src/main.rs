//! The `driftsweep` command line: argument parsing, file IO, printing and exit codes. Everything
//! else lives in the library. Exit codes: 0 success, 1 runtime failure, 2 bad input.

use anyhow::{anyhow, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use driftsweep::episode::{self, EpisodeConfig, EpisodeSeed, PlanningMode, DEFAULT_FRAME_LIMIT};
use driftsweep::metrics::episode_metrics;
use driftsweep::profile::Profile;
use driftsweep::results::{settings_json, summary_json, trace_csv};
use driftsweep::road::Road;
use driftsweep::scene::Scene;
use driftsweep::sensors::{Estimator, SensorError, SensorModel};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "driftsweep",
    version,
    about = "Monte-Carlo stability sweeps of local Frenet planning without absolute localization"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one episode and write DIR/trace.csv and DIR/summary.json.
    Run(RunArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ModeArg {
    Local,
    Global,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
#[value(rename_all = "snake_case")]
enum EstimatorArg {
    /// The published V2: true pose change plus integrated noise.
    PlannedPlusNoise,
    /// The paper's equation: integrate measured speed and yaw rate as an arc.
    DeadReckoning,
    /// The paper's equation with 50 Euler sub-steps.
    DeadReckoningEuler,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Scene file (published JSON format, optional `stop_target`).
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// Planner profile: `reference`, `clean` or a profile TOML file.
    #[arg(long, default_value = "reference", value_name = "reference|clean|FILE")]
    profile: String,
    #[arg(long, value_enum, default_value = "local")]
    mode: ModeArg,
    /// Speed sensor offset μ_v [m/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_name = "M/S")]
    speed_offset: f64,
    /// Speed sensor noise σ_v [m/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_name = "M/S")]
    speed_sigma: f64,
    /// Yaw-rate sensor offset μ_ω [rad/s] (0.01 rad/s = 0.573 deg/s).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_name = "RAD/S")]
    yaw_rate_offset: f64,
    /// Yaw-rate sensor noise σ_ω [rad/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_name = "RAD/S")]
    yaw_rate_sigma: f64,
    /// Use the paper's baseline errors (μ_v −0.1, σ_v 0.1 m/s, μ_ω 0.01, σ_ω 0.03 rad/s) unless
    /// a flag above overrides one of them.
    #[arg(long)]
    paper_baseline: bool,
    #[arg(long, value_enum, default_value = "planned_plus_noise")]
    estimator: EstimatorArg,
    /// Master seed of the noise streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Replicate index (seeds derive from master seed and replicate).
    #[arg(long, default_value_t = 0)]
    replicate: u64,
    /// Largest number of planning frames (0.1 s each).
    #[arg(long, default_value_t = DEFAULT_FRAME_LIMIT)]
    frame_limit: usize,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// A failure and the exit code it maps to.
enum Failure {
    BadInput(anyhow::Error),
    Runtime(anyhow::Error),
}

fn bad<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::BadInput(e.into())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Reads a scene file, naming it in every error.
fn load_scene(path: &Path) -> Result<Scene, Failure> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading scene file {}", path.display()))
        .map_err(bad)?;
    Scene::from_json(&text, &path.display().to_string()).map_err(bad)
}

/// Resolves `reference`, `clean` or a profile file.
fn load_profile(spec: &str) -> Result<Profile, Failure> {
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

/// Checks that `value` of flag `flag` is finite and within [lo, hi].
fn check_flag(flag: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, Failure> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(bad(anyhow!(
            "--{flag}: must be a finite number in [{lo}, {hi}] {unit}, got {value}"
        )))
    }
}

/// Creates the output folder and proves it is writable before any work is done.
fn prepare_out_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output folder {}", dir.display()))
        .map_err(bad)?;
    let probe = dir.join(".driftsweep-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("output folder {} is not writable", dir.display()))
        .map_err(bad)?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Writes a file atomically (temporary name, then rename).
fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, contents).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

fn run(args: RunArgs) -> Result<(), Failure> {
    let scene = load_scene(&args.scene)?;
    let profile = load_profile(&args.profile)?;
    let base = if args.paper_baseline {
        SensorModel::paper_baseline()
    } else {
        SensorModel::default()
    };
    let pick = |given: f64, default_value: f64, baseline: f64| if given != default_value { given } else { baseline };
    let sensors = SensorModel {
        speed: SensorError {
            offset: check_flag(
                "speed-offset",
                pick(args.speed_offset, 0.0, base.speed.offset),
                -50.0,
                50.0,
                "m/s",
            )?,
            sigma: check_flag(
                "speed-sigma",
                pick(args.speed_sigma, 0.0, base.speed.sigma),
                0.0,
                50.0,
                "m/s",
            )?,
            ..Default::default()
        },
        yaw_rate: SensorError {
            offset: check_flag(
                "yaw-rate-offset",
                pick(args.yaw_rate_offset, 0.0, base.yaw_rate.offset),
                -5.0,
                5.0,
                "rad/s",
            )?,
            sigma: check_flag(
                "yaw-rate-sigma",
                pick(args.yaw_rate_sigma, 0.0, base.yaw_rate.sigma),
                0.0,
                5.0,
                "rad/s",
            )?,
            ..Default::default()
        },
    };
    if !(1..=100_000).contains(&args.frame_limit) {
        return Err(bad(anyhow!(
            "--frame-limit: must be in [1, 100000], got {}",
            args.frame_limit
        )));
    }
    let config = EpisodeConfig {
        mode: match args.mode {
            ModeArg::Local => PlanningMode::Local,
            ModeArg::Global => PlanningMode::Global,
        },
        estimator: match args.estimator {
            EstimatorArg::PlannedPlusNoise => Estimator::PlannedPlusNoise,
            EstimatorArg::DeadReckoning => Estimator::DeadReckoningArc,
            EstimatorArg::DeadReckoningEuler => Estimator::DeadReckoningEuler,
        },
        frame_limit: args.frame_limit,
        collect_candidates: false,
    };
    let seed = EpisodeSeed {
        master: args.seed,
        replicate: args.replicate,
    };
    prepare_out_dir(&args.out)?;

    let ep = episode::run(&scene, &profile, &sensors, &config, seed)
        .with_context(|| format!("scene file {}", args.scene.display()))
        .map_err(bad)?;
    let road = Road::new(
        &scene.waypoints,
        scene.lane_width,
        scene.lanes_left,
        scene.lanes_right,
        profile.switches.projection,
        profile.switches.waypoint_filter,
    )
    .map_err(|e| bad(anyhow!(e)))?;
    let metrics = episode_metrics(&ep, scene.lane_width, road.left_edge_offset_m, road.lanes.len());
    let summary = summary_json(&ep, &metrics, settings_json(&scene, &profile, &sensors, &config, seed));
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
    println!(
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
    Ok(())
}
