//! The sample tracer (planner-spec 4.6–4.8): one candidate's Cartesian samples converted on
//! demand (lane reference points shared between candidates), headings, ego boxes, the collision
//! test and the candidate's geometry (step lengths, curvature).
//!
//! A candidate is first tested against its longitudinal profile's collision certificates
//! ([`super::corridor`]: a sample and an interval of lateral offsets that put the pose point
//! inside an obstacle's box, learnt from the profile's earlier collisions), then with the
//! approximate geometry of [`super::bounds`] only:
//! collision proofs at a few samples nearest the last collision (sample by sample), the
//! approximate rows of the whole candidate, the first tier of the obstacle-cost lower bounds,
//! collision proofs at every other sample, the second tier. An approximate proof can only
//! reject; only a candidate that none rejects is converted the published way, and its exact
//! boxes get the published collision test at every sample (and then the exact obstacle cost),
//! so a candidate is accepted exactly when the published conversion accepts it.

use super::bounds::{ApproxRows, Bound, ObstacleRects, Tier};
use super::candidates::Profile1d;
use super::corridor::{self, Corridor};
use super::STATIONARY_STEP_M;
use crate::geometry::{wrap_angle, BoxShape, OrientedBox, Pose2, Turn, EGO_SIZE};
use crate::profile::{CurvatureAngle, StationaryHeading, Switches};
use crate::road::{SegmentCache, Spline2d};
use std::f64::consts::{FRAC_PI_2, PI};

/// Cartesian geometry of one candidate (planner-spec 4.6–4.7).
#[derive(Clone)]
pub(super) struct Geometry {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) yaw: Vec<f64>,
    pub(super) ds: Vec<f64>,
    pub(super) curvature: Vec<f64>,
}

/// Why tracing a candidate stopped early.
pub(super) enum TraceStop {
    /// Fewer than two samples inside the spline.
    OffSpline,
    Collision,
    /// A lower bound of its cost already exceeds the best full cost.
    Bounded,
}

/// The short-path heading correction of following paths (planner-spec 4.7): headings turn
/// linearly from the start heading to the lane heading at the last converted sample.
pub(super) struct HeadingFix<'a> {
    pub(super) yaw_start: f64,
    pub(super) horizon_s: f64,
    pub(super) n_inside: usize,
    pub(super) times: &'a [f64],
}

/// A [`HeadingFix`] with its end heading (the lane heading at the last converted sample) and
/// its turn rate.
pub(super) struct FixLine<'a> {
    pub(super) fix: HeadingFix<'a>,
    pub(super) yaw_end: f64,
    pub(super) rate: f64,
}

impl FixLine<'_> {
    /// The fixed heading at sample `k` [rad].
    #[inline]
    pub(super) fn heading(&self, k: usize) -> f64 {
        if k < self.fix.n_inside {
            wrap_angle(self.fix.yaw_start + self.rate * self.fix.times[k])
        } else {
            self.yaw_end
        }
    }
}

