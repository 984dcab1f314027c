//! Comparing runs of one grid (issue 10 item 5): the cells of two results folders are matched by
//! what defines them — the scene (name and content), every sensor parameter of the cell (an axis
//! a sweep does not list is 0), and the rest of the sweep that shapes an episode (profile,
//! estimator, planning mode, frame limit, statistics settings) — never by their position in the
//! table. Runs that are not the same grid are refused with a [`GridMismatch`] that says what
//! differs. The master seed and the replicate count do not define a cell: reseeded runs and
//! runs with more replicates compare.
//!
//! Then each matched cell's failure count is tested with Fisher's exact test and the family of
//! cells with Holm's step-down correction (`compare`, `trend`).

use crate::results::run_dir::TableData;
use crate::stats::{fisher_exact, holm};
use crate::sweep::{AxisKind, Sweep};
use std::collections::BTreeMap;

/// Why two runs are not the same grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridMismatch {
    /// A sweep setting that defines every cell differs.
    #[error("not the same grid: {setting} differs ({old} vs {new})")]
    Setting { setting: String, old: String, new: String },
    /// An axis (sensor parameter) has different values.
    #[error("not the same grid: axis {axis} has values {old:?} vs {new:?}")]
    Axis {
        axis: &'static str,
        old: Vec<f64>,
        new: Vec<f64>,
    },
    /// The cell table does not hold one row per cell of the sweep.
    #[error("cells.csv has {rows} rows but the sweep has {cells} cells")]
    Table { rows: usize, cells: u64 },
    /// Two cells of one run share their defining values (duplicate axis values).
    #[error("two cells of one run have the same scene and axis values (cell {cell})")]
    Duplicate { cell: u64 },
}

impl crate::error::Classify for GridMismatch {
    /// Runs of different grids were given to compare: bad input.
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// What defines a cell: scene name and the bit patterns of all eight sensor parameters (absent
/// axes are 0; −0 is 0).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct CellKey {
    scene: String,
    parameters: [u64; 8],
}

fn canonical_bits(v: f64) -> u64 {
    if v == 0.0 {
        0.0f64.to_bits()
    } else {
        v.to_bits()
    }
}

fn cell_key(sweep: &Sweep, cell: u64) -> CellKey {
    let params = sweep.cell(cell);
    let mut parameters = [canonical_bits(0.0); 8];
    for (axis, &v) in sweep.axes.iter().zip(&params.values) {
        if let Some(k) = AxisKind::ALL.iter().position(|&a| a == axis.kind) {
            parameters[k] = canonical_bits(v);
        }
    }
    CellKey {
        scene: sweep.scenes[params.scene].scene.name.clone(),
        parameters,
    }
}

/// The sorted values of axis `kind` in `sweep` ([0] when the sweep does not list it).
fn axis_values(sweep: &Sweep, kind: AxisKind) -> Vec<f64> {
    let mut v = sweep
        .axes
        .iter()
        .find(|a| a.kind == kind)
        .map_or_else(|| vec![0.0], |a| a.values.clone());
    v.sort_by(f64::total_cmp);
    v
}

fn check_settings(old: &Sweep, new: &Sweep) -> Result<(), GridMismatch> {
    let differs = |setting: &str, a: String, b: String| -> Result<(), GridMismatch> {
        if a == b {
            Ok(())
        } else {
            Err(GridMismatch::Setting {
                setting: setting.to_string(),
                old: a,
                new: b,
            })
        }
    };
    let names = |s: &Sweep| {
        let mut n: Vec<String> = s.scenes.iter().map(|x| x.scene.name.clone()).collect();
        n.sort();
        n.join(", ")
    };
    differs("the scene list", names(old), names(new))?;
    for a in &old.scenes {
        if let Some(b) = new.scenes.iter().find(|b| b.scene.name == a.scene.name) {
            if a.scene != b.scene {
                return Err(GridMismatch::Setting {
                    setting: format!("scene {}", a.scene.name),
                    old: format!("the scene of {}", a.path),
                    new: format!("a different scene of {}", b.path),
                });
            }
        }
    }
    if old.profile.to_toml() != new.profile.to_toml() {
        return Err(GridMismatch::Setting {
            setting: "the planner profile".into(),
            old: old.profile.name.clone(),
            new: format!("{} (other switches or hyperparameters)", new.profile.name),
        });
    }
    differs(
        "the estimator",
        old.estimator.name().into(),
        new.estimator.name().into(),
    )?;
    differs("the planning mode", old.mode.name().into(), new.mode.name().into())?;
    differs("frame_limit", old.frame_limit.to_string(), new.frame_limit.to_string())?;
    differs(
        "the statistics settings",
        format!("{:?}", old.stats),
        format!("{:?}", new.stats),
    )?;
    for kind in AxisKind::ALL {
        let (a, b) = (axis_values(old, kind), axis_values(new, kind));
        if a != b {
            return Err(GridMismatch::Axis {
                axis: kind.name(),
                old: a,
                new: b,
            });
        }
    }
    Ok(())
}

