//! Tests of the splines, the projections and the Frenet conversions.

use super::*;
use crate::geometry::wrap_angle;
use proptest::prelude::*;

const TWO_LANES: [Point; 4] = [[0.0, 0.0], [50.0, 10.0], [100.0, 10.0], [150.0, 20.0]];

#[test]
fn two_lanes_knots_and_heading() {
    let sp = Spline2d::new(&TWO_LANES, WaypointFilter::CollinearReference).expect("valid");
    assert!((sp.s[1] - 50.9902).abs() < 1e-4 && (sp.s_end() - 151.9804).abs() < 1e-4);
    assert!((sp.ref_point(0.0).yaw.to_degrees() - 15.050).abs() < 1e-3);
    assert!(sp.position(sp.s_end() + 1e-7).0.is_nan(), "range test comes first");
    assert!(sp.position(-1e-9).0.is_nan());
}

/// A reference grid search: every point through the generic segment look-up, every
/// distance rooted (the published loop).
fn find_s_grid_published(sp: &Spline2d, x: f64, y: f64) -> f64 {
    let (mut lo, mut hi, mut step, mut best_s) = (sp.s_start(), sp.s_end(), 10.0, sp.s_start());
    while step > 1e-3 {
        let mut best_dist = f64::INFINITY;
        let mut s = lo;
        while s <= hi {
            let (px, py) = sp.position(s);
            let dist = ((px - x) * (px - x) + (py - y) * (py - y)).sqrt();
            if dist < best_dist {
                best_dist = dist;
                best_s = s;
            }
            s += step;
        }
        lo = lo.max(best_s - 2.0 * step);
        hi = hi.min(best_s + 2.0 * step);
        step /= 10.0;
    }
    best_s
}

proptest! {
    #[test]
    fn grid_search_with_a_kept_segment_is_the_published_one_issue15(
        x in -20.0..170.0f64, y in -20.0..40.0f64,
    ) {
        let sp = Spline2d::new(&TWO_LANES, WaypointFilter::CollinearReference).expect("valid");
        prop_assert_eq!(sp.find_s_grid(x, y).to_bits(), find_s_grid_published(&sp, x, y).to_bits());
    }

    #[test]
    fn grid_search_from_the_kept_first_level_is_the_published_one_issue15(
        steps in proptest::collection::vec((0.5..80.0f64, -30.0..30.0f64), 1..8),
        start in (-1e3..1e3f64, -1e3..1e3f64),
        at in proptest::collection::vec((-0.2..1.2f64, -40.0..40.0f64), 1..20),
    ) {
        // Random roads (a few hundred metres, curved, far from the origin or near it) and
        // points along, beside and past them.
        let mut points = vec![[start.0, start.1]];
        for (dx, dy) in &steps {
            let last = points[points.len() - 1];
            points.push([last[0] + dx, last[1] + dy]);
        }
        let Ok(sp) = Spline2d::new(&points, WaypointFilter::DedupeOnly) else { return Ok(()); };
        for (along, off) in at {
            let r = sp.ref_point((along * sp.s_end()).clamp(0.0, sp.s_end()));
            let (x, y) = (r.x - off * r.yaw.sin(), r.y + off * r.yaw.cos());
            prop_assert_eq!(sp.find_s_grid(x, y).to_bits(), find_s_grid_published(&sp, x, y).to_bits());
        }
    }

    #[test]
    fn cached_segment_tangents_are_the_look_up_ones_issue15(
        mut s in proptest::collection::vec(-1.0..153.0f64, 1..60),
    ) {
        let sp = Spline2d::new(&TWO_LANES, WaypointFilter::CollinearReference).expect("valid");
        s.sort_by(f64::total_cmp);
        s.push(sp.s_end());
        let mut seg = SegmentCache::default();
        for &si in &s {
            let cached = sp.position_tangent_cached(si, &mut seg).map(|t| [t.0, t.1, t.2, t.3].map(f64::to_bits));
            let looked_up = sp.position_tangent(si).map(|t| [t.0, t.1, t.2, t.3].map(f64::to_bits));
            prop_assert_eq!(cached, looked_up, "s = {}", si);
        }
    }
}

#[test]
fn spline_passes_through_its_knots() {
    let sp = Spline2d::new(&TWO_LANES, WaypointFilter::DedupeOnly).expect("valid");
    for (i, p) in TWO_LANES.iter().enumerate() {
        let (x, y) = sp.position(sp.s[i]);
        assert!((x - p[0]).abs() < 1e-9 && (y - p[1]).abs() < 1e-9, "knot {i}");
    }
}

#[test]
fn shifted_lanes_match_the_spec() {
    let road = Road::new(
        &TWO_LANES,
        4.0,
        0,
        1,
        Projection::Grid,
        WaypointFilter::CollinearReference,
    )
    .expect("valid");
    let right = &road.lanes[1].waypoints_world;
    let expect = [[1.039, -3.863], [50.259, 6.008], [100.259, 6.008], [151.038, 16.137]];
    for (p, e) in right.iter().zip(expect) {
        assert!(
            (p[0] - e[0]).abs() < 1e-3 && (p[1] - e[1]).abs() < 1e-3,
            "{p:?} vs {e:?}"
        );
    }
    // Obstacle C at s 40 on the reference, d -4 is in lane 1 only; A at d 0 in lane 0 only.
    for membership in [LaneMembership::BoundaryFootBox, LaneMembership::Frenet] {
        let r = road.reference_spline.ref_point(40.0);
        let (cx, cy) = (r.x + 4.0 * r.yaw.sin(), r.y - 4.0 * r.yaw.cos());
        assert_eq!(road.lanes_containing(cx, cy, membership), vec![1]);
        let a = road.reference_spline.ref_point(25.0);
        assert_eq!(road.lanes_containing(a.x, a.y, membership), vec![0]);
    }
}

