//! Exact RBF-kernel C-support-vector classification (C-SVC), solved the way LIBSVM (and so
//! scikit-learn's `SVC(kernel="rbf")`) solves it.
//!
//! # Problem
//!
//! For one binary problem with labels `y_i ∈ {+1, −1}` the dual is
//!
//! ```text
//! min_α  ½ αᵀQα − eᵀα    subject to  yᵀα = 0,  0 ≤ α_i ≤ C,
//! Q_ij = y_i y_j K(x_i, x_j),   K(a, b) = exp(−γ‖a − b‖²)
//! ```
//!
//! and the decision function is `f(x) = Σ_i y_i α_i K(x_i, x) − ρ`.
//!
//! # Algorithm
//!
//! The solver is a faithful port of LIBSVM's `Solver` class (C.-C. Chang and C.-J. Lin,
//! "LIBSVM: a library for support vector machines", ACM TIST 2(3):27, 2011):
//!
//! * **SMO with second-order working-set selection** (R.-E. Fan, P.-H. Chen and C.-J. Lin,
//!   "Working set selection using second order information for training support vector
//!   machines", JMLR 6:1889–1918, 2005): `i` maximises `−y_i ∇f(α)_i` over `I_up(α)`, `j`
//!   minimises the second-order decrease `−b_ij² / a_ij` over `I_low(α)` with
//!   `a_ij = Q_ii + Q_jj − 2 y_i y_j Q_ij` (replaced by `τ = 1e−12` when not positive). The
//!   two-variable sub-problem is solved analytically and clipped to the box exactly as LIBSVM
//!   does.
//! * The full gradient `∇f(α) = Qα − e` is maintained, together with `Ḡ` (the gradient
//!   contribution of variables at the upper bound) so that the gradient of shrunk variables
//!   can be reconstructed.
//! * Stopping: `m(α) − M(α) < tol` (LIBSVM's `eps`, scikit-learn's `tol`).
//! * **Shrinking** (optional, on by default): every `min(l, 1000)` iterations, bounded
//!   variables that cannot move are removed from the active set; the gradient is rebuilt and
//!   the full set re-checked before stopping, and once when the gap first falls below
//!   `10·tol`.
//! * ρ is the average of `y_i ∇f(α)_i` over free variables, or the midpoint of the feasible
//!   interval when there is none.
//! * Kernel values are computed as `exp(−γ(‖a‖² + ‖b‖² − 2a·b))` from precomputed squared
//!   norms, one row of `Q` at a time, stored as `f32` (LIBSVM's `Qfloat`) in an LRU row cache
//!   with LIBSVM's layout and accounting (rows are cached for a prefix `[0, len)` of the
//!   current ordering and extended on demand; shrinking swaps rows and columns in place).
//!
//! Multi-class problems use LIBSVM's one-vs-one scheme: classes are sorted ascending, one
//! binary problem is trained for every pair `(a, b)`, `a < b` (class `a` is `+1`, with the
//! samples of class `a` then of class `b`, each in training order), and prediction is by
//! voting, ties going to the lowest class index.
//!
//! # Determinism
//!
//! There is no randomness. The only parallelism is (a) the independent entries of one
//! kernel row and (b) independent one-vs-one sub-problems and independent prediction rows.
//! Each value is computed by the same code whatever the thread count, so a fit is
//! bit-identical across runs, thread counts and cache sizes (the cache only changes what is
//! recomputed, never the values).
//!
//! # Limitations
//!
//! * RBF kernel only; dense row-major `f64` input only.
//! * No class weights or sample weights, no probability estimates (Platt scaling), no
//!   one-vs-rest decision function: [`SvmModel::decision_function_binary`] exists for
//!   two-class models only.
//! * Results match scikit-learn closely but not bit-for-bit: dot products are summed in a
//!   different order (several accumulators), which can change the last bits of a kernel
//!   value and, rarely, which of two tied working sets is visited. On the test and benchmark
//!   data the iteration counts and support sets are identical and decision values agree to
//!   about 1e-8; in general expect agreement to within the stopping tolerance.
//! * `cache_mb` is a total budget, divided evenly between the sub-problems that run at the
//!   same time (one per rayon thread at most).
//! * Memory besides the cache: a copy (`f64`) of the rows of each sub-problem being solved.
//! * The solve time is quadratic to cubic in the number of samples, as in LIBSVM.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// LIBSVM's `TAU`: replacement for a non-positive quadratic coefficient.
const TAU: f64 = 1e-12;
/// Entries of a kernel row computed by one rayon task.
const ROW_CHUNK: usize = 256;
/// Minimum multiply-adds in one kernel-row request before it is split across threads.
const PAR_MIN_WORK: usize = 1 << 15;

/// Kernel width γ of `K(a, b) = exp(−γ‖a − b‖²)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Gamma {
    /// scikit-learn's `gamma="scale"`: `1 / (n_features · Var(X))`, the variance taken over
    /// all entries of `X`; `1.0` if that variance is zero.
    Scale,
    /// A fixed, finite, positive γ.
    Value(f64),
}

