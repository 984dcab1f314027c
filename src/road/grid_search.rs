//! The published grid search for the nearest arc length (planner-spec 2.4), whose levels after
//! the first measure only the grid points that can be the nearest one, with the same result bit
//! for bit.
//!
//! The positions along a spline move at most `speed` metres per metre of arc length (a bound
//! of |P′| on every segment, computed once per spline), so a grid point `Δs` after a measured
//! one lies at least that one's distance − speed·Δs from the point searched for. The level is
//! walked in grid order as published; the points are skipped for which that bound from the last
//! measured point, less a slack far above the rounding of the positions and distances (1e-6 m, the jumps
//! of the computed segments at their knots, a relative term for coordinates far from the
//! origin), still exceeds a distance already measured on the level (first the grid point at the
//! previous level's nearest): it cannot be the first nearest point. The others are offered in
//! grid order as published, so the first point with the smallest distance wins as before.

use super::segment::{Nearest, SegmentCache};
use super::Spline2d;

/// The first step of the grid search [m] (planner-spec 2.4).
pub(super) const GRID_FIRST_STEP_M: f64 = 10.0;

/// The walk only pays when the point searched for lies near the spline: a level whose length
/// (times the speed bound) is below `NEAR_FRACTION` times the previous level's nearest distance
/// is measured point by point (the distance is then nearly flat along it, nothing is skipped).
const NEAR_FRACTION: f64 = 4.0;

/// The absolute part of the slack [m].
const SLACK_M: f64 = 1e-6;

/// The relative part of the slack, per metre of the coordinates' magnitude.
const SLACK_PER_M: f64 = 1e-12;

/// What the walk needs from a spline: an upper bound of |P′| [m/m] and the slack of its
/// positions [m] (without the searched point's part). The default never skips (NaN).
#[derive(Debug, Clone, Copy)]
pub(super) struct SpeedBound {
    speed: f64,
    slack_m: f64,
}

impl Default for SpeedBound {
    fn default() -> Self {
        SpeedBound {
            speed: f64::NAN,
            slack_m: f64::NAN,
        }
    }
}

impl SpeedBound {
    /// The bound of `spline`'s segments as computed (their coefficients): on each segment the
    /// largest |X′| and |Y′| (at the ends or at the vertex of the quadratic), the last segment
    /// taken 1e-6 m beyond its knot (the end rule of the segment look-up); the jumps between
    /// neighbouring segments at their knots go into the slack.
    pub(super) fn of(spline: &Spline2d) -> SpeedBound {
        let (sx, sy) = (&spline.sx, &spline.sy);
        let n = sx.x.len();
        let (mut speed, mut jumps, mut extent) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..n - 1 {
            let h = sx.x[i + 1] - sx.x[i] + if i + 2 == n { 1e-6 } else { 0.0 };
            let slope_max = |b: f64, c: f64, d: f64| {
                let q = |u: f64| (b + 2.0 * c * u + 3.0 * d * u * u).abs();
                let vertex = -c / (3.0 * d);
                let inner = if vertex > 0.0 && vertex < h { q(vertex) } else { 0.0 };
                q(0.0).max(q(h)).max(inner)
            };
            let mx = slope_max(sx.b[i], sx.c[i], sx.d[i]);
            let my = slope_max(sy.b[i], sy.c[i], sy.d[i]);
            speed = speed.max((mx * mx + my * my).sqrt());
            if i + 1 < n - 1 {
                let u = sx.x[i + 1] - sx.x[i];
                jumps += (sx.value_at(i, u) - sx.a[i + 1]).abs() + (sy.value_at(i, u) - sy.a[i + 1]).abs();
            }
            extent = extent.max(sx.a[i].abs() + sy.a[i].abs());
        }
        let speed = speed * (1.0 + 1e-6) + 1e-9;
        extent = extent.max(sx.a[n - 1].abs() + sy.a[n - 1].abs()) + speed * spline.s_end();
        SpeedBound {
            speed,
            slack_m: SLACK_M + 2.0 * jumps + SLACK_PER_M * extent,
        }
    }
}

