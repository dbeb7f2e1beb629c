//! `isac`: observation compression in rate-limited closed-loop distributed
//! ISAC systems, after Pan et al., "Observation Compression in Rate-Limited
//! Closed-Loop Distributed ISAC Systems: From Signal Reconstruction to Control".
//!
//! The layers, read bottom-up, and the data flow through them:
//! - [`point`]: the shared vocabulary (method, mode, a point's coordinates, metrics);
//! - [`system`]: the paper's model (plant, sensors, Kalman filter, LQR);
//! - [`compress`]: the compressors (UC, PCA, task-aware, autoencoder) and the model cache;
//! - [`simulation`]: the closed loop in lockstep over rounds, its kernels and
//!   random streams, the three error levels, and the exact predictor;
//! - [`experiment`]: config -> sweep -> plan -> fits -> evaluations and
//!   searches -> journal (resume, shards, merge);
//! - [`output`]: CSV rows, the typed manifest, figures, progress, the summary table.
//!
//! [`bound`] is the information-theoretic limit beside them (`isac bound`).
//! [`cli`] maps each subcommand onto these; [`bench`] measures them.

#![warn(missing_docs)]

pub mod bench;
pub mod bound;
pub mod cli;
pub mod compress;
pub mod error;
pub mod experiment;
pub mod output;
pub mod point;
pub mod simulation;
pub mod system;

pub use error::{Error, Result};
