//! Branch-and-bound selection within a lane (planner-spec 4.8–4.12) and across lanes (4.10).
//!
//! Candidates are visited in ascending cheap cost; each is traced (approximate collision proofs
//! and the obstacle-cost lower bounds of [`super::bounds`] first, then the published collision
//! test), checked for curvature and yaw rate, and its exact obstacle cost summed until it
//! provably cannot beat the best. The search stops once the next cheap cost exceeds the best
//! full cost.

use super::bounds::{Bound, Ends, ObstacleRects, Tier};
use super::candidates::{exceeds, Builder, Candidate, Profile1d, Profiles, TimeSamples};
use super::queue::{cheap_cost, entry_parts, queue_entry, QueueEntry, SearchQueue};
use super::trace::{trace_candidate, visit_order, Geometry, HeadingFix, RefCache, TraceScratch, TraceStop};
use super::{CandidateCounts, Costs, LanePlan, Mode, Path, PlanRequest, SHORT_PATH_M};
use crate::geometry::{wrap_angle, BoxShape, OrientedBox, EGO_SIZE};
use crate::profile::Profile;

/// One lane's sampled candidates and what the search reads.
pub(super) struct Lane<'a> {
    pub(super) req: &'a PlanRequest<'a>,
    pub(super) profile: &'a Profile,
    pub(super) times: &'a TimeSamples,
    pub(super) cands: &'a [Candidate],
    /// Arc length of the start state [m].
    pub(super) s0: f64,
    /// Evaluate and keep every feasible candidate (no pruning).
    pub(super) collect_all: bool,
}

/// Working memory of the search, borrowed from [`super::PlanScratch`].
pub(super) struct SearchScratch<'s> {
    pub(super) refs: &'s mut RefCache,
    pub(super) trace: &'s mut TraceScratch,
    /// Per obstacle and time index: the end circles of its box, and the box as a rectangle.
    pub(super) obstacle_ends: &'s [Vec<Ends>],
    pub(super) obstacle_rects: &'s [ObstacleRects],
    /// Suffix sums of the lower bounds of the obstacle-cost terms of the candidate in hand.
    pub(super) rest: &'s mut Vec<f64>,
}

/// The ego box shape and its inscribed circles (for the lower bounds).
struct Ego {
    shape: BoxShape,
    circles: ([(f64, f64); 2], f64),
}

impl Ego {
    fn new() -> Self {
        let shape = BoxShape::new(EGO_SIZE, 0.0);
        Ego {
            circles: shape.inscribed_circles(),
            shape,
        }
    }
}

/// A fully evaluated feasible candidate.
pub(super) struct Evaluated {
    /// Cheap cost plus weighted obstacle cost (without the lane-change cost).
    pub(super) total: f64,
    /// Index of the candidate.
    pub(super) index: usize,
    pub(super) geometry: Geometry,
    /// Σ 1/distance to obstacles [1/m].
    pub(super) c_o: f64,
}

