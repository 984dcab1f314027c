//! The manifest of a run folder (`manifest.json`), typed: written and read here only. The clock
//! and the host are passed in (the library reads neither). Written as pretty JSON with sorted
//! keys, as the untyped manifest was, so existing folders keep their shape and resume.

use super::chunks::{write_atomic, MANIFEST};
use super::Shard;
use crate::results::error::read_input;
use crate::results::ResultsError;
use crate::sweep::Sweep;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Where a run stands (issue 10): `running` → `finalizing` → `complete`, or `failed`;
/// `validate` marks the one-point folder a validation leaves for `replay`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunState {
    #[default]
    Running,
    Finalizing,
    Complete,
    Failed,
    Validate,
    /// A status this version does not know (read only).
    #[serde(other)]
    Unknown,
}

impl RunState {
    pub fn name(self) -> &'static str {
        match self {
            RunState::Running => "running",
            RunState::Finalizing => "finalizing",
            RunState::Complete => "complete",
            RunState::Failed => "failed",
            RunState::Validate => "validate",
            RunState::Unknown => "unknown",
        }
    }
}

/// One run segment: a first run or a resume.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct RunSegment {
    pub started: String,
    pub updated: String,
    pub host: String,
    pub threads: u64,
    pub units_run: u64,
    pub wall_s: f64,
}

/// An axis as the manifest lists it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ManifestAxis {
    pub name: String,
    pub unit: String,
    pub values: Vec<f64>,
}

/// The statistics settings as the manifest lists them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ManifestStatistics {
    pub p_max: f64,
    pub confidence: f64,
    pub heading_scale_m_per_rad: f64,
    pub hold_frames: u64,
}

/// The shard of a run as the manifest lists it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct ManifestShard {
    pub index: u64,
    pub count: u64,
}

impl From<Shard> for ManifestShard {
    fn from(s: Shard) -> Self {
        ManifestShard {
            index: s.index,
            count: s.count,
        }
    }
}

/// The manifest. Every field has a default, so a manifest of an older version still reads.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Manifest {
    pub driftsweep_version: String,
    pub git_commit: String,
    pub sweep_name: String,
    pub sweep_file: String,
    pub sweep_hash: String,
    /// The sweep text as written (or a spec's `to_toml`), enough with `referenced_files` to
    /// rebuild the sweep.
    pub sweep_text: String,
    pub referenced_files: BTreeMap<String, String>,
    pub profile: serde_json::Value,
    pub scenes: Vec<String>,
    pub axes: Vec<ManifestAxis>,
    pub estimator: String,
    pub mode: String,
    pub replicates: u64,
    pub master_seed: u64,
    pub cells: u64,
    pub units_total: u64,
    pub shard: ManifestShard,
    pub units_in_shard: u64,
    pub chunk_units: u64,
    pub threads: u64,
    pub host: String,
    pub started: String,
    pub updated: String,
    pub status: RunState,
    pub units_done: u64,
    pub statistics: ManifestStatistics,
    /// The failure rule of the sweep's `[failure]` table (issue 12; absent in older manifests).
    #[serde(default)]
    pub failure: serde_json::Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runs: Option<Vec<RunSegment>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub finished: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failures: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub errors: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_rss_mib: Option<f64>,
    /// The error of a `failed` run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The shard folders a merged run was built from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<String>>,
}

/// What identifies a run besides its sweep: where it ran and when.
#[derive(Debug, Clone)]
pub struct RunContext<'a> {
    pub shard: Shard,
    pub threads: usize,
    pub host: &'a str,
    /// RFC 3339 times: the first segment's start and now.
    pub started: &'a str,
    pub updated: &'a str,
}

