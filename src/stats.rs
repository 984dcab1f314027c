//! Statistics of outcome counts and samples: two-sided Wilson intervals for display,
//! Clopper–Pearson (exact, Beta quantiles) for decisions, and distribution-free order-statistic
//! bounds for quantiles (engine.md §6).

use statrs::distribution::{Beta, Binomial, ContinuousCDF, DiscreteCDF};

/// A two-sided interval [lo, hi].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

/// Standard normal quantile of `p` (statrs).
pub fn normal_quantile(p: f64) -> f64 {
    use statrs::distribution::Normal;
    let n = Normal::new(0.0, 1.0).expect("standard normal");
    n.inverse_cdf(p)
}

/// Two-sided Wilson score interval for `successes` out of `n` at confidence `1 − alpha`.
/// For n = 0 the interval is [0, 1].
pub fn wilson(successes: u64, n: u64, alpha: f64) -> Interval {
    if n == 0 {
        return Interval { lo: 0.0, hi: 1.0 };
    }
    let z = normal_quantile(1.0 - alpha / 2.0);
    let nf = n as f64;
    let p = successes as f64 / nf;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = z / (1.0 + z2 / nf) * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    Interval {
        lo: (centre - half).max(0.0),
        hi: (centre + half).min(1.0),
    }
}

/// Two-sided Clopper–Pearson interval for `successes` out of `n` at confidence `1 − alpha`:
/// exact, with lo = 0 for 0 successes and hi = 1 for n successes. For n = 0: [0, 1].
pub fn clopper_pearson(successes: u64, n: u64, alpha: f64) -> Interval {
    if n == 0 {
        return Interval { lo: 0.0, hi: 1.0 };
    }
    let x = successes as f64;
    let nf = n as f64;
    let lo = if successes == 0 {
        0.0
    } else {
        Beta::new(x, nf - x + 1.0)
            .expect("positive shape parameters")
            .inverse_cdf(alpha / 2.0)
    };
    let hi = if successes == n {
        1.0
    } else {
        Beta::new(x + 1.0, nf - x)
            .expect("positive shape parameters")
            .inverse_cdf(1.0 - alpha / 2.0)
    };
    Interval { lo, hi }
}

/// One-sided Clopper–Pearson upper bound at confidence `1 − alpha`.
pub fn clopper_pearson_upper(successes: u64, n: u64, alpha: f64) -> f64 {
    if n == 0 || successes == n {
        return 1.0;
    }
    let x = successes as f64;
    Beta::new(x + 1.0, n as f64 - x)
        .expect("positive shape parameters")
        .inverse_cdf(1.0 - alpha)
}

/// Smallest n such that zero failures in n trials bound the failure rate below `p_max` at
/// confidence `1 − alpha`: n ≥ ln α / ln(1 − p_max) (about 3/p_max at α = 0.05).
pub fn zero_failure_sample_size(p_max: f64, alpha: f64) -> u64 {
    (alpha.ln() / (1.0 - p_max).ln()).ceil() as u64
}

/// A sample quantile with a distribution-free confidence interval from order statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuantileEstimate {
    /// Linear-interpolation estimate.
    pub value: f64,
    /// [X_(l), X_(u)] covering the true quantile with probability ≥ 1 − alpha; NaN when n is too
    /// small for such a bound on that side.
    pub lo: f64,
    pub hi: f64,
}

