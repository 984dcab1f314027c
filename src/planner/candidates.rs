//! Candidate sampling (planner-spec 4.1–4.5, 6): the time grid, the sampled lateral and
//! longitudinal profiles with their cheap costs and kinematic limits, the velocity-keeping
//! candidates of one lane (the leader and the following/stopping candidates: `following`; their
//! order by cheap cost: `queue`).

use super::{Mode, PlanRequest, TRAJECTORY_LENGTH_S};
use crate::geometry::EGO_SIZE;
use crate::poly::{padded_len, Poly5, PowerColumns};
use crate::profile::{LateralOffsets, LimitCompare, Profile, TimeGrid};
use crate::road::FrenetState;

/// A one-dimensional sampled profile (lateral d(t) or longitudinal s(t)), borrowed from its
/// [`Profiles`] store.
#[derive(Debug, Clone, Copy)]
pub(super) struct Profile1d<'a> {
    pub(super) value: &'a [f64],
    pub(super) first: &'a [f64],
    pub(super) second: &'a [f64],
    pub(super) third: &'a [f64],
    /// Weighted lateral or longitudinal cost (c_lat or c_lon).
    pub(super) cost: f64,
    pub(super) raw: [f64; 5],
}

/// The scalar part of a stored profile.
#[derive(Debug, Clone, Copy)]
pub(super) struct ProfileCosts {
    pub(super) cost: f64,
    pub(super) raw: [f64; 5],
    /// Kinematic limits respected (longitudinal only; always true for lateral).
    pub(super) ok_speed: bool,
    pub(super) ok_accel: bool,
}

/// The sampled profiles of one lane, stored back to back (value, first, second and third
/// derivative, n samples each, every row padded to [`padded_len`]`(n)` so that a fill runs whole
/// vector blocks), so that building hundreds of them allocates a few times, not four times each.
#[derive(Debug, Default)]
pub(super) struct Profiles {
    pub(super) n: usize,
    /// Samples from one row to the next: `padded_len(n)` (the samples after `n` hold anything).
    stride: usize,
    /// Blocks of four rows of `stride` samples; profile `i` is in block `block[i]`. The store keeps
    /// its blocks from lane to lane without clearing them: a block handed out
    /// ([`Profiles::push_block`]) holds whatever it held, and its profile writes every sample.
    data: Vec<f64>,
    /// Blocks of `data` in use.
    blocks: usize,
    block: Vec<usize>,
    /// The block of zeros that every pending profile reads until it is sampled (see
    /// [`Builder::longitudinal`], [`Builder::lateral`]), so that it costs no rows of its own.
    zero_block: Option<usize>,
    pub(super) costs: Vec<ProfileCosts>,
    /// Per profile: what a profile not yet sampled is made from (its rows are zero and its
    /// cost is a lower bound until [`Builder::complete`]); None once sampled.
    pub(super) pending: Vec<Option<Spec>>,
}

impl Profiles {
    /// Empties the store for profiles of `n` samples (keeping its memory, and its blocks
    /// while `n` stays the same).
    pub(super) fn reset(&mut self, n: usize) {
        if n != self.n {
            self.data.clear();
        }
        self.n = n;
        self.stride = padded_len(n);
        self.blocks = 0;
        self.block.clear();
        self.zero_block = None;
        self.costs.clear();
        self.pending.clear();
    }

    /// Hands out a block, which holds stale samples (zeros when new), and returns its number.
    fn push_block(&mut self) -> usize {
        let b = self.blocks;
        self.blocks += 1;
        let end = 4 * self.stride * self.blocks;
        if self.data.len() < end {
            self.data.resize(end, 0.0);
        }
        b
    }

    /// Whether profile `i` is not sampled yet (its cost only a lower bound).
    #[inline]
    pub(super) fn is_pending(&self, i: usize) -> bool {
        self.pending[i].is_some()
    }

    /// The four sample rows of profile `i`, each [`padded_len`]`(n)` samples long (a fill may
    /// write the padding).
    #[inline]
    fn rows_mut(&mut self, i: usize) -> [&mut [f64]; 4] {
        let (n, b) = (self.stride, self.block[i]);
        let (value, rest) = self.data[4 * n * b..4 * n * (b + 1)].split_at_mut(n);
        let (first, rest) = rest.split_at_mut(n);
        let (second, third) = rest.split_at_mut(n);
        [value, first, second, third]
    }

    pub(super) fn len(&self) -> usize {
        self.costs.len()
    }

