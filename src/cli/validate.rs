//! `driftsweep validate` (sensor-spec validation) and `driftsweep limit` (adaptive limit
//! search), on top of the sweep runner and its seeding.

use super::sweep::{write_json, LoadedSweep};
use super::{bad, runtime, Failure};
use anyhow::{anyhow, Context};
use driftsweep::results::run_dir::{create_run_dir_guard, MANIFEST};
use driftsweep::stats::{halton, sequential_point_test, zero_failure_sample_size, PointVerdict};
use driftsweep::sweep::{run_units, thread_pool, AxisKind, Sweep};
use serde_json::json;
use std::path::{Path, PathBuf};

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
    /// Override the requirement's p_max.
    #[arg(long)]
    p_max: Option<f64>,
    /// Override the requirement's confidence.
    #[arg(long)]
    confidence: Option<f64>,
    /// Override the number of quasi-random interior points.
    #[arg(long)]
    interior_points: Option<u64>,
    /// Test only this scene of the spec (its file name without .json).
    #[arg(long)]
    scene: Option<String>,
}

const SPEC_KEYS: &[&str] = &[
    "name",
    "scenes",
    "profile",
    "estimator",
    "mode",
    "master_seed",
    "frame_limit",
    "box",
    "requirement",
    "budget",
];

struct Spec {
    name: String,
    scenes: Vec<String>,
    header: String,
    bounds: Vec<(AxisKind, f64)>,
    p_max: f64,
    alpha: f64,
    interior_points: u64,
    batch: u64,
    cap: Option<u64>,
}

fn key_err(file: &str, key: &str, problem: impl std::fmt::Display) -> Failure {
    bad(anyhow!("spec file {file}: key `{key}`: {problem}"))
}

fn parse_spec(text: &str, file: &str) -> Result<Spec, Failure> {
    let t: toml::Table = toml::from_str(text).map_err(|e| bad(anyhow!("spec file {file}: {e}")))?;
    for k in t.keys() {
        if !SPEC_KEYS.contains(&k.as_str()) {
            return Err(key_err(
                file,
                k,
                format!("unknown key; accepted: {}", SPEC_KEYS.join(", ")),
            ));
        }
    }
    let name = t
        .get("name")
        .and_then(|v| v.as_str())
        .ok_or_else(|| key_err(file, "name", "missing or not a string"))?
        .to_string();
    let scenes: Vec<String> = t
        .get("scenes")
        .and_then(|v| v.as_array())
        .ok_or_else(|| key_err(file, "scenes", "missing or not a list of scene files"))?
        .iter()
        .map(|v| {
            v.as_str()
                .map(str::to_string)
                .ok_or_else(|| key_err(file, "scenes", "entries must be strings"))
        })
        .collect::<Result<_, _>>()?;
    if scenes.is_empty() {
        return Err(key_err(file, "scenes", "give at least one scene"));
    }
    // The sweep-file header shared by every test point (validated by the sweep parser).
    let mut header = String::new();
    for k in ["profile", "estimator", "mode"] {
        if let Some(v) = t.get(k) {
            header.push_str(&format!("{k} = {v}\n"));
        }
    }
    for k in ["master_seed", "frame_limit"] {
        if let Some(v) = t.get(k) {
            header.push_str(&format!("{k} = {v}\n"));
        }
    }
    let num = |v: &toml::Value, key: &str| -> Result<f64, Failure> {
        v.as_float()
            .or_else(|| v.as_integer().map(|i| i as f64))
            .filter(|x| x.is_finite())
            .ok_or_else(|| key_err(file, key, "must be a finite number"))
    };
    let bx = t
        .get("box")
        .and_then(|v| v.as_table())
        .ok_or_else(|| key_err(file, "box", "missing table of bounds"))?;
    let mut bounds = Vec::new();
    for (k, v) in bx {
        let key = format!("box.{k}");
        let kind = AxisKind::ALL.into_iter().find(|a| a.name() == k).ok_or_else(|| {
            key_err(
                file,
                &key,
                format!(
                    "unknown parameter; accepted: {}",
                    AxisKind::ALL.map(|a| a.name()).join(", ")
                ),
            )
        })?;
        let b = num(v, &key)?;
        if !(0.0..=10.0).contains(&b) {
            return Err(key_err(file, &key, format!("the bound must be in [0, 10], got {b}")));
        }
        bounds.push((kind, b));
    }
    let req = t
        .get("requirement")
        .and_then(|v| v.as_table())
        .ok_or_else(|| key_err(file, "requirement", "missing table"))?;
    let p_max = num(
        req.get("p_max")
            .ok_or_else(|| key_err(file, "requirement.p_max", "missing"))?,
        "requirement.p_max",
    )?;
    if !(p_max > 0.0 && p_max < 1.0) {
        return Err(key_err(
            file,
            "requirement.p_max",
            format!("must be in (0, 1), got {p_max}"),
        ));
    }
    let confidence = match req.get("confidence") {
        Some(v) => num(v, "requirement.confidence")?,
        None => 0.95,
    };
    if !(confidence > 0.5 && confidence < 1.0) {
        return Err(key_err(
            file,
            "requirement.confidence",
            format!("must be in (0.5, 1), got {confidence}"),
        ));
    }
    let budget = t.get("budget").and_then(|v| v.as_table()).cloned().unwrap_or_default();
    let int = |k: &str, default: i64, lo: i64, hi: i64| -> Result<i64, Failure> {
        match budget.get(k) {
            None => Ok(default),
            Some(v) => v.as_integer().filter(|i| (lo..=hi).contains(i)).ok_or_else(|| {
                key_err(
                    file,
                    &format!("budget.{k}"),
                    format!("must be an integer in [{lo}, {hi}]"),
                )
            }),
        }
    };
    let interior_points = int("interior_points", 4, 0, 1000)? as u64;
    let batch = int("batch", 20, 1, 100_000)? as u64;
    let cap = int("max_episodes_per_point", 0, 0, 10_000_000)? as u64;
    Ok(Spec {
        name,
        scenes,
        header,
        bounds,
        p_max,
        alpha: 1.0 - confidence,
        interior_points,
        batch,
        cap: (cap > 0).then_some(cap),
    })
}