/// Training parameters; defaults are scikit-learn's `SVC` defaults except `cache_mb`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvmParams {
    /// Box constraint `C` (finite, > 0). Default `1.0`.
    pub c: f64,
    /// Kernel width. Default [`Gamma::Scale`].
    pub gamma: Gamma,
    /// Stopping tolerance on the maximal violating pair, LIBSVM's `eps` (finite, > 0).
    /// Default `1e-3`.
    pub tol: f64,
    /// Kernel cache budget in MiB for the whole fit (split between sub-problems that run
    /// concurrently). Never less than two kernel rows per sub-problem. Default `512`.
    pub cache_mb: usize,
    /// Maximum SMO iterations per binary sub-problem. Default `10_000_000`.
    pub max_iter: usize,
    /// Use LIBSVM's shrinking heuristic. Default `true`.
    pub shrinking: bool,
}

impl Default for SvmParams {
    fn default() -> Self {
        Self { c: 1.0, gamma: Gamma::Scale, tol: 1e-3, cache_mb: 512, max_iter: 10_000_000, shrinking: true }
    }
}

/// Why [`fit`] refused its input.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum SvmError {
    /// No training samples, or zero features.
    #[error("no training data (zero samples or zero features)")]
    Empty,
    /// `x.len()` is not `y.len() × n_features`.
    #[error("x has {x_len} values, expected {n_samples} samples × {n_features} features")]
    ShapeMismatch {
        /// Length of `x`.
        x_len: usize,
        /// Number of labels, `y.len()`.
        n_samples: usize,
        /// Declared number of features.
        n_features: usize,
    },
    /// `x` holds a NaN or an infinity (the first one in row-major order).
    #[error("non-finite value in x at row {row}, column {col}")]
    NonFinite {
        /// Sample index.
        row: usize,
        /// Feature index.
        col: usize,
    },
    /// All labels are the same class.
    #[error("only one class ({class}) in y; need at least two")]
    SingleClass {
        /// The only class present.
        class: usize,
    },
    /// A parameter is out of range (`c`, `gamma`, `tol`: must be finite and > 0).
    #[error("invalid parameter {name} = {value}")]
    BadParam {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
}

/// One trained binary (one-vs-one) decision function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PairModel {
    /// Index into `classes` of the `+1` class.
    pos: usize,
    /// Index into `classes` of the `−1` class.
    neg: usize,
    /// Indices into the stored support vectors with non-zero coefficient for this pair.
    sv: Vec<usize>,
    /// Dual coefficients `y_i α_i`, aligned with `sv`.
    coef: Vec<f64>,
    /// Bias: `f(x) = Σ coef · K(sv, x) − rho`.
    rho: f64,
    /// SMO iterations spent on this pair.
    iterations: usize,
    /// Whether the stopping criterion was met before `max_iter`.
    converged: bool,
}

/// A trained RBF C-SVC, laid out like a LIBSVM model: sorted classes, the union of support
/// vectors grouped by class, and one decision function (support-vector indices, dual
/// coefficients, ρ) per one-vs-one class pair.
///
/// A model built by [`fit`] is always consistent; one deserialised from edited data may make
/// the prediction methods panic on an out-of-range index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvmModel {
    classes: Vec<usize>,
    n_features: usize,
    gamma: f64,
    /// Row-major support vectors: those of `classes[0]` first, each class in training order.
    support_vectors: Vec<f64>,
    /// Training-row index of each stored support vector.
    support: Vec<usize>,
    /// Number of support vectors of each class (aligned with `classes`).
    n_support_per_class: Vec<usize>,
    /// Pairs `(0,1), (0,2), …, (1,2), …` in LIBSVM order.
    pairs: Vec<PairModel>,
}

