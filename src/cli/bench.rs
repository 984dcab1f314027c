//! `driftsweep bench`: the performance figures of the README in one command.
//!
//! 1. Whole noise-free episodes (two_lanes and the paper's stop scene, both profiles), one
//!    thread, timed in process: median over `--runs` after one warm-up run, and the ratio to
//!    the published implementation's 6.5–7.1 s per two_lanes episode.
//! 2. Sweep throughput on a sweep file (default sweeps/nightly.toml): the same units, spread
//!    evenly over its grid, on 1 and on 2 threads, alternated three times (median of each).
//! 3. Peak memory: this binary runs two real sweeps as child processes, 10³ and 10⁵ episodes on
//!    one grid (short episodes, so that 10⁵ fit in minutes), and their peak resident set sizes
//!    (from their manifests) are compared.

use super::sweep::load_sweep_text;
use super::{bad, runtime, Failure};
use anyhow::{anyhow, Context};
use driftsweep::episode::{run, EpisodeConfig, EpisodeSeed};
use driftsweep::metrics::quantile_sorted;
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
use driftsweep::sweep::{run_units, AxisRange, AxisSpec, AxisValues, SweepSpec};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The published implementation's whole two_lanes episode on this kind of machine [s]
/// (g++ -O3, one thread; the range of its medians).
const PUBLISHED_EPISODE_S: (f64, f64) = (6.5, 7.1);

/// The bundled scenes, so that the benchmark does not depend on the working directory.
const SCENES: [(&str, &str); 2] = [
    ("two_lanes", include_str!("../../sweeps/scenes/two_lanes.json")),
    ("paper_stop", include_str!("../../sweeps/scenes/paper_stop.json")),
];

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
    if args.runs == 0 || args.runs > 10_000 {
        return Err(bad(anyhow!("--runs: must be in [1, 10000], got {}", args.runs)));
    }
    if !(1_000..=10_000_000).contains(&args.memory_episodes) || !args.memory_episodes.is_multiple_of(200) {
        return Err(bad(anyhow!(
            "--memory-episodes: must be a multiple of 200 in [1000, 10000000], got {}",
            args.memory_episodes
        )));
    }
    if !(1..=200).contains(&args.memory_frames) {
        return Err(bad(anyhow!(
            "--memory-frames: must be in [1, 200], got {}",
            args.memory_frames
        )));
    }
    let mut report = json!({ "machine": machine() });
    let mut table: Vec<String> = vec!["| figure | value |".into(), "|---|---|".into()];
    if !args.skip_episodes {
        report["episodes"] = episodes(args.runs, &mut table)?;
    }
    if !args.skip_throughput {
        report["throughput"] = throughput(&args.sweep, args.sweep_units, &mut table)?;
    }
    if !args.skip_memory {
        report["memory"] = memory(args.memory_episodes, args.memory_frames, &mut table)?;
    }
    crate::outln!("\n{}", table.join("\n"));
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report).map_err(runtime)?;
        super::write_atomic(path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))
            .map_err(runtime)?;
        crate::outln!("wrote {}", path.display());
    }
    Ok(())
}

fn machine() -> serde_json::Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    json!({ "cpu": cpu, "cores": cores, "version": env!("CARGO_PKG_VERSION"), "commit": env!("DRIFTSWEEP_GIT_COMMIT") })
}

/// The median (sorts `values`).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    quantile_sorted(values, 0.5)
}

