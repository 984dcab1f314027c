//! The per-lane Frenet optimal-trajectory sampler (Werling et al. 2010; the published
//! implementation of Zhu et al. 2023, planner-spec sections 4 and 6): velocity-keeping and
//! following/stopping candidates, feasibility, the exact published cost, selection within and
//! across lanes, and the extraction of the next planned state (planner-spec 7.3).
//!
//! The planner sees only [`PlanRequest`]: the lane and obstacles as perceived in the planning
//! frame, and the *estimated* start state. It never sees the truth.
//!
//! Selection is exact branch-and-bound: every candidate's lateral and longitudinal cost is
//! computed from its Frenet profile alone (cheap), candidates are visited in ascending cheap
//! cost, and the expensive part (Cartesian conversion, collision check, obstacle cost, which is
//! non-negative) stops once the next cheap cost exceeds the best full cost. The result is the
//! same candidate an exhaustive search picks, with the same tie rule.

use crate::geometry::{wrap_angle, BoxShape, OrientedBox, Pose2, Rect};
use crate::poly::{time_powers, Poly5, Prepared, TimePowers};
use crate::profile::{
    CurvatureAngle, LateralOffsets, LeaderSelection, LimitCompare, Profile, StationaryHeading, Switches, TimeGrid,
};
use crate::road::{to_cartesian, to_frenet, CartesianState, FrenetState, Spline2d, Twist};
use crate::scene::{StopTarget, EGO_SIZE};
use std::f64::consts::{FRAC_PI_2, PI};

/// Steps shorter than this count as "no motion" for [`StationaryHeading::HoldPrevious`] [m].
const STATIONARY_STEP_M: f64 = 1e-6;
/// Trajectory length of every candidate [s] (planner-spec 1.4).
pub const TRAJECTORY_LENGTH_S: f64 = 5.0;
/// Paths whose Frenet s advances less than this are "short" (planner-spec 4.7, 7.3) [m].
const SHORT_PATH_M: f64 = 10.0;
/// Following time gaps [s] and the one the end-s cost aims at (planner-spec 6.2).
const FOLLOW_GAPS_S: [f64; 5] = [2.0, 2.5, 3.0, 3.5, 4.0];
const FOLLOW_TARGET_GAP_S: f64 = 3.0;
/// Smallest leader speed used in the gap formula [m/s].
const MIN_LEADER_SPEED: f64 = 3.0;
/// Leader search window [s] (times max(v_lead, v_ego, 1 m/s)).
const LEADER_WINDOW_S: f64 = 20.0;
/// Following horizon sampling step and half window [s].
const FOLLOW_T_STEP_S: f64 = 0.1;
const FOLLOW_T_HALF_WINDOW_S: f64 = 1.0;

/// Longitudinal mode of a path. The numbers are the published log's tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Following / stopping behind a leader or at a stop point (tag 1).
    Following = 1,
    /// Velocity keeping (tag 2).
    VelocityKeeping = 2,
}

impl Mode {
    /// The short label used in traces: `FLW` or `VK`.
    pub fn label(self) -> &'static str {
        match self {
            Mode::Following => "FLW",
            Mode::VelocityKeeping => "VK",
        }
    }
}

/// An obstacle as perceived in the planning frame.
#[derive(Debug, Clone)]
pub struct PerceivedObstacle {
    /// Lanes the obstacle was assigned to at start-up.
    pub lane_ids: Vec<usize>,
    /// Rear-centre pose in the planning frame.
    pub pose: Pose2,
    /// Forward speed used for following [m/s] (the profile decides which speed this is).
    pub following_speed: f64,
    /// Predicted inflated boxes in the planning frame, index k ↔ t_k after now.
    pub boxes: Vec<OrientedBox>,
}

/// A lane as perceived in the planning frame.
#[derive(Debug, Clone, Copy)]
pub struct LaneView<'a> {
    pub id: usize,
    /// Lane width [m].
    pub width: f64,
    /// Centre-line spline in the planning frame.
    pub spline: &'a Spline2d,
}

/// Everything the sampler may use for one lane.
#[derive(Debug, Clone, Copy)]
pub struct PlanRequest<'a> {
    pub lane: LaneView<'a>,
    pub obstacles: &'a [PerceivedObstacle],
    /// Estimated planning start state in the planning frame.
    pub start: &'a CartesianState,
    /// The lane of the previously selected path (None before any: then every lane pays).
    pub previous_lane: Option<usize>,
    /// Desired cruise speed [m/s].
    pub target_speed: f64,
    /// A scene's fixed stop point, if any.
    pub stop_target: Option<StopTarget>,
}

/// Cost terms of a path (planner-spec 4.9). Raw terms are unweighted; `c_lat`, `c_lon`, `total`
/// are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Costs {
    pub c_d: f64,
    pub c_ed: f64,
    pub c_d_dot: f64,
    pub c_d_ddot: f64,
    pub c_d_dddot: f64,
    pub c_lat: f64,
    pub c_s_ddot: f64,
    pub c_s_dddot: f64,
    /// Horizon T [s].
    pub horizon_s: f64,
    /// |target speed − ṡ_end| (velocity keeping) [m/s].
    pub end_speed_error: f64,
    /// |s_target − s_end| (following) [m].
    pub end_s_error: f64,
    pub c_eff: f64,
    pub c_lon: f64,
    /// Σ 1/distance to obstacles [1/m].
    pub c_o: f64,
    /// |lane − previous lane| (only on a lane's best).
    pub c_lane: f64,
    pub total: f64,
}

/// A planned path in the planning frame, with its Frenet profile (51 samples) and its
/// Cartesian geometry (fewer samples if truncated at the road end).
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    pub lane_id: usize,
    pub mode: Mode,
    /// End offset [m] (VK) or 0 (FLW).
    pub d_end: f64,
    /// End speed [m/s] (VK) or stop point s_f [m] (FLW).
    pub end_value: f64,
    pub t: Vec<f64>,
    pub d: Vec<f64>,
    pub d_d: Vec<f64>,
    pub d_dd: Vec<f64>,
    pub d_ddd: Vec<f64>,
    pub s: Vec<f64>,
    pub s_d: Vec<f64>,
    pub s_dd: Vec<f64>,
    pub s_ddd: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub yaw: Vec<f64>,
    pub ds: Vec<f64>,
    pub curvature: Vec<f64>,
    pub costs: Costs,
}

/// Why candidates were rejected or skipped in one lane (planner-spec 4.8). Each rejected
/// candidate counts once: kinematic limits first, then collision (tested while tracing), then
/// curvature and yaw rate. The published code tests curvature before collision; the set of
/// rejected candidates is the same, only the reason recorded for a path failing both differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CandidateCounts {
    pub generated: u32,
    pub too_fast: u32,
    pub too_much_accel: u32,
    pub too_curved: u32,
    pub yaw_rate: u32,
    pub collision: u32,
    /// Fewer than two Cartesian samples (entirely past the road end).
    pub off_spline: u32,
    /// Fully evaluated (Cartesian + collision + obstacle cost).
    pub evaluated: u32,
    /// Never fully evaluated: their cheap cost already exceeded the best full cost.
    pub pruned: u32,
    /// Never fully evaluated: their cheap cost plus a lower bound of their obstacle cost
    /// exceeded the best full cost (whether they collide is then never decided).
    pub bounded: u32,
}

