//! Sensor error models and pose-change estimators (engine.md §2, planner-spec 7.5).
//!
//! Error model per sensor (speed [m/s], yaw rate [rad/s]): measured = (1 + scale_error)·true +
//! bias_k + noise_k, noise_k = σ·z_k with z_k ~ N(0, 1) drawn once per frame, bias_k = offset +
//! drift_k, drift_{k+1} = drift_k + q·√dt·w_k. Every draw comes from a ChaCha8 stream owned by
//! the episode and derived from (master seed, replicate, stream); the cell never enters the seed,
//! so replicate r sees the same z in every cell (common random numbers).

pub mod datasheet;
pub mod noise;
pub mod sampled;

use crate::geometry::{wrap_angle, Pose2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Euler sub-step of the published pose-change integration [s] (planner-spec 7.5).
pub const EULER_STEP_S: f64 = 0.002;

/// Noise streams of one episode. The numbers are part of the seed contract: never reorder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseStream {
    SpeedNoise = 0,
    YawRateNoise = 1,
    SpeedDrift = 2,
    YawRateDrift = 3,
    /// Datasheet channels (issue 13), three streams each: white, Gauss–Markov, random walk.
    GyroWhite = 8,
    GyroMarkov = 9,
    GyroWalk = 10,
    WheelWhite = 11,
    WheelMarkov = 12,
    WheelWalk = 13,
    AccelXWhite = 14,
    AccelXMarkov = 15,
    AccelXWalk = 16,
    AccelYWhite = 17,
    AccelYMarkov = 18,
    AccelYWalk = 19,
}

impl NoiseStream {
    /// The datasheet stream with number `index` (8..=19; others give the last one).
    pub fn from_index(index: u64) -> Self {
        use NoiseStream::*;
        [
            GyroWhite,
            GyroMarkov,
            GyroWalk,
            WheelWhite,
            WheelMarkov,
            WheelWalk,
            AccelXWhite,
            AccelXMarkov,
            AccelXWalk,
            AccelYWhite,
            AccelYMarkov,
            AccelYWalk,
        ][(index.saturating_sub(8) as usize).min(11)]
    }
}

/// SplitMix64 step: a well-mixed 64-bit hash used to expand seeds.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of one noise stream of one replicate: key from (master seed, replicate),
/// ChaCha stream id = the stream number.
pub fn stream_rng(master_seed: u64, replicate: u64, stream: NoiseStream) -> ChaCha8Rng {
    replicate_rng(master_seed, replicate, stream as u64)
}

/// The generator of ChaCha stream `stream_id` of one replicate (key from (master seed,
/// replicate)). Ids below 2^32 are the sensor streams ([`NoiseStream`]); scenario families draw
/// from 2^32 + the family's index in the sweep (`scenario::scenario_rng`).
pub fn replicate_rng(master_seed: u64, replicate: u64, stream_id: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    let mut state = splitmix64(master_seed) ^ splitmix64(replicate.wrapping_add(0xD1B5_4A32_D192_ED03));
    for chunk in key.chunks_exact_mut(8) {
        state = splitmix64(state);
        chunk.copy_from_slice(&state.to_le_bytes());
    }
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(stream_id);
    rng
}

/// Error parameters of one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorError {
    /// Constant bias μ (speed [m/s] or yaw rate [rad/s]).
    pub offset: f64,
    /// Standard deviation σ of the white noise (same unit).
    pub sigma: f64,
    /// Random-walk intensity q of the bias drift (unit per √s); 0 = no drift.
    pub drift_q: f64,
    /// Relative scale error (measured = (1 + scale_error)·true + ...).
    pub scale_error: f64,
}

/// Error parameters of both sensors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorModel {
    pub speed: SensorError,
    pub yaw_rate: SensorError,
}

impl SensorModel {
    /// The paper's baseline: μ_v −0.1, σ_v 0.1 m/s; μ_ω 0.01, σ_ω 0.03 rad/s.
    pub fn paper_baseline() -> Self {
        SensorModel {
            speed: SensorError {
                offset: -0.1,
                sigma: 0.1,
                ..Default::default()
            },
            yaw_rate: SensorError {
                offset: 0.01,
                sigma: 0.03,
                ..Default::default()
            },
        }
    }
}

