//! Which shard of a scenario this process generates: `--shard K/N`, or, when it is absent, the
//! cluster's own job-array variables, so one job script starts every shard:
//!
//! * SLURM job arrays (`sbatch --array=0-7`): `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT` and
//!   `SLURM_ARRAY_TASK_MIN` (the first index; shard = id − min + 1);
//! * Kubernetes Indexed Jobs (`completionMode: Indexed`): `JOB_COMPLETION_INDEX` (0-based), with
//!   the shard count in `CUTBENCH_SHARD_COUNT` (set it to the Job's `completions`).
//!
//! Shard `K` of `N` generates the episodes `i` (in plan order) with `i % N == K − 1`; every episode
//! is seeded by its own specimen and repetition, so the union of the shards is byte-identical to
//! one unsharded run.

use std::fmt;

/// Where the shard came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShardSource {
    /// `--shard K/N`.
    Flag,
    /// A SLURM job array.
    Slurm,
    /// A Kubernetes Indexed Job.
    Kubernetes,
}

impl fmt::Display for ShardSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ShardSource::Flag => "--shard",
            ShardSource::Slurm => "SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT",
            ShardSource::Kubernetes => "JOB_COMPLETION_INDEX / CUTBENCH_SHARD_COUNT",
        })
    }
}

/// A shard `k` of `n` (1-based) and where it came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `1..=n`.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
    /// Its source.
    pub source: ShardSource,
}

/// The shard of this process: `flag` when given, else the SLURM or Kubernetes variables read
/// through `var`, else `None` (the whole scenario). A variable that is set but malformed, or an
/// index without its count, is an error naming the variable.
pub fn resolve(flag: Option<(usize, usize)>, var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, String> {
    if let Some((k, n)) = flag {
        return Ok(Some(Shard { k, n, source: ShardSource::Flag }));
    }
    let num = |name: &str| -> Result<Option<usize>, String> {
        match var(name) {
            None => Ok(None),
            Some(v) => v.trim().parse::<usize>().map(Some).map_err(|_| format!("{name}={v}: expected a non-negative integer")),
        }
    };
    let check = |k: usize, n: usize, source: ShardSource| {
        if n == 0 || k == 0 || k > n {
            Err(format!("{source}: shard {k} of {n} is outside 1..={n}"))
        } else {
            Ok(Some(Shard { k, n, source }))
        }
    };
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let n = num("SLURM_ARRAY_TASK_COUNT")?.ok_or("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: run as a job array (sbatch --array=0-N)")?;
        let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let k = id.checked_sub(min).ok_or_else(|| format!("SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}"))? + 1;
        return check(k, n, ShardSource::Slurm);
    }
    if let Some(index) = num("JOB_COMPLETION_INDEX")? {
        let n = num("CUTBENCH_SHARD_COUNT")?.ok_or("JOB_COMPLETION_INDEX is set (a Kubernetes Indexed Job) but CUTBENCH_SHARD_COUNT is not: set it to the Job's completions")?;
        return check(index + 1, n, ShardSource::Kubernetes);
    }
    Ok(None)
}

/// The 1-based shard of `n` that generates the episode at `index` in plan order.
pub fn shard_of(index: usize, n: usize) -> usize {
    index % n.max(1) + 1
}
