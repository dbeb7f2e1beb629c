//! The random streams: the counter-based Philox noise and its ziggurat
//! normals (the loop's per-step noise), and the seeded streams of
//! everything else (sensor matrices, training shuffles, weights).

pub mod noise;
pub mod streams;
