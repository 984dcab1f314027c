//! Scenes: the published scene-file format (planner-spec 1.1) with driftsweep's optional fixed
//! `stop_target`, validated into core types; obstacle speed tables, prediction and state advance
//! (planner-spec section 5).
//!
//! The serde structs (`file` module) mirror the file exactly; [`Scene::from_json`] validates them
//! once into [`Scene`], which knows nothing of serde.

use crate::geometry::{BoxShape, BoxSize, OrientedBox, Pose2, EGO_SIZE};
use crate::road::{
    pose_at_cached, to_cartesian, to_frenet, CartesianState, FrenetState, LinePoint, Point, Projection, Road, RoadEnd,
    SegmentCache, Spline2d, StopTarget, Twist,
};

mod check;

/// Errors in a scene file. Every variant names the file and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("scene file {file}: {message}")]
    Parse { file: String, message: String },
    #[error("scene file {file}: field `{field}`: {problem}")]
    Field {
        file: String,
        field: String,
        problem: String,
    },
}

/// Bad input: a scene file.
impl crate::error::Classify for SceneError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// The scene file as written (serde). Scenario families build one of these and validate it
/// through [`Scene::from_file`], so a generated scene and its `scene.json` are the same thing.
pub mod file {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct SceneFile {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub name: Option<String>,
        /// Unused by the published code; accepted for compatibility.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub s0: Option<f64>,
        pub target_speed: f64,
        pub wp: Vec<[f64; 2]>,
        pub lane_width: f64,
        pub num_lanes_left: i64,
        pub num_lanes_right: i64,
        pub obs: Vec<ObstacleFile>,
        pub pose: [f64; 3],
        pub vel: [f64; 3],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub stop_target: Option<StopTargetFile>,
        /// driftsweep extension: the goal is reached once the ego's rear centre passes this arc
        /// length of the reference line [m] (generated roads run on beyond it).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub goal_s: Option<f64>,
    }

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct ObstacleFile {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub pose_coord: Option<String>,
        pub pose: [f64; 3],
        pub length: f64,
        pub width: f64,
        pub speed_profile: Vec<[f64; 2]>,
        /// driftsweep extension: a lane change (cut-in) of the obstacle.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub lateral: Option<LateralFile>,
    }

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct StopTargetFile {
        pub lane: i64,
        pub s: f64,
    }

    #[derive(Debug, Clone, Deserialize, Serialize)]
    #[serde(deny_unknown_fields)]
    pub struct LateralFile {
        /// Absolute time at which the lateral move starts [s].
        pub start_time: f64,
        /// Duration of the move [s].
        pub duration: f64,
        /// Lateral displacement at the end of the move [m], left positive.
        pub offset: f64,
    }
}

/// Speed along the lane versus absolute simulation time (planner-spec 5.3).
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedTable {
    /// Sorted (time [s], speed [m/s]) pairs with unique times.
    points: Vec<(f64, f64)>,
}

impl SpeedTable {
    /// Sorts by time; duplicate times collapse to the last one read.
    pub fn new(raw: &[[f64; 2]]) -> Self {
        let mut points: Vec<(f64, f64)> = Vec::with_capacity(raw.len());
        for p in raw {
            match points.iter_mut().find(|q| q.0 == p[0]) {
                Some(q) => q.1 = p[1],
                None => points.push((p[0], p[1])),
            }
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        SpeedTable { points }
    }

    /// Speed [m/s] at absolute time `t_s`: constant beyond the ends, linear in between.
    pub fn speed_at(&self, t_s: f64) -> f64 {
        let pts = &self.points;
        let first = pts[0];
        let last = pts[pts.len() - 1];
        if t_s <= first.0 {
            return first.1;
        }
        if t_s >= last.0 {
            return last.1;
        }
        let i = pts.partition_point(|p| p.0 <= t_s);
        let (t0, v0) = pts[i - 1];
        if t0 == t_s {
            return v0;
        }
        let (t1, v1) = pts[i];
        v0 + (v1 - v0) * (t_s - t0) / (t1 - t0)
    }

    /// The speed [m/s] that [`SpeedTable::speed_at`] returns, bit for bit, at every time from
    /// `t_s` on, when it is one value: past the last entry, or a table of one finite speed
    /// (not -0, which the interpolation would turn into +0).
    pub fn constant_from(&self, t_s: f64) -> Option<f64> {
        let (first, last) = (self.points.first()?, self.points.last()?);
        if t_s >= last.0 {
            return Some(last.1);
        }
        let v = first.1;
        let one_speed = self.points.iter().all(|p| p.1.to_bits() == v.to_bits());
        (one_speed && v.is_finite() && v.to_bits() != (-0.0f64).to_bits()).then_some(v)
    }

    /// The speed of the earliest entry [m/s]: the obstacle's initial twist.
    pub fn first_speed(&self) -> f64 {
        self.points[0].1
    }
}

/// An obstacle as the scene defines it: Frenet pose on the reference line, size, speed table.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSpec {
    /// Arc length of the rear centre on the reference line [m].
    pub s_m: f64,
    /// Lateral offset from the reference line [m], left positive.
    pub d_m: f64,
    /// Heading relative to the reference line [rad].
    pub yaw_f_rad: f64,
    pub size: BoxSize,
    pub speed: SpeedTable,
    /// A lateral move (cut-in); None for every published scene.
    pub lateral: Option<LateralMove>,
}

