//! Scenario families (issue 12): parametric scenes whose parameters are fixed values or
//! distributions, drawn per replicate from their own ChaCha stream and generated as a concrete
//! scene file that the published loader validates (`Scene::from_file`). Sans-IO: TOML text in,
//! `Scene` out.
//!
//! A family file (`sweeps/scenarios/*.toml`) has a road (straight / arc / S-curve segments, or
//! a fixed waypoint polyline; lanes left and right of the reference lane; lane width), an ego
//! (start lane, start speed, target speed), traffic actors (lane, position ahead of the ego,
//! size, behaviour: constant speed, speed profile, brake to a stop, stopped, cut-in from the
//! adjacent lane) and a goal (reach a distance, or stop in a lane at a distance). Lane ids
//! count from the leftmost lane (0), as the scene file's `stop_target` does.
//!
//! Every generated road runs on beyond the goal by more than the planner's reach (its horizon
//! times the fastest speed in the scene, plus [`ROAD_MARGIN_M`]), so traffic is predicted on
//! the road wherever the planner can see it.

mod family;
mod file;
mod param;
mod road;

pub use family::{Family, Generated};
pub use param::Param;
pub use road::{Centerline, Piece};

use rand_chacha::ChaCha8Rng;

/// Road beyond the goal on top of the planner's reach [m].
pub const ROAD_MARGIN_M: f64 = 50.0;
/// Arc length of road behind the ego when traffic starts behind it [m].
pub const BEHIND_MARGIN_M: f64 = 10.0;

/// Errors in a scenario-family file. Each names the file and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("scenario file {file}: {message}")]
    Parse { file: String, message: String },
    #[error("scenario file {file}: key `{key}`: {problem}")]
    Key { file: String, key: String, problem: String },
    /// A drawn scene that the scene loader refused (a family whose ranges allow a bad scene).
    #[error("scenario file {file}: the generated scene is invalid: {problem}")]
    Generated { file: String, problem: String },
}

/// Bad input: a scenario-family file (a drawn scene the loader refuses is the family's ranges' fault).
impl crate::error::Classify for ScenarioError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// The generator of the scenario of (master seed, replicate) for the family at `index` in a
/// sweep's `scenes` list: ChaCha stream 2^32 + index of the replicate's key, so the sensor
/// streams are untouched and replicate r draws the same scenario in every cell.
pub fn scenario_rng(master_seed: u64, replicate: u64, index: usize) -> ChaCha8Rng {
    crate::sensors::replicate_rng(master_seed, replicate, (1u64 << 32) + index as u64)
}

/// A scene parameter that a sweep can set per cell (a dotted axis key): it overrides every
/// parameter of that section with that name (e.g. `road.radius` sets the radius of every arc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ScenarioAxis(u8);

/// (key, unit, title) of every scenario axis.
const AXES: &[(&str, &str, &str)] = &[
    ("road.radius", "m", "curve radius R [m]"),
    ("road.length", "m", "segment length [m]"),
    ("road.lane_width", "m", "lane width [m]"),
    ("ego.speed", "m/s", "ego start speed [m/s]"),
    ("ego.target_speed", "m/s", "ego target speed [m/s]"),
    ("goal.distance", "m", "goal distance [m]"),
    ("goal.stop_distance", "m", "stop distance [m]"),
    ("traffic.position", "m", "traffic start position [m]"),
    ("traffic.speed", "m/s", "traffic speed [m/s]"),
    ("traffic.brake_time", "s", "traffic brake time [s]"),
    ("traffic.deceleration", "m/s²", "traffic deceleration [m/s²]"),
    ("traffic.cut_in_time", "s", "cut-in start time [s]"),
    ("traffic.cut_in_duration", "s", "cut-in duration [s]"),
    ("traffic.offset", "m", "traffic lateral offset [m]"),
];

impl ScenarioAxis {
    /// Every scenario axis.
    pub fn all() -> impl Iterator<Item = ScenarioAxis> {
        (0..AXES.len() as u8).map(ScenarioAxis)
    }

    /// The axis of a dotted key (`road.radius`).
    pub fn from_name(name: &str) -> Option<ScenarioAxis> {
        Self::all().find(|a| a.name() == name)
    }

    /// The dotted key in sweep files and the column name in outputs.
    pub fn name(self) -> &'static str {
        AXES[self.0 as usize].0
    }

    pub fn unit(self) -> &'static str {
        AXES[self.0 as usize].1
    }

    /// Axis title for figures.
    pub fn title(self) -> &'static str {
        AXES[self.0 as usize].2
    }

    /// True when the parameter path (`road.segments[1].radius`) is one this axis sets.
    pub fn matches(self, path: &str) -> bool {
        let (section, leaf) = self.name().split_once('.').unwrap_or((self.name(), ""));
        let path_section = path.split(['.', '[']).next().unwrap_or("");
        let path_leaf = path.rsplit('.').next().unwrap_or("");
        path_section == section && path_leaf == leaf
    }
}

/// The results column of a parameter path: `scenario_` and the path with every run of
/// non-alphanumeric characters as one `_` (`road.segments[1].radius` → `scenario_road_segments_1_radius`).
pub fn column_name(path: &str) -> String {
    let mut out = String::from("scenario_");
    let mut gap = false;
    for c in path.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            if gap && !out.ends_with('_') {
                out.push('_');
            }
            out.push(c);
            gap = false;
        } else {
            gap = true;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_match_their_section_and_leaf() {
        let r = ScenarioAxis::from_name("road.radius").expect("axis");
        assert!(r.matches("road.segments[1].radius"));
        assert!(!r.matches("road.segments[1].length"));
        let v = ScenarioAxis::from_name("traffic.speed").expect("axis");
        assert!(v.matches("traffic[0].speed") && !v.matches("ego.speed"));
        assert_eq!(
            column_name("road.segments[1].radius"),
            "scenario_road_segments_1_radius"
        );
        assert_eq!(column_name("ego.target_speed"), "scenario_ego_target_speed");
    }
}
