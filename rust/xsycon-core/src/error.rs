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
        Error::Io { path: path_for_message(&path.as_ref().display().to_string()), source }
    }
}

/// A path as an error message shows it: on one line, and, when it is not a file name at
/// all (a TOML text passed where a path was expected, say), its start and its length.
fn path_for_message(path: &str) -> String {
    const LONGEST: usize = 200;
    if !path.contains('\n') && path.chars().count() <= LONGEST {
        return path.to_string();
    }
    let start: String = path.lines().next().unwrap_or("").chars().take(40).collect();
    format!("`{start}...` (a text of {} characters, expected the path of a file)", path.chars().count())
}

#[cfg(test)]
mod tests {
    /// A TOML text given as a path: the error is one line that says what it got.
    #[test]
    fn a_text_given_as_a_path_is_named_on_one_line() {
        let text = crate::config::PAPER_TOML;
        let e = crate::Config::load(Some(std::path::Path::new(text)), toml::Table::new()).unwrap_err().to_string();
        assert!(!e.contains('\n') && e.contains("expected the path of a file") && e.len() < 300, "{e}");
        let e = crate::Config::load(Some(std::path::Path::new("no/such/file.toml")), toml::Table::new()).unwrap_err();
        assert!(e.to_string().starts_with("no/such/file.toml: "), "{e}");
    }
}
