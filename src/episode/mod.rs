//! The closed loop of one episode (planner-spec section 7, engine.md §3): truth, perception into
//! the ego frame, pose-change estimation, planning, truth monitors and the outcome.
//!
//! `run(&scene, &profile, &sensors, &config, seed)` takes values and returns values: no files,
//! clock, environment or global RNG. The planner only ever receives the perceived lanes and
//! obstacles (exact relative to the truth) and the *estimated* start state.

use crate::failure::OffRoadRule;
pub use crate::failure::Outcome;
use crate::geometry::{wrap_angle, Pose2};
use crate::planner::{
    next_planned_state, plan_lane_with, select_across_lanes, LanePlan, LaneView, Path, PlanRequest, PlanScratch,
    TimeSamples,
};
use crate::profile::{InitialHeading, ObstaclePrediction, PoseUpdate, Profile};
use crate::road::{first_chord_heading, points_to_local, CartesianState, Road, RoadEnd, RoadError, Spline2d};
use crate::scene::{Obstacle, PredictionSettings, Scene};
use crate::sensors::datasheet::DatasheetError;
use crate::sensors::{estimate_pose_change, Estimator, Reading, SensorModel, SensorParamError, Sensors, StepEstimate};
use crate::vehicle::tracked::{Tracked, TrackingError};
use crate::vehicle::Truth;
pub use records::ran_out_at_road_end;

mod monitor;
mod perception;
mod records;
use monitor::{monitor, Monitor};
use perception::Perception;
pub use records::{Episode, FrameRecord, LaneBest, ObstacleSnapshot};

/// Goal radius around a lane's last waypoint [m] (planner-spec 1.4).
const GOAL_RADIUS_M: f64 = 10.0;
/// Default number of frames (20 s at 0.1 s).
pub const DEFAULT_FRAME_LIMIT: usize = 200;
/// Largest accepted number of frames (the smallest is 1): the one bound every input checks.
pub const MAX_FRAME_LIMIT: usize = 100_000;

/// In which frame the planner works (planner-spec 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanningMode {
    /// The paper's method: plan in the ego frame P_k, carry the plan over by the estimated pose change.
    Local,
    /// Plan in the scene frame with perfect localization (no estimation error).
    Global,
}

impl PlanningMode {
    /// Every mode, in the order messages list them.
    pub const ALL: [PlanningMode; 2] = [PlanningMode::Local, PlanningMode::Global];

    /// The mode's name in files, flags and outputs.
    pub fn name(self) -> &'static str {
        match self {
            PlanningMode::Local => "local",
            PlanningMode::Global => "global",
        }
    }

    /// The mode named `name` (see [`PlanningMode::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Episode settings that are not part of the planner profile or the sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeConfig {
    pub mode: PlanningMode,
    pub estimator: Estimator,
    /// Largest number of planning frames.
    pub frame_limit: usize,
    /// Keep every lane's best path and per-offset candidates in each record (for pictures).
    pub collect_candidates: bool,
    /// The road-departure test (`[failure]`; the default: any box corner beyond the edge).
    pub off_road: OffRoadRule,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        EpisodeConfig {
            mode: PlanningMode::Local,
            estimator: Estimator::PlannedPlusNoise,
            frame_limit: DEFAULT_FRAME_LIMIT,
            collect_candidates: false,
            off_road: OffRoadRule::default(),
        }
    }
}

/// Seeds of one episode: every random draw derives from (master seed, replicate, stream).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EpisodeSeed {
    pub master: u64,
    pub replicate: u64,
}

