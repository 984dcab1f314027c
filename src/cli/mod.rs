//! Subcommands of the binary and the helpers they share.

/// `println!` that never fails: a closed stdout (a pipe whose reader went away, a dropped ssh
/// session) is ignored, so that output can never stop the work (issue 10).
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `eprintln!` that never fails (see `outln!`).
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

pub mod bench;
pub mod compare;
pub mod report;
pub mod run;
pub mod status;
pub mod sweep;
pub mod trend;
pub mod validate;

use anyhow::Result;
use std::path::Path;

/// A failure and the exit code it maps to.
pub enum Failure {
    /// Exit code 2.
    BadInput(anyhow::Error),
    /// Exit code 4: the work could not be done (I/O, a full disk, a lost lock), distinct from
    /// every verdict.
    Runtime(anyhow::Error),
    /// A verdict that is not success, already reported (exit code 1 for FAIL / a regression,
    /// 3 for INCONCLUSIVE).
    Verdict(u8),
}

pub fn bad<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::BadInput(e.into())
}

pub fn runtime<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::Runtime(e.into())
}

/// The worker pool of `--threads N` (0 = one per core): more than
/// `driftsweep::sweep::MAX_THREADS` is bad input.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, Failure> {
    driftsweep::sweep::thread_pool(threads).map_err(classified)
}

/// Creates the output folder and proves it is writable before any work is done.
pub fn prepare_out_dir(dir: &Path) -> Result<(), Failure> {
    driftsweep::results::run_dir::create_writable_dir(dir).map_err(classified)
}

/// Peak resident set size of this process [MiB] (VmHWM of /proc/self/status; None elsewhere).
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// UTC time as RFC 3339 (seconds), from the system clock.
pub fn now_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    driftsweep::calendar::rfc3339_utc(secs as i64)
}

/// The machine's host name (best effort).
pub fn host_name() -> String {
    std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".to_string())
}

/// Draws an episode (`--render`) and says what was written.
pub fn render(
    out: &Path,
    ep: &driftsweep::episode::Episode,
    road: &driftsweep::road::Road,
    mode: driftsweep::episode::PlanningMode,
    name: &str,
) -> Result<(), Failure> {
    let r = driftsweep::render::render_episode(out, ep, road, mode, name).map_err(classified)?;
    let files: Vec<String> = r.files.iter().map(|f| f.display().to_string()).collect();
    crate::outln!(
        "Rendered {} frames into {}/frames/{{world,ego}}: {}.",
        ep.records.len(),
        out.display(),
        files.join(", ")
    );
    Ok(())
}

/// A library error as a [`Failure`]: the one mapping from [`driftsweep::error::ErrorClass`] to an
/// exit code (bad input 2, runtime 4).
pub fn classified<E: driftsweep::error::Classify>(e: E) -> Failure {
    match e.class() {
        driftsweep::error::ErrorClass::BadInput => Failure::BadInput(e.into()),
        driftsweep::error::ErrorClass::Runtime => Failure::Runtime(e.into()),
    }
}
