//! Units run ahead of their request (issue 15: the rounds of a validation's sequential tests
//! ended on their slowest episode while the other core waited). A [`Pipeline`] keeps the
//! pool's workers pulling units from two queues: the units a caller waits for first, then
//! units it expects to ask for next ("run ahead"), which only run while nothing required is
//! queued. A unit's result depends only on its sweep and unit number, so a result run ahead
//! is the same result the request would have computed: what ran ahead changes when a result
//! is ready, never what it is. Results run ahead and never asked for are counted and dropped.

use super::{run_unit, Sweep, UnitResult};
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};

/// A unit of a pipeline: the caller's tag for its sweep (e.g. a point's index) and the unit
/// number in that sweep. Tags must name one sweep each.
pub type UnitKey = (usize, u64);

/// How much ran ahead (scheduling only: it varies with the thread count and timing).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunAhead {
    /// Units started ahead of a request.
    pub started: u64,
    /// Of those, units whose result was never asked for.
    pub unused: u64,
}

#[derive(Default)]
struct Queues<'s> {
    required: VecDeque<(UnitKey, &'s Sweep)>,
    ahead: VecDeque<(UnitKey, &'s Sweep)>,
    running: HashSet<UnitKey>,
    /// Keys of the units started from `ahead` and not (yet) asked for.
    started_ahead: HashSet<UnitKey>,
    started_ahead_count: u64,
    used_ahead: u64,
    done: HashMap<UnitKey, UnitResult>,
    closed: bool,
}

/// Workers of a thread pool running units for one caller; see the module docs.
pub struct Pipeline<'s> {
    queues: Mutex<Queues<'s>>,
    changed: Condvar,
    /// False when the caller runs on a thread of the pool itself (the pool's threads then do
    /// not serve the pipeline and [`Pipeline::run`] runs the required units in place).
    workers: bool,
}

impl<'s> Pipeline<'s> {
    fn lock(&self) -> MutexGuard<'_, Queues<'s>> {
        self.queues.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn wait<'g>(&self, guard: MutexGuard<'g, Queues<'s>>) -> MutexGuard<'g, Queues<'s>> {
        self.changed.wait(guard).unwrap_or_else(PoisonError::into_inner)
    }

    /// One worker: required units first, then units ahead, until the pipeline closes.
    fn work(&self) {
        let mut q = self.lock();
        loop {
            let next = match q.required.pop_front() {
                Some(job) => Some((job, false)),
                None => q.ahead.pop_front().map(|job| (job, true)),
            };
            let Some(((key, sweep), ahead)) = next else {
                if q.closed {
                    return;
                }
                q = self.wait(q);
                continue;
            };
            if q.done.contains_key(&key) || q.running.contains(&key) {
                continue;
            }
            q.running.insert(key);
            if ahead {
                q.started_ahead.insert(key);
                q.started_ahead_count += 1;
            }
            drop(q);
            // `run_unit` catches the episode's panics: a worker never unwinds here.
            let result = run_unit(sweep, key.1);
            q = self.lock();
            q.running.remove(&key);
            q.done.insert(key, result);
            self.changed.notify_all();
        }
    }

    /// Runs the units `required` (results in their order, each key once) and leaves `ahead`
    /// queued behind them, replacing what was queued ahead before; results run ahead for
    /// units neither required now nor queued ahead again are dropped.
    pub fn run(&self, required: &[(UnitKey, &'s Sweep)], ahead: &[(UnitKey, &'s Sweep)]) -> Vec<UnitResult> {
        if !self.workers {
            return required.iter().map(|&(key, sweep)| run_unit(sweep, key.1)).collect();
        }
        let mut q = self.lock();
        for &(key, sweep) in required {
            if !q.done.contains_key(&key) && !q.running.contains(&key) {
                q.required.push_back((key, sweep));
            }
        }
        q.ahead = ahead.iter().copied().collect();
        self.changed.notify_all();
        let mut out = Vec::with_capacity(required.len());
        let mut used_ahead = 0;
        for (key, _) in required {
            loop {
                if let Some(r) = q.done.remove(key) {
                    if q.started_ahead.remove(key) {
                        used_ahead += 1;
                    }
                    out.push(r);
                    break;
                }
                q = self.wait(q);
            }
        }
        q.used_ahead += used_ahead;
        let keep: HashSet<UnitKey> = ahead.iter().map(|(k, _)| *k).collect();
        q.done.retain(|k, _| keep.contains(k));
        out
    }

    /// Stops the workers after the units they are running; what ran ahead unused is counted.
    fn close(&self) -> RunAhead {
        let mut q = self.lock();
        q.closed = true;
        q.required.clear();
        q.ahead.clear();
        self.changed.notify_all();
        RunAhead {
            started: q.started_ahead_count,
            unused: q.started_ahead_count - q.used_ahead,
        }
    }
}

