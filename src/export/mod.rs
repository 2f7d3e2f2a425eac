//! `cutbench export`: a dataset root, real or synthetic, in a form other tools read without
//! cutbench — `npz` (the model windows, for numpy/PyTorch; [`npz`]) and `lerobot` (the cuts as a
//! LeRobot v3.0 dataset; [`lerobot`]).

pub mod lerobot;
pub mod npz;
pub mod parquet_table;

use crate::dataset::{DatasetError, Protocol, WindowConfig};
use std::path::{Path, PathBuf};

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The root could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The output folder is not usable.
    #[error("{path}: {problem}")]
    Refused {
        /// The folder.
        path: PathBuf,
        /// Why, and what to do.
        problem: String,
    },
    /// The root holds nothing to export.
    #[error("{path}: {problem}")]
    Empty {
        /// The root.
        path: PathBuf,
        /// What is missing.
        problem: String,
    },
    /// Writing an array file failed.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
}

/// What to export.
#[derive(Clone, Debug)]
pub struct ExportArgs {
    /// Dataset root, real or synthetic.
    pub root: PathBuf,
    /// Output folder (must not exist, or be empty).
    pub out: PathBuf,
    /// Windows (history length, gap policy), as `reproduce` cuts them.
    pub window: WindowConfig,
    /// Split protocol, as `reproduce --protocol`.
    pub protocol: Protocol,
    /// Split seed, as the reproduction scenario's `seed`.
    pub seed: u64,
}

/// Refuses an `out` that is a file, or exists and is not empty: an export never writes over
/// anything. (Whether it can be written is checked for every command before any work:
/// [`crate::io::check_output_folder`].)
pub fn check_out(out: &Path) -> Result<(), ExportError> {
    if out.is_file() {
        return Err(ExportError::Refused { path: out.to_path_buf(), problem: "is a file; choose a new folder for --out".into() });
    }
    if out.is_dir() && std::fs::read_dir(out).map_err(crate::io::FileError::at(out))?.next().is_some() {
        return Err(ExportError::Refused { path: out.to_path_buf(), problem: "exists and is not empty; an export never writes over files: choose a new folder for --out".into() });
    }
    Ok(())
}
