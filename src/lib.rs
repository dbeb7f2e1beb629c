//! `isac`: observation compression in rate-limited closed-loop distributed
//! ISAC systems, after Pan et al., "Observation Compression in Rate-Limited
//! Closed-Loop Distributed ISAC Systems: From Signal Reconstruction to Control".
//!
//! The layers, bottom up; each imports only the layers below it (a test,
//! `tests/layers.rs`, holds this):
//! - [`base`]: errors, atomic writes, the interrupt flag, progress lines,
//!   the instruction-set dispatch, and the vocabulary of a point;
//! - [`random`]: the counter-based noise (Philox, ziggurat) and the seeded streams;
//! - [`model`]: plant, sensors, array node, Kalman filter, EKF, LQR, budget
//!   schedules, the rate SDP;
//! - [`config`]: the TOML schema, loading, validation, and the points a sweep enumerates;
//! - [`system`]: the plant, controller and sensors built from a config;
//! - [`compress`]: the compressors (UC, PCA, task-aware, autoencoder) and the model cache;
//! - [`simulation`]: the closed loop in lockstep over rounds, the three
//!   error levels, and the exact predictor;
//! - [`experiment`]: plan -> fits -> evaluations and searches -> rows and
//!   reports, the resume journal, the rate bound;
//! - [`output`]: the typed manifest, figures, the summary table, the rounds file;
//! - [`app`]: one file per command; [`bench`] measures the layers below.

#![warn(missing_docs)]

pub mod app;
pub mod base;
pub mod bench;
pub mod compress;
pub mod config;
pub mod experiment;
pub mod model;
pub mod output;
pub mod random;
pub mod simulation;
pub mod system;

pub use base::error::{Error, Result};
