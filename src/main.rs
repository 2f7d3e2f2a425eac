//! The `cutbench` command line: a thin layer over the library.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use cutbench::dataset::{Protocol, REAL_DATA_ENV};
use cutbench::reproduce::{self, config, ReproduceArgs, ReproduceConfig};
use cutbench::sim2real::reading_variation::KnownVariation;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Where the real dataset is looked for when neither --real nor CUTBENCH_REAL_DATA is given
/// (the workspace layout this project is developed in).
const DEFAULT_REAL: &str = "../shared/datasets/aml_robot_cutting_dataset";

/// cutbench: simulation data generator and sim-to-real benchmark for robotic wood cutting.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce the IROS 2020 paper's experiments on a real dataset root.
    Reproduce(ReproduceCmd),
    /// Generate synthetic cuts of a scenario in the real dataset's layout.
    Generate(GenerateCmd),
    /// Compare a real and a synthetic dataset root: statistics per specimen and joint, plots.
    Compare(CompareCmd),
    /// Plot one synthetic cut next to a real one (positions, velocities, torques per joint).
    ShowEpisode(ShowEpisodeCmd),
    /// Sim-to-real gap: Wasserstein distances and a classifier two-sample test, with the
    /// real data's own noise floor (even vs odd repetitions).
    Gap(GapCmd),
    /// How well the dataset's heuristic cutting flag agrees with the simulator's ground truth.
    LabelStudy(LabelStudyCmd),
    /// Learning curves on real data: real only, synthetic only, pretrained + fine-tuned.
    Sim2real(Sim2RealCmd),
    /// Drive the simulated arm with a real bag's recorded commands and compare joint states.
    Replay(ReplayCmd),
    /// Fit the torque bias and each material's cutting resistance to the real data through
    /// replayed bags (F/T force for LVL, joint torques for the solid woods); before/after report.
    Calibrate(CalibrateCmd),
    /// Per parameter family: R² of its parameters from the latent, and the real-data F1 change
    /// when its randomisation is removed.
    Ablate(AblateCmd),
    /// Identify the real arm from its bags: firmware map (twist → joint reference), servo lag
    /// and free-motion torque model, fitted on odd repetitions and scored on even ones.
    Identify(IdentifyCmd),
    /// Blade force of every cut of a root from its joint torques (τ − τ_model = Jᵀ F), checked
    /// against the fixture F/T (real LVL, held-out cuts) or the simulator's truth (synthetic).
    Forces(ForcesCmd),
    /// Cutting detection trained on the simulator's ground-truth contact (and on the heuristic
    /// flag), scored against the F/T-measured contact of held-out real LVL cuts.
    Detect(DetectCmd),
    /// Export a dataset root, real or synthetic, for other tools: `npz` (the model windows,
    /// split and normaliser, for numpy/PyTorch).
    Export(ExportCmd),
    /// Check a generated root: every planned episode present and unchanged (checksums), one
    /// code version; lists the shards to rerun. Exit 1 when incomplete.
    Verify(VerifyCmd),
}

/// Export formats.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ExportFormat {
    /// OUT/windows.npz + OUT/windows.json: the windows as `reproduce` cuts, splits and normalises them.
    Npz,
    /// A LeRobot v3.0 dataset: one episode per cut, one frame per row (parquet + meta/*.json).
    Lerobot,
}

#[derive(Args)]
struct ExportCmd {
    /// Dataset root, real or synthetic. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    root: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Output folder (new or empty).
    #[arg(long)]
    out: PathBuf,
    /// Window length H in rows (as the reproduction scenario's `history_steps`; npz only).
    #[arg(long, default_value_t = 5, value_parser = at_least_one)]
    history_steps: usize,
    /// Split protocol, as `reproduce --protocol` (npz only).
    #[arg(long, value_enum, default_value = "by-cut")]
    protocol: Protocol,
    /// Split seed, as the reproduction scenario's `seed` (npz only).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn run_export(cmd: ExportCmd) -> Result<()> {
    let window = cutbench::dataset::WindowConfig { history_steps: cmd.history_steps, ..Default::default() };
    let args = cutbench::export::ExportArgs { root: real_root(cmd.root), out: cmd.out, window, protocol: cmd.protocol, seed: cmd.seed };
    match cmd.format {
        ExportFormat::Npz => {
            let s = cutbench::export::npz::export(&args).context("export")?;
            eprintln!(
                "wrote {} ({} train, {} validation, {} test windows{})",
                s.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", "),
                s.windows[0],
                s.windows[1],
                s.windows[2],
                if s.contact { ", with ground-truth contact" } else { "" }
            );
        }
        ExportFormat::Lerobot => {
            let s = cutbench::export::lerobot::export(&args.root, &args.out).context("export")?;
            eprintln!(
                "wrote {}: LeRobot {} dataset, {} episodes, {} frames, {} tasks, {} data file(s){}",
                args.out.display(),
                cutbench::export::lerobot::CODEBASE_VERSION,
                s.episodes,
                s.frames,
                s.tasks,
                s.data_files,
                if s.contact { ", with ground-truth contact" } else { "" }
            );
        }
    }
    Ok(())
}

