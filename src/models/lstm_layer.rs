//! One LSTM layer over a whole window as a single candle operation, forward and backward.
//!
//! Inputs: the layer's inputs of every step, `(T·b, in)` step-major (step `t`'s batch is rows
//! `t·b … t·b + b`), the weights `W = [Wᵢₕ | Wₕₕ]` `(4h, in + h)` in PyTorch's gate order
//! i, f, g, o, and the summed biases `bᵢₕ + bₕₕ` `(4h)`. Output: the hidden states of every
//! step, `(T·b, h)`, the same layout, so a stacked layer takes it as its input unchanged.
//! With `a_t = x_t Wᵢₕᵀ + h_{t−1} Wₕₕᵀ + b` (`h₋₁ = c₋₁ = 0`):
//! `c_t = σ(a_f) c_{t−1} + σ(a_i) tanh(a_g)`, `h_t = σ(a_o) tanh(c_t)`.
//!
//! Why one node: at 40 hidden units and five steps a step-by-step graph (two matmuls, an add and
//! the cell per step and layer, each allocating its output and, backwards, its gradient, and
//! candle summing the weight gradients step by step) costs more in bookkeeping than in
//! arithmetic. Here the forward is one matrix product for every step's input projection, one
//! recurrent product per step accumulated into it, and the cell; the backward runs back through
//! time once, one recurrent product per step, and then forms the weight gradient
//! `∂W = Σ_t ∂a_tᵀ [x_t | h_{t−1}]` and the inputs' gradient `∂X = ∂A Wᵢₕ` as one product
//! each over all steps. The products are the `gemm` crate's (candle's own CPU matmul), on one
//! thread: the same bytes whatever the thread count.

use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};
use std::sync::Mutex;

/// `eˣ` in a form the compiler vectorises (libm's `expf` is a call per element): `2ⁿ · p(r)`
/// with `x = n ln 2 + r`, `|r| ≤ ln 2 / 2`, `ln 2` split in two parts for the reduction and `p`
/// the degree-6 Taylor polynomial (relative error below 3e-7 over the range; `x` clamped to
/// ±87, where `e^±87` is still a normal `f32`, which the gates saturate long before; NaN stays
/// NaN, so a diverging training still shows as one). `n` is
/// rounded by adding 1.5·2²³, which leaves it in the sum's low mantissa bits, and `2ⁿ` is
/// built from those bits: no `round` or float-to-integer conversion, which would not vectorise.
#[inline(always)]
fn exp(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const SHIFT: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 87.0);
    let shifted = x * std::f32::consts::LOG2_E + SHIFT;
    let n = shifted - SHIFT;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0 + r * (1.0 + r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    p * f32::from_bits(shifted.to_bits().wrapping_add(127) << 23)
}

#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// `tanh x = 1 − 2 / (e^{2x} + 1)`: through `exp`, within 2e-7 of the exact value absolutely
/// (a test); saturates cleanly at ±1.
#[inline(always)]
fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

fn err(msg: String) -> candle_core::Error {
    candle_core::Error::Msg(format!("lstm layer: {msg}"))
}

/// Contiguous `f32` data of a CPU tensor argument.
fn data<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else { return Err(err(format!("{what} must be f32"))) };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => Err(err(format!("{what} must be contiguous"))),
    }
}

/// A row-major-or-not matrix view into a slice: element `(r, c)` at `r·rs + c·cs`.
#[derive(Clone, Copy)]
struct View<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    rs: usize,
    cs: usize,
}

impl<'a> View<'a> {
    /// A row-major `rows × cols` block starting at `offset`, rows `stride` apart.
    fn rows(data: &'a [f32], offset: usize, rows: usize, cols: usize, stride: usize) -> View<'a> {
        View { data: &data[offset.min(data.len())..], rows, cols, rs: stride, cs: 1 }
    }

    fn t(self) -> View<'a> {
        View { rows: self.cols, cols: self.rows, rs: self.cs, cs: self.rs, ..self }
    }

    /// Whether every element lies inside the slice.
    fn fits(&self, len: usize) -> bool {
        self.rows == 0 || self.cols == 0 || (self.rows - 1) * self.rs + (self.cols - 1) * self.cs < len
    }
}

