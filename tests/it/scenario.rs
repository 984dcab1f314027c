//! Scenario families in sweeps (issue 12): common random numbers across cells, scene axes,
//! determinism over threads, shards and resume, replay's scene.json, and bad family files.

use crate::support::{f, read_csv, root};
use crate::sweep::{assert_same_tables, bin, ok, scratch};
use std::path::{Path, PathBuf};

/// A small sweep of two families and a published scene, written into `dir`.
fn family_sweep(dir: &Path, axes: &str) -> PathBuf {
    let sweeps = root().join("sweeps");
    let text = format!(
        r#"name = "families"
scenes = ["{s}/scenarios/highway_curve.toml", "{s}/scenarios/cut_in.toml", "{s}/scenes/two_lanes.json"]
profile = "{s}/planners/highway.toml"
replicates = 3
master_seed = 11
frame_limit = 30
chunk_units = 4

[axes]
{axes}
"#,
        s = sweeps.display()
    );
    let path = dir.join("families.toml");
    std::fs::write(&path, text).expect("write sweep");
    path
}

const SENSOR_AXES: &str = "yaw_rate_scale_error = [0.0, 0.05]\nspeed_sigma = [0.3]";

fn sweep(file: &Path, out: &Path, extra: &[&str]) {
    ok(
        bin()
            .args([
                "sweep",
                file.to_str().expect("utf8"),
                "--out",
                out.to_str().expect("utf8"),
            ])
            .args(extra)
            .output()
            .expect("runs"),
        &format!("sweep {extra:?}"),
    );
}

/// One run of the family sweep, shared by the tests of this file (see
/// [`crate::support::Scratch::shared`]: its folder stays until the next test run).
fn family_run() -> PathBuf {
    static RUN: std::sync::OnceLock<crate::support::Scratch> = std::sync::OnceLock::new();
    let dir = RUN.get_or_init(|| {
        let dir = crate::support::Scratch::shared("sweep", "families");
        let file = family_sweep(&dir, SENSOR_AXES);
        sweep(&file, &dir.join("run"), &["--threads", "2"]);
        dir
    });
    dir.join("run")
}

#[test]
fn a_replicate_drives_the_same_scenario_in_every_cell_and_another_one_across_replicates_issue12() {
    let rows = read_csv(&family_run().join("episodes.csv"));
    assert_eq!(rows.len(), 3 * 2 * 3, "3 scenes x 2 cells x 3 replicates");
    let key = |r: &std::collections::HashMap<String, String>| {
        let mut cols: Vec<(&String, &String)> = r.iter().filter(|(k, _)| k.starts_with("scenario_")).collect();
        cols.sort();
        format!("{cols:?}")
    };
    for scene in ["highway_curve", "cut_in"] {
        let of = |rep: &str, scale: f64| {
            rows.iter()
                .find(|r| r["scene"] == scene && r["replicate"] == rep && f(r, "yaw_rate_scale_error") == scale)
                .expect("row")
        };
        for rep in ["0", "1", "2"] {
            assert_eq!(
                key(of(rep, 0.0)),
                key(of(rep, 0.05)),
                "{scene} replicate {rep}: same scenario in both cells"
            );
            assert!(f(of(rep, 0.0), "scenario_ego_speed").is_finite());
        }
        assert_ne!(key(of("0", 0.0)), key(of("1", 0.0)), "{scene}: replicates differ");
    }
    // The published scene has no drawn parameters and a control like every scene.
    let fixed = rows.iter().find(|r| r["scene"] == "two_lanes").expect("two_lanes row");
    assert_eq!(fixed["scenario_ego_speed"], "", "NaN is an empty field");
    assert!(!fixed["control_outcome"].is_empty());
    let cells = read_csv(&family_run().join("cells.csv"));
    for c in &cells {
        let n = f(c, "n") - f(c, "n_infeasible_scenario");
        assert!(f(c, "sensor_failure_rate").is_nan() || n > 0.0);
    }
}

#[test]
fn scenario_sweeps_are_identical_over_threads_shards_and_resume_issue12() {
    let dir = scratch("families-det");
    let file = family_sweep(&dir, SENSOR_AXES);
    let one = dir.join("one");
    sweep(&file, &one, &["--threads", "1"]);
    assert_same_tables(&family_run(), &one);
    let shards: Vec<PathBuf> = (0..2)
        .map(|i| {
            let out = dir.join(format!("shard-{i}"));
            sweep(&file, &out, &["--threads", "1", "--shard", &format!("{i}/2")]);
            out
        })
        .collect();
    let merged = dir.join("merged");
    ok(
        bin()
            .arg("merge")
            .args(shards.iter().map(|d| d.to_str().expect("utf8")))
            .args(["--out", merged.to_str().expect("utf8")])
            .output()
            .expect("merge"),
        "merge",
    );
    assert_same_tables(&family_run(), &merged);
    // Resume: a chunk whose checksum is gone is run again, and the tables come out the same.
    let chunks = one.join("chunks");
    let sum = std::fs::read_dir(&chunks)
        .expect("chunks")
        .map(|e| e.expect("entry").path())
        .find(|p| p.to_string_lossy().ends_with(".sum"))
        .expect("a checksum file");
    std::fs::remove_file(&sum).expect("remove checksum");
    sweep(&file, &one, &["--threads", "2", "--resume"]);
    assert_same_tables(&family_run(), &one);
}

