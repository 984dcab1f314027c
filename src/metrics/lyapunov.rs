//! The Lyapunov quantities of an episode (engine.md §4, planner-spec 10.3): the error state
//! (terminal or lane keeping), the decrease rate η, the step bound ρ̄, the terminal radius, and
//! the held-out check of a calibrated radius.

use super::{pose_norm, DEFAULT_HEADING_SCALE};
use crate::episode::Episode;
use crate::geometry::Pose2;

/// Which error state the Lyapunov check of an episode uses (engine.md §4, planner-spec 10.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LyapunovKind {
    /// A fixed terminal state (a scene with a fixed stop target), from the frame it is fixed.
    Terminal,
    /// The lane-keeping surrogate on lane-keeping windows.
    LaneKeeping,
    /// No frame qualifies.
    None,
}

impl LyapunovKind {
    pub fn name(self) -> &'static str {
        match self {
            LyapunovKind::Terminal => "terminal",
            LyapunovKind::LaneKeeping => "lane_keeping",
            LyapunovKind::None => "none",
        }
    }
}

/// The measured quantities of the paper's Claims 1 and 2 for one episode (planner-spec 10.2).
#[derive(Debug, Clone, PartialEq)]
pub struct Lyapunov {
    pub kind: LyapunovKind,
    /// Frames in the window(s).
    pub window_frames: usize,
    /// η̂ = max{‖e_k‖ : ΔV_k > 0} (0 if V never grew) [m].
    pub eta_hat: f64,
    /// ρ̄̂ = max ‖ρ_k‖ and its 99th percentile [m].
    pub rho_bar_hat: f64,
    pub rho_p99: f64,
    /// ε̄̂ = max ‖ε_k‖ over the window (ℓ-scaled heading) [m].
    pub eps_bar_hat: f64,
    /// Fraction of frames outside B_η̂ that violate the `rho` condition (xᵀρ ≤ 0 and ρᵀρ < −2xᵀρ).
    pub frac_condition_violated: f64,
    /// Time of the first frame inside B_{η̂+ρ̄̂} [s], None if never.
    pub entry_time: Option<f64>,
    /// Fraction of the frames after entry that stay inside B_{η̂+ρ̄̂}.
    pub contained_after_entry: f64,
    /// Terminal-ball radius r = sup ‖e_k‖ over the hold window [m].
    pub terminal_radius: f64,
    /// ‖e_k‖ over the window frames in order (for the held-out check of the sweep).
    pub norms: Vec<f64>,
}

impl Lyapunov {
    /// No window (an episode without Lyapunov data).
    pub fn empty() -> Self {
        Lyapunov {
            kind: LyapunovKind::None,
            window_frames: 0,
            eta_hat: 0.0,
            rho_bar_hat: 0.0,
            rho_p99: 0.0,
            eps_bar_hat: 0.0,
            frac_condition_violated: 0.0,
            entry_time: None,
            contained_after_entry: 0.0,
            terminal_radius: 0.0,
            norms: Vec::new(),
        }
    }
}

/// Settings of the Lyapunov check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LyapunovSettings {
    /// Heading length scale ℓ [m/rad].
    pub heading_scale: f64,
    /// Hold window of the terminal radius for fixed-terminal scenes [frames] (5 s).
    pub hold_frames: usize,
    /// A lane-keeping window needs the selected lane unchanged for this many frames (1 s).
    pub min_lane_keeping_frames: usize,
}

impl Default for LyapunovSettings {
    fn default() -> Self {
        LyapunovSettings {
            heading_scale: DEFAULT_HEADING_SCALE,
            hold_frames: 50,
            min_lane_keeping_frames: 10,
        }
    }
}

/// The planning start state X_k = T_k ⊕ I_k in the scene frame.
fn start_in_world(r: &crate::episode::FrameRecord, local: bool) -> Pose2 {
    if local {
        r.init.pose.to_global(&r.truth.pose)
    } else {
        r.init.pose
    }
}

