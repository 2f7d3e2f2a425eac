//! `cutbench sim2real`: how much synthetic data helps on real data. For each model (VAE and
//! VQ-VAE with the "both" decoder; the LSTM for prediction) and seed, three regimes are trained
//! at fractions of the real training cuts (whole cuts, stratified by specimen, seeded; each
//! fraction's cuts contain the smaller fractions' cuts):
//!
//! * `real_only` — trained on the real fraction (normalised with its own statistics);
//! * `synthetic_only` — trained on the synthetic root only (zero-shot encoder); the SVM is fitted
//!   on the real fraction's latents (on the synthetic latents at fraction 0);
//! * `pretrained` — the synthetic model fine-tuned on the real fraction. **Normalisation:** the
//!   synthetic training statistics, kept through fine-tuning, so the pretrained weights see
//!   inputs on the scale they were trained on.
//!
//! Everything is scored on the real test cuts (by-cut split of the real root, or `--test DIR`):
//! cutting (binary F1), material and thickness (macro F1) from an RBF SVM on the latent, and
//! prediction RMSE of the next positions and velocities in units of the real training split's
//! target std (so regimes with different normalisers are comparable). Labels on both sides are
//! the dataset's heuristic flag.

use crate::dataset::{self, Dataset, Fractions, Normalizer, Protocol, Task, WindowConfig, Windows, TARGET_DIM};
use crate::eval::classify::headline;
use crate::eval::metrics::f1_scores;
use crate::eval::svm::{fit, SvmParams};
use crate::eval::uncertainty::Estimate;
use crate::models::train::{train, Data, TrainConfig};
use crate::models::{build, map_rows, Decoder, LstmConfig, Model, ModelSpec, VaeConfig, VqVaeConfig};
use crate::seed::{self, derive_seed};
use crate::sim2real::error::Sim2RealError;
use crate::sim2real::intervals::{cell, delta_cell, metric_estimate, paired_metric_estimate, TestSet};
use candle_nn::VarMap;
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The built-in experiment (`scenarios/sim2real.toml`).
pub const DEFAULT: &str = include_str!("../../scenarios/sim2real.toml");
/// The built-in quick experiment (`scenarios/sim2real_quick.toml`).
pub const QUICK: &str = include_str!("../../scenarios/sim2real_quick.toml");

/// A sim-to-real experiment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sim2RealConfig {
    /// Name.
    pub name: String,
    /// Seeds (fraction sampling, initialisation, training); mean ± std is over them.
    pub seeds: Vec<u64>,
    /// Fractions of the real training cuts, in 0..=1.
    pub fractions: Vec<f64>,
    /// Window settings.
    #[serde(default)]
    pub window: WindowConfig,
    /// Training from scratch (real-only and synthetic).
    pub train: TrainConfig,
    /// Fine-tuning of the pretrained models.
    pub fine_tune: TrainConfig,
    /// VAE latent size.
    pub vae_latent_dim: usize,
    /// VAE KL weight.
    pub vae_beta: f64,
    /// VQ-VAE `[D, K, M]`.
    pub vqvae_code: [usize; 3],
    /// Also run the LSTM prediction baseline.
    pub lstm: bool,
}

impl Sim2RealConfig {
    /// Parses and validates TOML; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, crate::data_file::DataFileError> {
        let c: Self = crate::data_file::parse_toml(text, path)?;
        let bad = |f: &str, p: String| Err(crate::data_file::DataFileError::invalid(path, f, p));
        if c.seeds.is_empty() {
            return bad("seeds", "empty: expected at least one seed".into());
        }
        if let Some(f) = c.fractions.iter().find(|f| !(0.0..=1.0).contains(*f)) {
            return bad("fractions", format!("{f} is outside 0..=1"));
        }
        if c.fractions.is_empty() {
            return bad("fractions", "empty".into());
        }
        if let Some((i, f)) = c.fractions.iter().enumerate().find(|&(i, f)| c.fractions[..i].iter().any(|g| g == f)) {
            return bad("fractions", format!("{f} is listed twice (entry {}): each fraction once", i + 1));
        }
        if c.vae_latent_dim == 0 || c.vqvae_code.contains(&0) {
            return bad("vae_latent_dim / vqvae_code", "sizes must be >= 1".into());
        }
        if c.train.max_epochs == 0 || c.fine_tune.max_epochs == 0 {
            return bad("train.max_epochs / fine_tune.max_epochs", "must be >= 1".into());
        }
        Ok(c)
    }
}

