//! Generated reference lines: straights and constant-radius arcs laid end to end from the origin
//! (heading +x), in closed form, sampled as waypoints for the existing `Scene`.

/// One piece of constant curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Length along the reference line [m].
    pub length_m: f64,
    /// Signed curvature [1/m], left turns positive.
    pub curvature_per_m: f64,
    /// Heading change at the start of the piece [rad] (the corners of a waypoint polyline).
    pub kink_rad: f64,
    /// Divide the piece into several waypoints (generated shapes); a polyline's pieces keep
    /// their two end points only, so a published road keeps its waypoints.
    pub subdivide: bool,
}

impl Piece {
    /// A generated straight or arc.
    pub fn shape(length_m: f64, curvature_per_m: f64) -> Piece {
        Piece {
            length_m,
            curvature_per_m,
            kink_rad: 0.0,
            subdivide: true,
        }
    }
}

/// Largest spacing of generated waypoints [m].
const MAX_SPACING_M: f64 = 20.0;
/// Largest heading change between generated waypoints [rad].
const MAX_TURN_PER_WAYPOINT_RAD: f64 = 0.1;

/// A reference line made of pieces, starting at the origin with heading 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Centerline {
    pub pieces: Vec<Piece>,
}

/// The pose reached after `length` along a piece that starts at (x, y, heading).
fn advance(x: f64, y: f64, heading: f64, curvature: f64, length: f64) -> (f64, f64, f64) {
    if curvature == 0.0 {
        let (s, c) = heading.sin_cos();
        (x + length * c, y + length * s, heading)
    } else {
        let h1 = heading + curvature * length;
        (
            x + (h1.sin() - heading.sin()) / curvature,
            y + (heading.cos() - h1.cos()) / curvature,
            h1,
        )
    }
}

impl Centerline {
    /// Total length [m].
    pub fn length_m(&self) -> f64 {
        self.pieces.iter().map(|p| p.length_m).sum()
    }

    /// The polyline through `points` (consecutive duplicates skipped).
    pub fn polyline(points: &[[f64; 2]]) -> Centerline {
        let mut pieces = Vec::new();
        let mut heading = 0.0;
        for w in points.windows(2) {
            let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
            let length_m = dx.hypot(dy);
            if length_m == 0.0 {
                continue;
            }
            let h = dy.atan2(dx);
            pieces.push(Piece {
                length_m,
                curvature_per_m: 0.0,
                kink_rad: h - heading,
                subdivide: false,
            });
            heading = h;
        }
        Centerline { pieces }
    }

    /// Appends a straight (as one waypoint, or subdivided like the generated shapes) so that
    /// the line is at least `length_m` long.
    pub fn extend_to(&mut self, length_m: f64) {
        let missing = length_m - self.length_m();
        if missing > 0.0 {
            let subdivide = self.pieces.last().is_none_or(|p| p.subdivide);
            self.pieces.push(Piece {
                subdivide,
                ..Piece::shape(missing, 0.0)
            });
        }
    }

    /// Arc length of the line offset by `d_m` (left positive) up to reference arc length `s_m`
    /// [m]: each arc scales by (1 − κ·d).
    pub fn offset_arc_length(&self, s_m: f64, d_m: f64) -> f64 {
        let mut rest = s_m.max(0.0);
        let mut out = 0.0;
        for p in &self.pieces {
            let step = rest.min(p.length_m);
            out += step * (1.0 - p.curvature_per_m * d_m);
            rest -= step;
            if rest <= 0.0 {
                break;
            }
        }
        out
    }

    /// Position and heading at arc length `s_m` (clamped to the line) [m, m, rad].
    pub fn pose_at(&self, s_m: f64) -> (f64, f64, f64) {
        let (mut x, mut y, mut h) = (0.0, 0.0, 0.0);
        let mut rest = s_m.max(0.0);
        for p in &self.pieces {
            h += p.kink_rad;
            let step = rest.min(p.length_m);
            (x, y, h) = advance(x, y, h, p.curvature_per_m, step);
            rest -= step;
            if rest <= 0.0 {
                break;
            }
        }
        (x, y, h)
    }

    /// Position of the point `d_m` to the left of the line at `s_m`, and the line's heading.
    pub fn offset_point(&self, s_m: f64, d_m: f64) -> (f64, f64, f64) {
        let (x, y, h) = self.pose_at(s_m);
        let (sin, cos) = h.sin_cos();
        (x - d_m * sin, y + d_m * cos, h)
    }

    /// Waypoints: the start, then every piece divided evenly into steps of at most
    /// [`MAX_SPACING_M`] and [`MAX_TURN_PER_WAYPOINT_RAD`].
    pub fn waypoints(&self) -> Vec<[f64; 2]> {
        let mut out = vec![[0.0, 0.0]];
        let (mut x, mut y, mut h) = (0.0, 0.0, 0.0);
        for p in &self.pieces {
            if p.length_m <= 0.0 {
                continue;
            }
            h += p.kink_rad;
            if !p.subdivide {
                (x, y, h) = advance(x, y, h, p.curvature_per_m, p.length_m);
                out.push([x, y]);
                continue;
            }
            let mut spacing = MAX_SPACING_M;
            if p.curvature_per_m != 0.0 {
                spacing = spacing.min(MAX_TURN_PER_WAYPOINT_RAD / p.curvature_per_m.abs());
            }
            let n = (p.length_m / spacing).ceil().max(1.0) as usize;
            for i in 1..=n {
                let (xi, yi, _) = advance(x, y, h, p.curvature_per_m, p.length_m * i as f64 / n as f64);
                out.push([xi, yi]);
            }
            (x, y, h) = advance(x, y, h, p.curvature_per_m, p.length_m);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quarter_circle_ends_where_geometry_says() {
        let r = 100.0;
        let line = Centerline {
            pieces: vec![Piece::shape(r * std::f64::consts::FRAC_PI_2, 1.0 / r)],
        };
        let (x, y, h) = line.pose_at(line.length_m());
        assert!((x - r).abs() < 1e-9 && (y - r).abs() < 1e-9 && (h - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let wp = line.waypoints();
        for p in &wp {
            assert!(((p[0]).hypot(p[1] - r) - r).abs() < 1e-9, "on the circle: {p:?}");
        }
        assert!(wp.len() >= 17, "0.1 rad per waypoint: {}", wp.len());
        let (lx, ly, _) = line.offset_point(0.0, 3.0);
        assert_eq!((lx, ly), (0.0, 3.0));
    }

    #[test]
    fn a_polyline_keeps_its_waypoints_and_extends_straight_on() {
        let pts = [[0.0, 0.0], [50.0, 10.0], [100.0, 10.0], [150.0, 20.0]];
        let mut line = Centerline::polyline(&pts);
        assert_eq!(line.waypoints(), pts.to_vec());
        let end = line.length_m();
        line.extend_to(end + 50f64.hypot(10.0));
        let wp = line.waypoints();
        assert_eq!(wp.len(), 5);
        assert!(
            (wp[4][0] - 200.0).abs() < 1e-9 && (wp[4][1] - 30.0).abs() < 1e-9,
            "{:?}",
            wp[4]
        );
        let (x, y, _) = line.pose_at(end);
        assert!((x - 150.0).abs() < 1e-9 && (y - 20.0).abs() < 1e-9);
    }
}
