//! What kind of failure an error is: the one place that decides between bad input and a runtime
//! failure (issue 9).
//!
//! Every typed error of the library implements [`Classify`], next to its variants, so the decision
//! is made once, where the error is defined. The CLI maps the class to an exit code in one function
//! (`cli::classified`): [`ErrorClass::BadInput`] exits 2, [`ErrorClass::Runtime`] exits 4.

/// The two kinds of failure a command can end with (verdicts are not errors).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorClass {
    /// A file, key or flag the user gave is wrong (exit code 2); the message names it and the
    /// accepted range.
    BadInput,
    /// The work could not be done although the input was fine: I/O, a full disk, a folder locked
    /// by another run (exit code 4).
    Runtime,
}

/// An error that knows its [`ErrorClass`].
pub trait Classify: std::error::Error + Send + Sync + 'static {
    /// Bad input or a runtime failure.
    fn class(&self) -> ErrorClass;
}

/// The class of an I/O error: a missing file or a permission problem on a path the user named is
/// bad input; everything else (a full disk, an interrupted write) is a runtime failure.
pub fn io_class(e: &std::io::Error) -> ErrorClass {
    match e.kind() {
        std::io::ErrorKind::NotFound | std::io::ErrorKind::PermissionDenied => ErrorClass::BadInput,
        _ => ErrorClass::Runtime,
    }
}
