//! Pictures and report text of a results folder (engine.md §7): heatmaps of the failure rates,
//! terminal-ball radius and max ‖ε‖ over every pair of swept axes as small multiples
//! (`heatmap`; plotters, PNG and SVG, with the bundled DejaVu Sans of `crate::drawing` so that
//! no system font is needed), the stability limits of `crate::limits`, `report.md`, the
//! self-contained `report.html` (`html`), the trend pages (`trend`), and the files of results
//! folders written from them (`files`: `write_report`, `compare_runs`, `trend_report`).

mod files;
pub mod heatmap;
pub mod html;
pub mod trend;

pub use crate::limits::{cell_index, fmt_limit, grid_limits, limits_json, value_label, GridLimit};
pub use files::{compare_runs, read_trend_run, trend_report, write_report, Comparison, ReportError, TrendReport};
pub use heatmap::{heatmaps, Figure};

use crate::results::run_dir::TableData;
use crate::sweep::{AxisKind, Sweep};

pub(crate) use crate::drawing::FONT;

/// A quantity drawn as a heatmap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric {
    /// File-name stem and cells.csv column.
    pub key: &'static str,
    pub column: &'static str,
    pub title: &'static str,
    /// Colour-bar label: the quantity and its unit.
    pub bar_label: &'static str,
    /// Rates are drawn on [0, 1]; other quantities on [0, max].
    pub is_rate: bool,
}

pub const METRICS: [Metric; 7] = [
    Metric {
        key: "failure_rate",
        column: "failure_rate",
        title: "failure rate (the sweep's [failure] rule)",
        bar_label: "failure rate [1]",
        is_rate: true,
    },
    Metric {
        key: "collision_rate",
        column: "collision_rate",
        title: "collision rate",
        bar_label: "collision rate [1]",
        is_rate: true,
    },
    Metric {
        key: "off_road_rate",
        column: "off_road_rate",
        title: "off-road rate",
        bar_label: "off-road rate [1]",
        is_rate: true,
    },
    Metric {
        key: "planner_starved_rate",
        column: "planner_starved_rate",
        title: "planner-starved rate (no feasible path)",
        bar_label: "planner-starved rate [1]",
        is_rate: true,
    },
    Metric {
        key: "lane_departure_rate",
        column: "lane_departure_rate",
        title: "lane-departure rate (a box corner past the selected lane, no lane change under way)",
        bar_label: "lane-departure rate [1]",
        is_rate: true,
    },
    Metric {
        key: "terminal_radius_p95",
        column: "terminal_radius_p95",
        title: "terminal-ball radius, p95 [m]",
        bar_label: "terminal radius p95 [m]",
        is_rate: false,
    },
    Metric {
        key: "eps_norm_max",
        column: "eps_norm_max_max",
        title: "max ‖ε‖ [m, ℓ = 1 m/rad]",
        bar_label: "max ‖ε‖ [m, ℓ = 1 m/rad]",
        is_rate: false,
    },
];

/// Human label of an axis, with units (yaw rates in rad/s and deg/s).
pub fn axis_title(kind: AxisKind) -> String {
    match kind {
        AxisKind::SpeedOffset => "speed offset μ_v [m/s]".into(),
        AxisKind::SpeedSigma => "speed noise σ_v [m/s]".into(),
        AxisKind::YawRateOffset => "yaw-rate offset μ_ω [rad/s] (deg/s)".into(),
        AxisKind::YawRateSigma => "yaw-rate noise σ_ω [rad/s] (deg/s)".into(),
        AxisKind::SpeedDriftQ => "speed bias drift q [m/s/√s]".into(),
        AxisKind::YawRateDriftQ => "yaw-rate bias drift q [rad/s/√s] (deg/s/√s)".into(),
        AxisKind::SpeedScaleError => "speed scale error [1]".into(),
        AxisKind::YawRateScaleError => "yaw-rate scale error [1]".into(),
        AxisKind::Scenario(a) => a.title().into(),
        AxisKind::Sensor(_) if kind.unit().starts_with("deg/s") => format!("{} [{}] (rad/s)", kind.name(), kind.unit()),
        AxisKind::Sensor(_) if kind.is_yaw_rate() => format!("{} [{}] (deg/s)", kind.name(), kind.unit()),
        AxisKind::Sensor(_) => format!("{} [{}]", kind.name(), kind.unit()),
    }
}