impl Manifest {
    /// The manifest of `sweep` (read from `file`, its text `text`, the referenced files as
    /// (path as written, text)) at `status` with `units_done` units written.
    pub fn of_run(
        sweep: &Sweep,
        file: &str,
        text: &str,
        referenced: &[(String, String)],
        run: &RunContext<'_>,
        status: RunState,
        units_done: u64,
    ) -> Manifest {
        Manifest {
            driftsweep_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: env!("DRIFTSWEEP_GIT_COMMIT").to_string(),
            sweep_name: sweep.name.clone(),
            sweep_file: file.to_string(),
            sweep_hash: sweep.hash.clone(),
            sweep_text: text.to_string(),
            referenced_files: referenced.iter().cloned().collect(),
            profile: sweep.profile.to_json(),
            scenes: sweep.scenes.iter().map(|s| s.scene.name.clone()).collect(),
            axes: sweep
                .axes
                .iter()
                .map(|a| ManifestAxis {
                    name: a.kind.name().to_string(),
                    unit: a.kind.unit().to_string(),
                    values: a.values.clone(),
                })
                .collect(),
            estimator: sweep.estimator.name().to_string(),
            mode: sweep.mode.name().to_string(),
            replicates: sweep.replicates,
            master_seed: sweep.master_seed,
            cells: sweep.cells(),
            units_total: sweep.units(),
            shard: run.shard.into(),
            units_in_shard: run.shard.units(sweep.units()),
            chunk_units: sweep.chunk_units,
            threads: run.threads as u64,
            host: run.host.to_string(),
            started: run.started.to_string(),
            updated: run.updated.to_string(),
            status,
            units_done,
            statistics: ManifestStatistics {
                p_max: sweep.stats.p_max,
                confidence: 1.0 - sweep.stats.alpha,
                heading_scale_m_per_rad: sweep.stats.lyapunov.heading_scale,
                hold_frames: sweep.stats.lyapunov.hold_frames as u64,
            },
            failure: sweep.failure.to_json(),
            ..Manifest::default()
        }
    }

    /// True when this manifest records a run of `sweep` (the same hash of every input).
    pub fn is_run_of(&self, sweep: &Sweep) -> bool {
        self.sweep_hash == sweep.hash
    }

    /// True when this manifest records `shard`.
    pub fn is_shard(&self, shard: Shard) -> bool {
        self.shard == shard.into()
    }

    /// The run segments, an older manifest without segments counting as one.
    pub fn segments(&self) -> Vec<RunSegment> {
        match &self.runs {
            Some(runs) => runs.clone(),
            None => vec![RunSegment {
                started: self.started.clone(),
                updated: self.updated.clone(),
                host: self.host.clone(),
                threads: self.threads,
                units_run: self.units_done,
                wall_s: self.wall_s.unwrap_or(0.0),
            }],
        }
    }

    /// The manifest as written: pretty JSON, keys sorted, a final newline.
    pub fn to_json_text(&self) -> Result<String, ResultsError> {
        let encode = |e: serde_json::Error| ResultsError::Encode(format!("manifest: {e}"));
        let value = serde_json::to_value(self).map_err(encode)?;
        serde_json::to_string_pretty(&value).map(|t| t + "\n").map_err(encode)
    }

    /// Writes `dir/manifest.json` (temporary name, then rename).
    pub fn write(&self, dir: &Path) -> Result<(), ResultsError> {
        write_atomic(&dir.join(MANIFEST), self.to_json_text()?.as_bytes())
    }

    /// Reads `dir/manifest.json`.
    pub fn read(dir: &Path) -> Result<Manifest, ResultsError> {
        let path = dir.join(MANIFEST);
        let text = read_input(std::fs::read_to_string(&path), || format!("reading {}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| ResultsError::Malformed(format!("{}: {e}", path.display())))
    }
}

/// Reads a run folder's manifest as untyped JSON (for the report's and trend's display of
/// any field).
pub fn read_manifest(dir: &Path) -> Result<serde_json::Value, ResultsError> {
    let path = dir.join(MANIFEST);
    let text = read_input(std::fs::read_to_string(&path), || format!("reading {}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| ResultsError::Malformed(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_reads_back_as_written_and_an_old_one_still_reads() {
        let m = Manifest {
            sweep_name: "t".into(),
            status: RunState::Complete,
            runs: Some(vec![RunSegment::default()]),
            failures: Some(3),
            ..Manifest::default()
        };
        let text = m.to_json_text().expect("json");
        assert_eq!(serde_json::from_str::<Manifest>(&text).expect("reads"), m);
        let keys: Vec<String> = serde_json::from_str::<serde_json::Map<String, serde_json::Value>>(&text)
            .expect("object")
            .keys()
            .cloned()
            .collect();
        let mut sorted = keys.clone();
        sorted.sort();
        assert_eq!(
            keys, sorted,
            "keys are written sorted, as before the manifest was typed"
        );
        let old: Manifest =
            serde_json::from_str(r#"{"status": "running", "units_done": 4, "colour": 1}"#).expect("old");
        assert_eq!((old.status, old.segments()[0].units_run), (RunState::Running, 4));
        let odd: Manifest = serde_json::from_str(r#"{"status": "paused"}"#).expect("unknown status");
        assert_eq!(odd.status, RunState::Unknown);
    }
}
