//! Sensor models in datasheet terms (issue 13): a yaw-rate gyro, a wheel-speed sensor and a
//! longitudinal/lateral accelerometer, each sampled at its own rate, as written in the sensor
//! files under `sweeps/sensors/`. Keys carry their units (`turn_on_bias_deg_s`,
//! `noise_density_deg_s_rthz`, ...); values are held in SI units (rad/s, m/s, m/s²).
//!
//! Parsing takes the file text and returns values (no IO). One table, [`PARAMETERS`], names every
//! parameter with its unit and accepted range: files, dotted sweep axes (`gyro.scale_error`) and
//! spec bounds all go through it.

use super::noise::white_sigma_per_sample;
use super::{SensorError, SensorModel};

/// The channels of a sensor suite, as file sections.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Gyro,
    WheelSpeed,
    Accel,
}

impl Channel {
    pub const ALL: [Channel; 3] = [Channel::Gyro, Channel::WheelSpeed, Channel::Accel];

    /// The section name in files and the prefix of dotted axes.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Gyro => "gyro",
            Channel::WheelSpeed => "wheel_speed",
            Channel::Accel => "accel",
        }
    }
}

/// The white-noise part of a channel, as given: a density or a per-sample σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum White {
    /// Density σ_c [unit/√Hz]; per sample σ_c/√Δt.
    Density(f64),
    /// σ per sample at the channel's rate [unit].
    PerSample(f64),
}

/// One channel's datasheet parameters (SI units: rad/s for the gyro, m/s for wheel speed, m/s²
/// for the accelerometer). A sample is the mean of the true signal over its interval (an
/// averaging gyro, a tooth-counting wheel-speed sensor): measured = Q((1 + scale)·true(t − latency)
/// + bias + b_GM + b_RW + white).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelSpec {
    /// Sample rate [Hz]; a whole number of samples per planning frame.
    pub rate_hz: f64,
    /// Turn-on bias / offset [unit] (constant over the episode).
    pub bias: f64,
    /// Relative scale-factor error (0.01 = 1 %); for wheel speed the tyre-radius error.
    pub scale_error: f64,
    pub white: White,
    /// Bias instability as a first-order Gauss–Markov process: σ [unit] and τ [s].
    pub gm_sigma: f64,
    pub gm_tau_s: f64,
    /// Bias random walk σ_c [unit/√s].
    pub rw_sigma: f64,
    /// Quantisation step of the output [unit] (0 = none).
    pub quantisation: f64,
    /// Latency [s], a whole number of samples.
    pub latency_s: f64,
    /// Tone-wheel teeth per revolution (wheel speed only; 0 = no tooth quantisation).
    pub teeth: f64,
    /// Tyre rolling radius [m] (wheel speed only; with `teeth`).
    pub tyre_radius_m: f64,
}

impl ChannelSpec {
    /// An error-free channel at `rate_hz`.
    pub fn ideal(rate_hz: f64) -> Self {
        ChannelSpec {
            rate_hz,
            bias: 0.0,
            scale_error: 0.0,
            white: White::PerSample(0.0),
            gm_sigma: 0.0,
            gm_tau_s: 0.0,
            rw_sigma: 0.0,
            quantisation: 0.0,
            latency_s: 0.0,
            teeth: 0.0,
            tyre_radius_m: 0.0,
        }
    }

    /// Samples per frame of `frame_s` [s], or None if the rate fits no whole number.
    pub fn samples_per_frame(&self, frame_s: f64) -> Option<usize> {
        let n = self.rate_hz * frame_s;
        let r = n.round();
        (r >= 1.0 && (n - r).abs() < 1e-9 * n.max(1.0)).then_some(r as usize)
    }

    /// White-noise σ per sample [unit].
    pub fn white_sigma(&self) -> f64 {
        match self.white {
            White::PerSample(s) => s,
            White::Density(d) => white_sigma_per_sample(d, 1.0 / self.rate_hz),
        }
    }

