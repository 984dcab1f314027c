//! Issue 10: fuzz-style property tests of every parser. Random mutations of the shipped files
//! (a byte flipped, a key dropped, a line duplicated, a number replaced by an extreme) must never
//! panic: each parser returns a value or a typed error that names the file. A scene that parses
//! is also built into a road and driven for a few frames with both profiles.
//!
//! The suite runs a fixed number of cases per parser; set `DRIFTSWEEP_FUZZ_CASES=N` for a longer
//! run (`DRIFTSWEEP_FUZZ_CASES=20000 cargo test --release fuzz`).

use crate::support::root;
use driftsweep::episode::{self, EpisodeConfig, EpisodeSeed};
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
use driftsweep::sweep::Sweep;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

/// Cases per parser: 256 in the suite, or `DRIFTSWEEP_FUZZ_CASES`.
fn cases() -> u32 {
    std::env::var("DRIFTSWEEP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1e999",
    "-0.0",
    "0",
    "-1",
    "5e-324",
    "9223372036854775808",
    "-9223372036854775809",
    "18446744073709551616",
    "nan",
    "inf",
    "1e9",
    "4294967296",
    "0.1",
    "100000",
];

/// One mutation of a text, chosen by (kind, position, value).
#[derive(Debug, Clone)]
enum Mutation {
    FlipByte { at: usize, byte: u8 },
    DropLine { at: usize },
    DuplicateLine { at: usize },
    Extreme { at: usize, which: usize },
    Truncate { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Mutation::FlipByte { at, byte }),
        any::<usize>().prop_map(|at| Mutation::DropLine { at }),
        any::<usize>().prop_map(|at| Mutation::DuplicateLine { at }),
        (any::<usize>(), 0..EXTREMES.len()).prop_map(|(at, which)| Mutation::Extreme { at, which }),
        any::<usize>().prop_map(|at| Mutation::Truncate { at }),
    ]
}

/// Applies up to three mutations (the text stays a `String`: flipped bytes that break UTF-8
/// are replaced, as a reader of the file with `read_to_string` would refuse them anyway).
fn mutate(text: &str, ms: &[Mutation]) -> String {
    let mut t = text.to_string();
    for m in ms {
        t = match *m {
            Mutation::FlipByte { at, byte } => {
                let mut bytes = t.into_bytes();
                if !bytes.is_empty() {
                    let i = at % bytes.len();
                    bytes[i] = byte;
                }
                String::from_utf8_lossy(&bytes).into_owned()
            }
            Mutation::DropLine { at } | Mutation::DuplicateLine { at } => {
                let mut lines: Vec<&str> = t.lines().collect();
                if !lines.is_empty() {
                    let i = at % lines.len();
                    if matches!(m, Mutation::DropLine { .. }) {
                        lines.remove(i);
                    } else {
                        lines.insert(i, lines[i]);
                    }
                }
                lines.join("\n")
            }
            Mutation::Extreme { at, which } => {
                let numbers = number_spans(&t);
                if numbers.is_empty() {
                    t
                } else {
                    let (a, b) = numbers[at % numbers.len()];
                    format!("{}{}{}", &t[..a], EXTREMES[which], &t[b..])
                }
            }
            Mutation::Truncate { at } => {
                let mut cut = at % (t.len() + 1);
                while !t.is_char_boundary(cut) {
                    cut -= 1;
                }
                t[..cut].to_string()
            }
        };
    }
    t
}

/// Byte spans of the numbers in a text.
fn number_spans(t: &str) -> Vec<(usize, usize)> {
    let b = t.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let start = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'-' | b'+')) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Runs `check` on mutated texts of `files`; `check` says whether the text parsed. Both outcomes
