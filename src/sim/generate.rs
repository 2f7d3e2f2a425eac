//! `cutbench generate`: runs every episode of a scenario headlessly, in parallel, and writes
//! `OUT/data/cut_C/cut_C_R/joint_J.csv` in the real dataset's layout (7 columns, the export's
//! labelling and trimming), `cut_C_R/contact.csv` (ground-truth contact per row),
//! `cut_C_R/episode.json` (every sampled parameter and the outcome), and `OUT/manifest.json`.
//!
//! Same seed → byte-identical output whatever the thread count or sharding: every episode
//! draws from its own seeded streams and nothing depends on scheduling. Each cut is written
//! into a temporary folder and renamed into place, so an interrupted run leaves no
//! half-written cut, and a rerun into the same folder only simulates the missing episodes.

use super::episode::{Episode, EpisodeSummary};
use super::scenario::{EpisodeParams, Scenario, ScenarioError};
use super::specimen::Specimen;
use crate::robot::RobotError;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What to generate.
#[derive(Clone, Debug)]
pub struct GenerateArgs {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Output root.
    pub out: PathBuf,
    /// Override of the scenario's seed.
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Shard `(k, n)`: run episodes `i` with `i % n == k − 1`.
    pub shard: Option<(usize, usize)>,
    /// Draw a progress bar.
    pub progress: bool,
    /// Write into a non-empty folder that is not a cutbench output (never needed to resume).
    pub force: bool,
}

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    /// Bad scenario or specimen files.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Bad robot description.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The scenario could not be planned.
    #[error(transparent)]
    Plan(#[from] super::plan::PlanError),
    /// Writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// Bad --shard or --threads.
    #[error("{0}")]
    Args(String),
    /// The output folder is not this generator's to write into.
    #[error("{path}: {problem}")]
    Refused {
        /// The folder.
        path: PathBuf,
        /// Why, and what to do.
        problem: String,
    },
    /// The output folder holds episodes of another scenario or seed.
    #[error("{path} holds episodes of scenario `{other}` with seed {other_seed}; resuming would mix them with `{this}` seed {this_seed}: use another --out folder")]
    Mismatch {
        /// The manifest found.
        path: PathBuf,
        /// Its scenario name.
        other: String,
        /// Its seed.
        other_seed: u64,
        /// This run's scenario name.
        this: String,
        /// This run's seed.
        this_seed: u64,
    },
}

/// A manifest entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Sampled parameters.
    pub params: EpisodeParams,
    /// Outcome.
    pub summary: EpisodeSummary,
    /// CRC-32 of each other file of the episode's folder (`joint_J.csv`, `contact.csv`), so
    /// that a resumed run re-simulates an episode whose files were changed or cut short.
    #[serde(default)]
    pub crc32: BTreeMap<String, u32>,
    /// The cutbench that wrote the episode (`verify` refuses a root of mixed versions).
    #[serde(default)]
    pub code_version: String,
}

/// Version of the layout of `manifest.json` and `episode.json` (docs/dataset_format.md).
pub const FORMAT_VERSION: u32 = 1;

/// `OUT/manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Layout version ([`FORMAT_VERSION`]; 0: written before the field existed).
    #[serde(default)]
    pub format_version: u32,
    /// The scenario as read (after the seed override).
    pub scenario: Scenario,
    /// Scenario file.
    pub scenario_path: String,
    /// Seed used.
    pub seed: u64,
    /// cutbench version and git commit of the build.
    pub code_version: String,
    /// Episodes present, by specimen and repetition.
    pub episodes: Vec<EpisodeRecord>,
    /// Episodes of the scenario not (yet) generated in this folder.
    pub missing: Vec<String>,
    /// Every episode of the scenario, `cut_C_R`, in plan order (shard `K` of `N` generates the
    /// episodes at positions `i % N == K − 1`).
    #[serde(default)]
    pub planned: Vec<String>,
}