fn episodes(runs: usize, table: &mut Vec<String>) -> Result<serde_json::Value, Failure> {
    let mut out = Vec::new();
    for (name, text) in SCENES {
        let scene = Scene::from_json(text, name).map_err(runtime)?;
        for profile_name in ["reference", "clean"] {
            let profile = Profile::preset(profile_name).ok_or_else(|| runtime(anyhow!("no preset {profile_name}")))?;
            let once = || -> Result<(f64, usize), Failure> {
                let started = Instant::now();
                let ep = run(
                    &scene,
                    &profile,
                    &SensorModel::default(),
                    &EpisodeConfig::default(),
                    EpisodeSeed::default(),
                )
                .map_err(runtime)?;
                Ok((started.elapsed().as_secs_f64() * 1e3, ep.frames))
            };
            let (_, frames) = once()?;
            let mut ms = Vec::with_capacity(runs);
            for _ in 0..runs {
                ms.push(once()?.0);
            }
            let med = median(&mut ms);
            let (lo, hi) = (ms[0], ms[ms.len() - 1]);
            let ratio = (PUBLISHED_EPISODE_S.0 * 1e3 / med, PUBLISHED_EPISODE_S.1 * 1e3 / med);
            crate::outln!(
                "episode {name} {profile_name}: {frames} frames, median {med:.1} ms (min {lo:.1}, max {hi:.1}, {runs} runs): {:.0}-{:.0}x the published {}-{} s",
                ratio.0, ratio.1, PUBLISHED_EPISODE_S.0, PUBLISHED_EPISODE_S.1
            );
            table.push(format!(
                "| noise-free `{name}` episode, `{profile_name}`, 1 thread | {med:.1} ms median ({:.0}–{:.0}× the published {}–{} s) |",
                ratio.0, ratio.1, PUBLISHED_EPISODE_S.0, PUBLISHED_EPISODE_S.1
            ));
            out.push(json!({
                "scene": name, "profile": profile_name, "frames": frames, "runs": runs,
                "median_ms": med, "min_ms": lo, "max_ms": hi,
                "speedup_vs_published": [ratio.0, ratio.1],
            }));
        }
    }
    Ok(json!(out))
}

fn throughput(file: &Path, wanted: u64, table: &mut Vec<String>) -> Result<serde_json::Value, Failure> {
    let text = std::fs::read_to_string(file)
        .with_context(|| {
            format!(
                "reading sweep file {} (run from the repository root or pass --sweep)",
                file.display()
            )
        })
        .map_err(bad)?;
    let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let loaded = load_sweep_text(&text, &file.display().to_string(), &base)?;
    let sweep = &loaded.sweep;
    let total = sweep.units();
    let take = if wanted == 0 { total } else { wanted.min(total) };
    let stride = (total / take.max(1)).max(1);
    let units: Vec<u64> = (0..total).step_by(stride as usize).take(take as usize).collect();
    let mut seconds = [Vec::new(), Vec::new()];
    for round in 0..3 {
        for (slot, threads) in [1usize, 2].into_iter().enumerate() {
            let pool = super::pool(threads)?;
            let started = Instant::now();
            let results = run_units(sweep, &units, &pool);
            let s = started.elapsed().as_secs_f64();
            let errors = results.iter().filter(|r| r.error.is_some()).count();
            crate::outln!(
                "throughput round {}: {} units of {} on {threads} thread(s): {s:.1} s ({:.2} episodes/s, {errors} error rows)",
                round + 1,
                units.len(),
                file.display(),
                units.len() as f64 / s
            );
            seconds[slot].push(s);
        }
    }
    let (t1, t2) = (median(&mut seconds[0]), median(&mut seconds[1]));
    let n = units.len() as f64;
    let (r1, r2) = (n / t1, n / t2);
    table.push(format!(
        "| `{}` throughput ({} units spread over the grid), 1 thread | {r1:.2} episodes/s |",
        file.display(),
        units.len()
    ));
    table.push(format!(
        "| the same on 2 threads | {r2:.2} episodes/s ({:.2} per thread): {:.2}× one thread |",
        r2 / 2.0,
        t1 / t2
    ));
    Ok(json!({
        "sweep": file.display().to_string(), "units": units.len(), "rounds": 3,
        "seconds_1_thread": t1, "seconds_2_threads": t2,
        "episodes_per_s_1_thread": r1, "episodes_per_s_2_threads": r2, "scaling_2_threads": t1 / t2,
    }))
}

