//! `driftsweep bench`, part 4: whole processes side by side with the published implementation.
//!
//! Each round runs the published binary once (the user's published command, through `sh -c`)
//! and then `driftsweep run` (this binary, traces written) `process_runs` times for each
//! bundled scene and profile, so that both see the same machine load. The figures are the
//! medians (and minimums) of the wall times of the whole processes, and their ratio.

use super::{io, median, BenchError, Sink, SCENES};
use serde_json::json;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// What the side-by-side part runs.
pub struct SideBySide<'a> {
    /// Shell command line of the published episode (None: only driftsweep's processes).
    pub published_cmd: Option<&'a str>,
    /// Rounds (each: one published run, then `process_runs` runs of every configuration).
    pub rounds: usize,
    /// `driftsweep run` processes per configuration and round.
    pub process_runs: usize,
}

/// The published figure used when no published command is given [s]: the medians measured
/// side by side for issue 15 (g++ -O3 -march=native, num_threads 0, sensor errors 0).
pub const PUBLISHED_EPISODE_S: (f64, f64) = (5.4, 5.5);

/// Wall time of one child process [ms]; an exit code other than 0 is an error.
fn timed(cmd: &mut Command, what: &str) -> Result<f64, BenchError> {
    let started = Instant::now();
    let status = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map_err(io(format!("starting {what}")))?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    if !status.success() {
        return Err(BenchError::Failed(format!("{what} exited with {status}")));
    }
    Ok(ms)
}

/// Runs the rounds with `exe` (this binary) in `dir` (removed after); returns the JSON figures
/// and the published median when it was measured.
pub fn side_by_side(
    cfg: &SideBySide<'_>,
    exe: &Path,
    dir: &Path,
    sink: &mut Sink<'_>,
) -> Result<(serde_json::Value, Option<f64>), BenchError> {
    std::fs::create_dir_all(dir).map_err(io(format!("creating {}", dir.display())))?;
    let result = rounds(cfg, exe, dir, sink);
    std::fs::remove_dir_all(dir).ok();
    let (published, ours) = result?;
    let mut out = Vec::new();
    let published_med = (!published.is_empty()).then(|| {
        let mut p = published.clone();
        (median(&mut p), p[0])
    });
    let mut published_ms = None;
    if let (Some(cmd), Some((med, lo))) = (cfg.published_cmd, published_med) {
        published_ms = Some(med);
        sink.say(format!(
            "published (`{cmd}`), whole process: median {:.2} s (min {:.2} s, {} runs)",
            med / 1e3,
            lo / 1e3,
            published.len()
        ));
        sink.table.push(format!(
            "| published implementation, noise-free `two_lanes`, whole process (alternating with the rows below) | {:.2} s median (min {:.2} s, {} runs) |",
            med / 1e3,
            lo / 1e3,
            published.len()
        ));
    }
    for ((scene, profile), mut ms) in ours {
        let med = median(&mut ms);
        let lo = ms[0];
        let ratio = match published_med {
            Some((p, _)) => format!("{:.0}× the published median of this run", p / med),
            None => format!(
                "{:.0}–{:.0}× the published {}–{} s (not measured in this run)",
                PUBLISHED_EPISODE_S.0 * 1e3 / med,
                PUBLISHED_EPISODE_S.1 * 1e3 / med,
                PUBLISHED_EPISODE_S.0,
                PUBLISHED_EPISODE_S.1
            ),
        };
        sink.say(format!(
            "process {scene} {profile} (`driftsweep run`, traces written): median {med:.1} ms (min {lo:.1}, {} runs): {ratio}",
            ms.len()
        ));
        sink.table.push(format!(
            "| noise-free `{scene}`, `{profile}`, whole process (`driftsweep run`, traces written) | {med:.1} ms median (min {lo:.1}): {ratio} |"
        ));
        out.push(json!({
            "scene": scene, "profile": profile, "runs": ms.len(), "median_ms": med, "min_ms": lo,
            "speedup_vs_published": published_med.map(|(p, _)| p / med),
        }));
    }
    let figures = json!({
        "published_cmd": cfg.published_cmd,
        "published_ms": published,
        "published_median_ms": published_med.map(|m| m.0),
        "driftsweep_run": out,
    });
    Ok((figures, published_ms))
}

/// Per configuration (scene, profile): the wall times of its processes [ms].
type Timings = Vec<((&'static str, &'static str), Vec<f64>)>;

fn rounds(
    cfg: &SideBySide<'_>,
    exe: &Path,
    dir: &Path,
    sink: &mut Sink<'_>,
) -> Result<(Vec<f64>, Timings), BenchError> {
    let mut ours: Timings = Vec::new();
    for (name, text) in SCENES {
        let path = dir.join(format!("{name}.json"));
        std::fs::write(&path, text).map_err(io(format!("writing {}", path.display())))?;
        for profile in ["reference", "clean"] {
            ours.push(((name, profile), Vec::new()));
        }
    }
    let mut published = Vec::new();
    for round in 0..cfg.rounds {
        if let Some(cmd) = cfg.published_cmd {
            let ms = timed(
                Command::new("sh").args(["-c", cmd]),
                &format!("the published command `{cmd}`"),
            )?;
            sink.say(format!("side by side round {}: published {:.2} s", round + 1, ms / 1e3));
            published.push(ms);
        }
        for ((scene, profile), times) in ours.iter_mut() {
            let out = dir.join(format!("out_{scene}_{profile}"));
            for _ in 0..cfg.process_runs {
                let mut cmd = Command::new(exe);
                cmd.arg("run")
                    .arg("--scene")
                    .arg(dir.join(format!("{scene}.json")))
                    .args(["--profile", profile, "--out"])
                    .arg(&out);
                times.push(timed(&mut cmd, &format!("{} run", exe.display()))?);
            }
        }
    }
    Ok((published, ours))
}
