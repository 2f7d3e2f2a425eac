//! `export --format lerobot`: a root's cuts as a LeRobot dataset, layout v3.0 (the layout of
//! LeRobot 0.4, `CODEBASE_VERSION = "v3.0"`): one episode per cut, one frame per row of the joint
//! files, 10 fps, no video.
//!
//! ```text
//! OUT/meta/info.json                         features, counts, paths (LeRobot's keys)
//! OUT/meta/stats.json                        min, max, mean, std, count of every feature
//! OUT/meta/tasks.parquet                     one task per specimen, "cut a 3/8 in Oak rod"
//! OUT/meta/episodes/chunk-000/file-000.parquet   per episode: tasks, length, data file, frame range, cut_C_R
//! OUT/data/chunk-000/file-NNN.parquet        the frames
//! OUT/meta/cutbench.json                     the source root, cutbench version, label names
//! ```
//!
//! Frame features: `observation.state` (joint positions, rad), `observation.velocity` (rad/s),
//! `observation.effort` (joint torques, N·m), each float32 × 6; `cutting` (the dataset's flag),
//! `material`, `thickness` (labels), and for a synthetic root `contact` (ground truth) and
//! `contact_force_n`; LeRobot's `timestamp` (s since the start of motion), `frame_index`,
//! `episode_index`, `index`, `task_index`. The dataset has no `action`: the joint files hold
//! none (the operator's twist commands are in the real bags only).

use super::parquet_table::{write, Column};
use super::{check_out, ExportError};
use crate::dataset::labels::{MATERIALS, THICKNESS_NAMES};
use crate::dataset::layout::root_contact;
use crate::dataset::{self, N_JOINTS};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The LeRobot dataset layout version written.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Frames per data file (LeRobot splits by size, ~100 MB; any split the episodes point to is valid).
pub const FRAMES_PER_FILE: usize = 200_000;
/// Files per chunk folder (LeRobot's `chunks_size`).
pub const CHUNK_SIZE: usize = 1000;
/// Frames per second of the joint files.
pub const FPS: u32 = 10;

/// What a LeRobot export wrote.
#[derive(Clone, Debug)]
pub struct LerobotSummary {
    /// Episodes (cuts).
    pub episodes: usize,
    /// Frames (rows).
    pub frames: usize,
    /// Tasks (specimens).
    pub tasks: usize,
    /// Data files.
    pub data_files: usize,
    /// Whether the root had ground-truth contact.
    pub contact: bool,
}

fn task_name(material: usize, thickness: usize) -> String {
    format!("cut a {} {} rod", THICKNESS_NAMES.get(thickness).unwrap_or(&"?"), MATERIALS.get(material).unwrap_or(&"?"))
}

fn pq(path: &Path) -> impl FnOnce(parquet::errors::ParquetError) -> ExportError + '_ {
    move |e| ExportError::Write { path: path.to_path_buf(), message: e.to_string() }
}

/// Running min, max, mean, std of a vector feature.
struct Stats {
    min: Vec<f64>,
    max: Vec<f64>,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    n: usize,
}

impl Stats {
    fn new(dim: usize) -> Stats {
        Stats { min: vec![f64::INFINITY; dim], max: vec![f64::NEG_INFINITY; dim], sum: vec![0.0; dim], sum_sq: vec![0.0; dim], n: 0 }
    }
    fn add(&mut self, v: &[f64]) {
        for (k, x) in v.iter().enumerate() {
            self.min[k] = self.min[k].min(*x);
            self.max[k] = self.max[k].max(*x);
            self.sum[k] += x;
            self.sum_sq[k] += x * x;
        }
        self.n += 1;
    }
    fn json(&self) -> serde_json::Value {
        let n = self.n.max(1) as f64;
        let mean: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let std: Vec<f64> = self.sum_sq.iter().zip(&mean).map(|(q, m)| (q / n - m * m).max(0.0).sqrt()).collect();
        serde_json::json!({ "min": self.min, "max": self.max, "mean": mean, "std": std, "count": [self.n] })
    }
}

/// Writes the LeRobot dataset of `root` into `out` (a new or empty folder).
pub fn export(root: &Path, out: &Path) -> Result<LerobotSummary, ExportError> {
    check_out(out)?;
    let data = dataset::load_root(root)?;
    let per_cut = root_contact(&data)?;
    let synthetic = per_cut.is_some();
    let contacts: Vec<Option<Vec<dataset::layout::ContactRow>>> = match per_cut {
        Some(per_cut) => per_cut.into_iter().map(Some).collect(),
        None => vec![None; data.cuts.len()],
    };
    let mut tasks: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for c in &data.cuts {
        let next = tasks.len();
        tasks.entry((c.material, c.thickness)).or_insert(next);
    }
    // Frames go to data files in episode order, a new file when the current one is full.
    let staging = out.with_file_name(format!(".{}.{}.tmp", out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), std::process::id()));
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(crate::io::FileError::at(&staging))?;
    }
    let result = write_all(root, &data, &contacts, &tasks, synthetic, &staging);
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
        return result;
    }
    if out.is_dir() {
        std::fs::remove_dir(out).map_err(crate::io::FileError::at(out))?;
    }
    std::fs::rename(&staging, out).map_err(crate::io::FileError::at(out))?;
    result
}

