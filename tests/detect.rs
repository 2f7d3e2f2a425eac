//! `cutbench detect`: causal inputs, labels and predictions row for row with the CSVs, the
//! detectors end to end on a small synthetic root and the real cuts, and clear errors for
//! missing ground truth or F/T files.

mod common;

use cutbench::dataset::loader::load_cut;
use cutbench::sim::generate::{generate, GenerateArgs};
use cutbench::sim2real::blade_force;
use cutbench::sim2real::detect::{self, causal, DetectArgs, DetectError};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The smoke scenario generated once per test binary (4 synthetic cuts with ground truth).
fn smoke() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: d.path().join("syn"), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
        d
    })
    .path()
}

fn quick_args(real: PathBuf) -> DetectArgs {
    let mut a = DetectArgs::new(smoke().join("syn"), real, root().join("scenarios/paper_twin.toml"));
    a.max_svm_rows = 800;
    a.train.max_epochs = 3;
    a
}

#[test]
fn detector_inputs_at_a_row_ignore_every_later_row() {
    let real = common::real_root();
    let cut = load_cut(&real.join("data/cut_4/cut_4_2"), 4, 2).unwrap();
    let (est, _) = blade_force::estimator_for(&root().join("scenarios/paper_twin.toml")).unwrap();
    let sigma = [0.3, 0.35, 0.3, 0.1, 0.1, 0.1];
    let k = 40;
    let mut changed = cut.clone();
    for i in k + 1..changed.len() {
        for j in 0..6 {
            changed.position_rad[i][j] += 0.2;
            changed.velocity_rad_per_s[i][j] -= 0.1;
            changed.torque_nm[i][j] += 3.0;
        }
        changed.cutting[i] = !changed.cutting[i];
    }
    let h = 5;
    let lab = |c: &cutbench::dataset::Cut| vec![false; c.len()];
    let (a, b) = (causal::windows(&[&cut], &[lab(&cut)], h), causal::windows(&[&changed], &[lab(&changed)], h));
    let d = a.input_dim();
    assert_eq!(a.len(), cut.len(), "one window per row");
    assert_eq!(a.x[..(k + 1) * d], b.x[..(k + 1) * d], "windows up to row {k} unchanged");
    assert_ne!(a.x[(k + 1) * d..(k + 2) * d], b.x[(k + 1) * d..(k + 2) * d], "the changed row is seen at its own row");
    let (fa, fb) = (causal::force_n(&est, &cut, &sigma), causal::force_n(&est, &changed, &sigma));
    assert_eq!(fa[..=k], fb[..=k], "causal force up to row {k} unchanged");
    assert_ne!(fa[k + 1], fb[k + 1]);
    // The last window ends at the current row: its last step is the row itself.
    let last = &a.x[(k) * d + (h - 1) * 18..(k + 1) * d];
    assert_eq!(last[12..18], cut.torque_nm[k]);
}

