//! Cell statistics: per-cell outcome rates with their intervals, ε and Lyapunov summaries, the
//! terminal radius quantiles and the held-out check, from the episode summaries of one cell.

use super::intervals::{clopper_pearson, quantile_with_bounds, wilson, Interval, QuantileEstimate};
use crate::episode::Outcome;
use crate::metrics::{held_out_check, HeldOutCheck, LyapunovKind};

/// What the cell statistics need of one episode (read back from the episode table).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    pub replicate: u64,
    pub outcome: Outcome,
    /// The episode is a failure under the sweep's `[failure]` rule (the episode table's column).
    pub failure: bool,
    /// Lane departures and the deepest of them [m] (`metrics::EpisodeMetrics`).
    pub lane_departures: u64,
    pub lane_departure_max_m: f64,
    /// Per-episode ε mean, std and max |·| for x, y [m] and yaw [rad].
    pub eps: [[f64; 3]; 3],
    pub eps_norm_max: f64,
    pub lyap_kind: LyapunovKind,
    pub window_frames: u64,
    pub eta_hat: f64,
    pub rho_bar_hat: f64,
    pub terminal_radius: f64,
    /// ‖e_k‖ over the Lyapunov window.
    pub norms: Vec<f64>,
}

/// A rate with its intervals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate {
    pub count: u64,
    pub n: u64,
    pub rate: f64,
    pub wilson: Interval,
    pub clopper_pearson: Interval,
}

impl Rate {
    pub fn new(count: u64, n: u64, alpha: f64) -> Self {
        Rate {
            count,
            n,
            rate: if n == 0 { f64::NAN } else { count as f64 / n as f64 },
            wilson: wilson(count, n, alpha),
            clopper_pearson: clopper_pearson(count, n, alpha),
        }
    }
}

/// The statistics of one cell (engine.md §6).
#[derive(Debug, Clone, PartialEq)]
pub struct CellStats {
    /// Episodes in the cell, and how many ended in each outcome (in `Outcome::ALL` order).
    pub n: u64,
    pub outcome_counts: [u64; Outcome::ALL.len()],
    /// Rates over the episodes that ran (n − errors).
    pub failure: Rate,
    pub collision: Rate,
    pub off_road: Rate,
    pub planner_starved: Rate,
    /// Episodes with at least one lane departure, over the episodes that ran.
    pub lane_departure: Rate,
    /// Deepest lane departure in the cell [m].
    pub lane_departure_max_m: f64,
    /// Mean over episodes of the per-episode ε mean and std; max of max |·| (x, y, yaw).
    pub eps_mean: [f64; 3],
    pub eps_std: [f64; 3],
    pub eps_max_abs: [f64; 3],
    pub eps_norm_max_median: f64,
    pub eps_norm_max_max: f64,
    pub terminal_radius_median: QuantileEstimate,
    pub terminal_radius_p95: QuantileEstimate,
    /// The Lyapunov error state used by most episodes of the cell.
    pub lyap_kind: LyapunovKind,
    pub eta_hat_max: f64,
    pub rho_bar_hat_max: f64,
    /// Calibration on even replicates, held-out test on odd ones (engine.md §4).
    pub held_out: HeldOutCheck,
    pub held_out_violation: Rate,
}

/// Computes the statistics of one cell from its episodes (any order; reductions are serial).
pub fn cell_stats(episodes: &[EpisodeSummary], alpha: f64) -> CellStats {
    let n = episodes.len() as u64;
    let count = |o: Outcome| episodes.iter().filter(|e| e.outcome == o).count() as u64;
    let outcome_counts = Outcome::ALL.map(count);
    let ran = n - count(Outcome::Error);
    let failures = episodes.iter().filter(|e| e.failure).count() as u64;
    let valid: Vec<&EpisodeSummary> = episodes.iter().filter(|e| e.outcome != Outcome::Error).collect();
    let mean = |f: &dyn Fn(&EpisodeSummary) -> f64| -> f64 {
        if valid.is_empty() {
            f64::NAN
        } else {
            valid.iter().map(|e| f(e)).sum::<f64>() / valid.len() as f64
        }
    };
    let mut eps_mean = [0.0; 3];
    let mut eps_std = [0.0; 3];
    let mut eps_max_abs = [0.0f64; 3];
    for c in 0..3 {
        eps_mean[c] = mean(&|e| e.eps[c][0]);
        eps_std[c] = mean(&|e| e.eps[c][1]);
        eps_max_abs[c] = valid.iter().map(|e| e.eps[c][2]).fold(0.0, f64::max);
    }
    let norms_max: Vec<f64> = valid.iter().map(|e| e.eps_norm_max).collect();
    let radii: Vec<f64> = valid
        .iter()
        .filter(|e| e.window_frames > 0)
        .map(|e| e.terminal_radius)
        .collect();
    let mut kinds = [0usize; 3];
    for e in valid.iter().filter(|e| e.window_frames > 0) {
        kinds[match e.lyap_kind {
            LyapunovKind::Terminal => 0,
            LyapunovKind::LaneKeeping => 1,
            LyapunovKind::None => 2,
        }] += 1;
    }
    let lyap_kind = match (kinds[0], kinds[1]) {
        (0, 0) => LyapunovKind::None,
        (t, l) if t >= l => LyapunovKind::Terminal,
        _ => LyapunovKind::LaneKeeping,
    };
    let with_window: Vec<&&EpisodeSummary> = valid.iter().filter(|e| e.window_frames > 0).collect();
    let calibration: Vec<(f64, f64)> = with_window
        .iter()
        .filter(|e| e.replicate % 2 == 0)
        .map(|e| (e.eta_hat, e.rho_bar_hat))
        .collect();
    let held_out = held_out_check(
        &calibration,
        with_window
            .iter()
            .filter(|e| e.replicate % 2 == 1)
            .map(|e| e.norms.as_slice()),
    );
    let mut sorted_norms = norms_max.clone();
    sorted_norms.sort_by(f64::total_cmp);
    CellStats {
        n,
        outcome_counts,
        failure: Rate::new(failures, ran, alpha),
        collision: Rate::new(count(Outcome::Collision), ran, alpha),
        off_road: Rate::new(count(Outcome::OffRoad), ran, alpha),
        planner_starved: Rate::new(count(Outcome::PlannerStarved), ran, alpha),
        lane_departure: Rate::new(
            valid.iter().filter(|e| e.lane_departures > 0).count() as u64,
            ran,
            alpha,
        ),
        lane_departure_max_m: valid.iter().map(|e| e.lane_departure_max_m).fold(0.0, f64::max),
        eps_mean,
        eps_std,
        eps_max_abs,
        eps_norm_max_median: crate::metrics::quantile_sorted(&sorted_norms, 0.5),
        eps_norm_max_max: sorted_norms.last().copied().unwrap_or(0.0),
        terminal_radius_median: quantile_with_bounds(&radii, 0.5, alpha),
        terminal_radius_p95: quantile_with_bounds(&radii, 0.95, alpha),
        lyap_kind,
        eta_hat_max: with_window.iter().map(|e| e.eta_hat).fold(0.0, f64::max),
        rho_bar_hat_max: with_window.iter().map(|e| e.rho_bar_hat).fold(0.0, f64::max),
        held_out_violation: Rate::new(held_out.violations() as u64, held_out.held_out_episodes as u64, alpha),
        held_out,
    }
}