fn file_path(base: &Path, kind: &str, file: usize) -> PathBuf {
    base.join(kind).join(format!("chunk-{:03}", file / CHUNK_SIZE)).join(format!("file-{:03}.parquet", file % CHUNK_SIZE))
}

fn write_all(
    root: &Path,
    data: &dataset::Dataset,
    contacts: &[Option<Vec<dataset::layout::ContactRow>>],
    tasks: &BTreeMap<(usize, usize), usize>,
    synthetic: bool,
    dir: &Path,
) -> Result<LerobotSummary, ExportError> {
    let vec6 = |v: &[f64; N_JOINTS]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let (mut s_pos, mut s_vel, mut s_eff) = (Stats::new(N_JOINTS), Stats::new(N_JOINTS), Stats::new(N_JOINTS));
    let mut s_scalar: BTreeMap<&str, Stats> = BTreeMap::new();
    let mut episodes = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut file, mut index) = (0usize, 0i64);
    let mut e = 0;
    while e < data.cuts.len() {
        // The episodes of this data file.
        let first = e;
        let mut frames = 0;
        while e < data.cuts.len() && (e == first || frames + data.cuts[e].time_s.len() <= FRAMES_PER_FILE) {
            frames += data.cuts[e].time_s.len();
            e += 1;
        }
        let mut cols: BTreeMap<&str, Column> = BTreeMap::new();
        let (mut pos, mut vel, mut eff) = (Vec::with_capacity(frames), Vec::with_capacity(frames), Vec::with_capacity(frames));
        let mut ints: BTreeMap<&str, Vec<i64>> = BTreeMap::new();
        let mut floats: BTreeMap<&str, Vec<f32>> = BTreeMap::new();
        for ep in first..e {
            let cut = &data.cuts[ep];
            let task = tasks[&(cut.material, cut.thickness)] as i64;
            let from = index;
            for r in 0..cut.time_s.len() {
                pos.push(vec6(&cut.position_rad[r]));
                vel.push(vec6(&cut.velocity_rad_per_s[r]));
                eff.push(vec6(&cut.torque_nm[r]));
                s_pos.add(&cut.position_rad[r]);
                s_vel.add(&cut.velocity_rad_per_s[r]);
                s_eff.add(&cut.torque_nm[r]);
                let mut put_i = |name: &'static str, v: i64| {
                    ints.entry(name).or_default().push(v);
                    s_scalar.entry(name).or_insert_with(|| Stats::new(1)).add(&[v as f64]);
                };
                put_i("cutting", cut.cutting[r] as i64);
                put_i("material", cut.material as i64);
                put_i("thickness", cut.thickness as i64);
                put_i("frame_index", r as i64);
                put_i("episode_index", ep as i64);
                put_i("index", index);
                put_i("task_index", task);
                let mut put_f = |name: &'static str, v: f64| {
                    floats.entry(name).or_default().push(v as f32);
                    s_scalar.entry(name).or_insert_with(|| Stats::new(1)).add(&[v]);
                };
                put_f("timestamp", cut.time_s[r]);
                if let Some(rows) = &contacts[ep] {
                    put_f("contact_force_n", rows[r].contact_force_n);
                    ints.entry("contact").or_default().push(rows[r].contact as i64);
                    s_scalar.entry("contact").or_insert_with(|| Stats::new(1)).add(&[rows[r].contact as u8 as f64]);
                }
                index += 1;
            }
            let ep_i = ep as i64;
            episodes.0.push(ep_i);
            episodes.1.push(vec![task_name(cut.material, cut.thickness)]);
            episodes.2.push(cut.time_s.len() as i64);
            episodes.3.push((file / CHUNK_SIZE) as i64);
            episodes.4.push((file % CHUNK_SIZE) as i64);
            episodes.5.push((from, index));
            episodes.6.push(format!("cut_{}_{}", cut.specimen, cut.repetition));
            episodes.7.push((cut.specimen as i64, cut.repetition as i64));
        }
        cols.insert("observation.state", Column::ListF32(pos));
        cols.insert("observation.velocity", Column::ListF32(vel));
        cols.insert("observation.effort", Column::ListF32(eff));
        for (k, v) in ints {
            cols.insert(k, Column::I64(v));
        }
        for (k, v) in floats {
            cols.insert(k, Column::F32(v));
        }
        let path = file_path(dir, "data", file);
        crate::io::create_dir_all(path.parent().expect("has a parent"))?;
        let columns: Vec<(&str, Column)> = cols.into_iter().collect();
        write(&path, &columns, Vec::new()).map_err(pq(&path))?;
        file += 1;
    }
    // Episodes, tasks, info, stats.
    let n_ep = episodes.0.len();
    let ep_path = file_path(dir, "meta/episodes", 0);
    crate::io::create_dir_all(ep_path.parent().expect("has a parent"))?;
    let zeros = || Column::I64(vec![0; n_ep]);
    let ep_columns = vec![
        ("episode_index", Column::I64(episodes.0.clone())),
        ("tasks", Column::ListStr(episodes.1.clone())),
        ("length", Column::I64(episodes.2.clone())),
        ("data/chunk_index", Column::I64(episodes.3.clone())),
        ("data/file_index", Column::I64(episodes.4.clone())),
        ("dataset_from_index", Column::I64(episodes.5.iter().map(|r| r.0).collect())),
        ("dataset_to_index", Column::I64(episodes.5.iter().map(|r| r.1).collect())),
        ("meta/episodes/chunk_index", zeros()),
        ("meta/episodes/file_index", zeros()),
        ("cut", Column::Str(episodes.6.clone())),
        ("specimen", Column::I64(episodes.7.iter().map(|r| r.0).collect())),
        ("repetition", Column::I64(episodes.7.iter().map(|r| r.1).collect())),
    ];
    write(&ep_path, &ep_columns, Vec::new()).map_err(pq(&ep_path))?;
    let mut by_index: Vec<(usize, String)> = tasks.iter().map(|(&(m, t), &i)| (i, task_name(m, t))).collect();
    by_index.sort();
    let tasks_path = dir.join("meta/tasks.parquet");
    // pandas reads the task strings back as the index, as LeRobot writes them (`tasks.to_parquet`).
    let pandas = serde_json::json!({
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{ "name": null, "field_name": null, "pandas_type": "unicode", "numpy_type": "object", "metadata": { "encoding": "UTF-8" } }],
        "columns": [
            { "name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null },
            { "name": null, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": null },
        ],
        "creator": { "library": "cutbench", "version": env!("CARGO_PKG_VERSION") },
        "pandas_version": "2.2.0",
    });
    write(
        &tasks_path,
        &[("task_index", Column::I64(by_index.iter().map(|t| t.0 as i64).collect())), ("__index_level_0__", Column::Str(by_index.iter().map(|t| t.1.clone()).collect()))],
        vec![("pandas".into(), pandas.to_string())],
    )
    .map_err(pq(&tasks_path))?;
    let joints: Vec<String> = (1..=N_JOINTS).map(|j| format!("j{j}")).collect();
    let vector = |dtype: &str| serde_json::json!({ "dtype": dtype, "shape": [N_JOINTS], "names": joints });
    let scalar = |dtype: &str| serde_json::json!({ "dtype": dtype, "shape": [1], "names": null });
    let mut features = serde_json::Map::new();
    features.insert("observation.state".into(), vector("float32"));
    features.insert("observation.velocity".into(), vector("float32"));
    features.insert("observation.effort".into(), vector("float32"));
    for k in ["cutting", "material", "thickness"] {
        features.insert(k.into(), scalar("int64"));
    }
    if synthetic {
        features.insert("contact".into(), scalar("int64"));
        features.insert("contact_force_n".into(), scalar("float32"));
    }
    features.insert("timestamp".into(), scalar("float32"));
    for k in ["frame_index", "episode_index", "index", "task_index"] {
        features.insert(k.into(), scalar("int64"));
    }
    let info = serde_json::json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "kinova_j2n6s300",
        "total_episodes": n_ep,
        "total_frames": index,
        "total_tasks": tasks.len(),
        "chunks_size": CHUNK_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": FPS,
        "splits": { "train": format!("0:{n_ep}") },
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": null,
        "features": features,
    });
    let mut stats = serde_json::Map::new();
    stats.insert("observation.state".into(), s_pos.json());
    stats.insert("observation.velocity".into(), s_vel.json());
    stats.insert("observation.effort".into(), s_eff.json());
    for (k, s) in &s_scalar {
        stats.insert(k.to_string(), s.json());
    }
    let meta = serde_json::json!({
        "source_root": root.display().to_string(),
        "cutbench": crate::sim::generate::code_version(),
        "materials": MATERIALS,
        "thicknesses": THICKNESS_NAMES,
        "units": { "observation.state": "rad", "observation.velocity": "rad/s", "observation.effort": "N·m", "timestamp": "s", "contact_force_n": "N" },
        "note": "one episode per cut (cut_C_R in meta/episodes), one frame per row of its joint files; the real export drops rows in which the arm is still, so timestamps can step by more than 1/fps",
    });
    let put = |name: &str, v: &serde_json::Value| crate::io::write_file(&dir.join("meta").join(name), serde_json::to_string_pretty(v).expect("serialisable").as_bytes());
    put("info.json", &info)?;
    put("stats.json", &serde_json::Value::Object(stats))?;
    put("cutbench.json", &meta)?;
    Ok(LerobotSummary { episodes: n_ep, frames: index as usize, tasks: tasks.len(), data_files: file, contact: synthetic })
}
