//! The layout of a run folder, shards and chunks: chunk files written atomically with their
//! checksum last, verified on resume; the run's folders and its manifest's text.

use super::schema::{episode_row, episode_schema};
use crate::results::error::{io, output_folder};
use crate::results::integrity::{check_chunk, chunk_checksum, ChunkProblem, PathKind};
use crate::results::table::row_csv;
use crate::results::ResultsError;
use crate::sweep::{Sweep, UnitResult};
use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

pub const CHUNK_DIR: &str = "chunks";
pub const TRACE_DIR: &str = "traces";
pub const MANIFEST: &str = "manifest.json";

/// Every path a run writes into its folder (with the temporary names of the streamed tables),
/// checked before the first episode (issue 10: a folder named `episodes.csv` was found only
/// after every episode had run).
pub const OUTPUT_PATHS: &[(&str, PathKind)] = &[
    (MANIFEST, PathKind::File),
    ("manifest.json.tmp", PathKind::File),
    (CHUNK_DIR, PathKind::Folder),
    (TRACE_DIR, PathKind::Folder),
    ("episodes.csv", PathKind::File),
    ("episodes.csv.tmp", PathKind::File),
    ("episodes.parquet", PathKind::File),
    ("episodes.parquet.tmp", PathKind::File),
    ("cells.csv", PathKind::File),
    ("cells.parquet", PathKind::File),
    ("timings.csv", PathKind::File),
    ("timings.csv.tmp", PathKind::File),
    ("limits.json", PathKind::File),
    ("report.md", PathKind::File),
    ("report.html", PathKind::File),
    ("heatmaps", PathKind::Folder),
];

/// Which part of the units a run covers: u mod count = index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Number of units in this shard.
    pub fn units(&self, total: u64) -> u64 {
        if self.index >= total {
            0
        } else {
            (total - self.index).div_ceil(self.count)
        }
    }
}

/// A shard that cannot be: not `I/N`, not integers, or not 0 <= I < N. Bad input (a flag or an
/// array-job variable).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShardError {
    #[error("--shard: expected I/N (e.g. 0/3), got `{0}`")]
    NotIOverN(String),
    #[error("--shard: index `{0}` is not a non-negative integer")]
    Index(String),
    #[error("--shard: count `{0}` is not a positive integer")]
    Count(String),
    /// An array-job variable (`SLURM_ARRAY_TASK_ID`, ...) that is not an index.
    #[error("{var}=`{value}` is not a non-negative integer")]
    Variable { var: String, value: String },
    #[error("shard {index}/{count}: need 0 <= I < N and N >= 1")]
    OutOfRange { index: u64, count: u64 },
}

impl crate::error::Classify for ShardError {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

impl Shard {
    /// Shard `I/N` as written after `--shard`.
    pub fn parse(spec: &str) -> Result<Shard, ShardError> {
        let (i, n) = spec
            .split_once('/')
            .ok_or_else(|| ShardError::NotIOverN(spec.to_string()))?;
        let index = i.trim().parse().map_err(|_| ShardError::Index(i.to_string()))?;
        let count = n.trim().parse().map_err(|_| ShardError::Count(n.to_string()))?;
        Shard { index, count }.checked()
    }

    /// Shard `value` of `count`, the index read from the array-job variable `var`.
    pub fn from_variable(count: u64, var: &str, value: &str) -> Result<Shard, ShardError> {
        let index = value.trim().parse().map_err(|_| ShardError::Variable {
            var: var.to_string(),
            value: value.to_string(),
        })?;
        Shard { index, count }.checked()
    }