    /// Latency in whole samples (after validation).
    pub fn latency_samples(&self) -> usize {
        (self.latency_s * self.rate_hz).round() as usize
    }
}

/// The sensors of one vehicle in datasheet terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSuite {
    pub gyro: ChannelSpec,
    pub wheel_speed: ChannelSpec,
    pub accel: ChannelSpec,
}

/// Rate of the ideal suite [Hz].
pub const IDEAL_RATE_HZ: f64 = 100.0;

impl SensorSuite {
    /// Error-free sensors at [`IDEAL_RATE_HZ`] (what `run --truth tracked` uses without a file).
    pub fn ideal() -> Self {
        SensorSuite {
            gyro: ChannelSpec::ideal(IDEAL_RATE_HZ),
            wheel_speed: ChannelSpec::ideal(IDEAL_RATE_HZ),
            accel: ChannelSpec::ideal(IDEAL_RATE_HZ),
        }
    }

    pub fn channel(&self, c: Channel) -> &ChannelSpec {
        match c {
            Channel::Gyro => &self.gyro,
            Channel::WheelSpeed => &self.wheel_speed,
            Channel::Accel => &self.accel,
        }
    }

    fn channel_mut(&mut self, c: Channel) -> &mut ChannelSpec {
        match c {
            Channel::Gyro => &mut self.gyro,
            Channel::WheelSpeed => &mut self.wheel_speed,
            Channel::Accel => &mut self.accel,
        }
    }

    /// The per-frame model with the same frame-mean errors (engine.md §2's model): offset = bias,
    /// σ = σ_d/√n (the σ of the mean of n samples), drift q = random-walk σ_c, same scale. Exact
    /// for one sample per frame (the paper's file); Gauss–Markov bias, quantisation, teeth and
    /// latency have no per-frame counterpart and are left out. Used by the `executed` truth.
    pub fn frame_equivalent(&self, frame_s: f64) -> SensorModel {
        let one = |c: &ChannelSpec| {
            let n = c.samples_per_frame(frame_s).unwrap_or(1);
            let sigma = c.white_sigma();
            SensorError {
                offset: c.bias,
                sigma: if n == 1 { sigma } else { sigma / (n as f64).sqrt() },
                drift_q: c.rw_sigma,
                scale_error: c.scale_error,
            }
        };
        SensorModel {
            speed: one(&self.wheel_speed),
            yaw_rate: one(&self.gyro),
        }
    }

    /// Sets a per-frame error parameter (`speed_offset`, `yaw_rate_sigma`, ... as in
    /// [`super::PARAMETER_RANGES`]) to its datasheet equivalent, the inverse of
    /// [`SensorSuite::frame_equivalent`]: `run`'s error flags and the undotted sweep axes under
    /// the tracked truth. False for an unknown name.
    pub fn set_frame_parameter(&mut self, name: &str, value: f64, frame_s: f64) -> bool {
        let (channel, field) = match name.split_once('_') {
            Some(("speed", f)) => (Channel::WheelSpeed, f),
            Some(("yaw", f)) => match f.strip_prefix("rate_") {
                Some(f) => (Channel::Gyro, f),
                None => return false,
            },
            _ => return false,
        };
        let c = self.channel_mut(channel);
        match field {
            "offset" => c.bias = value,
            "sigma" => {
                let n = c.samples_per_frame(frame_s).unwrap_or(1);
                c.white = White::PerSample(if n == 1 { value } else { value * (n as f64).sqrt() });
            }
            "drift_q" => c.rw_sigma = value,
            "scale_error" => c.scale_error = value,
            _ => return false,
        }
        true
    }
}

/// Which field of a channel a parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    RateHz,
    Bias,
    ScaleError,
    NoiseDensity,
    WhiteSigma,
    GmSigma,
    GmTau,
    RandomWalk,
    Quantisation,
    Latency,
    Teeth,
    TyreRadius,
}