/// Branch-and-bound over the candidates in `entries`, whose keys are exact where `exact` says so
/// (see [`super::queue::queue_by_cheap_cost`]), visited in ascending cheap cost from a
/// [`SearchQueue`]: the best candidate (lowest total; ties to the later index)
/// and, with `collect_all`, every feasible one.
///
/// A candidate whose key is a lower bound (its lateral or longitudinal profile pending) is
/// sampled when it comes first (`b`), and goes back with its cheap cost, unless infeasible. The candidates that
/// can win are then all evaluated whatever the order (everything skipped is strictly worse
/// than a candidate evaluated, and ties go to the later index), so the best is the one of the
/// sorted search. That holds without NaN costs: with `lazy` a NaN cheap cost or total returns
/// None (the caller then samples every profile and searches again without `lazy`, as the
/// sorted search did).
///
/// With `lazy` and without `collect_all`, candidate `warm` (the lane's last winner, see
/// [`super::LaneHistory`]; any index) is evaluated first, against +∞ ([`sampled_entry`]): if it
/// is feasible it is the first best, and it is not evaluated again when popped. The result
/// cannot change: every test that skips a candidate is strict (`cheap > best`, the tiers'
/// `exceeds`, the exact sum's early stop all prove a total *above* the best's), so a candidate
/// with the minimum total is never skipped whatever real candidate's total bounds the search,
/// and `better` (ties to the later index) makes it the best once it is evaluated, whatever
/// was evaluated before. As for the pending keys, that holds without NaN costs: a NaN total or
/// cheap cost that the search reaches (the warm candidate's included) returns None, and the
/// caller's sorted search runs without a warm start. Each candidate is counted once (the warm
/// one when it is traced). Until the warm candidate's own entry comes, the tracer's collision
/// proofs at the other samples run before the first tier of the bounds (`proofs_first`, an
/// order only).
// `search`, `evaluate` and `trace` (one call site each) are always inlined into
// `plan_lane_with`, as the inliner did while they shared its code generation unit: a change
// elsewhere in the crate that cut the units differently left them out of line, one after the
// other (paper_stop +1.4 % instructions; issue 15v).
#[inline(always)]
pub(super) fn search(
    lane: &Lane<'_>,
    b: &Builder<'_>,
    (lats, lons): (&mut Profiles, &mut Profiles),
    (entries, exact, deep): (&mut Vec<QueueEntry>, &mut [bool], &mut bool),
    work: &mut SearchScratch<'_>,
    counts: &mut CandidateCounts,
    (lazy, warm): (bool, Option<usize>),
) -> Option<(Option<Evaluated>, Vec<Evaluated>)> {
    let h = &lane.profile.hyper;
    let mut best: Option<Evaluated> = None;
    // With `collect_all`, every feasible candidate is evaluated and kept (for pictures, 4.12).
    let mut feasible: Vec<Evaluated> = Vec::new();
    let ego = Ego::new();
    // The warm candidate's entry with its cheap cost, evaluated first; once it is, `warmed`
    // holds its index while its own entry is still in the queue.
    let mut first = warm
        .filter(|&w| lazy && !lane.collect_all && w < lane.cands.len())
        .and_then(|w| sampled_entry(lane, b, (lats, lons), w).ok());
    let mut warmed = None;
    let mut queue = SearchQueue::new(std::mem::take(entries), *deep);
    let mut nan = false;
    loop {
        let from_warm = first.is_some();
        let Some(entry) = first.take().or_else(|| queue.pop()) else {
            break;
        };
        let (cheap, i) = entry_parts(entry);
        if let Some(b) = &best {
            if !lane.collect_all && cheap > b.total {
                counts.pruned += 1 + queue.len() as u32 - u32::from(warmed.is_some());
                break;
            }
        }
        if from_warm {
            warmed = Some(i);
        } else if warmed == Some(i) {
            warmed = None;
            continue;
        }
        if !exact[i] && !from_warm {
            match sampled_entry(lane, b, (lats, lons), i) {
                Ok(entry) => {
                    exact[i] = true;
                    queue.put_back(entry);
                }
                Err(Limit::Speed) => counts.too_fast += 1,
                Err(Limit::Accel) => counts.too_much_accel += 1,
            }
            continue;
        }
        let c = Candidate { cheap, ..lane.cands[i] };
        // Obstacle cost, summed obstacle by obstacle as published; abandoned as soon as the
        // partial sum already makes this candidate worse than the best (the terms are >= 0).
        let bound = if lane.collect_all {
            f64::INFINITY
        } else {
            best.as_ref().map_or(f64::INFINITY, |b| b.total)
        };
        // Until the warm candidate's entry comes, the candidates cheaper than it mostly
        // collide (a cold search traces them against +∞): its bound lets the tiers reject
        // those that do not, after the collision proofs for the others.
        let proofs_first = warmed.is_some() && best.as_ref().is_some_and(|b| Some(b.index) == warmed);
        let Some((g, c_o)) = evaluate(lane, (lats, lons), &c, (bound, proofs_first), &ego, work, counts) else {
            continue;
        };
        let total = c.cheap + h.ko * c_o;
        if lazy && (total.is_nan() || cheap.is_nan()) {
            nan = true;
            break;
        }
        let better = match &best {
            None => true,
            Some(b) => total < b.total || (total == b.total && i > b.index),
        };
        let evaluated = |geometry| Evaluated {
            total,
            index: i,
            geometry,
            c_o,
        };
        if lane.collect_all {
            if better {
                best = Some(evaluated(g.clone()));
            }
            feasible.push(evaluated(g));
        } else if better {
            best = Some(evaluated(g));
        }
    }
    *deep = queue.went_deep();
    *entries = queue.into_vec();
    (!nan).then_some((best, feasible))
}