/// A lateral move of an obstacle relative to its lane: the offset grows from 0 to `offset_m`
/// between `start_s` and `start_s + duration_s` along a half cosine (zero lateral speed at both
/// ends), while the obstacle keeps its speed table along the lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralMove {
    /// Absolute start time [s].
    pub start_s: f64,
    /// Duration [s] (> 0).
    pub duration_s: f64,
    /// Final lateral displacement [m], left positive.
    pub offset_m: f64,
}

impl LateralMove {
    /// Lateral displacement reached at absolute time `t_s` [m].
    pub fn offset_at(&self, t_s: f64) -> f64 {
        let u = ((t_s - self.start_s) / self.duration_s).clamp(0.0, 1.0);
        self.offset_m * 0.5 * (1.0 - (std::f64::consts::PI * u).cos())
    }

    /// Lateral speed at absolute time `t_s` [m/s].
    pub fn rate_at(&self, t_s: f64) -> f64 {
        let u = (t_s - self.start_s) / self.duration_s;
        if !(0.0..=1.0).contains(&u) {
            return 0.0;
        }
        self.offset_m * 0.5 * std::f64::consts::PI / self.duration_s * (std::f64::consts::PI * u).sin()
    }
}

/// A validated scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub name: String,
    /// Desired cruise speed [m/s].
    pub target_speed: f64,
    /// Reference-line waypoints in the scene frame G [m].
    pub waypoints: Vec<Point>,
    /// Width of every lane [m].
    pub lane_width: f64,
    pub lanes_left: usize,
    pub lanes_right: usize,
    pub obstacles: Vec<ObstacleSpec>,
    /// Ego rear-centre start pose in G.
    pub ego_start: Pose2,
    /// Ego start twist (body frame).
    pub ego_twist: Twist,
    pub stop_target: Option<StopTarget>,
    /// Arc length of the reference line past which the goal is reached [m]; None = the
    /// published goal test only (within 10 m of a lane's last waypoint).
    pub goal_s: Option<f64>,
}

/// Largest number of lanes on either side accepted in a scene file.
const MAX_LANES_PER_SIDE: i64 = 8;
/// Size limits of a scene file (issue 10: a 1e9 m road or 10⁴ obstacles ran for minutes).
/// Longest reference line, as the length of the waypoint polyline [m].
pub const MAX_ROAD_LENGTH_M: f64 = 20_000.0;
/// Most waypoints.
pub const MAX_WAYPOINTS: usize = 10_000;
/// Most obstacles.
pub const MAX_OBSTACLES: usize = 100;
/// Largest |coordinate| of a waypoint or of the ego's start [m].
pub const MAX_COORDINATE_M: f64 = 1e6;
/// Largest |Frenet d| of an obstacle [m].
pub const MAX_LATERAL_M: f64 = 100.0;
/// Largest |heading| in a scene file [rad].
pub const MAX_ANGLE_RAD: f64 = 2.0 * std::f64::consts::PI;
/// Largest turn between consecutive waypoint segments [deg]; a sharper one folds the road.
pub const MAX_WAYPOINT_TURN_DEG: f64 = 90.0;