macro_rules! section {
    (Gyro) => {
        "gyro"
    };
    (WheelSpeed) => {
        "wheel_speed"
    };
    (Accel) => {
        "accel"
    };
}

/// One file key: its channel, field, the factor from the file's unit to SI, the accepted range
/// in the file's unit, and the unit as text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameter {
    pub channel: Channel,
    /// `section.key`, the name of the sweep axis and spec bound.
    pub dotted: &'static str,
    /// The accepted range with its unit, as text.
    pub range_text: &'static str,
    pub key: &'static str,
    pub field: Field,
    pub to_si: f64,
    pub lo: f64,
    pub hi: f64,
    pub unit: &'static str,
}

const DEG: f64 = std::f64::consts::PI / 180.0;

macro_rules! p {
    ($c:ident, $key:literal, $field:ident, $f:expr, $lo:literal, $hi:literal, $unit:literal) => {
        Parameter {
            channel: Channel::$c,
            dotted: concat!(section!($c), ".", $key),
            range_text: concat!("[", stringify!($lo), ", ", stringify!($hi), "] ", $unit),
            key: $key,
            field: Field::$field,
            to_si: $f,
            lo: $lo,
            hi: $hi,
            unit: $unit,
        }
    };
}

/// Every sensor-file parameter. A yaw-rate quantity may be given in deg/s or rad/s (one of
/// the two); ranges are in the key's unit.
pub const PARAMETERS: &[Parameter] = &[
    p!(Gyro, "rate_hz", RateHz, 1.0, 1.0, 10000.0, "Hz"),
    p!(Gyro, "turn_on_bias_deg_s", Bias, DEG, -286.0, 286.0, "deg/s"),
    p!(Gyro, "turn_on_bias_rad_s", Bias, 1.0, -5.0, 5.0, "rad/s"),
    p!(
        Gyro,
        "noise_density_deg_s_rthz",
        NoiseDensity,
        DEG,
        0.0,
        286.0,
        "deg/s/√Hz"
    ),
    p!(
        Gyro,
        "noise_density_rad_s_rthz",
        NoiseDensity,
        1.0,
        0.0,
        5.0,
        "rad/s/√Hz"
    ),
    p!(Gyro, "white_sigma_deg_s", WhiteSigma, DEG, 0.0, 286.0, "deg/s"),
    p!(Gyro, "white_sigma_rad_s", WhiteSigma, 1.0, 0.0, 5.0, "rad/s"),
    p!(Gyro, "bias_instability_deg_s", GmSigma, DEG, 0.0, 286.0, "deg/s"),
    p!(Gyro, "bias_instability_rad_s", GmSigma, 1.0, 0.0, 5.0, "rad/s"),
    p!(Gyro, "bias_tau_s", GmTau, 1.0, 0.001, 1e7, "s"),
    p!(
        Gyro,
        "bias_random_walk_deg_s_rts",
        RandomWalk,
        DEG,
        0.0,
        286.0,
        "deg/s/√s"
    ),
    p!(
        Gyro,
        "bias_random_walk_rad_s_rts",
        RandomWalk,
        1.0,
        0.0,
        5.0,
        "rad/s/√s"
    ),
    p!(Gyro, "scale_error", ScaleError, 1.0, -0.99, 10.0, "1 (0.01 = 1 %)"),
    p!(Gyro, "quantisation_deg_s", Quantisation, DEG, 0.0, 286.0, "deg/s"),
    p!(Gyro, "quantisation_rad_s", Quantisation, 1.0, 0.0, 5.0, "rad/s"),
    p!(Gyro, "latency_s", Latency, 1.0, 0.0, 10.0, "s"),
    p!(WheelSpeed, "rate_hz", RateHz, 1.0, 1.0, 10000.0, "Hz"),
    p!(WheelSpeed, "offset_m_s", Bias, 1.0, -50.0, 50.0, "m/s"),
    p!(
        WheelSpeed,
        "noise_density_m_s_rthz",
        NoiseDensity,
        1.0,
        0.0,
        50.0,
        "m/s/√Hz"
    ),
    p!(WheelSpeed, "white_sigma_m_s", WhiteSigma, 1.0, 0.0, 50.0, "m/s"),
    p!(WheelSpeed, "bias_instability_m_s", GmSigma, 1.0, 0.0, 50.0, "m/s"),
    p!(WheelSpeed, "bias_tau_s", GmTau, 1.0, 0.001, 1e7, "s"),
    p!(
        WheelSpeed,
        "bias_random_walk_m_s_rts",
        RandomWalk,
        1.0,
        0.0,
        50.0,
        "m/s/√s"
    ),
    p!(
        WheelSpeed,
        "scale_error",
        ScaleError,
        1.0,
        -0.99,
        10.0,
        "1 (0.01 = 1 %)"
    ),
    p!(WheelSpeed, "quantisation_m_s", Quantisation, 1.0, 0.0, 50.0, "m/s"),
    p!(WheelSpeed, "latency_s", Latency, 1.0, 0.0, 10.0, "s"),
    p!(
        WheelSpeed,
        "teeth",
        Teeth,
        1.0,
        0.0,
        10000.0,
        "teeth per revolution (0 = none)"
    ),
    p!(WheelSpeed, "tyre_radius_m", TyreRadius, 1.0, 0.05, 2.0, "m"),
    p!(Accel, "rate_hz", RateHz, 1.0, 1.0, 10000.0, "Hz"),
    p!(Accel, "bias_m_s2", Bias, 1.0, -50.0, 50.0, "m/s²"),
    p!(
        Accel,
        "noise_density_m_s2_rthz",
        NoiseDensity,
        1.0,
        0.0,
        50.0,
        "m/s²/√Hz"
    ),
    p!(Accel, "white_sigma_m_s2", WhiteSigma, 1.0, 0.0, 50.0, "m/s²"),
    p!(Accel, "bias_instability_m_s2", GmSigma, 1.0, 0.0, 50.0, "m/s²"),
    p!(Accel, "bias_tau_s", GmTau, 1.0, 0.001, 1e7, "s"),
    p!(
        Accel,
        "bias_random_walk_m_s2_rts",
        RandomWalk,
        1.0,
        0.0,
        50.0,
        "m/s²/√s"
    ),
    p!(Accel, "scale_error", ScaleError, 1.0, -0.99, 10.0, "1 (0.01 = 1 %)"),
    p!(Accel, "quantisation_m_s2", Quantisation, 1.0, 0.0, 50.0, "m/s²"),
    p!(Accel, "latency_s", Latency, 1.0, 0.0, 10.0, "s"),
];