#[test]
fn a_scene_axis_sets_the_parameter_for_its_cell_issue12() {
    let dir = scratch("families-axis");
    let file = family_sweep(&dir, "\"road.radius\" = [500, 1400]");
    let out = dir.join("run");
    sweep(&file, &out, &["--threads", "2"]);
    let rows = read_csv(&out.join("episodes.csv"));
    for r in rows.iter().filter(|r| r["scene"] != "two_lanes") {
        let radius = f(r, "road.radius");
        for (k, v) in r
            .iter()
            .filter(|(k, _)| k.starts_with("scenario_") && k.ends_with("_radius"))
        {
            assert_eq!(v.parse::<f64>().expect(k), radius, "{k}");
        }
    }
    // The other draws stay: replicate 0 has the same ego speed in both cells.
    let speeds: Vec<f64> = rows
        .iter()
        .filter(|r| r["scene"] == "highway_curve" && r["replicate"] == "0")
        .map(|r| f(r, "scenario_ego_speed"))
        .collect();
    assert_eq!(speeds.len(), 2);
    assert_eq!(speeds[0], speeds[1]);
}

#[test]
fn replay_writes_a_scene_json_that_run_reproduces_issue12() {
    let run = family_run();
    // Unit 7: cut_in (scene 1), cell 2 (yaw-rate scale error 0), replicate 1.
    let out = scratch("families-replay");
    let o = ok(
        bin()
            .args([
                "replay",
                run.to_str().expect("utf8"),
                "--unit",
                "7",
                "--out",
                out.to_str().expect("utf8"),
            ])
            .output()
            .expect("replay"),
        "replay",
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("identical to the stored row") && stdout.contains("scene.json"),
        "{stdout}"
    );
    let again = scratch("families-run");
    ok(
        bin()
            .args([
                "run",
                "--scene",
                out.join("scene.json").to_str().expect("utf8"),
                "--profile",
                root().join("sweeps/planners/highway.toml").to_str().expect("utf8"),
                "--speed-sigma",
                "0.3",
                "--seed",
                "11",
                "--replicate",
                "1",
                "--frame-limit",
                "30",
                "--out",
                again.to_str().expect("utf8"),
            ])
            .output()
            .expect("run"),
        "run --scene scene.json",
    );
    let (a, b) = (
        std::fs::read(out.join("trace.csv")).expect("replayed trace"),
        std::fs::read(again.join("trace.csv")).expect("run trace"),
    );
    assert!(a == b, "run --scene scene.json reproduces the replayed episode");
}

#[test]
fn bad_scenario_files_exit_2_naming_the_file_and_key_issue12() {
    let dir = scratch("families-bad");
    let good = std::fs::read_to_string(root().join("sweeps/scenarios/cut_in.toml")).expect("cut_in");
    let cases = [
        (
            "radius = { uniform = [600, 1500] }",
            "radius = 3",
            "road.segments[1].radius",
        ),
        ("length = 150", "length = -10", "road.segments[0].length"),
        ("speed = { uniform = [18, 24] }", "speed = -1", "ego.speed"),
        (
            "cut_in_duration = { uniform = [2.5, 4] }",
            "cut_in_duration = { normal = [3, -0.5], clip = [2, 4] }",
            "traffic[0].cut_in_duration",
        ),
        (
            "turn = { choice = [-1, 1] }",
            "turn = { choice = [] }",
            "road.segments[1].turn",
        ),
        ("to_lane = 1", "to_lane = 2", "traffic[0].to_lane"),
        (
            "lane = 0\nposition = { uniform = [32, 50] }",
            "lane = 1\nposition = 2",
            "traffic[0].position",
        ),
    ];
    for (i, (from, to, key)) in cases.into_iter().enumerate() {
        assert!(good.contains(from), "{from}");
        let mut text = good.replacen(from, to, 1);
        if key == "traffic[0].position" {
            text = text.replacen("to_lane = 1", "to_lane = 0", 1);
        }
        let family = dir.join(format!("bad{i}.toml"));
        std::fs::write(&family, text).expect("write family");
        let sweep_file = dir.join(format!("sweep{i}.toml"));
        std::fs::write(
            &sweep_file,
            format!("name = \"bad\"\nscenes = [\"{}\"]\nreplicates = 1\n", family.display()),
        )
        .expect("write sweep");
        let o = bin()
            .args([
                "sweep",
                sweep_file.to_str().expect("utf8"),
                "--out",
                dir.join("out").to_str().expect("utf8"),
            ])
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{to}: {err}");
        assert!(
            err.contains(&format!("bad{i}.toml")) && err.contains(key),
            "{to}: {err}"
        );
    }
}
