//! A validated scenario family and its generator.

use super::file::{ActorFile, FamilyFile, GoalFile, RoadFile};
use super::param::{parse_param, Param, ParamProblem};
use super::road::{Centerline, Piece};
use super::{ScenarioAxis, ScenarioError, BEHIND_MARGIN_M, ROAD_MARGIN_M};
use crate::geometry::EGO_SIZE;
use crate::scene::file::{LateralFile, ObstacleFile, SceneFile, StopTargetFile};
use crate::scene::Scene;
use rand_chacha::ChaCha8Rng;
use toml::Value;

/// Most lanes on either side (as in scene files).
const MAX_LANES_PER_SIDE: i64 = 8;
/// Default size of a traffic car [m] (a mid-size saloon).
const DEFAULT_CAR: (f64, f64) = (4.8, 1.9);

/// The accepted range of a parameter, checked on everything it can take.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rule {
    Length,
    Radius,
    LaneWidth,
    Speed,
    TargetSpeed,
    Time,
    Duration,
    Deceleration,
    Turn,
    Offset,
    Position,
}

impl Rule {
    fn check(self, p: &Param) -> Result<(), ParamProblem> {
        self.check_problem(p).map_err(ParamProblem)
    }

    fn check_problem(self, p: &Param) -> Result<(), String> {
        let (lo, hi) = p.support();
        let within = |a: f64, b: f64, open_lo: bool, text: &str| {
            let lo_ok = if open_lo { lo > a } else { lo >= a };
            if lo_ok && hi <= b {
                Ok(())
            } else {
                Err(format!("must be in {text}, but it can take [{lo}, {hi}]"))
            }
        };
        match self {
            Rule::Length => within(0.0, 20_000.0, true, "(0, 20000] m"),
            Rule::Radius => within(0.0, 100_000.0, true, "(0, 100000] m"),
            Rule::LaneWidth => within(EGO_SIZE.width, 20.0, true, "(1.86, 20] m (wider than the car)"),
            Rule::Speed => within(0.0, 60.0, false, "[0, 60] m/s"),
            Rule::TargetSpeed => within(0.0, 60.0, true, "(0, 60] m/s"),
            Rule::Time => within(0.0, 1000.0, false, "[0, 1000] s"),
            Rule::Duration => within(0.0, 100.0, true, "(0, 100] s"),
            Rule::Deceleration => within(0.0, 15.0, true, "(0, 15] m/s²"),
            Rule::Offset => within(-10.0, 10.0, false, "[-10, 10] m"),
            Rule::Position => within(-1000.0, 10_000.0, false, "[-1000, 10000] m"),
            Rule::Turn => {
                let ok = match p {
                    Param::Fixed(v) => v.abs() == 1.0,
                    Param::Choice(values) => values.iter().all(|v| v.abs() == 1.0),
                    _ => false,
                };
                if ok {
                    Ok(())
                } else {
                    Err("must be 1 (left), -1 (right) or { choice = [-1, 1] }".into())
                }
            }
        }
    }
}

/// One parameter of the family with its key (its results column is `scenario_<key>`).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedParam {
    /// The key as written: `road.segments[1].radius`, `traffic[0].speed`, `ego.speed`.
    pub path: String,
    pub param: Param,
    rule: Rule,
}

type Id = usize;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Shape {
    Straight,
    Arc,
    SCurve,
}

#[derive(Debug, Clone, PartialEq)]
struct Segment {
    shape: Shape,
    length: Id,
    radius: Option<Id>,
    turn: Option<Id>,
}

#[derive(Debug, Clone, PartialEq)]
enum RoadShape {
    Segments(Vec<Segment>),
    Polyline(Vec<[f64; 2]>),
}

#[derive(Debug, Clone, PartialEq)]
enum Goal {
    Distance(Id),
    Stop { lane: usize, distance: Id },
}

#[derive(Debug, Clone, PartialEq)]
enum Behaviour {
    Constant {
        speed: Id,
    },
    Profile(Vec<(Id, Id)>),
    Brake {
        speed: Id,
        time: Id,
        deceleration: Id,
    },
    Stopped,
    CutIn {
        speed: Id,
        to_lane: usize,
        time: Id,
        duration: Id,
    },
}

