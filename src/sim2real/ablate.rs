//! `cutbench ablate`: what the latent space encodes of each unobserved parameter family, and
//! what each family's randomisation is worth for real-data inference after pretraining.
//!
//! For every ablation scenario (a scenario whose `randomize` names the family varied alone):
//!
//! * **(i) probe** — generate the scenario, train the VAE ("both" decoder) on it, and regress
//!   each of the family's sampled parameters (log10 for log-normal ones) from the latent mean
//!   with a ridge regression (a linear probe; penalty chosen by an inner split over whole cuts),
//!   2-fold cross-fitted over whole cuts ([`probe_folds`]): out-of-sample R². Two peers measured on the same windows: the same probe on
//!   the raw normalised window (what is there to find), and the specimen mean of the other fold
//!   (what the material and thickness alone explain). Contact families (`contact_*`, `removal`,
//!   `vibration`) are probed on the flagged (cutting) windows only, the others on all windows.
//! * **(ii) value** — generate the base scenario (every family randomised) and the base with this
//!   family fixed at its centres, pretrain a VAE on each, fine-tune on the same fraction of the
//!   real training cuts, and score on the real test cuts; ΔF1 = F1(without) − F1(base), paired by
//!   seed. A negative ΔF1 means the family's randomisation helps on real data.
//!
//! The datasets go to `OUT/data/<label>` (re-running resumes them); results to
//! `OUT/results.json`, `OUT/results.md`, `OUT/r2.png` and `OUT/delta_f1.png`.

use super::curves::{fine_tune, pretrain, score, train_from_scratch, trainings_bar, vae_spec, MeanStd, RealBench, Scores, SyntheticBench, METRICS};
use super::intervals::{cell, delta_cell, metric_estimate, paired_metric_estimate, TestSet};
use crate::data_file::{self, DataFileError};
use crate::dataset::{self, Normalizer, WindowConfig, Windows};
use crate::eval::uncertainty::Estimate;
use crate::models::map_rows;
use crate::models::train::TrainConfig;
use crate::seed::derive_seed;
use crate::sim::generate::{generate_plan, GenerateArgs, Manifest, Plan};
use crate::sim::scenario::{family_values, EpisodeParams, SpecimenSelection};
use crate::sim2real::error::Sim2RealError;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Families whose parameters act only while the blade is in the wood: probed on flagged windows.
pub const CONTACT_FAMILIES: [&str; 4] = ["contact_stiffness", "contact_damping", "removal", "vibration"];

/// An ablation experiment file (`scenarios/ablate.toml`). Paths are relative to its folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AblateConfig {
    /// Name.
    pub name: String,
    /// The reference scenario, every family of the ablations randomised.
    pub base: PathBuf,
    /// Families to ablate one at a time: each ablation is the base scenario with that family
    /// alone randomised (named `ablation_<family>`), no copied scenario file needed.
    #[serde(default)]
    pub families: Vec<String>,
    /// Further ablation scenarios: each one's `randomize` lists the family (or families)
    /// varied alone.
    #[serde(default)]
    pub scenarios: Vec<PathBuf>,
    /// Overrides the specimen selection of every generated dataset.
    #[serde(default)]
    pub specimens: Option<SpecimenSelection>,
    /// Overrides the repetitions of every generated dataset.
    #[serde(default)]
    pub repetitions: Option<u32>,
    /// Seeds of fraction sampling, initialisation and training (mean ± std over them).
    pub seeds: Vec<u64>,
    /// Fraction of the real training cuts used for fine-tuning (whole cuts, stratified).
    pub fraction: f64,
    /// Window settings.
    #[serde(default)]
    pub window: WindowConfig,
    /// Training from scratch (pretraining, probe models, the real-only reference).
    pub train: TrainConfig,
    /// Fine-tuning.
    pub fine_tune: TrainConfig,
    /// VAE latent size.
    pub vae_latent_dim: usize,
    /// VAE KL weight.
    pub vae_beta: f64,
}