/// The result of planning one lane.
#[derive(Debug, Clone)]
pub struct LanePlan {
    /// The lane's best path with the lane-change cost added, or None if nothing is feasible.
    pub best: Option<Path>,
    pub counts: CandidateCounts,
    /// Arc length of the lane's leader, if it had one (and so following candidates) [m].
    pub leader_s: Option<f64>,
    /// With `collect_all`: the cheapest feasible candidate per end offset (planner-spec 4.12).
    pub per_offset: Vec<Path>,
}

/// A one-dimensional sampled profile (lateral d(t) or longitudinal s(t)), borrowed from its
/// [`Profiles`] store.
#[derive(Debug, Clone, Copy)]
struct Profile1d<'a> {
    value: &'a [f64],
    first: &'a [f64],
    second: &'a [f64],
    third: &'a [f64],
    /// Weighted lateral or longitudinal cost (c_lat or c_lon).
    cost: f64,
    raw: [f64; 5],
    /// Kinematic limits respected (longitudinal only; always true for lateral).
    ok_speed: bool,
    ok_accel: bool,
}

/// The scalar part of a stored profile.
#[derive(Debug, Clone, Copy)]
struct ProfileCosts {
    cost: f64,
    raw: [f64; 5],
    ok_speed: bool,
    ok_accel: bool,
}

/// The sampled profiles of one lane, stored back to back (value, first, second and third
/// derivative, n samples each), so that building hundreds of them allocates a few times, not
/// four times each.
#[derive(Debug, Default)]
struct Profiles {
    n: usize,
    data: Vec<f64>,
    costs: Vec<ProfileCosts>,
}

impl Profiles {
    /// Empties the store for profiles of `n` samples (keeping its memory).
    fn reset(&mut self, n: usize) {
        self.n = n;
        self.data.clear();
        self.costs.clear();
    }

    fn len(&self) -> usize {
        self.costs.len()
    }

    #[inline]
    fn get(&self, i: usize) -> Profile1d<'_> {
        let n = self.n;
        let block = &self.data[4 * n * i..4 * n * (i + 1)];
        let (value, rest) = block.split_at(n);
        let (first, rest) = rest.split_at(n);
        let (second, third) = rest.split_at(n);
        let c = self.costs[i];
        Profile1d {
            value,
            first,
            second,
            third,
            cost: c.cost,
            raw: c.raw,
            ok_speed: c.ok_speed,
            ok_accel: c.ok_accel,
        }
    }

    /// Appends a zeroed profile and returns its four sample rows.
    fn push_zeroed(&mut self) -> [&mut [f64]; 4] {
        let n = self.n;
        let base = self.data.len();
        self.data.resize(base + 4 * n, 0.0);
        let (value, rest) = self.data[base..].split_at_mut(n);
        let (first, rest) = rest.split_at_mut(n);
        let (second, third) = rest.split_at_mut(n);
        [value, first, second, third]
    }
}

/// An integer key that orders floats as [`f64::total_cmp`] does.
#[inline]
fn total_order_key(x: f64) -> i64 {
    let bits = x.to_bits() as i64;
    bits ^ ((((bits >> 63) as u64) >> 1) as i64)
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    lat: usize,
    lon: usize,
    mode: Mode,
    d_end: f64,
    end_value: f64,
    horizon_s: f64,
    /// Stop point s_f of a following candidate [m] (NaN for velocity keeping).
    stop_point: f64,
    cheap: f64,
}

/// The 51 sample times (planner-spec 4.1) and the "inside the polynomial" rule.
#[derive(Debug, Clone)]
pub struct TimeSamples {
    pub t: Vec<f64>,
    /// Powers of every sample time, shared by every polynomial evaluated on the grid.
    powers: Vec<TimePowers>,
    grid: TimeGrid,
    dt: f64,
}

impl TimeSamples {
    pub fn new(grid: TimeGrid, dt: f64) -> Self {
        let mut t = Vec::with_capacity(64);
        match grid {
            TimeGrid::Accumulated => {
                let mut ti = 0.0;
                while ti <= TRAJECTORY_LENGTH_S {
                    t.push(ti);
                    ti += dt;
                }
            }
            TimeGrid::IntegerIndex => {
                let n = (TRAJECTORY_LENGTH_S / dt).round() as usize;
                t.extend((0..=n).map(|k| k as f64 * dt));
            }
        }
        let powers = t.iter().map(|&ti| time_powers(ti)).collect();
        TimeSamples { t, powers, grid, dt }
    }

    /// Number of leading samples inside a polynomial segment of horizon `horizon_s`.
    pub fn inside(&self, horizon_s: f64) -> usize {
        match self.grid {
            TimeGrid::Accumulated => self.t.partition_point(|&tk| tk <= horizon_s),
            TimeGrid::IntegerIndex => {
                let k = (horizon_s / self.dt).round();
                if k < 0.0 {
                    0
                } else {
                    ((k as usize) + 1).min(self.t.len())
                }
            }
        }
    }
}

/// Lateral end offsets of velocity keeping for a lane of width `lane_width` (planner-spec 4.3).
pub fn lateral_offsets(kind: LateralOffsets, lane_width: f64, step: f64) -> Vec<f64> {
    let half = (lane_width - EGO_SIZE.width) / 2.0;
    let mut out = Vec::new();
    match kind {
        LateralOffsets::FromRightEdge => {
            let max_count = (lane_width / step) as usize + 1;
            let mut d = -half;
            while d <= half && out.len() < max_count {
                out.push(d);
                d += step;
            }
        }
        LateralOffsets::SymmetricWithZero => {
            let k_max = (half / step + 1e-9).floor() as i64;
            out.extend((-k_max..=k_max).map(|k| k as f64 * step));
        }
    }
    out
}

fn inclusive_range(start: f64, stop: f64, step: f64, tolerance: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut v = start;
    while v <= stop + tolerance {
        out.push(v);
        v += step;
        if out.len() > 10_000 {
            break;
        }
    }
    out
}

#[inline]
fn exceeds(value: f64, limit: f64, compare: LimitCompare) -> bool {
    match compare {
        LimitCompare::IntegerTruncated => value.trunc().abs() > limit,
        LimitCompare::Real => value.abs() > limit,
    }
}

/// A kinematic limit prepared for [`exceeds`] without `trunc`: |trunc(v)| = ⌊|v|⌋ is an integer,
/// so ⌊|v|⌋ > L exactly when |v| ≥ ⌊L⌋ + 1 (and never when L = +∞; NaN compares false both ways).
#[derive(Debug, Clone, Copy)]
struct Limit {
    /// Exceeded when |v| > this (real comparison) or |v| >= this (integer-truncated comparison).
    bound: f64,
    inclusive: bool,
}

impl Limit {
    fn new(limit: f64, compare: LimitCompare) -> Self {
        match compare {
            LimitCompare::Real => Limit {
                bound: limit,
                inclusive: false,
            },
            LimitCompare::IntegerTruncated => Limit {
                bound: if limit == f64::INFINITY {
                    f64::NAN
                } else {
                    limit.floor() + 1.0
                },
                inclusive: true,
            },
        }
    }

