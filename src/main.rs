//! The `driftsweep` command line: argument parsing, file IO, progress, printing and exit codes.
//! Everything else lives in the library. Exit codes (`EXIT_CODES`): 0 success or PASS, 1 a FAIL /
//! regression verdict, 2 bad input, 3 an INCONCLUSIVE verdict, 4 a runtime failure.

mod cli;

use clap::{Parser, Subcommand, ValueEnum};
use cli::Failure;
use driftsweep::episode::DEFAULT_FRAME_LIMIT;
use std::path::PathBuf;
use std::process::ExitCode;

/// The exit codes of every command, printed by `--help`.
const EXIT_CODES: &str = "Exit codes:
  0  success (validate: PASS; compare/trend: no significant change)
  1  a verdict: validate FAIL, compare/trend found a significant change
  2  bad input (a file, key or flag out of range; named in the message)
  3  validate INCONCLUSIVE (the episode budget ran out)
  4  runtime failure (I/O error, full disk, results folder locked by another run)";

#[derive(Parser, Debug)]
#[command(
    name = "driftsweep",
    version,
    about = "Monte-Carlo stability sweeps of local Frenet planning without absolute localization",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one episode and write DIR/trace.csv and DIR/summary.json.
    Run(RunArgs),
    /// Run a sweep file: every cell × replicate, in parallel, into a results folder.
    Sweep(cli::sweep::SweepArgs),
    /// Merge the folders of a sharded sweep into the files a single run writes.
    Merge(cli::sweep::MergeArgs),
    /// Rerun one unit of a sweep bit-exactly and write its trace.
    Replay(cli::sweep::ReplayArgs),
    /// Draw the heatmaps and write limits.json, report.md and report.html of a results folder.
    Report(cli::report::ReportArgs),
    /// Validate a sensor spec: PASS (exit 0), FAIL (1) or INCONCLUSIVE (3).
    Validate(cli::validate::ValidateArgs),
    /// List the cells whose failure rate changed significantly between two runs (exit 1 if any).
    Compare(cli::compare::CompareArgs),
    /// Stability limits over nightly results folders in date order: charts, trend.html and
    /// trend.json (exit 1 if the latest run moved a limit significantly).
    Trend(cli::trend::TrendArgs),
    /// Refine one stability limit adaptively (bisection with sequential tests).
    Limit(cli::validate::LimitArgs),
    /// Measure the performance figures of the README: episode times, sweep throughput on 1 and
    /// 2 threads, peak memory of a 10^3- and a 10^5-episode sweep.
    Bench(cli::bench::BenchArgs),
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
    /// The paper's accelerometer form on datasheet samples (needs --truth tracked).
    Accelerometer,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TruthArg {
    /// The ego jumps to the planned next state (the paper's simplification).
    Executed,
    /// A kinematic bicycle under a tracking controller, sensors sampled from its motion.
    Tracked,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Scene file (published JSON format, optional `stop_target`).
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// Planner profile: `reference` (the default of every command), `clean` or a profile TOML file.
    #[arg(long, default_value = driftsweep::profile::DEFAULT_PROFILE, value_name = "reference|clean|FILE")]
    profile: String,
    #[arg(long, value_enum, default_value = "local")]
    mode: ModeArg,
    /// Speed sensor offset μ_v [m/s].
    #[arg(long, allow_negative_numbers = true, value_name = "M/S")]
    speed_offset: Option<f64>,
    /// Speed sensor noise σ_v [m/s].
    #[arg(long, allow_negative_numbers = true, value_name = "M/S")]
    speed_sigma: Option<f64>,
    /// Yaw-rate sensor offset μ_ω [rad/s] (0.01 rad/s = 0.573 deg/s).
    #[arg(long, allow_negative_numbers = true, value_name = "RAD/S")]
    yaw_rate_offset: Option<f64>,
    /// Yaw-rate sensor noise σ_ω [rad/s].
    #[arg(long, allow_negative_numbers = true, value_name = "RAD/S")]
    yaw_rate_sigma: Option<f64>,
    /// Use the paper's baseline errors (μ_v −0.1, σ_v 0.1 m/s, μ_ω 0.01, σ_ω 0.03 rad/s) unless
    /// a flag above overrides one of them.
    #[arg(long)]
    paper_baseline: bool,
    #[arg(long, value_enum, default_value = "planned_plus_noise")]
    estimator: EstimatorArg,
    /// How the true ego moves: `executed` (jumps to the planned state) or `tracked` (a vehicle
    /// follows the plan).
    #[arg(long, value_enum, default_value = "executed")]
    truth: TruthArg,
    /// Vehicle file (sweeps/vehicles/*.toml) of the tracked truth; default the bundled mid-size car.
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// Datasheet sensor file (sweeps/sensors/*.toml); without it and without error flags the
    /// sensors are ideal.
    #[arg(long, value_name = "FILE")]
    sensors: Option<PathBuf>,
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
    /// Also draw the episode (views per frame as PNG and GIF, sensor plots, error box plots).
    #[arg(long)]
    render: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => cli::run::run(args),
        Command::Sweep(args) => cli::sweep::sweep(args),
        Command::Merge(args) => cli::sweep::merge(args),
        Command::Replay(args) => cli::sweep::replay(args),
        Command::Report(args) => cli::report::report(args),
        Command::Validate(args) => cli::validate::validate(args),
        Command::Compare(args) => cli::compare::compare(args),
        Command::Trend(args) => cli::trend::run_trend(args),
        Command::Limit(args) => cli::validate::limit(args),
        Command::Bench(args) => cli::bench::bench(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(e)) => {
            crate::errln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(e)) => {
            crate::errln!("error: {e:#}");
            ExitCode::from(4)
        }
        Err(Failure::Verdict(code)) => ExitCode::from(code),
    }
}
