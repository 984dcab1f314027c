//! Stability limits night over night (issue 14, `driftsweep trend`): runs of one grid in date
//! order, the grid limits of every run (aligned cell by cell with `comparison::match_cells`),
//! the failure rates of chosen cells, and which runs moved a limit significantly.
//!
//! Each run is compared with its baseline — the latest earlier run that was not itself flagged —
//! by the same tests as `compare`: a Fisher exact test per cell, Holm-corrected over all cells.
//! A limit moved in a run when a significantly changed cell lies on the limit's line and the
//! limit estimate (or its place off the grid) differs from the baseline's. A run is flagged when
//! it moved any limit. One bad night thus flags that night only; a lasting regression flags every
//! night after it, because the baseline stays the last good night.

use crate::comparison::{compare_failures, match_cells, CellChange, GridMismatch};
use crate::limits::{grid_limits, GridLimit};
use crate::results::run_dir::TableData;
use crate::stats::clopper_pearson;
use crate::sweep::Sweep;

/// One run of a trend, as read from its results folder.
#[derive(Debug, Clone)]
pub struct TrendRun {
    /// How the run was named on the command line (its folder).
    pub label: String,
    /// The manifest's `started` time (RFC 3339, UTC).
    pub started: String,
    /// The manifest's `git_commit`.
    pub commit: String,
    pub sweep: Sweep,
    pub cells: TableData,
}

/// Why a trend cannot be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrendError {
    #[error("no runs given")]
    Empty,
    #[error("{run} against {first}: {mismatch}")]
    Grid {
        run: String,
        first: String,
        mismatch: GridMismatch,
    },
    #[error("--cell {cell}: the grid has cells 0 to {last}")]
    Cell { cell: usize, last: usize },
}

impl crate::error::Classify for TrendError {
    /// No runs, runs of different grids, or a `--cell` outside the grid: bad input.
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// What a run did relative to its baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub label: String,
    pub started: String,
    pub commit: String,
    /// Index (in date order) of the run it was compared with; None for the first run.
    pub baseline: Option<usize>,
    /// The significantly changed cells (Holm-corrected), in the first run's cell numbering.
    pub changed: Vec<CellChange>,
    /// Indices into `Trend::limits` of the limits this run moved.
    pub moved_limits: Vec<usize>,
    pub flagged: bool,
}

/// One limit (scene, axis, slice) over the runs.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitSeries {
    /// The limit in each run, in date order.
    pub per_run: Vec<GridLimit>,
}

/// The failure rate of one cell over the runs.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSeries {
    /// Cell index in the first run's numbering.
    pub cell: usize,
    pub scene: String,
    pub description: String,
    /// (failures, episodes) per run.
    pub counts: Vec<(u64, u64)>,
    /// Clopper–Pearson interval of each run's rate, at the sweep's confidence.
    pub interval: Vec<(f64, f64)>,
}

/// The whole trend.
#[derive(Debug, Clone)]
pub struct Trend {
    /// Runs in date order.
    pub runs: Vec<RunResult>,
    pub limits: Vec<LimitSeries>,
    pub cells: Vec<CellSeries>,
    pub alpha: f64,
}

impl Trend {
    /// The latest run moved a limit significantly (the nightly job fails on it).
    pub fn latest_flagged(&self) -> bool {
        self.runs.last().is_some_and(|r| r.flagged)
    }
}

/// Sorts runs by their `started` time; runs that started at the same time keep their order.
pub fn date_order(runs: &mut [TrendRun]) {
    runs.sort_by(|a, b| a.started.cmp(&b.started));
}

/// The table of `run` with its rows in the cell order of `first`.
fn aligned(first: &TrendRun, run: &TrendRun) -> Result<TableData, TrendError> {
    let map = match_cells(&first.sweep, &first.cells, &run.sweep, &run.cells).map_err(|mismatch| TrendError::Grid {
        run: run.label.clone(),
        first: first.label.clone(),
        mismatch,
    })?;
    Ok(TableData {
        schema: run.cells.schema.clone(),
        rows: map.iter().map(|&j| run.cells.rows[j].clone()).collect(),
    })
}

fn same_limit(a: &GridLimit, b: &GridLimit) -> bool {
    a.limit.map(f64::to_bits) == b.limit.map(f64::to_bits) && a.below_grid == b.below_grid
}

