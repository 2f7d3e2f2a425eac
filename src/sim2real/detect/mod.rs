//! `cutbench detect`: cutting detection learned from the simulator's ground-truth contact,
//! scored against the contact the fixture's F/T sensor measured on real LVL cuts.
//!
//! Every detector is causal: its output at a row uses that row and earlier rows only
//! ([`causal`]). Detectors:
//!
//! * `flag` — the dataset's heuristic cutting flag itself (not causal: its threshold is the
//!   cut's own mean);
//! * `force` — the blade force estimated causally from the joint torques above a threshold
//!   fitted to the simulator's ground truth (the physics detector);
//! * `force_ft` — the same with the threshold fitted to the F/T contact of the fine-tuning cuts;
//! * `svm_raw_syn` — an SVM on the normalised raw window, trained on synthetic windows with
//!   ground-truth contact (zero-shot on real cuts);
//! * `svm_raw_syn_ft` — the same SVM trained on the synthetic windows plus a fraction of the
//!   real LVL training cuts labelled by their F/T contact (fine-tuned);
//! * `svm_latent_syn` — an SVM on the latent of a VAE (the paper's MLP, reconstruction decoder)
//!   trained on synthetic windows, labels from the ground truth;
//! * `svm_latent_syn_ft` — the same latent SVM trained on the synthetic windows plus the
//!   fine-tuning cuts' F/T contact;
//! * `svm_raw_flag` — an SVM on the raw window trained on real windows labelled by the
//!   heuristic flag (the paper's setting).
//!
//! Real cuts of odd repetitions train (and fine-tune), even repetitions are the test cuts
//! (or every cut of `--test DIR`). Scores: against the F/T contact on the LVL test cuts
//! (precision, recall, F1, onset delays, [`score`]), the same per thickness, and against the
//! heuristic flag on every test cut. Output: `OUT/labels/cut_C_R.csv` (the F/T labels, [`labels`]),
//! `OUT/predictions/cut_C_R.csv` (the detector chosen on held-in validation cuts) and
//! `OUT/predictions/<detector>/cut_C_R.csv` (`time_s,contact_probability,contact`),
//! `OUT/results.{json,md}` and `OUT/detect_cut.png`.

pub mod causal;
pub mod labels;
pub mod score;

use crate::dataset::{Cut, Dataset, DatasetError, Normalizer, Windows};
use crate::eval::svm::{self, SvmModel, SvmParams};
use crate::models::train::TrainConfig;
use crate::models::vae::VaeConfig;
use crate::models::{map_rows, Decoder, Model, ModelSpec};
use crate::plot::{self, Panel, Trace};
use crate::seed::{derive_seed, rng};
use crate::sim2real::blade_force::{self, estimator::BladeForceEstimator, ForceError};
use labels::FtLabels;
use rand::seq::SliceRandom;
use score::Score;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Why detection failed.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// A root could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The force estimate or the F/T files failed.
    #[error(transparent)]
    Force(#[from] ForceError),
    /// A root does not hold what detection needs.
    #[error("{path}: {problem}")]
    Data {
        /// The root or file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A model failed to train.
    #[error("{0}")]
    Train(String),
    /// The VAE failed to train.
    #[error(transparent)]
    Vae(#[from] crate::sim2real::error::Sim2RealError),
    /// Writing the output failed.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
}

/// What to run.
#[derive(Clone, Debug)]
pub struct DetectArgs {
    /// Synthetic root (every cut with a `contact.csv`).
    pub synthetic: PathBuf,
    /// Real root: odd repetitions train, even ones test (unless `test`).
    pub real: PathBuf,
    /// A separate real root whose every cut is a test cut.
    pub test: Option<PathBuf>,
    /// Scenario whose identified arm gives the torque model.
    pub scenario: PathBuf,
    /// Rows per window `H`.
    pub history_steps: usize,
    /// Fraction of the real LVL training cuts with F/T labels used to fine-tune.
    pub fine_tune_fraction: f64,
    /// Largest number of windows an SVM is trained on (a seeded subsample).
    pub max_svm_rows: usize,
    /// VAE training.
    pub train: TrainConfig,
    /// Seed.
    pub seed: u64,
    /// Draw progress.
    pub progress: bool,
}

impl DetectArgs {
    /// Defaults for the roots given.
    pub fn new(synthetic: PathBuf, real: PathBuf, scenario: PathBuf) -> DetectArgs {
        DetectArgs {
            synthetic,
            real,
            test: None,
            scenario,
            history_steps: 5,
            fine_tune_fraction: 0.3,
            max_svm_rows: 4000,
            train: TrainConfig { max_epochs: 60, patience: 10, ..TrainConfig::default() },
            seed: 0,
            progress: false,
        }
    }
}

/// One detector's scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorResult {
    /// Name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// Against the F/T contact on the LVL test cuts.
    pub vs_ft: Score,
    /// Against the F/T contact on the validation cuts (real LVL training cuts not used to
    /// fine-tune), which chooses the default detector.
    pub vs_ft_validation: Score,
    /// Against the heuristic flag on every test cut.
    pub vs_flag: Score,
    /// F1 against the F/T contact minus the flag's, paired over the same LVL test cuts.
    pub minus_flag: score::PairedDelta,
    /// Against the F/T contact on the LVL test cuts of each thickness (where a detector misses).
    #[serde(default)]
    pub vs_ft_by_thickness: Vec<ThicknessScore>,
}

/// A detector's scores on the test cuts of one thickness.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThicknessScore {
    /// Thickness label (0 = 3/16 in … 4 = 7/16 in).
    pub thickness_label: usize,
    /// The scores.
    pub score: Score,
}

