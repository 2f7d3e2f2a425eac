//! `cutbench reproduce`: the paper's experiments on a real dataset root.
//!
//! Loads the data, cuts windows, holds out the test cuts of the chosen [`Protocol`] (or tests on
//! another root), splits the rest into one train / validation split or `[selection] folds`
//! grouped folds ([`folds`]), and on every fold (in parallel) fits the normaliser on the fold's
//! training windows, then
//! 1. fits the SVM baseline on the normalised raw windows,
//! 2. trains every VAE / VQ-VAE of the sweep and the LSTM, saving each as a checkpoint,
//! 3. fits an SVM on each latent model's training latents for cutting, material and thickness,
//! 4. scores prediction RMSE in physical units;
//!
//! then selects per task and family the model with the best mean validation score, and writes
//! `results.json`, `results.md` (with intervals over test cuts, [`report`]) and the figures.

pub mod config;
pub mod figures;
pub mod folds;
pub mod report;
pub mod sweep;

use crate::dataset::{self, DatasetError, Normalizer, Protocol, Task, Windows, TARGET_DIM};
use crate::eval::classify::{classify_with_predictions, headline, Classified, Features, TaskScores};
use crate::eval::metrics::{mse, rmse, rmse_columns};
use crate::eval::svm::{Gamma, SvmError, SvmParams};
use crate::models::checkpoint::{self, CheckpointError, CheckpointMeta};
use crate::models::train::{self, Data, TrainReport};
use crate::models::{self, map_rows, ModelSpec};
use crate::seed::derive_seed;
pub use config::ReproduceConfig;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What to run.
#[derive(Clone, Debug)]
pub struct ReproduceArgs {
    /// Dataset root for training and validation (and testing, without `test`).
    pub real: PathBuf,
    /// Optional separate dataset root used only for testing.
    pub test: Option<PathBuf>,
    /// Split protocol.
    pub protocol: Protocol,
    /// Output folder.
    pub out: PathBuf,
    /// The experiment.
    pub config: ReproduceConfig,
    /// Draw progress bars on stderr.
    pub progress: bool,
}

/// Why a reproduction failed.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// Loading a dataset root failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A split is empty (too few cuts or windows).
    #[error("the {split} split is empty ({detail})")]
    EmptySplit {
        /// Which split.
        split: &'static str,
        /// Counts for the user.
        detail: String,
    },
    /// The SVM rejected its input.
    #[error("SVM for {what}: {source}")]
    Svm {
        /// Which fit.
        what: String,
        /// The error.
        #[source]
        source: SvmError,
    },
    /// A model failed to build or train.
    #[error("model {model}: {message}")]
    Model {
        /// The model label.
        model: String,
        /// candle's message.
        message: String,
    },
    /// Saving a checkpoint failed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Writing a result file failed.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// Drawing a figure failed.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

/// Prediction errors of one model on one split.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictionScores {
    /// RMSE over the 12 outputs in normalised units (z-scored next-step deltas).
    pub rmse_normalised: f64,
    /// RMSE of the next positions, rad.
    pub rmse_position_rad: f64,
    /// RMSE of the next velocities, rad/s.
    pub rmse_velocity_rad_per_s: f64,
    /// Mean squared error of the next positions, rad² (the quantity the paper's "RMSE" most
    /// likely is; see docs/results.md).
    pub mse_position_rad2: f64,
    /// Mean squared error over positions and velocities in raw units (rad², rad²/s²).
    pub mse_physical: f64,
}

/// Squared errors of one window: summed over the 12 normalised outputs, the 6 positions (rad²)
/// and the 6 velocities (rad²/s²).
pub type SquaredErrors = [f64; 3];

/// The SVM of one task, fitted once per fold.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskFolds {
    /// Scores of every fold's SVM.
    pub folds: Vec<TaskScores>,
    /// Predicted class of every validation window, per fold.
    #[serde(skip)]
    pub val_pred: Vec<Vec<usize>>,
    /// Predicted class of every test window, per fold.
    #[serde(skip)]
    pub test_pred: Vec<Vec<usize>>,
}

impl TaskFolds {
    /// Mean over folds of the headline validation F1.
    pub fn mean_val(&self, task: Task) -> f64 {
        crate::eval::uncertainty::mean_std(&self.folds.iter().map(|s| headline(task, &s.val)).collect::<Vec<_>>()).0
    }

