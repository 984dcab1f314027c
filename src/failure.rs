//! What counts as a failure (issue 12 item 8): the one definition, settable by the `[failure]`
//! table of sweep and spec files, and used by episodes (the road-departure test), the episode
//! table's `failure` column, cell statistics, `compare`, `trend`, validation and reports.
//!
//! ```toml
//! [failure]
//! off_road_tolerance_m = 0.0        # road departure: deeper than this beyond the outer edge [m]
//! off_road_point = "box_corner"     # which point is tested: "box_corner" or "rear_centre"
//! lane_departure = false            # a lane departure (see metrics) is a failure
//! road_end = false                  # running out of paths at the end of the road is a failure
//! infeasible_scenario = false       # a scenario whose noise-free control fails is a failure
//! ```
//!
//! The defaults are the rule before the table existed: collision, road departure of any box
//! corner, no feasible path and a degenerate plan fail; nothing else does.

/// How an episode ended (engine.md §3), in priority order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Outcome {
    Collision,
    OffRoad,
    PlannerStarved,
    /// The selected path's next state is undefined (0/0): a following path with a single
    /// sample after its start, which the published planner accepts once every other path
    /// collides (issue 10). A planner failure, counted as a failure; the `clean` profile's
    /// `guard_short_horizons` switch removes it.
    DegeneratePlan,
    Goal,
    Completed,
    /// Non-finite state or a panic: recorded, never lost.
    Error,
    /// Ran out of feasible paths (or into a degenerate plan) because of the end of the road:
    /// see `episode::ran_out_at_road_end`. Not a failure unless `[failure] road_end = true` (issue 12).
    RoadEnd,
}

impl Outcome {
    /// Every outcome, in the order of the count columns (`road_end`, added later, last).
    pub const ALL: [Outcome; 8] = [
        Outcome::Collision,
        Outcome::OffRoad,
        Outcome::PlannerStarved,
        Outcome::DegeneratePlan,
        Outcome::Goal,
        Outcome::Completed,
        Outcome::Error,
        Outcome::RoadEnd,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Outcome::Collision => "collision",
            Outcome::OffRoad => "off_road",
            Outcome::PlannerStarved => "planner_starved",
            Outcome::DegeneratePlan => "degenerate_plan",
            Outcome::Goal => "goal",
            Outcome::Completed => "completed",
            Outcome::Error => "error",
            Outcome::RoadEnd => "road_end",
        }
    }

    /// Whether the outcome is a failure under `rule`: collision, off-road, planner-starved and
    /// a degenerate plan always; `road_end` when the rule says so. The one definition of
    /// failure, with [`FailureRule::is_failure`] (which adds lane departures): episodes,
    /// statistics and reports all call these.
    pub fn is_failure(self, rule: &FailureRule) -> bool {
        match self {
            Outcome::Collision | Outcome::OffRoad | Outcome::PlannerStarved | Outcome::DegeneratePlan => true,
            Outcome::RoadEnd => rule.road_end,
            Outcome::Goal | Outcome::Completed | Outcome::Error => false,
        }
    }
}

/// Which point of the ego is tested against the outermost road edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OffRoadPoint {
    /// The deepest of the four corners of the ego box (the default).
    BoxCorner,
    /// The centre of the rear edge (the pose point).
    RearCentre,
}

impl OffRoadPoint {
    pub const ALL: [OffRoadPoint; 2] = [OffRoadPoint::BoxCorner, OffRoadPoint::RearCentre];

    pub fn name(self) -> &'static str {
        match self {
            OffRoadPoint::BoxCorner => "box_corner",
            OffRoadPoint::RearCentre => "rear_centre",
        }
    }
}

/// The road-departure test of the episode's truth monitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffRoadRule {
    /// The tested point departs the road when it lies deeper than this beyond the outermost
    /// road edge [m] (0: any distance beyond it).
    pub tolerance_m: f64,
    pub point: OffRoadPoint,
}

impl Default for OffRoadRule {
    fn default() -> Self {
        OffRoadRule {
            tolerance_m: 0.0,
            point: OffRoadPoint::BoxCorner,
        }
    }
}

