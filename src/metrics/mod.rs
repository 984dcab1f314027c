//! Per-episode metrics (engine.md §3): outcome and timing, road departure, lane changes and
//! divider crossings, gaps to obstacles, and statistics of the pose-change error ε (this file);
//! the Lyapunov quantities and the held-out check are in [`lyapunov`].

use crate::episode::{Episode, FrameRecord, Outcome};
use crate::failure::FailureRule;
use crate::geometry::Pose2;

mod lyapunov;

pub use lyapunov::{held_out_check, lyapunov, quantile_sorted, HeldOutCheck, Lyapunov, LyapunovKind, LyapunovSettings};

/// Mean, standard deviation (population) and largest absolute value of a series.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SeriesStats {
    pub mean: f64,
    pub std: f64,
    pub max_abs: f64,
}

impl SeriesStats {
    /// Statistics of `values` (all zero for an empty series). Summed in order: deterministic.
    pub fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let n = values.clone().count();
        if n == 0 {
            return SeriesStats::default();
        }
        let mean = values.clone().sum::<f64>() / n as f64;
        let var = values.clone().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n as f64;
        let max_abs = values.map(f64::abs).fold(0.0, f64::max);
        SeriesStats {
            mean,
            std: var.sqrt(),
            max_abs,
        }
    }
}

/// The metrics of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeMetrics {
    pub outcome: Outcome,
    pub frames: usize,
    /// [s]
    pub end_time: f64,
    pub first_collision_time: Option<f64>,
    pub first_off_road_time: Option<f64>,
    /// Deepest excursion of an ego corner beyond the outermost road edge [m].
    pub max_off_road_m: f64,
    /// Smallest true box gap to any obstacle over the episode [m] (∞ without obstacles).
    pub min_gap_m: f64,
    /// Changes of the selected lane.
    pub lane_changes: usize,
    /// Crossings of a lane divider by the rear centre while the selected lane stayed the same.
    pub divider_crossings_same_lane: usize,
    /// Lane departures as a lane-departure warning counts them (issue 12 item 7): runs of
    /// consecutive frames at which a box corner is past the selected lane's boundary while no
    /// lane change is under way (`FrameRecord::lane_change_under_way`).
    pub lane_departures: usize,
    /// Deepest box corner past the selected lane's boundary during a lane departure [m].
    pub lane_departure_max_m: f64,
    /// Time of the first lane departure [s].
    pub first_lane_departure_time: Option<f64>,
    /// Time spent in lane departures [s] (each flagged frame until the next frame).
    pub lane_departure_time_s: f64,
    /// ε statistics over the steps into frames 1.. (x, y [m]; yaw [rad]).
    pub eps_x: SeriesStats,
    pub eps_y: SeriesStats,
    pub eps_yaw: SeriesStats,
    /// max_k ‖(ε_x, ε_y, ℓ·ε_yaw)‖ with ℓ = `heading_scale_m_per_rad`.
    pub eps_norm_max: f64,
    /// Heading length scale ℓ used in norms [m/rad].
    pub heading_scale_m_per_rad: f64,
}

impl EpisodeMetrics {
    /// The metrics of an episode that could not run (outcome `error`, everything else empty).
    pub fn error() -> Self {
        EpisodeMetrics {
            outcome: Outcome::Error,
            frames: 0,
            end_time: 0.0,
            first_collision_time: None,
            first_off_road_time: None,
            max_off_road_m: 0.0,
            min_gap_m: f64::INFINITY,
            lane_changes: 0,
            divider_crossings_same_lane: 0,
            lane_departures: 0,
            lane_departure_max_m: 0.0,
            first_lane_departure_time: None,
            lane_departure_time_s: 0.0,
            eps_x: SeriesStats::default(),
            eps_y: SeriesStats::default(),
            eps_yaw: SeriesStats::default(),
            eps_norm_max: 0.0,
            heading_scale_m_per_rad: DEFAULT_HEADING_SCALE,
        }
    }
}

