//! The tracking controller of the `tracked` truth: it follows the latest plan as the car's
//! control module would, knowing only the plan and its own odometry since the frame started,
//! never the truth.
//!
//! - Lateral: rear-wheel feedback on the planned path (Samson's law, the rear-axle form of
//!   Stanley's; PythonRobotics `rear_wheel_feedback.py`) with curvature feedforward:
//!   ω = v·κ·cos θₑ/(1 − κ·e) − k_θ·|v|·θₑ − k_e·v·e·sin θₑ/θₑ, δ = atan(L·ω/v), where e is the
//!   lateral offset from the path (left positive) and θₑ the heading error. Error dynamics in
//!   arc length: e'' + k_θ e' + k_e e ≈ 0.
//! - Longitudinal: feedforward of the planned acceleration, previewed by the actuator lag, plus
//!   feedback on speed and on the along-path position: a = a_ref(τ + τ_a) + k_v (v_ref − v̂) +
//!   k_s (σ_ref − σ̂). The reference speed and acceleration are linear between the plan's samples
//!   (its Frenet ṡ, s̈), scaled per segment so that their integral σ_ref(τ) meets every sample's
//!   chord position on time: σ_ref and v_ref are consistent.

use crate::geometry::{wrap_angle, Pose2};
use crate::planner::Path;

/// Controller gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// k_θ [1/m]: heading-error gain.
    pub k_heading_1_m: f64,
    /// k_e [1/m²]: lateral-error gain.
    pub k_lateral_1_m2: f64,
    /// k_v [1/s]: speed-error gain.
    pub k_speed_1_s: f64,
    /// k_s [1/s²]: along-path position gain.
    pub k_position_1_s2: f64,
}

impl Default for Gains {
    /// PythonRobotics' rear-wheel-feedback gains (KTH 1.0, KE 0.5) and a critically damped
    /// longitudinal loop (k_v = 4/s, k_s = k_v²/4 = 4/s²), stiff enough to hold the along-path
    /// error under 0.1 m through the 0.2 s acceleration lag on the paper planner's 5.7 m/s² plans.
    fn default() -> Self {
        Gains {
            k_heading_1_m: 1.0,
            k_lateral_1_m2: 0.5,
            k_speed_1_s: 4.0,
            k_position_1_s2: 4.0,
        }
    }
}

/// Below this speed [m/s] steering follows the path curvature alone.
const SLOW_M_S: f64 = 0.5;

/// The plan as the controller sees it, in the frame of the frame's start.
#[derive(Debug, Clone, Default)]
pub struct Reference {
    x: Vec<f64>,
    y: Vec<f64>,
    yaw: Vec<f64>,
    curvature: Vec<f64>,
    /// Chord length from the first sample [m], speed [m/s] and time [s] of every sample.
    along: Vec<f64>,
    speed: Vec<f64>,
    t: Vec<f64>,
    /// Planned acceleration [m/s²] at every sample.
    accel: Vec<f64>,
    /// Segment of the last projection (the search starts there).
    segment: usize,
}

/// The controller's view of the vehicle and the reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Errors {
    /// Lateral offset from the path [m] (left positive) and heading error [rad].
    pub lateral_m: f64,
    pub heading_rad: f64,
    /// Reference minus vehicle along the path [m].
    pub along_m: f64,
    pub curvature: f64,
}

impl Reference {
    /// The reference from `path` (samples in the planning frame), whose first sample moves at
    /// `start_speed` [m/s]; `frame_from_planning` maps planning-frame poses into the frame of the
    /// frame's start (identity in local mode).
    pub fn rebuild(&mut self, path: &Path, start_speed: f64, frame_from_planning: Option<&Pose2>) {
        let n = path.x.len().min(path.y.len()).min(path.yaw.len());
        self.x.clear();
        self.y.clear();
        self.yaw.clear();
        self.curvature.clear();
        self.along.clear();
        self.speed.clear();
        self.t.clear();
        self.accel.clear();
        for i in 0..n {
            let p = Pose2::new(path.x[i], path.y[i], path.yaw[i]);
            let p = frame_from_planning.map_or(p, |origin| p.to_local(origin));
            let along = match (self.x.last(), self.y.last(), self.along.last()) {
                (Some(&x0), Some(&y0), Some(&a0)) => a0 + (p.x - x0).hypot(p.y - y0),
                _ => 0.0,
            };
            self.x.push(p.x);
            self.y.push(p.y);
            self.yaw.push(p.yaw);
            self.curvature.push(path.curvature.get(i).copied().unwrap_or(0.0));
            self.along.push(along);
            let planned = path
                .s_d
                .get(i)
                .copied()
                .unwrap_or(0.0)
                .hypot(path.d_d.get(i).copied().unwrap_or(0.0));
            self.speed.push(if i == 0 { start_speed } else { planned });
            self.t
                .push(path.t.get(i).copied().unwrap_or(i as f64 * 0.1) - path.t.first().copied().unwrap_or(0.0));
            self.accel.push(path.s_dd.get(i).copied().unwrap_or(0.0));
        }
        self.segment = 0;
    }

