//! Sweep axes: the kinds of parameter a sweep can vary and the expansion of an axis as written
//! ([`AxisValues`]) into its checked values.
//!
//! A new kind of axis (a dotted override such as `road.radius` or `gyro.noise_density`) is one
//! variant of [`AxisKind`], one arm in `AxisKind::from_name` and the arms of its methods; the
//! dispatch into the owning model stays in that model's module. `AxisKind` is `Copy` and its
//! names are `&'static str` (reports, comparison and validation copy it around), so a new
//! variant should carry a `Copy` handle into its module's static table of overridable
//! parameters, e.g. `Scenario(&'static ScenarioParameter)` or `Sensor(SensorParameterId)`,
//! whose `name`, `unit` and range come from that table, rather than an owned `String`.

use super::spec::{ranges, AxisRange, AxisValues, Ctx};
use super::SweepError;
use crate::sensors::SensorModel;

/// A sensor-error parameter that a sweep can vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    SpeedOffset,
    SpeedSigma,
    YawRateOffset,
    YawRateSigma,
    SpeedDriftQ,
    YawRateDriftQ,
    SpeedScaleError,
    YawRateScaleError,
}

impl AxisKind {
    pub const ALL: [AxisKind; 8] = [
        AxisKind::SpeedOffset,
        AxisKind::SpeedSigma,
        AxisKind::YawRateOffset,
        AxisKind::YawRateSigma,
        AxisKind::SpeedDriftQ,
        AxisKind::YawRateDriftQ,
        AxisKind::SpeedScaleError,
        AxisKind::YawRateScaleError,
    ];

    /// The key in sweep files and the column name in outputs.
    pub fn name(self) -> &'static str {
        match self {
            AxisKind::SpeedOffset => "speed_offset",
            AxisKind::SpeedSigma => "speed_sigma",
            AxisKind::YawRateOffset => "yaw_rate_offset",
            AxisKind::YawRateSigma => "yaw_rate_sigma",
            AxisKind::SpeedDriftQ => "speed_drift_q",
            AxisKind::YawRateDriftQ => "yaw_rate_drift_q",
            AxisKind::SpeedScaleError => "speed_scale_error",
            AxisKind::YawRateScaleError => "yaw_rate_scale_error",
        }
    }

    /// Unit of the values, for labels.
    pub fn unit(self) -> &'static str {
        match self {
            AxisKind::SpeedOffset | AxisKind::SpeedSigma => "m/s",
            AxisKind::YawRateOffset | AxisKind::YawRateSigma => "rad/s",
            AxisKind::SpeedDriftQ => "m/s/√s",
            AxisKind::YawRateDriftQ => "rad/s/√s",
            AxisKind::SpeedScaleError | AxisKind::YawRateScaleError => "1",
        }
    }

    /// True for yaw-rate axes (reports show deg/s too).
    pub fn is_yaw_rate(self) -> bool {
        matches!(
            self,
            AxisKind::YawRateOffset | AxisKind::YawRateSigma | AxisKind::YawRateDriftQ
        )
    }

    /// Accepted range (inclusive) and its description: of the sweep-file key, of `run`'s flag of
    /// the same name and of a spec's bound.
    pub fn range(self) -> (f64, f64, &'static str) {
        let (lo, hi, text) =
            crate::sensors::parameter_range(self.name()).unwrap_or((0.0, 0.0, "not a sensor parameter"));
        (lo, hi, text.strip_prefix("in ").unwrap_or(text))
    }

    pub(super) fn from_name(name: &str) -> Option<AxisKind> {
        AxisKind::ALL.into_iter().find(|a| a.name() == name)
    }

    pub(super) fn apply(self, model: &mut SensorModel, value: f64) {
        match self {
            AxisKind::SpeedOffset => model.speed.offset = value,
            AxisKind::SpeedSigma => model.speed.sigma = value,
            AxisKind::YawRateOffset => model.yaw_rate.offset = value,
            AxisKind::YawRateSigma => model.yaw_rate.sigma = value,
            AxisKind::SpeedDriftQ => model.speed.drift_q = value,
            AxisKind::YawRateDriftQ => model.yaw_rate.drift_q = value,
            AxisKind::SpeedScaleError => model.speed.scale_error = value,
            AxisKind::YawRateScaleError => model.yaw_rate.scale_error = value,
        }
    }
}