/// Errors in sensor parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorParamError {
    #[error("sensor parameter `{name}` must be {range}, got {value}")]
    OutOfRange {
        name: &'static str,
        range: &'static str,
        value: f64,
    },
}

/// Bad input: a sensor parameter out of range.
impl crate::error::Classify for SensorParamError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

impl SensorModel {
    /// Checks every parameter against [`PARAMETER_RANGES`].
    pub fn validate(&self) -> Result<(), SensorParamError> {
        let values = [
            self.speed.offset,
            self.speed.sigma,
            self.yaw_rate.offset,
            self.yaw_rate.sigma,
            self.speed.drift_q,
            self.yaw_rate.drift_q,
            self.speed.scale_error,
            self.yaw_rate.scale_error,
        ];
        for (&(name, lo, hi, range), value) in PARAMETER_RANGES.iter().zip(values) {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(SensorParamError::OutOfRange { name, range, value });
            }
        }
        Ok(())
    }
}

/// The accepted range of every sensor-error parameter, (name, lowest, highest, as text): the
/// one table behind sensor models, sweep axes, `run`'s flags and spec bounds.
pub const PARAMETER_RANGES: [(&str, f64, f64, &str); 8] = [
    ("speed_offset", -50.0, 50.0, "in [-50, 50] m/s"),
    ("speed_sigma", 0.0, 50.0, "in [0, 50] m/s"),
    ("yaw_rate_offset", -5.0, 5.0, "in [-5, 5] rad/s"),
    ("yaw_rate_sigma", 0.0, 5.0, "in [0, 5] rad/s"),
    ("speed_drift_q", 0.0, 50.0, "in [0, 50] m/s/√s"),
    ("yaw_rate_drift_q", 0.0, 5.0, "in [0, 5] rad/s/√s"),
    ("speed_scale_error", -0.99, 10.0, "in [-0.99, 10]"),
    ("yaw_rate_scale_error", -0.99, 10.0, "in [-0.99, 10]"),
];

/// The range of the parameter `name` from [`PARAMETER_RANGES`]: (lowest, highest, as text).
pub fn parameter_range(name: &str) -> Option<(f64, f64, &'static str)> {
    PARAMETER_RANGES
        .iter()
        .find(|(n, ..)| *n == name)
        .map(|&(_, lo, hi, text)| (lo, hi, text))
}

/// One frame's readings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reading {
    /// Measured speed [m/s].
    pub speed_meas: f64,
    /// Measured yaw rate [rad/s].
    pub yaw_rate_meas: f64,
    /// Total speed error measured − true [m/s].
    pub speed_error: f64,
    /// Total yaw-rate error measured − true [rad/s].
    pub yaw_rate_error: f64,
}

/// The sensors of one episode: parameters, drift states and generators.
#[derive(Debug, Clone)]
pub struct Sensors {
    model: SensorModel,
    drift_speed: f64,
    drift_yaw_rate: f64,
    rng_speed: ChaCha8Rng,
    rng_yaw_rate: ChaCha8Rng,
    rng_drift_speed: ChaCha8Rng,
    rng_drift_yaw_rate: ChaCha8Rng,
}

impl Sensors {
    pub fn new(model: SensorModel, master_seed: u64, replicate: u64) -> Self {
        Sensors {
            model,
            drift_speed: 0.0,
            drift_yaw_rate: 0.0,
            rng_speed: stream_rng(master_seed, replicate, NoiseStream::SpeedNoise),
            rng_yaw_rate: stream_rng(master_seed, replicate, NoiseStream::YawRateNoise),
            rng_drift_speed: stream_rng(master_seed, replicate, NoiseStream::SpeedDrift),
            rng_drift_yaw_rate: stream_rng(master_seed, replicate, NoiseStream::YawRateDrift),
        }
    }