impl OffRoadRule {
    /// Whether the ego departs the road, from the depths beyond the outermost edge of its deepest
    /// box corner and of its rear centre [m].
    pub fn departs(&self, corner_depth_m: f64, rear_centre_depth_m: f64) -> bool {
        let depth = match self.point {
            OffRoadPoint::BoxCorner => corner_depth_m,
            OffRoadPoint::RearCentre => rear_centre_depth_m,
        };
        depth > self.tolerance_m
    }
}

/// Largest accepted road-departure tolerance [m] (a lane and a half).
pub const MAX_OFF_ROAD_TOLERANCE_M: f64 = 6.0;

/// What counts as a failure. `Default` is the rule before the `[failure]` table existed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FailureRule {
    pub off_road: OffRoadRule,
    /// A lane departure (a box corner past the selected lane's boundary while no lane change
    /// is under way, `metrics::EpisodeMetrics::lane_departures`) is a failure.
    pub lane_departure: bool,
    /// An episode that ends [`Outcome::RoadEnd`] is a failure.
    pub road_end: bool,
    /// A scenario whose paired noise-free control fails counts as a failure in every cell
    /// (read by `scenario_runs::ControlTally`: on, a replicate whose control failed counts as a
    /// failure of the sensor-attributable rate; off, it is scored `infeasible_scenario` and left out).
    pub infeasible_scenario: bool,
}

/// A bad key or value of a `[failure]` table; the caller names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("key `failure.{key}`: {problem}")]
pub struct FailureKeyError {
    pub key: String,
    pub problem: String,
}

/// Bad input: a `[failure]` table.
impl crate::error::Classify for FailureKeyError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// The keys of the `[failure]` table.
pub const FAILURE_KEYS: [&str; 5] = [
    "off_road_tolerance_m",
    "off_road_point",
    "lane_departure",
    "road_end",
    "infeasible_scenario",
];

impl FailureRule {
    /// Whether an episode that ended in `outcome`, with `lane_departures` lane departures,
    /// is a failure under this rule. An episode that could not run (`error`) is never a
    /// failure here (validation counts it against the requirement on its own).
    pub fn is_failure(&self, outcome: Outcome, lane_departures: usize) -> bool {
        outcome.is_failure(self) || (self.lane_departure && lane_departures > 0 && outcome != Outcome::Error)
    }

    /// The rule of a sweep or spec file's `[failure]` table (`None`: no table, the defaults).
    pub fn from_toml(table: Option<&toml::Value>) -> Result<FailureRule, FailureKeyError> {
        let mut rule = FailureRule::default();
        let Some(value) = table else {
            return Ok(rule);
        };
        let err = |key: &str, problem: String| FailureKeyError {
            key: key.to_string(),
            problem,
        };
        let table = value
            .as_table()
            .ok_or_else(|| err("", "must be a table ([failure])".into()))?;
        for (key, v) in table {
            let boolean = || {
                v.as_bool()
                    .ok_or_else(|| err(key, format!("must be true or false, got {v}")))
            };
            match key.as_str() {
                "off_road_tolerance_m" => {
                    let t = v
                        .as_float()
                        .or_else(|| v.as_integer().map(|i| i as f64))
                        .ok_or_else(|| err(key, format!("must be a number of metres, got {v}")))?;
                    if !(0.0..=MAX_OFF_ROAD_TOLERANCE_M).contains(&t) {
                        return Err(err(
                            key,
                            format!("must be in [0, {MAX_OFF_ROAD_TOLERANCE_M}] m, got {t}"),
                        ));
                    }
                    rule.off_road.tolerance_m = t;
                }
                "off_road_point" => {
                    let accepted: Vec<&str> = OffRoadPoint::ALL.iter().map(|p| p.name()).collect();
                    let name = v.as_str().unwrap_or_default();
                    rule.off_road.point = OffRoadPoint::ALL
                        .into_iter()
                        .find(|p| p.name() == name)
                        .ok_or_else(|| err(key, format!("got {v}; accepted: {}", accepted.join(", "))))?;
                }
                "lane_departure" => rule.lane_departure = boolean()?,
                "road_end" => rule.road_end = boolean()?,
                "infeasible_scenario" => rule.infeasible_scenario = boolean()?,
                _ => return Err(err(key, format!("unknown key; accepted: {}", FAILURE_KEYS.join(", ")))),
            }
        }
        Ok(rule)
    }

