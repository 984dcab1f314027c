//! The exact box-to-box distance (planner-spec 5.6) in the published arithmetic, bit for bit,
//! computing only the corner–edge pairs that can attain it.

use super::{OrientedBox, Vector2};

impl OrientedBox {
    /// [`OrientedBox::distance`] for boxes already known not to overlap (skips the SAT), bit
    /// for bit: the smallest squared corner-to-edge distance in both directions, rooted once.
    /// Only the pairs that can attain it are computed in that arithmetic: a cheap pass puts
    /// every corner in the other box's frame, and only the corners near the nearest one, each
    /// against the edges it can reach, are measured as published (see [`CORNER_SKIP_M`]).
    pub fn distance_apart(&self, other: &OrientedBox) -> f64 {
        if !(self.is_finite() && other.is_finite()) {
            return f64::NAN;
        }
        let best = if self.skips_pairs() && other.skips_pairs() {
            let (mine, theirs) = (other.in_frame(&self.corners), self.in_frame(&other.corners));
            let nearest = smallest(&mine.d2, &theirs.d2);
            let limit = nearest.sqrt() + CORNER_SKIP_M;
            let limit2 = limit * limit;
            other
                .reached_edges(&self.corners, &mine, limit2)
                .min(self.reached_edges(&other.corners, &theirs, limit2))
        } else {
            other
                .corners_to_edges(&self.corners)
                .min(self.corners_to_edges(&other.corners))
        };
        if best == f64::MAX {
            best
        } else {
            best.sqrt()
        }
    }

    /// Whether the pre-pass of [`OrientedBox::distance_apart`] may skip pairs against this box
    /// (not thinner than the edge margin; NaN sides never skip).
    #[inline]
    fn skips_pairs(&self) -> bool {
        self.half_len >= EDGE_SKIP_M && self.half_wid >= EDGE_SKIP_M
    }

    /// The points in this box's frame (u along its length, v across, from its centre) and their
    /// squared distances to it (0 inside), up to rounding.
    #[inline(always)]
    fn in_frame(&self, points: &[Vector2<f64>; 4]) -> InFrame {
        let (c, s) = (self.axis.x, self.axis.y);
        let (l, w) = (self.half_len, self.half_wid);
        let mut out = InFrame::default();
        for (i, p) in points.iter().enumerate() {
            let (dx, dy) = (p.x - self.centre.x, p.y - self.centre.y);
            let (u, v) = (dx * c + dy * s, dy * c - dx * s);
            let eu = (u.abs() - l).max(0.0);
            let ev = (v.abs() - w).max(0.0);
            out.u[i] = u;
            out.v[i] = v;
            out.d2[i] = eu * eu + ev * ev;
        }
        out
    }

    /// The smallest published squared distance from the points within `limit2` of this box to
    /// the edges each can reach ([`EDGE_SKIP_M`]); `f64::MAX` when there is none.
    // Indexed: 0.8 M instructions fewer per two_lanes episode than `enumerate` or `zip`.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn reached_edges(&self, points: &[Vector2<f64>; 4], at: &InFrame, limit2: f64) -> f64 {
        let (l, w) = (self.half_len - EDGE_SKIP_M, self.half_wid - EDGE_SKIP_M);
        let [c0, c1, c2, c3] = &self.corners;
        let mut best = f64::MAX;
        let mut keep = |d2: f64| {
            if d2 < best {
                best = d2;
            }
        };
        for i in 0..4 {
            if at.d2[i] > limit2 {
                continue;
            }
            let (p, u, v) = (&points[i], at.u[i], at.v[i]);
            // The edges from corner e to e + 1: front, right, rear, left.
            if u > l {
                keep(segment_distance_squared(p, c0, c1));
            }
            if v < -w {
                keep(segment_distance_squared(p, c1, c2));
            }
            if u < -l {
                keep(segment_distance_squared(p, c2, c3));
            }
            if v > w {
                keep(segment_distance_squared(p, c3, c0));
            }
        }
        best
    }

    /// The published smallest squared distance from `points` to this box's edges (every pair).
    fn corners_to_edges(&self, points: &[Vector2<f64>; 4]) -> f64 {
        let mut best = f64::MAX;
        for p in points {
            for e in 0..4 {
                let d2 = segment_distance_squared(p, &self.corners[e], &self.corners[(e + 1) % 4]);
                if d2 < best {
                    best = d2;
                }
            }
        }
        best
    }
}