    #[inline]
    pub(super) fn get(&self, i: usize) -> Profile1d<'_> {
        let (n, stride, b) = (self.n, self.stride, self.block[i]);
        let block = &self.data[4 * stride * b..4 * stride * (b + 1)];
        let (value, rest) = block.split_at(stride);
        let (first, rest) = rest.split_at(stride);
        let (second, third) = rest.split_at(stride);
        let [value, first, second, third] = [value, first, second, third].map(|row| &row[..n]);
        let c = self.costs[i];
        Profile1d {
            value,
            first,
            second,
            third,
            cost: c.cost,
            raw: c.raw,
        }
    }

    /// Appends a profile with a block of its own and returns its four sample rows (padded, see
    /// [`Profiles::rows_mut`]), which hold stale samples: the caller writes every one.
    fn push_rows(&mut self) -> [&mut [f64]; 4] {
        let block = self.push_block();
        self.block.push(block);
        self.pending.push(None);
        self.rows_mut(self.block.len() - 1)
    }

    /// Appends a pending profile made from `spec` with cost `cost` (a lower bound or NaN),
    /// reading the zero block until [`Builder::complete`] gives it a block of its own.
    fn push_pending(&mut self, spec: Spec, cost: f64) -> usize {
        let block = match self.zero_block {
            Some(block) => block,
            None => {
                let block = self.push_block();
                self.zero_block = Some(block);
                self.rows_mut_of_block(block).fill(0.0);
                block
            }
        };
        self.block.push(block);
        self.pending.push(Some(spec));
        self.costs.push(ProfileCosts {
            cost,
            raw: [0.0; 5],
            ok_speed: true,
            ok_accel: true,
        });
        self.costs.len() - 1
    }

    /// The samples of block `b`.
    fn rows_mut_of_block(&mut self, b: usize) -> &mut [f64] {
        let n = self.stride;
        &mut self.data[4 * n * b..4 * n * (b + 1)]
    }
}

/// What a pending profile is made from.
#[derive(Debug, Clone, Copy)]
pub(super) enum Spec {
    Lateral(LatSpec),
    Longitudinal(LonSpec),
}

/// What a lateral profile is made from (see [`Builder::lateral`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct LatSpec {
    pub(super) poly: Poly5,
    pub(super) horizon_s: f64,
    pub(super) d_end: f64,
}

/// What a longitudinal profile is made from (see [`Builder::longitudinal`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct LonSpec {
    poly: Poly5,
    horizon_s: f64,
    /// `Some(s_f)`: hold s_f after the horizon (stopping); None: constant speed (velocity keeping).
    hold: Option<f64>,
    end_speed: f64,
    end_term: f64,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Candidate {
    pub(super) lat: usize,
    pub(super) lon: usize,
    pub(super) mode: Mode,
    pub(super) d_end: f64,
    pub(super) end_value: f64,
    pub(super) horizon_s: f64,
    /// Stop point s_f of a following candidate [m] (NaN for velocity keeping).
    pub(super) stop_point: f64,
    pub(super) cheap: f64,
}

