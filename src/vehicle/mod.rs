//! The vehicle of the `tracked` truth (issue 13): vehicle files (`sweeps/vehicles/*.toml`), a
//! kinematic bicycle with first-order actuator lags and limits integrated on a fixed fine step,
//! the tracking controller ([`controller`]) and one tracked frame ([`tracked`]).
//!
//! Kinematic bicycle, rear-axle reference (the ego pose is the rear centre): ẋ = v cos θ,
//! ẏ = v sin θ, θ̇ = v·tan δ / L, v̇ = a (nuPlan's `KinematicBicycleModel`; PythonRobotics). δ and a
//! follow their commands through first-order lags (τ_δ, τ_a), then the steering-rate, steering-
//! angle and acceleration limits; the car never rolls backwards. Over one fine step δ and a are
//! held, so the motion is an exact arc of curvature tan δ / L over the distance v·h + a·h²/2.

pub mod controller;
pub mod tracked;

use crate::geometry::Pose2;
use crate::sensors::datasheet::{SensorSuite, PARAMETERS};
use crate::sensors::SensorModel;

/// How the true ego moves between frames.
// One value per cell or run, built once per episode: a Copy enum keeps the cell parameters
// plain values; boxing the datasheet setup would buy nothing measurable.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Truth {
    /// The paper's and the published code's simplification: the ego jumps to the planned next
    /// state (the reference profile's default).
    Executed,
    /// The vehicle drives: a kinematic bicycle under the tracking controller, with sensors
    /// sampled from its motion.
    Tracked(tracked::TrackedSetup),
}

impl Truth {
    /// The names in files, flags and outputs.
    pub const NAMES: [&'static str; 2] = ["executed", "tracked"];

    pub fn name(&self) -> &'static str {
        match self {
            Truth::Executed => "executed",
            Truth::Tracked(_) => "tracked",
        }
    }
}

/// Vehicle and controller parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// Wheelbase L [m].
    pub wheelbase_m: f64,
    /// Largest road-wheel steering angle [rad].
    pub max_steer_rad: f64,
    /// Largest steering rate [rad/s].
    pub max_steer_rate_rad_s: f64,
    /// Largest acceleration [m/s²] and largest deceleration (positive) [m/s²].
    pub max_accel_m_s2: f64,
    pub max_decel_m_s2: f64,
    /// First-order lags of steering and acceleration [s] (0 = none).
    pub steer_time_constant_s: f64,
    pub accel_time_constant_s: f64,
    /// Rate of the controller and of the truth's fine step [Hz] (a whole number per frame).
    pub control_rate_hz: f64,
    pub gains: controller::Gains,
}

impl Vehicle {
    /// The bundled mid-size car (`sweeps/vehicles/midsize.toml`, sources there): wheelbase
    /// 2.85 m and ±37.5° (Lincoln MKZ, ERDOS Pylot), 60 °/s road-wheel steering rate, +7/−8 m/s²,
    /// nuPlan's lags (steering 0.05 s, acceleration 0.2 s), 100 Hz.
    pub fn midsize() -> Self {
        Vehicle {
            wheelbase_m: 2.85,
            max_steer_rad: 37.5_f64.to_radians(),
            max_steer_rate_rad_s: 60.0_f64.to_radians(),
            max_accel_m_s2: 7.0,
            max_decel_m_s2: 8.0,
            steer_time_constant_s: 0.05,
            accel_time_constant_s: 0.2,
            control_rate_hz: 100.0,
            gains: controller::Gains::default(),
        }
    }
}

/// A bad vehicle file: the file, the key and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("vehicle file {file}: key `{key}`: {problem}")]
pub struct VehicleError {
    pub file: String,
    pub key: String,
    pub problem: String,
}