#[derive(Args)]
struct VerifyCmd {
    /// The generated root (holds manifest.json).
    dir: PathBuf,
    /// The number of shards the root was generated with, to name the shards to rerun.
    #[arg(long, value_parser = at_least_one)]
    shards: Option<usize>,
}

/// Whether the root is whole.
fn run_verify(cmd: VerifyCmd) -> Result<bool> {
    let v = cutbench::sim::verify::verify(&cmd.dir, cmd.shards)?;
    println!("{}", v.summary());
    Ok(v.ok())
}

#[derive(Args)]
struct DetectCmd {
    /// Synthetic dataset root (with contact.csv in every cut).
    #[arg(long)]
    synthetic: PathBuf,
    /// Real dataset root: odd repetitions train, even ones test. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// A separate real root whose every cut is a test cut (then every cut of --real trains).
    #[arg(long)]
    test: Option<PathBuf>,
    /// Output folder: labels/, predictions/, results.{json,md}, detect_cut.png.
    #[arg(long)]
    out: PathBuf,
    /// Scenario whose identified arm gives the torque model (force detector, F/T alignment).
    #[arg(long, default_value = "scenarios/paper_twin.toml", value_parser = project_path)]
    scenario: PathBuf,
    /// Rows per causal window.
    #[arg(long, default_value_t = 5)]
    history_steps: usize,
    /// Fraction of the real LVL training cuts (with F/T labels) used to fine-tune.
    #[arg(long, default_value_t = 0.3)]
    fine_tune_fraction: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Do not draw progress.
    #[arg(long)]
    no_progress: bool,
}

fn run_detect(cmd: DetectCmd) -> Result<()> {
    use cutbench::sim2real::detect;
    anyhow::ensure!(cmd.history_steps >= 1, "--history-steps {}: expected at least 1", cmd.history_steps);
    anyhow::ensure!((0.0..=1.0).contains(&cmd.fine_tune_fraction), "--fine-tune-fraction {}: expected a fraction in [0, 1]", cmd.fine_tune_fraction);
    let mut args = detect::DetectArgs::new(cmd.synthetic, real_root(cmd.real), cmd.scenario);
    args.test = cmd.test;
    args.history_steps = cmd.history_steps;
    args.fine_tune_fraction = cmd.fine_tune_fraction;
    args.seed = cmd.seed;
    args.progress = !cmd.no_progress;
    let start = std::time::Instant::now();
    let run = detect::run(&args).context("detect")?;
    let files = detect::write(&cmd.out, &run)?;
    println!("{}", detect::markdown(&run.report));
    eprintln!("wrote {} files into {} in {:.1} s", files.len(), cmd.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args)]
struct ForcesCmd {
    /// Dataset root, real or synthetic. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    root: Option<PathBuf>,
    /// Scenario whose robot and identified arm (its free-motion torque model) are used.
    #[arg(long, default_value = "scenarios/paper_twin.toml", value_parser = project_path)]
    scenario: PathBuf,
    /// Output folder: forces/cut_C_R.csv, forces.{json,md}, figures.
    #[arg(long)]
    out: PathBuf,
}

fn run_forces(cmd: ForcesCmd) -> Result<()> {
    use cutbench::sim2real::blade_force;
    let args = blade_force::ForcesArgs { root: real_root(cmd.root), scenario: cmd.scenario };
    let start = std::time::Instant::now();
    let (report, forces) = blade_force::run(&args).context("forces")?;
    let files = blade_force::write(&cmd.out, &report, &forces)?;
    println!("{}", blade_force::markdown(&report));
    eprintln!("wrote {} files into {} in {:.1} s", files.len(), cmd.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args)]