/// The q-quantile of `values` with its order-statistic interval at confidence `1 − alpha`.
pub fn quantile_with_bounds(values: &[f64], q: f64, alpha: f64) -> QuantileEstimate {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return QuantileEstimate {
            value: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let value = crate::metrics::quantile_sorted(&v, q);
    let b = Binomial::new(q, n as u64).expect("q in [0, 1]");
    // lo = X_(l) with the largest l such that P(B ≤ l − 1) ≤ alpha/2 (B ~ Bin(n, q));
    // hi = X_(u) with the smallest u such that P(B ≥ u) ≤ alpha/2.
    let mut lo = f64::NAN;
    for l in (1..=n).rev() {
        if b.cdf(l as u64 - 1) <= alpha / 2.0 {
            lo = v[l - 1];
            break;
        }
    }
    let mut hi = f64::NAN;
    for u in 1..=n {
        if 1.0 - b.cdf(u as u64 - 1) <= alpha / 2.0 {
            hi = v[u - 1];
            break;
        }
    }
    QuantileEstimate { value, lo, hi }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() <= tol, "{a} vs {b}");
    }

    #[test]
    fn clopper_pearson_known_values() {
        // (0, 10): upper = 1 − (α/2)^(1/n) = 0.30850 at 95 %.
        let i = clopper_pearson(0, 10, 0.05);
        close(i.lo, 0.0, 0.0);
        close(i.hi, 1.0 - 0.025f64.powf(0.1), 1e-9);
        // (n, n): lower = (α/2)^(1/n).
        let i = clopper_pearson(10, 10, 0.05);
        close(i.lo, 0.025f64.powf(0.1), 1e-9);
        close(i.hi, 1.0, 0.0);
        // Interior: 5 of 10 → [0.18709, 0.81291].
        let i = clopper_pearson(5, 10, 0.05);
        close(i.lo, 0.187086, 1e-5);
        close(i.hi, 0.812914, 1e-5);
        // 3 of 50 → [0.012548, 0.165477] (exact binomial interval).
        let i = clopper_pearson(3, 50, 0.05);
        close(i.lo, 0.012548, 1e-5);
        close(i.hi, 0.165477, 1e-5);
    }

    #[test]
    fn wilson_known_values() {
        let i = wilson(0, 10, 0.05);
        close(i.lo, 0.0, 1e-12);
        close(i.hi, 0.277533, 1e-5);
        let i = wilson(10, 10, 0.05);
        close(i.lo, 0.722467, 1e-5);
        close(i.hi, 1.0, 1e-12);
        let i = wilson(5, 10, 0.05);
        close(i.lo, 0.236593, 1e-5);
        close(i.hi, 0.763407, 1e-5);
    }

    #[test]
    fn zero_failure_sample_size_is_about_three_over_p() {
        assert_eq!(zero_failure_sample_size(0.05, 0.05), 59);
        assert_eq!(zero_failure_sample_size(0.01, 0.05), 299);
        // n = 59 zero-failure trials indeed bound p below 0.05.
        assert!(clopper_pearson_upper(0, 59, 0.05) < 0.05);
        assert!(clopper_pearson_upper(0, 58, 0.05) > 0.05);
    }

    #[test]
    fn order_statistic_bounds_cover_the_median() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        let m = quantile_with_bounds(&v, 0.5, 0.05);
        close(m.value, 50.5, 1e-12);
        // Bin(100, 0.5): the 95 % interval is [X_(40), X_(61)].
        assert_eq!((m.lo, m.hi), (40.0, 61.0));
        let small = quantile_with_bounds(&[1.0, 2.0, 3.0], 0.95, 0.05);
        assert!(
            small.hi.is_nan(),
            "3 samples cannot bound the 95th percentile from above"
        );
    }
}

use crate::episode::Outcome;
use crate::metrics::{held_out_check, HeldOutCheck, LyapunovKind};

/// What the cell statistics need of one episode (read back from the episode table).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    pub replicate: u64,
    pub outcome: Outcome,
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
    let mut outcome_counts = [0u64; Outcome::ALL.len()];
    for e in episodes {
        let i = Outcome::ALL
            .iter()
            .position(|o| *o == e.outcome)
            .expect("every outcome is listed");
        outcome_counts[i] += 1;
    }
    let count = |o: Outcome| outcome_counts[Outcome::ALL.iter().position(|x| *x == o).expect("listed")];
    let ran = n - count(Outcome::Error);
    let failures: u64 = Outcome::ALL
        .iter()
        .zip(&outcome_counts)
        .filter(|(o, _)| o.is_failure())
        .map(|(_, &c)| c)
        .sum();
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