impl Scene {
    /// Parses and validates a scene from JSON text. `file` names the source in messages.
    pub fn from_json(text: &str, file: &str) -> Result<Scene, SceneError> {
        if let Some(problem) = crate::input_text::byte_order_mark_problem(text) {
            return Err(SceneError::Parse {
                file: file.to_string(),
                message: problem.to_string(),
            });
        }
        let raw: file::SceneFile = serde_json::from_str(text).map_err(|e| SceneError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        Scene::from_file(&raw, file)
    }

    /// Validates a parsed scene file. `file` names the source in messages.
    pub fn from_file(raw: &file::SceneFile, file: &str) -> Result<Scene, SceneError> {
        let check = check::Check { file };
        let road = check.road(raw)?;
        let n_lanes = (raw.num_lanes_left + raw.num_lanes_right + 1) as usize;
        let mut obstacles = Vec::with_capacity(raw.obs.len());
        for (i, o) in raw.obs.iter().enumerate() {
            obstacles.push(check.obstacle(i, o)?);
        }
        check.ego(raw)?;
        let stop_target = check.stop_target(raw, n_lanes, road.length_m)?;
        let goal_s = check.goal_s(raw, road.length_m)?;
        Ok(Scene {
            goal_s,
            name: raw.name.clone().unwrap_or_else(|| file_stem(file)),
            target_speed: road.target_speed,
            waypoints: raw.wp.clone(),
            lane_width: road.lane_width,
            lanes_left: raw.num_lanes_left as usize,
            lanes_right: raw.num_lanes_right as usize,
            obstacles,
            ego_start: Pose2::new(raw.pose[0], raw.pose[1], raw.pose[2]),
            ego_twist: Twist {
                vx: raw.vel[0],
                vy: raw.vel[1],
                yaw_rate: raw.vel[2],
            },
            stop_target,
        })
    }
}

impl Scene {
    /// The scene's road: its lanes built from the reference line with the given projection and
    /// waypoint filter (planner-spec 2.6–2.7).
    pub fn road(
        &self,
        projection: Projection,
        filter: crate::road::WaypointFilter,
    ) -> Result<Road, crate::road::RoadError> {
        self.road_extended(projection, filter, 0.0)
    }

    /// The road continued straight past its last waypoint by `extension_m` (0: the scene's own
    /// road; see [`RoadEnd::Extend`]).
    pub fn road_extended(
        &self,
        projection: Projection,
        filter: crate::road::WaypointFilter,
        extension_m: f64,
    ) -> Result<Road, crate::road::RoadError> {
        Road::new(
            &crate::road::extend_past_end(&self.waypoints, extension_m),
            self.lane_width,
            self.lanes_left,
            self.lanes_right,
            projection,
            filter,
        )
    }
}

fn file_stem(file: &str) -> String {
    let base = file.rsplit(['/', '\\']).next().unwrap_or(file);
    base.strip_suffix(".json").unwrap_or(base).to_string()
}

/// How obstacles are predicted (planner-spec 5.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictionSettings {
    /// Prediction step [s].
    pub dt_s: f64,
    /// Number of steps ahead (50 for 5 s at 0.1 s).
    pub steps: usize,
    pub projection: Projection,
    pub road_end: RoadEnd,
    /// Replace the current pose by its Frenet round trip, as the published code does.
    pub snap_pose: bool,
}

/// What a prediction along the lane ([`Obstacle::predict`] without a lateral move) is a
/// function of, besides the episode's fixed lane spline and [`PredictionSettings`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PredictionInputs {
    /// Bits of the pose the Frenet start was last projected from.
    pose_bits: [u64; 3],
    /// Bits of the Frenet start: s, d, heading.
    start_bits: [u64; 3],
    /// The speeds ahead: the time of the prediction, or the one speed of the whole window.
    speeds: SpeedKey,
}

/// The speeds a prediction read from the table.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
enum SpeedKey {
    /// None yet.
    #[default]
    Unset,
    /// Bits of t_now [s]: the speeds at t_now + i·dt.
    Time(u64),
    /// Bits of the one speed [m/s] the table gives at every time of the window.
    Constant(u64),
}

