//! The columns and rows of `episodes.csv` and `cells.csv` (one definition each, shared by the
//! chunk files, the final tables and the readers).

use crate::episode::Outcome;
use crate::results::table::{sanitize, Kind, Schema, Value};
use crate::stats::{CellStats, Rate};
use crate::sweep::{CellParams, Sweep, UnitResult};

/// Outcomes whose count columns sit with the first columns of `cells.csv`; the outcomes after
/// them in `Outcome::ALL` (added later: `road_end`) are counted in columns at the end, so the
/// old columns keep their places.
const OUTCOMES_IN_PLACE: usize = 7;

/// The columns of `episodes.csv`.
pub fn episode_schema(sweep: &Sweep) -> Schema {
    let mut s = Schema::default();
    for name in ["unit", "cell", "replicate"] {
        s.push(name, Kind::U64);
    }
    s.push("scene", Kind::Str);
    for a in &sweep.axes {
        s.push(a.kind.name(), Kind::F64);
    }
    s.push("outcome", Kind::Str);
    s.push("failure", Kind::Bool);
    s.push("frames", Kind::U64);
    for name in [
        "end_time",
        "first_collision_time",
        "first_off_road_time",
        "max_off_road_m",
        "min_gap_m",
    ] {
        s.push(name, Kind::F64);
    }
    s.push("lane_changes", Kind::U64);
    s.push("divider_crossings_same_lane", Kind::U64);
    for c in ["eps_x", "eps_y", "eps_yaw"] {
        for stat in ["mean", "std", "max_abs"] {
            s.push(format!("{c}_{stat}"), Kind::F64);
        }
    }
    s.push("eps_norm_max", Kind::F64);
    s.push("heading_scale", Kind::F64);
    s.push("lyap_kind", Kind::Str);
    s.push("lyap_window_frames", Kind::U64);
    for name in [
        "eta_hat",
        "rho_bar_hat",
        "rho_p99",
        "eps_bar_hat",
        "frac_condition_violated",
        "entry_time",
        "contained_after_entry",
        "terminal_radius",
    ] {
        s.push(name, Kind::F64);
    }
    s.push("error", Kind::Str);
    s.push("lane_departures", Kind::U64);
    for name in [
        "lane_departure_max_m",
        "first_lane_departure_time",
        "lane_departure_time_s",
    ] {
        s.push(name, Kind::F64);
    }
    super::scenario_columns::push_episode_columns(sweep, &mut s);
    s
}

/// One row of `episodes.csv`.
pub fn episode_row(sweep: &Sweep, r: &UnitResult) -> Vec<Value> {
    let params = sweep.cell(r.cell);
    let m = &r.metrics;
    let l = &r.lyapunov;
    let mut row = vec![
        Value::U64(r.unit),
        Value::U64(r.cell),
        Value::U64(r.replicate),
        Value::Str(sweep.scenes[r.scene].scene.name.clone()),
    ];
    row.extend(params.values.iter().map(|&v| Value::f(v)));
    row.push(Value::Str(m.outcome.name().to_string()));
    row.push(Value::Bool(r.failure));
    row.push(Value::U64(m.frames as u64));
    row.extend([
        Value::f(m.end_time),
        Value::opt(m.first_collision_time),
        Value::opt(m.first_off_road_time),
        Value::f(m.max_off_road_m),
        Value::f(m.min_gap_m),
    ]);
    row.push(Value::U64(m.lane_changes as u64));
    row.push(Value::U64(m.divider_crossings_same_lane as u64));
    for s in [&m.eps_x, &m.eps_y, &m.eps_yaw] {
        row.extend([Value::f(s.mean), Value::f(s.std), Value::f(s.max_abs)]);
    }
    row.push(Value::f(m.eps_norm_max));
    row.push(Value::f(sweep.stats.lyapunov.heading_scale));
    row.push(Value::Str(l.kind.name().to_string()));
    row.push(Value::U64(l.window_frames as u64));
    row.extend([
        Value::f(l.eta_hat),
        Value::f(l.rho_bar_hat),
        Value::f(l.rho_p99),
        Value::f(l.eps_bar_hat),
        Value::f(l.frac_condition_violated),
        Value::opt(l.entry_time),
        Value::f(l.contained_after_entry),
        Value::f(l.terminal_radius),
    ]);
    row.push(Value::Str(r.error.as_deref().map(sanitize).unwrap_or_default()));
    row.push(Value::U64(m.lane_departures as u64));
    row.extend([
        Value::f(m.lane_departure_max_m),
        Value::opt(m.first_lane_departure_time),
        Value::f(m.lane_departure_time_s),
    ]);
    super::scenario_columns::push_episode_values(sweep, r, &mut row);
    row
}

