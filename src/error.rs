//! The errors every layer shares, and the [`Kind`] every error of the library has. A
//! [`DataError`] is an input that cannot be used as it is (a bad file, a bad
//! definition, a refused fit): its message names the file, the line and what to do.
//! Each layer's own error type says the kind of each of its variants
//! ([`Classified`], an exhaustive match: a new variant without a kind does not
//! compile); what is of no such type is a failure of meta or of the system. Only
//! `cli` knows the exit codes, one per kind.

/// What an error is to the one who ran meta (the command line gives each its exit code).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    /// meta or the system failed (I/O, a bug).
    Failure,
    /// An input cannot be used as it is.
    Data,
    /// The command cannot be run as given (after parsing: a path, a flag value).
    Usage,
    /// Another run holds the lock.
    Locked,
}

/// An error type of the library that knows its [`Kind`].
pub trait Classified: std::error::Error + 'static {
    fn kind(&self) -> Kind;
}

impl Classified for DataError {
    fn kind(&self) -> Kind {
        Kind::Data
    }
}

impl Classified for UsageError {
    fn kind(&self) -> Kind {
        Kind::Usage
    }
}

/// A data error: the input cannot be used as it is. Carries its own message.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DataError(pub String);

impl DataError {
    pub fn new(message: impl Into<String>) -> DataError {
        DataError(message.into())
    }
}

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
