//! The state tracker at the fusion centre: a Kalman filter fed the
//! reconstructed observations y^, with the nominal C and R (Sec. IV-A.2) or,
//! distortion-aware, with a model of what compression does to them.
//!
//! For this linear-Gaussian model the covariance recursion does not depend
//! on the data, so the gain sequence L_1..L_T is computed once per point
//! and shared by every round; the per-round update is then
//! x^_{t|t} = x^_{t|t-1} + L_t (y^_t - C x^_{t|t-1}).

use nalgebra::DMatrix;

use crate::base::error::{Error, Result};
use crate::model::{lqr, Plant};

/// What the filter is told about compression (`[filter] model`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilterModel {
    /// Nothing: y^ is treated as y, with the nominal C and R (the paper).
    #[default]
    Nominal,
    /// A linear compressor's exact model (the filter processes z = E y^,
    /// H = E C, R_z = E R E'); for a nonlinear one, R plus the
    /// reconstruction-error covariance measured on the training set.
    DistortionAware,
}

/// The stacked measurement model the filter assumes: y = C x + w, w ~ N(0, R),
/// the sensors' rows one after another. With a projection T the filter
/// processes z = T y instead (the distortion-aware filter of a linear
/// compressor: H = T C, R_z = T R T'); its gains are mapped back to act on
/// y, L_y = L_z T, so the closed loop is the same code either way.
#[derive(Clone, Debug)]
pub struct MeasurementModel {
    /// Stacked observation matrix C (`m x N_x`).
    pub c: DMatrix<f64>,
    /// Noise covariance R (`m x m`, block-diagonal over sensors).
    pub r: DMatrix<f64>,
    /// Optional projection T (`m_z x m`): what the filter processes.
    pub project: Option<DMatrix<f64>>,
    /// Variances added to the noise of what the filter processes (`m_z`):
    /// the quantisation noise step^2/12 of the distortion-aware filter of
    /// quantised links; `None`: nothing added.
    pub added: Option<nalgebra::DVector<f64>>,
}

impl MeasurementModel {
    /// The model of `c` with independent noise of variances `r_diag`.
    pub fn diagonal(c: DMatrix<f64>, r_diag: &[f64]) -> Self {
        MeasurementModel {
            r: DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(r_diag)),
            c,
            project: None,
            added: None,
        }
    }

    /// Number of stacked measurement rows m (of y, whatever is processed).
    pub fn rows(&self) -> usize {
        self.c.nrows()
    }

    /// (H, R_z): the observation matrix and noise covariance of what the
    /// filter processes, (T C, T R T') or (C, R), with `added` on R_z's diagonal.
    pub fn processed(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (h, mut r) = match &self.project {
            Some(t) => (t * &self.c, t * &self.r * t.transpose()),
            None => (self.c.clone(), self.r.clone()),
        };
        if let Some(v) = &self.added {
            for (i, a) in v.iter().enumerate() {
                r[(i, i)] += a;
            }
        }
        (h, r)
    }

    /// Maps a gain on the processed measurement (`N_x x m_z`) to one on y (`N_x x m`).
    fn on_y(&self, l: DMatrix<f64>) -> DMatrix<f64> {
        match &self.project {
            Some(t) => l * t,
            None => l,
        }
    }
}

/// The gains L_t for t = 1..T, each stored as L_t' (`m x N_x`, column-major),
/// so that row k of L_t is contiguous and x^_k += L_t[k, :] . e is a dot product.
#[derive(Clone, Debug)]
pub struct GainSchedule {
    nx: usize,
    rows: usize,
    gains: Vec<f64>,
    /// Posterior covariance Sigma_{T|T} after the last step.
    pub final_posterior: DMatrix<f64>,
    /// Per step t (index t - 1), Sigma^-_t - Sigma^+_t: the covariance of the
    /// estimate's correction L_t nu_t (what an innovation code describes).
    pub sources: Vec<DMatrix<f64>>,
}

impl GainSchedule {
    /// Runs the covariance recursion from Sigma_{0|0} = `sigma0` I for `steps`
    /// steps, with the Joseph-form update (stays symmetric positive definite).
    pub fn new(plant: &Plant, model: &MeasurementModel, sigma0: f64, steps: usize) -> Result<Self> {
        Self::switching(plant, std::slice::from_ref(model), &vec![0; steps], sigma0)
    }

