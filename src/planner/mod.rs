//! The per-lane Frenet optimal-trajectory sampler (Werling et al. 2010; the published
//! implementation of Zhu et al. 2023, planner-spec sections 4 and 6): velocity-keeping and
//! following/stopping candidates, feasibility, the exact published cost, selection within and
//! across lanes, and the extraction of the next planned state (planner-spec 7.3).
//!
//! The planner sees only [`PlanRequest`]: the lane and obstacles as perceived in the planning
//! frame, and the *estimated* start state. It never sees the truth.
//!
//! Selection is exact branch-and-bound: every candidate's lateral and longitudinal cost is
//! computed from its Frenet profile alone (cheap), candidates are visited in ascending cheap
//! cost, and the expensive part (Cartesian conversion, collision check, obstacle cost, which is
//! non-negative) stops once the next cheap cost exceeds the best full cost. The result is the
//! same candidate an exhaustive search picks, with the same tie rule.
//!
//! The files follow the algorithm: [`candidates`] samples the candidates and orders them by
//! cheap cost, [`trace`] converts one candidate's samples and tests collisions, [`bounds`] gives
//! approximate geometry: collision proofs and lower bounds of the obstacle cost, [`select`] runs the
//! branch-and-bound within a lane and the choice across lanes, [`next_state`] extracts the next
//! planned state. This module holds the public types and [`plan_lane_with`], which runs the steps.

mod bounds;
mod candidates;
mod corridor;
mod next_state;
mod queue;
mod select;
mod trace;

pub use candidates::{lateral_offsets, TimeSamples};
pub use next_state::next_planned_state;
pub use select::select_across_lanes;

use crate::geometry::{BoxShape, OrientedBox, Pose2, EGO_SIZE};
use crate::road::{to_frenet, CartesianState, Spline2d, StopTarget};
use bounds::Ends;
use candidates::{Builder, Candidate, Profiles};
use select::{Lane, SearchScratch};
use trace::{RefCache, TraceScratch};

/// Steps shorter than this count as "no motion" for [`crate::profile::StationaryHeading::HoldPrevious`] [m].
const STATIONARY_STEP_M: f64 = 1e-6;
/// Trajectory length of every candidate [s] (planner-spec 1.4).
pub const TRAJECTORY_LENGTH_S: f64 = 5.0;
/// Paths whose Frenet s advances less than this are "short" (planner-spec 4.7, 7.3) [m].
const SHORT_PATH_M: f64 = 10.0;

/// Longitudinal mode of a path. The numbers are the published log's tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Following / stopping behind a leader or at a stop point (tag 1).
    Following = 1,
    /// Velocity keeping (tag 2).
    VelocityKeeping = 2,
}

impl Mode {
    /// The short label used in traces: `FLW` or `VK`.
    pub fn label(self) -> &'static str {
        match self {
            Mode::Following => "FLW",
            Mode::VelocityKeeping => "VK",
        }
    }
}

/// An obstacle as perceived in the planning frame.
#[derive(Debug, Clone)]
pub struct PerceivedObstacle {
    /// Lanes the obstacle was assigned to at start-up.
    pub lane_ids: Vec<usize>,
    /// Rear-centre pose in the planning frame.
    pub pose: Pose2,
    /// Forward speed used for following [m/s] (the profile decides which speed this is).
    pub following_speed: f64,
    /// Predicted inflated boxes in the planning frame, index k ↔ t_k after now.
    pub boxes: Vec<OrientedBox>,
}

/// A lane as perceived in the planning frame.
#[derive(Debug, Clone, Copy)]
pub struct LaneView<'a> {
    pub id: usize,
    /// Lane width [m].
    pub width: f64,
    /// Centre-line spline in the planning frame.
    pub spline: &'a Spline2d,
}

/// Everything the sampler may use for one lane.
#[derive(Debug, Clone, Copy)]
pub struct PlanRequest<'a> {
    pub lane: LaneView<'a>,
    pub obstacles: &'a [PerceivedObstacle],
    /// Estimated planning start state in the planning frame.
    pub start: &'a CartesianState,
    /// The lane of the previously selected path (None before any: then every lane pays).
    pub previous_lane: Option<usize>,
    /// Desired cruise speed [m/s].
    pub target_speed: f64,
    /// A scene's fixed stop point, if any.
    pub stop_target: Option<StopTarget>,
}