/// `dst = (accumulate ? dst : 0) + lhs · rhs`, `dst` row-major `m × n` with row stride
/// `dst_rs`, on one thread.
fn matmul(dst: &mut [f32], dst_rs: usize, accumulate: bool, lhs: View, rhs: View) -> Result<()> {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    if rhs.rows != k {
        return Err(err(format!("product of {m}×{k} and {}×{n}", rhs.rows)));
    }
    let out = View { data: dst, rows: m, cols: n, rs: dst_rs, cs: 1 };
    if !(lhs.fits(lhs.data.len()) && rhs.fits(rhs.data.len()) && out.fits(dst.len())) {
        return Err(err(format!("a {m}×{k} by {k}×{n} product outside its buffers")));
    }
    if m == 0 || n == 0 {
        return Ok(());
    }
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                dst[r * dst_rs..r * dst_rs + n].fill(0.0);
            }
        }
        return Ok(());
    }
    // SAFETY: every element the product reads or writes was checked above to lie inside its
    // slice; `dst` is borrowed mutably, so it cannot alias `lhs` or `rhs`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr(),
            rhs.cs as isize,
            rhs.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
    Ok(())
}

/// Sizes of one call: steps, batch, inputs, hidden.
#[derive(Clone, Copy, Debug)]
struct Dims {
    steps: usize,
    batch: usize,
    input: usize,
    hidden: usize,
}

impl Dims {
    /// Checks the three arguments' lengths against the layer's sizes.
    fn check(&self, x: usize, w: usize, bias: usize) -> Result<()> {
        let Dims { steps, batch, input, hidden } = *self;
        let want = [(x, steps * batch * input, "inputs"), (w, 4 * hidden * (input + hidden), "weights"), (bias, 4 * hidden, "bias")];
        for (got, want, what) in want {
            if got != want {
                return Err(err(format!("{what} have {got} values, expected {want} ({steps} steps × batch {batch}, {input} inputs, {hidden} hidden)")));
            }
        }
        Ok(())
    }
}

/// What the forward keeps for the backward, step-major like the output: the gate activations
/// `[σ(a_i), σ(a_f), tanh(a_g), σ(a_o)]` `(T·b, 4h)`, the cell states `(T·b, h)` and their
/// `tanh` `(T·b, h)`.
struct Saved {
    gates: Vec<f32>,
    cells: Vec<f32>,
    tanh_cells: Vec<f32>,
}

/// The operation; `steps` and `hidden` fix how the flat arguments are read.
struct LayerOp {
    steps: usize,
    hidden: usize,
    saved: Mutex<Option<Saved>>,
}

impl LayerOp {
    fn dims(&self, x_len: usize, bias_len: usize, w_len: usize) -> Result<Dims> {
        let (steps, hidden) = (self.steps.max(1), self.hidden.max(1));
        if bias_len != 4 * hidden || !w_len.is_multiple_of(4 * hidden) || w_len / (4 * hidden) < hidden {
            return Err(err(format!("weights of {w_len} and bias of {bias_len} values do not fit {hidden} hidden units")));
        }
        let input = w_len / (4 * hidden) - hidden;
        let per_step = x_len / steps;
        let batch = per_step.checked_div(input).unwrap_or(0);
        let d = Dims { steps, batch, input, hidden };
        d.check(x_len, w_len, bias_len)?;
        Ok(d)
    }
}

