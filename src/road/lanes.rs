//! Lanes and the road: waypoints shifted sideways, lane membership, the road's lanes with their
//! boundaries and edges, stop targets, what happens past a lane's end, and waypoint frames.

use super::*;

/// What happens to an obstacle predicted past the end of its lane (planner-spec 5.7, Q19).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RoadEnd {
    /// The published behaviour: poses become NaN and are silently ignored.
    NanIgnored,
    /// Predicted poses past the end are dropped; an obstacle whose pose runs past it is removed.
    Drop,
    /// The road continues straight past its last waypoint by the planner's reach (one more
    /// waypoint on the last chord, [`extend_past_end`]), so that the ego's paths and the
    /// traffic's predictions stay defined there; the goal is still the original last waypoint,
    /// and predictions past the extended end are dropped as with [`RoadEnd::Drop`] (issue 12).
    Extend,
}

/// `points` with one more waypoint `length_m` beyond the last one, on the line of the last
/// chord (unchanged if the last chord has zero length or `length_m` is not positive).
pub fn extend_past_end(points: &[Point], length_m: f64) -> Vec<Point> {
    let mut out = points.to_vec();
    if let [.., a, b] = points {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let chord = dx.hypot(dy);
        if chord > 0.0 && length_m > 0.0 {
            out.push([b[0] + dx / chord * length_m, b[1] + dy / chord * length_m]);
        }
    }
    out
}

/// A fixed following/stopping target: in lane `lane_id`, stop with the rear point at arc
/// length `s_m` of that lane (the paper's stop scene, planner-spec Q2 and 6.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopTarget {
    pub lane_id: usize,
    pub s_m: f64,
}

/// Shifts every waypoint sideways by `offset_m` (left positive) along the normal of the
/// waypoints' own spline at its projection (planner-spec 2.5).
pub fn shift_waypoints(
    points: &[Point],
    offset_m: f64,
    projection: Projection,
    filter: WaypointFilter,
) -> Result<Vec<Point>, RoadError> {
    let spline = Spline2d::new(points, filter)?;
    Ok(points
        .iter()
        .map(|p| {
            let s = spline.find_s(p[0], p[1], projection);
            let r = spline.ref_point(s);
            let (sn, cs) = r.yaw.sin_cos();
            [r.x + offset_m * -sn, r.y + offset_m * cs]
        })
        .collect())
}

/// How lane membership of a point is decided (planner-spec 2.8, quirk Q12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LaneMembership {
    /// The published test: the axis-aligned box spanned by the foot points on both boundaries.
    BoundaryFootBox,
    /// |d| ≤ w/2 on the lane centre line, inside its arc-length range.
    Frenet,
}

/// One lane: id (0 = leftmost), width, centre-line waypoints and boundaries in the scene frame.
#[derive(Debug, Clone)]
pub struct Lane {
    pub id: usize,
    /// Lane width [m].
    pub width: f64,
    /// Offset of the centre line from the reference line [m], left positive.
    pub offset_m: f64,
    /// Centre-line waypoints in the scene frame G [m].
    pub waypoints_world: Vec<Point>,
    /// Spline of the centre-line waypoints in G.
    pub spline_world: Spline2d,
    pub left_boundary_world: Vec<Point>,
    pub right_boundary_world: Vec<Point>,
    left_boundary_spline: Spline2d,
    right_boundary_spline: Spline2d,
}

/// The road: the reference line and its lanes, ordered by id (leftmost first).
#[derive(Debug, Clone)]
pub struct Road {
    pub reference_world: Vec<Point>,
    pub reference_spline: Spline2d,
    pub lanes: Vec<Lane>,
    /// Lateral offset of the outermost left road edge from the reference line [m].
    pub left_edge_offset_m: f64,
    /// Lateral offset of the outermost right road edge from the reference line [m] (negative).
    pub right_edge_offset_m: f64,
}

impl Road {
    /// Builds lanes for i = −left … +right (planner-spec 2.6–2.7).
    pub fn new(
        reference: &[Point],
        lane_width: f64,
        lanes_left: usize,
        lanes_right: usize,
        projection: Projection,
        filter: WaypointFilter,
    ) -> Result<Self, RoadError> {
        let reference_spline = Spline2d::new(reference, filter)?;
        let left = lanes_left as f64;
        let mut lanes = Vec::with_capacity(lanes_left + lanes_right + 1);
        let mut left_boundary = shift_waypoints(reference, (left + 0.5) * lane_width, projection, filter)?;
        for id in 0..=lanes_left + lanes_right {
            let i = id as f64 - left;
            let offset_m = -i * lane_width;
            let waypoints_world = if i == 0.0 {
                reference.to_vec()
            } else {
                shift_waypoints(reference, offset_m, projection, filter)?
            };
            let right_boundary = shift_waypoints(reference, (-i - 0.5) * lane_width, projection, filter)?;
            lanes.push(Lane {
                id,
                width: lane_width,
                offset_m,
                spline_world: Spline2d::new(&waypoints_world, filter)?,
                waypoints_world,
                left_boundary_spline: Spline2d::new(&left_boundary, filter)?,
                right_boundary_spline: Spline2d::new(&right_boundary, filter)?,
                left_boundary_world: std::mem::replace(&mut left_boundary, right_boundary.clone()),
                right_boundary_world: right_boundary,
            });
        }
        Ok(Road {
            reference_world: reference.to_vec(),
            reference_spline,
            lanes,
            left_edge_offset_m: (left + 0.5) * lane_width,
            right_edge_offset_m: -(lanes_right as f64 + 0.5) * lane_width,
        })
    }

