//! `cutbench reproduce` end to end: on a tiny fixture dataset (results.json keys, files,
//! byte-identical reruns, bad scenario files), and the `--quick` mode on the real dataset with
//! one and two threads (byte-identical results whatever the thread count).

mod common;

use std::path::Path;
use std::process::Command;

fn cutbench() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cutbench"))
}

const TINY: &str = r#"
name = "tiny"
seed = 3
[window]
history_steps = 3
[train]
max_epochs = 3
patience = 2
[vae]
latent_sizes = [2, 3]
betas = [0.1]
decoders = ["reconstruction", "both"]
[vqvae]
grid = [[2, 4]]
codes_per_window = [1]
decoders = ["prediction"]
[lstm]
enabled = true
"#;

fn run(root: &Path, out: &Path, scenario: &Path, extra: &[&str], threads: &str) -> std::process::Output {
    let mut c = cutbench();
    c.args(["reproduce", "--no-progress", "--real"]).arg(root).arg("--out").arg(out).arg("--scenario").arg(scenario);
    c.args(extra).env("RAYON_NUM_THREADS", threads);
    c.output().unwrap()
}

#[test]
fn tiny_reproduction_writes_every_result_with_stable_keys() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("real");
    common::write_dataset(&root, &[(1, 0, 0), (2, 1, 1), (3, 2, 3)], 5, 30);
    let scenario = d.path().join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    let out = d.path().join("out");
    let o = run(&root, &out, &scenario, &["--protocol", "by-cut"], "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["protocol"], "by-cut");
    assert_eq!(json["seed"], 3);
    assert_eq!(json["window"]["history_steps"], 3);
    for task in ["cutting", "material", "thickness"] {
        for model in ["vae", "vqvae", "baseline"] {
            let e = &json["classification"][task][model];
            let f1 = e["f1"].as_f64().unwrap_or_else(|| panic!("classification.{task}.{model}.f1 missing"));
            assert!((0.0..=1.0).contains(&f1));
            let avg = e["averaging"].as_str().unwrap();
            assert_eq!(avg, if task == "cutting" { "binary" } else { "macro" });
            assert!(e.get("latent").is_some());
        }
    }
    for model in ["vae", "vqvae", "lstm"] {
        assert!(json["prediction"][model]["rmse"].as_f64().unwrap() > 0.0, "prediction.{model}.rmse");
    }
    assert_eq!(json["sweep"].as_array().unwrap().len(), 4 + 1 + 1);
    // By-cut: no cut shared between training and test.
    assert_eq!(json["data"]["cuts_shared_train_test"], 0);
    for f in ["results.md", "fig3a_vae_f1.png", "fig3b_vae_rmse.png", "fig3c_vae_pca.png", "fig4b_vqvae_rmse.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert!(out.join("models/vae_d2_b0.1_both/model.safetensors").is_file());
    assert!(out.join("models/vae_d2_b0.1_both/model.json").is_file());
    // The saved normaliser is the one fitted on exactly the training windows of the split.
    {
        use cutbench::dataset::{load_root, make_windows, split, Fractions, Normalizer, Protocol, WindowConfig};
        let (meta, _, _) = cutbench::models::checkpoint::load(&out.join("models/vae_d2_b0.1_both")).unwrap();
        let all = make_windows(&load_root(&root).unwrap(), &WindowConfig { history_steps: 3, ..WindowConfig::default() });
        let s = split(&all, Protocol::ByCut, Fractions::default(), 3);
        let fitted = Normalizer::fit(&all.subset(&s.train)).unwrap();
        assert_eq!(meta.normalizer, fitted, "the saved normaliser is not the training split's");
        assert_ne!(meta.normalizer, Normalizer::fit(&all).unwrap(), "the fixture cannot tell the training split from all windows");
    }
    // Same seed → same bytes, with a different thread count.
    let out2 = d.path().join("out2");
    let o = run(&root, &out2, &scenario, &["--protocol", "by-cut"], "1");
    assert!(o.status.success());
    assert_eq!(std::fs::read(out.join("results.json")).unwrap(), std::fs::read(out2.join("results.json")).unwrap());
    // Another seed changes the result.
    let out3 = d.path().join("out3");
    let o = run(&root, &out3, &scenario, &["--protocol", "by-cut", "--seed", "4"], "2");
    assert!(o.status.success());
    assert_ne!(std::fs::read(out.join("results.json")).unwrap(), std::fs::read(out3.join("results.json")).unwrap());
}

#[test]
fn random_protocol_warns_about_leakage_and_separate_test_root_works() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("real");
    common::write_dataset(&root, &[(1, 0, 0), (2, 1, 1)], 4, 25);
    let test_root = d.path().join("held_out");
    common::write_dataset(&test_root, &[(1, 0, 0), (2, 1, 1)], 1, 25);
    let scenario = d.path().join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    let out = d.path().join("random");
    let o = run(&root, &out, &scenario, &["--protocol", "random"], "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("inflates"));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert!(json["leakage"].as_str().unwrap().contains("inflated"));
    assert!(json["data"]["cuts_shared_train_test"].as_u64().unwrap() > 0);
    let out = d.path().join("held");
    let o = run(&root, &out, &scenario, &["--test", test_root.to_str().unwrap()], "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["data"]["n_cuts_per_split"]["test"], 2);
    // Folds work with a separate test root (every cut of --real in some fold) and under the
    // random protocol (folds over windows).
    for (name, extra) in [("held_folds", vec!["--test", test_root.to_str().unwrap(), "--folds", "2"]), ("random_folds", vec!["--protocol", "random", "--folds", "2"])] {
        let out = d.path().join(name);
        let o = run(&root, &out, &scenario, &extra, "2");
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
        assert_eq!(json["data"]["folds"], 2, "{name}");
        assert_eq!(json["classification"]["material"]["vae"]["folds"], 2, "{name}");
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.path().join("held_folds/results.json")).unwrap()).unwrap();
    let per_fold: Vec<u64> = json["data"]["val_cuts_per_fold"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(per_fold.iter().sum::<u64>(), 8, "all 8 cuts of --real are validated once: {per_fold:?}");
}

#[test]
fn bad_inputs_fail_cleanly_with_the_file_and_field() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("real");
    common::write_dataset(&root, &[(1, 0, 0), (2, 1, 1)], 4, 25);
    let out = d.path().join("out");
    for (text, needle) in [
        (TINY.replace("max_epochs = 3", "max_epochs = 0"), "train.max_epochs"),
        (TINY.replace("latent_sizes = [2, 3]", "latent_sizes = [0]"), "vae.latent_sizes"),
        (TINY.replace("[lstm]", "[lstm]\nhidden_size = 3"), "hidden_size"),
        (TINY.replace("grid = [[2, 4]]", "grid = [[2, 1]]"), "vqvae.grid"),
    ] {
        let scenario = d.path().join("bad.toml");
        std::fs::write(&scenario, text).unwrap();
        let o = run(&root, &out, &scenario, &[], "2");
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("bad.toml") && err.contains(needle), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.exists(), "a run rejected up front writes nothing");
    // Missing dataset root.
    let scenario = d.path().join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    let o = run(&d.path().join("absent"), &out, &scenario, &[], "2");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("absent") && err.contains("CUTBENCH_REAL_DATA"), "{err}");
}