/// The symbol of an axis in captions (μ offset, σ noise, q drift, s scale error; v speed, ω yaw
/// rate).
pub fn axis_symbol(kind: AxisKind) -> &'static str {
    match kind {
        AxisKind::SpeedOffset => "μ_v",
        AxisKind::SpeedSigma => "σ_v",
        AxisKind::YawRateOffset => "μ_ω",
        AxisKind::YawRateSigma => "σ_ω",
        AxisKind::SpeedDriftQ => "q_v",
        AxisKind::YawRateDriftQ => "q_ω",
        AxisKind::SpeedScaleError => "s_v",
        AxisKind::YawRateScaleError => "s_ω",
        AxisKind::Scenario(a) => a.name(),
        AxisKind::Sensor(_) => kind.name(),
    }
}

/// Axis pairs drawn as heatmaps: every pair of axes with at least two values each.
pub fn axis_pairs(sweep: &Sweep) -> Vec<(usize, usize)> {
    let swept: Vec<usize> = (0..sweep.axes.len())
        .filter(|&i| sweep.axes[i].values.len() >= 2)
        .collect();
    let mut pairs = Vec::new();
    for (a, &i) in swept.iter().enumerate() {
        for &j in &swept[a + 1..] {
            pairs.push((i, j));
        }
    }
    pairs
}

/// `report.md`: what was run, the headline table, the limits, the Lyapunov check, the images.
pub fn report_markdown(
    sweep: &Sweep,
    manifest: &serde_json::Value,
    cells: &TableData,
    limits: &[GridLimit],
    figures: &[Figure],
) -> String {
    let mut s = String::new();
    let m = |k: &str| manifest[k].to_string().trim_matches('"').to_string();
    s.push_str(&format!("# Sweep `{}`\n\n", sweep.name));
    s.push_str(&format!(
        "- sweep file `{}` (hash `{}`), driftsweep {} at commit `{}`\n- {} scenes × {} axis cells × {} replicates = {} episodes; profile `{}`, estimator `{}`, {} planning, master seed {}\n- run on `{}` with {} threads, {} → {}\n- {} p_max = {}, intervals at {:.0} %\n\n",
        m("sweep_file"), sweep.hash, m("driftsweep_version"), m("git_commit"),
        sweep.scenes.len(), sweep.cells() / sweep.scenes.len() as u64, sweep.replicates, sweep.units(),
        sweep.profile.name, sweep.estimator.name(), sweep.mode.name(), sweep.master_seed,
        m("host"), m("threads"), m("started"), m("finished"),
        sweep.failure.describe(), sweep.stats.p_max, 100.0 * (1.0 - sweep.stats.alpha),
    ));
    s.push_str("## Cells\n\n| scene | ");
    for a in &sweep.axes {
        s.push_str(&format!("{} [{}] | ", a.kind.name(), a.kind.unit()));
    }
    s.push_str("n | failure rate [CP] | collision | off road | no path | road end | lane departure [CP] | terminal r p95 [m] | held-out Lyapunov violations |\n|---|");
    s.push_str(&"---|".repeat(sweep.axes.len() + 8));
    s.push('\n');
    for i in 0..cells.rows.len() {
        s.push_str(&format!("| {} | ", cells.str(i, "scene")));
        for a in &sweep.axes {
            s.push_str(&format!("{} | ", value_label(a.kind, cells.f64(i, a.kind.name()))));
        }
        let ho = cells.f64(i, "heldout_n");
        s.push_str(&format!(
            "{} | {:.2} [{:.2}, {:.2}] | {:.2} | {:.2} | {:.2} | {} | {:.2} [{:.2}, {:.2}] | {} | {} |\n",
            cells.f64(i, "n"),
            cells.f64(i, "failure_rate"),
            cells.f64(i, "failure_cp_lo"),
            cells.f64(i, "failure_cp_hi"),
            cells.f64(i, "collision_rate"),
            cells.f64(i, "off_road_rate"),
            cells.f64(i, "planner_starved_rate"),
            cells.f64(i, "n_road_end").max(0.0),
            cells.f64(i, "lane_departure_rate"),
            cells.f64(i, "lane_departure_cp_lo"),
            cells.f64(i, "lane_departure_cp_hi"),
            if cells.f64(i, "terminal_radius_p95").is_finite() {
                format!("{:.3}", cells.f64(i, "terminal_radius_p95"))
            } else {
                "–".into()
            },
            if ho > 0.0 {
                format!(
                    "{} of {} (r = {:.3} m)",
                    cells.f64(i, "heldout_never_enter") + cells.f64(i, "heldout_leave_after_entry"),
                    ho,
                    cells.f64(i, "heldout_radius")
                )
            } else {
                "–".into()
            }
        ));
    }
    if crate::sweep::scenario_runs::has_families(sweep) {
        s.push_str(&scenario_controls_markdown(sweep, cells));
    }
    s.push_str("\n## Stability limits (grid interpolation)\n\n");
    s.push_str(&format!("The smallest |value| along the axis at which the failure rate exceeds p_max, with every other axis at its smallest |value| (the headline slice; `limits.json` holds all {} slices); in brackets the crossings of the Clopper–Pearson upper and lower bounds.\n\n| scene | axis | limit |\n|---|---|---|\n", limits.len()));
    for l in limits.iter().filter(|l| l.headline) {
        s.push_str(&format!("| {} | {} | {} |\n", l.scene, l.axis.name(), fmt_limit(l)));
    }
    s.push_str(&format!(
        "\n## Lyapunov check\n\nPer episode the error state e_k (the planning start state relative to the fixed stop pose in the stop scene; the lane-keeping surrogate (d − d*, ℓ·heading error) elsewhere, ℓ = {} m/rad) gives η̂ (largest ‖e‖ at which V = ‖e‖² still grew) and ρ̄̂ (largest step). Per cell, η and ρ̄ are the maxima over the even replicates; the odd replicates are then tested against B_(η+ρ̄): the table counts those that never enter the ball or leave it after entering.\n\n",
        sweep.stats.lyapunov.heading_scale
    ));
    s.push_str("## Heatmaps\n\n");
    for f in figures {
        s.push_str(&format!("![{0}](heatmaps/{0}.png)\n\n", f.stem));
    }
    s
}

