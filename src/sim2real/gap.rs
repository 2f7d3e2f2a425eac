//! `cutbench gap`: how far a synthetic root is from a real one, and how far the real data is
//! from itself (the noise floor: odd against even repetitions).
//!
//! * Per specimen, joint and channel (position, velocity, torque), in free motion and while
//!   flagged cutting: the 1-Wasserstein distance between the real and synthetic row values.
//! * Episode lengths (rows per cut) and flagged fractions per cut: 1-Wasserstein.
//! * A classifier two-sample test: an RBF SVM trained to tell real from synthetic windows
//!   (H = 5, normalised with the first root's statistics), on half of each root's cuts, scored
//!   by ROC AUC on the other half. 0.5 = indistinguishable, 1 = fully separable. The same test
//!   on one channel at a time (the other two held constant on both sides) says where the tell is.

use crate::dataset::{self, Cut, Dataset, Normalizer, WindowConfig, N_JOINTS};
use crate::eval::distance::{auc, wasserstein1};
use crate::eval::svm::{fit, SvmError, SvmParams};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Channels compared.
pub const CHANNELS: [&str; 3] = ["position", "velocity", "torque"];

/// The gap between two sets of cuts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    /// `w1[channel][phase][joint]`, averaged over specimens present in both (phase: free, contact).
    pub w1: BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>>,
    /// Per specimen: the same, `w1_per_specimen[specimen][channel][phase][joint]`.
    pub w1_per_specimen: BTreeMap<u32, BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>>>,
    /// W1 of rows per cut.
    pub w1_episode_rows: f64,
    /// W1 of the flagged fraction per cut.
    pub w1_flag_fraction: f64,
    /// ROC AUC of the real-vs-other classifier on held-out cuts.
    pub classifier_auc: Option<f64>,
    /// Windows per side used by the classifier.
    pub classifier_windows: usize,
    /// The classifier's AUC on one channel alone (`position`, `velocity`, `torque`; the other
    /// channels held constant on both sides).
    #[serde(default)]
    pub classifier_auc_by_channel: BTreeMap<String, Option<f64>>,
}

fn value(c: &Cut, row: usize, channel: usize, j: usize) -> f64 {
    match channel {
        0 => c.position_rad[row][j],
        1 => c.velocity_rad_per_s[row][j],
        _ => c.torque_nm[row][j],
    }
}

fn samples(cuts: &[&Cut], channel: usize, j: usize, contact: bool) -> Vec<f64> {
    cuts.iter().flat_map(|c| (0..c.len()).filter(move |&r| c.cutting[r] == contact).map(move |r| value(c, r, channel, j))).collect()
}

/// Computes the gap between cuts `a` (the reference) and `b`; `seed` picks the classifier's
/// subsample and cut halves; `max_windows` caps the windows per side for the classifier.
pub fn gap(a: &Dataset, b: &Dataset, seed: u64, max_windows: usize) -> Result<Gap, SvmError> {
    let specs: Vec<u32> = a.specimens().into_iter().filter(|s| b.specimens().contains(s)).collect();
    let mut per = BTreeMap::new();
    let mut sum: BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>> = BTreeMap::new();
    let mut count: BTreeMap<(String, String, usize), usize> = BTreeMap::new();
    for &s in &specs {
        let ca: Vec<&Cut> = a.cuts.iter().filter(|c| c.specimen == s).collect();
        let cb: Vec<&Cut> = b.cuts.iter().filter(|c| c.specimen == s).collect();
        let mut m: BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>> = BTreeMap::new();
        for (ci, ch) in CHANNELS.iter().enumerate() {
            for (phase, contact) in [("free", false), ("contact", true)] {
                let mut v = [f64::NAN; N_JOINTS];
                for (j, o) in v.iter_mut().enumerate() {
                    if let Some(w) = wasserstein1(&samples(&ca, ci, j, contact), &samples(&cb, ci, j, contact)) {
                        *o = w;
                        sum.entry(ch.to_string()).or_default().entry(phase.into()).or_insert([0.0; N_JOINTS])[j] += w;
                        *count.entry((ch.to_string(), phase.into(), j)).or_default() += 1;
                    }
                }
                m.entry(ch.to_string()).or_default().insert(phase.into(), v);
            }
        }
        per.insert(s, m);
    }
    for (ch, phases) in sum.iter_mut() {
        for (phase, v) in phases.iter_mut() {
            for (j, x) in v.iter_mut().enumerate() {
                *x /= *count.get(&(ch.clone(), phase.clone(), j)).unwrap_or(&1) as f64;
            }
        }
    }
    let rows = |d: &Dataset| d.cuts.iter().filter(|c| specs.contains(&c.specimen)).map(|c| c.len() as f64).collect::<Vec<_>>();
    let flag = |d: &Dataset| d.cuts.iter().filter(|c| specs.contains(&c.specimen)).map(|c| c.cutting.iter().filter(|&&f| f).count() as f64 / c.len().max(1) as f64).collect::<Vec<_>>();
    let (auc, n) = classifier(a, b, &specs, seed, max_windows)?;
    let mut by_channel = BTreeMap::new();
    for (ci, ch) in CHANNELS.iter().enumerate() {
        let (only_a, only_b) = (only_channel(a, ci), only_channel(b, ci));
        by_channel.insert(ch.to_string(), classifier(&only_a, &only_b, &specs, seed, max_windows)?.0);
    }
    Ok(Gap {
        w1: sum,
        w1_per_specimen: per,
        w1_episode_rows: wasserstein1(&rows(a), &rows(b)).unwrap_or(f64::NAN),
        w1_flag_fraction: wasserstein1(&flag(a), &flag(b)).unwrap_or(f64::NAN),
        classifier_auc: auc,
        classifier_windows: n,
        classifier_auc_by_channel: by_channel,
    })
}