#[derive(Debug, Clone, PartialEq)]
struct Actor {
    lane: usize,
    position: Id,
    length: Id,
    width: Id,
    offset: Id,
    behaviour: Behaviour,
}

/// A validated scenario family.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    pub name: String,
    pub description: String,
    /// The file as named in messages.
    pub file: String,
    /// Every parameter in draw order.
    pub params: Vec<NamedParam>,
    lanes_left: usize,
    lanes_right: usize,
    lane_width: Id,
    road: RoadShape,
    ego_lane: usize,
    ego_speed: Id,
    target_speed: Id,
    goal: Goal,
    actors: Vec<Actor>,
}

/// One drawn scenario: the validated scene, the scene file it came from (`replay` writes it as
/// `scene.json` with `serde_json::to_string`, which loads as exactly `scene`) and every
/// parameter's value in the family's order.
#[derive(Debug, Clone)]
pub struct Generated {
    pub scene: Scene,
    pub file: SceneFile,
    pub values: Vec<f64>,
}

struct Builder<'a> {
    file: &'a str,
    params: Vec<NamedParam>,
}

impl Builder<'_> {
    fn key(&self, key: &str, problem: impl Into<String>) -> ScenarioError {
        ScenarioError::Key {
            file: self.file.to_string(),
            key: key.to_string(),
            problem: problem.into(),
        }
    }

    fn param(&mut self, key: &str, v: &Value, rule: Rule) -> Result<Id, ScenarioError> {
        let param = parse_param(v).map_err(|e| self.key(key, e.0))?;
        rule.check(&param).map_err(|e| self.key(key, e.0))?;
        self.params.push(NamedParam {
            path: key.to_string(),
            param,
            rule,
        });
        Ok(self.params.len() - 1)
    }

    fn opt(&mut self, key: &str, v: Option<&Value>, default: f64, rule: Rule) -> Result<Id, ScenarioError> {
        match v {
            Some(v) => self.param(key, v, rule),
            None => self.param(key, &Value::Float(default), rule),
        }
    }

    fn need<'v>(&self, key: &str, v: Option<&'v Value>, why: &str) -> Result<&'v Value, ScenarioError> {
        v.ok_or_else(|| self.key(key, format!("missing ({why})")))
    }

    fn lane(&self, key: &str, lane: i64, lanes: usize) -> Result<usize, ScenarioError> {
        if (0..lanes as i64).contains(&lane) {
            Ok(lane as usize)
        } else {
            Err(self.key(
                key,
                format!(
                    "lane {lane} does not exist: lane ids are 0 (leftmost) to {} on this road",
                    lanes - 1
                ),
            ))
        }
    }
}

impl Family {
    /// Parses and validates a family file. `file` names it in messages.
    pub fn from_toml(text: &str, file: &str) -> Result<Family, ScenarioError> {
        let raw: FamilyFile = crate::input_text::parse_toml(text).map_err(|message| ScenarioError::Parse {
            file: file.to_string(),
            message,
        })?;
        let mut b = Builder {
            file,
            params: Vec::new(),
        };
        let (lanes_left, lanes_right, lane_width, road) = parse_road(&mut b, &raw.road)?;
        let lanes = lanes_left + lanes_right + 1;
        let ego_lane = b.lane("ego.lane", raw.ego.lane, lanes)?;
        let ego_speed = b.param("ego.speed", &raw.ego.speed, Rule::Speed)?;
        let target_speed = b.param("ego.target_speed", &raw.ego.target_speed, Rule::TargetSpeed)?;
        let goal = parse_goal(&mut b, &raw.goal, lanes)?;
        let mut actors = Vec::new();
        for (i, a) in raw.traffic.iter().enumerate() {
            actors.push(parse_actor(&mut b, a, &format!("traffic[{i}]"), lanes)?);
        }
        let stem = file.rsplit(['/', '\\']).next().unwrap_or(file);
        let family = Family {
            name: raw
                .name
                .unwrap_or_else(|| stem.strip_suffix(".toml").unwrap_or(stem).to_string()),
            description: raw.description.unwrap_or_default(),
            file: file.to_string(),
            params: b.params,
            lanes_left,
            lanes_right,
            lane_width,
            road,
            ego_lane,
            ego_speed,
            target_speed,
            goal,
            actors,
        };
        family.validate()?;
        Ok(family)
    }