/// Bad input: a vehicle file.
impl crate::error::Classify for VehicleError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// (key, lowest, highest, unit, factor to SI, setter) of every vehicle-file key.
type Setter = fn(&mut Vehicle, f64);
const KEYS: &[(&str, f64, f64, &str, f64, Setter)] = &[
    ("wheelbase_m", 0.5, 20.0, "m", 1.0, |v, x| v.wheelbase_m = x),
    ("max_steer_deg", 1.0, 80.0, "deg", DEG, |v, x| v.max_steer_rad = x),
    ("max_steer_rate_deg_s", 1.0, 2000.0, "deg/s", DEG, |v, x| {
        v.max_steer_rate_rad_s = x
    }),
    ("max_accel_m_s2", 0.1, 20.0, "m/s²", 1.0, |v, x| v.max_accel_m_s2 = x),
    ("max_decel_m_s2", 0.1, 20.0, "m/s²", 1.0, |v, x| v.max_decel_m_s2 = x),
    ("steer_time_constant_s", 0.0, 2.0, "s", 1.0, |v, x| {
        v.steer_time_constant_s = x
    }),
    ("accel_time_constant_s", 0.0, 2.0, "s", 1.0, |v, x| {
        v.accel_time_constant_s = x
    }),
    ("control_rate_hz", 10.0, 10_000.0, "Hz", 1.0, |v, x| {
        v.control_rate_hz = x
    }),
    ("controller.k_heading_1_m", 0.0, 100.0, "1/m", 1.0, |v, x| {
        v.gains.k_heading_1_m = x
    }),
    ("controller.k_lateral_1_m2", 0.0, 100.0, "1/m²", 1.0, |v, x| {
        v.gains.k_lateral_1_m2 = x
    }),
    ("controller.k_speed_1_s", 0.0, 100.0, "1/s", 1.0, |v, x| {
        v.gains.k_speed_1_s = x
    }),
    ("controller.k_position_1_s2", 0.0, 100.0, "1/s²", 1.0, |v, x| {
        v.gains.k_position_1_s2 = x
    }),
];
const DEG: f64 = std::f64::consts::PI / 180.0;

/// Parses a vehicle file (every key required except the `[controller]` gains, whose defaults
/// are [`controller::Gains::default`]) for frames of `frame_s` [s].
pub fn parse_vehicle_file(text: &str, file: &str, frame_s: f64) -> Result<Vehicle, VehicleError> {
    let err = |key: &str, problem: String| VehicleError {
        file: file.to_string(),
        key: key.to_string(),
        problem,
    };
    let table: toml::Table = crate::input_text::parse_toml(text).map_err(|message| err("(file)", message))?;
    let mut flat: Vec<(String, &toml::Value)> = Vec::new();
    for (k, v) in &table {
        match (k.as_str(), v.as_table()) {
            ("controller", Some(t)) => flat.extend(t.iter().map(|(k2, v2)| (format!("controller.{k2}"), v2))),
            _ => flat.push((k.clone(), v)),
        }
    }
    let accepted: Vec<&str> = KEYS.iter().map(|k| k.0).collect();
    let mut vehicle = Vehicle::midsize();
    for (key, v) in &flat {
        let Some(&(_, lo, hi, unit, to_si, set)) = KEYS.iter().find(|k| k.0 == key) else {
            return Err(err(key, format!("unknown key; accepted: {}", accepted.join(", "))));
        };
        let x = match v {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(err(key, format!("must be a number, got {}", other.type_str()))),
        };
        if !(x.is_finite() && (lo..=hi).contains(&x)) {
            return Err(err(key, format!("must be in [{lo}, {hi}] {unit}, got {x}")));
        }
        set(&mut vehicle, x * to_si);
    }
    for required in &accepted[..8] {
        if !flat.iter().any(|(k, _)| k == required) {
            return Err(err(required, "missing".to_string()));
        }
    }
    let n = vehicle.control_rate_hz * frame_s;
    if (n - n.round()).abs() > 1e-9 {
        return Err(err(
            "control_rate_hz",
            format!(
                "{} Hz gives no whole number of steps in a {frame_s} s frame",
                vehicle.control_rate_hz
            ),
        ));
    }
    Ok(vehicle)
}

/// The moving state of the vehicle: pose in the frame of the current frame's start, speed and
/// actuator states.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleState {
    pub pose: Pose2,
    /// Speed of the rear-axle centre [m/s] (≥ 0).
    pub speed: f64,
    /// Road-wheel steering angle [rad].
    pub steer: f64,
    /// Acceleration [m/s²].
    pub accel: f64,
}

/// What one fine step of the truth gives the sensors: integrals over the step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepIntegrals {
    /// ∫v dt [m], ∫θ̇ dt [rad], ∫v̇ dt [m/s], ∫v·θ̇ dt [m/s] (the lateral acceleration's integral).
    pub distance_m: f64,
    pub yaw_rad: f64,
    pub speed_change: f64,
    pub lateral_accel_integral: f64,
}

/// One actuator through its lag (exact for a held target over `h_s`), then its rate limit.
fn lag(current: f64, target: f64, tau_s: f64, h_s: f64) -> f64 {
    if tau_s > 0.0 {
        current + (target - current) * (1.0 - (-h_s / tau_s).exp())
    } else {
        target
    }
}

