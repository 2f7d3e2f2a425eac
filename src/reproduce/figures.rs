//! The paper's figures for a reproduction run, as PNG files in `OUT/`:
//! `fig3a_vae_f1.png` / `fig4a_vqvae_f1.png` (test F1 vs latent size, one line per decoder,
//! one panel per task), `fig3b_vae_rmse.png` / `fig4b_vqvae_rmse.png` (test RMSE vs latent
//! size), `fig3c_vae_pca.png` / `fig4c_vqvae_pca.png` (2-D PCA of the test latents of the
//! model chosen for cutting detection, coloured free vs cutting).
//!
//! With several selection folds, each point is the mean over the fold models and carries a
//! ± one std error bar over them.
//!
//! Where the sweep holds several models at one latent size and decoder (several β, or several
//! `D × K` with the same `M·D`), the point drawn is the one with the lowest validation loss.

use super::report::select_classifier;
use super::{ModelResult, Outcome, ReproduceError};
use crate::dataset::Task;
use crate::eval::classify::{headline, headline_averaging};
use crate::eval::pca::Pca;
use crate::eval::uncertainty::mean_std;
use crate::models::{Decoder, ModelSpec};
use crate::plot::{line_chart, line_chart_grid, scatter, LineChart, ScatterGroup, Series};
use std::collections::BTreeMap;
use std::path::Path;

fn decoder_of(m: &ModelResult) -> Option<Decoder> {
    match &m.spec {
        ModelSpec::Vae(c) => Some(c.decoder),
        ModelSpec::VqVae(c) => Some(c.decoder),
        ModelSpec::Lstm(_) => None,
    }
}

/// For one family and decoder: latent size → the model with the lowest validation loss.
fn best_by_latent<'a>(outcome: &'a Outcome, family: &str, decoder: Decoder) -> BTreeMap<usize, &'a ModelResult> {
    let mut best: BTreeMap<usize, &ModelResult> = BTreeMap::new();
    for m in outcome.models.iter().filter(|m| m.family == family && decoder_of(m) == Some(decoder)) {
        if let Some(l) = m.latent {
            let e = best.entry(l).or_insert(m);
            if m.mean_val_loss() < e.mean_val_loss() {
                *e = m;
            }
        }
    }
    best
}

/// The error bar `mean ± std` over the fold models at latent size `l` (none for one fold).
fn fold_bar(l: usize, per_fold: &[f64]) -> Option<(f64, f64, f64)> {
    let (mean, std) = mean_std(per_fold);
    (per_fold.len() > 1).then_some((l as f64, mean - std, mean + std))
}

fn family_title(family: &str) -> &'static str {
    if family == "vae" {
        "VAE"
    } else {
        "VQ-VAE"
    }
}

/// Writes every figure of the run into `out`.
pub fn write_all(out: &Path, outcome: &Outcome) -> Result<(), ReproduceError> {
    for (family, fig) in [("vae", "3"), ("vqvae", "4")] {
        let name = family_title(family);
        let charts: Vec<LineChart> = Task::ALL
            .iter()
            .map(|&task| LineChart {
                title: format!("{} ({} F1)", task.name(), headline_averaging(task)),
                x_label: "latent size".into(),
                y_label: "test F1".into(),
                series: Decoder::ALL
                    .iter()
                    .map(|&d| Series {
                        name: d.name().into(),
                        points: best_by_latent(outcome, family, d).iter().filter_map(|(&l, m)| m.classification.get(&task).map(|s| (l as f64, s.mean_test(task)))).collect(),
                        errors: best_by_latent(outcome, family, d)
                            .iter()
                            .filter_map(|(&l, m)| m.classification.get(&task).map(|s| fold_bar(l, &s.folds.iter().map(|f| headline(task, &f.test)).collect::<Vec<_>>())))
                            .flatten()
                            .collect(),
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect(),
                log_y: false,
                y_range: Some((0.0, 1.0)),
            })
            .filter(|c| !c.series.is_empty())
            .collect();
        if !charts.is_empty() {
            line_chart_grid(&out.join(format!("fig{fig}a_{family}_f1.png")), &format!("{name}: SVM on the latent, test F1 vs latent size"), &charts, 3)?;
        }
        let rmse = LineChart {
            title: format!("{name}: prediction RMSE vs latent size (test)"),
            x_label: "latent size".into(),
            y_label: "RMSE (normalised units)".into(),
            series: [Decoder::Prediction, Decoder::Both]
                .iter()
                .map(|&d| Series {
                    name: d.name().into(),
                    points: best_by_latent(outcome, family, d).iter().filter_map(|(&l, m)| m.prediction.as_ref().map(|p| (l as f64, p.mean_test()))).collect(),
                    errors: best_by_latent(outcome, family, d)
                        .iter()
                        .filter_map(|(&l, m)| m.prediction.as_ref().map(|p| fold_bar(l, &p.folds.iter().map(|f| f.test.rmse_normalised).collect::<Vec<_>>())))
                        .flatten()
                        .collect(),
                })
                .filter(|s| !s.points.is_empty())
                .collect(),
            log_y: false,
            y_range: None,
        };
        if !rmse.series.is_empty() {
            line_chart(&out.join(format!("fig{fig}b_{family}_rmse.png")), &rmse)?;
        }
        if let Some(m) = select_classifier(outcome, family, Task::Cutting) {
            if let Some((lat, dim)) = outcome.test_latents.get(&m.slug) {
                if let Some(pca) = Pca::fit(lat, *dim, 2) {
                    let pts = pca.transform(lat);
                    let group = |cut: bool, name: &str| ScatterGroup {
                        name: name.into(),
                        points: pts.iter().zip(&outcome.test_cutting).filter(|(_, &c)| c == cut).map(|(p, _)| (p[0], p.get(1).copied().unwrap_or(0.0))).collect(),
                    };
                    scatter(
                        &out.join(format!("fig{fig}c_{family}_pca.png")),
                        &format!("{name} latent ({}), test windows, 2-D PCA", m.label),
                        "PC 1",
                        "PC 2",
                        &[group(false, "free"), group(true, "cutting")],
                    )?;
                }
            }
        }
    }
    Ok(())
}