    /// The recursion of a filter whose model changes per step: step t
    /// (from 1) processes `models[phase[t - 1]]` (a budget schedule's
    /// split of that step). Every model has the same rows m of y, so each
    /// gain acts on the same stacked y; a sensor that sends nothing at a
    /// step has zero columns there.
    pub fn switching(plant: &Plant, models: &[MeasurementModel], phase: &[usize], sigma0: f64) -> Result<Self> {
        let m = models.first().map_or(0, MeasurementModel::rows);
        debug_assert!(models.iter().all(|x| x.rows() == m), "every phase acts on the same y");
        let processed: Vec<(DMatrix<f64>, DMatrix<f64>)> = models.iter().map(MeasurementModel::processed).collect();
        let a = plant.a.clone();
        let q = plant.q_matrix();
        let eye = plant.eye();
        let mut sigma = plant.eye() * sigma0;
        let mut gains = Vec::with_capacity(phase.len() * plant.nx() * m);
        let mut sources = Vec::with_capacity(phase.len());
        for &p in phase {
            let (c, r) = &processed[p];
            let prior = &a * &sigma * a.transpose() + &q;
            let s = c * &prior * c.transpose() + r;
            let chol = s
                .cholesky()
                .ok_or_else(|| Error::Numerical("Kalman: innovation covariance is not positive definite".into()))?;
            // L' = S^{-1} H Sigma_prior  (m_z x N_x)
            let l = chol.solve(&(c * &prior)).transpose();
            let ilc = &eye - &l * c;
            let post = &ilc * &prior * ilc.transpose() + &l * r * l.transpose();
            sigma = (&post + post.transpose()) * 0.5;
            let source = &prior - &sigma;
            sources.push((&source + source.transpose()) * 0.5);
            gains.extend_from_slice(models[p].on_y(l).transpose().as_slice());
        }
        Ok(GainSchedule {
            nx: plant.nx(),
            rows: m,
            gains,
            final_posterior: sigma,
            sources,
        })
    }

    /// The gain L_t (`N_x x m`, acting on y), t counted from 1.
    pub fn gain_matrix(&self, t: usize) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.nx, self.rows, self.gain(t))
    }

    /// The gain L_t (t counted from 1) as its N_x rows of `m` entries, one after another.
    #[inline]
    pub fn gain(&self, t: usize) -> &[f64] {
        let len = self.nx * self.rows;
        &self.gains[(t - 1) * len..t * len]
    }
}

/// The steady state of the filter: the prior Sigma_{t|t-1} from the filter
/// DARE for (A', H', Q, R_z), the posterior Sigma_{t|t}, and the gain on y.
pub struct SteadyState {
    /// Prior covariance.
    pub prior: DMatrix<f64>,
    /// Posterior covariance.
    pub posterior: DMatrix<f64>,
    /// Steady-state gain L (`N_x x m`, acting on y).
    pub gain: DMatrix<f64>,
}

/// Steady-state filter covariances and gain of `model`.
pub fn steady(plant: &Plant, model: &MeasurementModel) -> Result<SteadyState> {
    let a = &plant.a;
    let q = plant.q_matrix();
    let (c, r) = model.processed();
    let prior = lqr::dare(&a.transpose(), &c.transpose(), &q, &r)?;
    let s = &c * &prior * c.transpose() + &r;
    let inv = s
        .try_inverse()
        .ok_or_else(|| Error::Numerical("Kalman: singular innovation covariance".into()))?;
    let l = &prior * c.transpose() * inv;
    let post = &prior - &l * &c * &prior;
    Ok(SteadyState {
        prior,
        posterior: post,
        gain: model.on_y(l),
    })
}

/// Steady-state filter covariances: the prior Sigma_{t|t-1} and the posterior Sigma_{t|t}.
pub fn steady_state(plant: &Plant, model: &MeasurementModel) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    steady(plant, model).map(|s| (s.prior, s.posterior))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::sensor::Sensor;

    #[test]
    fn schedule_converges_to_the_filter_riccati_solution() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let s = Sensor::draw(1, 0, 20, crate::model::NX, 0.02, 1.0);
        let model = MeasurementModel::diagonal(s.c.clone(), &[1.0; 20]);
        let sched = GainSchedule::new(&plant, &model, 1e-4, 2000).unwrap();
        let (_, post) = steady_state(&plant, &model).unwrap();
        let diff = (&sched.final_posterior - &post).norm() / post.norm();
        assert!(diff < 1e-8, "relative difference {diff:e}");
        assert!(post.symmetric_eigenvalues().iter().all(|&e| e > 0.0));
    }
}
