//! Soak run (not a test): 2,000 episodes over all 25 specimens of `scenarios/full_grid.toml`
//! (every parameter family randomised, 80 repetitions each), checking every sampled row of
//! every episode: all values finite, every joint within its URDF position limits, no joint
//! faster than twice its velocity limit and no torque reading more than 25 % above what its
//! actuator can deliver (`[robot] backdrive_torque_ratio` × its effort limit; the margin is for
//! the rotor's inertia torque, joint friction and sensor noise, which the reading includes).
//! Prints the findings and writes `target/bench/soak.json`; exits 1 on any violation.
//!
//! Run: `cargo bench --bench soak` (about 7 minutes on 2 cores); `cargo bench --bench soak --
//! cut_10_20 cut_5_64` re-runs only the named episodes (as the findings name them) and writes
//! `target/bench/soak_named.json` instead.

use cutbench::sim::generate::Plan;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

const REPETITIONS: u32 = 80;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let base = Plan::load(&root.join("scenarios/full_grid.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    let mut scenario = base.scenario.clone();
    scenario.repetitions = REPETITIONS;
    let plan = base.derive(scenario).unwrap_or_else(|e| panic!("{e}"));
    let only: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    let mut episodes = plan.episodes();
    if !only.is_empty() {
        episodes.retain(|(s, r)| only.contains(&format!("cut_{}_{r}", s.number)));
        if episodes.len() != only.len() {
            eprintln!("soak: {} of the {} named episodes exist (names are cut_<specimen>_<repetition>, repetitions 1…{REPETITIONS})", episodes.len(), only.len());
            std::process::exit(2);
        }
    }
    let m = &plan.robot;
    let limits: Vec<Option<(f64, f64)>> =
        m.spec.joints.iter().map(|name| m.urdf.joints.iter().find(|j| &j.name == name).and_then(|j| (j.limit.upper > j.limit.lower).then_some((j.limit.lower, j.limit.upper)))).collect();
    let vmax = m.velocity_limit_rad_per_s;
    let capacity = m.torque_limits().hold_nm;
    println!("soak: {} episodes ({} specimens × {REPETITIONS}), randomised families {:?}", episodes.len(), plan.specimens.len(), plan.scenario.randomize);
    let t0 = Instant::now();
    let results: Vec<(String, Vec<String>, bool, bool, usize, [f64; 6])> = episodes
        .par_iter()
        .map(|(s, r)| {
            let name = format!("cut_{}_{r}", s.number);
            let ep = match plan.simulate(s, *r) {
                Ok(e) => e,
                Err(e) => return (name, vec![format!("failed: {e}")], false, false, 0, [0.0; 6]),
            };
            let mut bad = Vec::new();
            let mut load = [0.0f64; 6];
            for (k, row) in ep.raw_rows.iter().enumerate() {
                let vals = row.position_rad.iter().chain(&row.velocity_rad_per_s).chain(&row.torque_nm).chain([&row.contact_force_n, &row.ft_force_n, &row.ft_vibration_n]);
                if vals.into_iter().any(|v| !v.is_finite()) {
                    bad.push(format!("row {k}: a value is not finite"));
                }
                for j in 0..6 {
                    if let Some((lo, hi)) = limits[j] {
                        if row.position_rad[j] < lo - 1e-3 || row.position_rad[j] > hi + 1e-3 {
                            bad.push(format!("row {k}: joint {} at {:.3} rad, outside [{lo:.3}, {hi:.3}]", j + 1, row.position_rad[j]));
                        }
                    }
                    if row.velocity_rad_per_s[j].abs() > 2.0 * vmax[j] {
                        bad.push(format!("row {k}: joint {} at {:.3} rad/s, over twice its limit", j + 1, row.velocity_rad_per_s[j]));
                    }
                    load[j] = load[j].max(row.torque_nm[j].abs() / capacity[j]);
                    if row.torque_nm[j].abs() > 1.25 * capacity[j] {
                        bad.push(format!("row {k}: joint {} torque {:.1} N·m, over 1.25 × its actuator's capacity {:.1}", j + 1, row.torque_nm[j], capacity[j]));
                    }
                }
            }
            bad.truncate(3);
            (name, bad, ep.summary.severed, ep.summary.missed, ep.summary.rows, load)
        })
        .collect();
    let wall = t0.elapsed().as_secs_f64();
    let failed: Vec<_> = results.iter().filter(|r| !r.1.is_empty()).collect();
    let severed = results.iter().filter(|r| r.2).count();
    let missed = results.iter().filter(|r| r.3).count();
    let empty = results.iter().filter(|r| r.4 == 0).count();
    println!(
        "{} episodes in {wall:.0} s ({:.0} ms each on {} threads): {} with a violation, {severed} severed, {missed} missed the rod, {empty} with no kept row",
        results.len(),
        1000.0 * wall / results.len() as f64 * rayon::current_num_threads() as f64,
        rayon::current_num_threads(),
        failed.len()
    );
    for f in failed.iter().take(20) {
        println!("  {}: {}", f.0, f.1.join("; "));
    }
    let load: [f64; 6] = std::array::from_fn(|j| results.iter().fold(0.0f64, |m, r| m.max(r.5[j])));
    println!("largest torque reading / actuator capacity, j1…j6: {}", load.map(|l| format!("{l:.2}")).join(" "));
    let json = serde_json::json!({
        "episodes": results.len(), "wall_s": wall, "threads": rayon::current_num_threads(),
        "violations": failed.iter().map(|f| serde_json::json!({"cut": f.0, "problems": f.1})).collect::<Vec<_>>(),
        "severed": severed, "missed": missed, "no_kept_row": empty, "largest_torque_over_capacity": load,
    });
    let dir = root.join("target/bench");
    std::fs::create_dir_all(&dir).unwrap();
    let file = if only.is_empty() { "soak.json" } else { "soak_named.json" };
    std::fs::write(dir.join(file), serde_json::to_string_pretty(&json).unwrap()).unwrap();
    if !failed.is_empty() {
        std::process::exit(1);
    }
}