/// The kinematic limit a candidate's longitudinal profile breaks.
enum Limit {
    Speed,
    Accel,
}

/// The queue entry (exact cheap cost, index) of candidate `i` with its pending profiles
/// sampled, or the limit it breaks: for a pending candidate that comes first in [`search`],
/// and for the warm candidate (an infeasible one is then met by the search as any other).
#[inline(always)]
fn sampled_entry(
    lane: &Lane<'_>,
    b: &Builder<'_>,
    (lats, lons): (&mut Profiles, &mut Profiles),
    i: usize,
) -> Result<QueueEntry, Limit> {
    let c = &lane.cands[i];
    b.complete(lats, c.lat);
    b.complete(lons, c.lon);
    let lon = lons.costs[c.lon];
    if !lon.ok_speed {
        Err(Limit::Speed)
    } else if !lon.ok_accel {
        Err(Limit::Accel)
    } else {
        Ok(queue_entry(cheap_cost(&lane.profile.hyper, lats, lons, c), i as u32))
    }
}

/// Evaluates one candidate: its geometry and obstacle cost, or None (counted in `counts`) if it
/// is off the spline, collides, is too curved, turns too fast or provably exceeds `bound`.
#[inline(always)]
fn evaluate(
    lane: &Lane<'_>,
    (lats, lons): (&Profiles, &Profiles),
    c: &Candidate,
    (bound, proofs_first): (f64, bool),
    ego: &Ego,
    work: &mut SearchScratch<'_>,
    counts: &mut CandidateCounts,
) -> Option<(Geometry, f64)> {
    let (h, sw) = (&lane.profile.hyper, &lane.profile.switches);
    let g = match trace(lane, (lats, lons), c, (bound, proofs_first), ego, work) {
        Ok(g) => g,
        Err(TraceStop::OffSpline) => {
            counts.off_spline += 1;
            return None;
        }
        Err(TraceStop::Collision) => {
            counts.evaluated += 1;
            counts.collision += 1;
            return None;
        }
        Err(TraceStop::Bounded) => {
            counts.bounded += 1;
            return None;
        }
    };
    counts.evaluated += 1;
    if g.curvature
        .iter()
        .any(|&v| exceeds(v, h.max_curvature, sw.limit_compare))
    {
        counts.too_curved += 1;
        return None;
    }
    if sw.yaw_rate_check
        && g.yaw
            .windows(2)
            .any(|w| (wrap_angle(w[1] - w[0]) / h.dt).abs() > h.max_yaw_rate)
    {
        counts.yaw_rate += 1;
        return None;
    }
    let c_o = exact_obstacle_cost(lane, c.cheap, bound, &work.trace.ego_boxes, work.rest)?;
    Some((g, c_o))
}

