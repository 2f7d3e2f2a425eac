//! Formats an [`Outcome`] as `results.json` (stable keys for scripts) and `results.md`
//! (the paper's Tables II and III with the paper's numbers beside ours).
//!
//! Selection, per task and family: the model with the best *validation* score (headline F1 of
//! the SVM on validation latents for classification; normalised validation RMSE for
//! prediction). Validation loss decides early stopping inside each run. Reported numbers are
//! always on the test split.

use super::{ensure_dir, ModelResult, Outcome, PredictionScores, ReproduceArgs, ReproduceError};
use crate::dataset::Task;
use crate::eval::classify::{headline, headline_averaging, TaskScores};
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

/// The latent model of `family` chosen for `task` (best validation headline F1; ties by
/// lower validation loss, then sweep order).
pub fn select_classifier<'a>(outcome: &'a Outcome, family: &str, task: Task) -> Option<&'a ModelResult> {
    outcome.models.iter().filter(|m| m.family == family && m.classification.contains_key(&task)).min_by(|a, b| {
        let fa = headline(task, &a.classification[&task].val);
        let fb = headline(task, &b.classification[&task].val);
        fb.total_cmp(&fa).then(a.train.best_val_loss.total_cmp(&b.train.best_val_loss))
    })
}

/// The model of `family` chosen for prediction (lowest normalised validation RMSE).
pub fn select_predictor<'a>(outcome: &'a Outcome, family: &str) -> Option<&'a ModelResult> {
    outcome.models.iter().filter(|m| m.family == family && m.prediction.is_some()).min_by(|a, b| {
        let ra = a.prediction.as_ref().map(|p| p.val.rmse_normalised).unwrap_or(f64::INFINITY);
        let rb = b.prediction.as_ref().map(|p| p.val.rmse_normalised).unwrap_or(f64::INFINITY);
        ra.total_cmp(&rb)
    })
}

fn class_entry(task: Task, s: &TaskScores, extra: Map<String, Value>) -> Value {
    let mut m = Map::new();
    m.insert("f1".into(), json!(headline(task, &s.test)));
    m.insert("averaging".into(), json!(headline_averaging(task)));
    m.insert("binary_f1".into(), json!(s.test.binary));
    m.insert("macro_f1".into(), json!(s.test.macro_avg));
    m.insert("weighted_f1".into(), json!(s.test.weighted));
    m.insert("accuracy".into(), json!(s.test.accuracy));
    m.insert("val_f1".into(), json!(headline(task, &s.val)));
    m.insert("n_support".into(), json!(s.n_support));
    m.extend(extra);
    Value::Object(m)
}