/// Matches the cells of two runs by their defining values: `result[c]` is the cell (row) of
/// `new` that is cell `c` of `old`. Refuses runs that are not the same grid.
pub fn match_cells(
    old: &Sweep,
    old_cells: &TableData,
    new: &Sweep,
    new_cells: &TableData,
) -> Result<Vec<usize>, GridMismatch> {
    for (s, t) in [(old, old_cells), (new, new_cells)] {
        if t.rows.len() as u64 != s.cells() {
            return Err(GridMismatch::Table {
                rows: t.rows.len(),
                cells: s.cells(),
            });
        }
    }
    check_settings(old, new)?;
    let mut by_key: BTreeMap<CellKey, usize> = BTreeMap::new();
    for c in 0..new.cells() {
        if by_key.insert(cell_key(new, c), c as usize).is_some() {
            return Err(GridMismatch::Duplicate { cell: c });
        }
    }
    let mut matched = Vec::with_capacity(old_cells.rows.len());
    let mut seen = vec![false; new_cells.rows.len()];
    for c in 0..old.cells() {
        let j = by_key
            .get(&cell_key(old, c))
            .copied()
            .ok_or(GridMismatch::Duplicate { cell: c })?;
        if std::mem::replace(&mut seen[j], true) {
            return Err(GridMismatch::Duplicate { cell: c });
        }
        matched.push(j);
    }
    Ok(matched)
}

/// Failures (every outcome for which `Outcome::is_failure` holds) and episodes without error of
/// row `i`. A count column a table lacks counts 0.
pub fn failure_counts(cells: &TableData, i: usize) -> (u64, u64) {
    // `n_failure` counts under the run's own `[failure]` rule; runs from before that column
    // existed are counted by outcome under the default rule.
    let counted = cells.f64(i, "n_failure");
    let f: f64 = if counted.is_finite() {
        counted
    } else {
        let rule = crate::failure::FailureRule::default();
        crate::episode::Outcome::ALL
            .iter()
            .filter(|o| o.is_failure(&rule))
            .map(|o| cells.f64(i, &format!("n_{}", o.name())))
            .filter(|v| v.is_finite())
            .sum()
    };
    let n = cells.f64(i, "n") - cells.f64(i, "n_error");
    (f.max(0.0) as u64, n.max(0.0) as u64)
}

/// One matched cell of a comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct CellChange {
    /// Cell index (row) in the old and in the new run.
    pub old_cell: usize,
    pub new_cell: usize,
    pub scene: String,
    /// The cell's axis values, in the old sweep's axis order.
    pub values: Vec<(AxisKind, f64)>,
    /// (failures, episodes) in the old and the new run.
    pub old: (u64, u64),
    pub new: (u64, u64),
    /// Two-sided Fisher exact p-value.
    pub p_value: f64,
    /// Significant after Holm's correction over all cells.
    pub significant: bool,
}

impl CellChange {
    /// True when the failure rate went up.
    pub fn worse(&self) -> bool {
        let rate = |(f, n): (u64, u64)| f as f64 / n.max(1) as f64;
        rate(self.new) > rate(self.old)
    }
}

