//! Train / validation / test splits, seeded.
//!
//! * [`Protocol::Random`] — the paper's split: 80/10/10 over windows. Neighbouring windows of
//!   one cut share all but one row, so almost every test window has a near-copy in training:
//!   scores are inflated (docs/results.md measures by how much).
//! * [`Protocol::ByCut`] — whole repetitions per split, stratified by specimen: for every
//!   specimen, a seeded random choice of its repetitions goes to validation and test.
//! * [`Protocol::LastCuts`] — like `ByCut`, but the *last* repetitions of each specimen are
//!   held out (harder: successive cuts of a specimen drift).
//!
//! No code here assumes a number of repetitions per specimen.

use super::windows::Windows;
use crate::seed;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How windows are assigned to splits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    /// 80/10/10 over windows (the paper's; leaks between neighbouring windows).
    Random,
    /// Whole repetitions per split, stratified by specimen, chosen at random.
    ByCut,
    /// Whole repetitions per split; the last repetitions of each specimen are held out.
    LastCuts,
}

impl Protocol {
    /// Name as written on the command line and in `results.json`.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Random => "random",
            Protocol::ByCut => "by-cut",
            Protocol::LastCuts => "last-cuts",
        }
    }

    /// True when neighbouring windows of one cut can fall into different splits.
    pub fn leaks(self) -> bool {
        self == Protocol::Random
    }
}

/// Window indices of each split, ascending.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    /// Training windows.
    pub train: Vec<usize>,
    /// Validation windows (early stopping, model selection).
    pub val: Vec<usize>,
    /// Test windows (reported scores).
    pub test: Vec<usize>,
}

/// Fractions of the data held out.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fractions {
    /// Validation fraction (default 0.1).
    pub val: f64,
    /// Test fraction (default 0.1; 0 when an external test root is given).
    pub test: f64,
}

impl Default for Fractions {
    fn default() -> Self {
        Self { val: 0.1, test: 0.1 }
    }
}

/// Count of items held out of `n` for fraction `f`: at least one when `f > 0` and `n >= 3`.
fn held_out(n: usize, f: f64) -> usize {
    if f <= 0.0 || n == 0 {
        return 0;
    }
    let k = (n as f64 * f).round() as usize;
    if n >= 3 {
        k.max(1)
    } else {
        k
    }
}

/// Splits `windows` by `protocol` with the given fractions and seed.
pub fn split(windows: &Windows, protocol: Protocol, fractions: Fractions, seed: u64) -> Split {
    let mut s = match protocol {
        Protocol::Random => {
            let mut idx: Vec<usize> = (0..windows.len()).collect();
            idx.shuffle(&mut seed::rng(seed, "split/random"));
            let n_test = held_out(idx.len(), fractions.test);
            let n_val = held_out(idx.len(), fractions.val);
            Split { test: idx[..n_test].to_vec(), val: idx[n_test..n_test + n_val].to_vec(), train: idx[n_test + n_val..].to_vec() }
        }
        Protocol::ByCut | Protocol::LastCuts => {
            // (specimen -> sorted distinct cut indices); cut indices follow repetition order.
            let mut by_specimen: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
            for (&spec, &cut) in windows.specimen.iter().zip(&windows.cut) {
                let cuts = by_specimen.entry(spec).or_default();
                if !cuts.contains(&cut) {
                    cuts.push(cut);
                }
            }
            let mut role: BTreeMap<usize, u8> = BTreeMap::new(); // 0 train, 1 val, 2 test
            for (spec, mut cuts) in by_specimen {
                cuts.sort_unstable();
                if protocol == Protocol::ByCut {
                    cuts.shuffle(&mut seed::rng(seed, &format!("split/by-cut/{spec}")));
                } else {
                    cuts.reverse();
                }
                let n_test = held_out(cuts.len(), fractions.test);
                let n_val = held_out(cuts.len(), fractions.val);
                for (k, &c) in cuts.iter().enumerate() {
                    role.insert(
                        c,
                        if k < n_test {
                            2
                        } else if k < n_test + n_val {
                            1
                        } else {
                            0
                        },
                    );
                }
            }
            let mut s = Split::default();
            for (i, cut) in windows.cut.iter().enumerate() {
                match role[cut] {
                    2 => s.test.push(i),
                    1 => s.val.push(i),
                    _ => s.train.push(i),
                }
            }
            s
        }
    };
    s.train.sort_unstable();
    s.val.sort_unstable();
    s.test.sort_unstable();
    s
}
