//! Tests of the candidate sampling and the profile store.

use super::*;

#[test]
fn pending_longitudinal_profiles_bound_their_cost_and_sample_as_eager_ones_issue15() {
    for profile in [Profile::reference(), Profile::clean()] {
        let times = TimeSamples::new(profile.switches.time_grid, profile.hyper.dt);
        let b = Builder::new(&profile, &times);
        let (mut lazy, mut eager) = (Profiles::default(), Profiles::default());
        lazy.reset(times.t.len());
        eager.reset(times.t.len());
        for (s0, v0, a0) in [(0.0, 5.0, 0.0), (12.5, 14.0, -1.5), (3.0, 0.5, 2.0)] {
            for horizon in [0.3, 1.05, 2.0, 3.7, 4.5, 5.0, 6.2] {
                for (hold, end_speed) in [
                    (None, 18.0),
                    (None, 0.0),
                    (Some(s0 + 30.0), 0.0),
                    (Some(s0 + 1e-6), 0.0),
                ] {
                    let poly = match hold {
                        None => Poly5::quartic(s0, v0, a0, end_speed, 0.0, horizon),
                        Some(s_f) => Poly5::quintic(s0, v0, a0, s_f, 0.0, 0.0, horizon),
                    };
                    let i = b.longitudinal(&poly, horizon, hold, end_speed, 20.0, &mut lazy, true);
                    b.longitudinal(&poly, horizon, hold, end_speed, 20.0, &mut eager, false);
                    let bound = lazy.get(i).cost;
                    assert!(lazy.is_pending(i) && !eager.is_pending(i));
                    b.complete(&mut lazy, i);
                    let (l, e) = (lazy.get(i), eager.get(i));
                    assert!(bound <= e.cost, "bound {bound} > cost {}", e.cost);
                    assert_eq!(l.cost.to_bits(), e.cost.to_bits());
                    let (lc, ec) = (lazy.costs[i], eager.costs[i]);
                    assert_eq!((l.raw, lc.ok_speed, lc.ok_accel), (e.raw, ec.ok_speed, ec.ok_accel));
                    assert!(same_rows(&l, &e));
                }
            }
        }
    }
}

