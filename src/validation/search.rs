//! Worst-point search over the box (statistics.md "Common random numbers"): the cross-entropy
//! method (Rubinstein 1999) in unit-cube coordinates. Every searched point is scored on the
//! same replicates (common random numbers), so the comparison of two points is a paired one:
//! their noise streams are identical and only the sensor errors differ. The corners and the
//! centre (and the box's other pre-specified points) are scored first; each generation then samples from a normal fitted to the best
//! points so far (the elite), clipped to the cube. The search only steers; the confirmation
//! tests that decide reuse the search's replicates only at the pre-specified points, which
//! are tested whatever it finds; the worst point found is confirmed on fresh replicates.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// One scored point.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// Unit-cube coordinates (each in [0, 1]).
    pub unit: Vec<f64>,
    /// Mean severity over the common replicates (higher is worse).
    pub score: f64,
}

/// The result of the search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The worst point found (highest score; the first such in evaluation order).
    pub worst: Scored,
    /// Every scored point in evaluation order.
    pub scored: Vec<Scored>,
}

/// Searches the unit cube of `dims` dimensions for the highest score, starting from the
/// points `first` (the box's pre-specified test points: its corners, centre and interior
/// points). `score(points)` returns each point's mean severity on the common replicates
/// (called once for `first`, then once per generation).
pub fn worst_point_search(
    dims: usize,
    first: Vec<Vec<f64>>,
    generations: u64,
    population: u64,
    seed: u64,
    mut score: impl FnMut(&[Vec<f64>]) -> Vec<f64>,
) -> SearchResult {
    let mut scored: Vec<Scored> = Vec::new();
    let mut add = |points: Vec<Vec<f64>>, scored: &mut Vec<Scored>| {
        let s = score(&points);
        scored.extend(points.into_iter().zip(s).map(|(unit, score)| Scored { unit, score }));
    };
    add(first, &mut scored);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let elite_count = (population as usize / 2).max(2);
    for _ in 0..generations {
        let mut order: Vec<usize> = (0..scored.len()).collect();
        // Highest score first; ties keep evaluation order (stable sort).
        order.sort_by(|&a, &b| scored[b].score.total_cmp(&scored[a].score));
        let elite: Vec<&Scored> = order.iter().take(elite_count).map(|&i| &scored[i]).collect();
        let mut mean = vec![0.0; dims];
        let mut sd = vec![0.0; dims];
        for e in &elite {
            for (m, x) in mean.iter_mut().zip(&e.unit) {
                *m += x / elite.len() as f64;
            }
        }
        for e in &elite {
            for ((s, x), m) in sd.iter_mut().zip(&e.unit).zip(&mean) {
                *s += (x - m).powi(2) / elite.len() as f64;
            }
        }
        // A floor on the spread keeps the search moving when the elite coincide.
        let sd: Vec<f64> = sd.iter().map(|v| v.sqrt().max(0.1)).collect();
        let points: Vec<Vec<f64>> = (0..population)
            .map(|_| {
                mean.iter()
                    .zip(&sd)
                    .map(|(&m, &s)| {
                        let n = Normal::new(m, s).map(|d| d.sample(&mut rng)).unwrap_or(m);
                        n.clamp(0.0, 1.0)
                    })
                    .collect()
            })
            .collect();
        add(points, &mut scored);
    }
    let worst = scored
        .iter()
        .fold(None::<&Scored>, |best, s| match best {
            Some(b) if b.score >= s.score => Some(b),
            _ => Some(s),
        })
        .cloned()
        .unwrap_or(Scored {
            unit: vec![0.5; dims],
            score: 0.0,
        });
    SearchResult { worst, scored }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// A synthetic failure model whose worst point is strictly inside the box: the rate peaks
    /// at `peak` and is small at every corner and at the centre.
    fn rate(u: &[f64], peak: &[f64]) -> f64 {
        let d2: f64 = u.iter().zip(peak).map(|(x, p)| (x - p).powi(2)).sum();
        0.6 * (-d2 / (2.0 * 0.15f64.powi(2))).exp()
    }

    #[test]
    fn the_search_finds_a_worst_point_strictly_inside_the_box() {
        let peak = [0.3, 0.75, 0.25];
        // Common random numbers: replicate r fails at u iff its uniform draw is below p(u), and
        // a continuous severity (how close the draw came) steers where no replicate fails yet.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let draws: Vec<f64> = (0..32).map(|_| rng.random::<f64>()).collect();
        let mut first: Vec<Vec<f64>> = (0..8u64)
            .map(|mask| (0..3).map(|i| (mask >> i & 1) as f64).collect())
            .collect();
        first.push(vec![0.5; 3]);
        let r = worst_point_search(3, first, 8, 12, 7, |points| {
            points
                .iter()
                .map(|u| {
                    let p = rate(u, &peak);
                    draws
                        .iter()
                        .map(|&d| if d < p { 1.0 } else { 0.5 * p / d })
                        .sum::<f64>()
                        / draws.len() as f64
                })
                .collect()
        });
        let worst_corner = r.scored[..9].iter().map(|s| rate(&s.unit, &peak)).fold(0.0, f64::max);
        let dist: f64 = r
            .worst
            .unit
            .iter()
            .zip(&peak)
            .map(|(x, p)| (x - p).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(dist < 0.12, "worst found at {:?}, {dist} from the peak", r.worst.unit);
        assert!(
            r.worst.unit.iter().all(|x| *x > 0.05 && *x < 0.95),
            "inside: {:?}",
            r.worst.unit
        );
        eprintln!(
            "worst found at {:?} (rate {:.3}; peak 0.6 at {peak:?}, best corner or centre {worst_corner:.3})",
            r.worst.unit,
            rate(&r.worst.unit, &peak)
        );
        assert!(rate(&r.worst.unit, &peak) > 0.4 && worst_corner < 0.05);
        assert_eq!(r.scored.len(), 9 + 8 * 12);
    }
}