/// Lane reference points (position, heading, left normal) along the longitudinal profiles of
/// one lane, computed on demand sample by sample and shared by every candidate with that
/// profile: the velocity-keeping end offsets share their s(t), so the spline is evaluated once
/// per (T, v, sample), not per offset, and only at the samples a candidate actually needs.
#[derive(Debug, Default)]
pub(super) struct RefCache {
    /// Samples per profile.
    pub(super) n: usize,
    /// Per longitudinal profile: its slot, once a candidate with that profile was traced.
    pub(super) slot_of: Vec<Option<usize>>,
    /// Per slot: the number of leading samples inside the spline.
    pub(super) len: Vec<usize>,
    /// Per slot and sample (slot · n + k): the reference point, valid where `pts_known` says
    /// so. This row and `approx` only grow (a reset keeps their stale values, which no flag
    /// marks known), so a new slot writes its flags only.
    pub(super) pts: Vec<RefSample>,
    pub(super) pts_known: Vec<bool>,
    /// Per slot and sample: position and unit left normal from the tangent (no trigonometry;
    /// within ~1e-15 of the published normal), for lower bounds only; valid where
    /// `approx_known` says so.
    pub(super) approx: Vec<[f64; 4]>,
    pub(super) approx_known: Vec<bool>,
    /// Per slot: whether `approx` holds every sample inside the spline.
    pub(super) approx_complete: Vec<bool>,
    /// Per slot: the collision certificates of the profile (see [`super::corridor`]).
    pub(super) corridor: Vec<Corridor>,
    /// The lane spline's segment of the last [`RefCache::approx`] look-up (the samples a proof
    /// tries first lie close together); emptied with the cache, whose spline may change then.
    pub(super) near_seg: SegmentCache,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct RefSample {
    pub(super) x: f64,
    pub(super) y: f64,
    pub(super) yaw: f64,
    /// (cos, sin) of yaw + π/2, as the published conversion computes the normal.
    pub(super) nx: f64,
    pub(super) ny: f64,
}

impl RefSample {
    /// The value of a sample not yet computed (never read: see [`RefCache::pts_known`]).
    const NAN: RefSample = RefSample {
        x: f64::NAN,
        y: f64::NAN,
        yaw: f64::NAN,
        nx: f64::NAN,
        ny: f64::NAN,
    };
}

impl RefCache {
    /// Empties the cache for `profiles` profiles of `n` samples (keeping its memory).
    pub(super) fn reset(&mut self, profiles: usize, n: usize) {
        self.n = n;
        self.slot_of.clear();
        self.slot_of.resize(profiles, None);
        self.len.clear();
        self.pts_known.clear();
        self.approx_known.clear();
        self.approx_complete.clear();
        self.corridor.clear();
        self.near_seg = SegmentCache::default();
    }

    /// The slot of longitudinal profile `lon` (samples `s`), created on first use. The published
    /// conversion stops at the first sample outside the spline (planner-spec 4.6): only the
    /// leading samples inside it exist.
    #[inline]
    pub(super) fn slot(&mut self, lon: usize, s: &[f64], spline: &Spline2d) -> usize {
        match self.slot_of[lon] {
            Some(slot) => slot,
            None => self.new_slot(lon, s, spline),
        }
    }

    /// [`RefCache::slot`] for a profile without one yet (out of line: the look-up is the
    /// common case).
    #[inline(never)]
    fn new_slot(&mut self, lon: usize, s: &[f64], spline: &Spline2d) -> usize {
        let slot = self.len.len();
        self.len.push(spline.covered_prefix(s));
        let end = self.pts_known.len() + self.n;
        if self.pts.len() < end {
            self.pts.resize(end, RefSample::NAN);
            self.approx.resize(end, [f64::NAN; 4]);
        }
        self.pts_known.resize(end, false);
        self.approx_known.resize(end, false);
        self.approx_complete.push(false);
        self.corridor.push(Corridor::EMPTY);
        self.slot_of[lon] = Some(slot);
        slot
    }

    /// Position and unit left normal at sample `k` (< the slot's length), from the tangent
    /// (through [`RefCache::near_seg`]: the same values bit for bit as a look-up).
    #[inline]
    pub(super) fn approx(&mut self, slot: usize, k: usize, s: &[f64], spline: &Spline2d) -> [f64; 4] {
        let at = slot * self.n + k;
        if self.approx_known[at] {
            return self.approx[at];
        }
        let a = unit_normal(spline.position_tangent_cached(s[k], &mut self.near_seg));
        self.approx[at] = a;
        self.approx_known[at] = true;
        a
    }

    /// [`RefCache::approx`] at every sample inside the spline of the profile in `slot`, in one
    /// pass along the spline.
    pub(super) fn approx_all(&mut self, slot: usize, s: &[f64], spline: &Spline2d) -> &[[f64; 4]] {
        let (base, m) = (slot * self.n, self.len[slot]);
        let row = &mut self.approx[base..base + m];
        if !self.approx_complete[slot] {
            let known = &mut self.approx_known[base..base + m];
            let mut seg = SegmentCache::default();
            for ((a, known), &sk) in row.iter_mut().zip(known).zip(s).filter(|((_, known), _)| !**known) {
                *a = unit_normal(spline.position_tangent_cached(sk, &mut seg));
                *known = true;
            }
            self.approx_complete[slot] = true;
        }
        row
    }

