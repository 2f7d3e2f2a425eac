//! The reproduction experiment as data: a TOML file (`scenarios/reproduce_*.toml`) naming the
//! window settings, the optimiser, the VAE / VQ-VAE sweeps, the LSTM baseline, the SVM and
//! the seed. Unknown fields and impossible values are errors that name the file and field.

use crate::dataset::WindowConfig;
use crate::models::train::TrainConfig;
use crate::models::Decoder;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The built-in full sweep (`scenarios/reproduce_paper.toml`).
pub const PAPER: &str = include_str!("../../scenarios/reproduce_paper.toml");
/// The built-in quick sweep (`scenarios/reproduce_quick.toml`).
pub const QUICK: &str = include_str!("../../scenarios/reproduce_quick.toml");

/// VAE sweep: every latent size × β × decoder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeSweep {
    /// Latent sizes `d`.
    pub latent_sizes: Vec<usize>,
    /// KL weights β.
    pub betas: Vec<f64>,
    /// Decoder setups.
    pub decoders: Vec<Decoder>,
}

/// VQ-VAE sweep: every `[D, K]` pair × codes per window × decoder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VqVaeSweep {
    /// `[code_dim D, n_codes K]` pairs (the paper's "Dim × Num").
    pub grid: Vec<[usize; 2]>,
    /// Codes per window `M` (1 = the paper's literal model).
    pub codes_per_window: Vec<usize>,
    /// Commitment weight. (default: 0.25)
    #[serde(default = "default_commitment")]
    pub commitment: f64,
    /// Decoder setups.
    pub decoders: Vec<Decoder>,
}

fn default_commitment() -> f64 {
    0.25
}

/// LSTM baseline settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LstmSweep {
    /// Train the LSTM baseline.
    pub enabled: bool,
    /// Hidden size. (default: 40)
    #[serde(default = "default_hidden")]
    pub hidden: usize,
    /// Stacked layers. (default: 2)
    #[serde(default = "default_layers")]
    pub layers: usize,
}

fn default_hidden() -> usize {
    40
}
fn default_layers() -> usize {
    2
}

/// SVM settings (scikit-learn's SVC defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SvmConfig {
    /// Regularisation C. (default: 1.0)
    pub c: f64,
    /// RBF γ; absent = "scale", i.e. 1 / (n_features · Var(X)).
    pub gamma: Option<f64>,
}

impl Default for SvmConfig {
    fn default() -> Self {
        Self { c: 1.0, gamma: None }
    }
}

/// How the latent size, decoder and β are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelectionConfig {
    /// Folds of the grouped k-fold over the non-test cuts (stratified by specimen; over windows
    /// under the random protocol): every model of the sweep is trained once per fold, selected by
    /// its mean validation score, and its fold models are scored on the test cuts. 1 = the single
    /// train/validation split. (default: 1)
    #[serde(default = "default_folds")]
    pub folds: usize,
}

fn default_folds() -> usize {
    1
}

impl Default for SelectionConfig {
    fn default() -> Self {
        Self { folds: default_folds() }
    }
}

/// A reproduction experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReproduceConfig {
    /// Name shown in reports.
    pub name: String,
    /// Seed of splits, initialisation and training.
    pub seed: u64,
    /// Window settings.
    #[serde(default)]
    pub window: WindowConfig,
    /// Optimiser settings.
    #[serde(default)]
    pub train: TrainConfig,
    /// VAE sweep.
    pub vae: VaeSweep,
    /// VQ-VAE sweep.
    pub vqvae: VqVaeSweep,
    /// LSTM baseline.
    pub lstm: LstmSweep,
    /// SVM.
    #[serde(default)]
    pub svm: SvmConfig,
    /// Model selection.
    #[serde(default)]
    pub selection: SelectionConfig,
}

/// A reproduction file that cannot be used.
pub type ConfigError = crate::data_file::DataFileError;

impl ReproduceConfig {
    /// Parses and validates TOML `text`; `path` names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let cfg: ReproduceConfig = crate::data_file::parse_toml(text, path)?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Reads and validates a file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        Self::parse(&crate::data_file::read(path)?, path)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |field: &str, value: String, expected: &str| Err(ConfigError::invalid(path, field, format!("is {value}, expected {expected}")));
        if self.window.history_steps == 0 {
            return bad("window.history_steps", "0".into(), "at least 1");
        }
        if !(self.window.max_step_s > 0.0) {
            return bad("window.max_step_s", self.window.max_step_s.to_string(), "a positive time in s");
        }
        if self.train.max_epochs == 0 {
            return bad("train.max_epochs", "0".into(), "at least 1");
        }
        if self.train.batch_size == 0 {
            return bad("train.batch_size", "0".into(), "at least 1");
        }
        if !(self.train.learning_rate > 0.0 && self.train.learning_rate.is_finite()) {
            return bad("train.learning_rate", self.train.learning_rate.to_string(), "a positive number");
        }
        if let Some(&d) = self.vae.latent_sizes.iter().find(|&&d| d == 0) {
            return bad("vae.latent_sizes", d.to_string(), "sizes of at least 1");
        }
        if let Some(b) = self.vae.betas.iter().find(|b| !(**b >= 0.0 && b.is_finite())) {
            return bad("vae.betas", b.to_string(), "non-negative finite weights");
        }
        if let Some(g) = self.vqvae.grid.iter().find(|g| g[0] == 0 || g[1] < 2) {
            return bad("vqvae.grid", format!("{g:?}"), "[D, K] pairs with D >= 1 and K >= 2");
        }
        if let Some(m) = self.vqvae.codes_per_window.iter().find(|&&m| m == 0) {
            return bad("vqvae.codes_per_window", m.to_string(), "at least 1");
        }
        if self.selection.folds == 0 {
            return bad("selection.folds", "0".into(), "at least 1 (1 = a single train/validation split)");
        }
        if !(self.svm.c > 0.0) {
            return bad("svm.c", self.svm.c.to_string(), "a positive number");
        }
        if let Some(g) = self.svm.gamma.filter(|g| !(*g > 0.0)) {
            return bad("svm.gamma", g.to_string(), "a positive number (or leave it out for \"scale\")");
        }
        Ok(())
    }
}