fn pred_entry(p: &PredictionScores, extra: Map<String, Value>) -> Value {
    let mut m = Map::new();
    m.insert("rmse".into(), json!(p.rmse_normalised));
    m.insert("units".into(), json!("rmse: normalised units (z-scored next-step change of the 6 positions and 6 velocities), over all 12 outputs and all test windows"));
    m.insert("rmse_position_rad".into(), json!(p.rmse_position_rad));
    m.insert("rmse_velocity_rad_per_s".into(), json!(p.rmse_velocity_rad_per_s));
    m.insert("mse_position_rad2".into(), json!(p.mse_position_rad2));
    m.insert("mse_physical".into(), json!(p.mse_physical));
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

/// The `results.json` document.
pub fn results_json(args: &ReproduceArgs, outcome: &Outcome) -> Value {
    let mut classification = Map::new();
    for task in Task::ALL {
        let mut t = Map::new();
        for family in ["vae", "vqvae"] {
            if let Some(m) = select_classifier(outcome, family, task) {
                t.insert(family.into(), class_entry(task, &m.classification[&task], model_extra(m)));
            }
        }
        if let Some(s) = outcome.baseline.get(&task) {
            let mut e = Map::new();
            e.insert("latent".into(), json!(null));
            e.insert("model".into(), json!("SVM on normalised raw windows"));
            t.insert("baseline".into(), class_entry(task, s, e));
        }
        classification.insert(task.name().into(), Value::Object(t));
    }
    let mut prediction = Map::new();
    for family in ["vae", "vqvae", "lstm"] {
        if let Some(m) = select_predictor(outcome, family) {
            prediction.insert(family.into(), pred_entry(&m.prediction.as_ref().expect("filtered").test, model_extra(m)));
        }
    }
    let mut e = Map::new();
    e.insert("model".into(), json!("persistence: next = last row"));
    prediction.insert("persistence".into(), pred_entry(&outcome.persistence.test, e));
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
        "selection": "per task and family, best validation score: headline F1 of the SVM on validation windows (classification), normalised validation RMSE (prediction); early stopping on validation loss",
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

/// The `results.md` document.
pub fn results_markdown(args: &ReproduceArgs, outcome: &Outcome) -> String {
    let mut s = String::new();
    let d = &outcome.data;
    let _ = writeln!(s, "# cutbench reproduce — scenario `{}`, protocol `{}`, seed {}\n", args.config.name, args.protocol.name(), args.config.seed);
    if args.config.name == "quick" {
        let _ = writeln!(s, "> **Quick mode is a smoke test**: {} epochs at most and a small sweep, so the scores below are near chance and not comparable to the paper's column. Run without `--quick` for the paper sweep.\n", args.config.train.max_epochs);
    }
    let _ = writeln!(
        s,
        "Data: `{}`{}; {} cuts; windows train/val/test {}/{}/{} (cuts {}/{}/{}); H = {}; {:.1} % of windows span an export gap (gap policy `{:?}`); {:.1} % of test windows flagged cutting.\n",
        d.real,
        d.test_root.as_ref().map(|t| format!(", test root `{t}`")).unwrap_or_default(),
        d.n_cuts,
        d.n_windows["train"],
        d.n_windows["val"],
        d.n_windows["test"],
        d.n_cuts_per_split["train"],
        d.n_cuts_per_split["val"],
        d.n_cuts_per_split["test"],
        args.config.window.history_steps,
        100.0 * d.gap_fraction,
        args.config.window.gap_policy,
        100.0 * d.test_cutting_fraction,
    );
    if args.protocol.leaks() && args.test.is_none() {
        let _ = writeln!(s, "**Leakage warning:** the random split puts neighbouring windows of one cut (sharing all but one row) into different splits; {} of the test split's cuts also have windows in training. Scores are inflated; see `--protocol by-cut`.\n", d.cuts_shared_train_test);
    }
    let _ = writeln!(s, "## Table II — classification F1 on the test split\n");
    let _ = writeln!(s, "Headline F1: **binary** F1 of the cutting class for cutting, **macro** F1 for material and thickness. Weighted F1 and accuracy beside it. Paper figures are as published (their averaging is not stated).\n");
    let _ = writeln!(s, "| task | model | F1 (averaging) | weighted F1 | accuracy | latent | chosen model | paper F1 |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for task in Task::ALL {
        let mut rows: Vec<(&str, Option<&TaskScores>, Option<&ModelResult>)> = Vec::new();
        rows.push(("baseline (SVM on raw)", outcome.baseline.get(&task), None));
        for family in ["vae", "vqvae"] {
            let m = select_classifier(outcome, family, task);
            rows.push((family, m.map(|m| &m.classification[&task]), m));
        }
        for (name, scores, m) in rows {
            let key = if name.starts_with("baseline") { "baseline" } else { name };
            if let Some(sc) = scores {
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.4} ({}) | {:.4} | {:.4} | {} | {} | {} |",
                    task.name(),
                    name,
                    headline(task, &sc.test),
                    headline_averaging(task),
                    sc.test.weighted,
                    sc.test.accuracy,
                    m.and_then(|m| m.latent).map(|l| l.to_string()).unwrap_or_else(|| "—".into()),
                    m.map(|m| format!("`{}`", m.label)).unwrap_or_else(|| "—".into()),
                    fmt(paper_f1(task, key)),
                );
            }
        }
    }
    let _ = writeln!(s, "\n## Table III — prediction of the next positions and velocities, test split\n");
    let _ = writeln!(s, "`RMSE (norm.)` is over the 12 z-scored next-step changes; position RMSE in rad, velocity RMSE in rad/s; `MSE pos` in rad² is the quantity the paper's \"RMSE\" most likely reports (see docs/results.md). Persistence = predict no change.\n");
    let _ = writeln!(s, "| model | RMSE (norm.) | RMSE position (rad) | RMSE velocity (rad/s) | MSE pos (rad²) | chosen model | paper \"RMSE\" |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for family in ["vae", "vqvae", "lstm"] {
        if let Some(m) = select_predictor(outcome, family) {
            let p = &m.prediction.as_ref().expect("filtered").test;
            let _ = writeln!(
                s,
                "| {family} | {:.4} | {:.5} | {:.5} | {:.3e} | `{}` | {} |",
                p.rmse_normalised,
                p.rmse_position_rad,
                p.rmse_velocity_rad_per_s,
                p.mse_position_rad2,
                m.label,
                paper_rmse(family).map(|v| format!("{v:.2e}")).unwrap_or_else(|| "—".into())
            );
        }
    }
    let p = &outcome.persistence.test;
    let _ = writeln!(s, "| persistence | {:.4} | {:.5} | {:.5} | {:.3e} | next = last | — |", p.rmse_normalised, p.rmse_position_rad, p.rmse_velocity_rad_per_s, p.mse_position_rad2);
    let _ = writeln!(s, "\n## Every model of the sweep (test scores; selection used validation)\n");
    let _ = writeln!(s, "| model | latent | best epoch / run | val loss | cutting F1 (bin.) | material F1 (macro) | thickness F1 (macro) | RMSE (norm.) | codes used |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for m in &outcome.models {
        let c = |t: Task| m.classification.get(&t).map(|sc| format!("{:.4}", headline(t, &sc.test))).unwrap_or_else(|| "—".into());
        let _ = writeln!(
            s,
            "| `{}` | {} | {} / {} | {:.4} | {} | {} | {} | {} | {} |",
            m.label,
            m.latent.map(|l| l.to_string()).unwrap_or_else(|| "—".into()),
            m.train.best_epoch,
            m.train.epochs_run,
            m.train.best_val_loss,
            c(Task::Cutting),
            c(Task::Material),
            c(Task::Thickness),
            m.prediction.as_ref().map(|p| format!("{:.4}", p.test.rmse_normalised)).unwrap_or_else(|| "—".into()),
            m.codebook_usage.map(|(u, p)| format!("{u} (perplexity {p:.1})")).unwrap_or_else(|| "—".into()),
        );
    }
    s
}

/// Writes `results.json` and `results.md` into `out`.
pub fn write_all(out: &Path, args: &ReproduceArgs, outcome: &Outcome) -> Result<(), ReproduceError> {
    ensure_dir(out)?;
    let json = serde_json::to_string_pretty(&results_json(args, outcome)).expect("results are serialisable");
    for (name, bytes) in [("results.json", json.into_bytes()), ("results.md", results_markdown(args, outcome).into_bytes())] {
        let path = out.join(name);
        crate::io::write_file(&path, &bytes)?;
    }
    Ok(())
}
