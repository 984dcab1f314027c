//! `driftsweep sweep`, `merge` and `replay`: running sweep files into results folders, with
//! progress, resume, shards and bit-exact replays.

use super::status::{lock_and_check, RunStatus};
use super::{bad, now_rfc3339, runtime, write_atomic, Failure};
use anyhow::{anyhow, Context};
use driftsweep::results::run_dir::{
    chunk_count, chunk_rows_path, chunk_units, create_run_dir_guard, episode_row, episode_schema, finalize,
    remove_chunk, scan_chunks, write_chunk, Manifest, RunContext, RunState, Shard, MANIFEST,
};
use driftsweep::results::table::row_csv;
use driftsweep::results::{summary_json, trace_csv};
use driftsweep::scenario_runs;
use driftsweep::sweep::{measure_unit, run_units, Sweep, SweepSpec, UnitResult, MAX_UNITS_WITHOUT_FORCE};
use serde_json::json;
use std::cell::RefCell;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Sweep file (TOML, see sweeps/smoke.toml).
    #[arg(value_name = "FILE")]
    file: PathBuf,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Results folder (default results/<name>, or results/<name>/shard-I-of-N for a shard).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run only the units u with u mod N = I.
    #[arg(long, value_name = "I/N", conflicts_with = "shard_count")]
    shard: Option<String>,
    /// Run shard I of N with I read from SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX or
    /// AWS_BATCH_JOB_ARRAY_INDEX.
    #[arg(long, value_name = "N")]
    shard_count: Option<u64>,
    /// Continue an interrupted run in the same folder (skips finished chunks).
    #[arg(long)]
    resume: bool,
    /// Allow more than 10^7 units.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The shard folders of one sweep.
    #[arg(value_name = "DIR", required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder (default results/<name>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// A results folder of `driftsweep sweep` (or a shard of it).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// The unit to rerun (unit = cell × replicates + replicate).
    #[arg(long)]
    unit: u64,
    /// Where to write trace.csv, summary.json and row.csv.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Also draw the episode: scene-frame and ego-frame views per frame (PNG and GIF), the sensor
    /// readings and the error box plots.
    #[arg(long)]
    render: bool,
}

/// Environment variables that carry an array-job index, in the order they are tried.
const INDEX_VARS: [&str; 3] = [
    "SLURM_ARRAY_TASK_ID",
    "JOB_COMPLETION_INDEX",
    "AWS_BATCH_JOB_ARRAY_INDEX",
];

fn parse_shard(args: &SweepArgs) -> Result<Shard, Failure> {
    let shard = if let Some(spec) = &args.shard {
        let (i, n) = spec
            .split_once('/')
            .ok_or_else(|| bad(anyhow!("--shard: expected I/N (e.g. 0/3), got `{spec}`")))?;
        let index: u64 = i
            .trim()
            .parse()
            .map_err(|_| bad(anyhow!("--shard: index `{i}` is not a non-negative integer")))?;
        let count: u64 = n
            .trim()
            .parse()
            .map_err(|_| bad(anyhow!("--shard: count `{n}` is not a positive integer")))?;
        Shard { index, count }
    } else if let Some(count) = args.shard_count {
        let (var, value) = INDEX_VARS
            .iter()
            .find_map(|v| std::env::var(v).ok().map(|x| (*v, x)))
            .ok_or_else(|| bad(anyhow!("--shard-count: none of {} is set", INDEX_VARS.join(", "))))?;
        let index = value
            .trim()
            .parse()
            .map_err(|_| bad(anyhow!("{var}=`{value}` is not a non-negative integer")))?;
        Shard { index, count }
    } else {
        Shard::WHOLE
    };
    if shard.count == 0 || shard.index >= shard.count {
        return Err(bad(anyhow!(
            "shard {}/{}: need 0 <= I < N and N >= 1",
            shard.index,
            shard.count
        )));
    }
    Ok(shard)
}

/// A sweep with the texts it was read from (all of them go into the manifest).
pub struct LoadedSweep {
    pub sweep: Sweep,
    pub file: String,
    pub text: String,
    /// Referenced files (scenes, profile) as (path as written, text).
    pub files: Vec<(String, String)>,
}