/// The windows of whole training cuts making up `fraction` of each specimen's training cuts
/// (at least one cut per specimen when `fraction > 0`), chosen by a seeded shuffle per
/// specimen; larger fractions contain the smaller ones' cuts.
pub fn fraction_windows(w: &Windows, train: &[usize], fraction: f64, seed_value: u64) -> Vec<usize> {
    if fraction <= 0.0 {
        return Vec::new();
    }
    let mut cuts: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for &i in train {
        let v = cuts.entry(w.specimen[i]).or_default();
        if !v.contains(&w.cut[i]) {
            v.push(w.cut[i]);
        }
    }
    let mut chosen = Vec::new();
    for (spec, mut c) in cuts {
        c.sort_unstable();
        c.shuffle(&mut seed::rng(seed_value, &format!("fraction/{spec}")));
        let k = ((c.len() as f64 * fraction).round() as usize).clamp(1, c.len());
        chosen.extend_from_slice(&c[..k]);
    }
    let mut idx: Vec<usize> = train.iter().copied().filter(|&i| chosen.contains(&w.cut[i])).collect();
    idx.sort_unstable();
    idx
}

/// Scores of one trained model on the real test windows.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Headline F1 per task (latent models only).
    pub f1: BTreeMap<String, f64>,
    /// Prediction RMSE in units of the real training target std.
    pub rmse: Option<f64>,
    /// Predicted class of every test window, per task (for intervals over cuts).
    #[serde(skip)]
    pub test_pred: BTreeMap<String, Vec<usize>>,
    /// Squared prediction error of every test window, summed over the 12 outputs (real
    /// target-std units).
    #[serde(skip)]
    pub test_sq: Vec<f64>,
}

/// The real side of a sim-to-real experiment: windows of the real root, its by-cut split (or
/// `--test DIR` as the test set), and the normaliser whose target std scales the RMSE.
pub struct RealBench {
    /// Windows of the real root.
    pub windows: Windows,
    /// Indices of the training windows in `windows`.
    pub train: Vec<usize>,
    /// Validation windows (early stopping).
    pub val: Windows,
    /// Test windows.
    pub test: Windows,
    /// Fitted on the real training split; scales the prediction RMSE.
    pub eval_norm: Normalizer,
}

impl RealBench {
    /// Loads `real` (and `test`, if given) and splits it by cut.
    pub fn load(real: &Path, test: Option<&Path>, window: &WindowConfig) -> Result<RealBench, Sim2RealError> {
        let data = dataset::load_root(real)?;
        let windows = dataset::make_windows(&data, window);
        let (train, val, test) = match test {
            Some(t) => {
                let s = dataset::split(&windows, Protocol::ByCut, Fractions { val: 0.1, test: 0.0 }, 0);
                let td: Dataset = dataset::load_root_as(t, dataset::Role::Test)?;
                (s.train, windows.subset(&s.val), dataset::make_windows(&td, window))
            }
            None => {
                let s = dataset::split(&windows, Protocol::ByCut, Fractions::default(), 0);
                (s.train, windows.subset(&s.val), windows.subset(&s.test))
            }
        };
        if train.is_empty() || val.is_empty() || test.is_empty() {
            return Err(Sim2RealError::data(real, "the by-cut split left an empty real train, validation or test set (too few cuts per specimen)"));
        }
        let eval_norm = Normalizer::fit(&windows.subset(&train)).expect("non-empty");
        Ok(RealBench { windows, train, val, test, eval_norm })
    }

    /// The training windows of `fraction` of each specimen's training cuts (see [`fraction_windows`]).
    pub fn fraction(&self, fraction: f64, seed_value: u64) -> Windows {
        self.windows.subset(&fraction_windows(&self.windows, &self.train, fraction, seed_value))
    }
}

