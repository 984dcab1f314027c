//! The results-folder API of the library (issue 9): a run stopped halfway and resumed through
//! `SweepRun` gives the tables of a one-shot run, and the manifest records both segments.

use crate::support::root;
use driftsweep::error::{Classify, ErrorClass};
use driftsweep::results::run_dir::{LoadedSweep, Manifest, Notice, RunEnv, RunState, Shard, SweepRun};
use driftsweep::results::ResultsError;
use driftsweep::sweep::{thread_pool, ResolveError};
use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::Path;

/// A clock that advances 0.25 s every time it is read, and a fixed host.
struct FixedEnv {
    ticks: Cell<u64>,
}

impl RunEnv for FixedEnv {
    fn now_rfc3339(&self) -> String {
        "2026-01-01T00:00:00Z".to_string()
    }
    fn host(&self) -> String {
        "test-host".to_string()
    }
    fn pid(&self) -> u32 {
        7
    }
    fn monotonic_s(&self) -> f64 {
        self.ticks.set(self.ticks.get() + 1);
        self.ticks.get() as f64 * 0.25
    }
}

const SWEEP: &str = r#"
name = "api"
scenes = ["scenes/two_lanes.json"]
profile = "reference"
replicates = 3
master_seed = 9
frame_limit = 60
chunk_units = 2

[axes]
speed_offset = [-0.1, -1.0]
yaw_rate_offset = [0.0, 0.12]
"#;

fn loaded() -> LoadedSweep {
    let base = root().join("sweeps");
    let read = |p: &str| std::fs::read_to_string(base.join(p)).map_err(ResolveError::from);
    LoadedSweep::from_text(SWEEP, "api.toml", &read).expect("valid sweep")
}

fn fresh(name: &str) -> crate::support::Scratch {
    crate::support::Scratch::absent("run-dir", name)
}

fn tables(dir: &Path) -> (String, String) {
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).expect("finalised table");
    (read("episodes.csv"), read("cells.csv"))
}

#[test]
fn a_run_stopped_halfway_and_resumed_through_the_api_equals_a_one_shot_run_issue9() {
    let loaded = loaded();
    let pool = thread_pool(2).expect("pool");
    let env = FixedEnv { ticks: Cell::new(0) };
    let mut quiet = |_: Notice| {};

    let once = fresh("once");
    let mut run = SweepRun::open(&loaded, &once, Shard::WHOLE, 2, false, &env, &mut quiet).expect("opens");
    assert_eq!(run.chunks(), 6, "12 units in chunks of 2");
    assert!(run
        .run_remaining(&pool, &mut |_| ControlFlow::Continue(()))
        .expect("runs"));
    run.finalize_tables().expect("finalises");
    run.complete(None).expect("completes");
    drop(run);

    let halves = fresh("halves");
    let mut run = SweepRun::open(&loaded, &halves, Shard::WHOLE, 2, false, &env, &mut quiet).expect("opens");
    let mut chunks_run = 0;
    let finished = run
        .run_remaining(&pool, &mut |results| {
            assert_eq!(results.len(), 2);
            chunks_run += 1;
            if chunks_run == 3 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .expect("runs");
    assert!(!finished, "stopped after three chunks");
    drop(run);
    let stopped = Manifest::read(&halves).expect("manifest");
    assert_eq!((stopped.status, stopped.units_done), (RunState::Running, 6));

    let again = SweepRun::open(&loaded, &halves, Shard::WHOLE, 2, false, &env, &mut quiet)
        .err()
        .expect("an unfinished folder is not continued without resume");
    assert!(matches!(again, ResultsError::Refused(_)), "{again}");
    assert_eq!(again.class(), ErrorClass::BadInput);

    let mut notices = Vec::new();
    let mut run =
        SweepRun::open(&loaded, &halves, Shard::WHOLE, 2, true, &env, &mut |n| notices.push(n)).expect("resumes");
    assert_eq!(
        notices,
        vec![Notice::Resuming {
            out: halves.to_path_buf(),
            done: 3,
            chunks: 6
        }]
    );
    assert_eq!(run.units_at_start(), 6);
    let mut resumed = 0;
    assert!(run
        .run_remaining(&pool, &mut |_| {
            resumed += 1;
            ControlFlow::Continue(())
        })
        .expect("runs"));
    assert_eq!(resumed, 3, "only the chunks not done are run");
    let summary = run.finalize_tables().expect("finalises");
    run.complete(Some(1.5)).expect("completes");
    drop(run);

    assert_eq!(summary.units, 12);
    assert_eq!(tables(&halves), tables(&once), "byte-identical tables");
    let m = Manifest::read(&halves).expect("manifest");
    assert_eq!(m.status, RunState::Complete);
    assert_eq!(m.units_done, 12);
    let segments = m.runs.expect("segments");
    assert_eq!(segments.iter().map(|s| s.units_run).collect::<Vec<_>>(), vec![6, 6]);
    assert_eq!((m.host.as_str(), m.peak_rss_mib), ("test-host", Some(1.5)));
    assert_eq!(m.failures, Some(summary.failures));
    for d in [once, halves] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A finished folder made through the API.
fn finished(name: &str, env: &FixedEnv, loaded: &LoadedSweep) -> crate::support::Scratch {
    let dir = fresh(name);
    let pool = thread_pool(1).expect("pool");
    let mut run = SweepRun::open(loaded, &dir, Shard::WHOLE, 1, false, env, &mut |_| {}).expect("opens");
    run.run_remaining(&pool, &mut |_| ControlFlow::Continue(()))
        .expect("runs");
    run.finalize_tables().expect("finalises");
    run.complete(None).expect("completes");
    dir
}

fn exit(args: &[&str]) -> (i32, String) {
    let o = crate::sweep::bin().args(args).output().expect("runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn each_error_class_exits_with_its_code_issue9() {
    let (loaded, env) = (loaded(), FixedEnv { ticks: Cell::new(0) });
    let dir = finished("classes", &env, &loaded);
    let d = dir.to_str().expect("utf8");
    let out = dir.join("replay");
    let o = out.to_str().expect("utf8");
    // A folder made through the API replays through the CLI.
    assert_eq!(exit(&["replay", d, "--unit", "5", "--out", o]).0, 0);
    // Bad input (2): a flag outside the folder's sweep, a folder that is not there, a table
    // that does not match its manifest.
    let (code, err) = exit(&["replay", d, "--unit", "12", "--out", o]);
    assert_eq!((code, err.trim()), (2, "error: --unit: must be in [0, 12), got 12"));
    let missing = dir.join("nothing-here");
    let (code, err) = exit(&["report", missing.to_str().expect("utf8")]);
    assert!(
        code == 2 && err.contains("reading") && err.contains("nothing-here"),
        "{code}: {err}"
    );
    let cells = dir.join("cells.csv");
    let text = std::fs::read_to_string(&cells).expect("cells");
    std::fs::write(&cells, text.replacen("cell", "kell", 1)).expect("write");
    let (code, err) = exit(&["report", d]);
    assert!(code == 2 && err.contains("the header does not match"), "{code}: {err}");
    std::fs::write(&cells, text).expect("write");
    // Runtime (4): the output folder is locked by a run in progress (this process).
    let busy = fresh("busy");
    let _holding = SweepRun::open(&loaded, &busy, Shard::WHOLE, 1, false, &env, &mut |_| {}).expect("opens");
    let (code, err) = exit(&["merge", d, "--out", busy.to_str().expect("utf8")]);
    assert!(
        code == 4 && err.contains("is in use by another driftsweep run"),
        "{code}: {err}"
    );
    drop(_holding);
}
