//! Road model: natural cubic splines, the 2-D reference line, lanes and their boundaries,
//! nearest-point projection (the published 10/1/0.1/0.01 m grid search and an exact Newton
//! refinement) and the Frenet ↔ Cartesian conversions of pose, twist and acceleration
//! (planner-spec sections 2 and 3; the conversions are those of Werling et al. 2010 without the
//! 1 − κd factor, as in the published implementation).

use crate::geometry::Pose2;

mod grid_search;
mod lanes;
mod segment;

use grid_search::GRID_FIRST_STEP_M;
pub use lanes::{
    extend_past_end, first_chord_heading, points_to_local, shift_waypoints, Lane, LaneMembership, Road, RoadEnd,
    StopTarget,
};
pub use segment::SegmentCache;

/// A planar point [m].
pub type Point = [f64; 2];

/// Collinearity tolerance of the published waypoint filter [m²] (planner-spec 1.4).
const COLLINEAR_TOLERANCE_M2: f64 = 0.01;

/// One-dimensional natural cubic spline (planner-spec 2.2). Evaluations outside the knot range
/// return NaN: no extrapolation.
#[derive(Debug, Clone)]
pub struct Spline1d {
    x: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// `lo <= t <= hi`, false for a NaN `t`: the covering test of [`Spline1d::covers`].
#[inline(always)]
fn in_range((lo, hi): (f64, f64), t: f64) -> bool {
    lo <= t && t <= hi
}

impl Spline1d {
    /// Builds the spline through `(x[i], a[i])`. `x` must be strictly increasing with at least
    /// two knots (the callers guarantee it: [`Spline2d::new`] removes duplicates).
    fn new(x: &[f64], a: &[f64]) -> Self {
        let n = x.len();
        let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        // Tridiagonal system for c with natural end conditions c_0 = c_{n-1} = 0 (Thomas).
        let mut c = vec![0.0; n];
        if n > 2 {
            let m = n - 2;
            let mut diag = vec![0.0; m];
            let mut upper = vec![0.0; m];
            let mut rhs = vec![0.0; m];
            for k in 0..m {
                let i = k + 1;
                diag[k] = 2.0 * (h[i - 1] + h[i]);
                upper[k] = h[i];
                rhs[k] = 3.0 * (a[i + 1] - a[i]) / h[i] - 3.0 * (a[i] - a[i - 1]) / h[i - 1];
            }
            for k in 1..m {
                let lower = h[k];
                let w = lower / diag[k - 1];
                diag[k] -= w * upper[k - 1];
                rhs[k] -= w * rhs[k - 1];
            }
            c[m] = rhs[m - 1] / diag[m - 1];
            for k in (0..m - 1).rev() {
                c[k + 1] = (rhs[k] - upper[k] * c[k + 2]) / diag[k];
            }
        }
        let mut b = Vec::with_capacity(n - 1);
        let mut d = Vec::with_capacity(n - 1);
        for i in 0..n - 1 {
            d.push((c[i + 1] - c[i]) / (3.0 * h[i]));
            b.push((a[i + 1] - a[i]) / h[i] - h[i] * (c[i + 1] + 2.0 * c[i]) / 3.0);
        }
        Spline1d {
            x: x.to_vec(),
            a: a.to_vec(),
            b,
            c,
            d,
        }
    }

    /// Segment index for parameter `t`, or `None` outside [x_0, x_{n-1}] (or NaN).
    #[inline]
    fn segment(&self, t: f64) -> Option<(usize, f64)> {
        self.segment_by(t, |x| x.partition_point(|&k| k <= t) - 1)
    }