/// The runtime state of one obstacle, in the scene frame G.
#[derive(Debug, Clone)]
pub struct Obstacle {
    pub size: BoxSize,
    /// Inflation of the planner's collision boxes on every side [m].
    pub clearance: f64,
    /// Current rear-centre pose in G (NaN once past the road end under [`RoadEnd::NanIgnored`]).
    pub pose: Pose2,
    /// Body twist as set at start-up: v_x is the table's first speed and is never updated (Q4).
    pub initial_twist: Twist,
    /// Lanes that contained the rear centre at start-up (never updated, planner-spec 2.8).
    pub lane_ids: Vec<usize>,
    pub speed: SpeedTable,
    /// Predicted rear-centre poses in G at t_now + i·dt, i = 0..=50 (fewer under `Drop`).
    /// Their inflated boxes are placed by whoever needs them, in the frame it needs
    /// ([`Obstacle::predicted_boxes_into`] in G).
    pub predicted: Vec<Pose2>,
    /// False once removed past the road end.
    pub active: bool,
    /// A lateral move (cut-in) along its lane; None for every published scene.
    pub lateral: Option<LateralMove>,
    /// The inputs of the last prediction along the lane: that prediction is a function of
    /// them alone, so equal inputs skip the work.
    pub predicted_from: Option<PredictionInputs>,
    /// Per step of the last prediction along the lane: the bits of its arc length and the
    /// lane spline's point there. The next prediction along the same lane reuses a step's point
    /// where its arc length is the same bit for bit: under the published per-lane prediction, an
    /// obstacle moved along its lane is predicted again for the next lane from the pose it was
    /// snapped to, whose Frenet round trip gives back its arc length and heading but not always
    /// its offset (two_lanes: 400 of 834 predictions walk the same arc lengths as the one just
    /// before), so only the offset's share of each pose is computed again; predicted once per
    /// frame without the snap (`clean`), the next frame's prediction starts at the pose of step 1
    /// and walks the same arc lengths one step later (two_lanes: 21.2 k of 24.5 k points).
    pub(crate) line_points: LinePoints,
}

/// The lane spline's points at the arc lengths of an obstacle's last prediction along its lane
/// ([`Obstacle::line_points`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct LinePoints {
    /// The lane they lie on.
    lane_id: usize,
    /// Per step: the bits of the arc length and the point there.
    points: Vec<(u64, LinePoint)>,
}

impl LinePoints {
    /// The point of lane `lane_id`'s `spline` at step `i` of a prediction, arc length `s`: the
    /// kept one where step `i` (the per-lane re-prediction) or step `i + 1` (the next frame's
    /// prediction under `once_per_frame`, which walks the last one's arc lengths a step later)
    /// had the same arc length on the same lane, else computed (through `seg`); kept as step `i`.
    #[inline]
    fn at(&mut self, lane_id: usize, i: usize, spline: &Spline2d, s: f64, seg: &mut SegmentCache) -> LinePoint {
        if self.lane_id != lane_id {
            self.lane_id = lane_id;
            self.points.clear();
        }
        let bits = s.to_bits();
        if let Some(&(kept, p)) = self.points.get(i) {
            if kept == bits {
                return p;
            }
        }
        let p = match self.points.get(i + 1) {
            Some(&(kept, p)) if kept == bits => p,
            _ => LinePoint::at_cached(spline, s, seg),
        };
        match self.points.get_mut(i) {
            Some(entry) => *entry = (bits, p),
            None => self.points.push((bits, p)),
        }
        p
    }
}

impl Obstacle {
    /// Places a scene obstacle on the reference line (planner-spec 5.2).
    pub fn from_spec(spec: &ObstacleSpec, road: &Road, clearance: f64, lane_ids: Vec<usize>) -> Obstacle {
        let v0 = spec.speed.first_speed();
        let f = FrenetState {
            s: spec.s_m,
            d: spec.d_m,
            yaw_f: spec.yaw_f_rad,
            s_d: v0,
            ..Default::default()
        };
        let c = to_cartesian(&road.reference_spline, &f);
        Obstacle {
            size: spec.size,
            clearance,
            pose: c.pose,
            initial_twist: c.twist,
            lane_ids,
            speed: spec.speed.clone(),
            predicted: vec![c.pose],
            active: true,
            lateral: spec.lateral,
            predicted_from: None,
            line_points: LinePoints::default(),
        }
    }

