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
