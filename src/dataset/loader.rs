//! Reads a dataset root in the AML Robot Cutting Dataset layout,
//! `ROOT/data/cut_C/cut_C_R/joint_J.csv` (J = 1..6), with any number of specimens `C` and
//! repetitions `R`. Real and synthetic roots share the layout and this loader.
//!
//! Each `joint_J.csv` has no header and seven columns: position (rad), velocity (rad/s),
//! torque (N·m), time (s), cutting flag (0/1), material label, thickness label. The loader
//! validates everything it reads and reports the first violation as a [`DatasetError`] naming
//! the file, the line and the field.
//!
//! Velocities whose magnitude is below 1e-30 are read as exactly 0: the real export holds
//! denormal floats (about ±4.9e-47) that mean "no motion".

use super::error::DatasetError;
use super::labels::{N_MATERIALS, N_THICKNESSES};
use std::path::{Path, PathBuf};

/// Joints per cut.
pub const N_JOINTS: usize = 6;

/// Column names of a joint file, in file order (used in error messages).
pub const COLUMNS: [&str; 7] = ["position_rad", "velocity_rad_per_s", "torque_nm", "time_s", "cutting_flag", "material_label", "thickness_label"];

/// One repetition of one specimen: the joint states at 10 Hz and its labels.
#[derive(Clone, Debug)]
pub struct Cut {
    /// Specimen number `C` of `cut_C`.
    pub specimen: u32,
    /// Repetition number `R` of `cut_C_R`.
    pub repetition: u32,
    /// The cut's folder.
    pub path: PathBuf,
    /// Material label (0 LVL, 1 Maple, 2 Oak, 3 Birch, 4 Hardwood).
    pub material: usize,
    /// Thickness label (0 = 3/16 in … 4 = 7/16 in).
    pub thickness: usize,
    /// Time since the start of motion, s.
    pub time_s: Vec<f64>,
    /// Joint positions per row, rad.
    pub position_rad: Vec<[f64; N_JOINTS]>,
    /// Joint velocities per row, rad/s.
    pub velocity_rad_per_s: Vec<[f64; N_JOINTS]>,
    /// Joint torques per row, N·m.
    pub torque_nm: Vec<[f64; N_JOINTS]>,
    /// The dataset's cutting flag per row.
    pub cutting: Vec<bool>,
}

impl Cut {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// True when the cut has no rows (the loader never returns such a cut).
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// Folder-style name, `cut_C_R`.
    pub fn name(&self) -> String {
        format!("cut_{}_{}", self.specimen, self.repetition)
    }
}

/// All cuts of one dataset root, sorted by specimen then repetition.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The root folder (the one holding `data/`).
    pub root: PathBuf,
    /// The cuts.
    pub cuts: Vec<Cut>,
}

impl Dataset {
    /// Total rows over all cuts.
    pub fn n_rows(&self) -> usize {
        self.cuts.iter().map(Cut::len).sum()
    }

    /// Sorted, distinct specimen numbers.
    pub fn specimens(&self) -> Vec<u32> {
        let mut s: Vec<u32> = self.cuts.iter().map(|c| c.specimen).collect();
        s.dedup();
        s
    }
}

/// Loads every cut under `root/data`. See the module doc for the layout and checks.
pub fn load_root(root: &Path) -> Result<Dataset, DatasetError> {
    let data = root.join(super::layout::DATA_DIR);
    if !data.is_dir() {
        return Err(DatasetError::MissingRoot { path: data });
    }
    let mut cuts = Vec::new();
    for (specimen, spec_dir) in numbered_dirs(&data, None)? {
        for (repetition, cut_dir) in numbered_dirs(&spec_dir, Some(specimen))? {
            cuts.push(load_cut(&cut_dir, specimen, repetition)?);
        }
    }
    if cuts.is_empty() {
        return Err(DatasetError::NoCuts { path: data });
    }
    check_specimen_labels(&cuts)?;
    Ok(Dataset { root: root.to_path_buf(), cuts })
}

/// The role a root plays on the command line, for the error when it is missing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// `--real`: the real dataset.
    Real,
    /// `--test`: a separate real test root.
    Test,
    /// `--synthetic`: a generated root.
    Synthetic,
}

/// [`load_root`], with the missing-folder error telling how to get a root of that `role`.
pub fn load_root_as(root: &Path, role: Role) -> Result<Dataset, DatasetError> {
    load_root(root).map_err(|e| match (e, role) {
        (DatasetError::MissingRoot { path }, Role::Test) => DatasetError::MissingRootAs { path, hint: "pass a real root in the AML Robot Cutting Dataset's layout with --test DIR" },
        (DatasetError::MissingRoot { path }, Role::Synthetic) => {
            DatasetError::MissingRootAs { path, hint: "write one with `cutbench generate --scenario FILE --out DIR` and pass it with --synthetic DIR" }
        }
        (e, _) => e,
    })
}

/// Lists `cut_C` (when `specimen` is None) or `cut_C_R` folders, sorted by number.
fn numbered_dirs(dir: &Path, specimen: Option<u32>) -> Result<Vec<(u32, PathBuf)>, DatasetError> {
    let io = |source| DatasetError::Io { path: dir.to_path_buf(), source };
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let entry = entry.map_err(io)?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if !path.is_dir() || !name.starts_with("cut_") {
            continue;
        }
        let rest = &name["cut_".len()..];
        let number = match specimen {
            None => rest.parse::<u32>().ok(),
            Some(c) => rest.strip_prefix(&format!("{c}_")).and_then(|r| r.parse::<u32>().ok()),
        };
        match number {
            Some(n) => out.push((n, path)),
            None => return Err(DatasetError::BadFolderName { path, expected: if specimen.is_none() { "cut_C" } else { "cut_C_R (C = the parent's specimen number)" } }),
        }
    }
    out.sort();
    Ok(out)
}

