//! Tiny dataset fixtures written by the tests themselves (never the real data).
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The six joint files of one synthetic cut: `rows` rows at 10 Hz, deterministic smooth
/// signals, cutting flag on a middle band of rows.
pub fn cut_texts(specimen: u32, repetition: u32, rows: usize, material: usize, thickness: usize) -> [String; 6] {
    let mut out: [String; 6] = Default::default();
    for (j, text) in out.iter_mut().enumerate() {
        for r in 0..rows {
            let t = r as f64 * 0.1;
            let phase = specimen as f64 * 0.7 + repetition as f64 * 0.3 + j as f64;
            let pos = 1.0 + 0.5 * j as f64 + 0.2 * (t + phase).sin() + 0.05 * material as f64;
            let vel = 0.2 * (t + phase).cos();
            let cutting = r >= rows / 3 && r < rows / 2;
            let tau = -2.0 + j as f64 + if cutting { 1.5 * (3.0 * t).sin() } else { 0.1 * t.cos() } + 0.3 * thickness as f64;
            let _ = writeln!(text, "{pos},{vel},{tau},{t},{}.0,{material}.0,{thickness}.0", cutting as u8);
        }
    }
    out
}

/// Writes the six joint files of one cut and returns the cut folder.
pub fn write_cut(root: &Path, specimen: u32, repetition: u32, rows: usize, material: usize, thickness: usize) -> PathBuf {
    let dir = root.join("data").join(format!("cut_{specimen}")).join(format!("cut_{specimen}_{repetition}"));
    std::fs::create_dir_all(&dir).unwrap();
    for (j, text) in cut_texts(specimen, repetition, rows, material, thickness).iter().enumerate() {
        std::fs::write(dir.join(format!("joint_{}.csv", j + 1)), text).unwrap();
    }
    dir
}

/// A dataset of `specimens` (specimen number, material, thickness) × `reps` repetitions.
pub fn write_dataset(root: &Path, specimens: &[(u32, usize, usize)], reps: u32, rows: usize) {
    for &(s, m, t) in specimens {
        for r in 1..=reps {
            write_cut(root, s, r, rows, m, t);
        }
    }
}

/// Replaces line `line` (1-based) of `file` by `text`.
pub fn replace_line(file: &Path, line: usize, text: &str) {
    let content = std::fs::read_to_string(file).unwrap();
    let mut lines: Vec<String> = content.lines().map(String::from).collect();
    lines[line - 1] = text.to_string();
    std::fs::write(file, lines.join("\n") + "\n").unwrap();
}

/// The real dataset root for tests that need it: `CUTBENCH_REAL_DATA`, else the workspace's
/// `../shared/datasets/aml_robot_cutting_dataset`. Panics with instructions when absent.
pub fn real_root() -> PathBuf {
    let p = std::env::var_os("CUTBENCH_REAL_DATA").map(PathBuf::from).unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/datasets/aml_robot_cutting_dataset"));
    assert!(p.join("data").is_dir(), "real dataset not found at {}: clone https://github.com/McGill-AML/aml_robot_cutting_dataset and set CUTBENCH_REAL_DATA", p.display());
    p
}

/// The face-force ratio a generated episode sampled (its `episode.json`).
pub fn episode_face_ratio(cut: &Path) -> f64 {
    let text = std::fs::read_to_string(cut.join("episode.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["params"]["contact"]["face_force_ratio"].as_f64().expect("episode.json holds the sampled contact")
}
