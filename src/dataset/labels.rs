//! The dataset's label coding: material and thickness classes of the AML Robot Cutting Dataset.
//!
//! These are facts of the file format (column 6 and 7 of every `joint_J.csv`), so they live
//! in code; the physical parameters of each material live in `specimens/*.toml`.

/// Material names, indexed by the dataset's material label (column 6).
pub const MATERIALS: [&str; 5] = ["LVL", "Maple", "Oak", "Birch", "Hardwood"];

/// Nominal rod thickness names, indexed by the dataset's thickness label (column 7).
pub const THICKNESS_NAMES: [&str; 5] = ["3/16 in", "1/4 in", "5/16 in", "3/8 in", "7/16 in"];

/// Nominal rod thickness in metres, indexed by the thickness label.
pub const THICKNESS_M: [f64; 5] = [3.0 / 16.0 * 0.0254, 4.0 / 16.0 * 0.0254, 5.0 / 16.0 * 0.0254, 6.0 / 16.0 * 0.0254, 7.0 / 16.0 * 0.0254];

/// Number of material classes.
pub const N_MATERIALS: usize = MATERIALS.len();
/// Number of thickness classes.
pub const N_THICKNESSES: usize = THICKNESS_NAMES.len();

/// The three classification tasks of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Binary: is the blade cutting at the window's last step (the dataset's heuristic flag).
    Cutting,
    /// Five classes: LVL, Maple, Oak, Birch, Hardwood.
    Material,
    /// Five classes: 3/16 … 7/16 in.
    Thickness,
}

impl Task {
    /// All tasks in report order.
    pub const ALL: [Task; 3] = [Task::Cutting, Task::Material, Task::Thickness];

    /// Lower-case name used in `results.json` keys.
    pub fn name(self) -> &'static str {
        match self {
            Task::Cutting => "cutting",
            Task::Material => "material",
            Task::Thickness => "thickness",
        }
    }

    /// Number of classes of the task.
    pub fn n_classes(self) -> usize {
        match self {
            Task::Cutting => 2,
            Task::Material => N_MATERIALS,
            Task::Thickness => N_THICKNESSES,
        }
    }
}
