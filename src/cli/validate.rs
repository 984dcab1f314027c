//! `driftsweep validate` (sensor-spec validation) and `driftsweep limit` (adaptive limit
//! search): flags, files, progress and exit codes. The statistics and the verdict live in the
//! library (`driftsweep::validation`, `driftsweep::stats`).

use super::{bad, classified, runtime, Failure};
use anyhow::{anyhow, Context};
use driftsweep::results::run_dir::{create_run_dir_guard, write_json, LoadedSweep, RunContext, RunState, Shard};
use driftsweep::validation::limit::{self, LimitSettings};
use driftsweep::validation::{self, report, run, Overrides, Verdict};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Sensor spec file (TOML, see sweeps/specs/paper_baseline.toml).
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// Worker threads (0 = one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Output folder (default results/validate-<name>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Override requirement.p_max, in (0, 0.5).
    #[arg(long, allow_negative_numbers = true)]
    p_max: Option<f64>,
    /// Override requirement.confidence, in (0.5, 1).
    #[arg(long, allow_negative_numbers = true)]
    confidence: Option<f64>,
    /// Override requirement.indifference (the rate the PASS test must tell from p_max), in (0, p_max).
    #[arg(long, allow_negative_numbers = true)]
    indifference: Option<f64>,
    /// Override budget.interior_points (quasi-random interior points), in [0, 1000].
    #[arg(long, allow_negative_numbers = true)]
    interior_points: Option<i64>,
    /// Override budget.batch (episodes per point per look), in [1, 100000].
    #[arg(long, allow_negative_numbers = true)]
    batch: Option<i64>,
    /// Override budget.max_episodes (all episodes, search included), in [1, 100000000].
    #[arg(long, allow_negative_numbers = true)]
    max_episodes: Option<i64>,
    /// Override budget.max_minutes (wall-clock budget), in (0, 100000].
    #[arg(long, allow_negative_numbers = true)]
    max_minutes: Option<f64>,
    /// Override search.generations (0: no worst-point search), in [0, 100].
    #[arg(long, allow_negative_numbers = true)]
    search_generations: Option<i64>,
    /// Test only this scene of the spec (its file name without .json).
    #[arg(long)]
    scene: Option<String>,
    /// Also draw the worst point's replayed episode into OUT/worst-episode (views, GIFs, plots).
    #[arg(long)]
    render_worst: bool,
}

impl ValidateArgs {
    /// The flags that override spec keys, as (key, flag, value).
    fn overrides(&self) -> Overrides {
        let float = |v: Option<f64>| v.map(toml::Value::Float);
        let int = |v: Option<i64>| v.map(toml::Value::Integer);
        let given = [
            ("requirement.p_max", "p-max", float(self.p_max)),
            ("requirement.confidence", "confidence", float(self.confidence)),
            ("requirement.indifference", "indifference", float(self.indifference)),
            ("budget.interior_points", "interior-points", int(self.interior_points)),
            ("budget.batch", "batch", int(self.batch)),
            ("budget.max_episodes", "max-episodes", int(self.max_episodes)),
            ("budget.max_minutes", "max-minutes", float(self.max_minutes)),
            ("search.generations", "search-generations", int(self.search_generations)),
        ];
        let given = given
            .into_iter()
            .filter_map(|(key, flag, v)| Some((key.to_string(), flag.to_string(), v?)));
        Overrides(given.collect())
    }
}

/// Reads the files a point sweep names (absolute or relative to the working directory).
fn read_file(p: &str) -> Result<String, String> {
    std::fs::read_to_string(p).map_err(|e| format!("reading {p}: {e}"))
}

pub fn validate(args: ValidateArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&args.spec)
        .with_context(|| format!("reading spec file {}", args.spec.display()))
        .map_err(bad)?;
    let file = args.spec.display().to_string();
    let base = args.spec.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut spec = validation::parse(&text, &file, &base, &args.overrides()).map_err(classified)?;
    if let Some(only) = &args.scene {
        if !run::retain_scene(&mut spec, only) {
            return Err(bad(anyhow!("--scene: `{only}` is not one of the spec's scenes")));
        }
    }
    let pool = super::pool(args.threads)?;
    let scene_sweeps = run::scene_sweeps(&spec, &read_file).map_err(classified)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("validate-{}", spec.name)));
    create_run_dir_guard(&out).map_err(classified)?;
    crate::errln!("{}", report::header_line(&spec));
    let started = Instant::now();
    let clock = || started.elapsed().as_secs_f64();
    let (v, wall_s, ahead) =
        run::validate_with_budget(&spec, &scene_sweeps, &pool, &clock, &mut |l| crate::errln!("{l}"));
    crate::errln!(
        "episodes run ahead of their round: {} ({} not used)",
        ahead.started,
        ahead.unused
    );
    for line in report::undecided_lines(&spec, &v) {
        crate::errln!("{line}");
    }
    let dir = out.join("worst");
    let worst = run::worst_replay(
        &v,
        &dir.display().to_string(),
        &out.join("replay").display().to_string(),
    );
    let scene = &spec.scenes[v.points[v.worst].scene];
    let point = spec.point_sweep(scene, &worst.values, worst.unit + 1, spec.master_seed);
    let loaded = LoadedSweep::from_spec(&point, &run::point_file_name(&spec), Path::new("")).map_err(|e| {
        match classified(e) {
            Failure::BadInput(e) => bad(anyhow!("spec file {}: {e:#}", spec.file)),
            other => other,
        }
    })?;
    // A folder inside the checked output folder: failing here is a runtime failure, not bad input.
    create_run_dir_guard(&dir).map_err(|e| runtime(anyhow!(e)))?;
    let (host, now) = (super::host_name(), super::now_rfc3339());
    let run = RunContext {
        shard: Shard::WHOLE,
        threads: pool.current_num_threads(),
        host: &host,
        started: &now,
        updated: &now,
    };
    let m = loaded.manifest(&run, RunState::Validate, 0);
    m.write(&dir).map_err(classified)?;
    if args.render_worst {
        render_worst(&loaded.sweep, worst.unit, &out.join("worst-episode"))?;
    }
    write_json(
        &out.join("validate.json"),
        &report::report_json(&spec, &v, &worst, wall_s),
    )
    .map_err(classified)?;
    let md = report::report_md(&spec, &v, &worst.command, wall_s, args.render_worst);
    driftsweep::results::run_dir::write_atomic(&out.join("validate.md"), md.as_bytes()).map_err(classified)?;
    let json_path = out.join("validate.json").display().to_string();
    crate::outln!(
        "{}",
        report::summary_line(&spec, &v, wall_s, &json_path, &worst.command)
    );
    match v.verdict {
        Verdict::Pass => Ok(()),
        Verdict::Fail => Err(Failure::Verdict(1)),
        Verdict::Inconclusive => Err(Failure::Verdict(3)),
    }
}