    /// Mean over folds of the headline test F1.
    pub fn mean_test(&self, task: Task) -> f64 {
        crate::eval::uncertainty::mean_std(&self.folds.iter().map(|s| headline(task, &s.test)).collect::<Vec<_>>()).0
    }

    fn push(&mut self, c: Classified) {
        self.folds.push(c.scores);
        self.val_pred.push(c.val_pred);
        self.test_pred.push(c.test_pred);
    }
}

/// One model's predictions, once per fold.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PredictionFolds {
    /// Validation and test scores of every fold's model.
    pub folds: Vec<SplitPrediction>,
    /// Squared errors of every validation window, per fold.
    #[serde(skip)]
    pub val_sq: Vec<Vec<SquaredErrors>>,
    /// Squared errors of every test window, per fold.
    #[serde(skip)]
    pub test_sq: Vec<Vec<SquaredErrors>>,
}

impl PredictionFolds {
    /// Mean over folds of the normalised validation RMSE.
    pub fn mean_val(&self) -> f64 {
        crate::eval::uncertainty::mean_std(&self.folds.iter().map(|p| p.val.rmse_normalised).collect::<Vec<_>>()).0
    }

    /// Mean over folds of the normalised test RMSE.
    pub fn mean_test(&self) -> f64 {
        crate::eval::uncertainty::mean_std(&self.folds.iter().map(|p| p.test.rmse_normalised).collect::<Vec<_>>()).0
    }

    fn push(&mut self, val: Scored, test: Scored) {
        self.folds.push(SplitPrediction { val: val.0, test: test.0 });
        self.val_sq.push(val.1);
        self.test_sq.push(test.1);
    }
}

/// Everything measured for one model of the sweep (trained once per fold).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelResult {
    /// `vae`, `vqvae` or `lstm`.
    pub family: String,
    /// Human-readable label.
    pub label: String,
    /// Checkpoint folder name under `OUT/models/`.
    pub slug: String,
    /// The model configuration.
    pub spec: ModelSpec,
    /// Latent size fed to the SVM (VAE `d`, VQ-VAE `M·D`).
    pub latent: Option<usize>,
    /// Training history summary, per fold.
    pub train: Vec<TrainSummary>,
    /// SVM scores per task (latent models).
    pub classification: BTreeMap<Task, TaskFolds>,
    /// Prediction scores on validation and test (models with a prediction output).
    pub prediction: Option<PredictionFolds>,
    /// VQ-VAE: distinct codes used on the test windows and their perplexity (first fold).
    pub codebook_usage: Option<(usize, f64)>,
}

impl ModelResult {
    /// Mean over folds of the kept epoch's validation loss.
    pub fn mean_val_loss(&self) -> f64 {
        crate::eval::uncertainty::mean_std(&self.train.iter().map(|t| t.best_val_loss).collect::<Vec<_>>()).0
    }
}

/// Validation and test prediction scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitPrediction {
    /// On validation windows.
    pub val: PredictionScores,
    /// On test windows.
    pub test: PredictionScores,
}

/// The training history in brief.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Epochs run.
    pub epochs_run: usize,
    /// Epoch kept.
    pub best_epoch: usize,
    /// Validation loss of the kept epoch.
    pub best_val_loss: f64,
    /// VQ-VAE dead codes restarted.
    pub dead_codes_restarted: usize,
}

impl From<&TrainReport> for TrainSummary {
    fn from(r: &TrainReport) -> Self {
        Self { epochs_run: r.epochs_run, best_epoch: r.best_epoch, best_val_loss: r.best_val_loss, dead_codes_restarted: r.dead_codes_restarted }
    }
}

/// Counts describing the data of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DataSummary {
    /// Training root.
    pub real: String,
    /// Separate test root, if any.
    pub test_root: Option<String>,
    /// Cuts in the training root.
    pub n_cuts: usize,
    /// Windows per split (training and validation: of the first fold).
    pub n_windows: BTreeMap<String, usize>,
    /// Cuts per split (training and validation: of the first fold).
    pub n_cuts_per_split: BTreeMap<String, usize>,
    /// Selection folds (1 = a single train / validation split).
    pub folds: usize,
    /// Validation cuts of every fold.
    pub val_cuts_per_fold: Vec<usize>,
    /// Fraction of windows spanning an export gap.
    pub gap_fraction: f64,
    /// Fraction of test windows flagged cutting.
    pub test_cutting_fraction: f64,
    /// Cuts that appear in more than one split (0 except under the random protocol, where it
    /// counts test cuts with windows in training).
    pub cuts_shared_train_test: usize,
}