/// Wald's sequential probability ratio test of H0: p = p0 against H1: p = p1 (p0 < p1) on a
/// stream of Bernoulli outcomes (failure = true), with error rates α (rejecting H0 when true)
/// and β (accepting H0 when H1 is true).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sprt {
    pub p0: f64,
    pub p1: f64,
    upper: f64,
    lower: f64,
    pub llr: f64,
    pub n: u64,
    pub failures: u64,
}

/// A decision of a sequential test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SprtDecision {
    /// The failure rate is at most p0 (H0 accepted).
    Low,
    /// The failure rate is at least p1 (H1 accepted).
    High,
}

impl Sprt {
    pub fn new(p0: f64, p1: f64, alpha: f64, beta: f64) -> Self {
        Sprt {
            p0,
            p1,
            upper: ((1.0 - beta) / alpha).ln(),
            lower: (beta / (1.0 - alpha)).ln(),
            llr: 0.0,
            n: 0,
            failures: 0,
        }
    }

    pub fn update(&mut self, failed: bool) {
        self.n += 1;
        if failed {
            self.failures += 1;
            self.llr += (self.p1 / self.p0).ln();
        } else {
            self.llr += ((1.0 - self.p1) / (1.0 - self.p0)).ln();
        }
    }

    pub fn decision(&self) -> Option<SprtDecision> {
        if self.llr >= self.upper {
            Some(SprtDecision::High)
        } else if self.llr <= self.lower {
            Some(SprtDecision::Low)
        } else {
            None
        }
    }
}

/// One-sided Clopper–Pearson lower bound at confidence `1 − alpha`.
pub fn clopper_pearson_lower(successes: u64, n: u64, alpha: f64) -> f64 {
    if n == 0 || successes == 0 {
        return 0.0;
    }
    let x = successes as f64;
    Beta::new(x, n as f64 - x + 1.0)
        .expect("positive shape parameters")
        .inverse_cdf(alpha)
}

/// A step of the adaptive limit search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BisectionStep {
    pub value: f64,
    /// None when the test at `value` could not decide within its budget.
    pub decision: Option<SprtDecision>,
    pub episodes: u64,
}

/// The result of [`bisect_limit`].
#[derive(Debug, Clone, PartialEq)]
pub struct LimitSearch {
    /// The limit lies in [lo, hi] (failure rate ≤ p_max at lo, above at hi, as decided).
    pub lo: f64,
    pub hi: f64,
    pub steps: Vec<BisectionStep>,
    pub episodes: u64,
}

/// Bisection for the value at which a monotone failure rate crosses its threshold. `decide(v)`
/// runs a sequential test at v and returns its decision (Low: below threshold, High: above) and
/// the episodes it spent; an undecided test ends the search with the bracket so far.
pub fn bisect_limit(
    mut lo: f64,
    mut hi: f64,
    tolerance: f64,
    max_steps: usize,
    mut decide: impl FnMut(f64) -> (Option<SprtDecision>, u64),
) -> LimitSearch {
    let mut steps = Vec::new();
    let mut episodes = 0;
    while (hi - lo).abs() > tolerance && steps.len() < max_steps {
        let mid = 0.5 * (lo + hi);
        let (decision, spent) = decide(mid);
        episodes += spent;
        steps.push(BisectionStep {
            value: mid,
            decision,
            episodes: spent,
        });
        match decision {
            Some(SprtDecision::Low) => lo = mid,
            Some(SprtDecision::High) => hi = mid,
            None => break,
        }
    }
    LimitSearch {
        lo,
        hi,
        steps,
        episodes,
    }
}

