//! The prediction baseline: a 2-layer stacked LSTM (hidden 40) over the `H`-step window,
//! whose last hidden state feeds a linear head predicting the next positions and velocities
//! (normalised deltas, like the latent models' prediction decoders).
//!
//! Shapes: input `(batch, H·18)` (the flattened window, reshaped to `(batch, H, 18)`), output
//! `(batch, 12)`.

use super::Loss;
use candle_core::{Result, Tensor};
use candle_nn::rnn::{lstm, LSTMConfig, LSTM, RNN};
use candle_nn::{linear, Linear, Module, VarBuilder};
use serde::{Deserialize, Serialize};

/// LSTM hyper-parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LstmConfig {
    /// Channels per step. (default: 18)
    pub input_channels: usize,
    /// Steps per window `H`. (default: 5)
    pub history_steps: usize,
    /// Hidden size of each layer. (default: 40)
    pub hidden: usize,
    /// Stacked layers. (default: 2)
    pub layers: usize,
    /// Output size. (default: 12)
    pub target_dim: usize,
}

impl Default for LstmConfig {
    fn default() -> Self {
        Self { input_channels: 18, history_steps: 5, hidden: 40, layers: 2, target_dim: 12 }
    }
}

/// The LSTM baseline.
#[derive(Clone, Debug)]
pub struct Lstm {
    layers: Vec<LSTM>,
    head: Linear,
    cfg: LstmConfig,
}

impl Lstm {
    /// Builds the model; weights under `lstm{i}` and `head`.
    pub fn new(cfg: &LstmConfig, vb: VarBuilder) -> Result<Self> {
        let layers = (0..cfg.layers)
            .map(|i| {
                let input = if i == 0 { cfg.input_channels } else { cfg.hidden };
                lstm(input, cfg.hidden, LSTMConfig::default(), vb.pp(format!("lstm{i}")))
            })
            .collect::<Result<Vec<_>>>()?;
        let head = linear(cfg.hidden, cfg.target_dim, vb.pp("head"))?;
        Ok(Self { layers, head, cfg: cfg.clone() })
    }

    /// The configuration.
    pub fn config(&self) -> &LstmConfig {
        &self.cfg
    }

    /// Predicted normalised deltas `(batch, 12)`.
    pub fn predict(&self, x: &Tensor) -> Result<Tensor> {
        let b = x.dim(0)?;
        let mut seq = x.reshape((b, self.cfg.history_steps, self.cfg.input_channels))?;
        let mut last = None;
        for layer in &self.layers {
            let states = layer.seq(&seq)?;
            last = states.last().map(|s| s.h.clone());
            seq = layer.states_to_tensor(&states)?;
        }
        let h = last.ok_or_else(|| candle_core::Error::Msg("LSTM over an empty window".into()))?;
        self.head.forward(&h)
    }

    /// Mean squared error of the prediction.
    pub fn loss(&self, x: &Tensor, y: &Tensor) -> Result<Loss> {
        let l = candle_nn::loss::mse(&self.predict(x)?, y)?;
        Ok(Loss { total: l.clone(), parts: vec![("prediction", l)] })
    }
}
