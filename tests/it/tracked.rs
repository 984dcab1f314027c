//! The tracked truth (issue 13): a kinematic bicycle under the tracking controller, with
//! datasheet sensors sampled at their own rates and estimators on the samples.

use crate::support::scene;
use driftsweep::episode::{self, Episode, EpisodeConfig, EpisodeSeed, Outcome};
use driftsweep::profile::Profile;
use driftsweep::sensors::datasheet::SensorSuite;
use driftsweep::sensors::{Estimator, SensorModel};
use driftsweep::vehicle::tracked::TrackedSetup;
use driftsweep::vehicle::{Truth, Vehicle};

fn tracked(name: &str, profile: &Profile, sensors: SensorSuite, estimator: Estimator, frames: usize) -> Episode {
    let config = EpisodeConfig {
        estimator,
        frame_limit: frames,
        ..Default::default()
    };
    let truth = Truth::Tracked(TrackedSetup {
        vehicle: Vehicle::midsize(),
        sensors,
    });
    episode::run_with_truth(
        &scene(name),
        profile,
        &SensorModel::default(),
        &config,
        EpisodeSeed::default(),
        &truth,
    )
    .expect("valid inputs")
}

/// (max |ε_x|, max |ε_y|, max |ε_yaw|, max |tracking lateral|, max |tracking along|).
fn extremes(ep: &Episode) -> [f64; 5] {
    let mut m = [0.0f64; 5];
    for r in &ep.records {
        let t = r.tracking.unwrap_or_default();
        for (k, v) in [r.eps.x, r.eps.y, r.eps.yaw, t.lat_m, t.lon_m].into_iter().enumerate() {
            m[k] = m[k].max(v.abs());
        }
    }
    m
}

#[test]
fn ideal_sensors_and_dead_reckoning_reach_the_goal_and_stop_issue13() {
    for (name, expected) in [("two_lanes", Outcome::Goal), ("paper_stop", Outcome::Completed)] {
        for profile in [Profile::reference(), Profile::clean()] {
            let ep = tracked(name, &profile, SensorSuite::ideal(), Estimator::DeadReckoningArc, 200);
            let m = extremes(&ep);
            let last = ep.final_truth;
            eprintln!(
                "{name} {}: {} after {} frames ({:.1} s), max |eps| = ({:.2e} m, {:.2e} m, {:.2e} rad), \
                 max tracking error lat {:.4} m, lon {:.4} m, final speed {:.4}",
                profile.name,
                ep.outcome.name(),
                ep.frames,
                ep.end_time,
                m[0],
                m[1],
                m[2],
                m[3],
                m[4],
                last.twist.vx
            );
            assert_eq!(ep.outcome, expected, "{name} {}", profile.name);
            assert!(m[0] < 1e-4 && m[1] < 1e-4 && m[2] < 1e-5, "{name}: {m:?}");
            assert!(m[3] < 0.1 && m[4] < 0.1, "{name}: {m:?}");
            if name == "paper_stop" {
                // Stops and holds: at rest over the last 2 s.
                let tail = &ep.records[ep.records.len() - 20..];
                let moved =
                    (tail[19].truth.pose.x - tail[0].truth.pose.x).hypot(tail[19].truth.pose.y - tail[0].truth.pose.y);
                assert!(
                    last.twist.vx < 0.01 && moved < 0.01,
                    "{name}: v {} moved {moved}",
                    last.twist.vx
                );
            }
        }
    }
}

fn bin(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_driftsweep"))
        .args(args)
        .current_dir(crate::support::root())
        .output()
        .expect("the binary runs")
}

fn out_dir(name: &str) -> crate::support::Scratch {
    crate::support::Scratch::absent("it", name)
}

#[test]
fn the_paper_sensor_file_under_the_executed_truth_is_todays_paper_baseline_issue13() {
    let (a, b) = (out_dir("paper-file"), out_dir("paper-flag"));
    let scene = "sweeps/scenes/two_lanes.json";
    let file = bin(&[
        "run",
        "--scene",
        scene,
        "--sensors",
        "sweeps/sensors/paper.toml",
        "--out",
        a.to_str().unwrap(),
    ]);
    let flag = bin(&[
        "run",
        "--scene",
        scene,
        "--paper-baseline",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(file.status.success() && flag.status.success());
    let read = |d: &std::path::Path| std::fs::read(d.join("trace.csv")).expect("trace");
    assert_eq!(read(&a), read(&b), "byte-identical traces");
    let header = String::from_utf8(read(&a)).expect("utf-8");
    assert!(
        !header.lines().next().unwrap_or("").contains("track_"),
        "no tracking columns when executed"
    );
}

#[test]
fn bad_sensor_and_vehicle_files_exit_2_naming_file_and_key_issue13() {
    let dir = out_dir("bad-files");
    std::fs::create_dir_all(&dir).expect("dir");
    let cases = [
        (
            "sensors",
            "[gyro]\nnoise_density_deg_s_rthz = -0.1\n",
            "gyro.noise_density_deg_s_rthz",
        ),
        (
            "sensors",
            "[gyro]\nbias_instability_deg_s = 0.1\nbias_tau_s = 0\n",
            "gyro.bias_tau_s",
        ),
        ("sensors", "[wheel_speed]\nrate_hz = 15\n", "wheel_speed.rate_hz"),
        ("sensors", "[gyro]\nlatency_s = 0.5\n", "gyro.latency_s"),
        ("vehicle", "wheelbase_m = 0\n", "wheelbase_m"),
    ];
    for (i, (flag, text, key)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, text).expect("write");
        let out = dir.join(format!("out{i}"));
        let o = bin(&[
            "run",
            "--scene",
            "sweeps/scenes/two_lanes.json",
            "--truth",
            "tracked",
            &format!("--{flag}"),
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(
            err.contains(&format!("bad{i}.toml")) && err.contains(key),
            "{key}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn tracked_runs_append_the_tracking_columns_issue13() {
    let out = out_dir("tracked-columns");
    let o = bin(&[
        "run",
        "--scene",
        "sweeps/scenes/paper_stop.json",
        "--truth",
        "tracked",
        "--sensors",
        "sweeps/sensors/automotive_esc.toml",
        "--estimator",
        "accelerometer",
        "--frame-limit",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = crate::support::read_csv(&out.join("trace.csv"));
    assert_eq!(rows.len(), 30);
    for col in driftsweep::results::TRACKING_COLUMNS {
        assert!(rows[5].contains_key(*col), "{col}");
    }
    assert!(crate::support::f(&rows[5], "track_lat_m").abs() < 0.5);
}

#[test]
fn a_datasheet_spec_with_a_10x_gyro_bias_fails_issue13() {
    let out = out_dir("spec-bias10x");
    let o = bin(&[
        "validate",
        "sweeps/specs/automotive_esc_bias10x.toml",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("automotive_esc_bias10x: FAIL"), "{text}");
}
