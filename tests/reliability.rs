//! Reliability findings of issue 12, each a test that failed on the code before the fix:
//! validation gaps, resume verification, path rules, built-in defaults, error wording.

mod common;

use cutbench::sim::generate::{generate, GenerateArgs, Plan};
use cutbench::sim::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cutbench(args: &[&str], cwd: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cutbench")).args(args).current_dir(cwd).output().unwrap()
}

/// `scenarios/smoke.toml` with `edit` applied, written into `dir/scenarios/` (robots and
/// specimens linked beside it, so its `../` paths resolve).
fn smoke_variant(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    std::fs::create_dir_all(dir.join("scenarios")).unwrap();
    for sub in ["robots", "specimens"] {
        let link = dir.join(sub);
        if !link.exists() {
            std::os::unix::fs::symlink(root().join(sub), link).unwrap();
        }
    }
    let p = dir.join("scenarios").join(name);
    std::fs::write(&p, edit(std::fs::read_to_string(root().join("scenarios/smoke.toml")).unwrap())).unwrap();
    p
}

#[test]
fn a_negative_std_in_the_start_tool_offset_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = smoke_variant(d.path(), "v.toml", |t| t.replace("tool_offset_m = [0.0, 0.0, 0.0]", "tool_offset_m = [{ dist = \"normal\", mean = 0.0, std = -0.01 }, 0.0, 0.0]"));
    let e = Scenario::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("v.toml") && e.contains("start.tool_offset_m[0]") && e.contains("std"), "{e}");
}

#[test]
fn an_unknown_distribution_name_is_an_error_listing_the_valid_ones() {
    let d = tempfile::tempdir().unwrap();
    let p = smoke_variant(d.path(), "v.toml", |t| t.replacen("dist = \"normal\"", "dist = \"gaussian\"", 1));
    let e = Scenario::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("gaussian") && e.contains("fixed, uniform, normal, lognormal"), "{e}");
    let p = smoke_variant(d.path(), "w.toml", |t| t.replacen("std = 0.049", "sd = 0.049", 1));
    let e = Scenario::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("unknown field `sd`") && e.contains("`std`"), "{e}");
    // Plain numbers and tables with `null`-free bounds still read, from TOML and from JSON.
    let ok: cutbench::sim::dist::Param = serde_json::from_str(r#"{"dist":"normal","mean":1.0,"std":0.5,"min":null,"max":2.0}"#).unwrap();
    assert_eq!(ok.support(), (f64::NEG_INFINITY, 2.0));
}

#[test]
fn threads_zero_is_refused_by_every_command_that_takes_it() {
    let d = tempfile::tempdir().unwrap();
    for cmd in [vec!["generate", "--scenario", "scenarios/smoke.toml", "--out"], vec!["ablate", "--quick", "--out"]] {
        let out = d.path().join("out");
        let mut args = cmd.clone();
        let o = out.display().to_string();
        args.extend([o.as_str(), "--threads", "0"]);
        let r = cutbench(&args, &root());
        assert!(!r.status.success());
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains("--threads") && err.contains("at least 1"), "{err}");
        assert!(!out.exists(), "nothing written");
    }
}

#[test]
fn a_run_in_which_no_episode_reaches_the_rod_warns() {
    let d = tempfile::tempdir().unwrap();
    let p = smoke_variant(d.path(), "short.toml", |t| t.replace("max_duration_s = 60.0", "max_duration_s = 0.5"));
    let r = generate(&GenerateArgs { scenario: p.clone(), out: d.path().join("o"), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
    let w = r.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("none of the 4 episodes reached the rod") && w[0].contains("max_duration_s"), "{w:?}");
    let o = cutbench(&["generate", "--scenario", p.to_str().unwrap(), "--out", d.path().join("o2").to_str().unwrap(), "--no-progress"], d.path());
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning: none of the 4 episodes reached the rod"));
    // A normal run has no warning.
    let r =
        generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: d.path().join("n"), seed: None, threads: Some(2), shard: Some((1, 2)), progress: false, force: false }).unwrap();
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
}