/// The parameter of the dotted name `section.key` (`gyro.turn_on_bias_deg_s`).
pub fn parameter(dotted: &str) -> Option<&'static Parameter> {
    let (section, key) = dotted.split_once('.')?;
    PARAMETERS.iter().find(|p| p.channel.name() == section && p.key == key)
}

/// Every dotted parameter name, for messages.
pub fn parameter_names() -> Vec<String> {
    PARAMETERS
        .iter()
        .map(|p| format!("{}.{}", p.channel.name(), p.key))
        .collect()
}

/// A bad sensor file or parameter: the file, the key and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("sensor file {file}: key `{key}`: {problem}")]
pub struct DatasheetError {
    pub file: String,
    pub key: String,
    pub problem: String,
}

/// Bad input: a sensor file.
impl crate::error::Classify for DatasheetError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// A datasheet parameter's value outside what it accepts (the caller names the key).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParameterError {
    #[error("must be in [{lo}, {hi}] {unit}, got {value}")]
    OutOfRange {
        lo: f64,
        hi: f64,
        unit: &'static str,
        value: f64,
    },
    #[error("must be a whole number of teeth, got {0}")]
    NotWholeTeeth(f64),
}

/// Bad input: a value given for a datasheet parameter.
impl crate::error::Classify for ParameterError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

