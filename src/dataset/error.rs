//! Typed errors of the dataset loader. Every variant names the file (or folder), and where it
//! applies the 1-based line and the field, so a user can open the file and fix it.

use std::path::PathBuf;

/// Where the real dataset comes from, repeated in the error a user sees when it is missing.
pub const DATASET_HINT: &str = "get the AML Robot Cutting Dataset with `git clone https://github.com/McGill-AML/aml_robot_cutting_dataset` \
and pass its folder with --real DIR or set CUTBENCH_REAL_DATA";

/// A problem with a dataset root or one of its files.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The dataset root (or its `data/` folder) does not exist.
    #[error("dataset folder {path} not found (expected ROOT/data/cut_C/cut_C_R/joint_J.csv); {DATASET_HINT}")]
    MissingRoot {
        /// The folder that was looked for.
        path: PathBuf,
    },
    /// A root given for another role (`--test`, `--synthetic`) does not exist.
    #[error("dataset folder {path} not found (expected ROOT/data/cut_C/cut_C_R/joint_J.csv); {hint}")]
    MissingRootAs {
        /// The folder that was looked for.
        path: PathBuf,
        /// How to get or name the right folder.
        hint: &'static str,
    },
    /// The root exists but holds no `cut_C/cut_C_R` folders.
    #[error("no cuts found under {path} (expected folders data/cut_C/cut_C_R)")]
    NoCuts {
        /// The `data/` folder searched.
        path: PathBuf,
    },
    /// A folder name does not follow `cut_C` / `cut_C_R`.
    #[error("{path}: folder name does not match {expected}")]
    BadFolderName {
        /// The offending folder.
        path: PathBuf,
        /// The pattern expected.
        expected: &'static str,
    },
    /// A joint file is missing from a cut folder.
    #[error("{path}: missing (a cut needs joint_1.csv … joint_6.csv)")]
    MissingJoint {
        /// The missing file.
        path: PathBuf,
    },
    /// Reading a file failed.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file holds no rows.
    #[error("{path}: empty file (expected at least one row of 7 columns)")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// A row does not have 7 columns (a truncated file ends like this).
    #[error("{path}:{line}: {found} columns, expected 7 (position, velocity, torque, time, cutting_flag, material_label, thickness_label)")]
    ColumnCount {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Columns found.
        found: usize,
    },
    /// A table file (with a header) is malformed.
    #[error("{}{}: {problem}", .path.display(), .line.map_or(String::new(), |l| format!(", line {l}")))]
    Table {
        /// The file.
        path: PathBuf,
        /// 1-based line (`None`: the file as a whole).
        line: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// A field is not a number.
    #[error("{path}:{line}: field `{field}` is {text:?}, expected a number")]
    NotNumeric {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column name.
        field: &'static str,
        /// The text found.
        text: String,
    },
    /// A field is NaN or infinite.
    #[error("{path}:{line}: field `{field}` is {value}, expected a finite number")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column name.
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// The time column goes backwards.
    #[error("{path}:{line}: time_s {value} is before the previous row's {previous}, expected non-decreasing time")]
    TimeDecreasing {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Previous time.
        previous: f64,
        /// This row's time.
        value: f64,
    },
    /// The six joint files of a cut have different row counts.
    #[error("{path}: {rows} rows, but joint_1.csv of the same cut has {expected}; the six joint files must have equal row counts")]
    RowCountMismatch {
        /// The file.
        path: PathBuf,
        /// Rows in this file.
        rows: usize,
        /// Rows in joint_1.csv.
        expected: usize,
    },
    /// A per-row field that all joints share (time, cutting flag) differs between joint files.
    #[error("{path}:{line}: field `{field}` is {value}, but joint_1.csv has {expected} on the same line")]
    JointDisagreement {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column name.
        field: &'static str,
        /// Value here.
        value: f64,
        /// Value in joint_1.csv.
        expected: f64,
    },
    /// A label is not one of its allowed codes.
    #[error("{path}:{line}: field `{field}` is {value}, expected an integer in 0..={max}")]
    LabelOutOfRange {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column name.
        field: &'static str,
        /// Value found.
        value: f64,
        /// Largest allowed code.
        max: usize,
    },
    /// A label that must be constant within a cut changes.
    #[error("{path}:{line}: field `{field}` is {value}, but the cut's first row has {expected}; labels must be constant within a cut")]
    LabelNotConstant {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Column name.
        field: &'static str,
        /// Value found.
        value: f64,
        /// Value on the first row.
        expected: f64,
    },
    /// The same specimen appears with different labels in different cuts.
    #[error("{path}: specimen {specimen} has material {material} / thickness {thickness} here but {other_material} / {other_thickness} in {other}")]
    SpecimenLabelConflict {
        /// This cut's folder.
        path: PathBuf,
        /// Specimen number.
        specimen: u32,
        /// Labels here.
        material: usize,
        /// Labels here.
        thickness: usize,
        /// The other cut.
        other: PathBuf,
        /// Labels there.
        other_material: usize,
        /// Labels there.
        other_thickness: usize,
    },
}