/// Outcome of a run.
#[derive(Clone, Debug)]
pub struct GenerateReport {
    /// Episodes simulated by this run.
    pub simulated: usize,
    /// Episodes skipped because they were already complete.
    pub skipped: usize,
    /// The manifest written.
    pub manifest: Manifest,
}

impl GenerateReport {
    /// What a user must hear about the run: no episode touched or severed its rod (an episode
    /// too short, a rod out of reach).
    pub fn warnings(&self) -> Vec<String> {
        let eps = &self.manifest.episodes;
        if eps.is_empty() {
            return Vec::new();
        }
        let touched = eps.iter().filter(|e| e.summary.passes > 0).count();
        let severed = eps.iter().filter(|e| e.summary.severed).count();
        let mut w = Vec::new();
        if touched == 0 {
            w.push(format!("none of the {} episodes reached the rod: the data hold no cutting (check physics.max_duration_s and rod.contact_distance_m)", eps.len()));
        } else if severed == 0 {
            w.push(format!("none of the {} episodes severed its rod ({touched} touched it): check physics.max_duration_s, operator.max_passes and the specimens' contact parameters", eps.len()));
        }
        w
    }
}

/// The code version recorded in manifests.
pub fn code_version() -> String {
    format!("cutbench {} ({})", env!("CARGO_PKG_VERSION"), option_env!("CUTBENCH_GIT_COMMIT").unwrap_or("unknown commit"))
}

use crate::dataset::layout::{cut_dir, CONTACT_FILE, CONTACT_HEADER};

/// Whether an episode folder is complete (see [`check_episode`]).
pub fn complete(dir: &Path) -> bool {
    check_episode(dir).is_ok()
}

/// An episode folder's record when the folder is complete: every file present and, against the
/// checksums in its `episode.json`, unchanged (a record without checksums, from an older
/// cutbench: every joint file has the record's number of rows). Otherwise what is wrong.
pub fn check_episode(dir: &Path) -> Result<EpisodeRecord, String> {
    let names: Vec<String> = (1..=6).map(|j| format!("joint_{j}.csv")).chain([CONTACT_FILE.to_string()]).collect();
    let text = std::fs::read_to_string(dir.join("episode.json")).map_err(|e| format!("episode.json: {e}"))?;
    let record = serde_json::from_str::<EpisodeRecord>(&text).map_err(|e| format!("episode.json: {e}"))?;
    for n in &names {
        let bytes = std::fs::read(dir.join(n)).map_err(|e| format!("{n}: {e}"))?;
        let ok = match record.crc32.get(n) {
            Some(c) => crc32fast::hash(&bytes) == *c,
            None => !n.starts_with("joint_") || bytes.iter().filter(|b| **b == b'\n').count() == record.summary.rows,
        };
        if !ok {
            return Err(format!("{n}: changed or cut short since it was written (CRC-32 or row count differs from episode.json)"));
        }
    }
    Ok(record)
}

fn fmt_label(v: usize) -> String {
    format!("{v}.0")
}

/// The files of one episode: `(name, content)`.
pub fn episode_files(ep: &Episode) -> Vec<(String, String)> {
    let mut files = Vec::new();
    for j in 0..6 {
        let mut s = String::new();
        for (r, f) in ep.rows.iter().zip(&ep.flag) {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                r.position_rad[j],
                r.velocity_rad_per_s[j],
                r.torque_nm[j],
                r.time_s,
                if *f { "1.0" } else { "0.0" },
                fmt_label(ep.params.material_label),
                fmt_label(ep.params.thickness_label)
            );
        }
        files.push((format!("joint_{}.csv", j + 1), s));
    }
    let mut c = format!("{CONTACT_HEADER}\n");
    for r in &ep.rows {
        let _ = writeln!(c, "{},{},{},{},{}", r.time_s, r.contact as u8, r.contact_force_n, r.ft_force_n, r.ft_vibration_n);
    }
    files.push((CONTACT_FILE.into(), c));
    let crc32 = files.iter().map(|(n, c): &(String, String)| (n.clone(), crc32fast::hash(c.as_bytes()))).collect();
    let record = EpisodeRecord { params: ep.params.clone(), summary: ep.summary.clone(), crc32, code_version: code_version() };
    files.push(("episode.json".into(), serde_json::to_string_pretty(&record).expect("serialisable")));
    files
}

