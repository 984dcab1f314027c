//! Stability limits on the grid (engine.md §6): along each swept axis, for every slice of the
//! other axes (every combination of their values), the smallest |value| at which the failure
//! rate exceeds p_max, by linear interpolation between grid values in order of |value|, with the
//! crossings of the Clopper–Pearson bounds as its uncertainty. `limits.json` holds them all; the
//! headline slice has every other axis at its smallest |value| (its best sensor; in the smoke
//! sweep the paper's baseline). Sans-IO, below `trend` and `report`, which both use it (issue 9:
//! it was `report::limits`, and `trend` imported it from the layer above).

use crate::results::run_dir::TableData;
use crate::sweep::{AxisKind, Sweep};

/// Tick label of an axis value.
pub fn value_label(kind: AxisKind, v: f64) -> String {
    let short = |x: f64| {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s == "-0" {
            "0".to_string()
        } else {
            s
        }
    };
    if kind.is_yaw_rate() {
        format!("{} ({:.2})", short(v), v.to_degrees())
    } else {
        short(v)
    }
}

/// The row of scene `scene` with axis value indices `idx` in `cells.csv` (one row per cell, in
/// cell order; the numbering is [`Sweep::cell_number`]'s).
pub fn cell_index(sweep: &Sweep, scene: usize, idx: &[usize]) -> usize {
    sweep.cell_number(scene, idx) as usize
}

/// The stability limit along one axis in one slice of the others.
#[derive(Debug, Clone, PartialEq)]
pub struct GridLimit {
    pub scene: String,
    pub axis: AxisKind,
    /// The other axes' values in this slice (sweep axis order).
    pub fixed: Vec<(AxisKind, f64)>,
    /// Every other axis at its smallest |value| (see [`headline_indices`]).
    pub headline: bool,
    /// Interpolated crossing of the failure rate; None if the rate never exceeds p_max on the
    /// grid (then the limit is beyond `grid_max_abs`).
    pub limit: Option<f64>,
    /// Crossings of the Clopper–Pearson upper and lower bounds: the limit's uncertainty.
    pub limit_conservative: Option<f64>,
    pub limit_optimistic: Option<f64>,
    /// Already above p_max at the smallest |value| of the grid.
    pub below_grid: bool,
    pub grid_max_abs: f64,
    /// The cells (rows of cells.csv) along the axis in this slice, in order of |value|.
    pub cells: Vec<usize>,
}

pub(crate) fn crossing(points: &[(f64, f64)], p: f64) -> (Option<f64>, bool) {
    // points: (|value|, rate) sorted by |value|.
    match points.iter().position(|&(_, r)| r > p) {
        None => (None, false),
        Some(0) => (Some(points[0].0), true),
        Some(k) => {
            let (x0, r0) = points[k - 1];
            let (x1, r1) = points[k];
            let t = if r1 > r0 { (p - r0) / (r1 - r0) } else { 1.0 };
            (Some(x0 + t.clamp(0.0, 1.0) * (x1 - x0)), false)
        }
    }
}

/// The value index of the smallest |value| of every axis (the first such value on ties): the
/// headline slice of the limits and the cell `trend` follows by default.
pub fn headline_indices(sweep: &Sweep) -> Vec<usize> {
    sweep
        .axes
        .iter()
        .map(|a| {
            (0..a.values.len())
                .min_by(|&i, &j| a.values[i].abs().total_cmp(&a.values[j].abs()).then(i.cmp(&j)))
                .unwrap_or(0)
        })
        .collect()
}

/// Every slice of the axes other than `a`: value indices of all axes (`a`'s entry is 0), the
/// first slice has every axis at its first value; the last axis varies fastest.
fn slices(sweep: &Sweep, a: usize) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![Vec::new()];
    for (k, axis) in sweep.axes.iter().enumerate() {
        let n = if k == a { 1 } else { axis.values.len() };
        out = out
            .into_iter()
            .flat_map(|p| {
                (0..n).map(move |i| {
                    let mut q = p.clone();
                    q.push(i);
                    q
                })
            })
            .collect();
    }
    out
}

