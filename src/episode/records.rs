//! What an episode records: one row per planning frame, the obstacle and lane summaries of a
//! frame, and the episode itself.

use super::Outcome;
use crate::geometry::Pose2;
use crate::planner::{CandidateCounts, Costs, Mode, Path};
use crate::road::{CartesianState, Road};
use crate::sensors::StepEstimate;
use crate::vehicle::tracked::TrackingError;

/// One planning frame, as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    pub frame: usize,
    /// Simulation time t_k [s].
    pub t: f64,
    /// True ego rear-centre state in the scene frame G, before this frame's plan is executed.
    pub truth: CartesianState,
    /// Selected lane and longitudinal mode of this frame's path.
    pub lane_id: usize,
    pub mode: Mode,
    /// Total cost of the selected path (lane-change cost included).
    pub cost: f64,
    /// End speed [m/s] (VK) or stop point s_f [m] (FLW) of the selected path.
    pub end_value: f64,
    /// Horizon T of the selected path [s].
    pub horizon_s: f64,
    /// End offset of the selected path [m] (the lane-keeping target d*).
    pub d_end: f64,
    /// Per-lane summary of the lane's best (None for lanes without a feasible path).
    pub lane_bests: Vec<Option<LaneBest>>,
    /// Candidate bookkeeping of every lane (generated, rejected by reason, evaluated, pruned).
    pub lane_counts: Vec<CandidateCounts>,
    /// With `collect_candidates`: every lane's best path, in the planning frame.
    pub lane_paths: Vec<Option<Path>>,
    /// With `collect_candidates`: per-offset candidates of every lane (planner-spec 4.12).
    pub candidates: Vec<Path>,
    /// With `collect_candidates`: every obstacle's pose and prediction in G at this frame.
    pub obstacles: Vec<ObstacleSnapshot>,
    /// Planning start state in the planning frame (P_k in local mode, G in global mode).
    pub init: CartesianState,
    /// Pose-change error ε of the step into this frame, in the frame of the step's start.
    pub eps: Pose2,
    /// Sensor readings and truth of the step into this frame (zeros at frame 0).
    pub step: StepEstimate,
    /// True pose change of the step into this frame (in the frame of its start).
    pub true_change: Pose2,
    /// Smallest true box-to-box gap to any obstacle [m] (no clearance); ∞ without obstacles.
    pub min_gap: f64,
    /// Index of the nearest obstacle (usize::MAX without any).
    pub nearest_obstacle: usize,
    /// Depth of the deepest ego box corner beyond the outermost road edge [m] (0 on the road).
    pub off_road_m: f64,
    /// Exact Frenet coordinates of the true rear centre on the reference line [m].
    pub s_ref: f64,
    pub d_ref: f64,
    /// Number of obstacles whose pose is NaN (past the road end, reference behaviour).
    pub obstacles_nan: usize,
    /// Whether the nearest obstacle's prediction of this frame was cut short by the end of its
    /// lane (fewer finite predicted poses than the horizon's, NaN or dropped; planner-spec 5.7).
    pub nearest_prediction_cut: bool,
    /// Depth of the deepest ego box corner beyond the selected lane's boundaries [m] (0 inside).
    pub lane_departure_m: f64,
    /// A lane change is under way: from the frame whose selected lane differs from the previous
    /// frame's (at frame 0, from the start lane) until the first frame at which the whole ego box
    /// is inside the selected lane, for at most the planner's longest horizon (`maxt`).
    pub lane_change_under_way: bool,
    /// Planned next state (in the planning frame).
    pub planned_next: CartesianState,
    /// With the tracked truth: how the controller followed the plan in the step into this frame.
    pub tracking: Option<TrackingError>,
}

/// An obstacle at one frame, in the scene frame G (for pictures).
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSnapshot {
    pub size: crate::geometry::BoxSize,
    /// Inflation of the planner's boxes [m].
    pub clearance: f64,
    pub pose: Pose2,
    /// Predicted poses at t_k + i·dt.
    pub predicted: Vec<Pose2>,
}

/// The summary of one lane's best path at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneBest {
    pub mode: Mode,
    pub d_end: f64,
    /// End speed [m/s] (VK) or stop point [m] (FLW).
    pub end_value: f64,
    /// Frenet s and ṡ at the last sample [m, m/s].
    pub s_end: f64,
    pub s_d_end: f64,
    pub costs: Costs,
    /// Arc length of the lane's leader [m].
    pub leader_s: Option<f64>,
}

/// Why an episode ended and everything recorded on the way.
#[derive(Debug, Clone)]
pub struct Episode {
    pub outcome: Outcome,
    /// Number of planning frames (rows of the trace).
    pub frames: usize,
    /// Time at which the episode ended [s].
    pub end_time: f64,
    /// Time of the first true collision [s].
    pub first_collision_time: Option<f64>,
    /// Time of the first road departure [s].
    pub first_off_road_time: Option<f64>,
    /// The state after the last executed frame (or the colliding one).
    pub final_truth: CartesianState,
    pub records: Vec<FrameRecord>,
    /// Set for `Outcome::Error`.
    pub error: Option<String>,
}

/// The rule that turns running out of feasible paths (or into a degenerate plan) into
/// [`Outcome::RoadEnd`] (issue 12 item 6), judged at the last planned frame `last`: the end of
/// the selected lane lies within the planner's reach, `maxt_s` × the ego's true speed, of the
/// ego's rear centre (along that lane), and the prediction of the nearest obstacle was cut
/// short by the end of its lane (planner-spec 5.7), so the planner could not see where that
/// obstacle would be. Mechanism in unit 96 of the smoke sweep: `docs/road-end.md`.
pub fn ran_out_at_road_end(road: &Road, maxt_s: f64, last: &FrameRecord) -> bool {
    let Some(lane) = road.lanes.get(last.lane_id) else {
        return false;
    };
    let spline = &lane.spline_world;
    let s = spline.find_s_exact(last.truth.pose.x, last.truth.pose.y);
    let to_end_m = spline.s_end() - s;
    last.nearest_prediction_cut && to_end_m <= maxt_s * last.truth.twist.vx.abs()
}
