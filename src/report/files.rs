//! The report files of results folders (IO): `report.md`, `report.html`, `limits.json` and the
//! heatmaps of a finalised folder ([`write_report`], also run at the end of `sweep` and
//! `merge`), `compare.json` of two folders ([`compare_runs`]), and the trend pages over
//! several folders ([`trend_report`]). The CLI prints what they return.

use super::html::{report_html, worst_cells, ReportInputs, WorstCell};
use super::trend::{draw_charts, trend_html, trend_json};
use super::Figure;
use crate::comparison::{compare_failures, CellChange, GridMismatch};
use crate::drawing::DrawError;
use crate::error::{Classify, ErrorClass};
use crate::limits::{grid_limits, limits_json};
use crate::results::run_dir::{
    create_writable_dir, read_cells, read_manifest, write_atomic, write_json, TableData, MANIFEST,
};
use crate::results::ResultsError;
use crate::sweep::scenario_runs::ScenarioRunError;
use crate::sweep::{measure_unit, Sweep};
use crate::trend::{date_order, trend, Trend, TrendError, TrendRun};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Why a report, a comparison or a trend could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Reading the folder or writing its files (classified by [`ResultsError`]).
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// A picture (runtime).
    #[error(transparent)]
    Draw(#[from] DrawError),
    /// JSON that could not be encoded (runtime).
    #[error("{0}")]
    Encode(String),
    /// The scene of a worst cell's unit, to draw it (runtime: the folder was finalised).
    #[error("{0}")]
    WorstScene(ScenarioRunError),
    /// Two folders of different grids given to `compare` (bad input).
    #[error("comparing {old} with {new}: {mismatch}; compare runs of the same grid")]
    Grid {
        old: String,
        new: String,
        mismatch: GridMismatch,
    },
    /// A folder without a start time given to `trend` (bad input).
    #[error("{path}: field `started` missing (not a finished results folder?)")]
    NotStarted { path: String },
    /// Runs that cannot be followed as a trend (bad input).
    #[error(transparent)]
    Trend(#[from] TrendError),
}

impl Classify for ReportError {
    fn class(&self) -> ErrorClass {
        match self {
            ReportError::Results(e) => e.class(),
            ReportError::Draw(e) => e.class(),
            ReportError::Encode(_) | ReportError::WorstScene(_) => ErrorClass::Runtime,
            ReportError::Grid { .. } | ReportError::NotStarted { .. } => ErrorClass::BadInput,
            ReportError::Trend(e) => e.class(),
        }
    }
}

/// Worst cells shown in `report.html`, each with a picture of a failing episode.
const WORST_CELLS: usize = 3;
/// Replicates tried per worst cell to find a failing episode to draw.
const REPLICATES_TRIED: u64 = 4;

/// A file read back as bytes (a picture just drawn), a runtime failure if it cannot be.
fn read_back(path: &Path) -> Result<Vec<u8>, ReportError> {
    crate::drawing::io(std::fs::read(path), || format!("reading {}", path.display())).map_err(ReportError::from)
}

/// The worst cells with a replay command and a picture of the first failing replicate among the
/// first few (drawn into `dir/worst/`).
fn worst(dir: &Path, sweep: &Sweep, cells: &TableData) -> Result<Vec<WorstCell>, ReportError> {
    let mut out = Vec::new();
    for cell in worst_cells(cells, WORST_CELLS) {
        let first = cell as u64 * sweep.replicates;
        let mut chosen = (first, None);
        for unit in first..first + sweep.replicates.min(REPLICATES_TRIED) {
            let (result, Some(ep)) = measure_unit(sweep, unit, true) else {
                continue;
            };
            // An episode that ended before its first frame (no feasible path at the start)
            // has nothing to draw.
            if result.failure && !ep.records.is_empty() {
                let params = sweep.cell(cell as u64);
                let png = dir.join("worst").join(format!("unit-{unit}.png"));
                let title = format!(
                    "{} unit {unit} (cell {cell}): {} at t = {:.1} s",
                    sweep.scenes[params.scene].scene.name,
                    ep.outcome.name(),
                    ep.end_time
                );
                let unit_scene = crate::sweep::scenario_runs::unit_scene(sweep, &params, unit % sweep.replicates)
                    .map_err(ReportError::WorstScene)?;
                crate::render::episode_overview(&png, &ep, &unit_scene.road, sweep.mode, &title)?;
                chosen = (unit, Some(read_back(&png)?));
                break;
            }
        }
        out.push(WorstCell {
            cell,
            unit: chosen.0,
            replay_command: format!(
                "driftsweep replay {} --unit {} --render --out replay-{}",
                dir.display(),
                chosen.0,
                chosen.0
            ),
            picture: chosen.1,
        });
    }
    Ok(out)
}

fn optional_json(path: &Path) -> Option<serde_json::Value> {
    std::fs::read(path).ok().and_then(|b| serde_json::from_slice(&b).ok())
}

/// Draws the heatmaps, writes limits.json, report.md and report.html of a finalised results
/// folder; returns the heatmap figures.
pub fn write_report(dir: &Path) -> Result<Vec<Figure>, ReportError> {
    let (sweep, cells) = read_cells(dir)?;
    let manifest = read_manifest(dir)?;
    let figures = super::heatmaps(dir, &sweep, &cells)?;
    let limits = grid_limits(&sweep, &cells);
    write_json(&dir.join("limits.json"), &limits_json(&sweep, &limits))?;
    let md = super::report_markdown(&sweep, &manifest, &cells, &limits, &figures);
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    let worst = worst(dir, &sweep, &cells)?;
    let heatmaps = dir.join("heatmaps");
    let figure_svg = |stem: &str| std::fs::read(heatmaps.join(format!("{stem}.svg"))).ok();
    let (validate, compare) = (
        optional_json(&dir.join("validate.json")),
        optional_json(&dir.join("compare.json")),
    );
    let html = report_html(&ReportInputs {
        sweep: &sweep,
        manifest: &manifest,
        cells: &cells,
        limits: &limits,
        figures: &figures,
        figure_svg: &figure_svg,
        worst: &worst,
        validate: validate.as_ref(),
        compare: compare.as_ref(),
    });
    write_atomic(&dir.join("report.html"), html.as_bytes())?;
    Ok(figures)
}

/// What [`compare_runs`] found: every matched cell, and the path of `compare.json`.
pub struct Comparison {
    pub changes: Vec<CellChange>,
    pub json_path: PathBuf,
}

impl Comparison {
    /// The cells whose failure rate changed significantly.
    pub fn changed(&self) -> impl Iterator<Item = &CellChange> {
        self.changes.iter().filter(|c| c.significant)
    }
}

/// Compares the failure rates of two finalised folders cell by cell (Holm-corrected Fisher
/// exact tests at `alpha`) and writes `new/compare.json`.
pub fn compare_runs(old_dir: &Path, new_dir: &Path, alpha: f64) -> Result<Comparison, ReportError> {
    let (old_sweep, old) = read_cells(old_dir)?;
    let (new_sweep, new) = read_cells(new_dir)?;
    let changes =
        compare_failures(&old_sweep, &old, &new_sweep, &new, alpha).map_err(|mismatch| ReportError::Grid {
            old: old_dir.display().to_string(),
            new: new_dir.display().to_string(),
            mismatch,
        })?;
    let changed: Vec<serde_json::Value> = changes
        .iter()
        .filter(|c| c.significant)
        .map(|c| {
            let ((a, n1), (b, n2)) = (c.old, c.new);
            json!({
                "cell": c.old_cell, "new_cell": c.new_cell, "scene": c.scene,
                "axes": c.values.iter().map(|(k, v)| json!({"name": k.name(), "value": v})).collect::<Vec<_>>(),
                "old": [a, n1], "new": [b, n2], "p_value": c.p_value, "worse": c.worse(),
            })
        })
        .collect();
    let out = json!({"old": old_dir.display().to_string(), "new": new_dir.display().to_string(), "alpha": alpha, "correction": "holm", "matched_by": "scene and axis values", "cells": changes.len(), "changed": changed});
    let json_path = new_dir.join("compare.json");
    write_json(&json_path, &out)?;
    Ok(Comparison { changes, json_path })
}

/// The start time of a run: `started` of its manifest (or of its first run segment).
fn started(m: &serde_json::Value) -> Option<String> {
    m["started"]
        .as_str()
        .or_else(|| m["segments"][0]["started"].as_str())
        .map(str::to_string)
}

/// A finalised folder as a run of a trend.
pub fn read_trend_run(dir: &Path) -> Result<TrendRun, ReportError> {
    let (sweep, cells) = read_cells(dir)?;
    let m = read_manifest(dir)?;
    let started = started(&m).ok_or_else(|| ReportError::NotStarted {
        path: dir.join(MANIFEST).display().to_string(),
    })?;
    Ok(TrendRun {
        label: dir.display().to_string(),
        started,
        commit: m["git_commit"].as_str().unwrap_or("unknown").to_string(),
        sweep,
        cells,
    })
}

/// What [`trend_report`] wrote: the trend and the number of charts.
pub struct TrendReport {
    pub trend: Trend,
    pub charts: usize,
}

/// Follows the stability limits over the folders `dirs` (in date order), testing each run
/// against the last unflagged one at `alpha`, and writes `trend.html`, `trend.json` and the
/// charts into `out`. `cells` are extra cells to follow.
pub fn trend_report(dirs: &[PathBuf], out: &Path, alpha: f64, cells: &[usize]) -> Result<TrendReport, ReportError> {
    let mut runs = dirs.iter().map(|d| read_trend_run(d)).collect::<Result<Vec<_>, _>>()?;
    date_order(&mut runs);
    let t = trend(&runs, alpha, cells)?;
    create_writable_dir(out)?;
    let charts = draw_charts(out, &t)?;
    let with_bytes = charts
        .into_iter()
        .map(|(c, svg)| read_back(&svg).map(|b| (c, b)))
        .collect::<Result<Vec<_>, _>>()?;
    write_json(&out.join("trend.json"), &trend_json(&t))?;
    write_atomic(&out.join("trend.html"), trend_html(&t, &with_bytes).as_bytes())?;
    Ok(TrendReport {
        trend: t,
        charts: with_bytes.len(),
    })
}