    /// [`Spline1d::segment`] found by walking from segment `*hint` (updated) instead of a binary
    /// search: the same segment, since the knots increase. Fast for nearby parameters.
    #[inline(always)]
    fn segment_near(&self, t: f64, hint: &mut usize) -> Option<(usize, f64)> {
        let found = self.segment_by(t, |x| {
            let n = x.len();
            let mut i = (*hint).min(n - 1);
            if x[i] <= t {
                while i + 1 < n && x[i + 1] <= t {
                    i += 1;
                }
            } else {
                while i > 0 && x[i] > t {
                    i -= 1;
                }
            }
            i
        });
        if let Some((i, _)) = found {
            *hint = i;
        }
        found
    }

    /// The range test and end rule of both look-ups; `largest_at_or_below` finds the largest i
    /// with x_i <= t when x_0 <= t < x_{n-1}.
    #[inline(always)]
    fn segment_by(&self, t: f64, largest_at_or_below: impl FnOnce(&[f64]) -> usize) -> Option<(usize, f64)> {
        let n = self.x.len();
        let last = self.x[n - 1];
        if t.is_nan() || t < self.x[0] || t > last {
            return None;
        }
        let i = if (t - last).abs() < 1e-6 {
            n - 2
        } else {
            largest_at_or_below(&self.x)
        };
        Some((i, t - self.x[i]))
    }

    /// The value at `t` (NaN outside the range), as `eval3(t).0`, with a segment hint.
    #[cfg(test)]
    fn value_near(&self, t: f64, hint: &mut usize) -> f64 {
        match self.segment_near(t, hint) {
            None => f64::NAN,
            Some((i, u)) => self.value_at(i, u),
        }
    }

    /// The value on segment `i` at offset `u`, as `eval3` computes it.
    #[inline(always)]
    fn value_at(&self, i: usize, u: f64) -> f64 {
        self.a[i] + self.b[i] * u + self.c[i] * u * u + self.d[i] * u * u * u
    }

    /// The knot range [x_0, x_{n-1}] (where [`Spline1d::segment`] finds a segment).
    #[inline]
    fn range(&self) -> (f64, f64) {
        (self.x[0], self.x[self.x.len() - 1])
    }

    /// Whether `t` lies in [`Self::range`]; never for a NaN (both comparisons are false).
    #[inline]
    fn covers(&self, t: f64) -> bool {
        in_range(self.range(), t)
    }

    /// The number of leading values of `ts` that [`Self::covers`], up to the first it does not,
    /// with the range's ends read once: whole blocks of 8 values tested without a branch per
    /// value (the same comparisons, folded with `&`), then value by value from the first block
    /// with one outside.
    #[inline]
    fn covered_prefix(&self, ts: &[f64]) -> usize {
        let range = self.range();
        let whole = ts
            .chunks_exact(8)
            .take_while(|block| block.iter().fold(true, |ok, &t| ok & in_range(range, t)))
            .count()
            * 8;
        let rest = &ts[whole..];
        whole + rest.iter().position(|&t| !in_range(range, t)).unwrap_or(rest.len())
    }

    /// Value and slope on segment `i` at offset `u` (the same arithmetic as `eval3`).
    #[inline(always)]
    fn value_slope(&self, i: usize, u: f64) -> (f64, f64) {
        let (a, b, c, d) = (self.a[i], self.b[i], self.c[i], self.d[i]);
        (a + b * u + c * u * u + d * u * u * u, b + 2.0 * c * u + 3.0 * d * u * u)
    }

    #[inline]
    fn eval3(&self, t: f64) -> (f64, f64, f64) {
        match self.segment(t) {
            None => (f64::NAN, f64::NAN, f64::NAN),
            Some((i, u)) => {
                let (a, b, c, d) = (self.a[i], self.b[i], self.c[i], self.d[i]);
                (
                    a + b * u + c * u * u + d * u * u * u,
                    b + 2.0 * c * u + 3.0 * d * u * u,
                    2.0 * c + 6.0 * d * u,
                )
            }
        }
    }
}

/// The reference point of a 2-D spline at one arc length: position, heading and curvature.
#[derive(Debug, Clone, Copy)]
pub struct RefPoint {
    pub x: f64,
    pub y: f64,
    /// Tangent heading θ = atan2(Y′, X′) [rad].
    pub yaw: f64,
    /// Curvature κ [1/m], positive when turning left.
    pub kappa: f64,
}

/// How Cartesian points are projected onto a spline (planner-spec 2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Projection {
    /// The published grid search (10, 1, 0.1, 0.01 m): the result lies on a 0.01 m grid and the
    /// along-track residual is discarded (quirk Q11).
    Grid,
    /// The grid search refined by Newton steps on (p − r(s))·r′(s) = 0.
    Exact,
}

