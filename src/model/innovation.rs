//! The innovation code that reaches the rate bound (Tanaka, Esfahani and
//! Mitter, IEEE TAC 63(1), 2018, Sec. VI), for a partially observed plant:
//! the encoder's source is the posterior x^_{t|t} of the sensor's own Kalman
//! filter, x^_t = A x^_{t-1} + B u_{t-1} + L_t nu_t, whose driving noise
//! has covariance W~_t = Sigma^-_t - Sigma^+_t ([`crate::model::kalman`]).
//!
//! The rate program's optimum P (the posterior covariance of the fusion
//! centre's estimate x~ about x^, [`crate::model::sdp`]) is realised by a
//! virtual sensor z = C~ x^ + v, v ~ (0, V), with
//!
//! ```text
//! C~' V^{-1} C~ = P^{-1} - Pi^{-1},   Pi = A P A' + W~
//! ```
//!
//! (Tanaka et al., eq. (11)). With Pi = L L' and L' (P^{-1} - Pi^{-1}) L = U
//! diag(s) U' (s_i > 0, i = 1..r), C~ = U_r' L^{-1} and V = diag(1/s_i):
//! the stationary prior of the innovation C~ (x^ - x~^-) is then the
//! identity, so its r components are uncorrelated and are coded one by one,
//! and the rate ½ sum log2(1 + s_i) = ½ log2 det Pi / det P is the
//! program's. Each component is quantised by a subtractively dithered
//! uniform quantiser of step Delta_i = sqrt(12 / s_i): its error is uniform,
//! of variance 1/s_i = V_ii, and independent of the signal (Schuchman 1964;
//! Zamir and Feder, IEEE TIT 1992), so the fusion centre's filter,
//!
//! ```text
//! x~^-_t = A x~_{t-1} + B u_{t-1},  q_t = C~ (x^_t - x~^-_t) + v_t,
//! K_t = Pi_t C~' (C~ Pi_t C~' + V)^{-1},  x~_t = x~^-_t + K_t q_t,
//! ```
//!
//! has error covariance P_t from the Riccati recursion below, exactly in
//! second moments, and P in the steady state. Sensor and fusion centre
//! start from x^_0 = x~_0 = x_0, and both compute every gain and every
//! symbol's model from known quantities.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::base::error::{Error, Result};

/// Coded directions whose signal-to-noise ratio s_i falls below this share
/// of the largest (of 1, when the largest is below 1) carry no information
/// worth a symbol (the program's optimum has rank r below N_x; the solver
/// leaves such s_i at round-off).
pub const RANK_TOLERANCE: f64 = 1e-6;

/// What an innovation code's directions act on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CodeSource {
    /// The encoder's Kalman estimate against the fusion centre's
    /// prediction, x^_{t|t} - x~^-_t (one encoder that sees every sensor).
    Estimate,
    /// Each sensor's observation against the fusion centre's prediction of
    /// it, y_t - C x~^-_t (one encoder per sensor,
    /// [`crate::model::per_sensor_innovation`]).
    Observations,
}

/// The innovation code of one design: its coded directions, its quantiser
/// steps, and per step the fusion centre's gain and each symbol's model.
#[derive(Clone, Debug)]
pub struct InnovationCode {
    /// The coded directions C~ (`r x N_x` on the estimate, `r x m` on the
    /// stacked observations).
    pub c: DMatrix<f64>,
    /// Quantiser step Delta_i = sqrt(12 / s_i) of each coded component.
    pub step: Vec<f64>,
    /// Signal-to-noise ratio s_i of each coded component (stationary).
    pub snr: Vec<f64>,
    /// Per step t (index t - 1): the fusion centre's gain K_t (`N_x x r`).
    pub gains: Vec<DMatrix<f64>>,
    /// Per step t (index t - 1): the prior standard deviation of each coded
    /// component of the innovation, sqrt((C~ Pi_t C~')_ii), both ends' model
    /// of its symbol.
    pub sd: Vec<Vec<f64>>,
    /// Per step t (index t - 1): the covariance P_t of x~_t - x^_t (of
    /// x~_t - x_t for a code on the observations).
    pub posterior: Vec<DMatrix<f64>>,
    /// What the directions act on.
    pub source: CodeSource,
}