#[test]
fn resume_simulates_again_an_episode_whose_file_was_cut_short_or_edited() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    let args = GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: out.clone(), seed: None, threads: Some(2), shard: None, progress: false, force: false };
    generate(&args).unwrap();
    let f = out.join("data/cut_1/cut_1_2/joint_3.csv");
    let g = out.join("data/cut_12/cut_12_1/contact.csv");
    let (orig_f, orig_g) = (std::fs::read(&f).unwrap(), std::fs::read(&g).unwrap());
    // Cut the file short at a line boundary (a plain line count would not notice a lost row
    // only if the count matched; the checksum notices any change).
    let text = String::from_utf8(orig_f.clone()).unwrap();
    let keep: String = text.lines().take(text.lines().count() - 3).map(|l| format!("{l}\n")).collect();
    std::fs::write(&f, keep).unwrap();
    let mut edited = orig_g.clone();
    let k = edited.len() - 5;
    edited[k] = if edited[k] == b'0' { b'1' } else { b'0' };
    std::fs::write(&g, edited).unwrap();
    let r = generate(&args).unwrap();
    assert_eq!((r.simulated, r.skipped), (2, 2), "the two changed episodes are simulated again");
    assert_eq!(std::fs::read(&f).unwrap(), orig_f, "restored byte for byte");
    assert_eq!(std::fs::read(&g).unwrap(), orig_g);
    let r = generate(&args).unwrap();
    assert_eq!((r.simulated, r.skipped), (0, 4));
}

