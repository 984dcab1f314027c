//! Approximate geometry, collision proofs and bounds: positions from the tangent's unit normal
//! and box axes from the unit chord (no trigonometry), within ~1e-10 m of the published boxes.
//! An approximate box overlapping an obstacle's by more than [`APPROX_MARGIN_M`] proves that
//! the published boxes overlap (the candidate collides); lower bounds of the obstacle cost
//! (inscribed circles, then rectangles) serve branch-and-bound. Never a result, only a reason
//! to stop evaluating a candidate early: nothing here proves the absence of a collision.

use super::trace::Samples;
use super::PerceivedObstacle;
use super::STATIONARY_STEP_M;
use crate::geometry::{BoxShape, Rect};
use crate::profile::StationaryHeading;

/// Approximate positions and box axes of one candidate (for lower bounds only), as rows of
/// the m samples inside the spline.
#[derive(Debug, Default)]
pub(super) struct ApproxRows {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    /// Unit vector along the ego box (x and y components), valid where `has_axis` says so.
    pub(super) ux: Vec<f64>,
    pub(super) uy: Vec<f64>,
    /// Whether the heading is known well enough for an axis.
    pub(super) has_axis: Vec<bool>,
}

/// The rows of [`ApproxRows`] cut to one length, so that one range check covers a sample's
/// reads from all of them.
pub(super) struct RowsAt<'a> {
    pub(super) x: &'a [f64],
    pub(super) y: &'a [f64],
    ux: &'a [f64],
    uy: &'a [f64],
    has_axis: &'a [bool],
}

impl RowsAt<'_> {
    /// The unit vector along the ego box at sample `k`, or None where the heading is not known
    /// well enough.
    #[inline(always)]
    pub(super) fn axis(&self, k: usize) -> Option<(f64, f64)> {
        self.has_axis[k].then(|| (self.ux[k], self.uy[k]))
    }
}

impl ApproxRows {
    /// The rows' first `m` samples (every row holds at least that many after
    /// [`Samples::approx_rows`]).
    #[inline(always)]
    pub(super) fn cut(&self, m: usize) -> RowsAt<'_> {
        RowsAt {
            x: &self.x[..m],
            y: &self.y[..m],
            ux: &self.ux[..m],
            uy: &self.uy[..m],
            has_axis: &self.has_axis[..m],
        }
    }

    /// [`RowsAt::axis`] of all the rows.
    #[inline(always)]
    pub(super) fn axis(&self, k: usize) -> Option<(f64, f64)> {
        self.cut(self.x.len()).axis(k)
    }

    /// Every row `m` long (the values are all rewritten by [`Samples::approx_rows`]).
    fn resize(&mut self, m: usize) {
        for row in [&mut self.x, &mut self.y, &mut self.ux, &mut self.uy] {
            row.resize(m, 0.0);
        }
        self.has_axis.resize(m, false);
    }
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

/// The two tiers of the obstacle-cost lower bounds, cheapest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Tier {
    /// Inscribed circles ([`Samples::obstacle_cost_lower_bounds`]), summed from this sample
    /// outwards.
    Circles(usize),
    /// Rectangle distances ([`Samples::obstacle_cost_tight_bounds`]), computed from this
    /// sample outwards.
    Rectangles(usize),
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

/// One obstacle's predicted boxes as rectangles (None for a non-finite box), with the squared
/// distance between centres beyond which none of them can touch the ego box
/// ([`ObstacleRects::set_reach`]): the collision proofs' first filter, without a square root
/// per test.
#[derive(Debug, Default, Clone)]
pub(super) struct ObstacleRects {
    pub(super) rects: Vec<Option<Rect>>,
    /// (ego circumradius + the largest circumradius of `rects`)² [m²]; 0 before
    /// [`ObstacleRects::set_reach`].
    pub(super) reach_sq_m2: f64,
}

impl ObstacleRects {
    /// Sets [`ObstacleRects::reach_sq_m2`] for the ego box `ego` (the shape the proofs place,
    /// [`Samples::approx_collision`]) from the rectangles now in `rects`. Rounding can only make
    /// the reach differ by ulps, far inside [`APPROX_MARGIN_M`]: two rectangles overlapping by
    /// more than it have centres well within the sum of their circumradii.
    pub(super) fn set_reach(&mut self, ego: &BoxShape) {
        let ego_r = circumradius(&ego.rect_at(0.0, 0.0, 1.0, 0.0));
        let own_r = self.rects.iter().flatten().map(circumradius).fold(0.0, f64::max);
        let reach = ego_r + own_r;
        self.reach_sq_m2 = reach * reach;
    }
}

