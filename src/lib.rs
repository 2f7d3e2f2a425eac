//! cutbench: a physics-simulation data generator and sim-to-real benchmark for robotic wood
//! cutting, and a reproduction of "Learning the Latent Space of Robot Dynamics for Cutting
//! Interaction Inference" (Rezaei-Shoshtari, Meger, Sharf, IROS 2020) on the real AML Robot
//! Cutting Dataset.
//!
//! The modules follow the data flow: [`dataset`] (load, window, split, normalise) →
//! [`models`] (VAE, VQ-VAE, LSTM in candle) → [`eval`] (SVM, metrics, PCA) →
//! [`reproduce`] (the paper's sweeps and report).
#![warn(missing_docs)]

pub mod data_file;
pub mod dataset;
pub mod eval;
pub mod export;
pub mod io;
pub mod models;
pub mod plot;
pub mod progress;
pub mod reproduce;
pub mod robot;
pub mod seed;
pub mod sim;
pub mod sim2real;
pub mod threads;