impl Parameter {
    /// The index of the parameter named `dotted` in [`PARAMETERS`].
    pub fn index_of(dotted: &str) -> Option<usize> {
        PARAMETERS.iter().position(|p| p.dotted == dotted)
    }

    /// Checks `value` (in the key's unit) against the range.
    pub fn check(&self, value: f64) -> Result<(), ParameterError> {
        if !value.is_finite() || value < self.lo || value > self.hi {
            return Err(ParameterError::OutOfRange {
                lo: self.lo,
                hi: self.hi,
                unit: self.unit,
                value,
            });
        }
        if self.field == Field::Teeth && value.fract() != 0.0 {
            return Err(ParameterError::NotWholeTeeth(value));
        }
        Ok(())
    }

    /// The value of this parameter in `suite`, in the key's unit.
    pub fn get(&self, suite: &SensorSuite) -> f64 {
        let c = suite.channel(self.channel);
        let si = match self.field {
            Field::RateHz => c.rate_hz,
            Field::Bias => c.bias,
            Field::ScaleError => c.scale_error,
            Field::NoiseDensity => match c.white {
                White::Density(d) => d,
                White::PerSample(s) => super::noise::density_from_sigma(s, 1.0 / c.rate_hz),
            },
            Field::WhiteSigma => c.white_sigma(),
            Field::GmSigma => c.gm_sigma,
            Field::GmTau => c.gm_tau_s,
            Field::RandomWalk => c.rw_sigma,
            Field::Quantisation => c.quantisation,
            Field::Latency => c.latency_s,
            Field::Teeth => c.teeth,
            Field::TyreRadius => c.tyre_radius_m,
        };
        si / self.to_si
    }

    /// Sets this parameter of `suite` to `value` (in the key's unit), range-checked.
    pub fn set(&self, suite: &mut SensorSuite, value: f64) -> Result<(), ParameterError> {
        self.check(value)?;
        let si = value * self.to_si;
        let c = suite.channel_mut(self.channel);
        match self.field {
            Field::RateHz => c.rate_hz = si,
            Field::Bias => c.bias = si,
            Field::ScaleError => c.scale_error = si,
            Field::NoiseDensity => c.white = White::Density(si),
            Field::WhiteSigma => c.white = White::PerSample(si),
            Field::GmSigma => c.gm_sigma = si,
            Field::GmTau => c.gm_tau_s = si,
            Field::RandomWalk => c.rw_sigma = si,
            Field::Quantisation => c.quantisation = si,
            Field::Latency => c.latency_s = si,
            Field::Teeth => c.teeth = si,
            Field::TyreRadius => c.tyre_radius_m = si,
        }
        Ok(())
    }
}

