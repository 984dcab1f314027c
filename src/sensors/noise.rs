//! Discrete-time noise processes of datasheet sensor models, each an exact discretisation of its
//! continuous-time definition at the sample interval Δt (Kalibr's IMU noise model; Gazebo's and
//! AirSim's gyro bias with correlation time):
//!
//! - white noise of density σ_c [unit/√Hz]: σ_d = σ_c/√Δt per sample ([`white_sigma_per_sample`]);
//! - bias random walk of intensity σ_c [unit/√s]: b' = b + σ_c·√Δt·w ([`RandomWalk`]);
//! - first-order Gauss–Markov bias (σ, τ): b' = e^{−Δt/τ}·b + σ·√(1 − e^{−2Δt/τ})·w, started from
//!   its stationary law N(0, σ²) ([`GaussMarkov`]);
//! - quantisation to a step q ([`quantise`]) and latency as a delay line of whole samples
//!   ([`DelayLine`]).
//!
//! w ~ N(0, 1) comes from the caller's seeded stream; nothing here draws on its own.

/// Per-sample standard deviation of white noise of density `density` [unit/√Hz] sampled every
/// `dt_s` [s]: σ_d = σ_c/√Δt.
pub fn white_sigma_per_sample(density: f64, dt_s: f64) -> f64 {
    density / dt_s.sqrt()
}

/// Density [unit/√Hz] of white noise with per-sample σ `sigma` at interval `dt_s`: σ_c = σ_d·√Δt.
pub fn density_from_sigma(sigma: f64, dt_s: f64) -> f64 {
    sigma * dt_s.sqrt()
}

/// A bias random walk: b_{k+1} = b_k + σ_c·√Δt·w_k, b_0 = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomWalk {
    step_sigma: f64,
    /// Current bias [unit].
    pub value: f64,
}

impl RandomWalk {
    /// Intensity `sigma_c` [unit/√s] stepped every `dt_s` [s].
    pub fn new(sigma_c: f64, dt_s: f64) -> Self {
        RandomWalk {
            step_sigma: sigma_c * dt_s.sqrt(),
            value: 0.0,
        }
    }

    /// One step driven by the standard normal draw `w`.
    pub fn step(&mut self, w: f64) {
        self.value += self.step_sigma * w;
    }
}

/// A first-order Gauss–Markov process (σ stationary standard deviation, τ correlation time),
/// stepped exactly: its variance stays σ² and its autocorrelation at lag ℓ is σ²·e^{−ℓ/τ}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussMarkov {
    phi: f64,
    drive: f64,
    /// Current value [unit].
    pub value: f64,
}

impl GaussMarkov {
    /// σ `sigma` [unit], τ `tau_s` [s] > 0, stepped every `dt_s` [s]; started at `sigma·w0`
    /// (the stationary law) so that no warm-up is needed.
    pub fn new(sigma: f64, tau_s: f64, dt_s: f64, w0: f64) -> Self {
        let phi = (-dt_s / tau_s).exp();
        GaussMarkov {
            phi,
            drive: sigma * (1.0 - phi * phi).sqrt(),
            value: sigma * w0,
        }
    }

    /// One step driven by the standard normal draw `w`.
    pub fn step(&mut self, w: f64) {
        self.value = self.phi * self.value + self.drive * w;
    }
}

/// `x` rounded to the nearest multiple of `step` (`step` ≤ 0: unchanged).
pub fn quantise(x: f64, step: f64) -> f64 {
    if step > 0.0 {
        (x / step).round() * step
    } else {
        x
    }
}

/// A delay of `delay` whole samples: `push(x)` returns the value pushed `delay` calls earlier
/// (the initial fill before that).
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine {
    buffer: Vec<f64>,
    next: usize,
}

impl DelayLine {
    /// A delay of `delay` samples whose first outputs are `initial`.
    pub fn new(delay: usize, initial: f64) -> Self {
        DelayLine {
            buffer: vec![initial; delay],
            next: 0,
        }
    }

    /// Pushes `x` and returns the delayed value.
    pub fn push(&mut self, x: f64) -> f64 {
        if self.buffer.is_empty() {
            return x;
        }
        let out = std::mem::replace(&mut self.buffer[self.next], x);
        self.next = (self.next + 1) % self.buffer.len();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn normals(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| StandardNormal.sample(&mut rng)).collect()
    }

