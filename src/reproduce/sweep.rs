//! Expands a [`ReproduceConfig`] into the list of models to train.

use super::config::ReproduceConfig;
use crate::dataset::CHANNELS;
use crate::models::{LstmConfig, ModelSpec, VaeConfig, VqVaeConfig};

/// Model family, as used in `results.json` keys.
pub fn family(spec: &ModelSpec) -> &'static str {
    match spec {
        ModelSpec::Vae(_) => "vae",
        ModelSpec::VqVae(_) => "vqvae",
        ModelSpec::Lstm(_) => "lstm",
    }
}

/// Every model of the sweep, in a fixed order: VAEs, VQ-VAEs, then the LSTM.
pub fn model_specs(cfg: &ReproduceConfig) -> Vec<ModelSpec> {
    let h = cfg.window.history_steps;
    let input_dim = h * CHANNELS;
    let mut specs = Vec::new();
    for &decoder in &cfg.vae.decoders {
        for &latent_dim in &cfg.vae.latent_sizes {
            for &beta in &cfg.vae.betas {
                specs.push(ModelSpec::Vae(VaeConfig { input_dim, latent_dim, beta, decoder, ..VaeConfig::default() }));
            }
        }
    }
    for &decoder in &cfg.vqvae.decoders {
        for &[code_dim, n_codes] in &cfg.vqvae.grid {
            for &codes_per_window in &cfg.vqvae.codes_per_window {
                specs.push(ModelSpec::VqVae(VqVaeConfig { input_dim, code_dim, n_codes, codes_per_window, commitment: cfg.vqvae.commitment, decoder, ..VqVaeConfig::default() }));
            }
        }
    }
    if cfg.lstm.enabled {
        specs.push(ModelSpec::Lstm(LstmConfig { input_channels: CHANNELS, history_steps: h, hidden: cfg.lstm.hidden, layers: cfg.lstm.layers, ..LstmConfig::default() }));
    }
    specs
}

/// A file-system-safe name for a model, e.g. `vae_d11_b0.1_both`.
pub fn slug(spec: &ModelSpec) -> String {
    match spec {
        ModelSpec::Vae(c) => format!("vae_d{}_b{}_{}", c.latent_dim, c.beta, c.decoder.name()),
        ModelSpec::VqVae(c) => format!("vqvae_{}x{}_m{}_{}", c.code_dim, c.n_codes, c.codes_per_window, c.decoder.name()),
        ModelSpec::Lstm(c) => format!("lstm_{}x{}", c.layers, c.hidden),
    }
}
