//! What keeps a results folder honest (issue 10): a checksum per chunk, verified on resume and
//! on every read; an exclusive lock so that two runs never write one folder; and a check of
//! every output path before the first episode, so that a path that cannot be written is found
//! at once rather than after the whole sweep has run.
//!
//! This module does file IO (like the rest of `results::run_dir`); nothing below `results`
//! does.

use crate::sweep::content_hash;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors of a results folder's integrity checks.
#[derive(Debug, thiserror::Error)]
pub enum IntegrityError {
    /// Another process holds the folder's lock.
    #[error("results folder {dir} is in use by another driftsweep run ({holder}); wait for it to finish or choose another --out")]
    Locked { dir: String, holder: String },
    /// An output path exists with the wrong kind (a folder where a file goes, or the reverse).
    #[error("{path}: {problem}; remove it or choose another --out")]
    BadOutputPath { path: String, problem: String },
    /// The I/O error is part of the message (not a `source`, so `{:#}` prints it once).
    #[error("{what}: {error}")]
    Io { what: String, error: std::io::Error },
}

fn io<T>(r: std::io::Result<T>, what: impl FnOnce() -> String) -> Result<T, IntegrityError> {
    r.map_err(|error| IntegrityError::Io { what: what(), error })
}

/// The checksum line of a chunk: a 128-bit content hash of its episode rows and its aux lines.
pub fn chunk_checksum(csv: &str, aux: &str) -> String {
    content_hash(&[csv, aux])
}

/// Why a chunk cannot be trusted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ChunkProblem {
    /// Rows or aux lines written but no checksum yet: the run stopped while writing it.
    Incomplete,
    /// The files do not match the checksum written with them: changed or truncated since.
    ChecksumMismatch,
    /// The checksum file itself is not a checksum.
    UnreadableChecksum,
}

impl ChunkProblem {
    pub fn describe(&self) -> &'static str {
        match self {
            ChunkProblem::Incomplete => "incomplete (the run stopped while writing it)",
            ChunkProblem::ChecksumMismatch => "fails its checksum (changed or truncated after it was written)",
            ChunkProblem::UnreadableChecksum => "has an unreadable checksum file",
        }
    }
}

/// Checks a chunk's texts against its checksum file's text.
pub fn check_chunk(csv: &str, aux: &str, sum: Option<&str>) -> Result<(), ChunkProblem> {
    let Some(sum) = sum else {
        return Err(ChunkProblem::Incomplete);
    };
    let sum = sum.trim();
    if sum.len() != 32 || !sum.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(ChunkProblem::UnreadableChecksum);
    }
    if sum == chunk_checksum(csv, aux) {
        Ok(())
    } else {
        Err(ChunkProblem::ChecksumMismatch)
    }
}

/// The name of a folder's lock file.
pub const LOCK_FILE: &str = ".driftsweep.lock";

/// An exclusive advisory lock on a results folder, held until dropped (and released by the
/// operating system if the process dies, so a killed run never leaves a stale lock).
#[derive(Debug)]
pub struct RunLock {
    _file: fs::File,
    pub path: PathBuf,
}

impl RunLock {
    /// Takes the lock of `dir` (which must exist), writing `holder` (who holds it) into the lock
    /// file for the error message of a second run.
    pub fn acquire(dir: &Path, holder: &str) -> Result<RunLock, IntegrityError> {
        let path = dir.join(LOCK_FILE);
        let mut file = io(
            fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path),
            || format!("opening lock file {}", path.display()),
        )?;
        match file.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => {
                let holder = fs::read_to_string(&path)
                    .ok()
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
                    .unwrap_or_else(|| "holder unknown".to_string());
                return Err(IntegrityError::Locked {
                    dir: dir.display().to_string(),
                    holder,
                });
            }
            Err(fs::TryLockError::Error(error)) => {
                return Err(IntegrityError::Io {
                    what: format!("locking {}", path.display()),
                    error,
                })
            }
        }
        io(file.set_len(0), || format!("writing lock file {}", path.display()))?;
        io(file.write_all(holder.as_bytes()), || {
            format!("writing lock file {}", path.display())
        })?;
        Ok(RunLock { _file: file, path })
    }
}

/// What a path of a results folder must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathKind {
    File,
    Folder,
}

/// Checks that every output path of a folder either does not exist or has the right kind
/// (files are replaced by a rename, which needs only the folder to be writable; that is proved
/// by `run_dir::create_writable_dir`). `paths` are relative to `dir`.
pub fn check_output_paths(dir: &Path, paths: &[(&str, PathKind)]) -> Result<(), IntegrityError> {
    for &(rel, kind) in paths {
        let path = dir.join(rel);
        let Ok(meta) = fs::metadata(&path) else {
            continue;
        };
        let problem = match kind {
            PathKind::File if meta.is_dir() => Some("is a folder, but the run writes a file there"),
            PathKind::Folder if !meta.is_dir() => Some("is a file, but the run writes a folder there"),
            _ => None,
        };
        if let Some(problem) = problem {
            return Err(IntegrityError::BadOutputPath {
                path: path.display().to_string(),
                problem: problem.to_string(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_or_truncated_chunk_fails_its_checksum() {
        let (csv, aux) = ("unit,cell\n0,0\n1,0\n", "0,1.5,\n1,2.5,\n");
        let sum = chunk_checksum(csv, aux);
        assert_eq!(check_chunk(csv, aux, Some(&sum)), Ok(()));
        assert_eq!(check_chunk(csv, aux, Some(&format!("{sum}\n"))), Ok(()));
        assert_eq!(
            check_chunk("unit,cell\n0,0\n", aux, Some(&sum)),
            Err(ChunkProblem::ChecksumMismatch)
        );
        assert_eq!(
            check_chunk("unit,cell\n0,0\n1,1\n", aux, Some(&sum)),
            Err(ChunkProblem::ChecksumMismatch)
        );
        assert_eq!(check_chunk(csv, aux, None), Err(ChunkProblem::Incomplete));
        assert_eq!(check_chunk(csv, aux, Some("zz")), Err(ChunkProblem::UnreadableChecksum));
    }
}
