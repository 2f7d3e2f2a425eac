//! Thread count for candle's matrix products, fixed once per process.
//!
//! candle 0.11.1 asks for its thread count on **every** matrix product
//! (`candle_core::utils::get_num_threads`): with `RAYON_NUM_THREADS` unset it calls
//! `num_cpus::get_physical`, which opens and parses `/proc/cpuinfo` each time. Profiled on
//! `cutbench sim2real` (perf, 2 cores): 30 % of the run was the kernel formatting
//! `/proc/cpuinfo`, more in parsing it. Setting the variable once makes that call an
//! environment lookup.

/// Sets `RAYON_NUM_THREADS` to the machine's available parallelism (rayon's own default, so
/// rayon's pools are unchanged) unless the user set it. Call it first in `main`, before any
/// thread exists: changing the environment while other threads may read it is unsound.
pub fn fix_thread_count_for_candle() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        let n = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        std::env::set_var("RAYON_NUM_THREADS", n.to_string());
    }
}