/// Trains an RBF C-SVC on `x` (row-major, `y.len() × n_features`) with labels `y`
/// (arbitrary class ids), one-vs-one for more than two classes.
///
/// # Errors
///
/// [`SvmError::BadParam`] for a non-finite or non-positive `c`, `gamma` value or `tol`
/// (also if [`Gamma::Scale`] resolves to a non-finite γ, for data of subnormal variance);
/// [`SvmError::ShapeMismatch`] if `x.len() != y.len() * n_features`; [`SvmError::Empty`] for
/// no samples or no features; [`SvmError::NonFinite`] for a NaN/infinite entry;
/// [`SvmError::SingleClass`] if `y` holds one class only.
pub fn fit(x: &[f64], n_features: usize, y: &[usize], params: &SvmParams) -> Result<SvmModel, SvmError> {
    check_positive("c", params.c)?;
    check_positive("tol", params.tol)?;
    if let Gamma::Value(g) = params.gamma {
        check_positive("gamma", g)?;
    }
    let n = y.len();
    if n.checked_mul(n_features) != Some(x.len()) {
        return Err(SvmError::ShapeMismatch { x_len: x.len(), n_samples: n, n_features });
    }
    if n == 0 || n_features == 0 {
        return Err(SvmError::Empty);
    }
    if let Some(pos) = x.iter().position(|v| !v.is_finite()) {
        return Err(SvmError::NonFinite { row: pos / n_features, col: pos % n_features });
    }
    let mut classes = y.to_vec();
    classes.sort_unstable();
    classes.dedup();
    if classes.len() < 2 {
        return Err(SvmError::SingleClass { class: classes[0] });
    }
    let gamma = match params.gamma {
        Gamma::Value(g) => g,
        Gamma::Scale => scale_gamma(x, n_features),
    };
    // `Scale` on data of overflowing or subnormal variance.
    check_positive("gamma", gamma)?;

    // Training rows of each class, in training order (LIBSVM's svm_group_classes).
    let k = classes.len();
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); k];
    for (row, label) in y.iter().enumerate() {
        let ci = classes.binary_search(label).expect("label is in classes");
        members[ci].push(row);
    }

    let pair_ids: Vec<(usize, usize)> = (0..k).flat_map(|a| (a + 1..k).map(move |b| (a, b))).collect();
    let concurrency = pair_ids.len().min(rayon::current_num_threads()).max(1);
    let cache_bytes = params.cache_mb.saturating_mul(1 << 20) / concurrency;

    let solutions: Vec<(Vec<usize>, BinarySolution)> = pair_ids
        .par_iter()
        .map(|&(a, b)| {
            let rows: Vec<usize> = members[a].iter().chain(&members[b]).copied().collect();
            let mut xs = Vec::with_capacity(rows.len() * n_features);
            for &r in &rows {
                xs.extend_from_slice(&x[r * n_features..(r + 1) * n_features]);
            }
            let ys: Vec<f64> = (0..rows.len()).map(|t| if t < members[a].len() { 1.0 } else { -1.0 }).collect();
            let q = QMatrix::new(xs, n_features, ys, gamma, cache_bytes);
            let sol = Solver::new(q, params.c, params.tol).solve(params.max_iter, params.shrinking);
            (rows, sol)
        })
        .collect();

    // Union of support vectors, grouped by class (LIBSVM's model->SV layout).
    let mut is_sv = vec![false; n];
    for (rows, sol) in &solutions {
        for (&r, &a) in rows.iter().zip(&sol.alpha) {
            if a != 0.0 {
                is_sv[r] = true;
            }
        }
    }
    let mut sv_index = vec![usize::MAX; n];
    let mut support = Vec::new();
    let mut n_support_per_class = vec![0; k];
    for (ci, rows) in members.iter().enumerate() {
        for &r in rows.iter().filter(|&&r| is_sv[r]) {
            sv_index[r] = support.len();
            support.push(r);
            n_support_per_class[ci] += 1;
        }
    }
    let mut support_vectors = Vec::with_capacity(support.len() * n_features);
    for &r in &support {
        support_vectors.extend_from_slice(&x[r * n_features..(r + 1) * n_features]);
    }
    let pairs = pair_ids
        .iter()
        .zip(solutions)
        .map(|(&(pos, neg), (rows, sol))| {
            let (sv, coef) = rows.iter().zip(&sol.alpha).filter(|(_, &a)| a != 0.0).map(|(&r, &a)| (sv_index[r], a)).unzip();
            PairModel { pos, neg, sv, coef, rho: sol.rho, iterations: sol.iterations, converged: sol.converged }
        })
        .collect();

    Ok(SvmModel { classes, n_features, gamma, support_vectors, support, n_support_per_class, pairs })
}

impl SvmModel {
    /// Predicts the class of each row of `x` (row-major, `n × n_features`) by one-vs-one
    /// voting: pair `(a, b)` votes for `a` if its decision value is `> 0`, else for `b`; the
    /// most votes win, ties going to the lowest class index (LIBSVM's rule).
    ///
    /// # Panics
    ///
    /// If `x.len()` is not a multiple of [`SvmModel::n_features`]. Non-finite inputs give
    /// NaN decision values, which vote for the second class of each pair.
    pub fn predict(&self, x: &[f64]) -> Vec<usize> {
        let k = self.classes.len();
        self.map_rows(x, |dec| {
            let mut votes = vec![0usize; k];
            for (p, &d) in self.pairs.iter().zip(dec) {
                votes[if d > 0.0 { p.pos } else { p.neg }] += 1;
            }
            let mut best = 0;
            for (c, &v) in votes.iter().enumerate() {
                if v > votes[best] {
                    best = c;
                }
            }
            self.classes[best]
        })
    }

    /// Decision values of a two-class model for each row of `x`, with scikit-learn's sign
    /// convention: positive means `classes()[1]`, negative `classes()[0]`. (This is the
    /// negated LIBSVM value `ρ − Σ y_i α_i K(x_i, x)`.) `None` for more than two classes.
    ///
    /// # Panics
    ///
    /// If `x.len()` is not a multiple of [`SvmModel::n_features`].
    pub fn decision_function_binary(&self, x: &[f64]) -> Option<Vec<f64>> {
        (self.classes.len() == 2).then(|| self.map_rows(x, |dec| -dec[0]))
    }

