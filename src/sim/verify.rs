//! `cutbench verify DIR`: whether a generated root is whole — every planned episode present and
//! unchanged since it was written (the CRC-32s in its `episode.json`), one scenario, seed and
//! code version — and, when it is not, which episodes and which shards to rerun.

use super::generate::{check_episode, GenerateError, Manifest, FORMAT_VERSION};
use super::shard::shard_of;
use crate::dataset::layout::cut_dir;
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One episode that is missing or damaged.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeProblem {
    /// `cut_C_R`.
    pub cut: String,
    /// The 1-based shard (of [`Verification::shards`]) that generates it.
    pub shard: usize,
    /// What is wrong.
    pub problem: String,
}

/// What `verify` found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verification {
    /// The root.
    pub root: PathBuf,
    /// Scenario name and seed of the manifest.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Episodes planned.
    pub planned: usize,
    /// Episodes present and unchanged.
    pub complete: usize,
    /// Missing or damaged episodes.
    pub problems: Vec<EpisodeProblem>,
    /// Every code version that wrote an episode (the manifest's when no episode records one).
    pub code_versions: BTreeSet<String>,
    /// Number of shards the problems are attributed to.
    pub shards: usize,
    /// Shards to rerun, 1-based.
    pub rerun: Vec<usize>,
}

impl Verification {
    /// Whole: every episode complete, one code version.
    pub fn ok(&self) -> bool {
        self.problems.is_empty() && self.code_versions.len() <= 1
    }

    /// The report a user reads.
    pub fn summary(&self) -> String {
        let mut s = format!("{}: scenario `{}` seed {}: {}/{} episodes complete", self.root.display(), self.scenario, self.seed, self.complete, self.planned);
        if self.code_versions.len() > 1 {
            s.push_str(&format!("\nmixed code versions (regenerate with one): {}", self.code_versions.iter().cloned().collect::<Vec<_>>().join("; ")));
        }
        for p in self.problems.iter().take(20) {
            s.push_str(&format!("\n  {} (shard {}/{}): {}", p.cut, p.shard, self.shards, p.problem));
        }
        if self.problems.len() > 20 {
            s.push_str(&format!("\n  … and {} more", self.problems.len() - 20));
        }
        if !self.rerun.is_empty() && self.shards == 1 {
            s.push_str("\nrerun `cutbench generate` with the same --scenario and --out: it simulates only what is missing (pass --shards N to see which of N shards to rerun)");
        } else if !self.rerun.is_empty() {
            let list = self.rerun.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(",");
            s.push_str(&format!(
                "\nrerun shards {list} of {} (`cutbench generate --shard K/{}`, or SLURM `--array` / a Kubernetes index for each); a rerun simulates only what is missing",
                self.shards, self.shards
            ));
        }
        s
    }
}

/// Verifies the generated root `root`, attributing missing episodes to `shards` shards (the `N`
/// the root was generated with; 1 when not given). Not a generated root: an error.
pub fn verify(root: &Path, shards: Option<usize>) -> Result<Verification, GenerateError> {
    let path = root.join("manifest.json");
    let refuse = |problem: String| GenerateError::Refused { path: path.clone(), problem };
    let text = std::fs::read_to_string(&path).map_err(|e| refuse(format!("{e}: not a cutbench generated root (`cutbench generate` writes manifest.json)")))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| refuse(format!("not a cutbench manifest: {e}")))?;
    if m.format_version > FORMAT_VERSION {
        return Err(refuse(format!("format version {} is newer than this cutbench's ({FORMAT_VERSION}): verify with the cutbench that wrote it", m.format_version)));
    }
    // Manifests before `planned` existed: the episodes present and missing, in that order.
    let planned: Vec<String> =
        if m.planned.is_empty() { m.episodes.iter().map(|e| format!("cut_{}_{}", e.params.specimen, e.params.repetition)).chain(m.missing.iter().cloned()).collect() } else { m.planned.clone() };
    let n = shards.unwrap_or(1).max(1);
    let mut v = Verification {
        root: root.to_path_buf(),
        scenario: m.scenario.name.clone(),
        seed: m.seed,
        planned: planned.len(),
        complete: 0,
        problems: Vec::new(),
        code_versions: BTreeSet::new(),
        shards: n,
        rerun: Vec::new(),
    };
    for (i, cut) in planned.iter().enumerate() {
        let parsed = cut.strip_prefix("cut_").and_then(|c| c.split_once('_')).and_then(|(c, r)| Some((c.parse::<u32>().ok()?, r.parse::<u32>().ok()?)));
        let Some((c, r)) = parsed else {
            return Err(refuse(format!("planned episode `{cut}` is not cut_C_R")));
        };
        let dir = cut_dir(root, c, r);
        let result = if dir.is_dir() { check_episode(&dir) } else { Err(format!("missing ({} does not exist)", dir.display())) };
        match result {
            Ok(rec) if rec.params.specimen != c || rec.params.repetition != r => {
                v.problems.push(EpisodeProblem { cut: cut.clone(), shard: shard_of(i, n), problem: format!("episode.json records cut_{}_{}", rec.params.specimen, rec.params.repetition) })
            }
            Ok(rec) => {
                v.complete += 1;
                if !rec.code_version.is_empty() {
                    v.code_versions.insert(rec.code_version);
                }
            }
            Err(problem) => v.problems.push(EpisodeProblem { cut: cut.clone(), shard: shard_of(i, n), problem }),
        }
    }
    if v.code_versions.is_empty() {
        v.code_versions.insert(m.code_version.clone());
    }
    v.rerun = v.problems.iter().map(|p| p.shard).collect::<BTreeSet<_>>().into_iter().collect();
    Ok(v)
}
