//! `driftsweep validate` (sensor-spec validation) and `driftsweep limit` (adaptive limit
//! search): flags, files, progress and exit codes. The statistics and the verdict live in the
//! library (`driftsweep::validation`, `driftsweep::stats`).

use super::sweep::{write_json, LoadedSweep};
use super::{bad, runtime, Failure};
use anyhow::{anyhow, Context};
use driftsweep::results::run_dir::{create_run_dir_guard, RunContext, RunState, Shard};
use driftsweep::sweep::{run_units, AxisKind, AxisSpec, AxisValues, SweepSpec};
use driftsweep::validation::{self, Overrides, PointStatus, Spec, SpecMode, Validation, Verdict};
use serde_json::json;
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
        let mut o = Vec::new();
        let mut f = |key: &str, flag: &str, v: Option<toml::Value>| {
            if let Some(v) = v {
                o.push((key.to_string(), flag.to_string(), v));
            }
        };
        f("requirement.p_max", "p-max", self.p_max.map(toml::Value::Float));
        f(
            "requirement.confidence",
            "confidence",
            self.confidence.map(toml::Value::Float),
        );
        f(
            "requirement.indifference",
            "indifference",
            self.indifference.map(toml::Value::Float),
        );
        f(
            "budget.interior_points",
            "interior-points",
            self.interior_points.map(toml::Value::Integer),
        );
        f("budget.batch", "batch", self.batch.map(toml::Value::Integer));
        f(
            "budget.max_episodes",
            "max-episodes",
            self.max_episodes.map(toml::Value::Integer),
        );
        f(
            "budget.max_minutes",
            "max-minutes",
            self.max_minutes.map(toml::Value::Float),
        );
        f(
            "search.generations",
            "search-generations",
            self.search_generations.map(toml::Value::Integer),
        );
        Overrides(o)
    }
}

/// Loads the sweep of one point (its texts recorded for a manifest).
fn load_point(spec: &Spec, scene: &str, values: &[f64], replicates: u64) -> Result<LoadedSweep, Failure> {
    let point = spec.point_sweep(scene, values, replicates, spec.master_seed);
    super::sweep::load_sweep_spec(&point, &format!("{} (point sweep)", spec.file), Path::new("")).map_err(|e| match e {
        Failure::BadInput(e) => bad(anyhow!("spec file {}: {e:#}", spec.file)),
        other => other,
    })
}