/// The radius of the circle through a rectangle's corners, about its centre [m].
fn circumradius(r: &Rect) -> f64 {
    (r.half_len * r.half_len + r.half_wid * r.half_wid).sqrt()
}

impl Samples<'_> {
    /// Lower bounds of the obstacle-cost terms 1/distance (run [`Samples::approx_rows`] first),
    /// summed over the samples in `order` (each below m; every obstacle at each), without the
    /// trigonometry of the published conversion. Positions use the tangent's unit normal and
    /// box axes the unit chord (the published heading rules: the last sample repeats the
    /// previous one, the heading fix is evaluated as published), so each box is within ~1e-10 m
    /// of the published one; a sample whose heading is not known that well (a chord under 1 mm)
    /// is bounded through the reference point, which lies in the ego box whatever its heading.
    /// The distance is at most the inscribed-circle bound plus [`APPROX_MARGIN_M`].
    ///
    /// Stops (returns [`Bound::Exceeds`]) as soon as `exceeds` holds for the running sum of the
    /// terms so far: a partial sum of non-negative terms, in any order within ~1e-14 of the
    /// same terms in the exact sum's order, which the caller's relative margin covers, so the
    /// order is free (the caller starts where the terms are likely large). Where the circles
    /// (or the reference point and an obstacle's circle) overlap by more than
    /// [`APPROX_MARGIN_M`], the published boxes overlap too: it stops with [`Bound::Collides`]
    /// at that sample. Each term is also written to `out` where the exact sum adds it (obstacle
    /// by obstacle, sample by sample; 0 for a non-finite obstacle box), for the second tier.
    #[inline(never)]
    pub(super) fn obstacle_cost_lower_bounds(
        &mut self,
        obstacles: &[Vec<Ends>],
        (ego_ends, ego_r): ([(f64, f64); 2], f64),
        order: impl Iterator<Item = usize>,
        out: &mut Vec<f64>,
        exceeds: impl Fn(f64) -> bool,
    ) -> Bound {
        let mut sum = 0.0;
        let m = self.m;
        let rows = self.approx.cut(m);
        let (x, y) = (rows.x, rows.y);
        reset_terms(out, obstacles.iter().map(Vec::len), m);
        for k in order {
            let (px, py) = (x[k], y[k]);
            // The ego's end circles, or its reference point (a circle of radius 0) where the
            // heading is not known well enough.
            let (ego_pts, r) = match rows.axis(k) {
                Some((ux, uy)) => (
                    ego_ends.map(|(bx, by)| (px + ux * bx - uy * by, py + uy * bx + ux * by)),
                    ego_r,
                ),
                None => ([(px, py); 2], 0.0),
            };
            let mut first = 0;
            for ends in obstacles {
                let at = first + k;
                first += ends.len().min(m);
                let Some(Some((o_ends, o_r))) = ends.get(k) else {
                    continue;
                };
                // The smallest of the four squared distances, with `<` (one `minsd` each): the
                // same value as `f64::min` bit for bit, since no square sum is NaN-taking or −0.
                let mut d2 = f64::INFINITY;
                for (ex, ey) in ego_pts {
                    for &(ox, oy) in o_ends {
                        let (dx, dy) = (ex - ox, ey - oy);
                        let v = dx * dx + dy * dy;
                        if v < d2 {
                            d2 = v;
                        }
                    }
                }
                let upper = d2.sqrt() - r - o_r + APPROX_MARGIN_M;
                if upper < 0.0 {
                    return Bound::Collides(k);
                }
                let term = if upper > 0.0 { 1.0 / upper } else { 0.0 };
                out[at] = term;
                sum += term;
                if exceeds(sum) {
                    return Bound::Exceeds;
                }
            }
        }
        Bound::Below
    }

    /// Tighter lower bounds than [`Samples::obstacle_cost_lower_bounds`] (after
    /// [`Samples::approx_rows`]), from the distance between the approximate rectangles
    /// ([`Rect::distance`], exact for disjoint rectangles up to rounding; for approximate boxes
    /// that overlap, the published boxes are within ~1e-10 m of touching or overlap too, and the
    /// candidate then collides or its term is huge, so any bound holds). `out` holds the terms
    /// of the first tier (run to [`Bound::Below`], so every one of them), and the running sum
    /// starts from theirs: each rectangle term computed, over the samples in `order` (every one
    /// below m, each at every obstacle), replaces its circle term in the sum and in `out`, so
    /// the sum is always one of lower bounds of every term and exceeds the bound sooner (the
    /// differences add a rounding of a few ulps of the sum per term, far inside the caller's
    /// relative margin). Stops early as [`Samples::obstacle_cost_lower_bounds`] does (`out`
    /// then mixes both tiers).
    #[inline(never)]
    pub(super) fn obstacle_cost_tight_bounds(
        &self,
        obstacles: &[ObstacleRects],
        ego: &BoxShape,
        order: impl Iterator<Item = usize>,
        out: &mut [f64],
        exceeds: impl Fn(f64) -> bool,
    ) -> Bound {
        let m = self.m;
        let rows = self.approx.cut(m);
        let (x, y) = (rows.x, rows.y);
        // Every term of the first tier, each replaced by its rectangle term below.
        let mut sum: f64 = out.iter().sum();
        for k in order {
            let e = rows.axis(k).map(|(ux, uy)| ego.rect_at(x[k], y[k], ux, uy));
            let mut first = 0;
            for ObstacleRects { rects, .. } in obstacles {
                let len = rects.len().min(m);
                if let Some(Some(o)) = rects.get(k) {
                    let upper = match &e {
                        Some(e) => e.distance(o),
                        // The reference point lies in the ego box: its distance to the rectangle.
                        None => o.distance_to_point(x[k], y[k]),
                    } + APPROX_MARGIN_M;
                    let term = if upper > 0.0 { 1.0 / upper } else { 0.0 };
                    sum += term - out[first + k];
                    out[first + k] = term;
                    if exceeds(sum) {
                        return Bound::Exceeds;
                    }
                }
                first += len;
            }
        }
        Bound::Below
    }

    /// The first sample in `order` at which the approximate ego box from the rows (run
    /// [`Samples::approx_rows`] first) proves a collision ([`first_proven_collision`]).
    pub(super) fn approx_collision(
        &self,
        obstacles: &[ObstacleRects],
        ego: &BoxShape,
        order: impl Iterator<Item = usize>,
    ) -> Option<usize> {
        let rows = self.approx.cut(self.m);
        first_proven_collision(obstacles, ego, order, |k| {
            rows.axis(k).map(|(ux, uy)| (rows.x[k], rows.y[k], ux, uy))
        })
    }

    /// [`Samples::approx_collision`] from [`Samples::approx_pose`], sample by sample (no rows):
    /// for the few samples tried first.
    #[inline]
    pub(super) fn approx_collision_near(
        &mut self,
        obstacles: &[ObstacleRects],
        ego: &BoxShape,
        order: impl Iterator<Item = usize>,
    ) -> Option<usize> {
        first_proven_collision(obstacles, ego, order, |k| self.approx_pose(k))
    }

    /// The approximate position and box axis of sample `k` < m (see
    /// [`Samples::obstacle_cost_lower_bounds`]), when its heading is the chord to the next
    /// sample (at least 1 mm long; the last sample repeats the previous one's) or the heading
    /// fix; None otherwise.
    #[inline(always)]
    pub(super) fn approx_pose(&mut self, k: usize) -> Option<(f64, f64, f64, f64)> {
        let mut at = |j: usize| {
            let [rx, ry, nx, ny] = self.refs.approx(self.slot, j, self.s, self.spline);
            (rx + self.d[j] * nx, ry + self.d[j] * ny)
        };
        let (x0, y0) = at(k);
        if let Some(line) = &self.fix {
            let (sin, cos) = line.heading(k).sin_cos();
            return Some((x0, y0, cos, sin));
        }
        let (xa, ya, xb, yb) = if k + 1 < self.m {
            let (x1, y1) = at(k + 1);
            (x0, y0, x1, y1)
        } else {
            let (xp, yp) = at(k.checked_sub(1)?);
            (xp, yp, x0, y0)
        };
        let (dx, dy) = (xb - xa, yb - ya);
        let len = (dx * dx + dy * dy).sqrt();
        (len >= APPROX_CHORD_MIN_M).then(|| (x0, y0, dx / len, dy / len))
    }

    /// Approximate positions and box axes of every sample (see
    /// [`Samples::obstacle_cost_lower_bounds`]): positions and unit chords of all samples in one
    /// branch-free pass ([`chord_rows`], vectorised), then the rare chords under 1 mm decided in
    /// sample order ([`short_chord_axis`], which reads the previous sample's axis).
    // Once per candidate that gets past the first proofs: kept out of line, so that the tracer
    // stays small enough to be inlined into the search (measured).
    #[inline(never)]
    pub(super) fn approx_rows(&mut self) {
        let m = self.m;
        let rows = &mut *self.approx;
        let refs = self.refs.approx_all(self.slot, self.s, self.spline);
        let tangent0 = refs.first().map_or((f64::NAN, f64::NAN), |&[_, _, nx, ny]| (ny, -nx));
        rows.resize(m);
        let (s, d) = (&self.s[..m], &self.d[..m]);
        chord_rows(refs, d, rows, self.fix.is_none());
        if let Some(line) = &self.fix {
            for k in 0..m {
                let (sin, cos) = line.heading(k).sin_cos();
                (rows.ux[k], rows.uy[k]) = (cos, sin);
            }
            rows.has_axis.fill(true);
            return;
        }
        let hold_previous = self.stationary == StationaryHeading::HoldPrevious;
        for k in 0..m.saturating_sub(1) {
            if rows.has_axis[k] {
                continue;
            }
            // The same chord as in `chord_rows`, bit for bit.
            let (dx, dy) = (rows.x[k + 1] - rows.x[k], rows.y[k + 1] - rows.y[k]);
            let len = (dx * dx + dy * dy).sqrt();
            let same = s[k].to_bits() == s[k + 1].to_bits() && d[k].to_bits() == d[k + 1].to_bits();
            let before = if k == 0 { Some(tangent0) } else { rows.axis(k - 1) };
            if let Some((ux, uy)) = short_chord_axis(same, len, hold_previous, before) {
                (rows.ux[k], rows.uy[k], rows.has_axis[k]) = (ux, uy, true);
            }
        }
        // The last sample repeats the previous one's axis (none for a single sample).
        if m >= 2 {
            (rows.ux[m - 1], rows.uy[m - 1]) = (rows.ux[m - 2], rows.uy[m - 2]);
            rows.has_axis[m - 1] = rows.has_axis[m - 2];
        } else if m == 1 {
            rows.has_axis[0] = false;
        }
    }
}