impl AblateConfig {
    /// Reads and validates an experiment file; its paths are resolved against its folder.
    pub fn from_file(path: &Path) -> Result<AblateConfig, DataFileError> {
        let mut c: AblateConfig = data_file::parse_toml(&data_file::read(path)?, path)?;
        let bad = |f: &str, p: String| Err(DataFileError::invalid(path, f, p));
        if c.seeds.is_empty() {
            return bad("seeds", "empty: expected at least one seed".into());
        }
        if !(c.fraction > 0.0 && c.fraction <= 1.0) {
            return bad("fraction", format!("{} is outside (0, 1]", c.fraction));
        }
        if c.scenarios.is_empty() && c.families.is_empty() {
            return bad("families", "empty (and no scenarios): expected at least one family to ablate".into());
        }
        if let Some(f) = c.families.iter().find(|f| !crate::sim::scenario::FAMILIES.contains(&f.as_str())) {
            return bad("families", format!("`{f}` is not a parameter family; expected one of {}", crate::sim::scenario::FAMILIES.join(", ")));
        }
        if c.vae_latent_dim == 0 || c.train.max_epochs == 0 || c.fine_tune.max_epochs == 0 {
            return bad("vae_latent_dim / train.max_epochs / fine_tune.max_epochs", "must be >= 1".into());
        }
        if c.repetitions.is_some_and(|r| r < 3) {
            return bad("repetitions", "must be >= 3 (training, validation and two probe folds need whole cuts)".into());
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        c.base = dir.join(&c.base);
        for s in &mut c.scenarios {
            *s = dir.join(&*s);
        }
        Ok(c)
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct AblateArgs {
    /// The experiment (paths resolved).
    pub config: AblateConfig,
    /// Real root.
    pub real: PathBuf,
    /// Optional separate real test root.
    pub test: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Generator threads (default: all cores).
    pub threads: Option<usize>,
    /// Progress bars.
    pub progress: bool,
}

/// One generated dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetInfo {
    /// Folder under `OUT/data`.
    pub label: String,
    /// Scenario name recorded in its manifest.
    pub scenario: String,
    /// Randomised families.
    pub randomize: Vec<String>,
    /// Episodes.
    pub episodes: usize,
}

/// The probe of one parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Probe {
    /// Family (as named in the ablation scenario).
    pub family: String,
    /// Parameter with its unit.
    pub parameter: String,
    /// Regressed as log10.
    pub log10: bool,
    /// Windows probed.
    pub windows: usize,
    /// R² from the VAE latent, one per seed.
    pub latent: Vec<f64>,
    /// R² from the raw normalised window.
    pub raw_window: f64,
    /// R² of the other fold's specimen mean.
    pub specimen_only: f64,
}

/// Everything measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AblateResults {
    /// Generated datasets, base first.
    pub datasets: Vec<DatasetInfo>,
    /// One entry per (family, parameter); parameters that did not vary are left out.
    pub probes: Vec<Probe>,
    /// Scores of the base scenario's pretrained, fine-tuned VAE, one per seed.
    pub base: Vec<Scores>,
    /// The same for a VAE trained on the real fraction only (reference).
    pub real_only: Vec<Scores>,
    /// `family → scores per seed` without that family's randomisation.
    pub without: BTreeMap<String, Vec<Scores>>,
    /// The real test cuts and labels the scores were measured on.
    #[serde(skip)]
    pub test: TestSet,
}

/// Ridge penalties tried (relative to the number of fitting rows; features standardised).
pub const RIDGE_LAMBDAS: [f64; 8] = [1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0];

fn mean_sd(x: &[f64], d: usize, rows: &[usize], j: usize) -> (f64, f64) {
    let m = rows.len() as f64;
    let mean = rows.iter().map(|&i| x[i * d + j]).sum::<f64>() / m;
    (mean, (rows.iter().map(|&i| (x[i * d + j] - mean).powi(2)).sum::<f64>() / m).sqrt())
}