/// Compares the failure rates of every cell of two runs of one grid (cells matched by
/// [`match_cells`]): Fisher exact tests, Holm-corrected at family-wise `alpha`. The result is in
/// the old run's cell order.
pub fn compare_failures(
    old: &Sweep,
    old_cells: &TableData,
    new: &Sweep,
    new_cells: &TableData,
    alpha: f64,
) -> Result<Vec<CellChange>, GridMismatch> {
    let matched = match_cells(old, old_cells, new, new_cells)?;
    let mut changes: Vec<CellChange> = matched
        .iter()
        .enumerate()
        .map(|(c, &j)| {
            let (a, n1) = failure_counts(old_cells, c);
            let (b, n2) = failure_counts(new_cells, j);
            let params = old.cell(c as u64);
            CellChange {
                old_cell: c,
                new_cell: j,
                scene: old.scenes[params.scene].scene.name.clone(),
                values: old.axes.iter().map(|a| a.kind).zip(params.values).collect(),
                old: (a, n1),
                new: (b, n2),
                p_value: fisher_exact(a, n1, b, n2),
                significant: false,
            }
        })
        .collect();
    let p: Vec<f64> = changes.iter().map(|c| c.p_value).collect();
    for (c, sig) in changes.iter_mut().zip(holm(&p, alpha)) {
        c.significant = sig;
    }
    Ok(changes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::table::Value;

    fn resolver(path: &str) -> Result<String, std::io::Error> {
        std::fs::read_to_string(format!("{}/sweeps/{path}", env!("CARGO_MANIFEST_DIR")))
    }

    fn sweep(axes: &str) -> Sweep {
        let text = format!("name = \"t\"\nscenes = [\"scenes/two_lanes.json\"]\nreplicates = 2\n[axes]\n{axes}\n");
        Sweep::from_toml(&text, "t.toml", &resolver).expect("valid")
    }

    /// A cells table with only the failure columns: row c has `fail(c)` collisions of 10.
    fn table(s: &Sweep, fail: impl Fn(u64) -> u64) -> TableData {
        let mut schema = crate::results::table::Schema::default();
        use crate::results::table::Kind;
        for c in ["n", "n_collision", "n_off_road", "n_planner_starved", "n_error"] {
            schema.push(c, Kind::U64);
        }
        let rows = (0..s.cells())
            .map(|c| {
                vec![
                    Value::U64(10),
                    Value::U64(fail(c)),
                    Value::U64(0),
                    Value::U64(0),
                    Value::U64(0),
                ]
            })
            .collect();
        TableData { schema, rows }
    }

    #[test]
    fn cells_match_by_values_whatever_the_axis_order() {
        let a = sweep("speed_offset = [-0.1, -0.5]\nyaw_rate_offset = [0.0, 0.04, 0.08]");
        let b = sweep("yaw_rate_offset = [0.08, 0.04, 0.0]\nspeed_offset = [-0.5, -0.1]");
        let m = match_cells(&a, &table(&a, |_| 0), &b, &table(&b, |_| 0)).expect("same grid");
        // Old cell 0 = (-0.1, 0.0): new axes (yaw, speed), yaw 0.0 is index 2, speed -0.1 index 1.
        assert_eq!(m[0], 2 * 2 + 1);
        for (c, &j) in m.iter().enumerate() {
            assert_eq!(cell_key(&a, c as u64), cell_key(&b, j as u64));
        }
    }

    #[test]
    fn different_grids_are_refused_with_what_differs() {
        let a = sweep("speed_offset = [-0.1, -0.5]\nyaw_rate_offset = [0.0, 0.04]");
        let b = sweep("speed_offset = [-0.1, -1.0]\nyaw_rate_offset = [0.0, 0.04]");
        let e = match_cells(&a, &table(&a, |_| 0), &b, &table(&b, |_| 0)).expect_err("different");
        assert!(e.to_string().contains("speed_offset"), "{e}");
        // A one-valued axis at a non-zero value is a different cell from an absent axis (0).
        let c = sweep("speed_offset = [-0.1, -0.5]\nyaw_rate_offset = [0.0, 0.04]\nspeed_sigma = [0.1]");
        let e = match_cells(&a, &table(&a, |_| 0), &c, &table(&c, |_| 0)).expect_err("different");
        assert!(e.to_string().contains("speed_sigma"), "{e}");
    }

    #[test]
    fn a_change_is_found_in_the_matched_cell_not_the_cell_at_the_same_position() {
        let a = sweep("yaw_rate_offset = [0.0, 0.04, 0.08]");
        let b = sweep("yaw_rate_offset = [0.08, 0.04, 0.0]");
        // Old: failures grow with the offset; new: the same rates, listed in reverse order.
        let old = table(&a, |c| [0, 5, 10][c as usize]);
        let new = table(&b, |c| [10, 5, 0][c as usize]);
        let changes = compare_failures(&a, &old, &b, &new, 0.05).expect("same grid");
        assert!(changes.iter().all(|c| !c.significant && c.old == c.new));
        // The new run fails everywhere at yaw 0 (its last row): only old cell 0 changed.
        let worse = table(&b, |c| [10, 5, 10][c as usize]);
        let changes = compare_failures(&a, &old, &b, &worse, 0.05).expect("same grid");
        assert_eq!(
            changes.iter().map(|c| c.significant).collect::<Vec<_>>(),
            [true, false, false]
        );
        assert!(changes[0].worse() && changes[0].new_cell == 2);
    }
}