#[test]
fn grid_projection_lands_on_a_centimetre_grid() {
    let sp = Spline2d::new(&TWO_LANES, WaypointFilter::CollinearReference).expect("valid");
    let r = sp.ref_point(37.1234);
    let s = sp.find_s_grid(r.x, r.y);
    assert!((s - 37.12).abs() < 1e-9, "{s}");
    assert!((sp.find_s_exact(r.x, r.y) - 37.1234).abs() < 1e-9);
}

proptest! {
    #[test]
    fn pose_at_is_the_pose_of_to_cartesian(s in -5.0..160.0f64, d in -5.0..5.0f64, yaw_f in -1.0..1.0f64) {
        let sp = Spline2d::new(&TWO_LANES, WaypointFilter::DedupeOnly).expect("valid");
        let full = to_cartesian(&sp, &FrenetState { s, d, yaw_f, ..Default::default() }).pose;
        let pose = pose_at(&sp, s, d, yaw_f);
        prop_assert_eq!([pose.x, pose.y, pose.yaw].map(f64::to_bits), [full.x, full.y, full.yaw].map(f64::to_bits));
    }

    #[test]
    fn a_prediction_along_a_kept_segment_is_the_pose_of_to_cartesian_issue15(
        s0 in -5.0..160.0f64, ds in prop_oneof![Just(0.0), -0.5..3.0f64], d in -5.0..5.0f64, yaw_f in -1.0..1.0f64,
    ) {
        // A prediction's walk along s (speeds ahead of any sign), past the end of the road.
        let sp = Spline2d::new(&TWO_LANES, WaypointFilter::DedupeOnly).expect("valid");
        let mut seg = SegmentCache::default();
        for i in 0..60 {
            let s = s0 + i as f64 * ds;
            let full = to_cartesian(&sp, &FrenetState { s, d, yaw_f, ..Default::default() }).pose;
            let pose = pose_at_cached(&sp, s, d, yaw_f, &mut seg);
            prop_assert_eq!([pose.x, pose.y, pose.yaw].map(f64::to_bits), [full.x, full.y, full.yaw].map(f64::to_bits));
        }
        let end = pose_at_cached(&sp, sp.s_end(), d, yaw_f, &mut seg);
        prop_assert_eq!(end.x.to_bits(), pose_at(&sp, sp.s_end(), d, yaw_f).x.to_bits());
    }

    #[test]
    fn hinted_segment_lookup_is_bit_identical(t in -5.0..160.0f64, hint in 0usize..10) {
        let sp = Spline2d::new(&TWO_LANES, WaypointFilter::DedupeOnly).expect("valid");
        for t in [t, sp.s[1], sp.s_end(), sp.s_end() - 5e-7] {
            let mut h = hint;
            prop_assert_eq!(sp.sx.value_near(t, &mut h).to_bits(), sp.sx.eval3(t).0.to_bits());
            prop_assert_eq!(sp.sx.segment_near(t, &mut h.clone()), sp.sx.segment(t));
            if let Some((i, u)) = sp.sx.segment(t) {
                prop_assert_eq!(sp.sy.value_at(i, u).to_bits(), sp.sy.eval3(t).0.to_bits(), "shared knots");
            }
        }
    }

    #[test]
    fn frenet_round_trip(s in 1.0..150.0f64, d in -3.0..3.0f64, yaw_f in -0.5..0.5f64,
                         sd in -5.0..25.0f64, dd in -2.0..2.0f64, sdd in -3.0..3.0f64, ddd in -1.0..1.0f64) {
        let sp = Spline2d::new(&TWO_LANES, WaypointFilter::CollinearReference).expect("valid");
        let f = FrenetState { s, d, yaw_f, s_d: sd, d_d: dd, yaw_f_d: 0.01, s_dd: sdd, d_dd: ddd, yaw_f_dd: 0.0 };
        let c = to_cartesian(&sp, &f);
        let back = to_frenet(&sp, &c, Projection::Exact);
        prop_assert!((back.s - s).abs() < 1e-6, "s {} vs {}", back.s, s);
        prop_assert!((back.d - d).abs() < 1e-6);
        prop_assert!((back.yaw_f - yaw_f).abs() < 1e-9);
        prop_assert!((back.s_d - sd).abs() < 1e-6 && (back.d_d - dd).abs() < 1e-6);
        prop_assert!((back.s_dd - sdd).abs() < 1e-6 && (back.d_dd - ddd).abs() < 1e-6);
        // The grid projection moves the point along the road by at most 5 mm (Q11).
        let g = to_frenet(&sp, &c, Projection::Grid);
        prop_assert!((g.s - s).abs() <= 0.0051 && (g.d - d).abs() < 1e-3);
    }

    #[test]
    fn splines_of_moved_waypoints_are_moved_splines(fx in -50.0..50.0f64, fy in -50.0..50.0f64, fyaw in -3.0..3.0f64, s in 0.0..150.0f64) {
        let frame = Pose2::new(fx, fy, fyaw);
        let g = Spline2d::new(&TWO_LANES, WaypointFilter::CollinearReference).expect("valid");
        let l = Spline2d::new(&points_to_local(&TWO_LANES, &frame), WaypointFilter::CollinearReference).expect("valid");
        let rg = g.ref_point(s);
        let rl = l.ref_point(s);
        let (x, y) = Pose2::point_to_local(rg.x, rg.y, &frame);
        prop_assert!((x - rl.x).abs() < 1e-8 && (y - rl.y).abs() < 1e-8);
        prop_assert!(wrap_angle(rg.yaw - fyaw - rl.yaw).abs() < 1e-9);
    }
}
