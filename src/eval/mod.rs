//! Evaluation: the exact RBF SVM used on latents and raw windows, F1/RMSE metrics, PCA.

pub mod classify;
pub mod distance;
pub mod metrics;
pub mod pca;
pub mod svm;
pub mod uncertainty;
