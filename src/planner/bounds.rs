//! Approximate geometry and bounds: positions from the tangent's unit normal and box axes from
//! the unit chord (no trigonometry), within ~1e-10 m of the published boxes, giving lower bounds
//! of the obstacle cost (inscribed circles, then rectangles) for branch-and-bound. Never a
//! result, only a reason to stop evaluating a candidate early.

use super::trace::Samples;
use super::PerceivedObstacle;
use super::STATIONARY_STEP_M;
use crate::geometry::{BoxShape, Rect};
use crate::profile::StationaryHeading;

/// Approximate positions and box axes of one candidate (for lower bounds only).
#[derive(Debug, Default)]
pub(super) struct ApproxRows {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    /// Unit vector along the ego box, or None where the heading is not known well enough.
    pub(super) axis: Vec<Option<(f64, f64)>>,
}

/// What the lower bounds of a candidate's obstacle cost found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Bound {
    /// The sum stays at or below the bound (so far as computed).
    Below,
    /// The sum exceeds the bound: the candidate cannot win.
    Exceeds,
    /// The published boxes overlap at this sample: the candidate collides.
    Collides(usize),
}

/// End circles of an obstacle's box at one time index (see [`OrientedBox::inscribed_ends`]);
/// None for a non-finite box.
pub(super) type Ends = Option<([(f64, f64); 2], f64)>;

/// Chords shorter than this get no approximate heading [m]: their direction, from positions
/// exact to ~1e-14 m, would be known only to ~1e-11 rad·(1 mm / chord).
pub(super) const APPROX_CHORD_MIN_M: f64 = 1e-3;
/// Added to every approximate distance upper bound [m]: far above the ~1e-10 m by which the
/// approximate boxes can differ from the published ones.
pub(super) const APPROX_MARGIN_M: f64 = 1e-6;

