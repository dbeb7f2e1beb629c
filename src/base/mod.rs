//! The base layer, which every other layer may use: errors, atomic file
//! writes, the interrupt flag, progress lines, the instruction-set dispatch
//! that the closed loop, PCA and the noise share, the vocabulary of a
//! point (method, mode, its coordinates and metrics), and long jobs run
//! side by side on shares of the threads.

pub mod atomic;
pub mod error;
pub mod files;
pub mod interrupt;
pub mod isa;
pub mod lincomb;
pub mod point;
pub mod progress;
pub mod side_by_side;
