//! A plain multilayer perceptron: `Linear → ReLU → … → Linear`, the building block of the
//! encoders and decoders (the paper's "two hidden layers of 40, ReLU").
//!
//! Input `(batch, in_dim)`, output `(batch, out_dim)`. Weights are named `l0`, `l1`, … under
//! the builder's prefix.

use candle_core::{Result, Tensor};
use candle_nn::{linear, Linear, Module, VarBuilder};

/// An MLP with ReLU between layers and no activation after the last one.
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// Builds `in_dim → hidden[0] → … → out_dim`.
    pub fn new(in_dim: usize, hidden: &[usize], out_dim: usize, vb: VarBuilder) -> Result<Self> {
        let mut dims = vec![in_dim];
        dims.extend_from_slice(hidden);
        dims.push(out_dim);
        let layers = dims.windows(2).enumerate().map(|(i, d)| linear(d[0], d[1], vb.pp(format!("l{i}")))).collect::<Result<Vec<_>>>()?;
        Ok(Self { layers })
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(&h)?;
            if i + 1 < self.layers.len() {
                h = h.relu()?;
            }
        }
        Ok(h)
    }
}