    /// The reference point at sample `k` (< the slot's length) of the profile in `slot`.
    pub(super) fn get(&mut self, slot: usize, k: usize, s: &[f64], spline: &Spline2d) -> RefSample {
        let at = slot * self.n + k;
        if self.pts_known[at] {
            return self.pts[at];
        }
        // Held stops repeat their arc length bit for bit: the same input gives the same point.
        let prev = at - usize::from(k > 0);
        let r = if k > 0 && self.pts_known[prev] && s[k].to_bits() == s[k - 1].to_bits() {
            self.pts[prev]
        } else {
            let (x, y, yaw) = spline.position_heading(s[k]).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
            let (ny, nx) = (yaw + FRAC_PI_2).sin_cos();
            RefSample { x, y, yaw, nx, ny }
        };
        self.pts[at] = r;
        self.pts_known[at] = true;
        r
    }
}

/// Position and unit left normal from a position and tangent (X, Y, X′, Y′); NaN for None.
#[inline(always)]
fn unit_normal(point: Option<(f64, f64, f64, f64)>) -> [f64; 4] {
    match point {
        Some((x, y, dx, dy)) => {
            let norm = (dx * dx + dy * dy).sqrt();
            [x, y, -dy / norm, dx / norm]
        }
        None => [f64::NAN; 4],
    }
}

/// Per-lane scratch of the tracer: one candidate's samples, computed on demand (positions,
/// headings, ego boxes), and the sample at which the last rejected candidate collided.
#[derive(Debug, Default)]
pub(super) struct TraceScratch {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    /// Per sample: the number of the candidate whose position (heading) it holds, so that a
    /// new candidate forgets every sample by taking the next number, without clearing.
    pub(super) pos_known: Vec<u32>,
    pub(super) yaw: Vec<f64>,
    pub(super) yaw_known: Vec<u32>,
    /// The number of the candidate in hand (never 0: a fresh row holds 0).
    pub(super) current: u32,
    /// The published ego boxes of the last candidate converted the published way, one per
    /// sample (every sample once its trace succeeded).
    pub(super) ego_boxes: Vec<OrientedBox>,
    pub(super) approx: ApproxRows,
    pub(super) hint: Option<usize>,
}

/// One candidate's samples, converted on demand (planner-spec 4.6–4.7). Every value is computed
/// by the same arithmetic as a sample-by-sample conversion, so the order in which samples are
/// requested does not change any of them.
pub(super) struct Samples<'a> {
    pub(super) spline: &'a Spline2d,
    pub(super) d: &'a [f64],
    pub(super) s: &'a [f64],
    pub(super) refs: &'a mut RefCache,
    pub(super) slot: usize,
    /// Samples inside the spline.
    pub(super) m: usize,
    pub(super) stationary: StationaryHeading,
    pub(super) fix: Option<FixLine<'a>>,
    pub(super) x: &'a mut [f64],
    pub(super) y: &'a mut [f64],
    pub(super) pos_known: &'a mut [u32],
    pub(super) yaw: &'a mut [f64],
    pub(super) yaw_known: &'a mut [u32],
    /// The candidate's number in `pos_known` and `yaw_known`.
    pub(super) current: u32,
    pub(super) approx: &'a mut ApproxRows,
}

