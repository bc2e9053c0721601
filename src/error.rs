//! Errors that name the file and what is wrong with it.

use std::path::{Path, PathBuf};

/// Every failure drape reports to a user. `Display` gives `<file>: <what is wrong>`
/// (or `<file>:<line>: <key>: <what>` for scene files), which the CLI prints after `error: `.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its contents are unusable (bad magic, truncated, no valid cell...).
    #[error("{}: {message}", path.display())]
    Input {
        /// The offending file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A scene file is malformed or asks for something inconsistent.
    #[error("{}{}: {}{message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default(), key.as_ref().map(|k| format!("{k}: ")).unwrap_or_default())]
    Scene {
        /// The scene file.
        path: PathBuf,
        /// 1-based line of the offending key, when known.
        line: Option<usize>,
        /// Dotted key path, e.g. `layers[1].sigma`.
        key: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A request that cannot be carried out with the given options (not tied to a file).
    #[error("{0}")]
    Usage(String),
    /// Any other failure (drawing a chart, an internal limit), with its message.
    #[error("{0}")]
    Other(String),
}

impl Error {
    /// An unusable-input error for `path`.
    pub fn input(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Input {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    /// A failure not tied to a file or to usage.
    pub fn msg(message: impl Into<String>) -> Self {
        Error::Other(message.into())
    }

    /// An I/O error for `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// True for errors that the CLI reports as bad usage (exit code 2) rather than bad input.
    pub fn is_usage(&self) -> bool {
        matches!(self, Error::Usage(_))
    }
}

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