    /// The same answer as [`exceeds`] with the limit and comparison this was made from.
    #[inline]
    fn exceeded_by(&self, value: f64) -> bool {
        if self.inclusive {
            value.abs() >= self.bound
        } else {
            value.abs() > self.bound
        }
    }
}

/// Σ|v| in order from −0, as `Iterator::sum` adds.
#[inline]
fn abs_sum(values: &[f64]) -> f64 {
    values.iter().fold(-0.0, |acc, v| acc + v.abs())
}

/// Evaluates `poly` at the leading samples whose time powers are `powers`.
#[inline]
fn fill_inside(poly: &Prepared, powers: &[TimePowers], rows: [&mut [f64]; 4]) {
    let [value, first, second, third] = rows;
    let n = powers.len();
    for ((((p, v), f), s), j) in powers
        .iter()
        .zip(&mut value[..n])
        .zip(&mut first[..n])
        .zip(&mut second[..n])
        .zip(&mut third[..n])
    {
        let e = poly.eval(p);
        *v = e.value;
        *f = e.first;
        *s = e.second;
        *j = e.third;
    }
}

struct Builder<'a> {
    profile: &'a Profile,
    times: &'a TimeSamples,
    max_speed: Limit,
    max_accel: Limit,
}

impl<'a> Builder<'a> {
    fn new(profile: &'a Profile, times: &'a TimeSamples) -> Self {
        let (h, compare) = (&profile.hyper, profile.switches.limit_compare);
        Builder {
            profile,
            times,
            max_speed: Limit::new(h.max_speed, compare),
            max_accel: Limit::new(h.max_accel, compare),
        }
    }

    /// Lateral profile: polynomial inside, then hold `d_end` (planner-spec 4.4, 4.5). Returns
    /// its index in `out`. Every sum runs in sample order from −0, as `Iterator::sum` does.
    fn lateral(&self, poly: &Poly5, horizon_s: f64, d_end: f64, out: &mut Profiles) -> usize {
        let h = &self.profile.hyper;
        let n = self.times.t.len();
        let n_in = self.times.inside(horizon_s);
        let poly = poly.prepared();
        let [value, first, second, third] = out.push_zeroed();
        fill_inside(&poly, &self.times.powers[..n_in], [value, first, second, third]);
        value[n_in..].fill(d_end);
        let c_d = abs_sum(value);
        let (c_dd, c_ddd, c_dddd) = (
            abs_sum(&first[..n_in]),
            abs_sum(&second[..n_in]),
            abs_sum(&third[..n_in]),
        );
        let c_ed = value[n - 1].abs();
        out.costs.push(ProfileCosts {
            raw: [c_d, c_ed, c_dd, c_ddd, c_dddd],
            cost: h.kd * c_d + h.k_ed * c_ed + h.kv * c_dd + h.ka * c_ddd + h.kj * c_dddd,
            ok_speed: true,
            ok_accel: true,
        });
        out.len() - 1
    }

    /// Longitudinal profile. `hold` is `Some(s_f)` for stopping (hold s_f after the horizon),
    /// `None` for velocity keeping (constant-speed extension at `end_speed`). Returns its index
    /// in `out`.
    fn longitudinal(
        &self,
        poly: &Poly5,
        horizon_s: f64,
        hold: Option<f64>,
        end_speed: f64,
        end_term: f64,
        out: &mut Profiles,
    ) -> usize {
        let h = &self.profile.hyper;
        let n = self.times.t.len();
        let n_in = self.times.inside(horizon_s);
        let poly_raw = poly;
        let poly = poly.prepared();
        let [value, first, second, third] = out.push_zeroed();
        fill_inside(&poly, &self.times.powers[..n_in], [value, first, second, third]);
        match hold {
            Some(s_f) => value[n_in..].fill(s_f),
            None => {
                for k in n_in.max(1)..n {
                    value[k] = value[k - 1] + end_speed * h.dt;
                }
                first[n_in..].fill(end_speed);
            }
        }
        // `exceeded_by` grows with |v|, so testing the largest |v| decides as testing each does.
        // (A NaN never exceeds a limit and never becomes the maximum here: the same answer.)
        let abs_max = |values: &[f64]| {
            values
                .iter()
                .fold(0.0f64, |m, &v| if v.abs() > m { v.abs() } else { m })
        };
        let (v_abs_max, a_abs_max) = (abs_max(first), abs_max(second));
        let mut ok_speed = !self.max_speed.exceeded_by(v_abs_max);
        let mut ok_accel = !self.max_accel.exceeded_by(a_abs_max);
        if self.profile.switches.guard_short_horizons && (ok_speed || ok_accel) {
            // Between samples too. The sampled maxima (and the value at the horizon) plus the
            // interpolation error bound decide most candidates; only when that bound reaches a
            // limit are the polynomial's own extremes found.
            let end = poly_raw.eval(horizon_s);
            let v_sampled = v_abs_max.max(end.first.abs());
            let a_sampled = a_abs_max.max(end.second.abs());
            let (jerk, snap) = poly_raw.abs_max_third_fourth(horizon_s);
            let slack = h.dt * h.dt / 8.0;
            let margin = |x: f64| x * (1.0 + 1e-9) + 1e-9;
            if self.max_speed.exceeded_by(margin(v_sampled + jerk * slack))
                || self.max_accel.exceeded_by(margin(a_sampled + snap * slack))
            {
                let (v_max, a_max) = poly_raw.abs_max_first_second(horizon_s);
                ok_speed &= !self.max_speed.exceeded_by(v_max);
                ok_accel &= !self.max_accel.exceeded_by(a_max);
            }
        }
        let (c_sdd, c_sddd) = (abs_sum(&second[..n_in]), abs_sum(&third[..n_in]));
        let c_eff = 100.0 / (value[n - 1] - value[0]).max(10.0);
        let end_error = match hold {
            None => (end_term - first[n - 1]).abs(),
            Some(_) => (end_term - value[n - 1]).abs(),
        };
        let end_weight = if hold.is_none() { h.k_ev } else { h.k_es };
        out.costs.push(ProfileCosts {
            raw: [c_sdd, c_sddd, c_eff, end_error, 0.0],
            cost: h.ka * c_sdd + h.kj * c_sddd + h.kt * horizon_s + end_weight * end_error + h.k_ef * c_eff,
            ok_speed,
            ok_accel,
        });
        out.len() - 1
    }
}

/// Cartesian geometry of one candidate (planner-spec 4.6–4.7).
#[derive(Clone)]
struct Geometry {
    x: Vec<f64>,
    y: Vec<f64>,
    yaw: Vec<f64>,
    ds: Vec<f64>,
    curvature: Vec<f64>,
}

/// Why tracing a candidate stopped early.
enum TraceStop {
    /// Fewer than two samples inside the spline.
    OffSpline,
    Collision,
    /// A lower bound of its cost already exceeds the best full cost.
    Bounded,
}

/// The short-path heading correction of following paths (planner-spec 4.7): headings turn
/// linearly from the start heading to the lane heading at the last converted sample.
struct HeadingFix<'a> {
    yaw_start: f64,
    horizon_s: f64,
    n_inside: usize,
    times: &'a [f64],
}