struct IdentifyCmd {
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// Scenario whose robot is identified and whose hand-set controller is the baseline.
    #[arg(long, default_value = "scenarios/paper_twin.toml", value_parser = project_path)]
    scenario: PathBuf,
    /// Output folder: identified.toml (the data file scenarios name), identify.{json,md}, figures.
    #[arg(long)]
    out: PathBuf,
    /// Nelder–Mead iterations per fitting stage.
    #[arg(long, default_value_t = 150)]
    max_iters: u64,
    /// Do not draw progress.
    #[arg(long)]
    no_progress: bool,
}

fn run_identify(cmd: IdentifyCmd) -> Result<()> {
    use cutbench::sim2real::identify;
    let scenario = cutbench::sim::scenario::Scenario::from_file(&cmd.scenario)?;
    let args =
        identify::IdentifyArgs { real: real_root(cmd.real), scenario: &scenario, scenario_path: cmd.scenario.clone(), out: cmd.out.clone(), max_iters: cmd.max_iters, progress: !cmd.no_progress };
    let start = std::time::Instant::now();
    let id = identify::identify(&args).context("identify")?;
    identify::write(&cmd.out, &id, &args)?;
    println!("{}", identify::markdown(&id));
    eprintln!("wrote {} in {:.1} s", cmd.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args)]
struct AblateCmd {
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// A separate real root used only for testing.
    #[arg(long)]
    test: Option<PathBuf>,
    /// Output folder (generated datasets go to OUT/data and are resumed by a re-run).
    #[arg(long)]
    out: PathBuf,
    /// Ablation experiment file: base scenario, ablation scenarios, training settings.
    #[arg(long, default_value = "scenarios/ablate.toml", conflicts_with = "quick", value_parser = project_path)]
    scenario: PathBuf,
    /// Run scenarios/ablate_quick.toml (two specimens, three repetitions, short training).
    #[arg(long)]
    quick: bool,
    /// Generator threads (default: all cores).
    #[arg(long, value_parser = at_least_one)]
    threads: Option<usize>,
    /// Do not draw progress bars.
    #[arg(long)]
    no_progress: bool,
}

fn run_ablate(cmd: AblateCmd) -> Result<()> {
    use cutbench::sim2real::ablate;
    let path = if cmd.quick { project_path("scenarios/ablate_quick.toml").map_err(anyhow::Error::msg)? } else { cmd.scenario };
    let config = ablate::AblateConfig::from_file(&path)?;
    let args = ablate::AblateArgs { config, real: real_root(cmd.real), test: cmd.test, out: cmd.out, threads: cmd.threads, progress: !cmd.no_progress };
    let start = std::time::Instant::now();
    let r = ablate::run(&args).context("ablate")?;
    ablate::write(&args.out, &args, &r)?;
    println!("{}", std::fs::read_to_string(args.out.join("results.md"))?);
    eprintln!("wrote {} in {:.1} s", args.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args)]
struct CalibrateCmd {
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// Scenario (and, through it, the specimen folder) to calibrate.
    #[arg(long, default_value = "scenarios/paper_twin.toml", value_parser = project_path)]
    scenario: PathBuf,
    /// Output folder: calibrated material files, and calibration/ with the report and scenario.
    #[arg(long)]
    out: PathBuf,
    /// Bags per specimen replayed (0: every bag).
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Nelder–Mead iterations per material.
    #[arg(long, default_value_t = 12)]
    max_iters: u64,
    /// Repetitions per specimen of the generated before/after gap datasets (0: skip the gap).
    #[arg(long, default_value_t = 5)]
    gap_repetitions: u32,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = at_least_one)]
    threads: Option<usize>,
    /// Do not draw progress bars.
    #[arg(long)]
    no_progress: bool,
}

fn run_calibrate(cmd: CalibrateCmd) -> Result<()> {
    use cutbench::sim2real::calibrate;
    let plan = cutbench::sim::generate::Plan::load(&cmd.scenario, None)?;
    let start = std::time::Instant::now();
    let args = calibrate::CalibrateArgs {
        plan: &plan,
        real: real_root(cmd.real),
        out: cmd.out.clone(),
        reps: cmd.reps,
        max_iters: cmd.max_iters,
        gap_repetitions: cmd.gap_repetitions,
        threads: cmd.threads,
        progress: !cmd.no_progress,
    };
    let c = calibrate::calibrate(&args).context("calibrate")?;
    println!("{}", calibrate::markdown(&c));
    eprintln!("wrote {} in {:.1} s", cmd.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args)]
