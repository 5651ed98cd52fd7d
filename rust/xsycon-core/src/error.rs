//! The core's error type. The Python binding maps each variant to an exception in one place.

use thiserror::Error;

/// Everything that can go wrong in the core.
#[derive(Debug, Error)]
pub enum Error {
    /// A config key is unknown, has the wrong type, or its value is out of range.
    #[error("config error: {0}")]
    Config(String),
    /// An action or input array from the caller is not what the environment expects.
    #[error("invalid input: {0}")]
    Input(String),
    /// The world cannot be set up (for example, no room to place every carrier).
    #[error("setup failed: {0}")]
    Setup(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A CSV or reference table is malformed.
    #[error("{path}: {message}")]
    Table { path: String, message: String },
    /// The work would need more memory than this machine has (checked before allocating).
    #[error("{0}")]
    Memory(String),
    /// The caller asked to stop (for example Ctrl-C during a sweep).
    #[error("interrupted")]
    Interrupted,
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn config(msg: impl Into<String>) -> Self {
        Error::Config(msg.into())
    }
    pub(crate) fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().display().to_string(), source }
    }
}
