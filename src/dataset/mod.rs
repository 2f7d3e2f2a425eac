//! The dataset side: loading a root in the AML Robot Cutting Dataset layout, cutting windows,
//! splitting and normalising them.

pub mod cut_heights;
pub mod error;
pub mod ft;
pub mod heuristic;
pub mod labels;
pub mod lateral;
pub mod layout;
pub mod loader;
pub mod normalize;
pub mod split;
pub mod start_pose;
pub mod windows;
pub mod zero_velocity;

pub use error::DatasetError;
pub use labels::Task;
pub use loader::{load_root, load_root_as, Cut, Dataset, Role, N_JOINTS};
pub use normalize::Normalizer;
pub use split::{split, Fractions, Protocol, Split};
pub use windows::{make_windows, GapPolicy, WindowConfig, Windows, CHANNELS, TARGET_DIM};

/// Environment variable naming the real dataset root.
pub const REAL_DATA_ENV: &str = "CUTBENCH_REAL_DATA";
