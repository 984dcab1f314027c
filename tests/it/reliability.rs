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
    assert!(ep.outcome.is_failure(), "{:?}", ep.outcome);
    assert!(ep.error.is_none());
    assert!(Outcome::DegeneratePlan.is_failure());
}
