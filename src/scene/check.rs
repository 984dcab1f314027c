//! Validation of a parsed scene file ([`Scene::from_file`](super::Scene::from_file)): each
//! field's range in the file's order, and the waypoint polyline's length, folds and crossings.

use super::{
    file, BoxSize, LateralMove, ObstacleSpec, SceneError, SpeedTable, StopTarget, EGO_SIZE, MAX_ANGLE_RAD,
    MAX_COORDINATE_M, MAX_LANES_PER_SIDE, MAX_LATERAL_M, MAX_OBSTACLES, MAX_ROAD_LENGTH_M, MAX_WAYPOINTS,
    MAX_WAYPOINT_TURN_DEG,
};

/// The checked road-level fields of a scene file.
pub(super) struct RoadFields {
    /// Desired cruise speed [m/s].
    pub target_speed: f64,
    /// Length of the waypoint polyline [m].
    pub length_m: f64,
    /// Width of every lane [m].
    pub lane_width: f64,
}

/// Field checks of one scene file; `file` names the source in messages.
pub(super) struct Check<'a> {
    pub file: &'a str,
}

impl Check<'_> {
    fn err(&self, field: &str, problem: String) -> SceneError {
        SceneError::Field {
            file: self.file.to_string(),
            field: field.to_string(),
            problem,
        }
    }

    fn finite(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }

    // Bounds on every coordinate and angle: finite is not enough (a heading of 1e308 rad or
    // a waypoint at 1e300 m makes no road).
    fn within(&self, field: &str, v: f64, bound: f64, unit: &str) -> Result<f64, SceneError> {
        let v = self.finite(field, v)?;
        if v.abs() <= bound {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be in [-{bound}, {bound}] {unit}, got {v}")))
        }
    }

    /// `s0`, `target_speed`, `wp`, the number of obstacles, `lane_width` and the lane counts.
    pub fn road(&self, raw: &file::SceneFile) -> Result<RoadFields, SceneError> {
        let err = |field: &str, problem: String| self.err(field, problem);
        if let Some(s0) = raw.s0 {
            self.finite("s0", s0)?;
        }
        let target_speed = self.finite("target_speed", raw.target_speed)?;
        if !(target_speed > 0.0 && target_speed <= 60.0) {
            return Err(err(
                "target_speed",
                format!("must be in (0, 60] m/s, got {target_speed}"),
            ));
        }
        if raw.wp.len() < 2 {
            return Err(err(
                "wp",
                format!("needs at least 2 waypoints [x, y], got {}", raw.wp.len()),
            ));
        }
        for (i, p) in raw.wp.iter().enumerate() {
            self.within(&format!("wp[{i}][0]"), p[0], MAX_COORDINATE_M, "m")?;
            self.within(&format!("wp[{i}][1]"), p[1], MAX_COORDINATE_M, "m")?;
        }
        if raw.wp.len() > MAX_WAYPOINTS {
            return Err(err(
                "wp",
                format!("{} waypoints; at most {MAX_WAYPOINTS} are accepted", raw.wp.len()),
            ));
        }
        let distinct = raw.wp.windows(2).filter(|w| w[0] != w[1]).count();
        if distinct == 0 {
            return Err(err("wp", "needs at least 2 distinct waypoints".to_string()));
        }
        let length_m = check_polyline(&raw.wp).map_err(|(field, problem)| err(&field, problem))?;
        if raw.obs.len() > MAX_OBSTACLES {
            return Err(err(
                "obs",
                format!("{} obstacles; at most {MAX_OBSTACLES} are accepted", raw.obs.len()),
            ));
        }
        let lane_width = self.finite("lane_width", raw.lane_width)?;
        if !(lane_width > EGO_SIZE.width && lane_width <= 20.0) {
            return Err(err(
                "lane_width",
                format!(
                    "must be wider than the car ({} m) and at most 20 m, got {lane_width}",
                    EGO_SIZE.width
                ),
            ));
        }
        for (field, v) in [
            ("num_lanes_left", raw.num_lanes_left),
            ("num_lanes_right", raw.num_lanes_right),
        ] {
            if !(0..=MAX_LANES_PER_SIDE).contains(&v) {
                return Err(err(
                    field,
                    format!("must be an integer in [0, {MAX_LANES_PER_SIDE}], got {v}"),
                ));
            }
        }
        Ok(RoadFields {
            target_speed,
            length_m,
            lane_width,
        })
    }

    /// Obstacle `obs[i]`: its pose, size, speed profile and lateral move.
    pub fn obstacle(&self, i: usize, o: &file::ObstacleFile) -> Result<ObstacleSpec, SceneError> {
        let err = |field: &str, problem: String| self.err(field, problem);
        let f = |name: &str| format!("obs[{i}].{name}");
        if let Some(coord) = &o.pose_coord {
            if coord != "Frenet" {
                return Err(err(
                    &f("pose_coord"),
                    format!("only \"Frenet\" is supported, got \"{coord}\""),
                ));
            }
        }
        self.within(&f("pose[0]"), o.pose[0], 2.0 * MAX_ROAD_LENGTH_M, "m (Frenet s)")?;
        self.within(&f("pose[1]"), o.pose[1], MAX_LATERAL_M, "m (Frenet d)")?;
        self.within(&f("pose[2]"), o.pose[2], MAX_ANGLE_RAD, "rad")?;
        for (name, v) in [("length", o.length), ("width", o.width)] {
            let v = self.finite(&f(name), v)?;
            if !(v > 0.0 && v <= 100.0) {
                return Err(err(&f(name), format!("must be in (0, 100] m, got {v}")));
            }
        }
        self.speed_profile(i, &o.speed_profile)?;
        let lateral = match &o.lateral {
            None => None,
            Some(l) => Some(self.lateral(i, l)?),
        };
        Ok(ObstacleSpec {
            lateral,
            s_m: o.pose[0],
            d_m: o.pose[1],
            yaw_f_rad: o.pose[2],
            size: BoxSize {
                length: o.length,
                width: o.width,
            },
            speed: SpeedTable::new(&o.speed_profile),
        })
    }

    /// `obs[i].speed_profile`: at least one pair, times >= 0 and not decreasing, speeds in
    /// [0, 60] m/s.
    fn speed_profile(&self, i: usize, profile: &[[f64; 2]]) -> Result<(), SceneError> {
        let err = |field: &str, problem: String| self.err(field, problem);
        if profile.is_empty() {
            return Err(err(
                &format!("obs[{i}].speed_profile"),
                "needs at least one [t, v] pair".to_string(),
            ));
        }
        for (k, p) in profile.iter().enumerate() {
            let t = self.finite(&format!("obs[{i}].speed_profile[{k}][0]"), p[0])?;
            let v = self.finite(&format!("obs[{i}].speed_profile[{k}][1]"), p[1])?;
            if t < 0.0 {
                return Err(err(
                    &format!("obs[{i}].speed_profile[{k}][0]"),
                    format!("time must be >= 0 s, got {t}"),
                ));
            }
            if !(0.0..=60.0).contains(&v) {
                return Err(err(
                    &format!("obs[{i}].speed_profile[{k}][1]"),
                    format!("speed must be in [0, 60] m/s, got {v}"),
                ));
            }
            if k > 0 && t < profile[k - 1][0] {
                return Err(err(
                    &format!("obs[{i}].speed_profile[{k}][0]"),
                    format!("times must not decrease: {t} s comes after {} s", profile[k - 1][0]),
                ));
            }
        }
        Ok(())
    }

    /// `obs[i].lateral`: start time, duration and offset of a lane change.
    fn lateral(&self, i: usize, l: &file::LateralFile) -> Result<LateralMove, SceneError> {
        let err = |field: &str, problem: String| self.err(field, problem);
        let f = |name: &str| format!("obs[{i}].{name}");
        let start_s = self.finite(&f("lateral.start_time"), l.start_time)?;
        let duration_s = self.finite(&f("lateral.duration"), l.duration)?;
        let offset_m = self.within(&f("lateral.offset"), l.offset, MAX_LATERAL_M, "m")?;
        if !(0.0..=1000.0).contains(&start_s) {
            return Err(err(
                &f("lateral.start_time"),
                format!("must be in [0, 1000] s, got {start_s}"),
            ));
        }
        if !(duration_s > 0.0 && duration_s <= 100.0) {
            return Err(err(
                &f("lateral.duration"),
                format!("must be in (0, 100] s, got {duration_s}"),
            ));
        }
        Ok(LateralMove {
            start_s,
            duration_s,
            offset_m,
        })
    }

    /// The ego's start `pose` and `vel`.
    pub fn ego(&self, raw: &file::SceneFile) -> Result<(), SceneError> {
        self.within("pose[0]", raw.pose[0], MAX_COORDINATE_M, "m")?;
        self.within("pose[1]", raw.pose[1], MAX_COORDINATE_M, "m")?;
        self.within("pose[2]", raw.pose[2], MAX_ANGLE_RAD, "rad")?;
        self.within("vel[1]", raw.vel[1], 60.0, "m/s")?;
        self.within("vel[2]", raw.vel[2], 10.0, "rad/s")?;
        self.finite("vel[0]", raw.vel[0])?;
        if !(0.0..=60.0).contains(&raw.vel[0]) {
            return Err(self.err(
                "vel[0]",
                format!("start speed must be in [0, 60] m/s, got {}", raw.vel[0]),
            ));
        }
        Ok(())
    }

    /// `stop_target`: a lane id of the road's `n_lanes` and an arc length on its reference line.
    pub fn stop_target(
        &self,
        raw: &file::SceneFile,
        n_lanes: usize,
        road_length_m: f64,
    ) -> Result<Option<StopTarget>, SceneError> {
        let Some(t) = &raw.stop_target else {
            return Ok(None);
        };
        if !(0..n_lanes as i64).contains(&t.lane) {
            return Err(self.err(
                "stop_target.lane",
                format!("must be a lane id in [0, {}], got {}", n_lanes - 1, t.lane),
            ));
        }
        let s = self.finite("stop_target.s", t.s)?;
        if !(0.0..road_length_m).contains(&s) {
            return Err(self.err(
                "stop_target.s",
                format!(
                    "must be on the road, in [0, {road_length_m:.3}) m (the length of its reference line), got {s}"
                ),
            ));
        }
        Ok(Some(StopTarget {
            lane_id: t.lane as usize,
            s_m: s,
        }))
    }

    /// `goal_s`: an arc length strictly inside the reference line.
    pub fn goal_s(&self, raw: &file::SceneFile, road_length_m: f64) -> Result<Option<f64>, SceneError> {
        let Some(g) = raw.goal_s else {
            return Ok(None);
        };
        let g = self.finite("goal_s", g)?;
        if !(g > 0.0 && g < road_length_m) {
            return Err(self.err(
                "goal_s",
                format!(
                    "must be on the road, in (0, {road_length_m:.3}) m (the length of its reference line), got {g}"
                ),
            ));
        }
        Ok(Some(g))
    }
}