/// `d` with every channel but `channel` (0 position, 1 velocity, 2 torque) set to zero.
fn only_channel(d: &Dataset, channel: usize) -> Dataset {
    let mut d = d.clone();
    for c in &mut d.cuts {
        for (k, rows) in [&mut c.position_rad, &mut c.velocity_rad_per_s, &mut c.torque_nm].into_iter().enumerate() {
            if k != channel {
                rows.iter_mut().for_each(|r| *r = [0.0; N_JOINTS]);
            }
        }
    }
    d
}

/// Even cuts of each root train, odd cuts test (by position within each specimen).
fn classifier(a: &Dataset, b: &Dataset, specs: &[u32], seed: u64, max_windows: usize) -> Result<(Option<f64>, usize), SvmError> {
    use rand::seq::SliceRandom;
    let cfg = WindowConfig::default();
    let keep = |d: &Dataset| Dataset { root: d.root.clone(), cuts: d.cuts.iter().filter(|c| specs.contains(&c.specimen)).cloned().collect() };
    let (wa, wb) = (dataset::make_windows(&keep(a), &cfg), dataset::make_windows(&keep(b), &cfg));
    if wa.is_empty() || wb.is_empty() {
        return Ok((None, 0));
    }
    let half = |w: &dataset::Windows, test: bool| -> Vec<usize> {
        // Position of the window's cut among its specimen's cuts decides the half.
        let mut order: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (&s, &c) in w.specimen.iter().zip(&w.cut) {
            let v = order.entry(s).or_default();
            if !v.contains(&c) {
                v.push(c);
            }
        }
        (0..w.len()).filter(|&i| (order[&w.specimen[i]].iter().position(|&c| c == w.cut[i]).unwrap_or(0) % 2 == 1) == test).collect()
    };
    let norm = Normalizer::fit(&wa).expect("non-empty");
    let mut rng = crate::seed::rng(seed, "gap/classifier");
    let mut pick = |mut idx: Vec<usize>| {
        idx.shuffle(&mut rng);
        idx.truncate(max_windows / 2);
        idx.sort_unstable();
        idx
    };
    let (atr, ate, btr, bte) = (pick(half(&wa, false)), pick(half(&wa, true)), pick(half(&wb, false)), pick(half(&wb, true)));
    if atr.is_empty() || btr.is_empty() || ate.is_empty() || bte.is_empty() {
        return Ok((None, 0));
    }
    let stack = |ia: &[usize], ib: &[usize]| {
        let mut x = norm.inputs_f64(&wa.subset(ia));
        x.extend(norm.inputs_f64(&wb.subset(ib)));
        let y: Vec<usize> = std::iter::repeat_n(0, ia.len()).chain(std::iter::repeat_n(1, ib.len())).collect();
        (x, y)
    };
    let (xtr, ytr) = stack(&atr, &btr);
    let (xte, yte) = stack(&ate, &bte);
    let model = fit(&xtr, wa.input_dim(), &ytr, &SvmParams::default())?;
    let scores = model.decision_function_binary(&xte).unwrap_or_default();
    let positive: Vec<bool> = yte.iter().map(|&y| y == 1).collect();
    Ok((auc(&scores, &positive), atr.len() + ate.len()))
}