/// Positions of the rows (`rows` resized to the m = `refs.len()` samples: reference point
/// plus offset `d` along its unit normal) and, with `chords`, every sample's unit chord to the
/// next one with `has_axis` set where it is at least [`APPROX_CHORD_MIN_M`] long (a NaN chord
/// is not); the last sample's axis is left to the caller. One branch-free loop per row, which
/// the compiler vectorises (AVX2 when the CPU has it: `sqrtpd` and `divpd` give the scalar
/// bits lane by lane, and no multiply and add are fused).
#[inline]
fn chord_rows(refs: &[[f64; 4]], d: &[f64], rows: &mut ApproxRows, chords: bool) {
    let ApproxRows { x, y, ux, uy, has_axis } = rows;
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (just detected), the one feature `chord_rows_avx2` enables.
        #[allow(unsafe_code)]
        unsafe {
            chord_rows_avx2(refs, d, [x, y, ux, uy], has_axis, chords)
        };
        return;
    }
    chord_rows_portable(refs, d, [x, y, ux, uy], has_axis, chords);
}

/// [`chord_rows`] without target features (two samples a vector).
#[inline(never)]
fn chord_rows_portable(refs: &[[f64; 4]], d: &[f64], rows: [&mut [f64]; 4], has_axis: &mut [bool], chords: bool) {
    chord_rows_inline(refs, d, rows, has_axis, chords);
}