/// Checks the waypoint polyline: its length, no fold (a turn sharper than
/// [`MAX_WAYPOINT_TURN_DEG`] between consecutive distinct segments) and no crossing of two
/// non-adjacent segments. Returns the polyline length [m] or (field, problem).
fn check_polyline(wp: &[[f64; 2]]) -> Result<f64, (String, String)> {
    let pts: Vec<[f64; 2]> = wp
        .iter()
        .enumerate()
        .filter(|(i, p)| *i == 0 || wp[i - 1] != **p)
        .map(|(_, p)| *p)
        .collect();
    let length: f64 = pts
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    if length.is_nan() || length > MAX_ROAD_LENGTH_M {
        return Err((
            "wp".into(),
            format!("the road is {length:.6e} m long; at most {MAX_ROAD_LENGTH_M} m is accepted"),
        ));
    }
    let index_of = |p: &[f64; 2]| wp.iter().position(|q| q == p).unwrap_or(0);
    for w in pts.windows(3) {
        let a = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
        let b = [w[2][0] - w[1][0], w[2][1] - w[1][1]];
        let turn = (a[0] * b[1] - a[1] * b[0])
            .atan2(a[0] * b[0] + a[1] * b[1])
            .abs()
            .to_degrees();
        if turn > MAX_WAYPOINT_TURN_DEG {
            return Err((
                format!("wp[{}]", index_of(&w[1])),
                format!(
                    "the waypoints fold back on themselves here (a turn of {turn:.1} deg between consecutive segments; at most {MAX_WAYPOINT_TURN_DEG} deg)"
                ),
            ));
        }
    }
    let segs: Vec<([f64; 2], [f64; 2])> = pts.windows(2).map(|w| (w[0], w[1])).collect();
    for i in 0..segs.len() {
        for j in i + 2..segs.len() {
            if segments_cross(segs[i], segs[j]) {
                return Err((
                    format!("wp[{}]", index_of(&segs[j].0)),
                    format!(
                        "the road crosses itself: the segment from wp[{}] meets the one from wp[{}]",
                        index_of(&segs[i].0),
                        index_of(&segs[j].0)
                    ),
                ));
            }
        }
    }
    Ok(length)
}

