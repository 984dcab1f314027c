//! Tests of the approximate geometry: the collision proofs, the rows, both tiers of the bounds.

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

/// Rows as x, y and an optional unit axis per sample.
type SampleRows = (Vec<f64>, Vec<f64>, Vec<Option<(f64, f64)>>);

/// The approximate rows as computed sample by sample before the rows were split (one
/// `Option` axis per sample, the short chords decided in the same pass): the form that
/// [`Samples::approx_rows`] must reproduce bit for bit.
fn rows_sample_by_sample(samples: &mut Samples<'_>) -> SampleRows {
    let m = samples.m;
    let refs = samples
        .refs
        .approx_all(samples.slot, samples.s, samples.spline)
        .to_vec();
    let x: Vec<f64> = refs
        .iter()
        .zip(samples.d)
        .map(|(&[rx, _, nx, _], d)| rx + d * nx)
        .collect();
    let y: Vec<f64> = refs
        .iter()
        .zip(samples.d)
        .map(|(&[_, ry, _, ny], d)| ry + d * ny)
        .collect();
    if let Some(line) = &samples.fix {
        let axis = (0..m)
            .map(|k| {
                let (sin, cos) = line.heading(k).sin_cos();
                Some((cos, sin))
            })
            .collect();
        return (x, y, axis);
    }
    let tangent0 = refs.first().map_or((f64::NAN, f64::NAN), |&[_, _, nx, ny]| (ny, -nx));
    let hold_previous = samples.stationary == StationaryHeading::HoldPrevious;
    let (s, d) = (samples.s, samples.d);
    let mut axis = Vec::new();
    let mut previous: Option<(f64, f64)> = None;
    for k in 0..m.saturating_sub(1) {
        let (dx, dy) = (x[k + 1] - x[k], y[k + 1] - y[k]);
        let len = (dx * dx + dy * dy).sqrt();
        previous = if len >= APPROX_CHORD_MIN_M {
            Some((dx / len, dy / len))
        } else {
            let same = s[k].to_bits() == s[k + 1].to_bits() && d[k].to_bits() == d[k + 1].to_bits();
            short_chord_axis(same, len, hold_previous, if k == 0 { Some(tangent0) } else { previous })
        };
        axis.push(previous);
    }
    if m > 0 {
        axis.push(previous);
    }
    (x, y, axis)
}

#[test]
fn packed_approximate_rows_are_the_sample_by_sample_rows_bit_for_bit_issue15() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let axis_bits = |a: &[Option<(f64, f64)>]| {
        a.iter()
            .map(|a| a.map(|(ux, uy)| (ux.to_bits(), uy.to_bits())))
            .collect::<Vec<_>>()
    };
    let (mut short, mut nan, mut none) = (0, 0, 0);
    for case in 0..3_000 {
        let mut cand = Candidate::random(&mut rng, case % 5 == 0);
        // Offsets that stand still (repeated bit for bit), creep (steps under 1 µm, and
        // between 1 µm and 1 mm) or are NaN, at random samples.
        for k in 1..N {
            match rng.random_range(0..40) {
                0 => cand.d[k] = cand.d[k - 1],
                1 => cand.d[k] = cand.d[k - 1] + rng.random_range(-1e-7..1e-7),
                2 => cand.d[k] = cand.d[k - 1] + rng.random_range(-1e-4..1e-4),
                3 if case % 3 == 0 => cand.d[k] = f64::NAN,
                _ => {}
            }
        }
        let mut samples = cand.samples(stationary(case));
        let (x, y, axis) = rows_sample_by_sample(&mut samples);
        let m = samples.m;
        let rows = &*samples.approx;
        assert_eq!(bits(&rows.x[..m]), bits(&x), "case {case}");
        assert_eq!(bits(&rows.y[..m]), bits(&y), "case {case}");
        let packed: Vec<_> = (0..m).map(|k| rows.cut(m).axis(k)).collect();
        assert_eq!(axis_bits(&packed), axis_bits(&axis), "case {case}");
        short += x
            .windows(2)
            .zip(y.windows(2))
            .filter(|(x, y)| (x[1] - x[0]).hypot(y[1] - y[0]) < 1e-3)
            .count();
        nan += x.iter().filter(|v| v.is_nan()).count();
        none += axis.iter().filter(|a| a.is_none()).count();
        // Both compiled forms of the kernel give the same rows.
        let refs = samples
            .refs
            .approx_all(samples.slot, samples.s, samples.spline)
            .to_vec();
        let mut portable = ApproxRows::default();
        portable.resize(m);
        let ApproxRows { x, y, ux, uy, has_axis } = &mut portable;
        chord_rows_portable(&refs, samples.d, [x, y, ux, uy], has_axis, true);
        let mut dispatched = ApproxRows::default();
        dispatched.resize(m);
        chord_rows(&refs, samples.d, &mut dispatched, true);
        for (a, b) in [(&portable.x, &dispatched.x), (&portable.y, &dispatched.y)] {
            assert_eq!(bits(a), bits(b), "case {case}");
        }
        let n = m.saturating_sub(1);
        assert_eq!(portable.has_axis[..n], dispatched.has_axis[..n], "case {case}");
        for k in (0..n).filter(|&k| portable.has_axis[k]) {
            assert_eq!(portable.ux[k].to_bits(), dispatched.ux[k].to_bits(), "case {case}");
            assert_eq!(portable.uy[k].to_bits(), dispatched.uy[k].to_bits(), "case {case}");
        }
    }
    assert!(
        short > 5_000 && nan > 1_000 && none > 1_000,
        "{short} short, {nan} NaN, {none} none"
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
            (0..samples.m).map(|k| samples.approx.axis(k)).collect::<Vec<_>>(),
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
