//! Fleet requirements (statistics.md "Fleet requirements"): each episode is a car whose sensor
//! errors are drawn from the spec's distribution over the box, and the requirement is on the
//! pooled failure rate, tested with one anytime-valid sequential test per scene. Car r's errors
//! come from its own ChaCha8 stream (seeded by the master seed and r), its noise from the
//! sweep's seeding of replicate r, so any car replays alone and results do not depend on the
//! thread count.

use super::spec::{axis_range, is_signed, FleetDistribution, Spec};
use super::verdict::{self, BatchRequest, ConfirmSettings, ConfirmStart};
use super::{counts_as_failure, point_sweep, PointOutcome, Validation};
use crate::sweep::{run_jobs, Sweep};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Salt of the cars' error streams (distinct from every noise stream of the episodes).
const CAR_STREAM_SALT: u64 = 0xf1ee_7ca5_0000_0000;

/// The sensor errors of car `car` (in the box's axis order).
pub fn car_errors(spec: &Spec, dist: &FleetDistribution, car: u64) -> Vec<f64> {
    let mut rng =
        ChaCha8Rng::seed_from_u64(spec.master_seed ^ CAR_STREAM_SALT ^ car.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    spec.bounds
        .iter()
        .enumerate()
        .map(|(i, &(kind, b))| {
            let (lo, hi) = axis_range(kind, b);
            match dist {
                FleetDistribution::Uniform => lo + (hi - lo) * rng.random::<f64>(),
                FleetDistribution::Normal { three_sigma } => {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    let x = z * three_sigma[i] / 3.0;
                    let x = if is_signed(kind) { x } else { x.abs() };
                    x.clamp(lo, hi)
                }
            }
        })
        .collect()
}

/// One pooled test per scene; the verdict rule over the scenes as over points.
pub fn validate_fleet(
    spec: &Spec,
    dist: &FleetDistribution,
    scene_sweeps: &[Sweep],
    pool: &rayon::ThreadPool,
    mut keep_going: impl FnMut(u64) -> bool,
) -> Validation {
    let points = scene_sweeps.len();
    let max_episodes = spec
        .budget
        .max_episodes
        .unwrap_or_else(|| super::default_max_episodes(spec, points, 0));
    let settings = ConfirmSettings {
        p_max: spec.p_max,
        p_indifferent: spec.p_indifferent,
        alpha: spec.alpha,
        batch: spec.budget.batch,
        max_episodes,
    };
    let mut first_failures: Vec<Option<(u64, Vec<f64>)>> = vec![None; points];
    let c = verdict::confirm(
        points,
        &settings,
        &ConfirmStart::default(),
        |reqs: &[BatchRequest]| {
            let cars: Vec<(usize, u64, Vec<f64>)> = reqs
                .iter()
                .flat_map(|r| (r.first..r.first + r.count).map(move |car| (r.point, car)))
                .map(|(p, car)| (p, car, car_errors(spec, dist, car)))
                .collect();
            let sweeps: Vec<Sweep> = cars
                .iter()
                .map(|(p, _, v)| point_sweep(&scene_sweeps[*p], spec, v, spec.master_seed))
                .collect();
            let jobs: Vec<(&Sweep, u64)> = sweeps.iter().zip(&cars).map(|(s, c)| (s, c.1)).collect();
            let results = run_jobs(&jobs, pool);
            for ((p, car, v), r) in cars.iter().zip(&results) {
                if counts_as_failure(r) && first_failures[*p].is_none() {
                    first_failures[*p] = Some((*car, v.clone()));
                }
            }
            let mut it = results.iter();
            reqs.iter()
                .map(|r| it.by_ref().take(r.count as usize).map(counts_as_failure).collect())
                .collect()
        },
        &mut keep_going,
    );
    let outcomes: Vec<PointOutcome> = (0..points)
        .map(|j| super::outcome(spec, j, "fleet".into(), Vec::new(), &c, j, first_failures[j].clone()))
        .collect();
    super::finish(outcomes, Vec::new(), 0, max_episodes, c)
}
