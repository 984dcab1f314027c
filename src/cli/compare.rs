//! `driftsweep compare`: the nightly regression check between two results folders
//! (Holm-corrected Fisher exact tests per cell, cells matched by their defining values in
//! `driftsweep::comparison`; runs of different grids are bad input).

use super::{bad, classified, Failure};
use anyhow::anyhow;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The earlier results folder.
    old: PathBuf,
    /// The later results folder (same sweep grid: scenes, axis values, profile, estimator,
    /// mode, frame limit and statistics settings; seeds and replicates may differ).
    new: PathBuf,
    /// Family-wise false-alarm rate (Holm-corrected Fisher exact tests).
    #[arg(long, default_value_t = 0.05)]
    alpha: f64,
}

pub fn compare(args: CompareArgs) -> Result<(), Failure> {
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return Err(bad(anyhow!("--alpha: must be in (0, 1), got {}", args.alpha)));
    }
    let c = driftsweep::report::compare_runs(&args.old, &args.new, args.alpha).map_err(classified)?;
    for c in c.changed() {
        let label: Vec<String> = c.values.iter().map(|(k, v)| format!("{}={v}", k.name())).collect();
        let ((a, n1), (b, n2)) = (c.old, c.new);
        crate::outln!(
            "cell {} ({}, {}): failure rate {:.3} ({a}/{n1}) -> {:.3} ({b}/{n2}), Fisher p = {:.2e}",
            c.old_cell,
            c.scene,
            label.join(", "),
            a as f64 / n1.max(1) as f64,
            b as f64 / n2.max(1) as f64,
            c.p_value
        );
    }
    let changed = c.changed().count();
    if changed == 0 {
        crate::outln!(
            "no cell's failure rate changed significantly ({} cells, Holm-corrected Fisher exact tests at α = {})",
            c.changes.len(),
            args.alpha
        );
        Ok(())
    } else {
        crate::outln!(
            "{changed} of {} cells changed significantly (Holm-corrected at α = {}); wrote {}",
            c.changes.len(),
            args.alpha,
            c.json_path.display()
        );
        Err(Failure::Verdict(1))
    }
}