impl Spline2d {
    /// The published grid search for the nearest arc length (planner-spec 2.4). Its first
    /// level (every 10 m along the whole spline) reads the positions kept at construction: the
    /// same arc lengths and positions bit for bit, as [`Spline2d::grid_points`] computes them.
    pub fn find_s_grid(&self, x: f64, y: f64) -> f64 {
        let mut nearest = Nearest::new(self.s_start());
        for &[s, px, py] in &self.coarse {
            nearest.offer(s, px - x, py - y);
        }
        let (mut best_s, mut near_m) = (nearest.best_s, nearest.best_dist());
        let mut step = GRID_FIRST_STEP_M;
        let (mut lo, mut hi) = (self.s_start(), self.s_end());
        loop {
            lo = lo.max(best_s - 2.0 * step);
            hi = hi.min(best_s + 2.0 * step);
            step /= 10.0;
            if step <= 1e-3 {
                return best_s;
            }
            let level = self.grid_level(lo, hi, step, (x, y), best_s, near_m);
            (best_s, near_m) = (level.best_s, level.best_dist());
        }
    }

    /// The points of one level of the grid search: `visit(s, X, Y)` for s = lo, lo + step, …
    /// up to `hi` (accumulated as published). Both coordinates have the same knots, so one
    /// segment look-up serves both; the segment's coefficients are kept while the grid stays
    /// inside it (the look-up would find the same segment: inside [x_i, x_{i+1}) and not within
    /// 1e-6 of the last knot).
    #[inline(always)]
    pub(super) fn grid_points(&self, lo: f64, hi: f64, step: f64, mut visit: impl FnMut(f64, f64, f64)) {
        let mut hint = 0;
        let mut seg = SegmentCache::default();
        let mut s = lo;
        while s <= hi {
            let (px, py) = self.grid_position(s, &mut seg, &mut hint);
            visit(s, px, py);
            s += step;
        }
    }

    /// The position at `s` as the grid search computes it (NaN outside the range), through a
    /// kept segment and a look-up hint (both updated).
    #[inline(always)]
    fn grid_position(&self, s: f64, seg: &mut SegmentCache, hint: &mut usize) -> (f64, f64) {
        if seg.holds(s, self.s_end()) {
            seg.position(s)
        } else {
            match self.sx.segment_near(s, hint) {
                Some((i, u)) => {
                    *seg = SegmentCache::of(self, i);
                    (self.sx.value_at(i, u), self.sy.value_at(i, u))
                }
                None => (f64::NAN, f64::NAN),
            }
        }
    }

    /// The nearest of the grid points lo, lo + step, … ≤ hi (accumulated as published) to
    /// (x, y): the first with the smallest distance, `start` when none has a distance below
    /// infinity; the same arc length (and distance) bit for bit as measuring every point.
    /// `start` is the previous level's nearest arc length and `near_m` its distance, which
    /// only choose between the walk and measuring every point.
    pub(super) fn grid_level(
        &self,
        lo: f64,
        hi: f64,
        step: f64,
        (x, y): (f64, f64),
        start: f64,
        near_m: f64,
    ) -> Nearest {
        let mut nearest = Nearest::new(start);
        let SpeedBound { speed, slack_m } = self.bound;
        let near = near_m * NEAR_FRACTION <= speed * (hi - lo); // false for NaN
        if !near {
            self.grid_points(lo, hi, step, |s, px, py| nearest.offer(s, px - x, py - y));
            return nearest;
        }
        let slack_m = slack_m + SLACK_PER_M * (x.abs() + y.abs());
        let (mut seg, mut hint) = (SegmentCache::default(), 0);
        let mut dist_at = |s: f64| {
            let (px, py) = self.grid_position(s, &mut seg, &mut hint);
            let (dx, dy) = (px - x, py - y);
            dx * dx + dy * dy
        };
        // The grid point at or just before `start` first: its distance bounds the level's.
        let mut s = lo;
        for _ in 0..((start - lo) / step) as usize {
            if s + step > hi {
                break;
            }
            s += step;
        }
        let mut best_m = dist_at(s).sqrt();
        let mut s = lo;
        while s <= hi {
            let d2 = dist_at(s);
            nearest.offer_squared(s, d2);
            let dist_m = d2.sqrt();
            best_m = best_m.min(dist_m);
            // Every grid point before `skip_to` lies farther than `best_m` (the module docs;
            // the factor and the slack cover the rounding of `skip_to` itself). NaN skips none.
            let skip_to = s + (dist_m - slack_m - best_m) / speed * (1.0 - 1e-9);
            s += step;
            while s < skip_to && s <= hi {
                s += step;
            }
        }
        nearest
    }
}

