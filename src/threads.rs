//! Threads, fixed once per process: rayon's pool runs cutbench's independent jobs (episodes,
//! trainings, bags, SVM sub-problems); each of candle's matrix products runs on one thread.
//!
//! Two measured reasons (issue 10, session 21; docs/results.md "The long commands"):
//! * candle 0.11.1 asks for its thread count on **every** matrix product
//!   (`candle_core::utils::get_num_threads`); with `RAYON_NUM_THREADS` unset that is
//!   `num_cpus::get_physical`, which opens and parses `/proc/cpuinfo` each time: 30 % of a
//!   `cutbench sim2real` run was the kernel formatting that file.
//! * On the paper's 40-wide layers candle's own threading costs more than it gains (one
//!   training: LSTM 19,900 windows/s on two threads against 29,000–32,000 on one; VAE 107,000
//!   against 118,000–128,000), and where several trainings run at once it only competes with
//!   them for the same cores.
//!
//! candle reads `RAYON_NUM_THREADS` for both, so the pool is built first with the user's count
//! and the variable is then set to 1 for candle. Results do not depend on either count.

/// The number of threads the user asked for with `RAYON_NUM_THREADS` (a positive integer),
/// else the machine's available parallelism.
pub fn requested_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS").ok().and_then(|s| s.trim().parse::<usize>().ok()).filter(|&n| n > 0).unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
}

/// Builds rayon's global pool with [`requested_threads`] and sets `RAYON_NUM_THREADS=1` for
/// candle's matrix products; returns the pool's size. Call it first in `main`, before any
/// thread exists: changing the environment while other threads may read it is unsound. If the
/// global pool already exists it is kept (and its size returned).
pub fn configure() -> usize {
    let n = requested_threads();
    // Before the pool's threads exist; the pool is given its count explicitly, so it ignores
    // the variable.
    std::env::set_var("RAYON_NUM_THREADS", "1");
    // An error means the pool exists already; it is then left as it is.
    let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    rayon::current_num_threads()
}