/// The whole run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectReport {
    /// Synthetic root.
    pub synthetic: PathBuf,
    /// Real root.
    pub real: PathBuf,
    /// Test root (the real root's even repetitions when None).
    pub test: Option<PathBuf>,
    /// Window length.
    pub history_steps: usize,
    /// Synthetic cuts and windows trained on.
    pub synthetic_cuts: usize,
    /// Real cuts used to fine-tune (F/T labelled LVL training cuts).
    pub fine_tune_cuts: Vec<String>,
    /// Real LVL training cuts with F/T labels not used to fine-tune (validation).
    pub validation_cuts: Vec<String>,
    /// Test cuts, and the LVL test cuts with F/T labels.
    pub test_cuts: usize,
    /// LVL test cuts scored against the F/T.
    pub test_ft_cuts: Vec<String>,
    /// Alignment of every F/T log (training and test).
    pub alignments: Vec<FtLabels>,
    /// Threshold of the `force` detector, N (unscaled estimate).
    pub force_threshold_n: f64,
    /// Per detector.
    pub detectors: Vec<DetectorResult>,
    /// The detector whose predictions are `OUT/predictions/cut_C_R.csv` (best validation F1).
    pub default_detector: String,
}

/// A trained detector.
enum Trained {
    Flag,
    Force { threshold_n: f64, sigma_nm: [f64; 6] },
    Svm { norm: Box<Normalizer>, model: Box<SvmModel>, vae: Option<std::rc::Rc<Model>> },
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// The SVM's inputs for windows `w`: normalised raw windows, or their VAE latents.
fn features(norm: &Normalizer, vae: Option<&Model>, w: &Windows) -> Result<(Vec<f64>, usize), DetectError> {
    let x = norm.inputs(w);
    match vae {
        None => Ok((x.into_iter().map(f64::from).collect(), w.input_dim())),
        Some(m) => {
            let (l, d) = map_rows(&x, w.input_dim(), |t| m.latent(t)).map_err(|e| DetectError::Train(e.to_string()))?.ok_or_else(|| DetectError::Train("the model has no latent".into()))?;
            Ok((l.into_iter().map(f64::from).collect(), d))
        }
    }
}

impl Trained {
    /// `(probability, decision)` per row of each cut.
    fn predict(&self, est: &BladeForceEstimator, cuts: &[&Cut], h: usize) -> Result<Vec<(Vec<f64>, Vec<bool>)>, DetectError> {
        match self {
            Trained::Flag => Ok(cuts.iter().map(|c| (c.cutting.iter().map(|&f| f as u8 as f64).collect(), c.cutting.clone())).collect()),
            Trained::Force { threshold_n, sigma_nm } => Ok(cuts
                .iter()
                .map(|c| {
                    let f = causal::force_n(est, c, sigma_nm);
                    (f.iter().map(|v| sigmoid(v - threshold_n)).collect(), f.iter().map(|v| *v > *threshold_n).collect())
                })
                .collect()),
            Trained::Svm { norm, model, vae } => {
                let mut out = Vec::new();
                for c in cuts {
                    let w = causal::windows(&[*c], &[vec![false; c.len()]], h);
                    let (x, _) = features(norm, vae.as_deref(), &w)?;
                    let d = model.decision_function_binary(&x).unwrap_or_else(|| {
                        // One class only: a constant decision.
                        let k = model.classes().first().copied().unwrap_or(0);
                        vec![if k == 1 { 1.0 } else { -1.0 }; c.len()]
                    });
                    out.push((d.iter().map(|v| sigmoid(*v)).collect(), d.iter().map(|v| *v > 0.0).collect()));
                }
                Ok(out)
            }
        }
    }
}

fn subsample(n: usize, max: usize, seed: u64, tag: &str) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if n > max {
        idx.shuffle(&mut rng(seed, tag));
        idx.truncate(max);
        idx.sort_unstable();
    }
    idx
}

