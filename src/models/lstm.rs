//! The prediction baseline: a 2-layer stacked LSTM (hidden 40) over the `H`-step window,
//! whose last hidden state feeds a linear head predicting the next positions and velocities
//! (normalised deltas, like the latent models' prediction decoders).
//!
//! Shapes: input `(batch, H·18)` (the flattened window, reshaped to `(batch, H, 18)`), output
//! `(batch, 12)`.

use super::Loss;
use candle_core::{Result, Tensor};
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

/// One LSTM layer (PyTorch's gate order i, f, g, o and variable names, so checkpoints and the
/// seeded initialisation are those of `candle_nn::rnn::LSTM`), computed over the whole window
/// as one fused operation ([`super::lstm_layer`]) instead of candle's step-by-step cell.
#[derive(Clone, Debug)]
struct Layer {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hh: Tensor,
    hidden: usize,
}

impl Layer {
    fn new(input: usize, hidden: usize, vb: VarBuilder) -> Result<Self> {
        let init = candle_nn::init::DEFAULT_KAIMING_UNIFORM;
        let zero = candle_nn::Init::Const(0.0);
        Ok(Self {
            w_ih: vb.get_with_hints((4 * hidden, input), "weight_ih_l0", init)?,
            w_hh: vb.get_with_hints((4 * hidden, hidden), "weight_hh_l0", init)?,
            b_ih: vb.get_with_hints(4 * hidden, "bias_ih_l0", zero)?,
            b_hh: vb.get_with_hints(4 * hidden, "bias_hh_l0", zero)?,
            hidden,
        })
    }

    /// Hidden states of every step `(T·b, hidden)` from the inputs of every step `(T·b, in)`,
    /// both step-major.
    fn seq(&self, xs: &Tensor, steps: usize) -> Result<Tensor> {
        let weights = Tensor::cat(&[&self.w_ih, &self.w_hh], 1)?;
        let bias = (&self.b_ih + &self.b_hh)?;
        super::lstm_layer::forward(xs, &weights, &bias, steps, self.hidden)
    }
}

/// The LSTM baseline.
#[derive(Clone, Debug)]
pub struct Lstm {
    layers: Vec<Layer>,
    head: Linear,
    cfg: LstmConfig,
}

impl Lstm {
    /// Builds the model; weights under `lstm{i}` and `head`.
    pub fn new(cfg: &LstmConfig, vb: VarBuilder) -> Result<Self> {
        let layers = (0..cfg.layers)
            .map(|i| {
                let input = if i == 0 { cfg.input_channels } else { cfg.hidden };
                Layer::new(input, cfg.hidden, vb.pp(format!("lstm{i}")))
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
        let (b, steps, channels) = (x.dim(0)?, self.cfg.history_steps, self.cfg.input_channels);
        if steps == 0 {
            return Err(candle_core::Error::Msg("LSTM over an empty window".into()));
        }
        // (b, H·18) → step-major (H·b, 18).
        let mut seq = x.reshape((b, steps, channels))?.transpose(0, 1)?.contiguous()?.reshape((steps * b, channels))?;
        for layer in &self.layers {
            seq = layer.seq(&seq, steps)?;
        }
        self.head.forward(&seq.narrow(0, (steps - 1) * b, b)?)
    }

    /// Mean squared error of the prediction.
    pub fn loss(&self, x: &Tensor, y: &Tensor) -> Result<Loss> {
        let l = candle_nn::loss::mse(&self.predict(x)?, y)?;
        Ok(Loss { total: l.clone(), parts: vec![("prediction", l)] })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::rnn::{LSTMConfig, RNN};
    use candle_nn::VarMap;

    #[test]
    fn the_fused_layers_compute_what_candles_lstm_computes_with_the_same_weights() {
        let cfg = LstmConfig::default();
        let vm = VarMap::new();
        let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let model = Lstm::new(&cfg, vb.clone()).unwrap();
        crate::models::init::seeded_init(&vm, 7).unwrap();
        // candle's own cells on the same variables (looked up by name in the same map).
        let reference: Vec<candle_nn::rnn::LSTM> = (0..cfg.layers)
            .map(|i| {
                let input = if i == 0 { cfg.input_channels } else { cfg.hidden };
                candle_nn::rnn::lstm(input, cfg.hidden, LSTMConfig::default(), vb.pp(format!("lstm{i}"))).unwrap()
            })
            .collect();
        let head = linear(cfg.hidden, cfg.target_dim, vb.pp("head")).unwrap();
        let b = 9;
        let n = b * cfg.history_steps * cfg.input_channels;
        let x = Tensor::from_vec((0..n).map(|i| (i as f32 * 0.37).sin() * 1.5).collect::<Vec<f32>>(), (b, cfg.history_steps * cfg.input_channels), &Device::Cpu).unwrap();
        let mut seq = x.reshape((b, cfg.history_steps, cfg.input_channels)).unwrap();
        let mut last = None;
        for layer in &reference {
            let states = layer.seq(&seq).unwrap();
            last = states.last().map(|s| s.h.clone());
            seq = layer.states_to_tensor(&states).unwrap();
        }
        let want = head.forward(&last.unwrap()).unwrap();
        let got = model.predict(&x).unwrap();
        let diff = (got - &want).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
        let scale = want.abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(scale > 0.01, "a non-trivial output: {scale}");
        assert!(diff < 1e-5, "largest difference {diff}");
        // The fused backward: the same gradient of a loss for every variable, both layers'
        // gates, biases and the head included.
        let (g_want, g_got) = (want.sqr().unwrap().sum_all().unwrap().backward().unwrap(), model.predict(&x).unwrap().sqr().unwrap().sum_all().unwrap().backward().unwrap());
        let vars = vm.data().lock().unwrap();
        assert_eq!(vars.len(), 4 * cfg.layers + 2);
        for (name, var) in vars.iter() {
            let (a, b) = (g_want.get(var.as_tensor()).unwrap(), g_got.get(var.as_tensor()).unwrap_or_else(|| panic!("no gradient for {name}")));
            let d = (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
            let m = a.abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
            assert!(m > 1e-4 && d <= 1e-4 * m + 1e-7, "{name}: gradient differs by {d} (largest {m})");
        }
    }
}