/// Replays the worst point's episode and draws it into `pictures`.
fn render_worst(sweep: &driftsweep::sweep::Sweep, unit: u64, pictures: &Path) -> Result<(), Failure> {
    let ep = driftsweep::sweep::run_episode(sweep, unit, true)
        .map_err(|e| runtime(anyhow!("worst point, unit {unit}: {e}")))?;
    super::prepare_out_dir(pictures)?;
    let (cell, replicate) = sweep.unit(unit);
    let unit_scene = driftsweep::sweep::scenario_runs::unit_scene(sweep, &sweep.cell(cell), replicate)
        .map_err(|e| runtime(anyhow!("worst point, unit {unit}: {e}")))?;
    super::render(pictures, &ep, &unit_scene.road, sweep.mode, &sweep.scenes[0].scene.name)
}

#[derive(clap::Args, Debug)]
pub struct LimitArgs {
    /// Scene file.
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// The axis to search along (e.g. yaw_rate_offset).
    #[arg(long)]
    axis: String,
    /// Bracket: the limit is sought in [lo, hi] (failure rate assumed to grow with the value).
    #[arg(long, allow_negative_numbers = true)]
    lo: f64,
    #[arg(long, allow_negative_numbers = true)]
    hi: f64,
    #[arg(long, default_value_t = 0.05)]
    p_max: f64,
    /// Error rates of each sequential decision.
    #[arg(long, default_value_t = 0.05)]
    alpha: f64,
    /// Stop when the bracket is this narrow (in the axis unit).
    #[arg(long, default_value_t = 0.005)]
    tolerance: f64,
    /// Episodes per batch of the sequential test.
    #[arg(long, default_value_t = 20)]
    batch: u64,
    /// Largest number of episodes per tested value.
    #[arg(long, default_value_t = 400)]
    max_episodes: u64,
    /// Fixed values of the other axes, e.g. --fixed speed_sigma=0.1 --fixed yaw_rate_sigma=0.03.
    #[arg(long, value_name = "AXIS=VALUE")]
    fixed: Vec<String>,
    /// Planner profile: `reference` (the default of every command), `clean` or a profile TOML file.
    #[arg(long, default_value = driftsweep::profile::DEFAULT_PROFILE, value_name = "reference|clean|FILE")]
    profile: String,
    #[arg(long, default_value = "planned_plus_noise")]
    estimator: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Where to write limit.json (default results/limit-<scene>-<axis>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Adaptive stability-limit search (`driftsweep::validation::limit`): the flags checked, the
/// files resolved, the search run and `limit.json` written.
pub fn limit(args: LimitArgs) -> Result<(), Failure> {
    let settings = LimitSettings {
        axis: args.axis.clone(),
        lo: args.lo,
        hi: args.hi,
        p_max: args.p_max,
        alpha: args.alpha,
        tolerance: args.tolerance,
        batch: args.batch,
        max_episodes: args.max_episodes,
        fixed: args.fixed.clone(),
        profile: args.profile.clone(),
        estimator: args.estimator.clone(),
        seed: args.seed,
    };
    settings.check().map_err(classified)?;
    let pool = super::pool(args.threads)?;
    let scene_abs = std::fs::canonicalize(&args.scene)
        .with_context(|| format!("reading scene file {}", args.scene.display()))
        .map_err(bad)?;
    settings.fixed_axes().map_err(classified)?;
    let profile = if driftsweep::profile::Profile::preset(&args.profile).is_some() {
        args.profile.clone()
    } else {
        std::fs::canonicalize(&args.profile)
            .map(|p| p.display().to_string())
            .map_err(|e| bad(anyhow!("--profile {}: {e}", args.profile)))?
    };
    let scene_name = args
        .scene
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let scene = scene_abs.display().to_string();
    let search = limit::search_limit(&settings, &scene, &profile, &pool, &read_file, &mut |l| {
        crate::errln!("{l}")
    })
    .map_err(classified)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("limit-{scene_name}-{}", args.axis)));
    create_run_dir_guard(&out).map_err(classified)?;
    write_json(
        &out.join("limit.json"),
        &limit::limit_report(&settings, &scene_name, &search),
    )
    .map_err(classified)?;
    let json_path = out.join("limit.json").display().to_string();
    crate::outln!("{}", limit::limit_summary(&settings, &scene_name, &search, &json_path));
    Ok(())
}