    /// LIBSVM-convention decision values `Σ y_i α_i K(x_i, x) − ρ` of every one-vs-one pair
    /// for each row of `x`: row-major, `n × n_pairs`, pairs in [`SvmModel::class_pairs`]
    /// order (positive favours the pair's first class). For more than two classes this
    /// equals scikit-learn's `decision_function` with `decision_function_shape="ovo"`.
    ///
    /// # Panics
    ///
    /// If `x.len()` is not a multiple of [`SvmModel::n_features`].
    pub fn decision_values_ovo(&self, x: &[f64]) -> Vec<f64> {
        self.map_rows(x, |dec| dec.to_vec()).concat()
    }

    /// Total number of support vectors (the union over all class pairs).
    pub fn n_support(&self) -> usize {
        self.support.len()
    }

    /// Number of support vectors of each class, aligned with [`SvmModel::classes`]
    /// (scikit-learn's `n_support_`).
    pub fn n_support_per_class(&self) -> &[usize] {
        &self.n_support_per_class
    }

    /// Training-row index of each support vector, grouped by class (scikit-learn's
    /// `support_`).
    pub fn support_indices(&self) -> &[usize] {
        &self.support
    }

    /// The classes seen in training, sorted ascending.
    pub fn classes(&self) -> &[usize] {
        &self.classes
    }

    /// The class pairs `(classes[a], classes[b])` of the one-vs-one decision functions, in
    /// LIBSVM order.
    pub fn class_pairs(&self) -> Vec<(usize, usize)> {
        self.pairs.iter().map(|p| (self.classes[p.pos], self.classes[p.neg])).collect()
    }

    /// LIBSVM's ρ of every pair (scikit-learn's `intercept_` is `−ρ`, except for two
    /// classes, where scikit-learn stores `+ρ`).
    pub fn rho(&self) -> Vec<f64> {
        self.pairs.iter().map(|p| p.rho).collect()
    }

    /// The kernel width γ actually used (resolved from [`Gamma::Scale`] if so).
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Number of features the model expects per row.
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// Total SMO iterations over all binary sub-problems (the sum of scikit-learn's
    /// `n_iter_`).
    pub fn iterations(&self) -> usize {
        self.pairs.iter().map(|p| p.iterations).sum()
    }

    /// Whether every sub-problem met the stopping tolerance before `max_iter`.
    pub fn converged(&self) -> bool {
        self.pairs.iter().all(|p| p.converged)
    }

    /// Applies `f` to the pair decision values of every row of `x`, in parallel over rows.
    fn map_rows<T, F>(&self, x: &[f64], f: F) -> Vec<T>
    where
        T: Send,
        F: Fn(&[f64]) -> T + Sync,
    {
        let d = self.n_features;
        assert!(d > 0 && x.len().is_multiple_of(d), "x has {} values, not a multiple of n_features = {d}", x.len());
        let n_sv = self.support.len();
        x.par_chunks(d)
            .map_init(
                || (vec![0.0; n_sv], vec![0.0; self.pairs.len()]),
                |(kvalue, dec), row| {
                    self.pair_values(row, kvalue, dec);
                    f(dec)
                },
            )
            .collect()
    }

    /// LIBSVM's `svm_predict_values`: kernel values against every support vector, then
    /// `Σ coef · K − ρ` per pair.
    fn pair_values(&self, row: &[f64], kvalue: &mut [f64], dec: &mut [f64]) {
        for (kv, sv) in kvalue.iter_mut().zip(self.support_vectors.chunks_exact(self.n_features)) {
            *kv = (-self.gamma * squared_distance(row, sv)).exp();
        }
        for (p, out) in self.pairs.iter().zip(dec.iter_mut()) {
            let mut sum = 0.0;
            for (&s, &c) in p.sv.iter().zip(&p.coef) {
                sum += c * kvalue[s];
            }
            *out = sum - p.rho;
        }
    }
}

fn check_positive(name: &'static str, value: f64) -> Result<(), SvmError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SvmError::BadParam { name, value })
    }
}

/// scikit-learn's `gamma="scale"`: `1 / (n_features · X.var())`, or 1 for zero variance.
fn scale_gamma(x: &[f64], n_features: usize) -> f64 {
    let len = x.len() as f64;
    let mean = x.iter().sum::<f64>() / len;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / len;
    if var == 0.0 {
        1.0
    } else {
        1.0 / (n_features as f64 * var)
    }
}

/// `a · b` with eight independent accumulators (vectorisable; fixed summation order).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (p, q) in ca.zip(cb) {
        for t in 0..8 {
            acc[t] += p[t] * q[t];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (p, q) in ra.iter().zip(rb) {
        s += p * q;
    }
    s
}