/// One parsed row of a joint file.
struct Row {
    line: usize,
    values: [f64; 7],
}

fn read_joint_file(path: &Path) -> Result<Vec<Row>, DatasetError> {
    if !path.is_file() {
        return Err(DatasetError::MissingJoint { path: path.to_path_buf() });
    }
    let text = std::fs::read_to_string(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        if raw.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = raw.split(',').collect();
        if fields.len() != 7 {
            return Err(DatasetError::ColumnCount { path: path.to_path_buf(), line, found: fields.len() });
        }
        let mut values = [0.0; 7];
        for (k, text) in fields.iter().enumerate() {
            let v: f64 = text.trim().parse().map_err(|_| DatasetError::NotNumeric { path: path.to_path_buf(), line, field: COLUMNS[k], text: text.trim().to_string() })?;
            if !v.is_finite() {
                return Err(DatasetError::NonFinite { path: path.to_path_buf(), line, field: COLUMNS[k], value: v });
            }
            values[k] = v;
        }
        rows.push(Row { line, values });
    }
    if rows.is_empty() {
        return Err(DatasetError::Empty { path: path.to_path_buf() });
    }
    Ok(rows)
}

/// Checks that a label value is an integer code in `0..=max` and returns it.
fn label(path: &Path, row: &Row, col: usize, max: usize) -> Result<usize, DatasetError> {
    let v = row.values[col];
    if v < 0.0 || v > max as f64 || v.fract() != 0.0 {
        return Err(DatasetError::LabelOutOfRange { path: path.to_path_buf(), line: row.line, field: COLUMNS[col], value: v, max });
    }
    Ok(v as usize)
}

/// Loads and validates one `cut_C_R` folder.
pub fn load_cut(dir: &Path, specimen: u32, repetition: u32) -> Result<Cut, DatasetError> {
    let mut files = Vec::with_capacity(N_JOINTS);
    for j in 1..=N_JOINTS {
        let path = dir.join(format!("joint_{j}.csv"));
        let rows = read_joint_file(&path)?;
        files.push((path, rows));
    }
    let (first_path, first) = &files[0];
    let n = first.len();
    let material = label(first_path, &first[0], 5, N_MATERIALS - 1)?;
    let thickness = label(first_path, &first[0], 6, N_THICKNESSES - 1)?;
    let mut cut = Cut {
        specimen,
        repetition,
        path: dir.to_path_buf(),
        material,
        thickness,
        time_s: Vec::with_capacity(n),
        position_rad: vec![[0.0; N_JOINTS]; n],
        velocity_rad_per_s: vec![[0.0; N_JOINTS]; n],
        torque_nm: vec![[0.0; N_JOINTS]; n],
        cutting: Vec::with_capacity(n),
    };
    for (j, (path, rows)) in files.iter().enumerate() {
        if rows.len() != n {
            return Err(DatasetError::RowCountMismatch { path: path.clone(), rows: rows.len(), expected: n });
        }
        let mut previous_time = f64::NEG_INFINITY;
        for (i, row) in rows.iter().enumerate() {
            let v = &row.values;
            let time = v[3];
            if time < previous_time {
                return Err(DatasetError::TimeDecreasing { path: path.clone(), line: row.line, previous: previous_time, value: time });
            }
            previous_time = time;
            let flag = label(path, row, 4, 1)?;
            for (col, expected) in [(5, material), (6, thickness)] {
                let code = label(path, row, col, if col == 5 { N_MATERIALS - 1 } else { N_THICKNESSES - 1 })?;
                if code != expected {
                    return Err(DatasetError::LabelNotConstant { path: path.clone(), line: row.line, field: COLUMNS[col], value: v[col], expected: expected as f64 });
                }
            }
            if j == 0 {
                cut.time_s.push(time);
                cut.cutting.push(flag == 1);
            } else {
                for (col, reference) in [(3, cut.time_s[i]), (4, if cut.cutting[i] { 1.0 } else { 0.0 })] {
                    if v[col] != reference {
                        return Err(DatasetError::JointDisagreement { path: path.clone(), line: row.line, field: COLUMNS[col], value: v[col], expected: reference });
                    }
                }
            }
            cut.position_rad[i][j] = v[0];
            cut.velocity_rad_per_s[i][j] = if v[1].abs() < 1e-30 { 0.0 } else { v[1] };
            cut.torque_nm[i][j] = v[2];
        }
    }
    Ok(cut)
}

/// Every cut of a specimen must carry the same material and thickness labels.
fn check_specimen_labels(cuts: &[Cut]) -> Result<(), DatasetError> {
    for (i, cut) in cuts.iter().enumerate() {
        if let Some(other) = cuts[..i].iter().find(|o| o.specimen == cut.specimen && (o.material, o.thickness) != (cut.material, cut.thickness)) {
            return Err(DatasetError::SpecimenLabelConflict {
                path: cut.path.clone(),
                specimen: cut.specimen,
                material: cut.material,
                thickness: cut.thickness,
                other: other.path.clone(),
                other_material: other.material,
                other_thickness: other.thickness,
            });
        }
    }
    Ok(())
}
