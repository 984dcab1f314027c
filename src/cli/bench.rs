//! `driftsweep bench`: the performance figures of the README in one command. The measuring is
//! the library's IO module `driftsweep::bench`; this file checks the flags, prints and writes
//! the JSON.

use super::{bad, classified, runtime, Failure};
use anyhow::Context;
use driftsweep::bench;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Timed runs per episode benchmark (after one warm-up run).
    #[arg(long, default_value_t = 15)]
    runs: usize,
    /// Sweep file of the throughput benchmark.
    #[arg(long, value_name = "FILE", default_value = "sweeps/nightly.toml")]
    sweep: PathBuf,
    /// Units of that sweep per timed run, spread evenly over its grid (0 = all of them).
    #[arg(long, default_value_t = 360)]
    sweep_units: u64,
    /// Episodes of the large memory sweep (the small one has 1000).
    #[arg(long, default_value_t = 100_000)]
    memory_episodes: u64,
    /// Planning frames per episode in the memory sweeps.
    #[arg(long, default_value_t = 10)]
    memory_frames: u64,
    /// Shell command line of the published implementation's noise-free two_lanes episode
    /// (run through `sh -c`, alternating with `driftsweep run`; see README, Performance).
    #[arg(long, value_name = "CMD")]
    published_cmd: Option<String>,
    /// Rounds of the side-by-side process timings (each: one published run, then
    /// `--process-runs` runs of `driftsweep run` per scene and profile).
    #[arg(long, default_value_t = 5)]
    process_rounds: usize,
    /// `driftsweep run` processes per scene, profile and round.
    #[arg(long, default_value_t = 3)]
    process_runs: usize,
    /// Skip the whole-process timings (and the published command).
    #[arg(long)]
    skip_process: bool,
    /// Skip the episode timings.
    #[arg(long)]
    skip_episodes: bool,
    /// Skip the sweep throughput.
    #[arg(long)]
    skip_throughput: bool,
    /// Skip the memory sweeps (the longest part: minutes).
    #[arg(long)]
    skip_memory: bool,
    /// Also write every figure to this JSON file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

pub fn bench(args: BenchArgs) -> Result<(), Failure> {
    let settings = bench::BenchSettings {
        runs: args.runs,
        memory_episodes: args.memory_episodes,
        memory_frames: args.memory_frames,
        process_rounds: args.process_rounds,
        process_runs: args.process_runs,
        published_cmd: args.published_cmd.as_deref(),
    };
    settings.check().map_err(classified)?;
    let machine = bench::machine();
    let date = bench::utc_date();
    crate::outln!(
        "driftsweep bench, {date}, {} ({} cores), commit {}",
        machine["cpu"].as_str().unwrap_or("unknown"),
        machine["cores"],
        machine["commit"].as_str().unwrap_or("unknown")
    );
    let exe = std::env::current_exe()
        .context("locating this binary")
        .map_err(runtime)?;
    let tmp = |what: &str| std::env::temp_dir().join(format!("driftsweep-bench{what}-{}", std::process::id()));
    let mut report = json!({ "machine": machine, "date": date });
    let mut print = |l: &str| crate::outln!("{l}");
    let mut sink = bench::Sink::new(&mut print);
    let mut published_ms = None;
    if !args.skip_process {
        let cfg = bench::SideBySide {
            published_cmd: args.published_cmd.as_deref(),
            rounds: args.process_rounds,
            process_runs: args.process_runs,
        };
        let (figures, published) =
            bench::side_by_side::side_by_side(&cfg, &exe, &tmp("-process"), &mut sink).map_err(classified)?;
        report["processes"] = figures;
        published_ms = published;
    }
    if !args.skip_episodes {
        report["episodes"] = bench::episodes(args.runs, published_ms, &mut sink).map_err(classified)?;
    }
    if !args.skip_throughput {
        let file = &args.sweep;
        let text = std::fs::read_to_string(file)
            .with_context(|| {
                format!(
                    "reading sweep file {} (run from the repository root or pass --sweep)",
                    file.display()
                )
            })
            .map_err(bad)?;
        let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let loaded = driftsweep::results::run_dir::LoadedSweep::from_text_in(&text, &file.display().to_string(), &base)
            .map_err(classified)?;
        report["throughput"] =
            bench::throughput(&loaded.sweep, &file.display().to_string(), args.sweep_units, &mut sink)
                .map_err(classified)?;
    }
    if !args.skip_memory {
        report["memory"] =
            bench::memory(&exe, &tmp(""), args.memory_episodes, args.memory_frames, &mut sink).map_err(classified)?;
    }
    crate::outln!(
        "\nOne run of `driftsweep bench` ({date}, commit {}, {}, {} cores):\n\n{}",
        report["machine"]["commit"].as_str().unwrap_or("unknown"),
        report["machine"]["cpu"].as_str().unwrap_or("unknown"),
        report["machine"]["cores"],
        sink.table.join("\n")
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report).map_err(runtime)?;
        driftsweep::results::run_dir::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
            .map_err(runtime)?;
        crate::outln!("wrote {}", path.display());
    }
    Ok(())
}