impl Samples<'_> {
    #[inline]
    pub(super) fn position(&mut self, k: usize) -> (f64, f64) {
        if self.pos_known[k] != self.current {
            let r = self.refs.get(self.slot, k, self.s, self.spline);
            self.x[k] = r.x + self.d[k] * r.nx;
            self.y[k] = r.y + self.d[k] * r.ny;
            self.pos_known[k] = self.current;
        }
        (self.x[k], self.y[k])
    }

    /// Lane heading at sample `k` [rad].
    #[inline]
    pub(super) fn ref_yaw(&mut self, k: usize) -> f64 {
        self.refs.get(self.slot, k, self.s, self.spline).yaw
    }

    #[inline]
    pub(super) fn chord_heading(&mut self, k: usize) -> f64 {
        let (x0, y0) = self.position(k);
        let (x1, y1) = self.position(k + 1);
        wrap_angle((y1 - y0).atan2(x1 - x0))
    }

    #[inline]
    pub(super) fn step_length(&mut self, k: usize) -> f64 {
        let (x0, y0) = self.position(k);
        let (x1, y1) = self.position(k + 1);
        let (dx, dy) = (x1 - x0, y1 - y0);
        (dx * dx + dy * dy).sqrt()
    }

    /// Heading of the ego box at sample `k` (planner-spec 4.7): the chord to the next sample;
    /// the last sample repeats the previous heading; with [`StationaryHeading::HoldPrevious`] a
    /// sample that does not move keeps the previous heading (the lane heading at sample 0);
    /// short following paths use the heading fix.
    pub(super) fn heading(&mut self, k: usize) -> f64 {
        if self.yaw_known[k] == self.current {
            return self.yaw[k];
        }
        if let Some(line) = &self.fix {
            let value = line.heading(k);
            self.yaw[k] = value;
            self.yaw_known[k] = self.current;
            return value;
        }
        // Walk back over the samples that copy their predecessor's heading.
        let mut j = k;
        let value = loop {
            if self.yaw_known[j] == self.current {
                break self.yaw[j];
            }
            if j + 1 >= self.m {
                j -= 1;
            } else if self.stationary == StationaryHeading::HoldPrevious && self.step_length(j) < STATIONARY_STEP_M {
                if j == 0 {
                    break wrap_angle(self.ref_yaw(0));
                }
                j -= 1;
            } else {
                break self.chord_heading(j);
            }
        };
        // Every sample from the one that fixed the value up to k copies it.
        for i in j..=k {
            self.yaw[i] = value;
            self.yaw_known[i] = self.current;
        }
        value
    }
}

/// Samples (nearest first to the last collision) tried for a collision proof sample by
/// sample, before the approximate rows of the whole candidate are computed.
const NEAR_HINT: usize = 3;

/// Samples visited by the collision proofs: `start`, then outwards (start + 1, start − 1,
/// start + 2, …), every one of 0..m exactly once.
pub(super) fn visit_order(start: usize, m: usize) -> VisitOrder {
    VisitOrder { start, m, i: 0 }
}

/// The iterator of [`visit_order`].
pub(super) struct VisitOrder {
    start: usize,
    m: usize,
    /// The next position in the order (0: `start`; odd: above it; even: below it).
    i: usize,
}

impl Iterator for VisitOrder {
    type Item = usize;

    #[inline]
    fn next(&mut self) -> Option<usize> {
        while self.i < 2 * self.m {
            let (i, offset) = (self.i, self.i.div_ceil(2));
            self.i += 1;
            let k = if i % 2 == 1 {
                Some(self.start + offset).filter(|&k| k < self.m)
            } else {
                self.start.checked_sub(offset)
            };
            if k.is_some() {
                return k;
            }
        }
        None
    }
}

/// Traces one candidate: Cartesian conversion, headings, ego boxes and the collision test at
/// every sample, stopping at the first collision found (planner-spec 4.6–4.8). `collides(k,
/// box)` tests the published ego box at sample k; `bounded(samples, tier)` runs one tier of the
/// obstacle-cost lower bounds. A colliding sample rejects the candidate whichever it is, so the
/// approximate collision proofs (see the module docs) try the samples nearest first to where
/// the last rejected candidate collided (neighbouring candidates collide at about the same
/// time); the proofs at the other samples come after the first tier of the bounds, or before it
/// with `proofs_first` (an order only); the published conversion and test then run only for a
/// candidate nothing rejected, at every sample. Its boxes are left in
/// `trace_scratch.ego_boxes`, in sample order.
// Eight distinct inputs (spline, the two profiles, their shared reference cache, the heading fix,
// switches, scratch, the collision oracle); bundling them would only hide what the function reads.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn trace_candidate(
    spline: &Spline2d,
    lat: &Profile1d,
    (lon_index, lon): (usize, &Profile1d),
    refs: &mut RefCache,
    fix: Option<HeadingFix<'_>>,
    switches: &Switches,
    scratch: &mut TraceScratch,
    (obstacle_rects, proofs_first): (&[ObstacleRects], bool),
    collides: impl FnMut(usize, &OrientedBox) -> bool,
    bounded: impl FnMut(&mut Samples<'_>, Tier) -> Bound,
) -> Result<Geometry, TraceStop> {
    let slot = refs.slot(lon_index, lon.value, spline);
    let m = refs.len[slot];
    if m < 2 {
        return Err(TraceStop::OffSpline);
    }
    // A certificate of the profile (the pose point inside an obstacle's box) proves the
    // collision with a few comparisons; a collision proven otherwise may give the profile one.
    let corridor = &refs.corridor[slot];
    if let Some(k) = corridor.proves(lat.value) {
        scratch.hint = Some(k);
        return Err(TraceStop::Collision);
    }
    let learns = corridor.wants_more();
    let traced = trace_samples(
        spline,
        lat,
        lon.value,
        (refs, slot, m),
        fix,
        switches,
        scratch,
        (obstacle_rects, proofs_first),
        collides,
        bounded,
    );
    if let (true, Err(TraceStop::Collision), Some(kc)) = (learns, &traced, scratch.hint) {
        corridor::learn(refs, slot, (lon.value, lat.value, spline), obstacle_rects, kc);
    }
    traced
}