/// The memory sweep: 2 scenes × 10 × 10 offsets = 200 cells, `episodes` / 200 replicates.
fn memory_sweep(episodes: u64, frames: u64) -> SweepSpec {
    let range = |start: f64, stop: f64| {
        AxisValues::Range(AxisRange {
            start,
            stop,
            step: None,
            n: Some(10),
        })
    };
    let axis = |key: &str, values| AxisSpec {
        key: key.to_string(),
        values,
    };
    SweepSpec {
        name: format!("bench_memory_{episodes}"),
        scenes: vec!["two_lanes.json".to_string(), "paper_stop.json".to_string()],
        profile: Some("clean".to_string()),
        estimator: Some("planned_plus_noise".to_string()),
        mode: Some("local".to_string()),
        replicates: episodes / 200,
        master_seed: Some(11),
        frame_limit: Some(frames),
        axes: vec![
            axis("speed_offset", range(-1.0, 0.0)),
            axis("yaw_rate_offset", range(0.0, 0.12)),
            axis("speed_sigma", AxisValues::List(vec![0.1])),
            axis("yaw_rate_sigma", AxisValues::List(vec![0.03])),
        ],
        ..SweepSpec::default()
    }
}

fn memory(large: u64, frames: u64, table: &mut Vec<String>) -> Result<serde_json::Value, Failure> {
    let exe = std::env::current_exe()
        .context("locating this binary")
        .map_err(runtime)?;
    let dir = std::env::temp_dir().join(format!("driftsweep-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("creating {}", dir.display()))
        .map_err(runtime)?;
    let result = (|| {
        for (name, text) in SCENES {
            let path = dir.join(format!("{name}.json"));
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        }
        let mut measured = Vec::new();
        for episodes in [1_000, large] {
            let file = dir.join(format!("memory_{episodes}.toml"));
            std::fs::write(&file, memory_sweep(episodes, frames).to_toml()?)
                .with_context(|| format!("writing {}", file.display()))?;
            let out = dir.join(format!("out_{episodes}"));
            let started = Instant::now();
            let status = Command::new(&exe)
                .arg("sweep")
                .arg(&file)
                .args(["--threads", "2", "--out"])
                .arg(&out)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .status()
                .with_context(|| format!("running {} sweep {}", exe.display(), file.display()))?;
            let wall = started.elapsed().as_secs_f64();
            // Exit code 0: the sweep ran; failures of episodes are results, not errors.
            if !status.success() {
                return Err(anyhow!("the {episodes}-episode memory sweep exited with {status}"));
            }
            let manifest_path = out.join("manifest.json");
            let manifest: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(&manifest_path)
                    .with_context(|| format!("reading {}", manifest_path.display()))?,
            )
            .with_context(|| format!("parsing {}", manifest_path.display()))?;
            let peak = manifest["peak_rss_mib"]
                .as_f64()
                .ok_or_else(|| anyhow!("{} has no peak_rss_mib (not Linux?)", manifest_path.display()))?;
            crate::outln!(
                "memory: {episodes} episodes ({frames} frames each, 2 threads): peak RSS {peak:.1} MiB, {wall:.1} s"
            );
            measured.push((episodes, peak, wall));
            std::fs::remove_dir_all(&out).ok();
        }
        Ok(measured)
    })();
    std::fs::remove_dir_all(&dir).ok();
    let measured = result.map_err(runtime)?;
    let (small, big) = (measured[0], measured[1]);
    let ratio = big.1 / small.1;
    table.push(format!(
        "| peak RSS, {} episodes ({frames} frames each, 2 threads) | {:.1} MiB |",
        small.0, small.1
    ));
    table.push(format!(
        "| peak RSS, {} episodes on the same grid | {:.1} MiB: {ratio:.2}× |",
        big.0, big.1
    ));
    Ok(json!({
        "frames_per_episode": frames, "threads": 2,
        "small": { "episodes": small.0, "peak_rss_mib": small.1, "wall_s": small.2 },
        "large": { "episodes": big.0, "peak_rss_mib": big.1, "wall_s": big.2 },
        "ratio": ratio,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_memory_sweep_is_a_valid_sweep_of_200_cells() {
        let text = memory_sweep(1_000, 50).to_toml().expect("toml");
        let resolver = |p: &str| -> Result<String, String> {
            SCENES
                .iter()
                .find(|(name, _)| format!("{name}.json") == p)
                .map(|(_, t)| t.to_string())
                .ok_or_else(|| format!("no scene {p}"))
        };
        let sweep = driftsweep::sweep::Sweep::from_toml(&text, "memory.toml", &resolver).expect("valid");
        assert_eq!((sweep.cells(), sweep.replicates, sweep.frame_limit), (200, 5, 50));
    }
}
