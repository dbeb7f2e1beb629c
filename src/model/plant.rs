//! The plant: x_{t+1} = A x_t + B u_t + v_t with v_t ~ N(0, q I). The
//! paper's is the discretised 2-D double integrator of Sec. IV-B
//! (N_x = 4, N_u = 2); `[plant] a` and `b` give any other.

use nalgebra::DMatrix;

/// The double integrator's state dimension N_x (2-D position and velocity).
pub const NX: usize = 4;
/// The double integrator's control dimension N_u (2-D acceleration).
pub const NU: usize = 2;

/// The linear plant x_{t+1} = A x_t + B u_t + v_t (Sec. IV-B).
#[derive(Clone, Debug)]
pub struct Plant {
    /// State transition A (`N_x x N_x`).
    pub a: DMatrix<f64>,
    /// Control input map B (`N_x x N_u`).
    pub b: DMatrix<f64>,
    /// Process-noise variance q: v_t ~ N(0, q I).
    pub process_noise: f64,
}

impl Plant {
    /// The double integrator with sampling period `dt` (the paper's A and B, Sec. IV-B).
    pub fn double_integrator(dt: f64, process_noise: f64) -> Self {
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(NX, NX, &[
            1.0, 0.0, dt,  0.0,
            0.0, 1.0, 0.0, dt,
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
        ]);
        #[rustfmt::skip]
        let b = DMatrix::from_row_slice(NX, NU, &[
            0.5 * dt * dt, 0.0,
            0.0,           0.5 * dt * dt,
            dt,            0.0,
            0.0,           dt,
        ]);
        Plant { a, b, process_noise }
    }

    /// The plant with explicit A (`N_x x N_x`) and B (`N_x x N_u`).
    pub fn explicit(a: DMatrix<f64>, b: DMatrix<f64>, process_noise: f64) -> Self {
        assert!(a.is_square() && b.nrows() == a.nrows(), "A square, B with N_x rows");
        Plant { a, b, process_noise }
    }

    /// State dimension N_x.
    pub fn nx(&self) -> usize {
        self.a.nrows()
    }

    /// Control dimension N_u.
    pub fn nu(&self) -> usize {
        self.b.ncols()
    }

    /// Process-noise covariance Q = q I.
    pub fn q_matrix(&self) -> DMatrix<f64> {
        DMatrix::identity(self.nx(), self.nx()) * self.process_noise
    }

    /// The identity of the state space (`N_x x N_x`).
    pub fn eye(&self) -> DMatrix<f64> {
        DMatrix::identity(self.nx(), self.nx())
    }
}