/// [`chord_rows`] compiled with AVX2 (four samples a vector). It enables no fused multiply-add.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn chord_rows_avx2(refs: &[[f64; 4]], d: &[f64], rows: [&mut [f64]; 4], has_axis: &mut [bool], chords: bool) {
    chord_rows_inline(refs, d, rows, has_axis, chords);
}

/// The body of [`chord_rows_portable`] and [`chord_rows_avx2`].
#[inline(always)]
fn chord_rows_inline(refs: &[[f64; 4]], d: &[f64], rows: [&mut [f64]; 4], has_axis: &mut [bool], chords: bool) {
    let [x, y, ux, uy] = rows;
    let m = refs.len();
    let (d, x, y) = (&d[..m], &mut x[..m], &mut y[..m]);
    for k in 0..m {
        let [rx, ry, nx, ny] = refs[k];
        x[k] = rx + d[k] * nx;
        y[k] = ry + d[k] * ny;
    }
    if !chords {
        return;
    }
    let n = m.saturating_sub(1);
    let (x0, x1, y0, y1) = (&x[..n], &x[1..=n], &y[..n], &y[1..=n]);
    let (ux, uy, has_axis) = (&mut ux[..n], &mut uy[..n], &mut has_axis[..n]);
    for k in 0..n {
        let (dx, dy) = (x1[k] - x0[k], y1[k] - y0[k]);
        let len = (dx * dx + dy * dy).sqrt();
        // Neither a repeated sample (whose chord is exactly 0) nor a stationary one (a step
        // under STATIONARY_STEP_M, far below): the unit chord.
        ux[k] = dx / len;
        uy[k] = dy / len;
        has_axis[k] = len >= APPROX_CHORD_MIN_M;
    }
}

