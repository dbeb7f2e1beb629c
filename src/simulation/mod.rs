//! The simulation: the closed loop of Fig. 2 over all rounds in lockstep,
//! its vectorised kernels and random streams, the three error levels, and
//! the exact predictor of the linear-Gaussian loop.

pub mod budget;
pub mod closed_loop;
pub mod kernels;
pub mod metrics;
pub mod noise;
pub mod predict;
pub mod streams;
pub mod twin;
