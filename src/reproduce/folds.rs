//! The train / validation windows of every selection fold, and the test windows.
//!
//! The test cuts are the protocol's (or the separate test root); the remaining windows are
//! either one train / validation split (1 fold, the protocol's) or `k` folds: grouped over whole
//! cuts and stratified by specimen for the whole-cut protocols, over windows for the random one
//! (as leaky as that protocol is, on purpose).

use crate::dataset::{self, Fractions, Protocol, Windows};
use crate::eval::uncertainty::grouped_folds;
use crate::seed;
use rand::seq::SliceRandom;

/// Training and validation window indices of one fold (into the training root's windows).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fold {
    /// Training windows, ascending.
    pub train: Vec<usize>,
    /// Validation windows, ascending.
    pub val: Vec<usize>,
}

/// Splits `all` (the training root's windows) into `k` selection folds; `test` are the window
/// indices held out for testing (empty when a separate test root is used), `pool` the rest.
pub fn folds(all: &Windows, protocol: Protocol, k: usize, seed_value: u64, separate_test: bool) -> (Vec<usize>, Vec<Fold>) {
    let fractions = if separate_test { Fractions { val: 0.1, test: 0.0 } } else { Fractions::default() };
    let s = dataset::split(all, protocol, fractions, seed_value);
    if k <= 1 {
        return (s.test, vec![Fold { train: s.train, val: s.val }]);
    }
    let mut pool: Vec<usize> = s.train.iter().chain(&s.val).copied().collect();
    pool.sort_unstable();
    let fold_of: Vec<usize> = if protocol.leaks() {
        let mut order = pool.clone();
        order.shuffle(&mut seed::rng(seed_value, "folds/random"));
        let mut f = vec![0; all.len()];
        for (n, &i) in order.iter().enumerate() {
            f[i] = n % k;
        }
        pool.iter().map(|&i| f[i]).collect()
    } else {
        let mut cuts: Vec<(usize, u32)> = pool.iter().map(|&i| (all.cut[i], all.specimen[i])).collect();
        cuts.dedup();
        let groups = grouped_folds(&cuts, k, seed_value);
        pool.iter().map(|&i| groups.iter().position(|g| g.binary_search(&all.cut[i]).is_ok()).expect("every pool cut is in a fold")).collect()
    };
    let folds = (0..k)
        .map(|f| {
            let (val, train): (Vec<(usize, usize)>, Vec<(usize, usize)>) = pool.iter().copied().zip(fold_of.iter().copied()).partition(|p| p.1 == f);
            Fold { train: train.into_iter().map(|p| p.0).collect(), val: val.into_iter().map(|p| p.0).collect() }
        })
        .collect();
    (s.test, folds)
}
