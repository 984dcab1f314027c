//! Anytime-valid sequential tests of one Bernoulli failure rate against p_max: Robbins'
//! beta–binomial mixture martingales (Robbins 1970, "Statistical methods related to the law of
//! the iterated logarithm"), one-sided by truncating the mixing prior to one side of p_max, and
//! the confidence sequence they give (statistics.md "Sequential tests that stay valid").
//!
//! For k failures in n episodes and a Beta(a, b) prior, the mixture likelihood ratio against
//! p0 is M_n(p0) = ∫ L(p) π(dp) / L(p0), with L(p) = p^k (1 − p)^(n − k). With π restricted
//! to [0, p0], every L(p)/L(p0) with p ≤ p0 is a non-negative supermartingale whenever the
//! true rate is ≥ p0, so M_n is one too and Ville's inequality gives
//! P(∃n: M_n ≥ 1/α) ≤ α: stopping whenever M_n ≥ 1/α keeps the level, however often one
//! looks. The same holds on the other side with π restricted to [p0, 1].

use statrs::function::beta::{beta_reg, ln_beta};

/// The mixing prior of the tests: Beta(1, 1/p_indifferent − 1), whose mean is the rate of the
/// indifference zone's lower end (p_max/2 by default). It puts most weight near 0 (few
/// episodes for a failure-free point) and on the rates the test must tell from p_max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixturePrior {
    pub a: f64,
    pub b: f64,
}

impl MixturePrior {
    /// The prior for an indifference zone [p_indifferent, p_max] (0 < p_indifferent < 1).
    pub fn for_indifference(p_indifferent: f64) -> Self {
        MixturePrior {
            a: 1.0,
            b: (1.0 / p_indifferent - 1.0).max(1.0),
        }
    }
}

/// Which side of p0 the mixing prior covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Prior on [0, p0]: evidence that the rate is below p0 (the PASS test of H0: p ≥ p0).
    Below,
    /// Prior on [p0, 1]: evidence that the rate is above p0 (the FAIL test of H0: p ≤ p0).
    Above,
}

/// ln P(Beta(a, b) ≤ x), or ln P(> x), computed without cancellation where possible.
fn ln_tail(a: f64, b: f64, x: f64, side: Side) -> f64 {
    match side {
        Side::Below => beta_reg(a, b, x).ln(),
        // 1 − I_x(a, b) = I_{1−x}(b, a).
        Side::Above => beta_reg(b, a, 1.0 - x).ln(),
    }
}

/// ln M_n(p0) of the one-sided mixture after `failures` in `n` episodes.
pub fn ln_mixture_ratio(prior: MixturePrior, failures: u64, n: u64, p0: f64, side: Side) -> f64 {
    let k = failures as f64;
    let m = (n - failures.min(n)) as f64;
    let (a, b) = (prior.a, prior.b);
    let posterior_mass = ln_tail(a + k, b + m, p0, side);
    let prior_mass = ln_tail(a, b, p0, side);
    let ln_marginal = ln_beta(a + k, b + m) - ln_beta(a, b);
    let ln_null = k * p0.ln() + m * (1.0 - p0).ln();
    let v = posterior_mass - prior_mass + ln_marginal - ln_null;
    if v.is_nan() {
        f64::NEG_INFINITY
    } else {
        v
    }
}

/// The state of one point's pair of one-sided tests against p_max.
#[derive(Debug, Clone, PartialEq)]
pub struct PointTest {
    pub p_max: f64,
    pub prior: MixturePrior,
    pub n: u64,
    pub failures: u64,
    /// Largest ln M of the PASS side (prior below p_max) seen at any look.
    pub ln_pass_evidence: f64,
    /// Largest ln M of the FAIL side (prior above p_max) seen at any look.
    pub ln_fail_evidence: f64,
    /// Index (in this point's sampling order) of the first failing episode.
    pub first_failure: Option<u64>,
}

impl PointTest {
    pub fn new(p_max: f64, p_indifferent: f64) -> Self {
        PointTest {
            p_max,
            prior: MixturePrior::for_indifference(p_indifferent),
            n: 0,
            failures: 0,
            ln_pass_evidence: 0.0,
            ln_fail_evidence: 0.0,
            first_failure: None,
        }
    }

