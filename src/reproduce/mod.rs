//! `cutbench reproduce`: the paper's experiments on a real dataset root.
//!
//! Loads the data, cuts windows, splits them by the chosen [`Protocol`] (or trains on one root
//! and tests on another), fits the normaliser on the training windows, then
//! 1. fits the SVM baseline on the normalised raw windows,
//! 2. trains every VAE / VQ-VAE of the sweep and the LSTM, saving each as a checkpoint,
//! 3. fits an SVM on each latent model's training latents for cutting, material and thickness,
//! 4. scores prediction RMSE in physical units,
//! 5. selects per task and family the model with the best validation score, and writes
//!    `results.json`, `results.md` and the figures.

pub mod config;
pub mod figures;
pub mod report;
pub mod sweep;

use crate::dataset::{self, DatasetError, Fractions, Normalizer, Protocol, Task, Windows, TARGET_DIM};
use crate::eval::classify::{classify, Features, TaskScores};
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

/// Everything measured for one trained model.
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
    /// Training history summary.
    pub train: TrainSummary,
    /// SVM scores per task (latent models).
    pub classification: BTreeMap<Task, TaskScores>,
    /// Prediction scores on validation and test (models with a prediction output).
    pub prediction: Option<SplitPrediction>,
    /// VQ-VAE: distinct codes used on the test windows and their perplexity.
    pub codebook_usage: Option<(usize, f64)>,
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
    /// Windows per split.
    pub n_windows: BTreeMap<String, usize>,
    /// Cuts per split.
    pub n_cuts_per_split: BTreeMap<String, usize>,
    /// Fraction of windows spanning an export gap.
    pub gap_fraction: f64,
    /// Fraction of test windows flagged cutting.
    pub test_cutting_fraction: f64,
    /// Cuts that appear in more than one split (0 except under the random protocol, where it
    /// counts cuts with windows in both training and test).
    pub cuts_shared_train_test: usize,
}

/// The whole outcome of a run, before formatting.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Data counts.
    pub data: DataSummary,
    /// SVM on normalised raw windows.
    pub baseline: BTreeMap<Task, TaskScores>,
    /// Copy-the-last-row predictor.
    pub persistence: SplitPrediction,
    /// Every trained model.
    pub models: Vec<ModelResult>,
    /// Test latents of each latent model (row-major), for the PCA figures.
    pub test_latents: BTreeMap<String, (Vec<f64>, usize)>,
    /// Test cutting flags, for the PCA figures.
    pub test_cutting: Vec<bool>,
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

