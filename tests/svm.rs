//! Tests of the exact RBF C-SVC (`cutbench::eval::svm`).
//!
//! Reference numbers come from `python3 scripts/svm_sklearn_reference.py` with
//! scikit-learn 1.9.1 (numpy 2.4.6); that script builds the same 60 × 3 data set from exact
//! integer/IEEE arithmetic, so no data file is needed.

use cutbench::eval::svm::*;

// ---------------------------------------------------------------------------------------
// The reference data set (mirrors scripts/svm_sklearn_reference.py bit for bit)
// ---------------------------------------------------------------------------------------

const N: usize = 60;

fn frac(i: usize, a: usize, b: usize, m: usize) -> f64 {
    ((a * i + b) % m) as f64 / m as f64
}

/// `(x row-major N × 3, binary labels, 3-class labels)`.
fn dataset() -> (Vec<f64>, Vec<usize>, Vec<usize>) {
    dataset_of(N)
}

/// The first `n` points of the same sequence.
fn dataset_of(n: usize) -> (Vec<f64>, Vec<usize>, Vec<usize>) {
    let (mut x, mut yb, mut y3) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let x0 = 4.0 * frac(i, 37, 11, 61) - 2.0;
        let x1 = 4.0 * frac(i, 53, 7, 67) - 2.0;
        let x2 = 4.0 * frac(i, 29, 3, 59) - 2.0;
        let noise = frac(i, 71, 5, 13) - 0.5;
        x.extend([x0, x1, x2]);
        yb.push(usize::from(x0 * x0 + x1 - 0.5 * x2 + noise > 1.0));
        let s = x0 + 0.8 * x1 * x2 + noise;
        y3.push(if s < -0.7 {
            0
        } else if s < 0.9 {
            1
        } else {
            2
        });
    }
    (x, yb, y3)
}

fn queries() -> Vec<f64> {
    (0..5)
        .flat_map(|k| {
            let k = k as f64;
            [-1.5 + 0.75 * k, 1.0 - 0.5 * k, 0.25 * k - 0.5]
        })
        .collect()
}

/// Asserts `|a − b| ≤ tol · max(1, |b|)` element-wise.
fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (&g, &w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol * w.abs().max(1.0), "{what}[{k}]: got {g}, sklearn {w}");
    }
}

// ---------------------------------------------------------------------------------------
// Agreement with scikit-learn
// ---------------------------------------------------------------------------------------

// scikit-learn 1.9.1, SVC(kernel="rbf", C=1.0, gamma="scale").fit(X, yb):
const SK_GAMMA: f64 = 0.244_574_886_805_760_48;
const SK_BIN_N_SUPPORT: [usize; 2] = [16, 16];
const SK_BIN_N_ITER: usize = 51;
const SK_BIN_RHO: f64 = 4.151054971426e-01;
const SK_BIN_SUPPORT: [usize; 32] = [0, 4, 5, 7, 10, 12, 17, 27, 28, 30, 33, 34, 38, 40, 50, 57, 1, 8, 13, 16, 18, 20, 23, 26, 31, 35, 45, 46, 51, 55, 56, 58];
const SK_BIN_DECISION_TRAIN: [f64; 60] = [
    -6.592542533990e-01,
    9.996153999023e-01,
    1.216140398905e+00,
    1.531921062119e+00,
    -9.689094550825e-01,
    -9.996311998422e-01,
    1.327915953567e+00,
    -5.718435621655e-01,
    9.999321960523e-01,
    -1.866834172010e+00,
    -9.994092679403e-01,
    1.071859966001e+00,
    -8.519287268661e-01,
    9.997005260964e-01,
    -1.237038983291e+00,
    1.054271092554e+00,
    9.688892679892e-01,
    -8.234011344707e-01,
    4.431478288344e-01,
    -1.599111646596e+00,
    2.824642587074e-01,
    1.084795104463e+00,
    -1.329142573539e+00,
    2.807015389478e-01,
    -1.195090201983e+00,
    1.042575140161e+00,
    9.998458931247e-01,
    -1.000261940655e+00,
    -2.838557266652e-01,
    -1.224994246796e+00,
    -1.608116478445e-01,
    9.998086210675e-01,
    -1.632251738993e+00,
    -4.524175290528e-01,
    -9.997584981010e-01,
    1.000098031851e+00,
    1.394358612721e+00,
    -1.109187586899e+00,
    -9.704834153493e-01,
    1.449017768742e+00,
    -6.306403751390e-01,
    1.494101088517e+00,
    -1.713930789340e+00,
    -1.001264982855e+00,
    1.214673476025e+00,
    8.720393342080e-01,
    1.000077205348e+00,
    -1.121637911765e+00,
    -1.426515084035e+00,
    1.406927886271e+00,
    -1.000067843246e+00,
    9.822124766358e-01,
    -1.594596503712e+00,
    -1.228366595739e+00,
    1.293046246636e+00,
    6.191271372856e-01,
    3.860159210865e-01,
    -9.999490401944e-01,
    6.717317199009e-01,
    1.243292082405e+00,
];
const SK_BIN_DECISION_QUERY: [f64; 5] = [1.377564175962e+00, 7.899672917984e-02, -1.366513011665e+00, -1.551533803242e+00, -7.925144097626e-01];
const SK_BIN_PREDICT_QUERY: [usize; 5] = [1, 1, 0, 0, 0];

