//! Formats an [`Outcome`] as `results.json` (stable keys for scripts) and `results.md`
//! (the paper's Tables II and III with the paper's numbers beside ours).
//!
//! Selection, per task and family: the model with the best mean *validation* score over the
//! folds (headline F1 of the SVM on validation latents for classification; normalised
//! validation RMSE for prediction). Validation loss decides early stopping inside each run.
//! Reported numbers are on the test split: the mean over the fold models, their std, and a 95 %
//! bootstrap interval over whole test cuts; latent models carry their paired difference to the
//! raw-window SVM, predictors theirs to persistence.

use super::{ensure_dir, ModelResult, Outcome, PredictionFolds, ReproduceArgs, ReproduceError, SquaredErrors, TaskFolds};
use crate::dataset::{Task, TARGET_DIM};
use crate::eval::classify::{headline, headline_averaging};
use crate::eval::metrics::{f1_of_pairs, rmse_of_row_sums};
use crate::eval::uncertainty::{estimate, mean_std, paired_estimate, Estimate, Run};
use crate::seed::derive_seed;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::Path;

/// The paper's published test-set figures that cutbench knows (IROS 2020; baseline from
/// Table II as quoted in `../shared/reference/paper_reproduction.md`). `None` = not recorded here.
pub fn paper_f1(task: Task, model: &str) -> Option<f64> {
    match (task, model) {
        (Task::Cutting, "vae") => Some(0.9526),
        (Task::Material, "vqvae") => Some(0.4623),
        (Task::Thickness, "vae") => Some(0.5107),
        (Task::Material, "baseline") => Some(0.414),
        (Task::Thickness, "baseline") => Some(0.382),
        _ => None,
    }
}

/// The paper's prediction "RMSE" figures (Table III).
pub fn paper_rmse(model: &str) -> Option<f64> {
    match model {
        "vae" => Some(3.54e-4),
        "vqvae" => Some(3.93e-4),
        "lstm" => Some(3.12e-4),
        _ => None,
    }
}

/// The latent model of `family` chosen for `task` (best mean validation headline F1 over the
/// folds; ties by lower mean validation loss, then sweep order).
pub fn select_classifier<'a>(outcome: &'a Outcome, family: &str, task: Task) -> Option<&'a ModelResult> {
    outcome.models.iter().filter(|m| m.family == family && m.classification.contains_key(&task)).min_by(|a, b| {
        let fa = a.classification[&task].mean_val(task);
        let fb = b.classification[&task].mean_val(task);
        fb.total_cmp(&fa).then(a.mean_val_loss().total_cmp(&b.mean_val_loss()))
    })
}

/// The model of `family` chosen for prediction (lowest mean normalised validation RMSE).
pub fn select_predictor<'a>(outcome: &'a Outcome, family: &str) -> Option<&'a ModelResult> {
    outcome.models.iter().filter(|m| m.family == family && m.prediction.is_some()).min_by(|a, b| {
        let ra = a.prediction.as_ref().map(|p| p.mean_val()).unwrap_or(f64::INFINITY);
        let rb = b.prediction.as_ref().map(|p| p.mean_val()).unwrap_or(f64::INFINITY);
        ra.total_cmp(&rb)
    })
}

/// Intervals of one classifier (a chosen model's SVM, or the baseline).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassEstimates {
    /// Headline F1 on the test cuts: mean over the fold models, interval over test cuts.
    pub test: Estimate,
    /// Headline F1 on the validation cuts (each fold's own), the selection's estimate.
    pub val: Estimate,
    /// Paired difference to the raw-window SVM of the same folds on the same test cuts.
    pub minus_baseline: Option<Estimate>,
    /// Test binary, macro and weighted F1 and accuracy, each with its interval.
    pub averages: [Estimate; 4],
}

/// The keys of [`ClassEstimates::averages`] in `results.json`.
const AVERAGES: [&str; 4] = ["binary_f1", "macro_f1", "weighted_f1", "accuracy"];

fn average_of(which: usize, n_classes: usize) -> impl Fn(&[(usize, usize)]) -> f64 {
    move |rows| {
        let s = f1_of_pairs(rows, n_classes);
        [s.binary, s.macro_avg, s.weighted, s.accuracy][which]
    }
}

