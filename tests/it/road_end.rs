//! Issue 12 items 6–8: why two_lanes runs out of paths at the end of the road (`road_end`),
//! lane departure as a measured outcome, and the `[failure]` table.

use crate::support::{root, scene};
use crate::sweep::{bin, ok, scratch};
use driftsweep::episode::{self, EpisodeConfig, EpisodeSeed, Outcome};
use driftsweep::metrics::episode_metrics;
use driftsweep::planner::Mode;
use driftsweep::profile::Profile;
use driftsweep::sensors::{SensorError, SensorModel};

/// two_lanes with μ_v = −1.0 m/s, μ_ω = 0 and the paper's noise (σ_v 0.1 m/s, σ_ω 0.03 rad/s).
fn slow_speed_sensor() -> SensorModel {
    SensorModel {
        speed: SensorError {
            offset: -1.0,
            sigma: 0.1,
            ..Default::default()
        },
        yaw_rate: SensorError {
            sigma: 0.03,
            ..Default::default()
        },
    }
}

fn episode(profile: &Profile, master: u64, replicate: u64, collect: bool) -> episode::Episode {
    let config = EpisodeConfig {
        collect_candidates: collect,
        ..Default::default()
    };
    episode::run(
        &scene("two_lanes"),
        profile,
        &slow_speed_sensor(),
        &config,
        EpisodeSeed { master, replicate },
    )
    .expect("valid inputs")
}

/// Unit 96 of the smoke sweep (master seed 2023, replicate 0): the leader's prediction vanishes
/// past the end of its lane, the ego closes on it, the only feasible path left is a one-sample
/// following path whose next state brakes at about −89 m/s², and the next frame has no
/// kinematically feasible candidate. That is `road_end`, not `planner_starved`.
#[test]
fn unit_96_runs_out_of_paths_at_the_road_end_issue12() {
    let ep = episode(&Profile::reference(), 2023, 0, true);
    assert_eq!(ep.outcome, Outcome::RoadEnd, "ended at {:.1} s", ep.end_time);
    let n = ep.records.len();
    let last = &ep.records[n - 1];
    // Obstacle 1 (the 10 m/s leader in lane 0): finite predicted poses per frame.
    let finite = |r: &episode::FrameRecord| r.obstacles[1].predicted.iter().filter(|p| p.is_finite()).count();
    let tail: Vec<usize> = ep.records[n - 14..].iter().map(finite).collect();
    assert!(tail.windows(2).all(|w| w[1] <= w[0]), "{tail:?}");
    assert_eq!((tail[0], finite(last)), (17, 4), "of 51 predicted poses: {tail:?}");
    assert!(last.nearest_prediction_cut && last.nearest_obstacle == 1);
    assert!(
        last.min_gap < 2.1 && last.truth.twist.vx > 17.8,
        "{} m at {} m/s",
        last.min_gap,
        last.truth.twist.vx
    );
    assert_eq!(last.mode, Mode::Following);
    assert!(
        last.horizon_s < 0.11,
        "a one-sample following path, T = {}",
        last.horizon_s
    );
    assert!(last.planned_next.accel.ax < -80.0, "{}", last.planned_next.accel.ax);
    // The trace is the published behaviour: only the outcome's name changed.
    let profile = Profile::reference();
    assert!(episode::ran_out_at_road_end(
        &scene("two_lanes")
            .road(profile.switches.projection, profile.switches.waypoint_filter)
            .expect("road"),
        profile.hyper.maxt,
        last
    ));
}

/// The issue's "must show": 50 replicates, reference profile, no failure caused by the end of
/// the road (every episode reaches the goal or ends `road_end`); the clean profile, whose road
/// continues past its end, never ends `road_end`.
#[test]
fn no_failure_at_the_road_end_in_50_replicates_issue12() {
    let reference = Profile::reference();
    let outcomes: Vec<Outcome> = (0..50).map(|r| episode(&reference, 2309, r, false).outcome).collect();
    let road_end = outcomes.iter().filter(|&&o| o == Outcome::RoadEnd).count();
    assert!(
        outcomes.iter().all(|o| matches!(o, Outcome::Goal | Outcome::RoadEnd)),
        "{outcomes:?}"
    );
    assert_eq!(road_end, 13, "{outcomes:?}");
    let clean = Profile::clean();
    for r in 0..50 {
        let ep = episode(&clean, 2309, r, false);
        assert_ne!(ep.outcome, Outcome::RoadEnd, "replicate {r}");
        if ep.outcome == Outcome::PlannerStarved {
            let last = ep.records.last().expect("frames");
            assert!(
                !last.nearest_prediction_cut && last.s_ref < 110.0,
                "replicate {r}: starved at s = {} m",
                last.s_ref
            );
        }
    }
}