impl VehicleState {
    /// Advances the vehicle by `h_s` [s] under the steering [rad] and acceleration [m/s²]
    /// commands and returns the integrals the sensors need.
    pub fn step(&mut self, v: &Vehicle, steer_cmd: f64, accel_cmd: f64, h_s: f64) -> StepIntegrals {
        let target = steer_cmd.clamp(-v.max_steer_rad, v.max_steer_rad);
        let max_change = v.max_steer_rate_rad_s * h_s;
        let change =
            (lag(self.steer, target, v.steer_time_constant_s, h_s) - self.steer).clamp(-max_change, max_change);
        self.steer = (self.steer + change).clamp(-v.max_steer_rad, v.max_steer_rad);
        self.accel =
            lag(self.accel, accel_cmd, v.accel_time_constant_s, h_s).clamp(-v.max_decel_m_s2, v.max_accel_m_s2);
        let (v0, a) = (self.speed, self.accel);
        // Time moving within the step: the car stops rather than reversing.
        let moving_s = if v0 + a * h_s < 0.0 { (-v0 / a).max(0.0) } else { h_s };
        let distance = v0 * moving_s + 0.5 * a * moving_s * moving_s;
        let v1 = if moving_s < h_s { 0.0 } else { v0 + a * h_s };
        let kappa = self.steer.tan() / v.wheelbase_m;
        let dth = kappa * distance;
        let p = &mut self.pose;
        if dth.abs() > 1e-9 {
            p.x += ((p.yaw + dth).sin() - p.yaw.sin()) / kappa;
            p.y += (p.yaw.cos() - (p.yaw + dth).cos()) / kappa;
        } else {
            let mid = p.yaw + dth / 2.0;
            p.x += distance * mid.cos();
            p.y += distance * mid.sin();
        }
        p.yaw += dth;
        let t = moving_s;
        let v_sq_integral = v0 * v0 * t + v0 * a * t * t + a * a * t * t * t / 3.0;
        self.speed = v1;
        StepIntegrals {
            distance_m: distance,
            yaw_rad: dth,
            speed_change: v1 - v0,
            lateral_accel_integral: kappa * v_sq_integral,
        }
    }

    /// Yaw rate [rad/s] of the current state.
    pub fn yaw_rate(&self, v: &Vehicle) -> f64 {
        self.speed * self.steer.tan() / v.wheelbase_m
    }
}

/// The truth of a sweep as its file sets it (`truth`, `vehicle`, `sensors`), and the per-cell
/// overrides of its axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSettings {
    pub tracked: bool,
    pub vehicle: Vehicle,
    /// The sensor file's suite (None: ideal sensors and, under the executed truth, today's
    /// all-zero per-frame model).
    pub sensors: Option<SensorSuite>,
}

impl TruthSettings {
    /// Today's behaviour: executed truth, no sensor file.
    pub fn executed() -> Self {
        TruthSettings {
            tracked: false,
            vehicle: Vehicle::midsize(),
            sensors: None,
        }
    }

    /// Reads `truth`, `vehicle` and `sensors` of a sweep or spec file; `read` resolves a path
    /// as written. Errors are (key, problem).
    pub fn from_keys(
        truth: Option<&str>,
        vehicle: Option<&str>,
        sensors: Option<&str>,
        read: &dyn Fn(&str) -> Result<String, String>,
        frame_s: f64,
    ) -> Result<(TruthSettings, Vec<String>), (String, String)> {
        let mut texts = Vec::new();
        let tracked = match truth.unwrap_or("executed") {
            "executed" => false,
            "tracked" => true,
            other => {
                return Err((
                    "truth".into(),
                    format!("unknown \"{other}\"; accepted: {}", Truth::NAMES.join(", ")),
                ))
            }
        };
        let vehicle = match vehicle {
            Some(_) if !tracked => {
                return Err(("vehicle".into(), "only with truth = \"tracked\"".into()));
            }
            Some(path) => {
                let text = read(path).map_err(|e| ("vehicle".to_string(), e))?;
                let v = parse_vehicle_file(&text, path, frame_s).map_err(|e| ("vehicle".to_string(), e.to_string()))?;
                texts.push(text);
                v
            }
            None => Vehicle::midsize(),
        };
        let sensors = match sensors {
            Some(path) => {
                let text = read(path).map_err(|e| ("sensors".to_string(), e))?;
                let s = crate::sensors::datasheet::parse_sensor_file(&text, path, frame_s)
                    .map_err(|e| ("sensors".to_string(), e.to_string()))?;
                texts.push(text);
                Some(s)
            }
            None => None,
        };
        Ok((
            TruthSettings {
                tracked,
                vehicle,
                sensors,
            },
            texts,
        ))
    }

