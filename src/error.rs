//! The errors every layer shares. A [`DataError`] is an input that cannot be used as
//! it is (a bad file, a bad definition, a refused fit): its message names the file,
//! the line and what to do, and the command line maps it to exit code 3. Everything
//! else that goes wrong is a failure of meta or of the system (exit 1). Only `cli`
//! knows the exit codes.

/// A data error: the input cannot be used as it is. Carries its own message.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DataError(pub String);

impl DataError {
    pub fn new(message: impl Into<String>) -> DataError {
        DataError(message.into())
    }
}

/// Another run holds the lock of a processed root (exit code 5).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Locked(pub String);

/// The message of an I/O error without the path the caller already names: `std`'s
/// messages are short (`No such file or directory (os error 2)`), and printing the
/// error and its source both would say it twice.
pub fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file or folder".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}

/// A command line that cannot be run as given, found after parsing (a flag value
/// that is wrong for the machine it applies to): exit code 2, as clap's own.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// An error and its causes, each said once: a cause whose text the message above it
/// already contains is left out (`std`'s I/O errors, wrapped by a message that
/// quotes them, would otherwise be printed twice).
pub fn chain_message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for c in e.chain() {
        let t = c.to_string();
        if !out.contains(&t) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&t);
        }
    }
    out
}
