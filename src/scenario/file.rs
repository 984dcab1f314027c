//! The scenario-family file as written (serde at the boundary; parameters stay TOML values
//! until `family.rs` reads them with their key names).

use serde::Deserialize;
use toml::Value;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilyFile {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
    pub road: RoadFile,
    pub ego: EgoFile,
    pub goal: GoalFile,
    #[serde(default)]
    pub traffic: Vec<ActorFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadFile {
    #[serde(default)]
    pub lanes_left: i64,
    #[serde(default)]
    pub lanes_right: i64,
    pub lane_width: Value,
    #[serde(default)]
    pub segments: Vec<SegmentFile>,
    /// A fixed reference polyline instead of segments (the published scenes' roads).
    #[serde(default)]
    pub waypoints: Option<Vec<[f64; 2]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentFile {
    pub shape: String,
    pub length: Value,
    #[serde(default)]
    pub radius: Option<Value>,
    #[serde(default)]
    pub turn: Option<Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgoFile {
    pub lane: i64,
    pub speed: Value,
    pub target_speed: Value,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalFile {
    #[serde(default)]
    pub distance: Option<Value>,
    #[serde(default)]
    pub stop_lane: Option<i64>,
    #[serde(default)]
    pub stop_distance: Option<Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorFile {
    pub lane: i64,
    pub position: Value,
    #[serde(default)]
    pub length: Option<Value>,
    #[serde(default)]
    pub width: Option<Value>,
    #[serde(default)]
    pub offset: Option<Value>,
    pub behaviour: String,
    #[serde(default)]
    pub speed: Option<Value>,
    #[serde(default)]
    pub profile: Option<Vec<[Value; 2]>>,
    #[serde(default)]
    pub brake_time: Option<Value>,
    #[serde(default)]
    pub deceleration: Option<Value>,
    #[serde(default)]
    pub to_lane: Option<i64>,
    #[serde(default)]
    pub cut_in_time: Option<Value>,
    #[serde(default)]
    pub cut_in_duration: Option<Value>,
}