/// [`trace_candidate`] of a candidate with `m` ≥ 2 samples inside the spline (its profile's
/// reference points in `slot` of `refs`) that no certificate of its profile rejected.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn trace_samples(
    spline: &Spline2d,
    lat: &Profile1d,
    s: &[f64],
    (refs, slot, m): (&mut RefCache, usize, usize),
    fix: Option<HeadingFix<'_>>,
    switches: &Switches,
    scratch: &mut TraceScratch,
    (obstacle_rects, proofs_first): (&[ObstacleRects], bool),
    collides: impl FnMut(usize, &OrientedBox) -> bool,
    mut bounded: impl FnMut(&mut Samples<'_>, Tier) -> Bound,
) -> Result<Geometry, TraceStop> {
    let n = s.len();
    let TraceScratch {
        x,
        y,
        pos_known,
        yaw,
        yaw_known,
        ego_boxes,
        hint,
        approx,
        current,
    } = scratch;
    // Values are read only where their number is the candidate's (boxes: once every sample was visited), so
    // the rows keep their memory and contents between candidates.
    for v in [&mut *x, &mut *y, &mut *yaw] {
        v.resize(n.max(v.len()), 0.0);
    }
    // A new candidate number forgets every sample (after 2^32 − 1 candidates the rows are
    // cleared and numbering restarts at 1).
    *current = current.wrapping_add(1);
    if *current == 0 {
        *current = 1;
        pos_known.fill(0);
        yaw_known.fill(0);
    }
    for v in [&mut *pos_known, &mut *yaw_known] {
        v.resize(n.max(v.len()), 0);
    }
    let ego_shape = BoxShape::new(EGO_SIZE, 0.0);
    let mut samples = Samples {
        spline,
        d: lat.value,
        s,
        refs,
        slot,
        m,
        stationary: switches.stationary_heading,
        fix: None,
        x,
        y,
        pos_known,
        yaw,
        yaw_known,
        current: *current,
        approx,
    };
    if let Some(f) = fix {
        let yaw_end = wrap_angle(samples.ref_yaw(m - 1));
        let rate = wrap_angle(yaw_end - f.yaw_start) / f.horizon_s;
        samples.fix = Some(FixLine { fix: f, yaw_end, rate });
    }
    // Nearest first to where the last rejected candidate collided, an approximate box (within
    // ~1e-10 m of the published one) that overlaps an obstacle's by more than the margin proves
    // a collision without the trigonometry of the published conversion; then the same proof at
    // every other sample, between the two tiers of the lower bounds of the obstacle cost.
    let start = hint.map_or(m - 1, |h| h.min(m - 1));
    let stop = |found: Bound, hint: &mut Option<usize>| match found {
        Bound::Below => None,
        Bound::Exceeds => Some(TraceStop::Bounded),
        Bound::Collides(k) => {
            *hint = Some(k);
            Some(TraceStop::Collision)
        }
    };
    // A collision proof is a `Bound::Collides` at its sample.
    let proven = |k: Option<usize>| k.map_or(Bound::Below, Bound::Collides);
    let near = visit_order(start, m).take(NEAR_HINT);
    if let Some(why) = stop(
        proven(samples.approx_collision_near(obstacle_rects, &ego_shape, near)),
        hint,
    ) {
        return Err(why);
    }
    samples.approx_rows();
    // The proofs at the other samples after the first tier of the bounds, or with
    // `proofs_first` before it.
    let others = || visit_order(start, m).skip(NEAR_HINT);
    if proofs_first {
        let found = proven(samples.approx_collision(obstacle_rects, &ego_shape, others()));
        if let Some(why) = stop(found, hint) {
            return Err(why);
        }
    }
    if let Some(why) = stop(bounded(&mut samples, Tier::Circles(start)), hint) {
        return Err(why);
    }
    if !proofs_first {
        let found = proven(samples.approx_collision(obstacle_rects, &ego_shape, others()));
        if let Some(why) = stop(found, hint) {
            return Err(why);
        }
    }
    if let Some(why) = stop(bounded(&mut samples, Tier::Rectangles(start)), hint) {
        return Err(why);
    }
    // No proof: the published conversion and collision test at every sample.
    published_boxes(&mut samples, &ego_shape, ego_boxes, hint, collides)?;
    Ok(geometry(&mut samples, m, switches.curvature_angle))
}