// scikit-learn 1.9.1, SVC(kernel="rbf", C=1.0, gamma="scale",
//                         decision_function_shape="ovo").fit(X, y3):
const SK_3_N_SUPPORT: [usize; 3] = [16, 19, 13];
const SK_3_N_ITER: [usize; 3] = [51, 33, 31];
const SK_3_RHO: [f64; 3] = [-1.646677210827e-01, -2.348627766222e-01, -4.009511534550e-01];
const SK_3_PREDICT_TRAIN: [usize; 60] =
    [1, 2, 0, 0, 2, 0, 1, 1, 0, 1, 0, 2, 1, 0, 0, 0, 2, 1, 0, 2, 1, 2, 1, 0, 0, 0, 2, 1, 0, 2, 1, 1, 1, 1, 0, 0, 0, 1, 0, 1, 1, 0, 1, 1, 2, 0, 0, 2, 0, 1, 1, 0, 1, 1, 2, 1, 0, 2, 0, 1];
const SK_3_DECISION_QUERY_OVO: [f64; 15] = [
    1.502764848516e+00,
    1.401543249776e+00,
    1.390325881898e+00,
    2.911487496413e-01,
    1.000510876344e+00,
    1.699331899812e+00,
    -1.211348309172e+00,
    1.108841360498e-01,
    1.453132273636e+00,
    -1.486149493006e+00,
    -4.359335501196e-01,
    7.955724326630e-01,
    -5.572115942776e-01,
    -2.218000572592e-01,
    2.771667500407e-01,
];
const SK_3_PREDICT_QUERY: [usize; 5] = [0, 0, 1, 1, 1];

#[test]
fn fits_long_enough_to_shrink_follow_libsvm() {
    // LIBSVM shrinks every min(l, 1000) iterations, so a wrong shrinking decision shows in the
    // iteration count (issue 15: mutants of `do_shrinking` and `be_shrunk` survived, as the
    // 60-point fits end before shrinking first runs). 400 points at C = 1000 (4,857 iterations
    // in scikit-learn's LIBSVM, few variables at the bound) and 1000 at C = 100 (4,639, 75 at
    // the bound); scripts/svm_sklearn_reference.py.
    let cases: [(usize, f64, [usize; 2], usize, f64, [f64; 5]); 2] = [
        (400, 1000.0, [15, 22], 4857, 7.969060336143e+00, [1.705792972705e+01, 3.451293651699e+00, -7.413524121232e+00, -8.449085456151e+00, -6.402249606566e-02]),
        (1000, 100.0, [58, 58], 4639, 2.721966217950e+00, [8.464580334832e+00, 2.242261922668e-01, -5.344841793392e+00, -5.043716201576e+00, -2.286719884089e-01]),
    ];
    for (n, c, n_support, iterations, rho, decision) in cases {
        let (x, yb, _) = dataset_of(n);
        let params = SvmParams { c, ..SvmParams::default() };
        let model = fit(&x, 3, &yb, &params).unwrap();
        assert_eq!(model.n_support_per_class(), &n_support, "{n} points");
        assert!(model.iterations().abs_diff(iterations) <= 5, "{n} points: iterations {} vs sklearn {iterations}", model.iterations());
        assert_close("rho", &model.rho(), &[rho], 1e-3);
        assert_close("decision(query)", &model.decision_function_binary(&queries()).unwrap(), &decision, 1e-3);
        // Without shrinking: the same optimum by another path.
        let plain = fit(&x, 3, &yb, &SvmParams { shrinking: false, ..params }).unwrap();
        assert_eq!(plain.n_support_per_class(), &n_support);
        assert_close("rho, no shrinking", &plain.rho(), &[rho], 1e-3);
    }
}