/// Two-sided Fisher exact test for a 2×2 table (a failures of n1 vs b failures of n2): the
/// probability, under equal rates, of a table at most as likely as the observed one.
pub fn fisher_exact(a: u64, n1: u64, b: u64, n2: u64) -> f64 {
    use statrs::function::factorial::ln_binomial;
    let k = a + b;
    let n = n1 + n2;
    if n == 0 || k == 0 || k == n {
        return 1.0;
    }
    let lp = |x: u64| ln_binomial(n1, x) + ln_binomial(n2, k - x) - ln_binomial(n, k);
    let lo = k.saturating_sub(n2);
    let hi = k.min(n1);
    let observed = lp(a);
    let mut p = 0.0;
    for x in lo..=hi {
        let l = lp(x);
        if l <= observed + 1e-9 {
            p += l.exp();
        }
    }
    p.min(1.0)
}

/// Holm's step-down correction: which of the p-values are significant at family-wise `alpha`.
pub fn holm(p_values: &[f64], alpha: f64) -> Vec<bool> {
    let mut order: Vec<usize> = (0..p_values.len()).collect();
    order.sort_by(|&i, &j| p_values[i].total_cmp(&p_values[j]));
    let m = p_values.len();
    let mut significant = vec![false; m];
    for (rank, &i) in order.iter().enumerate() {
        if p_values[i] <= alpha / (m - rank) as f64 {
            significant[i] = true;
        } else {
            break;
        }
    }
    significant
}

/// The radical-inverse Halton sequence in `base` (quasi-random points in [0, 1)).
pub fn halton(index: u64, base: u64) -> f64 {
    let (mut f, mut r, mut i) = (1.0, 0.0, index);
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

#[cfg(test)]
mod sequential_tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn bernoulli_batches(p: f64, seed: u64) -> impl FnMut(u64) -> Vec<bool> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        move |_| (0..20).map(|_| rng.random::<f64>() < p).collect()
    }

    #[test]
    fn sprt_decides_on_synthetic_streams_with_known_p() {
        let mut wrong = 0;
        for seed in 0..200 {
            for (p, expect) in [(0.01, SprtDecision::Low), (0.2, SprtDecision::High)] {
                let mut s = Sprt::new(0.025, 0.1, 0.05, 0.05);
                let mut stream = bernoulli_batches(p, seed);
                let mut d = None;
                while d.is_none() {
                    for f in stream(0) {
                        s.update(f);
                    }
                    d = s.decision();
                }
                if d != Some(expect) {
                    wrong += 1;
                }
            }
        }
        // Both error rates are 5 % at the hypotheses; far from them they are much smaller.
        assert!(wrong <= 8, "{wrong} wrong decisions in 400");
    }

    #[test]
    fn limit_search_brackets_a_known_threshold() {
        // A monotone failure curve: p(v) = 0 below 0.063, 0.6 above; threshold p_max = 0.05.
        let threshold = 0.063;
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let search = bisect_limit(0.0, 0.2, 0.002, 30, |v| {
            let p = if v < threshold { 0.0 } else { 0.6 };
            let mut s = Sprt::new(0.025, 0.1, 0.01, 0.01);
            while s.decision().is_none() && s.n < 1000 {
                s.update(rng.random::<f64>() < p);
            }
            (s.decision(), s.n)
        });
        assert!(
            search.lo <= threshold && threshold <= search.hi,
            "[{}, {}]",
            search.lo,
            search.hi
        );
        assert!(search.hi - search.lo <= 0.002);
        assert!(search.episodes > 0 && !search.steps.is_empty());
    }

    #[test]
    fn fisher_and_holm_known_values() {
        // The tea-tasting table (3 of 4 vs 1 of 4): two-sided p = 0.4857.
        assert!((fisher_exact(3, 4, 1, 4) - 0.485714).abs() < 1e-5);
        assert!(fisher_exact(0, 50, 25, 50) < 1e-8);
        assert_eq!(fisher_exact(5, 10, 5, 10), 1.0);
        assert_eq!(holm(&[0.01, 0.04, 0.03, 0.5], 0.05), vec![true, false, false, false]);
        assert_eq!(holm(&[0.001, 0.01, 0.5], 0.05), vec![true, true, false]);
        assert!((halton(1, 2) - 0.5).abs() < 1e-12 && (halton(3, 3) - 1.0 / 9.0).abs() < 1e-12);
    }
}
