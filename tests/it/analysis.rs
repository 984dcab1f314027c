//! Reports, nightly comparison and the adaptive limit search, through the real binary
//! (sensor-spec validation is in `validation.rs`).

use crate::support::{root, smoke_run};
use crate::sweep::{bin, ok, scratch};
use std::path::Path;

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).expect("json")
}

#[test]
fn the_smoke_sweep_leaves_heatmaps_limits_and_a_report() {
    let run = smoke_run();
    let png = run.join("heatmaps/failure_rate__yaw_rate_offset__vs__speed_offset.png");
    let bytes = std::fs::read(&png).expect("the failure-rate heatmap");
    assert_eq!(&bytes[..8], &[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a]);
    assert!(bytes.len() > 20_000, "a real picture: {} bytes", bytes.len());
    let svg = std::fs::read_to_string(png.with_extension("svg")).expect("svg");
    assert!(svg.contains("<svg") && svg.contains("two_lanes") && svg.contains("paper_stop"));
    for metric in [
        "failure_rate",
        "collision_rate",
        "off_road_rate",
        "planner_starved_rate",
        "terminal_radius_p95",
        "eps_norm_max",
    ] {
        assert!(
            run.join(format!("heatmaps/{metric}__yaw_rate_offset__vs__speed_offset.png"))
                .exists(),
            "{metric}"
        );
    }
    let limits = json(&run.join("limits.json"));
    let list = limits["limits"].as_array().expect("limits");
    // Per slice: 4 yaw values × 2 scenes limits along speed_offset, 3 speed values × 2 along yaw.
    assert_eq!(list.len(), 14);
    assert_eq!(
        list.iter().filter(|l| l["headline"] == true).count(),
        4,
        "two swept axes × two scenes"
    );
    let yaw = list
        .iter()
        .find(|l| l["scene"] == "two_lanes" && l["axis"] == "yaw_rate_offset" && l["headline"] == true)
        .expect("yaw limit");
    // At the paper's baseline speed offset (the first value) the traffic scene holds at zero yaw
    // bias and fails at 0.04 rad/s: the limit lies between.
    assert_eq!(yaw["below_grid"], false);
    let limit = yaw["limit_abs"].as_f64().expect("a limit on the grid");
    assert!(limit > 0.0 && limit < 0.04, "{limit}");
    // The speed axis is drawn in numeric order (file order is -0.1, -0.5, -1).
    let speed_ticks: Vec<usize> = ["-1", "-0.5", "-0.1"]
        .iter()
        .map(|t| svg.find(&format!(">\n{t}\n</text>")).expect("tick"))
        .collect();
    assert!(speed_ticks.windows(2).all(|w| w[0] < w[1]), "{speed_ticks:?}");
    let html = std::fs::read_to_string(run.join("report.html")).expect("report.html");
    assert!(html.contains("data:image/svg+xml;base64,") && html.contains("driftsweep replay"));
    assert!(!html.contains("<script") && !html.contains("http://") && !html.contains("https://"));
    let report = std::fs::read_to_string(run.join("report.md")).expect("report.md");
    assert!(
        report.contains("# Sweep `smoke`")
            && report.contains("Stability limits")
            && report.contains("heatmaps/failure_rate")
    );
}

/// A small smoke-style sweep of the traffic scene into `dir/name`; `axes` are the lines of its
/// `[axes]` table.
pub fn small_sweep(dir: &Path, name: &str, seed: u64, replicates: u64, axes: &str) -> std::path::PathBuf {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(
        &file,
        format!(
            "name = \"{name}\"\nscenes = [\"{}/sweeps/scenes/two_lanes.json\"]\nprofile = \"reference\"\nreplicates = {replicates}\nmaster_seed = {seed}\n[axes]\n{axes}\n",
            root().display()
        ),
    )
    .expect("write sweep");
    let out = dir.join(name);
    ok(
        bin()
            .arg("sweep")
            .arg(&file)
            .args(["--threads", "2", "--out"])
            .arg(&out)
            .output()
            .expect("runs"),
        name,
    );
    out
}

/// The yaw-rate line of the compare and trend tests: the paper's baseline noise and speed offset.
pub fn yaw_axes(yaw: &str) -> String {
    format!("speed_offset = [-0.1]\nspeed_sigma = [0.1]\nyaw_rate_sigma = [0.03]\nyaw_rate_offset = {yaw}")
}

/// A planted regression with the grid unchanged, as a code change that adds a yaw-rate bias
/// would make it: a copy of `run` (its manifest: same grid and seed) whose cells.csv keeps the
/// cell, scene and axis columns of `run` and takes every statistic from `shifted`, a run of the
/// same sweep with yaw-rate offsets 0.04 rad/s larger.
pub fn plant_worse(run: &Path, shifted: &Path, out: &Path) {
    std::fs::create_dir_all(out).expect("mkdir");
    std::fs::copy(run.join("manifest.json"), out.join("manifest.json")).expect("manifest");
    let (a, b) = (
        std::fs::read_to_string(run.join("cells.csv")).expect("cells"),
        std::fs::read_to_string(shifted.join("cells.csv")).expect("cells"),
    );
    let keep = a
        .lines()
        .next()
        .expect("header")
        .split(',')
        .position(|c| c == "n")
        .expect("an n column");
    let spliced: Vec<String> = a
        .lines()
        .zip(b.lines())
        .map(|(x, y)| {
            let mut f: Vec<&str> = x.split(',').take(keep).collect();
            f.extend(y.split(',').skip(keep));
            f.join(",")
        })
        .collect();
    std::fs::write(out.join("cells.csv"), spliced.join("\n") + "\n").expect("cells");
}

