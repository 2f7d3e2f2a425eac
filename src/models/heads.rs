//! The decoder heads shared by the VAE and the VQ-VAE: reconstruction of the window
//! (`latent → 40 → 40 → input_dim`) and prediction of the next positions and velocities
//! (`latent → 40 → 40 → 12`), present according to the [`Decoder`] setup; their losses are
//! mean squared errors, summed.
//!
//! Shapes: latent `(batch, latent_dim)`; outputs `(batch, input_dim)` and `(batch, target_dim)`.

use super::mlp::Mlp;
use super::Decoder;
use candle_core::{Result, Tensor};
use candle_nn::{Module, VarBuilder};

/// Reconstruction and/or prediction heads; weights under `reconstruction` and `prediction`.
#[derive(Clone, Debug)]
pub struct Heads {
    reconstruction: Option<Mlp>,
    prediction: Option<Mlp>,
}

impl Heads {
    /// Builds the heads `decoder` asks for.
    pub fn new(decoder: Decoder, latent_dim: usize, hidden: &[usize], input_dim: usize, target_dim: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            reconstruction: if decoder.reconstructs() { Some(Mlp::new(latent_dim, hidden, input_dim, vb.pp("reconstruction"))?) } else { None },
            prediction: if decoder.predicts() { Some(Mlp::new(latent_dim, hidden, target_dim, vb.pp("prediction"))?) } else { None },
        })
    }

    /// The prediction head's output for latent `z`, if there is one.
    pub fn predict(&self, z: &Tensor) -> Result<Option<Tensor>> {
        self.prediction.as_ref().map(|p| p.forward(z)).transpose()
    }

    /// The reconstruction head's output for latent `z`, if there is one.
    pub fn reconstruct(&self, z: &Tensor) -> Result<Option<Tensor>> {
        self.reconstruction.as_ref().map(|r| r.forward(z)).transpose()
    }

    /// Summed MSE of the heads against input `x` and target `y`, with the named parts.
    pub fn losses(&self, z: &Tensor, x: &Tensor, y: &Tensor) -> Result<(Tensor, Vec<(&'static str, Tensor)>)> {
        let mut parts = Vec::new();
        let mut total = Tensor::zeros((), x.dtype(), x.device())?;
        if let Some(r) = self.reconstruct(z)? {
            let l = candle_nn::loss::mse(&r, x)?;
            total = (total + &l)?;
            parts.push(("reconstruction", l));
        }
        if let Some(p) = self.predict(z)? {
            let l = candle_nn::loss::mse(&p, y)?;
            total = (total + &l)?;
            parts.push(("prediction", l));
        }
        Ok((total, parts))
    }
}