/// Fits a ridge regression on rows `fit` and predicts rows `at`. A feature that (nearly) does
/// not vary on the fitting rows — std below 1e-3 of its std over `fit` and `at` together — is
/// left out: standardised by a tiny std it would explode on the predicted rows.
fn ridge_predict(x: &[f64], d: usize, y: &[f64], fit: &[usize], at: &[usize], lambda: f64) -> Option<Vec<f64>> {
    let m = fit.len() as f64;
    let both: Vec<usize> = fit.iter().chain(at).copied().collect();
    let stats: Vec<(f64, f64)> = (0..d).map(|j| mean_sd(x, d, fit, j)).collect();
    let mean: Vec<f64> = stats.iter().map(|s| s.0).collect();
    // 0 marks a left-out feature.
    let inv_sd: Vec<f64> = (0..d).map(|j| if stats[j].1 > 1e-12 && stats[j].1 >= 1e-3 * mean_sd(x, d, &both, j).1 { 1.0 / stats[j].1 } else { 0.0 }).collect();
    let ym = fit.iter().map(|&i| y[i]).sum::<f64>() / m;
    let z = |i: usize, j: usize| (x[i * d + j] - mean[j]) * inv_sd[j];
    let a = DMatrix::from_fn(fit.len(), d, |r, j| z(fit[r], j));
    let b = DVector::from_iterator(fit.len(), fit.iter().map(|&i| y[i] - ym));
    let gram = a.transpose() * &a + DMatrix::identity(d, d) * (lambda * m);
    let w = gram.cholesky()?.solve(&(a.transpose() * b));
    Some(at.iter().map(|&i| ym + (0..d).map(|j| z(i, j) * w[j]).sum::<f64>()).collect())
}

/// Splits `rows` into two halves of whole groups (alternating over the sorted group ids).
fn halves(rows: &[usize], group: &[u32]) -> (Vec<usize>, Vec<usize>) {
    let mut ids: Vec<u32> = rows.iter().map(|&i| group[i]).collect();
    ids.sort_unstable();
    ids.dedup();
    rows.iter().partition(|&&i| ids.binary_search(&group[i]).map(|k| k % 2 == 0).unwrap_or(false))
}

/// Out-of-sample R² of a ridge regression of `y` on the rows of `x` (`n × d`), cross-fitted over
/// the two folds of `fold`. On each fitting fold the penalty is chosen from [`RIDGE_LAMBDAS`] by
/// an inner 2-fold split over whole groups (`group`, e.g. the cut), so rows of one cut never
/// both fit and score. `None` when a fold is empty or `y` does not vary.
pub fn ridge_r2(x: &[f64], d: usize, y: &[f64], fold: &[bool], group: &[u32]) -> Option<f64> {
    let n = y.len();
    let mut pred = vec![0.0; n];
    for f in [false, true] {
        let (fit, at): (Vec<usize>, Vec<usize>) = (0..n).partition(|&i| fold[i] == f);
        if fit.is_empty() || at.is_empty() {
            return None;
        }
        let (a, b) = halves(&fit, group);
        let inner = |lambda: f64| -> f64 {
            if a.is_empty() || b.is_empty() {
                return 0.0;
            }
            let mut sse = 0.0;
            for (p, q) in [(&a, &b), (&b, &a)] {
                match ridge_predict(x, d, y, p, q, lambda) {
                    Some(v) => sse += q.iter().zip(v).map(|(&i, v)| (y[i] - v).powi(2)).sum::<f64>(),
                    None => return f64::INFINITY,
                }
            }
            sse
        };
        let lambda = RIDGE_LAMBDAS.iter().copied().map(|l| (l, inner(l))).fold((RIDGE_LAMBDAS[0], f64::INFINITY), |best, c| if c.1 < best.1 { c } else { best }).0;
        for (i, v) in at.iter().zip(ridge_predict(x, d, y, &fit, &at, lambda)?) {
            pred[*i] = v;
        }
    }
    r2(y, &pred)
}

