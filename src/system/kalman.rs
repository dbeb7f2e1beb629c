//! The state tracker at the fusion centre: a Kalman filter fed the
//! reconstructed observations y^ with the nominal C and R (Sec. IV-A.2).
//!
//! For this linear-Gaussian model the covariance recursion does not depend
//! on the data, so the gain sequence L_1..L_T is computed once per point
//! and shared by every round; the per-round update is then
//! x^_{t|t} = x^_{t|t-1} + L_t (y^_t - C x^_{t|t-1}).

use nalgebra::{DMatrix, Matrix4};

use crate::error::{Error, Result};
use crate::system::{lqr, Plant, NX};

/// The stacked measurement model the filter assumes: C (m x N_x) and the
/// diagonal of R (m), the sensors' rows one after another.
#[derive(Clone, Debug)]
pub struct MeasurementModel {
    /// Stacked observation matrix.
    pub c: DMatrix<f64>,
    /// Diagonal of the block-diagonal noise covariance R.
    pub r_diag: Vec<f64>,
}

impl MeasurementModel {
    /// Number of stacked measurement rows m.
    pub fn rows(&self) -> usize {
        self.c.nrows()
    }

    fn r_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&self.r_diag))
    }
}

/// The gains L_t for t = 1..T, each stored as L_t' (`m x N_x`, column-major),
/// so that row k of L_t is contiguous and x^_k += L_t[k, :] . e is a dot product.
#[derive(Clone, Debug)]
pub struct GainSchedule {
    rows: usize,
    gains: Vec<f64>,
    /// Posterior covariance Sigma_{T|T} after the last step.
    pub final_posterior: Matrix4<f64>,
}

impl GainSchedule {
    /// Runs the covariance recursion from Sigma_{0|0} = `sigma0` I for `steps`
    /// steps, with the Joseph-form update (stays symmetric positive definite).
    pub fn new(plant: &Plant, model: &MeasurementModel, sigma0: f64, steps: usize) -> Result<Self> {
        let m = model.rows();
        let c = &model.c;
        let r = model.r_matrix();
        let a = plant.a_dyn();
        let q = DMatrix::from_column_slice(NX, NX, plant.q_matrix().as_slice());
        let eye = DMatrix::<f64>::identity(NX, NX);
        let mut sigma = DMatrix::<f64>::identity(NX, NX) * sigma0;
        let mut gains = Vec::with_capacity(steps * NX * m);
        for _ in 0..steps {
            let prior = &a * &sigma * a.transpose() + &q;
            let s = c * &prior * c.transpose() + &r;
            let chol = s
                .cholesky()
                .ok_or_else(|| Error::Numerical("Kalman: innovation covariance is not positive definite".into()))?;
            // L' = S^{-1} C Sigma_prior  (m x N_x)
            let lt = chol.solve(&(c * &prior));
            let l = lt.transpose();
            let ilc = &eye - &l * c;
            let post = &ilc * &prior * ilc.transpose() + &l * &r * l.transpose();
            sigma = (&post + post.transpose()) * 0.5;
            gains.extend_from_slice(lt.as_slice());
        }
        Ok(GainSchedule {
            rows: m,
            gains,
            final_posterior: Matrix4::from_column_slice(sigma.as_slice()),
        })
    }

    /// The gain L_t (t counted from 1) as its N_x rows of `m` entries, one after another.
    #[inline]
    pub fn gain(&self, t: usize) -> &[f64] {
        let len = NX * self.rows;
        &self.gains[(t - 1) * len..t * len]
    }
}

/// Steady-state filter covariances: the prior Sigma_{t|t-1} from the filter
/// DARE for (A', C', Q, R), and the posterior Sigma_{t|t}.
pub fn steady_state(plant: &Plant, model: &MeasurementModel) -> Result<(Matrix4<f64>, Matrix4<f64>)> {
    let a = plant.a_dyn();
    let q = DMatrix::from_column_slice(NX, NX, plant.q_matrix().as_slice());
    let r = model.r_matrix();
    let prior = lqr::dare(&a.transpose(), &model.c.transpose(), &q, &r)?;
    let c = &model.c;
    let s = c * &prior * c.transpose() + &r;
    let inv = s
        .try_inverse()
        .ok_or_else(|| Error::Numerical("Kalman: singular innovation covariance".into()))?;
    let post = &prior - &prior * c.transpose() * inv * c * &prior;
    Ok((
        Matrix4::from_column_slice(prior.as_slice()),
        Matrix4::from_column_slice(post.as_slice()),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::system::sensor::Sensor;

    #[test]
    fn schedule_converges_to_the_filter_riccati_solution() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let s = Sensor::draw(1, 0, 20, 0.02, 1.0);
        let model = MeasurementModel {
            c: s.c.clone(),
            r_diag: vec![1.0; 20],
        };
        let sched = GainSchedule::new(&plant, &model, 1e-4, 2000).unwrap();
        let (_, post) = steady_state(&plant, &model).unwrap();
        let diff = (sched.final_posterior - post).norm() / post.norm();
        assert!(diff < 1e-8, "relative difference {diff:e}");
        assert!(post.symmetric_eigenvalues().iter().all(|&e| e > 0.0));
    }
}
