//! The models: output shapes for every decoder setup, a short training run lowers the loss,
//! checkpoints reload to identical outputs, seeded initialisation, the VQ-VAE's codebook.

use candle_core::{Device, Tensor};
use cutbench::dataset::{Normalizer, WindowConfig};
use cutbench::models::checkpoint::{self, CheckpointMeta};
use cutbench::models::train::{evaluate_loss, train, Data, TrainConfig};
use cutbench::models::*;
use indicatif::ProgressBar;

const H: usize = 5;
const DIM: usize = H * 18;

/// Deterministic structured data: inputs on a 3-D manifold, targets a smooth function of it.
fn data(n: usize, offset: usize) -> (Vec<f32>, Vec<f32>) {
    let mut x = Vec::with_capacity(n * DIM);
    let mut y = Vec::with_capacity(n * 12);
    for i in 0..n {
        let a = ((i + offset) as f32 * 0.37).sin();
        let b = ((i + offset) as f32 * 0.11).cos();
        let c = ((i + offset) as f32 * 0.053).sin();
        for k in 0..DIM {
            let k = k as f32;
            x.push(a * (k * 0.1).sin() + b * (k * 0.07).cos() + c * 0.5);
        }
        for k in 0..12 {
            y.push(a * b + (k as f32) * 0.1 * c);
        }
    }
    (x, y)
}

fn t(v: &[f32], cols: usize) -> Tensor {
    Tensor::from_slice(v, (v.len() / cols, cols), &Device::Cpu).unwrap()
}

fn specs() -> Vec<ModelSpec> {
    let mut s = Vec::new();
    for decoder in Decoder::ALL {
        s.push(ModelSpec::Vae(VaeConfig { input_dim: DIM, latent_dim: 4, decoder, ..VaeConfig::default() }));
        s.push(ModelSpec::VqVae(VqVaeConfig { input_dim: DIM, code_dim: 3, n_codes: 8, codes_per_window: 2, decoder, ..VqVaeConfig::default() }));
    }
    s.push(ModelSpec::Lstm(LstmConfig { history_steps: H, ..LstmConfig::default() }));
    s
}

#[test]
fn output_shapes_for_every_model_and_decoder() {
    let (x, _) = data(7, 0);
    let x = t(&x, DIM);
    for spec in specs() {
        let (model, _vm) = build(&spec, 1).unwrap();
        let latent = model.latent(&x).unwrap().map(|l| l.dims().to_vec());
        let pred = model.predict(&x).unwrap().map(|p| p.dims().to_vec());
        match &spec {
            ModelSpec::Vae(c) => {
                assert_eq!(latent, Some(vec![7, 4]), "{}", spec.label());
                assert_eq!(pred.is_some(), c.decoder.predicts());
                if let Model::Vae(m) = &model {
                    let r = m.reconstruct(&x).unwrap().map(|r| r.dims().to_vec());
                    assert_eq!(r, c.decoder.reconstructs().then(|| vec![7, DIM]));
                }
            }
            ModelSpec::VqVae(c) => {
                assert_eq!(latent, Some(vec![7, 6]), "M·D = 2·3");
                assert_eq!(pred.is_some(), c.decoder.predicts());
                if let Model::VqVae(m) = &model {
                    assert_eq!(m.codes(&x).unwrap().dims(), &[7, 2]);
                }
            }
            ModelSpec::Lstm(_) => assert_eq!((latent, pred.clone()), (None, Some(vec![7, 12]))),
        }
        if let Some(p) = pred {
            assert_eq!(p, vec![7, 12]);
        }
    }
}

