//! `export --format npz`: `OUT/windows.npz`, the windows exactly as `reproduce` cuts, splits and
//! normalises them, readable with numpy alone (`np.load`), and `OUT/windows.json` describing it.
//!
//! Arrays (N windows, H rows, 18 channels `[position_rad j1..j6, velocity_rad_per_s j1..j6,
//! torque_nm j1..j6]`, oldest row first):
//!
//! | name | dtype, shape | what |
//! |---|---|---|
//! | `inputs` | f4 (N, H, 18) | the model input: `x` normalised with the training split's statistics |
//! | `targets` | f4 (N, 12) | the model's prediction target: normalised next − last positions and velocities |
//! | `x` | f8 (N, H, 18) | the raw window, physical units |
//! | `next`, `last` | f8 (N, 12) | the next and the last row's positions and velocities |
//! | `cutting` | u1 (N) | the dataset's cutting flag at the window's last row |
//! | `material`, `thickness` | i8 (N) | labels (docs/dataset_format.md) |
//! | `contact` | u1 (N) | synthetic roots only: the simulator's ground-truth contact at the last row |
//! | `specimen`, `repetition`, `end_row` | i8 (N) | the source cut `cut_C_R` and the row the window ends at |
//! | `spans_gap` | u1 (N) | the window crosses a gap of the export (rows > `max_step_s` apart) |
//! | `split` | u1 (N) | 0 train, 1 validation, 2 test |
//! | `input_mean`, `input_std` | f8 (18) | the normaliser, fitted on the training windows |
//! | `target_mean`, `target_std` | f8 (12) | |

use super::{check_out, ExportArgs, ExportError};
use crate::dataset::layout::root_contact;
use crate::dataset::{self, split, Fractions, Normalizer, Windows, CHANNELS, TARGET_DIM};
use candle_core::{Device, Tensor};
use serde::Serialize;
use std::path::PathBuf;

/// What an npz export wrote.
#[derive(Clone, Debug, Serialize)]
pub struct NpzSummary {
    /// The root exported.
    pub root: String,
    /// Windows per split: train, validation, test.
    pub windows: [usize; 3],
    /// Whether the root had ground-truth contact (a synthetic root).
    pub contact: bool,
    /// The files written.
    pub files: Vec<PathBuf>,
}

fn tensor<T: candle_core::WithDType>(v: Vec<T>, shape: &[usize]) -> Tensor {
    Tensor::from_vec(v, shape, &Device::Cpu).expect("the length matches the shape")
}

fn ints(v: impl Iterator<Item = usize>) -> Vec<i64> {
    v.map(|x| x as i64).collect()
}

/// The ground-truth contact at each window's last row (`None` for a real root).
fn contact_labels(data: &dataset::Dataset, w: &Windows) -> Result<Option<Vec<u8>>, ExportError> {
    let Some(per_cut) = root_contact(data)? else { return Ok(None) };
    Ok(Some((0..w.len()).map(|i| per_cut[w.cut[i]][w.end_row[i]].contact as u8).collect()))
}

/// Writes `OUT/windows.npz` and `OUT/windows.json`.
pub fn export(args: &ExportArgs) -> Result<NpzSummary, ExportError> {
    check_out(&args.out)?;
    let data = dataset::load_root(&args.root)?;
    let all = dataset::make_windows(&data, &args.window);
    let s = split(&all, args.protocol, Fractions::default(), args.seed);
    let train = all.subset(&s.train);
    let norm = Normalizer::fit(&train)
        .ok_or_else(|| ExportError::Empty { path: args.root.clone(), problem: format!("the {} split leaves no training window of H = {} rows", args.protocol.name(), args.window.history_steps) })?;
    let contact = contact_labels(&data, &all)?;
    let (n, h) = (all.len(), all.history_steps);
    let mut split_of = vec![0u8; n];
    for &i in &s.val {
        split_of[i] = 1;
    }
    for &i in &s.test {
        split_of[i] = 2;
    }
    let flag = |v: &[bool]| v.iter().map(|&b| b as u8).collect::<Vec<u8>>();
    let mut arrays: Vec<(&str, Tensor)> = vec![
        ("inputs", tensor(norm.inputs(&all), &[n, h, CHANNELS])),
        ("targets", tensor(norm.targets(&all), &[n, TARGET_DIM])),
        ("x", tensor(all.x.clone(), &[n, h, CHANNELS])),
        ("next", tensor(all.next.clone(), &[n, TARGET_DIM])),
        ("last", tensor(all.last.clone(), &[n, TARGET_DIM])),
        ("cutting", tensor(flag(&all.cutting), &[n])),
        ("material", tensor(ints(all.material.iter().copied()), &[n])),
        ("thickness", tensor(ints(all.thickness.iter().copied()), &[n])),
        ("specimen", tensor(ints(all.specimen.iter().map(|&s| s as usize)), &[n])),
        ("repetition", tensor(ints(all.cut.iter().map(|&c| data.cuts[c].repetition as usize)), &[n])),
        ("end_row", tensor(ints(all.end_row.iter().copied()), &[n])),
        ("spans_gap", tensor(flag(&all.spans_gap), &[n])),
        ("split", tensor(split_of, &[n])),
        ("input_mean", tensor(norm.input_mean.clone(), &[CHANNELS])),
        ("input_std", tensor(norm.input_std.clone(), &[CHANNELS])),
        ("target_mean", tensor(norm.target_mean.clone(), &[TARGET_DIM])),
        ("target_std", tensor(norm.target_std.clone(), &[TARGET_DIM])),
    ];
    if let Some(c) = &contact {
        arrays.push(("contact", tensor(c.clone(), &[n])));
    }
    crate::io::create_dir_all(&args.out)?;
    let npz = args.out.join("windows.npz");
    let tmp = args.out.join(".windows.npz.tmp");
    if let Err(e) = Tensor::write_npz(&arrays, &tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(ExportError::Write { path: npz, message: e.to_string() });
    }
    std::fs::rename(&tmp, &npz).map_err(crate::io::FileError::at(&npz))?;
    let summary =
        NpzSummary { root: args.root.display().to_string(), windows: [s.train.len(), s.val.len(), s.test.len()], contact: contact.is_some(), files: vec![npz, args.out.join("windows.json")] };
    let meta = serde_json::json!({
        "format": "cutbench windows npz 1",
        "root": summary.root,
        "protocol": args.protocol.name(),
        "seed": args.seed,
        "window": args.window,
        "windows": { "train": s.train.len(), "validation": s.val.len(), "test": s.test.len() },
        "split_codes": { "0": "train", "1": "validation", "2": "test" },
        "channels": (0..CHANNELS).map(|c| format!("{}_j{}", ["position_rad", "velocity_rad_per_s", "torque_nm"][c / 6], c % 6 + 1)).collect::<Vec<_>>(),
        "targets": (0..TARGET_DIM).map(|c| format!("{}_j{}", ["position_rad", "velocity_rad_per_s"][c / 6], c % 6 + 1)).collect::<Vec<_>>(),
        "materials": dataset::labels::MATERIALS,
        "thicknesses": dataset::labels::THICKNESS_NAMES,
        "arrays": arrays.iter().map(|(name, t)| (name.to_string(), serde_json::json!({ "dtype": format!("{:?}", t.dtype()).to_lowercase(), "shape": t.dims() }))).collect::<serde_json::Map<_, _>>(),
        "normaliser_fitted_on": "the training split's windows",
    });
    crate::io::write_file(&args.out.join("windows.json"), serde_json::to_string_pretty(&meta).expect("serialisable").as_bytes())?;
    Ok(summary)
}