fn fit_svm(w: &Windows, vae: Option<std::rc::Rc<Model>>, max_rows: usize, seed: u64, tag: &str) -> Result<Trained, DetectError> {
    let w = w.subset(&subsample(w.len(), max_rows, seed, tag));
    let norm = Normalizer::fit(&w).ok_or_else(|| DetectError::Train(format!("{tag}: no training windows")))?;
    let (x, d) = features(&norm, vae.as_deref(), &w)?;
    let y: Vec<usize> = w.cutting.iter().map(|&c| c as usize).collect();
    let model = svm::fit(&x, d, &y, &SvmParams::default()).map_err(|e| DetectError::Train(format!("{tag}: {e}")))?;
    Ok(Trained::Svm { norm: Box::new(norm), model: Box::new(model), vae })
}

/// The ground-truth contact of every cut of a synthetic root (`contact.csv`).
fn synthetic_truth(ds: &Dataset) -> Result<Vec<Vec<bool>>, DetectError> {
    Ok(crate::dataset::layout::synthetic_contact(ds)?.iter().map(|rows| rows.iter().map(|r| r.contact).collect()).collect())
}

/// Threshold on the causal force estimate with the best F1 on the synthetic ground truth.
fn fit_force_threshold(est: &BladeForceEstimator, cuts: &[&Cut], truth: &[Vec<bool>], sigma: &[f64; 6]) -> f64 {
    let forces: Vec<Vec<f64>> = cuts.iter().map(|c| causal::force_n(est, c, sigma)).collect();
    let mut best = (f64::NEG_INFINITY, 2.5);
    for k in 5..=100 {
        let thr = k as f64 * 0.1;
        let mut c = score::Counts::default();
        for (f, t) in forces.iter().zip(truth) {
            c.add(t, &f.iter().map(|v| *v > thr).collect::<Vec<_>>());
        }
        if c.f1() > best.0 {
            best = (c.f1(), thr);
        }
    }
    best.1
}

/// A finished run: the report and what [`write`] needs.
pub struct DetectRun {
    /// The report.
    pub report: DetectReport,
    /// Per detector, `(probability, decision)` per row of each test cut (in `test_idx` order).
    pub predictions: BTreeMap<String, Vec<(Vec<f64>, Vec<bool>)>>,
    /// The real root.
    pub real: Dataset,
    /// The test root (the real root when no `--test`).
    pub test_root: Dataset,
    /// Indices of the test cuts in `test_root`.
    pub test_idx: Vec<usize>,
    /// F/T labels of the real root's cuts.
    pub real_labels: Vec<FtLabels>,
    /// F/T labels of the test root's cuts.
    pub test_labels: Vec<FtLabels>,
    /// Unscaled joint-torque force estimate per test cut (for the figure).
    pub test_force_n: Vec<Vec<f64>>,
}