/// The trend of `runs` (already in date order; see [`date_order`]) at family-wise `alpha` per
/// comparison. `chosen` cells (first run's numbering) are followed besides the default ones:
/// each scene's headline cell (every axis at its smallest |value|) and every cell that changed
/// significantly in some run.
pub fn trend(runs: &[TrendRun], alpha: f64, chosen: &[usize]) -> Result<Trend, TrendError> {
    let first = runs.first().ok_or(TrendError::Empty)?;
    let sweep = &first.sweep;
    let tables = runs.iter().map(|r| aligned(first, r)).collect::<Result<Vec<_>, _>>()?;
    let per_run_limits: Vec<Vec<GridLimit>> = tables.iter().map(|t| grid_limits(sweep, t)).collect();
    let limits: Vec<LimitSeries> = (0..per_run_limits[0].len())
        .map(|i| LimitSeries {
            per_run: per_run_limits.iter().map(|l| l[i].clone()).collect(),
        })
        .collect();
    let mut results: Vec<RunResult> = Vec::new();
    let mut baseline = 0usize;
    for (k, run) in runs.iter().enumerate() {
        let mut r = RunResult {
            label: run.label.clone(),
            started: run.started.clone(),
            commit: run.commit.clone(),
            baseline: (k > 0).then_some(baseline),
            changed: Vec::new(),
            moved_limits: Vec::new(),
            flagged: false,
        };
        if k > 0 {
            let changes = compare_failures(sweep, &tables[baseline], sweep, &tables[k], alpha).map_err(|mismatch| {
                TrendError::Grid {
                    run: run.label.clone(),
                    first: first.label.clone(),
                    mismatch,
                }
            })?;
            r.changed = changes.into_iter().filter(|c| c.significant).collect();
            let changed: Vec<usize> = r.changed.iter().map(|c| c.old_cell).collect();
            r.moved_limits = (0..limits.len())
                .filter(|&i| {
                    let (b, now) = (&limits[i].per_run[baseline], &limits[i].per_run[k]);
                    b.cells.iter().any(|c| changed.contains(c)) && !same_limit(b, now)
                })
                .collect();
            r.flagged = !r.moved_limits.is_empty();
            if !r.flagged {
                baseline = k;
            }
        }
        results.push(r);
    }
    let last = first.cells.rows.len().saturating_sub(1);
    if let Some(&cell) = chosen.iter().find(|&&c| c > last) {
        return Err(TrendError::Cell { cell, last });
    }
    let best = crate::limits::headline_indices(sweep);
    let mut followed: Vec<usize> = (0..sweep.scenes.len())
        .map(|s| crate::limits::cell_index(sweep, s, &best))
        .collect();
    followed.extend(chosen.iter().copied());
    followed.extend(results.iter().flat_map(|r| r.changed.iter().map(|c| c.old_cell)));
    let mut seen = std::collections::BTreeSet::new();
    followed.retain(|c| seen.insert(*c));
    let cells = followed
        .into_iter()
        .map(|c| {
            let params = sweep.cell(c as u64);
            let counts: Vec<(u64, u64)> = tables.iter().map(|t| crate::comparison::failure_counts(t, c)).collect();
            CellSeries {
                cell: c,
                scene: sweep.scenes[params.scene].scene.name.clone(),
                description: sweep
                    .axes
                    .iter()
                    .zip(&params.values)
                    .filter(|(a, _)| a.values.len() > 1)
                    .map(|(a, v)| format!("{}={}", a.kind.name(), crate::limits::value_label(a.kind, *v)))
                    .collect::<Vec<_>>()
                    .join(", "),
                interval: counts
                    .iter()
                    .map(|&(f, n)| {
                        let i = clopper_pearson(f, n, sweep.stats.alpha);
                        (i.lo, i.hi)
                    })
                    .collect(),
                counts,
            }
        })
        .collect();
    Ok(Trend {
        runs: results,
        limits,
        cells,
        alpha,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(started: &str, label: &str) -> TrendRun {
        let resolver = |p: &str| {
            std::fs::read_to_string(format!("{}/sweeps/{p}", env!("CARGO_MANIFEST_DIR"))).map_err(|e| e.to_string())
        };
        let sweep = Sweep::from_toml(
            "name = \"t\"\nscenes = [\"scenes/two_lanes.json\"]\nreplicates = 2\n",
            "t.toml",
            &resolver,
        )
        .expect("valid");
        TrendRun {
            label: label.into(),
            started: started.into(),
            commit: "c".into(),
            sweep,
            cells: TableData {
                schema: Default::default(),
                rows: vec![vec![]],
            },
        }
    }

    #[test]
    fn runs_sort_by_start_time_and_ties_keep_their_order() {
        let mut runs = vec![
            run("2026-12-03T01:00:00Z", "c"),
            run("2026-12-01T01:00:00Z", "a"),
            run("2026-12-03T01:00:00Z", "d"),
            run("2026-12-02T01:00:00Z", "b"),
        ];
        date_order(&mut runs);
        let labels: Vec<&str> = runs.iter().map(|r| r.label.as_str()).collect();
        assert_eq!(labels, ["a", "b", "c", "d"]);
    }
}
