//! The errors of results folders and tables (issue 9), each variant classified as bad input
//! (exit 2) or a runtime failure (exit 4) here, next to its meaning.
//!
//! The messages are the ones the CLI printed when these were strings: `what` names the
//! operation and the path, and the I/O error follows it (it is part of the message, not a
//! `source`, so that `{:#}` does not print it twice).

use crate::error::{Classify, ErrorClass};
use crate::results::integrity::IntegrityError;
use crate::sweep::SweepError;

/// An error of a results folder, a table or a results file.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    /// A results folder or file the user named cannot be read (missing, unreadable). Bad input.
    #[error("{what}: {error}")]
    Read { what: String, error: std::io::Error },
    /// A results file the user named does not hold what it should: not JSON, a field missing,
    /// a header that does not match, a recorded sweep that does not reproduce its hash. Bad input.
    #[error("{0}")]
    Malformed(String),
    /// The sweep recorded in a manifest does not build. Bad input.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// An output folder the user named cannot be created or written to. Bad input.
    #[error("{what}: {error}")]
    OutputFolder { what: String, error: std::io::Error },
    /// A folder or file named twice, missing, of another sweep or not complete where a run or a
    /// merge needs it (resume refused, a shard missing). Bad input.
    #[error("{0}")]
    Refused(String),
    /// Reading or writing failed while the work ran (chunks, tables, traces, the manifest): a
    /// full disk, a removed folder. Runtime.
    #[error("{what}: {error}")]
    Io { what: String, error: std::io::Error },
    /// A table could not be built or encoded (polars, serde). Runtime.
    #[error("{0}")]
    Encode(String),
    /// The chunks being finalised are inconsistent (a unit missing or twice, a bad row, a
    /// chunk failing its checksum). Runtime: the folder was written by this run.
    #[error("{0}")]
    Finalize(String),
    /// The lock, or the check of the output paths.
    #[error(transparent)]
    Integrity(#[from] IntegrityError),
    /// A replayed unit failed with an error, or its scene could not be drawn. Runtime.
    #[error("unit {unit}: {message}")]
    Unit { unit: u64, message: String },
    /// A failure of finalisation or the report that the manifest could not record either.
    /// Runtime.
    #[error("{message}; and the manifest could not record it: {write_error}")]
    Unrecorded {
        message: String,
        write_error: Box<ResultsError>,
    },
    /// `--unit` outside the sweep of a results folder. Bad input.
    #[error("--unit: must be in [0, {units}), got {unit}")]
    UnitOutOfRange { units: u64, unit: u64 },
    /// A replay that does not reproduce the stored row. Runtime.
    #[error("replay of unit {unit} does not reproduce the stored row")]
    NotReproduced { unit: u64 },
}

impl Classify for ResultsError {
    fn class(&self) -> ErrorClass {
        match self {
            ResultsError::Read { .. }
            | ResultsError::Malformed(_)
            | ResultsError::Sweep(_)
            | ResultsError::OutputFolder { .. }
            | ResultsError::Refused(_)
            | ResultsError::UnitOutOfRange { .. } => ErrorClass::BadInput,
            ResultsError::Io { .. }
            | ResultsError::Encode(_)
            | ResultsError::Finalize(_)
            | ResultsError::Unit { .. }
            | ResultsError::Unrecorded { .. }
            | ResultsError::NotReproduced { .. } => ErrorClass::Runtime,
            ResultsError::Integrity(e) => e.class(),
        }
    }
}

impl Classify for IntegrityError {
    fn class(&self) -> ErrorClass {
        match self {
            // Another run holds the folder: the input is fine, the work cannot be done now.
            IntegrityError::Locked { .. } | IntegrityError::Io { .. } => ErrorClass::Runtime,
            // A path of the folder the user named is in the way.
            IntegrityError::BadOutputPath { .. } => ErrorClass::BadInput,
        }
    }
}

/// An I/O result as a runtime [`ResultsError::Io`], `what()` naming the operation and path.
pub(crate) fn io<T>(r: std::io::Result<T>, what: impl FnOnce() -> String) -> Result<T, ResultsError> {
    r.map_err(|error| ResultsError::Io { what: what(), error })
}

/// An I/O result of reading a file the user named, as [`ResultsError::Read`] (bad input).
pub(crate) fn read_input<T>(r: std::io::Result<T>, what: impl FnOnce() -> String) -> Result<T, ResultsError> {
    r.map_err(|error| ResultsError::Read { what: what(), error })
}

/// An I/O result of creating an output folder the user named, as
/// [`ResultsError::OutputFolder`] (bad input).
pub(crate) fn output_folder<T>(r: std::io::Result<T>, what: impl FnOnce() -> String) -> Result<T, ResultsError> {
    r.map_err(|error| ResultsError::OutputFolder { what: what(), error })
}

/// A finalisation problem.
pub(crate) fn broken(message: String) -> ResultsError {
    ResultsError::Finalize(message)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_results_error_has_the_class_the_cli_gave_it_issue9() {
        let io_error = || std::io::Error::other("disk full");
        let cases = [
            (
                ResultsError::Read {
                    what: "reading m".into(),
                    error: io_error(),
                },
                ErrorClass::BadInput,
            ),
            (
                ResultsError::Malformed("m: field `x` missing".into()),
                ErrorClass::BadInput,
            ),
            (
                ResultsError::OutputFolder {
                    what: "creating o".into(),
                    error: io_error(),
                },
                ErrorClass::BadInput,
            ),
            (ResultsError::Refused("refusing to resume".into()), ErrorClass::BadInput),
            (
                ResultsError::Io {
                    what: "writing c".into(),
                    error: io_error(),
                },
                ErrorClass::Runtime,
            ),
            (ResultsError::Encode("polars".into()), ErrorClass::Runtime),
            (ResultsError::Finalize("unit 3 is missing".into()), ErrorClass::Runtime),
            (
                ResultsError::Unit {
                    unit: 1,
                    message: "panic".into(),
                },
                ErrorClass::Runtime,
            ),
            (ResultsError::NotReproduced { unit: 1 }, ErrorClass::Runtime),
            (ResultsError::UnitOutOfRange { units: 4, unit: 9 }, ErrorClass::BadInput),
            (
                ResultsError::Unrecorded {
                    message: "m".into(),
                    write_error: Box::new(ResultsError::Encode("e".into())),
                },
                ErrorClass::Runtime,
            ),
            (
                IntegrityError::Locked {
                    dir: "d".into(),
                    holder: "pid 1".into(),
                }
                .into(),
                ErrorClass::Runtime,
            ),
            (
                IntegrityError::BadOutputPath {
                    path: "p".into(),
                    problem: "a folder".into(),
                }
                .into(),
                ErrorClass::BadInput,
            ),
        ];
        for (e, class) in cases {
            assert_eq!(e.class(), class, "{e}");
        }
        let e = ResultsError::Io {
            what: "writing c".into(),
            error: io_error(),
        };
        assert_eq!(
            format!("{:#}", anyhow::Error::from(e)),
            "writing c: disk full",
            "printed once"
        );
    }
}
