//! A [`Spline2d`] segment kept for runs of nearby look-ups, the same values bit for bit.

use super::Spline2d;

/// One segment of a [`Spline2d`] for runs of nearby look-ups (the grid search, the tracer's
/// approximate reference points): its knot interval [lo, hi) and the coefficients of both
/// coordinates (an empty interval until set).
#[derive(Debug, Clone, Copy)]
pub struct SegmentCache {
    lo: f64,
    hi: f64,
    x: [f64; 4],
    y: [f64; 4],
}

impl Default for SegmentCache {
    fn default() -> Self {
        SegmentCache {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            x: [0.0; 4],
            y: [0.0; 4],
        }
    }
}

impl SegmentCache {
    pub(super) fn of(spline: &Spline2d, i: usize) -> Self {
        let (sx, sy) = (&spline.sx, &spline.sy);
        SegmentCache {
            lo: sx.x[i],
            hi: sx.x.get(i + 1).copied().unwrap_or(f64::NEG_INFINITY),
            x: [sx.a[i], sx.b[i], sx.c[i], sx.d[i]],
            y: [sy.a[i], sy.b[i], sy.c[i], sy.d[i]],
        }
    }

    /// Whether the segment look-up of `s` finds this segment: inside [lo, hi) and not within
    /// 1e-6 of the last knot `last` (the end rule of [`Spline1d::segment`](super::Spline1d::segment)).
    #[inline(always)]
    pub(super) fn holds(&self, s: f64, last: f64) -> bool {
        s >= self.lo && s < self.hi && (s - last).abs() >= 1e-6
    }

    /// Position and tangent (X, Y, X′, Y′) at `s` inside the segment, as
    /// [`Spline1d::value_slope`](super::Spline1d::value_slope) computes them.
    #[inline(always)]
    pub(super) fn position_tangent(&self, s: f64) -> (f64, f64, f64, f64) {
        let u = s - self.lo;
        let ([a, b, c, d], [e, f, g, h]) = (self.x, self.y);
        (
            a + b * u + c * u * u + d * u * u * u,
            e + f * u + g * u * u + h * u * u * u,
            b + 2.0 * c * u + 3.0 * d * u * u,
            f + 2.0 * g * u + 3.0 * h * u * u,
        )
    }

    /// Both coordinates at `s` inside the segment, as [`Spline1d::value_at`](super::Spline1d::value_at) computes them.
    #[inline(always)]
    pub(super) fn position(&self, s: f64) -> (f64, f64) {
        let u = s - self.lo;
        let ([a, b, c, d], [e, f, g, h]) = (self.x, self.y);
        (
            a + b * u + c * u * u + d * u * u * u,
            e + f * u + g * u * u + h * u * u * u,
        )
    }
}

/// The nearest point of one level of the grid search: the first with the smallest distance.
pub(super) struct Nearest {
    best_dist: f64,
    best_d2: f64,
    pub(super) best_s: f64,
}

impl Nearest {
    /// No point yet: `best_s` stays `start` if no distance compares below infinity.
    pub(super) fn new(start: f64) -> Self {
        Nearest {
            best_dist: f64::INFINITY,
            best_d2: f64::INFINITY,
            best_s: start,
        }
    }

    /// The distance of the nearest point so far [m] (infinity before any).
    pub(super) fn best_dist(&self) -> f64 {
        self.best_dist
    }

    /// The point at arc length `s`, (`dx`, `dy`) from the searched point. sqrt is monotone: a
    /// squared distance no smaller than the best one's cannot give a smaller distance, so only
    /// the others are rooted and compared as published.
    #[inline(always)]
    pub(super) fn offer(&mut self, s: f64, dx: f64, dy: f64) {
        self.offer_squared(s, dx * dx + dy * dy);
    }

    /// [`Nearest::offer`] of a point whose squared distance `d2` = dx·dx + dy·dy is known.
    #[inline(always)]
    pub(super) fn offer_squared(&mut self, s: f64, d2: f64) {
        if d2 < self.best_d2 {
            let dist = d2.sqrt();
            if dist < self.best_dist {
                self.best_dist = dist;
                self.best_d2 = d2;
                self.best_s = s;
            }
        }
    }
}