/// How far inside an edge's line a corner must lie for that edge to be skipped [m].
const EDGE_SKIP_M: f64 = 0.01;

/// How far beyond the nearest corner a corner must lie to be skipped [m]: far above the
/// rounding of the corner-to-rectangle and the published corner-to-edge distances (~1e-13 m for
/// coordinates of a few hundred metres, ~1e-9 m at 1e6 m from the frame's origin).
const CORNER_SKIP_M: f64 = 1e-6;

/// The four corners of one box in the other's frame (u along its length, v across), for
/// [`OrientedBox::distance_apart`]. The box distance is the smallest corner-to-rectangle
/// distance, and:
/// - `d2`, the squared corner-to-rectangle distance from the frame coordinates, is exact up to
///   rounding (~1e-12 m), so a corner more than [`CORNER_SKIP_M`] beyond the nearest one cannot
///   attain the minimum of the published corner-to-edge distances;
/// - a corner's distance is attained on an edge whose line it lies on or outside of. For an edge
///   whose line it lies inside of by δ, the squared distance to that edge is at least the
///   squared distance to the rectangle plus min(δ, 2W)² (the edges meet at right angles). Only
///   edges with δ > [`EDGE_SKIP_M`] are skipped, whose squared distances exceed the kept ones by
///   1e-4 m², far above rounding.
///
/// So the minimum over the kept pairs equals the all-pairs minimum bit for bit. Against a
/// rectangle thinner than 2 cm every pair is computed.
#[derive(Debug, Clone, Copy, Default)]
struct InFrame {
    u: [f64; 4],
    v: [f64; 4],
    d2: [f64; 4],
}

/// The smallest of the eight squared distances of the pre-pass (∞ when all are NaN): the fold
/// of `f64::min`, bit for bit (NaNs are never taken, and these squares are never −0), with `<`
/// instead, which compiles without `f64::min`'s NaN blends (0.7 M instructions fewer per
/// two_lanes episode).
#[inline(always)]
fn smallest(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a.iter()
        .chain(b)
        .fold(f64::INFINITY, |m, &d2| if d2 < m { d2 } else { m })
}