    /// Adds a batch of outcomes (true = failure) and looks once at both sides.
    pub fn observe(&mut self, failures: &[bool]) {
        for &f in failures {
            if f {
                self.first_failure.get_or_insert(self.n);
                self.failures += 1;
            }
            self.n += 1;
        }
        if self.n == 0 {
            return;
        }
        let rate = self.failures as f64 / self.n as f64;
        // sup over the covered side of L(p)/L(p0) is 1 when the estimate lies on the other side,
        // so the mixture is below 1 there and need not be evaluated.
        if rate < self.p_max {
            let v = ln_mixture_ratio(self.prior, self.failures, self.n, self.p_max, Side::Below);
            self.ln_pass_evidence = self.ln_pass_evidence.max(v);
        }
        if rate > self.p_max {
            let v = ln_mixture_ratio(self.prior, self.failures, self.n, self.p_max, Side::Above);
            self.ln_fail_evidence = self.ln_fail_evidence.max(v);
        }
    }

    /// True once the rate is shown to be below p_max at level `alpha` (anytime-valid).
    pub fn passes(&self, alpha: f64) -> bool {
        self.ln_pass_evidence >= (1.0 / alpha).ln()
    }

    /// The fewest further episodes after which this point's PASS test would pass at level
    /// `alpha` if none of them failed (1 when it passes already); None beyond 10⁹. The
    /// confirmation loop times its looks with it, so that a failure-free point is looked at
    /// exactly when it can first pass: the looks of an anytime-valid test may be placed
    /// anywhere, data-dependent or not, without changing its level.
    pub fn clean_episodes_to_pass(&self, alpha: f64) -> Option<u64> {
        let threshold = (1.0 / alpha).ln();
        let passes_after = |c: u64| {
            let n = self.n + c;
            let rate = self.failures as f64 / n as f64;
            self.ln_pass_evidence >= threshold
                || (rate < self.p_max
                    && ln_mixture_ratio(self.prior, self.failures, n, self.p_max, Side::Below) >= threshold)
        };
        // Doubling to a clean count that passes, then bisection for the smallest (the
        // evidence of a clean run grows with its length; were it not monotone somewhere, the
        // look found would still be a valid look, only not the earliest).
        let mut hi = 1u64;
        while !passes_after(hi) {
            if hi > 1_000_000_000 {
                return None;
            }
            hi *= 2;
        }
        let mut lo = hi / 2;
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if passes_after(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi.max(1))
    }

    /// Anytime-valid p-value of H0: p ≤ p_max (small = evidence of a FAIL), for Holm.
    pub fn fail_p_value(&self) -> f64 {
        (-self.ln_fail_evidence).exp().min(1.0)
    }

    /// The one-sided confidence-sequence bounds at level `alpha` each, from the current counts:
    /// [lower, upper] where upper is the smallest p0 the Below-mixture rejects and lower the
    /// largest p0 the Above-mixture rejects.
    pub fn interval(&self, alpha: f64) -> (f64, f64) {
        let threshold = (1.0 / alpha).ln();
        let rate = if self.n == 0 {
            0.5
        } else {
            self.failures as f64 / self.n as f64
        };
        let rejects = |p0: f64, side: Side| ln_mixture_ratio(self.prior, self.failures, self.n, p0, side) >= threshold;
        // Upper: bisection on p0 in [rate, 1) for the first p0 rejected from below.
        let upper = if self.n == 0 {
            1.0
        } else {
            bisect(rate, 1.0 - 1e-12, |p| rejects(p, Side::Below))
        };
        let lower = if self.failures == 0 {
            0.0
        } else {
            1.0 - bisect(1.0 - rate, 1.0 - 1e-12, |q| rejects(1.0 - q, Side::Above))
        };
        (lower, upper)
    }