/// The columns of `cells.csv`.
pub fn cells_schema(sweep: &Sweep) -> Schema {
    let mut s = Schema::default();
    s.push("cell", Kind::U64);
    s.push("scene", Kind::Str);
    for a in &sweep.axes {
        s.push(a.kind.name(), Kind::F64);
        if a.kind.is_yaw_rate() {
            s.push(format!("{}_degps", a.kind.name()), Kind::F64);
        }
    }
    s.push("n", Kind::U64);
    for o in &Outcome::ALL[..OUTCOMES_IN_PLACE] {
        s.push(format!("n_{}", o.name()), Kind::U64);
    }
    for rate in ["failure", "collision", "off_road", "planner_starved"] {
        for col in ["rate", "wilson_lo", "wilson_hi", "cp_lo", "cp_hi"] {
            s.push(format!("{rate}_{col}"), Kind::F64);
        }
    }
    for c in ["eps_x", "eps_y", "eps_yaw"] {
        for stat in ["mean", "std", "max_abs"] {
            s.push(format!("{c}_{stat}"), Kind::F64);
        }
    }
    for name in [
        "eps_norm_max_median",
        "eps_norm_max_max",
        "terminal_radius_median",
        "terminal_radius_median_lo",
        "terminal_radius_median_hi",
        "terminal_radius_p95",
        "terminal_radius_p95_lo",
        "terminal_radius_p95_hi",
    ] {
        s.push(name, Kind::F64);
    }
    s.push("lyap_kind", Kind::Str);
    s.push("eta_hat_max", Kind::F64);
    s.push("rho_bar_hat_max", Kind::F64);
    s.push("heldout_radius", Kind::F64);
    for name in [
        "heldout_calibration_n",
        "heldout_n",
        "heldout_never_enter",
        "heldout_leave_after_entry",
    ] {
        s.push(name, Kind::U64);
    }
    for col in ["rate", "cp_lo", "cp_hi"] {
        s.push(format!("heldout_violation_{col}"), Kind::F64);
    }
    for o in &Outcome::ALL[OUTCOMES_IN_PLACE..] {
        s.push(format!("n_{}", o.name()), Kind::U64);
    }
    s.push("n_failure", Kind::U64);
    for col in ["rate", "wilson_lo", "wilson_hi", "cp_lo", "cp_hi"] {
        s.push(format!("lane_departure_{col}"), Kind::F64);
    }
    s.push("lane_departure_max_m", Kind::F64);
    super::scenario_columns::push_cell_columns(sweep, &mut s);
    s
}

/// One row of `cells.csv`.
pub fn cells_row(sweep: &Sweep, params: &CellParams, st: &CellStats) -> Vec<Value> {
    let mut row = vec![
        Value::U64(params.cell),
        Value::Str(sweep.scenes[params.scene].scene.name.clone()),
    ];
    for (a, &v) in sweep.axes.iter().zip(&params.values) {
        row.push(Value::f(v));
        if a.kind.is_yaw_rate() {
            row.push(Value::f(v.to_degrees()));
        }
    }
    row.push(Value::U64(st.n));
    row.extend(st.outcome_counts[..OUTCOMES_IN_PLACE].iter().map(|&c| Value::U64(c)));
    for r in [&st.failure, &st.collision, &st.off_road, &st.planner_starved] {
        row.extend(rate_values(r, true));
    }
    for c in 0..3 {
        row.extend([
            Value::f(st.eps_mean[c]),
            Value::f(st.eps_std[c]),
            Value::f(st.eps_max_abs[c]),
        ]);
    }
    row.extend([
        Value::f(st.eps_norm_max_median),
        Value::f(st.eps_norm_max_max),
        Value::f(st.terminal_radius_median.value),
        Value::f(st.terminal_radius_median.lo),
        Value::f(st.terminal_radius_median.hi),
        Value::f(st.terminal_radius_p95.value),
        Value::f(st.terminal_radius_p95.lo),
        Value::f(st.terminal_radius_p95.hi),
    ]);
    row.push(Value::Str(st.lyap_kind.name().to_string()));
    row.push(Value::f(st.eta_hat_max));
    row.push(Value::f(st.rho_bar_hat_max));
    row.push(Value::f(st.held_out.radius));
    row.extend([
        Value::U64(st.held_out.calibration_episodes as u64),
        Value::U64(st.held_out.held_out_episodes as u64),
        Value::U64(st.held_out.never_enter as u64),
        Value::U64(st.held_out.leave_after_entry as u64),
    ]);
    row.extend(rate_values(&st.held_out_violation, false));
    row.extend(st.outcome_counts[OUTCOMES_IN_PLACE..].iter().map(|&c| Value::U64(c)));
    row.push(Value::U64(st.failure.count));
    row.extend(rate_values(&st.lane_departure, true));
    row.push(Value::f(st.lane_departure_max_m));
    row
}

/// A rate's columns: the rate, its Wilson interval (with `with_wilson`), its Clopper–Pearson
/// interval.
pub(super) fn rate_values(r: &Rate, with_wilson: bool) -> Vec<Value> {
    let mut v = vec![Value::f(r.rate)];
    if with_wilson {
        v.extend([Value::f(r.wilson.lo), Value::f(r.wilson.hi)]);
    }
    v.extend([Value::f(r.clopper_pearson.lo), Value::f(r.clopper_pearson.hi)]);
    v
}