/// `‖a − b‖²` with eight independent accumulators (used at prediction, as LIBSVM's
/// `k_function` computes the difference directly).
#[inline]
fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (p, q) in ca.zip(cb) {
        for t in 0..8 {
            let d = p[t] - q[t];
            acc[t] += d * d;
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (p, q) in ra.iter().zip(rb) {
        let d = p - q;
        s += d * d;
    }
    s
}

// ---------------------------------------------------------------------------------------
// Kernel row cache (LIBSVM's `Cache`)
// ---------------------------------------------------------------------------------------

/// LRU cache of kernel rows. Row `i` holds `Q_i[0..len)` for the current ordering; the
/// budget `free` counts `f32` entries. A circular doubly linked list over indices (with
/// sentinel `l`) keeps the rows that hold data, least recently used first.
struct Cache {
    rows: Vec<Vec<f32>>,
    prev: Vec<usize>,
    next: Vec<usize>,
    free: usize,
}

impl Cache {
    fn new(l: usize, bytes: usize) -> Self {
        let per_row_overhead = (std::mem::size_of::<Vec<f32>>() + 2 * std::mem::size_of::<usize>()) / 4;
        // Always room for two full rows (LIBSVM's guarantee).
        let free = (bytes / 4).saturating_sub(l * per_row_overhead).max(2 * l);
        Self { rows: vec![Vec::new(); l], prev: vec![l; l + 1], next: vec![l; l + 1], free }
    }

    fn sentinel(&self) -> usize {
        self.rows.len()
    }

    fn lru_delete(&mut self, h: usize) {
        let (p, n) = (self.prev[h], self.next[h]);
        self.next[p] = n;
        self.prev[n] = p;
    }

    fn lru_insert(&mut self, h: usize) {
        let s = self.sentinel();
        let last = self.prev[s];
        self.next[h] = s;
        self.prev[h] = last;
        self.next[last] = h;
        self.prev[s] = h;
    }

    fn evict(&mut self, h: usize) {
        self.lru_delete(h);
        self.free += self.rows[h].len();
        self.rows[h] = Vec::new();
    }

    /// Makes row `index` at least `len` long (marking it most recently used) and returns the
    /// position from which entries must be (re)computed (`>= len` if none).
    fn get_data(&mut self, index: usize, len: usize) -> usize {
        let have = self.rows[index].len();
        if have > 0 {
            self.lru_delete(index);
        }
        if len > have {
            let more = len - have;
            while self.free < more {
                let old = self.next[self.sentinel()];
                self.evict(old);
            }
            let row = &mut self.rows[index];
            row.reserve_exact(more);
            row.resize(len, 0.0);
            self.free -= more;
        }
        if !self.rows[index].is_empty() {
            self.lru_insert(index);
        }
        have
    }

    /// Swaps indices `i` and `j` in every cached row (and the rows themselves); a row that
    /// holds only one of the two positions is dropped.
    fn swap_index(&mut self, i: usize, j: usize) {
        if i == j {
            return;
        }
        if !self.rows[i].is_empty() {
            self.lru_delete(i);
        }
        if !self.rows[j].is_empty() {
            self.lru_delete(j);
        }
        self.rows.swap(i, j);
        if !self.rows[i].is_empty() {
            self.lru_insert(i);
        }
        if !self.rows[j].is_empty() {
            self.lru_insert(j);
        }
        let (lo, hi) = (i.min(j), i.max(j));
        let s = self.sentinel();
        let mut h = self.next[s];
        while h != s {
            let following = self.next[h];
            let len = self.rows[h].len();
            if len > lo {
                if len > hi {
                    self.rows[h].swap(lo, hi);
                } else {
                    self.evict(h);
                }
            }
            h = following;
        }
    }
}

// ---------------------------------------------------------------------------------------
// Q matrix of one binary problem (LIBSVM's `SVC_Q` over `Kernel`)
// ---------------------------------------------------------------------------------------

/// The rows of one binary problem (permuted in place by shrinking) and their cached
/// `Q_ij = y_i y_j K(x_i, x_j)` rows.
struct QMatrix {
    d: usize,
    x: Vec<f64>,
    sq: Vec<f64>,
    y: Vec<f64>,
    qd: Vec<f64>,
    gamma: f64,
    cache: Cache,
}

impl QMatrix {
    fn new(x: Vec<f64>, d: usize, y: Vec<f64>, gamma: f64, cache_bytes: usize) -> Self {
        let l = y.len();
        let sq: Vec<f64> = x.chunks_exact(d).map(|r| dot(r, r)).collect();
        let qd = (0..l)
            .map(|i| {
                let xi = &x[i * d..(i + 1) * d];
                rbf_from_parts(gamma, sq[i], sq[i], dot(xi, xi))
            })
            .collect();
        Self { d, x, sq, y, qd, gamma, cache: Cache::new(l, cache_bytes) }
    }

    /// Ensures `Q_i[0..len)` is cached.
    fn ensure(&mut self, i: usize, len: usize) {
        let start = self.cache.get_data(i, len);
        if start >= len {
            return;
        }
        let d = self.d;
        let (x, sq, y, gamma) = (&self.x, &self.sq, &self.y, self.gamma);
        let xi = &x[i * d..(i + 1) * d];
        let (sqi, yi) = (sq[i], y[i]);
        let fill = |out: &mut [f32], first: usize| {
            let end = first + out.len();
            let rows = x[first * d..end * d].chunks_exact(d);
            for (((o, xj), &sqj), &yj) in out.iter_mut().zip(rows).zip(&sq[first..end]).zip(&y[first..end]) {
                *o = (yi * yj * rbf_from_parts(gamma, sqi, sqj, dot(xi, xj))) as f32;
            }
        };
        let out = &mut self.cache.rows[i][start..len];
        if out.len() * d >= PAR_MIN_WORK && rayon::current_num_threads() > 1 {
            out.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, chunk)| fill(chunk, start + c * ROW_CHUNK));
        } else {
            fill(out, start);
        }
    }

    /// The cached row `Q_i` (valid up to the length last ensured).
    #[inline]
    fn row(&self, i: usize) -> &[f32] {
        &self.cache.rows[i]
    }

    fn swap_index(&mut self, i: usize, j: usize) {
        if i == j {
            return;
        }
        self.cache.swap_index(i, j);
        let d = self.d;
        let (lo, hi) = (i.min(j), i.max(j));
        let (head, tail) = self.x.split_at_mut(hi * d);
        head[lo * d..(lo + 1) * d].swap_with_slice(&mut tail[..d]);
        self.sq.swap(i, j);
        self.y.swap(i, j);
        self.qd.swap(i, j);
    }
}