    /// The per-frame model and the truth of one cell: dotted axes (`(index into PARAMETERS,
    /// value)`) set datasheet parameters, then the undotted per-frame axes (`(name, value)`) set
    /// theirs — on the per-frame model, and under the tracked truth as datasheet equivalents.
    /// Without a sensor file and dotted axes the model starts from zero, as before issue 13.
    pub fn cell(&self, dotted: &[(usize, f64)], frame: &[(&str, f64)], frame_s: f64) -> (SensorModel, Truth) {
        let mut suite = self.sensors.unwrap_or_else(SensorSuite::ideal);
        for &(i, v) in dotted {
            if let Some(p) = PARAMETERS.get(i) {
                let _ = p.set(&mut suite, v);
            }
        }
        let mut model = if self.sensors.is_some() || !dotted.is_empty() {
            suite.frame_equivalent(frame_s)
        } else {
            SensorModel::default()
        };
        for &(name, v) in frame {
            set_frame_model(&mut model, name, v);
            suite.set_frame_parameter(name, v, frame_s);
        }
        let truth = if self.tracked {
            Truth::Tracked(tracked::TrackedSetup {
                vehicle: self.vehicle,
                sensors: suite,
            })
        } else {
            Truth::Executed
        };
        (model, truth)
    }
}

/// Sets the per-frame parameter `name` (`speed_offset`, ...) of `model`.
fn set_frame_model(model: &mut SensorModel, name: &str, v: f64) {
    let (e, field) = match name.strip_prefix("speed_") {
        Some(f) => (&mut model.speed, f),
        None => match name.strip_prefix("yaw_rate_") {
            Some(f) => (&mut model.yaw_rate, f),
            None => return,
        },
    };
    match field {
        "offset" => e.offset = v,
        "sigma" => e.sigma = v,
        "drift_q" => e.drift_q = v,
        "scale_error" => e.scale_error = v,
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_steering_angle_drives_the_exact_circle() {
        let v = Vehicle {
            steer_time_constant_s: 0.0,
            accel_time_constant_s: 0.0,
            max_steer_rate_rad_s: 100.0,
            ..Vehicle::midsize()
        };
        let mut s = VehicleState {
            speed: 10.0,
            steer: 0.1,
            ..Default::default()
        };
        let mut yaw = 0.0;
        for _ in 0..100 {
            yaw += s.step(&v, 0.1, 0.0, 0.01).yaw_rad;
        }
        let r = v.wheelbase_m / 0.1_f64.tan();
        let th = 10.0 / r;
        assert!((s.pose.x - r * th.sin()).abs() < 1e-9 && (s.pose.y - r * (1.0 - th.cos())).abs() < 1e-9);
        assert!((yaw - th).abs() < 1e-12);
    }

    #[test]
    fn limits_and_lags_hold_and_the_car_stops_without_reversing() {
        let v = Vehicle::midsize();
        let mut s = VehicleState {
            speed: 1.0,
            ..Default::default()
        };
        for _ in 0..10 {
            s.step(&v, 1.0, -100.0, 0.01);
        }
        assert!(s.steer <= v.max_steer_rate_rad_s * 0.1 + 1e-12);
        assert!(s.accel >= -v.max_decel_m_s2);
        for _ in 0..200 {
            s.step(&v, 0.0, -100.0, 0.01);
        }
        assert_eq!(s.speed, 0.0);
        let x = s.pose.x;
        s.step(&v, 0.0, -100.0, 0.01);
        assert_eq!(s.pose.x, x);
    }

    #[test]
    fn bad_vehicle_files_name_the_file_and_the_key() {
        let good = "wheelbase_m = 2.85\nmax_steer_deg = 37.5\nmax_steer_rate_deg_s = 60\nmax_accel_m_s2 = 7\n\
                    max_decel_m_s2 = 8\nsteer_time_constant_s = 0.05\naccel_time_constant_s = 0.2\ncontrol_rate_hz = 100\n";
        assert_eq!(
            parse_vehicle_file(good, "v.toml", 0.1).expect("valid"),
            Vehicle::midsize()
        );
        let bundled = include_str!("../../sweeps/vehicles/midsize.toml");
        assert_eq!(
            parse_vehicle_file(bundled, "midsize.toml", 0.1).expect("valid"),
            Vehicle::midsize()
        );
        let cases = [
            (
                good.replace("wheelbase_m = 2.85", "wheelbase_m = 0"),
                "wheelbase_m",
                "[0.5, 20] m",
            ),
            (
                good.replace("wheelbase_m = 2.85", "wheelbase_m = -1"),
                "wheelbase_m",
                "got -1",
            ),
            (good.replace("wheelbase_m = 2.85\n", ""), "wheelbase_m", "missing"),
            (
                good.replace("control_rate_hz = 100", "control_rate_hz = 15"),
                "control_rate_hz",
                "whole",
            ),
            (format!("{good}colour = 1\n"), "colour", "accepted"),
            (
                format!("{good}[controller]\nk_speed_1_s = -1\n"),
                "controller.k_speed_1_s",
                "[0, 100]",
            ),
        ];
        for (text, key, needle) in cases {
            let e = parse_vehicle_file(&text, "v.toml", 0.1).expect_err(key).to_string();
            assert!(e.contains("v.toml") && e.contains(key) && e.contains(needle), "{e}");
        }
    }
}
