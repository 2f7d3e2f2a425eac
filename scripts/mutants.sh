#!/bin/sh
# Mutation testing of cutbench's core with cargo-mutants (issue 15); not part of CI.
#
#   scripts/mutants.sh                 every mutant of the modules in .cargo/mutants.toml (~2,800; ~45 h on 2 cores)
#   scripts/mutants.sh --shard 0/22    the 1-in-22 round-robin sample reported in docs/mutants.md (~1.5 h)
#   scripts/mutants.sh --full ...      also run the two longest end-to-end tests on the real data
#
# Other arguments go to cargo-mutants (e.g. --file src/sim/contact.rs, --in-place in a scratch
# clone to reuse its target folder). Needs cargo-mutants 27.1 and cargo-nextest:
#   cargo install cargo-mutants --locked --version 27.1.0
# Each mutant is built with the `mutants` profile (Cargo.toml) and tested with nextest on every
# core. By default the tests are the whole suite except `reproduce --quick` on the real data twice
# (96 s) and `calibrate` end to end (35 s): together they would triple the time per mutant, and
# skipping them can only make the score lower, never higher. Results land in mutants.out/.
set -eu
cd "$(dirname "$0")/.."
filter='not (test(quick_mode_on_the_real_data_is_identical_with_one_and_two_threads) | test(calibrate_runs_end_to_end_and_writes_a_usable_specimen_folder_and_scenario))'
if [ "${1:-}" = "--full" ]; then
    shift
    exec cargo mutants --test-tool nextest "$@"
fi
exec cargo mutants --test-tool nextest "$@" -- -E "$filter"