/// Closes the pipeline when the caller's closure ends, even by a panic (the workers would
/// otherwise wait for work forever and the scope would never end).
struct CloseOnDrop<'p, 's>(&'p Pipeline<'s>, Option<RunAhead>);

impl Drop for CloseOnDrop<'_, '_> {
    fn drop(&mut self) {
        if self.1.is_none() {
            self.1 = Some(self.0.close());
        }
    }
}

/// Runs `f` with a [`Pipeline`] served by every thread of `pool` (when the caller is not one
/// of them), and returns its result and what ran ahead.
pub fn with_pipeline<'s, R>(pool: &rayon::ThreadPool, f: impl FnOnce(&Pipeline<'s>) -> R) -> (R, RunAhead) {
    let pipeline = Pipeline {
        queues: Mutex::new(Queues::default()),
        changed: Condvar::new(),
        workers: pool.current_thread_index().is_none(),
    };
    if !pipeline.workers {
        return (f(&pipeline), RunAhead::default());
    }
    pool.in_place_scope(|scope| {
        for _ in 0..pool.current_num_threads() {
            scope.spawn(|_| pipeline.work());
        }
        let mut guard = CloseOnDrop(&pipeline, None);
        let r = f(&pipeline);
        let stats = guard.0.close();
        guard.1 = Some(stats);
        (r, stats)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::thread_pool;

    fn resolver(path: &str) -> Result<String, std::io::Error> {
        std::fs::read_to_string(format!("{}/sweeps/{path}", env!("CARGO_MANIFEST_DIR")))
    }

    /// The row of a unit as the tables record it, without its wall time.
    fn row(r: &UnitResult) -> String {
        format!("{:?}", (r.unit, r.cell, r.failure, &r.error, &r.metrics, &r.lyapunov))
    }

    #[test]
    fn units_run_ahead_or_not_give_the_results_of_units_run_one_by_one_issue15() {
        // Two "points" (sweeps differing in the yaw-rate offset), 6 frames per episode.
        let text = |offset: f64| {
            format!(
                "name = \"p\"\nscenes = [\"scenes/two_lanes.json\"]\nreplicates = 64\nframe_limit = 6\n\
                 [axes]\nyaw_rate_offset = [{offset}]\nyaw_rate_sigma = [0.05]\n"
            )
        };
        let sweeps: Vec<Sweep> = [0.0, 0.2]
            .iter()
            .map(|&o| Sweep::from_toml(&text(o), "p.toml", &resolver).expect("valid"))
            .collect();
        let pool = thread_pool(2).expect("pool");
        // Rounds as a validation asks them: each point's next units, with a varying look size,
        // and the next look queued ahead (some of it never asked for when a point "closes").
        let looks: [&[(usize, u64)]; 5] = [
            &[(0, 5), (1, 7)],
            &[(0, 3), (1, 1)],
            &[(1, 9)],
            &[(0, 4)],
            &[(0, 2), (1, 2)],
        ];
        let ((rows, order), ahead) = with_pipeline(&pool, |p| {
            let mut next = [0u64; 2];
            let (mut rows, mut order) = (Vec::new(), Vec::new());
            for look in looks {
                let required: Vec<_> = look
                    .iter()
                    .flat_map(|&(point, count)| (next[point]..next[point] + count).map(move |u| ((point, u), point)))
                    .collect();
                for &(point, count) in look {
                    next[point] += count;
                }
                let ahead: Vec<_> = (0..2)
                    .flat_map(|point| (next[point]..next[point] + 4).map(move |u| ((point, u), point)))
                    .collect();
                let with = |v: &[(UnitKey, usize)]| v.iter().map(|&(k, s)| (k, &sweeps[s])).collect::<Vec<_>>();
                let results = p.run(&with(&required), &with(&ahead));
                rows.extend(results.iter().map(row));
                order.extend(required.iter().map(|&(k, _)| k));
            }
            (rows, order)
        });
        let one_by_one: Vec<String> = order
            .iter()
            .map(|&(point, u)| row(&run_unit(&sweeps[point], u)))
            .collect();
        assert_eq!(rows, one_by_one);
        assert!(ahead.unused <= ahead.started, "{ahead:?}");
        // Called from a thread of the pool itself: the units run in place, the same results.
        let in_pool = pool.install(|| {
            with_pipeline(&pool, |p| {
                p.run(&[((0, 3), &sweeps[0]), ((1, 0), &sweeps[1])], &[((0, 4), &sweeps[0])])
            })
        });
        assert_eq!(
            in_pool.0.iter().map(row).collect::<Vec<_>>(),
            vec![one_by_one[3].clone(), one_by_one[5].clone()]
        );
        assert_eq!(in_pool.1, RunAhead::default());
    }
}