/// The approximate axis of a sample whose chord to the next one is under
/// [`APPROX_CHORD_MIN_M`] (`len` long; `same`: the next sample repeats it bit for bit), where
/// `before` is the previous sample's axis (the lane tangent at sample 0). A sample repeating the
/// next one has a published chord of exactly (+0, +0): heading atan2(+0, +0) = 0, or the
/// previous heading with `hold_previous`, which also holds it for a stationary step.
#[cold]
#[inline(never)]
fn short_chord_axis(same: bool, len: f64, hold_previous: bool, before: Option<(f64, f64)>) -> Option<(f64, f64)> {
    let still = same || (hold_previous && len < STATIONARY_STEP_M * (1.0 - 1e-6));
    if still && hold_previous {
        before
    } else if same {
        Some((1.0, 0.0))
    } else {
        None
    }
}

/// Empties `out` for the obstacle-cost terms of obstacles with `lens` predicted boxes each, the
/// first `m` samples of each (obstacle by obstacle, sample by sample, as the exact sum adds
/// them), all 0.
fn reset_terms(out: &mut Vec<f64>, lens: impl Iterator<Item = usize>, m: usize) {
    out.clear();
    out.resize(lens.map(|len| len.min(m)).sum(), 0.0);
}

/// The first sample in `order` whose approximate ego pose `pose(k)` (reference point and unit
/// axis) places a box that overlaps an obstacle's rectangle by more than [`APPROX_MARGIN_M`]
/// ([`proves_overlap`]): the published boxes overlap there, so the candidate collides. None
/// proves nothing: samples without an approximate pose, NaN rows and overlaps within the
/// margin get no proof.
#[inline(always)]
fn first_proven_collision(
    obstacles: &[ObstacleRects],
    ego: &BoxShape,
    mut order: impl Iterator<Item = usize>,
    mut pose: impl FnMut(usize) -> Option<(f64, f64, f64, f64)>,
) -> Option<usize> {
    order.find(|&k| {
        let Some((px, py, ux, uy)) = pose(k) else {
            return false;
        };
        let e = ego.rect_at(px, py, ux, uy);
        obstacles.iter().any(|ob| {
            ob.rects
                .get(k)
                .copied()
                .flatten()
                .is_some_and(|o| proves_overlap(&e, &o, ob.reach_sq_m2))
        })
    })
}

/// Whether the approximate ego rectangle `ego` (within ~1e-10 m of the published box) overlaps
/// the obstacle rectangle `o` by more than [`APPROX_MARGIN_M`], which proves that the published
/// boxes overlap (their separating-axis test finds no gap). Rectangles whose centres are farther
/// apart than `reach_sq_m2` (the square of the sum of their circumradii or more, see
/// [`ObstacleRects::set_reach`]) are apart, and are not tested further.
#[inline(always)]
fn proves_overlap(ego: &Rect, o: &Rect, reach_sq_m2: f64) -> bool {
    let (dx, dy) = (o.cx - ego.cx, o.cy - ego.cy);
    dx * dx + dy * dy <= reach_sq_m2 && ego.sat_overlaps_by_more_than(o, APPROX_MARGIN_M)
}

/// Fills, per obstacle and time index, the end circles of its box and the box as a rectangle
/// (None for a non-finite box), with each obstacle's reach to the ego box `ego`, keeping the
/// rows' memory.
pub(super) fn prepare_obstacles(
    obstacles: &[PerceivedObstacle],
    ego: &BoxShape,
    obstacle_ends: &mut Vec<Vec<Ends>>,
    obstacle_rects: &mut Vec<ObstacleRects>,
) {
    obstacle_ends.resize_with(obstacles.len(), Vec::new);
    obstacle_rects.resize_with(obstacles.len(), ObstacleRects::default);
    for ((ends, rects), ob) in obstacle_ends.iter_mut().zip(obstacle_rects.iter_mut()).zip(obstacles) {
        ends.clear();
        ends.extend(ob.boxes.iter().map(|o| o.is_finite().then(|| o.inscribed_ends())));
        rects.rects.clear();
        rects
            .rects
            .extend(ob.boxes.iter().map(|o| o.is_finite().then(|| o.rect())));
        rects.set_reach(ego);
    }
}

#[cfg(test)]
mod tests;