    /// This shard if 0 <= index < count.
    pub fn checked(self) -> Result<Shard, ShardError> {
        if self.count == 0 || self.index >= self.count {
            return Err(ShardError::OutOfRange {
                index: self.index,
                count: self.count,
            });
        }
        Ok(self)
    }
}

/// Number of chunks of a shard.
pub fn chunk_count(sweep: &Sweep, shard: Shard) -> u64 {
    shard.units(sweep.units()).div_ceil(sweep.chunk_units)
}

/// The units of chunk `k` of a shard, in order.
pub fn chunk_units(sweep: &Sweep, shard: Shard, k: u64) -> Vec<u64> {
    let n = shard.units(sweep.units());
    let first = k * sweep.chunk_units;
    (first..(first + sweep.chunk_units).min(n))
        .map(|j| shard.index + j * shard.count)
        .collect()
}

/// Writes `contents` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), ResultsError> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    io(fs::write(&tmp, contents), || format!("writing {}", tmp.display()))?;
    io(fs::rename(&tmp, path), || {
        format!("renaming {} to {}", tmp.display(), path.display())
    })
}

/// Writes `v` to `path` as pretty JSON with a final newline (temporary name, then rename).
pub fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), ResultsError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| ResultsError::Encode(e.to_string()))? + "\n";
    write_atomic(path, text.as_bytes())
}

/// The auxiliary line of a unit: `unit,wall_ms,norm norm ...`.
pub(super) fn aux_line(r: &UnitResult) -> String {
    let norms: Vec<String> = r.lyapunov.norms.iter().map(|n| format!("{n}")).collect();
    format!("{},{},{}", r.unit, r.wall_ms, norms.join(" "))
}

pub(super) fn chunk_path(dir: &Path, k: u64, ext: &str) -> PathBuf {
    dir.join(CHUNK_DIR).join(format!("chunk-{k:06}.{ext}"))
}

/// Writes chunk `k` of a run: traces of kept episodes, the aux file, then the episode rows
/// (whose presence marks the chunk as done).
pub fn write_chunk(dir: &Path, k: u64, sweep: &Sweep, results: &[UnitResult]) -> Result<(), ResultsError> {
    for r in results {
        if let Some(ep) = &r.episode {
            let path = dir.join(TRACE_DIR).join(format!("unit-{}.csv", r.unit));
            write_atomic(&path, crate::results::trace_csv(ep).as_bytes())?;
        }
    }
    let aux: String = results.iter().map(|r| aux_line(r) + "\n").collect();
    write_atomic(&chunk_path(dir, k, "aux"), aux.as_bytes())?;
    let schema = episode_schema(sweep);
    let mut csv = schema.header() + "\n";
    for r in results {
        csv.push_str(&row_csv(&episode_row(sweep, r)));
        csv.push('\n');
    }
    write_atomic(&chunk_path(dir, k, "csv"), csv.as_bytes())?;
    // The checksum goes last: its presence marks the chunk as done.
    write_atomic(
        &chunk_path(dir, k, "sum"),
        format!("{}\n", chunk_checksum(&csv, &aux)).as_bytes(),
    )
}

/// Indices of every chunk with any file (rows, aux or checksum) in a run folder.
pub(super) fn chunk_indices(dir: &Path) -> Result<BTreeSet<u64>, ResultsError> {
    let chunks = dir.join(CHUNK_DIR);
    let mut found = BTreeSet::new();
    if !chunks.exists() {
        return Ok(found);
    }
    for entry in io(fs::read_dir(&chunks), || format!("reading {}", chunks.display()))? {
        let entry = io(entry, || format!("reading {}", chunks.display()))?;
        let name = entry.file_name().to_string_lossy().to_string();
        if let Some(k) = name.strip_prefix("chunk-").and_then(|n| {
            [".csv", ".aux", ".sum"]
                .iter()
                .find_map(|ext| n.strip_suffix(ext))
                .and_then(|n| n.parse().ok())
        }) {
            found.insert(k);
        }
    }
    Ok(found)
}

/// A chunk's rows and aux lines, verified against its checksum. `Ok(Err(problem))` when the
/// chunk cannot be trusted; `Err` on an IO error other than a missing file.
pub(super) fn read_chunk(dir: &Path, k: u64) -> Result<Result<(String, String), ChunkProblem>, ResultsError> {
    let read = |ext: &str| -> Result<Option<String>, ResultsError> {
        let path = chunk_path(dir, k, ext);
        match fs::read(&path) {
            Ok(bytes) => Ok(Some(String::from_utf8(bytes).unwrap_or_default())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(error) => Err(ResultsError::Io {
                what: format!("reading {}", path.display()),
                error,
            }),
        }
    };
    let (csv, aux, sum) = (read("csv")?, read("aux")?, read("sum")?);
    let (Some(csv), Some(aux)) = (csv, aux) else {
        return Ok(Err(ChunkProblem::Incomplete));
    };
    Ok(check_chunk(&csv, &aux, sum.as_deref()).map(|()| (csv, aux)))
}

/// The chunks of a run folder that can be trusted, and those that cannot (with why).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChunkScan {
    pub good: BTreeSet<u64>,
    pub bad: Vec<(u64, ChunkProblem)>,
}

