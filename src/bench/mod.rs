//! The benchmark harness of `driftsweep bench` (issue 9): the performance figures of the README.
//! An IO module: it reads the clock, `/proc/cpuinfo`, and writes temporary files and spawns child
//! processes (this binary, the published one); the CLI passes the binary's path, a temporary
//! folder and a line printer, and writes the JSON.
//!
//! 1. Whole noise-free episodes (two_lanes and the paper's stop scene, both profiles), one
//!    thread, timed in process: median over `runs` after one warm-up run, and the ratio to
//!    the published implementation's 6.5–7.1 s per two_lanes episode.
//! 2. Sweep throughput on a sweep (default sweeps/nightly.toml): the same units, spread
//!    evenly over its grid, on 1 and on 2 threads, alternated three times (median of each).
//! 3. Peak memory: the binary runs two real sweeps as child processes, 10³ and 10⁵ episodes on
//!    one grid (short episodes, so that 10⁵ fit in minutes), and their peak resident set sizes
//!    (from their manifests) are compared.
//! 4. Whole processes side by side (first, see [`side_by_side`]): with a published command, the
//!    published binary and `driftsweep run` alternately, medians and their ratio.

pub mod side_by_side;

use crate::episode::{run, EpisodeConfig, EpisodeError, EpisodeSeed};
use crate::metrics::quantile_sorted;
use crate::profile::Profile;
use crate::scene::{Scene, SceneError};
use crate::sensors::SensorModel;
use crate::sweep::{run_units, thread_pool, AxisRange, AxisSpec, AxisValues, Sweep, SweepError, SweepSpec};
use serde_json::json;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

pub use side_by_side::{SideBySide, PUBLISHED_EPISODE_S};

/// The bundled scenes, so that the benchmark does not depend on the working directory.
pub const SCENES: [(&str, &str); 2] = [
    ("two_lanes", include_str!("../../sweeps/scenes/two_lanes.json")),
    ("paper_stop", include_str!("../../sweeps/scenes/paper_stop.json")),
];

/// A benchmark that could not run (every one is a runtime failure: the inputs are bundled).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("{what}: {error}")]
    Io { what: String, error: std::io::Error },
    #[error("{0}")]
    Failed(String),
    #[error(transparent)]
    Sweep(#[from] SweepError),
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    #[error(transparent)]
    Scene(#[from] SceneError),
}

impl crate::error::Classify for BenchError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::Runtime
    }
}

/// A flag of `driftsweep bench` outside its range (bad input): the flag, the range, the value.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BenchFlagError(String);

impl crate::error::Classify for BenchFlagError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// The settings of `driftsweep bench` that have ranges, checked before any work.
pub struct BenchSettings<'a> {
    pub runs: usize,
    pub memory_episodes: u64,
    pub memory_frames: u64,
    pub process_rounds: usize,
    pub process_runs: usize,
    pub published_cmd: Option<&'a str>,
}

impl BenchSettings<'_> {
    /// Every range checked, named by its flag.
    pub fn check(&self) -> Result<(), BenchFlagError> {
        let bad = |m: String| Err(BenchFlagError(m));
        if self.runs == 0 || self.runs > 10_000 {
            return bad(format!("--runs: must be in [1, 10000], got {}", self.runs));
        }
        if !(1_000..=10_000_000).contains(&self.memory_episodes) || !self.memory_episodes.is_multiple_of(200) {
            return bad(format!(
                "--memory-episodes: must be a multiple of 200 in [1000, 10000000], got {}",
                self.memory_episodes
            ));
        }
        if !(1..=200).contains(&self.memory_frames) {
            return bad(format!(
                "--memory-frames: must be in [1, 200], got {}",
                self.memory_frames
            ));
        }
        for (flag, v) in [
            ("--process-rounds", self.process_rounds),
            ("--process-runs", self.process_runs),
        ] {
            if !(1..=1000).contains(&v) {
                return bad(format!("{flag}: must be in [1, 1000], got {v}"));
            }
        }
        if self.published_cmd.is_some_and(|c| c.trim().is_empty()) {
            return bad("--published-cmd: must be a non-empty command line".to_string());
        }
        Ok(())
    }
}

/// `what` for an I/O error.
pub(crate) fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> BenchError {
    let what = what.into();
    move |error| BenchError::Io { what, error }
}

