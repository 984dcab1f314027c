//! The planner and simulator against the published implementation: its noise-free traces
//! (`tests/data/reference/`) and the regression values of planner-spec Appendix A.

use crate::support::{f, read_csv, root, run, scene};
use driftsweep::episode::{EpisodeConfig, Outcome, PlanningMode};
use driftsweep::geometry::wrap_angle;
use driftsweep::planner::Mode;
use driftsweep::profile::Profile;
use driftsweep::sensors::SensorModel;

struct Deviation {
    frames: usize,
    max_pos: f64,
    max_yaw: f64,
    max_cost: f64,
    final_pos: f64,
}

/// Compares an episode with a published trace frame by frame; panics with the maxima on any
/// mismatch of frame count, lane, mode or beyond the tolerances.
fn compare_with_published(csv: &str, mode: PlanningMode) -> Deviation {
    let rows = read_csv(&root().join("tests/data/reference").join(csv));
    let (planning, last): (Vec<_>, Vec<_>) = rows.iter().partition(|r| r["source"] == "data.bin");
    let ep = run(
        &scene("two_lanes"),
        &Profile::reference(),
        &SensorModel::default(),
        &EpisodeConfig {
            mode,
            ..Default::default()
        },
        0,
    );
    assert_eq!(ep.outcome, Outcome::Goal, "{csv}: outcome");
    assert_eq!(ep.frames, planning.len(), "{csv}: number of planning frames");
    let mut d = Deviation {
        frames: ep.frames,
        max_pos: 0.0,
        max_yaw: 0.0,
        max_cost: 0.0,
        final_pos: 0.0,
    };
    for (r, row) in ep.records.iter().zip(&planning) {
        let k = r.frame;
        assert_eq!(r.lane_id as f64, f(row, "lane_id"), "{csv}: lane at frame {k}");
        let mode = if row["lon_mode"] == "Following" {
            Mode::Following
        } else {
            Mode::VelocityKeeping
        };
        assert_eq!(r.mode, mode, "{csv}: mode at frame {k}");
        d.max_pos = d
            .max_pos
            .max((r.truth.pose.x - f(row, "x")).hypot(r.truth.pose.y - f(row, "y")));
        d.max_yaw = d.max_yaw.max(wrap_angle(r.truth.pose.yaw - f(row, "yaw")).abs());
        d.max_cost = d.max_cost.max((r.cost - f(row, "path_cost")).abs());
    }
    let end = last[0];
    d.final_pos = (ep.final_truth.pose.x - f(end, "x")).hypot(ep.final_truth.pose.y - f(end, "y"));
    d
}

#[test]
fn two_lanes_local_reference_matches_the_published_trace() {
    let d = compare_with_published("two_lanes__local__zero.csv", PlanningMode::Local);
    let msg = format!(
        "{} frames: max position error {:.3e} m, max yaw error {:.3e} rad, max cost error {:.3e}, final state {:.3e} m",
        d.frames, d.max_pos, d.max_yaw, d.max_cost, d.final_pos
    );
    assert!(d.max_pos <= 0.01 && d.max_yaw <= 1e-3, "{msg}");
    // Tighter guards (the implementation matches to round-off): costs to 1e-6 (planner-spec 0.3
    // item 2), the stdout end state to its 6 significant digits.
    assert!(d.max_pos <= 1e-6 && d.max_cost <= 1e-6 && d.final_pos <= 1e-3, "{msg}");
    eprintln!("two_lanes local: {msg}");
}

#[test]
fn two_lanes_global_reference_matches_the_published_trace() {
    let d = compare_with_published("two_lanes__global__zero.csv", PlanningMode::Global);
    let msg = format!(
        "{} frames: max position error {:.3e} m, max yaw error {:.3e} rad",
        d.frames, d.max_pos, d.max_yaw
    );
    assert!(d.max_pos <= 1e-6 && d.max_yaw <= 1e-6 && d.max_cost <= 1e-6, "{msg}");
}

