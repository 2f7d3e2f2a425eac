//! The ablation: the probes on inputs with known answers, the parameter families as sampled,
//! and `cutbench ablate` end to end on a tiny experiment.

mod common;

use cutbench::sim::generate::Plan;
use cutbench::sim::scenario::{family_values, FAMILIES};
use cutbench::sim2real::ablate::{group_mean_r2, ridge_r2, AblateConfig};
use rand::{RngExt, SeedableRng};
use std::path::{Path, PathBuf};

fn project(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// 40 "cuts" of 10 rows, 3 features; the cut number is the group, odd/even cuts the folds.
fn toy(noise: f64, signal: bool) -> (Vec<f64>, Vec<f64>, Vec<bool>, Vec<u32>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (mut x, mut y, mut fold, mut group) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for cut in 0..40u32 {
        for _ in 0..10 {
            let f: [f64; 3] = [rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>()];
            x.extend_from_slice(&f);
            let e = noise * (rng.random::<f64>() - 0.5);
            y.push(if signal { 2.0 * f[0] - f[1] + 5.0 + e } else { e });
            fold.push(cut % 2 == 0);
            group.push(cut);
        }
    }
    (x, y, fold, group)
}

#[test]
fn the_ridge_probe_finds_a_linear_signal_and_not_noise() {
    let (x, y, fold, group) = toy(0.01, true);
    let r = ridge_r2(&x, 3, &y, &fold, &group).unwrap();
    assert!(r > 0.99, "linear signal: R² {r}");
    let (x, y, fold, group) = toy(1.0, false);
    let r = ridge_r2(&x, 3, &y, &fold, &group).unwrap();
    assert!(r < 0.05 && r > -0.2, "pure noise: R² {r}");
    // A constant target or a single fold has no R².
    assert_eq!(ridge_r2(&x, 3, &vec![1.0; y.len()], &fold, &group), None);
    assert_eq!(ridge_r2(&x, 3, &y, &vec![true; y.len()], &group), None);
}

#[test]
fn the_specimen_baseline_explains_exactly_the_between_group_part() {
    let group: Vec<u32> = (0..40).map(|i| i % 4).collect();
    let fold: Vec<bool> = (0..40).map(|i| (i / 4) % 2 == 0).collect();
    let y: Vec<f64> = group.iter().map(|&g| g as f64 * 3.0).collect();
    assert!((group_mean_r2(&group, &y, &fold).unwrap() - 1.0).abs() < 1e-12);
    // Adding within-group noise that averages out per fold: R² = between / total variance.
    let y2: Vec<f64> = y.iter().enumerate().map(|(i, v)| v + if i % 8 < 4 { 1.0 } else { -1.0 }).collect();
    let r = group_mean_r2(&group, &y2, &fold).unwrap();
    // Each fold holds all +1 or all −1 offsets (fold = (i/4)%2, offset = (i%8)<4): the other
    // fold's mean is off by 2, so SSE = 4 per row; the variance is var{0, 3, 6, 9} + 1 = 12.25.
    assert!((r - (1.0 - 4.0 / 12.25)).abs() < 1e-9, "{r}");
}

#[test]
fn each_family_draws_its_own_parameters_and_only_those() {
    let base = Plan::load(&project("scenarios/paper_twin.toml"), None).unwrap();
    let specimen = &base.specimens[0];
    for fam in FAMILIES {
        let mut s = base.scenario.clone();
        s.randomize = vec![fam.to_string()];
        let eps: Vec<_> = (1..=4).map(|r| s.sample_episode(&base.catalogue, specimen, r)).collect();
        assert!(!family_values(&eps[0], fam).is_empty(), "{fam} lists no parameters");
        let varies = |f: &str| (0..family_values(&eps[0], f).len()).any(|k| eps.iter().any(|e| family_values(e, f)[k].value != family_values(&eps[0], f)[k].value));
        assert!(varies(fam), "{fam}: randomised alone, none of its parameters varies");
        for other in FAMILIES.iter().filter(|o| **o != fam) {
            // Geometry's start z moves with the slice (not a random draw); it is not listed.
            assert!(!varies(other), "{fam} randomised alone, yet {other}'s parameters vary");
        }
    }
    assert!(family_values(&base.scenario.sample_episode(&base.catalogue, specimen, 1), "no_such_family").is_empty());
}

fn write_experiment(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("ablate.toml");
    let sc = project("scenarios");
    std::fs::write(
        &p,
        format!(
            "name = \"tiny\"\nbase = \"{}\"\nfamilies = [\"contact_stiffness\"]\nspecimens = [1, 12]\nrepetitions = 3\nseeds = [0]\nfraction = 1.0\nvae_latent_dim = 3\nvae_beta = 0.01\n{extra}[train]\nmax_epochs = 2\npatience = 2\n[fine_tune]\nmax_epochs = 2\npatience = 2\n",
            sc.join("paper_twin.toml").display(),
        ),
    )
    .unwrap();
    p
}

fn ablate(experiment: &Path, real: &Path, out: &Path, threads: &str) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_cutbench"))
        .args(["ablate", "--no-progress", "--threads", threads, "--scenario"])
        .arg(experiment)
        .arg("--real")
        .arg(real)
        .arg("--out")
        .arg(out)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

#[test]
fn ablate_runs_end_to_end_with_stable_keys_and_same_bytes_for_any_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let real = d.path().join("real");
    common::write_dataset(&real, &[(1, 0, 0), (12, 3, 1)], 6, 40);
    let exp = write_experiment(d.path(), "");
    let out = d.path().join("out");
    let o = ablate(&exp, &real, &out, "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("results.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let labels: Vec<&str> = json["datasets"].as_array().unwrap().iter().map(|d| d["label"].as_str().unwrap()).collect();
    assert_eq!(labels, ["base", "alone-contact_stiffness", "without-contact_stiffness"]);
    assert_eq!(json["datasets"][2]["randomize"].as_array().unwrap().len(), FAMILIES.len() - 1);
    assert!(json["datasets"].as_array().unwrap().iter().all(|d| d["episodes"] == 6));
    let r2 = &json["r2"][0];
    assert_eq!((r2["family"].as_str(), r2["parameter"].as_str(), r2["log10"].as_bool()), (Some("contact_stiffness"), Some("kp_n_per_m2"), Some(true)));
    assert!(r2["r2_latent"]["mean"].is_number());
    for m in ["cutting", "material", "thickness", "prediction"] {
        assert!(json["f1"]["base"][m]["mean"].is_number() && json["f1"]["real_only"][m]["mean"].is_number(), "f1.*.{m}");
        let delta = json["delta"]["contact_stiffness"][m]["mean"].as_f64().unwrap();
        let (w, b) = (json["f1"]["without"]["contact_stiffness"][m]["mean"].as_f64().unwrap(), json["f1"]["base"][m]["mean"].as_f64().unwrap());
        assert!((delta - (w - b)).abs() < 1e-12, "delta.{m} is without − base");
        for e in [&json["f1"]["base"][m], &json["delta"]["contact_stiffness"][m]] {
            assert!(e["ci95"]["lo"].as_f64().unwrap_or_else(|| panic!("{m}: {e}")) <= e["ci95"]["hi"].as_f64().unwrap() && e["std"].as_f64().unwrap() >= 0.0, "{m}: {e}");
        }
    }
    assert!(out.join("r2.png").is_file() && out.join("delta_f1.png").is_file() && out.join("results.md").is_file());
    // One thread, a fresh folder: the same bytes.
    let out1 = d.path().join("out1");
    let o = ablate(&exp, &real, &out1, "1");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text1 = std::fs::read_to_string(out1.join("results.json")).unwrap().replace(&out1.display().to_string(), &out.display().to_string());
    assert_eq!(text1, text);
}

#[test]
fn a_bad_experiment_names_the_file_and_field() {
    let d = tempfile::tempdir().unwrap();
    let exp = write_experiment(d.path(), "");
    let text = std::fs::read_to_string(&exp).unwrap();
    std::fs::write(&exp, text.replace("fraction = 1.0", "fraction = 0.0")).unwrap();
    let e = AblateConfig::from_file(&exp).unwrap_err().to_string();
    assert!(e.contains("ablate.toml") && e.contains("fraction"), "{e}");
    std::fs::write(&exp, text.replace("repetitions = 3", "repetitions = 2")).unwrap();
    let e = AblateConfig::from_file(&exp).unwrap_err().to_string();
    assert!(e.contains("repetitions") && e.contains(">= 3"), "{e}");
    std::fs::write(&exp, text.replace("families = [\"contact_stiffness\"]", "families = [\"stiffness\"]")).unwrap();
    let e = AblateConfig::from_file(&exp).unwrap_err().to_string();
    assert!(e.contains("families") && e.contains("`stiffness`") && e.contains("contact_stiffness"), "{e}");
    // A missing real dataset is reported before anything is generated.
    std::fs::write(&exp, &text).unwrap();
    let out = d.path().join("out0");
    let o = ablate(&exp, &d.path().join("no_such_root"), &out, "1");
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no_such_root"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.join("data").exists(), "nothing generated without real data");
    // A base that does not randomise the ablated family is refused before anything runs.
    let base = d.path().join("scenarios");
    std::fs::create_dir_all(&base).unwrap();
    let fixed = std::fs::read_to_string(project("scenarios/paper_twin.toml"))
        .unwrap()
        .replace("randomize = [\"contact_stiffness\", ", "randomize = [")
        .replace("specimens_dir = \"../specimens\"", &format!("specimens_dir = \"{}\"", project("specimens").display()))
        .replace("urdf = \"../robots/", &format!("urdf = \"{}/robots/", env!("CARGO_MANIFEST_DIR")))
        .replace("identified = \"../robots/", &format!("identified = \"{}/robots/", env!("CARGO_MANIFEST_DIR")));
    std::fs::write(base.join("base.toml"), fixed).unwrap();
    std::fs::write(&exp, text.replace(&project("scenarios/paper_twin.toml").display().to_string(), &base.join("base.toml").display().to_string())).unwrap();
    let out = d.path().join("out");
    let o = ablate(&exp, d.path(), &out, "1");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("base.toml (family contact_stiffness)") && err.contains("does not randomise `contact_stiffness`"), "{err}");
    assert!(!out.join("data").exists(), "nothing generated before the check");
}
