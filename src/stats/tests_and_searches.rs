//! Tests and searches on outcome streams: Wald's SPRT, the SPRT-driven bisection for stability
//! limits, Fisher's exact test with Holm's correction, and the Halton sequence.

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
    holm_holding(p_values, &[], 0, alpha)
}

/// Holm's step-down at family-wise level `alpha` over `p_values`, except that the points
/// marked `held` (and `reserved` further, never rejected hypotheses) are rejected only at
/// α/m and stay counted among the open hypotheses at every step, m being all of them. With
/// nothing held or reserved this is Holm's procedure ([`holm`]). Why: the
/// search's episodes at the pre-specified points are part of their tests, and the worst point
/// is chosen from them, so whether that point is a true null is not independent of the other
/// p-values. At the first true null rejected among the others, at most their false nulls were
/// rejected before, so its threshold is at most α/(t + h) (t their true nulls, h the held
/// places); the held ones are at most α/m ≤ α/(t + h) each, their own p-values being valid
/// given the search (fresh replicates): in all at most (t + h)·α/(t + h) = α.
pub fn holm_holding(p_values: &[f64], held: &[bool], reserved: usize, alpha: f64) -> Vec<bool> {
    let is_held = |i: usize| held.get(i).copied().unwrap_or(false);
    let m = p_values.len() + reserved;
    let mut order: Vec<usize> = (0..p_values.len()).filter(|&i| !is_held(i)).collect();
    order.sort_by(|&i, &j| p_values[i].total_cmp(&p_values[j]));
    let mut significant: Vec<bool> = (0..p_values.len())
        .map(|i| is_held(i) && p_values[i] <= alpha / m as f64)
        .collect();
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