/// Cost terms of a path (planner-spec 4.9). Raw terms are unweighted; `c_lat`, `c_lon`, `total`
/// are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Costs {
    pub c_d: f64,
    pub c_ed: f64,
    pub c_d_dot: f64,
    pub c_d_ddot: f64,
    pub c_d_dddot: f64,
    pub c_lat: f64,
    pub c_s_ddot: f64,
    pub c_s_dddot: f64,
    /// Horizon T [s].
    pub horizon_s: f64,
    /// |target speed − ṡ_end| (velocity keeping) [m/s].
    pub end_speed_error: f64,
    /// |s_target − s_end| (following) [m].
    pub end_s_error: f64,
    pub c_eff: f64,
    pub c_lon: f64,
    /// Σ 1/distance to obstacles [1/m].
    pub c_o: f64,
    /// |lane − previous lane| (only on a lane's best).
    pub c_lane: f64,
    pub total: f64,
}

/// A planned path in the planning frame, with its Frenet profile (51 samples) and its
/// Cartesian geometry (fewer samples if truncated at the road end).
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    pub lane_id: usize,
    pub mode: Mode,
    /// End offset [m] (VK) or 0 (FLW).
    pub d_end: f64,
    /// End speed [m/s] (VK) or stop point s_f [m] (FLW).
    pub end_value: f64,
    pub t: Vec<f64>,
    pub d: Vec<f64>,
    pub d_d: Vec<f64>,
    pub d_dd: Vec<f64>,
    pub d_ddd: Vec<f64>,
    pub s: Vec<f64>,
    pub s_d: Vec<f64>,
    pub s_dd: Vec<f64>,
    pub s_ddd: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub yaw: Vec<f64>,
    pub ds: Vec<f64>,
    pub curvature: Vec<f64>,
    pub costs: Costs,
}

/// Why candidates were rejected or skipped in one lane (planner-spec 4.8). Each rejected
/// candidate counts once: kinematic limits first, then collision (tested while tracing), then
/// curvature and yaw rate. The published code tests curvature before collision; the set of
/// rejected candidates is the same, only the reason recorded for a path failing both differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CandidateCounts {
    pub generated: u32,
    pub too_fast: u32,
    pub too_much_accel: u32,
    pub too_curved: u32,
    pub yaw_rate: u32,
    pub collision: u32,
    /// Fewer than two Cartesian samples (entirely past the road end).
    pub off_spline: u32,
    /// Fully evaluated (Cartesian + collision + obstacle cost).
    pub evaluated: u32,
    /// Never fully evaluated: their cheap cost already exceeded the best full cost.
    pub pruned: u32,
    /// Never fully evaluated: their cheap cost plus a lower bound of their obstacle cost
    /// exceeded the best full cost (whether they collide is then never decided). The tracer
    /// tries collision proofs and these bounds in the cheapest order it found (issue 15d), so
    /// a candidate that both collides and cannot win may count as either: `collision` and
    /// `bounded` split the rejected candidates by the order of the tests, not by a property.
    pub bounded: u32,
}

/// The result of planning one lane.
#[derive(Debug, Clone)]
pub struct LanePlan {
    /// The lane's best path with the lane-change cost added, or None if nothing is feasible.
    pub best: Option<Path>,
    pub counts: CandidateCounts,
    /// Arc length of the lane's leader, if it had one (and so following candidates) [m].
    pub leader_s: Option<f64>,
    /// With `collect_all`: the cheapest feasible candidate per end offset (planner-spec 4.12).
    pub per_offset: Vec<Path>,
}

/// Working memory of [`plan_lane_with`], kept between calls so that planning a lane allocates
/// (almost) nothing once it has grown. Its contents never influence a result.
#[derive(Debug, Default)]
pub struct PlanScratch {
    lats: Profiles,
    lons: Profiles,
    cands: Vec<Candidate>,
    /// (cheap cost or its lower bound as a total-order key, candidate index) of the candidates
    /// not known to be infeasible, and per candidate whether its key is exact.
    order: Vec<queue::QueueEntry>,
    exact: Vec<bool>,
    /// Per lane id: what its last search found (see [`LaneHistory`]).
    lanes: Vec<LaneHistory>,
    refs: RefCache,
    trace: TraceScratch,
    /// Per obstacle and time index: the end circles of its box, and the box as a rectangle.
    obstacle_ends: Vec<Vec<Ends>>,
    obstacle_rects: Vec<bounds::ObstacleRects>,
    /// Suffix sums of the lower bounds of the obstacle-cost terms of the candidate in hand.
    lower_rest: Vec<f64>,
}

/// What the last search of a lane found, which shapes the next one's work (never its result).
#[derive(Debug, Clone, Copy)]
struct LaneHistory {
    /// Whether it popped more than the queue's first block (the next queue is then sorted at
    /// once, see `queue::SearchQueue::new`).
    deep: bool,
    /// Its best total (cheap plus obstacle cost; +∞ if nothing was feasible): the following
    /// laterals whose candidates' cheap costs are bounded above it are sampled only when a
    /// candidate with one comes first (`candidates::following`).
    best_total: f64,
    /// Its best candidate (index, number of candidates, mode): the next search of the lane
    /// evaluates the candidate of that index first if the lane has as many candidates again and
    /// that one has the same mode (`select::search`'s warm start).
    winner: Option<(usize, usize, Mode)>,
    /// The sample at which its last rejected candidate collided: the next search's collision
    /// proofs start there (`TraceScratch::hint`).
    hint: Option<usize>,
}