/// How waypoints are cleaned before a spline is built (planner-spec 2.1, quirk Q18).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WaypointFilter {
    /// The published collinearity filter (compares unfiltered neighbours, never the last point).
    CollinearReference,
    /// Only exact consecutive duplicates are removed.
    DedupeOnly,
}

/// A 2-D natural cubic spline parameterised by cumulative chord length (planner-spec 2.3).
#[derive(Debug, Clone)]
pub struct Spline2d {
    s: Vec<f64>,
    sx: Spline1d,
    sy: Spline1d,
    /// The first level of [`Spline2d::find_s_grid`]'s search, which does not depend on the
    /// point searched for: its arc lengths and positions (s, X, Y), computed once.
    coarse: Vec<[f64; 3]>,
    /// What the later levels of the grid search need to skip points that cannot be nearest.
    bound: grid_search::SpeedBound,
}

/// Errors building road geometry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoadError {
    #[error("a spline needs at least 2 distinct waypoints, got {0}")]
    TooFewWaypoints(usize),
    #[error("waypoint {index} is not finite: ({x}, {y})")]
    NonFiniteWaypoint { index: usize, x: f64, y: f64 },
}

/// Bad input: road geometry built from the input waypoints.
impl crate::error::Classify for RoadError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

impl Spline2d {
    /// Builds the spline through `points` after filtering them.
    pub fn new(points: &[Point], filter: WaypointFilter) -> Result<Self, RoadError> {
        for (index, p) in points.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(RoadError::NonFiniteWaypoint {
                    index,
                    x: p[0],
                    y: p[1],
                });
            }
        }
        let filtered = filter_waypoints(points, filter);
        let mut s = Vec::with_capacity(filtered.len());
        let mut xs = Vec::with_capacity(filtered.len());
        let mut ys = Vec::with_capacity(filtered.len());
        let mut acc = 0.0;
        for (i, p) in filtered.iter().enumerate() {
            if i > 0 {
                let q = filtered[i - 1];
                let step = (p[0] - q[0]).hypot(p[1] - q[1]);
                if step <= 0.0 {
                    continue; // consecutive equal arc lengths are removed (with their values)
                }
                acc += step;
            }
            s.push(acc);
            xs.push(p[0]);
            ys.push(p[1]);
        }
        if s.len() < 2 {
            return Err(RoadError::TooFewWaypoints(s.len()));
        }
        let mut spline = Spline2d {
            sx: Spline1d::new(&s, &xs),
            sy: Spline1d::new(&s, &ys),
            s,
            coarse: Vec::new(),
            bound: grid_search::SpeedBound::default(),
        };
        let mut coarse = Vec::new();
        spline.grid_points(spline.s_start(), spline.s_end(), GRID_FIRST_STEP_M, |s, x, y| {
            coarse.push([s, x, y]);
        });
        spline.coarse = coarse;
        spline.bound = grid_search::SpeedBound::of(&spline);
        Ok(spline)
    }

    /// First knot's arc length (always 0) [m].
    pub fn s_start(&self) -> f64 {
        self.s[0]
    }

    /// Last knot's arc length: the spline's length [m].
    pub fn s_end(&self) -> f64 {
        self.s[self.s.len() - 1]
    }

    /// Position (X, Y) at `s`; NaN outside the range.
    #[inline]
    pub fn position(&self, s: f64) -> (f64, f64) {
        (self.sx.eval3(s).0, self.sy.eval3(s).0)
    }

    /// Whether `s` lies on the spline ([`Spline2d::position_heading`] is Some).
    #[inline]
    pub fn covers(&self, s: f64) -> bool {
        self.sx.covers(s)
    }

    /// The number of leading arc lengths of `s` that the spline [`covers`](Spline2d::covers).
    #[inline]
    pub fn covered_prefix(&self, s: &[f64]) -> usize {
        self.sx.covered_prefix(s)
    }

    /// Position and heading at `s` from one segment look-up (no curvature); None outside the
    /// range. The same values as [`Spline2d::ref_point`], bit for bit.
    #[inline]
    pub fn position_heading(&self, s: f64) -> Option<(f64, f64, f64)> {
        let (i, u) = self.sx.segment(s)?;
        let (x, dx) = self.sx.value_slope(i, u);
        let (y, dy) = self.sy.value_slope(i, u);
        Some((x, y, dy.atan2(dx)))
    }

    /// Position and tangent (X, Y, X′, Y′) at `s` from a plain segment look-up; None outside the
    /// range. Position and tangent are those of [`Spline2d::position_heading`], bit for bit. The
    /// reference the tests hold [`Spline2d::position_tangent_cached`] to.
    #[cfg(test)]
    pub(crate) fn position_tangent(&self, s: f64) -> Option<(f64, f64, f64, f64)> {
        let (i, u) = self.sx.segment(s)?;
        let (x, dx) = self.sx.value_slope(i, u);
        let (y, dy) = self.sy.value_slope(i, u);
        Some((x, y, dx, dy))
    }

    /// Position and tangent (X, Y, X′, Y′) at `s` through a [`SegmentCache`] (updated); None
    /// outside the range. The same values, bit for bit, as the segment look-up of
    /// [`Spline2d::position_heading`], without a look-up while `s` stays in the cached segment.
    #[inline(always)]
    pub fn position_tangent_cached(&self, s: f64, seg: &mut SegmentCache) -> Option<(f64, f64, f64, f64)> {
        if seg.holds(s, self.s_end()) {
            return Some(seg.position_tangent(s));
        }
        let (i, u) = self.sx.segment(s)?;
        *seg = SegmentCache::of(self, i);
        let (x, dx) = self.sx.value_slope(i, u);
        let (y, dy) = self.sy.value_slope(i, u);
        Some((x, y, dx, dy))
    }

    /// Position, heading and curvature at `s`; NaN outside the range.
    #[inline]
    pub fn ref_point(&self, s: f64) -> RefPoint {
        let (x, dx, ddx) = self.sx.eval3(s);
        let (y, dy, ddy) = self.sy.eval3(s);
        let yaw = dy.atan2(dx);
        let kappa = (dx * ddy - ddx * dy) / (dx * dx + dy * dy).powf(1.5);
        RefPoint { x, y, yaw, kappa }
    }

    /// Nearest arc length by the grid search refined with Newton steps, clamped to the range.
    pub fn find_s_exact(&self, x: f64, y: f64) -> f64 {
        let mut s = self.find_s_grid(x, y);
        let (lo, hi) = (self.s_start(), self.s_end());
        for _ in 0..12 {
            let (rx, drx, ddrx) = self.sx.eval3(s);
            let (ry, dry, ddry) = self.sy.eval3(s);
            let (ex, ey) = (x - rx, y - ry);
            let g = ex * drx + ey * dry;
            let dg = -(drx * drx + dry * dry) + ex * ddrx + ey * ddry;
            if !(g.is_finite() && dg.is_finite()) || dg == 0.0 {
                break;
            }
            let next = (s - g / dg).clamp(lo, hi);
            let done = (next - s).abs() < 1e-12;
            s = next;
            if done {
                break;
            }
        }
        s
    }

    /// Nearest arc length with the chosen projection.
    #[inline]
    pub fn find_s(&self, x: f64, y: f64, projection: Projection) -> f64 {
        match projection {
            Projection::Grid => self.find_s_grid(x, y),
            Projection::Exact => self.find_s_exact(x, y),
        }
    }
}

