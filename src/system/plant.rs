//! The plant: the discretised 2-D double integrator of Sec. IV-B,
//! x_{t+1} = A x_t + B u_t + v_t with v_t ~ N(0, q I).

use nalgebra::{DMatrix, Matrix4, Matrix4x2};

/// State dimension N_x (2-D position and velocity).
pub const NX: usize = 4;
/// Control dimension N_u (2-D acceleration).
pub const NU: usize = 2;

/// The linear plant of Sec. IV-B.
#[derive(Clone, Debug)]
pub struct Plant {
    /// State transition A.
    pub a: Matrix4<f64>,
    /// Control input map B.
    pub b: Matrix4x2<f64>,
    /// Process-noise variance q: v_t ~ N(0, q I).
    pub process_noise: f64,
}

impl Plant {
    /// The double integrator with sampling period `dt` (the paper's A and B, Sec. IV-B).
    pub fn double_integrator(dt: f64, process_noise: f64) -> Self {
        #[rustfmt::skip]
        let a = Matrix4::new(
            1.0, 0.0, dt,  0.0,
            0.0, 1.0, 0.0, dt,
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
        );
        #[rustfmt::skip]
        let b = Matrix4x2::new(
            0.5 * dt * dt, 0.0,
            0.0,           0.5 * dt * dt,
            dt,            0.0,
            0.0,           dt,
        );
        Plant { a, b, process_noise }
    }

    /// Process-noise covariance Q = q I.
    pub fn q_matrix(&self) -> Matrix4<f64> {
        Matrix4::identity() * self.process_noise
    }

    /// A as a dynamic matrix (for the Riccati solvers).
    pub fn a_dyn(&self) -> DMatrix<f64> {
        DMatrix::from_column_slice(NX, NX, self.a.as_slice())
    }

    /// B as a dynamic matrix (for the Riccati solvers).
    pub fn b_dyn(&self) -> DMatrix<f64> {
        DMatrix::from_column_slice(NX, NU, self.b.as_slice())
    }
}