    /// Reads both sensors once for a frame whose true speed [m/s] and yaw rate [rad/s] are given,
    /// then advances the bias drifts by `dt_s`. Every stream is drawn every frame, whatever the
    /// parameters, so that draws stay aligned across cells.
    pub fn read(&mut self, true_speed: f64, true_yaw_rate: f64, dt_s: f64) -> Reading {
        let zv: f64 = StandardNormal.sample(&mut self.rng_speed);
        let zw: f64 = StandardNormal.sample(&mut self.rng_yaw_rate);
        let wv: f64 = StandardNormal.sample(&mut self.rng_drift_speed);
        let ww: f64 = StandardNormal.sample(&mut self.rng_drift_yaw_rate);
        let (ms, mw) = (&self.model.speed, &self.model.yaw_rate);
        let speed_error = ms.scale_error * true_speed + (ms.offset + self.drift_speed) + ms.sigma * zv;
        let yaw_rate_error = mw.scale_error * true_yaw_rate + (mw.offset + self.drift_yaw_rate) + mw.sigma * zw;
        self.drift_speed += ms.drift_q * dt_s.sqrt() * wv;
        self.drift_yaw_rate += mw.drift_q * dt_s.sqrt() * ww;
        Reading {
            speed_meas: true_speed + speed_error,
            yaw_rate_meas: true_yaw_rate + yaw_rate_error,
            speed_error,
            yaw_rate_error,
        }
    }
}

/// How the pose change between frames is estimated (engine.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// The published V2: the true (planned) change plus the Euler-integrated error alone.
    PlannedPlusNoise,
    /// The paper's equation: integrate measured speed and yaw rate as a constant-curvature arc.
    DeadReckoningArc,
    /// The paper's equation with 50 Euler sub-steps of 0.002 s.
    DeadReckoningEuler,
    /// The paper's accelerometer form on datasheet samples (tracked truth only): a_x, a_y
    /// rotated by the gyro heading, integrated twice from the measured speed at the frame start.
    Accelerometer,
}

impl Estimator {
    /// Every estimator, in the order messages list them.
    pub const ALL: [Estimator; 4] = [
        Estimator::PlannedPlusNoise,
        Estimator::DeadReckoningArc,
        Estimator::DeadReckoningEuler,
        Estimator::Accelerometer,
    ];

    /// The estimator's name in files, flags and outputs.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::PlannedPlusNoise => "planned_plus_noise",
            Estimator::DeadReckoningArc => "dead_reckoning",
            Estimator::DeadReckoningEuler => "dead_reckoning_euler",
            Estimator::Accelerometer => "accelerometer",
        }
    }

    /// The estimator named `name` (see [`Estimator::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }
}

/// The outcome of one pose-change estimate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepEstimate {
    pub reading: Reading,
    /// True speed and yaw rate the sensors saw [m/s, rad/s].
    pub true_speed: f64,
    pub true_yaw_rate: f64,
    /// Estimated pose change in the frame of the step's start.
    pub estimate: Pose2,
}