/// Loads a sweep file, reading referenced files relative to it and recording their texts.
fn load_sweep(file: &Path) -> Result<LoadedSweep, Failure> {
    let text = std::fs::read_to_string(file)
        .with_context(|| format!("reading sweep file {}", file.display()))
        .map_err(bad)?;
    let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
    load_sweep_text(&text, &file.display().to_string(), &base)
}

/// Parses sweep text whose referenced files are relative to `base`, recording their texts.
pub fn load_sweep_text(text: &str, file_name: &str, base: &Path) -> Result<LoadedSweep, Failure> {
    let read: RefCell<Vec<(String, String)>> = RefCell::new(Vec::new());
    let resolver = |p: &str| -> Result<String, String> {
        let path = base.join(p);
        let t = std::fs::read_to_string(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
        read.borrow_mut().push((p.to_string(), t.clone()));
        Ok(t)
    };
    let sweep = Sweep::from_toml(text, file_name, &resolver).map_err(bad)?;
    Ok(LoadedSweep {
        sweep,
        file: file_name.to_string(),
        text: text.to_string(),
        files: read.into_inner(),
    })
}

/// Loads a sweep built in code (its TOML text is what the manifest records), referenced files
/// relative to `base`.
pub fn load_sweep_spec(spec: &SweepSpec, file_name: &str, base: &Path) -> Result<LoadedSweep, Failure> {
    let text = spec.to_toml().map_err(runtime)?;
    load_sweep_text(&text, file_name, base)
}

/// Rebuilds the sweep of a results folder from its manifest (no other file is read).
fn sweep_from_manifest(dir: &Path) -> Result<(Sweep, Manifest), Failure> {
    driftsweep::results::run_dir::sweep_from_manifest(dir).map_err(|e| bad(anyhow!(e)))
}

/// Progress on a terminal (indicatif) or as plain lines (cluster logs).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    done: u64,
    failures: u64,
    started: Instant,
    last_line: Instant,
    start_done: u64,
}

