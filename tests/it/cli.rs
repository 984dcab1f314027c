//! The real `driftsweep` binary: outputs, determinism and error messages for bad input.

use crate::support::{read_csv, root, Scratch};
use std::path::Path;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_driftsweep"))
}

fn temp_dir(name: &str) -> Scratch {
    Scratch::new("it", name)
}

fn run_cli(args: &[&str]) -> Output {
    bin().args(args).current_dir(root()).output().expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const TRACE_HEADER_PREFIX: [&str; 20] = [
    "frame",
    "t",
    "x",
    "y",
    "yaw",
    "vx",
    "yaw_rate",
    "lane_id",
    "mode",
    "cost",
    "init_x",
    "init_y",
    "init_yaw",
    "eps_x",
    "eps_y",
    "eps_yaw",
    "speed_meas",
    "yaw_rate_meas",
    "min_gap",
    "off_road_m",
];

#[test]
fn run_writes_the_trace_and_the_summary() {
    let out = temp_dir("run");
    let o = run_cli(&[
        "run",
        "--scene",
        "sweeps/scenes/two_lanes.json",
        "--profile",
        "reference",
        "--mode",
        "local",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("outcome goal after 145 frames"), "{text}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).expect("trace.csv");
    let header: Vec<&str> = trace.lines().next().expect("header").split(',').collect();
    for col in TRACE_HEADER_PREFIX {
        assert!(header.contains(&col), "column {col} in {header:?}");
    }
    let rows = read_csv(&out.join("trace.csv"));
    assert_eq!(rows.len(), 145);
    assert_eq!(rows[0]["mode"], "VK");
    assert_eq!(rows[9]["mode"], "FLW");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary")).expect("json");
    assert_eq!(summary["outcome"], "goal");
    assert_eq!(summary["frames"], 145);
    assert!((summary["end_time"].as_f64().expect("number") - 14.5).abs() < 1e-9);
    assert_eq!(summary["settings"]["profile"]["switches"]["projection"], "grid");
    assert_eq!(summary["settings"]["estimator"], "planned_plus_noise");
    assert_eq!(summary["settings"]["sensors"]["speed_sigma_mps"], 0.0);
}

fn trace_bytes(dir: &Path, seed: &str) -> Vec<u8> {
    let o = run_cli(&[
        "run",
        "--scene",
        "sweeps/scenes/two_lanes.json",
        "--paper-baseline",
        "--seed",
        seed,
        "--out",
        dir.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::read(dir.join("trace.csv")).expect("trace")
}

#[test]
fn the_same_seed_gives_a_byte_identical_trace() {
    let a = trace_bytes(&temp_dir("seed-a"), "7");
    let b = trace_bytes(&temp_dir("seed-b"), "7");
    assert_eq!(a, b, "same seed, same bytes");
    let c = trace_bytes(&temp_dir("seed-c"), "8");
    assert_ne!(a, c, "another seed draws other noise");
}

/// Runs `run` with a scene file holding `scene_text` and extra flags; returns (exit code, stderr).
fn bad_run(name: &str, scene_text: &str, extra: &[&str]) -> (i32, String) {
    let dir = temp_dir(name);
    let scene = dir.join("scene.json");
    std::fs::write(&scene, scene_text).expect("write scene");
    let mut args = vec!["run", "--scene", scene.to_str().expect("utf8"), "--out"];
    let out = dir.join("out");
    args.push(out.to_str().expect("utf8"));
    args.extend_from_slice(extra);
    let o = run_cli(&args);
    (o.status.code().unwrap_or(-1), stderr(&o))
}

const GOOD: &str = r#"{"target_speed": 20.0, "wp": [[0,0],[50,10],[100,10],[150,20]], "lane_width": 4.0,
 "num_lanes_left": 0, "num_lanes_right": 1, "obs": [{"pose_coord": "Frenet", "pose": [25,0,0], "length": 5.0,
 "width": 2.2, "speed_profile": [[0,1],[10,3]]}], "pose": [0,0,0], "vel": [5,0,0]}"#;

#[test]
fn bad_input_exits_2_naming_the_file_and_the_field() {
    let cases: Vec<(&str, String, Vec<&str>, Vec<&str>)> = vec![
        (
            "malformed",
            GOOD.replace("\"lane_width\": 4.0,", "\"lane_width\": 4.0"),
            vec![],
            vec!["scene.json", "line"],
        ),
        (
            "missing",
            GOOD.replace("\"target_speed\": 20.0,", ""),
            vec![],
            vec!["scene.json", "missing field `target_speed`"],
        ),
        (
            "unknown",
            GOOD.replace("\"pose\": [0,0,0]", "\"pose\": [0,0,0], \"colour\": 3"),
            vec![],
            vec!["scene.json", "unknown field `colour`"],
        ),
        (
            "one-waypoint",
            GOOD.replace("[[0,0],[50,10],[100,10],[150,20]]", "[[0,0]]"),
            vec![],
            vec!["scene.json", "`wp`", "at least 2"],
        ),
        (
            "narrow",
            GOOD.replace("\"lane_width\": 4.0", "\"lane_width\": 1.5"),
            vec![],
            vec!["scene.json", "`lane_width`", "wider than the car"],
        ),
        (
            "huge-number",
            GOOD.replace("\"length\": 5.0", "\"length\": 1e999"),
            vec![],
            vec!["scene.json"],
        ),
        (
            "negative-width",
            GOOD.replace("\"width\": 2.2", "\"width\": -2.2"),
            vec![],
            vec!["scene.json", "`obs[0].width`", "(0, 100]"],
        ),
        (
            "bad-coord",
            GOOD.replace("\"Frenet\"", "\"Cartesian\""),
            vec![],
            vec!["`obs[0].pose_coord`", "Frenet"],
        ),
        (
            "negative-sigma",
            GOOD.to_string(),
            vec!["--speed-sigma", "-0.1"],
            vec!["--speed-sigma", "[0, 50]"],
        ),
        (
            "nan-offset",
            GOOD.to_string(),
            vec!["--yaw-rate-offset", "NaN"],
            vec!["--yaw-rate-offset", "finite"],
        ),
        (
            "inf-sigma",
            GOOD.to_string(),
            vec!["--yaw-rate-sigma", "inf"],
            vec!["--yaw-rate-sigma", "finite"],
        ),
        (
            "bad-profile",
            GOOD.to_string(),
            vec!["--profile", "fastest"],
            vec!["--profile", "fastest", "reference, clean"],
        ),
    ];
    for (name, text, extra, needles) in cases {
        let (code, err) = bad_run(name, &text, &extra);
        assert_eq!(code, 2, "{name}: exit code; stderr: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` not in: {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

#[test]
fn a_bad_profile_file_names_the_key() {
    let dir = temp_dir("profile");
    let text = std::fs::read_to_string(root().join("sweeps/planners/clean.toml"))
        .expect("clean.toml")
        .replace("ko = 0.5", "ko = -1.0");
    let path = dir.join("p.toml");
    std::fs::write(&path, text).expect("write");
    let scene = root().join("sweeps/scenes/two_lanes.json");
    let out = dir.join("out");
    let o = run_cli(&[
        "run",
        "--scene",
        scene.to_str().expect("utf8"),
        "--profile",
        path.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("p.toml") && err.contains("hyper.ko") && err.contains("[0, 1000000]"),
        "{err}"
    );
}

#[test]
fn a_missing_scene_file_is_bad_input() {
    let o = run_cli(&[
        "run",
        "--scene",
        "sweeps/scenes/nope.json",
        "--out",
        temp_dir("missing").to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("reading scene file sweeps/scenes/nope.json"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_unwritable_output_folder_fails_before_any_work() {
    let dir = temp_dir("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").expect("write");
    let out = file.join("sub");
    let o = run_cli(&[
        "run",
        "--scene",
        "sweeps/scenes/two_lanes.json",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("creating output folder"), "{}", stderr(&o));
}

#[test]
fn bench_prints_the_readme_figures_and_writes_them_as_json() {
    // One timed run per episode and a 20-unit throughput run: checks the command, not the speed.
    let dir = temp_dir("bench");
    let json = dir.join("bench.json");
    let o = run_cli(&[
        "bench",
        "--runs",
        "1",
        "--sweep-units",
        "20",
        "--skip-memory",
        "--skip-process",
        "--json",
        json.to_str().expect("utf8"),
    ]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(0), "{out}{}", stderr(&o));
    for needle in [
        "| noise-free `two_lanes` episode, `reference`, 1 thread, in process |",
        "| noise-free `paper_stop` episode, `clean`, 1 thread, in process |",
        "× the published 5.4–5.5 s",
        "| the same on 2 threads |",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in\n{out}");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    let episodes = report["episodes"].as_array().expect("episodes");
    assert_eq!(episodes.len(), 4);
    assert_eq!(
        episodes[0]["frames"], 145,
        "the noise-free two_lanes episode reaches its goal in 145 frames"
    );
    assert!(episodes
        .iter()
        .all(|e| e["median_ms"].as_f64().is_some_and(|m| m > 0.0)));
    assert_eq!(report["throughput"]["units"], 20);
    assert!(report["throughput"]["scaling_2_threads"]
        .as_f64()
        .is_some_and(|r| r > 0.0));
}

#[test]
fn bench_times_whole_processes_side_by_side_with_a_published_command_issue15() {
    // `true` stands in for the published binary: checks the rounds, rows and JSON, not a speed.
    let dir = temp_dir("bench_side_by_side");
    let json = dir.join("bench.json");
    let o = run_cli(&[
        "bench",
        "--published-cmd",
        "true",
        "--process-rounds",
        "2",
        "--process-runs",
        "1",
        "--runs",
        "1",
        "--skip-throughput",
        "--skip-memory",
        "--json",
        json.to_str().expect("utf8"),
    ]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(0), "{out}{}", stderr(&o));
    for needle in [
        "One run of `driftsweep bench` (",
        "| published implementation, noise-free `two_lanes`, whole process",
        "| noise-free `two_lanes`, `reference`, whole process (`driftsweep run`, traces written) |",
        "| noise-free `paper_stop`, `clean`, whole process (`driftsweep run`, traces written) |",
        "× the published median of this run",
        "measured above",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in\n{out}");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json written")).expect("valid json");
    assert_eq!(report["processes"]["published_ms"].as_array().map(Vec::len), Some(2));
    let runs = report["processes"]["driftsweep_run"]
        .as_array()
        .expect("driftsweep_run");
    assert_eq!(runs.len(), 4);
    assert!(runs
        .iter()
        .all(|r| r["runs"] == 2 && r["speedup_vs_published"].is_number()));
    assert!(report["date"]
        .as_str()
        .is_some_and(|d| d.len() == 10 && d.starts_with("20")));
    // A published command that fails is a runtime failure (exit 4), named in the message.
    let o = run_cli(&[
        "bench",
        "--published-cmd",
        "false",
        "--process-rounds",
        "1",
        "--skip-episodes",
        "--skip-throughput",
        "--skip-memory",
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(stderr(&o).contains("the published command `false`"), "{}", stderr(&o));
}

#[test]
fn bench_rejects_bad_flags_with_exit_code_2() {
    for (args, needle) in [
        (vec!["bench", "--runs", "0"], "--runs: must be in [1, 10000], got 0"),
        (
            vec!["bench", "--memory-episodes", "1234"],
            "--memory-episodes: must be a multiple of 200",
        ),
        (
            vec![
                "bench",
                "--skip-episodes",
                "--skip-process",
                "--sweep",
                "sweeps/nope.toml",
            ],
            "sweeps/nope.toml",
        ),
        (
            vec!["bench", "--process-runs", "0"],
            "--process-runs: must be in [1, 1000], got 0",
        ),
        (
            vec!["bench", "--published-cmd", " "],
            "--published-cmd: must be a non-empty command line",
        ),
    ] {
        let o = run_cli(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}
