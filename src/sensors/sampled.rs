//! Datasheet sensors sampled from the true motion at their own rates, and the estimators that
//! run on the samples (Zhu et al. 2023, the pose-change equations): dead reckoning
//! (∫v cos Δθ̂, ∫v sin Δθ̂, ∫θ̇) and the accelerometer form (double integral of a_x, a_y rotated
//! by Δθ̂, from the measured speed at the frame start).
//!
//! The truth hands each channel the integral of its true signal over every fine step of the
//! frame; a channel whose interval ends emits one sample, the mean of the true signal over the
//! interval (an averaging gyro, a tooth-counting wheel-speed sensor) with its errors. Each
//! channel draws from three ChaCha streams of its own (white, Gauss–Markov, random walk), every
//! sample, whatever its parameters, so that replicate r sees the same draws in every cell.

use super::datasheet::ChannelSpec;
use super::noise::{quantise, DelayLine, GaussMarkov, RandomWalk};
use super::{stream_rng, NoiseStream};
use crate::geometry::Pose2;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// One channel at run time: its errors, states, streams and the interval being accumulated.
#[derive(Debug, Clone)]
pub struct SampledChannel {
    /// Fine steps per sample.
    every: usize,
    /// Sample interval [s].
    interval_s: f64,
    scale_error: f64,
    bias: f64,
    white_sigma: f64,
    quantisation: f64,
    /// Travel per tooth edge [m] (0 = no tooth quantisation).
    tooth_m: f64,
    tooth_phase_m: f64,
    gm: GaussMarkov,
    rw: RandomWalk,
    delay: DelayLine,
    rng_white: ChaCha8Rng,
    rng_gm: ChaCha8Rng,
    rng_rw: ChaCha8Rng,
    integral: f64,
    steps: usize,
    /// The latest reported sample [unit].
    pub latest: f64,
}

impl SampledChannel {
    /// A channel sampled every `every` fine steps of `fine_s` [s], whose true signal was
    /// `initial` before the episode (the delay line's fill), on the streams starting at `first`.
    pub fn new(
        spec: &ChannelSpec,
        every: usize,
        fine_s: f64,
        initial: f64,
        seed: (u64, u64),
        first: NoiseStream,
    ) -> Self {
        let interval_s = every as f64 * fine_s;
        let streams = first as u64;
        let rng = |k: u64| stream_rng(seed.0, seed.1, NoiseStream::from_index(streams + k));
        let mut rng_gm = rng(1);
        let w0: f64 = StandardNormal.sample(&mut rng_gm);
        let gm = if spec.gm_sigma > 0.0 {
            GaussMarkov::new(spec.gm_sigma, spec.gm_tau_s, interval_s, w0)
        } else {
            GaussMarkov::new(0.0, 1.0, interval_s, 0.0)
        };
        SampledChannel {
            every,
            interval_s,
            scale_error: spec.scale_error,
            bias: spec.bias,
            white_sigma: spec.white_sigma(),
            quantisation: spec.quantisation,
            tooth_m: if spec.teeth > 0.0 {
                2.0 * std::f64::consts::PI * spec.tyre_radius_m / spec.teeth
            } else {
                0.0
            },
            tooth_phase_m: 0.0,
            gm,
            rw: RandomWalk::new(spec.rw_sigma, interval_s),
            delay: DelayLine::new(spec.latency_samples(), initial),
            rng_white: rng(0),
            rng_gm,
            rng_rw: rng(2),
            integral: 0.0,
            steps: 0,
            latest: initial,
        }
    }

    /// Adds the integral of the true signal over one fine step; when the sample interval ends,
    /// emits the sample (also kept in `latest`).
    pub fn advance(&mut self, integral: f64) -> Option<f64> {
        self.integral += integral;
        self.steps += 1;
        if self.steps < self.every {
            return None;
        }
        let mean = self.integral / self.interval_s;
        self.integral = 0.0;
        self.steps = 0;
        let delayed = self.delay.push(mean);
        let scaled = (1.0 + self.scale_error) * delayed;
        let counted = if self.tooth_m > 0.0 {
            // Edges counted over the interval, the remainder carried to the next.
            self.tooth_phase_m += scaled * self.interval_s;
            let edges = (self.tooth_phase_m / self.tooth_m).floor();
            self.tooth_phase_m -= edges * self.tooth_m;
            edges * self.tooth_m / self.interval_s
        } else {
            scaled
        };
        let z: f64 = StandardNormal.sample(&mut self.rng_white);
        let wg: f64 = StandardNormal.sample(&mut self.rng_gm);
        let wr: f64 = StandardNormal.sample(&mut self.rng_rw);
        let measured = counted + self.bias + self.gm.value + self.rw.value + self.white_sigma * z;
        self.gm.step(wg);
        self.rw.step(wr);
        self.latest = quantise(measured, self.quantisation);
        Some(self.latest)
    }
}

/// The pose change estimated since the frame started, integrated on the fine grid from the
/// latest reported samples (sample-and-hold between samples: causal, what a control unit has).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Dead-reckoned pose in the frame of the frame's start.
    pub dead_reckoning: Pose2,
    /// Accelerometer-form position (its heading is the gyro's, as in `dead_reckoning`).
    pub accel: Pose2,
    /// Accelerometer-form velocity in the frame of the frame's start [m/s].
    accel_velocity: [f64; 2],
}

