//! The truth monitors of one frame (engine.md §3): collision, gaps, road departure, NaN
//! predictions, the box corners' offsets shared with lane departure.

use crate::failure::{OffRoadPoint, OffRoadRule};
use crate::geometry::{OrientedBox, Pose2, EGO_SIZE};
use crate::road::Road;
use crate::scene::Obstacle;

/// The truth monitors of one frame (engine.md §3).
pub(super) struct Monitor {
    pub(super) collision: bool,
    pub(super) min_gap: f64,
    pub(super) nearest: usize,
    pub(super) off_road_m: f64,
    /// The road-departure test of the `[failure]` rule fired.
    pub(super) departs_road: bool,
    pub(super) nan_obstacles: usize,
    /// Reference-line offsets of the ego box's corners [m] (shared by road and lane departure).
    pub(super) corner_offsets_m: [f64; 4],
    /// Lane-departure depth [m] and whether a lane change is under way (set after selection).
    pub(super) lane: (f64, bool),
}

pub(super) fn monitor(road: &Road, ego: &Pose2, obstacles: &[Obstacle], off_road: &OffRoadRule) -> Monitor {
    let ego_box = OrientedBox::from_rear_pose(ego, EGO_SIZE, 0.0);
    let mut m = Monitor {
        collision: false,
        min_gap: f64::INFINITY,
        nearest: usize::MAX,
        off_road_m: 0.0,
        departs_road: false,
        nan_obstacles: 0,
        corner_offsets_m: [0.0; 4],
        lane: (0.0, false),
    };
    for (i, ob) in obstacles.iter().enumerate() {
        if !ob.active {
            continue;
        }
        if !ob.pose.is_finite() {
            m.nan_obstacles += 1;
            continue;
        }
        let b = ob.true_box();
        if ego_box.overlaps(&b) {
            m.collision = true;
        }
        let gap = ego_box.distance(&b);
        if gap < m.min_gap {
            m.min_gap = gap;
            m.nearest = i;
        }
    }
    for (c, d) in ego_box.corners().iter().zip(m.corner_offsets_m.iter_mut()) {
        *d = road.reference_offset_m(c.x, c.y);
        m.off_road_m = m.off_road_m.max(road.outside_road_at_offset_m(*d));
    }
    let rear_centre_m = match off_road.point {
        OffRoadPoint::BoxCorner => 0.0,
        OffRoadPoint::RearCentre => road.outside_road_m(ego.x, ego.y),
    };
    m.departs_road = off_road.departs(m.off_road_m, rear_centre_m);
    m
}