impl InnovationCode {
    /// The code realising the stationary posterior `p` of the source with
    /// dynamics `a` and stationary driving covariance `w` (the program's
    /// optimum for (A, W~)), run over the steps whose driving covariances
    /// are `w_steps` (W~_t for t = 1..T).
    pub fn design(a: &DMatrix<f64>, w: &DMatrix<f64>, p: &DMatrix<f64>, w_steps: &[DMatrix<f64>]) -> Result<Self> {
        let n = a.nrows();
        let sym = |m: DMatrix<f64>| (&m + m.transpose()) * 0.5;
        let pi = sym(a * p * a.transpose() + w);
        let inv = |m: &DMatrix<f64>, what: &str| {
            m.clone().cholesky().map(|c| sym(c.inverse())).ok_or_else(|| {
                Error::Numerical(format!(
                    "innovation code: the {what} covariance is not positive definite"
                ))
            })
        };
        let info = inv(p, "design's posterior")? - inv(&pi, "design's prior")?;
        let l = pi
            .clone()
            .cholesky()
            .ok_or_else(|| Error::Numerical("innovation code: the design's prior is not positive definite".into()))?
            .l();
        let eig = SymmetricEigen::new(sym(l.transpose() * &info * &l));
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let top = eig.eigenvalues[order[0]].max(0.0);
        let kept: Vec<usize> = order
            .into_iter()
            .filter(|&i| eig.eigenvalues[i] > RANK_TOLERANCE * top.max(1.0))
            .collect();
        if kept.is_empty() {
            return Err(Error::Numerical(
                "innovation code: the design sends nothing (its posterior equals its prior)".into(),
            ));
        }
        let r = kept.len();
        let l_inv = l
            .clone()
            .try_inverse()
            .ok_or_else(|| Error::Numerical("innovation code: singular prior factor".into()))?;
        let mut c = DMatrix::zeros(r, n);
        for (row, &i) in kept.iter().enumerate() {
            let u = eig.eigenvectors.column(i);
            c.row_mut(row).copy_from(&(u.transpose() * &l_inv));
        }
        let snr: Vec<f64> = kept.iter().map(|&i| eig.eigenvalues[i]).collect();
        let step: Vec<f64> = snr.iter().map(|s| (12.0 / s).sqrt()).collect();
        let v = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(r, snr.iter().map(|s| 1.0 / s)));

        let fusion = FusionFilter {
            a,
            h: &c,
            v: &v,
            added: 0.0,
        };
        let (gains, sd, posterior) = fusion.run(DMatrix::zeros(n, n), w_steps.iter())?;
        Ok(InnovationCode {
            c,
            step,
            snr,
            gains,
            sd,
            posterior,
            source: CodeSource::Estimate,
        })
    }

    /// The number r of coded components.
    pub fn rank(&self) -> usize {
        self.c.nrows()
    }

    /// The design's rate, ½ sum_i log2(1 + s_i) bits per step: the rate
    /// program's value at its optimum P.
    pub fn design_bits(&self) -> f64 {
        self.snr.iter().map(|s| 0.5 * (1.0 + s).log2()).sum()
    }
}

/// The fusion centre's filter of a code's measurements q_t = H s_t + noise
/// (covariance `v`) of a source s_t = A s_{t-1} + (drive of covariance
/// W_t): per step its gain K_t, each coded component's prior standard
/// deviation sqrt((H Pi_t H')_ii + added), and its posterior P_t.
pub(crate) struct FusionFilter<'m> {
    /// The source's dynamics A.
    pub a: &'m DMatrix<f64>,
    /// The coded rows H.
    pub h: &'m DMatrix<f64>,
    /// The measurement noise covariance V.
    pub v: &'m DMatrix<f64>,
    /// Variance each component's prior has beyond H Pi_t H' (its sensor
    /// noise, for a code on the observations).
    pub added: f64,
}