    /// Whether the point (x, y) in G lies in lane `lane`.
    pub fn lane_contains(&self, lane: &Lane, x: f64, y: f64, membership: LaneMembership) -> bool {
        match membership {
            LaneMembership::BoundaryFootBox => {
                let sl = lane.left_boundary_spline.find_s_grid(x, y);
                let sr = lane.right_boundary_spline.find_s_grid(x, y);
                let (lx, ly) = lane.left_boundary_spline.position(sl);
                let (rx, ry) = lane.right_boundary_spline.position(sr);
                lx.min(rx) <= x && x <= lx.max(rx) && ly.min(ry) <= y && y <= ly.max(ry)
            }
            LaneMembership::Frenet => {
                let (along, d) = signed_offsets(&lane.spline_world, x, y);
                along.abs() <= 1e-6 && d.abs() <= lane.width / 2.0
            }
        }
    }

    /// Ids of all lanes that contain the point.
    pub fn lanes_containing(&self, x: f64, y: f64, membership: LaneMembership) -> Vec<usize> {
        self.lanes
            .iter()
            .filter(|l| self.lane_contains(l, x, y, membership))
            .map(|l| l.id)
            .collect()
    }

    /// How far the point lies beyond the outermost road edges [m] (0 inside), measured along
    /// the reference line's normal with the exact projection. A point beyond the ends of the
    /// reference line is measured against the end's normal line.
    pub fn outside_road_m(&self, x: f64, y: f64) -> f64 {
        self.outside_road_at_offset_m(self.reference_offset_m(x, y))
    }

    /// Signed lateral offset of a point from the reference line [m] (left positive), as
    /// [`Road::outside_road_m`] measures it.
    pub fn reference_offset_m(&self, x: f64, y: f64) -> f64 {
        signed_offsets(&self.reference_spline, x, y).1
    }

    /// [`Road::outside_road_m`] of a point at reference offset `d` [m].
    pub fn outside_road_at_offset_m(&self, d: f64) -> f64 {
        (d - self.left_edge_offset_m).max(self.right_edge_offset_m - d).max(0.0)
    }

    /// How far a point at reference offset `d` ([`Road::reference_offset_m`]) lies beyond the
    /// boundaries of lane `lane_id` [m] (0 inside; lane boundaries at the lane's offset ± half
    /// its width). 0 for an unknown lane.
    pub fn outside_lane_at_offset_m(&self, lane_id: usize, d: f64) -> f64 {
        let Some(lane) = self.lanes.get(lane_id) else {
            return 0.0;
        };
        let half = lane.width / 2.0;
        (d - (lane.offset_m + half)).max((lane.offset_m - half) - d).max(0.0)
    }

    /// Exact Frenet (s, d) of a point on the reference line [m], from one exact projection (the
    /// offset is measured at the arc length `s`).
    pub fn reference_frenet(&self, x: f64, y: f64) -> (f64, f64) {
        let s = self.reference_spline.find_s_exact(x, y);
        let (_, d) = signed_offsets_at(&self.reference_spline, s, x, y);
        (s, d)
    }
}

/// Exact projection onto a spline: (along-track residual beyond the ends, signed lateral offset).
fn signed_offsets(spline: &Spline2d, x: f64, y: f64) -> (f64, f64) {
    signed_offsets_at(spline, spline.find_s_exact(x, y), x, y)
}

/// [`signed_offsets`] of the point (x, y) whose exact projection is the arc length `s`.
fn signed_offsets_at(spline: &Spline2d, s: f64, x: f64, y: f64) -> (f64, f64) {
    let r = spline.ref_point(s);
    let (sn, cs) = r.yaw.sin_cos();
    let (ex, ey) = (x - r.x, y - r.y);
    let along = ex * cs + ey * sn;
    let d = cs * ey - sn * ex;
    let inside = s > spline.s_start() && s < spline.s_end();
    (if inside { 0.0 } else { along }, d)
}

/// Heading of the chord between a lane's first two waypoints [rad] (planner-spec 7.1, Q21).
pub fn first_chord_heading(points: &[Point]) -> f64 {
    match points {
        [p0, p1, ..] => (p1[1] - p0[1]).atan2(p1[0] - p0[0]),
        _ => 0.0,
    }
}

/// Transforms waypoints from G into the frame `frame` (a pose in G).
pub fn points_to_local(points: &[Point], frame: &Pose2) -> Vec<Point> {
    points
        .iter()
        .map(|p| {
            let (x, y) = Pose2::point_to_local(p[0], p[1], frame);
            [x, y]
        })
        .collect()
}