/// Test points of a spec box: every corner, the centre, and Halton interior points.
fn box_points(bounds: &[(AxisKind, f64)], interior: u64) -> Vec<(String, Vec<f64>)> {
    let is_signed = |k: AxisKind| {
        matches!(
            k,
            AxisKind::SpeedOffset | AxisKind::YawRateOffset | AxisKind::SpeedScaleError | AxisKind::YawRateScaleError
        )
    };
    let range = |k: AxisKind, b: f64| if is_signed(k) { (-b, b) } else { (0.0, b) };
    let d = bounds.len();
    let mut points = Vec::new();
    for mask in 0..(1u64 << d) {
        let v: Vec<f64> = bounds
            .iter()
            .enumerate()
            .map(|(i, &(k, b))| {
                if mask >> i & 1 == 1 {
                    range(k, b).1
                } else {
                    range(k, b).0
                }
            })
            .collect();
        points.push(("corner".to_string(), v));
    }
    points.push((
        "centre".to_string(),
        bounds
            .iter()
            .map(|&(k, b)| {
                let (lo, hi) = range(k, b);
                0.5 * (lo + hi)
            })
            .collect(),
    ));
    const PRIMES: [u64; 8] = [2, 3, 5, 7, 11, 13, 17, 19];
    for i in 1..=interior {
        points.push((
            "interior".to_string(),
            bounds
                .iter()
                .enumerate()
                .map(|(j, &(k, b))| {
                    let (lo, hi) = range(k, b);
                    lo + (hi - lo) * halton(i, PRIMES[j % 8])
                })
                .collect(),
        ));
    }
    // Corners that coincide (a bound of 0) are tested once.
    let mut unique: Vec<(String, Vec<f64>)> = Vec::new();
    for p in points {
        if !unique.iter().any(|q| q.1 == p.1) {
            unique.push(p);
        }
    }
    unique
}