/// The synthetic side: a root split by cut 90/10 into training and validation windows, and the
/// normaliser fitted on its training windows.
pub struct SyntheticBench {
    /// Training windows.
    pub train: Windows,
    /// Validation windows.
    pub val: Windows,
    /// Fitted on `train`; normalises pretraining and fine-tuning.
    pub norm: Normalizer,
}

impl SyntheticBench {
    /// Loads and splits a synthetic root.
    pub fn load(root: &Path, window: &WindowConfig) -> Result<SyntheticBench, Sim2RealError> {
        let data = dataset::load_root_as(root, dataset::Role::Synthetic)?;
        Self::from_windows(&dataset::make_windows(&data, window), root)
    }

    /// Splits the windows `w` of the root `root` (named in errors).
    pub fn from_windows(w: &Windows, root: &Path) -> Result<SyntheticBench, Sim2RealError> {
        let s = dataset::split(w, Protocol::ByCut, Fractions { val: 0.1, test: 0.0 }, 0);
        let (train, val) = (w.subset(&s.train), w.subset(&s.val));
        if train.is_empty() || val.is_empty() {
            return Err(Sim2RealError::data(root, "a synthetic root needs at least three cuts per specimen for a training and a validation split"));
        }
        let norm = Normalizer::fit(&train).expect("non-empty");
        Ok(SyntheticBench { train, val, norm })
    }
}

/// Scores `model` (inputs normalised by `norm`) on the real test windows; the SVM is fitted on
/// the latents of `svm_train`.
pub fn score(model: &Model, norm: &Normalizer, svm_train: &Windows, bench: &RealBench) -> Result<Scores, Sim2RealError> {
    let test = &bench.test;
    let dim = test.input_dim();
    let xte = norm.inputs(test);
    let mut s = Scores::default();
    if let (Some((lte, ld)), Some((ltr, _))) = (map_rows(&xte, dim, |t| model.latent(t))?, map_rows(&norm.inputs(svm_train), dim, |t| model.latent(t))?) {
        let (ltr, lte): (Vec<f64>, Vec<f64>) = (ltr.into_iter().map(f64::from).collect(), lte.into_iter().map(f64::from).collect());
        for task in Task::ALL {
            let y = svm_train.labels(task);
            let pred = match fit(&ltr, ld, &y, &SvmParams::default()) {
                Ok(m) => m.predict(&lte),
                // One class only in the SVM's training labels (e.g. a tiny fraction): predict it.
                Err(_) => vec![y.first().copied().unwrap_or(0); test.len()],
            };
            s.f1.insert(task.name().into(), headline(task, &f1_scores(&test.labels(task), &pred, task.n_classes())));
            s.test_pred.insert(task.name().into(), pred);
        }
    }
    if let Some((pred, _)) = map_rows(&xte, dim, |t| model.predict(t))? {
        let phys = norm.predictions_to_physical(test, &pred);
        s.test_sq = phys
            .chunks_exact(TARGET_DIM)
            .zip(test.next.chunks_exact(TARGET_DIM))
            .map(|(p, row)| (0..TARGET_DIM).map(|k| ((p[k] - row[k]) / bench.eval_norm.target_std[k]).powi(2)).sum::<f64>())
            .collect();
        s.rmse = Some((s.test_sq.iter().sum::<f64>() / (test.len() * TARGET_DIM).max(1) as f64).sqrt());
    }
    Ok(s)
}

fn data<'a>(x: &'a [f32], y: &'a [f32], dim: usize) -> Data<'a> {
    Data { x, y, input_dim: dim, target_dim: TARGET_DIM }
}

fn copy_weights(from: &VarMap, to: &VarMap) -> candle_core::Result<()> {
    let src = from.data().lock().expect("varmap lock");
    let dst = to.data().lock().expect("varmap lock");
    for (k, v) in dst.iter() {
        if let Some(s) = src.get(k) {
            v.set(&s.as_tensor().copy()?)?;
        }
    }
    Ok(())
}

