//! The LSTM cell's element-wise part as one candle operation, forward and backward.
//!
//! Given the projections of a step, `x Wᵢₕᵀ + h₋ Wₕₕᵀ`, `(batch, 4·hidden)` in PyTorch's gate
//! order i, f, g, o, the summed biases `bᵢₕ + bₕₕ` `(4·hidden)` and the previous cell state
//! `c₋` `(batch, hidden)`: with `a = projections + b`,
//! `c = σ(a_f) c₋ + σ(a_i) tanh(a_g)`, `h = σ(a_o) tanh(c)`. Written with candle's tensor
//! operations that is a dozen graph nodes per step, each allocating its output and, in the
//! backward pass, its gradient (the bias's a reduction over the batch); at 40 hidden units that
//! bookkeeping, not the arithmetic, is the cost of training the LSTM. Here it is one node whose
//! output is `[h, c]`; it keeps `tanh c` and the gate activations beside the graph, in the
//! node itself, so that its backward is one loop with no `exp` at all, and the
//! gradients flowing into the node (zero-filled by candle's `narrow` backward) span `h` and `c`
//! only.

use candle_core::{CpuStorage, CustomOp3, Device, Layout, Result, Shape, Tensor};
use std::sync::Mutex;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// `tanh x = 1 − 2 / (e^{2x} + 1)`: through `exp`, several times faster than libm's `tanhf`
/// (which goes through `expm1f`) and within 1e-7 of it absolutely; saturates cleanly at ±1.
fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / ((2.0 * x).exp() + 1.0)
}

/// Contiguous `f32` data of a CPU tensor argument.
fn data<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { return Err(candle_core::Error::Msg(format!("lstm cell: {what} must be f32"))) };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => Err(candle_core::Error::Msg(format!("lstm cell: {what} must be contiguous"))),
    }
}

/// Checks that `len` is `want` (`what` names the argument).
fn check_len(len: usize, want: usize, what: &str) -> Result<()> {
    if len == want {
        Ok(())
    } else {
        Err(candle_core::Error::Msg(format!("lstm cell: {what} has {len} values, expected {want}")))
    }
}

/// `(hidden, batch)` of a step whose cell state has `cell_len` values, checked to be whole rows.
fn rows(hidden: usize, cell_len: usize) -> Result<(usize, usize)> {
    let h = hidden.max(1);
    let b = cell_len / h;
    check_len(cell_len, b * h, "cell state")?;
    Ok((h, b))
}

/// The forward node: `(projections (b, 4h), c₋ (b, h), bias (4h))` → flat `[h (b·h), c (b·h)]`.
/// `saved` keeps, for the backward, `[tanh c (b·h), σ(a_i), σ(a_f), tanh(a_g), σ(a_o) (b·4h)]`.
struct Cell {
    hidden: usize,
    saved: Mutex<Option<Tensor>>,
}

impl CustomOp3 for Cell {
    fn name(&self) -> &'static str {
        "lstm-cell"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let (p, c_prev, bias) = (data(s1, l1, "projections")?, data(s2, l2, "cell state")?, data(s3, l3, "bias")?);
        let (h, b) = rows(self.hidden, c_prev.len())?;
        check_len(p.len(), 4 * b * h, "projections")?;
        check_len(bias.len(), 4 * h, "bias")?;
        let (mut out, mut saved) = (vec![0f32; 2 * b * h], vec![0f32; 5 * b * h]);
        let (h_out, c_out) = out.split_at_mut(b * h);
        let (tanh_c, act) = saved.split_at_mut(b * h);
        for r in 0..b {
            let a = &p[r * 4 * h..(r + 1) * 4 * h];
            let s = &mut act[r * 4 * h..(r + 1) * 4 * h];
            for k in 0..h {
                let (i, f, g, o) = (sigmoid(a[k] + bias[k]), sigmoid(a[h + k] + bias[h + k]), tanh(a[2 * h + k] + bias[2 * h + k]), sigmoid(a[3 * h + k] + bias[3 * h + k]));
                let c = f * c_prev[r * h + k] + i * g;
                c_out[r * h + k] = c;
                tanh_c[r * h + k] = tanh(c);
                h_out[r * h + k] = o * tanh_c[r * h + k];
                (s[k], s[h + k], s[2 * h + k], s[3 * h + k]) = (i, f, g, o);
            }
        }
        *self.saved.lock().map_err(|_| candle_core::Error::Msg("lstm cell: poisoned lock".into()))? = Some(Tensor::from_vec(saved, 5 * b * h, &Device::Cpu)?);
        Ok((CpuStorage::F32(out), Shape::from(2 * b * h)))
    }

    fn bwd(&self, _p: &Tensor, c_prev: &Tensor, _bias: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (b, h) = c_prev.dims2()?;
        let saved = self.saved.lock().map_err(|_| candle_core::Error::Msg("lstm cell: poisoned lock".into()))?.clone();
        let saved = saved.ok_or_else(|| candle_core::Error::Msg("lstm cell: backward before forward".into()))?;
        let flat = saved.apply_op3_no_bwd(&c_prev.contiguous()?, &grad_res.contiguous()?, &CellGrad { hidden: h })?;
        let grad_p = flat.narrow(0, 0, b * 4 * h)?.reshape((b, 4 * h))?;
        let grad_c = flat.narrow(0, b * 4 * h, b * h)?.reshape((b, h))?;
        let grad_bias = flat.narrow(0, b * 5 * h, 4 * h)?;
        Ok((Some(grad_p), Some(grad_c), Some(grad_bias)))
    }
}