/// Traces candidate `c` (see [`trace_candidate`]) with the collision test against the perceived
/// obstacles and the two-tier obstacle-cost lower bounds against `bound`; with `proofs_first`
/// the approximate collision proofs at the samples after the near-hint ones are tried before
/// the first tier instead of after it.
#[inline(always)]
fn trace(
    lane: &Lane<'_>,
    (lats, lons): (&Profiles, &Profiles),
    c: &Candidate,
    (bound, proofs_first): (f64, bool),
    ego: &Ego,
    work: &mut SearchScratch<'_>,
) -> Result<Geometry, TraceStop> {
    let (req, times) = (lane.req, lane.times);
    let (h, sw) = (&lane.profile.hyper, &lane.profile.switches);
    let (lat, lon) = (lats.get(c.lat), lons.get(c.lon));
    let fix = (c.mode == Mode::Following && (c.stop_point - lane.s0).abs() < SHORT_PATH_M).then(|| HeadingFix {
        yaw_start: req.start.pose.yaw,
        horizon_s: c.horizon_s,
        n_inside: times.inside(c.horizon_s),
        times: &times.t,
    });
    let (obstacle_ends, obstacle_rects) = (work.obstacle_ends, work.obstacle_rects);
    let rest = &mut *work.rest;
    rest.clear();
    trace_candidate(
        req.lane.spline,
        &lat,
        (c.lon, &lon),
        work.refs,
        fix,
        sw,
        work.trace,
        (obstacle_rects, proofs_first),
        |k, e| {
            req.obstacles
                .iter()
                .any(|ob| ob.boxes.get(k).is_some_and(|o| !e.circles_apart(o) && e.overlaps(o)))
        },
        |samples, tier| {
            // Lower bounds of the obstacle cost: `rest[j]` bounds the terms from the j-th on,
            // so the exact sum below can also stop as soon as what it has plus what must
            // follow exceeds the bound. The margin keeps the test conservative against
            // rounding in the sums.
            if !bound.is_finite() {
                return Bound::Below;
            }
            // Two tiers: inscribed circles (cheap), then rectangles (tight); each stops as soon
            // as the terms so far exceed the bound.
            let floor = bound_floor(c.cheap, h.ko, bound);
            let exceeds = |sum: f64| sum > floor && c.cheap + h.ko * (sum * (1.0 - 1e-9)) > bound;
            let exceeds_bound = |rest: &mut Vec<f64>| {
                rest.push(0.0);
                for j in (0..rest.len() - 1).rev() {
                    rest[j] += rest[j + 1];
                }
                exceeds(rest[0])
            };
            match tier {
                Tier::Circles(from) => {
                    let order = visit_order(from, samples.m);
                    samples.obstacle_cost_lower_bounds(obstacle_ends, ego.circles, order, rest, exceeds)
                }
                Tier::Rectangles(from) => {
                    let order = visit_order(from, samples.m);
                    match samples.obstacle_cost_tight_bounds(obstacle_rects, &ego.shape, order, rest, exceeds) {
                        Bound::Below if exceeds_bound(rest) => Bound::Exceeds,
                        found => found,
                    }
                }
            }
        },
    )
}

/// A floor for the lower bounds' partial sums of the obstacle cost, under which a candidate of
/// cheap cost `cheap` cannot exceed `bound`: the published-order test `cheap + ko · (sum ·
/// (1 − 1e-9)) > bound` (floating-point multiplication and addition are monotone, so a lower
/// bound of c_o gives a lower bound of the published total) never holds for `sum` ≤ the floor,
/// a relative 1e-6 under (bound − cheap) / ko, far beyond that division's rounding. The floor
/// only filters, so a running sum is compared with one number until it comes close; −∞ (filter
/// nothing) where it is not finite.
fn bound_floor(cheap: f64, ko: f64, bound: f64) -> f64 {
    let t = (bound - cheap) / ko;
    if ko > 0.0 && t.is_finite() {
        t - t.abs() * 1e-6
    } else {
        f64::NEG_INFINITY
    }
}

/// The exact obstacle cost Σ 1/distance of a collision-free candidate whose ego boxes are
/// `ego_boxes`, summed obstacle by obstacle as published, or None as soon as the candidate
/// (cheap cost `cheap`) provably exceeds `bound` (`rest`: suffix sums of the lower bounds).
fn exact_obstacle_cost(
    lane: &Lane<'_>,
    cheap: f64,
    bound: f64,
    ego_boxes: &[OrientedBox],
    rest: &[f64],
) -> Option<f64> {
    let h = &lane.profile.hyper;
    let mut c_o = 0.0;
    let mut term = 0;
    for ob in lane.req.obstacles {
        for (e, o) in ego_boxes.iter().zip(&ob.boxes) {
            term += 1;
            // These pairs passed the collision test just above, so they are apart.
            let dist = e.distance_apart(o);
            if dist.is_finite() {
                c_o += 1.0 / dist;
            }
            // Float sums of non-negative terms never decrease, so the first test is exact;
            // the second carries a relative margin far above the rounding of ~100 terms.
            let still_to_come = rest.get(term).copied().unwrap_or(0.0);
            if cheap + h.ko * c_o > bound || cheap + h.ko * ((c_o + still_to_come) * (1.0 - 1e-9)) > bound {
                return None;
            }
        }
    }
    Some(c_o)
}