#[test]
fn binary_matches_sklearn() {
    let (x, yb, _) = dataset();
    let model = fit(&x, 3, &yb, &SvmParams::default()).unwrap();
    assert_eq!(model.n_features(), 3, "the model knows the row width it was fitted on");
    assert!((model.gamma() - SK_GAMMA).abs() <= 1e-12 * SK_GAMMA);
    assert_eq!(model.classes(), &[0, 1]);
    assert_eq!(model.n_support_per_class(), &SK_BIN_N_SUPPORT);
    assert_eq!(model.n_support(), 32);
    assert_eq!(model.support_indices(), &SK_BIN_SUPPORT);
    assert!(model.converged());
    assert!(model.iterations().abs_diff(SK_BIN_N_ITER) <= 2, "iterations {} vs sklearn {SK_BIN_N_ITER}", model.iterations());
    assert_close("rho", &model.rho(), &[SK_BIN_RHO], 1e-4);
    let train = model.decision_function_binary(&x).unwrap();
    assert_close("decision(train)", &train, &SK_BIN_DECISION_TRAIN, 1e-4);
    let q = queries();
    let dq = model.decision_function_binary(&q).unwrap();
    assert_close("decision(query)", &dq, &SK_BIN_DECISION_QUERY, 1e-4);
    assert_eq!(model.predict(&q), SK_BIN_PREDICT_QUERY);
    // predict agrees with the sign of the decision function on the training set
    let pred = model.predict(&x);
    for (p, d) in pred.iter().zip(&train) {
        assert_eq!(*p, usize::from(*d > 0.0));
    }
}

#[test]
fn three_class_matches_sklearn() {
    let (x, _, y3) = dataset();
    let model = fit(&x, 3, &y3, &SvmParams::default()).unwrap();
    assert_eq!(model.classes(), &[0, 1, 2]);
    assert_eq!(model.class_pairs(), vec![(0, 1), (0, 2), (1, 2)]);
    assert_eq!(model.n_support_per_class(), &SK_3_N_SUPPORT);
    assert_eq!(model.n_support(), SK_3_N_SUPPORT.iter().sum::<usize>());
    let sk_iter: usize = SK_3_N_ITER.iter().sum();
    assert!(model.iterations().abs_diff(sk_iter) <= 3, "iterations {} vs sklearn {sk_iter}", model.iterations());
    assert_close("rho", &model.rho(), &SK_3_RHO, 1e-4);
    assert_eq!(model.predict(&x), SK_3_PREDICT_TRAIN);
    let q = queries();
    assert_close("decision_ovo(query)", &model.decision_values_ovo(&q), &SK_3_DECISION_QUERY_OVO, 1e-4);
    assert_eq!(model.predict(&q), SK_3_PREDICT_QUERY);
    assert!(model.decision_function_binary(&q).is_none());
}

// ---------------------------------------------------------------------------------------
// Closed-form case
// ---------------------------------------------------------------------------------------

/// Two points of opposite class at squared distance 2 with γ = 0.5, so k = K12 = e^{−1}.
/// With α1 = α2 = a (from yᵀα = 0) the dual objective is a²(1 − k) − 2a, minimised at
/// a = 1/(1 − k) ≈ 1.582, clipped to C. ρ = 0 by symmetry (free case: both y_i G_i = 0;
/// bounded case: ub = −lb). The decision value at x1 is a(1 − k) for the first class
/// (LIBSVM sign), so sklearn's sign gives −a(1 − k) at x1 and +a(1 − k) at x2.
#[test]
fn two_points_closed_form() {
    let x = [0.0, 0.0, 1.0, 1.0];
    let y = [4, 9];
    let k = (-1.0f64).exp();
    for (c, a) in [(1.0, 1.0), (10.0, 1.0 / (1.0 - k))] {
        let params = SvmParams { c, gamma: Gamma::Value(0.5), ..SvmParams::default() };
        let model = fit(&x, 2, &y, &params).unwrap();
        assert_eq!(model.classes(), &[4, 9]);
        assert_eq!(model.n_support(), 2);
        assert_eq!(model.iterations(), 1, "one SMO step solves it exactly");
        assert!(model.rho()[0].abs() < 1e-12, "rho = {}", model.rho()[0]);
        let dec = model.decision_function_binary(&x).unwrap();
        let want = a * (1.0 - k);
        // Q is stored in f32, so the step is exact only to f32 precision.
        assert!((dec[0] + want).abs() < 1e-6, "C={c}: {} vs {}", dec[0], -want);
        assert!((dec[1] - want).abs() < 1e-6, "C={c}: {} vs {want}", dec[1]);
        assert_eq!(model.predict(&x), vec![4, 9]);
        // The midpoint is on the boundary: decision 0 votes for the second class.
        let mid = model.decision_function_binary(&[0.5, 0.5]).unwrap()[0];
        assert!(mid.abs() < 1e-12);
        assert_eq!(model.predict(&[0.5, 0.5]), vec![9]);
    }
}

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