/// Runs the benchmark.
pub fn run(args: &DetectArgs) -> Result<DetectRun, DetectError> {
    let (est, _) = blade_force::estimator_for(&args.scenario)?;
    let syn = crate::dataset::load_root_as(&args.synthetic, crate::dataset::Role::Synthetic)?;
    let truth = synthetic_truth(&syn)?;
    let real = crate::dataset::load_root(&args.real)?;
    let test_root = match &args.test {
        Some(t) => crate::dataset::load_root_as(t, crate::dataset::Role::Test)?,
        None => real.clone(),
    };
    let h = args.history_steps.max(1);
    // Real training and test cuts.
    let train_idx: Vec<usize> = (0..real.cuts.len()).filter(|&i| args.test.is_some() || real.cuts[i].repetition % 2 == 1).collect();
    let test_idx: Vec<usize> = (0..test_root.cuts.len()).filter(|&i| args.test.is_some() || test_root.cuts[i].repetition % 2 == 0).collect();
    if train_idx.is_empty() || test_idx.is_empty() {
        return Err(DetectError::Data { path: args.real.clone(), problem: "no real training (odd repetitions) or test (even repetitions) cuts".into() });
    }
    let pb = indicatif::ProgressBar::with_draw_target(None, crate::progress::target(args.progress));
    pb.enable_steady_tick(std::time::Duration::from_millis(200));
    pb.set_message("aligning the F/T logs");
    let real_labels = labels::ft_labels(&est, &real)?;
    let test_labels = if args.test.is_some() { labels::ft_labels(&est, &test_root)? } else { real_labels.clone() };
    let labelled_train: Vec<&FtLabels> = real_labels.iter().filter(|l| l.used && train_idx.contains(&l.index)).collect();
    // Fine-tuning cuts: a seeded fraction of the labelled training cuts of each specimen.
    let mut by_spec: BTreeMap<u32, Vec<&FtLabels>> = BTreeMap::new();
    for l in &labelled_train {
        by_spec.entry(real.cuts[l.index].specimen).or_default().push(l);
    }
    let (mut fine, mut val) = (Vec::new(), Vec::new());
    for (spec, mut v) in by_spec {
        v.shuffle(&mut rng(args.seed, &format!("detect/fine-tune/{spec}")));
        let k = ((args.fine_tune_fraction * v.len() as f64).ceil() as usize).min(v.len());
        let (a, b) = v.split_at(k);
        fine.extend(a.iter().copied());
        val.extend(b.iter().copied());
    }
    fine.sort_by_key(|l| l.index);
    val.sort_by_key(|l| l.index);
    // Training windows.
    let syn_cuts: Vec<&Cut> = syn.cuts.iter().collect();
    let syn_w = causal::windows(&syn_cuts, &truth, h);
    let sigma = blade_force::estimator::residual_sigma(&syn.cuts.iter().map(|c| est.residuals(c)).collect::<Vec<_>>());
    pb.set_message("force threshold");
    let mut trained: Vec<(&str, String, Trained)> = vec![("flag", "the dataset's heuristic cutting flag (not causal)".into(), Trained::Flag)];
    let threshold = fit_force_threshold(&est, &syn_cuts, &truth, &sigma);
    trained.push(("force", format!("causal joint-torque blade force > {threshold:.1} N (threshold fitted on the synthetic ground truth)"), Trained::Force { threshold_n: threshold, sigma_nm: sigma }));
    let fine_cuts: Vec<&Cut> = fine.iter().map(|l| &real.cuts[l.index]).collect();
    if !fine_cuts.is_empty() {
        let t = fit_force_threshold(&est, &fine_cuts, &fine.iter().map(|l| l.contact.clone()).collect::<Vec<_>>(), &sigma);
        trained.push((
            "force_ft",
            format!("causal joint-torque blade force > {t:.1} N (threshold fitted on the F/T contact of the fine-tuning cuts)"),
            Trained::Force { threshold_n: t, sigma_nm: sigma },
        ));
    }
    pb.set_message("SVM on synthetic windows");
    trained.push(("svm_raw_syn", "SVM on the raw window, synthetic ground truth (zero-shot)".into(), fit_svm(&syn_w, None, args.max_svm_rows, args.seed, "detect/svm_raw_syn")?));
    let fine_w = causal::windows(&fine_cuts, &fine.iter().map(|l| l.contact.clone()).collect::<Vec<_>>(), h);
    let mut mixed = syn_w.subset(&subsample(syn_w.len(), args.max_svm_rows.saturating_sub(fine_w.len()).max(1), args.seed, "detect/svm_raw_syn_ft/syn"));
    mixed.append(fine_w);
    trained.push((
        "svm_raw_syn_ft",
        format!("SVM on the raw window, synthetic ground truth + F/T contact of {} real LVL training cuts (fine-tuned)", fine.len()),
        fit_svm(&mixed, None, usize::MAX, args.seed, "detect/svm_raw_syn_ft")?,
    ));
    pb.set_message("VAE on synthetic windows");
    let vae = {
        let spec = ModelSpec::Vae(VaeConfig { input_dim: syn_w.input_dim(), decoder: Decoder::Reconstruction, ..VaeConfig::default() });
        let norm = Normalizer::fit(&syn_w).ok_or_else(|| DetectError::Train("no synthetic windows".into()))?;
        // Every tenth synthetic cut validates (every tenth window when there are fewer than ten cuts).
        let is_val = |i: usize| if syn.cuts.len() >= 10 { syn_w.cut[i] % 10 == 9 } else { i % 10 == 9 };
        let val_idx: Vec<usize> = (0..syn_w.len()).filter(|&i| is_val(i)).collect();
        let tr_idx: Vec<usize> = (0..syn_w.len()).filter(|&i| !is_val(i)).collect();
        let (m, _) = crate::sim2real::curves::train_from_scratch(&spec, &norm, &syn_w.subset(&tr_idx), &syn_w.subset(&val_idx), &args.train, derive_seed(args.seed, "detect/vae"))?;
        std::rc::Rc::new(m)
    };
    trained.push((
        "svm_latent_syn",
        "SVM on the latent of a VAE trained on synthetic windows, synthetic ground truth".into(),
        fit_svm(&syn_w, Some(vae.clone()), args.max_svm_rows, args.seed, "detect/svm_latent_syn")?,
    ));
    trained.push((
        "svm_latent_syn_ft",
        format!("SVM on the same latent, synthetic ground truth + F/T contact of {} real LVL training cuts (fine-tuned)", fine.len()),
        fit_svm(&mixed, Some(vae), usize::MAX, args.seed, "detect/svm_latent_syn_ft")?,
    ));
    pb.set_message("SVM on real windows with the flag");
    let real_train: Vec<&Cut> = train_idx.iter().map(|&i| &real.cuts[i]).collect();
    let flag_w = causal::windows(&real_train, &real_train.iter().map(|c| c.cutting.clone()).collect::<Vec<_>>(), h);
    trained.push((
        "svm_raw_flag",
        "SVM on the raw window, real training cuts labelled by the heuristic flag (the paper's setting)".into(),
        fit_svm(&flag_w, None, args.max_svm_rows, args.seed, "detect/svm_raw_flag")?,
    ));
    // Scoring.
    pb.set_message("scoring");
    let test_cuts: Vec<&Cut> = test_idx.iter().map(|&i| &test_root.cuts[i]).collect();
    let test_ft: Vec<(usize, &FtLabels)> = test_idx.iter().enumerate().filter_map(|(k, &i)| test_labels.iter().find(|l| l.used && l.index == i).map(|l| (k, l))).collect();
    if test_ft.is_empty() {
        let root = args.test.as_ref().unwrap_or(&args.real);
        return Err(DetectError::Data {
            path: root.join("ft_sensor_data"),
            problem: "no test cut has an aligned F/T log with contact (expected ft_sensor_data/cut_C/cut_C_R.csv for the LVL test cuts): there is no measured contact to score against".into(),
        });
    }
    let val_cuts: Vec<&Cut> = val.iter().map(|l| &real.cuts[l.index]).collect();
    let mut results = Vec::new();
    let mut predictions = BTreeMap::new();
    for (name, description, det) in &trained {
        let pred = det.predict(&est, &test_cuts, h)?;
        let on_ft_of = |thickness: Option<usize>| {
            let cuts: Vec<_> = test_ft
                .iter()
                .filter(|(k, _)| thickness.is_none_or(|t| test_cuts[*k].thickness == t))
                .map(|(k, l)| (test_cuts[*k].time_s.as_slice(), l.contact.as_slice(), pred[*k].1.as_slice()))
                .collect();
            score::score(&cuts)
        };
        let vs_ft = on_ft_of(None);
        let thicknesses: std::collections::BTreeSet<usize> = test_ft.iter().map(|(k, _)| test_cuts[*k].thickness).collect();
        let vs_ft_by_thickness = thicknesses.into_iter().map(|t| ThicknessScore { thickness_label: t, score: on_ft_of(Some(t)) }).collect();
        let vs_flag = score::score(&test_cuts.iter().zip(&pred).map(|(c, p)| (c.time_s.as_slice(), c.cutting.as_slice(), p.1.as_slice())).collect::<Vec<_>>());
        let vp = det.predict(&est, &val_cuts, h)?;
        let vs_ft_validation = score::score(&val.iter().zip(&val_cuts).zip(&vp).map(|((l, c), p)| (c.time_s.as_slice(), l.contact.as_slice(), p.1.as_slice())).collect::<Vec<_>>());
        results.push(DetectorResult { name: name.to_string(), description: description.clone(), vs_ft, vs_ft_validation, vs_flag, minus_flag: score::PairedDelta::default(), vs_ft_by_thickness });
        predictions.insert(name.to_string(), pred);
    }
    // Each detector against the dataset's flag on the same F/T-labelled test cuts.
    let on_ft = |name: &str| -> Vec<(&[bool], &[bool])> { test_ft.iter().map(|(k, l)| (l.contact.as_slice(), predictions[name][*k].1.as_slice())).collect() };
    if predictions.contains_key("flag") {
        for r in &mut results {
            r.minus_flag = score::paired_f1_delta(&on_ft(&r.name), &on_ft("flag"));
        }
    }
    pb.finish_and_clear();
    let default_detector = results
        .iter()
        .filter(|r| r.name != "flag")
        .max_by(|a, b| a.vs_ft_validation.f1.total_cmp(&b.vs_ft_validation.f1).then(b.name.cmp(&a.name)))
        .map(|r| r.name.clone())
        .unwrap_or_else(|| "svm_raw_syn_ft".into());
    let mut alignments = real_labels.clone();
    if args.test.is_some() {
        alignments.extend(test_labels.iter().cloned());
    }
    let report = DetectReport {
        synthetic: args.synthetic.clone(),
        real: args.real.clone(),
        test: args.test.clone(),
        history_steps: h,
        synthetic_cuts: syn.cuts.len(),
        fine_tune_cuts: fine.iter().map(|l| l.cut.clone()).collect(),
        validation_cuts: val.iter().map(|l| l.cut.clone()).collect(),
        test_cuts: test_cuts.len(),
        test_ft_cuts: test_ft.iter().map(|(_, l)| l.cut.clone()).collect(),
        alignments,
        force_threshold_n: threshold,
        detectors: results,
        default_detector,
    };
    let (forces, _) = blade_force::estimate_root(&est, &test_root);
    let test_force_n = test_idx.iter().map(|&i| forces[i].magnitude_n()).collect();
    Ok(DetectRun { report, predictions, real, test_root, test_idx, real_labels, test_labels, test_force_n })
}