    fn key_error(&self, id: Id, problem: impl Into<String>) -> ScenarioError {
        ScenarioError::Key {
            file: self.file.clone(),
            key: self.params[id].path.clone(),
            problem: problem.into(),
        }
    }

    fn support(&self, id: Id) -> (f64, f64) {
        self.params[id].param.support()
    }

    /// Checks between parameters, on everything the distributions can take.
    fn validate(&self) -> Result<(), ScenarioError> {
        let (_, w_hi) = self.support(self.lane_width);
        if let RoadShape::Segments(segments) = &self.road {
            let min_radius = (self.lanes_left.max(self.lanes_right) as f64 + 1.0) * w_hi;
            for s in segments {
                let Some(r) = s.radius else { continue };
                let (r_lo, _) = self.support(r);
                if r_lo <= min_radius {
                    return Err(self.key_error(
                        r,
                        format!(
                            "a radius of {r_lo} m is too tight for this road: it must exceed (lanes on the wider side + 1) × lane width = {min_radius} m"
                        ),
                    ));
                }
                let pieces = if s.shape == Shape::SCurve { 2.0 } else { 1.0 };
                let turn = self.support(s.length).1 / pieces / r_lo;
                if turn > std::f64::consts::PI {
                    return Err(self.key_error(
                        s.length,
                        format!(
                            "an arc this long turns by up to {:.0} deg at the smallest radius; at most 180 deg per arc",
                            turn.to_degrees()
                        ),
                    ));
                }
            }
        }
        for a in &self.actors {
            if a.lane == self.ego_lane {
                let (p_lo, p_hi) = self.support(a.position);
                let (_, len_hi) = self.support(a.length);
                if p_lo < EGO_SIZE.length && p_hi > -len_hi {
                    return Err(self.key_error(
                        a.position,
                        format!(
                            "the car can overlap the ego at its start (same lane, rear-to-rear positions [{p_lo}, {p_hi}] m; it must stay ahead of {} m or behind -{len_hi} m)",
                            EGO_SIZE.length
                        ),
                    ));
                }
            }
            if let Behaviour::Profile(points) = &a.behaviour {
                for w in points.windows(2) {
                    if self.support(w[0].0).1 > self.support(w[1].0).0 {
                        return Err(self.key_error(w[1].0, "profile times must not decrease"));
                    }
                }
            }
        }
        Ok(())
    }

    /// The family with every parameter that `axis` sets fixed at `value` (a cell of a sweep).
    pub fn with_override(&self, axis: ScenarioAxis, value: f64) -> Result<Family, ScenarioError> {
        let mut out = self.clone();
        let mut hit = false;
        for p in out.params.iter_mut().filter(|p| axis.matches(&p.path)) {
            p.param = Param::Fixed(value);
            p.rule.check(&p.param).map_err(|e| ScenarioError::Key {
                file: self.file.clone(),
                key: p.path.clone(),
                problem: format!("set by the sweep axis `{}` = {value}: {e}", axis.name()),
            })?;
            hit = true;
        }
        if !hit {
            return Err(ScenarioError::Key {
                file: self.file.clone(),
                key: axis.name().to_string(),
                problem: "the sweep sets this parameter, but the family has none of that name".into(),
            });
        }
        out.validate()?;
        Ok(out)
    }

    /// True when `axis` sets a parameter of this family.
    pub fn has_parameter(&self, axis: ScenarioAxis) -> bool {
        self.params.iter().any(|p| axis.matches(&p.path))
    }

