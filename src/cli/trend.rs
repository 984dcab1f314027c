//! `driftsweep trend DIR... [--out DIR]`: stability limits over nightly results folders, in
//! date order from their manifests (`driftsweep::trend`); exit 1 when the latest run moved a
//! limit significantly.

use super::sweep::write_json;
use super::{bad, runtime, write_atomic, Failure};
use anyhow::anyhow;
use driftsweep::report::trend::{draw_charts, trend_html, trend_json};
use driftsweep::results::run_dir::{read_cells, read_manifest};
use driftsweep::trend::{date_order, trend, TrendRun};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct TrendArgs {
    /// Results folders of one grid (any order: they are sorted by the `started` time of their
    /// manifests; runs that started at the same time keep the order given).
    #[arg(value_name = "DIR", required = true)]
    dirs: Vec<PathBuf>,
    /// Where to write trend.html, trend.json and the charts (PNG and SVG).
    #[arg(long, value_name = "DIR", default_value = "results/trend")]
    out: PathBuf,
    /// Family-wise false-alarm rate of each run's comparison (Holm-corrected Fisher exact tests).
    #[arg(long, default_value_t = 0.05)]
    alpha: f64,
    /// Also follow the failure rate of this cell (its index in cells.csv of the earliest run);
    /// repeatable. Each scene's headline cell (every axis at its smallest |value|) and every
    /// significantly changed cell are followed.
    #[arg(long, value_name = "N")]
    cell: Vec<usize>,
}

/// The start time of a run: `started` of its manifest (or of its first run segment).
fn started(m: &serde_json::Value) -> Option<String> {
    m["started"]
        .as_str()
        .or_else(|| m["segments"][0]["started"].as_str())
        .map(str::to_string)
}

fn read_run(dir: &Path) -> Result<TrendRun, Failure> {
    let (sweep, cells) = read_cells(dir).map_err(|e| bad(anyhow!(e)))?;
    let m = read_manifest(dir).map_err(|e| bad(anyhow!(e)))?;
    let started = started(&m).ok_or_else(|| {
        bad(anyhow!(
            "{}: field `started` missing (not a finished results folder?)",
            dir.join("manifest.json").display()
        ))
    })?;
    Ok(TrendRun {
        label: dir.display().to_string(),
        started,
        commit: m["git_commit"].as_str().unwrap_or("unknown").to_string(),
        sweep,
        cells,
    })
}

pub fn run_trend(args: TrendArgs) -> Result<(), Failure> {
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return Err(bad(anyhow!("--alpha: must be in (0, 1), got {}", args.alpha)));
    }
    let mut runs = args.dirs.iter().map(|d| read_run(d)).collect::<Result<Vec<_>, _>>()?;
    date_order(&mut runs);
    let t = trend(&runs, args.alpha, &args.cell).map_err(|e| bad(anyhow!(e)))?;
    super::prepare_out_dir(&args.out)?;
    let charts = draw_charts(&args.out, &t).map_err(|e| runtime(anyhow!(e)))?;
    let with_bytes = charts
        .into_iter()
        .map(|(c, svg)| {
            std::fs::read(&svg)
                .map(|b| (c, b))
                .map_err(|e| runtime(anyhow!("reading {}: {e}", svg.display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    write_json(&args.out.join("trend.json"), &trend_json(&t))?;
    write_atomic(&args.out.join("trend.html"), trend_html(&t, &with_bytes).as_bytes()).map_err(Failure::Runtime)?;
    for (k, r) in t.runs.iter().enumerate() {
        let status = match (r.baseline, r.flagged) {
            (None, _) => "first run".to_string(),
            (Some(b), false) => format!("no limit moved (against run {b})"),
            (Some(b), true) => format!(
                "MOVED {} limit(s) (against run {b}; {} cells changed significantly)",
                r.moved_limits.len(),
                r.changed.len()
            ),
        };
        crate::outln!(
            "run {k}: {} (started {}, commit {}): {status}",
            r.label,
            r.started,
            r.commit
        );
    }
    crate::outln!(
        "wrote {}/trend.html, trend.json and {} charts (PNG and SVG)",
        args.out.display(),
        with_bytes.len()
    );
    if t.latest_flagged() {
        crate::outln!("the latest run moved a stability limit significantly");
        return Err(Failure::Verdict(1));
    }
    Ok(())
}