/// A [`HeadingFix`] with its end heading (the lane heading at the last converted sample) and
/// its turn rate.
struct FixLine<'a> {
    fix: HeadingFix<'a>,
    yaw_end: f64,
    rate: f64,
}

impl FixLine<'_> {
    /// The fixed heading at sample `k` [rad].
    #[inline]
    fn heading(&self, k: usize) -> f64 {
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
struct RefCache {
    /// Samples per profile.
    n: usize,
    /// Per longitudinal profile: its slot, once a candidate with that profile was traced.
    slot_of: Vec<Option<usize>>,
    /// Per slot: the number of leading samples inside the spline.
    len: Vec<usize>,
    /// Per slot and sample (slot · n + k): the reference point, once computed.
    pts: Vec<Option<RefSample>>,
    /// Per slot and sample: position and unit left normal from the tangent (no trigonometry;
    /// within ~1e-15 of the published normal), for lower bounds only.
    approx: Vec<Option<[f64; 4]>>,
}

#[derive(Debug, Clone, Copy)]
struct RefSample {
    x: f64,
    y: f64,
    yaw: f64,
    /// (cos, sin) of yaw + π/2, as the published conversion computes the normal.
    nx: f64,
    ny: f64,
}

impl RefCache {
    /// Empties the cache for `profiles` profiles of `n` samples (keeping its memory).
    fn reset(&mut self, profiles: usize, n: usize) {
        self.n = n;
        self.slot_of.clear();
        self.slot_of.resize(profiles, None);
        self.len.clear();
        self.pts.clear();
        self.approx.clear();
    }

    /// The slot of longitudinal profile `lon` (samples `s`), created on first use. The published
    /// conversion stops at the first sample outside the spline (planner-spec 4.6): only the
    /// leading samples inside it exist.
    fn slot(&mut self, lon: usize, s: &[f64], spline: &Spline2d) -> usize {
        if let Some(slot) = self.slot_of[lon] {
            return slot;
        }
        let slot = self.len.len();
        self.len.push(s.iter().take_while(|&&v| spline.covers(v)).count());
        self.pts.resize(self.pts.len() + self.n, None);
        self.approx.resize(self.approx.len() + self.n, None);
        self.slot_of[lon] = Some(slot);
        slot
    }

    /// Position and unit left normal at sample `k` (< the slot's length), from the tangent.
    fn approx(&mut self, slot: usize, k: usize, s: &[f64], spline: &Spline2d, hint: &mut usize) -> [f64; 4] {
        let at = slot * self.n + k;
        if let Some(a) = self.approx[at] {
            return a;
        }
        let a = match spline.position_tangent_near(s[k], hint) {
            Some((x, y, dx, dy)) => {
                let norm = (dx * dx + dy * dy).sqrt();
                [x, y, -dy / norm, dx / norm]
            }
            None => [f64::NAN; 4],
        };
        self.approx[at] = Some(a);
        a
    }

    /// The reference point at sample `k` (< the slot's length) of the profile in `slot`.
    fn get(&mut self, slot: usize, k: usize, s: &[f64], spline: &Spline2d) -> RefSample {
        let at = slot * self.n + k;
        if let Some(r) = self.pts[at] {
            return r;
        }
        // Held stops repeat their arc length bit for bit: the same input gives the same point.
        let r = match self.pts[at - usize::from(k > 0)] {
            Some(prev) if k > 0 && s[k].to_bits() == s[k - 1].to_bits() => prev,
            _ => {
                let (x, y, yaw) = spline.position_heading(s[k]).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
                let (ny, nx) = (yaw + FRAC_PI_2).sin_cos();
                RefSample { x, y, yaw, nx, ny }
            }
        };
        self.pts[at] = Some(r);
        r
    }
}

/// Per-lane scratch of the tracer: one candidate's samples, computed on demand (positions,
/// headings, ego boxes), and the sample at which the last rejected candidate collided.
#[derive(Debug, Default)]
struct TraceScratch {
    x: Vec<f64>,
    y: Vec<f64>,
    pos_known: Vec<bool>,
    yaw: Vec<f64>,
    yaw_known: Vec<bool>,
    boxes: Vec<OrientedBox>,
    /// The ego boxes of the last collision-free candidate, one per sample.
    ego_boxes: Vec<OrientedBox>,
    approx: ApproxRows,
    hint: Option<usize>,
}

/// Approximate positions and box axes of one candidate (for lower bounds only).
#[derive(Debug, Default)]
struct ApproxRows {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Unit vector along the ego box, or None where the heading is not known well enough.
    axis: Vec<Option<(f64, f64)>>,
}

/// End circles of an obstacle's box at one time index (see [`OrientedBox::inscribed_ends`]);
/// None for a non-finite box.
type Ends = Option<([(f64, f64); 2], f64)>;

/// Chords shorter than this get no approximate heading [m]: their direction, from positions
/// exact to ~1e-14 m, would be known only to ~1e-11 rad·(1 mm / chord).
const APPROX_CHORD_MIN_M: f64 = 1e-3;
/// Added to every approximate distance upper bound [m]: far above the ~1e-10 m by which the
/// approximate boxes can differ from the published ones.
const APPROX_MARGIN_M: f64 = 1e-6;

/// One candidate's samples, converted on demand (planner-spec 4.6–4.7). Every value is computed
/// by the same arithmetic as a sample-by-sample conversion, so the order in which samples are
/// requested does not change any of them.
struct Samples<'a> {
    spline: &'a Spline2d,
    d: &'a [f64],
    s: &'a [f64],
    refs: &'a mut RefCache,
    slot: usize,
    /// Samples inside the spline.
    m: usize,
    stationary: StationaryHeading,
    fix: Option<FixLine<'a>>,
    x: &'a mut [f64],
    y: &'a mut [f64],
    pos_known: &'a mut [bool],
    yaw: &'a mut [f64],
    yaw_known: &'a mut [bool],
    approx: &'a mut ApproxRows,
}

