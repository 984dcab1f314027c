//! Intervals of outcome counts and samples: two-sided Wilson intervals for display,
//! Clopper–Pearson (exact, Beta quantiles; one-sided bounds too) for decisions, zero-failure
//! sample sizes, and distribution-free order-statistic bounds for quantiles (engine.md §6).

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
    Normal::standard().inverse_cdf(p)
}

/// The `p` quantile of Beta(a, b); NaN unless both shapes are positive (the callers' shapes are
/// at least 1 by construction, so this is never NaN there).
fn beta_quantile(a: f64, b: f64, p: f64) -> f64 {
    Beta::new(a, b).map_or(f64::NAN, |d| d.inverse_cdf(p))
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
        beta_quantile(x, nf - x + 1.0, alpha / 2.0)
    };
    let hi = if successes == n {
        1.0
    } else {
        beta_quantile(x + 1.0, nf - x, 1.0 - alpha / 2.0)
    };
    Interval { lo, hi }
}

/// One-sided Clopper–Pearson upper bound at confidence `1 − alpha`.
pub fn clopper_pearson_upper(successes: u64, n: u64, alpha: f64) -> f64 {
    if n == 0 || successes == n {
        return 1.0;
    }
    let x = successes as f64;
    beta_quantile(x + 1.0, n as f64 - x, 1.0 - alpha)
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
    let Ok(b) = Binomial::new(q, n as u64) else {
        // q outside [0, 1]: no quantile to bound.
        return QuantileEstimate {
            value,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    };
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

/// One-sided Clopper–Pearson lower bound at confidence `1 − alpha`.
pub fn clopper_pearson_lower(successes: u64, n: u64, alpha: f64) -> f64 {
    if n == 0 || successes == 0 {
        return 0.0;
    }
    let x = successes as f64;
    beta_quantile(x, n as f64 - x + 1.0, alpha)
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