/// Where the output goes: progress lines as they happen, and the rows of the closing table.
pub struct Sink<'a> {
    pub line: &'a mut dyn FnMut(&str),
    pub table: Vec<String>,
}

impl<'a> Sink<'a> {
    /// A sink whose table has its header rows.
    pub fn new(line: &'a mut dyn FnMut(&str)) -> Self {
        Sink {
            line,
            table: vec!["| figure | value |".into(), "|---|---|".into()],
        }
    }

    fn say(&mut self, text: String) {
        (self.line)(&text);
    }
}

/// The machine: CPU model (from /proc/cpuinfo), cores, version and commit.
pub fn machine() -> serde_json::Value {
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

/// Today's date in UTC (`YYYY-MM-DD`), from the system clock (days to civil date, Hinnant).
pub fn utc_date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    crate::calendar::date_utc(secs as i64)
}

/// The published figure as a range [ms]: the median measured in this run, or the constant.
fn published_range_ms(measured: Option<f64>) -> ((f64, f64), String) {
    match measured {
        Some(ms) => ((ms, ms), format!("{:.2} s measured above", ms / 1e3)),
        None => (
            (PUBLISHED_EPISODE_S.0 * 1e3, PUBLISHED_EPISODE_S.1 * 1e3),
            format!("{}–{} s", PUBLISHED_EPISODE_S.0, PUBLISHED_EPISODE_S.1),
        ),
    }
}

