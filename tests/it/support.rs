//! Shared helpers: loading shipped files, running episodes, reading CSV.

use driftsweep::episode::{self, Episode, EpisodeConfig, EpisodeSeed};
use driftsweep::profile::Profile;
use driftsweep::scene::Scene;
use driftsweep::sensors::SensorModel;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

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

/// A test's scratch directory, `driftsweep-{kind}-{pid}-{name}` under the system's temp dir
/// (the process id keeps concurrent test runs apart), emptied when it is made. The guard
/// removes it when it goes out of scope, unless the test is failing: a failing test's files
/// stay for inspection. Hold the guard for as long as the directory is used.
pub struct Scratch(PathBuf);

impl Scratch {
    /// The directory, made empty.
    pub fn new(kind: &str, name: &str) -> Scratch {
        let dir = Scratch::absent(kind, name);
        std::fs::create_dir_all(&dir.0).unwrap_or_else(|e| panic!("making {}: {e}", dir.0.display()));
        dir
    }

    /// A directory shared by the tests of one test process through a static, which is never
    /// dropped: made empty like [`Scratch::new`], after removing the directories of the same
    /// kind and name that test processes no longer running left behind (Linux: a process is
    /// running while `/proc/{pid}` exists; elsewhere nothing is removed).
    pub fn shared(kind: &str, name: &str) -> Scratch {
        let prefix = format!("driftsweep-{kind}-");
        let suffix = format!("-{name}");
        let entries = std::fs::read_dir(std::env::temp_dir()).into_iter().flatten().flatten();
        for entry in entries {
            let file = entry.file_name();
            let Some(pid) = file
                .to_str()
                .and_then(|f| f.strip_prefix(&prefix))
                .and_then(|f| f.strip_suffix(&suffix))
                .and_then(|p| p.parse::<u32>().ok())
            else {
                continue;
            };
            let proc_root = Path::new("/proc");
            if pid != std::process::id() && proc_root.is_dir() && !proc_root.join(pid.to_string()).exists() {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
        Scratch::new(kind, name)
    }

    /// The directory's path, with nothing there (for commands that must make it themselves).
    pub fn absent(kind: &str, name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("driftsweep-{kind}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        Scratch(dir)
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The smoke sweep with 2 threads, run once per test binary and shared by the tests (see
/// [`Scratch::shared`]: its folder stays until the next test run).
pub fn smoke_run() -> &'static Path {
    static RUN: std::sync::OnceLock<Scratch> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let out = Scratch::shared("sweep", "reference");
        crate::sweep::sweep_into(&out, &["--threads", "2"]);
        out
    })
}
