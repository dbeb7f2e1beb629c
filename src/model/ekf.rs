//! The extended Kalman filter (`[filter] kind = "ekf"`), the state tracker
//! the paper's future work names (Sec. VI): each sensor's observation model
//! is linearised at the predicted state of every round,
//! H_t = dh/dx (x^_{t|t-1}), so gains and covariances are per round.
//!
//! Per round and step, in information form (R_z fixed, so its inverse is
//! computed once per point and the update costs O(m_z^2) instead of an
//! m_z x m_z factorisation):
//! - P- = A P+ A' + Q
//! - G = T H_t, e_z = T (y^ - h(x^-))    (T: the processed projection, or I)
//! - P+ = (P-^{-1} + G' R_z^{-1} G)^{-1}, x^+ = x^- + P+ G' R_z^{-1} e_z
//! - NIS = e_z' S^{-1} e_z = e_z' R_z^{-1} e_z - b' P+ b, b = G' R_z^{-1} e_z
//!   (Woodbury), the normalised innovation squared.
//!
//! A round has lost track when its NIS exceeds [`LOST_SIGMAS`] standard
//! deviations above its chi-square mean m_z (innovation far outside the
//! covariance the filter predicts); it is counted, not left out.
//!
//! On linear sensors H_t = C for every round, the covariance recursion does
//! not depend on the data, and the EKF is the Kalman filter: the closed loop
//! then runs the Kalman filter's shared gain schedule.

use nalgebra::{DMatrix, DVector};

mod lanes;
pub use lanes::{LaneScratch, Lanes};

use crate::base::error::{Error, Result};
use crate::model::kalman::MeasurementModel;
use crate::model::Plant;

/// A round loses track when NIS > m_z + LOST_SIGMAS * sqrt(2 m_z).
pub const LOST_SIGMAS: f64 = 10.0;

/// The fixed part of a point's EKF: the dynamics, what the filter
/// processes, and its noise.
#[derive(Clone, Debug)]
pub struct EkfModel {
    a: DMatrix<f64>,
    q: DMatrix<f64>,
    /// Projection T (`m_z x m`), or `None`: the filter processes y^ itself.
    project: Option<DMatrix<f64>>,
    /// R_z^{-1} (`m_z x m_z`).
    r_inv: DMatrix<f64>,
    /// Its diagonal when it is diagonal and nothing is projected (the
    /// nominal filter): products with it are then row scalings, exactly
    /// the dense products' values (the other terms are exact zeros).
    r_inv_diagonal: Option<DVector<f64>>,
    /// The NIS above which a round has lost track.
    lost_above: f64,
    /// The initial posterior covariance Sigma_{0|0}.
    pub sigma0: DMatrix<f64>,
}

impl EkfModel {
    /// The EKF of `model`'s processed noise and projection (its C is
    /// replaced by the per-round Jacobians), from Sigma_{0|0} = `sigma0` I.
    pub fn new(plant: &Plant, model: &MeasurementModel, sigma0: f64) -> Result<Self> {
        let (_, r) = model.processed();
        let r_inv = r
            .cholesky()
            .ok_or_else(|| Error::Numerical("EKF: the measurement noise covariance is not positive definite".into()))?
            .inverse();
        let mz = r_inv.nrows() as f64;
        Ok(EkfModel {
            a: plant.a.clone(),
            q: plant.q_matrix(),
            project: model.project.clone(),
            r_inv_diagonal: (model.project.is_none()
                && r_inv
                    .iter()
                    .enumerate()
                    .all(|(i, &v)| v == 0.0 || i % r_inv.nrows() == i / r_inv.nrows()))
            .then(|| r_inv.diagonal()),
            r_inv,
            lost_above: mz + LOST_SIGMAS * (2.0 * mz).sqrt(),
            sigma0: plant.eye() * sigma0,
        })
    }

    /// One round's update: `cov` holds P+ of the last step and is replaced
    /// by this step's; `h` is the stacked Jacobian at the prediction
    /// (`m x N_x`) and `e` the innovation y^ - h(x^-) (`m`). Returns the
    /// correction x^+ - x^- and whether the round lost track at this step
    /// (a covariance that stops being positive definite counts as lost, and
    /// the round keeps its prediction).
    pub fn update(&self, cov: &mut DMatrix<f64>, h: &DMatrix<f64>, e: &DVector<f64>) -> (DVector<f64>, bool) {
        self.update_with_gain(cov, h, e, None, None)
    }

    /// [`EkfModel::update`] with `extra` information (`N_x x N_x`) added to
    /// the measurement's, from what the filter learns of a silent step.
    pub fn update_with_info(
        &self,
        cov: &mut DMatrix<f64>,
        h: &DMatrix<f64>,
        e: &DVector<f64>,
        extra: &DMatrix<f64>,
    ) -> (DVector<f64>, bool) {
        self.update_with_gain(cov, h, e, None, Some(extra))
    }