impl Samples<'_> {
    /// Lower bounds of the obstacle-cost terms 1/distance, pushed to `out` in the order the
    /// exact sum adds them (obstacle by obstacle, sample by sample), without the trigonometry of
    /// the published conversion. Positions use the tangent's unit normal and box axes the unit
    /// chord (the published heading rules: the last sample repeats the previous one, the heading
    /// fix is evaluated as published), so each box is within ~1e-10 m of the published one; a
    /// sample whose heading is not known that well (a chord under 1 mm) is bounded through the
    /// reference point, which lies in the ego box whatever its heading. The distance is at most
    /// the inscribed-circle bound plus [`APPROX_MARGIN_M`].
    fn obstacle_cost_lower_bounds(
        &mut self,
        obstacles: &[Vec<Ends>],
        (ego_ends, ego_r): ([(f64, f64); 2], f64),
        out: &mut Vec<f64>,
    ) {
        let m = self.m;
        self.approx_rows();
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
                out.push(if upper > 0.0 { 1.0 / upper } else { 0.0 });
            }
        }
    }

    /// Tighter lower bounds than [`Samples::obstacle_cost_lower_bounds`] (run it first: this
    /// reuses its approximate rows), from the distance between the approximate rectangles
    /// ([`Rect::distance`], exact for disjoint rectangles up to rounding; for approximate boxes
    /// that overlap, the published boxes are within ~1e-10 m of touching or overlap too, and the
    /// candidate then collides or its term is huge, so any bound holds).
    fn obstacle_cost_tight_bounds(&self, obstacles: &[Vec<Option<Rect>>], ego: &BoxShape, out: &mut Vec<f64>) {
        let ApproxRows { x, y, axis } = &*self.approx;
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
                out.push(if upper > 0.0 { 1.0 / upper } else { 0.0 });
            }
        }
    }

    /// The approximate position and box axis of sample `k` < m − 1 (see
    /// [`Samples::obstacle_cost_lower_bounds`]), when its heading is the chord to the next
    /// sample (at least 1 mm long) or the heading fix; None otherwise.
    fn approx_pose(&mut self, k: usize) -> Option<(f64, f64, f64, f64)> {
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
    fn approx_rows(&mut self) {
        let m = self.m;
        let ApproxRows { x, y, axis } = &mut *self.approx;
        x.clear();
        y.clear();
        axis.clear();
        let mut hint = 0;
        let mut tangent0 = (f64::NAN, f64::NAN);
        for k in 0..m {
            let [rx, ry, nx, ny] = self.refs.approx(self.slot, k, self.s, self.spline, &mut hint);
            if k == 0 {
                tangent0 = (ny, -nx);
            }
            x.push(rx + self.d[k] * nx);
            y.push(ry + self.d[k] * ny);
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

    #[inline]
    fn position(&mut self, k: usize) -> (f64, f64) {
        if !self.pos_known[k] {
            let r = self.refs.get(self.slot, k, self.s, self.spline);
            self.x[k] = r.x + self.d[k] * r.nx;
            self.y[k] = r.y + self.d[k] * r.ny;
            self.pos_known[k] = true;
        }
        (self.x[k], self.y[k])
    }

    /// Lane heading at sample `k` [rad].
    #[inline]
    fn ref_yaw(&mut self, k: usize) -> f64 {
        self.refs.get(self.slot, k, self.s, self.spline).yaw
    }

    #[inline]
    fn chord_heading(&mut self, k: usize) -> f64 {
        let (x0, y0) = self.position(k);
        let (x1, y1) = self.position(k + 1);
        wrap_angle((y1 - y0).atan2(x1 - x0))
    }

    #[inline]
    fn step_length(&mut self, k: usize) -> f64 {
        let (x0, y0) = self.position(k);
        let (x1, y1) = self.position(k + 1);
        let (dx, dy) = (x1 - x0, y1 - y0);
        (dx * dx + dy * dy).sqrt()
    }

    /// Heading of the ego box at sample `k` (planner-spec 4.7): the chord to the next sample;
    /// the last sample repeats the previous heading; with [`StationaryHeading::HoldPrevious`] a
    /// sample that does not move keeps the previous heading (the lane heading at sample 0);
    /// short following paths use the heading fix.
    fn heading(&mut self, k: usize) -> f64 {
        if self.yaw_known[k] {
            return self.yaw[k];
        }
        if let Some(line) = &self.fix {
            let value = line.heading(k);
            self.yaw[k] = value;
            self.yaw_known[k] = true;
            return value;
        }
        // Walk back over the samples that copy their predecessor's heading.
        let mut j = k;
        let value = loop {
            if self.yaw_known[j] {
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
            self.yaw_known[i] = true;
        }
        value
    }
}

/// Samples visited by the collision test: `start`, then outwards (start + 1, start − 1,
/// start + 2, …), every one of 0..m exactly once.
fn visit_order(start: usize, m: usize) -> impl Iterator<Item = usize> {
    (0..2 * m).filter_map(move |i| {
        let offset = i.div_ceil(2);
        if i % 2 == 1 {
            Some(start + offset).filter(|&k| k < m)
        } else {
            start.checked_sub(offset)
        }
    })
}

/// Traces one candidate: Cartesian conversion, headings, ego boxes and the collision test at
/// every sample, stopping at the first collision found (planner-spec 4.6–4.8). `collides(k,
/// box)` tests the ego box at sample k. A colliding sample rejects the candidate whichever it
/// is, so the samples are tested nearest first to where the last rejected candidate collided
/// (neighbouring candidates collide at about the same time); a collision-free candidate has
/// had every sample tested. Its boxes are left in `trace_scratch.ego_boxes`, in sample order.
// Eight distinct inputs (spline, the two profiles, their shared reference cache, the heading fix,
// switches, scratch, the collision oracle); bundling them would only hide what the function reads.
#[allow(clippy::too_many_arguments)]
fn trace_candidate(
    spline: &Spline2d,
    lat: &Profile1d,
    (lon_index, lon): (usize, &Profile1d),
    refs: &mut RefCache,
    fix: Option<HeadingFix<'_>>,
    switches: &Switches,
    scratch: &mut TraceScratch,
    obstacle_rects: &[Vec<Option<Rect>>],
    mut collides: impl FnMut(usize, &OrientedBox) -> bool,
    mut bounded: impl FnMut(&mut Samples<'_>) -> bool,
) -> Result<Geometry, TraceStop> {
    let slot = refs.slot(lon_index, lon.value, spline);
    let m = refs.len[slot];
    if m < 2 {
        return Err(TraceStop::OffSpline);
    }
    let n = lon.value.len();
    let TraceScratch {
        x,
        y,
        pos_known,
        yaw,
        yaw_known,
        boxes,
        ego_boxes,
        hint,
        approx,
    } = scratch;
    // Values are read only where their flag is set (boxes: once every sample was visited), so
    // the rows keep their memory and contents between candidates.
    for v in [&mut *x, &mut *y, &mut *yaw] {
        v.resize(n.max(v.len()), 0.0);
    }
    for v in [&mut *pos_known, &mut *yaw_known] {
        v.clear();
        v.resize(n, false);
    }
    let ego_shape = BoxShape::new(EGO_SIZE, 0.0);
    if boxes.len() < n {
        boxes.resize(n, ego_shape.place(&Pose2::new(0.0, 0.0, 0.0)));
    }
    let mut samples = Samples {
        spline,
        d: lat.value,
        s: lon.value,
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
        approx,
    };
    if let Some(f) = fix {
        let yaw_end = wrap_angle(samples.ref_yaw(m - 1));
        let rate = wrap_angle(yaw_end - f.yaw_start) / f.horizon_s;
        samples.fix = Some(FixLine { fix: f, yaw_end, rate });
    }
    // Where the last rejected candidate collided, an approximate box (within ~1e-10 m of the
    // published one) that overlaps an obstacle's by more than the margin proves a collision
    // without the trigonometry of the published conversion.
    if let Some(h) = hint.filter(|&h| h + 1 < m) {
        if let Some((px, py, ux, uy)) = samples.approx_pose(h) {
            let ego = ego_shape.rect_at(px, py, ux, uy);
            let hit = obstacle_rects.iter().any(|rects| {
                rects
                    .get(h)
                    .copied()
                    .flatten()
                    .is_some_and(|o| ego.sat_overlap(&o) > APPROX_MARGIN_M)
            });
            if hit {
                return Err(TraceStop::Collision);
            }
        }
    }
    for (visited, k) in visit_order(hint.map_or(m - 1, |h| h.min(m - 1)), m).enumerate() {
        let heading = samples.heading(k);
        let (px, py) = samples.position(k);
        let e = ego_shape.place(&Pose2::new(px, py, heading));
        if collides(k, &e) {
            *hint = Some(k);
            return Err(TraceStop::Collision);
        }
        boxes[k] = e;
        // After the likeliest collision sample: can the obstacle cost alone rule it out?
        if visited == 0 && bounded(&mut samples) {
            return Err(TraceStop::Bounded);
        }
    }
    ego_boxes.clear();
    ego_boxes.extend_from_slice(&boxes[..m]);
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
        match switches.curvature_angle {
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
    Ok(Geometry {
        x: samples.x[..m].to_vec(),
        y: samples.y[..m].to_vec(),
        yaw: samples.yaw[..m].to_vec(),
        ds,
        curvature,
    })
}

/// Plans one lane (planner-spec 4 and 6) and adds the lane-change cost to its best.
///
/// With `collect_all` every feasible candidate is evaluated (no pruning) and the per-offset
/// bests of planner-spec 4.12 are returned too; the selected path is the same either way.
pub fn plan_lane(req: &PlanRequest<'_>, profile: &Profile, times: &TimeSamples, collect_all: bool) -> LanePlan {
    plan_lane_with(&mut PlanScratch::default(), req, profile, times, collect_all)
}

/// Working memory of [`plan_lane_with`], kept between calls so that planning a lane allocates
/// (almost) nothing once it has grown. Its contents never influence a result.
#[derive(Debug, Default)]
pub struct PlanScratch {
    lats: Profiles,
    lons: Profiles,
    cands: Vec<Candidate>,
    /// (cheap cost as a total-order key, candidate index) of the feasible candidates.
    order: Vec<(i64, u32)>,
    refs: RefCache,
    trace: TraceScratch,
    /// Per obstacle and time index: the end circles of its box, and the box as a rectangle.
    obstacle_ends: Vec<Vec<Ends>>,
    obstacle_rects: Vec<Vec<Option<Rect>>>,
    /// Suffix sums of the lower bounds of the obstacle-cost terms of the candidate in hand.
    lower_rest: Vec<f64>,
}

/// [`plan_lane`] with caller-owned working memory (the same result, without the allocations).
pub fn plan_lane_with(
    scratch: &mut PlanScratch,
    req: &PlanRequest<'_>,
    profile: &Profile,
    times: &TimeSamples,
    collect_all: bool,
) -> LanePlan {
    let PlanScratch {
        lats,
        lons,
        cands,
        order,
        refs: ref_cache,
        trace: trace_scratch,
        obstacle_ends,
        obstacle_rects,
        lower_rest: rest,
    } = scratch;
    lats.reset(times.t.len());
    lons.reset(times.t.len());
    cands.clear();
    order.clear();
    let h = &profile.hyper;
    let sw = &profile.switches;
    let spline = req.lane.spline;
    let f0 = to_frenet(spline, req.start, sw.projection);
    let (s0, s0d, s0dd) = (f0.s, f0.s_d, f0.s_dd);
    let (d0, d0d, d0dd) = (f0.d, f0.d_d, f0.d_dd);
    let yaw_start = req.start.pose.yaw;
    let b = Builder::new(profile, times);

    // Velocity keeping (planner-spec 4.4).
    let offsets = lateral_offsets(sw.lateral_offsets, req.lane.width, h.d_road_w);
    let horizons = inclusive_range(h.mint, h.maxt, h.t_sample_step, 1e-9);
    let spread = h.v_sample_step * h.n_s_sample;
    let speeds = inclusive_range(
        req.target_speed - spread,
        req.target_speed + spread,
        h.v_sample_step,
        1e-9,
    );
    let lon_base = lons.len();
    for &horizon in &horizons {
        for &v in &speeds {
            let poly = Poly5::quartic(s0, s0d, s0dd, v, 0.0, horizon);
            b.longitudinal(&poly, horizon, None, v, req.target_speed, lons);
        }
    }
    for &d_end in &offsets {
        for (ti, &horizon) in horizons.iter().enumerate() {
            let poly = Poly5::quintic(d0, d0d, d0dd, d_end, 0.0, 0.0, horizon);
            let lat = b.lateral(&poly, horizon, d_end, lats);
            for (vi, &v) in speeds.iter().enumerate() {
                let lon = lon_base + ti * speeds.len() + vi;
                cands.push(Candidate {
                    lat,
                    lon,
                    mode: Mode::VelocityKeeping,
                    d_end,
                    end_value: v,
                    horizon_s: horizon,
                    stop_point: f64::NAN,
                    cheap: 0.0,
                });
            }
        }
    }

    // Following / stopping (planner-spec 4.5, 6).
    let mut leader: Option<(f64, f64)> = None;
    for ob in req.obstacles {
        if !ob.lane_ids.contains(&req.lane.id) {
            continue;
        }
        let state = CartesianState {
            pose: ob.pose,
            twist: Twist {
                vx: ob.following_speed,
                ..Default::default()
            },
            ..Default::default()
        };
        let f = to_frenet(spline, &state, sw.projection);
        if f.s < s0 {
            continue;
        }
        if f.s - s0 < LEADER_WINDOW_S * f.s_d.max(s0d).max(1.0) {
            match (sw.leader_selection, leader) {
                (LeaderSelection::Nearest, Some((s_prev, _))) if s_prev <= f.s => {}
                _ => leader = Some((f.s, ob.following_speed)),
            }
        }
    }
    if let Some((s_leader, v_leader_raw)) = leader {
        let v_leader = v_leader_raw.max(MIN_LEADER_SPEED);
        let s_target = s_leader - FOLLOW_TARGET_GAP_S * v_leader;
        let mut stops: Vec<f64> = FOLLOW_GAPS_S
            .iter()
            .map(|tau| s_leader - tau * v_leader)
            .filter(|&s| s > s0)
            .collect();
        if stops.is_empty() || s_target < s0 {
            stops.push(s0 + 1e-6);
        }
        if let Some(target) = req.stop_target {
            if target.lane_id == req.lane.id {
                stops = vec![target.s_m];
            }
        }
        let mut flw_lats: Vec<(f64, usize)> = Vec::new();
        for &s_f in &stops {
            let t_mid = 2.0 * (s_f - s0).abs() / s0d.abs().max(1.0);
            let t_lo = (t_mid - FOLLOW_T_HALF_WINDOW_S).max(FOLLOW_T_STEP_S);
            let t_hi = t_mid + FOLLOW_T_HALF_WINDOW_S;
            for t_f in inclusive_range(t_lo, t_hi, FOLLOW_T_STEP_S, 1e-6) {
                if profile.switches.guard_short_horizons && t_f < 2.0 * profile.hyper.dt - 1e-9 {
                    // At least two samples after the start (issue 10).
                    continue;
                }
                // Every following candidate ends at d = 0, so its lateral profile depends on T_lat
                // alone; horizons beyond 5 s all share T_lat = 5 s.
                let t_lat = t_f.min(TRAJECTORY_LENGTH_S);
                let lat = match flw_lats.iter().find(|(t, _)| *t == t_lat) {
                    Some(&(_, index)) => index,
                    None => {
                        let lat_poly = Poly5::quintic(d0, d0d, d0dd, 0.0, 0.0, 0.0, t_lat);
                        let index = b.lateral(&lat_poly, t_lat, 0.0, lats);
                        flw_lats.push((t_lat, index));
                        index
                    }
                };
                let lon_poly = Poly5::quintic(s0, s0d, s0dd, s_f, 0.0, 0.0, t_f);
                let lon = b.longitudinal(&lon_poly, t_f, Some(s_f), 0.0, s_target, lons);
                cands.push(Candidate {
                    lat,
                    lon,
                    mode: Mode::Following,
                    d_end: 0.0,
                    end_value: s_f,
                    horizon_s: t_f,
                    stop_point: s_f,
                    cheap: 0.0,
                });
            }
        }
    }

    // Kinematic feasibility (Frenet only) and cheap costs.
    let mut counts = CandidateCounts {
        generated: cands.len() as u32,
        ..Default::default()
    };
    for (i, c) in cands.iter_mut().enumerate() {
        let lon = lons.get(c.lon);
        if !lon.ok_speed {
            counts.too_fast += 1;
            continue;
        }
        if !lon.ok_accel {
            counts.too_much_accel += 1;
            continue;
        }
        c.cheap = h.klat * lats.get(c.lat).cost + h.klon * lon.cost;
        order.push((total_order_key(c.cheap), i as u32));
    }
    // Keys are unique (the index breaks ties), so an unstable sort gives the order of a stable
    // sort by `f64::total_cmp`.
    order.sort_unstable();

    let mut best: Option<(f64, usize, Geometry, f64)> = None;
    // With `collect_all`, every feasible candidate is evaluated and kept (for pictures, 4.12).
    let mut feasible: Vec<(f64, usize, Geometry, f64)> = Vec::new();
    trace_scratch.hint = None;
    ref_cache.reset(lons.len(), times.t.len());
    obstacle_ends.resize_with(req.obstacles.len(), Vec::new);
    obstacle_rects.resize_with(req.obstacles.len(), Vec::new);
    for ((ends, rects), ob) in obstacle_ends
        .iter_mut()
        .zip(obstacle_rects.iter_mut())
        .zip(req.obstacles)
    {
        ends.clear();
        ends.extend(ob.boxes.iter().map(|o| o.is_finite().then(|| o.inscribed_ends())));
        rects.clear();
        rects.extend(ob.boxes.iter().map(|o| o.is_finite().then(|| o.rect())));
    }
    let ego_shape = BoxShape::new(EGO_SIZE, 0.0);
    let ego_circles = ego_shape.inscribed_circles();
    for (rank, &(_, i)) in order.iter().enumerate() {
        let i = i as usize;
        let c = &cands[i];
        if let Some((best_total, ..)) = &best {
            if !collect_all && c.cheap > *best_total {
                counts.pruned += (order.len() - rank) as u32;
                break;
            }
        }
        let (lat, lon) = (lats.get(c.lat), lons.get(c.lon));
        let fix = (c.mode == Mode::Following && (c.stop_point - s0).abs() < SHORT_PATH_M).then(|| HeadingFix {
            yaw_start,
            horizon_s: c.horizon_s,
            n_inside: times.inside(c.horizon_s),
            times: &times.t,
        });
        // Obstacle cost, summed obstacle by obstacle as published; abandoned as soon as the
        // partial sum already makes this candidate worse than the best (the terms are >= 0).
        let bound = if collect_all {
            f64::INFINITY
        } else {
            best.as_ref().map_or(f64::INFINITY, |b| b.0)
        };
        rest.clear();
        let traced = trace_candidate(
            spline,
            &lat,
            (c.lon, &lon),
            ref_cache,
            fix,
            sw,
            trace_scratch,
            obstacle_rects,
            |k, e| {
                req.obstacles
                    .iter()
                    .any(|ob| ob.boxes.get(k).is_some_and(|o| !e.circles_apart(o) && e.overlaps(o)))
            },
            |samples| {
                // Lower bounds of the obstacle cost: `rest[j]` bounds the terms from the j-th on,
                // so the exact sum below can also stop as soon as what it has plus what must
                // follow exceeds the bound. The margin keeps the test conservative against
                // rounding in the sums.
                if !bound.is_finite() {
                    return false;
                }
                // Two tiers: inscribed circles (cheap), then rectangles (tight).
                let exceeds_bound = |rest: &mut Vec<f64>| {
                    rest.push(0.0);
                    for j in (0..rest.len() - 1).rev() {
                        rest[j] += rest[j + 1];
                    }
                    c.cheap + h.ko * (rest[0] * (1.0 - 1e-9)) > bound
                };
                samples.obstacle_cost_lower_bounds(obstacle_ends, ego_circles, rest);
                if exceeds_bound(rest) {
                    return true;
                }
                rest.clear();
                samples.obstacle_cost_tight_bounds(obstacle_rects, &ego_shape, rest);
                exceeds_bound(rest)
            },
        );
        let g = match traced {
            Ok(g) => g,
            Err(TraceStop::OffSpline) => {
                counts.off_spline += 1;
                continue;
            }
            Err(TraceStop::Collision) => {
                counts.evaluated += 1;
                counts.collision += 1;
                continue;
            }
            Err(TraceStop::Bounded) => {
                counts.bounded += 1;
                continue;
            }
        };
        counts.evaluated += 1;
        if g.curvature
            .iter()
            .any(|&v| exceeds(v, h.max_curvature, sw.limit_compare))
        {
            counts.too_curved += 1;
            continue;
        }
        if sw.yaw_rate_check
            && g.yaw
                .windows(2)
                .any(|w| (wrap_angle(w[1] - w[0]) / h.dt).abs() > h.max_yaw_rate)
        {
            counts.yaw_rate += 1;
            continue;
        }
        let mut c_o = 0.0;
        let mut abandoned = false;
        let mut term = 0;
        'sum: for ob in req.obstacles {
            for (e, o) in trace_scratch.ego_boxes.iter().zip(&ob.boxes) {
                term += 1;
                // These pairs passed the collision test just above, so they are apart.
                let dist = e.distance_apart(o);
                if dist.is_finite() {
                    c_o += 1.0 / dist;
                }
                // Float sums of non-negative terms never decrease, so the first test is exact;
                // the second carries a relative margin far above the rounding of ~100 terms.
                let still_to_come = rest.get(term).copied().unwrap_or(0.0);
                if c.cheap + h.ko * c_o > bound || c.cheap + h.ko * ((c_o + still_to_come) * (1.0 - 1e-9)) > bound {
                    abandoned = true;
                    break 'sum;
                }
            }
        }
        if abandoned {
            continue;
        }
        let total = c.cheap + h.ko * c_o;
        let better = match &best {
            None => true,
            Some((bt, bi, ..)) => total < *bt || (total == *bt && i > *bi),
        };
        if collect_all {
            if better {
                best = Some((total, i, g.clone(), c_o));
            }
            feasible.push((total, i, g, c_o));
        } else if better {
            best = Some((total, i, g, c_o));
        }
    }

    let c_lane = match req.previous_lane {
        Some(prev) => (req.lane.id as f64 - prev as f64).abs(),
        None => req.lane.id as f64 + 1.0,
    };
    let build = |total: f64, i: usize, g: Geometry, c_o: f64, c_lane: f64| -> Path {
        let c = &cands[i];
        build_path(
            req.lane.id,
            c,
            &lats.get(c.lat),
            &lons.get(c.lon),
            g,
            times,
            total + h.klane * c_lane,
            c_o,
            c_lane,
        )
    };
    let best_index = best.as_ref().map(|b| b.1);
    let best = best.map(|(total, i, g, c_o)| build(total, i, g, c_o, c_lane));
    // Per-offset bookkeeping (planner-spec 4.12): group by the end offset rounded to 0.1 m
    // (half away from zero), keep the cheapest of each group in list order (strict "<"); the
    // lane's best carries the lane-change cost.
    feasible.sort_by_key(|f| f.1);
    let mut groups: Vec<(f64, Path)> = Vec::new();
    for (total, i, g, c_o) in feasible {
        let key = (lats.get(cands[i].lat).value[times.t.len() - 1] * 10.0).round() / 10.0;
        let lane_cost = if Some(i) == best_index { c_lane } else { 0.0 };
        let path = build(total, i, g, c_o, lane_cost);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, p)) if path.costs.total < p.costs.total => *p = path,
            Some(_) => {}
            None => groups.push((key, path)),
        }
    }
    LanePlan {
        best,
        counts,
        leader_s: leader.map(|l| l.0),
        per_offset: groups.into_iter().map(|g| g.1).collect(),
    }
}

#[allow(clippy::too_many_arguments)]
fn build_path(
    lane_id: usize,
    c: &Candidate,
    lat: &Profile1d,
    lon: &Profile1d,
    g: Geometry,
    times: &TimeSamples,
    total: f64,
    c_o: f64,
    c_lane: f64,
) -> Path {
    let costs = Costs {
        c_d: lat.raw[0],
        c_ed: lat.raw[1],
        c_d_dot: lat.raw[2],
        c_d_ddot: lat.raw[3],
        c_d_dddot: lat.raw[4],
        c_lat: lat.cost,
        c_s_ddot: lon.raw[0],
        c_s_dddot: lon.raw[1],
        horizon_s: c.horizon_s,
        end_speed_error: if c.mode == Mode::VelocityKeeping {
            lon.raw[3]
        } else {
            0.0
        },
        end_s_error: if c.mode == Mode::Following { lon.raw[3] } else { 0.0 },
        c_eff: lon.raw[2],
        c_lon: lon.cost,
        c_o,
        c_lane,
        total,
    };
    Path {
        lane_id,
        mode: c.mode,
        d_end: c.d_end,
        end_value: c.end_value,
        t: times.t.clone(),
        d: lat.value.to_vec(),
        d_d: lat.first.to_vec(),
        d_dd: lat.second.to_vec(),
        d_ddd: lat.third.to_vec(),
        s: lon.value.to_vec(),
        s_d: lon.first.to_vec(),
        s_dd: lon.second.to_vec(),
        s_ddd: lon.third.to_vec(),
        x: g.x,
        y: g.y,
        yaw: g.yaw,
        ds: g.ds,
        curvature: g.curvature,
        costs,
    }
}

/// Index of the cheapest lane best; ties go to the first (planner-spec 4.10).
pub fn select_across_lanes(plans: &[LanePlan]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, p) in plans.iter().enumerate() {
        if let Some(path) = &p.best {
            if best.is_none_or(|(_, c)| path.costs.total < c) {
                best = Some((i, path.costs.total));
            }
        }
    }
    best.map(|b| b.0)
}