/// Profiles built in a store whose blocks hold stale samples (NaNs, or other profiles')
/// match those built in a fresh store bit for bit: every sample is written.
#[test]
fn profiles_in_reused_blocks_match_fresh_ones_issue15() {
    const HORIZONS: [f64; 9] = [-0.5, 0.0, 0.05, 0.3, 1.05, 2.0, 3.7, 5.0, 6.2];
    for profile in [Profile::reference(), Profile::clean()] {
        let times = TimeSamples::new(profile.switches.time_grid, profile.hyper.dt);
        let b = Builder::new(&profile, &times);
        // The profiles of every horizon, the horizons taken from `shift` on: per horizon
        // (in HORIZONS order) the indexes of its nine profiles.
        let build = |store: &mut Profiles, shift: usize| {
            store.reset(times.t.len());
            let mut built = vec![Vec::new(); HORIZONS.len()];
            for k in 0..HORIZONS.len() {
                let h = (k + shift) % HORIZONS.len();
                let horizon = HORIZONS[h];
                for (s0, v0, a0) in [(0.0, 5.0, 0.0), (12.5, 14.0, -1.5), (3.0, 0.5, 2.0)] {
                    let lat = Poly5::quintic(v0 - 5.0, a0, 0.3, 0.5, 0.0, 0.0, horizon);
                    built[h].push(b.lateral(lat_spec(lat, horizon, 0.5), store, None));
                    for (hold, end_speed) in [(None, 18.0), (Some(s0 + 30.0), 0.0)] {
                        let poly = match hold {
                            None => Poly5::quartic(s0, v0, a0, end_speed, 0.0, horizon),
                            Some(s_f) => Poly5::quintic(s0, v0, a0, s_f, 0.0, 0.0, horizon),
                        };
                        let i = b.longitudinal(&poly, horizon, hold, end_speed, 20.0, store, hold.is_some());
                        b.complete(store, i);
                        built[h].push(i);
                    }
                }
            }
            built
        };
        let mut fresh = Profiles::default();
        let expected = build(&mut fresh, 0);
        // Every block NaN first; then blocks left by the same profiles in another order.
        let mut stale = Profiles::default();
        stale.reset(times.t.len());
        for _ in 0..100 {
            b.lateral(lat_spec(Poly5 { c: [f64::NAN; 6] }, 6.2, f64::NAN), &mut stale, None);
        }
        for shift in [0, 4] {
            let got = build(&mut stale, shift);
            for (g, e) in got.iter().flatten().zip(expected.iter().flatten()) {
                let (l, r) = (stale.get(*g), fresh.get(*e));
                assert_eq!(l.cost.to_bits(), r.cost.to_bits());
                for (x, y) in [
                    (l.value, r.value),
                    (l.first, r.first),
                    (l.second, r.second),
                    (l.third, r.third),
                ] {
                    assert!(
                        x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()),
                        "{x:?} vs {y:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn abs_sums_in_one_pass_match_the_sample_order_sums_issue15() {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut random = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        // Mixed signs and magnitudes, so that the order of the additions shows in the bits.
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for n in 0..=51 {
        let rows: Vec<Vec<f64>> = (0..4)
            .map(|r| (0..51).map(|_| random() * 10f64.powi(r * 3 - 4)).collect())
            .collect();
        let sums = abs_sums([&rows[0][..], &rows[1], &rows[2], &rows[3]], n);
        // The zipped two-row loop and the indexed one of other row counts give the same sums.
        let [two, three] = [
            &abs_sums([&rows[2][..], &rows[3]], n)[..],
            &abs_sums([&rows[1][..], &rows[2], &rows[3]], n),
        ];
        assert_eq!(
            two.iter().chain(three).map(|s| s.to_bits()).collect::<Vec<_>>(),
            [2, 3, 1, 2, 3].map(|r| sums[r].to_bits())
        );
        for (sum, row) in sums.iter().zip(&rows) {
            let sequential: f64 = row[..n].iter().map(|v| v.abs()).sum();
            assert_eq!(sum.to_bits(), sequential.to_bits(), "n = {n}");
            assert_eq!(
                abs_sum_from(*sum, &row[n..]).to_bits(),
                row.iter().map(|v| v.abs()).sum::<f64>().to_bits()
            );
        }
    }
}

/// Uniform draws below `m` from a xorshift generator (deterministic test inputs).
/// Whether two profiles' four sample rows are the same bit for bit.
fn same_rows(a: &Profile1d<'_>, b: &Profile1d<'_>) -> bool {
    [
        (a.value, b.value),
        (a.first, b.first),
        (a.second, b.second),
        (a.third, b.third),
    ]
    .iter()
    .all(|(x, y)| x.len() == y.len() && x.iter().zip(*y).all(|(p, q)| p.to_bits() == q.to_bits()))
}

fn lat_spec(poly: Poly5, horizon_s: f64, d_end: f64) -> LatSpec {
    LatSpec { poly, horizon_s, d_end }
}

fn xorshift(seed: u64) -> impl FnMut(u64) -> u64 {
    let mut state = seed;
    move |m: u64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state % m
    }
}

/// Values the limit tests mix into random rows: signed zeros, NaN, infinities and values at and
/// beside the limits below.
const LIMIT_SPECIALS: [f64; 9] = [
    0.0,
    -0.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    15.0,
    -16.0,
    25.0,
    26.0,
];
const LIMITS: [f64; 7] = [0.0, -1.0, 15.0, 15.5, 25.0, f64::INFINITY, f64::NAN];

#[test]
fn limits_tested_value_by_value_decide_as_the_largest_value_issue15() {
    let mut random = xorshift(0x853c_49e6_748f_ea9b);
    let (specials, limits) = (LIMIT_SPECIALS, LIMITS);
    for round in 0..20_000 {
        let n = random(60) as usize;
        let values: Vec<f64> = (0..n)
            .map(|_| match random(4) {
                0 => specials[random(specials.len() as u64) as usize],
                _ => (random(6_000) as f64 - 3_000.0) / 100.0,
            })
            .collect();
        for compare in [LimitCompare::Real, LimitCompare::IntegerTruncated] {
            let limit = Limit::new(limits[round % limits.len()], compare);
            assert_eq!(
                limit.exceeded_by_any(&values),
                limit.exceeded_by(abs_max(&values, None)),
                "{values:?} {compare:?} {}",
                limits[round % limits.len()]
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

/// The constant-speed extension of a velocity-keeping profile (the step multiplied once, the
/// running value in a register) holds, bit for bit, the published recurrence
/// value[k] = value[k − 1] + end_speed · dt from k = max(n_in, 1) (0 when there is no
/// polynomial sample), over horizons from none to all of the grid.
#[test]
fn constant_speed_extension_matches_the_sample_by_sample_recurrence_issue15() {
    for profile in [Profile::reference(), Profile::clean()] {
        let h = &profile.hyper;
        let times = TimeSamples::new(profile.switches.time_grid, h.dt);
        let b = Builder::new(&profile, &times);
        let mut lons = Profiles::default();
        lons.reset(times.t.len());
        let count = times.t.len();
        for (s0, v0, a0) in [(0.0, 5.0, 0.0), (12.5, 14.0, -1.5), (3.0, 0.5, 2.0)] {
            for step in 0..=(count + 2) {
                let horizon = step as f64 * h.dt * 1.000_000_1;
                for end_speed in [18.0, 0.0, 7.3, 1e-3] {
                    let poly = Poly5::quartic(s0, v0, a0, end_speed, 0.0, horizon.max(0.1));
                    let i = b.longitudinal(&poly, horizon, None, end_speed, 20.0, &mut lons, false);
                    let value = lons.get(i).value;
                    let n_in = times.inside(horizon);
                    let prepared = poly.prepared();
                    let mut expected: Vec<f64> = (0..n_in).map(|k| prepared.eval(&times.powers.at(k)).value).collect();
                    if n_in == 0 && count > 0 {
                        expected.push(0.0);
                    }
                    for k in n_in.max(1)..count {
                        expected.push(expected[k - 1] + end_speed * h.dt);
                    }
                    assert_eq!(
                        value.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        expected.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        "horizon {horizon}, end speed {end_speed}"
                    );
                }
            }
        }
    }
}

/// Lateral and stopping profiles, whose fills run whole vector blocks into padded rows (the
/// samples after the horizon written afterwards), hold bit for bit the published samples: the
/// polynomial at every sample inside the horizon, the hold after it; with the store reused, so
/// that the padding and every row start from stale samples, and over every horizon from none
/// to all of the grid (every remainder of the blocks).
#[test]
fn padded_fills_match_the_sample_by_sample_profiles_issue15() {
    for profile in [Profile::reference(), Profile::clean()] {
        let h = &profile.hyper;
        let times = TimeSamples::new(profile.switches.time_grid, h.dt);
        let b = Builder::new(&profile, &times);
        let (mut lats, mut lons) = (Profiles::default(), Profiles::default());
        let count = times.t.len();
        for (x0, v0, a0) in [(0.0, 5.0, 0.0), (-1.5, 0.4, -1.5), (3.0, -0.5, 2.0)] {
            lats.reset(count);
            lons.reset(count);
            for step in 0..=(count + 2) {
                let horizon = step as f64 * h.dt * 1.000_000_1;
                let (d_end, s_f) = (x0 + 1.25, x0 + 30.0);
                let lat_poly = Poly5::quintic(x0, v0, a0, d_end, 0.0, 0.0, horizon.max(0.1));
                let lon_poly = Poly5::quintic(x0, v0, a0, s_f, 0.0, 0.0, horizon.max(0.1));
                let lat = b.lateral(lat_spec(lat_poly, horizon, d_end), &mut lats, None);
                let lon = b.longitudinal(&lon_poly, horizon, Some(s_f), 0.0, 20.0, &mut lons, false);
                let n_in = times.inside(horizon);
                for (got, poly, hold) in [(lats.get(lat), lat_poly, d_end), (lons.get(lon), lon_poly, s_f)] {
                    let prepared = poly.prepared();
                    let inside: Vec<_> = (0..n_in).map(|k| prepared.eval(&times.powers.at(k))).collect();
                    let expected = |row: fn(&crate::poly::Derivs) -> f64, after: f64| {
                        let mut samples: Vec<u64> = inside.iter().map(|d| row(d).to_bits()).collect();
                        samples.resize(count, after.to_bits());
                        samples
                    };
                    let bits = |row: &[f64]| row.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(got.value), expected(|d| d.value, hold), "horizon {horizon}");
                    assert_eq!(bits(got.first), expected(|d| d.first, 0.0), "horizon {horizon}");
                    assert_eq!(bits(got.second), expected(|d| d.second, 0.0), "horizon {horizon}");
                    assert_eq!(bits(got.third), expected(|d| d.third, 0.0), "horizon {horizon}");
                }
            }
        }
    }
}

/// A row that holds one value after sample `n_in` (a longitudinal profile after its horizon)
/// is tested against a limit, and its largest |v| taken, from its first `n_in` samples and the
/// first held one: the same answers, bit for bit, as over the whole row.
#[test]
fn limits_and_maxima_from_the_first_held_sample_match_the_whole_row_issue15() {
    let mut random = xorshift(0x9e37_79b9_7f4a_7c15);
    let (specials, limits) = (LIMIT_SPECIALS, LIMITS);
    let sample = |random: &mut dyn FnMut(u64) -> u64| match random(4) {
        0 => specials[random(specials.len() as u64) as usize],
        _ => (random(6_000) as f64 - 3_000.0) / 100.0,
    };
    for round in 0..20_000 {
        let n = random(60) as usize;
        let n_in = random(n as u64 + 1) as usize;
        let held = sample(&mut random);
        let mut row: Vec<f64> = (0..n_in).map(|_| sample(&mut random)).collect();
        row.resize(n, held);
        let whole = abs_max(&row, None);
        let split = abs_max(&row[..n_in], row.get(n_in).copied());
        assert_eq!(split.to_bits(), whole.to_bits(), "{row:?} from {n_in}");
        for compare in [LimitCompare::Real, LimitCompare::IntegerTruncated] {
            let limit = Limit::new(limits[round % limits.len()], compare);
            let split = limit.exceeded_by_any(&row[..n_in]) || row.get(n_in).is_some_and(|&v| limit.exceeded_by(v));
            assert_eq!(split, limit.exceeded_by_any(&row), "{row:?} from {n_in} {compare:?}");
        }
    }
}

/// The horizons and speeds as an iterator: the same values, bit for bit, as the accumulating loop
/// that pushed them into a `Vec` (also for NaN bounds, a zero step and the 10 001-value cap).
#[test]
fn inclusive_range_iterates_the_values_the_accumulating_loop_pushed_issue15() {
    fn pushed(start: f64, stop: f64, step: f64, tolerance: f64) -> Vec<f64> {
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
    let mut random = xorshift(0x2545_f491_4f6c_dd1d);
    let mut cases = vec![
        (0.0, 1.0, 0.0, 1e-9),
        (f64::NAN, 1.0, 0.1, 1e-9),
        (0.0, f64::NAN, 0.1, 1e-9),
        (0.0, f64::INFINITY, 0.5, 1e-9),
        (3.0, 5.0, 0.2, 1e-6),
        (5.0, 3.0, 0.2, 1e-6),
    ];
    for _ in 0..5_000 {
        let start = (random(20_000) as f64 - 10_000.0) / 1_000.0;
        let stop = start + (random(10_000) as f64 - 1_000.0) / 1_000.0;
        let step = (random(1_000) as f64 + 1.0) / 997.0;
        cases.push((start, stop, step, [0.0, 1e-9, 1e-6][random(3) as usize]));
    }
    for (start, stop, step, tolerance) in cases {
        let iterated: Vec<u64> = inclusive_range(start, stop, step, tolerance)
            .map(f64::to_bits)
            .collect();
        let expected: Vec<u64> = pushed(start, stop, step, tolerance)
            .into_iter()
            .map(f64::to_bits)
            .collect();
        assert_eq!(iterated, expected, "{start} {stop} {step} {tolerance}");
    }
}

/// A pending lateral profile's cost is a lower bound of the sampled one, and once sampled it
/// is the eager profile bit for bit: random start states, end offsets and horizons (beyond the
/// grid, within one sample, and the one that covers every sample), both profiles.
#[test]
fn pending_lateral_profiles_bound_their_cost_and_sample_as_eager_ones_issue15() {
    let mut random = xorshift(0x51_7cc1_b727_220a);
    let mut uniform = move |lo: f64, hi: f64| lo + (hi - lo) * (random(1 << 40) as f64 / (1u64 << 40) as f64);
    for profile in [Profile::reference(), Profile::clean()] {
        let times = TimeSamples::new(profile.switches.time_grid, profile.hyper.dt);
        let b = Builder::new(&profile, &times);
        let (mut lazy, mut eager) = (Profiles::default(), Profiles::default());
        lazy.reset(times.t.len());
        eager.reset(times.t.len());
        for round in 0..3000 {
            let horizon = match round % 5 {
                0 => [0.05, 0.1, 0.15, 5.0, 6.2][round / 5 % 5],
                _ => uniform(0.1, 5.5),
            };
            let (d0, d0d, d0dd) = (uniform(-3.0, 3.0), uniform(-2.0, 2.0), uniform(-1.5, 1.5));
            let d_end = if round % 3 == 0 { 0.0 } else { uniform(-1.5, 1.5) };
            let spec = lat_spec(Poly5::quintic(d0, d0d, d0dd, d_end, 0.0, 0.0, horizon), horizon, d_end);
            let bound = b.lateral_lower_bound(&spec);
            let i = b.lateral(spec, &mut lazy, Some(bound));
            let j = b.lateral(spec, &mut eager, None);
            assert!(lazy.is_pending(i) && !eager.is_pending(j));
            b.complete(&mut lazy, i);
            let (l, e) = (lazy.get(i), eager.get(j));
            assert!(bound <= e.cost, "round {round}: {bound} > {}", e.cost);
            assert_eq!(l.cost.to_bits(), e.cost.to_bits());
            assert!(l.raw.iter().zip(e.raw).all(|(x, y)| x.to_bits() == y.to_bits()));
            assert!(same_rows(&l, &e), "round {round}");
        }
    }
}
