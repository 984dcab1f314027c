//! `driftsweep bench`, part 4: whole processes side by side with the published implementation.
//!
//! Each round runs the published binary once (the user's `--published-cmd`, through `sh -c`)
//! and then `driftsweep run` (this binary, traces written) `--process-runs` times for each
//! bundled scene and profile, so that both see the same machine load. The figures are the
//! medians (and minimums) of the wall times of the whole processes, and their ratio.

use super::{median, SCENES};
use crate::cli::{runtime, Failure};
use anyhow::{anyhow, Context};
use serde_json::json;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// What the side-by-side part runs.
pub(super) struct SideBySide<'a> {
    /// Shell command line of the published episode (None: only driftsweep's processes).
    pub(super) published_cmd: Option<&'a str>,
    /// Rounds (each: one published run, then `process_runs` runs of every configuration).
    pub(super) rounds: usize,
    /// `driftsweep run` processes per configuration and round.
    pub(super) process_runs: usize,
}

/// The published figure used when no published command is given [s]: the medians measured
/// side by side for issue 15 (g++ -O3 -march=native, num_threads 0, sensor errors 0).
pub(super) const PUBLISHED_EPISODE_S: (f64, f64) = (5.4, 5.5);

/// Wall time of one child process [ms]; an exit code other than 0 is an error.
fn timed(cmd: &mut Command, what: &str) -> anyhow::Result<f64> {
    let started = Instant::now();
    let status = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .with_context(|| format!("starting {what}"))?;
    let ms = started.elapsed().as_secs_f64() * 1e3;
    if !status.success() {
        return Err(anyhow!("{what} exited with {status}"));
    }
    Ok(ms)
}

/// Runs the rounds; returns the JSON figures and pushes the table rows. `published_ms` gets the
/// published median when it was measured.
pub(super) fn side_by_side(
    cfg: &SideBySide<'_>,
    table: &mut Vec<String>,
    published_ms: &mut Option<f64>,
) -> Result<serde_json::Value, Failure> {
    let exe = std::env::current_exe()
        .context("locating this binary")
        .map_err(runtime)?;
    let dir = std::env::temp_dir().join(format!("driftsweep-bench-process-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("creating {}", dir.display()))
        .map_err(runtime)?;
    let result = rounds(cfg, &exe, &dir);
    std::fs::remove_dir_all(&dir).ok();
    let (published, ours) = result.map_err(runtime)?;
    let mut out = Vec::new();
    let published_med = (!published.is_empty()).then(|| {
        let mut p = published.clone();
        (median(&mut p), p[0])
    });
    if let (Some(cmd), Some((med, lo))) = (cfg.published_cmd, published_med) {
        *published_ms = Some(med);
        crate::outln!(
            "published (`{cmd}`), whole process: median {:.2} s (min {:.2} s, {} runs)",
            med / 1e3,
            lo / 1e3,
            published.len()
        );
        table.push(format!(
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
        crate::outln!(
            "process {scene} {profile} (`driftsweep run`, traces written): median {med:.1} ms (min {lo:.1}, {} runs): {ratio}",
            ms.len()
        );
        table.push(format!(
            "| noise-free `{scene}`, `{profile}`, whole process (`driftsweep run`, traces written) | {med:.1} ms median (min {lo:.1}): {ratio} |"
        ));
        out.push(json!({
            "scene": scene, "profile": profile, "runs": ms.len(), "median_ms": med, "min_ms": lo,
            "speedup_vs_published": published_med.map(|(p, _)| p / med),
        }));
    }
    Ok(json!({
        "published_cmd": cfg.published_cmd,
        "published_ms": published,
        "published_median_ms": published_med.map(|m| m.0),
        "driftsweep_run": out,
    }))
}

/// Per configuration (scene, profile): the wall times of its processes [ms].
type Timings = Vec<((&'static str, &'static str), Vec<f64>)>;

fn rounds(cfg: &SideBySide<'_>, exe: &Path, dir: &Path) -> anyhow::Result<(Vec<f64>, Timings)> {
    let mut ours: Timings = Vec::new();
    for (name, text) in SCENES {
        let path = dir.join(format!("{name}.json"));
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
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
            crate::outln!("side by side round {}: published {:.2} s", round + 1, ms / 1e3);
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
