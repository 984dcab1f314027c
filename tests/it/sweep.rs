//! The sweep engine through the real binary: determinism over thread counts and shards, replay,
//! resume after a kill, and bad sweep files.

use crate::support::{root, Scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_driftsweep"));
    c.current_dir(root());
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "JOB_COMPLETION_INDEX",
        "AWS_BATCH_JOB_ARRAY_INDEX",
    ] {
        c.env_remove(v);
    }
    c
}

pub fn scratch(name: &str) -> Scratch {
    Scratch::new("sweep", name)
}

pub fn ok(o: Output, what: &str) -> Output {
    assert!(
        o.status.success(),
        "{what} failed: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

pub fn sweep_into(out: &Path, extra: &[&str]) -> Output {
    let mut c = bin();
    c.args(["sweep", "sweeps/smoke.toml", "--out", out.to_str().expect("utf8")])
        .args(extra);
    ok(c.output().expect("runs"), &format!("sweep {extra:?}"))
}

pub use crate::support::smoke_run as reference_run;

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

pub fn assert_same_tables(a: &Path, b: &Path) {
    for f in ["episodes.csv", "cells.csv"] {
        let (x, y) = (read(&a.join(f)), read(&b.join(f)));
        assert!(x == y, "{f} differs between {} and {}", a.display(), b.display());
    }
}

#[test]
fn smoke_sweep_is_identical_for_1_2_and_4_threads() {
    let two = reference_run();
    for threads in ["1", "4"] {
        let out = scratch(&format!("threads-{threads}"));
        sweep_into(&out, &["--threads", threads]);
        assert_same_tables(two, &out);
    }
    // The tables are complete and typed.
    let episodes = String::from_utf8(read(&two.join("episodes.csv"))).expect("utf8");
    assert_eq!(episodes.lines().count(), 1 + 288);
    let cells = String::from_utf8(read(&two.join("cells.csv"))).expect("utf8");
    assert_eq!(cells.lines().count(), 1 + 24);
    for f in ["episodes.parquet", "cells.parquet", "manifest.json", "timings.csv"] {
        assert!(two.join(f).exists(), "{f}");
    }
    let manifest: serde_json::Value = serde_json::from_slice(&read(&two.join("manifest.json"))).expect("json");
    assert_eq!(manifest["status"], "complete");
    assert_eq!(manifest["units_done"], 288);
    assert_eq!(manifest["threads"], 2);
}

#[test]
fn three_shards_as_three_processes_merge_into_the_single_run() {
    let base = scratch("shards");
    let children: Vec<_> = (0..3)
        .map(|i| {
            let out = base.join(format!("shard-{i}"));
            let mut c = bin();
            c.args([
                "sweep",
                "sweeps/smoke.toml",
                "--threads",
                "1",
                "--shard",
                &format!("{i}/3"),
                "--out",
                out.to_str().expect("utf8"),
            ]);
            (
                out,
                c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn"),
            )
        })
        .collect();
    let dirs: Vec<PathBuf> = children
        .into_iter()
        .map(|(out, child)| {
            ok(child.wait_with_output().expect("wait"), "shard");
            out
        })
        .collect();
    let merged = base.join("merged");
    let mut c = bin();
    c.arg("merge")
        .args(dirs.iter().map(|d| d.to_str().expect("utf8")))
        .args(["--out", merged.to_str().expect("utf8")]);
    ok(c.output().expect("merge runs"), "merge");
    assert_same_tables(reference_run(), &merged);
    // A missing shard is refused with a clear message.
    let mut c = bin();
    c.args([
        "merge",
        dirs[0].to_str().expect("utf8"),
        dirs[2].to_str().expect("utf8"),
        "--out",
        base.join("bad").to_str().expect("utf8"),
    ]);
    let o = c.output().expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("shard 1 of 3 is missing"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn replay_of_a_unit_reproduces_its_row() {
    let run = reference_run();
    for unit in ["0", "151", "287"] {
        let out = scratch(&format!("replay-{unit}"));
        let o = ok(
            bin()
                .args([
                    "replay",
                    run.to_str().expect("utf8"),
                    "--unit",
                    unit,
                    "--out",
                    out.to_str().expect("utf8"),
                ])
                .output()
                .expect("runs"),
            "replay",
        );
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("identical to the stored row"),
            "{}",
            String::from_utf8_lossy(&o.stdout)
        );
        let row = String::from_utf8(read(&out.join("row.csv"))).expect("utf8");
        let stored = String::from_utf8(read(&run.join("episodes.csv"))).expect("utf8");
        let line = row.lines().nth(1).expect("a row");
        assert!(
            stored.lines().any(|l| l == line),
            "unit {unit}: replayed row not in episodes.csv"
        );
        assert!(out.join("trace.csv").exists());
    }
}

#[test]
fn a_killed_sweep_resumes_to_identical_output() {
    let out = scratch("resume");
    let mut c = bin();
    c.args([
        "sweep",
        "sweeps/smoke.toml",
        "--threads",
        "2",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    let mut child = c.stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("spawn");
    // Kill it (SIGKILL) once a few chunks are on disk, well before the end.
    let started = Instant::now();
    loop {
        let chunks = std::fs::read_dir(out.join("chunks"))
            .map(|d| {
                d.filter_map(Result::ok)
                    .filter(|e| e.file_name().to_string_lossy().ends_with(".csv"))
                    .count()
            })
            .unwrap_or(0);
        if chunks >= 4 {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(120), "no chunks appeared");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().expect("kill");
    let _ = child.wait();
    assert!(!out.join("episodes.csv").exists(), "killed before the end");
    // Without --resume the folder is refused.
    let o = bin()
        .args(["sweep", "sweeps/smoke.toml", "--out", out.to_str().expect("utf8")])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = sweep_into(&out, &["--threads", "2", "--resume"]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("resuming"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_same_tables(reference_run(), &out);
    // A changed sweep file is refused.
    let changed = out.join("changed.toml");
    let text = std::fs::read_to_string(root().join("sweeps/smoke.toml"))
        .expect("smoke")
        .replace("master_seed = 2023", "master_seed = 2024");
    std::fs::write(
        &changed,
        text.replace("\"scenes/", &format!("\"{}/sweeps/scenes/", root().display())),
    )
    .expect("write");
    let o = bin()
        .args([
            "sweep",
            changed.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
            "--resume",
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("different sweep"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn bad_sweep(name: &str, text: &str, extra: &[&str]) -> (i32, String) {
    let dir = scratch(&format!("bad-{name}"));
    let path = dir.join("s.toml");
    std::fs::write(
        &path,
        text.replace("\"scenes/", &format!("\"{}/sweeps/scenes/", root().display())),
    )
    .expect("write");
    let mut c = bin();
    c.args([
        "sweep",
        path.to_str().expect("utf8"),
        "--out",
        dir.join("out").to_str().expect("utf8"),
    ])
    .args(extra);
    let o = c.output().expect("runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn bad_sweep_files_exit_2_with_a_precise_message() {
    let smoke = std::fs::read_to_string(root().join("sweeps/smoke.toml")).expect("smoke");
    let cases: Vec<(&str, String, Vec<&str>, Vec<&str>)> = vec![
        (
            "unknown-key",
            smoke.replace("chunk_units = 16", "chunk_units = 16\nworkers = 3"),
            vec![],
            vec!["s.toml", "`workers`", "unknown key"],
        ),
        (
            "empty-axis",
            smoke.replace("speed_sigma = [0.1]", "speed_sigma = []"),
            vec![],
            vec!["`axes.speed_sigma`", "empty"],
        ),
        (
            "negative-sigma",
            smoke.replace("speed_sigma = [0.1]", "speed_sigma = [-0.1]"),
            vec![],
            vec!["`axes.speed_sigma`", "[0, 50] m/s", "-0.1"],
        ),
        (
            "zero-step",
            smoke.replace("step = 0.04", "step = 0"),
            vec![],
            vec!["`axes.yaw_rate_offset.step`", "non-zero"],
        ),
        (
            "too-many-units",
            smoke.replace("replicates = 12", "replicates = 1000000").replace(
                "speed_sigma = [0.1]",
                "speed_sigma = { start = 0.0, stop = 1.0, n = 100 }",
            ),
            vec![],
            vec!["exceed 10000000", "--force"],
        ),
        ("bad-shard", smoke.clone(), vec!["--shard", "3/3"], vec!["shard 3/3"]),
    ];
    for (name, text, extra, needles) in cases {
        let (code, err) = bad_sweep(name, &text, &extra);
        assert_eq!(code, 2, "{name}: {err}");
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` not in: {err}");
        }
    }
}

#[test]
fn an_unwritable_output_folder_fails_before_any_work() {
    let dir = scratch("unwritable");
    let file = dir.join("file");
    std::fs::write(&file, b"x").expect("write");
    let started = Instant::now();
    let o = bin()
        .args([
            "sweep",
            "sweeps/smoke.toml",
            "--out",
            file.join("out").to_str().expect("utf8"),
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("creating"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "failed before running episodes"
    );
}

#[test]
fn rerunning_a_finished_sweep_rebuilds_the_same_tables() {
    let run = reference_run();
    let copy = scratch("rerun");
    for f in ["manifest.json", "episodes.csv", "cells.csv"] {
        std::fs::copy(run.join(f), copy.join(f)).expect("copy");
    }
    std::fs::create_dir_all(copy.join("chunks")).expect("chunks");
    for e in std::fs::read_dir(run.join("chunks")).expect("chunks") {
        let e = e.expect("entry");
        std::fs::copy(e.path(), copy.join("chunks").join(e.file_name())).expect("copy chunk");
    }
    let o = sweep_into(&copy, &["--threads", "2"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("already holds this sweep, complete"));
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("progress:"),
        "no episode was rerun"
    );
    assert_same_tables(run, &copy);
}