fn first_frame(name: &str) -> driftsweep::episode::FrameRecord {
    let config = EpisodeConfig {
        frame_limit: 1,
        collect_candidates: true,
        ..Default::default()
    };
    let ep = run(&scene(name), &Profile::reference(), &SensorModel::default(), &config, 0);
    ep.records.into_iter().next().expect("frame 0 is planned")
}

fn close(actual: f64, expected: f64, tol: f64, what: &str) {
    assert!(
        (actual - expected).abs() <= tol,
        "{what}: {actual} vs {expected} (tolerance {tol})"
    );
}

#[test]
fn two_lanes_frame0_reproduces_appendix_a() {
    let r = first_frame("two_lanes");
    let l0 = r.lane_bests[0].expect("lane 0 has a path");
    assert_eq!(l0.mode, Mode::Following);
    close(l0.costs.horizon_s, 6.6162, 1e-3, "lane 0 T_f");
    close(l0.s_end, 18.3342, 1e-3, "lane 0 s_50");
    close(l0.s_d_end, 1.1332, 1e-3, "lane 0 s_dot_50");
    close(l0.costs.c_lat, 10.9386, 1e-3, "lane 0 c_lat");
    close(l0.costs.c_lon, 180.8437, 1e-3, "lane 0 c_lon");
    close(l0.costs.c_o, 7.0152, 1e-3, "lane 0 C_o");
    close(l0.costs.total, 195.2899, 1e-3, "lane 0 cf");
    close(
        l0.leader_s.expect("leader B"),
        35.0,
        0.01,
        "lane 0 leader is B, the last in list order",
    );
    let l1 = r.lane_bests[1].expect("lane 1 has a path");
    assert_eq!(l1.mode, Mode::VelocityKeeping);
    close(l1.d_end, -0.07, 1e-9, "lane 1 d_end");
    close(l1.costs.horizon_s, 4.5, 1e-12, "lane 1 T");
    close(l1.end_value, 19.0, 1e-12, "lane 1 v");
    close(l1.s_end, 63.4760, 1e-3, "lane 1 s_50");
    close(l1.costs.c_lat, 99.2248, 1e-3, "lane 1 c_lat");
    close(l1.costs.c_lon, 86.4796, 1e-3, "lane 1 c_lon");
    close(l1.costs.c_o, 16.7612, 1e-3, "lane 1 C_o");
    close(l1.costs.c_lane, 1.0, 0.0, "lane 1 c_lane");
    close(l1.costs.total, 194.1850, 1e-3, "lane 1 cf");
    // The hand-checked raw terms of planner-spec 4.9.
    for (v, e, n) in [
        (l1.costs.c_d, 84.831, "C_d"),
        (l1.costs.c_d_dot, 40.863, "C_d_dot"),
        (l1.costs.c_d_ddot, 27.878, "C_d_ddot"),
        (l1.costs.c_d_dddot, 40.316, "C_d_dddot"),
        (l1.costs.c_s_ddot, 140.037, "C_s_ddot"),
        (l1.costs.c_s_dddot, 97.602, "C_s_dddot"),
        (l1.costs.c_eff, 1.5754, "C_eff"),
    ] {
        close(v, e, 1e-3, n);
    }
    assert_eq!(r.lane_id, 1, "the right lane change at t = 0 wins");
    close(r.planned_next.pose.x, 0.504941, 1e-6, "next x");
    close(r.planned_next.pose.y, -1.879e-5, 1e-8, "next y");
    close(r.planned_next.pose.yaw, -0.0017452, 1e-7, "next yaw");
    // Per-offset candidates of lane 1 (planner-spec Appendix A).
    let lane1: Vec<_> = r.candidates.iter().filter(|p| p.lane_id == 1).collect();
    let expected = [
        (-1.07, Mode::VelocityKeeping, 212.899),
        (-0.57, Mode::VelocityKeeping, 201.477),
        (-0.07, Mode::VelocityKeeping, 194.185),
        (0.43, Mode::VelocityKeeping, 210.079),
        (0.93, Mode::VelocityKeeping, 232.140),
        (0.0, Mode::Following, 261.051),
    ];
    for (d, mode, cf) in expected {
        let p = lane1
            .iter()
            .find(|p| p.mode == mode && (p.d_end - d).abs() < 1e-6)
            .unwrap_or_else(|| panic!("candidate d {d} {mode:?}"));
        close(p.costs.total, cf, 1e-3, &format!("lane 1 candidate d_end {d}"));
    }
    // Obstacles after one prediction pass (Appendix A), in G: visible through the min gap.
    close(r.min_gap, 20.196192907, 1e-6, "frame-0 gap to the nearest obstacle");
}