    /// Along-path position, speed and acceleration of the reference at time `tau_s` [s] after
    /// the frame's start: speed and acceleration linear between the plan's samples (its exact
    /// Frenet ṡ, s̈), the position their integral from the first sample (held past the last).
    pub fn at_time(&self, tau_s: f64) -> (f64, f64, f64) {
        let n = self.t.len();
        if n < 2 {
            return (0.0, 0.0, 0.0);
        }
        if tau_s >= self.t[n - 1] {
            return (self.along[n - 1], self.speed[n - 1], 0.0);
        }
        let i = self.t.partition_point(|&t| t <= tau_s).clamp(1, n - 1) - 1;
        let h = self.t[i + 1] - self.t[i];
        if h <= 0.0 {
            return (self.along[i], self.speed[i], self.accel[i]);
        }
        let dt = (tau_s - self.t[i]).max(0.0);
        let u = dt / h;
        // The plan's speeds scaled per segment so that the reference reaches every sample's
        // chord position on time (the Frenet speed and the Cartesian chord differ by the lane's
        // curvature times the offset).
        let (v0, v1) = (self.speed[i], self.speed[i + 1]);
        let trapezoid = 0.5 * (v0 + v1) * h;
        let chord = self.along[i + 1] - self.along[i];
        let k = if trapezoid > 1e-9 { chord / trapezoid } else { 1.0 };
        let pos = self.along[i] + k * (v0 * dt + (v1 - v0) * u * dt / 2.0);
        let acc = self.accel[i] + u * (self.accel[i + 1] - self.accel[i]);
        (pos, k * (v0 + u * (v1 - v0)), k * acc)
    }

    /// The errors of a vehicle at `pose` (frame of the frame's start): its projection on the
    /// path polyline, searched forward from the last segment.
    pub fn errors(&mut self, pose: &Pose2, tau_s: f64) -> Errors {
        let n = self.x.len();
        if n < 2 {
            return Errors::default();
        }
        let mut best = (f64::INFINITY, self.segment, 0.0);
        for i in self.segment..n - 1 {
            let (dx, dy) = (self.x[i + 1] - self.x[i], self.y[i + 1] - self.y[i]);
            let len_sq = dx * dx + dy * dy;
            let u = if len_sq > 1e-12 {
                (((pose.x - self.x[i]) * dx + (pose.y - self.y[i]) * dy) / len_sq).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (px, py) = (self.x[i] + u * dx, self.y[i] + u * dy);
            let dist = (pose.x - px).hypot(pose.y - py);
            if dist < best.0 {
                best = (dist, i, u);
            } else if dist > best.0 + 5.0 {
                break;
            }
        }
        let (_, i, u) = best;
        self.segment = i;
        let (dx, dy) = (self.x[i + 1] - self.x[i], self.y[i + 1] - self.y[i]);
        let seg_len = dx.hypot(dy);
        let yaw = if seg_len > 1e-6 {
            dy.atan2(dx)
        } else {
            self.yaw[i] + u * wrap_angle(self.yaw[i + 1] - self.yaw[i])
        };
        let (px, py) = (self.x[i] + u * dx, self.y[i] + u * dy);
        let (s, c) = yaw.sin_cos();
        let lateral = -(pose.x - px) * s + (pose.y - py) * c;
        let curvature = self.curvature[i] + u * (self.curvature[i + 1] - self.curvature[i]);
        let (along_ref, _, _) = self.at_time(tau_s);
        Errors {
            lateral_m: lateral,
            heading_rad: wrap_angle(pose.yaw - yaw),
            along_m: along_ref - (self.along[i] + u * seg_len),
            curvature,
        }
    }
}

/// The steering [rad] and acceleration [m/s²] commands for a vehicle believed at `pose` with
/// speed `speed` [m/s], at `tau_s` [s] into the frame.
pub fn command(
    reference: &mut Reference,
    vehicle: &super::Vehicle,
    pose: &Pose2,
    speed: f64,
    tau_s: f64,
) -> (f64, f64, Errors) {
    let g = &vehicle.gains;
    let e = reference.errors(pose, tau_s);
    let (k, th, lat) = (e.curvature, e.heading_rad, e.lateral_m);
    let sinc = if th.abs() > 1e-9 { th.sin() / th } else { 1.0 };
    let denom = (1.0 - k * lat).max(0.1);
    let steer = if speed > SLOW_M_S {
        let omega =
            speed * k * th.cos() / denom - g.k_heading_1_m * speed.abs() * th - g.k_lateral_1_m2 * speed * sinc * lat;
        (vehicle.wheelbase_m * omega / speed).atan()
    } else {
        (vehicle.wheelbase_m * k).atan()
    };
    let (_, v_ref, _) = reference.at_time(tau_s);
    let (_, _, a_ff) = reference.at_time(tau_s + vehicle.accel_time_constant_s);
    let accel = a_ff + g.k_speed_1_s * (v_ref - speed) + g.k_position_1_s2 * e.along_m;
    (steer, accel, e)
}
