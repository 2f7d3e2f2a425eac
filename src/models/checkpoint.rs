//! Checkpoints: weights as safetensors (`model.safetensors`) with a JSON file beside them
//! (`model.json`) holding everything needed to rebuild the model and use it on new data: the
//! model spec, the normaliser fitted on the training split, the window settings, the seed and
//! the training report. Both are written to temporary names and renamed into place.

use super::train::TrainReport;
use super::{build_in, Model, ModelSpec};
use crate::dataset::{Normalizer, WindowConfig};
use candle_nn::VarMap;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File name of the weights inside a checkpoint folder.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// File name of the JSON description inside a checkpoint folder.
pub const CONFIG_FILE: &str = "model.json";

/// The JSON half of a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// The model's configuration.
    pub spec: ModelSpec,
    /// Normalisation statistics fitted on the training windows.
    pub normalizer: Normalizer,
    /// How windows were cut.
    pub window: WindowConfig,
    /// Seed the model was initialised and trained with.
    pub seed: u64,
    /// Training history.
    pub report: Option<TrainReport>,
    /// cutbench version that wrote the checkpoint.
    pub cutbench_version: String,
}

/// A checkpoint that cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File system error.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The JSON is malformed.
    #[error("{path}: invalid checkpoint description: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What serde said.
        message: String,
    },
    /// candle failed to save, load or build.
    #[error("{path}: {message}")]
    Weights {
        /// The file.
        path: PathBuf,
        /// What candle said.
        message: String,
    },
}

/// Writes `meta` and the variables of `varmap` into folder `dir` (created if missing).
pub fn save(dir: &Path, meta: &CheckpointMeta, varmap: &VarMap) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(dir).map_err(|source| CheckpointError::Io { path: dir.to_path_buf(), source })?;
    let weights = dir.join(WEIGHTS_FILE);
    let tmp = dir.join(format!("{WEIGHTS_FILE}.tmp"));
    varmap.save(&tmp).map_err(|e| CheckpointError::Weights { path: weights.clone(), message: e.to_string() })?;
    let config = dir.join(CONFIG_FILE);
    let json = serde_json::to_string_pretty(meta).map_err(|e| CheckpointError::Json { path: config.clone(), message: e.to_string() })?;
    crate::io::write_atomic(&config, json.as_bytes()).map_err(|source| CheckpointError::Io { path: config.clone(), source })?;
    // candle writes the weights owner-only (0600); give them the permissions a new file gets
    // under the user's umask, those of the config file just written.
    let perms = std::fs::metadata(&config).map_err(|source| CheckpointError::Io { path: config.clone(), source })?.permissions();
    std::fs::set_permissions(&tmp, perms).map_err(|source| CheckpointError::Io { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, &weights).map_err(|source| CheckpointError::Io { path: weights.clone(), source })
}

/// Reads a checkpoint folder written by [`save`] and rebuilds its model.
pub fn load(dir: &Path) -> Result<(CheckpointMeta, Model, VarMap), CheckpointError> {
    let config = dir.join(CONFIG_FILE);
    let text = std::fs::read_to_string(&config).map_err(|source| CheckpointError::Io { path: config.clone(), source })?;
    let meta: CheckpointMeta = serde_json::from_str(&text).map_err(|e| CheckpointError::Json { path: config.clone(), message: e.to_string() })?;
    let weights = dir.join(WEIGHTS_FILE);
    let mut varmap = VarMap::new();
    let model = build_in(&meta.spec, &varmap).map_err(|e| CheckpointError::Weights { path: weights.clone(), message: e.to_string() })?;
    varmap.load(&weights).map_err(|e| CheckpointError::Weights { path: weights.clone(), message: e.to_string() })?;
    if let Model::VqVae(m) = &model {
        m.reset_ema().map_err(|e| CheckpointError::Weights { path: weights.clone(), message: e.to_string() })?;
    }
    Ok((meta, model, varmap))
}