#[test]
fn non_finite_input_names_row_and_column() {
    let (mut x, yb, _) = dataset();
    x[7 * 3 + 2] = f64::NAN;
    x[9 * 3] = f64::INFINITY;
    let err = fit(&x, 3, &yb, &SvmParams::default()).unwrap_err();
    assert_eq!(err, SvmError::NonFinite { row: 7, col: 2 });
    assert!(err.to_string().contains("row 7, column 2"), "{err}");
    x[7 * 3 + 2] = 0.0;
    let err = fit(&x, 3, &yb, &SvmParams::default()).unwrap_err();
    assert_eq!(err, SvmError::NonFinite { row: 9, col: 0 });
}

#[test]
fn single_class_is_rejected() {
    let x = [0.0, 1.0, 2.0];
    let err = fit(&x, 1, &[5, 5, 5], &SvmParams::default()).unwrap_err();
    assert_eq!(err, SvmError::SingleClass { class: 5 });
}

#[test]
fn bad_parameters_are_rejected() {
    let (x, yb, _) = dataset();
    for c in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let params = SvmParams { c, ..SvmParams::default() };
        match fit(&x, 3, &yb, &params) {
            Err(SvmError::BadParam { name: "c", value }) => {
                assert!(value.to_bits() == c.to_bits())
            }
            other => panic!("c = {c}: {other:?}"),
        }
    }
    for g in [0.0, -0.5, f64::NAN] {
        let params = SvmParams { gamma: Gamma::Value(g), ..SvmParams::default() };
        assert!(matches!(fit(&x, 3, &yb, &params), Err(SvmError::BadParam { name: "gamma", .. })));
    }
    let params = SvmParams { tol: 0.0, ..SvmParams::default() };
    assert!(matches!(fit(&x, 3, &yb, &params), Err(SvmError::BadParam { name: "tol", .. })));
}

#[test]
fn shape_errors() {
    let p = SvmParams::default();
    assert_eq!(fit(&[1.0, 2.0, 3.0], 2, &[0, 1], &p).unwrap_err(), SvmError::ShapeMismatch { x_len: 3, n_samples: 2, n_features: 2 });
    assert_eq!(fit(&[], 3, &[], &p).unwrap_err(), SvmError::Empty);
    assert_eq!(fit(&[], 0, &[0, 1], &p).unwrap_err(), SvmError::Empty);
}

/// All rows identical: Var(X) = 0 so `Gamma::Scale` falls back to γ = 1 (as sklearn), and
/// Q is singular (every quadratic coefficient is 0, replaced by τ); the solver must still
/// stop, with every α at the bound C and a decision value of 0 everywhere.
#[test]
fn identical_rows_are_degenerate_but_fine() {
    let x = [2.5; 16];
    let y = [0, 1, 0, 1, 1, 0, 1, 0];
    let model = fit(&x, 2, &y, &SvmParams::default()).unwrap();
    assert_eq!(model.gamma(), 1.0);
    assert!(model.converged());
    assert_eq!(model.n_support(), 8);
    let dec = model.decision_function_binary(&x).unwrap();
    assert!(dec.iter().all(|d| d.abs() < 1e-6), "{dec:?}");
}

// ---------------------------------------------------------------------------------------
// Determinism and invariance
// ---------------------------------------------------------------------------------------

fn json(model: &SvmModel) -> String {
    serde_json::to_string(model).unwrap()
}

#[test]
fn fitting_is_deterministic() {
    let (x, _, y3) = dataset();
    let p = SvmParams::default();
    let a = fit(&x, 3, &y3, &p).unwrap();
    let b = fit(&x, 3, &y3, &p).unwrap();
    assert_eq!(json(&a), json(&b));
    let (xb, yb) = blobs(1500, 11);
    assert_eq!(json(&fit(&xb, 5, &yb, &p).unwrap()), json(&fit(&xb, 5, &yb, &p).unwrap()));
}