impl CustomOp3 for LayerOp {
    fn name(&self) -> &'static str {
        "lstm-layer"
    }

    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> Result<(CpuStorage, Shape)> {
        let (x, w, bias) = (data(s1, l1, "inputs")?, data(s2, l2, "weights")?, data(s3, l3, "bias")?);
        let d = self.dims(x.len(), bias.len(), w.len())?;
        let Dims { steps, batch: b, input, hidden: h } = d;
        let (g4, wc) = (4 * h, input + h);
        // Every step's input projection at once: A = X Wᵢₕᵀ, (T·b, 4h).
        let mut a = vec![0f32; steps * b * g4];
        matmul(&mut a, g4, false, View::rows(x, 0, steps * b, input, input), View::rows(w, 0, g4, input, wc).t())?;
        let mut hs = vec![0f32; steps * b * h];
        let (mut cells, mut tanh_cells) = (vec![0f32; steps * b * h], vec![0f32; steps * b * h]);
        let zeros = vec![0f32; b * h];
        for t in 0..steps {
            let (rows_g, rows_h) = (t * b * g4..(t + 1) * b * g4, t * b * h..(t + 1) * b * h);
            if t > 0 {
                // a_t += h_{t−1} Wₕₕᵀ (the first step's state is zero).
                let (done, _) = hs.split_at(t * b * h);
                matmul(&mut a[rows_g.clone()], g4, true, View::rows(done, (t - 1) * b * h, b, h, h), View::rows(w, input, g4, h, wc).t())?;
            }
            let (prev, now) = cells.split_at_mut(rows_h.start);
            let c_prev = if t == 0 { &zeros[..] } else { &prev[rows_h.start - b * h..] };
            forward_step(&mut a[rows_g], bias, c_prev, &mut now[..b * h], &mut tanh_cells[rows_h.clone()], &mut hs[rows_h]);
        }
        let saved = Saved { gates: a, cells, tanh_cells };
        *self.saved.lock().map_err(|_| err("poisoned lock".into()))? = Some(saved);
        Ok((CpuStorage::F32(hs), Shape::from((steps * b, h))))
    }

    fn bwd(&self, x: &Tensor, w: &Tensor, bias: &Tensor, res: &Tensor, grad_res: &Tensor) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let guard = self.saved.lock().map_err(|_| err("poisoned lock".into()))?;
        let saved = guard.as_ref().ok_or_else(|| err("backward before forward".into()))?;
        let (xv, wv, hv, gv) = (flat(x)?, flat(w)?, flat(res)?, flat(grad_res)?);
        let d = self.dims(xv.len(), bias.elem_count(), wv.len())?;
        let Dims { steps, batch: b, input, hidden: h } = d;
        if hv.len() != steps * b * h || gv.len() != hv.len() {
            return Err(err(format!("output and its gradient have {} and {} values, expected {}", hv.len(), gv.len(), steps * b * h)));
        }
        let (g4, wc) = (4 * h, input + h);
        // Back through time: ∂a_t from ∂h_t (the output's gradient plus what step t+1 sends
        // back through Wₕₕ) and ∂c_t (what step t+1 sends back through its forget gate).
        let mut da = vec![0f32; steps * b * g4];
        let (mut dh_next, mut dc_next) = (vec![0f32; b * h], vec![0f32; b * h]);
        let zeros = vec![0f32; b * h];
        for t in (0..steps).rev() {
            let (rows_g, rows_h) = (t * b * g4..(t + 1) * b * g4, t * b * h..(t + 1) * b * h);
            let c_prev = if t == 0 { &zeros[..] } else { &saved.cells[rows_h.start - b * h..rows_h.start] };
            let step = CellSaved { gates: &saved.gates[rows_g.clone()], tanh_c: &saved.tanh_cells[rows_h.clone()], c_prev };
            backward_step(step, &gv[rows_h], &mut dh_next, &mut dc_next, &mut da[rows_g], h);
            if t > 0 {
                matmul(&mut dh_next, h, false, View::rows(&da, t * b * g4, b, g4, g4), View::rows(&wv, input, g4, h, wc))?;
            }
        }
        // ∂W = [∂Aᵀ X | ∂A_{1..}ᵀ H_{..T−1}], (4h, in + h), one product each over all steps.
        let mut dw = vec![0f32; g4 * wc];
        matmul(&mut dw, wc, false, View::rows(&da, 0, steps * b, g4, g4).t(), View::rows(&xv, 0, steps * b, input, input))?;
        if steps > 1 {
            let m = (steps - 1) * b;
            matmul(&mut dw[input..], wc, false, View::rows(&da, b * g4, m, g4, g4).t(), View::rows(&hv, 0, m, h, h))?;
        }
        let mut dbias = vec![0f32; g4];
        for row in da.chunks_exact(g4) {
            for (acc, v) in dbias.iter_mut().zip(row) {
                *acc += v;
            }
        }
        // ∂X = ∂A Wᵢₕ, only when the inputs need it (a stacked layer's, not the data's).
        let dx = if x.track_op() {
            let mut dx = vec![0f32; steps * b * input];
            matmul(&mut dx, input, false, View::rows(&da, 0, steps * b, g4, g4), View::rows(&wv, 0, g4, input, wc))?;
            Some(Tensor::from_vec(dx, x.shape(), x.device())?)
        } else {
            None
        };
        Ok((dx, Some(Tensor::from_vec(dw, w.shape(), w.device())?), Some(Tensor::from_vec(dbias, bias.shape(), bias.device())?)))
    }
}