/// The backward node: `(the forward's saved values, c₋, ∂L/∂output)` → flat
/// `[∂L/∂projections (b·4h), ∂L/∂c₋ (b·h), ∂L/∂bias (4h)]`.
struct CellGrad {
    hidden: usize,
}

impl CustomOp3 for CellGrad {
    fn name(&self) -> &'static str {
        "lstm-cell-grad"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let (saved, c_prev, grad) = (data(s1, l1, "saved values")?, data(s2, l2, "cell state")?, data(s3, l3, "gradient")?);
        let (h, b) = rows(self.hidden, c_prev.len())?;
        check_len(saved.len(), 5 * b * h, "saved values")?;
        check_len(grad.len(), 2 * b * h, "gradient")?;
        let (tanh_c, act) = saved.split_at(b * h);
        let (dh_in, dc_in) = (&grad[..b * h], &grad[b * h..2 * b * h]);
        let mut out = vec![0f32; 5 * b * h + 4 * h];
        let (da, rest) = out.split_at_mut(4 * b * h);
        let (dc_prev, dbias) = rest.split_at_mut(b * h);
        for r in 0..b {
            let s = &act[r * 4 * h..(r + 1) * 4 * h];
            let d = &mut da[r * 4 * h..(r + 1) * 4 * h];
            for k in 0..h {
                let n = r * h + k;
                let (i, f, g, o) = (s[k], s[h + k], s[2 * h + k], s[3 * h + k]);
                let tc = tanh_c[n];
                let dc = dc_in[n] + dh_in[n] * o * (1.0 - tc * tc);
                d[k] = dc * g * i * (1.0 - i);
                d[h + k] = dc * c_prev[n] * f * (1.0 - f);
                d[2 * h + k] = dc * i * (1.0 - g * g);
                d[3 * h + k] = dh_in[n] * tc * o * (1.0 - o);
                dc_prev[n] = dc * f;
            }
            for (acc, v) in dbias.iter_mut().zip(d.iter()) {
                *acc += v;
            }
        }
        Ok((CpuStorage::F32(out), Shape::from(5 * b * h + 4 * h)))
    }
}

/// One LSTM step: `(h, c)` from the step's summed projections `(b, 4h)`, the summed biases
/// `(4h)` and the previous cell state `(b, h)`.
pub fn step(projections: &Tensor, bias: &Tensor, c_prev: &Tensor) -> Result<(Tensor, Tensor)> {
    let (b, h) = c_prev.dims2()?;
    let out = projections.contiguous()?.apply_op3(&c_prev.contiguous()?, bias, Cell { hidden: h, saved: Mutex::new(None) })?;
    Ok((out.narrow(0, 0, b * h)?.reshape((b, h))?, out.narrow(0, b * h, b * h)?.reshape((b, h))?))
}

/// `x wᵀ` for an input `x` that needs no gradient (the data fed to the first layer): candle's
/// matmul backward computes the gradient of both factors, and that of `x` (its matmul, a
/// zero-filled buffer and an add per step) would be thrown away. The forward and the weight
/// gradient are candle's own matmuls on the same operands, so the results are unchanged.
struct InputProjection;

impl candle_core::CustomOp2 for InputProjection {
    fn name(&self) -> &'static str {
        "lstm-input-projection"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> Result<(CpuStorage, Shape)> {
        use candle_core::backend::BackendStorage;
        let ((m, k), (k2, n)) = (l1.shape().dims2()?, l2.shape().dims2()?);
        check_len(k2, k, "projection weight rows")?;
        Ok((s1.matmul(s2, (1, m, n, k), l1, l2)?, Shape::from((m, n))))
    }

    fn bwd(&self, x: &Tensor, _w_t: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>)> {
        Ok((None, Some(x.t()?.matmul(grad_res)?)))
    }
}

/// `x w_t`, with no gradient computed for `x` when `x` needs none.
pub fn project(x: &Tensor, w_t: &Tensor) -> Result<Tensor> {
    if x.track_op() {
        x.matmul(w_t)
    } else {
        x.apply_op2(w_t, InputProjection)
    }
}
