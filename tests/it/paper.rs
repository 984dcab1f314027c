//! The paper's qualitative results (planner-spec section 9) with the `reference` profile and the
//! `planned_plus_noise` estimator, over several seeds.

use crate::support::{run, scene};
use driftsweep::episode::{Episode, EpisodeConfig, Outcome};
use driftsweep::planner::Mode;
use driftsweep::profile::Profile;
use driftsweep::sensors::{SensorError, SensorModel};

const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

fn sensors(speed_offset: f64, yaw_rate_offset: f64) -> SensorModel {
    SensorModel {
        speed: SensorError {
            offset: speed_offset,
            sigma: 0.1,
            ..Default::default()
        },
        yaw_rate: SensorError {
            offset: yaw_rate_offset,
            sigma: 0.03,
            ..Default::default()
        },
    }
}

fn runs(name: &str, s: SensorModel) -> Vec<Episode> {
    SEEDS
        .iter()
        .map(|&seed| run(&scene(name), &Profile::reference(), &s, &EpisodeConfig::default(), seed))
        .collect()
}

#[test]
fn baseline_errors_finish_without_failure() {
    for name in ["two_lanes", "paper_stop", "slow_down"] {
        for ep in runs(name, SensorModel::paper_baseline()) {
            assert!(
                !ep.outcome.is_failure(&driftsweep::failure::FailureRule::default()),
                "{name}: {:?} at {:.1} s",
                ep.outcome,
                ep.end_time
            );
        }
    }
}

#[test]
fn baseline_traffic_changes_right_follows_and_changes_back() {
    for ep in runs("two_lanes", SensorModel::paper_baseline()) {
        assert_eq!(ep.outcome, Outcome::Goal);
        let mut lanes: Vec<usize> = ep.records.iter().map(|r| r.lane_id).collect();
        lanes.dedup();
        assert_eq!(lanes, vec![1, 0], "right lane first, then back to the left lane");
        assert!(
            ep.records.iter().any(|r| r.lane_id == 1 && r.mode == Mode::Following),
            "follows in the right lane"
        );
        // Centred when not changing lanes: the rear centre stays within 0.5 m of the lane centre
        // in the last second (lane 0 is the reference line).
        let tail = &ep.records[ep.records.len() - 10..];
        assert!(
            tail.iter().all(|r| r.d_ref.abs() < 0.5),
            "centred at the end (well inside the 2 m half-width)"
        );
    }
}

#[test]
fn speed_offset_minus_one_creeps_into_the_stopped_car() {
    // paper_stop with mu_v = -1.0 m/s: epsilon_x > 0, the car creeps forward past the stop pose
    // and the run ends in a collision or with no feasible path (Prerequisite 2 violated).
    for ep in runs("paper_stop", sensors(-1.0, 0.01)) {
        assert!(
            matches!(ep.outcome, Outcome::Collision | Outcome::PlannerStarved),
            "{:?}",
            ep.outcome
        );
        let max_s = ep.records.iter().map(|r| r.s_ref).fold(0.0, f64::max);
        assert!(
            max_s > 73.5,
            "crept forward past the 72.5 m stop point: max s {max_s:.2}"
        );
        assert!(ep.end_time < 20.0);
    }
}

#[test]
fn yaw_rate_offset_0p10_leaves_the_road_in_both_scenes() {
    for name in ["two_lanes", "paper_stop"] {
        for ep in runs(name, sensors(-0.1, 0.10)) {
            assert_eq!(ep.outcome, Outcome::OffRoad, "{name}");
            let deepest = ep.records.iter().map(|r| r.off_road_m).fold(0.0, f64::max);
            assert!(deepest > 0.2, "{name}: beyond the road edge by {deepest:.2} m");
            // It drifts to the right (d negative).
            assert!(ep.records.iter().any(|r| r.d_ref < -2.0), "{name}: drifts right");
        }
    }
}

#[test]
fn yaw_rate_offset_0p04_rides_right_of_centre() {
    for ep in runs("two_lanes", sensors(-0.1, 0.04)) {
        // In the right lane (centre d = -4 m) the rear centre settles about 1 m right of centre.
        let right: Vec<f64> = ep
            .records
            .iter()
            .filter(|r| r.lane_id == 1 && r.t > 3.0 && r.t < 8.0)
            .map(|r| r.d_ref + 4.0)
            .collect();
        assert!(!right.is_empty());
        let mean = right.iter().sum::<f64>() / right.len() as f64;
        assert!(mean < -0.6, "mean offset in the right lane {mean:.2} m");
    }
}