fn f1_of(task: Task) -> impl Fn(&[(usize, usize)]) -> f64 {
    move |rows| headline(task, &f1_of_pairs(rows, task.n_classes()))
}

/// The index of `task`'s headline F1 in [`AVERAGES`].
fn headline_index(task: Task) -> usize {
    match task {
        Task::Cutting => 0,
        Task::Material | Task::Thickness => 1,
    }
}

fn bootstrap_seed(outcome_seed: u64, what: &str) -> u64 {
    derive_seed(outcome_seed, &format!("bootstrap/{what}"))
}

/// The intervals of `tf` for `task` (`baseline` given: with the paired difference to it).
pub fn class_estimates(outcome: &Outcome, seed: u64, task: Task, tf: &TaskFolds, baseline: Option<&TaskFolds>) -> ClassEstimates {
    let sc = &outcome.scored;
    let truth = &sc.test_truth[&task];
    let test_runs_of =
        |preds: &[Vec<usize>]| -> Vec<Run<(usize, usize)>> { preds.iter().map(|p| Run { cut: sc.test_cut.clone(), rows: truth.iter().copied().zip(p.iter().copied()).collect() }).collect() };
    let test_runs = test_runs_of(&tf.test_pred);
    let val_runs: Vec<Run<(usize, usize)>> =
        tf.val_pred.iter().enumerate().map(|(f, p)| Run { cut: sc.val_cut[f].clone(), rows: sc.val_truth[&task][f].iter().copied().zip(p.iter().copied()).collect() }).collect();
    let s = bootstrap_seed(seed, task.name());
    let minus_baseline = baseline.map(|b| paired_estimate(&test_runs, &test_runs_of(&b.test_pred), s, f1_of(task)));
    let averages = [0, 1, 2, 3].map(|j| estimate(&test_runs, s, average_of(j, task.n_classes())));
    // The headline is one of the averages (same runs, seed and value): not bootstrapped twice.
    ClassEstimates { test: averages[headline_index(task)], val: estimate(&val_runs, s, f1_of(task)), minus_baseline, averages }
}

/// Intervals of one predictor: RMSE normalised / position (rad) / velocity (rad/s) on the test
/// cuts, the normalised validation RMSE, and the paired difference of the normalised test RMSE
/// to persistence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PredEstimates {
    /// Test RMSE, normalised, position, velocity.
    pub test: [Estimate; 3],
    /// Normalised validation RMSE.
    pub val: Estimate,
    /// Normalised test RMSE minus persistence's (negative = better than no change).
    pub minus_persistence: Option<Estimate>,
}

const SQ_WIDTH: [usize; 3] = [TARGET_DIM, TARGET_DIM / 2, TARGET_DIM / 2];

fn rmse_of(j: usize) -> impl Fn(&[SquaredErrors]) -> f64 {
    move |rows| rmse_of_row_sums(rows.iter().map(|r| r[j]), rows.len(), SQ_WIDTH[j])
}

/// The intervals of `pf` (`persistence` given: with the paired difference to it).
pub fn pred_estimates(outcome: &Outcome, seed: u64, pf: &PredictionFolds, persistence: Option<&PredictionFolds>) -> PredEstimates {
    let sc = &outcome.scored;
    let s = bootstrap_seed(seed, "prediction");
    let test_runs: Vec<Run<SquaredErrors>> = pf.test_sq.iter().map(|r| Run { cut: sc.test_cut.clone(), rows: r.clone() }).collect();
    let val_runs: Vec<Run<SquaredErrors>> = pf.val_sq.iter().enumerate().map(|(f, r)| Run { cut: sc.val_cut[f].clone(), rows: r.clone() }).collect();
    let minus_persistence = persistence.map(|q| {
        let base: Vec<Run<SquaredErrors>> = q.test_sq.iter().map(|r| Run { cut: sc.test_cut.clone(), rows: r.clone() }).collect();
        paired_estimate(&test_runs, &base, s, rmse_of(0))
    });
    PredEstimates { test: [0, 1, 2].map(|j| estimate(&test_runs, s, rmse_of(j))), val: estimate(&val_runs, s, rmse_of(0)), minus_persistence }
}