/// True when two closed segments share a point.
fn segments_cross(p: ([f64; 2], [f64; 2]), q: ([f64; 2], [f64; 2])) -> bool {
    let lo = |a: f64, b: f64| a.min(b);
    let hi = |a: f64, b: f64| a.max(b);
    if hi(p.0[0], p.1[0]) < lo(q.0[0], q.1[0])
        || hi(q.0[0], q.1[0]) < lo(p.0[0], p.1[0])
        || hi(p.0[1], p.1[1]) < lo(q.0[1], q.1[1])
        || hi(q.0[1], q.1[1]) < lo(p.0[1], p.1[1])
    {
        return false;
    }
    let orient = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        let v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if v > 0.0 {
            1
        } else if v < 0.0 {
            -1
        } else {
            0
        }
    };
    let (o1, o2) = (orient(p.0, p.1, q.0), orient(p.0, p.1, q.1));
    let (o3, o4) = (orient(q.0, q.1, p.0), orient(q.0, q.1, p.1));
    if o1 != o2 && o3 != o4 {
        return true;
    }
    // Collinear touching or overlap: an end point of one lies on the other.
    (o1 == 0 && on_box(q.0, p))
        || (o2 == 0 && on_box(q.1, p))
        || (o3 == 0 && on_box(p.0, q))
        || (o4 == 0 && on_box(p.1, q))
}

fn on_box(c: [f64; 2], s: ([f64; 2], [f64; 2])) -> bool {
    c[0] >= s.0[0].min(s.1[0]) && c[0] <= s.0[0].max(s.1[0]) && c[1] >= s.0[1].min(s.1[1]) && c[1] <= s.0[1].max(s.1[1])
}
