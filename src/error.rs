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
    /// Bad usage: options that contradict each other or are out of range (not tied to a
    /// file). Exit code 2.
    #[error("{0}")]
    Usage(String),
    /// The GPU could not be used: no adapter, a device limit the scene exceeds, a failed
    /// readback. Exit code 3.
    #[error("{0}")]
    Device(String),
    /// The viewer's window could not be opened or driven (no display, no surface).
    /// Exit code 3.
    #[error("{0}")]
    Window(String),
    /// A broken internal invariant: a bug in drape, not the input's fault. Exit code 4.
    #[error("internal error (a bug in drape; please report it with the input that caused it): {0}")]
    Internal(String),
    /// Any other failure (drawing a chart, writing an export), with its message. Exit code 1.
    #[error("{0}")]
    Other(String),
}

/// Exit code for bad input (and every error without a code of its own).
pub const EXIT_INPUT: u8 = 1;
/// Exit code for bad usage.
pub const EXIT_USAGE: u8 = 2;
/// Exit code when the GPU or the viewer's window could not be used.
pub const EXIT_DEVICE: u8 = 3;
/// Exit code for an internal error (a broken invariant or a panic).
pub const EXIT_INTERNAL: u8 = 4;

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

    /// The process exit code the CLI reports this error with (docs/design.md §13).
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Usage(_) => EXIT_USAGE,
            Error::Device(_) | Error::Window(_) => EXIT_DEVICE,
            Error::Internal(_) => EXIT_INTERNAL,
            Error::Io { .. } | Error::Input { .. } | Error::Scene { .. } | Error::Other(_) => EXIT_INPUT,
        }
    }
}

/// Result alias used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
