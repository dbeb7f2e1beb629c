//! The paper's model (Sec. IV-A and IV-B): plant, sensors, state tracker, controller.

pub mod kalman;
pub mod lqr;
pub mod plant;
pub mod sensor;

pub use plant::{Plant, NU, NX};