/// Parses a sensor file (TOML with `[gyro]`, `[wheel_speed]`, `[accel]`; a missing section or
/// key is an error-free channel at [`IDEAL_RATE_HZ`]) and checks it for frames of `frame_s`.
pub fn parse_sensor_file(text: &str, file: &str, frame_s: f64) -> Result<SensorSuite, DatasheetError> {
    let err = |key: &str, problem: String| DatasheetError {
        file: file.to_string(),
        key: key.to_string(),
        problem,
    };
    let table: toml::Table = crate::input_text::parse_toml(text).map_err(|message| err("(file)", message))?;
    let mut suite = SensorSuite::ideal();
    for (section, value) in &table {
        let Some(channel) = Channel::ALL.into_iter().find(|c| c.name() == section) else {
            return Err(err(
                section,
                "unknown section; accepted: gyro, wheel_speed, accel".to_string(),
            ));
        };
        let keys = value
            .as_table()
            .ok_or_else(|| err(section, "must be a table of parameters".to_string()))?;
        let mut seen: Vec<Field> = Vec::new();
        for (key, v) in keys {
            let dotted = format!("{section}.{key}");
            let p = parameter(&dotted).ok_or_else(|| {
                let accepted: Vec<&str> = PARAMETERS
                    .iter()
                    .filter(|p| p.channel == channel)
                    .map(|p| p.key)
                    .collect();
                err(&dotted, format!("unknown key; accepted: {}", accepted.join(", ")))
            })?;
            let x = match v {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => return Err(err(&dotted, format!("must be a number, got {}", other.type_str()))),
            };
            let white = |f: Field| matches!(f, Field::NoiseDensity | Field::WhiteSigma);
            if seen.iter().any(|&f| f == p.field || (white(f) && white(p.field))) {
                return Err(err(
                    &dotted,
                    "given twice (in another unit or form): give each quantity once".to_string(),
                ));
            }
            seen.push(p.field);
            p.set(&mut suite, x)
                .map_err(|problem| err(&dotted, problem.to_string()))?;
        }
    }
    check_suite(&suite, frame_s).map_err(|(key, problem)| err(&key, problem))?;
    Ok(suite)
}

