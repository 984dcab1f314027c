//! Sensor-spec validation through the real binary (small budgets and relaxed requirements, so
//! the suite stays fast), bad specs and flags (exit 2 naming file, key or flag and range), and a
//! fuzz-style property test of the spec parser on the shipped specs.

use crate::support::root;
use crate::sweep::{bin, ok, scratch};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::Output;

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).expect("json")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// A copy of a shipped spec with absolute scene paths, edited by `edit`, in `dir`.
fn spec_variant(dir: &Path, shipped: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("sweeps/specs").join(shipped))
        .expect("shipped spec")
        .replace("\"../scenes/", &format!("\"{}/sweeps/scenes/", root().display()));
    let file = dir.join(shipped);
    std::fs::write(&file, edit(text)).expect("write spec");
    file
}

#[test]
fn validate_passes_a_relaxed_paper_baseline_and_writes_validate_md() {
    let out = scratch("validate-pass");
    let o = bin()
        .args(["validate", "sweeps/specs/paper_baseline.toml"])
        .args(["--p-max", "0.3", "--confidence", "0.8", "--interior-points", "0"])
        .args([
            "--search-generations",
            "0",
            "--batch",
            "10",
            "--scene",
            "two_lanes",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&out.join("validate.json"));
    assert_eq!(v["verdict"], "PASS");
    let points = v["points"].as_array().expect("points");
    assert_eq!(points.len(), 17, "16 corners and the centre");
    assert!(points.iter().all(|p| p["verdict"] == "PASS"));
    // Intersection–union: each point at its own α, so the intervals' upper ends are below p_max.
    assert!(points.iter().all(|p| p["interval"][1].as_f64().expect("upper") <= 0.3));
    let md = std::fs::read_to_string(out.join("validate.md")).expect("validate.md");
    assert!(
        md.contains("# Validation of `paper_baseline`: PASS") && md.contains("| speed_offset | -0.1 m/s | 0.1 m/s |")
    );
    assert!(md.contains("driftsweep replay") && md.contains("## Points"));
}

#[test]
fn validate_fails_a_large_yaw_bias_and_the_worst_unit_replays_as_a_failure() {
    let out = scratch("validate-fail");
    let o = bin()
        .args(["validate", "sweeps/specs/yaw_bias_0p10.toml", "--threads", "2", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&out.join("validate.json"));
    assert_eq!(v["verdict"], "FAIL");
    assert!(v["points"]
        .as_array()
        .expect("points")
        .iter()
        .any(|p| p["verdict"] == "FAIL"));
    assert!(
        v["episodes"].as_u64().expect("episodes") < 400,
        "stops at the first Holm rejection"
    );
    let unit = v["worst"]["replay_unit"].as_u64().expect("unit").to_string();
    let replay = out.join("replay");
    ok(
        bin()
            .args(["replay"])
            .arg(out.join("worst"))
            .args(["--unit", &unit, "--out"])
            .arg(&replay)
            .output()
            .expect("runs"),
        "replay of the worst point",
    );
    let summary = json(&replay.join("summary.json"));
    assert!(summary["failure"].as_bool().expect("bool"), "the replayed unit fails");
    // Byte-identical verdicts, points and search for one thread.
    let one = scratch("validate-fail-1");
    let o = bin()
        .args([
            "validate",
            "sweeps/specs/yaw_bias_0p10.toml",
            "--threads",
            "1",
            "--render-worst",
            "--out",
        ])
        .arg(&one)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let gif = std::fs::read(one.join("worst-episode/world.gif")).expect("the worst episode's picture");
    assert_eq!(&gif[..6], b"GIF89a");
    assert!(std::fs::read_to_string(one.join("validate.md"))
        .expect("md")
        .contains("worst-episode/world.gif"));
    let w = json(&one.join("validate.json"));
    for key in ["points", "search", "worst", "episodes"] {
        let strip = |x: &serde_json::Value| {
            x.to_string()
                .replace(&one.display().to_string(), "")
                .replace(&out.display().to_string(), "")
        };
        assert_eq!(strip(&v[key]), strip(&w[key]), "{key} differs between 1 and 2 threads");
    }
}

#[test]
fn validate_reports_inconclusive_with_exit_code_3_and_what_each_open_point_still_needs() {
    let out = scratch("validate-inconclusive");
    // Too small a budget to show a 1 % failure rate, and no failure either.
    let o = bin()
        .args(["validate", "sweeps/specs/paper_baseline.toml"])
        .args([
            "--p-max",
            "0.01",
            "--indifference",
            "0.005",
            "--max-episodes",
            "60",
            "--interior-points",
            "0",
        ])
        .args(["--search-generations", "0", "--scene", "two_lanes", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v = json(&out.join("validate.json"));
    assert_eq!(v["verdict"], "INCONCLUSIVE");
    assert!(v["episodes"].as_u64().expect("episodes") <= 60);
    assert_eq!(v["search_skipped"], "search.generations = 0");
    let open: Vec<&serde_json::Value> = v["points"]
        .as_array()
        .expect("points")
        .iter()
        .filter(|p| p["verdict"] == "UNDECIDED")
        .collect();
    assert!(!open.is_empty());
    assert!(open
        .iter()
        .all(|p| p["episodes_still_needed"].as_u64().expect("estimate") > 0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("undecided"));
    assert!(stderr(&o).contains("undecided: two_lanes corner ["), "{}", stderr(&o));
    assert!(std::fs::read_to_string(out.join("validate.md"))
        .expect("md")
        .contains("UNDECIDED"));
}

#[test]
fn the_fleet_spec_gives_a_pooled_verdict() {
    let out = scratch("validate-fleet");
    let o = bin()
        .args(["validate", "sweeps/specs/paper_baseline_fleet.toml"])
        .args([
            "--p-max",
            "0.3",
            "--confidence",
            "0.8",
            "--batch",
            "10",
            "--scene",
            "two_lanes",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&out.join("validate.json"));
    assert_eq!(v["verdict"], "PASS");
    assert!(v["mode"].as_str().expect("mode").starts_with("fleet"));
    let points = v["points"].as_array().expect("points");
    assert_eq!(points.len(), 1, "one pooled test per scene");
    assert_eq!(points[0]["kind"], "fleet");
    assert_eq!(v["search_episodes"], 0);
}

/// Runs `validate` on a spec variant and expects exit 2 with every needle in the message.
fn expect_bad_spec(name: &str, shipped: &str, edit: impl Fn(String) -> String, extra: &[&str], needles: &[&str]) {
    let dir = scratch(&format!("bad-spec-{name}"));
    let spec = spec_variant(&dir, shipped, edit);
    let o = bin()
        .arg("validate")
        .arg(&spec)
        .args(extra)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .expect("runs");
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {e}");
    for n in needles {
        assert!(e.contains(n), "{name}: `{n}` missing from: {e}");
    }
    assert!(!e.contains("panicked"), "{name}: {e}");
}

#[test]
fn bad_specs_exit_2_naming_the_file_and_the_key() {
    let spec = "spec file";
    expect_bad_spec(
        "empty-box",
        "yaw_bias_0p10.toml",
        |t| {
            t.replace("yaw_rate_offset = 0.10", "yaw_rate_offset = 0.0")
                .replace("speed_offset = 0.1 ", "speed_offset = 0 ")
        },
        &[],
        &[spec, "yaw_bias_0p10.toml", "`box`", "empty"],
    );
    expect_bad_spec(
        "indifference",
        "paper_baseline.toml",
        |t| t.replace("indifference = 0.025", "indifference = 0.07"),
        &[],
        &[spec, "`requirement.indifference`", "(0, 0.05)"],
    );
    expect_bad_spec(
        "budget-0",
        "paper_baseline.toml",
        |t| t.replace("# max_episodes = 100000", "max_episodes = 0"),
        &[],
        &[spec, "`budget.max_episodes`", "[1, 100000000]"],
    );
    expect_bad_spec(
        "unknown-mode",
        "paper_baseline.toml",
        |t| t.replace("mode = \"worst_case\"", "mode = \"average\""),
        &[],
        &[spec, "`mode`", "worst_case, fleet"],
    );
    expect_bad_spec(
        "wider-than-box",
        "paper_baseline_fleet.toml",
        |t| {
            t.replace(
                "yaw_rate_offset = 0.01, yaw_rate_sigma",
                "yaw_rate_offset = 0.02, yaw_rate_sigma",
            )
        },
        &[],
        &[
            spec,
            "`fleet.three_sigma.yaw_rate_offset`",
            "wider than the box",
            "[0, 0.01]",
        ],
    );
    expect_bad_spec(
        "unknown-key",
        "paper_baseline.toml",
        |t| t.replace("[budget]", "[budget]\nmax_episodes_per_point = 3"),
        &[],
        &[spec, "`budget.max_episodes_per_point`", "accepted"],
    );
}

#[test]
fn validate_flags_go_through_the_range_checks_of_the_keys_they_override() {
    // Regression (issue 10 item 6): --interior-points 100000000 used to be accepted unchecked.
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &["--interior-points", "100000000"],
            &["--interior-points", "budget.interior_points", "[0, 1000]"],
        ),
        (&["--batch", "0"], &["--batch", "budget.batch", "[1, 100000]"]),
        (&["--max-episodes", "0"], &["--max-episodes", "[1, 100000000]"]),
        (&["--max-minutes", "0"], &["--max-minutes", "(0, 100000]"]),
        (&["--p-max", "0.7"], &["--p-max", "requirement.p_max", "(0, 0.5)"]),
        (&["--indifference", "0.05"], &["--indifference", "(0, 0.05)"]),
    ];
    for (flags, needles) in cases {
        let o = bin()
            .args(["validate", "sweeps/specs/paper_baseline.toml", "--out"])
            .arg(scratch("bad-flag").join("o"))
            .args(flags)
            .output()
            .expect("runs");
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {e}");
        for n in needles {
            assert!(e.contains(n), "{flags:?}: `{n}` missing from: {e}");
        }
    }
}

#[test]
fn limit_rejects_a_zero_batch_and_out_of_range_flags_with_exit_2() {
    // Regression (issue 10 item 6): `limit --batch 0` looped forever.
    let base = [
        "limit",
        "--scene",
        "sweeps/scenes/two_lanes.json",
        "--axis",
        "yaw_rate_offset",
        "--lo",
        "0",
        "--hi",
        "0.1",
    ];
    for (flags, needle) in [
        (
            &["--batch", "0"][..],
            "--batch: must be an integer in [1, 100000], got 0",
        ),
        (
            &["--max-episodes", "0"][..],
            "--max-episodes: must be an integer in [1, 1000000]",
        ),
        (&["--tolerance", "0"][..], "--tolerance"),
        (&["--p-max", "0.9"][..], "--p-max: must be a number in (0, 0.5)"),
    ] {
        let o = bin().args(base).args(flags).output().expect("runs");
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flags:?}: {e}");
        assert!(e.contains(needle), "{flags:?}: {e}");
    }
}

/// One mutation of spec text: a byte flip, a dropped or duplicated line, or a number replaced
/// by an extreme.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let lines: Vec<&str> = text.lines().collect();
    match rng.random_range(0..4) {
        0 => {
            let mut bytes = text.as_bytes().to_vec();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..bytes.len());
                bytes[i] = rng.random();
            }
            String::from_utf8_lossy(&bytes).to_string()
        }
        1 => {
            let i = rng.random_range(0..lines.len());
            lines
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, l)| *l)
                .collect::<Vec<_>>()
                .join("\n")
        }
        2 => {
            let i = rng.random_range(0..lines.len());
            let mut l = lines.clone();
            l.insert(i, lines[i]);
            l.join("\n")
        }
        _ => {
            const EXTREMES: [&str; 10] = [
                "0",
                "-1",
                "1e308",
                "-1e308",
                "nan",
                "inf",
                "9223372036854775807",
                "-9223372036854775808",
                "1e-320",
                "0.5",
            ];
            let extreme = EXTREMES[rng.random_range(0..EXTREMES.len())];
            let numbered: Vec<usize> = (0..lines.len())
                .filter(|&i| {
                    lines[i].contains('=')
                        && lines[i]
                            .split('=')
                            .nth(1)
                            .is_some_and(|v| v.trim_start().starts_with(|c: char| c.is_ascii_digit() || c == '-'))
                })
                .collect();
            if numbered.is_empty() {
                return text.to_string();
            }
            let i = numbered[rng.random_range(0..numbered.len())];
            let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            let key = lines[i].split('=').next().unwrap_or("");
            l[i] = format!("{key}= {extreme}");
            l.join("\n")
        }
    }
}