    /// Draws a scenario: every parameter is drawn (whatever the overrides, so the draws of
    /// replicate r are the same in every cell), then `overrides` set theirs, then the scene
    /// is built and validated. `horizon_s` is the planner's longest horizon.
    pub fn generate(
        &self,
        rng: &mut ChaCha8Rng,
        overrides: &[(ScenarioAxis, f64)],
        horizon_s: f64,
    ) -> Result<Generated, ScenarioError> {
        let mut values: Vec<f64> = self.params.iter().map(|p| p.param.draw(rng)).collect();
        for &(axis, v) in overrides {
            for (i, p) in self.params.iter().enumerate() {
                if axis.matches(&p.path) {
                    values[i] = v;
                }
            }
        }
        let file = self.scene_file(&values, horizon_s);
        // Through the JSON text, so that the scene is exactly what its `scene.json` loads as
        // (the JSON reader does not round-trip every double bit for bit).
        let invalid = |problem: String| ScenarioError::Generated {
            file: self.file.clone(),
            problem,
        };
        let json = serde_json::to_string(&file).map_err(|e| invalid(e.to_string()))?;
        let scene = Scene::from_json(&json, &self.file).map_err(|e| invalid(e.to_string()))?;
        Ok(Generated { scene, file, values })
    }

    /// Lateral offset of the centre of lane `lane` from the reference line [m], left positive.
    fn lane_offset(&self, lane: usize, width: f64) -> f64 {
        (self.lanes_left as f64 - lane as f64) * width
    }

    /// The scene file of one set of parameter values.
    fn scene_file(&self, v: &[f64], horizon_s: f64) -> SceneFile {
        let w = v[self.lane_width];
        let behind = self
            .actors
            .iter()
            .map(|a| -self.support(a.position).0)
            .fold(0.0_f64, f64::max);
        let s_ego = if behind > 0.0 { behind + BEHIND_MARGIN_M } else { 0.0 };
        let mut line = match &self.road {
            RoadShape::Polyline(points) => Centerline::polyline(points),
            RoadShape::Segments(segments) => segment_line(segments, v),
        };
        let (goal_far, stop) = match &self.goal {
            Goal::Distance(d) => (v[*d], None),
            Goal::Stop { lane, distance } => (v[*distance], Some(*lane)),
        };
        let mut v_max = v[self.ego_speed].max(v[self.target_speed]);
        let mut obs = Vec::with_capacity(self.actors.len());
        for a in &self.actors {
            let (profile, lateral) = self.actor_motion(a, v, w);
            v_max = profile.iter().map(|p| p[1]).fold(v_max, f64::max);
            obs.push(ObstacleFile {
                pose_coord: Some("Frenet".into()),
                pose: [s_ego + v[a.position], self.lane_offset(a.lane, w) + v[a.offset], 0.0],
                length: v[a.length],
                width: v[a.width],
                speed_profile: profile,
                lateral,
            });
        }
        line.extend_to(s_ego + goal_far + horizon_s * v_max + ROAD_MARGIN_M);
        let d_ego = self.lane_offset(self.ego_lane, w);
        let (x, y, h) = line.offset_point(s_ego, d_ego);
        SceneFile {
            name: Some(self.name.clone()),
            s0: None,
            target_speed: v[self.target_speed],
            wp: line.waypoints(),
            lane_width: w,
            num_lanes_left: self.lanes_left as i64,
            num_lanes_right: self.lanes_right as i64,
            obs,
            pose: [x, y, h],
            vel: [v[self.ego_speed], 0.0, 0.0],
            stop_target: stop.map(|lane| StopTargetFile {
                lane: lane as i64,
                s: line.offset_arc_length(s_ego + goal_far, self.lane_offset(lane, w)),
            }),
            goal_s: match self.goal {
                Goal::Distance(_) => Some(s_ego + goal_far),
                Goal::Stop { .. } => None,
            },
        }
    }

    /// The speed table and lateral move of an actor.
    fn actor_motion(&self, a: &Actor, v: &[f64], w: f64) -> (Vec<[f64; 2]>, Option<LateralFile>) {
        match &a.behaviour {
            Behaviour::Constant { speed } => (vec![[0.0, v[*speed]]], None),
            Behaviour::Stopped => (vec![[0.0, 0.0]], None),
            Behaviour::Profile(points) => (points.iter().map(|&(t, s)| [v[t], v[s]]).collect(), None),
            Behaviour::Brake {
                speed,
                time,
                deceleration,
            } => {
                let (s, t) = (v[*speed], v[*time]);
                (vec![[0.0, s], [t, s], [t + s / v[*deceleration], 0.0]], None)
            }
            Behaviour::CutIn {
                speed,
                to_lane,
                time,
                duration,
            } => (
                vec![[0.0, v[*speed]]],
                Some(LateralFile {
                    start_time: v[*time],
                    duration: v[*duration],
                    offset: self.lane_offset(*to_lane, w) - self.lane_offset(a.lane, w),
                }),
            ),
        }
    }
}

