//! The verdict rule and the confirmation loop (statistics.md "Worst case"): PASS when every
//! tested point's own level-α test passes (an intersection–union test, Berger 1982: no
//! multiplicity correction), FAIL when Holm's step-down over the points' anytime-valid p-values
//! rejects "p ≤ p_max" for some point (family-wise error ≤ α), INCONCLUSIVE only when the
//! budget runs out first. Sampling is abstract (`sample`), so the same loop runs episodes and
//! synthetic Bernoulli streams.

use super::sequential::PointTest;

/// The verdict of a validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Pass,
    Fail,
    Inconclusive,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "PASS",
            Verdict::Fail => "FAIL",
            Verdict::Inconclusive => "INCONCLUSIVE",
        }
    }
}

/// Where one point stands when the loop ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointStatus {
    /// Its failure rate is below p_max at level α (its own test).
    Pass,
    /// Holm rejected "p ≤ p_max" for it.
    Fail,
    /// Neither yet.
    Undecided,
}

impl PointStatus {
    pub fn name(self) -> &'static str {
        match self {
            PointStatus::Pass => "PASS",
            PointStatus::Fail => "FAIL",
            PointStatus::Undecided => "UNDECIDED",
        }
    }
}

/// The settings of the confirmation loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfirmSettings {
    pub p_max: f64,
    pub p_indifferent: f64,
    pub alpha: f64,
    /// Episodes per point per look.
    pub batch: u64,
    /// Most episodes the loop may spend.
    pub max_episodes: u64,
}

/// Default episodes per point of the budget: enough for the PASS test to decide at
/// p = p_indifferent with probability ≥ 0.9 on its own (measured on synthetic streams in the
/// tests): four times the log-evidence needed over the expected gain per episode at that rate.
pub fn default_episodes_per_point(p_max: f64, p_indifferent: f64, alpha: f64) -> u64 {
    let (p, q) = (p_indifferent, p_max);
    let kl = p * (p / q).ln() + (1.0 - p) * ((1.0 - p) / (1.0 - q)).ln();
    ((4.0 * (1.0 / alpha).ln() / kl).ceil() as u64).max(100)
}

/// The end state of the confirmation loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Confirmation {
    pub verdict: Verdict,
    pub tests: Vec<PointTest>,
    pub status: Vec<PointStatus>,
    pub episodes: u64,
    /// True when the loop stopped because `keep_going` said so (a time budget).
    pub stopped_by_caller: bool,
}

/// One request of the loop: `count` more episodes of point `point`, starting at its episode
/// index `first` (episode indices of a point are 0, 1, 2, … in sampling order, the prior
/// outcomes of [`ConfirmStart`] first).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchRequest {
    pub point: usize,
    pub first: u64,
    pub count: u64,
    /// Episodes the point's next look would ask for after these if the point stays open: 0
    /// when this look is expected to decide it (a failure-free point looked at on its
    /// earliest PASS), else `batch`. A sampler may run them ahead (scheduling only: the
    /// loop's decisions never read it).
    pub next: u64,
}

/// What the confirmation starts from, besides fresh episodes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConfirmStart {
    /// Per point (or empty for none): outcomes already observed, as the point's first
    /// episodes (indices 0, 1, …): the search's episodes at a pre-specified point, which are
    /// the first replicates of that point's own sequence.
    pub prior: Vec<Vec<bool>>,
    /// Per point (or empty for none): true for a point chosen from the search's episodes (the
    /// worst point found). Holm holds it at α/m and always counts it among the hypotheses
    /// still open, see [`holm_holding`].
    pub held: Vec<bool>,
    /// Hypotheses counted in Holm's m that are never rejected: the worst point's place when
    /// the point found coincides with a pre-specified one.
    pub reserved: usize,
}

pub use crate::stats::holm_holding;

/// The size of a point's next look: `batch`, except that while the point has no failure the
/// looks land exactly on its earliest possible PASS, still at most `batch` apart (a
/// failure-free point needing 77 episodes is looked at after 17, 37, 57 and 77, not 20, 40,
/// 60 and 80). Any look schedule keeps the level (the test is anytime-valid); this one only
/// moves the looks of failure-free points, so the empirical error rates stay where the
/// regular looks had them. Also returns the episodes still needed for that earliest PASS
/// (None for a point with a failure).
fn look_size(test: &PointTest, alpha: f64, batch: u64) -> (u64, Option<u64>) {
    match test.clean_episodes_to_pass(alpha) {
        Some(c) if test.failures == 0 => ((c - 1) % batch + 1, Some(c)),
        _ => (batch, None),
    }
}