pub fn validate(args: ValidateArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&args.spec)
        .with_context(|| format!("reading spec file {}", args.spec.display()))
        .map_err(bad)?;
    let file = args.spec.display().to_string();
    let base = args.spec.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut spec = validation::parse(&text, &file, &base, &args.overrides()).map_err(bad)?;
    if let Some(only) = &args.scene {
        spec.scenes
            .retain(|s| Path::new(s).file_stem().is_some_and(|f| f == only.as_str()));
        if spec.scenes.is_empty() {
            return Err(bad(anyhow!("--scene: `{only}` is not one of the spec's scenes")));
        }
    }
    let pool = super::pool(args.threads)?;
    let zeros = vec![0.0; spec.bounds.len()];
    let scene_sweeps = spec
        .scenes
        .iter()
        .map(|s| load_point(&spec, s, &zeros, 1).map(|l| l.sweep))
        .collect::<Result<Vec<_>, _>>()?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("validate-{}", spec.name)));
    create_run_dir_guard(&out).map_err(|e| bad(anyhow!(e)))?;
    let mode = match &spec.mode {
        SpecMode::WorstCase => "worst case".to_string(),
        SpecMode::Fleet(d) => format!("fleet ({})", d.describe()),
    };
    crate::errln!(
        "{}: {mode}, {} scene(s), p_max {} at {:.1} % confidence, indifference zone [{}, {}], batches of {}",
        spec.name,
        spec.scenes.len(),
        spec.p_max,
        100.0 * (1.0 - spec.alpha),
        spec.p_indifferent,
        spec.p_max,
        spec.budget.batch
    );
    let started = Instant::now();
    let mut last = Instant::now();
    let deadline_s = spec.budget.max_minutes.map(|m| m * 60.0);
    let v = validation::validate(&spec, &scene_sweeps, &pool, |episodes| {
        let elapsed = started.elapsed().as_secs_f64();
        if last.elapsed().as_secs_f64() >= 5.0 {
            last = Instant::now();
            crate::errln!(
                "progress: {episodes} episodes in {elapsed:.0} s ({:.1} episodes/s)",
                episodes as f64 / elapsed.max(1e-9)
            );
        }
        deadline_s.is_none_or(|d| elapsed < d)
    });
    let wall_s = started.elapsed().as_secs_f64();
    for p in v.points.iter().filter(|p| p.status == PointStatus::Undecided) {
        crate::errln!(
            "  undecided: {} after {} episodes ({} failures, interval [{:.4}, {:.4}]); needs about {} more",
            point_label(&spec, p),
            p.test.n,
            p.test.failures,
            p.interval.0,
            p.interval.1,
            p.still_needed.unwrap_or(0)
        );
    }
    let worst = &v.points[v.worst];
    let (unit, values) = worst.first_failure.clone().unwrap_or_else(|| (0, worst.values.clone()));
    let loaded = load_point(&spec, &spec.scenes[worst.scene], &values, unit + 1)?;
    let dir = out.join("worst");
    create_run_dir_guard(&dir).map_err(|e| runtime(anyhow!(e)))?;
    let (host, now) = (super::host_name(), super::now_rfc3339());
    let run = RunContext {
        shard: Shard::WHOLE,
        threads: pool.current_num_threads(),
        host: &host,
        started: &now,
        updated: &now,
    };
    let m = super::sweep::manifest(&loaded, &run, RunState::Validate, 0);
    m.write(&dir).map_err(|e| runtime(anyhow!(e)))?;
    let replay = format!(
        "driftsweep replay {} --unit {unit} --render --out {}",
        dir.display(),
        out.join("replay").display()
    );
    if args.render_worst {
        let sweep = &loaded.sweep;
        let ep = driftsweep::sweep::run_episode(sweep, unit, true)
            .map_err(|e| runtime(anyhow!("worst point, unit {unit}: {e}")))?;
        let pictures = out.join("worst-episode");
        super::prepare_out_dir(&pictures)?;
        let (cell, replicate) = sweep.unit(unit);
        let unit_scene = driftsweep::scenario_runs::unit_scene(sweep, &sweep.cell(cell), replicate)
            .map_err(|e| runtime(anyhow!("worst point, unit {unit}: {e}")))?;
        super::render(
            &pictures,
            &ep,
            &unit_scene.road,
            sweep.mode,
            &sweep.scenes[0].scene.name,
        )?;
    }
    let report = report_json(&spec, &mode, &v, &replay, unit, &values, wall_s);
    write_json(&out.join("validate.json"), &report)?;
    super::write_atomic(
        &out.join("validate.md"),
        report_md(&spec, &mode, &v, &replay, wall_s, args.render_worst).as_bytes(),
    )
    .map_err(Failure::Runtime)?;
    crate::outln!(
        "{}: {} ({mode}; {} points, {} episodes of which {} in the search, {wall_s:.0} s). {} Wrote {} and validate.md. Worst point: replay with `{replay}`.",
        spec.name,
        v.verdict.name(),
        v.points.len(),
        v.search_episodes + v.confirm_episodes,
        v.search_episodes,
        why(&spec, &v),
        out.join("validate.json").display(),
    );
    match v.verdict {
        Verdict::Pass => Ok(()),
        Verdict::Fail => Err(Failure::Verdict(1)),
        Verdict::Inconclusive => Err(Failure::Verdict(3)),
    }
}

/// Why the verdict is what it is, in one sentence.
fn why(spec: &Spec, v: &Validation) -> String {
    let conf = 100.0 * (1.0 - spec.alpha);
    match v.verdict {
        Verdict::Pass => format!(
            "Every tested point's own anytime-valid test shows its failure rate below {} at {conf:.1} % confidence (intersection–union test: no multiplicity correction needed).",
            spec.p_max
        ),
        Verdict::Fail => format!(
            "{} point(s) exceed p_max = {} with family-wise error ≤ {:.3} (Holm over {} points).",
            v.points.iter().filter(|p| p.status == PointStatus::Fail).count(),
            spec.p_max,
            spec.alpha,
            v.points.len()
        ),
        Verdict::Inconclusive => {
            let open: Vec<&validation::PointOutcome> =
                v.points.iter().filter(|p| p.status == PointStatus::Undecided).collect();
            let need: u64 = open.iter().filter_map(|p| p.still_needed).sum();
            format!(
                "The budget ({}) ran out with {} point(s) undecided; they need about {need} more episodes in all (see validate.md).",
                if v.stopped_by_caller {
                    format!("{} minutes", spec.budget.max_minutes.unwrap_or(0.0))
                } else {
                    format!("{} episodes", v.max_episodes)
                },
                open.len()
            )
        }
    }
}