/// The paper's "riding on the lane bound" (μ_ω = 0.04 rad/s): the ego drifts across the divider
/// of the lane it keeps; the baseline drives inside its lanes.
#[test]
fn lane_departures_are_measured_issue12() {
    let profile = Profile::reference();
    let s = scene("two_lanes");
    let road = s
        .road(profile.switches.projection, profile.switches.waypoint_filter)
        .expect("road");
    let metrics = |sensors: SensorModel| {
        let ep = episode::run(
            &s,
            &profile,
            &sensors,
            &EpisodeConfig::default(),
            EpisodeSeed::default(),
        )
        .expect("valid");
        for r in &ep.records {
            assert!(r.lane_departure_m >= 0.0);
        }
        episode_metrics(&ep, s.lane_width, road.left_edge_offset_m, road.lanes.len())
    };
    let mut riding = SensorModel::paper_baseline();
    riding.yaw_rate.offset = 0.04;
    let m = metrics(riding);
    assert!(m.lane_departures >= 1 && m.lane_departure_max_m > 0.05, "{m:?}");
    let first = m.first_lane_departure_time.expect("a departure");
    assert!(first > 0.0 && m.lane_departure_time_s >= 0.1 - 1e-9, "{m:?}");
    let base = metrics(SensorModel::default());
    assert_eq!(
        (
            base.lane_departures,
            base.lane_departure_max_m,
            base.first_lane_departure_time
        ),
        (0, 0.0, None),
        "noise-free: lane changes are under way, never departures"
    );
}

fn write_sweep(dir: &std::path::Path, failure: &str) -> std::path::PathBuf {
    let scenes = root().join("sweeps/scenes/two_lanes.json");
    let text = format!(
        "name = \"road_end\"\nscenes = [{:?}]\nprofile = \"reference\"\nreplicates = 6\nmaster_seed = 2023\n\n[axes]\nspeed_offset = [-1.0]\nyaw_rate_offset = [0.0]\nspeed_sigma = [0.1]\nyaw_rate_sigma = [0.03]\n\n{failure}",
        scenes.display().to_string()
    );
    std::fs::create_dir_all(dir).expect("scratch dir");
    let path = dir.join("sweep.toml");
    std::fs::write(&path, text).expect("write sweep");
    path
}

fn run_sweep(
    dir: &std::path::Path,
    failure: &str,
) -> (Vec<std::collections::HashMap<String, String>>, serde_json::Value) {
    let file = write_sweep(dir, failure);
    let out = dir.join("out");
    ok(
        bin()
            .args([
                "sweep",
                file.to_str().expect("utf8"),
                "--out",
                out.to_str().expect("utf8"),
            ])
            .output()
            .expect("runs"),
        "sweep",
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).expect("manifest")).expect("json");
    (crate::support::read_csv(&out.join("cells.csv")), manifest)
}

/// `[failure] road_end = true` turns the road-end episodes back into failures; the rule is
/// recorded in the manifest and the report; bad values exit 2 naming the file and key.
#[test]
fn failure_table_sets_what_fails_issue12() {
    let dir = scratch("failure_table");
    let (default_cells, manifest) = run_sweep(&dir.join("a"), "");
    assert_eq!(manifest["failure"]["road_end"], serde_json::json!(false));
    let c = &default_cells[0];
    assert!(c["n_road_end"] != "0" && c["n_failure"] == "0", "{c:?}");
    let (strict_cells, manifest) = run_sweep(&dir.join("b"), "[failure]\nroad_end = true\nlane_departure = true\n");
    assert_eq!(manifest["failure"]["lane_departure"], serde_json::json!(true));
    let s = &strict_cells[0];
    let n = |k: &str| s[k].parse::<u64>().expect("count");
    assert!(n("n_failure") >= n("n_road_end") && n("n_road_end") > 0, "{s:?}");
    let report = std::fs::read_to_string(dir.join("b/out/report.md")).expect("report");
    assert!(
        report.contains("running out of paths at the end of the road (road_end)"),
        "{report}"
    );
    for (table, key) in [
        ("[failure]\noff_road_tolerance_m = 99\n", "failure.off_road_tolerance_m"),
        ("[failure]\nroad_end = \"yes\"\n", "failure.road_end"),
        ("[failure]\nlane_departures = true\n", "failure.lane_departures"),
    ] {
        let file = write_sweep(&dir.join("bad"), table);
        let o = bin()
            .args(["sweep", file.to_str().expect("utf8"), "--out"])
            .arg(dir.join("bad/out"))
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("sweep.toml") && err.contains(key), "{err}");
    }
}

/// A spec file's `[failure]` table reaches every point sweep it builds; bad values exit 2
/// naming the spec file and key.
#[test]
fn spec_failure_table_reaches_the_point_sweeps_issue12() {
    use driftsweep::validation::spec::{parse, Overrides};
    let path = root().join("sweeps/specs/paper_baseline.toml");
    let text = std::fs::read_to_string(&path).expect("spec") + "\n[failure]\nroad_end = true\n";
    let base = path.parent().expect("folder");
    let spec = parse(&text, "paper_baseline.toml", base, &Overrides::default()).expect("valid");
    assert!(spec.failure.road_end);
    let point = spec.point_sweep("../scenes/two_lanes.json", &[0.0; 4], 1, 0);
    let rule = driftsweep::failure::FailureRule::from_toml(point.failure.map(toml::Value::Table).as_ref());
    assert!(rule.expect("valid").road_end);
    let bad = std::fs::read_to_string(&path).expect("spec") + "\n[failure]\noff_road_point = \"wheel\"\n";
    let e = parse(&bad, "paper_baseline.toml", base, &Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("paper_baseline.toml") && e.contains("failure.off_road_point"),
        "{e}"
    );
}