#[test]
fn result_independent_of_threads_and_cache_size() {
    let (x, y) = blobs(1500, 3);
    let reference = json(&fit(&x, 5, &y, &SvmParams::default()).unwrap());
    // A cache of two rows forces constant eviction and recomputation.
    let tiny_cache = SvmParams { cache_mb: 0, ..SvmParams::default() };
    assert_eq!(json(&fit(&x, 5, &y, &tiny_cache).unwrap()), reference);
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let single = one_thread.install(|| json(&fit(&x, 5, &y, &SvmParams::default()).unwrap()));
    assert_eq!(single, reference);
}

#[test]
fn shrinking_does_not_change_the_solution() {
    let (x, y) = blobs(1200, 2);
    let with = fit(&x, 5, &y, &SvmParams::default()).unwrap();
    let without = fit(&x, 5, &y, &SvmParams { shrinking: false, ..SvmParams::default() }).unwrap();
    let (dw, dwo) = (with.decision_values_ovo(&x), without.decision_values_ovo(&x));
    // Both stop within tol = 1e-3 of optimality, so they agree to about that.
    assert_close("shrinking vs not", &dw, &dwo, 1e-2);
    assert!(with.n_support().abs_diff(without.n_support()) <= with.n_support() / 50 + 1);
}

/// JSON round trip. serde_json without its `float_roundtrip` feature may parse a float one
/// ulp off, so values are compared to 1e-12, structure exactly.
#[test]
fn serde_round_trip() {
    let (x, _, y3) = dataset();
    let model = fit(&x, 3, &y3, &SvmParams::default()).unwrap();
    let back: SvmModel = serde_json::from_str(&json(&model)).unwrap();
    assert_eq!(back.classes(), model.classes());
    assert_eq!(back.support_indices(), model.support_indices());
    assert_eq!(back.n_support_per_class(), model.n_support_per_class());
    assert_eq!(back.iterations(), model.iterations());
    assert_close("rho", &back.rho(), &model.rho(), 1e-12);
    assert_close("decision", &back.decision_values_ovo(&x), &model.decision_values_ovo(&x), 1e-12);
    assert_eq!(back.predict(&x), model.predict(&x));
}

#[test]
fn arbitrary_labels_map_back() {
    let (x, _, y3) = dataset();
    let ids = [42usize, 3, 17]; // class 0 -> 42, 1 -> 3, 2 -> 17
    let relabelled: Vec<usize> = y3.iter().map(|&c| ids[c]).collect();
    let a = fit(&x, 3, &y3, &SvmParams::default()).unwrap();
    let b = fit(&x, 3, &relabelled, &SvmParams::default()).unwrap();
    assert_eq!(b.classes(), &[3, 17, 42]);
    // Sorted order differs, so the pairs (and paths) differ, but the answers must agree.
    let pa: Vec<usize> = a.predict(&x).iter().map(|&c| ids[c]).collect();
    assert_eq!(b.predict(&x), pa);
}

/// LIBSVM's voting rule on a hand-written model with no support vectors, where each pair's
/// decision value is −ρ: (0,1) → +1 votes 0, (0,2) → −1 votes 2, (1,2) → +1 votes 1: a
/// three-way tie, won by the lowest class. A decision of exactly 0 votes for the second
/// class.
#[test]
fn voting_ties_go_to_lowest_class() {
    let model_json = |rho: [f64; 3]| {
        format!(
            r#"{{"classes":[5,9,11],"n_features":1,"gamma":1.0,"support_vectors":[],
            "support":[],"n_support_per_class":[0,0,0],"pairs":[
            {{"pos":0,"neg":1,"sv":[],"coef":[],"rho":{},"iterations":0,"converged":true}},
            {{"pos":0,"neg":2,"sv":[],"coef":[],"rho":{},"iterations":0,"converged":true}},
            {{"pos":1,"neg":2,"sv":[],"coef":[],"rho":{},"iterations":0,"converged":true}}]}}"#,
            rho[0], rho[1], rho[2]
        )
    };
    let tie: SvmModel = serde_json::from_str(&model_json([-1.0, 1.0, -1.0])).unwrap();
    assert_eq!(tie.predict(&[0.0]), vec![5]);
    // all zero: votes 9, 11, 11 -> 11
    let zero: SvmModel = serde_json::from_str(&model_json([0.0, 0.0, 0.0])).unwrap();
    assert_eq!(zero.predict(&[0.0]), vec![11]);
}