impl Default for LaneHistory {
    fn default() -> Self {
        LaneHistory {
            deep: false,
            best_total: f64::INFINITY,
            winner: None,
            hint: None,
        }
    }
}

impl LaneHistory {
    /// The candidate of `cands` to evaluate first: the last winner's index, if `cands` looks
    /// like the last search's set (the same number, the same mode there).
    fn warm(&self, cands: &[Candidate]) -> Option<usize> {
        let (index, n, mode) = self.winner?;
        (n == cands.len() && cands.get(index).is_some_and(|c| c.mode == mode)).then_some(index)
    }
}

impl PlanScratch {
    /// Forgets what the last episode's searches learnt about their lanes (their depth, best
    /// totals, winners and collision hints), so that an episode's work does not depend on the
    /// episodes planned before it with this scratch.
    pub fn start_episode(&mut self) {
        self.lanes.clear();
    }
}

/// Plans one lane (planner-spec 4 and 6) and adds the lane-change cost to its best, with
/// caller-owned working memory (planning a lane then allocates almost nothing).
///
/// With `collect_all` every feasible candidate is evaluated (no pruning) and the per-offset
/// bests of planner-spec 4.12 are returned too; the selected path is the same either way.
pub fn plan_lane_with(
    scratch: &mut PlanScratch,
    req: &PlanRequest<'_>,
    profile: &crate::profile::Profile,
    times: &TimeSamples,
    collect_all: bool,
) -> LanePlan {
    let PlanScratch {
        lats,
        lons,
        cands,
        order,
        exact,
        lanes,
        refs,
        trace,
        obstacle_ends,
        obstacle_rects,
        lower_rest,
    } = scratch;
    lats.reset(times.t.len());
    lons.reset(times.t.len());
    cands.clear();
    order.clear();
    let sw = &profile.switches;
    let f0 = to_frenet(req.lane.spline, req.start, sw.projection);
    let b = Builder::new(profile, times);
    if lanes.len() <= req.lane.id {
        lanes.resize(req.lane.id + 1, LaneHistory::default());
    }
    let history = &mut lanes[req.lane.id];
    // Velocity keeping (planner-spec 4.4), then following / stopping (4.5, 6). Following
    // longitudinal profiles, and following laterals unlikely to be read, are sampled only when a
    // candidate with one may still win (see `select::search`).
    candidates::velocity_keeping(&b, req, &f0, lats, lons, cands);
    let leader = candidates::find_leader(req, &f0, sw.projection, sw.leader_selection);
    if let Some(leader) = leader {
        candidates::following(&b, req, &f0, leader, history.best_total, (lats, lons), cands);
    }
    bounds::prepare_obstacles(
        req.obstacles,
        &BoxShape::new(EGO_SIZE, 0.0),
        obstacle_ends,
        obstacle_rects,
    );
    let lane = Lane {
        req,
        profile,
        times,
        cands,
        s0: f0.s,
        collect_all,
    };
    let mut lazy = true;
    let (best, feasible, counts) = loop {
        let mut counts = queue::queue_by_cheap_cost(cands, lats, lons, &profile.hyper, order, exact);
        trace.hint = history.hint;
        refs.reset(lons.len(), times.t.len());
        let mut work = SearchScratch {
            refs,
            trace,
            obstacle_ends,
            obstacle_rects,
            rest: lower_rest,
        };
        let warm = history.warm(lane.cands);
        let queue = (&mut *order, &mut exact[..], &mut history.deep);
        match select::search(&lane, &b, (lats, lons), queue, &mut work, &mut counts, (lazy, warm)) {
            Some((best, feasible)) => break (best, feasible, counts),
            None => {
                // A NaN cost: search again in the sorted order, every profile sampled.
                for profiles in [&mut *lats, &mut *lons] {
                    for i in 0..profiles.len() {
                        b.complete(profiles, i);
                    }
                }
                order.clear();
                lazy = false;
            }
        }
    };
    history.best_total = best.as_ref().map_or(f64::INFINITY, |b| b.total);
    history.hint = trace.hint;
    history.winner = best.as_ref().map(|b| (b.index, cands.len(), cands[b.index].mode));
    select::lane_plan(&lane, (lats, lons), best, feasible, counts, leader.map(|l| l.0))
}

#[cfg(test)]
mod tests;