/// must occur (else the mutations test nothing), and the counts are printed
/// (`cargo test --release fuzz -- --nocapture`).
fn run_fuzz(name: &str, files: &[&str], check: impl Fn(&str, &str) -> Result<bool, TestCaseError>) {
    let texts: Vec<(String, String)> = files.iter().map(|f| (f.to_string(), read(f))).collect();
    let (parsed, rejected) = (std::cell::Cell::new(0u64), std::cell::Cell::new(0u64));
    let mut runner = runner(cases());
    let strategy = (0..texts.len(), proptest::collection::vec(mutation(), 1..=3));
    let result = runner.run(&strategy, |(i, ms)| {
        let (file, text) = &texts[i];
        let ok = check(file, &mutate(text, &ms))?;
        let counter = if ok { &parsed } else { &rejected };
        counter.set(counter.get() + 1);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    let (parsed, rejected) = (parsed.get(), rejected.get());
    eprintln!(
        "fuzz {name}: {} cases, {parsed} parsed, {rejected} rejected with a typed error",
        parsed + rejected
    );
    assert!(
        parsed > 0 && rejected > 0,
        "{name}: {parsed} parsed, {rejected} rejected"
    );
}

/// The suite's runs are deterministic (the same cases on every machine); a long run
/// (`DRIFTSWEEP_FUZZ_CASES`) draws fresh ones.
fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    if std::env::var_os("DRIFTSWEEP_FUZZ_CASES").is_some() {
        TestRunner::new(config)
    } else {
        let rng = proptest::test_runner::TestRng::deterministic_rng(config.rng_algorithm);
        TestRunner::new_with_rng(config, rng)
    }
}

/// A parse error must name the file it is about.
fn names_file(file: &str, message: &str) -> Result<bool, TestCaseError> {
    prop_assert!(message.contains(file), "error does not name {file}: {message}");
    Ok(false)
}

#[test]
fn mutated_scene_files_never_panic() {
    let files = [
        "sweeps/scenes/two_lanes.json",
        "sweeps/scenes/paper_stop.json",
        "sweeps/scenes/slow_down.json",
        "sweeps/scenes/multi_lanes.json",
    ];
    let profiles = [Profile::reference(), Profile::clean()];
    run_fuzz("scene", &files, |file, text| match Scene::from_json(text, file) {
        Err(e) => names_file(file, &e.to_string()),
        Ok(scene) => {
            for profile in &profiles {
                let config = EpisodeConfig {
                    frame_limit: 3,
                    ..Default::default()
                };
                let seed = EpisodeSeed {
                    master: 1,
                    replicate: 0,
                };
                // A valid scene runs (or ends with a typed error, e.g. a road the spline rejects).
                let _ = episode::run(&scene, profile, &SensorModel::paper_baseline(), &config, seed);
            }
            Ok(true)
        }
    });
}

#[test]
fn mutated_profile_files_never_panic() {
    let files = ["sweeps/planners/reference.toml", "sweeps/planners/clean.toml"];
    run_fuzz("profile", &files, |file, text| match Profile::from_toml(text, file) {
        Err(e) => names_file(file, &e.to_string()),
        Ok(p) => {
            // What parses round-trips through its own text.
            let again = Profile::from_toml(&p.to_toml(), file);
            prop_assert!(again.is_ok(), "{:?}", again.err());
            Ok(true)
        }
    });
}

#[test]
fn mutated_sweep_files_never_panic() {
    let files = [
        "sweeps/smoke.toml",
        "sweeps/nightly.toml",
        "sweeps/paper.toml",
        "sweeps/paper_clean.toml",
    ];
    let resolver = |p: &str| std::fs::read_to_string(root().join("sweeps").join(p)).map_err(|e| e.to_string());
    run_fuzz("sweep", &files, |file, text| {
        match Sweep::from_toml(text, file, &resolver) {
            Err(e) => names_file(file, &e.to_string()),
            Ok(s) => {
                // A valid sweep expands: its first and last cells exist.
                prop_assert!(s.cells() >= 1);
                let _ = s.cell(0);
                let _ = s.cell(s.cells() - 1);
                Ok(true)
            }
        }
    });
}

#[test]
fn mutated_scene_files_exit_0_or_2_through_the_binary() {
    let dir = crate::sweep::scratch("fuzz-bin");
    let text = read("sweeps/scenes/paper_stop.json");
    let mut runner = runner(24);
    let codes = std::cell::RefCell::new(Vec::new());
    let result = runner.run(&proptest::collection::vec(mutation(), 1..=2), |ms| {
        let path = dir.join("scene.json");
        std::fs::write(&path, mutate(&text, &ms)).expect("write");
        let o = crate::sweep::bin()
            .args([
                "run",
                "--scene",
                path.to_str().expect("utf8"),
                "--frame-limit",
                "2",
                "--out",
            ])
            .arg(dir.join("out"))
            .output()
            .expect("runs");
        let code = o.status.code();
        prop_assert!(
            code == Some(0) || code == Some(2),
            "exit {code:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        codes.borrow_mut().push(code);
        Ok(())
    });
    if let Err(e) = result {
        panic!("binary: {e}");
    }
    let codes = codes.into_inner();
    eprintln!(
        "fuzz binary: {} runs, {} exit 0, {} exit 2",
        codes.len(),
        codes.iter().filter(|c| **c == Some(0)).count(),
        codes.iter().filter(|c| **c == Some(2)).count()
    );
    assert_eq!(codes.len(), 24);
}

#[test]
fn mutations_change_the_text() {
    // The harness itself: every kind of mutation changes a shipped file.
    let text = read("sweeps/smoke.toml");
    for m in [
        Mutation::FlipByte { at: 7, byte: b'#' },
        Mutation::DropLine { at: 3 },
        Mutation::DuplicateLine { at: 4 },
        Mutation::Extreme { at: 0, which: 0 },
        Mutation::Truncate { at: 100 },
    ] {
        assert_ne!(mutate(&text, std::slice::from_ref(&m)), text, "{m:?}");
    }
}