/// Trains `spec` from scratch on `train` (validation `val`, both normalised by `norm`).
pub fn train_from_scratch(spec: &ModelSpec, norm: &Normalizer, train_w: &Windows, val: &Windows, cfg: &TrainConfig, model_seed: u64) -> Result<(Model, VarMap), Sim2RealError> {
    let dim = train_w.input_dim();
    let (m, vm) = build(spec, model_seed)?;
    let (x, y, vx, vy) = (norm.inputs(train_w), norm.targets(train_w), norm.inputs(val), norm.targets(val));
    train(&m, &vm, data(&x, &y, dim), data(&vx, &vy, dim), cfg, model_seed, &ProgressBar::hidden())?;
    Ok((m, vm))
}

/// Pretrains `spec` on the synthetic bench.
pub fn pretrain(spec: &ModelSpec, syn: &SyntheticBench, cfg: &TrainConfig, model_seed: u64) -> Result<(Model, VarMap), Sim2RealError> {
    train_from_scratch(spec, &syn.norm, &syn.train, &syn.val, cfg, model_seed)
}

/// A copy of the pretrained weights `pretrained`, fine-tuned on `rf` (validation `rval`), both
/// normalised by the synthetic statistics `syn_norm`.
pub fn fine_tune(spec: &ModelSpec, pretrained: &VarMap, syn_norm: &Normalizer, rf: &Windows, rval: &Windows, cfg: &TrainConfig, model_seed: u64) -> Result<Model, Sim2RealError> {
    let dim = rf.input_dim();
    let (m, vm) = build(spec, model_seed)?;
    copy_weights(pretrained, &vm)?;
    if let Model::VqVae(v) = &m {
        v.reset_ema()?;
    }
    let (x, y, vx, vy) = (syn_norm.inputs(rf), syn_norm.targets(rf), syn_norm.inputs(rval), syn_norm.targets(rval));
    train(&m, &vm, data(&x, &y, dim), data(&vx, &vy, dim), cfg, derive_seed(model_seed, "fine-tune"), &ProgressBar::hidden())?;
    Ok(m)
}

/// The VAE with the "both" decoder of an experiment.
pub fn vae_spec(input_dim: usize, latent_dim: usize, beta: f64) -> ModelSpec {
    ModelSpec::Vae(VaeConfig { input_dim, latent_dim, beta, decoder: Decoder::Both, ..VaeConfig::default() })
}

/// What to run.
#[derive(Clone, Debug)]
pub struct Sim2RealArgs {
    /// Synthetic root.
    pub synthetic: PathBuf,
    /// Real root.
    pub real: PathBuf,
    /// Optional separate real test root.
    pub test: Option<PathBuf>,
    /// The experiment.
    pub config: Sim2RealConfig,
    /// Progress bar.
    pub progress: bool,
}

/// Every model's scores, `runs[model][regime][fraction]` = one [`Scores`] per seed, and the
/// real test windows they were scored on.
#[derive(Clone, Debug, Default)]
pub struct Raw {
    /// Scores per model, regime and fraction, one per seed (in seed order).
    pub runs: BTreeMap<String, BTreeMap<String, BTreeMap<String, Vec<Scores>>>>,
    /// The real test cuts and labels.
    pub test: TestSet,
}

/// The metrics of a run: the three tasks' F1 and the prediction RMSE.
pub const METRICS: [&str; 4] = ["cutting", "material", "thickness", "prediction"];

/// A progress bar counting trainings (hidden unless `show`).
pub fn trainings_bar(what: &str, total: u64, show: bool) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(total), crate::progress::target(show));
    pb.set_style(ProgressStyle::with_template(&format!("{what} [{{bar:30}}] {{pos}}/{{len}} trainings ({{elapsed}}, eta {{eta}}) {{msg}}")).unwrap_or_else(|_| ProgressStyle::default_bar()));
    pb
}