struct ReplayCmd {
    /// One bag to replay (robot_data/cut_C/cut_C_R.bag).
    #[arg(long, conflicts_with = "all", required_unless_present = "all")]
    bag: Option<PathBuf>,
    /// Specimen number C of --bag (default: from its file name cut_C_R.bag).
    #[arg(long, requires = "bag")]
    specimen: Option<u32>,
    /// Repetition R of --bag (default: from its file name cut_C_R.bag).
    #[arg(long, requires = "bag")]
    repetition: Option<u32>,
    /// Replay every bag under --real/robot_data.
    #[arg(long)]
    all: bool,
    /// With --all: only the cuts `identify` holds out (even repetitions).
    #[arg(long, requires = "all")]
    held_out: bool,
    /// With --all: only the cuts `identify` fits (odd repetitions), e.g. to fit the sensor noise
    /// from the torque reading variation.
    #[arg(long, requires = "all", conflicts_with = "held_out")]
    fitted: bool,
    /// Real dataset root (for --all; with --bag, its export of the cut is checked against the bag). Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// Scenario whose controller, contact, sensor and geometry centres are used.
    #[arg(long, default_value = "scenarios/paper_twin.toml", value_parser = project_path)]
    scenario: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Do not draw a progress bar.
    #[arg(long)]
    no_progress: bool,
}

fn run_replay(cmd: ReplayCmd) -> Result<()> {
    use cutbench::sim2real::replay;
    let plan = cutbench::sim::generate::Plan::load(&cmd.scenario, None)?;
    if cmd.all {
        let start = std::time::Instant::now();
        let (pooled, per_cut) = replay::replay_all(
            &plan,
            &real_root(cmd.real),
            match (cmd.held_out, cmd.fitted) {
                (true, _) => replay::BagSelection::HeldOut,
                (_, true) => replay::BagSelection::Fitted,
                _ => replay::BagSelection::All,
            },
            !cmd.no_progress,
        )?;
        let known = KnownVariation::of_scenario(&plan.scenario);
        replay::write(&cmd.out, &pooled, &per_cut, &known)?;
        let rmse = pooled.rmse();
        for ch in replay::CHANNELS {
            for ph in replay::PHASES {
                if let Some(v) = rmse.get(ch).and_then(|p| p.get(ph)) {
                    println!("{ch:8} {ph:7} RMSE j1..j6: {}", v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(" "));
                }
            }
        }
        println!("across the feed (blade x range over the flagged span, median per specimen), recorded / simulated:");
        for (k, (r, s)) in replay::across_feed_by_specimen(&per_cut) {
            println!("  cut_{k}: {:.1} / {:.1} mm ({} cuts)", 1e3 * r.range_median_m, 1e3 * s.range_median_m, r.cuts);
        }
        println!("torque reading variation in free motion (row to row, N·m), recorded / simulated by joint speed, and the noise line that adds the excess over the simulated variation, the parked noise and the drift's row-to-row share:");
        for (j, v) in pooled.torque_variation.report(&known).iter().enumerate() {
            let bins: Vec<String> = v.bins.iter().map(|b| format!("{:.2}: {:.3}/{:.3}", b.mean_speed_rad_per_s, b.recorded_nm, b.simulated_nm)).collect();
            println!("  j{}: {} | running {:.3} N·m + {:.2} N·m per rad/s", j + 1, bins.join("  "), v.running_nm, v.per_speed);
        }
        eprintln!("replayed {} cuts into {} in {:.1} s", per_cut.len(), cmd.out.display(), start.elapsed().as_secs_f64());
        return Ok(());
    }
    let bag_path = cmd.bag.expect("clap requires --bag without --all");
    let (spec_no, rep, source) = replay::bag_identity(&bag_path, cmd.specimen, cmd.repetition)?;
    let specimen = plan.catalogue.specimens().into_iter().find(|s| s.number == spec_no).with_context(|| format!("specimen {spec_no} is in no specimen file"))?;
    let bag = cutbench::sim2real::bag::read_bag(&bag_path)?;
    let checked = replay::check_against_export(&bag, &real_root(cmd.real), spec_no, rep)?;
    eprintln!(
        "replaying {} as cut_{spec_no}_{rep} ({} {}; {})",
        bag_path.display(),
        match source {
            replay::Identity::FileName => "from the file name,",
            replay::Identity::Flags => "from --specimen/--repetition,",
        },
        specimen.describe(),
        if checked { "its joint states match the real export" } else { "no real export of that cut to check against" }
    );
    let r = replay::replay(&plan, &bag, &specimen, rep, &bag_path).with_context(|| format!("{}: no joint states to replay", bag_path.display()))?;
    std::fs::create_dir_all(&cmd.out)?;
    cutbench::sim::compare::show_episode(&r.recorded, &r.simulated, &cmd.out.join(format!("replay_cut_{spec_no}_{rep}.png")))?;
    replay::write(&cmd.out, &r.errors, &[replay::CutReplay::of(format!("cut_{spec_no}_{rep}"), &r)], &KnownVariation::of_scenario(&plan.scenario))?;
    for (ch, phases) in r.errors.rmse() {
        for (ph, v) in phases {
            println!("{ch:8} {ph:7} RMSE j1..j6: {}", v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(" "));
        }
    }
    Ok(())
}