#[test]
fn an_episode_record_without_checksums_is_checked_by_its_joint_files_row_counts() {
    // A record from a cutbench that wrote no checksums: the folder is complete when every joint
    // file has the record's number of rows, and is not when one is cut short (issue 15: a mutant
    // that refused every such record survived).
    use cutbench::sim::generate::check_episode;
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: out.clone(), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
    let dir = out.join("data/cut_1/cut_1_1");
    let json = dir.join("episode.json");
    let mut record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    record.as_object_mut().unwrap().remove("crc32").expect("the record has checksums");
    std::fs::write(&json, serde_json::to_string_pretty(&record).unwrap()).unwrap();
    assert!(check_episode(&dir).is_ok(), "{:?}", check_episode(&dir).err());
    let f = dir.join("joint_4.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    std::fs::write(&f, text.lines().take(text.lines().count() - 1).map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    let e = check_episode(&dir).unwrap_err();
    assert!(e.contains("joint_4.csv"), "{e}");
}

#[test]
fn a_scenario_resolves_its_paths_relative_to_its_own_file() {
    // A scenario copied into any folder, naming robots/ and specimens/ beside it.
    let d = tempfile::tempdir().unwrap();
    let exp = d.path().join("my_experiment");
    std::fs::create_dir_all(&exp).unwrap();
    for sub in ["robots", "specimens"] {
        std::os::unix::fs::symlink(root().join(sub), exp.join(sub)).unwrap();
    }
    let text = std::fs::read_to_string(root().join("scenarios/smoke.toml")).unwrap().replace("\"../", "\"");
    let p = exp.join("mine.toml");
    std::fs::write(&p, text).unwrap();
    let plan = Plan::load(&p, None).unwrap();
    assert_eq!(plan.specimens.len(), 2);
    assert_eq!(Scenario::base_dir(&p), exp);
    assert_eq!(Scenario::base_dir(Path::new("x.toml")), PathBuf::from("."));
}

#[test]
fn built_in_defaults_work_from_any_folder() {
    let d = tempfile::tempdir().unwrap();
    let real = common::real_root();
    let out = d.path().join("f");
    let o = cutbench(&["forces", "--root", real.to_str().unwrap(), "--out", out.to_str().unwrap()], d.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("forces.json").is_file());
}

#[test]
fn a_missing_root_is_reported_with_the_flag_that_names_it_and_os_errors_once() {
    let d = tempfile::tempdir().unwrap();
    let o = cutbench(&["label-study", "--synthetic", "/nonexistent_syn", "--out", d.path().join("l").to_str().unwrap()], d.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent_syn") && err.contains("--synthetic") && err.contains("cutbench generate") && !err.contains("git clone"), "{err}");
    let real = common::real_root();
    let o = cutbench(&["reproduce", "--quick", "--real", real.to_str().unwrap(), "--test", "/nonexistent_test", "--out", d.path().join("r").to_str().unwrap()], d.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent_test") && err.contains("--test") && !err.contains("--real DIR"), "{err}");
    // An OS error inside a file error is printed once.
    let p = smoke_variant(d.path(), "nospec.toml", |t| t.replace("specimens_dir = \"../specimens\"", "specimens_dir = \"../no_such_folder\""));
    let o = cutbench(&["generate", "--scenario", p.to_str().unwrap(), "--out", d.path().join("g").to_str().unwrap()], d.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no_such_folder"), "{err}");
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

#[test]
fn duplicate_thickness_or_material_labels_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let spec = d.path().join("specimens");
    std::fs::create_dir_all(&spec).unwrap();
    let lvl = std::fs::read_to_string(root().join("specimens/lvl.toml")).unwrap();
    // Two thickness entries with label 1.
    std::fs::write(spec.join("lvl.toml"), lvl.replacen("label = 2               # 5/16 in", "label = 1               # 5/16 in", 1)).unwrap();
    let e = cutbench::sim::specimen::Catalogue::from_dir(&spec).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("thickness[2].label") && e.contains("already thickness[1]"), "{e}");
    // Two files with one material label.
    std::fs::write(spec.join("lvl.toml"), &lvl).unwrap();
    let maple = std::fs::read_to_string(root().join("specimens/maple.toml")).unwrap().replace("material_label = 1", "material_label = 0");
    std::fs::write(spec.join("maple.toml"), maple).unwrap();
    let e = cutbench::sim::specimen::Catalogue::from_dir(&spec).unwrap_err().to_string();
    assert!(e.contains("maple.toml") && e.contains("material_label") && e.contains("LVL"), "{e}");
}

#[test]
fn replay_takes_the_cut_from_the_file_name_or_the_flags_and_checks_the_bag() {
    use cutbench::sim2real::replay::{bag_identity, check_against_export, Identity};
    let real = common::real_root();
    let bag_path = real.join("robot_data/cut_4/cut_4_2.bag");
    assert_eq!(bag_identity(&bag_path, None, None).unwrap(), (4, 2, Identity::FileName));
    assert_eq!(bag_identity(&bag_path, Some(4), Some(2)).unwrap(), (4, 2, Identity::FileName));
    assert!(bag_identity(&bag_path, Some(11), None).unwrap_err().to_string().contains("--specimen 11"));
    assert!(bag_identity(Path::new("/x/mybag.bag"), Some(4), None).unwrap_err().to_string().contains("--repetition R"));
    assert_eq!(bag_identity(Path::new("/x/mybag.bag"), Some(4), Some(2)).unwrap(), (4, 2, Identity::Flags));
    let bag = cutbench::sim2real::bag::read_bag(&bag_path).unwrap();
    assert!(check_against_export(&bag, &real, 4, 2).unwrap());
    assert!(check_against_export(&bag, &real, 4, 3).unwrap_err().to_string().contains("cut_4_3"));
    assert!(!check_against_export(&bag, Path::new("/nonexistent"), 4, 2).unwrap());
    // The command refuses a contradicting flag before replaying, and says what it replays.
    let d = tempfile::tempdir().unwrap();
    let o = cutbench(&["replay", "--bag", bag_path.to_str().unwrap(), "--specimen", "11", "--out", d.path().join("a").to_str().unwrap()], &root());
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("file name says specimen 4 repetition 2"));
    let o = cutbench(&["replay", "--bag", bag_path.to_str().unwrap(), "--real", real.to_str().unwrap(), "--out", d.path().join("b").to_str().unwrap()], &root());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("as cut_4_2 (from the file name") && err.contains("match the real export"), "{err}");
    // replay.json carries the cut's motion across the feed and its specimen's medians.
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.path().join("b/replay.json")).unwrap()).unwrap();
    let cut = &json["per_cut"][0]["across_feed"];
    let spec = &json["across_feed_by_specimen"]["cut_4"];
    for side in ["recorded", "simulated"] {
        assert!(cut[side]["range_m"].as_f64().unwrap() > 0.01, "{json}");
        assert_eq!(spec[side]["range_median_m"], cut[side]["range_m"], "one cut: its median is its range");
        assert_eq!(spec[side]["cuts"], 1);
    }
}