#[test]
fn quick_mode_on_the_real_data_is_identical_with_one_and_two_threads() {
    let root = common::real_root();
    let d = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = d.path().join(format!("t{threads}"));
        let o = cutbench().args(["reproduce", "--quick", "--no-progress", "--real"]).arg(&root).arg("--out").arg(&out).env("RAYON_NUM_THREADS", threads).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        outs.push(std::fs::read(out.join("results.json")).unwrap());
    }
    assert_eq!(outs[0], outs[1], "results.json differs between 1 and 2 threads");
    let json: serde_json::Value = serde_json::from_slice(&outs[0]).unwrap();
    // 12 specimens, by-cut: every specimen has exactly one test cut whatever the repetition count.
    assert_eq!(json["data"]["n_cuts_per_split"]["test"], 12);
    // The cutting detector beats chance by a wide margin even in quick mode.
    assert!(json["classification"]["cutting"]["baseline"]["f1"].as_f64().unwrap() > 0.5);
    // Quick mode says it is a smoke test, in results.md and on stdout.
    let md = std::fs::read_to_string(d.path().join("t1/results.md")).unwrap();
    assert!(md.contains("Quick mode is a smoke test"), "{md}");
    // `export --format npz` of the real root holds exactly the windows this run trained on: the
    // same count per split, the same normaliser, the same normalised training inputs.
    let exp = d.path().join("npz");
    let o = cutbench().args(["export", "--format", "npz", "--root"]).arg(&root).arg("--out").arg(&exp).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let arrays: std::collections::BTreeMap<String, candle_core::Tensor> = candle_core::Tensor::read_npz(exp.join("windows.npz")).unwrap().into_iter().collect();
    let split: Vec<u8> = arrays["split"].to_vec1().unwrap();
    for (code, name) in [(0u8, "train"), (1, "val"), (2, "test")] {
        assert_eq!(split.iter().filter(|&&s| s == code).count() as u64, json["data"]["n_windows"][name].as_u64().unwrap(), "{name} windows");
    }
    let model = std::fs::read_dir(d.path().join("t1/models")).unwrap().next().unwrap().unwrap().path();
    let (meta, _, _) = cutbench::models::checkpoint::load(&model).unwrap();
    assert_eq!(arrays["input_mean"].to_vec1::<f64>().unwrap(), meta.normalizer.input_mean);
    assert_eq!(arrays["input_std"].to_vec1::<f64>().unwrap(), meta.normalizer.input_std);
    assert_eq!(arrays["target_std"].to_vec1::<f64>().unwrap(), meta.normalizer.target_std);
    use cutbench::dataset::{load_root, make_windows, split as split_windows, Fractions, Protocol, WindowConfig};
    let all = make_windows(&load_root(&root).unwrap(), &WindowConfig::default());
    let s = split_windows(&all, Protocol::ByCut, Fractions::default(), 0);
    let train_inputs = meta.normalizer.inputs(&all.subset(&s.train));
    let exported: Vec<f32> = arrays["inputs"].flatten_all().unwrap().to_vec1().unwrap();
    let per = exported.len() / split.len();
    let exported_train: Vec<f32> = split.iter().enumerate().filter(|(_, &c)| c == 0).flat_map(|(i, _)| exported[i * per..(i + 1) * per].to_vec()).collect();
    assert!(exported_train == train_inputs, "the exported training inputs differ from the ones reproduce trains on");
    assert!(!arrays.contains_key("contact"), "a real root has no ground-truth contact");
}