/// The 51 sample times (planner-spec 4.1) and the "inside the polynomial" rule.
#[derive(Debug, Clone)]
pub struct TimeSamples {
    pub t: Vec<f64>,
    /// Powers of every sample time, shared by every polynomial evaluated on the grid.
    pub(super) powers: PowerColumns,
    pub(super) grid: TimeGrid,
    pub(super) dt: f64,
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
        let powers = PowerColumns::new(&t);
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

/// `start`, `start + step`, … (each the previous plus `step`) while `<= stop + tolerance`, at
/// most 10 001 values; none for a NaN bound. An iterator, so that the following candidates'
/// horizons need no `Vec` per stop (issue 15).
pub(super) fn inclusive_range(start: f64, stop: f64, step: f64, tolerance: f64) -> impl Iterator<Item = f64> {
    let mut v = start;
    let mut count = 0usize;
    std::iter::from_fn(move || {
        (count <= 10_000 && v <= stop + tolerance).then(|| {
            let value = v;
            v += step;
            count += 1;
            value
        })
    })
}

#[inline]
pub(super) fn exceeds(value: f64, limit: f64, compare: LimitCompare) -> bool {
    match compare {
        LimitCompare::IntegerTruncated => value.trunc().abs() > limit,
        LimitCompare::Real => value.abs() > limit,
    }
}

/// A kinematic limit prepared for [`exceeds`] without `trunc`: |trunc(v)| = ⌊|v|⌋ is an integer,
/// so ⌊|v|⌋ > L exactly when |v| ≥ ⌊L⌋ + 1 (and never when L = +∞; NaN compares false both ways).
#[derive(Debug, Clone, Copy)]
pub(super) struct Limit {
    /// Exceeded when |v| > this (real comparison) or |v| >= this (integer-truncated comparison).
    pub(super) bound: f64,
    pub(super) inclusive: bool,
}

impl Limit {
    pub(super) fn new(limit: f64, compare: LimitCompare) -> Self {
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
    pub(super) fn exceeded_by(&self, value: f64) -> bool {
        if self.inclusive {
            value.abs() >= self.bound
        } else {
            value.abs() > self.bound
        }
    }

    /// Whether the limit is exceeded by [`abs_max`] of `values` (the largest |v|, from 0):
    /// `exceeded_by` grows with |v| and a NaN never exceeds (nor becomes the maximum), so that
    /// is whether it is exceeded by 0 or by some value. Tested value by value into one flag,
    /// without a branch or a float maximum carried from sample to sample, so the loop
    /// vectorises.
    #[inline]
    pub(super) fn exceeded_by_any(&self, values: &[f64]) -> bool {
        let bound = self.bound;
        let any = if self.inclusive {
            values.iter().fold(false, |any, v| any | (v.abs() >= bound))
        } else {
            values.iter().fold(false, |any, v| any | (v.abs() > bound))
        };
        any || self.exceeded_by(0.0)
    }
}

/// The largest |v| of `values` and then of `last` (if any), from 0 (NaNs skipped): with `last`
/// the largest |v| of `values` followed by any number (at least one) of copies of `last`.
#[inline]
pub(super) fn abs_max(values: &[f64], last: Option<f64>) -> f64 {
    let step = |m: f64, v: f64| if v.abs() > m { v.abs() } else { m };
    let m = values.iter().fold(0.0f64, |m, &v| step(m, v));
    last.map_or(m, |v| step(m, v))
}

/// `acc` + Σ|v| in sample order (from −0 it is what `Iterator::sum` adds).
#[inline]
pub(super) fn abs_sum_from(acc: f64, values: &[f64]) -> f64 {
    values.iter().fold(acc, |acc, v| acc + v.abs())
}

/// Σ|v| of the first `n` samples of each row, every sum from −0 in sample order (as
/// [`abs_sum_from`] adds), all rows in one pass. The rows are zipped, not indexed: indexed
/// (`row[k]` for `k < n` on rows sliced to `n`), the loop kept a bounds check per sample.
#[inline]
pub(super) fn abs_sums<const R: usize>(rows: [&[f64]; R], n: usize) -> [f64; R] {
    let mut sums = [-0.0; R];
    match rows.map(|row| &row[..n]).as_slice() {
        [a, b] => {
            for (a, b) in a.iter().zip(*b) {
                add_abs(&mut sums, [*a, *b]);
            }
        }
        [a, b, c, d] => {
            for ((a, b), (c, d)) in a.iter().zip(*b).zip(c.iter().zip(*d)) {
                add_abs(&mut sums, [*a, *b, *c, *d]);
            }
        }
        rows => {
            for k in 0..n {
                for (sum, row) in sums.iter_mut().zip(rows) {
                    *sum += row[k].abs();
                }
            }
        }
    }
    sums
}

/// Adds |v| of one sample of every row to the row's sum (rows beyond `values` untouched).
#[inline(always)]
fn add_abs<const R: usize, const V: usize>(sums: &mut [f64; R], values: [f64; V]) {
    for (sum, v) in sums.iter_mut().zip(values) {
        *sum += v.abs();
    }
}

/// Fills the first `n_in` samples of the padded `rows` ([`Profiles::rows_mut`]) with `poly` and
/// returns the rows cut to their `n` samples, for the caller to write the samples from `n_in`
/// on. The fill runs whole vector blocks ([`padded_len`]`(n_in)` samples, no scalar
/// remainder): the samples it writes after `n_in` are the caller's to overwrite.
#[inline(always)]
fn fill_inside<'r>(
    poly: &crate::poly::Prepared,
    powers: &PowerColumns,
    rows: [&'r mut [f64]; 4],
    n_in: usize,
    n: usize,
) -> [&'r mut [f64]; 4] {
    let [value, first, second, third] = rows;
    poly.fill(powers, [&mut value[..padded_len(n_in)], first, second, third]);
    [value, first, second, third].map(|row| &mut row[..n])
}

pub(super) struct Builder<'a> {
    pub(super) profile: &'a Profile,
    pub(super) times: &'a TimeSamples,
    pub(super) max_speed: Limit,
    pub(super) max_accel: Limit,
}

impl<'a> Builder<'a> {
    pub(super) fn new(profile: &'a Profile, times: &'a TimeSamples) -> Self {
        let (h, compare) = (&profile.hyper, profile.switches.limit_compare);
        Builder {
            profile,
            times,
            max_speed: Limit::new(h.max_speed, compare),
            max_accel: Limit::new(h.max_accel, compare),
        }
    }