impl Samples<'_> {
    /// Lower bounds of the obstacle-cost terms 1/distance, pushed to `out` in the order the
    /// exact sum adds them (obstacle by obstacle, sample by sample), without the trigonometry of
    /// the published conversion. Positions use the tangent's unit normal and box axes the unit
    /// chord (the published heading rules: the last sample repeats the previous one, the heading
    /// fix is evaluated as published), so each box is within ~1e-10 m of the published one; a
    /// sample whose heading is not known that well (a chord under 1 mm) is bounded through the
    /// reference point, which lies in the ego box whatever its heading. The distance is at most
    /// the inscribed-circle bound plus [`APPROX_MARGIN_M`].
    ///
    /// Stops (returns [`Bound::Exceeds`]) as soon as `exceeds` holds for the running sum of the
    /// terms pushed so far (a float sum of non-negative terms, within ~1e-14 of any other
    /// order's, which the caller's relative margin covers). Where the circles (or the reference
    /// point and an obstacle's circle) overlap by more than [`APPROX_MARGIN_M`], the published
    /// boxes overlap too: it stops with [`Bound::Collides`] at that sample.
    pub(super) fn obstacle_cost_lower_bounds(
        &mut self,
        obstacles: &[Vec<Ends>],
        (ego_ends, ego_r): ([(f64, f64); 2], f64),
        out: &mut Vec<f64>,
        exceeds: impl Fn(f64) -> bool,
    ) -> Bound {
        let m = self.m;
        self.approx_rows();
        let mut sum = 0.0;
        for ends in obstacles {
            for (k, o) in ends.iter().enumerate().take(m) {
                let (x, y, axis) = (&self.approx.x, &self.approx.y, &self.approx.axis);
                let Some((o_ends, o_r)) = o else {
                    out.push(0.0);
                    continue;
                };
                let (px, py) = (x[k], y[k]);
                let mut d2 = f64::INFINITY;
                let upper = match axis[k] {
                    Some((ux, uy)) => {
                        for (bx, by) in ego_ends {
                            let (ex, ey) = (px + ux * bx - uy * by, py + uy * bx + ux * by);
                            for (ox, oy) in o_ends {
                                let (dx, dy) = (ex - ox, ey - oy);
                                d2 = d2.min(dx * dx + dy * dy);
                            }
                        }
                        d2.sqrt() - ego_r - o_r
                    }
                    None => {
                        for (ox, oy) in o_ends {
                            let (dx, dy) = (px - ox, py - oy);
                            d2 = d2.min(dx * dx + dy * dy);
                        }
                        d2.sqrt() - o_r
                    }
                } + APPROX_MARGIN_M;
                if upper < 0.0 {
                    return Bound::Collides(k);
                }
                let term = if upper > 0.0 { 1.0 / upper } else { 0.0 };
                out.push(term);
                sum += term;
                if exceeds(sum) {
                    return Bound::Exceeds;
                }
            }
        }
        Bound::Below
    }

    /// Tighter lower bounds than [`Samples::obstacle_cost_lower_bounds`] (run it first: this
    /// reuses its approximate rows), from the distance between the approximate rectangles
    /// ([`Rect::distance`], exact for disjoint rectangles up to rounding; for approximate boxes
    /// that overlap, the published boxes are within ~1e-10 m of touching or overlap too, and the
    /// candidate then collides or its term is huge, so any bound holds). Stops early as
    /// [`Samples::obstacle_cost_lower_bounds`] does.
    pub(super) fn obstacle_cost_tight_bounds(
        &self,
        obstacles: &[Vec<Option<Rect>>],
        ego: &BoxShape,
        out: &mut Vec<f64>,
        exceeds: impl Fn(f64) -> bool,
    ) -> bool {
        let ApproxRows { x, y, axis } = &*self.approx;
        let mut sum = 0.0;
        for rects in obstacles {
            for (k, o) in rects.iter().enumerate().take(self.m) {
                let Some(o) = o else {
                    out.push(0.0);
                    continue;
                };
                let upper = match axis[k] {
                    Some((ux, uy)) => ego.rect_at(x[k], y[k], ux, uy).distance(o),
                    // The reference point lies in the ego box: its distance to the rectangle.
                    None => o.distance_to_point(x[k], y[k]),
                } + APPROX_MARGIN_M;
                let term = if upper > 0.0 { 1.0 / upper } else { 0.0 };
                out.push(term);
                sum += term;
                if exceeds(sum) {
                    return true;
                }
            }
        }
        false
    }

    /// The approximate position and box axis of sample `k` < m − 1 (see
    /// [`Samples::obstacle_cost_lower_bounds`]), when its heading is the chord to the next
    /// sample (at least 1 mm long) or the heading fix; None otherwise.
    pub(super) fn approx_pose(&mut self, k: usize) -> Option<(f64, f64, f64, f64)> {
        let mut hint = 0;
        let mut at = |j: usize| {
            let [rx, ry, nx, ny] = self.refs.approx(self.slot, j, self.s, self.spline, &mut hint);
            (rx + self.d[j] * nx, ry + self.d[j] * ny)
        };
        let (x0, y0) = at(k);
        if let Some(line) = &self.fix {
            let (sin, cos) = line.heading(k).sin_cos();
            return Some((x0, y0, cos, sin));
        }
        let (x1, y1) = at(k + 1);
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len = (dx * dx + dy * dy).sqrt();
        (len >= APPROX_CHORD_MIN_M).then(|| (x0, y0, dx / len, dy / len))
    }

    /// Approximate positions and box axes of every sample (see
    /// [`Samples::obstacle_cost_lower_bounds`]).
    pub(super) fn approx_rows(&mut self) {
        let m = self.m;
        let ApproxRows { x, y, axis } = &mut *self.approx;
        x.clear();
        y.clear();
        axis.clear();
        let mut tangent0 = (f64::NAN, f64::NAN);
        let refs = self.refs.approx_all(self.slot, self.s, self.spline);
        for (k, (r, d)) in refs.iter().zip(self.d).enumerate() {
            let [rx, ry, nx, ny] = r.unwrap_or([f64::NAN; 4]);
            if k == 0 {
                tangent0 = (ny, -nx);
            }
            x.push(rx + d * nx);
            y.push(ry + d * ny);
        }
        let hold_previous = self.stationary == StationaryHeading::HoldPrevious;
        for k in 0..m {
            let a = if let Some(line) = &self.fix {
                let (sin, cos) = line.heading(k).sin_cos();
                Some((cos, sin))
            } else if k + 1 < m {
                // A sample repeating the next one bit for bit has a published chord of exactly
                // (+0, +0): heading atan2(+0, +0) = 0, or the previous heading (the lane heading
                // at sample 0) with `hold_previous`.
                let same =
                    self.s[k].to_bits() == self.s[k + 1].to_bits() && self.d[k].to_bits() == self.d[k + 1].to_bits();
                let (dx, dy) = (x[k + 1] - x[k], y[k + 1] - y[k]);
                let len = (dx * dx + dy * dy).sqrt();
                let still = same || (hold_previous && len < STATIONARY_STEP_M * (1.0 - 1e-6));
                if still && hold_previous {
                    if k == 0 {
                        Some(tangent0)
                    } else {
                        axis[k - 1]
                    }
                } else if same {
                    Some((1.0, 0.0))
                } else {
                    (len >= APPROX_CHORD_MIN_M).then(|| (dx / len, dy / len))
                }
            } else {
                axis[k - 1]
            };
            axis.push(a);
        }
    }
}

/// Fills, per obstacle and time index, the end circles of its box and the box as a rectangle
/// (None for a non-finite box), keeping the rows' memory.
pub(super) fn prepare_obstacles(
    obstacles: &[PerceivedObstacle],
    obstacle_ends: &mut Vec<Vec<Ends>>,
    obstacle_rects: &mut Vec<Vec<Option<Rect>>>,
) {
    obstacle_ends.resize_with(obstacles.len(), Vec::new);
    obstacle_rects.resize_with(obstacles.len(), Vec::new);
    for ((ends, rects), ob) in obstacle_ends.iter_mut().zip(obstacle_rects.iter_mut()).zip(obstacles) {
        ends.clear();
        ends.extend(ob.boxes.iter().map(|o| o.is_finite().then(|| o.inscribed_ends())));
        rects.clear();
        rects.extend(ob.boxes.iter().map(|o| o.is_finite().then(|| o.rect())));
    }
}