    /// The rule as recorded in manifests and reports.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "off_road_tolerance_m": self.off_road.tolerance_m,
            "off_road_point": self.off_road.point.name(),
            "lane_departure": self.lane_departure,
            "road_end": self.road_end,
            "infeasible_scenario": self.infeasible_scenario,
        })
    }

    /// The rule as the contents of a `[failure]` table that [`FailureRule::from_toml`] reads
    /// back unchanged.
    pub fn to_table(&self) -> toml::Table {
        let mut t = toml::Table::new();
        t.insert("off_road_tolerance_m".into(), self.off_road.tolerance_m.into());
        t.insert("off_road_point".into(), self.off_road.point.name().into());
        t.insert("lane_departure".into(), self.lane_departure.into());
        t.insert("road_end".into(), self.road_end.into());
        t.insert("infeasible_scenario".into(), self.infeasible_scenario.into());
        t
    }

    /// One sentence for reports: what fails under this rule.
    pub fn describe(&self) -> String {
        let point = match self.off_road.point {
            OffRoadPoint::BoxCorner => "a box corner",
            OffRoadPoint::RearCentre => "the rear centre",
        };
        let mut fails = vec![
            "collision".to_string(),
            format!(
                "road departure ({point} more than {} m beyond the outermost road edge)",
                self.off_road.tolerance_m
            ),
            "no feasible path (planner_starved)".to_string(),
            "degenerate plan".to_string(),
        ];
        let mut not = Vec::new();
        for (on, what) in [
            (self.road_end, "running out of paths at the end of the road (road_end)"),
            (self.lane_departure, "lane departure"),
            (self.infeasible_scenario, "infeasible scenario"),
        ] {
            if on {
                fails.push(what.to_string());
            } else {
                not.push(what);
            }
        }
        let mut s = format!("Failure = {}.", fails.join(", "));
        if !not.is_empty() {
            s.push_str(&format!(" Not failures: {}.", not.join(", ")));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<FailureRule, FailureKeyError> {
        let doc: toml::Table = toml::from_str(text).expect("toml");
        FailureRule::from_toml(doc.get("failure"))
    }

    #[test]
    fn defaults_are_the_old_rule() {
        let rule = parse("").expect("no table");
        assert_eq!(rule, FailureRule::default());
        for o in Outcome::ALL {
            let old = matches!(
                o,
                Outcome::Collision | Outcome::OffRoad | Outcome::PlannerStarved | Outcome::DegeneratePlan
            );
            assert_eq!(rule.is_failure(o, 3), old, "{o:?}");
        }
        assert!(rule.off_road.departs(1e-9, 0.0) && !rule.off_road.departs(0.0, 5.0));
    }

    #[test]
    fn settings_switch_what_fails_issue12() {
        let rule = parse(
            "[failure]\noff_road_tolerance_m = 0.5\noff_road_point = \"rear_centre\"\nlane_departure = true\nroad_end = true\ninfeasible_scenario = true\n",
        )
        .expect("valid");
        assert!(rule.is_failure(Outcome::RoadEnd, 0));
        assert!(rule.is_failure(Outcome::Goal, 1) && !rule.is_failure(Outcome::Goal, 0));
        assert!(!rule.is_failure(Outcome::Error, 1));
        assert!(rule.infeasible_scenario);
        assert!(!rule.off_road.departs(3.0, 0.5) && rule.off_road.departs(0.0, 0.51));
        assert!(rule.describe().contains("lane departure"));
        let table = toml::Value::Table(rule.to_table());
        assert_eq!(FailureRule::from_toml(Some(&table)), Ok(rule), "round trip");
    }

    #[test]
    fn bad_values_name_the_key() {
        for (text, key, needle) in [
            ("off_road_tolerance_m = -1", "off_road_tolerance_m", "[0, 6]"),
            ("off_road_tolerance_m = \"x\"", "off_road_tolerance_m", "metres"),
            (
                "off_road_point = \"wheel\"",
                "off_road_point",
                "box_corner, rear_centre",
            ),
            ("road_end = 1", "road_end", "true or false"),
            ("crash = true", "crash", "accepted"),
        ] {
            let e = parse(&format!("[failure]\n{text}\n")).unwrap_err();
            assert_eq!(e.key, key);
            assert!(
                e.to_string().contains(&format!("failure.{key}")) && e.problem.contains(needle),
                "{e}"
            );
        }
    }
}