fn point_label(spec: &Spec, p: &validation::PointOutcome) -> String {
    let scene = Path::new(&spec.scenes[p.scene])
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    if p.values.is_empty() {
        return format!("{scene} fleet");
    }
    let v: Vec<String> = spec
        .bounds
        .iter()
        .zip(&p.values)
        .map(|((k, _), v)| format!("{}={v:.4}", k.name()))
        .collect();
    format!("{scene} {} [{}]", p.kind, v.join(", "))
}

fn report_json(
    spec: &Spec,
    mode: &str,
    v: &Validation,
    replay: &str,
    unit: u64,
    values: &[f64],
    wall_s: f64,
) -> serde_json::Value {
    let axes = |vals: &[f64]| -> Vec<serde_json::Value> {
        spec.bounds
            .iter()
            .zip(vals)
            .map(|((k, _), x)| json!({"axis": k.name(), "unit": k.unit(), "value": x}))
            .collect()
    };
    let points: Vec<serde_json::Value> = v
        .points
        .iter()
        .map(|p| {
            json!({
                "scene": spec.scenes[p.scene], "kind": p.kind, "parameters": axes(&p.values),
                "verdict": p.status.name(), "episodes": p.test.n, "failures": p.test.failures,
                "failure_rate": p.test.failures as f64 / p.test.n.max(1) as f64,
                "interval": [p.interval.0, p.interval.1], "fail_p_value": p.test.fail_p_value(),
                "episodes_still_needed": p.still_needed, "first_failing_unit": p.first_failure.as_ref().map(|f| f.0),
            })
        })
        .collect();
    let searches: Vec<serde_json::Value> = v
        .searches
        .iter()
        .map(|s| json!({"scene": spec.scenes[s.scene], "worst": axes(&s.worst), "score": s.score, "points_scored": s.points_scored, "episodes": s.episodes}))
        .collect();
    json!({
        "spec": spec.name, "spec_file": spec.file, "mode": mode, "verdict": v.verdict.name(), "why": why(spec, v),
        "p_max": spec.p_max, "confidence": 1.0 - spec.alpha, "indifference": [spec.p_indifferent, spec.p_max],
        "box": spec.bounds.iter().map(|(k, b)| { let (lo, hi) = validation::spec::axis_range(*k, *b); json!({"axis": k.name(), "unit": k.unit(), "lo": lo, "hi": hi}) }).collect::<Vec<_>>(),
        "method": "per point: Robbins' beta-binomial mixture martingales, one-sided (prior Beta(1, 1/indifference - 1) truncated to each side of p_max), anytime-valid; PASS: every point's own level-alpha test (intersection-union); FAIL: Holm over the points' anytime-valid p-values",
        "episodes": v.search_episodes + v.confirm_episodes, "search_episodes": v.search_episodes,
        "max_episodes": v.max_episodes, "wall_s": wall_s, "search": searches, "search_skipped": v.search_skipped, "points": points,
        "worst": {"point": worst_label(spec, v), "replay_unit": unit, "parameters": axes(values), "replay": replay},
    })
}

fn worst_label(spec: &Spec, v: &Validation) -> String {
    point_label(spec, &v.points[v.worst])
}

