//! Issue 10: reliability. Every test here guards one failure a hostile but realistic user found:
//! a closed pipe, a status that lies, corrupt chunks, exit codes, knobs without bounds, scenes
//! that make no sense, and a NaN from a legal path.

use crate::support::scene;
use driftsweep::episode::{self, EpisodeConfig, EpisodeSeed, Outcome};
use driftsweep::profile::Profile;
use driftsweep::sensors::{SensorError, SensorModel};

/// Unit 665 of `sweeps/nightly.toml` (two_lanes, clean, μ_v −0.75, σ_v 0.1 m/s, μ_ω 0.12,
/// σ_ω 0.09 rad/s, master seed 7, replicate 1).
fn unit_665(profile: &Profile) -> episode::Episode {
    let sensors = SensorModel {
        speed: SensorError {
            offset: -0.75,
            sigma: 0.1,
            ..Default::default()
        },
        yaw_rate: SensorError {
            offset: 0.12,
            sigma: 0.09,
            ..Default::default()
        },
    };
    let seed = EpisodeSeed {
        master: 7,
        replicate: 1,
    };
    episode::run(&scene("two_lanes"), profile, &sensors, &EpisodeConfig::default(), seed).expect("valid inputs")
}

/// Item 8: a following candidate with a 0.1 s horizon passed feasibility (limits were checked
/// only at its one sample), won once every other path collided, and its next state had
/// ψ̇ = 0/0, an `error` row. The clean profile now never offers it; without the guard (as
/// published) the case is recorded as a degenerate plan, a planner failure, never as an error.
#[test]
fn nan_from_a_one_sample_following_path_issue10() {
    let ep = unit_665(&Profile::clean());
    assert_ne!(ep.outcome, Outcome::Error, "{:?}", ep.error);
    assert!(ep.error.is_none());
    assert!(ep
        .records
        .iter()
        .all(|r| r.planned_next.pose.is_finite() && r.planned_next.twist.yaw_rate.is_finite()));

    let mut published = Profile::clean();
    published.switches.guard_short_horizons = false;
    let ep = unit_665(&published);
    assert_ne!(ep.outcome, Outcome::Error, "{:?}", ep.error);
    assert!(
        ep.outcome.is_failure(&driftsweep::failure::FailureRule::default()),
        "{:?}",
        ep.outcome
    );
    assert!(ep.error.is_none());
    assert!(Outcome::DegeneratePlan.is_failure(&driftsweep::failure::FailureRule::default()));
}

// ---------------------------------------------------------------------------------------------
// The results folder, through the real binary.

use crate::support::{root, Scratch};
use crate::sweep::{assert_same_tables, bin, ok, reference_run, scratch};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn manifest(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest");
    serde_json::from_str(&text).expect("manifest is JSON")
}

/// A tiny sweep (8 units of 5 frames, chunks of 2) in its own folder, with its scene copied
/// next to it.
fn tiny_sweep(name: &str) -> (Scratch, PathBuf) {
    let dir = scratch(&format!("tiny-{name}"));
    std::fs::create_dir_all(dir.join("scenes")).expect("scenes dir");
    std::fs::copy(
        root().join("sweeps/scenes/two_lanes.json"),
        dir.join("scenes/two_lanes.json"),
    )
    .expect("copy scene");
    let file = dir.join("tiny.toml");
    std::fs::write(
        &file,
        "name = \"tiny\"\nscenes = [\"scenes/two_lanes.json\"]\nprofile = \"reference\"\nreplicates = 2\n\
         master_seed = 1\nframe_limit = 5\nchunk_units = 2\n[axes]\nspeed_offset = [-0.1, -1.0]\n\
         yaw_rate_offset = [0.0, 0.1]\nspeed_sigma = [0.1]\nyaw_rate_sigma = [0.03]\n",
    )
    .expect("write sweep");
    (dir, file)
}

fn sweep_cmd(file: &Path, out: &Path, extra: &[&str]) -> Output {
    bin()
        .args([
            "sweep",
            file.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
        ])
        .args(extra)
        .output()
        .expect("runs")
}

