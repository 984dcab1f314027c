//! The columns a sweep with scenario families adds to `episodes.csv` and `cells.csv` (issue 12),
//! next to the other columns (`schema`); what they hold is computed by `sweep::scenario_runs`.

use crate::episode::Outcome;
use crate::results::table::{Kind, Schema, Value};
use crate::stats::Rate;
use crate::sweep::scenario_runs::{has_families, is_infeasible, scenario_columns, ControlTally};
use crate::sweep::Sweep;

/// Appends the episode columns of a sweep with families.
pub fn push_episode_columns(sweep: &Sweep, s: &mut Schema) {
    if !has_families(sweep) {
        return;
    }
    for c in scenario_columns(sweep) {
        s.push(c, Kind::F64);
    }
    s.push("control_outcome", Kind::Str);
    s.push("infeasible_scenario", Kind::Bool);
}

/// Appends the cell columns of a sweep with families.
pub fn push_cell_columns(sweep: &Sweep, s: &mut Schema) {
    if !has_families(sweep) {
        return;
    }
    s.push("n_infeasible_scenario", Kind::U64);
    for col in ["rate", "wilson_lo", "wilson_hi", "cp_lo", "cp_hi"] {
        s.push(format!("sensor_failure_{col}"), Kind::F64);
    }
}

/// Appends the episode values of a sweep with families (see [`push_episode_columns`]).
pub fn push_episode_values(sweep: &Sweep, r: &crate::sweep::UnitResult, row: &mut Vec<Value>) {
    if !has_families(sweep) {
        return;
    }
    let n = scenario_columns(sweep).len();
    row.extend((0..n).map(|i| Value::f(r.scenario.get(i).copied().unwrap_or(f64::NAN))));
    let control = r.control.unwrap_or(Outcome::Error);
    row.push(Value::Str(control.name().to_string()));
    row.push(Value::Bool(is_infeasible(&sweep.failure, control)));
}

/// The cell columns: infeasible count and the sensor-attributable failure rate (failures
/// with a successful control over the replicates with a successful control).
pub fn control_tally_values(t: &ControlTally, alpha: f64) -> Vec<Value> {
    let r = if t.infeasible_counts {
        Rate::new(t.sensor_failures + t.infeasible, t.feasible + t.infeasible, alpha)
    } else {
        Rate::new(t.sensor_failures, t.feasible, alpha)
    };
    let mut values = vec![Value::U64(t.infeasible)];
    values.extend(super::schema::rate_values(&r, true));
    values
}
