//! Tests of planning a lane as a whole.

use super::*;
use crate::profile::Profile;
use crate::road::{Point, Twist};

fn xorshift(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Random lane requests on a gently curved lane (random starts, obstacles ahead that may be
/// leaders or in the way), `rounds` of them per profile, both profiles: `each(round, request,
/// profile, times)`.
fn random_requests(seed: u64, rounds: usize, mut each: impl FnMut(usize, &PlanRequest<'_>, &Profile, &TimeSamples)) {
    let mut random = xorshift(seed);
    for profile in [Profile::reference(), Profile::clean()] {
        let times = TimeSamples::new(profile.switches.time_grid, profile.hyper.dt);
        let points: Vec<Point> = (0..30)
            .map(|i| {
                let x = i as f64 * 8.0;
                [x, 3.0 * (x / 60.0).sin()]
            })
            .collect();
        let Ok(spline) = Spline2d::new(&points, profile.switches.waypoint_filter) else {
            panic!("spline");
        };
        let shape = BoxShape::new(EGO_SIZE, profile.hyper.obstacle_clearance);
        for round in 0..rounds {
            let speed = 2.0 + 12.0 * random();
            let start = CartesianState {
                pose: Pose2 {
                    x: 5.0 + 10.0 * random(),
                    y: 2.0 * random() - 1.0,
                    yaw: 0.3 * random() - 0.15,
                },
                twist: Twist {
                    vx: speed,
                    ..Default::default()
                },
                ..Default::default()
            };
            let obstacles: Vec<PerceivedObstacle> = (0..1 + round % 3)
                .map(|_| {
                    let (x0, y0, v) = (
                        start.pose.x + 8.0 + 40.0 * random(),
                        3.0 * random() - 1.5,
                        8.0 * random(),
                    );
                    let pose = Pose2 { x: x0, y: y0, yaw: 0.0 };
                    PerceivedObstacle {
                        lane_ids: vec![0],
                        pose,
                        following_speed: v,
                        boxes: times
                            .t
                            .iter()
                            .map(|t| shape.place(&Pose2 { x: x0 + v * t, ..pose }))
                            .collect(),
                    }
                })
                .collect();
            let req = PlanRequest {
                lane: LaneView {
                    id: 0,
                    width: 3.5,
                    spline: &spline,
                },
                obstacles: &obstacles,
                start: &start,
                previous_lane: Some(0),
                target_speed: 10.0,
                stop_target: None,
            };
            each(round, &req, &profile, &times);
        }
    }
}

/// Whatever the lane's history says (the best total its last search found, which decides the
/// following laterals left pending), a lane plans the same best path, evaluating the same
/// candidates, as with no history (every lateral sampled at once): random starts, leaders and
/// obstacles on a gently curved lane, both profiles.
#[test]
fn pending_laterals_plan_as_eager_ones_issue15() {
    let mut pending_seen = 0usize;
    random_requests(0x9e37_79b9_7f4a_7c15, 60, |round, req, profile, times| {
        let eager = plan_lane_with(&mut PlanScratch::default(), req, profile, times, false);
        let found = eager.best.as_ref().map_or(100.0, |p| p.costs.total);
        for history in [0.0, 0.5 * found, found, 1.5 * found, 1e9] {
            let mut scratch = PlanScratch {
                lanes: vec![LaneHistory {
                    deep: round % 2 == 0,
                    best_total: history,
                    winner: None,
                    hint: None,
                }],
                ..Default::default()
            };
            let lazy = plan_lane_with(&mut scratch, req, profile, times, false);
            pending_seen += scratch.lats.pending.iter().filter(|p| p.is_some()).count();
            assert_eq!(format!("{:?}", lazy.best), format!("{:?}", eager.best), "round {round}");
            // Every candidate evaluated is the same; one that a weaker key pops and finds
            // kinematically infeasible (its longitudinal profile sampled) may instead be
            // pruned unsampled in the other search.
            let unevaluated = |c: &CandidateCounts| c.pruned + c.too_fast + c.too_much_accel;
            let evaluated = |c: &CandidateCounts| CandidateCounts {
                pruned: 0,
                too_fast: 0,
                too_much_accel: 0,
                ..*c
            };
            assert_eq!(evaluated(&lazy.counts), evaluated(&eager.counts), "round {round}");
            assert_eq!(unevaluated(&lazy.counts), unevaluated(&eager.counts), "round {round}");
        }
    });
    assert!(pending_seen > 0, "no lateral was left pending");
}

/// A search warm-started with any candidate of the lane (the last winner's index, see
/// `LaneHistory::winner`: every index, the feasible ones, those that collide or are
/// kinematically infeasible, their pending profiles sampled first, and indexes out of range or
/// of another mode, which start cold) finds the same best path bit for bit as a cold search,
/// and with `collect_all` (never warm-started) the same per-offset bests; each candidate counted
/// once.
#[test]
fn warm_started_searches_find_the_cold_searchs_best_issue15() {
    let (mut warm_won, mut warm_lost, mut fewer_evaluated) = (0usize, 0usize, 0usize);
    random_requests(0x5151_2309_0305_1e15, 24, |round, req, profile, times| {
        let cold = plan_lane_with(&mut PlanScratch::default(), req, profile, times, false);
        let all_cold = plan_lane_with(&mut PlanScratch::default(), req, profile, times, true);
        let mut probe = PlanScratch::default();
        plan_lane_with(&mut probe, req, profile, times, false);
        let modes: Vec<Mode> = probe.cands.iter().map(|c| c.mode).collect();
        let n = modes.len();
        let best_index = probe.lanes[0].winner.map(|w| w.0);
        assert_eq!(best_index.is_some(), cold.best.is_some(), "round {round}");
        let winners = (0..n)
            .map(|w| Some((w, n, modes[w])))
            .chain([
                None,
                Some((n, n, Mode::Following)),
                Some((usize::MAX, n, Mode::VelocityKeeping)),
            ])
            .chain((0..n).step_by(17).map(|w| Some((w, n + 1, modes[w]))));
        for (j, winner) in winners.enumerate() {
            let mut scratch = PlanScratch {
                lanes: vec![LaneHistory {
                    deep: round % 2 == 0,
                    best_total: f64::INFINITY,
                    winner,
                    hint: None,
                }],
                ..Default::default()
            };
            let warm = plan_lane_with(&mut scratch, req, profile, times, false);
            assert_eq!(
                format!("{:?}", warm.best),
                format!("{:?}", cold.best),
                "round {round} {winner:?}"
            );
            let c = warm.counts;
            let counted = c.too_fast + c.too_much_accel + c.off_spline + c.evaluated + c.pruned + c.bounded;
            assert_eq!(counted, c.generated, "round {round} {winner:?}: {c:?}");
            if let Some((w, _, _)) = winner.filter(|&(w, m, _)| w < n && m == n) {
                if Some(w) == best_index {
                    warm_won += 1;
                } else {
                    warm_lost += 1;
                }
                fewer_evaluated += usize::from(c.evaluated < cold.counts.evaluated);
            }
            // Exhaustive searches are slow: a sample of the warm indexes, the winner's among them.
            if j % 31 != 0 && winner.map(|w| w.0) != best_index {
                continue;
            }
            let mut all = PlanScratch {
                lanes: vec![LaneHistory {
                    winner,
                    ..LaneHistory::default()
                }],
                ..Default::default()
            };
            let all_warm = plan_lane_with(&mut all, req, profile, times, true);
            assert_eq!(
                format!("{:?}", all_warm.best),
                format!("{:?}", all_cold.best),
                "round {round}"
            );
            assert_eq!(
                format!("{:?}", all_warm.per_offset),
                format!("{:?}", all_cold.per_offset),
                "round {round}"
            );
        }
    });
    assert!(
        warm_won > 20 && warm_lost > 1000 && fewer_evaluated > 0,
        "{warm_won} {warm_lost} {fewer_evaluated}"
    );
}