/// Out-of-sample R² of predicting each row by the mean of its group in the other fold (the
/// other fold's overall mean for a group it lacks).
pub fn group_mean_r2(group: &[u32], y: &[f64], fold: &[bool]) -> Option<f64> {
    let n = y.len();
    let mut pred = vec![0.0; n];
    for f in [false, true] {
        let fit: Vec<usize> = (0..n).filter(|&i| fold[i] == f).collect();
        if fit.is_empty() || fit.len() == n {
            return None;
        }
        let overall = fit.iter().map(|&i| y[i]).sum::<f64>() / fit.len() as f64;
        let mut sums: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
        for &i in &fit {
            let e = sums.entry(group[i]).or_default();
            e.0 += y[i];
            e.1 += 1.0;
        }
        for i in (0..n).filter(|&i| fold[i] != f) {
            pred[i] = sums.get(&group[i]).map(|(s, c)| s / c).unwrap_or(overall);
        }
    }
    r2(y, &pred)
}

fn r2(y: &[f64], pred: &[f64]) -> Option<f64> {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let sst: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    if sst <= 1e-12 * y.len() as f64 * mean.abs().max(1.0).powi(2) {
        return None;
    }
    let sse: f64 = y.iter().zip(pred).map(|(v, p)| (v - p).powi(2)).sum();
    Some(1.0 - sse / sst)
}

struct Generated {
    info: DatasetInfo,
    root: PathBuf,
    manifest: Manifest,
}

fn with_overrides(plan: &Plan, cfg: &AblateConfig, name: String, randomize: Vec<String>) -> Result<Plan, Sim2RealError> {
    let mut s = plan.scenario.clone();
    s.name = name;
    s.randomize = randomize;
    if let Some(sel) = &cfg.specimens {
        s.specimens = sel.clone();
    }
    if let Some(r) = cfg.repetitions {
        s.repetitions = r;
    }
    Ok(plan.derive(s)?)
}

fn generate(plan: &Plan, label: &str, args: &AblateArgs) -> Result<Generated, Sim2RealError> {
    let root = args.out.join("data").join(label);
    let g = GenerateArgs { scenario: plan.path.clone(), out: root.clone(), seed: None, threads: args.threads, shard: None, progress: args.progress, force: false };
    if args.progress {
        eprintln!("ablate: generating {label} ({} episodes)", plan.episodes().len());
    }
    let report = generate_plan(plan, &g)?;
    let info = DatasetInfo { label: label.into(), scenario: plan.scenario.name.clone(), randomize: plan.scenario.randomize.clone(), episodes: report.manifest.episodes.len() };
    Ok(Generated { info, root, manifest: report.manifest })
}

/// A generated dataset's windows with each window's episode parameters.
struct Probed {
    windows: Windows,
    params: Vec<EpisodeParams>,
}

fn load_probed(g: &Generated, window: &WindowConfig) -> Result<Probed, Sim2RealError> {
    let data = dataset::load_root(&g.root)?;
    let windows = dataset::make_windows(&data, window);
    let by_cut: BTreeMap<(u32, u32), &EpisodeParams> = g.manifest.episodes.iter().map(|e| ((e.params.specimen, e.params.repetition), &e.params)).collect();
    let mut params = Vec::with_capacity(windows.len());
    for &c in &windows.cut {
        let cut = &data.cuts[c];
        let p = by_cut.get(&(cut.specimen, cut.repetition)).ok_or_else(|| Sim2RealError::data(&g.root, format!("cut_{}_{} is not in manifest.json", cut.specimen, cut.repetition)))?;
        params.push((*p).clone());
    }
    Ok(Probed { windows, params })
}

/// One training job of an ablation: per seed, the real-only model, the base scenario's
/// pretrained-and-fine-tuned model, and per family the model pretrained on the family alone
/// (probed) and the one pretrained without it (fine-tuned and scored).
#[derive(Clone, Copy, Debug)]
enum Job {
    RealOnly,
    Base,
    Alone(usize),
    Without(usize),
}

/// What a [`Job`] returns: test scores, or the model whose latent is probed.
enum Done {
    Scores(Scores),
    Probe(Box<crate::models::Model>),
}

