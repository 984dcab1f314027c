//! One frame of the `tracked` truth: the controller follows the plan on its odometry, the
//! bicycle moves on the fine step, the datasheet sensors sample the true motion at their own
//! rates, and the estimators integrate the samples. Everything is in the frame of the frame's
//! start (the true ego frame P_k in local mode).
//!
//! The fine step is the least common multiple of the controller's and every used sensor's
//! samples per frame, so that every sample and every control tick falls on a step.

use super::controller::{command, Reference};
use super::{Vehicle, VehicleState};
use crate::geometry::Pose2;
use crate::planner::Path;
use crate::sensors::datasheet::{check_suite, DatasheetError, SensorSuite};
use crate::sensors::sampled::{Odometry, SampledChannel};
use crate::sensors::NoiseStream;

/// Largest number of fine steps per frame.
pub const MAX_FINE_STEPS: usize = 10_000;

/// The vehicle and the sensors of a tracked-truth episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedSetup {
    pub vehicle: Vehicle,
    pub sensors: SensorSuite,
}

/// How the controller followed the plan over one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingError {
    /// The true pose at the frame's end in the frame of the planned next state: along [m],
    /// lateral (left positive) [m] and heading [rad] error of the truth against the plan.
    pub lon_m: f64,
    pub lat_m: f64,
    pub yaw_rad: f64,
    /// Steering angle [rad] and acceleration [m/s²] at the frame's end.
    pub steer_rad: f64,
    pub accel_m_s2: f64,
}

/// The result of one tracked frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackedFrame {
    /// True pose change over the frame.
    pub true_change: Pose2,
    /// The odometry at the frame's end (dead reckoning and accelerometer form).
    pub odometry: Odometry,
    /// Frame means of the true speed [m/s] and yaw rate [rad/s] and of the samples reported.
    pub true_speed: f64,
    pub true_yaw_rate: f64,
    pub speed_meas: f64,
    pub yaw_rate_meas: f64,
    /// Speed [m/s], yaw rate [rad/s] and acceleration [m/s²] at the frame's end.
    pub end_speed: f64,
    pub end_yaw_rate: f64,
    pub end_accel: f64,
    pub tracking: TrackingError,
}

/// The tracked truth's state across frames.
#[derive(Debug, Clone)]
pub struct Tracked {
    vehicle: Vehicle,
    state: VehicleState,
    gyro: SampledChannel,
    wheel: SampledChannel,
    accel: Option<(SampledChannel, SampledChannel)>,
    fine_per_frame: usize,
    fine_per_control: usize,
    fine_s: f64,
    reference: Reference,
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

impl Tracked {
    /// The vehicle at speed `speed` [m/s] and yaw rate `yaw_rate` [rad/s], its sensors seeded by
    /// (master seed, replicate); the accelerometer only when `with_accel`.
    pub fn new(
        setup: &TrackedSetup,
        seed: (u64, u64),
        frame_s: f64,
        speed: f64,
        yaw_rate: f64,
        with_accel: bool,
    ) -> Result<Self, DatasheetError> {
        let s = &setup.sensors;
        check_suite(s, frame_s).map_err(|(key, problem)| DatasheetError {
            file: "(sensor model)".to_string(),
            key,
            problem,
        })?;
        let v = setup.vehicle;
        let per_frame = |rate: f64| ((rate * frame_s).round() as usize).max(1);
        let n_control = per_frame(v.control_rate_hz);
        let mut counts = vec![n_control, per_frame(s.gyro.rate_hz), per_frame(s.wheel_speed.rate_hz)];
        if with_accel {
            counts.push(per_frame(s.accel.rate_hz));
        }
        let fine = counts.iter().fold(1, |l, &n| l / gcd(l, n) * n);
        if fine > MAX_FINE_STEPS {
            return Err(DatasheetError {
                file: "(sensor model)".to_string(),
                key: "rate_hz".to_string(),
                problem: format!(
                    "the rates need {fine} steps per frame (at most {MAX_FINE_STEPS}); use rates with a common multiple"
                ),
            });
        }
        let fine_s = frame_s / fine as f64;
        let every = |rate: f64| fine / per_frame(rate);
        let speed = speed.max(0.0);
        let steer = if speed > 0.1 {
            (v.wheelbase_m * yaw_rate / speed).atan()
        } else {
            0.0
        };
        let channel =
            |spec, initial, stream| SampledChannel::new(spec, every(spec.rate_hz), fine_s, initial, seed, stream);
        Ok(Tracked {
            vehicle: v,
            state: VehicleState {
                speed,
                steer,
                ..Default::default()
            },
            gyro: channel(&s.gyro, yaw_rate, NoiseStream::GyroWhite),
            wheel: channel(&s.wheel_speed, speed, NoiseStream::WheelWhite),
            accel: with_accel.then(|| {
                (
                    channel(&s.accel, 0.0, NoiseStream::AccelXWhite),
                    channel(&s.accel, speed * yaw_rate, NoiseStream::AccelYWhite),
                )
            }),
            fine_per_frame: fine,
            fine_per_control: fine / n_control,
            fine_s,
            reference: Reference::default(),
        })
    }

