//! Bit-for-bit regression: noise-free traces of every shipped scene with both profiles, and one
//! noisy trace per profile, against snapshots made before the planner was optimised
//! (`tests/data/snapshots/`). An optimisation that keeps the selected paths must keep these
//! bytes. One that changes float order must say so, and regenerate them with
//! `DRIFTSWEEP_UPDATE_SNAPSHOTS=1 cargo test --release snapshot` after checking the golden tests.

use crate::support::{root, run, scene};
use driftsweep::episode::EpisodeConfig;
use driftsweep::profile::Profile;
use driftsweep::results::trace_csv;
use driftsweep::road::RoadEnd;
use driftsweep::sensors::SensorModel;

/// The profile of a snapshot name: `reference`; `clean` as the `clean` snapshots were made
/// (with `road_end = "drop"`, before issue 12), so those bytes still pin every optimisation;
/// and `clean_extend`, the shipped `clean` (the road continued past its end, issue 12).
fn snapshot_profile(name: &str) -> Profile {
    match name {
        "clean" => {
            let mut p = Profile::clean();
            p.switches.road_end = RoadEnd::Drop;
            p
        }
        "clean_extend" => Profile::clean(),
        other => Profile::preset(other).expect("preset"),
    }
}

/// The episode of a snapshot: shipped scene `name`, profile `profile` (see [`snapshot_profile`]).
fn episode(name: &str, profile: &str, sensors: SensorModel, seed: u64) -> driftsweep::episode::Episode {
    run(
        &scene(name),
        &snapshot_profile(profile),
        &sensors,
        &EpisodeConfig::default(),
        seed,
    )
}

fn check(name: &str, profile: &str, sensors: SensorModel, seed: u64, tag: &str) {
    let ep = episode(name, profile, sensors, seed);
    let text = trace_csv(&ep);
    let path = root()
        .join("tests/data/snapshots")
        .join(format!("{name}__{profile}__{tag}.csv"));
    if std::env::var_os("DRIFTSWEEP_UPDATE_SNAPSHOTS").is_some() {
        std::fs::write(&path, &text).expect("write snapshot");
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    if text != expected {
        let first = text.lines().zip(expected.lines()).position(|(a, b)| a != b);
        panic!(
            "{}: trace differs ({} vs {} lines); first differing line {:?}:\n  now: {}\n  was: {}",
            path.display(),
            text.lines().count(),
            expected.lines().count(),
            first,
            first.and_then(|i| text.lines().nth(i)).unwrap_or(""),
            first.and_then(|i| expected.lines().nth(i)).unwrap_or(""),
        );
    }
}

#[test]
fn noise_free_traces_are_unchanged() {
    for profile in ["reference", "clean", "clean_extend"] {
        for name in ["two_lanes", "slow_down", "multi_lanes", "paper_stop"] {
            check(name, profile, SensorModel::default(), 0, "zero");
        }
    }
}

#[test]
fn noisy_traces_are_unchanged() {
    for profile in ["reference", "clean", "clean_extend"] {
        check("two_lanes", profile, SensorModel::paper_baseline(), 3, "baseline_seed3");
    }
}

/// The planner's working memory is kept per thread between episodes (issue 15): an episode run
/// after others on the same thread must give the same records, candidate counts included, as
/// the same episode on a fresh thread.
#[test]
fn episodes_after_others_on_one_thread_equal_fresh_ones_issue15() {
    let noisy = SensorModel::paper_baseline();
    let cases = [
        ("two_lanes", "reference", SensorModel::default(), 0),
        ("paper_stop", "clean", noisy, 3),
        ("two_lanes", "clean", noisy, 5),
        ("paper_stop", "reference", SensorModel::default(), 0),
    ];
    let records = |(name, profile, sensors, seed): (&str, &str, SensorModel, u64)| {
        let ep = episode(name, profile, sensors, seed);
        format!("{:?} {:?}", ep.outcome, ep.records)
    };
    // One thread runs them all in a row, each twice; a fresh thread runs each once.
    let in_a_row: Vec<String> = std::thread::spawn(move || cases.iter().chain(&cases).map(|&c| records(c)).collect())
        .join()
        .expect("no panic");
    for (i, &case) in cases.iter().enumerate() {
        let fresh = std::thread::spawn(move || records(case)).join().expect("no panic");
        assert!(fresh == in_a_row[i] && fresh == in_a_row[i + cases.len()], "{case:?}");
    }
}