#[test]
fn slow_down_and_multi_lanes_frame0_reproduce_appendix_a() {
    let r = first_frame("slow_down");
    let l0 = r.lane_bests[0].expect("lane 0");
    assert_eq!(l0.mode, Mode::VelocityKeeping);
    close(l0.d_end, -0.07, 1e-9, "slow_down lane 0 d_end");
    close(l0.costs.horizon_s, 2.5, 1e-12, "slow_down lane 0 T");
    close(l0.end_value, 10.5, 1e-12, "slow_down lane 0 v");
    close(l0.costs.total, 147.1681, 1e-3, "slow_down lane 0 cf");
    let l1 = r.lane_bests[1].expect("lane 1");
    close(l1.costs.horizon_s, 5.0, 1e-12, "slow_down lane 1 T");
    close(l1.end_value, 10.0, 1e-12, "slow_down lane 1 v");
    close(l1.s_end, 50.0, 1e-3, "slow_down lane 1 s_50");
    close(l1.costs.total, 64.4366, 1e-3, "slow_down lane 1 cf");
    assert_eq!(r.lane_id, 1);
    let m = first_frame("multi_lanes");
    let costs: Vec<f64> = m
        .lane_bests
        .iter()
        .map(|b| b.expect("every lane has a path").costs.total)
        .collect();
    close(costs[0], 283.7776, 1e-3, "multi_lanes lane 0 cf");
    close(costs[1], 184.0630, 1e-3, "multi_lanes lane 1 cf");
    close(costs[2], 188.0128, 1e-3, "multi_lanes lane 2 cf");
    assert_eq!((m.lane_id, m.mode), (1, Mode::Following));
}

#[test]
fn shipped_scenes_run_as_published() {
    // planner-spec 7.8: two_lanes 145 frames (goal), slow_down 200 (never reaches the goal),
    // multi_lanes 115 (goal); two_lanes switches at frames 9 and 93 (Appendix A).
    let p = Profile::reference();
    let none = SensorModel::default();
    let c = EpisodeConfig::default();
    let two = run(&scene("two_lanes"), &p, &none, &c, 0);
    let switches: Vec<(usize, usize, Mode)> = two
        .records
        .windows(2)
        .filter(|w| (w[0].lane_id, w[0].mode) != (w[1].lane_id, w[1].mode))
        .map(|w| (w[1].frame, w[1].lane_id, w[1].mode))
        .collect();
    assert_eq!(switches, vec![(9, 1, Mode::Following), (93, 0, Mode::VelocityKeeping)]);
    let slow = run(&scene("slow_down"), &p, &none, &c, 0);
    assert_eq!((slow.outcome, slow.frames), (Outcome::Completed, 200));
    let multi = run(&scene("multi_lanes"), &p, &none, &c, 0);
    assert_eq!((multi.outcome, multi.frames), (Outcome::Goal, 115));
}