/// Episodes written by this process (every `generate` call), for the Ctrl-C message.
pub static EPISODES_WRITTEN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

fn write_episode(out: &Path, ep: &Episode) -> Result<(), GenerateError> {
    let dir = cut_dir(out, ep.params.specimen, ep.params.repetition);
    let parent = dir.parent().expect("cut dir has a parent");
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| GenerateError::Io { path, source }
    };
    std::fs::create_dir_all(parent).map_err(io(parent))?;
    let tmp = parent.join(format!(".{}.tmp{}", dir.file_name().expect("named").to_string_lossy(), std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    for (name, content) in episode_files(ep) {
        let p = tmp.join(name);
        std::fs::write(&p, content).map_err(io(&p))?;
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    std::fs::rename(&tmp, &dir).map_err(io(&dir))?;
    EPISODES_WRITTEN.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    Ok(())
}

pub use super::plan::Plan;

/// Runs the generator.
pub fn generate(args: &GenerateArgs) -> Result<GenerateReport, GenerateError> {
    let plan = Plan::load(&args.scenario, args.seed)?;
    generate_plan(&plan, args)
}

/// Refuses an output folder that is not this generator's: a file, a folder that looks like a real
/// dataset (it holds `robot_data/` or `ft_sensor_data/`, and the real recordings would be
/// overwritten), or any other non-empty folder without a cutbench `manifest.json` (unless
/// `force`). A folder with a manifest is a cutbench output: resuming it is safe.
pub fn check_output(out: &Path, force: bool) -> Result<(), GenerateError> {
    let refuse = |problem: String| Err(GenerateError::Refused { path: out.to_path_buf(), problem });
    if !out.exists() {
        return Ok(());
    }
    if !out.is_dir() {
        return refuse("is a file, not a folder: choose another --out".into());
    }
    // Another shard starting at the same moment may be writing the manifest (its lock
    // `.manifest.lock` or a `.manifest.json.*` temporary file) or probing that the folder is
    // writable (`io::check_output_folder`'s probe file): that folder is ours too. The folder is
    // listed before the manifest is looked for: a shard writes the manifest before any episode,
    // so an episode seen here means the manifest is there too (looked for first, a manifest
    // and an episode written between the two looks would make the folder seem foreign).
    let ours = |name: &str| name.starts_with(".manifest.") || name.starts_with(crate::io::WRITE_CHECK_PREFIX);
    let non_empty = std::fs::read_dir(out).map_err(|source| GenerateError::Io { path: out.to_path_buf(), source })?.flatten().any(|e| !ours(&e.file_name().to_string_lossy()));
    if out.join("manifest.json").is_file() {
        return Ok(());
    }
    if crate::dataset::layout::holds_recordings(out) {
        return refuse("looks like a real dataset (it has robot_data/ or ft_sensor_data/); writing synthetic cuts into it would overwrite real recordings: choose another --out".into());
    }
    if non_empty && !force {
        return refuse("is not empty and holds no cutbench manifest.json: choose an empty or new --out, or pass --force to write into it".into());
    }
    Ok(())
}

/// Runs the generator on a loaded (possibly derived) plan; `args.scenario` and `args.seed`
/// are not read.
pub fn generate_plan(plan: &Plan, args: &GenerateArgs) -> Result<GenerateReport, GenerateError> {
    let all = plan.episodes();
    let (k, n) = args.shard.unwrap_or((1, 1));
    if n == 0 || k == 0 || k > n {
        return Err(GenerateError::Args(format!("--shard {k}/{n}: expected K/N with 1 <= K <= N")));
    }
    let mine: Vec<&(Specimen, u32)> = all.iter().enumerate().filter(|(i, _)| i % n == k - 1).map(|(_, e)| e).collect();
    let todo: Vec<&(Specimen, u32)> = mine.iter().copied().filter(|(s, r)| !complete(&cut_dir(&args.out, s.number, *r))).collect();
    let skipped = mine.len() - todo.len();
    check_output(&args.out, args.force)?;
    std::fs::create_dir_all(&args.out).map_err(|source| GenerateError::Io { path: args.out.clone(), source })?;
    // A folder belongs to one scenario and seed: check an existing manifest, and write one now
    // so that an interrupted run is recognised by the next one.
    let manifest_path = args.out.join("manifest.json");
    if let Ok(text) = std::fs::read_to_string(&manifest_path) {
        let old: Manifest = serde_json::from_str(&text).map_err(|e| GenerateError::Io { path: manifest_path.clone(), source: std::io::Error::new(std::io::ErrorKind::InvalidData, e) })?;
        if old.scenario != plan.scenario || old.seed != plan.scenario.seed {
            return Err(GenerateError::Mismatch { path: manifest_path, other: old.scenario.name, other_seed: old.seed, this: plan.scenario.name.clone(), this_seed: plan.scenario.seed });
        }
    } else {
        write_manifest(plan, &args.out)?;
    }
    let pb = ProgressBar::with_draw_target(Some(todo.len() as u64), crate::progress::target(args.progress));
    pb.set_style(ProgressStyle::with_template("generate [{bar:30}] {pos}/{len} episodes ({elapsed}, eta {eta}) {msg}").unwrap_or_else(|_| ProgressStyle::default_bar()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or_else(rayon::current_num_threads)).build().map_err(|e| GenerateError::Args(format!("--threads: {e}")))?;
    pool.install(|| {
        todo.par_iter()
            .map(|(s, r)| {
                let ep = plan.simulate(s, *r)?;
                write_episode(&args.out, &ep)?;
                pb.inc(1);
                pb.set_message(format!("cut_{}_{}", s.number, r));
                Ok(())
            })
            .collect::<Result<Vec<()>, GenerateError>>()
    })?;
    pb.finish_and_clear();
    let manifest = write_manifest(plan, &args.out)?;
    Ok(GenerateReport { simulated: todo.len(), skipped, manifest })
}

/// Collects every complete episode of the plan under `out` into `out/manifest.json`.
///
/// Shards of one run may finish at the same moment, each in its own process: the collection is
/// done under an exclusive lock on `out/.manifest.lock`, so the last shard to finish (it wrote
/// all its episodes before asking for the lock, as did every shard before it) lists them all.
pub fn write_manifest(plan: &Plan, out: &Path) -> Result<Manifest, GenerateError> {
    let lock_path = out.join(".manifest.lock");
    let io = |source| GenerateError::Io { path: lock_path.clone(), source };
    let lock = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&lock_path).map_err(io)?;
    lock.lock().map_err(io)?;
    let mut episodes = Vec::new();
    let mut missing = Vec::new();
    let mut planned = Vec::new();
    for (s, r) in plan.episodes() {
        planned.push(format!("cut_{}_{}", s.number, r));
        let dir = cut_dir(out, s.number, r);
        if complete(&dir) {
            let p = dir.join("episode.json");
            let text = std::fs::read_to_string(&p).map_err(|source| GenerateError::Io { path: p.clone(), source })?;
            let rec: EpisodeRecord = serde_json::from_str(&text).map_err(|e| GenerateError::Io { path: p.clone(), source: std::io::Error::new(std::io::ErrorKind::InvalidData, e) })?;
            episodes.push(rec);
        } else {
            missing.push(format!("cut_{}_{}", s.number, r));
        }
    }
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        scenario: plan.scenario.clone(),
        scenario_path: plan.path.display().to_string(),
        seed: plan.scenario.seed,
        code_version: code_version(),
        episodes,
        missing,
        planned,
    };
    let path = out.join("manifest.json");
    crate::io::write_atomic(&path, serde_json::to_string_pretty(&manifest).expect("serialisable").as_bytes()).map_err(|source| GenerateError::Io { path, source })?;
    Ok(manifest)
}