/// Filters waypoints before a spline is built (planner-spec 2.1).
pub fn filter_waypoints(points: &[Point], filter: WaypointFilter) -> Vec<Point> {
    let n = points.len();
    let mut out: Vec<Point> = Vec::with_capacity(n + 1);
    match filter {
        WaypointFilter::CollinearReference if n >= 2 => {
            out.push(points[0]);
            out.push(points[1]);
            for i in 2..n.saturating_sub(1) {
                let (p1, p2, p3) = (points[i - 2], points[i - 1], points[i]);
                let area = p1[0] * (p2[1] - p3[1]) + p2[0] * (p3[1] - p1[1]) + p3[0] * (p1[1] - p2[1]);
                if area.abs() > COLLINEAR_TOLERANCE_M2 {
                    out.push(p3);
                }
            }
            out.push(points[n - 1]);
        }
        _ => out.extend_from_slice(points),
    }
    out
}

/// Body-frame velocity: forward, left [m/s] and yaw rate [rad/s].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub vx: f64,
    pub vy: f64,
    pub yaw_rate: f64,
}

/// Body-frame acceleration: forward, left [m/s²] and yaw acceleration [rad/s²].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Accel {
    pub ax: f64,
    pub ay: f64,
    pub yaw_accel: f64,
}

