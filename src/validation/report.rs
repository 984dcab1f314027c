//! The texts of a validation (issue 9): the verdict's one-sentence reason, point labels, the
//! progress and summary lines, `validate.json` as a value and `validate.md` as text. Values in,
//! text out; the caller writes the files.

use super::{PointOutcome, PointStatus, Spec, SpecMode, Validation, Verdict};
use serde_json::json;
use std::path::Path;

/// The mode as reports name it: "worst case" or "fleet (…)".
pub fn mode_text(spec: &Spec) -> String {
    match &spec.mode {
        SpecMode::WorstCase => "worst case".to_string(),
        SpecMode::Fleet(d) => format!("fleet ({})", d.describe()),
    }
}

/// The line printed before the work: mode, scenes, requirement and batch size.
pub fn header_line(spec: &Spec) -> String {
    format!(
        "{}: {}, {} scene(s), p_max {} at {:.1} % confidence, indifference zone [{}, {}], batches of {}",
        spec.name,
        mode_text(spec),
        spec.scenes.len(),
        spec.p_max,
        100.0 * (1.0 - spec.alpha),
        spec.p_indifferent,
        spec.p_max,
        spec.budget.batch
    )
}

/// One line per undecided point: its episodes, interval and the episodes it still needs.
pub fn undecided_lines(spec: &Spec, v: &Validation) -> Vec<String> {
    v.points
        .iter()
        .filter(|p| p.status == PointStatus::Undecided)
        .map(|p| {
            format!(
                "  undecided: {} after {} episodes ({} failures, interval [{:.4}, {:.4}]); needs about {} more",
                point_label(spec, p),
                p.test.n,
                p.test.failures,
                p.interval.0,
                p.interval.1,
                p.still_needed.unwrap_or(0)
            )
        })
        .collect()
}

/// The closing line: verdict, counts, why, and where the report and the worst point's replay are.
pub fn summary_line(spec: &Spec, v: &Validation, wall_s: f64, json_path: &str, replay: &str) -> String {
    format!(
        "{}: {} ({}; {} points, {} episodes of which {} in the search, {wall_s:.0} s). {} Wrote {json_path} and validate.md. Worst point: replay with `{replay}`.",
        spec.name,
        v.verdict.name(),
        mode_text(spec),
        v.points.len(),
        v.search_episodes + v.confirm_episodes,
        v.search_episodes,
        why(spec, v),
    )
}

/// Why the verdict is what it is, in one sentence.
pub fn why(spec: &Spec, v: &Validation) -> String {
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
            let open: Vec<&PointOutcome> = v.points.iter().filter(|p| p.status == PointStatus::Undecided).collect();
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

/// "scene kind [axis=value, …]" or "scene fleet".
pub fn point_label(spec: &Spec, p: &PointOutcome) -> String {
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

fn worst_label(spec: &Spec, v: &Validation) -> String {
    point_label(spec, &v.points[v.worst])
}

/// The worst point's replay: the unit of its point sweep and the car's sensor values.
#[derive(Debug, Clone, PartialEq)]
pub struct WorstReplay {
    pub unit: u64,
    pub values: Vec<f64>,
    /// The `driftsweep replay …` command line.
    pub command: String,
}

/// `validate.json` as a value.
pub fn report_json(spec: &Spec, v: &Validation, worst: &WorstReplay, wall_s: f64) -> serde_json::Value {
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
        "spec": spec.name, "spec_file": spec.file, "mode": mode_text(spec), "verdict": v.verdict.name(), "why": why(spec, v),
        "p_max": spec.p_max, "confidence": 1.0 - spec.alpha, "indifference": [spec.p_indifferent, spec.p_max],
        "box": spec.bounds.iter().map(|(k, b)| { let (lo, hi) = super::spec::axis_range(*k, *b); json!({"axis": k.name(), "unit": k.unit(), "lo": lo, "hi": hi}) }).collect::<Vec<_>>(),
        "method": "per point: Robbins' beta-binomial mixture martingales, one-sided (prior Beta(1, 1/indifference - 1) truncated to each side of p_max), anytime-valid; PASS: every point's own level-alpha test (intersection-union); FAIL: Holm over the points' anytime-valid p-values",
        "episodes": v.search_episodes + v.confirm_episodes, "search_episodes": v.search_episodes,
        "max_episodes": v.max_episodes, "wall_s": wall_s, "search": searches, "search_skipped": v.search_skipped, "points": points,
        "worst": {"point": worst_label(spec, v), "replay_unit": worst.unit, "parameters": axes(&worst.values), "replay": worst.command},
    })
}

/// `validate.md` as text; `rendered`: the worst episode was drawn into `worst-episode/`.
pub fn report_md(spec: &Spec, v: &Validation, replay: &str, wall_s: f64, rendered: bool) -> String {
    let mut md = format!(
        "# Validation of `{}`: {}\n\n{}\n\n- Spec file: `{}`; mode: {}.\n- Requirement: failure rate ≤ {} at {:.1} % confidence; indifference zone [{}, {}].\n- Episodes: {} ({} in the worst-point search), budget {} episodes{}; {wall_s:.0} s.\n\n## Box\n\n| parameter | from | to |\n|---|---|---|\n",
        spec.name,
        v.verdict.name(),
        why(spec, v),
        spec.file,
        mode_text(spec),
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
        let (lo, hi) = super::spec::axis_range(*k, *b);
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
