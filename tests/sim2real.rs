//! The sim-to-real measurements on inputs with known answers: Wasserstein distance, AUC, the
//! label study's lag detection, and the gap of a dataset against itself.

mod common;

use cutbench::eval::distance::{auc, wasserstein1};
use cutbench::sim2real::{gap, labels};

#[test]
fn wasserstein_distance_by_hand() {
    assert_eq!(wasserstein1(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(0.0));
    // A shift by d moves the distribution by exactly d.
    assert!((wasserstein1(&[0.0, 0.5, 4.0], &[-1.5, -1.0, 2.5]).unwrap() - 1.5).abs() < 1e-12);
    // Different sizes: {0, 1} vs {0}: half the mass moves by 1.
    assert!((wasserstein1(&[0.0, 1.0], &[0.0]).unwrap() - 0.5).abs() < 1e-12);
    // {0} vs {1, 1, 1}: everything moves by 1.
    assert!((wasserstein1(&[0.0], &[1.0, 1.0, 1.0]).unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(wasserstein1(&[], &[1.0]), None);
}

#[test]
fn auc_by_hand() {
    assert_eq!(auc(&[0.1, 0.2, 0.8, 0.9], &[false, false, true, true]), Some(1.0));
    assert_eq!(auc(&[0.9, 0.8, 0.2, 0.1], &[false, false, true, true]), Some(0.0));
    assert_eq!(auc(&[0.5, 0.5, 0.5, 0.5], &[false, true, false, true]), Some(0.5));
    assert_eq!(auc(&[0.5, 0.7], &[true, true]), None);
    // Unequal classes (2 positives, 3 negatives: 6 pairs, where 2 × 2 = 2 + 2 let a wrong
    // normaliser through): 0.4 beats two negatives, 0.9 all three.
    let a = auc(&[0.1, 0.4, 0.5, 0.3, 0.9], &[false, true, false, false, true]).unwrap();
    assert!((a - 5.0 / 6.0).abs() < 1e-12, "{a}");
}

#[test]
fn label_study_finds_the_flags_lag() {
    // Ground truth on rows 10..20 of a 40-row cut; the flag is the same band 2 rows late.
    let truth: Vec<bool> = (0..40).map(|i| (10..20).contains(&i)).collect();
    let flag: Vec<bool> = (0..40).map(|i| (12..22).contains(&i)).collect();
    let a = labels::agreement(&[(truth, flag)]);
    assert!((a.precision - 0.8).abs() < 1e-12 && (a.recall - 0.8).abs() < 1e-12, "{a:?}");
    assert_eq!(a.best_lag_rows, 2);
    assert!((a.f1_at_best_lag - 1.0).abs() < 1e-12);
}

#[test]
fn a_dataset_has_no_gap_to_itself() {
    let d = tempfile::tempdir().unwrap();
    common::write_dataset(d.path(), &[(1, 0, 0), (2, 1, 1)], 4, 30);
    let ds = cutbench::dataset::load_root(d.path()).unwrap();
    let g = gap::gap(&ds, &ds, 0, 400).unwrap();
    for phases in g.w1.values() {
        for v in phases.values() {
            assert!(v.iter().all(|&x| x == 0.0), "{v:?}");
        }
    }
    assert_eq!(g.w1_episode_rows, 0.0);
    let (even, odd) = gap::halves(&ds);
    assert_eq!((even.cuts.len(), odd.cuts.len()), (4, 4));
    assert!(even.cuts.iter().all(|c| c.repetition % 2 == 1), "even positions are repetitions 1, 3");
}

#[test]
fn the_gap_classifier_names_the_channel_that_gives_a_root_away() {
    // Two roots alike but for a 2 N·m offset on j6's torque: separable with every channel and
    // with the torque alone, not with the position or the velocity alone.
    let d = tempfile::tempdir().unwrap();
    common::write_dataset(d.path(), &[(1, 0, 0), (2, 1, 1)], 6, 40);
    let a = cutbench::dataset::load_root(d.path()).unwrap();
    let mut b = a.clone();
    for c in &mut b.cuts {
        c.torque_nm.iter_mut().for_each(|t| t[5] += 2.0);
    }
    let g = gap::gap(&a, &b, 0, 400).unwrap();
    let by = |ch: &str| g.classifier_auc_by_channel[ch].expect("windows on both sides");
    assert!(g.classifier_auc.unwrap() > 0.95, "{:?}", g.classifier_auc);
    assert!(by("torque") > 0.95, "{:?}", g.classifier_auc_by_channel);
    for ch in ["position", "velocity"] {
        assert!((by(ch) - 0.5).abs() < 0.1, "{ch}: {:?}", g.classifier_auc_by_channel);
    }
    assert!(gap::markdown(&g, &g).contains("| the same, torque alone |"));
}

#[test]
fn fractions_are_whole_cuts_stratified_seeded_and_nested() {
    use cutbench::dataset::{load_root, make_windows, split, Fractions, Protocol, WindowConfig};
    use cutbench::sim2real::curves::fraction_windows;
    let d = tempfile::tempdir().unwrap();
    common::write_dataset(d.path(), &[(1, 0, 0), (2, 1, 1), (3, 2, 3)], 10, 20);
    let ds = load_root(d.path()).unwrap();
    let w = make_windows(&ds, &WindowConfig::default());
    let s = split(&w, Protocol::ByCut, Fractions::default(), 0);
    let cuts_of = |idx: &[usize]| {
        let mut c: Vec<usize> = idx.iter().map(|&i| w.cut[i]).collect();
        c.dedup();
        c.sort_unstable();
        c.dedup();
        c
    };
    let train_cuts = cuts_of(&s.train).len(); // 8 per specimen
    assert_eq!(train_cuts, 24);
    let f25 = fraction_windows(&w, &s.train, 0.25, 7);
    let f50 = fraction_windows(&w, &s.train, 0.5, 7);
    let f100 = fraction_windows(&w, &s.train, 1.0, 7);
    assert_eq!(f100, s.train, "100 % is the whole training split");
    assert!(fraction_windows(&w, &s.train, 0.0, 7).is_empty());
    // Whole cuts: every window of a chosen cut is chosen.
    for &c in &cuts_of(&f25) {
        let all: Vec<usize> = s.train.iter().copied().filter(|&i| w.cut[i] == c).collect();
        assert!(all.iter().all(|i| f25.contains(i)));
    }
    // Stratified: round(0.25 · 8) = 2 cuts of each specimen.
    for spec in [1, 2, 3] {
        let n = cuts_of(&f25).iter().filter(|&&c| ds.cuts[c].specimen == spec).count();
        assert_eq!(n, 2, "specimen {spec}");
    }
    // Nested and seeded.
    assert!(cuts_of(&f25).iter().all(|c| cuts_of(&f50).contains(c)));
    assert_eq!(f25, fraction_windows(&w, &s.train, 0.25, 7));
    assert_ne!(cuts_of(&f25), cuts_of(&fraction_windows(&w, &s.train, 0.25, 8)));
}

#[test]
fn sim2real_runs_end_to_end_with_stable_keys() {
    let d = tempfile::tempdir().unwrap();
    let (real, syn) = (d.path().join("real"), d.path().join("syn"));
    common::write_dataset(&real, &[(1, 0, 0), (2, 1, 1)], 6, 30);
    common::write_dataset(&syn, &[(1, 0, 0), (2, 1, 1), (3, 2, 3)], 5, 30);
    let scenario = d.path().join("s.toml");
    std::fs::write(
        &scenario,
        "name = \"tiny\"\nseeds = [0, 1]\nfractions = [0.0, 0.5, 1.0]\nvae_latent_dim = 3\nvae_beta = 0.01\nvqvae_code = [2, 4, 1]\nlstm = true\n[window]\nhistory_steps = 3\n[train]\nmax_epochs = 2\npatience = 2\n[fine_tune]\nmax_epochs = 2\npatience = 2\n",
    )
    .unwrap();
    // A window of 3 rows, not the default 5: every model, the LSTM included, is built for the
    // experiment's window (issue 15: an LSTM left at the default history survived).
    let run = |out: &std::path::Path, threads: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_cutbench"))
            .args(["sim2real", "--no-progress", "--synthetic"])
            .arg(&syn)
            .arg("--real")
            .arg(&real)
            .arg("--scenario")
            .arg(&scenario)
            .arg("--out")
            .arg(out)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let out = d.path().join("out");
    run(&out, "2");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    for task in ["cutting", "material", "thickness", "prediction"] {
        for regime in ["synthetic_only", "pretrained"] {
            let m = &json["curves"][task][regime]["0"];
            assert!(m["mean"].is_number() && m["std"].is_number(), "curves.{task}.{regime}[0] = {m}");
        }
        assert!(json["curves"][task]["real_only"]["0.5"]["mean"].is_number());
        assert!(json["curves"][task]["real_only"].get("0").is_none(), "no real-only model at fraction 0");
        // Every cell carries the seed std and an interval over the test cuts; the paired
        // difference's mean is the difference of the means.
        let model = if task == "prediction" { "lstm" } else { "vae" };
        let cell = |regime: &str| json["by_model"][model][task][regime]["0.5"].clone();
        let (pre, real) = (cell("pretrained"), cell("real_only"));
        for c in [&pre, &real] {
            let (lo, hi) = (c["ci95"]["lo"].as_f64().unwrap(), c["ci95"]["hi"].as_f64().unwrap());
            assert!(lo <= hi && c["runs"] == 2 && c["cuts"] == 2, "{task}: {c}");
        }
        let d = &json["differences"][model][task]["pretrained_minus_real_only"]["0.5"];
        assert!((d["mean"].as_f64().unwrap() - (pre["mean"].as_f64().unwrap() - real["mean"].as_f64().unwrap())).abs() < 1e-12, "{task}: {d}");
        assert!(d["ci95"]["lo"].as_f64().unwrap() <= d["ci95"]["hi"].as_f64().unwrap());
    }
    assert!(out.join("curves_vae.png").is_file() && out.join("results.md").is_file());
    assert!(std::fs::read_to_string(out.join("results.md")).unwrap().contains("Δ pretrained − real only"));
    // Models and seeds train in parallel; one thread gives the same bytes.
    let out1 = d.path().join("out1");
    run(&out1, "1");
    assert_eq!(std::fs::read(out.join("results.json")).unwrap(), std::fs::read(out1.join("results.json")).unwrap(), "1 and 2 threads differ");
}

#[test]
fn every_shipped_experiment_file_parses() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&p).unwrap();
        if name.starts_with("sim2real") {
            cutbench::sim2real::curves::Sim2RealConfig::parse(&text, &p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        } else if name.starts_with("reproduce_") {
            cutbench::reproduce::ReproduceConfig::parse(&text, &p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        } else if name.starts_with("ablate") {
            let c = cutbench::sim2real::ablate::AblateConfig::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(c.base.is_file() && c.scenarios.iter().all(|s| s.is_file()), "{name} names a missing scenario");
            n += 1;
        }
    }
    assert_eq!(n, 7, "reproduce_{{paper,quick,window}}, sim2real{{,_quick}} and ablate{{,_quick}}");
    let bad = cutbench::sim2real::curves::Sim2RealConfig::parse(&cutbench::sim2real::curves::QUICK.replace("fractions = [0.0, 0.25, 1.0]", "fractions = [0.0, 1.5]"), std::path::Path::new("s.toml"));
    let e = bad.unwrap_err().to_string();
    assert!(e.contains("s.toml") && e.contains("fractions") && e.contains("1.5"), "{e}");
    // A fraction listed twice (-0 is 0) would be scored once under one key: refused.
    let twice =
        cutbench::sim2real::curves::Sim2RealConfig::parse(&cutbench::sim2real::curves::QUICK.replace("fractions = [0.0, 0.25, 1.0]", "fractions = [0.0, 0.25, -0.0]"), std::path::Path::new("s.toml"));
    let e = twice.unwrap_err().to_string();
    assert!(e.contains("fractions") && e.contains("twice") && e.contains("entry 3"), "{e}");
}

#[test]
fn a_bag_written_by_the_test_reads_back() {
    use cutbench::sim2real::bag::{read_bag, write_bag, Bag, JointState};
    let d = tempfile::tempdir().unwrap();
    let bag = Bag {
        commands: (0..50).map(|i| (100.0 + i as f64 * 0.01, [0.0, -0.05 * (i % 3) as f64, 0.01, 0.0, 0.5, 0.0])).collect(),
        joint_commands: Vec::new(),
        joint_states: (0..5)
            .map(|i| JointState {
                time_s: 100.0 + i as f64 * 0.1,
                position_rad: [4.3, 3.3, 2.3, 5.2, 2.5, -1.0 + i as f64 * 0.01],
                velocity_rad_per_s: [0.0, 0.01, -0.02, 0.0, 0.0, 0.1],
                effort_nm: [-0.4, -10.2, 7.7, -0.3, 0.0, -0.9],
            })
            .collect(),
    };
    let p = d.path().join("cut.bag");
    write_bag(&p, &bag).unwrap();
    let back = read_bag(&p).unwrap();
    assert_eq!(back.joint_states, bag.joint_states);
    assert_eq!(back.commands.len(), 50);
    for ((t0, c0), (t1, c1)) in bag.commands.iter().zip(&back.commands) {
        assert!((t0 - t1).abs() < 1e-6);
        for k in 0..6 {
            assert!((c0[k] - c1[k]).abs() < 1e-7, "f32 round trip");
        }
    }
    std::fs::write(d.path().join("junk.bag"), b"#ROSBAG V1.2\n").unwrap();
    let e = read_bag(&d.path().join("junk.bag")).unwrap_err().to_string();
    assert!(e.contains("junk.bag"), "{e}");
}

#[test]
fn the_real_bags_hold_commands_and_joint_states_matching_the_csv() {
    use cutbench::sim2real::bag::read_bag;
    let root = common::real_root();
    let bag = read_bag(&root.join("robot_data/cut_1/cut_1_1.bag")).unwrap();
    // ~100 Hz commands and ~10 Hz joint states over ~23 s (real_cuts.md §1).
    assert!(bag.commands.len() > 1000, "{} commands", bag.commands.len());
    assert!((150..300).contains(&bag.joint_states.len()), "{} joint states", bag.joint_states.len());
    assert!(bag.commands.iter().any(|(_, c)| c[1] < -0.01), "the operator feeds along −y");
    // The CSV's first row is a joint state of the bag (bit-exact export).
    let cut = cutbench::dataset::loader::load_cut(&root.join("data/cut_1/cut_1_1"), 1, 1).unwrap();
    let first = cut.position_rad[0];
    assert!(bag.joint_states.iter().any(|js| js.position_rad == first), "CSV row 0 not found in the bag");
}

/// Replays the real bag of cut_C_R with `paper_twin` as `edit` leaves it.
fn replay_real_cut(specimen: u32, repetition: u32, edit: impl FnOnce(&mut cutbench::sim::generate::Plan)) -> cutbench::sim2real::replay::Replayed {
    let path = common::real_root().join(format!("robot_data/cut_{specimen}/cut_{specimen}_{repetition}.bag"));
    let bag = cutbench::sim2real::bag::read_bag(&path).unwrap();
    let mut plan = cutbench::sim::generate::Plan::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper_twin.toml"), None).unwrap();
    edit(&mut plan);
    let spec = plan.catalogue.specimens().into_iter().find(|s| s.number == specimen).unwrap();
    cutbench::sim2real::replay::replay(&plan, &bag, &spec, repetition, &path).unwrap()
}

#[test]
fn replaying_a_real_bag_tracks_the_recorded_arm() {
    // cut_4_2 with the identified arm: measured RMSE (free motion, outside the cut phase) j1
    // position 0.005 rad, j2 0.007 rad, j2 torque 0.54 N·m; the
    // bounds leave room for model changes but fail if the replay loses the trajectory.
    let r = replay_real_cut(4, 2, |_| ());
    let rmse = r.errors.rmse();
    assert!(rmse["position"]["free"][0] < 0.03, "{:?}", rmse["position"]["free"]);
    assert!(rmse["position"]["free"][1] < 0.03, "{:?}", rmse["position"]["free"]);
    assert!(rmse["torque"]["free"][1] < 2.0, "{:?}", rmse["torque"]["free"]);
    // Phases: cut_4_2 has 17 flagged rows, 45 more in its cut phase, 27 outside it.
    assert!(r.errors.rows["contact"] > 5 && r.errors.rows["free"] > 20 && r.errors.rows["cut_unflagged"] > 20, "{:?}", r.errors.rows);
    assert_eq!(r.recorded.len(), r.simulated.len());
    // The replayed arm carries the blade sideways as the real one did under the same commands:
    // cut_4_2's blade crosses 72 mm of base x over its flagged span, recorded and simulated.
    let a = r.across_feed.expect("cut_4_2 has a flagged span");
    assert!((a.recorded.range_m - 0.0722).abs() < 0.0005, "{a:?}");
    assert!((a.simulated.range_m / a.recorded.range_m - 1.0).abs() < 0.25 && (a.simulated.speed_m_per_s / a.recorded.speed_m_per_s - 1.0).abs() < 0.25, "{a:?}");
}

#[test]
fn a_replay_predicts_the_expected_reading_whatever_the_sensor_noise() {
    // The simulated readings of a replay are the sensor model's expected reading: a scenario
    // with ten times the white noise, drift and running noise replays the same torques, to the bit.
    let run = |noise_scale: f64| {
        replay_real_cut(7, 2, |plan| {
            let s = &mut plan.scenario.sensor;
            for v in [&mut s.torque_noise_nm, &mut s.torque_drift_nm, &mut s.torque_noise_running_nm, &mut s.torque_noise_per_speed, &mut s.velocity_noise_rad_per_s] {
                *v = v.map(|x| x * noise_scale + 0.05 * (noise_scale - 1.0));
            }
        })
    };
    let (a, b) = (run(1.0), run(10.0));
    assert!(a.simulated.len() > 50);
    assert_eq!(a.simulated.torque_nm, b.simulated.torque_nm);
    assert_eq!(a.simulated.velocity_rad_per_s, b.simulated.velocity_rad_per_s);
    // And the row-to-row variation it reports is the recorded readings' (the same in both).
    assert_eq!(a.errors.torque_variation, b.errors.torque_variation);
    let pairs: f64 = a.errors.torque_variation.sums[5].iter().map(|s| s[0]).sum();
    assert!(pairs > 10.0, "free-motion row pairs of cut_7_2: {pairs}");
}

#[test]
fn the_reading_variation_fit_recovers_a_known_noise_line() {
    // Recorded row changes carry white noise of std `0.05 + 0.4 |q̇|` (plus parked noise 0.02)
    // beyond the simulated ones; the fit finds the line.
    use cutbench::sim2real::reading_variation::{fit_line, KnownVariation, Sums};
    use rand_distr::{Distribution, Normal};
    let mut rng = cutbench::seed::rng(11, "variation-fit");
    let mut sums = Sums::default();
    let (a, b, parked) = (0.05, 0.4, 0.02);
    for k in 0..60_000 {
        let speed = (k % 400) as f64 / 1000.0;
        let dyn_change: f64 = Normal::new(0.0, 0.1).unwrap().sample(&mut rng);
        let sigma = (parked * parked + (a + b * speed).powi(2)).sqrt();
        // A row change of white noise of std σ has std σ√2.
        let noise: f64 = Normal::new(0.0, sigma * 2f64.sqrt()).unwrap().sample(&mut rng);
        let sim_change: f64 = Normal::new(0.0, 0.1).unwrap().sample(&mut rng);
        sums.add(0, speed, dyn_change + noise, sim_change);
    }
    let report = sums.report(&KnownVariation { parked_nm: [parked; 6], drift_row_nm: [0.0; 6] });
    let j = &report[0];
    assert!((j.running_nm - a).abs() < 0.012 && (j.per_speed - b).abs() < 0.05, "fitted {} + {} per rad/s, expected {a} + {b}", j.running_nm, j.per_speed);
    // Bins are by speed and carry every pair.
    assert_eq!(j.bins.iter().map(|b| b.pairs).sum::<usize>(), 60_000);
    assert!(j.bins.windows(2).all(|w| w[0].mean_speed_rad_per_s < w[1].mean_speed_rad_per_s));
    // A joint without pairs has no bins; one speed alone fits a level, no slope.
    assert!(report[1].bins.is_empty());
    let one: Vec<_> = j.bins.iter().filter(|b| b.pairs >= 30).take(1).cloned().collect();
    let (level, slope) = fit_line(&one);
    assert_eq!(slope, 0.0);
    assert!((level - one[0].excess_nm.max(0.0)).abs() < 1e-12);
    // A simulation that varies more than the recording needs no noise: the line is zero.
    let mut louder = Sums::default();
    for k in 0..1000 {
        louder.add(2, 0.05, 0.1 * ((k % 3) as f64 - 1.0), 0.3 * ((k % 3) as f64 - 1.0));
    }
    let r = louder.report(&KnownVariation::none());
    assert!(r[2].bins[0].excess_nm < 0.0);
    assert_eq!((r[2].running_nm, r[2].per_speed), (0.0, 0.0));
}

#[test]
fn the_reading_variation_fit_does_not_count_the_drifting_model_error_twice() {
    // Recorded readings carry a drifting model error (unit Ornstein–Uhlenbeck × 0.22 N·m,
    // correlation 1 s, as `[sensor] torque_drift_nm` models it) and white noise 0.05 + 0.4 |q̇|;
    // the generated readings get the drift anyway, so the fit must find the white noise alone.
    use cutbench::sim2real::reading_variation::{KnownVariation, Sums};
    use rand_distr::{Distribution, Normal, StandardNormal};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/smoke.toml");
    let mut scenario = cutbench::sim::scenario::Scenario::parse(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
    scenario.sensor.torque_drift_nm = [0.22; 6];
    scenario.sensor.torque_drift_corr_s = 1.0;
    scenario.sensor.torque_noise_nm = [0.0; 6];
    let known = KnownVariation::of_scenario(&scenario);
    let share = (1.0 - (-0.1f64).exp()).sqrt();
    assert!((known.drift_row_nm[0] - 0.22 * share).abs() < 1e-12 && (0.30..0.32).contains(&share), "{known:?} (rows 0.1 s apart)");
    let mut rng = cutbench::seed::rng(12, "variation-drift");
    let a = (-0.1f64).exp();
    let (mut x, mut sums) = (0.0f64, Sums::default());
    for k in 0..80_000 {
        let speed = (k % 400) as f64 / 1000.0;
        let xi: f64 = StandardNormal.sample(&mut rng);
        let next = a * x + (1.0 - a * a).sqrt() * xi;
        let sigma: f64 = 0.05 + 0.4 * speed;
        let white: f64 = Normal::new(0.0, sigma * 2f64.sqrt()).unwrap().sample(&mut rng);
        sums.add(0, speed, 0.22 * (next - x) + white, 0.0);
        x = next;
    }
    let with = &sums.report(&known)[0];
    let without = &sums.report(&KnownVariation::none())[0];
    assert!((with.running_nm - 0.05).abs() < 0.012 && (with.per_speed - 0.4).abs() < 0.05, "fitted {} + {} per rad/s", with.running_nm, with.per_speed);
    // Not subtracting it puts the drift's 0.068 N·m into the line's level.
    assert!(without.running_nm > with.running_nm + 0.02, "{} vs {}", without.running_nm, with.running_nm);
}

#[test]
fn one_solver_substep_replays_a_real_cut_as_rapiers_four_do() {
    // The default `physics.solver_substeps` (1) against rapier's own 4 over a whole replayed cut
    // with contact (cut_4_2, dt 1 ms): measured max |Δq| 0.9 mrad, torque RMS 0.04 N·m, the same
    // contact time (over the 72 held-out cuts: median max |Δq| 0.3 mrad, 70 of 72 under 4 mrad).
    // The bounds sit below the servo's stiction band (1.1–4 mrad) and the replay's own error.
    let run = |substeps: usize| replay_real_cut(4, 2, |plan| plan.scenario.physics.solver_substeps = substeps);
    let (one, four) = (run(1), run(4));
    let (a, b) = (&one.simulated, &four.simulated);
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 80, "a whole cut: {} rows", a.len());
    let (mut dq, mut dtau2) = (0.0f64, [0.0f64; 6]);
    for i in 0..a.len() {
        for j in 0..6 {
            dq = dq.max((a.position_rad[i][j] - b.position_rad[i][j]).abs());
            dtau2[j] += (a.torque_nm[i][j] - b.torque_nm[i][j]).powi(2);
        }
    }
    let dtau = dtau2.map(|s| (s / a.len() as f64).sqrt());
    assert!(dq > 0.0, "the substep count reaches the plant");
    assert!(dq < 0.003, "max |Δq| {dq:.5} rad");
    assert!(dtau.iter().all(|&t| t < 0.15), "torque RMS {dtau:?} N·m");
    assert!((one.summary.contact_time_s - four.summary.contact_time_s).abs() < 0.15, "{} vs {} s in contact", one.summary.contact_time_s, four.summary.contact_time_s);
}

#[test]
fn the_calibration_optimiser_finds_a_known_optimum() {
    use cutbench::sim2real::calibrate::nelder_mead;
    // A shifted, scaled quadratic bowl with its minimum at (3, −1).
    let f = |x: &[f64]| (x[0] - 3.0).powi(2) + 10.0 * (x[1] + 1.0).powi(2) + 0.5;
    let (x, fx) = nelder_mead(&f, &[0.0, 0.0], &[1.0, 1.0], 200).unwrap();
    assert!((x[0] - 3.0).abs() < 1e-3 && (x[1] + 1.0).abs() < 1e-3, "{x:?}");
    assert!((fx - 0.5).abs() < 1e-6);
    // Rosenbrock, minimum at (1, 1).
    let rosen = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
    let (x, _) = nelder_mead(&rosen, &[-1.2, 1.0], &[0.5, 0.5], 2000).unwrap();
    assert!((x[0] - 1.0).abs() < 1e-2 && (x[1] - 1.0).abs() < 2e-2, "{x:?}");
}

#[test]
fn the_export_trims_like_the_heuristic_and_flags_the_kept_rows() {
    // On the bags' joint states: the trimming rule reproduces the CSV's rows exactly, and the
    // flag computed on the kept rows reproduces the CSV's flag far better than computed on
    // the series before trimming (measured: 99.7 % vs 94.7 % over repetitions 1–3).
    use cutbench::dataset::heuristic::{cutting_flag, kept_rows};
    use cutbench::sim2real::bag::read_bag;
    let root = common::real_root();
    let ds = cutbench::dataset::load_root(&root).unwrap();
    let (mut same, mut same_before, mut total) = (0usize, 0usize, 0usize);
    for cut in ds.cuts.iter().filter(|c| c.repetition <= 3) {
        let bag = read_bag(&root.join(format!("robot_data/cut_{}/cut_{}_{}.bag", cut.specimen, cut.specimen, cut.repetition))).unwrap();
        let js = &bag.joint_states;
        let keep = kept_rows(&js.iter().map(|j| j.velocity_rad_per_s).collect::<Vec<_>>());
        let first = keep[0];
        let before = cutting_flag(&js[first..].iter().map(|j| j.effort_nm).collect::<Vec<_>>());
        let trimmed_before: Vec<bool> = keep.iter().map(|&i| before[i - first]).collect();
        assert_eq!(keep.len(), cut.len(), "{}: kept rows", cut.name());
        for (&i, p) in keep.iter().zip(&cut.position_rad) {
            assert_eq!(&js[i].position_rad, p, "{}: the kept rows are the CSV's rows", cut.name());
        }
        let after = cutting_flag(&keep.iter().map(|&i| js[i].effort_nm).collect::<Vec<_>>());
        same += after.iter().zip(&cut.cutting).filter(|(a, b)| a == b).count();
        same_before += trimmed_before.iter().zip(&cut.cutting).filter(|(a, b)| a == b).count();
        total += cut.len();
    }
    let (a, b) = (same as f64 / total as f64, same_before as f64 / total as f64);
    eprintln!("flag agreement: kept rows {same}/{total} = {a:.4}, before trimming {same_before}/{total} = {b:.4}");
    assert!(a > 0.99 && a > b + 0.02, "kept rows {a}, before trimming {b}");
}