/// The published conversion and collision test at every sample inside the spline: the ego
/// boxes, in sample order, into `ego_boxes`, or the first collision (its sample into `hint`).
/// A held heading (a stationary ego, the samples past the fix line) repeats bit for bit: its
/// sine and cosine are taken once.
#[inline(always)]
fn published_boxes(
    samples: &mut Samples<'_>,
    ego_shape: &BoxShape,
    ego_boxes: &mut Vec<OrientedBox>,
    hint: &mut Option<usize>,
    mut collides: impl FnMut(usize, &OrientedBox) -> bool,
) -> Result<(), TraceStop> {
    ego_boxes.clear();
    let mut turn: Option<Turn> = None;
    for k in 0..samples.m {
        let heading = samples.heading(k);
        let t = Turn::reuse(turn, heading);
        turn = Some(t);
        let (px, py) = samples.position(k);
        let e = ego_shape.place_rotated(&Pose2::new(px, py, heading), t.sin, t.cos);
        if collides(k, &e) {
            *hint = Some(k);
            return Err(TraceStop::Collision);
        }
        ego_boxes.push(e);
    }
    Ok(())
}

/// The geometry of a traced candidate with `m` samples inside the spline: positions, headings,
/// step lengths and curvature (planner-spec 4.7).
fn geometry(samples: &mut Samples<'_>, m: usize, curvature_angle: CurvatureAngle) -> Geometry {
    // Step lengths and curvature from the finite-difference headings (uncorrected by the fix).
    let mut ds = Vec::with_capacity(m);
    let mut chord_yaw = Vec::with_capacity(m);
    for k in 0..m - 1 {
        ds.push(samples.step_length(k));
        chord_yaw.push(if samples.fix.is_none() {
            samples.heading(k)
        } else {
            samples.chord_heading(k)
        });
    }
    ds.push(ds[m - 2]);
    chord_yaw.push(chord_yaw[m - 2]);
    let mut curvature = Vec::with_capacity(m - 1);
    for (k, pair) in chord_yaw.windows(2).enumerate() {
        let mut delta = pair[1] - pair[0];
        match curvature_angle {
            CurvatureAngle::Fold => {
                if delta > FRAC_PI_2 {
                    delta -= PI;
                } else if delta < -FRAC_PI_2 {
                    delta += PI;
                }
            }
            CurvatureAngle::Wrap => delta = wrap_angle(delta),
        }
        curvature.push(if ds[k] > 0.1 { delta / ds[k] } else { 0.0 });
    }
    Geometry {
        x: samples.x[..m].to_vec(),
        y: samples.y[..m].to_vec(),
        yaw: samples.yaw[..m].to_vec(),
        ds,
        curvature,
    }
}

