//! The error of the sim-to-real experiments (`sim2real`, `ablate`, `calibrate`, `replay`): each
//! variant keeps the typed error it wraps, so a dataset problem still names its file and line.

use crate::dataset::DatasetError;
use crate::eval::svm::SvmError;
use crate::io::FileError;
use crate::plot::PlotError;
use crate::sim::generate::GenerateError;
use crate::sim::plan::PlanError;
use crate::sim2real::bag::BagError;
use std::path::PathBuf;

/// Why a sim-to-real experiment failed.
#[derive(Debug, thiserror::Error)]
pub enum Sim2RealError {
    /// A dataset root could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A scenario could not be loaded or derived.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// A dataset could not be generated.
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// A bag could not be read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The SVM failed.
    #[error(transparent)]
    Svm(#[from] SvmError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A model failed to build or train.
    #[error("model: {0}")]
    Model(#[from] candle_core::Error),
    /// A root, bag or scenario does not hold what the experiment needs.
    #[error("{path}: {problem}")]
    Data {
        /// The root, file or folder.
        path: PathBuf,
        /// What is wrong and what is expected.
        problem: String,
    },
    /// The optimiser failed.
    #[error(transparent)]
    Optimiser(#[from] crate::sim2real::calibrate::OptimError),
    /// The thread pool could not be built.
    #[error("--threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// A file could not be serialised.
    #[error("TOML: {0}")]
    Toml(#[from] toml::ser::Error),
}

impl Sim2RealError {
    /// A [`Sim2RealError::Data`] for `path`.
    pub fn data(path: impl Into<PathBuf>, problem: impl Into<String>) -> Self {
        Sim2RealError::Data { path: path.into(), problem: problem.into() }
    }
}