/// The lane's plan from the search result: its best with the lane-change cost added and, with
/// `collect_all`, the per-offset bests (planner-spec 4.12).
pub(super) fn lane_plan(
    lane: &Lane<'_>,
    (lats, lons): (&Profiles, &Profiles),
    best: Option<Evaluated>,
    mut feasible: Vec<Evaluated>,
    counts: CandidateCounts,
    leader_s: Option<f64>,
) -> LanePlan {
    let (req, times, h) = (lane.req, lane.times, &lane.profile.hyper);
    let c_lane = match req.previous_lane {
        Some(prev) => (req.lane.id as f64 - prev as f64).abs(),
        None => req.lane.id as f64 + 1.0,
    };
    let build = |e: Evaluated, c_lane: f64| -> Path {
        let c = &lane.cands[e.index];
        build_path(
            req.lane.id,
            c,
            &lats.get(c.lat),
            &lons.get(c.lon),
            e.geometry,
            times,
            e.total + h.klane * c_lane,
            e.c_o,
            c_lane,
        )
    };
    let best_index = best.as_ref().map(|b| b.index);
    let best = best.map(|e| build(e, c_lane));
    // Per-offset bookkeeping (planner-spec 4.12): group by the end offset rounded to 0.1 m
    // (half away from zero), keep the cheapest of each group in list order (strict "<"); the
    // lane's best carries the lane-change cost.
    feasible.sort_by_key(|f| f.index);
    let mut groups: Vec<(f64, Path)> = Vec::new();
    for e in feasible {
        let i = e.index;
        let key = (lats.get(lane.cands[i].lat).value[times.t.len() - 1] * 10.0).round() / 10.0;
        let lane_cost = if Some(i) == best_index { c_lane } else { 0.0 };
        let path = build(e, lane_cost);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, p)) if path.costs.total < p.costs.total => *p = path,
            Some(_) => {}
            None => groups.push((key, path)),
        }
    }
    LanePlan {
        best,
        counts,
        leader_s,
        per_offset: groups.into_iter().map(|g| g.1).collect(),
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn build_path(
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

#[cfg(test)]
mod tests {
    use super::bound_floor;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_published_order_bound_test_never_holds_at_or_below_the_floor_issue15() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        let special = [0.0, -0.0, 1e-300, 1e300, f64::INFINITY, f64::NAN, f64::MIN_POSITIVE];
        let (mut held, mut cases) = (0, 0);
        for case in 0..200_000 {
            let pick = |rng: &mut ChaCha8Rng, scale: f64| {
                if rng.random_range(0..20) == 0 {
                    special[rng.random_range(0..special.len())]
                } else {
                    rng.random_range(0.0..scale)
                }
            };
            let cheap = pick(&mut rng, 500.0);
            let ko = pick(&mut rng, 10.0);
            // Bounds near the cheap cost, and sums near where the test flips.
            let bound = cheap + pick(&mut rng, 50.0) * if case % 7 == 0 { -1.0 } else { 1.0 };
            let floor = bound_floor(cheap, ko, bound);
            let flip = (bound - cheap) / ko;
            for _ in 0..8 {
                let sum = match rng.random_range(0..4) {
                    0 => pick(&mut rng, 100.0),
                    1 => flip * (1.0 + rng.random_range(-1e-8..1e-8)),
                    2 => f64::from_bits(flip.to_bits().wrapping_add(rng.random_range(0..2000)) - 1000),
                    _ => flip * (1.0 + 1e-9) * (1.0 + rng.random_range(-1e-15..1e-15)),
                };
                if sum.is_nan() || sum < 0.0 {
                    continue;
                }
                let published = cheap + ko * (sum * (1.0 - 1e-9)) > bound;
                assert!(
                    !published || sum > floor,
                    "cheap {cheap} ko {ko} bound {bound} sum {sum}"
                );
                held += usize::from(published);
                cases += 1;
            }
        }
        assert!(held > 10_000 && cases - held > 10_000, "{held} of {cases}");
    }
}
