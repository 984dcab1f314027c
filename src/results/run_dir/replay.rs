//! Replaying one unit of a results folder (`driftsweep replay`): the sweep rebuilt from the
//! manifest alone, the unit measured by the runner's own [`measure_unit`], and its trace,
//! summary, row (and a drawn scenario's scene file) written, with the row compared to the
//! stored one.

use super::chunks::{create_writable_dir, write_atomic, write_json};
use super::readers::{episode_line, sweep_from_manifest};
use super::schema::{episode_row, episode_schema};
use crate::episode::Episode;
use crate::metrics::EpisodeMetrics;
use crate::results::table::row_csv;
use crate::results::{summary_json, trace_csv, ResultsError};
use crate::road::Road;
use crate::sweep::scenario_runs::unit_scene;
use crate::sweep::{measure_unit, Sweep};
use serde_json::json;
use std::path::Path;

/// How the replayed row compares with the stored one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredRow {
    Identical,
    Different,
    /// No `episodes.csv` (a shard or an unfinished folder), or no row of the unit in it.
    Missing,
}

/// A replayed unit and what was written.
pub struct Replayed {
    pub sweep: Sweep,
    pub cell: u64,
    pub replicate: u64,
    pub scene_name: String,
    pub episode: Episode,
    pub metrics: EpisodeMetrics,
    /// The unit's road (to draw the episode).
    pub road: Road,
    /// `scene.json` was written (the unit's scenario was drawn from a family).
    pub wrote_scene_json: bool,
    pub stored: StoredRow,
}

/// Reruns unit `unit` of the results folder `dir` and writes `trace.csv`, `summary.json`,
/// `row.csv` (and `scene.json` for a drawn scenario) into `out`. `collect_candidates` keeps
/// every candidate of every frame (for pictures; the selected paths are the same).
pub fn replay_unit(dir: &Path, unit: u64, out: &Path, collect_candidates: bool) -> Result<Replayed, ResultsError> {
    let (sweep, _) = sweep_from_manifest(dir)?;
    if unit >= sweep.units() {
        return Err(ResultsError::UnitOutOfRange {
            units: sweep.units(),
            unit,
        });
    }
    create_writable_dir(out)?;
    let (cell, replicate) = sweep.unit(unit);
    let params = sweep.cell(cell);
    let scene = unit_scene(&sweep, &params, replicate).map_err(|e| ResultsError::Unit {
        unit,
        message: e.to_string(),
    })?;
    let (result, episode) = measure_unit(&sweep, unit, collect_candidates);
    let Some(ep) = episode else {
        let message = result.error.unwrap_or_default();
        return Err(ResultsError::Unit { unit, message });
    };
    let row = row_csv(&episode_row(&sweep, &result));
    // A drawn scenario is written as the scene file it is (`run --scene` reproduces the unit).
    if let Some(g) = &scene.generated {
        let text = serde_json::to_string(&g.file).map_err(|e| ResultsError::Encode(format!("scene.json: {e}")))?;
        write_atomic(&out.join("scene.json"), text.as_bytes())?;
    }
    write_atomic(&out.join("trace.csv"), trace_csv(&ep).as_bytes())?;
    let header = episode_schema(&sweep).header();
    write_atomic(&out.join("row.csv"), format!("{header}\n{row}\n").as_bytes())?;
    let settings = json!({
        "sweep": sweep.name, "unit": unit, "cell": cell, "replicate": replicate,
        "scene": scene.scene.name, "profile": sweep.profile.to_json(),
        "axes": sweep.axes.iter().zip(&params.values).map(|(a, v)| json!({"name": a.kind.name(), "value": v})).collect::<Vec<_>>(),
        "master_seed": sweep.master_seed,
    });
    write_json(
        &out.join("summary.json"),
        &summary_json(&ep, &result.metrics, &sweep.failure, settings),
    )?;
    let stored = match episode_line(dir, unit).ok().flatten() {
        Some(s) if s == row => StoredRow::Identical,
        Some(_) => StoredRow::Different,
        None => StoredRow::Missing,
    };
    let (scene_name, road, wrote_scene_json) = (
        scene.scene.name.clone(),
        scene.road.into_owned(),
        scene.generated.is_some(),
    );
    Ok(Replayed {
        sweep,
        cell,
        replicate,
        scene_name,
        episode: ep,
        metrics: result.metrics,
        road,
        wrote_scene_json,
        stored,
    })
}
