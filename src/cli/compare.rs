//! `driftsweep compare`: the nightly regression check between two results folders
//! (Holm-corrected Fisher exact tests per cell, cells matched by their defining values in
//! `driftsweep::comparison`; runs of different grids are bad input).

use super::sweep::write_json;
use super::{bad, Failure};
use anyhow::anyhow;
use driftsweep::comparison::compare_failures;
use driftsweep::results::run_dir::read_cells;
use serde_json::json;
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
    let (old_sweep, old) = read_cells(&args.old).map_err(|e| bad(anyhow!(e)))?;
    let (new_sweep, new) = read_cells(&args.new).map_err(|e| bad(anyhow!(e)))?;
    let changes = compare_failures(&old_sweep, &old, &new_sweep, &new, args.alpha).map_err(|e| {
        bad(anyhow!(
            "comparing {} with {}: {e}; compare runs of the same grid",
            args.old.display(),
            args.new.display()
        ))
    })?;
    let mut changed = Vec::new();
    for c in changes.iter().filter(|c| c.significant) {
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
        changed.push(json!({
            "cell": c.old_cell, "new_cell": c.new_cell, "scene": c.scene,
            "axes": c.values.iter().map(|(k, v)| json!({"name": k.name(), "value": v})).collect::<Vec<_>>(),
            "old": [a, n1], "new": [b, n2], "p_value": c.p_value, "worse": c.worse(),
        }));
    }
    let out = json!({"old": args.old.display().to_string(), "new": args.new.display().to_string(), "alpha": args.alpha, "correction": "holm", "matched_by": "scene and axis values", "cells": changes.len(), "changed": changed});
    write_json(&args.new.join("compare.json"), &out)?;
    if changed.is_empty() {
        crate::outln!(
            "no cell's failure rate changed significantly ({} cells, Holm-corrected Fisher exact tests at α = {})",
            changes.len(),
            args.alpha
        );
        Ok(())
    } else {
        crate::outln!(
            "{} of {} cells changed significantly (Holm-corrected at α = {}); wrote {}",
            changed.len(),
            changes.len(),
            args.alpha,
            args.new.join("compare.json").display()
        );
        Err(Failure::Verdict(1))
    }
}