/// A Cartesian kinematic state: pose in some frame, body twist and body acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CartesianState {
    pub pose: Pose2,
    pub twist: Twist,
    pub accel: Accel,
}

/// A state in a lane's Frenet frame: arc length s [m], lateral offset d [m] (left positive),
/// heading relative to the lane ψ_f [rad] and their first two time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrenetState {
    pub s: f64,
    pub d: f64,
    pub yaw_f: f64,
    pub s_d: f64,
    pub d_d: f64,
    pub yaw_f_d: f64,
    pub s_dd: f64,
    pub d_dd: f64,
    pub yaw_f_dd: f64,
}

/// Cartesian → Frenet for pose, twist and acceleration (planner-spec 3.3).
pub fn to_frenet(spline: &Spline2d, state: &CartesianState, projection: Projection) -> FrenetState {
    let p = &state.pose;
    let s = spline.find_s(p.x, p.y, projection);
    let r = spline.ref_point(s);
    let (ts, tc) = r.yaw.sin_cos();
    let (tx, ty) = (tc, ts);
    let (nx, ny) = (-ts, tc);
    let d = tx * (p.y - r.y) - ty * (p.x - r.x);
    let (ps, pc) = p.yaw.sin_cos();
    let (ex, ey) = ((pc, ps), (-ps, pc));
    let ext = ex.0 * tx + ex.1 * ty;
    let eyt = ey.0 * tx + ey.1 * ty;
    let exn = ex.0 * nx + ex.1 * ny;
    let eyn = ey.0 * nx + ey.1 * ny;
    let v = &state.twist;
    let a = &state.accel;
    let s_d = ext * v.vx + eyt * v.vy;
    let d_d = exn * v.vx + eyn * v.vy;
    let s_dd = ext * a.ax + eyt * a.ay;
    let d_dd = exn * a.ax + eyn * a.ay;
    FrenetState {
        s,
        d,
        yaw_f: p.yaw - r.yaw,
        s_d,
        d_d,
        yaw_f_d: v.yaw_rate - r.kappa * s_d,
        s_dd,
        d_dd,
        yaw_f_dd: a.yaw_accel - r.kappa * s_dd,
    }
}

/// Frenet → Cartesian for pose, twist and acceleration (planner-spec 3.4). NaN outside the
/// spline's range.
pub fn to_cartesian(spline: &Spline2d, f: &FrenetState) -> CartesianState {
    let r = spline.ref_point(f.s);
    from_frenet_at(&r, f)
}