fn mean_of(v: impl Iterator<Item = f64>) -> f64 {
    mean_std(&v.collect::<Vec<_>>()).0
}

/// `key`, `key_std`, `key_ci95` of an estimate.
fn put(m: &mut Map<String, Value>, key: &str, e: &Estimate) {
    m.insert(key.into(), json!(e.mean));
    m.insert(format!("{key}_std"), json!(e.std));
    m.insert(format!("{key}_ci95"), json!(e.ci95));
}

fn difference(e: &Estimate) -> Value {
    json!({ "mean": e.mean, "std": e.std, "ci95": e.ci95, "significant": e.ci95.excludes_zero() })
}

fn class_entry(task: Task, tf: &TaskFolds, est: &ClassEstimates, extra: Map<String, Value>) -> Value {
    debug_assert_eq!(tf.folds.len(), est.test.runs);
    let mut m = Map::new();
    put(&mut m, "f1", &est.test);
    m.insert("averaging".into(), json!(headline_averaging(task)));
    m.insert("folds".into(), json!(est.test.runs));
    m.insert("test_cuts".into(), json!(est.test.cuts));
    for (key, e) in AVERAGES.iter().zip(&est.averages) {
        put(&mut m, key, e);
    }
    put(&mut m, "val_f1", &est.val);
    m.insert("test_within_val_ci95".into(), json!(est.val.ci95.contains(est.test.mean)));
    m.insert("n_support".into(), json!(tf.folds.iter().map(|s| s.n_support).collect::<Vec<_>>()));
    if let Some(d) = &est.minus_baseline {
        m.insert("minus_baseline".into(), difference(d));
    }
    m.extend(extra);
    Value::Object(m)
}

fn pred_entry(pf: &PredictionFolds, est: &PredEstimates, extra: Map<String, Value>) -> Value {
    let mut m = Map::new();
    put(&mut m, "rmse", &est.test[0]);
    m.insert(
        "units".into(),
        json!("rmse: normalised units (z-scored next-step change of the 6 positions and 6 velocities), over all 12 outputs and all test windows; mean over folds, ci95 over test cuts"),
    );
    m.insert("folds".into(), json!(est.test[0].runs));
    put(&mut m, "rmse_position_rad", &est.test[1]);
    put(&mut m, "rmse_velocity_rad_per_s", &est.test[2]);
    m.insert("mse_position_rad2".into(), json!(mean_of(pf.folds.iter().map(|p| p.test.mse_position_rad2))));
    m.insert("mse_physical".into(), json!(mean_of(pf.folds.iter().map(|p| p.test.mse_physical))));
    put(&mut m, "val_rmse", &est.val);
    if let Some(d) = &est.minus_persistence {
        m.insert("minus_persistence".into(), difference(d));
    }
    m.extend(extra);
    Value::Object(m)
}

fn model_extra(m: &ModelResult) -> Map<String, Value> {
    let mut e = Map::new();
    e.insert("latent".into(), json!(m.latent));
    e.insert("model".into(), json!(m.label));
    e.insert("checkpoint".into(), json!(format!("models/{}", m.slug)));
    e
}

/// One row of Table II: a task's baseline or chosen latent model with its intervals.
struct ClassRow<'a> {
    task: Task,
    key: &'static str,
    model: Option<&'a ModelResult>,
    folds: &'a TaskFolds,
    est: ClassEstimates,
}

/// One row of Table III.
struct PredRow<'a> {
    key: &'static str,
    model: Option<&'a ModelResult>,
    folds: &'a PredictionFolds,
    est: PredEstimates,
}

/// The chosen models and their intervals, computed once for both documents.
struct Selected<'a> {
    class: Vec<ClassRow<'a>>,
    pred: Vec<PredRow<'a>>,
}