pub fn validate(args: ValidateArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&args.spec)
        .with_context(|| format!("reading spec file {}", args.spec.display()))
        .map_err(bad)?;
    let file = args.spec.display().to_string();
    let mut spec = parse_spec(&text, &file)?;
    if let Some(p) = args.p_max {
        if !(p > 0.0 && p < 1.0) {
            return Err(bad(anyhow!("--p-max: must be in (0, 1), got {p}")));
        }
        spec.p_max = p;
    }
    if let Some(c) = args.confidence {
        if !(c > 0.5 && c < 1.0) {
            return Err(bad(anyhow!("--confidence: must be in (0.5, 1), got {c}")));
        }
        spec.alpha = 1.0 - c;
    }
    if let Some(n) = args.interior_points {
        spec.interior_points = n;
    }
    if let Some(only) = &args.scene {
        spec.scenes
            .retain(|s| Path::new(s).file_stem().is_some_and(|f| f == only.as_str()));
        if spec.scenes.is_empty() {
            return Err(bad(anyhow!("--scene: `{only}` is not one of the spec's scenes")));
        }
    }
    let base = args.spec.parent().map(Path::to_path_buf).unwrap_or_default();
    let points = box_points(&spec.bounds, spec.interior_points);
    let tests = (points.len() * spec.scenes.len()) as f64;
    let alpha = spec.alpha / tests; // Bonferroni over every (scene, point)
    let cap = spec.cap.unwrap_or_else(|| zero_failure_sample_size(spec.p_max, alpha));
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("validate-{}", spec.name)));
    create_run_dir_guard(&out).map_err(|e| bad(anyhow!(e)))?;
    let pool = thread_pool(args.threads).map_err(|e| runtime(anyhow!(e)))?;
    crate::errln!(
        "{}: {} points × {} scenes, Bonferroni α = {:.2e}, up to {cap} episodes per point in batches of {}",
        spec.name,
        points.len(),
        spec.scenes.len(),
        alpha,
        spec.batch
    );
    let mut results = Vec::new();
    let mut worst: Option<(f64, LoadedSweep, u64, usize)> = None;
    let mut episodes = 0;
    for scene in &spec.scenes {
        for (kind, values) in &points {
            let mut sweep_text = format!(
                "name = \"{}_point\"\nscenes = [\"{scene}\"]\nreplicates = {cap}\nchunk_units = {}\n{}",
                spec.name, spec.batch, spec.header
            );
            sweep_text.push_str("[axes]\n");
            for ((k, _), v) in spec.bounds.iter().zip(values) {
                sweep_text.push_str(&format!("{} = [{v:?}]\n", k.name()));
            }
            let loaded =
                super::sweep::load_sweep_text(&sweep_text, &format!("{file} (point)"), &base).map_err(|e| match e {
                    Failure::BadInput(e) => bad(anyhow!("spec file {file}: {e:#}")),
                    other => other,
                })?;
            let sweep: &Sweep = &loaded.sweep;
            let result = sequential_point_test(
                |k| {
                    let first = k * spec.batch;
                    let units: Vec<u64> = (first..(first + spec.batch).min(cap)).collect();
                    run_units(sweep, &units, &pool)
                        .iter()
                        .map(|r| r.metrics.outcome.is_failure())
                        .collect()
                },
                spec.p_max,
                alpha,
                cap,
            );
            episodes += result.n;
            let rate = result.failures as f64 / result.n.max(1) as f64;
            let params: Vec<serde_json::Value> = spec
                .bounds
                .iter()
                .zip(values)
                .map(|((k, _), v)| json!({"axis": k.name(), "value": v}))
                .collect();
            crate::errln!(
                "  {scene} {kind} {:?}: {:?} after {} episodes ({} failures, one-sided CP [{:.3}, {:.3}])",
                values,
                result.verdict,
                result.n,
                result.failures,
                result.lower,
                result.upper
            );
            results.push(json!({
                "scene": scene, "kind": kind, "parameters": params, "verdict": format!("{:?}", result.verdict).to_uppercase(),
                "episodes": result.n, "failures": result.failures, "failure_rate": rate,
                "cp_lower": result.lower, "cp_upper": result.upper, "first_failing_unit": result.first_failure,
            }));
            if result.verdict == PointVerdict::Fail && worst.as_ref().is_none_or(|w| rate > w.0) {
                let index = results.len() - 1;
                worst = Some((rate, loaded, result.first_failure.unwrap_or(0), index));
            }
        }
    }
    let verdicts: Vec<&str> = results.iter().filter_map(|r| r["verdict"].as_str()).collect();
    let verdict = if verdicts.contains(&"FAIL") {
        "FAIL"
    } else if verdicts.iter().all(|v| *v == "PASS") {
        "PASS"
    } else {
        "INCONCLUSIVE"
    };
    let mut report = json!({
        "spec": spec.name, "spec_file": file, "verdict": verdict, "p_max": spec.p_max, "confidence": 1.0 - spec.alpha,
        "bonferroni_alpha": alpha, "episodes_per_point_cap": cap, "episodes": episodes, "points": results,
    });
    if let Some((rate, loaded, unit, index)) = &worst {
        let dir = out.join("worst");
        create_run_dir_guard(&dir).map_err(|e| runtime(anyhow!(e)))?;
        let m = super::sweep::manifest(
            loaded,
            driftsweep::results::run_dir::Shard::WHOLE,
            pool.current_num_threads(),
            &super::now_rfc3339(),
            "validate",
            0,
        );
        write_json(&dir.join(MANIFEST), &m)?;
        report["worst"] = json!({
            "point": report["points"][*index].clone(), "failure_rate": rate, "replay_unit": unit,
            "replay": format!("driftsweep replay {} --unit {unit} --out {}", dir.display(), out.join("replay").display()),
        });
    }
    write_json(&out.join("validate.json"), &report)?;
    crate::outln!(
        "{}: {verdict} ({} points, {episodes} episodes; failure rate <= {} at {:.0} % confidence, Bonferroni-corrected). Wrote {}.{}",
        spec.name,
        results.len(),
        spec.p_max,
        100.0 * (1.0 - spec.alpha),
        out.join("validate.json").display(),
        report["worst"]["replay"].as_str().map(|r| format!(" Worst point: replay with `{r}`.")).unwrap_or_default()
    );
    match verdict {
        "PASS" => Ok(()),
        "FAIL" => Err(Failure::Verdict(1)),
        _ => Err(Failure::Verdict(3)),
    }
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
    let valid = args.p_max > 0.0
        && args.p_max < 0.5
        && args.alpha > 0.0
        && args.alpha < 0.5
        && args.lo < args.hi
        && args.tolerance > 0.0
        && args.lo.is_finite()
        && args.hi.is_finite();
    if !valid {
        return Err(bad(anyhow!(
            "need 0 < --p-max < 0.5, 0 < --alpha < 0.5, --lo < --hi and --tolerance > 0"
        )));
    }
    let scene_abs = std::fs::canonicalize(&args.scene)
        .with_context(|| format!("reading scene file {}", args.scene.display()))
        .map_err(bad)?;
    let mut fixed_text = String::new();
    for f in &args.fixed {
        let (k, v) = f
            .split_once('=')
            .ok_or_else(|| bad(anyhow!("--fixed: expected AXIS=VALUE, got `{f}`")))?;
        let v: f64 = v
            .parse()
            .map_err(|_| bad(anyhow!("--fixed {k}: `{v}` is not a number")))?;
        fixed_text.push_str(&format!("{k} = [{v:?}]\n"));
    }
    let profile = if driftsweep::profile::Profile::preset(&args.profile).is_some() {
        args.profile.clone()
    } else {
        std::fs::canonicalize(&args.profile)
            .map(|p| p.display().to_string())
            .map_err(|e| bad(anyhow!("--profile {}: {e}", args.profile)))?
    };
    let pool = thread_pool(args.threads).map_err(|e| runtime(anyhow!(e)))?;
    let scene_name = args
        .scene
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut failure: Option<Failure> = None;
    let mut decide = |v: f64| -> (Option<SprtDecision>, u64) {
        let text = format!(
            "name = \"limit\"\nscenes = [{:?}]\nprofile = {profile:?}\nestimator = {:?}\nreplicates = {}\nmaster_seed = {}\n[axes]\n{} = [{v:?}]\n{fixed_text}",
            scene_abs.display().to_string(), args.estimator, args.max_episodes, args.seed, args.axis
        );
        let loaded = match super::sweep::load_sweep_text(&text, "limit", Path::new("/")) {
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
                sprt.update(r.metrics.outcome.is_failure());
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