/// Part 1: the bundled scenes' noise-free episodes, both profiles, `runs` timed runs each.
pub fn episodes(runs: usize, published_ms: Option<f64>, sink: &mut Sink<'_>) -> Result<serde_json::Value, BenchError> {
    let (published, published_text) = published_range_ms(published_ms);
    let mut out = Vec::new();
    for (name, text) in SCENES {
        let scene = Scene::from_json(text, name)?;
        for (profile_name, profile) in [("reference", Profile::reference()), ("clean", Profile::clean())] {
            let once = || -> Result<(f64, usize), BenchError> {
                let started = Instant::now();
                let ep = run(
                    &scene,
                    &profile,
                    &SensorModel::default(),
                    &EpisodeConfig::default(),
                    EpisodeSeed::default(),
                )?;
                Ok((started.elapsed().as_secs_f64() * 1e3, ep.frames))
            };
            let (_, frames) = once()?;
            let mut ms = Vec::with_capacity(runs);
            for _ in 0..runs {
                ms.push(once()?.0);
            }
            let med = median(&mut ms);
            let (lo, hi) = (ms[0], ms[ms.len() - 1]);
            let ratio = (published.0 / med, published.1 / med);
            let times = if ratio.0.round() == ratio.1.round() {
                format!("{:.0}×", ratio.0)
            } else {
                format!("{:.0}–{:.0}×", ratio.0, ratio.1)
            };
            sink.say(format!(
                "episode {name} {profile_name}: {frames} frames, median {med:.1} ms (min {lo:.1}, max {hi:.1}, {runs} runs): {times} the published {published_text}"
            ));
            sink.table.push(format!(
                "| noise-free `{name}` episode, `{profile_name}`, 1 thread, in process | {med:.1} ms median ({times} the published {published_text}) |"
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

/// Part 2: `wanted` units (0: all) of `sweep` (named `file` in the output), spread evenly over
/// its grid, on 1 and 2 threads, three rounds.
pub fn throughput(
    sweep: &Sweep,
    file: &str,
    wanted: u64,
    sink: &mut Sink<'_>,
) -> Result<serde_json::Value, BenchError> {
    let total = sweep.units();
    let take = if wanted == 0 { total } else { wanted.min(total) };
    let stride = (total / take.max(1)).max(1);
    let units: Vec<u64> = (0..total).step_by(stride as usize).take(take as usize).collect();
    let mut seconds = [Vec::new(), Vec::new()];
    for round in 0..3 {
        for (slot, threads) in [1usize, 2].into_iter().enumerate() {
            let pool = thread_pool(threads).map_err(|e| BenchError::Failed(e.to_string()))?;
            let started = Instant::now();
            let results = run_units(sweep, &units, &pool);
            let s = started.elapsed().as_secs_f64();
            let errors = results.iter().filter(|r| r.error.is_some()).count();
            sink.say(format!(
                "throughput round {}: {} units of {file} on {threads} thread(s): {s:.1} s ({:.2} episodes/s, {errors} error rows)",
                round + 1,
                units.len(),
                units.len() as f64 / s
            ));
            seconds[slot].push(s);
        }
    }
    let (t1, t2) = (median(&mut seconds[0]), median(&mut seconds[1]));
    let n = units.len() as f64;
    let (r1, r2) = (n / t1, n / t2);
    sink.table.push(format!(
        "| `{file}` throughput ({} units spread over the grid), 1 thread | {r1:.2} episodes/s |",
        units.len()
    ));
    sink.table.push(format!(
        "| the same on 2 threads | {r2:.2} episodes/s ({:.2} per thread): {:.2}× one thread |",
        r2 / 2.0,
        t1 / t2
    ));
    Ok(json!({
        "sweep": file, "units": units.len(), "rounds": 3,
        "seconds_1_thread": t1, "seconds_2_threads": t2,
        "episodes_per_s_1_thread": r1, "episodes_per_s_2_threads": r2, "scaling_2_threads": t1 / t2,
    }))
}

/// The memory sweep: 2 scenes × 10 × 10 offsets = 200 cells, `episodes` / 200 replicates.
pub fn memory_sweep(episodes: u64, frames: u64) -> SweepSpec {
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

/// Part 3: 1000 and `large` episodes as `exe sweep` child processes in `dir` (removed after),
/// their peak RSS from their manifests.
pub fn memory(
    exe: &Path,
    dir: &Path,
    large: u64,
    frames: u64,
    sink: &mut Sink<'_>,
) -> Result<serde_json::Value, BenchError> {
    std::fs::create_dir_all(dir).map_err(io(format!("creating {}", dir.display())))?;
    let result = memory_sweeps(exe, dir, large, frames, sink);
    std::fs::remove_dir_all(dir).ok();
    let measured = result?;
    let (small, big) = (measured[0], measured[1]);
    let ratio = big.1 / small.1;
    sink.table.push(format!(
        "| peak RSS, {} episodes ({frames} frames each, 2 threads) | {:.1} MiB |",
        small.0, small.1
    ));
    sink.table.push(format!(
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

/// (episodes, peak RSS [MiB], wall [s]) of the two memory sweeps.
fn memory_sweeps(
    exe: &Path,
    dir: &Path,
    large: u64,
    frames: u64,
    sink: &mut Sink<'_>,
) -> Result<Vec<(u64, f64, f64)>, BenchError> {
    for (name, text) in SCENES {
        let path = dir.join(format!("{name}.json"));
        std::fs::write(&path, text).map_err(io(format!("writing {}", path.display())))?;
    }
    let mut measured = Vec::new();
    for episodes in [1_000, large] {
        let file = dir.join(format!("memory_{episodes}.toml"));
        std::fs::write(&file, memory_sweep(episodes, frames).to_toml()?)
            .map_err(io(format!("writing {}", file.display())))?;
        let out = dir.join(format!("out_{episodes}"));
        let started = Instant::now();
        let status = Command::new(exe)
            .arg("sweep")
            .arg(&file)
            .args(["--threads", "2", "--out"])
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .map_err(io(format!("running {} sweep {}", exe.display(), file.display())))?;
        let wall = started.elapsed().as_secs_f64();
        // Exit code 0: the sweep ran; failures of episodes are results, not errors.
        if !status.success() {
            return Err(BenchError::Failed(format!(
                "the {episodes}-episode memory sweep exited with {status}"
            )));
        }
        let manifest_path = out.join("manifest.json");
        let text =
            std::fs::read_to_string(&manifest_path).map_err(io(format!("reading {}", manifest_path.display())))?;
        let manifest: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| BenchError::Failed(format!("parsing {}: {e}", manifest_path.display())))?;
        let peak = manifest["peak_rss_mib"].as_f64().ok_or_else(|| {
            BenchError::Failed(format!("{} has no peak_rss_mib (not Linux?)", manifest_path.display()))
        })?;
        sink.say(format!(
            "memory: {episodes} episodes ({frames} frames each, 2 threads): peak RSS {peak:.1} MiB, {wall:.1} s"
        ));
        measured.push((episodes, peak, wall));
        std::fs::remove_dir_all(&out).ok();
    }
    Ok(measured)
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
        let sweep = Sweep::from_toml(&text, "memory.toml", &resolver).expect("valid");
        assert_eq!((sweep.cells(), sweep.replicates, sweep.frame_limit), (200, 5, 50));
    }
}