/// The cells of one step, forward, `b` rows of [`cell_forward`]: `a` `(b, 4h)`, the states
/// `(b, h)`. Compiled for AVX2 where the CPU has it (8 lanes instead of SSE2's 4); no fused
/// multiply-add is enabled, so either path rounds every operation alike: the same bytes.
fn forward_step(a: &mut [f32], bias: &[f32], c_prev: &[f32], c: &mut [f32], tanh_c: &mut [f32], h_out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { forward_step_avx2(a, bias, c_prev, c, tanh_c, h_out) };
    }
    forward_step_any(a, bias, c_prev, c, tanh_c, h_out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn forward_step_avx2(a: &mut [f32], bias: &[f32], c_prev: &[f32], c: &mut [f32], tanh_c: &mut [f32], h_out: &mut [f32]) {
    forward_step_any(a, bias, c_prev, c, tanh_c, h_out)
}

#[inline(always)]
fn forward_step_any(a: &mut [f32], bias: &[f32], c_prev: &[f32], c: &mut [f32], tanh_c: &mut [f32], h_out: &mut [f32]) {
    let (h, g4) = (bias.len() / 4, bias.len());
    let rows = a.chunks_exact_mut(g4).zip(c_prev.chunks_exact(h)).zip(c.chunks_exact_mut(h)).zip(tanh_c.chunks_exact_mut(h)).zip(h_out.chunks_exact_mut(h));
    for ((((gates, c_prev), c), tanh_c), h_out) in rows {
        cell_forward(gates, bias, c_prev, c, tanh_c, h_out);
    }
}

/// The cells of one step, backward, `b` rows of [`cell_backward`] (dispatched like
/// [`forward_step`]).
fn backward_step(s: CellSaved, dh_out: &[f32], dh_next: &mut [f32], dc_next: &mut [f32], da: &mut [f32], h: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { backward_step_avx2(s, dh_out, dh_next, dc_next, da, h) };
    }
    backward_step_any(s, dh_out, dh_next, dc_next, da, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn backward_step_avx2(s: CellSaved, dh_out: &[f32], dh_next: &mut [f32], dc_next: &mut [f32], da: &mut [f32], h: usize) {
    backward_step_any(s, dh_out, dh_next, dc_next, da, h)
}

#[inline(always)]
fn backward_step_any(s: CellSaved, dh_out: &[f32], dh_next: &mut [f32], dc_next: &mut [f32], da: &mut [f32], h: usize) {
    let saved = s.gates.chunks_exact(4 * h).zip(s.tanh_c.chunks_exact(h)).zip(s.c_prev.chunks_exact(h));
    let grads = dh_out.chunks_exact(h).zip(dh_next.chunks_exact_mut(h)).zip(dc_next.chunks_exact_mut(h)).zip(da.chunks_exact_mut(4 * h));
    for (((gates, tanh_c), c_prev), (((dh_out, dh_next), dc_next), da)) in saved.zip(grads) {
        cell_backward(CellSaved { gates, tanh_c, c_prev }, dh_out, dh_next, dc_next, da);
    }
}

/// One row's cell, forward (inlined into the step loops): the projections `gates` (`4h`, i f g o) become the gate
/// activations; writes the cell state, its `tanh` and the hidden state.
#[inline(always)]
fn cell_forward(gates: &mut [f32], bias: &[f32], c_prev: &[f32], c: &mut [f32], tanh_c: &mut [f32], h_out: &mut [f32]) {
    let h = c.len();
    for (z, b) in gates.iter_mut().zip(bias) {
        *z += b;
    }
    let (i, rest) = gates.split_at_mut(h);
    let (f, rest) = rest.split_at_mut(h);
    let (g, o) = rest.split_at_mut(h);
    for gate in [&mut *i, &mut *f, &mut *o] {
        for v in gate.iter_mut() {
            *v = sigmoid(*v);
        }
    }
    for v in g.iter_mut() {
        *v = tanh(*v);
    }
    for k in 0..h {
        c[k] = f[k] * c_prev[k] + i[k] * g[k];
        tanh_c[k] = tanh(c[k]);
        h_out[k] = o[k] * tanh_c[k];
    }
}

/// What the backward of one row's cell reads from the forward.
struct CellSaved<'a> {
    gates: &'a [f32],
    tanh_c: &'a [f32],
    c_prev: &'a [f32],
}

/// One row's cell, backward: `∂a` (`4h`) from the output's gradient `dh_out`, plus what the
/// next step sends back (`dh_next` through Wₕₕ, `dc_next` through its forget gate); `dc_next`
/// becomes what this step sends to the one before.
#[inline(always)]
fn cell_backward(s: CellSaved, dh_out: &[f32], dh_next: &mut [f32], dc_next: &mut [f32], da: &mut [f32]) {
    let h = s.tanh_c.len();
    let (i, f, g, o) = (&s.gates[..h], &s.gates[h..2 * h], &s.gates[2 * h..3 * h], &s.gates[3 * h..4 * h]);
    let (da_i, rest) = da.split_at_mut(h);
    let (da_f, rest) = rest.split_at_mut(h);
    let (da_g, da_o) = rest.split_at_mut(h);
    let (tc, c_prev) = (s.tanh_c, s.c_prev);
    for k in 0..h {
        let dh = dh_out[k] + dh_next[k];
        let dc = dc_next[k] + dh * o[k] * (1.0 - tc[k] * tc[k]);
        da_i[k] = dc * g[k] * i[k] * (1.0 - i[k]);
        da_f[k] = dc * c_prev[k] * f[k] * (1.0 - f[k]);
        da_g[k] = dc * i[k] * (1.0 - g[k] * g[k]);
        da_o[k] = dh * tc[k] * o[k] * (1.0 - o[k]);
        dc_next[k] = dc * f[k];
    }
}

/// A tensor's values, row-major.
fn flat(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()?.to_vec1::<f32>()
}

/// The hidden states of every step `(T·b, h)` of one layer, from its inputs `(T·b, in)`
/// step-major, its weights `[Wᵢₕ | Wₕₕ]` `(4h, in + h)` and summed biases `(4h)`.
pub fn forward(inputs: &Tensor, weights: &Tensor, bias: &Tensor, steps: usize, hidden: usize) -> Result<Tensor> {
    inputs.contiguous()?.apply_op3(&weights.contiguous()?, &bias.contiguous()?, LayerOp { steps, hidden, saved: Mutex::new(None) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vectorisable_exp_and_tanh_are_within_3e_7_and_2e_7_and_keep_nan() {
        let mut worst = 0f64;
        for i in 0..=200_000 {
            let x = -87.0 + 174.0 * i as f32 / 200_000.0;
            let (got, want) = (exp(x) as f64, (x as f64).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 3e-7, "largest relative error {worst}");
        let worst_tanh = (0..=200_000).map(|i| -12.0 + 24.0 * i as f32 / 200_000.0).map(|x| (tanh(x) as f64 - (x as f64).tanh()).abs()).fold(0.0, f64::max);
        assert!(worst_tanh < 2e-7, "largest absolute tanh error {worst_tanh}");
        assert!(exp(f32::NAN).is_nan() && sigmoid(f32::NAN).is_nan() && tanh(f32::NAN).is_nan());
        assert_eq!((sigmoid(-200.0), sigmoid(200.0), tanh(-200.0), tanh(200.0)), (sigmoid(-87.0), 1.0, -1.0, 1.0));
        assert!(sigmoid(-200.0) < 1e-37);
    }

    /// Values of every sign and size, seeded.
    fn values(n: usize, seed: u32, scale: f32) -> Vec<f32> {
        (0..n).map(|i| ((i as f32 * 0.618 + seed as f32 * 1.7).sin() * 43758.547).fract() * 2.0 * scale - scale).collect()
    }

    #[test]
    fn the_avx2_step_loops_give_the_bytes_of_the_portable_ones() {
        let (b, h) = (7, 40);
        let bias = values(4 * h, 1, 0.5);
        let (a, c_prev) = (values(b * 4 * h, 2, 6.0), values(b * h, 3, 2.0));
        let run = |dispatch: bool| {
            let (mut a, mut c, mut tc, mut ho) = (a.clone(), vec![0f32; b * h], vec![0f32; b * h], vec![0f32; b * h]);
            if dispatch {
                forward_step(&mut a, &bias, &c_prev, &mut c, &mut tc, &mut ho);
            } else {
                forward_step_any(&mut a, &bias, &c_prev, &mut c, &mut tc, &mut ho);
            }
            let (dh_out, mut dh_next, mut dc_next, mut da) = (values(b * h, 4, 1.0), values(b * h, 5, 1.0), values(b * h, 6, 1.0), vec![0f32; b * 4 * h]);
            let saved = CellSaved { gates: &a, tanh_c: &tc, c_prev: &c_prev };
            if dispatch {
                backward_step(saved, &dh_out, &mut dh_next, &mut dc_next, &mut da, h);
            } else {
                backward_step_any(saved, &dh_out, &mut dh_next, &mut dc_next, &mut da, h);
            }
            [a, c, tc, ho, dc_next, da].concat().into_iter().map(f32::to_bits).collect::<Vec<u32>>()
        };
        let (fast, portable) = (run(true), run(false));
        assert!(portable.iter().any(|&v| v != 0));
        assert_eq!(fast, portable);
    }
}