/// One model and seed: pretrained on the synthetic root, then per fraction the real-only and
/// the fine-tuned model; returns `(regime, fraction, scores)`. The real-only models run beside
/// the pretraining and the fine-tunings beside each other (rayon), so a short job's core is not
/// left idle while a long one finishes; each training depends only on its own seeds, so the
/// results are the same for any thread count.
fn run_job(
    cfg: &Sim2RealConfig,
    bench: &RealBench,
    syn: &SyntheticBench,
    name: &str,
    spec: &ModelSpec,
    seed_value: u64,
    pb: &ProgressBar,
) -> Result<Vec<(&'static str, String, Scores)>, Sim2RealError> {
    let model_seed = derive_seed(seed_value, &format!("sim2real/{name}"));
    let fractions: Vec<(String, Windows)> = cfg.fractions.iter().filter(|&&f| f > 0.0).map(|&f| (format!("{f}"), bench.fraction(f, seed_value))).collect();
    let (pretrained, real_only) = rayon::join(
        || -> Result<_, Sim2RealError> {
            let r = pretrain(spec, syn, &cfg.train, model_seed)?;
            pb.inc(1);
            Ok(r)
        },
        || -> Result<Vec<(&'static str, String, Scores)>, Sim2RealError> {
            // Real only, normalised with the fraction's own statistics.
            fractions
                .par_iter()
                .map(|(key, rf)| {
                    let norm_f = Normalizer::fit(rf).expect("non-empty");
                    let (m_r, _) = train_from_scratch(spec, &norm_f, rf, &bench.val, &cfg.train, model_seed)?;
                    pb.inc(1);
                    Ok(("real_only", key.clone(), score(&m_r, &norm_f, rf, bench)?))
                })
                .collect()
        },
    );
    let (m_syn, vm_syn) = pretrained?;
    let mut out = real_only?;
    if cfg.fractions.iter().any(|&f| f <= 0.0) {
        let zero_shot = score(&m_syn, &syn.norm, &syn.train, bench)?;
        let key = format!("{}", cfg.fractions.iter().copied().find(|&f| f <= 0.0).unwrap_or(0.0));
        out.push(("synthetic_only", key.clone(), zero_shot.clone()));
        out.push(("pretrained", key, zero_shot));
    }
    // Per fraction: the synthetic encoder with an SVM fitted on the fraction's latents, and the
    // synthetic model fine-tuned on the fraction with the synthetic statistics.
    let tuned: Vec<Vec<(&'static str, String, Scores)>> = fractions
        .par_iter()
        .map(|(key, rf)| {
            let zero_shot = score(&m_syn, &syn.norm, rf, bench)?;
            let m_p = fine_tune(spec, &vm_syn, &syn.norm, rf, &bench.val, &cfg.fine_tune, model_seed)?;
            pb.inc(1);
            Ok(vec![("synthetic_only", key.clone(), zero_shot), ("pretrained", key.clone(), score(&m_p, &syn.norm, rf, bench)?)])
        })
        .collect::<Result<_, Sim2RealError>>()?;
    out.extend(tuned.into_iter().flatten());
    Ok(out)
}

/// Runs the experiment; returns the raw per-seed values.
pub fn run(args: &Sim2RealArgs) -> Result<Raw, Sim2RealError> {
    let cfg = &args.config;
    let bench = RealBench::load(&args.real, args.test.as_deref(), &cfg.window)?;
    let syn = SyntheticBench::load(&args.synthetic, &cfg.window)?;
    let dim = bench.windows.input_dim();
    let h = cfg.window.history_steps;
    let mut specs = vec![
        ("vae", vae_spec(dim, cfg.vae_latent_dim, cfg.vae_beta)),
        (
            "vqvae",
            ModelSpec::VqVae(VqVaeConfig {
                input_dim: dim,
                code_dim: cfg.vqvae_code[0],
                n_codes: cfg.vqvae_code[1],
                codes_per_window: cfg.vqvae_code[2],
                decoder: Decoder::Both,
                ..VqVaeConfig::default()
            }),
        ),
    ];
    if cfg.lstm {
        specs.push(("lstm", ModelSpec::Lstm(LstmConfig { history_steps: h, ..LstmConfig::default() })));
    }
    let nonzero = cfg.fractions.iter().filter(|&&f| f > 0.0).count();
    let pb = trainings_bar("sim2real", (specs.len() * cfg.seeds.len() * (1 + 2 * nonzero)) as u64, args.progress);
    // Every (model, seed) runs as its own job, in parallel; a job depends only on its own seeds,
    // so the results are the same for any thread count. The LSTM's, the longest, start first.
    let jobs: Vec<(&str, &ModelSpec, u64)> = specs.iter().rev().flat_map(|(name, spec)| cfg.seeds.iter().map(move |&s| (*name, spec, s))).collect();
    let done: Vec<Vec<(&'static str, String, Scores)>> = jobs.par_iter().map(|&(name, spec, seed_value)| run_job(cfg, &bench, &syn, name, spec, seed_value, &pb)).collect::<Result<_, _>>()?;
    let mut raw = Raw { test: TestSet::of(&bench.test), ..Raw::default() };
    for ((name, _, _), scores) in jobs.iter().zip(done) {
        for (regime, key, s) in scores {
            raw.runs.entry(name.to_string()).or_default().entry(regime.into()).or_default().entry(key).or_default().push(s);
        }
    }
    pb.finish_and_clear();
    Ok(raw)
}

/// Mean and std over seeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Sample std (0 for one seed).
    pub std: f64,
}

impl MeanStd {
    /// Mean and sample std of `v`, as every other ± in the reports
    /// ([`crate::eval::uncertainty::mean_std`]).
    pub fn of(v: &[f64]) -> MeanStd {
        let (mean, std) = crate::eval::uncertainty::mean_std(v);
        MeanStd { mean, std }
    }
}

/// `model → metric → regime → fraction → estimate` (mean and std over seeds, 95 % interval
/// over the real test cuts); metrics a model does not have are left out.
pub type Summary = BTreeMap<String, BTreeMap<String, BTreeMap<String, BTreeMap<String, Estimate>>>>;

/// The [`Summary`] of `raw`.
pub fn summarise(raw: &Raw) -> Summary {
    let mut out: Summary = BTreeMap::new();
    for (model, regimes) in &raw.runs {
        for metric in METRICS {
            for (regime, fractions) in regimes {
                for (f, scores) in fractions {
                    if let Some(e) = metric_estimate(&raw.test, metric, scores) {
                        out.entry(model.clone()).or_default().entry(metric.into()).or_default().entry(regime.clone()).or_default().insert(f.clone(), e);
                    }
                }
            }
        }
    }
    out
}

/// The paired differences reported: `(name, regime a, regime b)` for a − b.
pub const DIFFERENCES: [(&str, &str, &str); 2] = [("pretrained_minus_real_only", "pretrained", "real_only"), ("synthetic_only_minus_real_only", "synthetic_only", "real_only")];

/// `model → metric → difference → fraction → estimate` of the [`DIFFERENCES`], paired by seed
/// and resampled cut.
pub fn differences(raw: &Raw) -> Summary {
    let mut out: Summary = BTreeMap::new();
    for (model, regimes) in &raw.runs {
        for metric in METRICS {
            for (name, a, b) in DIFFERENCES {
                let (Some(ra), Some(rb)) = (regimes.get(a), regimes.get(b)) else { continue };
                for (f, sa) in ra {
                    if let Some(e) = rb.get(f).and_then(|sb| paired_metric_estimate(&raw.test, metric, sa, sb)) {
                        out.entry(model.clone()).or_default().entry(metric.into()).or_default().entry(name.into()).or_default().insert(f.clone(), e);
                    }
                }
            }
        }
    }
    out
}

/// Writes `results.json` (`curves.<task>.<regime>[<fraction>]`: the VAE for the
/// classification tasks, the LSTM — or the VAE without it — for prediction; `by_model` for
/// every model), `results.md` and `curves_<model>.png` into `out`.
pub fn write(out: &Path, args: &Sim2RealArgs, raw: &Raw) -> Result<(), Sim2RealError> {
    use crate::plot::{line_chart_grid, LineChart, Series};
    crate::io::create_dir_all(out)?;
    let by_model = summarise(raw);
    let diffs = differences(raw);
    let mut curves = serde_json::Map::new();
    for task in ["cutting", "material", "thickness"] {
        if let Some(t) = by_model.get("vae").and_then(|m| m.get(task)) {
            curves.insert(task.into(), serde_json::to_value(t).expect("serialisable"));
        }
    }
    let pred_model = if by_model.contains_key("lstm") { "lstm" } else { "vae" };
    if let Some(t) = by_model.get(pred_model).and_then(|m| m.get("prediction")) {
        curves.insert("prediction".into(), serde_json::to_value(t).expect("serialisable"));
    }
    let test_cuts = {
        let mut c = raw.test.cut.clone();
        c.sort_unstable();
        c.dedup();
        c.len()
    };
    let json = serde_json::json!({
        "experiment": args.config,
        "synthetic": args.synthetic.display().to_string(),
        "real": args.real.display().to_string(),
        "test_root": args.test.as_ref().map(|p| p.display().to_string()),
        "metrics": "cutting: binary F1; material, thickness: macro F1 (SVM on the latent, real test cuts); prediction: RMSE of next positions and velocities in units of the real training split's target std",
        "uncertainty": "mean and sample std over the seeds; ci95: 95 % percentile bootstrap over whole real test cuts (1000 replicates), each replicate averaging the seeds' scores on the resampled cuts; differences are paired by seed and resampled cut, significant when ci95 excludes 0",
        "test_cuts": test_cuts,
        "prediction_model": pred_model,
        "curves": curves,
        "by_model": by_model,
        "differences": diffs,
    });
    let write = |name: &str, bytes: &[u8]| crate::io::write_file(&out.join(name), bytes);
    write("results.json", serde_json::to_string_pretty(&json).expect("serialisable").as_bytes())?;
    let mut md = format!("# sim2real — `{}`\n\nMean ± std over seeds {:?} [95 % bootstrap interval over the real test cuts]; fractions of the real training cuts (whole cuts, stratified by specimen). Cutting: binary F1; material, thickness: macro F1; prediction: RMSE in real target-std units (lower is better). Δ rows: paired differences, `*` = the interval excludes 0.\n", args.config.name, args.config.seeds);
    let regimes = ["real_only", "synthetic_only", "pretrained"];
    for (model, tasks) in &by_model {
        md.push_str(&format!(
            "\n## {model}\n\n| task | regime | {} |\n|---|---|{}\n",
            args.config.fractions.iter().map(|f| format!("{f}")).collect::<Vec<_>>().join(" | "),
            "---|".repeat(args.config.fractions.len())
        ));
        for (task, r) in tasks {
            for regime in regimes {
                let cells: Vec<String> = args.config.fractions.iter().map(|f| r.get(regime).and_then(|x| x.get(&format!("{f}"))).map(cell).unwrap_or_else(|| "—".into())).collect();
                md.push_str(&format!("| {task} | {regime} | {} |\n", cells.join(" | ")));
            }
            for (name, _, _) in DIFFERENCES {
                let d = diffs.get(model).and_then(|m| m.get(task)).and_then(|m| m.get(name));
                let cells: Vec<String> = args.config.fractions.iter().map(|f| d.and_then(|x| x.get(&format!("{f}"))).map(delta_cell).unwrap_or_else(|| "—".into())).collect();
                md.push_str(&format!("| {task} | Δ {} | {} |\n", name.replace("_minus_", " − ").replace('_', " "), cells.join(" | ")));
            }
        }
        let charts: Vec<LineChart> = tasks
            .iter()
            .map(|(task, r)| LineChart {
                title: task.clone(),
                x_label: "fraction of real training cuts".into(),
                y_label: if task == "prediction" { "RMSE (real std units)".into() } else { "test F1".into() },
                series: regimes
                    .iter()
                    .filter_map(|reg| {
                        r.get(*reg).map(|x| Series {
                            name: reg.to_string(),
                            points: x.iter().filter_map(|(f, m)| f.parse::<f64>().ok().map(|f| (f, m.mean))).collect(),
                            errors: x.iter().filter_map(|(f, m)| f.parse::<f64>().ok().map(|f| (f, m.ci95.lo, m.ci95.hi))).collect(),
                        })
                    })
                    .collect(),
                log_y: false,
                y_range: None,
            })
            .collect();
        line_chart_grid(&out.join(format!("curves_{model}.png")), &format!("{model}: real data vs synthetic pretraining"), &charts, charts.len().min(4))?;
    }
    Ok(write("results.md", md.as_bytes())?)
}
