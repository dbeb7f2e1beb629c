//! Typed errors of the library, with messages a user can act on.
//!
//! Every error caused by what the user gave (a config file, a `--set`
//! override, an output folder) is an input error: `main` maps it to exit
//! code 2. A run stopped by Ctrl-C exits with 130; anything else is a
//! failed run (exit code 1).

use std::path::PathBuf;

/// The library's error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A config value is missing, malformed or out of range.
    #[error("{file}: {key}: {message}")]
    Config {
        /// The config file (or `--set` for command-line overrides).
        file: String,
        /// The dotted key, e.g. `sweep.comp_dims`.
        key: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A file or folder could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// What failed, with the operating system's reason.
        message: String,
    },
    /// Writing a result or a model failed after the run had started (a full
    /// disk, a vanished folder): not the user's input, exit code 1.
    #[error("{}: {message}", path.display())]
    Write {
        /// The path concerned.
        path: PathBuf,
        /// What failed, with the operating system's reason.
        message: String,
    },
    /// The run was stopped (Ctrl-C) before it finished; the message says how to resume.
    #[error("interrupted: {0}")]
    Interrupted(String),
    /// Encoding an output (a CSV row, a manifest) failed: a bug, not the
    /// user's input, exit code 1.
    #[error("{what} encoding failed: {message}")]
    Encoding {
        /// What was being encoded, e.g. `CSV` or `manifest`.
        what: &'static str,
        /// The encoder's reason.
        message: String,
    },
    /// A numerical routine failed (e.g. a Riccati equation without a stabilising solution).
    #[error("numerical failure: {0}")]
    Numerical(String),
}

impl Error {
    /// Builds a [`Error::Config`].
    pub fn config(file: impl Into<String>, key: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Config {
            file: file.into(),
            key: key.into(),
            message: message.into(),
        }
    }

    /// Builds an [`Error::Io`] from an [`std::io::Error`].
    pub fn io(path: impl Into<PathBuf>, what: &str, err: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            message: format!("{what}: {err}"),
        }
    }

    /// Builds an [`Error::Write`] from an [`std::io::Error`].
    pub fn write(path: impl Into<PathBuf>, what: &str, err: std::io::Error) -> Self {
        Error::Write {
            path: path.into(),
            message: format!("{what}: {err}"),
        }
    }

    /// Builds an [`Error::Encoding`] of `what` from the encoder's error.
    pub fn encoding(what: &'static str, err: impl std::fmt::Display) -> Self {
        Error::Encoding {
            what,
            message: err.to_string(),
        }
    }

    /// True when the error is the user's input (exit code 2), false for a failed run.
    pub fn is_input(&self) -> bool {
        matches!(self, Error::Config { .. } | Error::Io { .. })
    }

    /// The process exit code: 2 for bad input, 130 when interrupted, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Interrupted(_) => 130,
            e if e.is_input() => 2,
            _ => 1,
        }
    }
}

/// `v` for an error message: plain when moderate, else scientific (`1e308`).
pub fn number(v: f64) -> String {
    if v == 0.0 || (1e-4..1e7).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The library's result type.
pub type Result<T> = std::result::Result<T, Error>;