/// `exp(−γ(‖a‖² + ‖b‖² − 2a·b))`, the squared distance clamped at 0 against rounding.
#[inline]
fn rbf_from_parts(gamma: f64, sq_a: f64, sq_b: f64, ab: f64) -> f64 {
    let dist = (sq_a + sq_b - 2.0 * ab).max(0.0);
    (-gamma * dist).exp()
}

// ---------------------------------------------------------------------------------------
// SMO solver (LIBSVM's `Solver`, C-SVC case: p = −e, one C for both classes)
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Lower,
    Upper,
    Free,
}

/// Solution of one binary problem, in the problem's original row order.
struct BinarySolution {
    /// Signed coefficients `y_i α_i`.
    alpha: Vec<f64>,
    rho: f64,
    iterations: usize,
    converged: bool,
}

struct Solver {
    q: QMatrix,
    l: usize,
    active_size: usize,
    alpha: Vec<f64>,
    status: Vec<Bound>,
    /// Gradient `Qα − e` (exact on the active set).
    g: Vec<f64>,
    /// `Σ_{j at upper bound} C Q_ij`, for rebuilding the gradient of shrunk variables.
    g_bar: Vec<f64>,
    /// Original row of each current position.
    active_set: Vec<usize>,
    c: f64,
    eps: f64,
    unshrink: bool,
}

impl Solver {
    fn new(q: QMatrix, c: f64, eps: f64) -> Self {
        let l = q.y.len();
        // α = 0 is feasible: all at the lower bound, G = p = −e, Ḡ = 0.
        Self { q, l, active_size: l, alpha: vec![0.0; l], status: vec![Bound::Lower; l], g: vec![-1.0; l], g_bar: vec![0.0; l], active_set: (0..l).collect(), c, eps, unshrink: false }
    }

    #[inline]
    fn is_upper(&self, i: usize) -> bool {
        self.status[i] == Bound::Upper
    }

    #[inline]
    fn is_lower(&self, i: usize) -> bool {
        self.status[i] == Bound::Lower
    }

    fn update_status(&mut self, i: usize) {
        self.status[i] = if self.alpha[i] >= self.c {
            Bound::Upper
        } else if self.alpha[i] <= 0.0 {
            Bound::Lower
        } else {
            Bound::Free
        };
    }

    fn solve(mut self, max_iter: usize, shrinking: bool) -> BinarySolution {
        let l = self.l;
        let mut iter = 0usize;
        let mut counter = l.min(1000) + 1;
        let mut converged = false;
        while iter < max_iter {
            counter -= 1;
            if counter == 0 {
                counter = l.min(1000);
                if shrinking {
                    self.do_shrinking();
                }
            }
            let (i, j) = match self.select_working_set() {
                Some(ij) => ij,
                None => {
                    // Rebuild the whole gradient and check optimality on all variables.
                    self.reconstruct_gradient();
                    self.active_size = l;
                    match self.select_working_set() {
                        Some(ij) => {
                            counter = 1; // shrink at the next iteration
                            ij
                        }
                        None => {
                            converged = true;
                            break;
                        }
                    }
                }
            };
            iter += 1;
            self.take_step(i, j);
        }
        if !converged && self.active_size < l {
            self.reconstruct_gradient();
            self.active_size = l;
        }
        let rho = self.calculate_rho();
        let mut alpha = vec![0.0; l];
        for t in 0..l {
            alpha[self.active_set[t]] = self.alpha[t] * self.q.y[t];
        }
        BinarySolution { alpha, rho, iterations: iter, converged }
    }

