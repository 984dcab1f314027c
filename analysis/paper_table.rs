//! Makes the README's table of the paper's settings (planner-spec section 9): failure rates with
//! 95 % Clopper–Pearson intervals and the outcome breakdown, per scene and setting, for the
//! `reference` and the `clean` profile side by side.
//!
//!     cargo run --release -- sweep sweeps/paper.toml
//!     cargo run --release -- sweep sweeps/paper_clean.toml
//!     cargo run --release --example paper_table [results/paper results/paper_clean]
//!
//! Prints Markdown to stdout.

use driftsweep::results::run_dir::read_cells;
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dirs: Vec<PathBuf> = if args.len() >= 2 {
        args.iter().map(PathBuf::from).collect()
    } else {
        vec![PathBuf::from("results/paper"), PathBuf::from("results/paper_clean")]
    };
    let tables: Vec<_> = dirs
        .iter()
        .map(|d| read_cells(d))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let (sweep, first) = &tables[0];
    let profiles: Vec<String> = tables.iter().map(|(s, _)| s.profile.name.clone()).collect();
    println!(
        "| scene | μ_v (m/s) | μ_ω (rad/s, deg/s) | paper's outcome | {} |",
        profiles
            .iter()
            .map(|p| format!("{p}: failure rate [95 % CI] (outcomes)"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    println!("|---|---|---|---|{}", "---|".repeat(profiles.len()));
    for i in 0..first.rows.len() {
        let scene = first.str(i, "scene");
        let mu_v = first.f64(i, "speed_offset");
        let mu_w = first.f64(i, "yaw_rate_offset");
        let paper = match (scene, mu_v, mu_w) {
            (_, v, w) if (v + 0.1).abs() < 1e-9 && (w - 0.01).abs() < 1e-9 => "baseline: no failure",
            ("paper_stop", v, w) if (v + 1.0).abs() < 1e-9 && (w - 0.01).abs() < 1e-9 => {
                "creeps into the car ahead (crash)"
            }
            ("two_lanes", v, w) if (v + 1.0).abs() < 1e-9 && (w - 0.01).abs() < 1e-9 => "third lane change, no failure",
            (_, v, w) if (v + 0.1).abs() < 1e-9 && (w - 0.04).abs() < 1e-9 => "rides on the right lane bound",
            (_, v, w) if (v + 0.1).abs() < 1e-9 && (w - 0.10).abs() < 1e-9 => "crosses the lane bound (failure)",
            _ => "(not in the paper)",
        };
        let cells: Vec<String> = tables
            .iter()
            .map(|(_, t)| {
                let n = t.f64(i, "n");
                let outcomes: Vec<String> = [
                    "collision",
                    "off_road",
                    "planner_starved",
                    "degenerate_plan",
                    "road_end",
                    "goal",
                    "completed",
                    "error",
                ]
                .iter()
                .filter_map(|o| {
                    let c = t.f64(i, &format!("n_{o}"));
                    (c > 0.0).then(|| format!("{o} {c}"))
                })
                .collect();
                format!(
                    "{:.2} [{:.2}, {:.2}] of {n} ({}); lane departure {:.2}",
                    t.f64(i, "failure_rate"),
                    t.f64(i, "failure_cp_lo"),
                    t.f64(i, "failure_cp_hi"),
                    outcomes.join(", "),
                    t.f64(i, "lane_departure_rate"),
                )
            })
            .collect();
        println!(
            "| {scene} | {mu_v} | {mu_w} ({:.2}) | {paper} | {} |",
            mu_w.to_degrees(),
            cells.join(" | ")
        );
    }
    eprintln!("{} cells of sweep `{}` and its twins", first.rows.len(), sweep.name);
    Ok(())
}