fn report_md(spec: &Spec, mode: &str, v: &Validation, replay: &str, wall_s: f64, rendered: bool) -> String {
    let mut md = format!(
        "# Validation of `{}`: {}\n\n{}\n\n- Spec file: `{}`; mode: {mode}.\n- Requirement: failure rate ≤ {} at {:.1} % confidence; indifference zone [{}, {}].\n- Episodes: {} ({} in the worst-point search), budget {} episodes{}; {wall_s:.0} s.\n\n## Box\n\n| parameter | from | to |\n|---|---|---|\n",
        spec.name,
        v.verdict.name(),
        why(spec, v),
        spec.file,
        spec.p_max,
        100.0 * (1.0 - spec.alpha),
        spec.p_indifferent,
        spec.p_max,
        v.search_episodes + v.confirm_episodes,
        v.search_episodes,
        v.max_episodes,
        spec.budget.max_minutes.map(|m| format!(" or {m} minutes")).unwrap_or_default(),
    );
    for (k, b) in &spec.bounds {
        let (lo, hi) = validation::spec::axis_range(*k, *b);
        md.push_str(&format!("| {} | {lo} {u} | {hi} {u} |\n", k.name(), u = k.unit()));
    }
    if let Some(why) = &v.search_skipped {
        md.push_str(&format!("\n## Worst-point search\n\nSkipped: {why}.\n"));
    }
    if !v.searches.is_empty() {
        md.push_str("\n## Worst-point search\n\nCross-entropy search on common-random-number replicates (severity: 1 per failure, else 0.5·exp(−gap/0.5 m)).\n\n| scene | worst point found | score | points | episodes |\n|---|---|---|---|---|\n");
        for s in &v.searches {
            let vals: Vec<String> = s.worst.iter().map(|x| format!("{x:.4}")).collect();
            md.push_str(&format!(
                "| {} | [{}] | {:.3} | {} | {} |\n",
                spec.scenes[s.scene],
                vals.join(", "),
                s.score,
                s.points_scored,
                s.episodes
            ));
        }
    }
    md.push_str("\n## Points\n\nIntervals are anytime-valid one-sided bounds at level α each.\n\n| point | verdict | episodes | failures | interval | still needed |\n|---|---|---|---|---|---|\n");
    for p in &v.points {
        md.push_str(&format!(
            "| {} | {} | {} | {} | [{:.4}, {:.4}] | {} |\n",
            point_label(spec, p),
            p.status.name(),
            p.test.n,
            p.test.failures,
            p.interval.0,
            p.interval.1,
            p.still_needed.map(|n| format!("≈ {n}")).unwrap_or_default()
        ));
    }
    md.push_str(&format!(
        "\n## Worst point\n\n{}\n\nReplay it (and draw it) with\n\n    {replay}\n",
        worst_label(spec, v)
    ));
    if rendered {
        md.push_str("\n![the worst point's episode](worst-episode/world.gif)\n\nIn the ego frame: [ego.gif](worst-episode/ego.gif); sensors: [sensors.png](worst-episode/sensors.png).\n");
    }
    md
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
    #[arg(long, default_value = "clean")]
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

/// Adaptive stability-limit search: bisection whose decisions come from Wald's SPRT of
/// p_max/2 against 2·p_max on batches of episodes, run by the sweep runner with its seeding.
pub fn limit(args: LimitArgs) -> Result<(), Failure> {
    use driftsweep::stats::{bisect_limit, Sprt, SprtDecision};
    check_limit_flags(&args)?;
    let pool = super::pool(args.threads)?;
    let scene_abs = std::fs::canonicalize(&args.scene)
        .with_context(|| format!("reading scene file {}", args.scene.display()))
        .map_err(bad)?;
    let fixed = fixed_axes(&args.fixed)?;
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
    let mut failure: Option<Failure> = None;
    let mut decide = |v: f64| -> (Option<SprtDecision>, u64) {
        let point = limit_point(&args, &scene_abs.display().to_string(), &profile, &fixed, v);
        let loaded = match super::sweep::load_sweep_spec(&point, "limit", Path::new("/")) {
            Ok(l) => l,
            Err(e) => {
                failure.get_or_insert(e);
                return (None, 0);
            }
        };
        let mut sprt = Sprt::new(args.p_max / 2.0, 2.0 * args.p_max, args.alpha, args.alpha);
        let mut next = 0;
        while sprt.decision().is_none() && next < args.max_episodes {
            let units: Vec<u64> = (next..(next + args.batch).min(args.max_episodes)).collect();
            next += units.len() as u64;
            for r in run_units(&loaded.sweep, &units, &pool) {
                sprt.update(r.failure);
            }
        }
        crate::errln!(
            "  {} = {v:.5}: {:?} after {} episodes ({} failures)",
            args.axis,
            sprt.decision(),
            sprt.n,
            sprt.failures
        );
        (sprt.decision(), sprt.n)
    };
    let search = bisect_limit(args.lo, args.hi, args.tolerance, 40, &mut decide);
    if let Some(f) = failure {
        return Err(f);
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("limit-{scene_name}-{}", args.axis)));
    create_run_dir_guard(&out).map_err(|e| bad(anyhow!(e)))?;
    let steps: Vec<serde_json::Value> = search
        .steps
        .iter()
        .map(|s| json!({"value": s.value, "decision": s.decision.map(|d| format!("{d:?}").to_lowercase()), "episodes": s.episodes}))
        .collect();
    let report = json!({
        "scene": scene_name, "axis": args.axis, "p_max": args.p_max, "alpha": args.alpha, "fixed": args.fixed,
        "profile": args.profile, "bracket": [search.lo, search.hi], "decisions": steps, "episodes": search.episodes,
        "method": "bisection; each decision is Wald's SPRT of p_max/2 against 2 p_max on batches of episodes",
    });
    write_json(&out.join("limit.json"), &report)?;
    crate::outln!(
        "{scene_name}: the {} limit (failure rate crossing {}) lies in [{:.5}, {:.5}] after {} decisions and {} episodes. Wrote {}.",
        args.axis,
        args.p_max,
        search.lo,
        search.hi,
        search.steps.len(),
        search.episodes,
        out.join("limit.json").display()
    );
    Ok(())
}