#[cfg(test)]
mod tests {
    use super::super::WaypointFilter;
    use super::*;
    use proptest::prelude::*;

    /// The published level: every grid point measured, in order.
    fn level_published(sp: &Spline2d, lo: f64, hi: f64, step: f64, x: f64, y: f64, start: f64) -> f64 {
        let mut nearest = Nearest::new(start);
        sp.grid_points(lo, hi, step, |s, px, py| nearest.offer(s, px - x, py - y));
        nearest.best_s
    }

    proptest! {
        #[test]
        fn a_level_through_the_speed_bound_is_the_published_one_issue15(
            steps in proptest::collection::vec((0.5..80.0f64, -30.0..30.0f64), 1..8),
            start in prop_oneof![Just((0.0, 0.0)), (-1e3..1e3f64, -1e3..1e3f64), (-1e6..1e6f64, -1e6..1e6f64)],
            at in proptest::collection::vec(
                (-0.2..1.2f64, prop_oneof![Just(0.0), -1e-9..1e-9f64, -0.05..0.05f64, -5.0..5.0f64, -50.0..50.0f64]),
                1..20,
            ),
            level in 0usize..4,
            shift in -1.0..1.0f64,
            near in prop_oneof![Just(0.0), 0.0..10.0f64],
        ) {
            // Random roads (curved, near the origin or far from it) and points on them, beside
            // them and past their ends, on each level's grid around a point near the nearest.
            let mut points = vec![[start.0, start.1]];
            for (dx, dy) in &steps {
                let last = points[points.len() - 1];
                points.push([last[0] + dx, last[1] + dy]);
            }
            let Ok(sp) = Spline2d::new(&points, WaypointFilter::DedupeOnly) else { return Ok(()); };
            let step = [10.0, 1.0, 0.1, 0.01][level];
            for (along, off) in at {
                let s = (along * sp.s_end()).clamp(0.0, sp.s_end());
                let r = sp.ref_point(s);
                let (x, y) = (r.x - off * r.yaw.sin(), r.y + off * r.yaw.cos());
                let centre = s + shift * step;
                let (lo, hi) = ((centre - 20.0 * step).max(0.0), (centre + 20.0 * step).min(sp.s_end()));
                prop_assert_eq!(
                    sp.grid_level(lo, hi, step, (x, y), centre, near).best_s.to_bits(),
                    level_published(&sp, lo, hi, step, x, y, centre).to_bits(),
                    "s {} off {} level {}", s, off, level
                );
            }
        }
    }

    #[test]
    fn grid_points_themselves_and_ties_are_the_published_ones_issue15() {
        // The searched point is a grid point (distance 0) or midway between two (a tie: the
        // first one wins), on every level, and NaN.
        let sp = Spline2d::new(
            &[[0.0, 0.0], [50.0, 10.0], [100.0, 10.0], [150.0, 20.0]],
            WaypointFilter::DedupeOnly,
        )
        .expect("valid");
        for step in [1.0, 0.1, 0.01] {
            for k in 0..200 {
                let centre = 0.77 * k as f64;
                let (lo, hi) = ((centre - 20.0 * step).max(0.0), (centre + 20.0 * step).min(sp.s_end()));
                let mut grid = Vec::new();
                sp.grid_points(lo, hi, step, |s, px, py| grid.push((s, px, py)));
                let mut targets: Vec<(f64, f64)> = grid.iter().map(|&(_, px, py)| (px, py)).collect();
                targets.extend(
                    grid.windows(2)
                        .map(|w| ((w[0].1 + w[1].1) / 2.0, (w[0].2 + w[1].2) / 2.0)),
                );
                targets.push((f64::NAN, 0.0));
                for ((x, y), near) in targets.into_iter().zip([0.0, 1.0, 1e3].into_iter().cycle()) {
                    assert_eq!(
                        sp.grid_level(lo, hi, step, (x, y), centre, near).best_s.to_bits(),
                        level_published(&sp, lo, hi, step, x, y, centre).to_bits(),
                        "({x}, {y}) step {step} centre {centre}"
                    );
                }
            }
        }
    }
}