    /// Predicts `settings.steps` steps ahead from absolute time `t_now_s` along the obstacle's
    /// own lane (planner-spec 5.4). True when the obstacle changed (its pose, prediction or
    /// activity): false only when everything a perception of it reads is as before the call.
    pub fn predict(&mut self, road: &Road, t_now_s: f64, settings: &PredictionSettings) -> bool {
        let PredictionSettings {
            steps,
            projection,
            snap_pose,
            ..
        } = *settings;
        if !self.active {
            return false;
        }
        let lane_id = self.lane_ids.first().copied().unwrap_or(0);
        let Some(lane) = road.lanes.get(lane_id) else {
            self.active = false;
            return true;
        };
        let spline = &lane.spline_world;
        if !self.pose.is_finite() {
            self.predicted_from = None;
            self.predicted.clear();
            let nan = Pose2::new(f64::NAN, f64::NAN, f64::NAN);
            self.predicted.resize(steps + 1, nan);
            return true;
        }
        let recomputed = match self.lateral {
            Some(lateral) => {
                self.predicted.clear();
                let f = to_frenet(spline, &self.start_state(), projection);
                self.predict_lateral(spline, &f, lateral, t_now_s, settings);
                true
            }
            None => self.predict_along_if_changed(lane_id, spline, t_now_s, settings),
        };
        let before = self.pose;
        match self.predicted.first() {
            None => self.active = false,
            Some(p0) if snap_pose => self.pose = *p0,
            Some(_) => {}
        }
        let bits = |p: &Pose2| [p.x, p.y, p.yaw].map(f64::to_bits);
        recomputed || !self.active || bits(&before) != bits(&self.pose)
    }

    /// The obstacle's state at its current pose, as the Frenet projection takes it.
    fn start_state(&self) -> CartesianState {
        CartesianState {
            pose: self.pose,
            twist: self.initial_twist,
            ..Default::default()
        }
    }

    /// [`Obstacle::predict_along`] unless its inputs are those of the kept prediction. The
    /// published per-lane loop predicts every obstacle once per lane, from the pose the previous
    /// lane's prediction snapped it to, and every frame from the pose it advanced to: where that
    /// pose is the one last projected, or projects to the same Frenet start bit for bit, and the
    /// speeds ahead are the same (a standing obstacle), the prediction is the same: keep it.
    /// True when it was computed again.
    fn predict_along_if_changed(
        &mut self,
        lane_id: usize,
        spline: &Spline2d,
        t_now_s: f64,
        settings: &PredictionSettings,
    ) -> bool {
        let PredictionSettings { dt_s, projection, .. } = *settings;
        let bits = |v: [f64; 3]| v.map(f64::to_bits);
        let pose_bits = bits([self.pose.x, self.pose.y, self.pose.yaw]);
        let mut inputs = self.predicted_from.take().unwrap_or_default();
        let mut f = if inputs.pose_bits == pose_bits {
            let [s, d, yaw_f] = inputs.start_bits.map(f64::from_bits);
            FrenetState {
                s,
                d,
                yaw_f,
                ..Default::default()
            }
        } else {
            to_frenet(spline, &self.start_state(), projection)
        };
        let start_bits = bits([f.s, f.d, f.yaw_f]);
        // The speeds are read at t_now + i·dt, i >= 1, never earlier than t_now + dt.
        let speeds = match self.speed.constant_from(t_now_s + dt_s) {
            Some(v) => SpeedKey::Constant(v.to_bits()),
            None => SpeedKey::Time(t_now_s.to_bits()),
        };
        let same = !self.predicted.is_empty() && inputs.speeds == speeds && inputs.start_bits == start_bits;
        inputs.pose_bits = pose_bits;
        if !same {
            inputs.start_bits = start_bits;
            inputs.speeds = speeds;
            self.predicted.clear();
            self.predict_along(lane_id, spline, &mut f, t_now_s, settings);
        }
        self.predicted_from = Some(inputs);
        !same
    }

