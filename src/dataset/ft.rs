//! The specimen fixture's force/torque sensor files, `ROOT/ft_sensor_data/cut_C/cut_C_R.csv`
//! (about 200 Hz, no header, columns Fx Fy Fz (N), Tx Ty Tz (N·m), then two logger columns), and
//! the contact statistics the simulator is calibrated against (`real_cuts.md` §3):
//! bias = median of the first 2 s; in 0.1 s windows (20 samples), contact where the magnitude
//! of the mean bias-removed force exceeds 3 N **and** the vibration (norm of the per-axis std)
//! exceeds 1.5 N. Reported per episode: mean |F| and mean vibration over contact windows, and
//! the contact time. Only LVL (cuts 1–5) holds cutting forces; the solid-wood files do not.
//!
//! Limitation: the robot's active window is not used (it needs the bags), so handling spikes
//! while the arm is idle can count as contact.

use super::error::DatasetError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Samples per second of the F/T logger.
pub const FT_RATE_HZ: f64 = 200.0;

/// Contact statistics of one F/T file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FtEpisode {
    /// Mean |F| over contact windows, N.
    pub force_mean_n: f64,
    /// Mean vibration over contact windows, N.
    pub vibration_rms_n: f64,
    /// Contact time, s.
    pub contact_time_s: f64,
}

/// Reads the forces (N) of one F/T file, bias removed (median of the first 2 s).
pub fn read_forces(path: &Path) -> Result<Vec<[f64; 3]>, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
    let mut f: Vec<[f64; 3]> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() < 6 {
            return Err(DatasetError::ColumnCount { path: path.to_path_buf(), line: i + 1, found: cols.len() });
        }
        let mut v = [0.0; 3];
        for (k, name) in ["fx_n", "fy_n", "fz_n"].iter().enumerate() {
            let x: f64 = cols[k].trim().parse().map_err(|_| DatasetError::NotNumeric { path: path.to_path_buf(), line: i + 1, field: name, text: cols[k].trim().into() })?;
            if !x.is_finite() {
                return Err(DatasetError::NonFinite { path: path.to_path_buf(), line: i + 1, field: name, value: x });
            }
            v[k] = x;
        }
        f.push(v);
    }
    let bias_n = (2.0 * FT_RATE_HZ) as usize;
    let mut bias = [0.0; 3];
    for (k, b) in bias.iter_mut().enumerate() {
        let mut c: Vec<f64> = f.iter().take(bias_n).map(|v| v[k]).collect();
        c.sort_by(f64::total_cmp);
        *b = if c.is_empty() { 0.0 } else { c[c.len() / 2] };
    }
    for v in &mut f {
        for k in 0..3 {
            v[k] -= bias[k];
        }
    }
    Ok(f)
}

/// 0.1 s windows of bias-removed forces: `(|mean force|, vibration)` per window, N.
pub fn windows(forces: &[[f64; 3]]) -> Vec<(f64, f64)> {
    let w = (0.1 * FT_RATE_HZ) as usize;
    forces
        .chunks_exact(w)
        .map(|chunk| {
            let mut mean = [0.0; 3];
            for v in chunk {
                for k in 0..3 {
                    mean[k] += v[k] / w as f64;
                }
            }
            let var: f64 = (0..3).map(|k| chunk.iter().map(|v| (v[k] - mean[k]).powi(2)).sum::<f64>() / (w - 1) as f64).sum();
            ((mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]).sqrt(), var.sqrt())
        })
        .collect()
}

/// Whether a 0.1 s window is contact: mean force above 3 N and vibration above 1.5 N.
pub fn is_contact(mean_n: f64, vibration_n: f64) -> bool {
    mean_n > 3.0 && vibration_n > 1.5
}

/// Reads one F/T file and computes its contact statistics (`None`: no contact window).
pub fn ft_episode(path: &Path) -> Result<Option<FtEpisode>, DatasetError> {
    let (mut fs, mut vs, mut n) = (0.0, 0.0, 0usize);
    for (m, vib) in windows(&read_forces(path)?) {
        if is_contact(m, vib) {
            fs += m;
            vs += vib;
            n += 1;
        }
    }
    Ok((n > 0).then(|| FtEpisode { force_mean_n: fs / n as f64, vibration_rms_n: vs / n as f64, contact_time_s: n as f64 * 0.1 }))
}

/// Per specimen, the contact statistics of every F/T file with contact under `root`.
/// Returns an empty map when the root has no `ft_sensor_data/` folder.
pub fn ft_stats(root: &Path) -> Result<BTreeMap<u32, Vec<FtEpisode>>, DatasetError> {
    let dir = root.join(super::layout::FT_DIR);
    let mut out = BTreeMap::new();
    if !dir.is_dir() {
        return Ok(out);
    }
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| DatasetError::Io { path: p, source }
    };
    for e in std::fs::read_dir(&dir).map_err(io(&dir))? {
        let spec_dir = e.map_err(io(&dir))?.path();
        let Some(spec) = spec_dir.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_prefix("cut_")).and_then(|n| n.parse::<u32>().ok()) else { continue };
        let mut files: Vec<_> = std::fs::read_dir(&spec_dir).map_err(io(&spec_dir))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "csv")).collect();
        files.sort();
        let mut eps = Vec::new();
        for f in files {
            if let Some(s) = ft_episode(&f)? {
                eps.push(s);
            }
        }
        out.insert(spec, eps);
    }
    Ok(out)
}
