//! `driftsweep sweep`, `merge` and `replay`: running sweep files into results folders, with
//! progress, resume, shards and bit-exact replays.

use super::status::{CliEnv, Progress};
use super::{bad, classified, runtime, Failure};
use anyhow::{anyhow, Context};
pub use driftsweep::results::run_dir::LoadedSweep;
use driftsweep::results::run_dir::{
    replay_unit, Manifest, MergePlan, Notice, RunContext, RunState, Shard, StoredRow, SweepRun,
};
use driftsweep::sweep::{ResolveError, SweepSpec, MAX_UNITS_WITHOUT_FORCE};
use std::path::{Path, PathBuf};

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
    if let Some(spec) = &args.shard {
        Shard::parse(spec).map_err(classified)
    } else if let Some(count) = args.shard_count {
        let (var, value) = INDEX_VARS
            .iter()
            .find_map(|v| std::env::var(v).ok().map(|x| (*v, x)))
            .ok_or_else(|| bad(anyhow!("--shard-count: none of {} is set", INDEX_VARS.join(", "))))?;
        Shard::from_variable(count, var, &value).map_err(classified)
    } else {
        Ok(Shard::WHOLE)
    }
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
    let read = |p: &str| {
        let path = base.join(p);
        std::fs::read_to_string(&path).map_err(|e| ResolveError::new(format!("reading {}: {e}", path.display())))
    };
    LoadedSweep::from_text(text, file_name, &read).map_err(classified)
}

/// Loads a sweep built in code (its TOML text is what the manifest records), referenced files
/// relative to `base`.
pub fn load_sweep_spec(spec: &SweepSpec, file_name: &str, base: &Path) -> Result<LoadedSweep, Failure> {
    let text = spec.to_toml().map_err(runtime)?;
    load_sweep_text(&text, file_name, base)
}

/// The manifest of a loaded sweep in `run` at `status`.
pub fn manifest(loaded: &LoadedSweep, run: &RunContext<'_>, status: RunState, units_done: u64) -> Manifest {
    loaded.manifest(run, status, units_done)
}

pub fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), Failure> {
    driftsweep::results::run_dir::write_json(path, v).map_err(classified)
}

/// Says what opening a results folder found.
fn print_notice(n: Notice) {
    match n {
        Notice::Rebuilding { out } => crate::errln!(
            "{} already holds this sweep, complete: rebuilding its tables and report",
            out.display()
        ),
        Notice::BadChunk { rows, problem } => {
            crate::errln!("chunk {} {}: running it again", rows.display(), problem.describe())
        }
        Notice::Resuming { out, done, chunks } => {
            crate::errln!("resuming {}: {done} of {chunks} chunks already done", out.display())
        }
    }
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
    let env = CliEnv::new();
    let mut run =
        SweepRun::open(&loaded, &out, shard, threads, args.resume, &env, &mut print_notice).map_err(classified)?;
    let units_in_shard = run.units_in_shard();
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
    let mut progress = Progress::new(units_in_shard, run.units_at_start());
    let mut show = |results: &[_]| {
        progress.add(results);
        std::ops::ControlFlow::Continue(())
    };
    run.run_remaining(&pool, &mut show).map_err(classified)?;
    progress.finish();
    let elapsed = run.elapsed_s();
    if shard.count > 1 {
        run.complete_shard().map_err(classified)?;
        crate::outln!(
            "{}: shard {}/{} done ({} units in {:.1} s). Merge all shards with: driftsweep merge <shard folders> --out results/{}",
            sweep.name, shard.index, shard.count, units_in_shard, elapsed, sweep.name
        );
        return Ok(());
    }
    let summary = run.finalize_tables().map_err(classified)?;
    let images = driftsweep::report::write_report(&out).map_err(|e| run.fail(e).map_or_else(classified, classified))?;
    let peak = super::peak_rss_mib();
    run.complete(peak).map_err(classified)?;
    let ran = run.units_done() - run.units_at_start();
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

pub fn merge(args: MergeArgs) -> Result<(), Failure> {
    let plan = MergePlan::check(&args.dirs).map_err(classified)?;
    let (name, count) = (plan.sweep.name.clone(), plan.shards());
    let out = args.out.unwrap_or_else(|| PathBuf::from("results").join(&name));
    let env = CliEnv::new();
    let mut merge = plan.open(&out, &env).map_err(classified)?;
    let summary = merge.finalize_tables().map_err(classified)?;
    driftsweep::report::write_report(&out).map_err(|e| merge.fail(e).map_or_else(classified, classified))?;
    merge.complete(&summary).map_err(classified)?;
    crate::outln!(
        "{name}: merged {count} shards: {} units in {} cells, {} failures, {} errors. Wrote {}/episodes.{{csv,parquet}}, cells.{{csv,parquet}}.",
        summary.units,
        summary.cells,
        summary.failures,
        summary.errors,
        out.display()
    );
    Ok(())
}

pub fn replay(args: ReplayArgs) -> Result<(), Failure> {
    let r = replay_unit(&args.dir, args.unit, &args.out, args.render).map_err(classified)?;
    let verdict = match r.stored {
        StoredRow::Identical => "identical to the stored row",
        StoredRow::Different => "DIFFERENT from the stored row",
        StoredRow::Missing => "no stored row to compare (episodes.csv not found)",
    };
    crate::outln!(
        "unit {} (cell {}, replicate {}, scene {}): outcome {} after {} frames; {verdict}. Wrote {}/trace.csv, summary.json, row.csv{}.",
        args.unit,
        r.cell,
        r.replicate,
        r.scene_name,
        r.metrics.outcome.name(),
        r.metrics.frames,
        args.out.display(),
        if r.wrote_scene_json { ", scene.json" } else { "" }
    );
    if args.render {
        let name = format!("{} unit {}", r.scene_name, args.unit);
        super::render(&args.out, &r.episode, &r.road, r.sweep.mode, &name)?;
    }
    if r.stored == StoredRow::Different {
        return Err(classified(driftsweep::results::ResultsError::NotReproduced {
            unit: args.unit,
        }));
    }
    Ok(())
}
