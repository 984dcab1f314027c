//! Issue 9: one default planner profile (`reference`) for every command whose file or flags name
//! none: `run`, `sweep`, `limit` and `validate`.

use crate::support::root;
use crate::sweep::{bin, ok, scratch};
use std::path::Path;

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read json")).expect("json")
}

#[test]
fn default_profile_is_the_same_everywhere_issue9() {
    assert_eq!(driftsweep::profile::DEFAULT_PROFILE, "reference");
    let dir = scratch("default-profile");
    let scene = root().join("sweeps/scenes/two_lanes.json");
    let scene = scene.to_str().expect("utf8");
    let out = |name: &str| dir.join(name).to_str().expect("utf8").to_string();

    ok(
        bin()
            .args(["run", "--scene", scene, "--frame-limit", "3", "--out", &out("run")])
            .output()
            .expect("runs"),
        "run",
    );
    let run = json(&dir.join("run/summary.json"));
    assert_eq!(run["settings"]["profile"]["name"], "reference", "run");

    let sweep_file = dir.join("no_profile.toml");
    std::fs::write(
        &sweep_file,
        format!("name = \"no_profile\"\nscenes = [{scene:?}]\nreplicates = 1\nframe_limit = 3\n\n[axes]\nspeed_offset = [0.0]\n"),
    )
    .expect("write sweep");
    ok(
        bin()
            .args(["sweep", sweep_file.to_str().expect("utf8"), "--out", &out("sweep")])
            .output()
            .expect("runs"),
        "sweep",
    );
    assert_eq!(
        json(&dir.join("sweep/manifest.json"))["profile"]["name"],
        "reference",
        "sweep"
    );

    ok(
        bin()
            .args([
                "limit",
                "--scene",
                scene,
                "--axis",
                "yaw_rate_offset",
                "--lo",
                "0",
                "--hi",
                "0.1",
            ])
            .args(["--tolerance", "0.1", "--out", &out("limit")])
            .output()
            .expect("runs"),
        "limit",
    );
    assert_eq!(json(&dir.join("limit/limit.json"))["profile"], "reference", "limit");

    let spec = std::fs::read_to_string(root().join("sweeps/specs/paper_baseline.toml"))
        .expect("shipped spec")
        .replace("\"../scenes/", &format!("\"{}/sweeps/scenes/", root().display()))
        .replace("profile = \"reference\"\n", "");
    let spec_file = dir.join("no_profile_spec.toml");
    std::fs::write(&spec_file, spec).expect("write spec");
    let o = bin()
        .args(["validate", spec_file.to_str().expect("utf8"), "--scene", "two_lanes"])
        .args(["--interior-points", "0", "--search-generations", "0", "--batch", "1"])
        .args(["--max-episodes", "17", "--out", &out("validate")])
        .output()
        .expect("runs");
    assert!(
        matches!(o.status.code(), Some(0 | 3)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        json(&dir.join("validate/worst/manifest.json"))["profile"]["name"],
        "reference",
        "validate"
    );
}
