//! Physics benchmark (not a test): simulation steps per second and real-time factor of the
//! generator, single-threaded and with all cores, against peers measured in the same run — the
//! bare rapier3d multibody step of the same arm with no controller, contact or sensors, and
//! MuJoCo stepping the same URDF with position servos (`mujoco_arm.py`, when
//! `CUTBENCH_PEER_PYTHON` has `mujoco`). Writes `target/bench/physics.json`.
//!
//! Then the cost of generation against the number of episodes (12, 24, 48, 96 of
//! paper_twin's, evenly spaced over its specimens) on one thread and on all: wall time and
//! core-seconds per 1,000 cuts, plotted in `target/bench/scaling.svg` (a straight line through
//! the origin when the cost is linear in episodes).
//!
//! Run: `cargo bench --bench physics`.

mod common;

use cutbench::robot::{Arm, RobotModel, RobotSpec};
use cutbench::sim::generate::Plan;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let plan = Plan::load(&root.join("scenarios/paper_twin.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    // 24 episodes spread over the 12 specimens.
    let episodes: Vec<_> = plan.episodes().into_iter().filter(|(_, r)| *r <= 2).collect();
    let dt = plan.scenario.physics.dt_s;

    // Peer: the bare plant, holding its start pose with gravity torques, single thread.
    let model = RobotModel::load(&RobotSpec::default(), &root.join("scenarios")).unwrap();
    let q0 = plan.scenario.start.joint_positions_rad;
    let mut arm = Arm::new(&model, &q0, dt, plan.scenario.physics.solver_substeps);
    arm.step(&[0.0; 6], [0.0; 3], [0.0; 3]);
    let n_bare = 100_000;
    let t0 = Instant::now();
    for _ in 0..n_bare {
        let g = arm.gravity_torque();
        arm.step(&g, [0.0; 3], [0.0; 3]);
    }
    let bare = n_bare as f64 / t0.elapsed().as_secs_f64();

    let run = |parallel: bool| -> (usize, f64, f64) {
        let t0 = Instant::now();
        let sims: Vec<(usize, f64)> = if parallel {
            episodes.par_iter().map(|(s, r)| plan.simulate(s, *r).map(|e| (e.summary.steps, e.summary.duration_s)).unwrap()).collect()
        } else {
            episodes.iter().map(|(s, r)| plan.simulate(s, *r).map(|e| (e.summary.steps, e.summary.duration_s)).unwrap()).collect()
        };
        let wall_s = t0.elapsed().as_secs_f64();
        let steps: usize = sims.iter().map(|s| s.0).sum();
        let sim_s: f64 = sims.iter().map(|s| s.1).sum();
        (steps, steps as f64 / wall_s, sim_s / wall_s)
    };
    let single = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| run(false));
    let all = run(true);
    let threads = rayon::current_num_threads();
    println!("cutbench physics benchmark — {} episodes of paper_twin, dt = {dt} s", episodes.len());
    println!("| configuration | steps/s | real-time factor | ratio to bare plant |");
    println!("|---|---|---|---|");
    println!("| bare rapier multibody step (peer, 1 thread) | {bare:.0} | {:.1} | 1.00 |", bare * dt);
    println!("| generator, 1 thread | {:.0} | {:.1} | {:.2} |", single.1, single.2, single.1 / bare);
    println!("| generator, {threads} threads | {:.0} | {:.1} | {:.2} |", all.1, all.2, all.1 / bare);
    println!("\n{} physics steps per run; speed-up with {threads} threads: {:.2}×", single.0, all.1 / single.1);
    let mujoco = common::run_json("mujoco_arm.py", &[root.display().to_string(), "--steps".into(), "200000".into()], true);
    match &mujoco {
        Ok(v) => {
            let m = v["steps_per_s"].as_f64().unwrap_or(f64::NAN);
            println!(
                "\n| peer: {} on the same URDF, 1 thread | {m:.0} steps/s | bare rapier / MuJoCo {:.2} | generator (1 thread) / MuJoCo {:.2} |",
                v["engine"].as_str().unwrap_or("mujoco"),
                bare / m,
                single.1 / m
            );
        }
        Err(why) => println!("\nMuJoCo peer {why}"),
    }
    // Scaling: wall time against episodes, one thread and all (episodes evenly spaced over the
    // plan, so every size holds every specimen).
    let all_eps = plan.episodes();
    let sizes = [12usize, 24, 48, 96];
    let mut scaling = Vec::new();
    let mut series = Vec::new();
    println!("\n| episodes | threads | wall (s) | core-s per 1,000 cuts |");
    println!("|---|---|---|---|");
    for t in [1usize, threads] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
        let mut points = Vec::new();
        for &n in &sizes {
            let eps: Vec<_> = (0..n.min(all_eps.len())).map(|i| all_eps[i * all_eps.len() / n].clone()).collect();
            let t0 = Instant::now();
            pool.install(|| eps.par_iter().for_each(|(s, r)| drop(plan.simulate(s, *r).unwrap())));
            let wall_s = t0.elapsed().as_secs_f64();
            let core_s_per_1000 = wall_s * t as f64 / eps.len() as f64 * 1000.0;
            println!("| {} | {t} | {wall_s:.2} | {core_s_per_1000:.0} |", eps.len());
            points.push((eps.len() as f64, wall_s));
            scaling.push(serde_json::json!({ "episodes": eps.len(), "threads": t, "wall_s": wall_s, "core_s_per_1000_cuts": core_s_per_1000 }));
        }
        series.push(cutbench::plot::Series { name: format!("{t} thread{}", if t == 1 { "" } else { "s" }), points, errors: Vec::new() });
        if threads == 1 {
            break;
        }
    }
    let chart =
        cutbench::plot::LineChart { title: "generation cost against episodes (paper_twin)".into(), x_label: "episodes".into(), y_label: "wall time (s)".into(), series, log_y: false, y_range: None };
    let svg = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench/scaling.svg");
    std::fs::create_dir_all(svg.parent().unwrap()).unwrap();
    match cutbench::plot::line_chart(&svg, &chart) {
        Ok(()) => println!("wrote {}", svg.display()),
        Err(e) => println!("scaling plot not written: {e}"),
    }
    common::write_json(
        "physics",
        &serde_json::json!({
            "dt_s": dt,
            "threads": threads,
            "steps_per_s": { "bare_1t": bare, "generator_1t": single.1, "generator_all": all.1, "mujoco_1t": mujoco.as_ref().ok().and_then(|v| v["steps_per_s"].as_f64()) },
            "peer_note": mujoco.as_ref().err(),
            "scaling": scaling,
        }),
    );
}