    /// The published prediction: constant Frenet heading, the speed table along it (on lane
    /// `lane_id`, whose spline is `spline`; its points kept in [`Obstacle::line_points`]).
    fn predict_along(
        &mut self,
        lane_id: usize,
        spline: &Spline2d,
        f: &mut FrenetState,
        t_now_s: f64,
        settings: &PredictionSettings,
    ) {
        let PredictionSettings {
            dt_s, steps, road_end, ..
        } = *settings;
        let (s_end, yaw_f) = (spline.s_end(), f.yaw_f);
        let (sin_f, cos_f) = yaw_f.sin_cos();
        let mut seg = SegmentCache::default();
        for i in 0..=steps {
            if i > 0 {
                let v = self.speed.speed_at(t_now_s + i as f64 * dt_s);
                f.s += v * dt_s * cos_f;
                f.d += v * dt_s * sin_f;
            }
            if road_end != RoadEnd::NanIgnored && f.s > s_end {
                break;
            }
            let point = self.line_points.at(lane_id, i, spline, f.s, &mut seg);
            self.predicted.push(point.pose(f.d, yaw_f));
        }
    }

    /// A lateral move: the speed table along the lane, the offset of the move across it, the
    /// heading of the resulting velocity (a driftsweep scenario behaviour; no published scene
    /// has one).
    fn predict_lateral(
        &mut self,
        spline: &Spline2d,
        f: &FrenetState,
        lateral: LateralMove,
        t_now_s: f64,
        settings: &PredictionSettings,
    ) {
        let PredictionSettings {
            dt_s, steps, road_end, ..
        } = *settings;
        let s_end = spline.s_end();
        let (mut s, mut d) = (f.s, f.d);
        let mut seg = SegmentCache::default();
        for i in 0..=steps {
            let t = t_now_s + i as f64 * dt_s;
            let v = self.speed.speed_at(t);
            if i > 0 {
                s += v * dt_s;
                d += lateral.offset_at(t) - lateral.offset_at(t - dt_s);
            }
            if road_end == RoadEnd::Drop && s > s_end {
                break;
            }
            let yaw_f = lateral.rate_at(t).atan2(v.max(0.1));
            self.predicted.push(pose_at_cached(spline, s, d, yaw_f, &mut seg));
        }
    }

    /// Advances to the next frame: the pose becomes the prediction at index 1 (planner-spec 5.5).
    pub fn advance(&mut self) {
        if !self.active {
            return;
        }
        match self.predicted.get(1) {
            Some(p) => self.pose = *p,
            None => self.active = false,
        }
    }

    /// The inflated boxes of the predicted poses in G, into `out` (cleared first).
    pub fn predicted_boxes_into(&self, out: &mut Vec<OrientedBox>) {
        let shape = BoxShape::new(self.size, self.clearance);
        out.clear();
        out.extend(self.predicted.iter().map(|p| shape.place(p)));
    }