/// Runs rounds of one look per undecided point (all requests of a round go to `sample` at
/// once, which returns the failure indicators of each request in order) until a verdict or
/// the budget: `settings.max_episodes` fresh episodes, or `keep_going(episodes so far)`
/// returning false. The points' `start.prior` outcomes are observed first, as one look.
pub fn confirm(
    points: usize,
    settings: &ConfirmSettings,
    start: &ConfirmStart,
    mut sample: impl FnMut(&[BatchRequest]) -> Vec<Vec<bool>>,
    mut keep_going: impl FnMut(u64) -> bool,
) -> Confirmation {
    let mut tests = vec![PointTest::new(settings.p_max, settings.p_indifferent); points];
    for (t, prior) in tests.iter_mut().zip(&start.prior) {
        if !prior.is_empty() {
            t.observe(prior);
        }
    }
    let mut status = vec![PointStatus::Undecided; points];
    let mut episodes = 0u64;
    let end = |verdict, tests, status, episodes, stopped_by_caller| Confirmation {
        verdict,
        tests,
        status,
        episodes,
        stopped_by_caller,
    };
    loop {
        let p_values: Vec<f64> = tests.iter().map(PointTest::fail_p_value).collect();
        let rejected = holm_holding(&p_values, &start.held, start.reserved, settings.alpha);
        if rejected.iter().any(|r| *r) {
            for (s, r) in status.iter_mut().zip(&rejected) {
                if *r {
                    *s = PointStatus::Fail;
                }
            }
            return end(Verdict::Fail, tests, status, episodes, false);
        }
        for (s, t) in status.iter_mut().zip(&tests) {
            if *s == PointStatus::Undecided && t.passes(settings.alpha) {
                *s = PointStatus::Pass;
            }
        }
        let open: Vec<usize> = (0..points).filter(|&i| status[i] == PointStatus::Undecided).collect();
        if open.is_empty() {
            return end(Verdict::Pass, tests, status, episodes, false);
        }
        let share = settings.max_episodes.saturating_sub(episodes) / open.len() as u64;
        if share == 0 || !keep_going(episodes) {
            return end(Verdict::Inconclusive, tests, status, episodes, share > 0);
        }
        let requests: Vec<BatchRequest> = open
            .iter()
            .map(|&point| {
                let (size, to_pass) = look_size(&tests[point], settings.alpha, settings.batch);
                let count = size.min(share);
                BatchRequest {
                    point,
                    first: tests[point].n,
                    count,
                    next: if to_pass == Some(count) { 0 } else { settings.batch },
                }
            })
            .collect();
        let results = sample(&requests);
        for (r, outcomes) in requests.iter().zip(&results) {
            episodes += outcomes.len() as u64;
            tests[r.point].observe(outcomes);
        }
        if results.iter().all(Vec::is_empty) {
            // The sampler has nothing more to give: the budget of the caller is spent.
            return end(Verdict::Inconclusive, tests, status, episodes, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const P_MAX: f64 = 0.05;
    const ALPHA: f64 = 0.05;
    const STREAMS: u64 = 1000;

    fn settings(points: usize) -> ConfirmSettings {
        ConfirmSettings {
            p_max: P_MAX,
            p_indifferent: P_MAX / 2.0,
            alpha: ALPHA,
            batch: 20,
            max_episodes: points as u64 * default_episodes_per_point(P_MAX, P_MAX / 2.0, ALPHA),
        }
    }

    /// The verdicts over `STREAMS` boxes whose points have the failure rates `rates`.
    fn verdicts(rates: &[f64], seed: u64) -> (u64, u64, u64) {
        let s = settings(rates.len());
        let (mut pass, mut fail, mut inconclusive) = (0, 0, 0);
        for stream in 0..STREAMS {
            let mut rngs: Vec<ChaCha8Rng> = (0..rates.len())
                .map(|i| ChaCha8Rng::seed_from_u64(seed ^ (stream << 20) ^ i as u64))
                .collect();
            let c = confirm(
                rates.len(),
                &s,
                &ConfirmStart::default(),
                |reqs| {
                    reqs.iter()
                        .map(|r| {
                            (0..r.count)
                                .map(|_| rngs[r.point].random::<f64>() < rates[r.point])
                                .collect()
                        })
                        .collect()
                },
                |_| true,
            );
            match c.verdict {
                Verdict::Pass => pass += 1,
                Verdict::Fail => fail += 1,
                Verdict::Inconclusive => inconclusive += 1,
            }
        }
        (pass, fail, inconclusive)
    }

    #[test]
    fn a_point_at_p_max_passes_wrongly_at_most_alpha_and_one_at_half_of_it_passes_with_power_0_9() {
        let (pass, _, _) = verdicts(&[P_MAX], 1);
        let wrong_pass = pass as f64 / STREAMS as f64;
        let (pass, fail, _) = verdicts(&[P_MAX / 2.0], 2);
        let power = pass as f64 / STREAMS as f64;
        eprintln!(
            "per point: wrong PASS at p_max {wrong_pass:.4}, power at p_max/2 {power:.4}, FAIL at p_max/2 {fail}"
        );
        assert!(wrong_pass <= ALPHA, "wrong PASS rate {wrong_pass}");
        assert!(power >= 0.9, "power {power}");
    }

    #[test]
    fn a_twenty_point_box_keeps_the_wrong_pass_rate_and_the_power() {
        // Least favourable for a wrong PASS: one point at p_max, the others perfect.
        let mut rates = vec![0.0; 20];
        rates[7] = P_MAX;
        let (pass, _, _) = verdicts(&rates, 3);
        let wrong_pass = pass as f64 / STREAMS as f64;
        let (pass, fail, _) = verdicts(&[P_MAX / 2.0; 20], 4);
        let power = pass as f64 / STREAMS as f64;
        eprintln!("20-point box: wrong PASS {wrong_pass:.4}, power {power:.4}, FAIL {fail}");
        assert!(wrong_pass <= ALPHA, "wrong PASS rate {wrong_pass}");
        assert!(power >= 0.9, "power {power}");
    }

    #[test]
    fn a_clearly_bad_point_fails_the_box_fast_and_holm_holds_the_fail_rate_at_p_max() {
        let mut rates = [0.0; 20];
        rates[3] = 0.5;
        let s = settings(20);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let c = confirm(
            20,
            &s,
            &ConfirmStart::default(),
            |reqs| {
                reqs.iter()
                    .map(|r| (0..r.count).map(|_| rng.random::<f64>() < rates[r.point]).collect())
                    .collect()
            },
            |_| true,
        );
        assert_eq!(c.verdict, Verdict::Fail);
        assert_eq!(c.status[3], PointStatus::Fail);
        assert!(c.episodes <= 20 * 40, "{}", c.episodes);
        // Every point exactly at p_max: a FAIL is wrong; Holm keeps it at α over the box.
        let mut s = settings(20);
        s.max_episodes = 20 * 400;
        let mut wrong_fail = 0;
        for stream in 0..200u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(600 + stream);
            let c = confirm(
                20,
                &s,
                &ConfirmStart::default(),
                |reqs| {
                    reqs.iter()
                        .map(|r| (0..r.count).map(|_| rng.random::<f64>() < P_MAX).collect())
                        .collect()
                },
                |_| true,
            );
            wrong_fail += u64::from(c.verdict == Verdict::Fail);
        }
        eprintln!("20 points at p_max: {wrong_fail} wrong FAILs in 200 boxes");
        assert!(wrong_fail as f64 / 200.0 <= ALPHA, "{wrong_fail}");
    }

    #[test]
    fn holm_holding_nothing_is_holm() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..200 {
            let p: Vec<f64> = (0..12).map(|_| rng.random::<f64>().powi(6)).collect();
            assert_eq!(holm_holding(&p, &[], 0, ALPHA), crate::stats::holm(&p, ALPHA));
        }
        // A held point is rejected at α/m only and never relaxes the others' thresholds.
        let p = [0.001, 0.03, 0.02];
        assert_eq!(holm_holding(&p, &[false, false, true], 0, ALPHA), [true, false, false]);
        assert_eq!(crate::stats::holm(&p, ALPHA), [true, true, true]);
        assert_eq!(holm_holding(&[0.03, 0.001], &[], 1, ALPHA), [false, true]);
        assert_eq!(crate::stats::holm(&[0.03, 0.001], ALPHA), [true, true]);
    }

    /// The verdicts over `STREAMS` boxes as the paper_baseline design runs them: the search's
    /// `prior` episodes at every pre-specified point are that point's first episodes (the same
    /// stream), and one further point, held, copies the rate of the pre-specified point with
    /// the most failures among those episodes (chosen from the data) and runs on its own stream.
    fn verdicts_with_search(rates: &[f64], prior: usize, streams: u64, seed: u64) -> (u64, u64) {
        let m = rates.len() + 1;
        let s = settings(m);
        let held: Vec<bool> = (0..m).map(|i| i + 1 == m).collect();
        let (mut pass, mut fail) = (0, 0);
        for stream in 0..streams {
            let mut rngs: Vec<ChaCha8Rng> = (0..m)
                .map(|i| ChaCha8Rng::seed_from_u64(seed ^ (stream << 20) ^ i as u64))
                .collect();
            let mut point_rates = rates.to_vec();
            let mut start = ConfirmStart {
                held: held.clone(),
                ..ConfirmStart::default()
            };
            for (i, &p) in rates.iter().enumerate() {
                start
                    .prior
                    .push((0..prior).map(|_| rngs[i].random::<f64>() < p).collect());
            }
            let worst = (0..rates.len())
                .max_by_key(|&i| start.prior[i].iter().filter(|f| **f).count())
                .unwrap_or(0);
            point_rates.push(rates[worst]);
            start.prior.push(Vec::new());
            let c = confirm(
                m,
                &s,
                &start,
                |reqs| {
                    reqs.iter()
                        .map(|r| {
                            (0..r.count)
                                .map(|_| rngs[r.point].random::<f64>() < point_rates[r.point])
                                .collect()
                        })
                        .collect()
                },
                |_| true,
            );
            pass += u64::from(c.verdict == Verdict::Pass);
            fail += u64::from(c.verdict == Verdict::Fail);
        }
        (pass, fail)
    }

    #[test]
    fn reusing_the_search_episodes_keeps_the_wrong_pass_and_fail_rates_and_the_power_issue15() {
        // One point at p_max, the others perfect: a PASS is wrong.
        let mut rates = vec![0.0; 19];
        rates[5] = P_MAX;
        let (pass, _) = verdicts_with_search(&rates, 8, STREAMS, 21);
        let wrong_pass = pass as f64 / STREAMS as f64;
        // Every point at p_max: a FAIL is wrong.
        let (_, fail) = verdicts_with_search(&[P_MAX; 19], 8, 200, 22);
        let wrong_fail = fail as f64 / 200.0;
        let (pass, _) = verdicts_with_search(&[P_MAX / 2.0; 19], 8, 200, 23);
        let power = pass as f64 / 200.0;
        eprintln!("search reused: wrong PASS {wrong_pass:.4}, wrong FAIL {wrong_fail:.4}, power {power:.3}");
        assert!(wrong_pass <= ALPHA, "wrong PASS rate {wrong_pass}");
        assert!(wrong_fail <= ALPHA, "wrong FAIL rate {wrong_fail}");
        assert!(power >= 0.9, "power {power}");
    }

    #[test]
    fn a_failure_free_point_passes_at_the_first_look_it_can_issue15() {
        let s = settings(2);
        let start = ConfirmStart {
            prior: vec![vec![false; 8], Vec::new()],
            ..ConfirmStart::default()
        };
        let c = confirm(
            2,
            &s,
            &start,
            |reqs| reqs.iter().map(|r| vec![false; r.count as usize]).collect(),
            |_| true,
        );
        assert_eq!(c.verdict, Verdict::Pass);
        // 77 failure-free episodes are the first that pass (sequential.rs); 8 were given.
        assert_eq!((c.tests[0].n, c.tests[1].n, c.episodes), (77, 77, 69 + 77));
    }

    #[test]
    fn a_spent_budget_is_inconclusive_and_names_the_open_points() {
        let mut s = settings(2);
        s.max_episodes = 40;
        let c = confirm(
            2,
            &s,
            &ConfirmStart::default(),
            |reqs| reqs.iter().map(|r| vec![false; r.count as usize]).collect(),
            |_| true,
        );
        assert_eq!(c.verdict, Verdict::Inconclusive);
        assert_eq!(c.episodes, 40);
        assert!(c.status.iter().all(|s| *s == PointStatus::Undecided));
        assert!(c.tests[0].episodes_still_needed(ALPHA, ALPHA / 2.0, P_MAX / 2.0) > 0);
    }
}