/// Estimates the pose change of one step.
///
/// `true_change` is the executed pose change in the frame of the step's start; `planned_speed`
/// and `planned_yaw_rate` are the planned next state's v_x [m/s] and ω [rad/s] (what the published
/// V2 "measures").
pub fn estimate_pose_change(
    estimator: Estimator,
    sensors: &mut Sensors,
    true_change: &Pose2,
    planned_speed: f64,
    planned_yaw_rate: f64,
    dt_s: f64,
) -> StepEstimate {
    let steps = (dt_s / EULER_STEP_S).round() as usize;
    match estimator {
        Estimator::PlannedPlusNoise => {
            let reading = sensors.read(planned_speed, planned_yaw_rate, dt_s);
            let (nv, nw) = (reading.speed_error, reading.yaw_rate_error);
            let (mut dx, mut dy, mut th) = (0.0, 0.0, 0.0_f64);
            for _ in 0..steps {
                let (sn, cs) = th.sin_cos();
                dx += nv * cs * EULER_STEP_S;
                dy += (planned_speed * sn + nv * sn) * EULER_STEP_S;
                th += nw * EULER_STEP_S;
            }
            StepEstimate {
                reading,
                true_speed: planned_speed,
                true_yaw_rate: planned_yaw_rate,
                estimate: Pose2::new(true_change.x + dx, true_change.y + dy, true_change.yaw + th),
            }
        }
        Estimator::DeadReckoningArc | Estimator::DeadReckoningEuler | Estimator::Accelerometer => {
            let chord = true_change.x.hypot(true_change.y);
            let true_speed = if true_change.x < 0.0 { -chord } else { chord } / dt_s;
            let true_yaw_rate = wrap_angle(true_change.yaw) / dt_s;
            let reading = sensors.read(true_speed, true_yaw_rate, dt_s);
            let (v, w) = (reading.speed_meas, reading.yaw_rate_meas);
            let estimate = if estimator == Estimator::DeadReckoningEuler {
                let (mut x, mut y, mut th) = (0.0, 0.0, 0.0_f64);
                for _ in 0..steps {
                    let (sn, cs) = th.sin_cos();
                    x += v * cs * EULER_STEP_S;
                    y += v * sn * EULER_STEP_S;
                    th += w * EULER_STEP_S;
                }
                Pose2::new(x, y, th)
            } else {
                let th = w * dt_s;
                if th.abs() > 1e-9 {
                    Pose2::new(v / w * th.sin(), v / w * (1.0 - th.cos()), th)
                } else {
                    Pose2::new(v * dt_s, v * dt_s * th / 2.0, th)
                }
            };
            StepEstimate {
                reading,
                true_speed,
                true_yaw_rate,
                estimate,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_range_table_serves_models_and_sweep_axes() {
        for kind in crate::sweep::AxisKind::ALL {
            assert!(parameter_range(kind.name()).is_some(), "{}", kind.name());
        }
        let mut m = SensorModel::default();
        m.speed.offset = 60.0;
        assert!(m.validate().is_err());
        m.speed.offset = 50.0;
        assert!(m.validate().is_ok());
        m.yaw_rate.scale_error = -0.995;
        assert!(m.validate().is_err());
    }
    use rand::RngCore;

    #[test]
    fn seed_derivation_is_stable() {
        // Part of the seed contract: changing these values changes every published result.
        let mut r = stream_rng(42, 7, NoiseStream::SpeedNoise);
        let first = r.next_u64();
        let mut again = stream_rng(42, 7, NoiseStream::SpeedNoise);
        assert_eq!(first, again.next_u64());
        assert_ne!(first, stream_rng(42, 8, NoiseStream::SpeedNoise).next_u64());
        assert_ne!(first, stream_rng(42, 7, NoiseStream::YawRateNoise).next_u64());
        assert_ne!(first, stream_rng(43, 7, NoiseStream::SpeedNoise).next_u64());
    }

    #[test]
    fn v2_error_matches_the_closed_form() {
        let model = SensorModel {
            speed: SensorError {
                offset: -0.1,
                ..Default::default()
            },
            yaw_rate: SensorError {
                offset: 0.01,
                ..Default::default()
            },
        };
        let mut s = Sensors::new(model, 1, 0);
        let change = Pose2::new(1.0, 0.01, 0.002);
        let e = estimate_pose_change(Estimator::PlannedPlusNoise, &mut s, &change, 10.0, 0.02, 0.1);
        assert!((e.estimate.yaw - change.yaw - 0.1 * 0.01).abs() < 1e-15);
        assert!((e.estimate.x - change.x - 0.1 * -0.1).abs() < 3e-7);
        assert!((e.estimate.y - change.y - 0.0049 * (10.0 - 0.1) * 0.01).abs() < 1e-7);
        assert_eq!(e.reading.speed_meas, 10.0 - 0.1);
    }

    #[test]
    fn dead_reckoning_without_error_recovers_an_arc() {
        let mut s = Sensors::new(SensorModel::default(), 1, 0);
        let (v, w, dt) = (10.0_f64, 0.2_f64, 0.1_f64);
        let th = w * dt;
        let change = Pose2::new(v / w * th.sin(), v / w * (1.0 - th.cos()), th);
        let e = estimate_pose_change(Estimator::DeadReckoningArc, &mut s, &change, 0.0, 0.0, dt);
        // The chord is shorter than the arc: a small, known model error remains.
        assert!((e.estimate.x - change.x).abs() < 1e-4 && (e.estimate.y - change.y).abs() < 1e-5);
        assert!((e.estimate.yaw - change.yaw).abs() < 1e-15);
    }
}