#[test]
fn compare_flags_a_planted_change_and_stays_quiet_on_reseeded_runs() {
    let dir = scratch("compare");
    let old = small_sweep(&dir, "old", 1, 20, &yaw_axes("[0.0, 0.02, 0.04]"));
    let reseeded = small_sweep(&dir, "reseeded", 2, 20, &yaw_axes("[0.0, 0.02, 0.04]"));
    let shifted = small_sweep(&dir, "shifted", 2, 20, &yaw_axes("[0.04, 0.06, 0.08]"));
    let worse = dir.join("worse");
    plant_worse(&reseeded, &shifted, &worse);
    let o = bin().arg("compare").arg(&old).arg(&reseeded).output().expect("runs");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(String::from_utf8_lossy(&o.stdout).contains("no cell's failure rate changed significantly"));
    let o = bin().arg("compare").arg(&old).arg(&worse).output().expect("runs");
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stdout));
    let c = json(&worse.join("compare.json"));
    let changed = c["changed"].as_array().expect("changed");
    assert!(!changed.is_empty() && changed.iter().all(|x| x["worse"] == true), "{c}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("changed significantly"));
    // The shifted run itself is another grid: matched by values, not compared by position.
    let o = bin().arg("compare").arg(&old).arg(&shifted).output().expect("runs");
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn compare_refuses_smoke_runs_whose_speed_offset_axes_differ() {
    // Issue 10 item 5: matched by position these compared as "no change" (exit 0).
    let dir = scratch("compare-grids");
    let axes = |speed: &str| format!("speed_offset = {speed}\nyaw_rate_offset = [0.0, 0.04]");
    let a = small_sweep(&dir, "a", 1, 2, &axes("[-0.1, -0.5, -1.0]"));
    let b = small_sweep(&dir, "b", 1, 2, &axes("[-0.1, -0.3, -1.0]"));
    let o = bin().arg("compare").arg(&a).arg(&b).output().expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not the same grid") && err.contains("speed_offset"),
        "{err}"
    );
    assert!(!b.join("compare.json").exists());
}

#[test]
fn the_limit_search_brackets_the_yaw_rate_limit() {
    let out = scratch("limit");
    let o = ok(
        bin()
            .args([
                "limit",
                "--scene",
                "sweeps/scenes/two_lanes.json",
                "--axis",
                "yaw_rate_offset",
                "--lo",
                "0",
                "--hi",
                "0.1",
                "--tolerance",
                "0.02",
            ])
            .args([
                "--fixed",
                "speed_offset=-0.1",
                "--fixed",
                "speed_sigma=0.1",
                "--fixed",
                "yaw_rate_sigma=0.03",
                "--profile",
                "reference",
                "--out",
            ])
            .arg(&out)
            .output()
            .expect("runs"),
        "limit",
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("limit (failure rate crossing 0.05) lies in"));
    let l = json(&out.join("limit.json"));
    let (lo, hi) = (
        l["bracket"][0].as_f64().expect("lo"),
        l["bracket"][1].as_f64().expect("hi"),
    );
    assert!(hi - lo <= 0.02 && lo >= 0.0 && hi <= 0.1, "[{lo}, {hi}]");
    // The paper's 0.04 rad/s already fails in this scene; the baseline 0.01 passes.
    assert!(lo >= 0.01 && hi <= 0.05, "[{lo}, {hi}]");
    assert!(l["episodes"].as_u64().expect("episodes") > 0);
}

#[test]
fn replay_render_draws_the_episode_and_still_reproduces_the_row() {
    let run = smoke_run();
    let out = scratch("render");
    // Unit 96 = cell 8 (two_lanes, mu_v = -1.0, mu_w = 0), replicate 0.
    let o = ok(
        bin()
            .args(["replay"])
            .arg(run)
            .args(["--unit", "96", "--render", "--out"])
            .arg(&out)
            .output()
            .expect("runs"),
        "replay --render",
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("identical to the stored row"),
        "collecting candidates for pictures changes nothing: {text}"
    );
    let frames = std::fs::read_dir(out.join("frames/world")).expect("frames").count();
    assert!(frames > 10, "{frames} world frames");
    assert_eq!(
        std::fs::read_dir(out.join("frames/ego")).expect("frames").count(),
        frames
    );
    for f in ["world.gif", "ego.gif", "sensors.png", "errors_box.png"] {
        let bytes = std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(bytes.len() > 5_000, "{f}: {} bytes", bytes.len());
    }
    assert_eq!(&std::fs::read(out.join("world.gif")).expect("gif")[..6], b"GIF89a");
}