/// One swept axis and its values, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub kind: AxisKind,
    pub values: Vec<f64>,
}

impl Axis {
    /// Checks one `[axes]` entry: a known axis, its values expanded, in range and distinct.
    pub(super) fn from_spec(ctx: &Ctx<'_>, key: &str, values: &AxisValues) -> Result<Axis, SweepError> {
        let full = format!("axes.{key}");
        let kind = AxisKind::from_name(key).ok_or_else(|| {
            ctx.key(
                &full,
                format!("unknown axis; accepted: {}", AxisKind::ALL.map(|a| a.name()).join(", ")),
            )
        })?;
        let values = expand(ctx, &full, values)?;
        let (lo, hi, range) = kind.range();
        if let Some(bad) = values.iter().find(|x| !(lo..=hi).contains(*x)) {
            return Err(ctx.key(&full, format!("values must be in {range}, got {bad}")));
        }
        Ok(Axis { kind, values })
    }
}

fn finite(ctx: &Ctx<'_>, key: &str, x: f64) -> Result<f64, SweepError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ctx.key(key, format!("must be a finite number, got {x}")))
    }
}

/// Expands one axis: a list, `{start, stop, step}` or `{start, stop, n}`; generated grids are
/// snapped to 12 significant digits and every value must be distinct.
fn expand(ctx: &Ctx<'_>, key: &str, values: &AxisValues) -> Result<Vec<f64>, SweepError> {
    let values = match values {
        AxisValues::List(items) => items
            .iter()
            .enumerate()
            .map(|(i, &x)| finite(ctx, &format!("{key}[{i}]"), x))
            .collect::<Result<Vec<_>, _>>()?,
        AxisValues::Range(range) => expand_range(ctx, key, range)?,
    };
    if values.is_empty() {
        return Err(ctx.key(key, "the axis is empty: give at least one value"));
    }
    // Generated grids are snapped to 12 significant digits, so that 0.1·3/4 is the double
    // nearest 0.075 (clean labels, and the same value a list would give).
    let values: Vec<f64> = values
        .into_iter()
        .map(|v| format!("{v:.11e}").parse().unwrap_or(v))
        .collect();
    // A value twice would make two cells of one setting (and compare by axis values ambiguous).
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]).then(a.cmp(&b)));
    for w in order.windows(2) {
        if values[w[0]] == values[w[1]] {
            return Err(ctx.key(
                key,
                format!(
                    "duplicate value {} (positions {} and {}); every value of an axis must be distinct",
                    values[w[0]], w[0], w[1]
                ),
            ));
        }
    }
    Ok(values)
}

fn expand_range(ctx: &Ctx<'_>, key: &str, range: &AxisRange) -> Result<Vec<f64>, SweepError> {
    let max_values = ranges::AXIS_VALUES.1 as usize;
    let start = finite(ctx, &format!("{key}.start"), range.start)?;
    let stop = finite(ctx, &format!("{key}.stop"), range.stop)?;
    match (range.step, range.n) {
        (Some(step), None) => {
            let step = finite(ctx, &format!("{key}.step"), step)?;
            if step == 0.0 || (stop - start) * step < 0.0 {
                return Err(ctx.key(
                    &format!("{key}.step"),
                    format!("must be non-zero and point from start ({start}) to stop ({stop}), got {step}"),
                ));
            }
            let count = ((stop - start) / step + 1e-9).floor() as usize + 1;
            if count > max_values {
                return Err(ctx.key(key, format!("at most {max_values} values, this range gives {count}")));
            }
            Ok((0..count).map(|i| start + i as f64 * step).collect())
        }
        (None, Some(n)) => {
            let n = ctx.in_range(
                &format!("{key}.n"),
                i64::try_from(n).unwrap_or(i64::MAX),
                ranges::AXIS_VALUES,
            )? as usize;
            Ok(if n == 1 {
                vec![start]
            } else {
                (0..n)
                    .map(|i| start + (stop - start) * i as f64 / (n - 1) as f64)
                    .collect()
            })
        }
        _ => Err(ctx.key(key, "give exactly one of `step` or `n` with `start` and `stop`")),
    }
}
