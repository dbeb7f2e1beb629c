//! The simulation: the closed loop of Fig. 2 over all rounds in lockstep
//! on a point's links, the loops a system runs (training recordings, test
//! and selection rounds, budget schedules), the three error levels, the
//! exact predictor of the linear-Gaussian loop, and the digital twin that
//! allocates a changing budget.

pub mod closed_loop;
pub mod link;
pub mod metrics;
pub mod predict;
pub mod run;
pub mod twin;
