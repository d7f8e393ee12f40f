//! The crate's error type.
//!
//! Every fallible public function returns [`Result`]. Messages name what was wrong and, for
//! configuration errors, the offending key and the accepted range, so that a wrapper (CLI, C ABI,
//! FMU) can pass them on to a user verbatim.

use std::fmt;

/// Everything that can go wrong in the kernel.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A case file or configuration value is missing, malformed or out of range.
    Config {
        /// Dotted key of the offending value, e.g. `particles[1].radius`.
        key: String,
        /// What was wrong and what is accepted.
        message: String,
    },
    /// An iterative solver did not reach its tolerance, or produced a non-finite value.
    Solver(String),
    /// A request that does not fit the current state (e.g. a saved state of another case).
    State(String),
    /// Reading or writing a file failed.
    Io(String),
}

impl Error {
    /// A configuration error for `key`.
    pub fn config(key: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Config {
            key: key.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Config { key, message } if key.is_empty() => {
                write!(f, "invalid case: {message}")
            }
            Error::Config { key, message } => write!(f, "invalid case: `{key}`: {message}"),
            Error::Solver(m) => write!(f, "solver failure: {m}"),
            Error::State(m) => write!(f, "invalid state: {m}"),
            Error::Io(m) => write!(f, "i/o error: {m}"),
        }
    }
}

impl std::error::Error for Error {}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;