/// What the intervals over cuts need: the source cut and true labels of every scored window.
#[derive(Clone, Debug, Default)]
pub struct ScoredWindows {
    /// Source cut of every validation window, per fold.
    pub val_cut: Vec<Vec<usize>>,
    /// True labels of every validation window, per task and fold.
    pub val_truth: BTreeMap<Task, Vec<Vec<usize>>>,
    /// Source cut of every test window.
    pub test_cut: Vec<usize>,
    /// True labels of every test window, per task.
    pub test_truth: BTreeMap<Task, Vec<usize>>,
}

/// The whole outcome of a run, before formatting.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Data counts.
    pub data: DataSummary,
    /// SVM on normalised raw windows, per task.
    pub baseline: BTreeMap<Task, TaskFolds>,
    /// Copy-the-last-row predictor.
    pub persistence: PredictionFolds,
    /// Every trained model.
    pub models: Vec<ModelResult>,
    /// Test latents of each latent model (row-major; first fold), for the PCA figures.
    pub test_latents: BTreeMap<String, (Vec<f64>, usize)>,
    /// Test cutting flags, for the PCA figures.
    pub test_cutting: Vec<bool>,
    /// Cuts and labels of the scored windows.
    pub scored: ScoredWindows,
}

fn windows_cuts(w: &Windows) -> usize {
    let mut c = w.cut.clone();
    c.sort_unstable();
    c.dedup();
    c.len()
}

fn features(w: &Windows, task: Task) -> Vec<usize> {
    w.labels(task)
}

/// Scores and per-window squared errors of one prediction.
type Scored = (PredictionScores, Vec<SquaredErrors>);

/// Prediction scores from normalised deltas.
fn prediction_scores(norm: &Normalizer, w: &Windows, pred_norm: &[f32], target_norm: &[f32]) -> Scored {
    let pred = norm.predictions_to_physical(w, pred_norm);
    let p64: Vec<f64> = pred_norm.iter().map(|&v| v as f64).collect();
    let t64: Vec<f64> = target_norm.iter().map(|&v| v as f64).collect();
    let n = crate::dataset::N_JOINTS;
    let pos_p: Vec<f64> = pred.chunks_exact(TARGET_DIM).flat_map(|r| r[..n].to_vec()).collect();
    let pos_t: Vec<f64> = w.next.chunks_exact(TARGET_DIM).flat_map(|r| r[..n].to_vec()).collect();
    let sq = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let rows: Vec<SquaredErrors> = (0..w.len())
        .map(|i| {
            let (r, k) = (i * TARGET_DIM, (i + 1) * TARGET_DIM);
            [sq(&p64[r..k], &t64[r..k]), sq(&pred[r..r + n], &w.next[r..r + n]), sq(&pred[r + n..k], &w.next[r + n..k])]
        })
        .collect();
    let scores = PredictionScores {
        rmse_normalised: rmse(&p64, &t64),
        rmse_position_rad: rmse_columns(&pred, &w.next, TARGET_DIM, 0..n),
        rmse_velocity_rad_per_s: rmse_columns(&pred, &w.next, TARGET_DIM, n..TARGET_DIM),
        mse_position_rad2: mse(&pos_p, &pos_t),
        mse_physical: mse(&pred, &w.next),
    };
    (scores, rows)
}

fn svm_params(cfg: &ReproduceConfig) -> SvmParams {
    SvmParams {
        c: cfg.svm.c,
        gamma: match cfg.svm.gamma {
            Some(g) => Gamma::Value(g),
            None => Gamma::Scale,
        },
        ..SvmParams::default()
    }
}

/// Fits and scores the SVM for all three tasks (in parallel; results do not depend on it).
fn classify_all(
    what: &str,
    dim: usize,
    (train, val, test): (&[f64], &[f64], &[f64]),
    windows: (&Windows, &Windows, &Windows),
    params: &SvmParams,
) -> Result<BTreeMap<Task, Classified>, ReproduceError> {
    let labels: Vec<[Vec<usize>; 3]> = Task::ALL.iter().map(|&t| [features(windows.0, t), features(windows.1, t), features(windows.2, t)]).collect();
    Task::ALL
        .par_iter()
        .zip(labels.par_iter())
        .map(|(&task, y)| {
            classify_with_predictions(task, dim, Features { x: train, y: &y[0] }, Features { x: val, y: &y[1] }, Features { x: test, y: &y[2] }, params)
                .map(|s| (task, s))
                .map_err(|source| ReproduceError::Svm { what: format!("{what} / {}", task.name()), source })
        })
        .collect()
}