    /// Drives one frame along `path` (planning frame; `frame_from_planning` maps it into the
    /// frame of the frame's start, None in local mode) whose first sample moves at `start_speed`
    /// [m/s]; `planned_next` is the plan's state at the frame's end in the frame of its start.
    pub fn frame(
        &mut self,
        path: &Path,
        start_speed: f64,
        frame_from_planning: Option<&Pose2>,
        planned_next: &Pose2,
    ) -> TrackedFrame {
        self.reference.rebuild(path, start_speed, frame_from_planning);
        self.state.pose = Pose2::default();
        let mut odo = Odometry::start(self.wheel.latest);
        let (mut steer_cmd, mut accel_cmd) = (self.state.steer, self.state.accel);
        let (mut distance, mut yaw) = (0.0, 0.0);
        let (mut speed_sum, mut speed_n, mut yaw_sum, mut yaw_n) = (0.0, 0, 0.0, 0);
        for i in 0..self.fine_per_frame {
            if i % self.fine_per_control == 0 {
                let tau = i as f64 * self.fine_s;
                let believed = odo.dead_reckoning;
                (steer_cmd, accel_cmd, _) =
                    command(&mut self.reference, &self.vehicle, &believed, self.wheel.latest, tau);
            }
            let step = self.state.step(&self.vehicle, steer_cmd, accel_cmd, self.fine_s);
            distance += step.distance_m;
            yaw += step.yaw_rad;
            if let Some(w) = self.wheel.advance(step.distance_m) {
                speed_sum += w;
                speed_n += 1;
            }
            if let Some(g) = self.gyro.advance(step.yaw_rad) {
                yaw_sum += g;
                yaw_n += 1;
            }
            let (v_hat, w_hat) = (self.wheel.latest, self.gyro.latest);
            odo.step_dead_reckoning(v_hat, w_hat, self.fine_s);
            if let Some((ax, ay)) = self.accel.as_mut() {
                ax.advance(step.speed_change);
                ay.advance(step.lateral_accel_integral);
                odo.step_accel(ax.latest, ay.latest, w_hat, self.fine_s);
            }
        }
        let frame_s = self.fine_s * self.fine_per_frame as f64;
        let true_change = self.state.pose;
        let err = true_change.to_local(planned_next);
        TrackedFrame {
            true_change,
            odometry: odo,
            true_speed: distance / frame_s,
            true_yaw_rate: yaw / frame_s,
            speed_meas: speed_sum / speed_n.max(1) as f64,
            yaw_rate_meas: yaw_sum / yaw_n.max(1) as f64,
            end_speed: self.state.speed,
            end_yaw_rate: self.state.yaw_rate(&self.vehicle),
            end_accel: self.state.accel,
            tracking: TrackingError {
                lon_m: err.x,
                lat_m: err.y,
                yaw_rad: crate::geometry::wrap_angle(err.yaw),
                steer_rad: self.state.steer,
                accel_m_s2: self.state.accel,
            },
        }
    }
}