/// Error vectors per frame (None outside the window) with their window segment ids (ρ is only
/// taken between consecutive frames of the same segment), the kind of window and the first frame
/// of the hold window (`usize::MAX`: none).
struct ErrorWindows {
    errors: Vec<Option<([f64; 3], usize)>>,
    kind: LyapunovKind,
    hold_from: usize,
}

/// Computes the Lyapunov quantities of an episode (planner-spec 10.2–10.3).
///
/// `road` gives the lane centre lines, `stop_target` the scene's fixed terminal state, `local`
/// whether the episode planned in the ego frame (then the start state is composed with the
/// truth).
pub fn lyapunov(
    ep: &Episode,
    road: &crate::road::Road,
    stop_target: Option<crate::road::StopTarget>,
    local: bool,
    settings: &LyapunovSettings,
) -> Lyapunov {
    let l = settings.heading_scale;
    let recs = &ep.records;
    let ErrorWindows {
        errors,
        kind,
        hold_from,
    } = if let Some(target) = stop_target.filter(|t| t.lane_id < road.lanes.len()) {
        terminal_errors(recs, road, target, local, settings)
    } else {
        lane_keeping_errors(recs, road, local, settings)
    };
    let (eta_hat, rhos, outside_checked) = step_checks(recs.len(), &errors);
    let rho_bar_hat = rhos.iter().copied().fold(0.0, f64::max);
    let rho_p99 = crate::metrics::quantile_sorted(&sorted(&rhos), 0.99);
    let outside: Vec<bool> = outside_checked
        .iter()
        .filter(|(n, _)| *n > eta_hat)
        .map(|(_, ok)| *ok)
        .collect();
    let frac_condition_violated = if outside.is_empty() {
        0.0
    } else {
        outside.iter().filter(|ok| !**ok).count() as f64 / outside.len() as f64
    };
    let window: Vec<(usize, f64)> = errors
        .iter()
        .enumerate()
        .filter_map(|(k, e)| e.map(|(v, _)| (k, norm3(&v))))
        .collect();
    let radius = eta_hat + rho_bar_hat;
    let entry = window.iter().position(|&(_, n)| n < radius);
    let (entry_time, contained_after_entry) = match entry {
        Some(i) => {
            let tail = &window[i..];
            (
                Some(recs[tail[0].0].t),
                tail.iter().filter(|&&(_, n)| n < radius).count() as f64 / tail.len() as f64,
            )
        }
        None => (None, 0.0),
    };
    let eps_bar_hat = window
        .iter()
        .map(|&(k, _)| pose_norm(&recs[k].eps, l))
        .fold(0.0, f64::max);
    let terminal_radius = window
        .iter()
        .filter(|&&(k, _)| k >= hold_from)
        .map(|&(_, n)| n)
        .fold(0.0, f64::max);
    Lyapunov {
        kind: if window.is_empty() { LyapunovKind::None } else { kind },
        window_frames: window.len(),
        eta_hat,
        rho_bar_hat,
        rho_p99,
        eps_bar_hat,
        frac_condition_violated,
        entry_time,
        contained_after_entry,
        terminal_radius,
        norms: window.into_iter().map(|(_, n)| n).collect(),
    }
}

/// The window of a fixed-terminal scene: the frames that plan to the stop target, the error the
/// start state's pose relative to the target's (one segment); the hold window is the last
/// `hold_frames` frames.
fn terminal_errors(
    recs: &[crate::episode::FrameRecord],
    road: &crate::road::Road,
    target: crate::road::StopTarget,
    local: bool,
    settings: &LyapunovSettings,
) -> ErrorWindows {
    use crate::planner::Mode;
    let l = settings.heading_scale;
    let mut errors: Vec<Option<([f64; 3], usize)>> = vec![None; recs.len()];
    let mut kind = LyapunovKind::None;
    let mut hold_from = usize::MAX;
    let lane = &road.lanes[target.lane_id];
    let f = lane.spline_world.ref_point(target.s_m);
    let xf = Pose2::new(f.x, f.y, f.yaw);
    let fixed = |r: &crate::episode::FrameRecord| {
        r.mode == Mode::Following && r.lane_id == target.lane_id && (r.end_value - target.s_m).abs() < 1e-9
    };
    if let Some(k0) = recs.iter().position(fixed) {
        kind = LyapunovKind::Terminal;
        for (k, r) in recs.iter().enumerate().skip(k0) {
            if fixed(r) {
                let x = start_in_world(r, local).to_local(&xf);
                errors[k] = Some(([x.x, x.y, l * x.yaw], 0));
            }
        }
        let last = recs.len().saturating_sub(1);
        hold_from = last.saturating_sub(settings.hold_frames.saturating_sub(1)).max(k0);
    }
    ErrorWindows {
        errors,
        kind,
        hold_from,
    }
}