    /// Lateral profile: polynomial inside, then hold `d_end` (planner-spec 4.4, 4.5). Returns
    /// its index in `out`.
    ///
    /// With `Some(lower_bound)` ([`Builder::lateral_lower_bound`] of `spec`) the profile is
    /// stored unsampled, with that cost, and sampled by [`Builder::complete`] when a candidate
    /// with it comes first in the search (issue 15: in two_lanes 72 % of the laterals, and 55 %
    /// are following ones, are read by no candidate the search pops; see `following`).
    pub(super) fn lateral(&self, spec: LatSpec, out: &mut Profiles, lower_bound: Option<f64>) -> usize {
        match lower_bound {
            Some(cost) => out.push_pending(Spec::Lateral(spec), cost),
            None => {
                let costs = self.sample_lateral(&spec, out.push_rows());
                out.costs.push(costs);
                out.len() - 1
            }
        }
    }

    /// [`Builder::lateral`]'s lower bound of the cost, without sampling: the four sums over the
    /// samples inside the horizon bounded from below ([`crate::poly::Prepared::abs_sum_lower_bounds`]),
    /// then Σ|d| with the m = n − n_in held |d_end| added one by one, so at least
    /// (Σ_inside + m·|d_end|)·(1 − m·2⁻⁵³): the bound takes that sum times (1 − 10⁻¹²), whose
    /// two roundings (2⁻⁵³ each) keep it below for any m up to thousands. |d| at the last
    /// sample is |d_end| when it is held, else the polynomial's (bounded by 0). Float sums
    /// and products by the non-negative weights are monotone, so the cost is no smaller.
    pub(super) fn lateral_lower_bound(&self, spec: &LatSpec) -> f64 {
        let h = &self.profile.hyper;
        let n = self.times.t.len();
        let n_in = self.times.inside(spec.horizon_s);
        let [c_d_inside, c_dd, c_ddd, c_dddd] = spec.poly.prepared().abs_sum_lower_bounds(&self.times.powers, n_in);
        let held = spec.d_end.abs();
        let (c_d, c_ed) = if n_in < n {
            ((c_d_inside + (n - n_in) as f64 * held) * (1.0 - 1e-12), held)
        } else {
            (c_d_inside, 0.0)
        };
        h.kd * c_d + h.k_ed * c_ed + h.kv * c_dd + h.ka * c_ddd + h.kj * c_dddd
    }

    /// Samples a lateral profile into `rows`: its cost terms. Every sum runs in sample order
    /// from −0, as `Iterator::sum` does.
    fn sample_lateral(&self, spec: &LatSpec, rows: [&mut [f64]; 4]) -> ProfileCosts {
        let LatSpec { poly, horizon_s, d_end } = *spec;
        let h = &self.profile.hyper;
        let n = self.times.t.len();
        let n_in = self.times.inside(horizon_s);
        let poly = poly.prepared();
        let [value, first, second, third] = fill_inside(&poly, &self.times.powers, rows, n_in, n);
        value[n_in..].fill(d_end);
        for row in [&mut *first, &mut *second, &mut *third] {
            row[n_in..].fill(0.0);
        }
        let [c_d_inside, c_dd, c_ddd, c_dddd] = abs_sums([&*value, &*first, &*second, &*third], n_in);
        let c_d = abs_sum_from(c_d_inside, &value[n_in..]);
        let c_ed = value[n - 1].abs();
        ProfileCosts {
            raw: [c_d, c_ed, c_dd, c_ddd, c_dddd],
            cost: h.kd * c_d + h.k_ed * c_ed + h.kv * c_dd + h.ka * c_ddd + h.kj * c_dddd,
            ok_speed: true,
            ok_accel: true,
        }
    }

