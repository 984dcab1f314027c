//! `driftsweep compare`: the nightly regression check between two results folders
//! (Holm-corrected Fisher exact tests per cell).

use super::sweep::write_json;
use super::{bad, Failure};
use anyhow::anyhow;
use driftsweep::results::run_dir::read_cells;
use driftsweep::stats::{fisher_exact, holm};
use serde_json::json;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The earlier results folder.
    old: PathBuf,
    /// The later results folder (same sweep grid).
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
    if old.rows.len() != new.rows.len() {
        return Err(bad(anyhow!(
            "{} has {} cells, {} has {}: compare runs of the same grid",
            args.old.display(),
            old.rows.len(),
            args.new.display(),
            new.rows.len()
        )));
    }
    let axes_old: Vec<&str> = old_sweep.axes.iter().map(|a| a.kind.name()).collect();
    let axes_new: Vec<&str> = new_sweep.axes.iter().map(|a| a.kind.name()).collect();
    if axes_old != axes_new {
        return Err(bad(anyhow!("the axes differ: {axes_old:?} vs {axes_new:?}")));
    }
    let failures = |t: &driftsweep::results::run_dir::TableData, i: usize| {
        let f = t.f64(i, "n_collision") + t.f64(i, "n_off_road") + t.f64(i, "n_planner_starved");
        (f as u64, (t.f64(i, "n") - t.f64(i, "n_error")) as u64)
    };
    let mut p_values = Vec::new();
    for i in 0..old.rows.len() {
        if old.str(i, "scene") != new.str(i, "scene") {
            return Err(bad(anyhow!(
                "cell {i}: scene {} vs {}",
                old.str(i, "scene"),
                new.str(i, "scene")
            )));
        }
        let (a, n1) = failures(&old, i);
        let (b, n2) = failures(&new, i);
        p_values.push(fisher_exact(a, n1, b, n2));
    }
    let significant = holm(&p_values, args.alpha);
    let mut changed = Vec::new();
    for (i, &sig) in significant.iter().enumerate() {
        if !sig {
            continue;
        }
        let label: Vec<String> = old_sweep
            .axes
            .iter()
            .map(|a| format!("{}={}", a.kind.name(), new.f64(i, a.kind.name())))
            .collect();
        let (a, n1) = failures(&old, i);
        let (b, n2) = failures(&new, i);
        crate::outln!(
            "cell {i} ({}, {}): failure rate {:.3} ({a}/{n1}) -> {:.3} ({b}/{n2}), Fisher p = {:.2e}",
            new.str(i, "scene"),
            label.join(", "),
            a as f64 / n1.max(1) as f64,
            b as f64 / n2.max(1) as f64,
            p_values[i]
        );
        changed.push(
            json!({"cell": i, "scene": new.str(i, "scene"), "old": [a, n1], "new": [b, n2], "p_value": p_values[i]}),
        );
    }
    let out = json!({"old": args.old.display().to_string(), "new": args.new.display().to_string(), "alpha": args.alpha, "correction": "holm", "cells": p_values.len(), "changed": changed});
    write_json(&args.new.join("compare.json"), &out)?;
    if changed.is_empty() {
        crate::outln!(
            "no cell's failure rate changed significantly ({} cells, Holm-corrected Fisher exact tests at α = {})",
            p_values.len(),
            args.alpha
        );
        Ok(())
    } else {
        crate::outln!(
            "{} of {} cells changed significantly (Holm-corrected at α = {}); wrote {}",
            changed.len(),
            p_values.len(),
            args.alpha,
            args.new.join("compare.json").display()
        );
        Err(Failure::Verdict(1))
    }
}