/// Lane-keeping windows: selected lane unchanged for >= min frames, and at least the chosen
/// path's horizon after any lane change; the error is the start state's lateral offset from the
/// previous plan's end offset and its heading relative to the lane. The hold window is the last
/// window segment.
fn lane_keeping_errors(
    recs: &[crate::episode::FrameRecord],
    road: &crate::road::Road,
    local: bool,
    settings: &LyapunovSettings,
) -> ErrorWindows {
    use crate::geometry::wrap_angle;
    let l = settings.heading_scale;
    let mut errors: Vec<Option<([f64; 3], usize)>> = vec![None; recs.len()];
    let mut kind = LyapunovKind::None;
    let mut hold_from = usize::MAX;
    let mut segment = 0;
    let mut run_start = 0;
    let mut blocked_until = 0.0;
    let mut last_window_start = None;
    for (k, r) in recs.iter().enumerate() {
        if k > 0 && r.lane_id != recs[k - 1].lane_id {
            run_start = k;
            blocked_until = r.t + r.horizon_s;
            segment += 1;
        }
        let in_window = k >= 1 && k - run_start >= settings.min_lane_keeping_frames && r.t >= blocked_until - 1e-9;
        if in_window {
            let lane = &road.lanes[r.lane_id];
            let x = start_in_world(r, local);
            let s = lane.spline_world.find_s_exact(x.x, x.y);
            let rp = lane.spline_world.ref_point(s);
            let (sn, cs) = rp.yaw.sin_cos();
            let d = cs * (x.y - rp.y) - sn * (x.x - rp.x);
            let d_star = recs[k - 1].d_end;
            errors[k] = Some(([d - d_star, l * wrap_angle(x.yaw - rp.yaw), 0.0], segment));
            if last_window_start.is_none_or(|(seg, _)| seg != segment) {
                last_window_start = Some((segment, k));
            }
            kind = LyapunovKind::LaneKeeping;
        }
    }
    if let Some((_, k)) = last_window_start {
        hold_from = k;
    }
    ErrorWindows {
        errors,
        kind,
        hold_from,
    }
}

fn norm3(e: &[f64; 3]) -> f64 {
    (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()
}

fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The checks between consecutive window frames of one segment over `n_frames` frames: η̂ (the
/// largest |e| from which V = |e|² grew), the step norms |ρ|, and per step (|e|, whether the
/// decrease condition e·ρ <= 0 and |ρ|² < -2 e·ρ holds).
fn step_checks(n_frames: usize, errors: &[Option<([f64; 3], usize)>]) -> (f64, Vec<f64>, Vec<(f64, bool)>) {
    let mut eta_hat: f64 = 0.0;
    let mut rhos: Vec<f64> = Vec::new();
    let mut outside_checked = Vec::new();
    for k in 0..n_frames.saturating_sub(1) {
        if let (Some((e, sa)), Some((e1, sb))) = (errors[k], errors[k + 1]) {
            if sa != sb {
                continue;
            }
            let rho = [e1[0] - e[0], e1[1] - e[1], e1[2] - e[2]];
            let dv = dot3(&e1, &e1) - dot3(&e, &e);
            if dv > 0.0 {
                eta_hat = eta_hat.max(norm3(&e));
            }
            rhos.push(norm3(&rho));
            outside_checked.push((
                norm3(&e),
                dot3(&e, &rho) <= 0.0 && dot3(&rho, &rho) < -2.0 * dot3(&e, &rho),
            ));
        }
    }
    (eta_hat, rhos, outside_checked)
}

fn sorted(values: &[f64]) -> Vec<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// The q-quantile of sorted values by linear interpolation (0 for an empty slice).
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => 0.0,
        1 => sorted[0],
        n => {
            let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let i = pos.floor() as usize;
            let frac = pos - i as f64;
            if i + 1 < n {
                sorted[i] + (sorted[i + 1] - sorted[i]) * frac
            } else {
                sorted[n - 1]
            }
        }
    }
}