fn bar(multi: &MultiProgress, len: u64, template: &str) -> ProgressBar {
    let pb = multi.add(ProgressBar::new(len));
    pb.set_style(ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()));
    pb
}

/// One model trained on one fold.
struct ModelFold {
    train: TrainSummary,
    latent: Option<usize>,
    classification: BTreeMap<Task, Classified>,
    prediction: Option<(Scored, Scored)>,
    codebook_usage: Option<(usize, f64)>,
    test_latents: Option<(Vec<f64>, usize)>,
}

/// The baseline and persistence of one fold.
struct FoldBaseline {
    baseline: BTreeMap<Task, Classified>,
    persistence: (Scored, Scored),
}

/// What every fold shares.
struct Shared<'a> {
    args: &'a ReproduceArgs,
    test_w: &'a Windows,
    folds: usize,
    multi: &'a MultiProgress,
    overall: &'a ProgressBar,
}

/// One fold's windows, normalised by the fold's own training statistics.
struct FoldData<'a> {
    k: usize,
    train_w: &'a Windows,
    val_w: &'a Windows,
    norm: Normalizer,
    dim: usize,
    x: [Vec<f32>; 3],
    y: [Vec<f32>; 3],
}

impl<'a> FoldData<'a> {
    fn new(k: usize, train_w: &'a Windows, val_w: &'a Windows, test_w: &Windows) -> Self {
        let norm = Normalizer::fit(train_w).expect("training split checked non-empty");
        let x = [norm.inputs(train_w), norm.inputs(val_w), norm.inputs(test_w)];
        let y = [norm.targets(train_w), norm.targets(val_w), norm.targets(test_w)];
        FoldData { k, train_w, val_w, dim: train_w.input_dim(), norm, x, y }
    }
}

fn fold_tag(sh: &Shared, k: usize) -> String {
    if sh.folds > 1 {
        format!("fold {}/{}: ", k + 1, sh.folds)
    } else {
        String::new()
    }
}

/// The raw-window SVM and persistence on one fold.
fn run_baseline(sh: &Shared, fd: &FoldData) -> Result<FoldBaseline, ReproduceError> {
    let (cfg, test_w, norm) = (&sh.args.config, sh.test_w, &fd.norm);
    let raw = (norm.inputs_f64(fd.train_w), norm.inputs_f64(fd.val_w), norm.inputs_f64(test_w));
    let baseline = classify_all(&format!("{}baseline", fold_tag(sh, fd.k)), fd.dim, (&raw.0, &raw.1, &raw.2), (fd.train_w, fd.val_w, test_w), &svm_params(cfg))?;
    let persistence = (prediction_scores(norm, fd.val_w, &persistence_norm(norm, fd.val_w.len()), &fd.y[1]), prediction_scores(norm, test_w, &persistence_norm(norm, test_w.len()), &fd.y[2]));
    sh.overall.inc(1);
    Ok(FoldBaseline { baseline, persistence })
}

