//! Seeded weight initialisation. candle's CPU generator cannot be seeded
//! (`Device::Cpu.set_seed` fails), so every variable is overwritten after construction with
//! values drawn from its own [`crate::seed`] stream, named after the variable: the result does
//! not depend on the order in which variables were created.
//!
//! Bounds follow PyTorch's defaults: `Linear` weights and biases `U(−1/√fan_in, 1/√fan_in)`,
//! LSTM weights and biases `U(−1/√hidden, 1/√hidden)`, VQ codebooks `U(−1/K, 1/K)`.

use crate::seed;
use candle_core::{Result, Tensor};
use candle_nn::VarMap;
use rand::RngExt;

/// Overwrites every variable of `varmap` with seeded uniform values (see the module doc).
pub fn seeded_init(varmap: &VarMap, seed_value: u64) -> Result<()> {
    let data = varmap.data().lock().expect("varmap lock poisoned");
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for name in names {
        let var = &data[name];
        let dims = var.dims().to_vec();
        let bound = bound_for(name, &dims, &data);
        let mut rng = seed::rng(seed_value, &format!("init/{name}"));
        let n: usize = dims.iter().product();
        let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..=bound)).collect();
        var.set(&Tensor::from_vec(values, dims.as_slice(), var.device())?)?;
    }
    Ok(())
}

fn bound_for(name: &str, dims: &[usize], all: &std::collections::HashMap<String, candle_core::Var>) -> f32 {
    if name.ends_with("codebook") {
        return 1.0 / dims[0].max(1) as f32;
    }
    if name.contains("weight_ih") || name.contains("weight_hh") || name.contains("bias_ih") || name.contains("bias_hh") {
        // LSTM: hidden = rows / 4 of the gate matrices.
        return 1.0 / ((dims[0] / 4).max(1) as f32).sqrt();
    }
    let fan_in = if dims.len() >= 2 {
        dims[1]
    } else if let Some(prefix) = name.strip_suffix("bias") {
        all.get(&format!("{prefix}weight")).map(|w| w.dims().get(1).copied().unwrap_or(1)).unwrap_or(dims[0])
    } else {
        dims[0]
    };
    1.0 / (fan_in.max(1) as f32).sqrt()
}
