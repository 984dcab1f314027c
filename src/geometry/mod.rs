//! SE(2) poses, frame changes and oriented boxes with the separating-axis test (SAT) and
//! box-to-box distance (planner-spec 3.2, 3.7, 5.6).
//!
//! Sign conventions: angles are counter-clockwise positive, in radians. A box's reference point
//! is the centre of its rear edge; the box extends forward from it by its full length. Distances
//! between boxes are `>= 0`; `0` means the boxes overlap or touch.

use nalgebra::{Isometry2, Vector2};
use std::f64::consts::PI;

mod box_distance;

/// Maps an angle [rad] into [-π, π] by adding or subtracting 2π in a loop, as the published
/// implementation does (bit-for-bit the same results as its loops).
pub fn wrap_angle(mut angle_rad: f64) -> f64 {
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    if angle_rad.abs() > 64.0 * PI {
        // Far outside any angle the published code meets: reduce first, so that a huge value
        // (1e308 - 2π == 1e308) cannot loop forever (found by the scene fuzz test, issue 10).
        angle_rad %= 2.0 * PI;
    }
    while angle_rad > PI {
        angle_rad -= 2.0 * PI;
    }
    while angle_rad < -PI {
        angle_rad += 2.0 * PI;
    }
    angle_rad
}

/// A planar pose: position [m] and heading [rad] of a body's reference point in some frame.
/// The frame is named by the variable that holds it (`ego_in_world`, `obstacle_in_ego`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Position along the frame's x axis [m].
    pub x: f64,
    /// Position along the frame's y axis [m].
    pub y: f64,
    /// Heading relative to the frame's x axis [rad], counter-clockwise positive.
    pub yaw: f64,
}

impl Pose2 {
    pub const fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }

    /// Expresses `self` (a pose in the parent frame) in the frame whose origin is `frame` (also a
    /// pose in the parent frame): planner-spec 3.2 "to local". Heading is wrapped.
    pub fn to_local(&self, frame: &Pose2) -> Pose2 {
        LocalFrame::new(frame).to_local(self)
    }

    /// Expresses `self` (a pose in the frame `frame`) in the parent frame: planner-spec 3.2
    /// "to global", i.e. the SE(2) composition `frame ⊕ self`. Heading is wrapped.
    pub fn to_global(&self, frame: &Pose2) -> Pose2 {
        let (s, c) = frame.yaw.sin_cos();
        Pose2 {
            x: c * self.x - s * self.y + frame.x,
            y: s * self.x + c * self.y + frame.y,
            yaw: wrap_angle(self.yaw + frame.yaw),
        }
    }

    /// Only the position part of [`Pose2::to_local`].
    pub fn point_to_local(x: f64, y: f64, frame: &Pose2) -> (f64, f64) {
        let (s, c) = frame.yaw.sin_cos();
        let dx = x - frame.x;
        let dy = y - frame.y;
        (c * dx + s * dy, -s * dx + c * dy)
    }

    /// The same pose as a nalgebra isometry (for callers that want nalgebra's algebra).
    pub fn to_isometry(&self) -> Isometry2<f64> {
        Isometry2::new(Vector2::new(self.x, self.y), self.yaw)
    }
}

/// A heading's bits with its sine and cosine (`f64::sin_cos` of those bits), kept so that a
/// heading that repeats bit for bit is turned once, with the same values bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct Turn {
    yaw_bits: u64,
    pub sin: f64,
    pub cos: f64,
}

impl Turn {
    /// The turn of `yaw`: `kept` if it is the turn of the same bits, else computed.
    #[inline]
    pub fn reuse(kept: Option<Turn>, yaw: f64) -> Turn {
        match kept {
            Some(t) if t.yaw_bits == yaw.to_bits() => t,
            _ => {
                let (sin, cos) = yaw.sin_cos();
                Turn {
                    yaw_bits: yaw.to_bits(),
                    sin,
                    cos,
                }
            }
        }
    }
}

/// A frame to express many poses in ([`Pose2::to_local`]): its origin and the sine and cosine
/// of its heading, taken once.
#[derive(Debug, Clone, Copy)]
pub struct LocalFrame {
    origin: Pose2,
    sin: f64,
    cos: f64,
}

