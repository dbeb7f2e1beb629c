//! The paper's model (Sec. IV-A and IV-B) and the control theory around
//! it: plant, sensors, the ISAC array node, the Kalman filter and the EKF,
//! the LQR controller, budget schedules, and the rate SDP of the
//! information-theoretic bound with the LAPACK routines it needs.

pub mod array;
pub mod budget;
pub mod channel;
pub mod ekf;
pub mod innovation;
pub mod intermittent;
pub mod kalman;
pub mod lapack;
pub mod lqr;
pub mod per_sensor_innovation;
pub mod plant;
pub mod sdp;
pub mod sensor;

pub use plant::{Plant, NU, NX};