/// Invalid episode inputs (never a panic).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EpisodeError {
    #[error("road geometry: {0}")]
    Road(#[from] RoadError),
    #[error(transparent)]
    Sensor(#[from] SensorParamError),
    #[error("frame_limit must be in [1, {max}], got {0}", max = MAX_FRAME_LIMIT)]
    FrameLimit(usize),
    #[error(transparent)]
    Datasheet(#[from] DatasheetError),
    #[error("estimator `{0}` runs on sensor samples and needs truth = \"tracked\"")]
    NeedsTrackedTruth(&'static str),
}

/// Bad input: every variant is about the inputs (scene geometry, sensors, frame limit, datasheet, estimator and truth).
impl crate::error::Classify for EpisodeError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// The estimate of one step, carried into the next frame and recorded in its row (all zero
/// before the first step).
#[derive(Debug, Clone, Copy, Default)]
struct CarriedStep {
    /// Sensor readings and truth of the step.
    step: StepEstimate,
    /// Pose-change error ε, in the frame of the step's start (zero in global mode).
    eps: Pose2,
    /// True pose change, in the frame of the step's start.
    true_change: Pose2,
    /// With the tracked truth: the tracking error of the step.
    tracking: Option<TrackingError>,
}

/// What stays fixed during an episode.
struct Context<'a> {
    scene: &'a Scene,
    profile: &'a Profile,
    config: &'a EpisodeConfig,
    road: Road,
    /// Each lane's goal point: its last waypoint on the scene's own road (before any
    /// [`RoadEnd::Extend`] extension), in G.
    goal_points: Vec<Option<[f64; 2]>>,
    times: TimeSamples,
    prediction: PredictionSettings,
}

/// What changes from frame to frame.
struct LoopState {
    obstacles: Vec<Obstacle>,
    sensors: Sensors,
    /// The vehicle and its sampled sensors under the tracked truth.
    tracked: Option<Tracked>,
    /// True ego state in the scene frame G.
    truth: CartesianState,
    /// Planning start state in the planning frame (estimated in local mode).
    start: CartesianState,
    previous_lane: Option<usize>,
    /// The estimate of the step into this frame.
    carried: CarriedStep,
    /// Start time of the lane change under way [s] (see [`FrameRecord::lane_change_under_way`]).
    lane_change_since: Option<f64>,
    /// Simulation time [s].
    t: f64,
    /// The obstacles as last perceived by the planner.
    perception: Perception,
}

/// How the frame loop ended, and when the truth monitors first fired.
#[derive(Default)]
struct Ending {
    end: Option<Outcome>,
    error: Option<String>,
    first_collision_time: Option<f64>,
    first_off_road_time: Option<f64>,
}

thread_local! {
    /// The planner's working memory, kept per thread between episodes, so that a sweep worker's
    /// episodes do not allocate it and page-fault it in again (issue 15: ~160 minor faults an
    /// episode). Its contents never influence a result (see [`PlanScratch`]); an episode takes
    /// it and puts it back when it ends.
    static PLAN_SCRATCH: std::cell::RefCell<PlanScratch> = std::cell::RefCell::new(PlanScratch::default());
}

/// Runs one episode with the executed truth.
pub fn run(
    scene: &Scene,
    profile: &Profile,
    sensor_model: &SensorModel,
    config: &EpisodeConfig,
    seed: EpisodeSeed,
) -> Result<Episode, EpisodeError> {
    run_with_truth(scene, profile, sensor_model, config, seed, &Truth::Executed)
}

/// Runs one episode with the truth `truth`. `sensor_model` is the per-frame model of the
/// `planned_plus_noise` and executed-truth estimators; the tracked truth's sensors are its own.
pub fn run_with_truth(
    scene: &Scene,
    profile: &Profile,
    sensor_model: &SensorModel,
    config: &EpisodeConfig,
    seed: EpisodeSeed,
    truth: &Truth,
) -> Result<Episode, EpisodeError> {
    sensor_model.validate()?;
    check_frame_limit(config.frame_limit)?;
    let ctx = Context::new(scene, profile, config)?;
    let mut state = ctx.initial_state(sensor_model, seed);
    state.tracked = match truth {
        Truth::Executed if config.estimator == Estimator::Accelerometer => {
            return Err(EpisodeError::NeedsTrackedTruth(config.estimator.name()))
        }
        Truth::Executed => None,
        Truth::Tracked(setup) => Some(Tracked::new(
            setup,
            (seed.master, seed.replicate),
            profile.hyper.dt,
            state.truth.twist.vx,
            state.truth.twist.yaw_rate,
            config.estimator == Estimator::Accelerometer,
        )?),
    };
    let mut plan_scratch = PLAN_SCRATCH.take();
    plan_scratch.start_episode();
    let mut records: Vec<FrameRecord> = Vec::with_capacity(config.frame_limit);
    let mut ending = Ending::default();
    let mut local_splines: Vec<Spline2d> = Vec::with_capacity(ctx.road.lanes.len());

    for frame in 0..config.frame_limit {
        let (truth, start) = (&state.truth, &state.start);
        if !truth.pose.is_finite() || !start.pose.is_finite() {
            ending.end = Some(Outcome::Error);
            ending.error = Some(format!(
                "non-finite state at frame {frame}: truth {:?}, start {:?}",
                truth.pose, start.pose
            ));
            break;
        }
        let mut mon = monitor(&ctx.road, &state.truth.pose, &state.obstacles, &config.off_road);
        if mon.departs_road && ending.first_off_road_time.is_none() {
            ending.first_off_road_time = Some(state.t);
        }
        if mon.collision {
            ending.first_collision_time = Some(state.t);
            ending.end = Some(Outcome::Collision);
            break;
        }
        let Some(plans) = ctx.plan_lanes(&mut state, &mut plan_scratch, &mut local_splines)? else {
            ending.end = Some(Outcome::Goal);
            break;
        };
        let Some((best_index, best)) =
            select_across_lanes(&plans).and_then(|i| plans[i].best.as_ref().map(|best| (i, best)))
        else {
            ending.end = Some(Outcome::PlannerStarved);
            break;
        };
        let sw = &profile.switches;
        let planned_next = next_planned_state(
            best,
            &local_splines[best_index],
            ctx.profile.hyper.dt,
            sw.guard_short_horizons,
        );
        if !is_finite_plan(&planned_next) {
            ending.end = Some(Outcome::DegeneratePlan);
            break;
        }
        mon.lane = ctx.lane_departure(&mut state, best.lane_id, &mon.corner_offsets_m);
        records.push(ctx.record(frame, &state, &plans, best, &mon, planned_next));
        if state.tracked.is_some() {
            ctx.execute_tracked(&mut state, planned_next, best);
        } else {
            ctx.execute(&mut state, planned_next, best.lane_id);
        }
    }
    PLAN_SCRATCH.set(plan_scratch);
    Ok(ctx.finish(state, records, ending))
}

/// Refuses a frame limit outside [1, [`MAX_FRAME_LIMIT`]].
pub fn check_frame_limit(frame_limit: usize) -> Result<(), EpisodeError> {
    if (1..=MAX_FRAME_LIMIT).contains(&frame_limit) {
        Ok(())
    } else {
        Err(EpisodeError::FrameLimit(frame_limit))
    }
}

/// A planned next state whose pose and velocities are all finite.
fn is_finite_plan(planned_next: &CartesianState) -> bool {
    planned_next.pose.is_finite()
        && [
            planned_next.twist.vx,
            planned_next.twist.vy,
            planned_next.twist.yaw_rate,
        ]
        .iter()
        .all(|v| v.is_finite())
}

impl<'a> Context<'a> {
    fn new(scene: &'a Scene, profile: &'a Profile, config: &'a EpisodeConfig) -> Result<Self, EpisodeError> {
        let sw = &profile.switches;
        let h = &profile.hyper;
        let dt = h.dt;
        let own_road = scene.road(sw.projection, sw.waypoint_filter)?;
        let goal_points = own_road
            .lanes
            .iter()
            .map(|l| l.waypoints_world.last().copied())
            .collect();
        let road = match sw.road_end {
            RoadEnd::Extend => scene.road_extended(sw.projection, sw.waypoint_filter, h.maxt * h.max_speed)?,
            RoadEnd::NanIgnored | RoadEnd::Drop => own_road,
        };
        Ok(Context {
            scene,
            profile,
            config,
            road,
            goal_points,
            times: TimeSamples::new(sw.time_grid, dt),
            prediction: PredictionSettings {
                dt_s: dt,
                steps: (h.maxt / dt).ceil() as usize,
                projection: sw.projection,
                road_end: sw.road_end,
                snap_pose: sw.snap_obstacle_pose,
            },
        })
    }

    /// The obstacles, the sensors and the ego start (planner-spec 7.1).
    fn initial_state(&self, sensor_model: &SensorModel, seed: EpisodeSeed) -> LoopState {
        let (scene, road) = (self.scene, &self.road);
        let sw = &self.profile.switches;
        let h = &self.profile.hyper;
        let sensors = Sensors::new(*sensor_model, seed.master, seed.replicate);
        let obstacles: Vec<Obstacle> = scene
            .obstacles
            .iter()
            .map(|spec| {
                let tmp = Obstacle::from_spec(spec, road, h.obstacle_clearance, Vec::new());
                let lanes = road.lanes_containing(tmp.pose.x, tmp.pose.y, sw.lane_membership);
                Obstacle { lane_ids: lanes, ..tmp }
            })
            .collect();
        let mut ego_pose = scene.ego_start;
        let start_lane = road
            .lanes_containing(ego_pose.x, ego_pose.y, sw.lane_membership)
            .first()
            .copied();
        if let Some(id) = start_lane {
            let lane = &road.lanes[id];
            ego_pose.yaw = match sw.initial_heading {
                InitialHeading::FirstSegmentChord => first_chord_heading(&lane.waypoints_world),
                InitialHeading::SplineTangent => {
                    let s = lane.spline_world.find_s_exact(ego_pose.x, ego_pose.y);
                    lane.spline_world.ref_point(s).yaw
                }
            };
        }
        let truth = CartesianState {
            pose: ego_pose,
            twist: scene.ego_twist,
            ..Default::default()
        };
        let mut start = truth;
        if self.config.mode == PlanningMode::Local {
            start.pose = Pose2::default();
        }
        LoopState {
            obstacles,
            sensors,
            tracked: None,
            truth,
            start,
            previous_lane: start_lane,
            carried: CarriedStep::default(),
            lane_change_since: None,
            t: 0.0,
            perception: Perception::default(),
        }
    }

    /// The lane loop (planner-spec 7.2): predicts the obstacles and plans every lane, leaving
    /// each lane's spline in the planning frame in `local_splines`. None once the ego is within
    /// the goal radius of a lane's end.
    fn plan_lanes(
        &self,
        state: &mut LoopState,
        plan_scratch: &mut PlanScratch,
        local_splines: &mut Vec<Spline2d>,
    ) -> Result<Option<Vec<LanePlan>>, EpisodeError> {
        let (road, sw, mode) = (&self.road, &self.profile.switches, self.config.mode);
        let truth = state.truth;
        let mut plans: Vec<LanePlan> = Vec::with_capacity(road.lanes.len());
        local_splines.clear();
        if let Some(goal_s) = self.scene.goal_s {
            if road.reference_frenet(truth.pose.x, truth.pose.y).0 >= goal_s {
                return Ok(None);
            }
        }
        for (li, lane) in road.lanes.iter().enumerate() {
            if let Some(last) = self.goal_points[li] {
                if (truth.pose.x - last[0]).hypot(truth.pose.y - last[1]) < GOAL_RADIUS_M {
                    return Ok(None);
                }
            }
            if li == 0 {
                state.perception.new_frame(state.obstacles.len());
            }
            if li == 0 || sw.obstacle_prediction == ObstaclePrediction::PerLane {
                for (i, ob) in state.obstacles.iter_mut().enumerate() {
                    if ob.predict(road, state.t, &self.prediction) {
                        state.perception.mark(i);
                    }
                }
            }
            let perceived = state
                .perception
                .update(&state.obstacles, &truth.pose, state.t, mode, sw.leader_speed);
            let spline = match mode {
                PlanningMode::Local => {
                    Spline2d::new(&points_to_local(&lane.waypoints_world, &truth.pose), sw.waypoint_filter)?
                }
                PlanningMode::Global => lane.spline_world.clone(),
            };
            let req = PlanRequest {
                lane: LaneView {
                    id: lane.id,
                    width: lane.width,
                    spline: &spline,
                },
                obstacles: perceived,
                start: &state.start,
                previous_lane: state.previous_lane,
                target_speed: self.scene.target_speed,
                stop_target: self.scene.stop_target,
            };
            plans.push(plan_lane_with(
                plan_scratch,
                &req,
                self.profile,
                &self.times,
                self.config.collect_candidates,
            ));
            local_splines.push(spline);
        }
        Ok(Some(plans))
    }

    /// The row of one frame: the selected path `best`, every lane's summary and the truth.
    fn record(
        &self,
        frame: usize,
        state: &LoopState,
        plans: &[LanePlan],
        best: &Path,
        mon: &Monitor,
        planned_next: CartesianState,
    ) -> FrameRecord {
        let (lane_departure_m, lane_change_under_way) = mon.lane;
        let collect = self.config.collect_candidates;
        let nearest_prediction_cut = state
            .obstacles
            .get(mon.nearest)
            .is_some_and(|o| o.predicted.iter().filter(|p| p.is_finite()).count() < self.prediction.steps + 1);
        let (s_ref, d_ref) = self.road.reference_frenet(state.truth.pose.x, state.truth.pose.y);
        FrameRecord {
            frame,
            t: state.t,
            truth: state.truth,
            lane_id: best.lane_id,
            mode: best.mode,
            cost: best.costs.total,
            end_value: best.end_value,
            horizon_s: best.costs.horizon_s,
            d_end: best.d_end,
            lane_bests: plans
                .iter()
                .map(|p| {
                    p.best.as_ref().map(|b| LaneBest {
                        mode: b.mode,
                        d_end: b.d_end,
                        end_value: b.end_value,
                        s_end: b.s[b.s.len() - 1],
                        s_d_end: b.s_d[b.s_d.len() - 1],
                        costs: b.costs,
                        leader_s: p.leader_s,
                    })
                })
                .collect(),
            lane_counts: plans.iter().map(|p| p.counts).collect(),
            lane_paths: if collect {
                plans.iter().map(|p| p.best.clone()).collect()
            } else {
                Vec::new()
            },
            obstacles: if collect {
                state
                    .obstacles
                    .iter()
                    .filter(|o| o.active)
                    .map(|o| ObstacleSnapshot {
                        size: o.size,
                        clearance: o.clearance,
                        pose: o.pose,
                        predicted: o.predicted.clone(),
                    })
                    .collect()
            } else {
                Vec::new()
            },
            candidates: if collect {
                plans.iter().flat_map(|p| p.per_offset.iter().cloned()).collect()
            } else {
                Vec::new()
            },
            init: state.start,
            eps: state.carried.eps,
            step: state.carried.step,
            true_change: state.carried.true_change,
            min_gap: mon.min_gap,
            nearest_obstacle: mon.nearest,
            off_road_m: mon.off_road_m,
            s_ref,
            d_ref,
            obstacles_nan: mon.nan_obstacles,
            nearest_prediction_cut,
            lane_departure_m,
            lane_change_under_way,
            planned_next,
            tracking: state.carried.tracking,
        }
    }

    /// The lane-departure depth of the ego box (its corners at reference offsets `corner_offsets_m`) past the boundaries of the selected
    /// lane `lane_id`, and whether a lane change is under way (which updates its start time).
    fn lane_departure(&self, state: &mut LoopState, lane_id: usize, corner_offsets_m: &[f64; 4]) -> (f64, bool) {
        let depth = corner_offsets_m
            .iter()
            .map(|&d| self.road.outside_lane_at_offset_m(lane_id, d))
            .fold(0.0, f64::max);
        if state.previous_lane != Some(lane_id) {
            state.lane_change_since = Some(state.t);
        } else if let Some(t0) = state.lane_change_since {
            if depth == 0.0 || state.t - t0 >= self.profile.hyper.maxt - 1e-9 {
                state.lane_change_since = None;
            }
        }
        (depth, state.lane_change_since.is_some())
    }

    /// Executes the plan (planner-spec 7.2 steps 11–15): the obstacles advance, the ego moves to
    /// `s_next`, the sensors estimate the pose change, and the next start state is the planned
    /// state carried over by that estimate.
    fn execute(&self, state: &mut LoopState, s_next: CartesianState, lane_id: usize) {
        let dt = self.profile.hyper.dt;
        state.t += dt;
        let membership = self.profile.switches.lane_membership;
        for ob in state.obstacles.iter_mut() {
            ob.advance();
            // A car that changes lane (a scenario cut-in) is perceived in the lanes it now
            // occupies; published obstacles keep their start-up lanes (planner-spec 2.8).
            if ob.lateral.is_some() && ob.active && ob.pose.is_finite() {
                let lanes = self.road.lanes_containing(ob.pose.x, ob.pose.y, membership);
                if !lanes.is_empty() {
                    ob.lane_ids = lanes;
                }
            }
        }
        let truth = state.truth;
        let (true_change, next_truth) = match self.config.mode {
            PlanningMode::Local => (s_next.pose, s_next.pose.to_global(&truth.pose)),
            PlanningMode::Global => (s_next.pose.to_local(&truth.pose), s_next.pose),
        };
        let step = estimate_pose_change(
            self.config.estimator,
            &mut state.sensors,
            &true_change,
            s_next.twist.vx,
            s_next.twist.yaw_rate,
            dt,
        );
        state.truth = CartesianState {
            pose: next_truth,
            ..s_next
        };
        self.carry_over(state, s_next, lane_id, step, true_change, None);
    }

    /// Executes the plan with the tracked truth: the obstacles advance, the vehicle drives the
    /// frame along `best` under its controller, the estimator runs on the sensor samples (or, for
    /// `planned_plus_noise`, on the true change), and the next start state is carried over as in
    /// [`Context::execute`].
    fn execute_tracked(&self, state: &mut LoopState, s_next: CartesianState, best: &Path) {
        let dt = self.profile.hyper.dt;
        state.t += dt;
        for ob in state.obstacles.iter_mut() {
            ob.advance();
        }
        let truth = state.truth;
        let (origin, planned_local) = match self.config.mode {
            PlanningMode::Local => (None, s_next.pose),
            PlanningMode::Global => (Some(truth.pose), s_next.pose.to_local(&truth.pose)),
        };
        let Some(tracked) = state.tracked.as_mut() else {
            return;
        };
        let f = tracked.frame(best, state.start.twist.vx, origin.as_ref(), &planned_local);
        let estimate = match self.config.estimator {
            Estimator::PlannedPlusNoise => {
                let e = estimate_pose_change(
                    Estimator::PlannedPlusNoise,
                    &mut state.sensors,
                    &f.true_change,
                    f.true_speed,
                    f.true_yaw_rate,
                    dt,
                );
                e.estimate
            }
            Estimator::Accelerometer => f.odometry.accel,
            Estimator::DeadReckoningArc | Estimator::DeadReckoningEuler => f.odometry.dead_reckoning,
        };
        let step = StepEstimate {
            reading: Reading {
                speed_meas: f.speed_meas,
                yaw_rate_meas: f.yaw_rate_meas,
                speed_error: f.speed_meas - f.true_speed,
                yaw_rate_error: f.yaw_rate_meas - f.true_yaw_rate,
            },
            true_speed: f.true_speed,
            true_yaw_rate: f.true_yaw_rate,
            estimate,
        };
        state.truth = CartesianState {
            pose: f.true_change.to_global(&truth.pose),
            twist: crate::road::Twist {
                vx: f.end_speed,
                vy: 0.0,
                yaw_rate: f.end_yaw_rate,
            },
            accel: crate::road::Accel {
                ax: f.end_accel,
                ..Default::default()
            },
        };
        self.carry_over(state, s_next, best.lane_id, step, f.true_change, Some(f.tracking));
    }

    /// The next start state: the planned next state carried over by the estimated pose change
    /// (local mode), and the step's ε (true minus estimated change) carried into the next row.
    fn carry_over(
        &self,
        state: &mut LoopState,
        s_next: CartesianState,
        lane_id: usize,
        step: StepEstimate,
        true_change: Pose2,
        tracking: Option<TrackingError>,
    ) {
        state.start = s_next;
        let eps = match self.config.mode {
            PlanningMode::Local => {
                let est = step.estimate;
                state.start.pose = match self.profile.switches.pose_update {
                    PoseUpdate::ComponentWise => {
                        Pose2::new(s_next.pose.x - est.x, s_next.pose.y - est.y, s_next.pose.yaw - est.yaw)
                    }
                    PoseUpdate::Se2 => s_next.pose.to_local(&est),
                };
                Pose2::new(
                    true_change.x - est.x,
                    true_change.y - est.y,
                    wrap_angle(true_change.yaw - est.yaw),
                )
            }
            PlanningMode::Global => Pose2::default(),
        };
        state.carried = CarriedStep {
            step,
            eps,
            true_change,
            tracking,
        };
        state.previous_lane = Some(lane_id);
    }

    /// The episode from how the frame loop ended (outcomes in priority order, engine.md §3).
    fn finish(&self, state: LoopState, records: Vec<FrameRecord>, ending: Ending) -> Episode {
        let Ending {
            end,
            error,
            mut first_collision_time,
            first_off_road_time,
        } = ending;
        let off_road = first_off_road_time.is_some();
        let outcome = match end {
            Some(Outcome::Collision) => Outcome::Collision,
            Some(Outcome::Error) => Outcome::Error,
            _ if off_road => Outcome::OffRoad,
            Some(o) => o,
            None => Outcome::Completed,
        };
        if end.is_none() {
            // The frame limit: record the time after the last executed frame.
            let mon = monitor(&self.road, &state.truth.pose, &state.obstacles, &self.config.off_road);
            if mon.collision {
                first_collision_time = Some(state.t);
            }
        }
        let outcome = match outcome {
            _ if first_collision_time.is_some() => Outcome::Collision,
            Outcome::PlannerStarved | Outcome::DegeneratePlan
                if records
                    .last()
                    .is_some_and(|r| ran_out_at_road_end(&self.road, self.profile.hyper.maxt, r)) =>
            {
                Outcome::RoadEnd
            }
            o => o,
        };
        Episode {
            outcome,
            frames: records.len(),
            end_time: state.t,
            first_collision_time,
            first_off_road_time,
            final_truth: state.truth,
            records,
            error,
        }
    }
}