impl LocalFrame {
    pub fn new(origin: &Pose2) -> Self {
        let (sin, cos) = origin.yaw.sin_cos();
        LocalFrame {
            origin: *origin,
            sin,
            cos,
        }
    }

    /// `pose` (in the parent frame) in this frame, as [`Pose2::to_local`] computes it.
    #[inline]
    pub fn to_local(&self, pose: &Pose2) -> Pose2 {
        let (s, c, frame) = (self.sin, self.cos, &self.origin);
        let dx = pose.x - frame.x;
        let dy = pose.y - frame.y;
        Pose2 {
            x: c * dx + s * dy,
            y: -s * dx + c * dy,
            yaw: wrap_angle(pose.yaw - frame.yaw),
        }
    }
}

/// Full extents of a vehicle box [m]. The pose point is the centre of the rear edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxSize {
    /// Full length from the rear edge forward [m].
    pub length: f64,
    /// Full width [m].
    pub width: f64,
}

/// Ego vehicle size (Lincoln MKZ, planner-spec 1.4), full extents [m].
pub const EGO_SIZE: BoxSize = BoxSize {
    length: 4.93,
    width: 1.86,
};

/// An oriented rectangle given by its 4 corners in order (front-left, front-right, rear-right,
/// rear-left), with its bounding circle for quick rejection. Always a
/// rectangle: only [`BoxShape::place`] makes one, and nothing changes it after.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    corners: [Vector2<f64>; 4],
    /// Every coordinate of `corners` is finite (what [`OrientedBox::is_finite`] answers, taken
    /// once when the box is made instead of at each of the distance and bound tests).
    finite: bool,
    /// Centre of the rectangle and of its bounding circle [m].
    pub centre: Vector2<f64>,
    /// Radius of the bounding circle [m] (half the diagonal).
    pub radius: f64,
    /// Unit vector along the length (cos, sin of the heading).
    axis: Vector2<f64>,
    /// Half length and half width [m].
    half_len: f64,
    half_wid: f64,
}

/// The body-frame shape of a box (full size plus clearance), ready to be placed at many poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxShape {
    front: f64,
    rear: f64,
    half_w: f64,
    mid_x: f64,
    radius: f64,
}

impl BoxShape {
    /// The two end circles inscribed along the long axis (as [`OrientedBox::distance_upper_bound`]
    /// uses them): their centres in the body frame (x forward from the reference point, y left)
    /// and their radius. The reference point lies in the box when the clearance is 0.
    pub fn inscribed_circles(&self) -> ([(f64, f64); 2], f64) {
        let (half_len, half_wid) = ((self.front - self.rear) / 2.0, self.half_w);
        if half_len >= half_wid {
            let reach = half_len - half_wid;
            ([(self.mid_x + reach, 0.0), (self.mid_x - reach, 0.0)], half_wid)
        } else {
            let reach = half_wid - half_len;
            ([(self.mid_x, reach), (self.mid_x, -reach)], half_len)
        }
    }

    /// A box of full size `size` whose reference point is the centre of its rear edge, inflated
    /// by `clearance` [m] on every side (planner-spec 3.7).
    pub fn new(size: BoxSize, clearance: f64) -> Self {
        let half_w = size.width / 2.0 + clearance;
        let front = size.length + clearance;
        let rear = -clearance;
        let (len, wid) = (front - rear, 2.0 * half_w);
        BoxShape {
            front,
            rear,
            half_w,
            mid_x: (front + rear) / 2.0,
            radius: 0.5 * (len * len + wid * wid).sqrt(),
        }
    }

    /// The box at `pose` (rear-centre reference).
    #[inline]
    pub fn place(&self, pose: &Pose2) -> OrientedBox {
        let (s, c) = pose.yaw.sin_cos();
        self.place_rotated(pose, s, c)
    }