/// The report as Markdown.
pub fn markdown(r: &DetectReport) -> String {
    let mut s = String::from("# Cutting detection against measured contact\n\n");
    let _ = writeln!(
        s,
        "Synthetic: `{}` ({} cuts, ground-truth contact); real: `{}`; test: {} ({} cuts, {} LVL cuts with F/T labels). Window H = {} rows, causal. Fine-tuned on the F/T contact of {} real LVL training cuts; {} further ones choose the default detector.\n",
        r.synthetic.display(),
        r.synthetic_cuts,
        r.real.display(),
        r.test.as_ref().map_or("the real root's even repetitions".to_string(), |t| format!("`{}`", t.display())),
        r.test_cuts,
        r.test_ft_cuts.len(),
        r.history_steps,
        r.fine_tune_cuts.len(),
        r.validation_cuts.len()
    );
    let _ = writeln!(
        s,
        "| detector | vs F/T contact (LVL test): P / R / F1 [95 % CI over cuts] | F1 − flag's [95 % CI, paired] | onset delay median, mean \\|·\\| (s) | events missed | vs flag (all test cuts): F1 | validation F1 vs F/T |\n|---|---|---|---|---|---|---|"
    );
    for d in &r.detectors {
        let f = &d.vs_ft;
        let _ = writeln!(
            s,
            "| `{}`{} | {:.3} / {:.3} / **{:.3}** [{:.3}, {:.3}] | {:+.3} [{:+.3}, {:+.3}]{} | {:+.2}, {:.2} | {} / {} | {:.3} | {:.3} |",
            d.name,
            if d.name == r.default_detector { " (default)" } else { "" },
            f.precision,
            f.recall,
            f.f1,
            f.f1_ci95.lo,
            f.f1_ci95.hi,
            d.minus_flag.delta,
            d.minus_flag.ci95.lo,
            d.minus_flag.ci95.hi,
            if d.minus_flag.ci95.excludes_zero() { " *" } else { "" },
            f.onset_delay_median_s,
            f.onset_delay_mean_abs_s,
            f.missed_events,
            f.events,
            d.vs_flag.f1,
            d.vs_ft_validation.f1
        );
    }
    let _ = writeln!(s);
    for d in &r.detectors {
        let _ = writeln!(s, "- `{}`: {}", d.name, d.description);
    }
    // By thickness: where the misses are.
    let labels: Vec<usize> = r.detectors.first().map(|d| d.vs_ft_by_thickness.iter().map(|t| t.thickness_label).collect()).unwrap_or_default();
    if !labels.is_empty() {
        let _ = writeln!(s, "\nBy thickness, against the F/T contact (LVL test cuts): P / R / F1 (cuts).\n");
        let head: Vec<String> = labels.iter().map(|&t| crate::dataset::labels::THICKNESS_NAMES.get(t).copied().unwrap_or("?").to_string()).collect();
        let _ = writeln!(s, "| detector | {} |\n|---|{}", head.join(" | "), "---|".repeat(head.len()));
        for d in &r.detectors {
            let cells: Vec<String> = d.vs_ft_by_thickness.iter().map(|t| format!("{:.2} / {:.2} / {:.2} ({})", t.score.precision, t.score.recall, t.score.f1, t.score.cuts)).collect();
            let _ = writeln!(s, "| `{}` | {} |", d.name, cells.join(" | "));
        }
    }
    let bad: Vec<String> = r.alignments.iter().filter(|a| !a.used).map(|a| format!("{} (NCC {:.2})", a.cut, a.ncc)).collect();
    let _ = writeln!(
        s,
        "\nF/T labels: {} logs aligned (median NCC {:.2}); not used (NCC < {}): {}.",
        r.alignments.iter().filter(|a| a.used).count(),
        {
            let mut v: Vec<f64> = r.alignments.iter().map(|a| a.ncc).collect();
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        },
        blade_force::align::MIN_NCC,
        if bad.is_empty() { "none".into() } else { bad.join(", ") }
    );
    s
}