    /// The obstacle's true box (no clearance) at its current pose.
    pub fn true_box(&self) -> OrientedBox {
        OrientedBox::from_rear_pose(&self.pose, self.size, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_line_points_give_the_published_poses_bit_for_bit_issue15() {
        use crate::road::WaypointFilter;
        // The published pose at (s, d, yaw_f): the tangent heading, its sine and cosine.
        let published = |spline: &Spline2d, s: f64, d: f64, yaw_f: f64| match spline.position_heading(s) {
            None => Pose2::new(f64::NAN, f64::NAN, f64::NAN),
            Some((x, y, theta)) => {
                let (ts, tc) = theta.sin_cos();
                Pose2::new(x + d * -ts, y + d * tc, yaw_f + theta)
            }
        };
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let splines: Vec<Spline2d> = [[3.0, -8.0], [-12.0, 20.0]]
            .iter()
            .map(|w| {
                let points = [[0.0, 0.0], [40.0, w[0]], [90.0, w[1]], [150.0, 0.0], [220.0, w[0]]];
                Spline2d::new(&points, WaypointFilter::DedupeOnly).expect("valid spline")
            })
            .collect();
        let bits = |p: Pose2| [p.x, p.y, p.yaw].map(f64::to_bits);
        let (mut kept, mut hits, mut shifted) = (LinePoints::default(), 0, 0);
        let mut last: Vec<f64> = vec![0.0; 51];
        for case in 0..3_000 {
            // Mostly the same lane and arc lengths as the prediction before (the per-lane
            // re-prediction) or those one step later (the next frame's once-per-frame
            // prediction), sometimes another lane, new arc lengths, or beyond the spline.
            let lane = usize::from(case % 50 == 49);
            let spline = &splines[lane];
            if case % 3 == 1 {
                last.remove(0);
                last.push(rng.random_range(0.0..spline.s_end()));
            }
            let (d, yaw_f) = (rng.random_range(-4.0..4.0), rng.random_range(-0.3..0.3));
            let mut seg = SegmentCache::default();
            for (i, s) in last.iter_mut().enumerate() {
                if rng.random_range(0..4) == 0 {
                    *s = match rng.random_range(0..20) {
                        0 => f64::NAN,
                        1 => spline.s_end() + 1.0,
                        _ => rng.random_range(0.0..spline.s_end()),
                    };
                }
                let kept_at = |j: usize| kept.points.get(j).is_some_and(|p| p.0 == s.to_bits());
                hits += usize::from(kept.lane_id == lane && (kept_at(i) || kept_at(i + 1)));
                shifted += usize::from(kept.lane_id == lane && !kept_at(i) && kept_at(i + 1));
                let pose = kept.at(lane, i, spline, *s, &mut seg).pose(d, yaw_f);
                assert_eq!(
                    bits(pose),
                    bits(published(spline, *s, d, yaw_f)),
                    "case {case} step {i} s {s}"
                );
            }
        }
        assert!(hits > 50_000 && shifted > 10_000, "{hits} {shifted}");
    }

    #[test]
    fn speed_table_interpolates_and_extrapolates() {
        let t = SpeedTable::new(&[[10.0, 3.0], [0.0, 1.0]]);
        assert_eq!(t.speed_at(-1.0), 1.0);
        assert_eq!(t.speed_at(0.0), 1.0);
        assert!((t.speed_at(5.0) - 2.0).abs() < 1e-12);
        assert_eq!(t.speed_at(10.0), 3.0);
        assert_eq!(t.speed_at(12.0), 3.0);
        let dup = SpeedTable::new(&[[0.0, 0.0], [0.0, 2.0]]);
        assert_eq!(dup.speed_at(4.0), 2.0, "duplicate keys collapse, last one wins");
    }

    #[test]
    fn a_constant_speed_is_what_speed_at_returns_bit_for_bit_issue15() {
        let tables = [
            vec![[0.0, 0.0], [10.0, 0.0]],
            vec![[0.0, 0.0], [0.0, 0.0]],
            vec![[0.0, 2.5], [3.0, 2.5], [7.0, 2.5]],
            vec![[0.0, 1.0], [10.0, 3.0]],
            vec![[0.0, -0.0], [10.0, -0.0]],
        ];
        for raw in &tables {
            let table = SpeedTable::new(raw);
            for k in 0..200 {
                let t0 = -2.0 + 0.1 * k as f64;
                if let Some(v) = table.constant_from(t0) {
                    for i in 0..100 {
                        let t = t0 + i as f64 * 0.1;
                        assert_eq!(table.speed_at(t).to_bits(), v.to_bits(), "{raw:?} at {t}");
                    }
                }
            }
        }
        assert_eq!(SpeedTable::new(&tables[3]).constant_from(5.0), None);
        assert_eq!(SpeedTable::new(&tables[3]).constant_from(10.0), Some(3.0));
        assert_eq!(
            SpeedTable::new(&tables[4]).constant_from(5.0),
            None,
            "-0 interpolates to +0"
        );
        assert_eq!(SpeedTable::new(&tables[0]).constant_from(5.0), Some(0.0));
    }

    #[test]
    fn bad_fields_are_named() {
        let ok = r#"{"target_speed": 20, "wp": [[0,0],[50,10]], "lane_width": 4, "num_lanes_left": 0,
            "num_lanes_right": 1, "obs": [], "pose": [0,0,0], "vel": [5,0,0]}"#;
        assert!(Scene::from_json(ok, "x.json").is_ok());
        let narrow = ok.replace("\"lane_width\": 4", "\"lane_width\": 1.5");
        let e = Scene::from_json(&narrow, "x.json").unwrap_err().to_string();
        assert!(
            e.contains("x.json") && e.contains("lane_width") && e.contains("1.86"),
            "{e}"
        );
        let one = ok.replace("[[0,0],[50,10]]", "[[0,0]]");
        let e = Scene::from_json(&one, "x.json").unwrap_err().to_string();
        assert!(e.contains("`wp`") && e.contains("at least 2"), "{e}");
        let unknown = ok.replace("\"obs\"", "\"obstacles\": [], \"obs\"");
        let e = Scene::from_json(&unknown, "x.json").unwrap_err().to_string();
        assert!(e.contains("unknown field `obstacles`"), "{e}");
    }
}