    /// [`BoxShape::place`] with the sine `s` and cosine `c` of `pose.yaw` already taken (by
    /// `f64::sin_cos` of the same bits, so the box is the same bit for bit).
    #[inline(always)]
    pub fn place_rotated(&self, pose: &Pose2, s: f64, c: f64) -> OrientedBox {
        let (front, rear, half_w) = (self.front, self.rear, self.half_w);
        let body = [(front, half_w), (front, -half_w), (rear, -half_w), (rear, half_w)];
        let corners = body.map(|(bx, by)| Vector2::new(c * bx - s * by + pose.x, s * bx + c * by + pose.y));
        let centre = Vector2::new(c * self.mid_x + pose.x, s * self.mid_x + pose.y);
        let finite = corners
            .iter()
            .fold(true, |ok, p| ok & p.x.is_finite() & p.y.is_finite());
        OrientedBox {
            corners,
            finite,
            centre,
            radius: self.radius,
            axis: Vector2::new(c, s),
            half_len: (front - rear) / 2.0,
            half_wid: half_w,
        }
    }
}

impl OrientedBox {
    /// The box of a body at `pose` (rear-centre reference) with the given full size, inflated by
    /// `clearance` [m] on every side (planner-spec 3.7).
    pub fn from_rear_pose(pose: &Pose2, size: BoxSize, clearance: f64) -> Self {
        BoxShape::new(size, clearance).place(pose)
    }

    /// The four corners (front-left, front-right, rear-right, rear-left) [m].
    #[inline]
    pub fn corners(&self) -> &[Vector2<f64>; 4] {
        &self.corners
    }

    /// False when any corner coordinate is NaN or infinite (an obstacle predicted past the road
    /// end).
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.finite
    }

    /// Axis-aligned bounds: min x, max x, min y, max y [m] (`f64::min`/`max` over the corners,
    /// which pass over NaN coordinates). Taken where a test needs them, not kept in the box:
    /// far fewer boxes are tested for overlap than placed.
    #[inline]
    pub fn aabb(&self) -> [f64; 4] {
        let mut aabb = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
        for p in &self.corners {
            aabb[0] = aabb[0].min(p.x);
            aabb[1] = aabb[1].max(p.x);
            aabb[2] = aabb[2].min(p.y);
            aabb[3] = aabb[3].max(p.y);
        }
        aabb
    }

    /// Box overlap by the separating-axis test (planner-spec 5.6). Touching counts as overlap.
    /// Non-finite boxes never overlap anything.
    pub fn overlaps(&self, other: &OrientedBox) -> bool {
        // Axis-aligned pre-check: a strict gap in x or in y means no collision. Written with
        // `!(a <= b)` so that NaN bounds also count as "no collision", as in the reference.
        let (mine, theirs) = (self.aabb(), other.aabb());
        if !(mine[0] <= theirs[1] && theirs[0] <= mine[1]) {
            return false;
        }
        if !(mine[2] <= theirs[3] && theirs[2] <= mine[3]) {
            return false;
        }
        let axes = [
            self.corners[1] - self.corners[0],
            self.corners[2] - self.corners[1],
            other.corners[1] - other.corners[0],
            other.corners[2] - other.corners[1],
        ];
        for axis in &axes {
            let (min_a, max_a) = project(&self.corners, axis);
            let (min_b, max_b) = project(&other.corners, axis);
            if max_a < min_b || max_b < min_a {
                return false;
            }
        }
        true
    }

    /// Quick exact rejection: `true` means the boxes certainly do not overlap or touch.
    #[inline]
    pub fn circles_apart(&self, other: &OrientedBox) -> bool {
        let r = self.radius + other.radius;
        (self.centre - other.centre).norm_squared() > r * r
    }

    /// Minimum distance between the two boxes [m]; 0 if they overlap (planner-spec 5.6): the
    /// smallest corner-to-edge distance in both directions. NaN if either box is non-finite.
    pub fn distance(&self, other: &OrientedBox) -> f64 {
        if !self.is_finite() || !other.is_finite() {
            return f64::NAN;
        }
        if self.overlaps(other) {
            return 0.0;
        }
        self.distance_apart(other)
    }
}

