//! `driftsweep trend DIR... [--out DIR]`: stability limits over nightly results folders, in
//! date order from their manifests (`driftsweep::trend`); exit 1 when the latest run moved a
//! limit significantly.

use super::{bad, classified, Failure};
use anyhow::anyhow;
use driftsweep::report::trend_report;
use std::path::PathBuf;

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

pub fn run_trend(args: TrendArgs) -> Result<(), Failure> {
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return Err(bad(anyhow!("--alpha: must be in (0, 1), got {}", args.alpha)));
    }
    let report = trend_report(&args.dirs, &args.out, args.alpha, &args.cell).map_err(classified)?;
    let t = &report.trend;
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
        report.charts
    );
    if t.latest_flagged() {
        crate::outln!("the latest run moved a stability limit significantly");
        return Err(Failure::Verdict(1));
    }
    Ok(())
}