/// The next planned state: the path at index 1 (t = dt) as a Cartesian state in the planning
/// frame, with the short-path patch for stopping and creeping (planner-spec 7.3).
/// With `guard_zero_speed` (the `guard_short_horizons` switch) a path standing still at
/// index 1 gets heading rate 0 instead of the published 0/0 = NaN.
pub fn next_planned_state(path: &Path, spline: &Spline2d, dt: f64, guard_zero_speed: bool) -> CartesianState {
    let i = 1.min(path.s.len() - 1);
    let (sd, dd, sdd, ddd) = (path.s_d[i], path.d_d[i], path.s_dd[i], path.d_dd[i]);
    let yaw_f = wrap_angle(dd.atan2(sd));
    let speed_sq = sd * sd + dd * dd;
    let yaw_f_d = if guard_zero_speed && speed_sq == 0.0 {
        0.0
    } else {
        (sd * ddd - dd * sdd) / speed_sq
    };
    let f = FrenetState {
        s: path.s[i],
        d: path.d[i],
        yaw_f,
        s_d: sd,
        d_d: dd,
        yaw_f_d,
        s_dd: sdd,
        d_dd: ddd,
        yaw_f_dd: 0.0,
    };
    let mut state = to_cartesian(spline, &f);
    let n = path.s.len();
    if (path.s[n - 1] - path.s[0]).abs() < SHORT_PATH_M && path.yaw.len() >= 3 {
        let (p0, p1, p2) = (path.yaw[0], path.yaw[1], path.yaw[2]);
        state.pose.yaw = wrap_angle(p1);
        state.twist.yaw_rate = wrap_angle(p2 - p0) / (2.0 * dt);
        state.twist.vx = (path.s[2] - path.s[0]) / (2.0 * dt);
        state.twist.vy = 0.0;
        state.accel.ax = (path.s_d[2] - path.s_d[0]) / (2.0 * dt);
        state.accel.ay = 0.0;
        state.accel.yaw_accel = wrap_angle(p2 - 2.0 * p1 + p0) / (dt * dt);
    }
    state
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sort_keys_order_floats_as_total_cmp() {
        let values = [
            f64::NEG_INFINITY,
            -1.5,
            -0.0,
            0.0,
            1e-300,
            2.5,
            f64::INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for a in values {
            for b in values {
                assert_eq!(
                    total_order_key(a).cmp(&total_order_key(b)),
                    a.total_cmp(&b),
                    "{a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn accumulated_time_grid_has_the_published_quirks() {
        let g = TimeSamples::new(TimeGrid::Accumulated, 0.1);
        assert_eq!(g.t.len(), 51);
        assert_eq!(g.t[20], 2.0000000000000004);
        assert_eq!(g.t[50], 4.999999999999998);
        assert_eq!(g.inside(2.0), 20, "the sample at nominal 2.0 s is after the segment");
        assert_eq!(g.inside(4.5), 46, "t_45 = 4.5 exactly is inside");
        let c = TimeSamples::new(TimeGrid::IntegerIndex, 0.1);
        assert_eq!(c.t.len(), 51);
        assert_eq!(c.inside(2.0), 21);
    }

    #[test]
    fn lateral_offsets_match_the_spec() {
        let rc = lateral_offsets(LateralOffsets::FromRightEdge, 4.0, 0.5);
        let expect = [-1.07, -0.57, -0.07, 0.43, 0.93];
        assert_eq!(rc.len(), 5);
        for (a, b) in rc.iter().zip(expect) {
            assert!((a - b).abs() < 1e-12);
        }
        assert_eq!(
            lateral_offsets(LateralOffsets::SymmetricWithZero, 4.0, 0.5),
            vec![-1.0, -0.5, 0.0, 0.5, 1.0]
        );
    }
}
