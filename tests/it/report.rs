//! The nightly job's product (issue 14): every cell of the nightly grid in the pictures, the
//! trend over nightly runs, and `report.html` / `trend.html` rendered by a real browser.

use crate::analysis::{plant_worse, small_sweep, yaw_axes};
use crate::support::{root, smoke_run};
use crate::sweep::{bin, ok, scratch};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).expect("json")
}

#[test]
fn the_nightly_grids_report_shows_all_1350_cells() {
    // The nightly grid (6 scenario families × 5 × 5 × 3 × 3 = 1350 cells) with one replicate of
    // 3 frames: the real sweep and report code, without 4050 full episodes.
    let dir = scratch("nightly-grid");
    let text = std::fs::read_to_string(root().join("sweeps/nightly.toml"))
        .expect("nightly")
        .replace("\"scenarios/", &format!("\"{}/sweeps/scenarios/", root().display()))
        .replace("\"planners/", &format!("\"{}/sweeps/planners/", root().display()))
        .replace("replicates = 3", "replicates = 1")
        .replace("frame_limit = 200", "frame_limit = 3");
    let file = dir.join("nightly.toml");
    std::fs::write(&file, text).expect("write");
    let out = dir.join("run");
    ok(
        bin()
            .arg("sweep")
            .arg(&file)
            .args(["--threads", "2", "--out"])
            .arg(&out)
            .output()
            .expect("runs"),
        "nightly grid",
    );
    let index = json(&out.join("heatmaps/figures.json"));
    assert_eq!(index["cells_in_grid"], 1350);
    let figures = index["figures"].as_array().expect("figures");
    let failure: Vec<&serde_json::Value> = figures.iter().filter(|f| f["metric"] == "failure_rate").collect();
    assert_eq!(failure.len(), 36, "6 pairs of 4 axes, a figure per scene");
    // Every pair of axes shows every cell, each exactly once.
    let mut pairs: BTreeSet<(String, String)> = BTreeSet::new();
    for f in &failure {
        pairs.insert((f["x_axis"].to_string(), f["y_axis"].to_string()));
    }
    assert_eq!(pairs.len(), 6);
    for (x, y) in &pairs {
        let mut cells: Vec<u64> = failure
            .iter()
            .filter(|f| &f["x_axis"].to_string() == x && &f["y_axis"].to_string() == y)
            .flat_map(|f| f["panels"].as_array().expect("panels").iter())
            .flat_map(|p| {
                p["cells"]
                    .as_array()
                    .expect("cells")
                    .iter()
                    .map(|c| c.as_u64().expect("u64"))
            })
            .collect();
        cells.sort();
        assert_eq!(cells, (0..1350).collect::<Vec<_>>(), "{x} vs {y}");
    }
    // And the pictures themselves: one "n=1" label per cell in the SVGs of one pair.
    let labels: usize = failure
        .iter()
        .filter(|f| f["x_axis"] == "speed_offset" && f["y_axis"] == "yaw_rate_offset")
        .map(|f| {
            let svg = std::fs::read_to_string(out.join(f["svg"].as_str().expect("svg"))).expect("svg");
            svg.matches(">\nn=1\n</text>").count()
        })
        .sum();
    assert_eq!(labels, 1350);
    // Limits per slice: along speed_offset 5·3·3 slices, yaw 5·3·3, each sigma 5·5·3; 6 scenes.
    let limits = json(&out.join("limits.json"));
    assert_eq!(
        limits["limits"].as_array().expect("limits").len(),
        6 * (45 + 45 + 75 + 75)
    );
    let html = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(html.matches("data:image/svg+xml;base64,").count() >= 36);
}

/// Sets the `started` time of a results folder's manifest (the nightly date of the trend).
fn set_started(dir: &Path, started: &str) {
    let path = dir.join("manifest.json");
    let mut m = json(&path);
    m["started"] = serde_json::json!(started);
    std::fs::write(&path, serde_json::to_string_pretty(&m).expect("json")).expect("write");
}

