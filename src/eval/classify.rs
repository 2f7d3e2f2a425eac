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

/// Scores of one SVM and its predicted class of every validation and test row.
#[derive(Clone, Debug, PartialEq)]
pub struct Classified {
    /// The scores.
    pub scores: TaskScores,
    /// Predicted class of every validation row.
    pub val_pred: Vec<usize>,
    /// Predicted class of every test row.
    pub test_pred: Vec<usize>,
}

/// Fits the SVM on `train` and scores it on `val` and `test`.
pub fn classify(task: Task, dim: usize, train: Features, val: Features, test: Features, params: &SvmParams) -> Result<TaskScores, SvmError> {
    classify_with_predictions(task, dim, train, val, test, params).map(|c| c.scores)
}

/// [`classify`], keeping the predictions (for intervals over cuts).
pub fn classify_with_predictions(task: Task, dim: usize, train: Features, val: Features, test: Features, params: &SvmParams) -> Result<Classified, SvmError> {
    let model = fit(train.x, dim, train.y, params)?;
    let predict = |f: Features| if f.y.is_empty() { Vec::new() } else { model.predict(f.x) };
    let (val_pred, test_pred) = (predict(val), predict(test));
    let scores = TaskScores { val: f1_scores(val.y, &val_pred, task.n_classes()), test: f1_scores(test.y, &test_pred, task.n_classes()), n_support: model.n_support() };
    Ok(Classified { scores, val_pred, test_pred })
}
