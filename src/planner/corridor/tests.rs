use super::*;
use crate::geometry::{BoxShape, BoxSize, OrientedBox, Pose2, EGO_SIZE};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random lane spline and a longitudinal profile along it, in a fresh cache slot.
fn lane(rng: &mut ChaCha8Rng, refs: &mut RefCache, n: usize) -> (Spline2d, Vec<f64>, usize) {
    let spline = crate::planner::trace::random_lane_spline(rng);
    let (s0, v) = (rng.random_range(0.0..60.0), rng.random_range(0.0..25.0));
    let s: Vec<f64> = (0..n).map(|k| s0 + v * 0.1 * k as f64).collect();
    refs.reset(1, n);
    let slot = refs.slot(0, &s, &spline);
    (spline, s, slot)
}

/// The published ego box at sample `k` of the profile in `slot` with offset `d` and any heading.
fn published_ego(
    refs: &mut RefCache,
    slot: usize,
    k: usize,
    (s, spline): (&[f64], &Spline2d),
    d: f64,
    yaw: f64,
) -> OrientedBox {
    let r = refs.get(slot, k, s, spline);
    BoxShape::new(EGO_SIZE, 0.0).place(&Pose2::new(r.x + d * r.nx, r.y + d * r.ny, yaw))
}

/// A random obstacle box near the point at offset `d` of sample `k`.
fn obstacle_near(
    rng: &mut ChaCha8Rng,
    refs: &mut RefCache,
    slot: usize,
    k: usize,
    lane: (&[f64], &Spline2d),
    d: f64,
) -> OrientedBox {
    let r = refs.get(slot, k, lane.0, lane.1);
    let (x, y) = (r.x + d * r.nx, r.y + d * r.ny);
    let size = BoxSize {
        length: rng.random_range(0.5..7.0),
        width: rng.random_range(0.5..3.0),
    };
    let pose = Pose2::new(
        x + rng.random_range(-5.0..5.0),
        y + rng.random_range(-5.0..5.0),
        rng.random_range(-3.2..3.2),
    );
    OrientedBox::from_rear_pose(&pose, size, rng.random_range(0.0..0.5))
}

/// The published collision test of one ego box against one obstacle box.
fn collides(e: &OrientedBox, o: &OrientedBox) -> bool {
    !e.circles_apart(o) && e.overlaps(o)
}

#[test]
fn offsets_inside_the_interval_collide_in_the_published_test_whatever_the_heading_issue15() {
    let mut rng = ChaCha8Rng::seed_from_u64(151);
    let mut refs = RefCache::default();
    let (n, mut proven, mut covered) = (40, 0, 0);
    for case in 0..3_000 {
        let (spline, s, slot) = lane(&mut rng, &mut refs, n);
        let m = refs.len[slot];
        if m == 0 {
            continue;
        }
        let k = rng.random_range(0..m);
        let d_near = rng.random_range(-6.0..6.0);
        let o = obstacle_near(&mut rng, &mut refs, slot, k, (&s, &spline), d_near);
        let [rx, ry, nx, ny] = refs.approx(slot, k, &s, &spline);
        let (lo, hi) = offsets_inside((rx, ry), (nx, ny), &o.rect());
        for j in 0..40 {
            // Offsets across the interval, and the floats right inside its ends.
            let d = match j {
                0 if lo.is_finite() => lo.next_up(),
                1 if hi.is_finite() => hi.next_down(),
                _ => rng.random_range(-10.0..10.0),
            };
            if lo < d && d < hi {
                proven += 1;
                for _ in 0..4 {
                    let e = published_ego(&mut refs, slot, k, (&s, &spline), d, rng.random_range(-3.2..3.2));
                    assert!(collides(&e, &o), "case {case}: d {d} in ({lo}, {hi}) at k {k}");
                }
            }
            // A pose point clearly inside the box is covered by the interval.
            let p = refs.get(slot, k, &s, &spline);
            let (px, py) = (p.x + d * p.nx, p.y + d * p.ny);
            let r = o.rect();
            let (dx, dy) = (px - r.cx, py - r.cy);
            let clearly =
                (dx * r.ux + dy * r.uy).abs() < r.half_len - 1e-5 && (dy * r.ux - dx * r.uy).abs() < r.half_wid - 1e-5;
            if clearly {
                covered += 1;
                assert!(lo < d && d < hi, "case {case}: d {d} not in ({lo}, {hi})");
            }
        }
    }
    assert!(proven > 5_000 && covered > 4_000, "{proven} {covered}");
}

#[test]
fn a_learnt_certificate_rejects_only_published_collisions_issue15() {
    let mut rng = ChaCha8Rng::seed_from_u64(152);
    let mut refs = RefCache::default();
    let (n, mut learnt, mut rejected) = (40, 0, 0);
    for case in 0..2_000 {
        let (spline, s, slot) = lane(&mut rng, &mut refs, n);
        let m = refs.len[slot];
        if m < 2 {
            continue;
        }
        // Obstacles at every sample near a lateral row, as predictions are.
        let row = |rng: &mut ChaCha8Rng| -> Vec<f64> {
            let (a, b) = (rng.random_range(-5.0..5.0), rng.random_range(-0.2..0.2));
            (0..n).map(|k| a + b * k as f64).collect()
        };
        let d0 = row(&mut rng);
        let boxes: Vec<Vec<OrientedBox>> = (0..2)
            .map(|_| {
                (0..n)
                    .map(|k| obstacle_near(&mut rng, &mut refs, slot, k.min(m - 1), (&s, &spline), d0[k]))
                    .collect()
            })
            .collect();
        let obstacles: Vec<ObstacleRects> = boxes
            .iter()
            .map(|b| ObstacleRects {
                rects: b.iter().map(|o| Some(o.rect())).collect(),
                reach_sq_m2: 0.0,
            })
            .collect();
        let kc = rng.random_range(0..m);
        for _ in 0..ENTRIES {
            learn(&mut refs, slot, (&s, &d0, &spline), &obstacles, kc);
        }
        let c = refs.corridor[slot];
        learnt += usize::from(c.len);
        for _ in 0..30 {
            let d = if rng.random_range(0..3) == 0 {
                d0.clone()
            } else {
                row(&mut rng)
            };
            if let Some(k) = c.proves(&d) {
                rejected += 1;
                assert!(k < m, "case {case}");
                let e = published_ego(&mut refs, slot, k, (&s, &spline), d[k], rng.random_range(-3.2..3.2));
                assert!(boxes.iter().any(|b| collides(&e, &b[k])), "case {case}: k {k}");
            }
        }
        // NaN offsets are never proven.
        assert_eq!(c.proves(&vec![f64::NAN; n]), None);
    }
    assert!(learnt > 500 && rejected > 2_000, "{learnt} {rejected}");
}