#[derive(Args)]
struct Sim2RealCmd {
    /// Synthetic dataset root.
    #[arg(long)]
    synthetic: PathBuf,
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// A separate real root used only for testing.
    #[arg(long)]
    test: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Run the built-in quick experiment (scenarios/sim2real_quick.toml).
    #[arg(long, conflicts_with = "scenario")]
    quick: bool,
    /// Experiment file (default: the built-in scenarios/sim2real.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Do not draw a progress bar.
    #[arg(long)]
    no_progress: bool,
}

fn run_sim2real(cmd: Sim2RealCmd) -> Result<()> {
    use cutbench::sim2real::curves;
    let config = match (&cmd.scenario, cmd.quick) {
        (Some(p), _) => curves::Sim2RealConfig::parse(&cutbench::data_file::read(p)?, p)?,
        (None, true) => curves::Sim2RealConfig::parse(curves::QUICK, Path::new("scenarios/sim2real_quick.toml (built in)"))?,
        (None, false) => curves::Sim2RealConfig::parse(curves::DEFAULT, Path::new("scenarios/sim2real.toml (built in)"))?,
    };
    let args = curves::Sim2RealArgs { synthetic: cmd.synthetic, real: real_root(cmd.real), test: cmd.test, config, progress: !cmd.no_progress };
    let start = std::time::Instant::now();
    let raw = curves::run(&args).context("sim2real")?;
    curves::write(&cmd.out, &args, &raw)?;
    println!("{}", std::fs::read_to_string(cmd.out.join("results.md"))?);
    eprintln!("wrote {} in {:.1} s", cmd.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args)]
struct GapCmd {
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// Synthetic dataset root.
    #[arg(long)]
    synthetic: PathBuf,
    /// Output folder for gap.json, gap.md and gap_w1_torque.png.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the classifier's subsample.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Windows per side for the classifier two-sample test.
    #[arg(long, default_value_t = 4000)]
    max_windows: usize,
}

#[derive(Args)]
struct LabelStudyCmd {
    /// Synthetic dataset root (with contact.csv in every cut).
    #[arg(long)]
    synthetic: PathBuf,
    /// Output folder for labels.json and labels.md.
    #[arg(long)]
    out: PathBuf,
}

fn run_gap(cmd: GapCmd) -> Result<()> {
    use cutbench::sim2real::gap;
    let pb = indicatif::ProgressBar::new_spinner();
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb.set_message("gap: loading both roots");
    let real = cutbench::dataset::load_root(&real_root(cmd.real))?;
    let synthetic = cutbench::dataset::load_root_as(&cmd.synthetic, cutbench::dataset::Role::Synthetic)?;
    pb.set_message("gap: synthetic vs real (distances, classifier two-sample test)");
    let syn = gap::gap(&real, &synthetic, cmd.seed, cmd.max_windows)?;
    pb.set_message("gap: real vs real (the noise floor)");
    let (even, odd) = gap::halves(&real);
    let floor = gap::gap(&even, &odd, cmd.seed, cmd.max_windows)?;
    pb.finish_and_clear();
    gap::write(&cmd.out, &syn, &floor)?;
    println!("{}", gap::markdown(&syn, &floor));
    Ok(())
}

fn run_label_study(cmd: LabelStudyCmd) -> Result<()> {
    use cutbench::sim2real::labels;
    let ds = cutbench::dataset::load_root_as(&cmd.synthetic, cutbench::dataset::Role::Synthetic)?;
    let (per, all) = labels::study(&ds)?;
    anyhow::ensure!(all.rows > 0, "{}: no cut has a contact.csv with one row per joint-state row", cmd.synthetic.display());
    labels::write(&cmd.out, &per, &all).with_context(|| format!("writing into {}", cmd.out.display()))?;
    println!("{}", labels::markdown(&per, &all));
    Ok(())
}