impl Progress {
    fn new(total: u64, done: u64) -> Self {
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

    fn add(&mut self, results: &[UnitResult]) {
        self.done += results.len() as u64;
        self.failures += results.iter().filter(|r| r.failure).count() as u64;
        match &self.bar {
            Some(b) => {
                b.set_position(self.done);
                b.set_message(format!("failures so far: {}", self.failures));
            }
            None => {
                if self.last_line.elapsed() >= Duration::from_secs(5) || self.done == self.total {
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
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}

/// The manifest of a loaded sweep in `run` at `status`.
pub fn manifest(loaded: &LoadedSweep, run: &RunContext<'_>, status: RunState, units_done: u64) -> Manifest {
    Manifest::of_run(
        &loaded.sweep,
        &loaded.file,
        &loaded.text,
        &loaded.files,
        run,
        status,
        units_done,
    )
}

pub fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(v).map_err(runtime)? + "\n";
    write_atomic(path, text.as_bytes()).map_err(Failure::Runtime)
}

pub fn sweep(args: SweepArgs) -> Result<(), Failure> {
    let loaded = load_sweep(&args.file)?;
    let sweep = &loaded.sweep;
    let shard = parse_shard(&args)?;
    if sweep.units() > MAX_UNITS_WITHOUT_FORCE && !args.force {
        return Err(bad(anyhow!(
            "sweep file {}: {} units ({} cells × {} replicates) exceed {MAX_UNITS_WITHOUT_FORCE}; pass --force to run it anyway",
            args.file.display(),
            sweep.units(),
            sweep.cells(),
            sweep.replicates
        )));
    }
    let pool = super::pool(args.threads)?;
    let threads = pool.current_num_threads();
    let out = args.out.clone().unwrap_or_else(|| {
        let base = PathBuf::from("results").join(&sweep.name);
        if shard.count > 1 {
            base.join(format!("shard-{}-of-{}", shard.index, shard.count))
        } else {
            base
        }
    });
    create_run_dir_guard(&out).map_err(|e| bad(anyhow!(e)))?;
    let _lock = lock_and_check(&out)?;
    let previous = previous_manifest(&out, sweep, shard, args.resume)?;
    let done = verified_chunks(&out)?;
    let chunks = chunk_count(sweep, shard);
    let units_in_shard = shard.units(sweep.units());
    let done_units: u64 = done.iter().map(|&k| chunk_units(sweep, shard, k).len() as u64).sum();
    let mut status = RunStatus::new(&loaded, shard, threads, &out, previous.as_ref(), done_units);
    status.write(RunState::Running, done_units)?;
    if !done.is_empty() {
        crate::errln!(
            "resuming {}: {} of {} chunks already done",
            out.display(),
            done.len(),
            chunks
        );
    }
    crate::errln!(
        "{}: {} cells × {} replicates = {} units{} on {} threads → {}",
        sweep.name,
        sweep.cells(),
        sweep.replicates,
        sweep.units(),
        if shard.count > 1 {
            format!(" (shard {}/{}: {} units)", shard.index, shard.count, units_in_shard)
        } else {
            String::new()
        },
        threads,
        out.display()
    );
    let mut progress = Progress::new(units_in_shard, done_units);
    let mut units_done = done_units;
    for k in 0..chunks {
        if done.contains(&k) {
            continue;
        }
        let units = chunk_units(sweep, shard, k);
        let results = run_units(sweep, &units, &pool);
        write_chunk(&out, k, sweep, &results).map_err(|e| runtime(anyhow!(e)))?;
        units_done += results.len() as u64;
        progress.add(&results);
        status.progress(units_done)?;
    }
    progress.finish();
    let elapsed = status.elapsed_s();
    if shard.count > 1 {
        status.write(RunState::Complete, units_done)?;
        crate::outln!(
            "{}: shard {}/{} done ({} units in {:.1} s). Merge all shards with: driftsweep merge <shard folders> --out results/{}",
            sweep.name, shard.index, shard.count, units_in_shard, elapsed, sweep.name
        );
        return Ok(());
    }
    status.write(RunState::Finalizing, units_done)?;
    let summary =
        finalize(&out, std::slice::from_ref(&out), sweep).map_err(|e| status.fail(units_done, runtime(anyhow!(e))))?;
    status.outcome.failures = Some(summary.failures);
    status.outcome.errors = Some(summary.errors);
    let images = write_report(&out).map_err(|e| status.fail(units_done, e))?;
    let peak = super::peak_rss_mib();
    status.outcome.peak_rss_mib = peak;
    status.write(RunState::Complete, units_done)?;
    let ran = units_done - done_units;
    let timing = if ran == 0 {
        "no episode needed running".to_string()
    } else {
        format!(
            "{ran} episodes in {elapsed:.1} s on {threads} threads ({:.1} episodes/s)",
            ran as f64 / elapsed.max(1e-9)
        )
    };
    let timing = match peak {
        Some(mib) => format!("{timing}, peak memory {mib:.1} MiB"),
        None => timing,
    };
    crate::outln!(
        "{}: {} units in {} cells, {} failures ({:.1}%), {} errors; {timing}. Wrote {}/episodes.{{csv,parquet}}, cells.{{csv,parquet}}, manifest.json, report.md, report.html, limits.json and {} heatmaps.",
        sweep.name,
        summary.units,
        summary.cells,
        summary.failures,
        100.0 * summary.failures as f64 / summary.units.max(1) as f64,
        summary.errors,
        out.display(),
        images.len()
    );
    Ok(())
}

/// The manifest already in `out`, checked: the same sweep and shard, and `--resume` unless the
/// run there is complete (then its tables and report are rebuilt). None for a new folder.
fn previous_manifest(out: &Path, sweep: &Sweep, shard: Shard, resume: bool) -> Result<Option<Manifest>, Failure> {
    if !out.join(MANIFEST).exists() {
        return Ok(None);
    }
    let old = Manifest::read(out).map_err(|e| bad(anyhow!(e)))?;
    let same_sweep = old.is_run_of(sweep);
    let same_shard = old.is_shard(shard);
    // Rerunning a finished run of the same sweep only rebuilds its tables and report; an
    // unfinished one is continued only when asked (--resume).
    if same_sweep && same_shard && old.status == RunState::Complete && !resume {
        crate::errln!(
            "{} already holds this sweep, complete: rebuilding its tables and report",
            out.display()
        );
    } else if !resume {
        return Err(bad(anyhow!(
            "{} already holds a run of `{}` (status \"{}\"); pass --resume to continue it, or choose another --out",
            out.display(),
            old.sweep_name,
            old.status.name()
        )));
    }
    if !same_sweep {
        return Err(bad(anyhow!(
            "refusing to resume {}: it was made by a different sweep (hash {} there, {} now: the sweep file, a scene or the profile changed)",
            out.display(),
            old.sweep_hash,
            sweep.hash
        )));
    }
    if !same_shard {
        return Err(bad(anyhow!(
            "refusing to resume {}: it holds shard {}/{}",
            out.display(),
            old.shard.index,
            old.shard.count
        )));
    }
    Ok(Some(old))
}

/// The chunks of `out` that pass their checksum. Bad ones (a run killed while writing them, or
/// files changed or truncated since) are removed, to be run again, and said so.
fn verified_chunks(out: &Path) -> Result<std::collections::BTreeSet<u64>, Failure> {
    let scan = scan_chunks(out).map_err(|e| runtime(anyhow!(e)))?;
    for (k, problem) in &scan.bad {
        crate::errln!(
            "chunk {} {}: running it again",
            chunk_rows_path(out, *k).display(),
            problem.describe()
        );
        remove_chunk(out, *k).map_err(|e| runtime(anyhow!(e)))?;
    }
    Ok(scan.good)
}

pub fn merge(args: MergeArgs) -> Result<(), Failure> {
    let (sweep, first) = sweep_from_manifest(&args.dirs[0])?;
    let count = first.shard.count.max(1);
    let mut seen = vec![false; count as usize];
    for d in &args.dirs {
        let m = Manifest::read(d).map_err(|e| bad(anyhow!(e)))?;
        if m.sweep_hash != first.sweep_hash {
            return Err(bad(anyhow!(
                "{} belongs to another sweep (hash \"{}\" vs \"{}\" in {})",
                d.display(),
                m.sweep_hash,
                first.sweep_hash,
                args.dirs[0].display()
            )));
        }
        if m.shard.count != count {
            return Err(bad(anyhow!(
                "{} is shard {}/{}, the others are of {count}",
                d.display(),
                m.shard.index,
                m.shard.count
            )));
        }
        let i = m.shard.index as usize;
        if i >= seen.len() || seen[i] {
            return Err(bad(anyhow!("{}: shard {i} given twice or out of range", d.display())));
        }
        seen[i] = true;
        if m.status != RunState::Complete {
            return Err(bad(anyhow!(
                "{} is not complete (status \"{}\"); resume it first",
                d.display(),
                m.status.name()
            )));
        }
    }
    if let Some(missing) = seen.iter().position(|s| !s) {
        return Err(bad(anyhow!("shard {missing} of {count} is missing")));
    }
    let out = args.out.unwrap_or_else(|| PathBuf::from("results").join(&sweep.name));
    create_run_dir_guard(&out).map_err(|e| bad(anyhow!(e)))?;
    let _lock = lock_and_check(&out)?;
    let mut m = first.clone();
    m.shard = Shard::WHOLE.into();
    m.merged_from = Some(args.dirs.iter().map(|d| d.display().to_string()).collect());
    m.units_done = sweep.units();
    m.updated = now_rfc3339();
    m.status = RunState::Finalizing;
    let write = |m: &Manifest| m.write(&out).map_err(|e| runtime(anyhow!(e)));
    write(&m)?;
    let finished = finalize(&out, &args.dirs, &sweep)
        .map_err(|e| runtime(anyhow!(e)))
        .and_then(|summary| write_report(&out).map(|_| summary));
    let summary = match finished {
        Ok(summary) => summary,
        Err(e) => {
            m.status = RunState::Failed;
            m.error = Some(e.message());
            write(&m)?;
            return Err(e);
        }
    };
    m.status = RunState::Complete;
    m.failures = Some(summary.failures);
    m.errors = Some(summary.errors);
    m.finished = Some(now_rfc3339());
    write(&m)?;
    crate::outln!(
        "{}: merged {} shards: {} units in {} cells, {} failures, {} errors. Wrote {}/episodes.{{csv,parquet}}, cells.{{csv,parquet}}.",
        sweep.name,
        count,
        summary.units,
        summary.cells,
        summary.failures,
        summary.errors,
        out.display()
    );
    Ok(())
}

pub fn replay(args: ReplayArgs) -> Result<(), Failure> {
    let (sweep, _) = sweep_from_manifest(&args.dir)?;
    if args.unit >= sweep.units() {
        return Err(bad(anyhow!(
            "--unit: must be in [0, {}), got {}",
            sweep.units(),
            args.unit
        )));
    }
    super::prepare_out_dir(&args.out)?;
    let (cell, replicate) = sweep.unit(args.unit);
    let params = sweep.cell(cell);
    let unit_scene = scenario_runs::unit_scene(&sweep, &params, replicate)
        .map_err(|e| runtime(anyhow!("unit {}: {e}", args.unit)))?;
    let (scene, road) = (&*unit_scene.scene, &*unit_scene.road);
    let (result, episode) = measure_unit(&sweep, args.unit, args.render);
    let ep = match episode {
        Some(ep) => ep,
        None => {
            let message = result.error.unwrap_or_default();
            return Err(runtime(anyhow!("unit {}: {message}", args.unit)));
        }
    };
    let metrics = &result.metrics;
    let row = row_csv(&episode_row(&sweep, &result));
    // A drawn scenario is written as the scene file it is (`run --scene` reproduces the unit).
    let scene_json = match &unit_scene.generated {
        Some(g) => {
            let text = serde_json::to_string(&g.file).map_err(|e| runtime(anyhow!("scene.json: {e}")))?;
            write_atomic(&args.out.join("scene.json"), text.as_bytes()).map_err(Failure::Runtime)?;
            ", scene.json"
        }
        None => "",
    };
    let schema = episode_schema(&sweep);
    write_atomic(&args.out.join("trace.csv"), trace_csv(&ep).as_bytes()).map_err(Failure::Runtime)?;
    write_atomic(
        &args.out.join("row.csv"),
        format!("{}\n{row}\n", schema.header()).as_bytes(),
    )
    .map_err(Failure::Runtime)?;
    let settings = json!({
        "sweep": sweep.name, "unit": args.unit, "cell": cell, "replicate": replicate,
        "scene": scene.name, "profile": sweep.profile.to_json(),
        "axes": sweep.axes.iter().zip(&params.values).map(|(a, v)| json!({"name": a.kind.name(), "value": v})).collect::<Vec<_>>(),
        "master_seed": sweep.master_seed,
    });
    write_json(
        &args.out.join("summary.json"),
        &summary_json(&ep, metrics, &sweep.failure, settings),
    )?;
    let stored = driftsweep::results::run_dir::episode_line(&args.dir, args.unit)
        .ok()
        .flatten();
    let verdict = match &stored {
        Some(s) if *s == row => "identical to the stored row",
        Some(_) => "DIFFERENT from the stored row",
        None => "no stored row to compare (episodes.csv not found)",
    };
    crate::outln!(
        "unit {} (cell {cell}, replicate {replicate}, scene {}): outcome {} after {} frames; {verdict}. Wrote {}/trace.csv, summary.json, row.csv{scene_json}.",
        args.unit,
        scene.name,
        metrics.outcome.name(),
        metrics.frames,
        args.out.display()
    );
    if args.render {
        let name = format!("{} unit {}", scene.name, args.unit);
        super::render(&args.out, &ep, road, sweep.mode, &name)?;
    }
    if stored.is_some_and(|s| s != row) {
        return Err(runtime(anyhow!(
            "replay of unit {} does not reproduce the stored row",
            args.unit
        )));
    }
    Ok(())
}

pub use super::report::write_report;
