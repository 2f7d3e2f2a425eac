//! The dataset layout, owned here: where a root keeps its cuts (`data/cut_C/cut_C_R/`), the
//! real recordings (`robot_data/cut_C/cut_C_R.bag`, `ft_sensor_data/cut_C/cut_C_R.csv`) and the
//! synthetic ground truth (`contact.csv` beside the joint files, read by column name with the
//! csv crate).

use super::error::DatasetError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Folder of the 10 Hz joint files.
pub const DATA_DIR: &str = "data";
/// Folder of the raw ROS1 bags (real roots).
pub const BAG_DIR: &str = "robot_data";
/// Folder of the fixture's F/T logs (real roots).
pub const FT_DIR: &str = "ft_sensor_data";
/// The synthetic ground-truth file of a cut.
pub const CONTACT_FILE: &str = "contact.csv";
/// Header of [`CONTACT_FILE`].
pub const CONTACT_HEADER: &str = "time_s,contact,contact_force_n,ft_force_n,ft_vibration_n";

/// `ROOT/data/cut_C/cut_C_R`.
pub fn cut_dir(root: &Path, specimen: u32, repetition: u32) -> PathBuf {
    root.join(DATA_DIR).join(format!("cut_{specimen}")).join(format!("cut_{specimen}_{repetition}"))
}

/// `ROOT/robot_data/cut_C/cut_C_R.bag`.
pub fn bag_path(root: &Path, specimen: u32, repetition: u32) -> PathBuf {
    root.join(BAG_DIR).join(format!("cut_{specimen}")).join(format!("cut_{specimen}_{repetition}.bag"))
}

/// `ROOT/ft_sensor_data/cut_C/cut_C_R.csv`.
pub fn ft_path(root: &Path, specimen: u32, repetition: u32) -> PathBuf {
    root.join(FT_DIR).join(format!("cut_{specimen}")).join(format!("cut_{specimen}_{repetition}.csv"))
}

/// Whether `root` holds real recordings (bags or F/T logs), which nothing may overwrite.
pub fn holds_recordings(root: &Path) -> bool {
    root.join(BAG_DIR).exists() || root.join(FT_DIR).exists()
}

/// One row of [`CONTACT_FILE`].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct ContactRow {
    /// Row time, s.
    pub time_s: f64,
    /// Ground truth: the blade was in the wood since the previous row (0/1).
    #[serde(deserialize_with = "flag")]
    pub contact: bool,
    /// Mean normal force since the previous row, N.
    pub contact_force_n: f64,
    /// The F/T-equivalent 0.1 s mean |F|, N.
    pub ft_force_n: f64,
    /// Vibration (norm of the per-axis std), N.
    pub ft_vibration_n: f64,
}

fn flag<'de, D: serde::Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
    match u8::deserialize(d)? {
        0 => Ok(false),
        1 => Ok(true),
        v => Err(serde::de::Error::custom(format!("{v}: expected 0 or 1"))),
    }
}

/// The ground truth of the cut in `dir`: `None` when it has no [`CONTACT_FILE`] (a real cut),
/// an error naming the file and line when it is malformed.
pub fn read_contact(dir: &Path) -> Result<Option<Vec<ContactRow>>, DatasetError> {
    let path = dir.join(CONTACT_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let bad = |line: Option<u64>, problem: String| DatasetError::Table { path: path.clone(), line: line.map(|l| l as usize), problem };
    let mut r = csv::Reader::from_path(&path).map_err(|e| bad(None, e.to_string()))?;
    let header = r.headers().map_err(|e| bad(Some(1), e.to_string()))?.iter().collect::<Vec<_>>().join(",");
    if header != CONTACT_HEADER {
        return Err(bad(Some(1), format!("header `{header}`, expected `{CONTACT_HEADER}`")));
    }
    let mut rows = Vec::new();
    for rec in r.deserialize::<ContactRow>() {
        let row = rec.map_err(|e| bad(e.position().map(|p| p.line()), e.to_string()))?;
        rows.push(row);
    }
    Ok(Some(rows))
}

/// The ground truth of `cut`: `None` when its folder has no [`CONTACT_FILE`] (a real cut); an
/// error naming the file when it is malformed or does not hold one row per joint-state row.
pub fn cut_contact(cut: &super::Cut) -> Result<Option<Vec<ContactRow>>, DatasetError> {
    let Some(rows) = read_contact(&cut.path)? else { return Ok(None) };
    if rows.len() != cut.len() {
        return Err(DatasetError::Table { path: cut.path.join(CONTACT_FILE), line: None, problem: format!("{} rows, the joint files have {}", rows.len(), cut.len()) });
    }
    Ok(Some(rows))
}

/// The ground truth of every cut of `ds`, in its cut order: `None` for a real root (no cut has a
/// [`CONTACT_FILE`]); an error naming the first cut without one when other cuts have it, as a
/// synthetic root written by `cutbench generate` has one in every cut.
pub fn root_contact(ds: &super::Dataset) -> Result<Option<Vec<Vec<ContactRow>>>, DatasetError> {
    let per_cut: Vec<Option<Vec<ContactRow>>> = ds.cuts.iter().map(cut_contact).collect::<Result<_, _>>()?;
    if per_cut.iter().all(Option::is_none) {
        return Ok(None);
    }
    per_cut
        .into_iter()
        .zip(&ds.cuts)
        .map(|(rows, c)| {
            rows.ok_or_else(|| DatasetError::Table {
                path: c.path.join(CONTACT_FILE),
                line: None,
                problem: "missing, although other cuts of the root have one (a synthetic root written by `cutbench generate` has one in every cut)".into(),
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// [`root_contact`] of a root that must be synthetic: an error naming the root when no cut has a
/// [`CONTACT_FILE`].
pub fn synthetic_contact(ds: &super::Dataset) -> Result<Vec<Vec<ContactRow>>, DatasetError> {
    root_contact(ds)?.ok_or_else(|| DatasetError::Table {
        path: ds.root.join(DATA_DIR),
        line: None,
        problem: format!("no cut has a {CONTACT_FILE}: a synthetic root (written by `cutbench generate`) is needed here"),
    })
}