/// The pose of [`to_cartesian`] at (s, d) with Frenet heading `yaw_f`, bit for bit, without the
/// twist and acceleration (no curvature, one sine-cosine pair). NaN outside the spline.
pub fn pose_at(spline: &Spline2d, s: f64, d: f64, yaw_f: f64) -> Pose2 {
    pose_at_cached(spline, s, d, yaw_f, &mut SegmentCache::default())
}

/// [`pose_at`] through a [`SegmentCache`] (updated): the same pose bit for bit, without a
/// segment look-up while `s` stays in the kept segment (a prediction walks along s).
#[inline]
pub fn pose_at_cached(spline: &Spline2d, s: f64, d: f64, yaw_f: f64, seg: &mut SegmentCache) -> Pose2 {
    LinePoint::at_cached(spline, s, seg).pose(d, yaw_f)
}

/// What [`pose_at`] reads of the spline at one arc length: the position, the tangent heading
/// and its sine and cosine (None outside the range). A function of the arc length alone, so a
/// caller that meets the same arc length again (bit for bit) may keep it and place other
/// offsets and headings from it, with the same poses bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePoint(Option<LinePointAt>);

#[derive(Debug, Clone, Copy, PartialEq)]
struct LinePointAt {
    x: f64,
    y: f64,
    /// The heading of [`Spline2d::position_heading`] [rad], and its sine and cosine.
    theta: f64,
    sin: f64,
    cos: f64,
}

impl LinePoint {
    /// The point at arc length `s` through a [`SegmentCache`] (updated).
    #[inline]
    pub fn at_cached(spline: &Spline2d, s: f64, seg: &mut SegmentCache) -> LinePoint {
        LinePoint(spline.position_tangent_cached(s, seg).map(|(x, y, dx, dy)| {
            let theta = dy.atan2(dx);
            let (sin, cos) = theta.sin_cos();
            LinePointAt { x, y, theta, sin, cos }
        }))
    }

    /// The pose at lateral offset `d` [m] and Frenet heading `yaw_f` [rad] (NaN outside the
    /// spline), as [`pose_at`] computes it.
    #[inline]
    pub fn pose(&self, d: f64, yaw_f: f64) -> Pose2 {
        match self.0 {
            None => Pose2::new(f64::NAN, f64::NAN, f64::NAN),
            Some(p) => Pose2 {
                x: p.x + d * -p.sin,
                y: p.y + d * p.cos,
                yaw: yaw_f + p.theta,
            },
        }
    }
}

/// [`to_cartesian`] with the reference point already evaluated at `f.s`.
pub fn from_frenet_at(r: &RefPoint, f: &FrenetState) -> CartesianState {
    let (ts, tc) = r.yaw.sin_cos();
    let (tx, ty) = (tc, ts);
    let (nx, ny) = (-ts, tc);
    let yaw = f.yaw_f + r.yaw;
    let (ps, pc) = yaw.sin_cos();
    let (ex, ey) = ((pc, ps), (-ps, pc));
    let ext = ex.0 * tx + ex.1 * ty;
    let exn = ex.0 * nx + ex.1 * ny;
    let eyt = ey.0 * tx + ey.1 * ty;
    let eyn = ey.0 * nx + ey.1 * ny;
    CartesianState {
        pose: Pose2 {
            x: r.x + f.d * nx,
            y: r.y + f.d * ny,
            yaw,
        },
        twist: Twist {
            vx: ext * f.s_d + exn * f.d_d,
            vy: eyt * f.s_d + eyn * f.d_d,
            yaw_rate: f.yaw_f_d + r.kappa * f.s_d,
        },
        accel: Accel {
            ax: ext * f.s_dd + exn * f.d_dd,
            ay: eyt * f.s_dd + eyn * f.d_dd,
            yaw_accel: f.yaw_f_dd + r.kappa * f.s_dd,
        },
    }
}

#[cfg(test)]
mod tests;
