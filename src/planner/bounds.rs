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
    pub(super) fn obstacle_cost_lower_bounds(
        &mut self,
        obstacles: &[Vec<Ends>],
        (ego_ends, ego_r): ([(f64, f64); 2], f64),
        order: impl Iterator<Item = usize>,
        out: &mut Vec<f64>,
        exceeds: impl Fn(f64) -> bool,
    ) -> Bound {
        let mut sum = 0.0;
        let (x, y, axis) = (&self.approx.x, &self.approx.y, &self.approx.axis);
        let m = self.m;
        reset_terms(out, obstacles.iter().map(Vec::len), m);
        for k in order {
            let (px, py) = (x[k], y[k]);
            // The ego's end circles, or its reference point (a circle of radius 0) where the
            // heading is not known well enough.
            let (ego_pts, r) = match axis[k] {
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
    pub(super) fn obstacle_cost_tight_bounds(
        &self,
        obstacles: &[ObstacleRects],
        ego: &BoxShape,
        order: impl Iterator<Item = usize>,
        out: &mut [f64],
        exceeds: impl Fn(f64) -> bool,
    ) -> Bound {
        let ApproxRows { x, y, axis } = &*self.approx;
        let m = self.m;
        // Every term of the first tier, each replaced by its rectangle term below.
        let mut sum: f64 = out.iter().sum();
        for k in order {
            let e = axis[k].map(|(ux, uy)| ego.rect_at(x[k], y[k], ux, uy));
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
        let ApproxRows { x, y, axis } = &*self.approx;
        first_proven_collision(obstacles, ego, order, |k| axis[k].map(|(ux, uy)| (x[k], y[k], ux, uy)))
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
    /// [`Samples::obstacle_cost_lower_bounds`]).
    // Once per candidate that gets past the first proofs: kept out of line, so that the tracer
    // stays small enough to be inlined into the search (measured).
    #[inline(never)]
    pub(super) fn approx_rows(&mut self) {
        let m = self.m;
        let ApproxRows { x, y, axis } = &mut *self.approx;
        let refs = self.refs.approx_all(self.slot, self.s, self.spline);
        let tangent0 = refs.first().map_or((f64::NAN, f64::NAN), |&[_, _, nx, ny]| (ny, -nx));
        // Each row rewritten by one `extend` of an exactly sized iterator (one capacity check
        // per row, not one per sample).
        x.clear();
        x.extend(refs.iter().zip(self.d).map(|(&[rx, _, nx, _], d)| rx + d * nx));
        y.clear();
        y.extend(refs.iter().zip(self.d).map(|(&[_, ry, _, ny], d)| ry + d * ny));
        axis.clear();
        if let Some(line) = &self.fix {
            axis.extend((0..m).map(|k| {
                let (sin, cos) = line.heading(k).sin_cos();
                Some((cos, sin))
            }));
            return;
        }
        let (s, d) = (&self.s[..m], &self.d[..m]);
        let hold_previous = self.stationary == StationaryHeading::HoldPrevious;
        // The previous sample's axis (the last sample and held samples repeat it).
        let mut previous: Option<(f64, f64)> = None;
        axis.extend(x.windows(2).zip(y.windows(2)).enumerate().map(|(k, (xs, ys))| {
            let (dx, dy) = (xs[1] - xs[0], ys[1] - ys[0]);
            let len = (dx * dx + dy * dy).sqrt();
            previous = if len >= APPROX_CHORD_MIN_M {
                // Neither a repeated sample (whose chord is exactly 0) nor a stationary one
                // (a step under STATIONARY_STEP_M, far below): the unit chord.
                Some((dx / len, dy / len))
            } else {
                let same = s[k].to_bits() == s[k + 1].to_bits() && d[k].to_bits() == d[k + 1].to_bits();
                short_chord_axis(same, len, hold_previous, if k == 0 { Some(tangent0) } else { previous })
            };
            previous
        }));
        if m > 0 {
            axis.push(previous);
        }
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
mod tests {
    use super::*;
    use crate::geometry::{wrap_angle, BoxSize, OrientedBox, Pose2, EGO_SIZE};
    use crate::planner::trace::{visit_order, FixLine, HeadingFix, RefCache};
    use crate::road::{Spline2d, WaypointFilter};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    const N: usize = 51;

    /// One random candidate along a random curved lane: a profile that stops (held samples
    /// repeat bit for bit) or keeps going, lateral offsets that ease from one value to another,
    /// and the rows a [`Samples`] borrows.
    struct Candidate {
        spline: Spline2d,
        s: Vec<f64>,
        d: Vec<f64>,
        times: Vec<f64>,
        refs: RefCache,
        slot: usize,
        rows: [Vec<f64>; 3],
        known: [Vec<u32>; 2],
        approx: ApproxRows,
        fix: Option<(f64, f64, usize)>,
    }

    impl Candidate {
        fn random(rng: &mut ChaCha8Rng, with_fix: bool) -> Self {
            let wiggle = rng.random_range(-15.0..15.0);
            let points = [
                [0.0, 0.0],
                [40.0, wiggle],
                [90.0, -wiggle * 0.5],
                [150.0, wiggle],
                [220.0, 0.0],
            ];
            let spline = Spline2d::new(&points, WaypointFilter::DedupeOnly).expect("valid spline");
            let (v, stop_at) = (rng.random_range(0.0..20.0), rng.random_range(10..N + 10));
            let (d0, d1) = (rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0));
            let times: Vec<f64> = (0..N).map(|k| k as f64 * 0.1).collect();
            let s: Vec<f64> = (0..N).map(|k| 5.0 + v * times[k.min(stop_at)]).collect();
            let d = (0..N)
                .map(|k| {
                    let u = (k.min(stop_at) as f64 / N as f64).min(1.0);
                    d0 + (d1 - d0) * u * u * (3.0 - 2.0 * u)
                })
                .collect();
            let mut refs = RefCache::default();
            refs.reset(1, N);
            let slot = refs.slot(0, &s, &spline);
            let m = refs.len[slot];
            let fix = with_fix.then(|| {
                let start = rng.random_range(-0.5..0.5);
                (start, rng.random_range(0.5..5.0), rng.random_range(1..=m))
            });
            Candidate {
                spline,
                s,
                d,
                times,
                refs,
                slot,
                rows: [vec![0.0; N], vec![0.0; N], vec![0.0; N]],
                known: [vec![0; N], vec![0; N]],
                approx: ApproxRows::default(),
                fix,
            }
        }

        fn samples(&mut self, stationary: StationaryHeading) -> Samples<'_> {
            let [x, y, yaw] = &mut self.rows;
            let [pos_known, yaw_known] = &mut self.known;
            let mut samples = Samples {
                spline: &self.spline,
                d: &self.d,
                s: &self.s,
                refs: &mut self.refs,
                slot: self.slot,
                m: 0,
                stationary,
                fix: None,
                x,
                y,
                pos_known,
                yaw,
                yaw_known,
                current: 1,
                approx: &mut self.approx,
            };
            samples.m = samples.refs.len[self.slot];
            if let Some((yaw_start, horizon_s, n_inside)) = self.fix {
                let fix = HeadingFix {
                    yaw_start,
                    horizon_s,
                    n_inside,
                    times: &self.times,
                };
                let yaw_end = wrap_angle(samples.ref_yaw(samples.m - 1));
                let rate = wrap_angle(yaw_end - fix.yaw_start) / fix.horizon_s;
                samples.fix = Some(FixLine { fix, yaw_end, rate });
            }
            samples.approx_rows();
            samples
        }
    }

    /// The published ego box at sample k.
    fn published_box(samples: &mut Samples<'_>, k: usize) -> (Pose2, OrientedBox) {
        let (px, py) = samples.position(k);
        let pose = Pose2::new(px, py, samples.heading(k));
        (pose, BoxShape::new(EGO_SIZE, 0.0).place(&pose))
    }

    fn stationary(case: usize) -> StationaryHeading {
        if case.is_multiple_of(2) {
            StationaryHeading::Chord
        } else {
            StationaryHeading::HoldPrevious
        }
    }

    #[test]
    fn approximate_collision_proofs_never_claim_what_the_published_test_rejects_issue15() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        let ego = BoxShape::new(EGO_SIZE, 0.0);
        let (mut proofs, mut touching) = (0, 0);
        for case in 0..60 {
            let mut cand = Candidate::random(&mut rng, case % 3 == 0);
            let mut samples = cand.samples(stationary(case));
            for k in 0..samples.m {
                let (pose, e) = published_box(&mut samples, k);
                let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
                for trial in 0..12 {
                    let size = BoxSize {
                        length: rng.random_range(1.0..6.0),
                        width: rng.random_range(0.5..3.0),
                    };
                    let obstacle = if trial < 6 {
                        // Anywhere near the ego box, any heading.
                        let (dx, dy) = (rng.random_range(-6.0..9.0), rng.random_range(-5.0..5.0));
                        Pose2::new(pose.x + dx, pose.y + dy, rng.random_range(-PI..PI))
                    } else {
                        // Touching the published box ahead of it or beside it, facing the same
                        // way, the gap within ±2 µm (half of them within ±1 nm).
                        let gap = if trial % 2 == 0 { 2e-6 } else { 1e-9 } * rng.random_range(-1.0..1.0);
                        touching += 1;
                        if trial < 9 {
                            let ahead = EGO_SIZE.length + gap;
                            Pose2::new(pose.x + c * ahead, pose.y + s * ahead, pose.yaw)
                        } else {
                            let side = EGO_SIZE.width / 2.0 + size.width / 2.0 + gap;
                            Pose2::new(pose.x - s * side, pose.y + c * side, pose.yaw)
                        }
                    };
                    let o = OrientedBox::from_rear_pose(&obstacle, size, 0.0);
                    let mut row = ObstacleRects {
                        rects: vec![None; N],
                        reach_sq_m2: 0.0,
                    };
                    row.rects[k] = Some(o.rect());
                    row.set_reach(&ego);
                    let rows = [row];
                    let by_rows = samples.approx_collision(&rows, &ego, std::iter::once(k)).is_some();
                    let near = samples.approx_collision_near(&rows, &ego, std::iter::once(k)).is_some();
                    let published = !e.circles_apart(&o) && e.overlaps(&o);
                    assert!(!by_rows || published, "rows proof without a published overlap at {k}");
                    assert!(!near || published, "pose proof without a published overlap at {k}");
                    proofs += usize::from(by_rows) + usize::from(near);
                }
            }
        }
        // The proofs are exercised, not vacuous.
        assert!(proofs > 10_000, "only {proofs} proofs");
        assert!(touching > 10_000);
    }

    #[test]
    fn stored_reach_never_filters_out_an_overlap_the_separating_axis_test_proves_issue15() {
        let mut rng = ChaCha8Rng::seed_from_u64(18);
        let ego = BoxShape::new(EGO_SIZE, 0.0);
        let (mut proofs, mut filtered) = (0, 0);
        for _ in 0..20_000 {
            let (x, y, yaw) = (
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
                rng.random_range(-PI..PI),
            );
            let e = ego.rect_at(x, y, yaw.cos(), yaw.sin());
            // One obstacle of predicted boxes of different sizes (the reach takes the largest),
            // anywhere near the ego box, some of them non-finite.
            let rects = (0..3)
                .map(|j| {
                    let size = BoxSize {
                        length: rng.random_range(0.5..7.0),
                        width: rng.random_range(0.3..3.0),
                    };
                    let (dx, dy) = (rng.random_range(-8.0..8.0), rng.random_range(-6.0..6.0));
                    let pose = Pose2::new(
                        x + dx,
                        y + dy,
                        if j == 2 { f64::NAN } else { rng.random_range(-PI..PI) },
                    );
                    let o = OrientedBox::from_rear_pose(&pose, size, 0.0);
                    o.is_finite().then(|| o.rect())
                })
                .collect();
            let mut ob = ObstacleRects {
                rects,
                reach_sq_m2: 0.0,
            };
            ob.set_reach(&ego);
            for o in ob.rects.iter().flatten() {
                let sat = e.sat_overlaps_by_more_than(o, APPROX_MARGIN_M);
                assert_eq!(proves_overlap(&e, o, ob.reach_sq_m2), sat, "{e:?} {o:?}");
                proofs += usize::from(sat);
                let (dx, dy) = (o.cx - e.cx, o.cy - e.cy);
                filtered += usize::from(dx * dx + dy * dy > ob.reach_sq_m2);
            }
        }
        // Both the proofs and the filter are exercised.
        assert!(
            proofs > 2_000 && filtered > 2_000,
            "{proofs} proofs, {filtered} filtered"
        );
    }

    #[test]
    fn approximate_rows_stay_within_1e_9_of_the_published_poses_issue15() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (mut axes, mut held) = (0, 0);
        for case in 0..300 {
            let mut cand = Candidate::random(&mut rng, case % 3 == 0);
            let mut samples = cand.samples(stationary(case));
            let rows = (
                samples.approx.x.clone(),
                samples.approx.y.clone(),
                samples.approx.axis.clone(),
            );
            for k in 0..samples.m {
                let (px, py) = samples.position(k);
                assert!(
                    (rows.0[k] - px).abs() < 1e-9 && (rows.1[k] - py).abs() < 1e-9,
                    "case {case} sample {k}"
                );
                // Samples repeating the next one take the rows' slow path.
                held += usize::from(k + 1 < samples.m && samples.s[k].to_bits() == samples.s[k + 1].to_bits());
                let Some((ux, uy)) = rows.2[k] else {
                    continue;
                };
                let yaw = samples.heading(k);
                let err = (ux - yaw.cos()).abs() + (uy - yaw.sin()).abs();
                assert!(
                    err < 1e-9,
                    "case {case} sample {k}: axis ({ux}, {uy}), published heading {yaw}"
                );
                axes += 1;
            }
        }
        assert!(axes > 5_000 && held > 1_000, "{axes} axes, {held} held");
    }

    #[test]
    fn both_tiers_bound_the_published_obstacle_cost_from_below_in_any_order_issue15() {
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        let ego = BoxShape::new(EGO_SIZE, 0.0);
        let (mut apart, mut collides) = (0, 0);
        for case in 0..200 {
            let mut cand = Candidate::random(&mut rng, case % 3 == 0);
            let mut samples = cand.samples(stationary(case));
            let m = samples.m;
            // Obstacles keeping a random offset from the published ego pose (some cases
            // close enough to touch or collide), some predicted boxes non-finite.
            let published: Vec<OrientedBox> = (0..m).map(|k| published_box(&mut samples, k).1).collect();
            let obstacles: Vec<PerceivedObstacle> = (0..3)
                .map(|_| {
                    let (along, across) = (rng.random_range(-8.0..8.0), rng.random_range(-4.5..4.5));
                    let (turn, len) = (rng.random_range(-0.3..0.3), rng.random_range(20..N + 5));
                    let boxes = (0..len.min(N))
                        .map(|k| {
                            let e = published[k.min(m - 1)].rect();
                            let (c, s) = (e.ux, e.uy);
                            let (x, y) = (e.cx + c * along - s * across, e.cy + s * along + c * across);
                            let yaw = if k % 17 == 16 { f64::NAN } else { s.atan2(c) + turn };
                            let size = BoxSize {
                                length: 4.0,
                                width: 2.0,
                            };
                            OrientedBox::from_rear_pose(&Pose2::new(x, y, yaw), size, 0.2)
                        })
                        .collect();
                    PerceivedObstacle {
                        lane_ids: vec![0],
                        pose: Pose2::new(0.0, 0.0, 0.0),
                        following_speed: 0.0,
                        boxes,
                    }
                })
                .collect();
            let (mut ends, mut rects) = (Vec::new(), Vec::new());
            prepare_obstacles(&obstacles, &ego, &mut ends, &mut rects);
            // The published terms, in the exact sum's order.
            let (mut terms, mut hit) = (Vec::new(), false);
            for ob in &obstacles {
                for (e, o) in published.iter().zip(&ob.boxes) {
                    hit |= !e.circles_apart(o) && e.overlaps(o);
                    let dist = e.distance(o);
                    terms.push(if dist.is_finite() && dist > 0.0 {
                        1.0 / dist
                    } else {
                        0.0
                    });
                }
            }
            let exact: f64 = terms.iter().sum();
            let exceeds = |sum: f64| sum * (1.0 - 1e-9) > exact;
            let start = rng.random_range(0..m);
            let order = || visit_order(start, m);
            let mut out = Vec::new();
            let tier1 = samples.obstacle_cost_lower_bounds(&ends, ego.inscribed_circles(), order(), &mut out, exceeds);
            let tier2 = samples.obstacle_cost_tight_bounds(&rects, &ego, order(), &mut out, exceeds);
            if hit {
                collides += 1;
                continue;
            }
            apart += 1;
            assert_eq!(tier1, Bound::Below, "case {case}");
            assert_eq!(tier2, Bound::Below, "case {case}");
            assert_eq!(out.len(), terms.len());
            for (j, (&lower, &published)) in out.iter().zip(&terms).enumerate() {
                assert!(
                    lower <= published * (1.0 + 1e-9),
                    "case {case} term {j}: {lower} > {published}"
                );
            }
        }
        assert!(apart > 50 && collides > 10, "{apart} apart, {collides} colliding");
    }
}