/// Per step: the gains, the components' prior sds, the posteriors.
type Recursion = (Vec<DMatrix<f64>>, Vec<Vec<f64>>, Vec<DMatrix<f64>>);

impl FusionFilter<'_> {
    /// The Riccati recursion from P_0 = `cov` over the steps' driving
    /// covariances `drives` (Joseph form, symmetrised).
    pub(crate) fn run<'w>(
        &self,
        mut cov: DMatrix<f64>,
        drives: impl Iterator<Item = &'w DMatrix<f64>>,
    ) -> Result<Recursion> {
        let (n, r) = (self.a.nrows(), self.h.nrows());
        let sym = |m: DMatrix<f64>| (&m + m.transpose()) * 0.5;
        let (mut gains, mut sd, mut posterior) = (Vec::new(), Vec::new(), Vec::new());
        for w_t in drives {
            let prior = sym(self.a * &cov * self.a.transpose() + w_t);
            let hph = self.h * &prior * self.h.transpose();
            let chol = (&hph + self.v)
                .cholesky()
                .ok_or_else(|| Error::Numerical("innovation code: singular innovation covariance".into()))?;
            let k = chol.solve(&(self.h * &prior)).transpose();
            let ikh = DMatrix::identity(n, n) - &k * self.h;
            cov = sym(&ikh * &prior * ikh.transpose() + &k * self.v * k.transpose());
            sd.push((0..r).map(|i| (hph[(i, i)].max(0.0) + self.added).sqrt()).collect());
            gains.push(k);
            posterior.push(cov.clone());
        }
        Ok((gains, sd, posterior))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::sdp::RateProblem;

    #[test]
    fn the_code_realises_the_program_s_optimum() {
        // A coupled 3-state source with two unstable modes.
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(3, 3, &[
            1.2, 0.3, 0.0,
            0.0, 1.05, 0.2,
            0.0, 0.0, 0.5,
        ]);
        let w = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.5, 0.2]));
        let problem = RateProblem::new(a.clone(), w.clone(), DMatrix::identity(3, 3)).unwrap();
        let solution = problem.min_bits(2.0).unwrap();
        let steps = vec![w.clone(); 400];
        let code = InnovationCode::design(&a, &w, &solution.posterior, &steps).unwrap();
        // The stationary recursion reaches the program's P, and the rate of
        // the code's components is the program's value.
        let last = code.posterior.last().unwrap();
        assert!(
            (last - &solution.posterior).norm() < 1e-5 * solution.posterior.norm(),
            "{last} vs {}",
            solution.posterior
        );
        assert!(
            (code.design_bits() - solution.bits).abs() < 1e-3,
            "{} vs {}",
            code.design_bits(),
            solution.bits
        );
        // Stationary, the coded components are uncorrelated with unit variance.
        let prior = &a * last * a.transpose() + &w;
        let cpc = &code.c * prior * code.c.transpose();
        assert!((cpc - DMatrix::identity(code.rank(), code.rank())).norm() < 1e-4);
        for (s, d) in code.snr.iter().zip(&code.step) {
            assert!((d * d / 12.0 - 1.0 / s).abs() < 1e-12 / s);
        }
    }

    #[test]
    fn a_design_that_sends_nothing_is_an_error() {
        // P equal to the open-loop prior of a stable source: no information.
        let a = DMatrix::from_element(1, 1, 0.5);
        let w = DMatrix::from_element(1, 1, 1.0);
        let p = DMatrix::from_element(1, 1, 1.0 / 0.75);
        assert!(InnovationCode::design(&a, &w, &p, std::slice::from_ref(&w)).is_err());
    }
}