fn selected<'a>(args: &ReproduceArgs, outcome: &'a Outcome) -> Selected<'a> {
    let seed = args.config.seed;
    let mut class = Vec::new();
    for task in Task::ALL {
        let base = outcome.baseline.get(&task);
        if let Some(b) = base {
            class.push(ClassRow { task, key: "baseline", model: None, folds: b, est: class_estimates(outcome, seed, task, b, None) });
        }
        for family in ["vae", "vqvae"] {
            if let Some(m) = select_classifier(outcome, family, task) {
                let tf = &m.classification[&task];
                class.push(ClassRow { task, key: family, model: Some(m), folds: tf, est: class_estimates(outcome, seed, task, tf, base) });
            }
        }
    }
    let persistence = &outcome.persistence;
    let mut pred = Vec::new();
    for family in ["vae", "vqvae", "lstm"] {
        if let Some(m) = select_predictor(outcome, family) {
            let pf = m.prediction.as_ref().expect("filtered");
            pred.push(PredRow { key: family, model: Some(m), folds: pf, est: pred_estimates(outcome, seed, pf, Some(persistence)) });
        }
    }
    pred.push(PredRow { key: "persistence", model: None, folds: persistence, est: pred_estimates(outcome, seed, persistence, None) });
    Selected { class, pred }
}

/// The `results.json` document.
pub fn results_json(args: &ReproduceArgs, outcome: &Outcome) -> Value {
    json_of(args, outcome, &selected(args, outcome))
}

fn json_of(args: &ReproduceArgs, outcome: &Outcome, sel: &Selected) -> Value {
    let mut classification = Map::new();
    for row in &sel.class {
        let extra = match row.model {
            Some(m) => model_extra(m),
            None => {
                let mut e = Map::new();
                e.insert("latent".into(), json!(null));
                e.insert("model".into(), json!("SVM on normalised raw windows"));
                e
            }
        };
        let t = classification.entry(row.task.name()).or_insert_with(|| Value::Object(Map::new()));
        t.as_object_mut().expect("object").insert(row.key.into(), class_entry(row.task, row.folds, &row.est, extra));
    }
    let mut prediction = Map::new();
    for row in &sel.pred {
        let extra = match row.model {
            Some(m) => model_extra(m),
            None => {
                let mut e = Map::new();
                e.insert("model".into(), json!("persistence: next = last row"));
                e
            }
        };
        prediction.insert(row.key.into(), pred_entry(row.folds, &row.est, extra));
    }
    let folds = args.config.selection.folds;
    json!({
        "scenario": args.config.name,
        "protocol": args.protocol.name(),
        "leakage": if args.protocol.leaks() && args.test.is_none() {
            "random split over windows: neighbouring windows of one cut share all but one row and fall into different splits, so test scores are inflated; use --protocol by-cut for honest figures"
        } else {
            "none: whole cuts per split"
        },
        "window": args.config.window,
        "seed": args.config.seed,
        "selection": if folds > 1 {
            format!("grouped {folds}-fold over the non-test cuts (stratified by specimen; over windows under the random protocol): every model trained once per fold; per task and family the model with the best mean validation score (headline F1 of the SVM on the fold's validation windows; normalised validation RMSE for prediction); early stopping on each fold's validation loss; test scores are the mean over the fold models")
        } else {
            "single train/validation split: per task and family, best validation score: headline F1 of the SVM on validation windows (classification), normalised validation RMSE (prediction); early stopping on validation loss".to_string()
        },
        "uncertainty": "<metric>_std: sample std over the fold models (0 with one fold); <metric>_ci95: 95 % percentile bootstrap over whole test cuts (1000 replicates), each replicate averaging the fold models' scores on the resampled cuts; val_f1_ci95 resamples the validation cuts; minus_*: paired differences on the same resampled cuts, significant when the interval excludes 0",
        "data": outcome.data,
        "classification": classification,
        "prediction": prediction,
        "sweep": outcome.models,
    })
}

fn fmt(v: Option<f64>) -> String {
    match v {
        Some(v) => format!("{v:.4}"),
        None => "—".into(),
    }
}

fn with_ci(e: &Estimate, digits: usize) -> String {
    format!("{:.d$} [{:.d$}, {:.d$}]", e.mean, e.ci95.lo, e.ci95.hi, d = digits)
}