/// Prediction scores from normalised deltas.
fn prediction_scores(norm: &Normalizer, w: &Windows, pred_norm: &[f32], target_norm: &[f32]) -> PredictionScores {
    let pred = norm.predictions_to_physical(w, pred_norm);
    let p64: Vec<f64> = pred_norm.iter().map(|&v| v as f64).collect();
    let t64: Vec<f64> = target_norm.iter().map(|&v| v as f64).collect();
    let n = crate::dataset::N_JOINTS;
    let pos_p: Vec<f64> = pred.chunks_exact(TARGET_DIM).flat_map(|r| r[..n].to_vec()).collect();
    let pos_t: Vec<f64> = w.next.chunks_exact(TARGET_DIM).flat_map(|r| r[..n].to_vec()).collect();
    PredictionScores {
        rmse_normalised: rmse(&p64, &t64),
        rmse_position_rad: rmse_columns(&pred, &w.next, TARGET_DIM, 0..n),
        rmse_velocity_rad_per_s: rmse_columns(&pred, &w.next, TARGET_DIM, n..TARGET_DIM),
        mse_position_rad2: mse(&pos_p, &pos_t),
        mse_physical: mse(&pred, &w.next),
    }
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
) -> Result<BTreeMap<Task, TaskScores>, ReproduceError> {
    let labels: Vec<[Vec<usize>; 3]> = Task::ALL.iter().map(|&t| [features(windows.0, t), features(windows.1, t), features(windows.2, t)]).collect();
    Task::ALL
        .par_iter()
        .zip(labels.par_iter())
        .map(|(&task, y)| {
            classify(task, dim, Features { x: train, y: &y[0] }, Features { x: val, y: &y[1] }, Features { x: test, y: &y[2] }, params)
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

/// Runs the experiment and writes `results.json`, `results.md`, figures and checkpoints.
pub fn run(args: &ReproduceArgs) -> Result<Outcome, ReproduceError> {
    let cfg = &args.config;
    let multi = MultiProgress::with_draw_target(crate::progress::target(args.progress));
    let data = dataset::load_root(&args.real)?;
    let all = dataset::make_windows(&data, &cfg.window);
    let (train_w, val_w, test_w) = match &args.test {
        Some(test_root) => {
            let s = dataset::split(&all, args.protocol, Fractions { val: 0.1, test: 0.0 }, cfg.seed);
            let test_data = dataset::load_root_as(test_root, dataset::Role::Test)?;
            (all.subset(&s.train), all.subset(&s.val), dataset::make_windows(&test_data, &cfg.window))
        }
        None => {
            let s = dataset::split(&all, args.protocol, Fractions::default(), cfg.seed);
            (all.subset(&s.train), all.subset(&s.val), all.subset(&s.test))
        }
    };
    for (name, w) in [("training", &train_w), ("validation", &val_w), ("test", &test_w)] {
        if w.is_empty() {
            return Err(ReproduceError::EmptySplit { split: name, detail: format!("{} cuts, {} windows of H = {}", data.cuts.len(), all.len(), cfg.window.history_steps) });
        }
    }
    let shared = if args.test.is_none() {
        let mut tr: Vec<usize> = train_w.cut.clone();
        tr.sort_unstable();
        tr.dedup();
        let mut te: Vec<usize> = test_w.cut.clone();
        te.sort_unstable();
        te.dedup();
        te.iter().filter(|c| tr.binary_search(c).is_ok()).count()
    } else {
        0
    };
    let summary = DataSummary {
        real: args.real.display().to_string(),
        test_root: args.test.as_ref().map(|p| p.display().to_string()),
        n_cuts: data.cuts.len(),
        n_windows: [("train", train_w.len()), ("val", val_w.len()), ("test", test_w.len())].into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        n_cuts_per_split: [("train", windows_cuts(&train_w)), ("val", windows_cuts(&val_w)), ("test", windows_cuts(&test_w))].into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        gap_fraction: all.gap_fraction(),
        test_cutting_fraction: test_w.cutting.iter().filter(|&&c| c).count() as f64 / test_w.len() as f64,
        cuts_shared_train_test: shared,
    };
    let norm = Normalizer::fit(&train_w).expect("training split checked non-empty");
    let dim = train_w.input_dim();
    let (xtr, xva, xte) = (norm.inputs(&train_w), norm.inputs(&val_w), norm.inputs(&test_w));
    let (ytr, yva, yte) = (norm.targets(&train_w), norm.targets(&val_w), norm.targets(&test_w));
    let params = svm_params(cfg);
    let specs = sweep::model_specs(cfg);
    let overall = bar(&multi, specs.len() as u64 + 1, "{prefix:>10} [{bar:30}] {pos}/{len} {msg} ({elapsed})");
    overall.set_prefix("reproduce");
    overall.set_message("SVM baseline on raw windows");
    let raw = (norm.inputs_f64(&train_w), norm.inputs_f64(&val_w), norm.inputs_f64(&test_w));
    let baseline = classify_all("baseline", dim, (&raw.0, &raw.1, &raw.2), (&train_w, &val_w, &test_w), &params)?;
    overall.inc(1);
    let persistence =
        SplitPrediction { val: prediction_scores(&norm, &val_w, &persistence_norm(&norm, val_w.len()), &yva), test: prediction_scores(&norm, &test_w, &persistence_norm(&norm, test_w.len()), &yte) };
    let mut models_out = Vec::new();
    let mut test_latents = BTreeMap::new();
    let td = TARGET_DIM;
    for spec in &specs {
        let label = spec.label();
        let slug = sweep::slug(spec);
        overall.set_message(label.clone());
        let model_err = |e: candle_core::Error| ReproduceError::Model { model: label.clone(), message: e.to_string() };
        let model_seed = derive_seed(cfg.seed, &slug);
        let (model, varmap) = models::build(spec, model_seed).map_err(model_err)?;
        let epochs = bar(&multi, cfg.train.max_epochs as u64, "{prefix:>10} [{bar:30}] {pos}/{len} {msg}");
        epochs.set_prefix("epochs");
        let report =
            train::train(&model, &varmap, Data { x: &xtr, y: &ytr, input_dim: dim, target_dim: td }, Data { x: &xva, y: &yva, input_dim: dim, target_dim: td }, &cfg.train, model_seed, &epochs)
                .map_err(model_err)?;
        epochs.finish_and_clear();
        multi.remove(&epochs);
        checkpoint::save(
            &args.out.join("models").join(&slug),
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
        let mut latent = None;
        if let (Some((ltr, ld)), Some((lva, _)), Some((lte, _))) = (latent_of(&xtr)?, latent_of(&xva)?, latent_of(&xte)?) {
            let f = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
            let (ltr, lva, lte) = (f(ltr), f(lva), f(lte));
            classification = classify_all(&label, ld, (&ltr, &lva, &lte), (&train_w, &val_w, &test_w), &params)?;
            latent = Some(ld);
            test_latents.insert(slug.clone(), (lte, ld));
        }
        let pred_of = |x: &[f32]| map_rows(x, dim, |t| model.predict(t)).map_err(model_err);
        let prediction = match (pred_of(&xva)?, pred_of(&xte)?) {
            (Some((pva, _)), Some((pte, _))) => Some(SplitPrediction { val: prediction_scores(&norm, &val_w, &pva, &yva), test: prediction_scores(&norm, &test_w, &pte, &yte) }),
            _ => None,
        };
        let codebook_usage = match &model {
            models::Model::VqVae(m) => {
                let t = candle_core::Tensor::from_slice(&xte, (test_w.len(), dim), &candle_core::Device::Cpu).map_err(model_err)?;
                Some(m.usage(&t).map_err(model_err)?)
            }
            _ => None,
        };
        models_out.push(ModelResult {
            family: sweep::family(spec).to_string(),
            label: label.clone(),
            slug,
            spec: spec.clone(),
            latent,
            train: TrainSummary::from(&report),
            classification,
            prediction,
            codebook_usage,
        });
        overall.inc(1);
    }
    overall.finish_with_message("done");
    let outcome = Outcome { data: summary, baseline, persistence, models: models_out, test_latents, test_cutting: test_w.cutting.clone() };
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
