//! `isac`: observation compression in rate-limited closed-loop distributed
//! ISAC systems, after Pan et al., "Observation Compression in Rate-Limited
//! Closed-Loop Distributed ISAC Systems: From Signal Reconstruction to Control".
//!
//! The data flow, one module per stage:
//! [`config`] (TOML -> validated experiment) -> [`sweep`] (points) ->
//! [`system`] (plant, sensors, Kalman filter, LQR) -> [`compress`] (UC, PCA, AE,
//! and the model cache) ->
//! [`closed_loop`] (all rounds in lockstep) -> [`metrics`] (L1, L2, L3) ->
//! [`results`] (CSV and manifest). [`runner`] wires them together, after
//! [`plan`] (point identities, costs, shards); [`journal`] appends finished
//! rows and resumes; [`merge`] joins shards; [`interrupt`] handles Ctrl-C;
//! [`streams`] gives every consumer its own random stream; [`progress`]
//! tells the user how far a run is; [`plot`] draws the paper's figures.

#![warn(missing_docs)]

pub mod atomic;
pub mod bench;
pub mod cli;
pub mod closed_loop;
pub mod compress;
pub mod config;
pub mod error;
pub mod interrupt;
pub mod journal;
pub mod kernels;
pub mod merge;
pub mod metrics;
pub mod plan;
pub mod plot;
pub mod predict;
pub mod progress;
pub mod results;
pub mod runner;
pub mod streams;
pub mod sweep;
pub mod system;

pub use error::{Error, Result};