#[test]
fn the_spec_parser_never_panics_on_mutated_shipped_specs() {
    use driftsweep::validation::{parse, Overrides};
    let cases: u64 = std::env::var("DRIFTSWEEP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(600);
    let dir = root().join("sweeps/specs");
    let mut specs: Vec<(String, String)> = std::fs::read_dir(&dir)
        .expect("specs")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.display().to_string(), std::fs::read_to_string(&p).expect("read")))
        .collect();
    specs.sort();
    assert!(specs.len() >= 3);
    for (file, text) in &specs {
        parse(text, file, &dir, &Overrides::default()).unwrap_or_else(|e| panic!("shipped spec {file}: {e}"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut accepted, mut rejected) = (0, 0);
    for case in 0..cases {
        let (file, text) = &specs[(case as usize) % specs.len()];
        let mut t = text.clone();
        for _ in 0..rng.random_range(1..4) {
            t = mutate(&t, &mut rng);
        }
        match std::panic::catch_unwind(|| parse(&t, file, &dir, &Overrides::default())) {
            Ok(Ok(spec)) => {
                accepted += 1;
                // An accepted spec is usable: a non-empty box inside the sweep's ranges.
                assert!(!spec.bounds.is_empty() && spec.p_indifferent > 0.0 && spec.p_indifferent < spec.p_max);
                assert!(spec.budget.batch >= 1 && spec.box_points().len() >= 2);
            }
            Ok(Err(e)) => {
                rejected += 1;
                assert!(e.to_string().contains(file.as_str()), "the error names the file: {e}");
            }
            Err(_) => panic!("case {case}: the parser panicked on:\n{t}"),
        }
    }
    assert!(accepted > 0 && rejected > 0, "{accepted} accepted, {rejected} rejected");
}