#[test]
fn an_output_that_is_a_file_or_cannot_be_written_is_refused_before_any_work() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("a_file");
    std::fs::write(&file, "keep me").unwrap();
    let real = common::real_root();
    for out in [file.clone(), PathBuf::from("/proc/cutbench_cannot_write_here")] {
        let start = std::time::Instant::now();
        let o = cutbench(&["reproduce", "--quick", "--real", real.to_str().unwrap(), "--out", out.to_str().unwrap()], d.path());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("--out") && err.contains(out.to_str().unwrap()), "{err}");
        assert!(start.elapsed().as_secs_f64() < 5.0, "refused before training");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

#[test]
fn ctrl_c_says_what_was_kept_and_exits_130() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o");
    let child = Command::new(env!("CARGO_BIN_EXE_cutbench"))
        .args(["generate", "--scenario", "scenarios/paper_twin.toml", "--out", out.to_str().unwrap(), "--threads", "1", "--no-progress"])
        .current_dir(root())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for a first finished episode, then interrupt.
    let t0 = std::time::Instant::now();
    while !out.join("data/cut_1/cut_1_1/episode.json").exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted") && err.contains("episodes were written whole") && err.contains("rerun the same command to resume"), "{err}");
    assert!(cutbench::sim::generate::complete(&out.join("data/cut_1/cut_1_1")), "the finished episode is kept");
}

#[test]
fn progress_is_plain_lines_when_stderr_is_not_a_terminal() {
    let d = tempfile::tempdir().unwrap();
    let o = cutbench(&["generate", "--scenario", "scenarios/smoke.toml", "--out", d.path().join("o").to_str().unwrap()], &root());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success());
    let line = err.lines().find(|l| l.starts_with("generate [")).unwrap_or_else(|| panic!("no progress line in {err:?}"));
    assert!(line.contains("episodes") && !line.contains('\r') && !line.contains('\u{1b}'), "{line:?}");
    // --no-progress: nothing.
    let o = cutbench(&["generate", "--scenario", "scenarios/smoke.toml", "--out", d.path().join("p").to_str().unwrap(), "--no-progress"], &root());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("generate ["));
}

#[test]
fn sim2real_errors_keep_the_dataset_error_with_its_file_and_line() {
    use cutbench::dataset::{DatasetError, WindowConfig};
    use cutbench::sim2real::curves::SyntheticBench;
    use cutbench::sim2real::error::Sim2RealError;
    let d = tempfile::tempdir().unwrap();
    common::write_dataset(d.path(), &[(1, 0, 0)], 4, 30);
    let f = d.path().join("data/cut_1/cut_1_3/joint_2.csv");
    common::replace_line(&f, 7, "0.6,abc,0.1,0.2,0.3,0,0");
    match SyntheticBench::load(d.path(), &WindowConfig::default()) {
        Err(Sim2RealError::Dataset(DatasetError::NotNumeric { path, line, .. })) => assert!(path == f && line == 7, "{} line {line}", path.display()),
        Err(e) => panic!("expected the typed dataset error, got {e:?}"),
        Ok(_) => panic!("a malformed field was accepted"),
    }
    // The error a user reads names the file and the line once.
    let msg = SyntheticBench::load(d.path(), &WindowConfig::default()).err().unwrap().to_string();
    assert_eq!(msg.matches("joint_2.csv:7").count(), 1, "{msg}");
}

#[test]
fn a_plan_says_whether_the_scenario_or_the_robot_is_wrong() {
    use cutbench::sim::plan::PlanError;
    let d = tempfile::tempdir().unwrap();
    let urdf = smoke_variant(d.path(), "bad_urdf.toml", |s| s.replace("j2n6s300_saw.urdf", "missing.urdf"));
    assert!(matches!(Plan::load(&urdf, None), Err(PlanError::Robot(_))), "a missing URDF is a robot error");
    let reps = smoke_variant(d.path(), "bad_reps.toml", |s| s.replacen("repetitions = ", "repetitions = -", 1));
    match Plan::load(&reps, None) {
        Err(PlanError::Scenario(e)) => assert!(e.to_string().contains("bad_reps.toml"), "{e}"),
        Err(e) => panic!("expected a scenario error, got {e:?}"),
        Ok(_) => panic!("negative repetitions accepted"),
    }
}
