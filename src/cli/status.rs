//! What a sweep's results folder needs from the process (`CliEnv`: the system clock, the host
//! name and the pid, for the manifest and the lock) and the progress drawn while it runs (a
//! bar on a terminal, plain lines in cluster logs). The folder's life itself (lock, resume,
//! status) is `driftsweep::results::run_dir::SweepRun`.

use driftsweep::results::run_dir::RunEnv;
use driftsweep::sweep::UnitResult;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// The process as a [`RunEnv`]: the system clock, `/etc/hostname`, the pid.
pub struct CliEnv {
    started: Instant,
}

impl CliEnv {
    pub fn new() -> Self {
        CliEnv {
            started: Instant::now(),
        }
    }
}

impl RunEnv for CliEnv {
    fn now_rfc3339(&self) -> String {
        super::now_rfc3339()
    }
    fn host(&self) -> String {
        super::host_name()
    }
    fn pid(&self) -> u32 {
        std::process::id()
    }
    fn monotonic_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }
}

/// Progress on a terminal (indicatif) or as plain lines (cluster logs).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    done: u64,
    failures: u64,
    started: Instant,
    last_line: Instant,
    start_done: u64,
}

impl Progress {
    pub fn new(total: u64, done: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} units  {per_sec}  ETA {eta}  {msg}")
                    .expect("a valid template"),
            );
            b.set_position(done);
            b
        });
        Progress {
            bar,
            total,
            done,
            failures: 0,
            started: Instant::now(),
            last_line: Instant::now(),
            start_done: done,
        }
    }

    fn rate(&self) -> f64 {
        (self.done - self.start_done) as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
    }

    pub fn add(&mut self, results: &[UnitResult]) {
        self.done += results.len() as u64;
        self.failures += results.iter().filter(|r| r.failure).count() as u64;
        if let Some(b) = &self.bar {
            b.set_position(self.done);
            b.set_message(format!("failures so far: {}", self.failures));
        } else if self.last_line.elapsed() >= Duration::from_secs(5) || self.done == self.total {
            self.last_line = Instant::now();
            let rate = self.rate();
            let eta = if rate > 0.0 {
                (self.total - self.done) as f64 / rate
            } else {
                f64::NAN
            };
            crate::errln!(
                "progress: {}/{} units ({:.0}%), {:.1} episodes/s, ETA {:.0} s, failures so far {}",
                self.done,
                self.total,
                100.0 * self.done as f64 / self.total.max(1) as f64,
                rate,
                eta,
                self.failures
            );
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