/// Trains and scores one model of the sweep on one fold.
fn run_model(sh: &Shared, fd: &FoldData, spec: &ModelSpec) -> Result<ModelFold, ReproduceError> {
    let (cfg, test_w, norm, dim, k) = (&sh.args.config, sh.test_w, &fd.norm, fd.dim, fd.k);
    let [xtr, xva, xte] = &fd.x;
    let [ytr, yva, yte] = &fd.y;
    let params = svm_params(cfg);
    let label = spec.label();
    let slug = sweep::slug(spec);
    sh.overall.set_message(format!("{}{label}", fold_tag(sh, k)));
    let model_err = |e: candle_core::Error| ReproduceError::Model { model: label.clone(), message: e.to_string() };
    // One fold keeps the seeds (and so the numbers) of the single-split protocol.
    let (model_seed, dir) = if sh.folds > 1 {
        (derive_seed(cfg.seed, &format!("{slug}/fold-{}", k + 1)), sh.args.out.join("models").join(&slug).join(format!("fold-{}", k + 1)))
    } else {
        (derive_seed(cfg.seed, &slug), sh.args.out.join("models").join(&slug))
    };
    let (model, varmap) = models::build(spec, model_seed).map_err(model_err)?;
    let epochs = bar(sh.multi, cfg.train.max_epochs as u64, "{prefix:>10} [{bar:30}] {pos}/{len} {msg}");
    epochs.set_prefix("epochs");
    let td = TARGET_DIM;
    let report = train::train(&model, &varmap, Data { x: xtr, y: ytr, input_dim: dim, target_dim: td }, Data { x: xva, y: yva, input_dim: dim, target_dim: td }, &cfg.train, model_seed, &epochs)
        .map_err(model_err)?;
    epochs.finish_and_clear();
    sh.multi.remove(&epochs);
    checkpoint::save(
        &dir,
        &CheckpointMeta {
            spec: spec.clone(),
            normalizer: norm.clone(),
            window: cfg.window.clone(),
            seed: model_seed,
            report: Some(report.clone()),
            cutbench_version: env!("CARGO_PKG_VERSION").to_string(),
        },
        &varmap,
    )?;
    let latent_of = |x: &[f32]| map_rows(x, dim, |t| model.latent(t)).map_err(model_err);
    let mut classification = BTreeMap::new();
    let (mut latent, mut test_latents) = (None, None);
    if let (Some((ltr, ld)), Some((lva, _)), Some((lte, _))) = (latent_of(xtr)?, latent_of(xva)?, latent_of(xte)?) {
        let f = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
        let (ltr, lva, lte) = (f(ltr), f(lva), f(lte));
        classification = classify_all(&label, ld, (&ltr, &lva, &lte), (fd.train_w, fd.val_w, test_w), &params)?;
        latent = Some(ld);
        test_latents = Some((lte, ld));
    }
    let pred_of = |x: &[f32]| map_rows(x, dim, |t| model.predict(t)).map_err(model_err);
    let prediction = match (pred_of(xva)?, pred_of(xte)?) {
        (Some((pva, _)), Some((pte, _))) => Some((prediction_scores(norm, fd.val_w, &pva, yva), prediction_scores(norm, test_w, &pte, yte))),
        _ => None,
    };
    let codebook_usage = match &model {
        models::Model::VqVae(m) => {
            let t = candle_core::Tensor::from_slice(xte, (test_w.len(), dim), &candle_core::Device::Cpu).map_err(model_err)?;
            Some(m.usage(&t).map_err(model_err)?)
        }
        _ => None,
    };
    sh.overall.inc(1);
    Ok(ModelFold { train: TrainSummary::from(&report), latent, classification, prediction, codebook_usage, test_latents })
}

fn add_tasks(into: &mut BTreeMap<Task, TaskFolds>, from: BTreeMap<Task, Classified>) {
    for (task, c) in from {
        into.entry(task).or_default().push(c);
    }
}

