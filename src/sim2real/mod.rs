//! Sim-to-real measurements (issue #4, in progress): the distribution gap between a synthetic
//! and a real root, and the quality of the dataset's heuristic cutting label against the
//! simulator's ground-truth contact.

pub mod ablate;
pub mod bag;
pub mod blade_force;
pub mod calibrate;
pub mod curves;
pub mod detect;
pub mod error;
pub mod gap;
pub mod identify;
pub mod intervals;
pub mod labels;
pub mod passes;
pub mod reading_variation;
pub mod replay;