#[derive(Args)]
struct CompareCmd {
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// Synthetic dataset root (written by `cutbench generate`).
    #[arg(long)]
    synthetic: PathBuf,
    /// Output folder for compare.json, compare.md and the plots.
    #[arg(long)]
    out: PathBuf,
    /// Scenario whose identified arm gives the torque model of the blade-force section (and whose
    /// robot the blade heights of the cut-height section).
    #[arg(long, default_value = "scenarios/paper_twin.toml", value_parser = project_path)]
    scenario: PathBuf,
}

#[derive(Args)]
struct ShowEpisodeCmd {
    /// Real dataset root. Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// Synthetic dataset root.
    #[arg(long)]
    synthetic: PathBuf,
    /// Specimen number C (cut_C).
    #[arg(long)]
    specimen: u32,
    /// Repetition R (cut_C_R) of both roots.
    #[arg(long, default_value_t = 1)]
    repetition: u32,
    /// Output PNG (or .svg).
    #[arg(long)]
    out: PathBuf,
}

fn run_compare(cmd: CompareCmd) -> Result<()> {
    let real = cutbench::dataset::load_root(&real_root(cmd.real))?;
    let synthetic = cutbench::dataset::load_root_as(&cmd.synthetic, cutbench::dataset::Role::Synthetic)?;
    let mut c = cutbench::sim::compare::compare(&real, &synthetic)?;
    let plan = cutbench::sim::plan::Plan::load(&cmd.scenario, None)?;
    let kin = cutbench::robot::Kinematics::new(&plan.robot)?;
    {
        use cutbench::sim2real::blade_force;
        let (est, provenance) = blade_force::estimator_for(&cmd.scenario).context("the blade-force section")?;
        let (r, real_forces) = blade_force::report(&est, &provenance, &real)?;
        let (y, _) = blade_force::report(&est, &provenance, &synthetic)?;
        c.torque_force = Some(blade_force::torque_force(&r, &y));
        c.passes = Some(cutbench::sim2real::passes::comparison(&real_forces, &kin, &real, &synthetic).context("the passes section")?);
    }
    c.cut_heights = Some(cutbench::sim::compare::cut_heights_of(&kin, &real, &synthetic));
    c.lateral = Some(cutbench::sim::compare::lateral_of(&kin, &real, &synthetic));
    let files = cutbench::sim::compare::write_all(&c, &real, &synthetic, &cmd.out)?;
    println!("{}", cutbench::sim::compare::markdown(&c));
    eprintln!("wrote {} files into {}", files.len(), cmd.out.display());
    Ok(())
}

fn run_show_episode(cmd: ShowEpisodeCmd) -> Result<()> {
    use cutbench::dataset::layout::cut_dir;
    use cutbench::dataset::loader::load_cut;
    let real_dir = cut_dir(&real_root(cmd.real), cmd.specimen, cmd.repetition);
    let syn_dir = cut_dir(&cmd.synthetic, cmd.specimen, cmd.repetition);
    let real = load_cut(&real_dir, cmd.specimen, cmd.repetition)?;
    let synthetic = load_cut(&syn_dir, cmd.specimen, cmd.repetition)?;
    cutbench::sim::compare::show_episode(&real, &synthetic, &cmd.out)?;
    eprintln!("wrote {}", cmd.out.display());
    Ok(())
}

#[derive(Args)]
struct GenerateCmd {
    /// Scenario file (e.g. scenarios/paper_twin.toml).
    #[arg(long)]
    scenario: PathBuf,
    /// Output dataset root (DIR/data/cut_C/cut_C_R/joint_J.csv, DIR/manifest.json).
    #[arg(long)]
    out: PathBuf,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long, value_parser = at_least_one)]
    threads: Option<usize>,
    /// Run only shard K of N (`K/N`, 1-based); shards write disjoint episodes. Default: from
    /// SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT (a SLURM job array) or JOB_COMPLETION_INDEX
    /// with CUTBENCH_SHARD_COUNT (a Kubernetes Indexed Job), else the whole scenario.
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Do not draw a progress bar.
    #[arg(long)]
    no_progress: bool,
    /// Write into a non-empty folder that holds no cutbench manifest (a folder that looks like a
    /// real dataset is refused even then).
    #[arg(long)]
    force: bool,
}

fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let (k, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: expected K/N, e.g. 1/4"))?;
    let k: usize = k.trim().parse().map_err(|_| format!("`{s}`: K is not a number"))?;
    let n: usize = n.trim().parse().map_err(|_| format!("`{s}`: N is not a number"))?;
    if k == 0 || n == 0 || k > n {
        return Err(format!("`{s}`: expected 1 <= K <= N"));
    }
    Ok((k, n))
}

fn run_generate(cmd: GenerateCmd) -> Result<()> {
    let shard = cutbench::sim::shard::resolve(cmd.shard, |v| std::env::var(v).ok()).map_err(anyhow::Error::msg)?;
    if let Some(s) = shard {
        eprintln!("generate: shard {}/{} (from {})", s.k, s.n, s.source);
    }
    let args = cutbench::sim::generate::GenerateArgs {
        scenario: cmd.scenario,
        out: cmd.out,
        seed: cmd.seed,
        threads: cmd.threads,
        shard: shard.map(|s| (s.k, s.n)),
        progress: !cmd.no_progress,
        force: cmd.force,
    };
    let start = std::time::Instant::now();
    let report = cutbench::sim::generate::generate(&args).with_context(|| format!("generate {}", args.scenario.display()))?;
    let eps = &report.manifest.episodes;
    let retries: usize = eps.iter().map(|e| e.summary.retries).sum();
    let severed = eps.iter().filter(|e| e.summary.severed).count();
    println!(
        "{}: {} episodes simulated, {} already complete; {} in the folder ({} missing), {} severed, {} retract-and-retry events; {:.1} s",
        args.out.display(),
        report.simulated,
        report.skipped,
        eps.len(),
        report.manifest.missing.len(),
        severed,
        retries,
        start.elapsed().as_secs_f64()
    );
    for w in report.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(())
}

#[derive(Args)]
struct ReproduceCmd {
    /// Real dataset root (the folder that holds data/cut_C/cut_C_R/joint_J.csv).
    /// Default: $CUTBENCH_REAL_DATA, else ../shared/datasets/aml_robot_cutting_dataset.
    #[arg(long, env = REAL_DATA_ENV)]
    real: Option<PathBuf>,
    /// A second dataset root used only as the test set (train and validate on --real).
    #[arg(long)]
    test: Option<PathBuf>,
    /// Split protocol: `random` (the paper's 80/10/10 over windows; leaks), `by-cut` (whole
    /// repetitions per split, stratified by specimen) or `last-cuts` (the last repetitions of
    /// each specimen held out).
    #[arg(long, value_enum, default_value = "by-cut")]
    protocol: Protocol,
    /// Output folder for results.json, results.md, figures and model checkpoints.
    #[arg(long)]
    out: PathBuf,
    /// Run the small built-in quick sweep (scenarios/reproduce_quick.toml; about a minute).
    #[arg(long, conflicts_with = "scenario")]
    quick: bool,
    /// A reproduction scenario file (default: the built-in scenarios/reproduce_paper.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the scenario's window length H (rows).
    #[arg(long)]
    history_steps: Option<usize>,
    /// Override the scenario's `[selection] folds`: grouped k-fold over the non-test cuts for
    /// model selection (1 = a single train/validation split).
    #[arg(long)]
    folds: Option<usize>,
    /// Do not draw progress bars.
    #[arg(long)]
    no_progress: bool,
}

/// A relative path that does not exist from the current folder is looked up in the source tree
/// this binary was built from, so the built-in defaults (`scenarios/paper_twin.toml`, …) work
/// from any folder.
fn project_path(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if p.is_relative() && !p.exists() {
        let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(&p);
        if built.exists() {
            return Ok(built);
        }
    }
    Ok(p)
}

/// Parses a count that must be at least 1 (`--threads`).
fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("0: expected at least 1 (leave the flag out to use every core)".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{s}: {e}")),
    }
}

fn real_root(arg: Option<PathBuf>) -> PathBuf {
    arg.unwrap_or_else(|| PathBuf::from(DEFAULT_REAL))
}