/// Stability limits along every axis with at least two values, per scene and slice.
pub fn grid_limits(sweep: &Sweep, cells: &TableData) -> Vec<GridLimit> {
    let mut out = Vec::new();
    let best = headline_indices(sweep);
    for (a, axis) in sweep.axes.iter().enumerate() {
        if axis.values.len() < 2 {
            continue;
        }
        let mut order: Vec<usize> = (0..axis.values.len()).collect();
        order.sort_by(|&i, &j| axis.values[i].abs().total_cmp(&axis.values[j].abs()));
        for s in 0..sweep.scenes.len() {
            for slice in slices(sweep, a) {
                let line: Vec<usize> = order
                    .iter()
                    .map(|&i| {
                        let mut idx = slice.clone();
                        idx[a] = i;
                        cell_index(sweep, s, &idx)
                    })
                    .collect();
                let pts = |col: &str| -> Vec<(f64, f64)> {
                    order
                        .iter()
                        .zip(&line)
                        .map(|(&i, &c)| (axis.values[i].abs(), cells.f64(c, col)))
                        .collect()
                };
                let p = sweep.stats.p_max;
                let (limit, below_grid) = crossing(&pts("failure_rate"), p);
                let (conservative, _) = crossing(&pts("failure_cp_hi"), p);
                let (optimistic, _) = crossing(&pts("failure_cp_lo"), p);
                out.push(GridLimit {
                    scene: sweep.scenes[s].scene.name.clone(),
                    axis: axis.kind,
                    fixed: sweep
                        .axes
                        .iter()
                        .enumerate()
                        .filter(|(k, _)| *k != a)
                        .map(|(k, o)| (o.kind, o.values[slice[k]]))
                        .collect(),
                    headline: (0..slice.len()).all(|k| k == a || slice[k] == best[k]),
                    limit,
                    limit_conservative: conservative,
                    limit_optimistic: optimistic,
                    below_grid,
                    grid_max_abs: axis.values.iter().map(|v| v.abs()).fold(0.0, f64::max),
                    cells: line,
                });
            }
        }
    }
    out
}

/// `limits.json` content.
pub fn limits_json(sweep: &Sweep, limits: &[GridLimit]) -> serde_json::Value {
    let opt = |v: Option<f64>| v.map_or(serde_json::Value::Null, |x| serde_json::json!(x));
    serde_json::json!({
        "p_max": sweep.stats.p_max,
        "confidence": 1.0 - sweep.stats.alpha,
        "method": "grid interpolation of the failure rate along one axis in order of |value|, per slice of the other axes (headline: every other axis at its smallest |value|); uncertainty from the Clopper-Pearson bounds",
        "limits": limits.iter().map(|l| serde_json::json!({
            "scene": l.scene,
            "axis": l.axis.name(),
            "unit": l.axis.unit(),
            "headline": l.headline,
            "fixed": l.fixed.iter().map(|(k, v)| serde_json::json!({"axis": k.name(), "value": v})).collect::<Vec<_>>(),
            "limit_abs": opt(l.limit),
            "limit_abs_degps": if l.axis.is_yaw_rate() { opt(l.limit.map(f64::to_degrees)) } else { serde_json::Value::Null },
            "limit_abs_conservative": opt(l.limit_conservative),
            "limit_abs_optimistic": opt(l.limit_optimistic),
            "below_grid": l.below_grid,
            "beyond_grid": l.limit.is_none(),
            "grid_max_abs": l.grid_max_abs,
            "cells": l.cells,
        })).collect::<Vec<_>>(),
    })
}

/// A limit as text: value with units and its interval, or where it lies off the grid.
pub fn fmt_limit(l: &GridLimit) -> String {
    let unit = l.axis.unit();
    let v = |x: f64| {
        if l.axis.is_yaw_rate() {
            format!("{x:.4} {unit} ({:.2} deg/s)", x.to_degrees())
        } else {
            format!("{x:.3} {unit}")
        }
    };
    match (l.limit, l.below_grid) {
        (None, _) => format!("beyond the grid (> {})", v(l.grid_max_abs)),
        (Some(x), true) => format!("at or below the smallest grid value ({})", v(x)),
        (Some(x), false) => format!(
            "{} [{}, {}]",
            v(x),
            l.limit_conservative.map_or("?".into(), |c| format!("{c:.4}")),
            l.limit_optimistic.map_or("beyond grid".into(), |o| format!("{o:.4}"))
        ),
    }
}

/// The other axes of a slice as text (`speed_offset = -0.1, …`), one-valued axes left out.
pub fn fmt_slice(sweep: &Sweep, l: &GridLimit) -> String {
    l.fixed
        .iter()
        .filter(|(k, _)| sweep.axes.iter().any(|a| a.kind == *k && a.values.len() > 1))
        .map(|(k, v)| format!("{} = {}", k.name(), value_label(*k, *v)))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_interpolates_and_flags_the_edges() {
        let pts = [(0.0, 0.0), (0.04, 0.0), (0.08, 0.5), (0.12, 1.0)];
        let (l, below) = crossing(&pts, 0.05);
        assert!(!below);
        assert!((l.expect("crosses") - (0.04 + 0.1 * 0.04)).abs() < 1e-12);
        assert_eq!(crossing(&[(0.0, 0.2), (1.0, 0.5)], 0.05), (Some(0.0), true));
        assert_eq!(crossing(&[(0.0, 0.0), (1.0, 0.01)], 0.05), (None, false));
    }
}
