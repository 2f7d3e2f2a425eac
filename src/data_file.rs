//! Reading the project's TOML data files (scenarios, specimens, reproduction experiments):
//! one error type for "cannot read", "malformed or unknown field" and "value out of range",
//! each naming the file and, where it applies, the field.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A data file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum DataFileError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML is malformed or has an unknown field (toml's message names line and field).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message.
        message: String,
    },
    /// A value is out of its allowed range.
    #[error("{path}: field `{field}`: {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted field name.
        field: String,
        /// What is wrong and what is expected.
        problem: String,
    },
}

impl DataFileError {
    /// An [`DataFileError::Invalid`] for `field` of `path`.
    pub fn invalid(path: &Path, field: impl Into<String>, problem: impl Into<String>) -> Self {
        DataFileError::Invalid { path: path.to_path_buf(), field: field.into(), problem: problem.into() }
    }
}

/// Reads a file to a string.
pub fn read(path: &Path) -> Result<String, DataFileError> {
    std::fs::read_to_string(path).map_err(|source| DataFileError::Io { path: path.to_path_buf(), source })
}

/// Deserialises TOML `text`; `path` names it in errors.
pub fn parse_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, DataFileError> {
    toml::from_str(text).map_err(|e| DataFileError::Parse { path: path.to_path_buf(), message: e.to_string() })
}