    /// Analytic two-variable update of `(α_i, α_j)`, then of `G` and `Ḡ`.
    fn take_step(&mut self, i: usize, j: usize) {
        let n = self.active_size;
        let l = self.l;
        self.q.ensure(i, n);
        self.q.ensure(j, n);
        let (c_i, c_j) = (self.c, self.c);
        let old_ai = self.alpha[i];
        let old_aj = self.alpha[j];
        {
            let q_ij = f64::from(self.q.row(i)[j]);
            let (qd_i, qd_j) = (self.q.qd[i], self.q.qd[j]);
            let (g_i, g_j) = (self.g[i], self.g[j]);
            let a = &mut self.alpha;
            if self.q.y[i] != self.q.y[j] {
                let mut quad = qd_i + qd_j + 2.0 * q_ij;
                if quad <= 0.0 {
                    quad = TAU;
                }
                let delta = (-g_i - g_j) / quad;
                let diff = a[i] - a[j];
                a[i] += delta;
                a[j] += delta;
                if diff > 0.0 {
                    if a[j] < 0.0 {
                        a[j] = 0.0;
                        a[i] = diff;
                    }
                } else if a[i] < 0.0 {
                    a[i] = 0.0;
                    a[j] = -diff;
                }
                if diff > c_i - c_j {
                    if a[i] > c_i {
                        a[i] = c_i;
                        a[j] = c_i - diff;
                    }
                } else if a[j] > c_j {
                    a[j] = c_j;
                    a[i] = c_j + diff;
                }
            } else {
                let mut quad = qd_i + qd_j - 2.0 * q_ij;
                if quad <= 0.0 {
                    quad = TAU;
                }
                let delta = (g_i - g_j) / quad;
                let sum = a[i] + a[j];
                a[i] -= delta;
                a[j] += delta;
                if sum > c_i {
                    if a[i] > c_i {
                        a[i] = c_i;
                        a[j] = sum - c_i;
                    }
                } else if a[j] < 0.0 {
                    a[j] = 0.0;
                    a[i] = sum;
                }
                if sum > c_j {
                    if a[j] > c_j {
                        a[j] = c_j;
                        a[i] = sum - c_j;
                    }
                } else if a[i] < 0.0 {
                    a[i] = 0.0;
                    a[j] = sum;
                }
            }
        }

        let d_ai = self.alpha[i] - old_ai;
        let d_aj = self.alpha[j] - old_aj;
        {
            let q_i = &self.q.row(i)[..n];
            let q_j = &self.q.row(j)[..n];
            for ((g, &a), &b) in self.g[..n].iter_mut().zip(q_i).zip(q_j) {
                *g += f64::from(a) * d_ai + f64::from(b) * d_aj;
            }
        }

        let was_upper_i = self.is_upper(i);
        let was_upper_j = self.is_upper(j);
        self.update_status(i);
        self.update_status(j);
        for (t, was_upper, c_t) in [(i, was_upper_i, c_i), (j, was_upper_j, c_j)] {
            if was_upper != self.is_upper(t) {
                self.q.ensure(t, l);
                let q_t = &self.q.row(t)[..l];
                if was_upper {
                    for (gb, &q) in self.g_bar.iter_mut().zip(q_t) {
                        *gb -= c_t * f64::from(q);
                    }
                } else {
                    for (gb, &q) in self.g_bar.iter_mut().zip(q_t) {
                        *gb += c_t * f64::from(q);
                    }
                }
            }
        }
    }

    /// WSS2 of Fan, Chen & Lin (2005); `None` when `m(α) − M(α) < eps` on the active set.
    fn select_working_set(&mut self) -> Option<(usize, usize)> {
        let n = self.active_size;
        let mut gmax = f64::NEG_INFINITY;
        let mut gmax_idx = None;
        for t in 0..n {
            if self.q.y[t] > 0.0 {
                if !self.is_upper(t) && -self.g[t] >= gmax {
                    gmax = -self.g[t];
                    gmax_idx = Some(t);
                }
            } else if !self.is_lower(t) && self.g[t] >= gmax {
                gmax = self.g[t];
                gmax_idx = Some(t);
            }
        }
        // With no candidate i, Gmax = −∞ and no j can qualify: optimal on this set.
        let i = gmax_idx?;
        self.q.ensure(i, n);
        let q_i = &self.q.row(i)[..n];
        let y = &self.q.y[..n];
        let qd = &self.q.qd[..n];
        let (y_i, qd_i) = (y[i], qd[i]);
        let mut gmax2 = f64::NEG_INFINITY;
        let mut gmin_idx = None;
        let mut obj_diff_min = f64::INFINITY;
        for j in 0..n {
            let g_j = self.g[j];
            let (grad_diff, quad) = if y[j] > 0.0 {
                if self.status[j] == Bound::Lower {
                    continue;
                }
                if g_j >= gmax2 {
                    gmax2 = g_j;
                }
                (gmax + g_j, qd_i + qd[j] - 2.0 * y_i * f64::from(q_i[j]))
            } else {
                if self.status[j] == Bound::Upper {
                    continue;
                }
                if -g_j >= gmax2 {
                    gmax2 = -g_j;
                }
                (gmax - g_j, qd_i + qd[j] + 2.0 * y_i * f64::from(q_i[j]))
            };
            if grad_diff > 0.0 {
                let obj_diff = if quad > 0.0 { -(grad_diff * grad_diff) / quad } else { -(grad_diff * grad_diff) / TAU };
                if obj_diff <= obj_diff_min {
                    gmin_idx = Some(j);
                    obj_diff_min = obj_diff;
                }
            }
        }
        if gmax + gmax2 < self.eps {
            return None;
        }
        gmin_idx.map(|j| (i, j))
    }