/// Item 1: `driftsweep sweep ... 2>&1 | head -1` exited 101 and left the sweep unfinished.
#[test]
fn a_closed_pipe_does_not_stop_the_sweep_issue10() {
    let out = scratch("closed-pipe");
    let mut child = bin()
        .args([
            "sweep",
            "sweeps/smoke.toml",
            "--threads",
            "2",
            "--out",
            out.to_str().expect("utf8"),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // Close the reading ends at once: every line the sweep prints goes into a closed pipe.
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = child.wait().expect("wait");
    assert!(status.success(), "exit {:?}", status.code());
    assert_eq!(manifest(&out)["status"], "complete");
    assert_same_tables(reference_run(), &out);
}

/// Item 2: a folder named `episodes.csv` was found only after every episode had run, and the
/// manifest said `complete` with no tables.
#[test]
fn an_output_path_that_cannot_be_written_is_found_before_the_first_episode_issue10() {
    let (dir, file) = tiny_sweep("bad-output");
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("episodes.csv")).expect("mkdir");
    let o = sweep_cmd(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("episodes.csv: is a folder"), "{}", stderr(&o));
    let chunks = std::fs::read_dir(out.join("chunks")).map(|d| d.count()).unwrap_or(0);
    assert_eq!(chunks, 0, "no episode may run");
    assert!(!out.join("manifest.json").exists());
}

/// Item 2: the status moves only forward with what is on disk; a resume keeps `started` and
/// adds a run segment; `units_done` counts.
#[test]
fn the_manifest_status_tells_the_truth_and_resume_adds_a_segment_issue10() {
    let (dir, file) = tiny_sweep("status");
    let out = dir.join("out");
    ok(sweep_cmd(&file, &out, &[]), "sweep");
    let first = manifest(&out);
    assert_eq!(first["status"], "complete");
    assert_eq!(first["units_done"], 8);
    for f in ["episodes.csv", "cells.csv", "report.md", "limits.json"] {
        assert!(out.join(f).exists(), "{f} must exist once the status is complete");
    }
    assert_eq!(first["runs"].as_array().map(Vec::len), Some(1));
    // Lose two chunks, as a kill would, and resume.
    for k in [1, 3] {
        std::fs::remove_file(out.join(format!("chunks/chunk-{k:06}.sum"))).expect("rm sum");
    }
    let o = ok(sweep_cmd(&file, &out, &["--resume"]), "resume");
    let second = manifest(&out);
    assert_eq!(second["status"], "complete");
    assert_eq!(
        second["started"], first["started"],
        "a resume must not overwrite `started`"
    );
    let runs = second["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[1]["units_run"], 4, "{}", stderr(&o));
    let total: f64 = runs.iter().map(|r| r["wall_s"].as_f64().expect("wall_s")).sum();
    assert!((second["wall_s"].as_f64().expect("wall_s") - total).abs() < 1e-9);
}

/// Item 3: resume trusted truncated or edited chunks. Each chunk has a checksum; resume
/// verifies it, says which chunks it reruns, and the tables come out identical.
#[test]
fn resume_reruns_corrupt_chunks_and_says_so_issue10() {
    let (dir, file) = tiny_sweep("corrupt");
    let (good, out) = (dir.join("good"), dir.join("out"));
    ok(sweep_cmd(&file, &good, &[]), "sweep");
    ok(sweep_cmd(&file, &out, &[]), "sweep");
    let chunk = |k: u64, ext: &str| out.join(format!("chunks/chunk-{k:06}.{ext}"));
    let text = std::fs::read_to_string(chunk(0, "csv")).expect("chunk");
    std::fs::write(chunk(0, "csv"), &text[..text.len() / 2]).expect("truncate");
    let text = std::fs::read_to_string(chunk(2, "csv")).expect("chunk");
    std::fs::write(chunk(2, "csv"), text.replacen(",0,", ",1,", 1)).expect("edit");
    std::fs::write(chunk(3, "aux"), "").expect("empty aux");
    let o = ok(sweep_cmd(&file, &out, &["--resume"]), "resume");
    let err = stderr(&o);
    for k in [0, 2, 3] {
        assert!(
            err.contains(&format!("chunk-{k:06}.csv fails its checksum")),
            "chunk {k}: {err}"
        );
    }
    assert!(err.contains("resuming"), "{err}");
    assert_same_tables(&good, &out);
}

/// Item 3: two concurrent runs into one folder: the second gets a clear error and exit 4.
#[test]
fn a_second_run_into_a_locked_folder_is_refused_issue10() {
    let (dir, file) = tiny_sweep("lock");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    let held = driftsweep::results::integrity::RunLock::acquire(&out, "the test, holding it").expect("lock");
    let o = sweep_cmd(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("in use by another driftsweep run (the test, holding it)"),
        "{}",
        stderr(&o)
    );
    drop(held);
    ok(sweep_cmd(&file, &out, &[]), "sweep after the lock is released");
}

/// Items 2 and 4: a merge whose finalisation fails records `failed` (never `complete`) and
/// exits 4, the runtime-failure code, distinct from every verdict.
#[test]
fn a_failed_merge_says_failed_and_exits_4_issue10() {
    let (dir, file) = tiny_sweep("merge-fail");
    let shards: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("shard-{i}"))).collect();
    for (i, s) in shards.iter().enumerate() {
        ok(sweep_cmd(&file, s, &["--shard", &format!("{i}/2")]), "shard");
    }
    let victim = shards[1].join("chunks/chunk-000000.csv");
    let text = std::fs::read_to_string(&victim).expect("chunk");
    std::fs::write(&victim, text.replacen(",5,", ",4,", 1) + "\n").expect("edit");
    let merged = dir.join("merged");
    let o = bin()
        .arg("merge")
        .args(shards.iter().map(|s| s.to_str().expect("utf8")))
        .args(["--out", merged.to_str().expect("utf8")])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(stderr(&o).contains("fails its checksum"), "{}", stderr(&o));
    let m = manifest(&merged);
    assert_eq!(m["status"], "failed");
    assert!(m["error"].as_str().is_some_and(|e| e.contains("chunk-000000.csv")));
    assert!(!merged.join("episodes.csv").exists());
}