/// The held-out Lyapunov check of engine.md §4 for one cell: η and ρ̄ are the maxima over the
/// calibration episodes; each held-out episode's window norms are tested against B_{η+ρ̄}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldOutCheck {
    /// Radius η + ρ̄ of the ball [m] (NaN without calibration data).
    pub radius: f64,
    pub calibration_episodes: usize,
    pub held_out_episodes: usize,
    /// Held-out episodes that never enter the ball.
    pub never_enter: usize,
    /// Held-out episodes whose orbit leaves the ball after entering it.
    pub leave_after_entry: usize,
}

impl HeldOutCheck {
    /// Violations: held-out episodes that never enter or leave after entry.
    pub fn violations(&self) -> usize {
        self.never_enter + self.leave_after_entry
    }
}

/// Runs the held-out check. `calibration` holds (η̂, ρ̄̂) of the calibration episodes (with a
/// non-empty window); `held_out` the window norms of the held-out episodes.
pub fn held_out_check<'a>(calibration: &[(f64, f64)], held_out: impl Iterator<Item = &'a [f64]>) -> HeldOutCheck {
    let eta = calibration.iter().map(|c| c.0).fold(f64::NEG_INFINITY, f64::max);
    let rho = calibration.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
    let radius = if calibration.is_empty() { f64::NAN } else { eta + rho };
    let mut check = HeldOutCheck {
        radius,
        calibration_episodes: calibration.len(),
        held_out_episodes: 0,
        never_enter: 0,
        leave_after_entry: 0,
    };
    if calibration.is_empty() {
        return check;
    }
    for norms in held_out {
        if norms.is_empty() {
            continue;
        }
        check.held_out_episodes += 1;
        match norms.iter().position(|&n| n < radius) {
            None => check.never_enter += 1,
            Some(i) => {
                if norms[i..].iter().any(|&n| n >= radius) {
                    check.leave_after_entry += 1;
                }
            }
        }
    }
    check
}

#[cfg(test)]
mod lyapunov_tests {
    use super::*;

    #[test]
    fn held_out_check_flags_a_case_built_to_violate() {
        // Calibration orbits settle within 0.1 with steps of at most 0.05: radius 0.15.
        let calibration = [(0.08, 0.05), (0.1, 0.03)];
        let settle: Vec<f64> = vec![1.0, 0.5, 0.2, 0.1, 0.09, 0.1];
        let escape: Vec<f64> = vec![1.0, 0.5, 0.1, 0.12, 0.2, 0.4]; // enters, then leaves
        let never: Vec<f64> = vec![1.0, 0.9, 0.8, 0.7]; // never enters
        let c = held_out_check(
            &calibration,
            [settle.as_slice(), escape.as_slice(), never.as_slice()].into_iter(),
        );
        assert!((c.radius - 0.15).abs() < 1e-12);
        assert_eq!(
            (c.held_out_episodes, c.never_enter, c.leave_after_entry, c.violations()),
            (3, 1, 1, 2)
        );
        let quiet = held_out_check(&calibration, [settle.as_slice(), settle.as_slice()].into_iter());
        assert_eq!(quiet.violations(), 0);
    }

    #[test]
    fn quantiles_interpolate() {
        assert_eq!(quantile_sorted(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.5), 3.0);
        assert!((quantile_sorted(&[0.0, 10.0], 0.95) - 9.5).abs() < 1e-12);
        assert_eq!(quantile_sorted(&[], 0.5), 0.0);
    }
}