#[test]
fn detectors_run_end_to_end_and_files_line_up_with_the_csvs() {
    let args = quick_args(common::real_root());
    let run = detect::run(&args).unwrap();
    let r = &run.report;
    let names: Vec<&str> = r.detectors.iter().map(|d| d.name.as_str()).collect();
    assert_eq!(names, ["flag", "force", "force_ft", "svm_raw_syn", "svm_raw_syn_ft", "svm_latent_syn", "svm_latent_syn_ft", "svm_raw_flag"]);
    assert!(r.test_ft_cuts.len() >= 20, "{:?}", r.test_ft_cuts);
    assert!(r.test_ft_cuts.iter().all(|c| c.rsplit('_').next().unwrap().parse::<u32>().unwrap() % 2 == 0), "test cuts are even repetitions");
    assert!(r.fine_tune_cuts.iter().chain(&r.validation_cuts).all(|c| c.rsplit('_').next().unwrap().parse::<u32>().unwrap() % 2 == 1));
    let flag = &r.detectors[0];
    assert_eq!(flag.vs_flag.f1, 1.0, "the flag agrees with itself");
    // The physics detector holds up on measured contact even trained on four synthetic cuts.
    assert!(r.detectors[1].vs_ft.f1 > 0.6, "{:?}", r.detectors[1]);
    // Every F1 carries its interval over test cuts, and every detector its paired difference
    // to the flag on the same cuts (zero for the flag itself).
    for d in &r.detectors {
        let iv = d.vs_ft.f1_ci95;
        assert!(iv.lo < iv.hi && iv.lo <= d.vs_ft.f1 && d.vs_ft.f1 <= iv.hi, "{}: {} not in {iv:?}", d.name, d.vs_ft.f1);
        assert!((d.minus_flag.delta - (d.vs_ft.f1 - flag.vs_ft.f1)).abs() < 1e-12, "{}", d.name);
    }
    assert_eq!((flag.minus_flag.delta, flag.minus_flag.ci95.lo, flag.minus_flag.ci95.hi), (0.0, 0.0, 0.0));
    // By thickness: the groups partition the F/T-labelled test cuts, each of one thickness.
    for d in &r.detectors {
        let groups = &d.vs_ft_by_thickness;
        assert!(groups.len() >= 2 && groups.windows(2).all(|w| w[0].thickness_label < w[1].thickness_label), "{}: {groups:?}", d.name);
        assert_eq!(groups.iter().map(|g| g.score.cuts).sum::<usize>(), d.vs_ft.cuts, "{}", d.name);
        assert_eq!(groups.iter().map(|g| g.score.rows).sum::<usize>(), d.vs_ft.rows, "{}", d.name);
        assert_eq!(groups.iter().map(|g| g.score.events).sum::<usize>(), d.vs_ft.events, "{}", d.name);
    }
    let labels: std::collections::BTreeSet<usize> = r.test_ft_cuts.iter().map(|c| run.test_root.cuts.iter().find(|x| &x.name() == c).unwrap().thickness).collect();
    assert_eq!(flag.vs_ft_by_thickness.iter().map(|g| g.thickness_label).collect::<std::collections::BTreeSet<_>>(), labels);
    let dir = tempfile::tempdir().unwrap();
    detect::write(dir.path(), &run).unwrap();
    let c = &run.test_root.cuts[run.test_idx[0]];
    for p in [dir.path().join("predictions").join(format!("{}.csv", c.name())), dir.path().join("predictions/svm_raw_flag").join(format!("{}.csv", c.name()))] {
        let text = std::fs::read_to_string(&p).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("time_s,contact_probability,contact"));
        let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
        assert_eq!(rows.len(), c.len(), "{}", p.display());
        for (row, t) in rows.iter().zip(&c.time_s) {
            assert_eq!(row[0].parse::<f64>().unwrap(), *t);
            let pr: f64 = row[1].parse().unwrap();
            assert!((0.0..=1.0).contains(&pr));
            assert!(row[2] == "0" || row[2] == "1");
        }
    }
    let l = run.real_labels.iter().find(|l| l.used && l.cut == "cut_4_2").unwrap();
    let text = std::fs::read_to_string(dir.path().join("labels/cut_4_2.csv")).unwrap();
    let cut = &run.real.cuts[l.index];
    assert_eq!(text.lines().count(), cut.len() + 1);
    for (line, t) in text.lines().skip(1).zip(&cut.time_s) {
        assert_eq!(line.split(',').next().unwrap().parse::<f64>().unwrap(), *t);
    }
    assert!(l.contact.iter().any(|c| *c) && l.contact.iter().any(|c| !*c));
    let md = std::fs::read_to_string(dir.path().join("results.md")).unwrap();
    assert!(md.contains("svm_raw_flag") && md.contains("(default)"));
    assert!(md.contains("By thickness") && md.contains("| 3/16 in |"), "{md}");
}

#[test]
fn missing_ground_truth_or_force_files_are_clear_errors() {
    let real = common::real_root();
    // A synthetic root with one contact.csv removed.
    let dir = tempfile::tempdir().unwrap();
    let syn = dir.path().join("syn");
    for e in walk(&smoke().join("syn")) {
        let rel = e.strip_prefix(smoke().join("syn")).unwrap();
        std::fs::create_dir_all(syn.join(rel).parent().unwrap()).unwrap();
        std::fs::copy(&e, syn.join(rel)).unwrap();
    }
    std::fs::remove_file(syn.join("data/cut_1/cut_1_2/contact.csv")).unwrap();
    let mut args = quick_args(real.clone());
    args.synthetic = syn;
    let e = detect::run(&args).err().unwrap().to_string();
    assert!(e.contains("cut_1_2") && e.contains("contact.csv"), "{e}");
    // A real root without F/T files: nothing to score against.
    let nr = dir.path().join("real");
    for (c, r) in [(2, 1), (2, 2), (4, 1), (4, 2)] {
        let d = nr.join(format!("data/cut_{c}/cut_{c}_{r}"));
        std::fs::create_dir_all(&d).unwrap();
        for j in 1..=6 {
            std::fs::copy(real.join(format!("data/cut_{c}/cut_{c}_{r}/joint_{j}.csv")), d.join(format!("joint_{j}.csv"))).unwrap();
        }
    }
    let e = detect::run(&quick_args(nr.clone())).err().unwrap();
    assert!(matches!(e, DetectError::Data { .. }) && e.to_string().contains("ft_sensor_data"), "{e}");
    // A broken F/T file: the file and the line.
    let ft = nr.join("ft_sensor_data/cut_2");
    std::fs::create_dir_all(&ft).unwrap();
    std::fs::copy(real.join("ft_sensor_data/cut_2/cut_2_2.csv"), ft.join("cut_2_2.csv")).unwrap();
    common::replace_line(&ft.join("cut_2_2.csv"), 100, "1.0,2.0");
    let e = detect::run(&quick_args(nr)).err().unwrap().to_string();
    assert!(e.contains("cut_2_2.csv") && e.contains("100"), "{e}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