fn trend(dirs: &[&PathBuf], out: &Path) -> (Option<i32>, serde_json::Value, String) {
    let o = bin()
        .arg("trend")
        .args(dirs)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        out.join("trend.json").exists(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code(), json(&out.join("trend.json")), stdout)
}

fn flagged(t: &serde_json::Value) -> Vec<String> {
    t["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .filter(|r| r["flagged"] == true)
        .map(|r| r["dir"].as_str().expect("dir").to_string())
        .collect()
}

#[test]
fn trend_flags_exactly_the_planted_night_and_nothing_over_reseeded_nights() {
    let dir = scratch("trend");
    let yaw = yaw_axes("[0.0, 0.02, 0.04]");
    let nights: Vec<PathBuf> = (0..5)
        .map(|k| {
            let run = small_sweep(&dir, &format!("night{k}"), 10 + k as u64, 20, &yaw);
            set_started(&run, &format!("2026-12-0{}T01:00:00Z", k + 1));
            run
        })
        .collect();
    let shifted = small_sweep(&dir, "shifted", 12, 20, &yaw_axes("[0.04, 0.06, 0.08]"));
    let planted = dir.join("planted");
    plant_worse(&nights[2], &shifted, &planted);
    // Given out of order: the manifests' dates decide.
    let reseeded = [&nights[3], &nights[0], &nights[4], &nights[1], &nights[2]];
    let (code, t, stdout) = trend(&reseeded, &dir.join("t-reseeded"));
    assert_eq!(code, Some(0), "{stdout}");
    assert!(flagged(&t).is_empty(), "{stdout}");
    let order: Vec<&str> = t["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .map(|r| r["started"].as_str().expect("started"))
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{order:?}");
    // The planted night in the middle: flagged alone, and the nights after it compare with the
    // last good night, so the latest is quiet (exit 0).
    let with_planted = [&nights[0], &nights[1], &planted, &nights[3], &nights[4]];
    let (code, t, stdout) = trend(&with_planted, &dir.join("t-planted"));
    assert_eq!(flagged(&t), [planted.display().to_string()], "{stdout}");
    assert_eq!(code, Some(0), "{stdout}");
    assert!(t["limits"]
        .as_array()
        .expect("limits")
        .iter()
        .any(|l| l["axis"] == "yaw_rate_offset"));
    // The planted night as the latest: the job fails (exit 1).
    let latest = dir.join("planted-latest");
    plant_worse(&nights[2], &shifted, &latest);
    set_started(&latest, "2026-12-06T01:00:00Z");
    let (code, t, stdout) = trend(
        &[&nights[0], &nights[1], &nights[3], &nights[4], &latest],
        &dir.join("t-latest"),
    );
    assert_eq!(code, Some(1), "{stdout}");
    assert_eq!(flagged(&t), [latest.display().to_string()], "{stdout}");
    assert!(stdout.contains("the latest run moved a stability limit significantly"));
    for f in [
        "trend.html",
        "limit__two_lanes__yaw_rate_offset.png",
        "limit__two_lanes__yaw_rate_offset.svg",
    ] {
        assert!(dir.join("t-latest").join(f).exists(), "{f}");
    }
}

#[test]
fn trend_refuses_runs_of_different_grids() {
    let dir = scratch("trend-grids");
    let a = small_sweep(&dir, "a", 1, 2, &yaw_axes("[0.0, 0.04]"));
    let b = small_sweep(&dir, "b", 1, 2, &yaw_axes("[0.0, 0.08]"));
    let o = bin()
        .arg("trend")
        .arg(&a)
        .arg(&b)
        .arg("--out")
        .arg(dir.join("t"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not the same grid") && err.contains("yaw_rate_offset"),
        "{err}"
    );
}

/// Chromium headless with a throw-away profile and no network features.
fn chromium(profile: &Path) -> Command {
    let mut c = Command::new("chromium");
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
        "--window-size=1400,2400",
        "--virtual-time-budget=10000",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// Checks that a real browser renders `page`: a screenshot that is not blank, every image
/// decoded (naturalWidth > 0, read back from the DOM), and no console or load errors.
fn renders_in_chromium(page: &Path, name: &str, shots: &Path) {
    let html = std::fs::read_to_string(page).expect("page");
    // The marker script goes into a copy; the published page has no script at all.
    let probe = "<script>window.__errs=[];window.addEventListener('error',function(e){window.__errs.push(String(e.message||(e.target&&e.target.tagName)))},true);\
window.addEventListener('load',function(){var im=Array.prototype.slice.call(document.images);\
var ok=im.length>0&&im.every(function(i){return i.complete&&i.naturalWidth>0});\
var m=document.createElement('div');m.id='probe';m.textContent=(ok?'IMAGES-OK ':'IMAGES-BAD ')+im.length+' ERRORS '+window.__errs.length;document.body.appendChild(m);});</script>";
    let checked = shots.join(format!("{name}-probe.html"));
    std::fs::write(&checked, html.replacen("<head>", &format!("<head>{probe}"), 1)).expect("write");
    let dom = chromium(&shots.join(format!("profile-{name}-dom")))
        .arg("--dump-dom")
        .arg(format!("file://{}", checked.display()))
        .output()
        .expect("chromium runs");
    let text = String::from_utf8_lossy(&dom.stdout);
    let log = String::from_utf8_lossy(&dom.stderr);
    let images = html.matches("<img ").count();
    assert!(
        text.contains(&format!("IMAGES-OK {images} ERRORS 0")),
        "{name}: the probe says {:?}\n{log}",
        text.find("id=\"probe\"").map(|i| &text[i..(i + 60).min(text.len())])
    );
    for bad in ["CONSOLE", "Uncaught", "net::ERR", "Failed to load"] {
        assert!(!log.contains(bad), "{name}: `{bad}` in the browser log:\n{log}");
    }
    let shot = shots.join(format!("{name}.png"));
    let o = chromium(&shots.join(format!("profile-{name}-shot")))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs");
    let bytes = std::fs::read(&shot).unwrap_or_else(|e| panic!("{name}: no screenshot ({e}): {o:?}"));
    assert_eq!(&bytes[1..4], b"PNG");
    // A blank 1400×2400 page compresses to a few kB; text, tables and heatmaps do not.
    assert!(
        bytes.len() > 60_000,
        "{name}: the screenshot looks blank ({} bytes)",
        bytes.len()
    );
}

#[test]
fn report_and_trend_pages_render_in_headless_chromium() {
    let opted_in =
        std::env::var("CI").is_ok_and(|v| v == "true") || std::env::var_os("DRIFTSWEEP_BROWSER_TEST").is_some();
    if !opted_in {
        eprintln!(
            "browser test not run: set DRIFTSWEEP_BROWSER_TEST=1 (installs Debian's chromium if missing; needs root)"
        );
        return;
    }
    let have = Command::new("sh")
        .args(["-c", "command -v chromium"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        let o = Command::new("sh")
            .args([
                "-c",
                "apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium",
            ])
            .output()
            .expect("sh runs");
        assert!(
            o.status.success(),
            "installing chromium: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let shots = scratch("browser");
    let run = smoke_run();
    renders_in_chromium(&run.join("report.html"), "report", &shots);
    let trend_dir = shots.join("trend");
    ok(
        bin()
            .arg("trend")
            .arg(run)
            .arg(run)
            .arg("--out")
            .arg(&trend_dir)
            .output()
            .expect("runs"),
        "trend",
    );
    renders_in_chromium(&trend_dir.join("trend.html"), "trend", &shots);
    eprintln!("screenshots in {}", shots.display());
}
