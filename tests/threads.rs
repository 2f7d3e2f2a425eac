//! The process-wide thread set-up (`cutbench::threads`). One test in its own binary: it
//! changes the environment and builds the global pool, which no other test may race.

#[test]
fn the_pool_gets_the_users_thread_count_and_candle_one_thread() {
    std::env::set_var("RAYON_NUM_THREADS", "3");
    assert_eq!(cutbench::threads::requested_threads(), 3);
    assert_eq!(cutbench::threads::configure(), 3, "the global pool has the user's count");
    assert_eq!(rayon::current_num_threads(), 3);
    assert_eq!(std::env::var("RAYON_NUM_THREADS").unwrap(), "1", "candle's matmuls are told one thread");
    // Unset, zero or garbage: the machine's parallelism.
    let cores = std::thread::available_parallelism().unwrap().get();
    for v in [None, Some("0"), Some("many")] {
        match v {
            None => std::env::remove_var("RAYON_NUM_THREADS"),
            Some(v) => std::env::set_var("RAYON_NUM_THREADS", v),
        }
        assert_eq!(cutbench::threads::requested_threads(), cores, "{v:?}");
    }
    // A second call keeps the pool that exists.
    assert_eq!(cutbench::threads::configure(), 3);
}