/// Runs the experiment.
pub fn run(args: &AblateArgs) -> Result<AblateResults, Sim2RealError> {
    let cfg = &args.config;
    let base_plan = Plan::load(&cfg.base, None)?;
    let base_families = base_plan.scenario.randomize.clone();
    // Every plan is checked before anything is generated.
    let mut families: Vec<(String, Vec<String>, Plan, Plan)> = Vec::new();
    let mut ablations: Vec<(String, Plan)> = Vec::new();
    for f in &cfg.families {
        let mut s = base_plan.scenario.clone();
        s.name = format!("ablation_{f}");
        s.description = format!("ablation: only the {f} family is randomised; every other parameter is fixed at its centre");
        s.randomize = vec![f.clone()];
        ablations.push((format!("{} (family {f})", cfg.base.display()), base_plan.derive(s)?));
    }
    for path in &cfg.scenarios {
        ablations.push((path.display().to_string(), Plan::load(path, None)?));
    }
    for (path, alone) in &ablations {
        let fams = alone.scenario.randomize.clone();
        if fams.is_empty() {
            return Err(Sim2RealError::data(path, "randomize is empty: an ablation scenario names the family it varies"));
        }
        if let Some(f) = fams.iter().find(|f| !base_families.contains(f)) {
            return Err(Sim2RealError::data(path, format!("the base scenario {} does not randomise `{f}`, so removing it changes nothing", cfg.base.display())));
        }
        let label = fams.join("+");
        let alone_plan = with_overrides(alone, cfg, alone.scenario.name.clone(), fams.clone())?;
        let rest: Vec<String> = base_families.iter().filter(|f| !fams.contains(f)).cloned().collect();
        let without_plan = with_overrides(&base_plan, cfg, format!("{}-without-{label}", base_plan.scenario.name), rest)?;
        families.push((label, fams, alone_plan, without_plan));
    }
    let base_derived = with_overrides(&base_plan, cfg, base_plan.scenario.name.clone(), base_families.clone())?;
    // The real data is checked before anything is generated.
    let bench = RealBench::load(&args.real, args.test.as_deref(), &cfg.window)?;
    let base = generate(&base_derived, "base", args)?;
    let mut results = AblateResults { datasets: vec![base.info.clone()], test: TestSet::of(&bench.test), ..AblateResults::default() };
    let mut generated = Vec::new();
    for (label, fams, alone, without) in &families {
        let a = generate(alone, &format!("alone-{label}"), args)?;
        let w = generate(without, &format!("without-{label}"), args)?;
        results.datasets.push(a.info.clone());
        results.datasets.push(w.info.clone());
        generated.push((label.clone(), fams.clone(), a, w));
    }

    let base_w = dataset::make_windows(&dataset::load_root(&base.root)?, &cfg.window);
    let base_bench = SyntheticBench::from_windows(&base_w, &base.root)?;
    let mut prepared = Vec::new();
    for (label, fams, a, w) in &generated {
        let probed = load_probed(a, &cfg.window)?;
        let probe_bench = SyntheticBench::from_windows(&probed.windows, &a.root)?;
        let ww = dataset::make_windows(&dataset::load_root(&w.root)?, &cfg.window);
        let without_bench = SyntheticBench::from_windows(&ww, &w.root)?;
        prepared.push((label.clone(), fams.clone(), probed, probe_bench, without_bench));
    }
    let dim = bench.windows.input_dim();
    let spec = vae_spec(dim, cfg.vae_latent_dim, cfg.vae_beta);
    let pb = trainings_bar("ablate", (cfg.seeds.len() * (3 + 3 * prepared.len())) as u64, args.progress);
    // Every training of every seed is its own job, run in parallel (rayon); a job depends only
    // on its own seeds, and the results are gathered in (seed, job) order, so they are the same
    // for any thread count.
    let mut jobs: Vec<(u64, Job)> = Vec::new();
    for &seed_value in &cfg.seeds {
        jobs.extend([Job::RealOnly, Job::Base].map(|j| (seed_value, j)));
        jobs.extend((0..prepared.len()).flat_map(|k| [Job::Alone(k), Job::Without(k)]).map(|j| (seed_value, j)));
    }
    // Each seed's real training fraction, drawn once for all its jobs.
    let real_fractions: BTreeMap<u64, Windows> = cfg.seeds.iter().map(|&s| (s, bench.fraction(cfg.fraction, s))).collect();
    let done: Vec<Done> = jobs
        .par_iter()
        .map(|&(seed_value, job)| {
            let model_seed = derive_seed(seed_value, "ablate/vae");
            let rf = &real_fractions[&seed_value];
            let tuned = |syn: &SyntheticBench| -> Result<Done, Sim2RealError> {
                let (_, vm) = pretrain(&spec, syn, &cfg.train, model_seed)?;
                pb.inc(1);
                let m = fine_tune(&spec, &vm, &syn.norm, rf, &bench.val, &cfg.fine_tune, model_seed)?;
                pb.inc(1);
                Ok(Done::Scores(score(&m, &syn.norm, rf, &bench)?))
            };
            match job {
                Job::RealOnly => {
                    let norm_f = Normalizer::fit(rf).ok_or_else(|| Sim2RealError::data(&args.real, "the real training fraction holds no windows"))?;
                    let (m_r, _) = train_from_scratch(&spec, &norm_f, rf, &bench.val, &cfg.train, model_seed)?;
                    pb.inc(1);
                    Ok(Done::Scores(score(&m_r, &norm_f, rf, &bench)?))
                }
                Job::Base => tuned(&base_bench),
                Job::Alone(k) => {
                    let (m_a, _) = pretrain(&spec, &prepared[k].3, &cfg.train, model_seed)?;
                    pb.inc(1);
                    Ok(Done::Probe(Box::new(m_a)))
                }
                Job::Without(k) => tuned(&prepared[k].4),
            }
        })
        .collect::<Result<_, Sim2RealError>>()?;
    // Probe rows, targets and the seed-independent peers, per (family label, parameter).
    let mut probes: BTreeMap<(usize, usize), Probe> = BTreeMap::new();
    for (&(_, job), d) in jobs.iter().zip(done) {
        match (job, d) {
            (Job::RealOnly, Done::Scores(s)) => results.real_only.push(s),
            (Job::Base, Done::Scores(s)) => results.base.push(s),
            (Job::Alone(k), Done::Probe(m)) => {
                let (label, fams, probed, probe_bench, _) = &prepared[k];
                probe_family(k, fams, label, probed, &m, &probe_bench.norm, &mut probes)?;
            }
            (Job::Without(k), Done::Scores(s)) => results.without.entry(prepared[k].0.clone()).or_default().push(s),
            _ => unreachable!("every job returns its own kind of result"),
        }
    }
    pb.finish_and_clear();
    results.probes = probes.into_values().collect();
    Ok(results)
}