impl OrientedBox {
    /// An upper bound of the distance to `other` [m] (up to rounding), from circles inscribed in
    /// both rectangles: a rectangle of half sides a ≥ b contains the circles of radius b centred
    /// on its long axis at ±(a − b) from its centre, so the box distance is at most the smallest
    /// distance between such circles. Exact for boxes in line or side by side. NaN for NaN boxes.
    #[inline]
    pub fn distance_upper_bound(&self, other: &OrientedBox) -> f64 {
        let (a_ends, a_r) = self.inscribed_ends();
        let (b_ends, b_r) = other.inscribed_ends();
        let mut d2 = f64::INFINITY;
        for p in &a_ends {
            for q in &b_ends {
                let (dx, dy) = (p.0 - q.0, p.1 - q.1);
                d2 = d2.min(dx * dx + dy * dy);
            }
        }
        d2.sqrt() - a_r - b_r
    }

    /// The centres of the two end circles inscribed along the long axis, and their radius.
    #[inline]
    pub fn inscribed_ends(&self) -> ([(f64, f64); 2], f64) {
        let (c, s) = (self.axis.x, self.axis.y);
        let (reach, r, ux, uy) = if self.half_len >= self.half_wid {
            (self.half_len - self.half_wid, self.half_wid, c, s)
        } else {
            (self.half_wid - self.half_len, self.half_len, -s, c)
        };
        let (x, y) = (self.centre.x, self.centre.y);
        ([(x + reach * ux, y + reach * uy), (x - reach * ux, y - reach * uy)], r)
    }
}

/// A rectangle by its centre, unit axis along its length and half sides, for the fast
/// (not bit-exact) distance [`Rect::distance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub cx: f64,
    pub cy: f64,
    /// Unit vector along the length.
    pub ux: f64,
    pub uy: f64,
    pub half_len: f64,
    pub half_wid: f64,
}

impl Rect {
    /// The distance between two disjoint rectangles [m]: the smallest distance from a corner of
    /// either to the other, with each rectangle's corners expressed in the other's frame through
    /// the relative pose. The same value as [`OrientedBox::distance`] up to rounding (~1e-15
    /// relative), not bit for bit; NaN if either is NaN. For overlapping rectangles it is 0 when
    /// a corner lies inside the other, and can be positive when they cross without one.
    #[inline]
    pub fn distance(&self, other: &Rect) -> f64 {
        let (dx, dy) = (self.cx - other.cx, self.cy - other.cy);
        // This rectangle's axis in the other's frame.
        let (ca, sa) = (
            self.ux * other.ux + self.uy * other.uy,
            self.uy * other.ux - self.ux * other.uy,
        );
        let d2 = corners_outside(
            (dx * other.ux + dy * other.uy, dy * other.ux - dx * other.uy),
            (ca, sa),
            (self.half_len, self.half_wid),
            (other.half_len, other.half_wid),
        )
        .min(corners_outside(
            (-dx * self.ux - dy * self.uy, dx * self.uy - dy * self.ux),
            (ca, -sa),
            (other.half_len, other.half_wid),
            (self.half_len, self.half_wid),
        ));
        d2.sqrt()
    }
}

impl Rect {
    /// The separating-axis overlap [m]: the smallest overlap of the two rectangles' projections
    /// on their four edge directions. Positive: they overlap by at least that much in every
    /// direction tested; negative: an edge direction separates them by that gap. The sign is
    /// that of [`OrientedBox::overlaps`] except within rounding of touching; NaN for NaN input.
    #[inline]
    pub fn sat_overlap(&self, other: &Rect) -> f64 {
        let mut overlap = f64::INFINITY;
        for axis in self.edge_directions(other) {
            overlap = overlap.min(self.overlap_along(other, axis));
        }
        overlap
    }

    /// Whether the projections overlap by more than `margin` [m] on every edge direction of
    /// [`Rect::sat_overlap`] (the same values, tested one direction at a time, stopping at the
    /// first that does not; false where a value is NaN).
    #[inline]
    pub fn sat_overlaps_by_more_than(&self, other: &Rect, margin: f64) -> bool {
        self.edge_directions(other)
            .into_iter()
            .all(|axis| self.overlap_along(other, axis) > margin)
    }