/// A random 180 m lane spline that wiggles by up to ±15 m (tests of the tracer and its proofs).
#[cfg(test)]
pub(super) fn random_lane_spline(rng: &mut impl rand::Rng) -> Spline2d {
    let wiggle = rng.random_range(-15.0..15.0);
    let points = [
        [0.0, 0.0],
        [30.0, wiggle],
        [70.0, -wiggle],
        [120.0, wiggle * 0.5],
        [180.0, 0.0],
    ];
    Spline2d::new(&points, crate::road::WaypointFilter::DedupeOnly).expect("valid spline")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visit_order_visits_every_sample_once_outwards_from_the_start_issue15() {
        for m in 1..12 {
            for start in 0..m {
                let order: Vec<usize> = visit_order(start, m).collect();
                let mut sorted = order.clone();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..m).collect::<Vec<_>>());
                assert_eq!(order[0], start);
                let dist: Vec<usize> = order.iter().map(|&k| k.abs_diff(start)).collect();
                assert!(dist.windows(2).all(|w| w[0] <= w[1]));
            }
        }
    }

    #[test]
    fn slot_lengths_are_the_leading_samples_the_spline_covers_issue15() {
        use crate::road::WaypointFilter;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
        let points = [[0.0, 0.0], [40.0, 5.0], [90.0, -5.0], [140.0, 0.0]];
        let spline = Spline2d::new(&points, WaypointFilter::DedupeOnly).expect("valid spline");
        let (lo, hi) = (spline.s_start(), spline.s_end());
        let special = [
            lo,
            hi,
            -0.0,
            0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            hi + 1e-12,
        ];
        let (n, mut cut) = (30, 0);
        let mut refs = RefCache::default();
        for case in 0..2_000 {
            refs.reset(1, n);
            // Arc lengths in and around the range, in any order, a few of them special.
            let s: Vec<f64> = (0..n)
                .map(|_| match rng.random_range(0..40) {
                    0 => special[rng.random_range(0..special.len())],
                    _ => rng.random_range(lo - 2.0..hi + 2.0) * if case % 2 == 0 { 0.5 } else { 1.0 },
                })
                .collect();
            let slot = refs.slot(0, &s, &spline);
            let published = s.iter().take_while(|&&v| spline.covers(v)).count();
            assert_eq!(refs.len[slot], published, "case {case}: {s:?}");
            cut += usize::from(published < n);
        }
        assert!(cut > 500, "{cut}");
    }

    #[test]
    fn approximate_reference_points_in_any_order_are_the_look_up_ones_issue15() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let n = 50;
        let mut refs = RefCache::default();
        let mut checked = 0;
        for case in 0..200 {
            // A new spline per lane: the cache is reset in between, as for every lane.
            let spline = random_lane_spline(&mut rng);
            refs.reset(2, n);
            let profiles: Vec<Vec<f64>> = (0..2)
                .map(|_| {
                    let (s0, v) = (rng.random_range(0.0..40.0), rng.random_range(0.0..30.0));
                    (0..n).map(|k| s0 + v * 0.1 * k as f64).collect()
                })
                .collect();
            for _ in 0..40 {
                // Samples in any order, across profiles and segments, each tried again later.
                let lon = rng.random_range(0..2);
                let s = &profiles[lon];
                let slot = refs.slot(lon, s, &spline);
                if refs.len[slot] == 0 {
                    continue;
                }
                let k = rng.random_range(0..refs.len[slot]);
                let approx = refs.approx(slot, k, s, &spline).map(f64::to_bits);
                let looked_up = unit_normal(spline.position_tangent(s[k])).map(f64::to_bits);
                assert_eq!(approx, looked_up, "case {case}, s = {}", s[k]);
                checked += 1;
            }
            for (lon, s) in profiles.iter().enumerate() {
                let slot = refs.slot(lon, s, &spline);
                let all: Vec<[u64; 4]> = refs
                    .approx_all(slot, s, &spline)
                    .iter()
                    .map(|a| a.map(f64::to_bits))
                    .collect();
                for (k, a) in all.iter().enumerate() {
                    assert_eq!(*a, unit_normal(spline.position_tangent(s[k])).map(f64::to_bits));
                }
            }
        }
        assert!(checked > 5_000, "{checked}");
    }
}