    /// Sample variance and the half-width of its 5-standard-error band (var of s² ≈ 2σ⁴/n for a
    /// normal law): fixed seeds, so the tests are deterministic, with tolerances from n.
    fn variance(x: &[f64]) -> f64 {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)
    }

    #[test]
    fn white_noise_sigma_follows_the_density_at_two_rates() {
        let density = 0.015_f64.to_radians(); // 0.015 °/s/√Hz
        for rate_hz in [100.0, 400.0] {
            let sigma = white_sigma_per_sample(density, 1.0 / rate_hz);
            assert!((sigma - density * f64::sqrt(rate_hz)).abs() < 1e-18);
            let n = 40_000;
            let x: Vec<f64> = normals(7, n).iter().map(|w| sigma * w).collect();
            let tol = 5.0 * (2.0 / n as f64).sqrt() * sigma * sigma;
            assert!((variance(&x) - sigma * sigma).abs() < tol, "{rate_hz} Hz");
            assert!((density_from_sigma(sigma, 1.0 / rate_hz) - density).abs() < 1e-18);
        }
        // The frame-mean of white noise has σ_c/√T whatever the rate: the rate-free quantity.
        let frame_s = 0.1;
        for n_per_frame in [10usize, 40] {
            let dt = frame_s / n_per_frame as f64;
            let sigma = white_sigma_per_sample(density, dt);
            assert!((sigma / (n_per_frame as f64).sqrt() - density / frame_s.sqrt()).abs() < 1e-15);
        }
    }

    #[test]
    fn gauss_markov_keeps_its_variance_and_decorrelates_by_e_at_lag_tau() {
        let (sigma, tau_s, dt) = (2.0, 1.0, 0.01);
        let lag = (tau_s / dt) as usize;
        // Many independent chains, read at time 0 and at lag τ.
        let chains = 20_000;
        let w = normals(11, chains * (lag + 1));
        let (mut start, mut end) = (Vec::with_capacity(chains), Vec::with_capacity(chains));
        for c in 0..chains {
            let draws = &w[c * (lag + 1)..(c + 1) * (lag + 1)];
            let mut gm = GaussMarkov::new(sigma, tau_s, dt, draws[0]);
            start.push(gm.value);
            for &d in &draws[1..] {
                gm.step(d);
            }
            end.push(gm.value);
        }
        let n = chains as f64;
        let tol_var = 5.0 * (2.0 / n).sqrt() * sigma * sigma;
        assert!((variance(&end) - sigma * sigma).abs() < tol_var);
        let corr = start.iter().zip(&end).map(|(a, b)| a * b).sum::<f64>() / n / (sigma * sigma);
        // The standard error of a sample correlation is below 1/√n.
        assert!((corr - (-1.0f64).exp()).abs() < 5.0 / n.sqrt(), "corr {corr}");
    }

    #[test]
    fn random_walk_grows_with_the_square_root_of_time() {
        let (sigma_c, dt) = (0.3, 0.01);
        let chains = 10_000;
        for steps in [100usize, 400] {
            let w = normals(13 + steps as u64, chains * steps);
            let ends: Vec<f64> = w
                .chunks_exact(steps)
                .map(|c| {
                    let mut rw = RandomWalk::new(sigma_c, dt);
                    c.iter().for_each(|&d| rw.step(d));
                    rw.value
                })
                .collect();
            let t = steps as f64 * dt;
            let expected = sigma_c * sigma_c * t;
            let tol = 5.0 * (2.0 / chains as f64).sqrt() * expected;
            assert!((variance(&ends) - expected).abs() < tol, "t = {t} s");
        }
    }

    #[test]
    fn quantisation_rounds_to_the_step_and_delay_lines_delay() {
        assert_eq!(quantise(0.26, 0.1), 0.30000000000000004);
        assert_eq!(quantise(-0.24, 0.1), -0.2);
        assert_eq!(quantise(0.123, 0.0), 0.123);
        // Rounding errors are uniform on [−q/2, q/2]: σ = q/√12.
        let q = 0.05;
        let errs: Vec<f64> = (0..10_000)
            .map(|i| i as f64 * 0.001_237)
            .map(|x| quantise(x, q) - x)
            .collect();
        assert!(errs.iter().all(|e| e.abs() <= q / 2.0 + 1e-12));
        assert!((variance(&errs).sqrt() - q / 12f64.sqrt()).abs() < 0.02 * q);
        let mut d = DelayLine::new(2, -1.0);
        let out: Vec<f64> = [1.0, 2.0, 3.0, 4.0].iter().map(|&x| d.push(x)).collect();
        assert_eq!(out, vec![-1.0, -1.0, 1.0, 2.0]);
        assert_eq!(DelayLine::new(0, 0.0).push(5.0), 5.0);
    }
}