/// Checks what single keys cannot: whole samples per frame, latency within a frame and in whole
/// samples, a correlation time with a Gauss–Markov σ, a tyre radius with teeth. Returns the key.
pub fn check_suite(suite: &SensorSuite, frame_s: f64) -> Result<(), (String, String)> {
    for ch in Channel::ALL {
        let c = suite.channel(ch);
        let key = |k: &str| format!("{}.{k}", ch.name());
        let Some(n) = c.samples_per_frame(frame_s) else {
            return Err((
                key("rate_hz"),
                format!(
                    "{} Hz gives no whole number of samples in a {frame_s} s frame (use a multiple of {} Hz)",
                    c.rate_hz,
                    1.0 / frame_s
                ),
            ));
        };
        if c.latency_s > frame_s + 1e-12 {
            return Err((
                key("latency_s"),
                format!("must be at most one frame ({frame_s} s), got {}", c.latency_s),
            ));
        }
        let samples = c.latency_s * c.rate_hz;
        if (samples - samples.round()).abs() > 1e-9 {
            return Err((
                key("latency_s"),
                format!(
                    "must be a whole number of samples of 1/{} s, got {} s",
                    c.rate_hz, c.latency_s
                ),
            ));
        }
        if c.gm_sigma > 0.0 && c.gm_tau_s <= 0.0 {
            return Err((key("bias_tau_s"), "must be > 0 s with a bias instability".to_string()));
        }
        if c.teeth > 0.0 && c.tyre_radius_m <= 0.0 {
            return Err((key("tyre_radius_m"), "must be given (> 0 m) with teeth".to_string()));
        }
        let _ = n;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = "[gyro]\nrate_hz = 10\nturn_on_bias_rad_s = 0.01\nwhite_sigma_rad_s = 0.03\n\
                         [wheel_speed]\nrate_hz = 10\noffset_m_s = -0.1\nwhite_sigma_m_s = 0.1\n";

    #[test]
    fn the_paper_file_gives_the_paper_model_exactly() {
        let s = parse_sensor_file(PAPER, "paper.toml", 0.1).expect("valid");
        assert_eq!(s.frame_equivalent(0.1), SensorModel::paper_baseline());
    }

    #[test]
    fn bundled_sensor_files_parse_and_the_paper_file_is_the_paper_model() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/sensors");
        for name in ["paper", "paper_100hz", "automotive_esc", "consumer_mems"] {
            let path = format!("{dir}/{name}.toml");
            let text = std::fs::read_to_string(&path).expect("bundled file");
            let s = parse_sensor_file(&text, &path, 0.1).expect("valid");
            let m = s.frame_equivalent(0.1);
            match name {
                "paper" => assert_eq!(m, SensorModel::paper_baseline()),
                "paper_100hz" => {
                    let p = SensorModel::paper_baseline();
                    assert!((m.yaw_rate.sigma - p.yaw_rate.sigma).abs() < 1e-15);
                    assert!((m.speed.sigma - p.speed.sigma).abs() < 1e-15);
                }
                _ => assert!(s.gyro.bias > 0.0 && s.wheel_speed.teeth == 48.0),
            }
        }
    }

    #[test]
    fn frame_parameters_round_trip_through_the_datasheet_form() {
        let mut s = SensorSuite::ideal();
        for (name, v) in [
            ("speed_sigma", 0.1),
            ("yaw_rate_offset", 0.02),
            ("yaw_rate_scale_error", 0.01),
        ] {
            assert!(s.set_frame_parameter(name, v, 0.1));
        }
        assert!(!s.set_frame_parameter("yaw_rate_colour", 1.0, 0.1));
        let m = s.frame_equivalent(0.1);
        assert!((m.speed.sigma - 0.1).abs() < 1e-15);
        assert_eq!((m.yaw_rate.offset, m.yaw_rate.scale_error), (0.02, 0.01));
    }

    #[test]
    fn bad_sensor_files_name_the_file_and_the_key() {
        let cases = [
            (
                "[gyro]\nnoise_density_deg_s_rthz = -0.1\n",
                "gyro.noise_density_deg_s_rthz",
                "[0, 286]",
            ),
            (
                "[gyro]\nbias_instability_deg_s = 0.1\nbias_tau_s = 0\n",
                "gyro.bias_tau_s",
                "[0.001",
            ),
            ("[gyro]\nbias_instability_deg_s = 0.1\n", "gyro.bias_tau_s", "> 0 s"),
            ("[gyro]\nrate_hz = 15\n", "gyro.rate_hz", "whole number"),
            ("[gyro]\nlatency_s = 0.2\n", "gyro.latency_s", "one frame"),
            (
                "[gyro]\nlatency_s = 0.015\n",
                "gyro.latency_s",
                "whole number of samples",
            ),
            (
                "[gyro]\nturn_on_bias_deg_s = 1\nturn_on_bias_rad_s = 0.1\n",
                "turn_on_bias_rad_s",
                "twice",
            ),
            ("[gyro]\ncolour = 1\n", "gyro.colour", "accepted: rate_hz"),
            ("[wheel_speed]\nteeth = 48\n", "wheel_speed.tyre_radius_m", "with teeth"),
            (
                "[wheel_speed]\nteeth = 4.5\ntyre_radius_m = 0.3\n",
                "wheel_speed.teeth",
                "whole",
            ),
            ("[lidar]\nrate_hz = 10\n", "lidar", "unknown section"),
        ];
        for (text, key, needle) in cases {
            let e = parse_sensor_file(text, "s.toml", 0.1).expect_err(text).to_string();
            assert!(
                e.contains("s.toml") && e.contains(key) && e.contains(needle),
                "{text}: {e}"
            );
        }
    }

    #[test]
    fn dotted_parameters_read_and_write_in_their_units() {
        let mut s = SensorSuite::ideal();
        let p = parameter("gyro.turn_on_bias_deg_s").expect("known");
        p.set(&mut s, 0.6).expect("in range");
        assert!((s.gyro.bias - 0.6_f64.to_radians()).abs() < 1e-18);
        assert!((p.get(&s) - 0.6).abs() < 1e-12);
        let d = parameter("gyro.noise_density_deg_s_rthz").expect("known");
        d.set(&mut s, 0.015).expect("in range");
        assert!((s.gyro.white_sigma() - 0.015_f64.to_radians() * 10.0).abs() < 1e-15);
        assert!(parameter("gyro.nope").is_none() && parameter("nope").is_none());
        assert!(parameter_names().contains(&"wheel_speed.teeth".to_string()));
    }
}