#[test]
fn k_fold_selection_keeps_each_cut_in_one_role_and_reports_intervals_over_cuts() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("real");
    common::write_dataset(&root, &[(1, 0, 0), (2, 1, 1), (3, 2, 3)], 6, 30);
    // The folds: test cuts as the single split's, every other cut validated in exactly one fold
    // and never trained on in that fold.
    {
        use cutbench::dataset::{load_root, make_windows, split, Fractions, Protocol, WindowConfig};
        use cutbench::reproduce::folds::folds;
        use std::collections::BTreeSet;
        let all = make_windows(&load_root(&root).unwrap(), &WindowConfig { history_steps: 3, ..WindowConfig::default() });
        let (test, fs) = folds(&all, Protocol::ByCut, 3, 3, false);
        assert_eq!(test, split(&all, Protocol::ByCut, Fractions::default(), 3).test);
        let cuts = |idx: &[usize]| -> BTreeSet<usize> { idx.iter().map(|&i| all.cut[i]).collect() };
        let test_cuts = cuts(&test);
        let mut validated = BTreeSet::new();
        for f in &fs {
            let (tr, va) = (cuts(&f.train), cuts(&f.val));
            assert!(tr.is_disjoint(&va) && tr.is_disjoint(&test_cuts) && va.is_disjoint(&test_cuts));
            assert_eq!(f.train.len() + f.val.len() + test.len(), all.len());
            for c in &va {
                assert!(validated.insert(*c), "cut {c} validated in two folds");
            }
            // Stratified: every fold validates on every specimen.
            assert_eq!(f.val.iter().map(|&i| all.specimen[i]).collect::<BTreeSet<_>>().len(), 3);
        }
        assert_eq!(validated.len() + test_cuts.len(), 18, "every cut has a role");
        assert_ne!(folds(&all, Protocol::ByCut, 3, 4, false).1, fs, "seeded");
    }
    let scenario = d.path().join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    let out = d.path().join("out");
    let o = run(&root, &out, &scenario, &["--folds", "3"], "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("results.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["data"]["folds"], 3);
    assert_eq!(json["data"]["val_cuts_per_fold"].as_array().unwrap().len(), 3);
    for task in ["cutting", "material", "thickness"] {
        for model in ["vae", "vqvae", "baseline"] {
            let e = &json["classification"][task][model];
            assert_eq!(e["folds"], 3, "{task}/{model}");
            let (f1, sd) = (e["f1"].as_f64().unwrap(), e["f1_std"].as_f64().unwrap());
            let ci = [e["f1_ci95"]["lo"].as_f64().unwrap(), e["f1_ci95"]["hi"].as_f64().unwrap()];
            assert!(sd >= 0.0 && ci[0] <= ci[1] && (0.0..=1.0).contains(&ci[0]) && (0.0..=1.0).contains(&ci[1]), "{task}/{model}: {e}");
            assert!(e["test_within_val_ci95"].is_boolean());
            for key in ["val_f1", "binary_f1", "macro_f1", "weighted_f1", "accuracy"] {
                let (lo, hi) = (e[format!("{key}_ci95")]["lo"].as_f64(), e[format!("{key}_ci95")]["hi"].as_f64());
                assert!(lo.unwrap() <= hi.unwrap() && e[format!("{key}_std")].as_f64().unwrap() >= 0.0 && e[key].is_number(), "{task}/{model}/{key}: {e}");
            }
            let headline = if task == "cutting" { "binary_f1" } else { "macro_f1" };
            assert_eq!(e["f1"], e[headline], "{task}/{model}: the headline is the {headline}");
            assert_eq!(e.get("minus_baseline").is_some(), model != "baseline", "{task}/{model}");
            if let Some(d) = e.get("minus_baseline") {
                let base = json["classification"][task]["baseline"]["f1"].as_f64().unwrap();
                assert!((d["mean"].as_f64().unwrap() - (f1 - base)).abs() < 1e-12, "{task}/{model}: minus_baseline is model − baseline");
                assert_eq!(d["significant"], d["ci95"]["lo"].as_f64().unwrap() > 0.0 || d["ci95"]["hi"].as_f64().unwrap() < 0.0);
            }
            // A chosen model's F1 is the mean of its fold models' test F1 (sweep entry).
            if model != "baseline" {
                let m = json["sweep"].as_array().unwrap().iter().find(|m| m["label"] == e["model"]).unwrap();
                let key = if task == "cutting" { "binary" } else { "macro_avg" };
                let folds: Vec<f64> = m["classification"][task]["folds"].as_array().unwrap().iter().map(|f| f["test"][key].as_f64().unwrap()).collect();
                assert_eq!(folds.len(), 3);
                assert!((f1 - folds.iter().sum::<f64>() / 3.0).abs() < 1e-12, "{task}/{model}: {f1} vs {folds:?}");
                // It is the family's model with the best mean validation F1 over the folds.
                let mean_val = |m: &serde_json::Value| m["classification"][task]["folds"].as_array().unwrap().iter().map(|f| f["val"][key].as_f64().unwrap()).sum::<f64>() / 3.0;
                let best = json["sweep"].as_array().unwrap().iter().filter(|o| o["family"] == model && o["classification"].get(task).is_some()).map(mean_val).fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(mean_val(m), best, "{task}/{model}: not the best mean validation F1");
            }
        }
    }
    for model in ["vae", "vqvae", "lstm", "persistence"] {
        let p = &json["prediction"][model];
        for key in ["rmse", "rmse_position_rad", "rmse_velocity_rad_per_s"] {
            let ci = &p[format!("{key}_ci95")];
            assert!(ci["lo"].as_f64().unwrap() <= ci["hi"].as_f64().unwrap() && p[format!("{key}_std")].as_f64().unwrap() >= 0.0, "{model}.{key}_ci95");
        }
        if model != "persistence" {
            let d = p["minus_persistence"]["mean"].as_f64().unwrap();
            let base = json["prediction"]["persistence"]["rmse"].as_f64().unwrap();
            assert!((d - (p["rmse"].as_f64().unwrap() - base)).abs() < 1e-12, "{model}: minus_persistence is model − persistence");
        }
    }
    // One training per fold, each checkpointed.
    for m in json["sweep"].as_array().unwrap() {
        assert_eq!(m["train"].as_array().unwrap().len(), 3, "{}", m["label"]);
    }
    for k in 1..=3 {
        assert!(out.join(format!("models/vae_d2_b0.1_both/fold-{k}/model.safetensors")).is_file());
    }
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("grouped 3-fold") && md.contains("Selection check"), "{md}");
    // Folds run in parallel; the bytes do not depend on it.
    let out1 = d.path().join("out1");
    let o = run(&root, &out1, &scenario, &["--folds", "3"], "1");
    assert!(o.status.success());
    assert_eq!(text, std::fs::read_to_string(out1.join("results.json")).unwrap(), "1 and 2 threads differ");
    // --folds 0 is refused.
    let o = run(&root, &d.path().join("bad"), &scenario, &["--folds", "0"], "2");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--folds 0"));
}
