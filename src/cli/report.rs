//! `driftsweep report` and the reports written at the end of `sweep` and `merge`: heatmaps as
//! small multiples, `limits.json` (every slice), `report.md` and the self-contained
//! `report.html` with pictures of a failing episode of the worst cells.

use super::sweep::write_json;
use super::{bad, runtime, write_atomic, Failure};
use anyhow::anyhow;
use driftsweep::report::html::{report_html, worst_cells, ReportInputs, WorstCell};
use driftsweep::report::Figure;
use driftsweep::results::run_dir::{read_cells, read_manifest};
use driftsweep::sweep::{measure_unit, Sweep};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A finalised results folder.
    #[arg(value_name = "DIR")]
    dir: PathBuf,
}

/// Worst cells shown in `report.html`, each with a picture of a failing episode.
const WORST_CELLS: usize = 3;
/// Replicates tried per worst cell to find a failing episode to draw.
const REPLICATES_TRIED: u64 = 4;

/// The worst cells with a replay command and a picture of the first failing replicate among the
/// first few (drawn into `dir/worst/`).
fn worst(
    dir: &Path,
    sweep: &Sweep,
    cells: &driftsweep::results::run_dir::TableData,
) -> Result<Vec<WorstCell>, Failure> {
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
                let unit_scene = driftsweep::scenario_runs::unit_scene(sweep, &params, unit % sweep.replicates)
                    .map_err(|e| runtime(anyhow!(e)))?;
                driftsweep::render::episode_overview(&png, &ep, &unit_scene.road, sweep.mode, &title)
                    .map_err(|e| runtime(anyhow!(e)))?;
                let bytes = std::fs::read(&png).map_err(|e| runtime(anyhow!("reading {}: {e}", png.display())))?;
                chosen = (unit, Some(bytes));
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
/// folder.
pub fn write_report(dir: &Path) -> Result<Vec<Figure>, Failure> {
    let (sweep, cells) = read_cells(dir).map_err(|e| bad(anyhow!(e)))?;
    let manifest = read_manifest(dir).map_err(|e| bad(anyhow!(e)))?;
    let figures = driftsweep::report::heatmaps(dir, &sweep, &cells).map_err(|e| runtime(anyhow!(e)))?;
    let limits = driftsweep::report::grid_limits(&sweep, &cells);
    write_json(
        &dir.join("limits.json"),
        &driftsweep::report::limits_json(&sweep, &limits),
    )?;
    let md = driftsweep::report::report_markdown(&sweep, &manifest, &cells, &limits, &figures);
    write_atomic(&dir.join("report.md"), md.as_bytes()).map_err(Failure::Runtime)?;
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
    write_atomic(&dir.join("report.html"), html.as_bytes()).map_err(Failure::Runtime)?;
    Ok(figures)
}

pub fn report(args: ReportArgs) -> Result<(), Failure> {
    let figures = write_report(&args.dir)?;
    crate::outln!(
        "wrote {} heatmaps (PNG and SVG) to {}, limits.json, report.md and report.html",
        figures.len(),
        args.dir.join("heatmaps").display()
    );
    Ok(())
}