    /// Estimated further episodes until one side decides, at the current estimate of the rate
    /// (clamped to the prior's alternative on the far side of the indifference zone): the
    /// remaining log-evidence over the expected gain per episode (a Kullback–Leibler divergence).
    pub fn episodes_still_needed(&self, alpha_pass: f64, alpha_fail: f64, p_indifferent: f64) -> u64 {
        let p0 = self.p_max;
        let rate = self.failures as f64 / self.n.max(1) as f64;
        let xlog = |x: f64, y: f64| if x > 0.0 { x * (x / y).ln() } else { 0.0 };
        let kl = |p: f64, q: f64| xlog(p, q) + xlog(1.0 - p, 1.0 - q);
        let (need, gain) = if rate < p0 || self.n == 0 {
            let p = rate.min(p_indifferent);
            ((1.0 / alpha_pass).ln() - self.ln_pass_evidence, kl(p, p0))
        } else {
            let p = rate.max(p0 + (p0 - p_indifferent)).min(1.0 - 1e-9);
            ((1.0 / alpha_fail).ln() - self.ln_fail_evidence, kl(p, p0))
        };
        // A mixture pays about half a log of n for not knowing the rate: add it back.
        let n = (need.max(0.0) / gain.max(1e-12)) * 1.3;
        n.ceil().min(1e12) as u64
    }
}

/// Smallest x in [lo, hi] with `pred(x)` true, assuming pred is monotone (false then true);
/// `hi` when it is never true.
fn bisect(mut lo: f64, mut hi: f64, pred: impl Fn(f64) -> bool) -> f64 {
    if !pred(hi) {
        return hi;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if pred(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failure_free_point_passes_after_about_a_hundred_episodes() {
        // The fixed-n zero-failure sample is 59 at α = p_max = 0.05; anytime validity costs more.
        let mut t = PointTest::new(0.05, 0.025);
        let mut n = 0;
        while !t.passes(0.05) {
            t.observe(&[false]);
            n += 1;
        }
        assert!((59..=110).contains(&n), "{n}");
        let (lo, hi) = t.interval(0.05);
        assert_eq!(lo, 0.0);
        assert!(hi <= 0.05 && hi > 0.03, "{hi}");
    }

    #[test]
    fn the_clean_episodes_to_pass_land_exactly_on_the_first_passing_look() {
        for (failures, n) in [(0u64, 0u64), (0, 8), (1, 30), (2, 60)] {
            let mut t = PointTest::new(0.05, 0.025);
            let outcomes: Vec<bool> = (0..n).map(|i| i < failures).collect();
            t.observe(&outcomes);
            let c = t.clean_episodes_to_pass(0.05).expect("finite");
            let mut before = t.clone();
            before.observe(&vec![false; c as usize - 1]);
            assert!(c == 1 || !before.passes(0.05), "{failures}/{n}: passes before {c}");
            t.observe(&vec![false; c as usize]);
            assert!(t.passes(0.05), "{failures}/{n}: {c} clean episodes do not pass");
        }
    }

    #[test]
    fn the_estimate_of_episodes_still_needed_is_finite_and_close_for_a_failure_free_point() {
        let mut t = PointTest::new(0.05, 0.025);
        t.observe(&[false; 3]);
        let need = t.episodes_still_needed(0.05, 0.05, 0.025);
        // 77 failure-free episodes pass (see above): about 74 more, within the estimate's slack.
        assert!((40..=150).contains(&need), "{need}");
    }

    #[test]
    fn the_mixture_is_one_before_any_episode_and_the_interval_brackets_the_estimate() {
        let p = MixturePrior::for_indifference(0.025);
        assert!(ln_mixture_ratio(p, 0, 0, 0.05, Side::Below).abs() < 1e-9);
        assert!(ln_mixture_ratio(p, 0, 0, 0.05, Side::Above).abs() < 1e-9);
        let mut t = PointTest::new(0.05, 0.025);
        t.observe(&vec![true; 30].into_iter().chain(vec![false; 70]).collect::<Vec<_>>());
        let (lo, hi) = t.interval(0.05);
        assert!(lo < 0.3 && 0.3 < hi && lo > 0.1 && hi < 0.6, "[{lo}, {hi}]");
        assert!(t.fail_p_value() < 1e-6);
    }
}