impl Odometry {
    /// Starts a frame whose measured speed at the start is `speed_meas` [m/s].
    pub fn start(speed_meas: f64) -> Self {
        Odometry {
            accel_velocity: [speed_meas, 0.0],
            ..Default::default()
        }
    }

    /// One fine step of `h_s` [s] with measured speed [m/s] and yaw rate [rad/s]: the exact arc
    /// of constant speed and yaw rate.
    pub fn step_dead_reckoning(&mut self, speed: f64, yaw_rate: f64, h_s: f64) {
        let p = &mut self.dead_reckoning;
        let dth = yaw_rate * h_s;
        if dth.abs() > 1e-9 {
            let r = speed / yaw_rate;
            p.x += r * ((p.yaw + dth).sin() - p.yaw.sin());
            p.y += r * (p.yaw.cos() - (p.yaw + dth).cos());
        } else {
            let mid = p.yaw + dth / 2.0;
            p.x += speed * h_s * mid.cos();
            p.y += speed * h_s * mid.sin();
        }
        p.yaw += dth;
    }

    /// One fine step of the accelerometer form: body accelerations [m/s²] rotated by the mid-step
    /// gyro heading, velocity and position by the trapezoid rule.
    pub fn step_accel(&mut self, ax: f64, ay: f64, yaw_rate: f64, h_s: f64) {
        let mid = self.accel.yaw + yaw_rate * h_s / 2.0;
        let (s, c) = mid.sin_cos();
        let [vx, vy] = self.accel_velocity;
        let nvx = vx + (c * ax - s * ay) * h_s;
        let nvy = vy + (s * ax + c * ay) * h_s;
        self.accel.x += 0.5 * (vx + nvx) * h_s;
        self.accel.y += 0.5 * (vy + nvy) * h_s;
        self.accel.yaw += yaw_rate * h_s;
        self.accel_velocity = [nvx, nvy];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::datasheet::ChannelSpec;

    #[test]
    fn a_channel_reports_interval_means_with_bias_scale_and_latency() {
        let mut spec = ChannelSpec::ideal(100.0);
        spec.bias = 0.5;
        spec.scale_error = 0.1;
        spec.latency_s = 0.01;
        // Two fine steps per sample; the true signal is 2 then 4.
        let mut ch = SampledChannel::new(&spec, 2, 0.005, 1.0, (1, 0), NoiseStream::GyroWhite);
        assert_eq!(ch.advance(2.0 * 0.005), None);
        // The first sample is the delay line's fill (the true value before the episode).
        let first = ch.advance(2.0 * 0.005).expect("interval ends");
        assert!((first - (1.1 * 1.0 + 0.5)).abs() < 1e-12);
        ch.advance(4.0 * 0.005);
        let second = ch.advance(4.0 * 0.005).expect("interval ends");
        assert!((second - (1.1 * 2.0 + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn tooth_counting_quantises_speed_to_edges_per_interval() {
        let mut spec = ChannelSpec::ideal(100.0);
        spec.teeth = 48.0;
        spec.tyre_radius_m = 0.31;
        let tooth = 2.0 * std::f64::consts::PI * 0.31 / 48.0;
        let mut ch = SampledChannel::new(&spec, 1, 0.01, 0.0, (1, 0), NoiseStream::WheelWhite);
        let v = 10.0;
        let samples: Vec<f64> = (0..100).filter_map(|_| ch.advance(v * 0.01)).collect();
        assert!(samples.iter().all(|s| (s / (tooth / 0.01)).fract().abs() < 1e-9));
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        assert!((mean - v).abs() < tooth / 1.0, "{mean}");
    }

    #[test]
    fn dead_reckoning_of_a_constant_gyro_bias_matches_the_closed_form_over_one_frame() {
        // Straight line at v with a gyro bias b: the estimate is the arc of radius v/b, so
        // ε = true − estimate = (v·T − (v/b)·sin(bT), −(v/b)(1 − cos(bT)), −bT).
        let (v, b, h, n) = (10.0_f64, 0.01_f64, 0.01_f64, 10);
        let mut o = Odometry::start(v);
        for _ in 0..n {
            o.step_dead_reckoning(v, b, h);
        }
        let t = h * n as f64;
        let e = o.dead_reckoning;
        assert!(((v * t - e.x) - (v * t - v / b * (b * t).sin())).abs() < 1e-12);
        assert!((e.y - v / b * (1.0 - (b * t).cos())).abs() < 1e-12);
        assert!((e.yaw - b * t).abs() < 1e-15);
        // ≈ v·b·T²/2 sideways: 0.5 mm per 0.1 s frame at 10 m/s and 0.57 °/s.
        assert!((e.y - v * b * t * t / 2.0).abs() < 1e-8);
    }

    #[test]
    fn the_accelerometer_form_integrates_a_turn_from_the_start_speed() {
        // Constant speed v on a circle of yaw rate w: a_x = 0, a_y = v·w.
        let (v, w, h) = (10.0_f64, 0.2_f64, 0.001_f64);
        let mut o = Odometry::start(v);
        for _ in 0..100 {
            o.step_accel(0.0, v * w, w, h);
        }
        let th = w * 0.1;
        assert!((o.accel.x - v / w * th.sin()).abs() < 1e-6);
        assert!((o.accel.y - v / w * (1.0 - th.cos())).abs() < 1e-6);
    }
}