/// The reference line of generated segments.
fn segment_line(segments: &[Segment], v: &[f64]) -> Centerline {
    let mut pieces = Vec::new();
    for s in segments {
        let length = v[s.length];
        let curvature = match (s.radius, s.turn) {
            (Some(r), Some(t)) => v[t].signum() / v[r],
            (Some(r), None) => 1.0 / v[r],
            _ => 0.0,
        };
        match s.shape {
            Shape::Straight => pieces.push(Piece::shape(length, 0.0)),
            Shape::Arc => pieces.push(Piece::shape(length, curvature)),
            Shape::SCurve => {
                pieces.push(Piece::shape(length / 2.0, curvature));
                pieces.push(Piece::shape(length / 2.0, -curvature));
            }
        }
    }
    Centerline { pieces }
}

fn parse_road(b: &mut Builder<'_>, r: &RoadFile) -> Result<(usize, usize, Id, RoadShape), ScenarioError> {
    for (key, n) in [("road.lanes_left", r.lanes_left), ("road.lanes_right", r.lanes_right)] {
        if !(0..=MAX_LANES_PER_SIDE).contains(&n) {
            return Err(b.key(key, format!("must be an integer in [0, {MAX_LANES_PER_SIDE}], got {n}")));
        }
    }
    let lane_width = b.param("road.lane_width", &r.lane_width, Rule::LaneWidth)?;
    let shape = match (&r.waypoints, r.segments.is_empty()) {
        (Some(points), true) => {
            if points.len() < 2 || points.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
                return Err(b.key("road.waypoints", "needs at least 2 finite [x, y] points"));
            }
            RoadShape::Polyline(points.clone())
        }
        (None, false) => {
            let mut segments = Vec::new();
            for (i, s) in r.segments.iter().enumerate() {
                let k = |name: &str| format!("road.segments[{i}].{name}");
                let shape = match s.shape.as_str() {
                    "straight" => Shape::Straight,
                    "arc" => Shape::Arc,
                    "s_curve" => Shape::SCurve,
                    other => {
                        return Err(b.key(
                            &k("shape"),
                            format!("unknown shape \"{other}\"; accepted: straight, arc, s_curve"),
                        ))
                    }
                };
                let length = b.param(&k("length"), &s.length, Rule::Length)?;
                let (radius, turn) = if shape == Shape::Straight {
                    if s.radius.is_some() || s.turn.is_some() {
                        return Err(b.key(&k("radius"), "a straight has no radius or turn"));
                    }
                    (None, None)
                } else {
                    let radius = b.need(&k("radius"), s.radius.as_ref(), "arcs and S-curves need a radius")?;
                    let radius = b.param(&k("radius"), radius, Rule::Radius)?;
                    let turn = b.opt(&k("turn"), s.turn.as_ref(), 1.0, Rule::Turn)?;
                    (Some(radius), Some(turn))
                };
                segments.push(Segment {
                    shape,
                    length,
                    radius,
                    turn,
                });
            }
            RoadShape::Segments(segments)
        }
        _ => return Err(b.key("road", "give either `segments` or `waypoints` (exactly one)")),
    };
    Ok((r.lanes_left as usize, r.lanes_right as usize, lane_width, shape))
}

fn parse_goal(b: &mut Builder<'_>, g: &GoalFile, lanes: usize) -> Result<Goal, ScenarioError> {
    match (&g.distance, g.stop_lane, &g.stop_distance) {
        (Some(d), None, None) => Ok(Goal::Distance(b.param("goal.distance", d, Rule::Length)?)),
        (None, Some(lane), Some(d)) => {
            let lane = b.lane("goal.stop_lane", lane, lanes)?;
            Ok(Goal::Stop {
                lane,
                distance: b.param("goal.stop_distance", d, Rule::Length)?,
            })
        }
        _ => Err(b.key(
            "goal",
            "give either `distance` (reach it) or `stop_lane` and `stop_distance` (stop there)",
        )),
    }
}

