//! Extraction of the next planned state from the selected path (planner-spec 7.3).

use super::{Path, SHORT_PATH_M};
use crate::geometry::wrap_angle;
use crate::road::{to_cartesian, CartesianState, FrenetState, Spline2d};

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
