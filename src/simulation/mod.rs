//! The simulation: the closed loop of Fig. 2 over all rounds in lockstep,
//! its vectorised kernels and random streams, the three error levels, and
//! the exact predictor of the linear-Gaussian loop.

pub mod closed_loop;
pub mod link;
pub mod metrics;
pub mod predict;
pub mod run;
pub mod twin;