/// Every flag of `limit` range-checked before any work, naming the flag and its range.
fn check_limit_flags(args: &LimitArgs) -> Result<(), Failure> {
    AxisKind::ALL
        .into_iter()
        .find(|a| a.name() == args.axis)
        .ok_or_else(|| {
            bad(anyhow!(
                "--axis: unknown `{}`; accepted: {}",
                args.axis,
                AxisKind::ALL.map(|a| a.name()).join(", ")
            ))
        })?;
    let open_unit = |flag: &str, x: f64, hi: f64| -> Result<f64, Failure> {
        if x.is_finite() && x > 0.0 && x < hi {
            Ok(x)
        } else {
            Err(bad(anyhow!("--{flag}: must be a number in (0, {hi}), got {x}")))
        }
    };
    open_unit("p-max", args.p_max, 0.5)?;
    open_unit("alpha", args.alpha, 0.5)?;
    super::check_flag("lo", args.lo, -50.0, 50.0, "(the axis unit)")?;
    super::check_flag("hi", args.hi, -50.0, 50.0, "(the axis unit)")?;
    if args.lo >= args.hi {
        return Err(bad(anyhow!("--lo must be below --hi, got [{}, {}]", args.lo, args.hi)));
    }
    if !(args.tolerance.is_finite() && args.tolerance > 0.0 && args.tolerance <= args.hi - args.lo) {
        return Err(bad(anyhow!(
            "--tolerance: must be in (0, hi - lo] = (0, {}], got {}",
            args.hi - args.lo,
            args.tolerance
        )));
    }
    let int_flag = |flag: &str, x: u64, lo: u64, hi: u64| -> Result<u64, Failure> {
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(bad(anyhow!("--{flag}: must be an integer in [{lo}, {hi}], got {x}")))
        }
    };
    int_flag("batch", args.batch, 1, 100_000)?;
    int_flag("max-episodes", args.max_episodes, 1, 1_000_000)?;
    Ok(())
}

/// `--fixed AXIS=VALUE` flags as one-value axes.
fn fixed_axes(flags: &[String]) -> Result<Vec<AxisSpec>, Failure> {
    let mut fixed = Vec::new();
    for f in flags {
        let (k, v) = f
            .split_once('=')
            .ok_or_else(|| bad(anyhow!("--fixed: expected AXIS=VALUE, got `{f}`")))?;
        let v: f64 = v
            .parse()
            .map_err(|_| bad(anyhow!("--fixed {k}: `{v}` is not a number")))?;
        fixed.push(AxisSpec {
            key: k.to_string(),
            values: AxisValues::List(vec![v]),
        });
    }
    Ok(fixed)
}

/// The sweep of one decision of the limit search: `--max-episodes` replicates at `axis = v`.
fn limit_point(args: &LimitArgs, scene: &str, profile: &str, fixed: &[AxisSpec], v: f64) -> SweepSpec {
    let mut axes = vec![AxisSpec {
        key: args.axis.clone(),
        values: AxisValues::List(vec![v]),
    }];
    axes.extend(fixed.iter().cloned());
    SweepSpec {
        name: "limit".to_string(),
        scenes: vec![scene.to_string()],
        profile: Some(profile.to_string()),
        estimator: Some(args.estimator.clone()),
        replicates: args.max_episodes,
        master_seed: Some(args.seed),
        axes,
        ..SweepSpec::default()
    }
}