fn predictions_csv(cut: &Cut, p: &(Vec<f64>, Vec<bool>)) -> String {
    let mut s = String::from("time_s,contact_probability,contact\n");
    for ((t, pr), c) in cut.time_s.iter().zip(&p.0).zip(&p.1) {
        let _ = writeln!(s, "{t},{pr:.4},{}", *c as u8);
    }
    s
}

/// Writes labels, predictions, results and the figure.
pub fn write(out: &Path, run: &DetectRun) -> Result<Vec<PathBuf>, DetectError> {
    let r = &run.report;
    let mut written = Vec::new();
    let mut put = |p: PathBuf, text: &str| -> Result<(), DetectError> {
        if let Some(d) = p.parent() {
            crate::io::create_dir_all(d)?;
        }
        crate::io::write_file(&p, text.as_bytes())?;
        written.push(p);
        Ok(())
    };
    let mut label_sets = vec![(&run.real, &run.real_labels)];
    if r.test.is_some() {
        label_sets.push((&run.test_root, &run.test_labels));
    }
    for (root, labels) in label_sets {
        for l in labels.iter().filter(|l| l.used) {
            put(out.join("labels").join(format!("{}.csv", l.cut)), &labels::csv(&root.cuts[l.index].time_s, l))?;
        }
    }
    for (name, preds) in &run.predictions {
        for (&i, p) in run.test_idx.iter().zip(preds) {
            let c = &run.test_root.cuts[i];
            put(out.join("predictions").join(name).join(format!("{}.csv", c.name())), &predictions_csv(c, p))?;
            if *name == r.default_detector {
                put(out.join("predictions").join(format!("{}.csv", c.name())), &predictions_csv(c, p))?;
            }
        }
    }
    put(out.join("results.json"), &serde_json::to_string_pretty(r).expect("serialisable"))?;
    put(out.join("results.md"), &markdown(r))?;
    // Figure: the LVL test cut with the median alignment quality.
    let mut cands: Vec<(usize, &FtLabels)> = run.test_idx.iter().enumerate().filter_map(|(k, &i)| run.test_labels.iter().find(|l| l.used && l.index == i).map(|l| (k, l))).collect();
    cands.sort_by(|a, b| a.1.ncc.total_cmp(&b.1.ncc).then(a.1.cut.cmp(&b.1.cut)));
    if let Some((k, l)) = cands.get(cands.len() / 2) {
        let c = &run.test_root.cuts[run.test_idx[*k]];
        let tr = |name: &str, v: Vec<f64>| Trace { name: name.into(), t_s: c.time_s.clone(), values: v };
        let det_traces: Vec<Trace> =
            r.detectors.iter().enumerate().filter_map(|(j, d)| run.predictions.get(&d.name).map(|p| tr(&d.name, p[*k].1.iter().map(|&b| b as u8 as f64 * 0.8 + 1.1 * j as f64).collect()))).collect();
        let panels = vec![
            Panel {
                title: "blade force".into(),
                y_label: "|F| [N]".into(),
                traces: vec![tr("fixture F/T (aligned)", l.ft_force_n.clone()), tr("joint-torque estimate (unscaled)", run.test_force_n[*k].clone())],
            },
            Panel {
                title: "labels".into(),
                y_label: "contact".into(),
                traces: vec![tr("F/T contact", l.contact.iter().map(|&b| b as u8 as f64).collect()), tr("heuristic flag", c.cutting.iter().map(|&b| b as u8 as f64 * 0.9 + 0.05).collect())],
            },
            Panel { title: "causal detectors, one band each in table order (high = contact)".into(), y_label: "detector".into(), traces: det_traces },
        ];
        let p = out.join("detect_cut.png");
        plot::time_series_grid(&p, &format!("{} (held out): measured contact and each detector", c.name()), &panels, 3, &[])?;
        written.push(p);
    }
    Ok(written)
}