/// The real root split into odd and even repetitions (by position within each specimen).
pub fn halves(d: &Dataset) -> (Dataset, Dataset) {
    let mut pos: BTreeMap<u32, usize> = BTreeMap::new();
    let (mut odd, mut even) = (Vec::new(), Vec::new());
    for c in &d.cuts {
        let k = pos.entry(c.specimen).or_default();
        if (*k).is_multiple_of(2) {
            even.push(c.clone())
        } else {
            odd.push(c.clone())
        }
        *k += 1;
    }
    (Dataset { root: d.root.clone(), cuts: even }, Dataset { root: d.root.clone(), cuts: odd })
}

fn fmt6(v: &[f64; N_JOINTS]) -> String {
    v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(" / ")
}

/// The report as Markdown: synthetic-vs-real beside real-vs-real.
pub fn markdown(syn: &Gap, floor: &Gap) -> String {
    let mut s = String::from("# Sim-to-real gap\n\nW1 = 1-Wasserstein distance between row values, averaged over specimens; j1 / … / j6. The noise floor compares even against odd repetitions of the real data.\n\n| channel | phase | synthetic vs real | real vs real (floor) |\n|---|---|---|---|\n");
    for ch in CHANNELS {
        for phase in ["free", "contact"] {
            let get = |g: &Gap| g.w1.get(ch).and_then(|p| p.get(phase)).map(fmt6).unwrap_or_else(|| "—".into());
            let _ = writeln!(s, "| {ch} | {phase} | {} | {} |", get(syn), get(floor));
        }
    }
    let a = |g: &Gap| g.classifier_auc.map(|v| format!("{v:.3}")).unwrap_or_else(|| "—".into());
    let _ = writeln!(s, "\n| statistic | synthetic vs real | real vs real (floor) |\n|---|---|---|");
    let _ = writeln!(s, "| W1 of rows per cut | {:.1} | {:.1} |", syn.w1_episode_rows, floor.w1_episode_rows);
    let _ = writeln!(s, "| W1 of flagged fraction per cut | {:.3} | {:.3} |", syn.w1_flag_fraction, floor.w1_flag_fraction);
    let _ = writeln!(s, "| classifier two-sample AUC (held-out cuts) | {} | {} |", a(syn), a(floor));
    for ch in CHANNELS {
        let a = |g: &Gap| g.classifier_auc_by_channel.get(ch).copied().flatten().map(|v| format!("{v:.3}")).unwrap_or_else(|| "—".into());
        let _ = writeln!(s, "| the same, {ch} alone | {} | {} |", a(syn), a(floor));
    }
    s
}

/// Writes `gap.json` (`synthetic_vs_real`, `real_vs_real`), `gap.md` and `gap_w1_torque.png`.
pub fn write(out: &std::path::Path, syn: &Gap, floor: &Gap) -> Result<(), crate::sim::compare::CompareError> {
    crate::io::create_dir_all(out)?;
    let json = serde_json::json!({ "synthetic_vs_real": syn, "real_vs_real": floor });
    let p = out.join("gap.json");
    crate::io::write_file(&p, serde_json::to_string_pretty(&json).expect("serialisable").as_bytes())?;
    let p = out.join("gap.md");
    crate::io::write_file(&p, markdown(syn, floor).as_bytes())?;
    let groups: Vec<crate::plot::BarGroup> = (0..N_JOINTS)
        .map(|j| crate::plot::BarGroup {
            category: format!("j{}", j + 1),
            values: ["free", "contact"].iter().flat_map(|ph| [syn, floor].map(|g| g.w1.get("torque").and_then(|p| p.get(*ph)).map(|v| v[j]).unwrap_or(f64::NAN))).collect(),
        })
        .collect();
    let names: Vec<String> = ["free: synthetic vs real", "free: real vs real", "contact: synthetic vs real", "contact: real vs real"].map(String::from).to_vec();
    crate::plot::bar_chart(&out.join("gap_w1_torque.png"), "Torque W1 per joint (N·m)", "W1 (N·m)", &names, &groups)?;
    Ok(())
}