/// The scenario-control section of `report.md`: per scene, how many replicates' scenarios the
/// noise-free control loses (`infeasible_scenario`, the same in every cell without scene axes)
/// and the range of the sensor-attributable failure rate over its cells.
fn scenario_controls_markdown(sweep: &Sweep, cells: &TableData) -> String {
    let mut s = String::from(
        "\n## Scenario controls\n\nEach (scene, replicate) is also run with zero sensor error. A replicate whose control fails is `infeasible_scenario` in every cell: not a sensor failure. The sensor-attributable failure rate counts failures whose control succeeded, over the replicates whose control succeeded.\n\n| scene | replicates | infeasible scenarios (min–max over cells) | sensor-attributable failure rate (min–max over cells) |\n|---|---|---|---|\n",
    );
    for sc in &sweep.scenes {
        let rows: Vec<usize> = (0..cells.rows.len())
            .filter(|&i| cells.str(i, "scene") == sc.scene.name)
            .collect();
        let range = |col: &str| {
            let v: Vec<f64> = rows
                .iter()
                .map(|&i| cells.f64(i, col))
                .filter(|x| x.is_finite())
                .collect();
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (lo, hi, v.is_empty())
        };
        let (ilo, ihi, _) = range("n_infeasible_scenario");
        let (rlo, rhi, none) = range("sensor_failure_rate");
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            sc.scene.name,
            sweep.replicates,
            if ilo == ihi {
                format!("{ilo}")
            } else {
                format!("{ilo}–{ihi}")
            },
            if none {
                "–".to_string()
            } else {
                format!("{rlo:.3}–{rhi:.3}")
            }
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_show_both_yaw_units() {
        assert_eq!(value_label(AxisKind::YawRateOffset, 0.04), "0.04 (2.29)");
        assert_eq!(value_label(AxisKind::SpeedOffset, -1.0), "-1");
    }
}