fn signed_ci(e: &Estimate, digits: usize) -> String {
    format!("{:+.d$} [{:+.d$}, {:+.d$}]{}", e.mean, e.ci95.lo, e.ci95.hi, if e.ci95.excludes_zero() { " *" } else { "" }, d = digits)
}

/// The `results.md` document.
pub fn results_markdown(args: &ReproduceArgs, outcome: &Outcome) -> String {
    markdown_of(args, outcome, &selected(args, outcome))
}

fn markdown_of(args: &ReproduceArgs, outcome: &Outcome, sel: &Selected) -> String {
    let mut s = String::new();
    let d = &outcome.data;
    let _ = writeln!(s, "# cutbench reproduce — scenario `{}`, protocol `{}`, seed {}\n", args.config.name, args.protocol.name(), args.config.seed);
    if args.config.name == "quick" {
        let _ = writeln!(s, "> **Quick mode is a smoke test**: {} epochs at most and a small sweep, so the scores below are near chance and not comparable to the paper's column. Run without `--quick` for the paper sweep.\n", args.config.train.max_epochs);
    }
    let _ = writeln!(
        s,
        "Data: `{}`{}; {} cuts; windows train/val/test {}/{}/{} (cuts {}/{}/{}{}); H = {}; {:.1} % of windows span an export gap (gap policy `{:?}`); {:.1} % of test windows flagged cutting.\n",
        d.real,
        d.test_root.as_ref().map(|t| format!(", test root `{t}`")).unwrap_or_default(),
        d.n_cuts,
        d.n_windows["train"],
        d.n_windows["val"],
        d.n_windows["test"],
        d.n_cuts_per_split["train"],
        d.n_cuts_per_split["val"],
        d.n_cuts_per_split["test"],
        if d.folds > 1 { format!("; train/val of fold 1 of {}", d.folds) } else { String::new() },
        args.config.window.history_steps,
        100.0 * d.gap_fraction,
        args.config.window.gap_policy,
        100.0 * d.test_cutting_fraction,
    );
    if d.folds > 1 {
        let _ = writeln!(s, "Selection: grouped {}-fold over the {} non-test cuts (validation cuts per fold {:?}); every model is trained once per fold and chosen by its mean validation score; test figures are the mean over the {} fold models.\n", d.folds, d.val_cuts_per_fold.iter().sum::<usize>(), d.val_cuts_per_fold, d.folds);
    }
    let _ = writeln!(s, "Intervals: `[lo, hi]` is the 95 % bootstrap interval over whole test cuts ({} cuts; 1000 replicates); ± is the std over the fold models. Δ columns are paired differences on the same resampled cuts; `*` = the interval excludes 0 (significant at 95 %).\n", d.n_cuts_per_split["test"]);
    if args.protocol.leaks() && args.test.is_none() {
        let _ = writeln!(s, "**Leakage warning:** the random split puts neighbouring windows of one cut (sharing all but one row) into different splits; {} of the test split's cuts also have windows in training. Scores are inflated, and the intervals over cuts do not correct for it; see `--protocol by-cut`.\n", d.cuts_shared_train_test);
    }
    let _ = writeln!(s, "## Table II — classification F1 on the test split\n");
    let _ = writeln!(s, "Headline F1: **binary** F1 of the cutting class for cutting, **macro** F1 for material and thickness. Paper figures are as published (their averaging is not stated).\n");
    let _ = writeln!(s, "| task | model | F1 (averaging) [95 % CI] | ± folds | Δ vs raw SVM [95 % CI] | weighted F1 | accuracy | latent | chosen model | paper F1 |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for row in &sel.class {
        let task = row.task;
        let name = if row.key == "baseline" { "baseline (SVM on raw)" } else { row.key };
        let _ = writeln!(
            s,
            "| {} | {} | {} ({}) | {:.4} | {} | {:.4} | {:.4} | {} | {} | {} |",
            task.name(),
            name,
            with_ci(&row.est.test, 4),
            headline_averaging(task),
            row.est.test.std,
            row.est.minus_baseline.as_ref().map(|e| signed_ci(e, 3)).unwrap_or_else(|| "—".into()),
            row.est.averages[2].mean,
            row.est.averages[3].mean,
            row.model.and_then(|m| m.latent).map(|l| l.to_string()).unwrap_or_else(|| "—".into()),
            row.model.map(|m| format!("`{}`", m.label)).unwrap_or_else(|| "—".into()),
            fmt(paper_f1(task, row.key)),
        );
    }
    let _ =
        writeln!(s, "\n**Selection check** — the validation estimate each choice rests on (its own validation cuts, 95 % interval over them) against the test F1 on cuts never used for selection:\n");
    let _ = writeln!(s, "| task | model | validation F1 [95 % CI] | test F1 | test inside the validation interval |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for row in sel.class.iter().filter(|r| r.model.is_some()) {
        let inside = row.est.val.ci95.contains(row.est.test.mean);
        let _ = writeln!(s, "| {} | {} | {} | {:.4} | {} |", row.task.name(), row.key, with_ci(&row.est.val, 4), row.est.test.mean, if inside { "yes" } else { "**no**" });
    }
    let _ = writeln!(s, "\n## Table III — prediction of the next positions and velocities, test split\n");
    let _ = writeln!(s, "`RMSE (norm.)` is over the 12 z-scored next-step changes; position RMSE in rad, velocity RMSE in rad/s; `MSE pos` in rad² is the quantity the paper's \"RMSE\" most likely reports (see docs/results.md). Persistence = predict no change.\n");
    let _ = writeln!(
        s,
        "| model | RMSE (norm.) [95 % CI] | RMSE position (rad) [95 % CI] | RMSE velocity (rad/s) [95 % CI] | MSE pos (rad²) | Δ RMSE vs persistence [95 % CI] | chosen model | paper \"RMSE\" |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for row in &sel.pred {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.3e} | {} | {} | {} |",
            row.key,
            with_ci(&row.est.test[0], 4),
            with_ci(&row.est.test[1], 5),
            with_ci(&row.est.test[2], 5),
            mean_of(row.folds.folds.iter().map(|p| p.test.mse_position_rad2)),
            row.est.minus_persistence.as_ref().map(|e| signed_ci(e, 3)).unwrap_or_else(|| "—".into()),
            row.model.map(|m| format!("`{}`", m.label)).unwrap_or_else(|| "next = last".into()),
            paper_rmse(row.key).map(|v| format!("{v:.2e}")).unwrap_or_else(|| "—".into())
        );
    }
    let _ = writeln!(s, "\n## Every model of the sweep (test scores, mean over folds; selection used validation)\n");
    let _ = writeln!(s, "| model | latent | best epoch / run (fold 1) | val loss | cutting F1 (bin.) | material F1 (macro) | thickness F1 (macro) | RMSE (norm.) | codes used |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for m in &outcome.models {
        let c = |t: Task| m.classification.get(&t).map(|tf| format!("{:.4}", tf.mean_test(t))).unwrap_or_else(|| "—".into());
        let _ = writeln!(
            s,
            "| `{}` | {} | {} / {} | {:.4} | {} | {} | {} | {} | {} |",
            m.label,
            m.latent.map(|l| l.to_string()).unwrap_or_else(|| "—".into()),
            m.train[0].best_epoch,
            m.train[0].epochs_run,
            m.mean_val_loss(),
            c(Task::Cutting),
            c(Task::Material),
            c(Task::Thickness),
            m.prediction.as_ref().map(|p| format!("{:.4}", p.mean_test())).unwrap_or_else(|| "—".into()),
            m.codebook_usage.map(|(u, p)| format!("{u} (perplexity {p:.1})")).unwrap_or_else(|| "—".into()),
        );
    }
    s
}

/// Writes `results.json` and `results.md` into `out`.
pub fn write_all(out: &Path, args: &ReproduceArgs, outcome: &Outcome) -> Result<(), ReproduceError> {
    ensure_dir(out)?;
    let sel = selected(args, outcome);
    let json = serde_json::to_string_pretty(&json_of(args, outcome, &sel)).expect("results are serialisable");
    for (name, bytes) in [("results.json", json.into_bytes()), ("results.md", markdown_of(args, outcome, &sel).into_bytes())] {
        let path = out.join(name);
        crate::io::write_file(&path, &bytes)?;
    }
    Ok(())
}