#[test]
fn seeded_initialisation_is_reproducible() {
    let (x, _) = data(5, 0);
    let x = t(&x, DIM);
    let spec = ModelSpec::Vae(VaeConfig { input_dim: DIM, ..VaeConfig::default() });
    let a = build(&spec, 42).unwrap().0.latent(&x).unwrap().unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let b = build(&spec, 42).unwrap().0.latent(&x).unwrap().unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let c = build(&spec, 43).unwrap().0.latent(&x).unwrap().unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn vae_kl_term_matches_hand_computation() {
    // KL(N(μ, σ²) || N(0, 1)) = ½(μ² + σ² − log σ² − 1) per dim; with the "both" decoder and
    // β = 0 the total equals the two MSEs, so total(β=1) − total(β=0) is the KL.
    let (x, y) = data(9, 3);
    let (x, y) = (t(&x, DIM), t(&y, 12));
    let cfg = VaeConfig { input_dim: DIM, latent_dim: 3, beta: 1.0, ..VaeConfig::default() };
    let (model, _vm) = build(&ModelSpec::Vae(cfg.clone()), 5).unwrap();
    let Model::Vae(vae) = &model else { unreachable!() };
    let (mu, logvar) = vae.encode(&x).unwrap();
    let (mu, logvar) = (mu.to_vec2::<f32>().unwrap(), logvar.to_vec2::<f32>().unwrap());
    let kl: f64 = mu.iter().zip(&logvar).map(|(m, l)| m.iter().zip(l).map(|(&m, &l)| 0.5 * ((m * m) as f64 + (l as f64).exp() - l as f64 - 1.0)).sum::<f64>()).sum::<f64>() / 9.0;
    let loss = vae.loss(&x, &y, None).unwrap();
    let reported = loss.parts.iter().find(|(n, _)| *n == "kl").unwrap().1.to_scalar::<f32>().unwrap() as f64;
    assert!((reported - kl).abs() < 1e-5 * kl.max(1.0), "{reported} vs {kl}");
}

fn short_run(spec: &ModelSpec) -> (f64, f64, Model, candle_nn::VarMap) {
    let (xtr, ytr) = data(2048, 0);
    let (xva, yva) = data(128, 10_000);
    let tr = Data { x: &xtr, y: &ytr, input_dim: DIM, target_dim: 12 };
    let va = Data { x: &xva, y: &yva, input_dim: DIM, target_dim: 12 };
    let (model, vm) = build(spec, 7).unwrap();
    let before = evaluate_loss(&model, va).unwrap();
    let cfg = TrainConfig { max_epochs: 30, patience: 30, ..TrainConfig::default() };
    let report = train(&model, &vm, tr, va, &cfg, 7, &ProgressBar::hidden()).unwrap();
    let after = evaluate_loss(&model, va).unwrap();
    assert!((after - report.best_val_loss).abs() < 1e-6 * after.max(1.0), "best epoch's weights are restored");
    // The reported training loss is the epoch's window-weighted mean batch loss: positive and
    // falling (issue 15: a mutant that multiplied instead of summing reported 0 throughout).
    let tl = &report.train_loss;
    assert_eq!(tl.len(), report.epochs_run);
    assert!(tl.iter().all(|l| l.is_finite() && *l > 0.0) && tl[tl.len() - 1] < tl[0], "{}: {tl:?}", spec.label());
    (before, after, model, vm)
}

#[test]
fn a_short_training_run_lowers_the_validation_loss() {
    for spec in specs() {
        let (before, after, _, _) = short_run(&spec);
        assert!(after < 0.7 * before, "{}: validation loss {before:.4} → {after:.4}", spec.label());
    }
}

#[test]
fn a_non_finite_validation_loss_stops_training_even_when_the_training_loss_is_finite() {
    // The training windows are clean, one validation window holds a NaN: the first epoch's
    // training loss is finite and its validation loss is not, and that alone is divergence.
    let (xtr, ytr) = data(256, 0);
    let (mut xva, yva) = data(64, 10_000);
    xva[5] = f32::NAN;
    let tr = Data { x: &xtr, y: &ytr, input_dim: DIM, target_dim: 12 };
    let va = Data { x: &xva, y: &yva, input_dim: DIM, target_dim: 12 };
    let (model, vm) = build(&specs()[0], 7).unwrap();
    let cfg = TrainConfig { max_epochs: 3, patience: 3, ..TrainConfig::default() };
    let e = train(&model, &vm, tr, va, &cfg, 7, &ProgressBar::hidden()).unwrap_err().to_string();
    assert!(e.contains("diverged at epoch 1") && e.contains("validation loss NaN") && !e.contains("train loss NaN"), "{e}");
}

#[test]
fn vqvae_keeps_its_codebook_in_use() {
    let spec = ModelSpec::VqVae(VqVaeConfig { input_dim: DIM, code_dim: 3, n_codes: 16, codes_per_window: 1, ..VqVaeConfig::default() });
    let (_, _, model, _) = short_run(&spec);
    let Model::VqVae(m) = &model else { unreachable!() };
    let (x, _) = data(512, 0);
    let (used, perplexity) = m.usage(&t(&x, DIM)).unwrap();
    assert!(used >= 12, "dead-code restarts keep most of the 16 codes in use, got {used}");
    assert!(perplexity > 4.0, "perplexity {perplexity}");
}

#[test]
fn a_saved_model_reloads_with_identical_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (x, _) = data(33, 77);
    let x = t(&x, DIM);
    for spec in specs() {
        let (_, _, model, vm) = short_run(&spec);
        let norm = Normalizer { input_mean: vec![0.0; 18], input_std: vec![1.0; 18], target_mean: vec![0.0; 12], target_std: vec![1.0; 12], n_fit: 1 };
        let meta = CheckpointMeta { spec: spec.clone(), normalizer: norm, window: WindowConfig::default(), seed: 7, report: None, cutbench_version: "test".into() };
        let path = dir.path().join(spec.label().replace(' ', "_"));
        checkpoint::save(&path, &meta, &vm).unwrap();
        {
            // The weights get the permissions any new file gets (the user's umask), not 0600.
            use std::os::unix::fs::PermissionsExt;
            let mode = |f: &str| std::fs::metadata(path.join(f)).unwrap().permissions().mode() & 0o777;
            let fresh = path.join("fresh");
            std::fs::write(&fresh, "x").unwrap();
            assert_eq!(mode("model.safetensors"), mode("fresh"));
            std::fs::remove_file(&fresh).unwrap();
        }
        let (meta2, model2, _) = checkpoint::load(&path).unwrap();
        assert_eq!(meta2, meta);
        let out = |m: &Model| {
            let mut v = Vec::new();
            if let Some(l) = m.latent(&x).unwrap() {
                v.extend(l.flatten_all().unwrap().to_vec1::<f32>().unwrap());
            }
            if let Some(p) = m.predict(&x).unwrap() {
                v.extend(p.flatten_all().unwrap().to_vec1::<f32>().unwrap());
            }
            v
        };
        assert_eq!(out(&model), out(&model2), "{}", spec.label());
    }
}