    fn be_shrunk(&self, i: usize, gmax1: f64, gmax2: f64) -> bool {
        let pos = self.q.y[i] > 0.0;
        match self.status[i] {
            Bound::Upper => -self.g[i] > if pos { gmax1 } else { gmax2 },
            Bound::Lower => self.g[i] > if pos { gmax2 } else { gmax1 },
            Bound::Free => false,
        }
    }

    fn do_shrinking(&mut self) {
        let mut gmax1 = f64::NEG_INFINITY; // max { −y_i G_i | i ∈ I_up }
        let mut gmax2 = f64::NEG_INFINITY; // max {  y_i G_i | i ∈ I_low }
        for i in 0..self.active_size {
            let g = self.g[i];
            if self.q.y[i] > 0.0 {
                if !self.is_upper(i) && -g >= gmax1 {
                    gmax1 = -g;
                }
                if !self.is_lower(i) && g >= gmax2 {
                    gmax2 = g;
                }
            } else {
                if !self.is_upper(i) && -g >= gmax2 {
                    gmax2 = -g;
                }
                if !self.is_lower(i) && g >= gmax1 {
                    gmax1 = g;
                }
            }
        }
        if !self.unshrink && gmax1 + gmax2 <= self.eps * 10.0 {
            self.unshrink = true;
            self.reconstruct_gradient();
            self.active_size = self.l;
        }
        let mut i = 0;
        while i < self.active_size {
            if self.be_shrunk(i, gmax1, gmax2) {
                self.active_size -= 1;
                while self.active_size > i {
                    if !self.be_shrunk(self.active_size, gmax1, gmax2) {
                        self.swap_index(i, self.active_size);
                        break;
                    }
                    self.active_size -= 1;
                }
            }
            i += 1;
        }
    }

    fn swap_index(&mut self, i: usize, j: usize) {
        self.q.swap_index(i, j);
        self.alpha.swap(i, j);
        self.status.swap(i, j);
        self.g.swap(i, j);
        self.g_bar.swap(i, j);
        self.active_set.swap(i, j);
    }

    /// Rebuilds `G` of the inactive variables from `Ḡ` and the free variables.
    fn reconstruct_gradient(&mut self) {
        let (n, l) = (self.active_size, self.l);
        if n == l {
            return;
        }
        for j in n..l {
            self.g[j] = self.g_bar[j] - 1.0;
        }
        let nr_free = (0..n).filter(|&j| self.status[j] == Bound::Free).count();
        if nr_free * l > 2 * n * (l - n) {
            for i in n..l {
                self.q.ensure(i, n);
                let q_i = &self.q.row(i)[..n];
                let mut g_i = self.g[i];
                for (j, &q) in q_i.iter().enumerate() {
                    if self.status[j] == Bound::Free {
                        g_i += self.alpha[j] * f64::from(q);
                    }
                }
                self.g[i] = g_i;
            }
        } else {
            for i in 0..n {
                if self.status[i] != Bound::Free {
                    continue;
                }
                self.q.ensure(i, l);
                let q_i = &self.q.row(i)[n..l];
                let a_i = self.alpha[i];
                for (g, &q) in self.g[n..l].iter_mut().zip(q_i) {
                    *g += a_i * f64::from(q);
                }
            }
        }
    }

    fn calculate_rho(&self) -> f64 {
        let mut nr_free = 0usize;
        let (mut ub, mut lb, mut sum_free) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for i in 0..self.active_size {
            let pos = self.q.y[i] > 0.0;
            let yg = if pos { self.g[i] } else { -self.g[i] };
            match self.status[i] {
                Bound::Upper => {
                    if pos {
                        lb = lb.max(yg);
                    } else {
                        ub = ub.min(yg);
                    }
                }
                Bound::Lower => {
                    if pos {
                        ub = ub.min(yg);
                    } else {
                        lb = lb.max(yg);
                    }
                }
                Bound::Free => {
                    nr_free += 1;
                    sum_free += yg;
                }
            }
        }
        if nr_free > 0 {
            sum_free / nr_free as f64
        } else {
            (ub + lb) / 2.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Cache;

    #[test]
    fn the_kernel_cache_stays_within_its_budget_and_gets_back_what_it_evicts() {
        // The smallest cache (room for two full rows) asked for every row in turn, three times:
        // it evicts the least recently used rows, and what it holds plus what is free is always
        // its budget (an eviction that did not return its space would let the cache grow).
        let l = 10;
        let mut c = Cache::new(l, 0);
        let budget = c.free;
        assert_eq!(budget, 2 * l);
        for round in 0..3 {
            for i in 0..l {
                let from = c.get_data(i, l);
                let held: usize = c.rows.iter().map(Vec::len).sum();
                assert_eq!(held + c.free, budget, "round {round}, row {i}");
                assert_eq!(c.rows[i].len(), l);
                assert_eq!(from, 0, "a row evicted since its last use is recomputed from the start");
            }
        }
        // The most recent row stays: asking for it again computes nothing.
        assert_eq!(c.get_data(l - 1, l), l);
    }
}