/// The two probe folds over whole cuts: per specimen, its cuts shuffled (seeded) and dealt
/// alternately. Not by repetition parity: the start height steps with the repetition (slices),
/// so parity folds would differ systematically in pose and a probe would extrapolate.
pub fn probe_folds(w: &Windows) -> BTreeMap<usize, bool> {
    use rand::seq::SliceRandom;
    let mut by_spec: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (&spec, &cut) in w.specimen.iter().zip(&w.cut) {
        let v = by_spec.entry(spec).or_default();
        if !v.contains(&cut) {
            v.push(cut);
        }
    }
    let mut out = BTreeMap::new();
    for (spec, mut cuts) in by_spec {
        cuts.sort_unstable();
        cuts.shuffle(&mut crate::seed::rng(0, &format!("ablate/fold/{spec}")));
        for (k, c) in cuts.into_iter().enumerate() {
            out.insert(c, k % 2 == 0);
        }
    }
    out
}

/// Probes one family's parameters from `model`'s latent (and, on the first seed, the peers).
#[allow(clippy::too_many_arguments)]
fn probe_family(k: usize, fams: &[String], label: &str, probed: &Probed, model: &crate::models::Model, norm: &Normalizer, probes: &mut BTreeMap<(usize, usize), Probe>) -> Result<(), Sim2RealError> {
    let w = &probed.windows;
    let contact_only = fams.iter().all(|f| CONTACT_FAMILIES.contains(&f.as_str()));
    let rows: Vec<usize> = (0..w.len()).filter(|&i| !contact_only || w.cutting[i]).collect();
    if rows.is_empty() {
        return Ok(());
    }
    let sub = w.subset(&rows);
    let dim = sub.input_dim();
    let x = norm.inputs(&sub);
    let Some((lat, ld)) = map_rows(&x, dim, |t| model.latent(t))? else {
        return Err(Sim2RealError::data(label, "the probe model has no latent"));
    };
    let lat: Vec<f64> = lat.into_iter().map(f64::from).collect();
    let raw: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
    let fold_of = probe_folds(w);
    let fold: Vec<bool> = rows.iter().map(|&i| fold_of[&w.cut[i]]).collect();
    let specimen: Vec<u32> = rows.iter().map(|&i| w.specimen[i]).collect();
    let cut: Vec<u32> = rows.iter().map(|&i| w.cut[i] as u32).collect();
    let mut j = 0;
    for fam in fams {
        for (p_idx, first) in family_values(&probed.params[rows[0]], fam).iter().enumerate() {
            let y: Vec<f64> = rows
                .iter()
                .map(|&i| {
                    let v = family_values(&probed.params[i], fam)[p_idx].value;
                    if first.log_scale {
                        v.max(f64::MIN_POSITIVE).log10()
                    } else {
                        v
                    }
                })
                .collect();
            let key = (k, j);
            j += 1;
            let Some(r_lat) = ridge_r2(&lat, ld, &y, &fold, &cut) else { continue };
            let entry = probes.entry(key).or_insert_with(|| Probe {
                family: label.into(),
                parameter: first.name.into(),
                log10: first.log_scale,
                windows: rows.len(),
                latent: Vec::new(),
                raw_window: ridge_r2(&raw, dim, &y, &fold, &cut).unwrap_or(f64::NAN),
                specimen_only: group_mean_r2(&specimen, &y, &fold).unwrap_or(f64::NAN),
            });
            entry.latent.push(r_lat);
        }
    }
    Ok(())
}