fn run_reproduce(cmd: ReproduceCmd) -> Result<()> {
    let mut cfg = match (&cmd.scenario, cmd.quick) {
        (Some(path), _) => ReproduceConfig::from_file(path)?,
        (None, true) => ReproduceConfig::parse(config::QUICK, Path::new("scenarios/reproduce_quick.toml (built in)"))?,
        (None, false) => ReproduceConfig::parse(config::PAPER, Path::new("scenarios/reproduce_paper.toml (built in)"))?,
    };
    if let Some(seed) = cmd.seed {
        cfg.seed = seed;
    }
    if let Some(h) = cmd.history_steps {
        anyhow::ensure!(h >= 1, "--history-steps {h}: expected at least 1");
        cfg.window.history_steps = h;
    }
    if let Some(k) = cmd.folds {
        anyhow::ensure!(k >= 1, "--folds {k}: expected at least 1 (1 = a single train/validation split)");
        cfg.selection.folds = k;
    }
    let args = ReproduceArgs { real: real_root(cmd.real), test: cmd.test, protocol: cmd.protocol, out: cmd.out, config: cfg, progress: !cmd.no_progress };
    if args.protocol.leaks() && args.test.is_none() {
        eprintln!("warning: --protocol random splits windows, not cuts: neighbouring windows of one cut land in train and test, which inflates scores (see results.md)");
    }
    let start = std::time::Instant::now();
    reproduce::run(&args).with_context(|| format!("reproduce on {}", args.real.display()))?;
    let md = std::fs::read_to_string(args.out.join("results.md")).context("reading results.md back")?;
    println!("{md}");
    eprintln!("wrote {} in {:.1} s", args.out.display(), start.elapsed().as_secs_f64());
    Ok(())
}

/// The error and its causes, each printed once (a cause whose text its parent already shows,
/// such as an OS error inside a file error, is not repeated).
fn error_chain(err: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in err.chain() {
        let c = cause.to_string();
        if msg.contains(&c) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&c);
    }
    msg
}

fn main() -> ExitCode {
    cutbench::threads::configure();
    let cli = Cli::parse();
    // Every command that writes a folder checks it before any work.
    let out = match &cli.command {
        Command::Reproduce(c) => Some(&c.out),
        Command::Generate(c) => Some(&c.out),
        Command::Compare(c) => Some(&c.out),
        Command::ShowEpisode(_) => None,
        Command::Gap(c) => Some(&c.out),
        Command::LabelStudy(c) => Some(&c.out),
        Command::Sim2real(c) => Some(&c.out),
        Command::Replay(c) => Some(&c.out),
        Command::Calibrate(c) => Some(&c.out),
        Command::Ablate(c) => Some(&c.out),
        Command::Identify(c) => Some(&c.out),
        Command::Forces(c) => Some(&c.out),
        Command::Detect(c) => Some(&c.out),
        Command::Verify(_) => None,
        Command::Export(c) => Some(&c.out),
    };
    if let Some(Err(e)) = out.map(|o| cutbench::io::check_output_folder(o)) {
        eprintln!("error: --out {e}");
        return ExitCode::from(2);
    }
    // Ctrl-C: say what is kept (episodes are written whole, results atomically) and exit 130.
    let _ = ctrlc::set_handler(|| {
        let n = cutbench::sim::generate::EPISODES_WRITTEN.load(std::sync::atomic::Ordering::Relaxed);
        let episodes = if n > 0 { format!("{n} episodes were written whole; ") } else { String::new() };
        eprintln!("\ninterrupted: {episodes}finished outputs are kept and no file is left half-written; rerun the same command to resume");
        std::process::exit(130);
    });
    let result = match cli.command {
        Command::Reproduce(cmd) => run_reproduce(cmd),
        Command::Generate(cmd) => run_generate(cmd),
        Command::Compare(cmd) => run_compare(cmd),
        Command::ShowEpisode(cmd) => run_show_episode(cmd),
        Command::Gap(cmd) => run_gap(cmd),
        Command::LabelStudy(cmd) => run_label_study(cmd),
        Command::Sim2real(cmd) => run_sim2real(cmd),
        Command::Replay(cmd) => run_replay(cmd),
        Command::Calibrate(cmd) => run_calibrate(cmd),
        Command::Ablate(cmd) => run_ablate(cmd),
        Command::Identify(cmd) => run_identify(cmd),
        Command::Forces(cmd) => run_forces(cmd),
        Command::Detect(cmd) => run_detect(cmd),
        Command::Export(cmd) => run_export(cmd),
        Command::Verify(cmd) => match run_verify(cmd) {
            Ok(true) => Ok(()),
            Ok(false) => return ExitCode::FAILURE,
            Err(e) => Err(e),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", error_chain(&err));
            ExitCode::from(2)
        }
    }
}