#[test]
fn slow_down_stop_point_sequence_matches_the_published_code() {
    // planner-spec 0.3 item 8: 74.0 for frames 29–69, 71.0 for 70–94, 74.0 at 95, then "stay".
    let ep = run(
        &scene("slow_down"),
        &Profile::reference(),
        &SensorModel::default(),
        &EpisodeConfig::default(),
        0,
    );
    for r in &ep.records {
        let expected = match r.frame {
            29..=69 | 95 => Some(74.0),
            70..=94 => Some(71.0),
            _ => None,
        };
        if let Some(s) = expected {
            assert_eq!(r.mode, Mode::Following, "frame {}", r.frame);
            close(r.end_value, s, 1e-6, &format!("stop point at frame {}", r.frame));
        } else if r.frame >= 96 {
            assert_eq!(r.mode, Mode::Following);
            assert!(
                [74.0, 72.5, 71.0, 69.5, 68.0]
                    .iter()
                    .all(|c| (r.end_value - c).abs() > 0.01),
                "frame {} stays",
                r.frame
            );
        }
    }
    // The paper's fixed stop target (paper_stop): holds at 72.5 m.
    let hold = run(
        &scene("paper_stop"),
        &Profile::reference(),
        &SensorModel::default(),
        &EpisodeConfig::default(),
        0,
    );
    let last = hold.records.last().expect("frames");
    close(last.s_ref, 72.5, 0.01, "paper_stop holds the fixed target");
}

/// Max position difference [m] between local and global planning, and the first frame whose
/// lane or mode differs.
fn local_vs_global(name: &str, profile: &Profile) -> (f64, Option<usize>, usize) {
    let s = scene(name);
    let none = SensorModel::default();
    let local = run(
        &s,
        profile,
        &none,
        &EpisodeConfig {
            mode: PlanningMode::Local,
            ..Default::default()
        },
        0,
    );
    let global = run(
        &s,
        profile,
        &none,
        &EpisodeConfig {
            mode: PlanningMode::Global,
            ..Default::default()
        },
        0,
    );
    let mut max_pos: f64 = 0.0;
    let mut first_decision = None;
    for (a, b) in local.records.iter().zip(&global.records) {
        if (a.lane_id, a.mode) != (b.lane_id, b.mode) && first_decision.is_none() {
            first_decision = Some(a.frame);
        }
        max_pos = max_pos.max((a.truth.pose.x - b.truth.pose.x).hypot(a.truth.pose.y - b.truth.pose.y));
    }
    assert_eq!(
        (local.outcome, local.frames),
        (global.outcome, global.frames),
        "{name} {}",
        profile.name
    );
    (max_pos, first_decision, local.frames)
}

#[test]
fn local_mode_with_zero_error_equals_global_mode() {
    for profile in [Profile::reference(), Profile::clean()] {
        for name in ["two_lanes", "slow_down", "multi_lanes", "paper_stop"] {
            if profile.name == "reference" && name == "paper_stop" {
                continue; // a published quirk, see the test below
            }
            let (max_pos, first_decision, frames) = local_vs_global(name, &profile);
            assert_eq!(first_decision, None, "{name} {}: decisions differ", profile.name);
            assert!(
                max_pos <= 1e-9,
                "{name} {} ({frames} frames): local vs global differ by {max_pos:.3e} m",
                profile.name
            );
        }
    }
}

#[test]
fn reference_stopped_tail_headings_depend_on_the_planning_frame() {
    // A following path that stops inside its horizon (T_f < 5 s, stop point more than 10 m away,
    // so no short-path correction) has identical tail samples; the published heading atan2(0, 0)
    // = 0 points those ego boxes along the planning frame's x axis: the lane direction in the ego
    // frame, 21.8 degrees off in the scene frame of the stop scene. The obstacle cost, and so the
    // choice of horizon, then depends on the frame: with the paper's fixed stop target local and
    // global planning part by centimetres at frame 61. The clean profile's `hold_previous` fixes it
    // (checked in the test above).
    let (max_pos, _, _) = local_vs_global("paper_stop", &Profile::reference());
    assert!(max_pos > 1e-3, "the quirk is reproduced: {max_pos:.3e} m");
    let mut fixed = Profile::reference();
    fixed.switches.stationary_heading = driftsweep::profile::StationaryHeading::HoldPrevious;
    let (max_pos, first_decision, _) = local_vs_global("paper_stop", &fixed);
    assert!(
        max_pos <= 1e-9 && first_decision.is_none(),
        "with hold_previous: {max_pos:.3e} m"
    );
}
