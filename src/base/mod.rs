//! The base layer, which every other layer may use: errors, atomic file
//! writes, the interrupt flag, progress lines, the instruction-set dispatch
//! that the closed loop, PCA and the noise share, and the vocabulary of a
//! point (method, mode, its coordinates and metrics).

pub mod atomic;
pub mod error;
pub mod files;
pub mod interrupt;
pub mod isa;
pub mod lincomb;
pub mod point;
pub mod progress;