impl EpisodeMetrics {
    /// Whether the episode is a failure under `rule` (the one definition, [`FailureRule::is_failure`]).
    pub fn is_failure(&self, rule: &FailureRule) -> bool {
        rule.is_failure(self.outcome, self.lane_departures)
    }
}

/// The lane departures of an episode: (count, deepest [m], first time [s], total time [s]).
fn lane_departures(recs: &[FrameRecord], end_time: f64) -> (usize, f64, Option<f64>, f64) {
    let departs = |r: &FrameRecord| r.lane_departure_m > 0.0 && !r.lane_change_under_way;
    let (mut count, mut deepest, mut first, mut total) = (0, 0.0f64, None, 0.0);
    for (k, r) in recs.iter().enumerate() {
        if !departs(r) {
            continue;
        }
        if k == 0 || !departs(&recs[k - 1]) {
            count += 1;
        }
        deepest = deepest.max(r.lane_departure_m);
        first.get_or_insert(r.t);
        total += recs.get(k + 1).map_or(end_time, |n| n.t) - r.t;
    }
    (count, deepest, first, total)
}

/// Heading length scale ℓ used by default [m/rad] (planner-spec 10.2).
pub const DEFAULT_HEADING_SCALE: f64 = 1.0;

/// ‖(x, y, ℓ·θ)‖.
pub fn pose_norm(p: &Pose2, heading_scale: f64) -> f64 {
    (p.x * p.x + p.y * p.y + (heading_scale * p.yaw).powi(2)).sqrt()
}

/// Computes the metrics of an episode. `lane_width` [m] and `left_edge_offset_m` (offset of the
/// outermost left road edge from the reference line) locate the lane dividers.
pub fn episode_metrics(ep: &Episode, lane_width: f64, left_edge_offset_m: f64, lanes: usize) -> EpisodeMetrics {
    let recs = &ep.records;
    let steps = || recs.iter().skip(1).map(|r| r.eps);
    let divider_index = |d: f64| -> i64 {
        // 0 left of the first divider, 1 between the first and second, ... (clamped to the road).
        (((left_edge_offset_m - d) / lane_width).floor() as i64).clamp(0, lanes as i64 - 1)
    };
    let mut lane_changes = 0;
    let mut crossings = 0;
    for w in recs.windows(2) {
        if w[1].lane_id != w[0].lane_id {
            lane_changes += 1;
        } else if divider_index(w[1].d_ref) != divider_index(w[0].d_ref) {
            crossings += 1;
        }
    }
    let (lane_departures, lane_departure_max_m, first_lane_departure_time, lane_departure_time_s) =
        lane_departures(recs, ep.end_time);
    EpisodeMetrics {
        outcome: ep.outcome,
        frames: ep.frames,
        end_time: ep.end_time,
        first_collision_time: ep.first_collision_time,
        first_off_road_time: ep.first_off_road_time,
        max_off_road_m: recs.iter().map(|r| r.off_road_m).fold(0.0, f64::max),
        min_gap_m: recs.iter().map(|r| r.min_gap).fold(f64::INFINITY, f64::min),
        lane_changes,
        divider_crossings_same_lane: crossings,
        lane_departures,
        lane_departure_max_m,
        first_lane_departure_time,
        lane_departure_time_s,
        eps_x: SeriesStats::of(steps().map(|e| e.x)),
        eps_y: SeriesStats::of(steps().map(|e| e.y)),
        eps_yaw: SeriesStats::of(steps().map(|e| e.yaw)),
        eps_norm_max: steps()
            .map(|e| pose_norm(&e, DEFAULT_HEADING_SCALE))
            .fold(0.0, f64::max),
        heading_scale_m_per_rad: DEFAULT_HEADING_SCALE,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_stats() {
        let s = SeriesStats::of([1.0, -3.0, 2.0].into_iter());
        assert_eq!(s.mean, 0.0);
        assert!((s.std - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.max_abs, 3.0);
        assert_eq!(SeriesStats::of(std::iter::empty()), SeriesStats::default());
    }
}