/// Item 4: every exit code is documented in `--help`.
#[test]
fn exit_codes_are_documented_in_help_issue10() {
    let o = ok(bin().arg("--help").output().expect("runs"), "--help");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Exit codes:"), "{text}");
    for line in [
        "0  success",
        "1  a verdict",
        "2  bad input",
        "3  validate INCONCLUSIVE",
        "4  runtime failure",
    ] {
        assert!(text.contains(line), "missing `{line}` in:\n{text}");
    }
}

/// Item 6: knobs without bounds; every flag goes through the check of the key it overrides.
#[test]
fn flags_are_bounded_like_the_keys_they_override_issue10() {
    let (dir, file) = tiny_sweep("knobs");
    let o = sweep_cmd(&file, &dir.join("t"), &["--threads", "100000"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--threads: must be in [0, 256]"), "{}", stderr(&o));
    let run = |extra: &[&str]| {
        bin()
            .args([
                "run",
                "--scene",
                "sweeps/scenes/two_lanes.json",
                "--frame-limit",
                "2",
                "--out",
            ])
            .arg(dir.join("run"))
            .args(extra)
            .output()
            .expect("runs")
    };
    let o = run(&["--speed-offset", "60"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--speed-offset: must be a finite number in [-50, 50] m/s"),
        "{}",
        stderr(&o)
    );
    let o = run(&["--yaw-rate-sigma", "6"]);
    assert_eq!(o.status.code(), Some(2));
    // A flag that is given wins over --paper-baseline, even at 0.
    ok(run(&["--paper-baseline", "--speed-offset", "0"]), "run");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/summary.json")).expect("summary")).expect("json");
    let sensors = &summary["settings"]["sensors"];
    assert_eq!(sensors["speed_offset_mps"], 0.0, "{summary}");
    assert_eq!(sensors["speed_sigma_mps"], 0.1, "{summary}");
}

/// Item 5 (the part that is bad input in one file): duplicate axis values.
#[test]
fn duplicate_axis_values_are_bad_input_issue10() {
    let (dir, file) = tiny_sweep("dup");
    let text = std::fs::read_to_string(&file).expect("sweep");
    std::fs::write(&file, text.replace("[-0.1, -1.0]", "[-0.1, -1.0, -0.1]")).expect("write");
    let o = sweep_cmd(&file, &dir.join("out"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("key `axes.speed_offset`: duplicate value -0.1 (positions 0 and 2)"),
        "{}",
        stderr(&o)
    );
}

// ---------------------------------------------------------------------------------------------
// Item 7: scenes that make no sense, and the size limits of item 6.

use driftsweep::scene::Scene;

fn paper_stop_json() -> serde_json::Value {
    let text = std::fs::read_to_string(root().join("sweeps/scenes/paper_stop.json")).expect("scene");
    serde_json::from_str(&text).expect("json")
}

fn scene_error(v: &serde_json::Value) -> String {
    match Scene::from_json(&v.to_string(), "edited.json") {
        Ok(_) => panic!("accepted: {v}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn scenes_that_make_no_sense_are_rejected_issue10() {
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "waypoints that fold back",
            Box::new(|v| v["wp"] = serde_json::json!([[0, 0], [50, 20], [10, 4]])),
            "field `wp[1]`: the waypoints fold back on themselves here (a turn of 180.0 deg",
        ),
        (
            "a road that crosses itself",
            Box::new(|v| {
                // A loop of 400 deg on a 50 m circle, turning 20 deg at each waypoint.
                let loop_points: Vec<serde_json::Value> = (0..=20)
                    .map(|i| {
                        let a = (i as f64 * 20.0 - 90.0).to_radians();
                        serde_json::json!([50.0 * a.cos(), 50.0 + 50.0 * a.sin()])
                    })
                    .collect();
                v["wp"] = serde_json::Value::Array(loop_points);
            }),
            "the road crosses itself",
        ),
        (
            "a stop target past the end of the road",
            Box::new(|v| v["stop_target"]["s"] = serde_json::json!(120.0)),
            "field `stop_target.s`: must be on the road, in [0, 107.703) m",
        ),
        (
            "speed-profile times out of order",
            Box::new(|v| v["obs"][0]["speed_profile"] = serde_json::json!([[0, 1.0], [10, 2.0], [5, 0.0]])),
            "field `obs[0].speed_profile[2][0]`: times must not decrease: 5 s comes after 10 s",
        ),
        (
            "a road of 1e9 m",
            Box::new(|v| v["wp"] = serde_json::json!([[0, 0], [1e9, 0]])),
            "field `wp[1][0]`: must be in [-1000000, 1000000] m, got 1000000000",
        ),
        (
            "a road of 30 km",
            Box::new(|v| v["wp"] = serde_json::json!([[0, 0], [15000, 0], [30000, 10]])),
            "the road is 3.000000e4 m long; at most 20000 m is accepted",
        ),
        (
            "10^4 obstacles",
            Box::new(|v| {
                let one = v["obs"][0].clone();
                v["obs"] = serde_json::Value::Array(vec![one; 10_000]);
            }),
            "field `obs`: 10000 obstacles; at most 100 are accepted",
        ),
        (
            "too many waypoints",
            Box::new(|v| {
                v["wp"] =
                    serde_json::Value::Array((0..10_001).map(|i| serde_json::json!([i as f64 * 0.1, 0.0])).collect())
            }),
            "field `wp`: 10001 waypoints; at most 10000 are accepted",
        ),
    ];
    for (what, edit, expected) in cases {
        let mut v = paper_stop_json();
        edit(&mut v);
        let e = scene_error(&v);
        assert!(e.contains(expected), "{what}: {e}");
        assert!(e.starts_with("scene file edited.json"), "{what}: {e}");
    }
    // The shipped scenes (and equal times in a speed profile, as published) stay valid.
    assert!(Scene::from_json(&paper_stop_json().to_string(), "paper_stop.json").is_ok());
}

#[test]
fn a_byte_order_mark_is_rejected_in_json_and_toml_alike_issue10() {
    let bom = |path: &str| format!("\u{feff}{}", std::fs::read_to_string(root().join(path)).expect("file"));
    let e = Scene::from_json(&bom("sweeps/scenes/two_lanes.json"), "s.json").expect_err("BOM");
    assert!(e.to_string().contains("byte-order mark"), "{e}");
    let e = Profile::from_toml(&bom("sweeps/planners/clean.toml"), "p.toml").expect_err("BOM");
    assert!(e.to_string().contains("byte-order mark"), "{e}");
    let resolver = |p: &str| std::fs::read_to_string(root().join("sweeps").join(p)).map_err(|e| e.to_string());
    let e = driftsweep::sweep::Sweep::from_toml(&bom("sweeps/smoke.toml"), "smoke.toml", &resolver).expect_err("BOM");
    assert!(e.to_string().contains("byte-order mark"), "{e}");
}

/// A folded road ended `planner_starved` at frame 1 and was counted as a sensor failure; now
/// `run` refuses it with exit 2.
#[test]
fn run_refuses_a_folded_road_with_exit_2_issue10() {
    let dir = scratch("folded");
    let mut v = paper_stop_json();
    v["wp"] = serde_json::json!([[0, 0], [50, 20], [0, 1]]);
    v.as_object_mut().expect("object").remove("stop_target");
    let path = dir.join("folded.json");
    std::fs::write(&path, v.to_string()).expect("write");
    let o = bin()
        .args(["run", "--scene", path.to_str().expect("utf8"), "--out"])
        .arg(dir.join("out"))
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("fold back on themselves"), "{}", stderr(&o));
}
