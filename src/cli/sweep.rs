//! `driftsweep sweep`, `merge` and `replay`: running sweep files into results folders, with
//! progress, resume, shards and bit-exact replays.

use super::status::{CliEnv, Progress};
use super::{bad, classified, Failure};
use anyhow::anyhow;
use driftsweep::results::run_dir::{replay_unit, LoadedSweep, MergePlan, Notice, Shard, StoredRow, SweepRun};
use driftsweep::sweep::MAX_UNITS_WITHOUT_FORCE;
use std::path::PathBuf;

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
    let loaded = LoadedSweep::read(&args.file).map_err(classified)?;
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
        crate::outln!("{}", run.shard_done_line(elapsed));
        return Ok(());
    }
    let summary = run.finalize_tables().map_err(classified)?;
    let images = driftsweep::report::write_report(&out).map_err(|e| run.fail(e).map_or_else(classified, classified))?;
    let peak = super::peak_rss_mib();
    run.complete(peak).map_err(classified)?;
    crate::outln!("{}", run.done_line(&summary, elapsed, images.len(), peak));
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
