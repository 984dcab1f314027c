//! Shared helpers: loading shipped files, running episodes, reading CSV.

use driftsweep::episode::{self, Episode, EpisodeConfig, EpisodeSeed};
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
use std::collections::HashMap;
use std::path::PathBuf;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn scene(name: &str) -> Scene {
    let path = root().join("sweeps/scenes").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).expect("shipped scene exists");
    Scene::from_json(&text, &path.display().to_string()).expect("shipped scene is valid")
}

pub fn run(scene: &Scene, profile: &Profile, sensors: &SensorModel, config: &EpisodeConfig, seed: u64) -> Episode {
    episode::run(
        scene,
        profile,
        sensors,
        config,
        EpisodeSeed {
            master: seed,
            replicate: 0,
        },
    )
    .expect("valid inputs")
}

/// A CSV file as rows of (column → text).
pub fn read_csv(path: &std::path::Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("header").split(',').map(str::to_string).collect();
    lines
        .filter(|l| !l.is_empty())
        .map(|l| header.iter().cloned().zip(l.split(',').map(str::to_string)).collect())
        .collect()
}

pub fn f(row: &HashMap<String, String>, col: &str) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|_| panic!("column {col}: `{}` is not a number", row[col]))
}

/// The smoke sweep with 2 threads, run once per test binary and shared by the tests.
pub fn smoke_run() -> &'static PathBuf {
    static RUN: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let out = crate::sweep::scratch("reference");
        crate::sweep::sweep_into(&out, &["--threads", "2"]);
        out
    })
}