/// Squared distance from `p` to the segment from `a` to `b`, in the published arithmetic (two-
/// term sums and products, so the same bits as the vector form). Never inlined: inlined, the
/// edge vectors of all four edges were computed ahead of every pre-pass, where about three
/// pairs per box distance are measured.
#[inline(never)]
fn segment_distance_squared(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let (abx, aby) = (b.x - a.x, b.y - a.y);
    let len2 = abx * abx + aby * aby;
    let (apx, apy) = (p.x - a.x, p.y - a.y);
    let t = if len2 > 0.0 {
        ((apx * abx + apy * aby) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.x + abx * t, a.y + aby * t);
    let (dx, dy) = (p.x - qx, p.y - qy);
    dx * dx + dy * dy
}

#[cfg(test)]
mod tests {
    use super::super::{BoxShape, BoxSize, Pose2};
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const CAR: BoxSize = super::super::EGO_SIZE;

    /// Smallest corner-to-edge distance [m]. The minimum is taken over squared distances and
    /// rooted once: `sqrt` is monotone, so this equals the minimum of the distances bit for bit.
    fn corners_to_edges(points: &[Vector2<f64>; 4], polygon: &[Vector2<f64>; 4]) -> f64 {
        let mut best = f64::MAX;
        for i in 0..4 {
            // The edge from corner i to corner i+1, shared by the four points.
            let (a, ab) = (&polygon[i], polygon[(i + 1) % 4] - polygon[i]);
            let len2 = ab.norm_squared();
            for p in points {
                let t = if len2 > 0.0 {
                    ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d2 = (p - (a + ab * t)).norm_squared();
                if d2 < best {
                    best = d2;
                }
            }
        }
        if best == f64::MAX {
            best
        } else {
            best.sqrt()
        }
    }

    /// The published distance: every corner against every edge, both ways (the implementation
    /// before edges were skipped, in vector form).
    fn all_pairs_distance(a: &OrientedBox, b: &OrientedBox) -> f64 {
        corners_to_edges(&a.corners, &b.corners).min(corners_to_edges(&b.corners, &a.corners))
    }

    fn pose() -> impl Strategy<Value = Pose2> {
        (-20.0..20.0f64, -20.0..20.0f64, -PI..PI).prop_map(|(x, y, t)| Pose2::new(x, y, t))
    }

    proptest! {
        #[test]
        fn the_pre_pass_keeps_the_box_distance_bit_for_bit_issue15(
            p in pose(),
            turn in prop_oneof![Just(0.0), Just(PI / 2.0), Just(PI), Just(-PI / 2.0), -1e-6..1e-6f64, -PI..PI],
            size in (0.001..10.0f64, 0.001..3.0f64, 0.0..0.5f64),
            side in 0usize..4,
            gap in prop_oneof![Just(0.0), 0.0..1e-9f64, 0.0..0.03f64, 0.0..5.0f64, 0.0..300.0f64],
            slide in -8.0..8.0f64,
            origin in prop_oneof![Just(0.0), -1e4..1e4f64],
        ) {
            // B parallel, square-on or turned against A, beside one of A's four sides with a
            // gap down to touching, anywhere along it, near the frame's origin or far from it.
            let a = BoxShape::new(CAR, 0.0).place(&Pose2::new(p.x + origin, p.y - origin, p.yaw));
            let yaw = p.yaw + turn;
            let shape = BoxShape::new(BoxSize { length: size.0, width: size.1 }, size.2);
            let placed = shape.place(&Pose2::new(0.0, 0.0, yaw));
            let (hl, hw) = (placed.half_len, placed.half_wid);
            let out = PI / 2.0 * side as f64;
            let (n, t) = ((p.yaw + out).sin_cos(), (p.yaw + out + PI / 2.0).sin_cos());
            let (n, t) = ((n.1, n.0), (t.1, t.0));
            let reach = |(x, y): (f64, f64)| hl * (x * yaw.cos() + y * yaw.sin()).abs() + hw * (y * yaw.cos() - x * yaw.sin()).abs();
            let own = if side % 2 == 0 { a.half_len } else { a.half_wid };
            let along = own + reach(n) + gap;
            let centre = (a.centre.x + n.0 * along + t.0 * slide, a.centre.y + n.1 * along + t.1 * slide);
            // The reference point sits `mid_x` behind the centre along the box's axis.
            let mid = placed.centre;
            let b = shape.place(&Pose2::new(centre.0 - mid.x, centre.1 - mid.y, yaw));
            if !a.overlaps(&b) {
                prop_assert_eq!(a.distance_apart(&b).to_bits(), all_pairs_distance(&a, &b).to_bits());
                prop_assert_eq!(b.distance_apart(&a).to_bits(), all_pairs_distance(&b, &a).to_bits());
            }
        }

        #[test]
        fn the_pre_pass_minimum_is_the_fold_of_f64_min_issue15(
            values in proptest::collection::vec(
                prop_oneof![Just(0.0), Just(f64::NAN), Just(f64::INFINITY), Just(f64::MAX), 0.0..1e-12f64, 0.0..1e6f64],
                8,
            ),
        ) {
            let a = [values[0], values[1], values[2], values[3]];
            let b = [values[4], values[5], values[6], values[7]];
            let published = a.iter().chain(&b).fold(f64::INFINITY, |m, &d2| m.min(d2));
            prop_assert_eq!(smallest(&a, &b).to_bits(), published.to_bits());
        }

        #[test]
        fn skipping_inside_edges_keeps_the_distance_bit_for_bit(
            p in pose(), q in pose(), l in 1.0..10.0f64, w in 0.5..3.0f64, c in 0.0..0.5f64,
            near in (-7.0..7.0f64, -4.0..4.0f64), far in 0.0..300.0f64,
        ) {
            // Boxes next to each other (down to touching) and far apart, in both orders.
            let a = BoxShape::new(CAR, 0.0).place(&Pose2::new(p.x + far, p.y, p.yaw));
            let b = BoxShape::new(BoxSize { length: l, width: w }, c).place(&q);
            let b_near = BoxShape::new(BoxSize { length: l, width: w }, c)
                .place(&Pose2::new(a.centre.x + near.0, a.centre.y + near.1, q.yaw));
            for b in [b, b_near] {
                if !a.overlaps(&b) {
                    prop_assert_eq!(a.distance_apart(&b).to_bits(), all_pairs_distance(&a, &b).to_bits());
                    prop_assert_eq!(b.distance_apart(&a).to_bits(), all_pairs_distance(&b, &a).to_bits());
                }
            }
        }
    }
}