    /// Longitudinal profile. `hold` is `Some(s_f)` for stopping (hold s_f after the horizon),
    /// `None` for velocity keeping (constant-speed extension at `end_speed`). Returns its index
    /// in `out`.
    ///
    /// With `pending` the profile is stored unsampled, with a lower bound of its cost (the cost
    /// without its two sums, which are >= 0: every other term is computed as when sampled, from
    /// the two or three samples it reads); [`Builder::complete`] samples it when a candidate
    /// with it may still win. Most following profiles (one candidate each) never are; the
    /// velocity-keeping ones, shared by every end offset, are sampled at once.
    // The five published inputs of the profile plus where it goes and when it is sampled.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn longitudinal(
        &self,
        poly: &Poly5,
        horizon_s: f64,
        hold: Option<f64>,
        end_speed: f64,
        end_term: f64,
        out: &mut Profiles,
        pending: bool,
    ) -> usize {
        let spec = LonSpec {
            poly: *poly,
            horizon_s,
            hold,
            end_speed,
            end_term,
        };
        let cost = if pending {
            self.longitudinal_lower_bound(&spec)
        } else {
            f64::NAN
        };
        let i = out.push_pending(Spec::Longitudinal(spec), cost);
        if !pending {
            self.complete(out, i);
        }
        i
    }

    /// Samples pending profile `i` of `profiles` (see [`Builder::lateral`],
    /// [`Builder::longitudinal`]); nothing if it already is.
    pub(super) fn complete(&self, profiles: &mut Profiles, i: usize) {
        if let Some(spec) = profiles.pending[i].take() {
            profiles.block[i] = profiles.push_block();
            let rows = profiles.rows_mut(i);
            profiles.costs[i] = match spec {
                Spec::Lateral(spec) => self.sample_lateral(&spec, rows),
                Spec::Longitudinal(spec) => self.sample_longitudinal(&spec, rows),
            };
        }
    }

    /// [`Builder::longitudinal`]'s lower bound of the cost: the same expression with the two
    /// sums (of |s̈| and |s⃛|, each >= 0) replaced by 0, so no larger (float sums and products
    /// of non-negative terms are monotone). The end terms read the samples the sampled rows
    /// would hold at 0 and n − 1, computed the same way.
    fn longitudinal_lower_bound(&self, spec: &LonSpec) -> f64 {
        let h = &self.profile.hyper;
        let n = self.times.t.len();
        let n_in = self.times.inside(spec.horizon_s);
        let poly = spec.poly.prepared();
        let at = |k: usize| poly.eval(&self.times.powers.at(k));
        // Before the horizon the polynomial; after it the hold (stopping), or the running sum
        // from the last polynomial sample (0 when there is none) and the end speed.
        let (v_first, v_last, d_last) = match spec.hold {
            Some(s_f) => {
                let first = if n_in >= 1 { at(0).value } else { s_f };
                let last = if n_in >= n { at(n - 1).value } else { s_f };
                (first, last, 0.0)
            }
            None => {
                let first = if n_in >= 1 { at(0).value } else { 0.0 };
                let mut last = if n_in >= 1 { at(n_in - 1).value } else { 0.0 };
                for _ in n_in.max(1)..n {
                    last += spec.end_speed * h.dt;
                }
                let d_last = if n_in >= n { at(n - 1).first } else { spec.end_speed };
                (first, last, d_last)
            }
        };
        let c_eff = 100.0 / (v_last - v_first).max(10.0);
        let (end_error, end_weight) = match spec.hold {
            None => ((spec.end_term - d_last).abs(), h.k_ev),
            Some(_) => ((spec.end_term - v_last).abs(), h.k_es),
        };
        let (c_sdd, c_sddd) = (0.0, 0.0);
        h.ka * c_sdd + h.kj * c_sddd + h.kt * spec.horizon_s + end_weight * end_error + h.k_ef * c_eff
    }

