//! One classification experiment: an RBF SVM fitted on training features, scored on the
//! validation and test features under every F1 averaging.

use super::metrics::{f1_scores, F1Scores};
use super::svm::{fit, SvmError, SvmParams};
use crate::dataset::Task;
use serde::{Deserialize, Serialize};

/// The averaging reported as a task's headline `f1`.
pub fn headline_averaging(task: Task) -> &'static str {
    match task {
        Task::Cutting => "binary",
        Task::Material | Task::Thickness => "macro",
    }
}

/// The headline F1 of `s` for `task` (binary F1 for cutting, macro F1 otherwise).
pub fn headline(task: Task, s: &F1Scores) -> f64 {
    match task {
        Task::Cutting => s.binary,
        Task::Material | Task::Thickness => s.macro_avg,
    }
}

/// Validation and test scores of one SVM.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskScores {
    /// Scores on the validation split.
    pub val: F1Scores,
    /// Scores on the test split.
    pub test: F1Scores,
    /// Support vectors of the fitted SVM.
    pub n_support: usize,
}

/// Features and labels of one split, row-major `n × dim`.
#[derive(Clone, Copy, Debug)]
pub struct Features<'a> {
    /// Feature rows.
    pub x: &'a [f64],
    /// Class labels.
    pub y: &'a [usize],
}

/// Fits the SVM on `train` and scores it on `val` and `test`.
pub fn classify(task: Task, dim: usize, train: Features, val: Features, test: Features, params: &SvmParams) -> Result<TaskScores, SvmError> {
    let model = fit(train.x, dim, train.y, params)?;
    let score = |f: Features| {
        if f.y.is_empty() {
            f1_scores(&[], &[], task.n_classes())
        } else {
            f1_scores(f.y, &model.predict(f.x), task.n_classes())
        }
    };
    Ok(TaskScores { val: score(val), test: score(test), n_support: model.n_support() })
}
