//! The lane's leader and its following / stopping candidates (planner-spec 4.5, 6.1, 6.2): the
//! stop points behind the leader (or the scene's stop target), their horizons, one lateral
//! profile per lateral horizon and a pending longitudinal profile per candidate.

use super::{inclusive_range, Builder, Candidate, LatSpec, Profiles};
use crate::planner::{Mode, PlanRequest, TRAJECTORY_LENGTH_S};
use crate::poly::Poly5;
use crate::profile::LeaderSelection;
use crate::road::{to_frenet, CartesianState, FrenetState, Projection, Twist};

/// Following time gaps [s] and the one the end-s cost aims at (planner-spec 6.2).
const FOLLOW_GAPS_S: [f64; 5] = [2.0, 2.5, 3.0, 3.5, 4.0];
const FOLLOW_TARGET_GAP_S: f64 = 3.0;
/// Smallest leader speed used in the gap formula [m/s].
const MIN_LEADER_SPEED: f64 = 3.0;
/// Leader search window [s] (times max(v_lead, v_ego, 1 m/s)).
const LEADER_WINDOW_S: f64 = 20.0;
/// Following horizon sampling step and half window [s].
const FOLLOW_T_STEP_S: f64 = 0.1;
const FOLLOW_T_HALF_WINDOW_S: f64 = 1.0;

/// The lane's leader (planner-spec 6.1): the arc length [m] and following speed [m/s] of an
/// obstacle assigned to the lane ahead of the start `f0` within the leader window, chosen by
/// `selection`; None if there is none.
pub(in crate::planner) fn find_leader(
    req: &PlanRequest<'_>,
    f0: &FrenetState,
    projection: Projection,
    selection: LeaderSelection,
) -> Option<(f64, f64)> {
    let (s0, s0d) = (f0.s, f0.s_d);
    let mut leader: Option<(f64, f64)> = None;
    for ob in req.obstacles {
        if !ob.lane_ids.contains(&req.lane.id) {
            continue;
        }
        let state = CartesianState {
            pose: ob.pose,
            twist: Twist {
                vx: ob.following_speed,
                ..Default::default()
            },
            ..Default::default()
        };
        let f = to_frenet(req.lane.spline, &state, projection);
        if f.s < s0 {
            continue;
        }
        if f.s - s0 < LEADER_WINDOW_S * f.s_d.max(s0d).max(1.0) {
            match (selection, leader) {
                (LeaderSelection::Nearest, Some((s_prev, _))) if s_prev <= f.s => {}
                _ => leader = Some((f.s, ob.following_speed)),
            }
        }
    }
    leader
}

/// The following / stopping candidates behind the leader `(s_leader, v_leader_raw)`, or at the
/// scene's stop target in its lane (planner-spec 4.5, 6.2). Their longitudinal profiles are
/// pending ([`Builder::longitudinal`]), and so is a lateral profile ([`Builder::lateral`]) whose
/// first candidate's cheap cost is bounded above `pending_above` (the lane's last best total,
/// or +∞: then none is), so that it is sampled only if a candidate with it comes first in the
/// search (one with a lower bound as its key is popped anyway, to sample its longitudinal
/// profile). Which laterals are pending changes only the search's work, never its result.
pub(in crate::planner) fn following(
    b: &Builder<'_>,
    req: &PlanRequest<'_>,
    f0: &FrenetState,
    (s_leader, v_leader_raw): (f64, f64),
    pending_above: f64,
    (lats, lons): (&mut Profiles, &mut Profiles),
    cands: &mut Vec<Candidate>,
) {
    let profile = b.profile;
    let h = &profile.hyper;
    let (s0, s0d, s0dd) = (f0.s, f0.s_d, f0.s_dd);
    let (d0, d0d, d0dd) = (f0.d, f0.d_d, f0.d_dd);
    let v_leader = v_leader_raw.max(MIN_LEADER_SPEED);
    let s_target = s_leader - FOLLOW_TARGET_GAP_S * v_leader;
    let mut stops: Vec<f64> = FOLLOW_GAPS_S
        .iter()
        .map(|tau| s_leader - tau * v_leader)
        .filter(|&s| s > s0)
        .collect();
    if stops.is_empty() || s_target < s0 {
        stops.push(s0 + 1e-6);
    }
    if let Some(target) = req.stop_target {
        if target.lane_id == req.lane.id {
            stops = vec![target.s_m];
        }
    }
    // (T_lat, lateral profile) of the laterals made so far, each T_lat once, so a look-up from
    // either end finds the same entry; from the newest it is shorter (horizons beyond 5 s all
    // share the last T_lat).
    let mut flw_lats: Vec<(f64, usize)> = Vec::with_capacity(32);
    for &s_f in &stops {
        let t_mid = 2.0 * (s_f - s0).abs() / s0d.abs().max(1.0);
        let t_lo = (t_mid - FOLLOW_T_HALF_WINDOW_S).max(FOLLOW_T_STEP_S);
        let t_hi = t_mid + FOLLOW_T_HALF_WINDOW_S;
        for t_f in inclusive_range(t_lo, t_hi, FOLLOW_T_STEP_S, 1e-6) {
            if profile.switches.guard_short_horizons && t_f < 2.0 * profile.hyper.dt - 1e-9 {
                // At least two samples after the start (issue 10).
                continue;
            }
            // Every following candidate ends at d = 0, so its lateral profile depends on T_lat
            // alone; horizons beyond 5 s all share T_lat = 5 s.
            let t_lat = t_f.min(TRAJECTORY_LENGTH_S);
            let lon_poly = Poly5::quintic(s0, s0d, s0dd, s_f, 0.0, 0.0, t_f);
            let lon = b.longitudinal(&lon_poly, t_f, Some(s_f), 0.0, s_target, lons, true);
            let lat = match flw_lats.iter().rev().find(|(t, _)| *t == t_lat) {
                Some(&(_, index)) => index,
                None => {
                    let spec = LatSpec {
                        poly: Poly5::quintic(d0, d0d, d0dd, 0.0, 0.0, 0.0, t_lat),
                        horizon_s: t_lat,
                        d_end: 0.0,
                    };
                    // Pending when the candidate's cheap cost is bounded above the last best:
                    // by its longitudinal bound alone (the lateral cost, a sum of terms >= 0,
                    // then bounded by 0, no bound computed), else with the lateral's bound.
                    let lon_bound = h.klon * lons.costs[lon].cost;
                    let bound = if pending_above == f64::INFINITY {
                        None
                    } else if lon_bound > pending_above {
                        Some(0.0)
                    } else {
                        Some(b.lateral_lower_bound(&spec)).filter(|&bound| h.klat * bound + lon_bound > pending_above)
                    };
                    let index = b.lateral(spec, lats, bound);
                    flw_lats.push((t_lat, index));
                    index
                }
            };
            cands.push(Candidate {
                lat,
                lon,
                mode: Mode::Following,
                d_end: 0.0,
                end_value: s_f,
                horizon_s: t_f,
                stop_point: s_f,
                cheap: 0.0,
            });
        }
    }
}