// ---------------------------------------------------------------------------------------
// Larger sanity check
// ---------------------------------------------------------------------------------------

/// Deterministic xorshift64* generator.
struct XorShift(u64);

impl XorShift {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Approximately normal: sum of four uniforms, rescaled to unit variance.
    fn normal(&mut self) -> f64 {
        let s: f64 = (0..4).map(|_| self.uniform()).sum();
        (s - 2.0) * 3.0f64.sqrt()
    }
}

/// Two Gaussian-like blobs in 5-D with means ±0.8 per axis and unit variance
/// (Bayes error ≈ 3.7 %), labels alternating.
fn blobs(n: usize, seed: u64) -> (Vec<f64>, Vec<usize>) {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15 ^ seed.wrapping_mul(0xD1B5_4A32_D192_ED03));
    let mut x = Vec::with_capacity(n * 5);
    let mut y = Vec::with_capacity(n);
    for i in 0..n {
        let class = i % 2;
        let mean = if class == 0 { -0.8 } else { 0.8 };
        for _ in 0..5 {
            x.push(mean + rng.normal());
        }
        y.push(class);
    }
    (x, y)
}

#[test]
fn blobs_reach_high_accuracy() {
    let (x, y) = blobs(2000, 1);
    let start = std::time::Instant::now();
    let model = fit(&x, 5, &y, &SvmParams::default()).unwrap();
    let elapsed = start.elapsed();
    assert!(model.converged());
    let (xt, yt) = blobs(2000, 99);
    let pred = model.predict(&xt);
    let acc = pred.iter().zip(&yt).filter(|(p, t)| p == t).count() as f64 / yt.len() as f64;
    assert!(acc > 0.94, "held-out accuracy {acc}");
    // Overlapping blobs: a sizeable but not total fraction of support vectors.
    let frac_sv = model.n_support() as f64 / 2000.0;
    assert!((0.05..0.6).contains(&frac_sv), "support fraction {frac_sv}");
    eprintln!("blobs: 2000 x 5 in {elapsed:?}, {} SV, {} iterations, accuracy {acc}", model.n_support(), model.iterations());
}

#[test]
fn the_rbf_svm_on_wide_rows_does_not_depend_on_the_order_of_the_features() {
    // 13 features (more than the kernel's eight accumulators, not a multiple of them): the
    // reference data padded with deterministic extra features, then the columns reversed. An RBF
    // kernel only sees distances, so both fits give the same decision values.
    let (x3, yb, _) = dataset();
    let d = 13;
    let mut x = Vec::with_capacity(N * d);
    for i in 0..N {
        x.extend_from_slice(&x3[i * 3..i * 3 + 3]);
        for k in 0..d - 3 {
            x.push(frac(i, 17 + 2 * k, k, 31 + k) - 0.5);
        }
    }
    let reversed: Vec<f64> = x.chunks_exact(d).flat_map(|r| r.iter().rev().copied().collect::<Vec<_>>()).collect();
    let params = SvmParams::default();
    let a = fit(&x, d, &yb, &params).unwrap().decision_function_binary(&x).unwrap();
    let b = fit(&reversed, d, &yb, &params).unwrap().decision_function_binary(&reversed).unwrap();
    for (u, v) in a.iter().zip(&b) {
        assert!((u - v).abs() < 1e-6, "{u} vs {v}");
    }
    // And it is not a constant: the decision values separate the classes.
    let mean = |c: usize| a.iter().zip(&yb).filter(|(_, &y)| y == c).map(|(v, _)| *v).sum::<f64>() / yb.iter().filter(|&&y| y == c).count() as f64;
    assert!((mean(1) - mean(0)).abs() > 0.5, "{} vs {}", mean(1), mean(0));
}

#[test]
fn the_iteration_cap_stops_the_solver_exactly_there() {
    // LIBSVM's max_iter: a binary problem capped at 3 SMO steps takes 3 and reports that it did
    // not converge (an off-by-one cap took 4).
    let (x, yb, _) = dataset();
    let model = fit(&x, 3, &yb, &SvmParams { max_iter: 3, ..SvmParams::default() }).unwrap();
    assert!(!model.converged());
    assert_eq!(model.iterations(), 3);
}
