//! `driftsweep report`: the heatmaps, `limits.json`, `report.md` and `report.html` of a
//! finalised results folder (`driftsweep::report::write_report`, also run at the end of `sweep`
//! and `merge`).

use super::{classified, Failure};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A finalised results folder.
    #[arg(value_name = "DIR")]
    dir: PathBuf,
}

pub fn report(args: ReportArgs) -> Result<(), Failure> {
    let figures = driftsweep::report::write_report(&args.dir).map_err(classified)?;
    crate::outln!(
        "wrote {} heatmaps (PNG and SVG) to {}, limits.json, report.md and report.html",
        figures.len(),
        args.dir.join("heatmaps").display()
    );
    Ok(())
}
