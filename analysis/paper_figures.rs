//! Regenerates the paper's episode figures (its `traffic_scene`, `stop_scene`, `scene_spd_err`,
//! `scene_yaw_1`, `scene_yaw_2`, `traffic_sensor_reading` and `traffic_err_box` figures) from a
//! finished run of `sweeps/paper.toml`: for each of the paper's settings it replays replicate 0
//! of the matching cell bit-exactly from the run's manifest and draws it (scene-frame and
//! ego-frame views per frame as PNG and GIF, sensor readings, error box plots).
//!
//!     cargo run --release -- sweep sweeps/paper.toml
//!     cargo run --release --example paper_figures [results/paper]
//!
//! Writes results/paper/figures/<scene>__<setting>/.

use driftsweep::render::render_episode;
use driftsweep::report::cell_index;
use driftsweep::results::run_dir::sweep_from_manifest;
use driftsweep::sweep::{run_episode, AxisKind};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("results/paper"));
    let (sweep, _) = sweep_from_manifest(&dir).map_err(|e| e.to_string())?;
    let axis = |k: AxisKind| {
        sweep
            .axes
            .iter()
            .position(|a| a.kind == k)
            .ok_or_else(|| format!("the sweep has no {} axis", k.name()))
    };
    let (v, w) = (axis(AxisKind::SpeedOffset)?, axis(AxisKind::YawRateOffset)?);
    let settings = [
        ("baseline", -0.1, 0.01),
        ("speed_offset_n1p0", -1.0, 0.01),
        ("yaw_rate_offset_0p04", -0.1, 0.04),
        ("yaw_rate_offset_0p10", -0.1, 0.10),
    ];
    for (s, sweep_scene) in sweep.scenes.iter().enumerate() {
        for (name, mu_v, mu_w) in settings {
            let find = |k: usize, x: f64| sweep.axes[k].values.iter().position(|&y| (y - x).abs() < 1e-12);
            let (Some(iv), Some(iw)) = (find(v, mu_v), find(w, mu_w)) else {
                eprintln!("{name}: not in this sweep's grid, skipped");
                continue;
            };
            let mut idx = vec![0usize; sweep.axes.len()];
            idx[v] = iv;
            idx[w] = iw;
            let unit = cell_index(&sweep, s, &idx) as u64 * sweep.replicates;
            let ep = run_episode(&sweep, unit, true).map_err(|e| e.to_string())?;
            let out = dir.join("figures").join(format!("{}__{name}", sweep_scene.scene.name));
            let label = format!("{} {name} (unit {unit})", sweep_scene.scene.name);
            let r = render_episode(&out, &ep, sweep.road(s), sweep.mode, &label).map_err(|e| e.to_string())?;
            println!(
                "{label}: {} after {} frames → {} ({} files)",
                ep.outcome.name(),
                ep.frames,
                out.display(),
                r.files.len() + 2 * ep.records.len()
            );
        }
    }
    Ok(())
}