    /// The four edge directions of the separating-axis test: this rectangle's, then the other's.
    #[inline]
    fn edge_directions(&self, other: &Rect) -> [(f64, f64); 4] {
        [
            (self.ux, self.uy),
            (-self.uy, self.ux),
            (other.ux, other.uy),
            (-other.uy, other.ux),
        ]
    }

    /// The overlap of the two rectangles' projections on the unit direction (ax, ay) [m].
    #[inline]
    fn overlap_along(&self, other: &Rect, (ax, ay): (f64, f64)) -> f64 {
        let (dx, dy) = (other.cx - self.cx, other.cy - self.cy);
        let reach = |r: &Rect| r.half_len * (r.ux * ax + r.uy * ay).abs() + r.half_wid * (r.ux * ay - r.uy * ax).abs();
        reach(self) + reach(other) - (dx * ax + dy * ay).abs()
    }

    /// Distance from the point (x, y) to this rectangle [m] (0 inside), up to rounding.
    #[inline]
    pub fn distance_to_point(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - self.cx, y - self.cy);
        let eu = ((dx * self.ux + dy * self.uy).abs() - self.half_len).max(0.0);
        let ev = ((dy * self.ux - dx * self.uy).abs() - self.half_wid).max(0.0);
        (eu * eu + ev * ev).sqrt()
    }
}

/// Smallest squared distance from the corners of rectangle A (centre `(u, v)` and axis
/// `(c, s)` in B's frame, half sides `a`) to the axis-aligned rectangle B (half sides `b`).
#[inline]
fn corners_outside((u, v): (f64, f64), (c, s): (f64, f64), (al, aw): (f64, f64), (bl, bw): (f64, f64)) -> f64 {
    let (lc, ls, wc, ws) = (al * c, al * s, aw * c, aw * s);
    let mut best = f64::INFINITY;
    for (du, dv) in [
        (lc - ws, ls + wc),
        (lc + ws, ls - wc),
        (-lc + ws, -ls - wc),
        (-lc - ws, -ls + wc),
    ] {
        let eu = ((u + du).abs() - bl).max(0.0);
        let ev = ((v + dv).abs() - bw).max(0.0);
        best = best.min(eu * eu + ev * ev);
    }
    best
}

impl OrientedBox {
    /// This box as a [`Rect`].
    pub fn rect(&self) -> Rect {
        Rect {
            cx: self.centre.x,
            cy: self.centre.y,
            ux: self.axis.x,
            uy: self.axis.y,
            half_len: self.half_len,
            half_wid: self.half_wid,
        }
    }
}

impl BoxShape {
    /// The rectangle of this shape with its reference point at (x, y) and its length along the
    /// unit vector (ux, uy) — [`BoxShape::place`] without the trigonometry.
    #[inline]
    pub fn rect_at(&self, x: f64, y: f64, ux: f64, uy: f64) -> Rect {
        Rect {
            cx: x + ux * self.mid_x,
            cy: y + uy * self.mid_x,
            ux,
            uy,
            half_len: (self.front - self.rear) / 2.0,
            half_wid: self.half_w,
        }
    }
}