/// Verifies every chunk of a run folder against its checksum (resume reruns the bad ones).
pub fn scan_chunks(dir: &Path) -> Result<ChunkScan, ResultsError> {
    let mut scan = ChunkScan::default();
    for k in chunk_indices(dir)? {
        match read_chunk(dir, k)? {
            Ok(_) => {
                scan.good.insert(k);
            }
            Err(problem) => scan.bad.push((k, problem)),
        }
    }
    Ok(scan)
}

/// Removes every file of chunk `k` (before it is run again).
pub fn remove_chunk(dir: &Path, k: u64) -> Result<(), ResultsError> {
    for ext in ["sum", "csv", "aux"] {
        let path = chunk_path(dir, k, ext);
        match fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(error) => {
                return Err(ResultsError::Io {
                    what: format!("removing {}", path.display()),
                    error,
                })
            }
        }
    }
    Ok(())
}

/// The path of chunk `k`'s rows (for messages).
pub fn chunk_rows_path(dir: &Path, k: u64) -> PathBuf {
    chunk_path(dir, k, "csv")
}

/// Creates the folders of a run.
pub fn create_run_dir_guard(dir: &Path) -> Result<(), ResultsError> {
    create_writable_dir(dir)?;
    for d in [dir.join(CHUNK_DIR), dir.join(TRACE_DIR)] {
        output_folder(fs::create_dir_all(&d), || format!("creating {}", d.display()))?;
    }
    Ok(())
}

/// Creates an output folder and proves it is writable, before any work is done.
pub fn create_writable_dir(dir: &Path) -> Result<(), ResultsError> {
    output_folder(fs::create_dir_all(dir), || {
        format!("creating output folder {}", dir.display())
    })?;
    let probe = dir.join(".driftsweep-write-test");
    output_folder(fs::write(&probe, b""), || {
        format!("output folder {} is not writable", dir.display())
    })?;
    let _ = fs::remove_file(probe);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_with_the_messages_of_the_flags_issue9() {
        assert_eq!(Shard::parse(" 1/3"), Ok(Shard { index: 1, count: 3 }));
        for (spec, message) in [
            ("13", "--shard: expected I/N (e.g. 0/3), got `13`"),
            ("a/3", "--shard: index `a` is not a non-negative integer"),
            ("1/b", "--shard: count `b` is not a positive integer"),
            ("3/3", "shard 3/3: need 0 <= I < N and N >= 1"),
            ("0/0", "shard 0/0: need 0 <= I < N and N >= 1"),
        ] {
            assert_eq!(Shard::parse(spec).map_err(|e| e.to_string()), Err(message.to_string()));
        }
        let e = Shard::from_variable(4, "SLURM_ARRAY_TASK_ID", "x").expect_err("not an index");
        assert_eq!(e.to_string(), "SLURM_ARRAY_TASK_ID=`x` is not a non-negative integer");
        assert_eq!(crate::error::Classify::class(&e), crate::error::ErrorClass::BadInput);
    }

    #[test]
    fn shards_partition_the_units() {
        for (total, count) in [(10, 3), (10, 1), (2, 4), (0, 2), (7, 7)] {
            let mut all: Vec<u64> = (0..count)
                .flat_map(|index| {
                    let shard = Shard { index, count };
                    (0..shard.units(total)).map(move |j| shard.index + j * shard.count)
                })
                .collect();
            all.sort();
            assert_eq!(all, (0..total).collect::<Vec<_>>(), "{total} units in {count} shards");
        }
    }
}
