//! Collisions proven in bulk per longitudinal profile (issue 15): the candidates of one
//! longitudinal profile share its reference points r(k) and unit normals n(k) and differ only
//! in their lateral row d(k), so a collision certificate of the profile is a sample k and an
//! interval of offsets.
//!
//! The ego's pose point P = r(k) + d(k)·n(k) (the centre of the box's rear edge) lies in the
//! published ego box whatever its heading. Where P lies inside an obstacle's box at sample k,
//! shrunk by [`APPROX_MARGIN_M`] on every side, the published boxes overlap there (their
//! separating-axis test finds no gap: P's projection lies in both boxes' projections on every
//! axis), so the candidate collides. For one profile and sample the offsets that put P inside
//! form one open interval: the line r(k) + d·n(k) against the rectangle. The approximate
//! reference point and normal ([`RefCache::approx`]) are within ~1e-14 m of the published ones
//! for the offsets of a lane, far inside the margin.
//!
//! Each profile (a [`RefCache`] slot) keeps up to [`ENTRIES`] such (k, interval) certificates,
//! learnt from the candidates of the profile that were found to collide by the other proofs: a
//! certificate is looked for at the samples from the collision's onwards (the front of the box
//! hits first, the pose point follows a few samples later). A candidate whose offset lies inside
//! one of them is rejected with a few comparisons, before any other proof. A certificate only
//! rejects: nothing here decides that a candidate is free.

use super::bounds::{ObstacleRects, APPROX_MARGIN_M};
use super::trace::RefCache;
use crate::geometry::Rect;
use crate::road::Spline2d;

/// Certificates kept per longitudinal profile.
pub(super) const ENTRIES: usize = 2;
/// Samples tried for a new certificate, from the sample of a collision found by the other
/// proofs onwards.
const LEARN_SAMPLES: usize = 7;
/// Failed searches for a certificate after which a profile stops looking.
const MAX_MISSES: u8 = 2;

/// The collision certificates of one longitudinal profile: samples `k[i]` and open intervals
/// (`lo[i]`, `hi[i]`) of lateral offsets [m] that put the pose point inside an obstacle's box.
#[derive(Debug, Clone, Copy)]
pub(super) struct Corridor {
    k: [u32; ENTRIES],
    lo: [f64; ENTRIES],
    hi: [f64; ENTRIES],
    len: u8,
    misses: u8,
}

impl Corridor {
    /// No certificate yet.
    pub(super) const EMPTY: Corridor = Corridor {
        k: [0; ENTRIES],
        lo: [f64::NAN; ENTRIES],
        hi: [f64::NAN; ENTRIES],
        len: 0,
        misses: 0,
    };

    /// The sample of a certificate that the lateral row `d` satisfies (its collision), if any.
    /// NaN offsets satisfy none.
    #[inline(always)]
    pub(super) fn proves(&self, d: &[f64]) -> Option<usize> {
        (0..usize::from(self.len)).find_map(|i| {
            let k = self.k[i] as usize;
            d.get(k)
                .is_some_and(|&dk| self.lo[i] < dk && dk < self.hi[i])
                .then_some(k)
        })
    }

    /// Whether a search for another certificate is still worth it.
    #[inline(always)]
    pub(super) fn wants_more(&self) -> bool {
        usize::from(self.len) < ENTRIES && self.misses < MAX_MISSES
    }

    fn push(&mut self, k: usize, (lo, hi): (f64, f64)) {
        let i = usize::from(self.len);
        if i < ENTRIES {
            (self.k[i], self.lo[i], self.hi[i]) = (k as u32, lo, hi);
            self.len += 1;
        }
    }
}

/// The open interval of offsets d [m] for which the point r + d·n lies inside the rectangle
/// `o` shrunk by [`APPROX_MARGIN_M`] on every side (empty: lo ≥ hi, or NaN).
pub(super) fn offsets_inside((rx, ry): (f64, f64), (nx, ny): (f64, f64), o: &Rect) -> (f64, f64) {
    let (dx, dy) = (rx - o.cx, ry - o.cy);
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    // Along the rectangle's length, then across it: |p0 + d·g| < h.
    for (p0, g, h) in [
        (
            dx * o.ux + dy * o.uy,
            nx * o.ux + ny * o.uy,
            o.half_len - APPROX_MARGIN_M,
        ),
        (
            dy * o.ux - dx * o.uy,
            ny * o.ux - nx * o.uy,
            o.half_wid - APPROX_MARGIN_M,
        ),
    ] {
        if g == 0.0 {
            // The line runs parallel to this pair of edges: inside everywhere or nowhere.
            let within = p0.abs() < h;
            if !within {
                return (f64::NAN, f64::NAN);
            }
            continue;
        }
        let (a, b) = ((-h - p0) / g, (h - p0) / g);
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        lo = lo.max(a);
        hi = hi.min(b);
    }
    (lo, hi)
}

/// Looks for a certificate of the profile in `slot` after a candidate with lateral row `d`
/// collided at sample `kc` (found by the other proofs): at the samples from `kc` on (at most
/// [`LEARN_SAMPLES`], all below the slot's length), the first whose pose point lies inside an
/// obstacle's shrunk box ([`inside`], no division) gives the interval of that box
/// ([`offsets_inside`]). A miss is counted.
#[inline(never)]
pub(super) fn learn(
    refs: &mut RefCache,
    slot: usize,
    (s, d, spline): (&[f64], &[f64], &Spline2d),
    obstacles: &[ObstacleRects],
    kc: usize,
) {
    let m = refs.len[slot];
    for k in kc..m.min(kc + LEARN_SAMPLES) {
        let Some(&dk) = d.get(k) else {
            break;
        };
        let [rx, ry, nx, ny] = refs.approx(slot, k, s, spline);
        let (px, py) = (rx + dk * nx, ry + dk * ny);
        let hit = obstacles
            .iter()
            .find_map(|ob| ob.rects.get(k).copied().flatten().filter(|o| inside(o, px, py)));
        if let Some(o) = hit {
            refs.corridor[slot].push(k, offsets_inside((rx, ry), (nx, ny), &o));
            return;
        }
    }
    let c = &mut refs.corridor[slot];
    c.misses = c.misses.saturating_add(1);
}

/// Whether the point (x, y) lies inside the rectangle `o` shrunk by [`APPROX_MARGIN_M`] (where
/// a certificate is looked for; the certificate itself is [`offsets_inside`]).
#[inline(always)]
fn inside(o: &Rect, x: f64, y: f64) -> bool {
    let (dx, dy) = (x - o.cx, y - o.cy);
    (dx * o.ux + dy * o.uy).abs() < o.half_len - APPROX_MARGIN_M
        && (dy * o.ux - dx * o.uy).abs() < o.half_wid - APPROX_MARGIN_M
}

#[cfg(test)]
mod tests;