#[test]
fn loading_a_broken_checkpoint_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("model.json"), "{ not json").unwrap();
    let e = match checkpoint::load(dir.path()) {
        Ok(_) => panic!("a broken checkpoint must not load"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("model.json"), "{e}");
}

#[test]
fn the_reported_training_loss_is_the_window_weighted_mean_over_the_epochs_batches() {
    // With a zero learning rate the weights never move, so an epoch's reported training loss is
    // the loss of the training windows, each window counted once: 300 windows in batches of
    // 128, 128 and 44 (the short last batch weighs 44/300, not a third). The LSTM's loss has no
    // sampling noise. (Issue 15: a mutant adding the batch size to each batch's loss, instead of
    // weighting by it, survived: its report was positive and fell like the real one.)
    let (xtr, ytr) = data(300, 0);
    let (xva, yva) = data(64, 10_000);
    let tr = Data { x: &xtr, y: &ytr, input_dim: DIM, target_dim: 12 };
    let va = Data { x: &xva, y: &yva, input_dim: DIM, target_dim: 12 };
    let spec = ModelSpec::Lstm(LstmConfig { history_steps: H, ..LstmConfig::default() });
    let (model, vm) = build(&spec, 3).unwrap();
    let want = evaluate_loss(&model, tr).unwrap();
    let cfg = TrainConfig { max_epochs: 2, patience: 5, batch_size: 128, learning_rate: 0.0 };
    let report = train(&model, &vm, tr, va, &cfg, 3, &ProgressBar::hidden()).unwrap();
    assert_eq!(report.train_loss.len(), 2);
    for l in &report.train_loss {
        assert!((l - want).abs() < 1e-5 * want, "reported {l}, the training windows' loss {want}");
    }
}