fn parse_actor(b: &mut Builder<'_>, a: &ActorFile, key: &str, lanes: usize) -> Result<Actor, ScenarioError> {
    let k = |name: &str| format!("{key}.{name}");
    let lane = b.lane(&k("lane"), a.lane, lanes)?;
    let position = b.param(&k("position"), &a.position, Rule::Position)?;
    let length = b.opt(&k("length"), a.length.as_ref(), DEFAULT_CAR.0, Rule::Length)?;
    let width = b.opt(&k("width"), a.width.as_ref(), DEFAULT_CAR.1, Rule::Length)?;
    let offset = b.opt(&k("offset"), a.offset.as_ref(), 0.0, Rule::Offset)?;
    let speed = |b: &mut Builder<'_>| {
        let v = b.need(&k("speed"), a.speed.as_ref(), "this behaviour needs a speed")?;
        b.param(&k("speed"), v, Rule::Speed)
    };
    let behaviour = match a.behaviour.as_str() {
        "constant" => Behaviour::Constant { speed: speed(b)? },
        "stopped" => Behaviour::Stopped,
        "profile" => {
            let points = a
                .profile
                .as_ref()
                .filter(|p| !p.is_empty())
                .ok_or_else(|| b.key(&k("profile"), "missing or empty: give [[t, v], ...] pairs (s, m/s)"))?;
            let mut out = Vec::new();
            for (i, [t, v]) in points.iter().enumerate() {
                let t = b.param(&format!("{key}.profile[{i}].t"), t, Rule::Time)?;
                let v = b.param(&format!("{key}.profile[{i}].speed"), v, Rule::Speed)?;
                out.push((t, v));
            }
            Behaviour::Profile(out)
        }
        "brake" => {
            let speed = speed(b)?;
            let t = b.need(
                &k("brake_time"),
                a.brake_time.as_ref(),
                "when the car starts braking [s]",
            )?;
            let time = b.param(&k("brake_time"), t, Rule::Time)?;
            let d = b.need(&k("deceleration"), a.deceleration.as_ref(), "how hard it brakes [m/s²]")?;
            let deceleration = b.param(&k("deceleration"), d, Rule::Deceleration)?;
            Behaviour::Brake {
                speed,
                time,
                deceleration,
            }
        }
        "cut_in" => {
            let speed = speed(b)?;
            let to = a
                .to_lane
                .ok_or_else(|| b.key(&k("to_lane"), "missing (the lane the car cuts into)"))?;
            let to_lane = b.lane(&k("to_lane"), to, lanes)?;
            if to_lane.abs_diff(lane) != 1 {
                return Err(b.key(
                    &k("to_lane"),
                    format!("a cut-in goes into an adjacent lane: {to_lane} is not next to lane {lane}"),
                ));
            }
            let t = b.need(
                &k("cut_in_time"),
                a.cut_in_time.as_ref(),
                "when the lane change starts [s]",
            )?;
            let time = b.param(&k("cut_in_time"), t, Rule::Time)?;
            let d = b.need(
                &k("cut_in_duration"),
                a.cut_in_duration.as_ref(),
                "how long it takes [s]",
            )?;
            let duration = b.param(&k("cut_in_duration"), d, Rule::Duration)?;
            Behaviour::CutIn {
                speed,
                to_lane,
                time,
                duration,
            }
        }
        other => {
            return Err(b.key(
                &k("behaviour"),
                format!("unknown behaviour \"{other}\"; accepted: constant, profile, brake, stopped, cut_in"),
            ))
        }
    };
    Ok(Actor {
        lane,
        position,
        length,
        width,
        offset,
        behaviour,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::scenario_rng;

    fn bundled() -> Vec<Family> {
        let dir = format!("{}/sweeps/scenarios", env!("CARGO_MANIFEST_DIR"));
        let mut out = Vec::new();
        for entry in std::fs::read_dir(&dir).expect("sweeps/scenarios") {
            let path = entry.expect("entry").path();
            let text = std::fs::read_to_string(&path).expect("read");
            out.push(Family::from_toml(&text, &path.display().to_string()).expect("bundled family parses"));
        }
        assert!(out.len() >= 5);
        out
    }

    #[test]
    fn bundled_families_generate_valid_scenes_whose_roads_run_on_past_the_goal() {
        for f in bundled() {
            assert!(!f.description.is_empty(), "{}", f.name);
            for r in 0..40 {
                let g = f.generate(&mut scenario_rng(1, r, 0), &[], 5.0).expect("valid scene");
                let length: f64 = g
                    .scene
                    .waypoints
                    .windows(2)
                    .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                    .sum();
                let far = g.scene.goal_s.or(g.scene.stop_target.map(|t| t.s_m)).expect("a goal");
                assert!(
                    length > far + 5.0 * g.scene.target_speed,
                    "{}: road {length} m, goal {far} m",
                    f.name
                );
                assert_eq!(g.values.len(), f.params.len());
            }
        }
    }

    #[test]
    fn the_same_stream_gives_the_same_scene_and_overrides_keep_the_other_draws() {
        let f = bundled()
            .into_iter()
            .find(|f| f.name == "highway_curve")
            .expect("highway_curve");
        let a = f.generate(&mut scenario_rng(7, 3, 0), &[], 5.0).expect("scene");
        let b = f.generate(&mut scenario_rng(7, 3, 0), &[], 5.0).expect("scene");
        assert_eq!(a.scene, b.scene);
        let c = f.generate(&mut scenario_rng(7, 4, 0), &[], 5.0).expect("scene");
        assert_ne!(a.scene, c.scene, "another replicate, another scenario");
        let radius = ScenarioAxis::from_name("road.radius").expect("axis");
        let d = f
            .generate(&mut scenario_rng(7, 3, 0), &[(radius, 800.0)], 5.0)
            .expect("scene");
        for (i, p) in f.params.iter().enumerate() {
            if p.path.ends_with("radius") {
                assert_eq!(d.values[i], 800.0);
            } else {
                assert_eq!(d.values[i], a.values[i], "{}", p.path);
            }
        }
        let json = serde_json::to_string(&a.file).expect("json");
        assert_eq!(
            Scene::from_json(&json, "scene.json").expect("scene.json loads"),
            a.scene
        );
    }

    #[test]
    fn bad_family_files_name_the_file_and_key() {
        let base = std::fs::read_to_string(format!("{}/sweeps/scenarios/cut_in.toml", env!("CARGO_MANIFEST_DIR")))
            .expect("cut_in");
        let cases = [
            (
                "radius = { uniform = [600, 1500] }",
                "radius = 2",
                "road.segments[1].radius",
            ),
            ("length = 150", "length = -5", "road.segments[0].length"),
            ("speed = { uniform = [14, 19] }", "speed = -3", "traffic[0].speed"),
            (
                "cut_in_duration = { uniform = [2.5, 4] }",
                "cut_in_duration = { normal = [3, -1], clip = [1, 5] }",
                "traffic[0].cut_in_duration",
            ),
            (
                "turn = { choice = [-1, 1] }",
                "turn = { choice = [] }",
                "road.segments[1].turn",
            ),
            ("to_lane = 1", "to_lane = 2", "traffic[0].to_lane"),
        ];
        for (from, to, key) in cases {
            assert!(base.contains(from), "{from}");
            let text = base.replacen(from, to, 1);
            let e = Family::from_toml(&text, "scenarios/x.toml").expect_err(to).to_string();
            assert!(e.contains("scenarios/x.toml") && e.contains(key), "{to}: {e}");
        }
        // The overlap case: a car in the ego's lane at its start.
        let overlap = base
            .replacen(
                "lane = 0\nposition = { uniform = [32, 50] }",
                "lane = 1\nposition = { uniform = [0, 25] }",
                1,
            )
            .replacen("to_lane = 1", "to_lane = 0", 1);
        let e = Family::from_toml(&overlap, "x.toml").expect_err("overlap").to_string();
        assert!(e.contains("traffic[0].position") && e.contains("overlap"), "{e}");
    }
}
