//! The process-wide thread count fixed for candle (`cutbench::threads`). One test in its own
//! binary: it changes the environment, which no other thread may read meanwhile.

#[test]
fn the_thread_count_is_set_once_to_the_available_parallelism_unless_the_user_set_it() {
    std::env::remove_var("RAYON_NUM_THREADS");
    cutbench::threads::fix_thread_count_for_candle();
    let n = std::thread::available_parallelism().unwrap().get();
    assert_eq!(std::env::var("RAYON_NUM_THREADS").unwrap(), n.to_string());
    std::env::set_var("RAYON_NUM_THREADS", "7");
    cutbench::threads::fix_thread_count_for_candle();
    assert_eq!(std::env::var("RAYON_NUM_THREADS").unwrap(), "7", "a user's setting is kept");
}