/// Runs the experiment and writes `results.json`, `results.md`, figures and checkpoints.
pub fn run(args: &ReproduceArgs) -> Result<Outcome, ReproduceError> {
    let cfg = &args.config;
    let k = cfg.selection.folds.max(1);
    let multi = MultiProgress::with_draw_target(crate::progress::target(args.progress));
    let data = dataset::load_root(&args.real)?;
    let all = dataset::make_windows(&data, &cfg.window);
    let (test_idx, fold_idx) = folds::folds(&all, args.protocol, k, cfg.seed, args.test.is_some());
    let test_w = match &args.test {
        Some(test_root) => dataset::make_windows(&dataset::load_root_as(test_root, dataset::Role::Test)?, &cfg.window),
        None => all.subset(&test_idx),
    };
    let fold_w: Vec<(Windows, Windows)> = fold_idx.iter().map(|f| (all.subset(&f.train), all.subset(&f.val))).collect();
    let empty = |name: &'static str| ReproduceError::EmptySplit { split: name, detail: format!("{} cuts, {} windows of H = {}, {k} fold(s)", data.cuts.len(), all.len(), cfg.window.history_steps) };
    if test_w.is_empty() {
        return Err(empty("test"));
    }
    for (train_w, val_w) in &fold_w {
        if train_w.is_empty() {
            return Err(empty("training"));
        }
        if val_w.is_empty() {
            return Err(empty("validation"));
        }
    }
    let shared = if args.test.is_none() {
        let mut tr: Vec<usize> = fold_w.iter().flat_map(|(t, _)| t.cut.iter().copied()).collect();
        tr.sort_unstable();
        tr.dedup();
        let mut te: Vec<usize> = test_w.cut.clone();
        te.sort_unstable();
        te.dedup();
        te.iter().filter(|c| tr.binary_search(c).is_ok()).count()
    } else {
        0
    };
    let (train0, val0) = &fold_w[0];
    let summary = DataSummary {
        real: args.real.display().to_string(),
        test_root: args.test.as_ref().map(|p| p.display().to_string()),
        n_cuts: data.cuts.len(),
        n_windows: [("train", train0.len()), ("val", val0.len()), ("test", test_w.len())].into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        n_cuts_per_split: [("train", windows_cuts(train0)), ("val", windows_cuts(val0)), ("test", windows_cuts(&test_w))].into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        folds: k,
        val_cuts_per_fold: fold_w.iter().map(|(_, v)| windows_cuts(v)).collect(),
        gap_fraction: all.gap_fraction(),
        test_cutting_fraction: test_w.cutting.iter().filter(|&&c| c).count() as f64 / test_w.len() as f64,
        cuts_shared_train_test: shared,
    };
    let specs = sweep::model_specs(cfg);
    let overall = bar(&multi, (k * (specs.len() + 1)) as u64, "{prefix:>10} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})");
    overall.set_prefix("reproduce");
    let sh = Shared { args, test_w: &test_w, folds: k, multi: &multi, overall: &overall };
    let prepared: Vec<FoldData> = fold_w.iter().enumerate().map(|(f, (tr, va))| FoldData::new(f, tr, va, &test_w)).collect();
    // Every (fold, model) trains as its own job, in parallel (each training is single-threaded);
    // a job depends only on its own seeds, so the outcome is the same for any thread count.
    let baselines: Vec<FoldBaseline> = prepared.par_iter().map(|fd| run_baseline(&sh, fd)).collect::<Result<_, _>>()?;
    let jobs: Vec<(usize, usize)> = (0..k).flat_map(|f| (0..specs.len()).map(move |m| (f, m))).collect();
    let mut trained: Vec<ModelFold> = jobs.par_iter().map(|&(f, m)| run_model(&sh, &prepared[f], &specs[m])).collect::<Result<_, _>>()?;
    overall.finish_with_message("done");
    let mut baseline = BTreeMap::new();
    let mut persistence = PredictionFolds::default();
    let mut models_out: Vec<ModelResult> = specs
        .iter()
        .map(|spec| ModelResult {
            family: sweep::family(spec).to_string(),
            label: spec.label(),
            slug: sweep::slug(spec),
            spec: spec.clone(),
            latent: None,
            train: Vec::new(),
            classification: BTreeMap::new(),
            prediction: None,
            codebook_usage: None,
        })
        .collect();
    let mut test_latents = BTreeMap::new();
    for (f, fb) in baselines.into_iter().enumerate() {
        add_tasks(&mut baseline, fb.baseline);
        persistence.push(fb.persistence.0, fb.persistence.1);
        let fold_models: Vec<ModelFold> = trained.drain(..specs.len()).collect();
        for (m, mf) in models_out.iter_mut().zip(fold_models) {
            m.latent = mf.latent;
            m.train.push(mf.train);
            add_tasks(&mut m.classification, mf.classification);
            if let Some((val, test)) = mf.prediction {
                m.prediction.get_or_insert_with(PredictionFolds::default).push(val, test);
            }
            if f == 0 {
                m.codebook_usage = mf.codebook_usage;
                if let Some(l) = mf.test_latents {
                    test_latents.insert(m.slug.clone(), l);
                }
            }
        }
    }
    let scored = ScoredWindows {
        val_cut: fold_w.iter().map(|(_, v)| v.cut.clone()).collect(),
        val_truth: Task::ALL.iter().map(|&t| (t, fold_w.iter().map(|(_, v)| v.labels(t)).collect())).collect(),
        test_cut: test_w.cut.clone(),
        test_truth: Task::ALL.iter().map(|&t| (t, test_w.labels(t))).collect(),
    };
    let outcome = Outcome { data: summary, baseline, persistence, models: models_out, test_latents, test_cutting: test_w.cutting.clone(), scored };
    report::write_all(&args.out, args, &outcome)?;
    figures::write_all(&args.out, &outcome)?;
    Ok(outcome)
}

/// The normalised delta that predicts "no change" (next = last): `−mean/std` per output.
fn persistence_norm(norm: &Normalizer, n: usize) -> Vec<f32> {
    let row: Vec<f32> = (0..TARGET_DIM).map(|k| (-norm.target_mean[k] / norm.target_std[k]) as f32).collect();
    (0..n).flat_map(|_| row.clone()).collect()
}

/// Creates `dir` or fails naming it.
pub fn ensure_dir(dir: &Path) -> Result<(), ReproduceError> {
    Ok(crate::io::create_dir_all(dir)?)
}