fn project(corners: &[Vector2<f64>; 4], axis: &Vector2<f64>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in corners {
        let v = p.x * axis.x + p.y * axis.y;
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const CAR: BoxSize = BoxSize {
        length: 4.93,
        width: 1.86,
    };

    #[test]
    fn wrap_keeps_range() {
        assert_eq!(wrap_angle(0.5), 0.5);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI - 0.1) - (PI - 0.1)).abs() < 1e-12);
    }

    #[test]
    fn boxes_near_but_apart_do_not_collide() {
        let a = OrientedBox::from_rear_pose(&Pose2::new(0.0, 0.0, 0.0), CAR, 0.0);
        let b = OrientedBox::from_rear_pose(&Pose2::new(5.0, 0.0, 0.0), CAR, 0.0);
        assert!(!a.overlaps(&b));
        assert!((a.distance(&b) - 0.07).abs() < 1e-12);
        let c = OrientedBox::from_rear_pose(&Pose2::new(4.93, 0.0, 0.0), CAR, 0.0);
        assert!(a.overlaps(&c), "touching counts as a collision");
        assert_eq!(a.distance(&c), 0.0);
    }

    #[test]
    fn clearance_inflates_every_side() {
        let b = OrientedBox::from_rear_pose(
            &Pose2::new(0.0, 0.0, 0.0),
            BoxSize {
                length: 5.0,
                width: 2.2,
            },
            0.2,
        );
        assert_eq!(b.aabb(), [-0.2, 5.2, -1.3, 1.3]);
    }

    #[test]
    fn nan_boxes_never_collide() {
        let a = OrientedBox::from_rear_pose(&Pose2::new(0.0, 0.0, 0.0), CAR, 0.0);
        let b = OrientedBox::from_rear_pose(&Pose2::new(f64::NAN, 0.0, 0.0), CAR, 0.0);
        assert!(!a.overlaps(&b));
        assert!(a.distance(&b).is_nan());
    }

    fn pose() -> impl Strategy<Value = Pose2> {
        (-20.0..20.0f64, -20.0..20.0f64, -PI..PI).prop_map(|(x, y, t)| Pose2::new(x, y, t))
    }

    proptest! {
        #[test]
        fn sat_is_symmetric(p in pose(), q in pose(), l in 1.0..10.0f64, w in 0.5..3.0f64) {
            let a = OrientedBox::from_rear_pose(&p, CAR, 0.0);
            let b = OrientedBox::from_rear_pose(&q, BoxSize { length: l, width: w }, 0.2);
            prop_assert_eq!(a.overlaps(&b), b.overlaps(&a));
            let (dab, dba) = (a.distance(&b), b.distance(&a));
            prop_assert!((dab - dba).abs() < 1e-9);
            prop_assert_eq!(dab == 0.0, a.overlaps(&b));
            // The circle test never rejects overlapping boxes.
            if a.overlaps(&b) { prop_assert!(!a.circles_apart(&b)); }
        }


        #[test]
        fn the_inscribed_circle_bound_is_an_upper_bound(
            p in pose(), q in pose(), l in 0.5..10.0f64, w in 0.5..3.0f64, near in (-7.0..7.0f64, -4.0..4.0f64),
        ) {
            let a = BoxShape::new(CAR, 0.1).place(&p);
            for b in [
                BoxShape::new(BoxSize { length: l, width: w }, 0.0).place(&q),
                BoxShape::new(BoxSize { length: l, width: w }, 0.0)
                    .place(&Pose2::new(a.centre.x + near.0, a.centre.y + near.1, q.yaw)),
            ] {
                if !a.overlaps(&b) {
                    let (d, ub) = (a.distance_apart(&b), a.distance_upper_bound(&b));
                    prop_assert!(ub + 1e-9 >= d, "bound {ub} below distance {d}");
                }
            }
        }

        #[test]
        fn rect_distance_agrees_with_the_box_distance(
            p in pose(), q in pose(), l in 0.5..10.0f64, w in 0.5..3.0f64, c in 0.0..0.5f64,
            near in (-7.0..7.0f64, -4.0..4.0f64),
        ) {
            let a = BoxShape::new(CAR, 0.0).place(&p);
            let shape = BoxShape::new(BoxSize { length: l, width: w }, c);
            for b in [shape.place(&q), shape.place(&Pose2::new(a.centre.x + near.0, a.centre.y + near.1, q.yaw))] {
                if a.overlaps(&b) {
                    continue;
                }
                let fast = a.rect().distance(&b.rect());
                prop_assert!((fast - a.distance(&b)).abs() < 1e-9, "{fast} vs {}", a.distance(&b));
                prop_assert!((b.rect().distance(&a.rect()) - fast).abs() < 1e-9);
            }
            let (sin, cos) = p.yaw.sin_cos();
            let placed = BoxShape::new(CAR, 0.0).rect_at(p.x, p.y, cos, sin);
            let r = a.rect();
            prop_assert!((placed.cx - r.cx).abs() < 1e-12 && (placed.cy - r.cy).abs() < 1e-12);
        }

        #[test]
        fn rect_overlap_agrees_with_the_separating_axis_test(
            p in pose(), l in 0.5..10.0f64, w in 0.5..3.0f64, c in 0.0..0.5f64,
            near in (-7.0..7.0f64, -4.0..4.0f64), yaw in -PI..PI,
        ) {
            let a = BoxShape::new(CAR, 0.0).place(&p);
            let b = BoxShape::new(BoxSize { length: l, width: w }, c)
                .place(&Pose2::new(a.centre.x + near.0, a.centre.y + near.1, yaw));
            let overlap = a.rect().sat_overlap(&b.rect());
            if overlap.abs() > 1e-9 {
                prop_assert_eq!(overlap > 0.0, a.overlaps(&b), "overlap {}", overlap);
            }
            prop_assert!((b.rect().sat_overlap(&a.rect()) - overlap).abs() < 1e-9);
        }

        #[test]
        fn sat_is_invariant_under_rigid_motion(p in pose(), q in pose(), m in pose()) {
            let a = OrientedBox::from_rear_pose(&p, CAR, 0.0);
            let b = OrientedBox::from_rear_pose(&q, CAR, 0.2);
            let a2 = OrientedBox::from_rear_pose(&p.to_global(&m), CAR, 0.0);
            let b2 = OrientedBox::from_rear_pose(&q.to_global(&m), CAR, 0.2);
            let (d1, d2) = (a.distance(&b), a2.distance(&b2));
            // Overlap may flip only when the boxes are within round-off of touching.
            if d1 > 1e-9 || d2 > 1e-9 { prop_assert!((d1 - d2).abs() < 1e-9, "{d1} vs {d2}"); }
            else if a.overlaps(&b) != a2.overlaps(&b2) { prop_assert!(d1 < 1e-9 && d2 < 1e-9); }
        }

        #[test]
        fn a_placed_box_knows_whether_its_corners_are_finite_issue15(
            p in pose(),
            which in 0usize..4,
            bad in prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, 0.5]),
            clearance in 0.0f64..1.0,
        ) {
            // One coordinate of the pose replaced by a non-finite or huge value (or none).
            let mut q = [p.x, p.y, p.yaw];
            if which < 3 {
                q[which] = bad;
            }
            let b = OrientedBox::from_rear_pose(&Pose2::new(q[0], q[1], q[2]), CAR, clearance);
            let published = b.corners().iter().fold(true, |ok, c| ok & c.x.is_finite() & c.y.is_finite());
            prop_assert_eq!(b.is_finite(), published);
        }

        #[test]
        fn a_kept_frame_is_the_published_to_local_bit_for_bit_issue15(frame in pose(), poses in prop::collection::vec(pose(), 1..20)) {
            let kept = LocalFrame::new(&frame);
            for p in &poses {
                // The published form: the frame's sine and cosine taken for every pose.
                let (s, c) = frame.yaw.sin_cos();
                let (dx, dy) = (p.x - frame.x, p.y - frame.y);
                let published = [c * dx + s * dy, -s * dx + c * dy, wrap_angle(p.yaw - frame.yaw)];
                let got = kept.to_local(p);
                prop_assert_eq!([got.x, got.y, got.yaw].map(f64::to_bits), published.map(f64::to_bits));
            }
        }

        #[test]
        fn frame_round_trip(p in pose(), frame in pose()) {
            let back = p.to_local(&frame).to_global(&frame);
            prop_assert!((back.x - p.x).abs() < 1e-9 && (back.y - p.y).abs() < 1e-9);
            prop_assert!(wrap_angle(back.yaw - p.yaw).abs() < 1e-12);
            let back2 = p.to_global(&frame).to_local(&frame);
            prop_assert!((back2.x - p.x).abs() < 1e-9 && (back2.y - p.y).abs() < 1e-9);
        }

        #[test]
        fn to_global_matches_nalgebra(p in pose(), frame in pose()) {
            let ours = p.to_global(&frame);
            let theirs = frame.to_isometry() * p.to_isometry();
            prop_assert!((ours.x - theirs.translation.x).abs() < 1e-9);
            prop_assert!((ours.y - theirs.translation.y).abs() < 1e-9);
            prop_assert!(wrap_angle(ours.yaw - theirs.rotation.angle()).abs() < 1e-12);
        }
    }
}