    /// Samples a longitudinal profile into `rows`: its cost terms and kinematic limits.
    fn sample_longitudinal(&self, spec: &LonSpec, rows: [&mut [f64]; 4]) -> ProfileCosts {
        let LonSpec {
            poly,
            horizon_s,
            hold,
            end_speed,
            end_term,
        } = *spec;
        let poly = &poly;
        let h = &self.profile.hyper;
        let n = self.times.t.len();
        let n_in = self.times.inside(horizon_s);
        let poly_raw = poly;
        let poly = poly.prepared();
        // Every sample is written (the rows hold stale samples): after the horizon the hold,
        // or the constant-speed extension (from 0 when there is no polynomial sample).
        let [value, first, second, third] = fill_inside(&poly, &self.times.powers, rows, n_in, n);
        second[n_in..].fill(0.0);
        third[n_in..].fill(0.0);
        match hold {
            Some(s_f) => {
                value[n_in..].fill(s_f);
                first[n_in..].fill(0.0);
            }
            None => {
                if let Some(v0) = value.first_mut().filter(|_| n_in == 0) {
                    *v0 = 0.0;
                }
                // value[k] = value[k − 1] + end_speed · dt from k = max(n_in, 1), the step
                // multiplied once (the same product every sample) and the running value kept
                // in a register: no bounds checks and no reload of dt per sample.
                let step = end_speed * h.dt;
                if let Some((last, rest)) = value[n_in.max(1) - 1..].split_first_mut() {
                    let mut last = *last;
                    for v in rest {
                        last += step;
                        *v = last;
                    }
                }
                first[n_in..].fill(end_speed);
            }
        }
        // The published test: the limit exceeded by some sample. With the guard below, which
        // needs the sampled maxima, it is decided from them; without, sample by sample
        // (`exceeded_by_any`, the same answer), the samples after the horizon by the first of
        // them: each row holds one value there (the end speed or 0, and 0).
        let guard = self.profile.switches.guard_short_horizons;
        let row_max = |row: &[f64]| abs_max(&row[..n_in], row.get(n_in).copied());
        let maxima = guard.then(|| (row_max(first), row_max(second)));
        let exceeded = |limit: &Limit, row: &[f64]| {
            limit.exceeded_by_any(&row[..n_in]) || row.get(n_in).is_some_and(|&v| limit.exceeded_by(v))
        };
        let (mut ok_speed, mut ok_accel) = match maxima {
            Some((v, a)) => (!self.max_speed.exceeded_by(v), !self.max_accel.exceeded_by(a)),
            None => (!exceeded(&self.max_speed, first), !exceeded(&self.max_accel, second)),
        };
        if let Some((v_abs_max, a_abs_max)) = maxima.filter(|_| ok_speed || ok_accel) {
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
        let [c_sdd, c_sddd] = abs_sums([&*second, &*third], n_in);
        let c_eff = 100.0 / (value[n - 1] - value[0]).max(10.0);
        let end_error = match hold {
            None => (end_term - first[n - 1]).abs(),
            Some(_) => (end_term - value[n - 1]).abs(),
        };
        let end_weight = if hold.is_none() { h.k_ev } else { h.k_es };
        ProfileCosts {
            raw: [c_sdd, c_sddd, c_eff, end_error, 0.0],
            cost: h.ka * c_sdd + h.kj * c_sddd + h.kt * horizon_s + end_weight * end_error + h.k_ef * c_eff,
            ok_speed,
            ok_accel,
        }
    }
}

/// The velocity-keeping candidates of one lane (planner-spec 4.4): every end offset, horizon and
/// end speed, from the start state `f0` in the lane's Frenet frame.
pub(super) fn velocity_keeping(
    b: &Builder<'_>,
    req: &PlanRequest<'_>,
    f0: &FrenetState,
    lats: &mut Profiles,
    lons: &mut Profiles,
    cands: &mut Vec<Candidate>,
) {
    let h = &b.profile.hyper;
    let sw = &b.profile.switches;
    let (s0, s0d, s0dd) = (f0.s, f0.s_d, f0.s_dd);
    let (d0, d0d, d0dd) = (f0.d, f0.d_d, f0.d_dd);
    let offsets = lateral_offsets(sw.lateral_offsets, req.lane.width, h.d_road_w);
    let horizons: Vec<f64> = inclusive_range(h.mint, h.maxt, h.t_sample_step, 1e-9).collect();
    let spread = h.v_sample_step * h.n_s_sample;
    let speeds: Vec<f64> = inclusive_range(
        req.target_speed - spread,
        req.target_speed + spread,
        h.v_sample_step,
        1e-9,
    )
    .collect();
    let lon_base = lons.len();
    for &horizon in &horizons {
        for &v in &speeds {
            let poly = Poly5::quartic(s0, s0d, s0dd, v, 0.0, horizon);
            b.longitudinal(&poly, horizon, None, v, req.target_speed, lons, false);
        }
    }
    for &d_end in &offsets {
        for (ti, &horizon) in horizons.iter().enumerate() {
            let spec = LatSpec {
                poly: Poly5::quintic(d0, d0d, d0dd, d_end, 0.0, 0.0, horizon),
                horizon_s: horizon,
                d_end,
            };
            let lat = b.lateral(spec, lats, None);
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
}

mod following;

pub(super) use following::{find_leader, following};

#[cfg(test)]
mod tests;