/// `family → metric → estimate` of F1(without) − F1(base) (RMSE difference for `prediction`),
/// paired by seed and by resampled test cut.
pub fn deltas(r: &AblateResults) -> BTreeMap<String, BTreeMap<String, Estimate>> {
    r.without.iter().map(|(fam, runs)| (fam.clone(), METRICS.iter().filter_map(|m| paired_metric_estimate(&r.test, m, runs, &r.base).map(|e| (m.to_string(), e))).collect())).collect()
}

/// `metric → estimate` (mean and std over seeds, interval over test cuts) of one regime's runs.
pub fn summary(r: &AblateResults, runs: &[Scores]) -> BTreeMap<String, Estimate> {
    METRICS.iter().filter_map(|m| metric_estimate(&r.test, m, runs).map(|e| (m.to_string(), e))).collect()
}

/// Writes `results.json`, `results.md`, `r2.png` and `delta_f1.png` into `out`.
pub fn write(out: &Path, args: &AblateArgs, r: &AblateResults) -> Result<(), Sim2RealError> {
    use crate::plot::{bar_chart, BarGroup};
    crate::io::create_dir_all(out)?;
    let summary = |runs: &[Scores]| summary(r, runs);
    let probes: Vec<serde_json::Value> = r
        .probes
        .iter()
        .map(|p| {
            serde_json::json!({
                "family": p.family, "parameter": p.parameter, "log10": p.log10, "windows": p.windows,
                "r2_latent": MeanStd::of(&p.latent), "r2_latent_per_seed": p.latent,
                "r2_raw_window": finite(p.raw_window), "r2_specimen_only": finite(p.specimen_only),
            })
        })
        .collect();
    let json = serde_json::json!({
        "experiment": args.config,
        "real": args.real.display().to_string(),
        "test_root": args.test.as_ref().map(|p| p.display().to_string()),
        "metrics": "cutting: binary F1; material, thickness: macro F1 (SVM on the VAE latent, real test cuts); prediction: RMSE of next positions and velocities in real target-std units. r2: out-of-sample R² of a ridge probe, 2-fold over whole cuts (shuffled per specimen)",
        "datasets": r.datasets,
        "r2": probes,
        "uncertainty": "mean and sample std over the seeds; ci95: 95 % percentile bootstrap over whole real test cuts (1000 replicates); delta: paired by seed and resampled cut, significant when ci95 excludes 0",
        "f1": { "base": summary(&r.base), "real_only": summary(&r.real_only), "without": r.without.iter().map(|(k, m)| (k.clone(), summary(m))).collect::<BTreeMap<_, _>>() },
        "delta": deltas(r),
    });
    let write = |name: &str, bytes: &[u8]| crate::io::write_file(&out.join(name), bytes);
    write("results.json", serde_json::to_string_pretty(&json).expect("serialisable").as_bytes())?;
    write("results.md", markdown(args, r).as_bytes())?;
    let groups: Vec<BarGroup> = r.probes.iter().map(|p| BarGroup { category: p.parameter.clone(), values: vec![MeanStd::of(&p.latent).mean, p.raw_window, p.specimen_only] }).collect();
    if !groups.is_empty() {
        let names = ["VAE latent", "raw window", "specimen only"].map(String::from);
        bar_chart(&out.join("r2.png"), "What the latent encodes: out-of-sample R² of a linear probe", "R²", &names, &groups)?;
    }
    let d = deltas(r);
    let groups: Vec<BarGroup> =
        d.iter().map(|(fam, m)| BarGroup { category: fam.clone(), values: ["cutting", "material", "thickness"].iter().map(|t| m.get(*t).map(|x| x.mean).unwrap_or(f64::NAN)).collect() }).collect();
    if !groups.is_empty() {
        let names = ["cutting", "material", "thickness"].map(String::from);
        bar_chart(&out.join("delta_f1.png"), "Real-data F1 change without each family's randomisation", "ΔF1 (without − base)", &names, &groups)?;
    }
    Ok(())
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn markdown(args: &AblateArgs, r: &AblateResults) -> String {
    let cfg = &args.config;
    let f = |v: f64| if v.is_finite() { format!("{v:.3}") } else { "—".into() };
    let mut md = format!(
        "# ablate — `{}`\n\nSeeds {:?}; fine-tuning on {} of the real training cuts. R²: out-of-sample, linear ridge probe, 2-fold over whole cuts; contact families on flagged windows only.\n\n## (i) What the latent encodes\n\n| family | parameter | windows | R² latent | R² raw window | R² specimen only |\n|---|---|---|---|---|---|\n",
        cfg.name, cfg.seeds, cfg.fraction
    );
    for p in &r.probes {
        let m = MeanStd::of(&p.latent);
        let name = if p.log10 { format!("log10 {}", p.parameter) } else { p.parameter.clone() };
        md.push_str(&format!("| {} | {} | {} | {:.3} ± {:.3} | {} | {} |\n", p.family, name, p.windows, m.mean, m.std, f(p.raw_window), f(p.specimen_only)));
    }
    md.push_str("\n## (ii) Real-data scores after pretraining\n\nMean ± std over seeds [95 % bootstrap interval over the real test cuts]. Δ = without − base, paired by seed and resampled cut; `*` = the interval excludes 0 (negative F1 Δ: the family's randomisation helps; for prediction RMSE, positive Δ: it helps).\n\n| pretraining data | ");
    md.push_str(&METRICS.join(" | "));
    md.push_str(" |\n|---|---|---|---|---|\n");
    let row = |name: &str, runs: &[Scores]| {
        let s = summary(r, runs);
        let cells: Vec<String> = METRICS.iter().map(|k| s.get(*k).map(cell).unwrap_or_else(|| "—".into())).collect();
        format!("| {name} | {} |\n", cells.join(" | "))
    };
    md.push_str(&row("real only (no pretraining)", &r.real_only));
    md.push_str(&row("base (all families randomised)", &r.base));
    let d = deltas(r);
    for (fam, m) in &r.without {
        md.push_str(&row(&format!("without {fam}"), m));
        let cells: Vec<String> = METRICS.iter().map(|k| d.get(fam).and_then(|x| x.get(*k)).map(delta_cell).unwrap_or_else(|| "—".into())).collect();
        md.push_str(&format!("| Δ without {fam} | {} |\n", cells.join(" | ")));
    }
    md
}