    /// [`EkfModel::update`], writing the step's gain on y^,
    /// L = P+ G' R_z^{-1} T (`N_x x m`), into `gain` when given (zero when
    /// the round lost its positive definite covariance); `extra`: more
    /// information, as in [`EkfModel::update_with_info`].
    pub fn update_with_gain(
        &self,
        cov: &mut DMatrix<f64>,
        h: &DMatrix<f64>,
        e: &DVector<f64>,
        gain: Option<&mut DMatrix<f64>>,
        extra: Option<&DMatrix<f64>>,
    ) -> (DVector<f64>, bool) {
        let projected = self.project.as_ref().map(|t| (t * h, t * e));
        let (g, ez) = match &projected {
            Some((g, ez)) => (g, ez),
            None => (h, e),
        };
        let w = match &self.r_inv_diagonal {
            Some(d) => DMatrix::from_fn(g.nrows(), g.ncols(), |i, k| d[i] * g[(i, k)]),
            None => &self.r_inv * g,
        };
        let mut info = g.transpose() * &w;
        if let Some(x) = extra {
            info += x;
        }
        let b: DVector<f64> = w.transpose() * ez;
        // The prior A P A' + Q is consumed by its factorisation and formed
        // again only on the rare path where a factorisation fails.
        let prior = || &self.a * &*cov * self.a.transpose() + &self.q;
        let post = prior()
            .cholesky()
            .map(|c| c.inverse() + info)
            .and_then(|lambda| lambda.cholesky())
            .map(|c| c.inverse());
        let Some(post) = post else {
            *cov = prior();
            if let Some(g) = gain {
                g.fill(0.0);
            }
            return (DVector::zeros(self.a.nrows()), true);
        };
        let post = (&post + post.transpose()) * 0.5;
        if let Some(g) = gain {
            let on_z = &post * w.transpose();
            match &self.project {
                Some(t) => g.copy_from(&(on_z * t)),
                None => g.copy_from(&on_z),
            }
        }
        let dx = &post * &b;
        let weighted = match &self.r_inv_diagonal {
            Some(d) => ez.component_mul(d),
            None => &self.r_inv * ez,
        };
        let nis = ez.dot(&weighted) - b.dot(&dx);
        *cov = post;
        (dx, nis.is_nan() || nis > self.lost_above)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::kalman::GainSchedule;
    use crate::model::sensor::Sensor;
    use crate::model::NX;

    #[test]
    fn on_a_linear_sensor_the_ekf_is_the_kalman_filter() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let s = Sensor::draw(5, 0, 6, NX, 0.02, 0.7);
        let model = MeasurementModel::diagonal(s.c.clone(), &[0.7; 6]);
        let steps = 30;
        let gains = GainSchedule::new(&plant, &model, 1e-4, steps).unwrap();
        let ekf = EkfModel::new(&plant, &model, 1e-4).unwrap();
        let mut cov = ekf.sigma0.clone();
        for t in 1..=steps {
            // Any innovation: the correction is the gain times it.
            let e = DVector::from_fn(6, |i, _| (i as f64 + t as f64).sin());
            let mut gain = DMatrix::zeros(NX, 6);
            let (dx, lost) = ekf.update_with_gain(&mut cov, &s.c, &e, Some(&mut gain), None);
            let want = gains.gain_matrix(t) * &e;
            assert!(
                (&gain - gains.gain_matrix(t)).norm() <= 1e-9 * gain.norm(),
                "step {t}: gain"
            );
            for i in 0..NX {
                assert!(
                    (dx[i] - want[i]).abs() <= 1e-9 * want.norm(),
                    "step {t}: {dx} vs {want}"
                );
            }
            assert!(!lost, "a unit innovation is well inside the covariance");
        }
        let diff = (&cov - &gains.final_posterior).norm() / cov.norm();
        assert!(diff < 1e-10, "posterior differs by {diff:e}");
    }

    #[test]
    fn an_innovation_far_outside_the_covariance_loses_track() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let s = Sensor::draw(5, 0, 4, NX, 0.02, 1.0);
        let model = MeasurementModel::diagonal(s.c.clone(), &[1.0; 4]);
        let ekf = EkfModel::new(&plant, &model, 1e-4).unwrap();
        let mut cov = ekf.sigma0.clone();
        let big = DVector::from_element(4, 100.0);
        assert!(ekf.update(&mut cov, &s.c, &big).1);
        let small = DVector::from_element(4, 1.0);
        assert!(!ekf.update(&mut cov, &s.c, &small).1);
    }
}
